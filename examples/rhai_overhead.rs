//! The cost of calling ProMP operations from a script rather than from Rust,
//! measured so that a noisy machine does not decide the answer: the Rust and
//! the Rhai version of each operation run in alternating rounds of about
//! 50 ms, and the reported overhead is the median over the rounds of
//! (Rhai time / Rust time − 1). A slow phase of the machine then slows both
//! sides of a round alike. The absolute figures belong to the criterion
//! benches (`cargo bench --bench promp`); this answers "within 10 %?".
//!
//! Run with `cargo run --release --example rhai_overhead [rounds]`.

use modpol::math::Vector;
use modpol::primitives::promp_ops::Accuracy;
use modpol::rng::from_seed;
use modpol::Runtime;
use rhai::{Dynamic, Scope};
use std::hint::black_box;
use std::time::{Duration, Instant};

#[path = "../benches/fixtures/promp.rs"]
mod fixtures;

/// Mean time per call of `f`, called in a loop for about `budget`.
fn per_call(budget: Duration, f: &mut dyn FnMut()) -> f64 {
    let start = Instant::now();
    let mut calls = 0u32;
    while start.elapsed() < budget {
        f();
        calls += 1;
    }
    start.elapsed().as_secs_f64() / f64::from(calls)
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    modpol::host::keep_freed_memory();
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let p = fixtures::promp();
    let ts = fixtures::times();
    let y = p.mean(0.5).expect("t inside the movement").add_scalar(0.1);

    let rt = Runtime::new();
    let mut scope = Scope::new();
    scope.push("p", p.clone());
    scope.push("y", y.clone());
    scope.push("ts", Vector::from_vec(ts.clone()));
    // As in the criterion benches: the operation repeated 10 times per
    // evaluation, each result dropped before the next.
    const REPS: u32 = 10;
    let script = |op: &str| {
        rt.compile(
            &format!("for rep in 0..{REPS} {{ let result = {{ {op} }}; }}"),
            "overhead",
        )
        .expect("the script compiles")
    };

    type RustOp<'a> = Box<dyn FnMut() + 'a>;
    let mut rng = from_seed(3);
    let mut rng2 = from_seed(3);
    let ops: Vec<(&str, RustOp, rhai::AST)> = vec![
        (
            "condition + mean/std trajectory",
            Box::new(|| {
                let q = p
                    .condition(0.5, &y, &Accuracy::Scalar(1e-4))
                    .expect("conditioning");
                black_box((q.mean_traj(&ts).unwrap(), q.std_traj(&ts).unwrap()));
            }),
            script("let q = p.condition(0.5, y, 1e-4); [q.mean_traj(ts), q.std_traj(ts)]"),
        ),
        (
            "sample 100 positions",
            Box::new(|| {
                black_box(p.sample_positions(100, &ts, &mut rng).unwrap());
            }),
            script("p.sample(100, #{ seed: 3, times: ts, velocities: false })"),
        ),
        (
            "sample 100 with velocities",
            Box::new(|| {
                black_box(p.sample(100, &ts, &mut rng2).unwrap());
            }),
            script("p.sample(100, #{ seed: 3, times: ts })"),
        ),
    ];
    let budget = Duration::from_millis(50);
    for (name, mut rust, ast) in ops {
        let mut rhai_op = || {
            let out = rt
                .engine()
                .eval_ast_with_scope::<Dynamic>(&mut scope, &ast)
                .expect("the script runs");
            drop(black_box(out));
        };
        // Warm up both sides (caches, the grid cache, the thread pool).
        per_call(budget, &mut *rust);
        per_call(budget, &mut rhai_op);
        let (mut ratios, mut rust_t, mut rhai_t) = (vec![], vec![], vec![]);
        for _ in 0..rounds {
            let a = per_call(budget, &mut *rust);
            let b = per_call(budget, &mut rhai_op) / f64::from(REPS);
            ratios.push(b / a - 1.0);
            rust_t.push(a);
            rhai_t.push(b);
        }
        let (lo, hi) = {
            let mut r = ratios.clone();
            r.sort_by(f64::total_cmp);
            (r[r.len() / 4], r[3 * r.len() / 4])
        };
        println!(
            "{name}: Rust {:.1} µs, Rhai {:.1} µs (medians); Rhai overhead {:+.1} % (median of {rounds} rounds, quartiles {:+.1} … {:+.1} %)",
            median(&mut rust_t) * 1e6,
            median(&mut rhai_t) * 1e6,
            median(&mut ratios) * 100.0,
            lo * 100.0,
            hi * 100.0,
        );
    }
}
