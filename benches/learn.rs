//! Policy-search costs: one REPS update (dual + weighted ML) for N = 100 and
//! 1000 samples with 10-D θ and quadratic features of a 3-D context (target:
//! < 1 ms for N = 1000); a 100-iteration `learn` on the contextual quadratic;
//! and the per-episode cost of a script-defined reward against the same task
//! built in (1000 evaluation episodes per measurement, single-threaded); one
//! HiREPS update (E-step, dual, M-step, pruning) of 15 options from N = 300
//! tetherball rollouts of its 15-D θ (target: < 20 ms); one GPREPS update
//! (refit the stage GPs, 500 virtual samples × 20 model rollouts, REPS) on
//! the plant benchmark (4-D θ) after 100 real rollouts (target: < 2 s), and
//! one model rollout of hockey target shooting through stage GPs fitted to
//! 20 real rollouts (a GPREPS update on hockey makes 10 000 of them), and a
//! later GPREPS update on hockey as its script runs it (target: < 2 s).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::reps::Reps;
use modpol::learn::samples::Samples;
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::rng::from_seed;
use modpol::task::benchmarks::Benchmark;
use modpol::task::Task;
use modpol::Runtime;
use std::hint::black_box;

fn reps_update(c: &mut Criterion) {
    // The allocator settings of the `modpol` binary, so that the figures are
    // what `modpol run` gets.
    modpol::host::keep_freed_memory();
    let task = Benchmark::contextual_quadratic(3, 10, 1, 0.0).unwrap();
    let policy = LinearGaussian::from_mean(
        Vector::zeros(10),
        Matrix::identity(10, 10),
        3,
        Features::Quadratic,
    )
    .unwrap();
    let mut g = c.benchmark_group("reps_update");
    for n in [100usize, 1000] {
        let mut rng = from_seed(n as u64);
        let ctx: Vec<Vector> = (0..n).map(|_| task.sample_context(&mut rng)).collect();
        let th: Vec<Vector> = ctx
            .iter()
            .map(|s| policy.sample(s, &mut rng).unwrap())
            .collect();
        let r: Vec<f64> = ctx
            .iter()
            .zip(&th)
            .map(|(s, t)| task.rollout(s, t, &mut rng).unwrap().reward)
            .collect();
        let samples = Samples::from_rows(&ctx, &th, &r).unwrap();
        g.bench_with_input(BenchmarkId::from_parameter(n), &samples, |b, s| {
            let mut reps = Reps::new(1.0, None, WeightedMl::default()).unwrap();
            b.iter(|| black_box(reps.update_linear(&policy, s).unwrap()))
        });
    }
    g.finish();
}

fn learn_loop(c: &mut Criterion) {
    let task = Benchmark::contextual_quadratic(3, 10, 1, 0.0).unwrap();
    let p0 = LinearGaussian::from_mean(
        Vector::zeros(10),
        Matrix::identity(10, 10),
        3,
        Features::Linear,
    )
    .unwrap();
    let reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
    let o = LearnOptions {
        iterations: 100,
        episodes: Some(100),
        trials: 1,
        seed: 1,
        eval_episodes: 20,
        ..Default::default()
    };
    let mut g = c.benchmark_group("learn");
    g.sample_size(10);
    g.bench_function("contextual_quadratic_100_iterations_x100_episodes", |b| {
        b.iter(|| black_box(learn(&task, &p0, &reps, &o).unwrap()))
    });
    g.finish();
}

fn script_reward(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut rt = Runtime::new();
    let _ = rt.eval(
        r#"
        let builtin = sphere(#{ dim: 10, seed: 3 });
        let centre = builtin.optimal_params(());
        let scripted = task(#{ param_dim: 10, reward: |s, theta| { let d = theta - centre; -d.dot(d) } });
        let p = linear_gaussian(#{ mean: zeros(10) });
        "#,
    )
    .unwrap();
    let mut g = c.benchmark_group("reward_1000_episodes");
    g.bench_function("builtin_sphere", |b| {
        b.iter(|| {
            pool.install(|| {
                rt.eval("evaluate(builtin, p, #{ episodes: 1000, seed: 1 })")
                    .unwrap()
            })
        })
    });
    g.bench_function("script_closure", |b| {
        b.iter(|| {
            pool.install(|| {
                rt.eval("evaluate(scripted, p, #{ episodes: 1000, seed: 1 })")
                    .unwrap()
            })
        })
    });
    g.finish();
}

fn hireps_update(c: &mut Criterion) {
    use modpol::learn::hireps::{Hireps, Kappa};
    use modpol::policy::mixture::Mixture;
    use modpol::policy::Policy;
    use modpol::task::tetherball::{TetherOptions, Tetherball};
    modpol::host::keep_freed_memory();
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let std: Vec<f64> = task
        .param_names()
        .iter()
        .map(|n| if n.contains("[j1]") { 0.3 } else { 0.05 })
        .collect();
    let demo = task.initial_policy(&std).unwrap();
    let mix = Mixture::around(&demo, 15, 1.0, &mut from_seed(11)).unwrap();
    let mut rng = from_seed(3);
    let s0 = Vector::zeros(0);
    // 300 rollouts of a mixture as the learning loop draws a batch.
    let mut batch = |m: &Mixture| {
        let th: Vec<Vector> = (0..300)
            .map(|e| m.sample_in_batch(&s0, e, 300, &mut rng).unwrap())
            .collect();
        let r: Vec<f64> = th
            .iter()
            .map(|t| task.rollout(&s0, t, &mut rng).unwrap().reward)
            .collect();
        Samples::from_rows(&vec![s0.clone(); 300], &th, &r).unwrap()
    };
    let samples = batch(&mix);
    let hireps = || {
        Hireps::new(
            0.5,
            Kappa::Relative(0.95),
            None,
            1,
            0.001,
            WeightedMl::default(),
        )
        .unwrap()
    };
    c.bench_function("hireps_update/15_options_300_samples", |b| {
        let mut h = hireps();
        b.iter(|| black_box(h.update_mixture(&mix, &samples).unwrap()))
    });
    // The same update from a balanced batch (10 rollouts per option) with
    // gating_step 0.1, as scripts/tetherball_hireps.rhai runs it: adds the
    // importance weights (N × O option densities) and the log-domain fits.
    let bal = mix.clone().with_balanced(true);
    let balanced = batch(&bal);
    c.bench_function("hireps_update/15_options_300_samples_balanced", |b| {
        let mut h = hireps()
            .with_balanced_sampling(true)
            .with_gating_step(Some(0.1))
            .unwrap();
        b.iter(|| black_box(h.update_mixture(&bal, &balanced).unwrap()))
    });
}

/// One update of `learner` on `task` from `batch`, its random stream seeded
/// with `seed`, as the learn loop's iteration `iteration` makes it.
fn update_once(
    learner: &mut dyn modpol::learn::Learner,
    policy: &LinearGaussian,
    batch: &modpol::learn::Batch,
    task: &dyn Task,
    seed: u64,
    iteration: usize,
) -> Box<dyn modpol::policy::Policy> {
    let mut rng = from_seed(seed);
    let mut cx = modpol::learn::UpdateContext {
        rng: &mut rng,
        task: Some(task),
        trial: 0,
        iteration,
    };
    learner.update(policy, batch, &mut cx).unwrap()
}

/// One GPREPS update from a batch of `n` real rollouts of `policy` on `task`.
fn bench_gpreps(c: &mut Criterion, name: &str, task: &dyn Task, policy: &LinearGaussian, n: usize) {
    use modpol::learn::gpreps::{Gpreps, GprepsOptions, ModelKind};
    let batch = modpol::experiment::runner::sample_batch(task, policy, n, 3).unwrap();
    let opts = GprepsOptions {
        virtual_samples: 500,
        model_rollouts: 20,
        initial_rollouts: n,
        ..GprepsOptions::default()
    };
    let mut g = c.benchmark_group("gpreps_update");
    g.sample_size(10);
    g.bench_function(name, |b| {
        b.iter(|| {
            let mut l = Gpreps::new(ModelKind::Stages, opts.clone()).unwrap();
            black_box(update_once(&mut l, policy, &batch, task, 1, 0))
        })
    });
    g.finish();
}

fn gpreps_update(c: &mut Criterion) {
    let plant = Benchmark::contextual_plant(2, 4, 3, 0.0).unwrap();
    let p = LinearGaussian::from_mean(
        Vector::zeros(4),
        Matrix::identity(4, 4) * 0.5,
        2,
        Features::Linear,
    )
    .unwrap();
    bench_gpreps(c, "plant_n100", &plant, &p, 100);
    let hockey = modpol::task::hockey::HockeyTarget::new(Default::default()).unwrap();
    let p = hockey.initial_policy(&[0.05]).unwrap();
    let batch = modpol::experiment::runner::sample_batch(&hockey, &p, 20, 3).unwrap();
    let model = hockey.model().unwrap();
    let mut data = modpol::model::forward::StageDataset::for_model(model);
    for o in &batch.outcomes {
        data.add_rollout(&o.stages).unwrap();
    }
    let fm = modpol::model::forward::ForwardModel::fit(&data, &Default::default()).unwrap();
    let s = hockey.mean_context();
    let th = hockey.demo_theta();
    let mut rng = from_seed(2);
    c.bench_function("hockey_model_rollout_n20", |b| {
        b.iter(|| black_box(fm.sample_outcome(model, &s, &th, &mut rng).unwrap()))
    });
    hockey_gpreps_refit(c, &hockey, &p, 15);
    hockey_gpreps_refit(c, &hockey, &p, 20);
}

/// A later GPREPS update on hockey as scripts/hockey_target_gpreps.rhai runs
/// it (slide GP sparse above 300 points with 30 inducing, hyper-parameters
/// on 300 of them, M = 500): after a first update on 20 rollouts, one more
/// rollout, the warm refit of the stage GPs, M·L model rollouts and REPS.
/// `rollouts` is L: 15 as the script runs it, 20 as the issue sizes "one GPREPS
/// iteration".
fn hockey_gpreps_refit(c: &mut Criterion, hockey: &dyn Task, p: &LinearGaussian, rollouts: usize) {
    use modpol::learn::gpreps::{Gpreps, GprepsOptions, ModelKind};
    use modpol::model::GpOptions;
    let opts = GprepsOptions {
        virtual_samples: 500,
        model_rollouts: rollouts,
        gp: GpOptions {
            sparse_above: 300,
            inducing: 30,
            hyper_subset: 300,
            ..GpOptions::default()
        },
        ..GprepsOptions::default()
    };
    let first = modpol::experiment::runner::sample_batch(hockey, p, 20, 3).unwrap();
    let one = modpol::experiment::runner::sample_batch(hockey, p, 1, 4).unwrap();
    let mut l = Gpreps::new(ModelKind::Stages, opts).unwrap();
    let next = update_once(&mut l, p, &first, hockey, 1, 0);
    let next = next
        .as_any()
        .downcast_ref::<LinearGaussian>()
        .unwrap()
        .clone();
    let mut g = c.benchmark_group("gpreps_update");
    g.sample_size(10);
    g.bench_function(format!("hockey_refit_m500_l{rollouts}"), |b| {
        b.iter(|| {
            let mut l = l.clone();
            black_box(update_once(&mut l, &next, &one, hockey, 2, 1))
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    reps_update,
    learn_loop,
    script_reward,
    hireps_update,
    gpreps_update
);
criterion_main!(benches);
