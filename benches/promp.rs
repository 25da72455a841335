//! ProMP speed on the sizes of the issue (7 DOFs, 10 bases, 100 steps), in Rust
//! and through Rhai: fitting 10 demos (least squares and EM), condition +
//! mean/std trajectory, sampling 100 trajectories, the controller's gains for
//! 100 steps. movement_primitives 0.9.1 takes about 90 ms (EM fit), 1.3 ms
//! (condition + mean/var) and 4.5 ms (100 samples, positions only) on this
//! kind of machine.
//!
//! `condition_mean_std_100` queries a grid the ProMP family has seen before
//! (the basis matrix is cached, as in any loop over via-points);
//! `condition_mean_std_100_fresh` builds the ProMP anew each time, so Φ is
//! evaluated too. Each script runs in a block so that its `let` does not pile
//! up in the shared scope from one iteration to the next, and repeats its
//! operation REPS times per evaluation (see below).

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::math::Vector;
use modpol::primitives::controller::{FeedbackController, System};
use modpol::primitives::promp_fit::{fit, FitMethod, FitOptions};
use modpol::primitives::promp_ops::Accuracy;
use modpol::rng::from_seed;
use modpol::Runtime;
use rhai::{Dynamic, Scope};

#[path = "fixtures/promp.rs"]
mod fixtures;
use fixtures::{promp as truth, times};

fn bench_promp(c: &mut Criterion) {
    // The allocator settings of the `modpol` binary, so that the figures are
    // what `modpol run` gets.
    modpol::host::keep_freed_memory();
    let p = truth();
    let demos = p.sample(10, &times(), &mut from_seed(2)).unwrap();
    let lsq = FitOptions::default();
    let em = FitOptions {
        method: FitMethod::Em,
        ..FitOptions::default()
    };
    let y = p.mean(0.5).unwrap().add_scalar(0.1);
    let ts = times();

    let mut g = c.benchmark_group("promp_rust");
    g.bench_function("fit_lsq_10x7x100", |b| {
        b.iter(|| fit(&demos, &lsq).unwrap())
    });
    g.bench_function("fit_em_10x7x100", |b| b.iter(|| fit(&demos, &em).unwrap()));
    g.bench_function("condition_mean_std_100", |b| {
        b.iter(|| {
            let q = p.condition(0.5, &y, &Accuracy::Scalar(1e-4)).unwrap();
            (q.mean_traj(&ts).unwrap(), q.std_traj(&ts).unwrap())
        })
    });
    g.bench_function("condition_mean_std_100_fresh", |b| {
        // The fixture is built and dropped outside the timing.
        b.iter_batched_ref(
            || p.detached(),
            |p| {
                let q = p.condition(0.5, &y, &Accuracy::Scalar(1e-4)).unwrap();
                (q.mean_traj(&ts).unwrap(), q.std_traj(&ts).unwrap())
            },
            criterion::BatchSize::PerIteration,
        )
    });
    g.bench_function("sample_100x100", |b| {
        let mut rng = from_seed(3);
        b.iter(|| p.sample(100, &ts, &mut rng).unwrap())
    });
    g.bench_function("sample_positions_100x100", |b| {
        let mut rng = from_seed(3);
        b.iter(|| p.sample_positions(100, &ts, &mut rng).unwrap())
    });
    g.bench_function("controller_gains_100", |b| {
        b.iter(|| FeedbackController::for_promp(&p, 0.01, System::DoubleIntegrator).unwrap())
    });
    g.finish();

    // The same operations from a script (AST compiled once). A script runs an
    // operation in its own flow, so each is repeated REPS times inside one
    // evaluation (per-evaluation setup such as Rhai's fresh function-lookup
    // caches is a host's cost, not the operation's) and the time is divided
    // by REPS.
    const REPS: u32 = 10;
    let rt = Runtime::new();
    let mut scope = Scope::new();
    let arr: rhai::Array = demos.iter().cloned().map(Dynamic::from).collect();
    scope.push("demos", arr);
    scope.push("p", p.clone());
    scope.push("y", y.clone());
    scope.push("ts", Vector::from_vec(ts.clone()));
    let compile = |op: &str| {
        // Each result is dropped before the next repetition, as a Rust
        // caller's would be.
        let src = format!("for rep in 0..{REPS} {{ let result = {{ {op} }}; }}");
        rt.compile(&src, "bench").unwrap()
    };
    let fit_lsq = compile("promp_fit(demos, #{ basis: 10 })");
    let fit_em = compile("promp_fit(demos, #{ basis: 10, method: \"em\" })");
    let cond = compile("let q = p.condition(0.5, y, 1e-4); [q.mean_traj(ts), q.std_traj(ts)]");
    let sample = compile("p.sample(100, #{ seed: 3, times: ts })");
    let sample_pos = compile("p.sample(100, #{ seed: 3, times: ts, velocities: false })");
    let ctrl = compile("p.controller(#{ dt: 0.01 })");
    let mut g = c.benchmark_group("promp_rhai");
    for (name, ast) in [
        ("fit_lsq_10x7x100", &fit_lsq),
        ("fit_em_10x7x100", &fit_em),
        ("condition_mean_std_100", &cond),
        ("sample_100x100", &sample),
        ("sample_positions_100x100", &sample_pos),
        ("controller_gains_100", &ctrl),
    ] {
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let start = std::time::Instant::now();
                for _ in 0..iters {
                    let out = rt
                        .engine()
                        .eval_ast_with_scope::<Dynamic>(&mut scope, ast)
                        .unwrap();
                    drop(std::hint::black_box(out));
                }
                start.elapsed() / REPS
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_promp);
criterion_main!(benches);
