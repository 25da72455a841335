//! Rollouts per second of the simulated tasks: one rollout on one core (the
//! target: hockey_target < 5 ms), and a batch of 8 rollouts on a rayon pool of
//! one and of two threads (rollouts per second = 8 / time per batch).

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::math::Vector;
use modpol::task::hockey::{HockeyOptions, HockeySequential, HockeyTarget};
use modpol::task::tetherball::{TetherOptions, Tetherball};
use modpol::task::Task;
use rayon::prelude::*;

/// Eight (s, θ) pairs drawn from the task's initial policy, fixed by a seed.
fn batch(task: &dyn Task, mean: &Vector, std: f64) -> Vec<(Vector, Vector)> {
    let mut rng = modpol::rng::from_seed(11);
    (0..8)
        .map(|_| {
            let s = task.sample_context(&mut rng);
            let noise = modpol::math::linalg::randn_vector(mean.len(), &mut rng);
            (s, mean + noise * std)
        })
        .collect()
}

fn bench_task(c: &mut Criterion, name: &str, task: &dyn Task, mean: &Vector) {
    let pairs = batch(task, mean, 0.02);
    let (s0, th0) = pairs[0].clone();
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.bench_function("one_rollout", |b| {
        b.iter(|| {
            let mut rng = modpol::rng::from_seed(0);
            task.rollout(&s0, &th0, &mut rng).unwrap().reward
        })
    });
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("batch8_threads{threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    pairs
                        .par_iter()
                        .map(|(s, th)| {
                            let mut rng = modpol::rng::from_seed(0);
                            task.rollout(s, th, &mut rng)
                                .map(|o| o.reward)
                                .unwrap_or(f64::NAN)
                        })
                        .collect::<Vec<f64>>()
                })
            })
        });
    }
    g.finish();
}

fn bench_tasks(c: &mut Criterion) {
    // The allocator settings of the `modpol` binary, so that the figures are
    // what `modpol run` gets.
    modpol::host::keep_freed_memory();
    let h = HockeyTarget::new(HockeyOptions::default()).unwrap();
    bench_task(c, "hockey_target", &h, &h.demo_theta());
    let q = HockeySequential::new(HockeyOptions::sequential()).unwrap();
    bench_task(c, "hockey_sequential", &q, &q.demo_theta());
    let t = Tetherball::new(TetherOptions::default()).unwrap();
    bench_task(c, "tetherball", &t, &t.demo_theta());
}

criterion_group!(benches, bench_tasks);
criterion_main!(benches);
