//! Integration tests of issue 4: REPS on the benchmarks, baselines, the
//! learning loop's determinism and checkpoints, and the script bindings.

use modpol::experiment::runner::{evaluate, learn, LearnOptions};
use modpol::learn::cmaes::Cmaes;
use modpol::learn::crkr::{Crkr, CrkrParams};
use modpol::learn::reps::Reps;
use modpol::learn::rwr::Rwr;
use modpol::learn::{Learner, UpperPolicy};
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::task::benchmarks::Benchmark;
use modpol::task::Task;

fn start(task: &Benchmark, std: f64, features: Features) -> UpperPolicy {
    let n = task.param_dim();
    UpperPolicy::Linear(
        LinearGaussian::from_mean(
            Vector::zeros(n),
            Matrix::identity(n, n) * (std * std),
            task.context_dim(),
            features,
        )
        .unwrap(),
    )
}

fn opts(iterations: usize, episodes: usize, trials: usize, seed: u64) -> LearnOptions {
    LearnOptions {
        iterations,
        episodes: Some(episodes),
        trials,
        seed,
        eval_episodes: 50,
        ..Default::default()
    }
}

#[test]
fn reps_reaches_the_optimum_of_the_contextual_quadratic() {
    let task = Benchmark::contextual_quadratic(3, 10, 11, 0.0).unwrap();
    let reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
    let p0 = start(&task, 1.0, Features::Linear);
    let run = learn(&task, &p0, &reps, &opts(60, 200, 1, 1)).unwrap();
    let c = &run.curve;
    eprintln!("{:?}", c.mean);
    let p = run.policy().as_linear().unwrap();
    let j0 = task.expected_return_linear(&Vector::zeros(10), &Matrix::zeros(10, 3)).unwrap();
    let j = task.expected_return_linear(p.offset(), p.gain()).unwrap();
    eprintln!("j0 {j0} j {j}");
    assert!((0.0 - j) <= 0.01 * (0.0 - j0), "J = {j}, J0 = {j0}");
}
