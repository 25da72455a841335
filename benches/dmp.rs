//! DMP speed: imitation (fit) and rollout of a 7-DOF movement with 1000 steps,
//! with 10 and 50 bases, from Rust and the same calls from a Rhai script.
//! Reference (issue 3): movement_primitives 0.9.1 takes about 24 ms for the
//! rollout on this kind of machine; the target is at least 30× faster.

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::math::Matrix;
use modpol::primitives::dmp::{Dmp, DmpOptions, RolloutSpec};
use modpol::primitives::trajectory::Trajectory;
use modpol::Runtime;
use std::hint::black_box;

fn demo() -> Trajectory {
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let pos = Matrix::from_fn(n, 7, |i, d| {
        let s = times[i];
        let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        (d as f64 * 0.1 + 0.3) * mj + 0.1 * (std::f64::consts::PI * s * (d + 1) as f64).sin()
    });
    Trajectory::new(times, pos).unwrap()
}

fn bench_dmp(c: &mut Criterion) {
    // The allocator settings of the `modpol` binary, so that the figures are
    // what `modpol run` gets.
    modpol::host::keep_freed_memory();
    let demo = demo();
    let spec = RolloutSpec {
        dt: Some(0.001),
        ..Default::default()
    };
    let mut g = c.benchmark_group("dmp_7dof_1000steps");
    for basis in [10, 50] {
        let opts = DmpOptions {
            basis,
            ..Default::default()
        };
        let dmp = Dmp::fit(&demo, &opts).unwrap();
        g.bench_function(format!("fit_{basis}_bases"), |b| {
            b.iter(|| Dmp::fit(black_box(&demo), &opts).unwrap())
        });
        g.bench_function(format!("rollout_{basis}_bases"), |b| {
            b.iter(|| black_box(&dmp).rollout(&spec).unwrap())
        });
        let rt = Runtime::new();
        let mut scope = rhai::Scope::new();
        scope.push("demo", demo.clone());
        scope.push("d", dmp.clone());
        let fit = rt
            .compile(&format!("dmp_fit(demo, #{{ basis: {basis} }})"), "fit")
            .unwrap();
        let roll = rt.compile("d.rollout(#{ dt: 0.001 })", "rollout").unwrap();
        g.bench_function(format!("rhai_fit_{basis}_bases"), |b| {
            b.iter(|| {
                rt.engine()
                    .eval_ast_with_scope::<Dmp>(&mut scope, &fit)
                    .unwrap()
            })
        });
        g.bench_function(format!("rhai_rollout_{basis}_bases"), |b| {
            b.iter(|| {
                rt.engine()
                    .eval_ast_with_scope::<Trajectory>(&mut scope, &roll)
                    .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_dmp);
criterion_main!(benches);
