//! One sequential REPS update (the joint dual over three steps' η_k and v,
//! then weighted ML of three step policies) for N = 300 episodes of horizon 3
//! with the hockey game's shapes: a 2-D step context, 7-D θ per step, linear
//! features (target: < 5 ms).

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::learn::samples::Samples;
use modpol::learn::sequential::SeqReps;
use modpol::math::features::Features;
use modpol::math::linalg::randn_vector;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::policy::per_step::PerStep;
use modpol::rng::from_seed;
use std::hint::black_box;

fn seq_reps_update(c: &mut Criterion) {
    modpol::host::keep_freed_memory();
    let (horizon, n, ds, dth) = (3, 300, 2, 7);
    let step = LinearGaussian::from_mean(
        Vector::zeros(dth),
        Matrix::identity(dth, dth) * 0.01,
        ds,
        Features::Linear,
    )
    .unwrap();
    let policy = PerStep::repeated(&step, horizon).unwrap();
    let mut rng = from_seed(1);
    let rows = n * horizon;
    let mut ctx = Vec::with_capacity(rows);
    let mut next = Matrix::zeros(rows, ds + 1);
    let mut th = Vec::with_capacity(rows);
    let mut r = Vec::with_capacity(rows);
    let mut steps = Vec::with_capacity(rows);
    for i in 0..n {
        let mut s = randn_vector(ds, &mut rng);
        for k in 0..horizon {
            let theta = randn_vector(dth, &mut rng) * 0.1;
            let s2 = &s + theta.rows(0, ds) * 0.5;
            ctx.push(PerStep::context(&s, k));
            next.row_mut(i * horizon + k)
                .copy_from(&PerStep::context(&s2, k + 1).transpose());
            r.push(
                -theta.norm_squared()
                    - if k + 1 == horizon {
                        s2.norm_squared()
                    } else {
                        0.0
                    },
            );
            th.push(theta);
            steps.push(k);
            s = s2;
        }
    }
    let samples = Samples::from_rows(&ctx, &th, &r)
        .unwrap()
        .with_next(next, steps)
        .unwrap();
    let mut g = c.benchmark_group("seq_reps_update");
    g.bench_function("horizon3_N300_theta7_context2", |b| {
        b.iter(|| {
            let mut l = SeqReps::new(0.5, None, WeightedMl::default()).unwrap();
            black_box(l.update_per_step(&policy, &samples).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, seq_reps_update);
criterion_main!(benches);
