//! Regression of the learning curves across the learning-core refactor
//! (issue 11): REPS, RWR, CMA-ES and CrKR on the benchmarks must give the same
//! curves, bit for bit, as the values recorded before the policy and learner
//! traits were opened. The recorded values are in
//! `tests/fixtures/curves_before.json` (f64 bit patterns, so JSON text cannot
//! round them). `MODPOL_RECORD_CURVES=1 cargo test --test curves_regression`
//! rewrites the file — only do that for an intended change of an algorithm,
//! and say so in the commit.

use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::cmaes::Cmaes;
use modpol::learn::crkr::{Crkr, CrkrParams};
use modpol::learn::reps::Reps;
use modpol::learn::rwr::Rwr;
use modpol::learn::Learner;
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::task::benchmarks::Benchmark;
use modpol::task::Task;
use std::collections::BTreeMap;

fn start(task: &Benchmark, std: f64, features: Features) -> LinearGaussian {
    let n = task.param_dim();
    LinearGaussian::from_mean(
        Vector::zeros(n),
        Matrix::identity(n, n) * (std * std),
        task.context_dim(),
        features,
    )
    .unwrap()
}

/// (name, task, learner, policy features, episodes per iteration).
type Case<'a> = (&'a str, &'a Benchmark, Box<dyn Learner>, Features, usize);

/// (name, curve mean bits, curve std bits) for every case.
fn curves() -> BTreeMap<String, Vec<u64>> {
    let quad = Benchmark::contextual_quadratic(3, 10, 11, 0.0).unwrap();
    let nonlin = Benchmark::contextual_nonlinear(2, 4, 5, 0.0).unwrap();
    let sphere = Benchmark::sphere(6, 3, 0.0).unwrap();
    let cases: Vec<Case> = vec![
        (
            "reps_quadratic",
            &quad,
            Box::new(Reps::new(0.5, None, WeightedMl::default()).unwrap()),
            Features::Linear,
            60,
        ),
        (
            "reps_nonlinear_quadratic_features",
            &nonlin,
            Box::new(Reps::new(1.0, None, WeightedMl::default()).unwrap()),
            Features::Quadratic,
            60,
        ),
        (
            "rwr_quadratic",
            &quad,
            Box::new(Rwr::new(0.5, WeightedMl::default()).unwrap()),
            Features::Linear,
            60,
        ),
        (
            "cmaes_sphere",
            &sphere,
            Box::new(Cmaes::new(None, None).unwrap()),
            Features::Constant,
            12,
        ),
        (
            "crkr_nonlinear",
            &nonlin,
            Box::new(Crkr::new(CrkrParams::default()).unwrap()),
            Features::Linear,
            30,
        ),
    ];
    let mut out = BTreeMap::new();
    for (name, task, learner, features, episodes) in cases {
        let p0 = start(task, 0.5, features);
        let o = LearnOptions {
            iterations: 8,
            episodes: Some(episodes),
            trials: 2,
            seed: 7,
            eval_episodes: 10,
            ..Default::default()
        };
        let run = learn(task, &p0, learner.as_ref(), &o).unwrap();
        let mut bits: Vec<u64> = run.curve.mean.iter().map(|x| x.to_bits()).collect();
        bits.extend(run.curve.std.iter().map(|x| x.to_bits()));
        for t in &run.curve.trials {
            bits.extend(t.iter().map(|x| x.to_bits()));
        }
        out.insert(name.to_string(), bits);
    }
    out
}

#[test]
fn curves_are_unchanged_bit_for_bit() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/curves_before.json"
    );
    let now = curves();
    if std::env::var_os("MODPOL_RECORD_CURVES").is_some() {
        std::fs::write(path, serde_json::to_string_pretty(&now).unwrap()).unwrap();
        return;
    }
    let text = std::fs::read_to_string(path).expect("the recorded curves");
    let before: BTreeMap<String, Vec<u64>> = serde_json::from_str(&text).unwrap();
    assert_eq!(
        before.keys().collect::<Vec<_>>(),
        now.keys().collect::<Vec<_>>()
    );
    for (name, b) in &before {
        let n = &now[name];
        assert_eq!(b.len(), n.len(), "{name}: number of values");
        for (i, (x, y)) in b.iter().zip(n).enumerate() {
            assert_eq!(
                x,
                y,
                "{name}[{i}]: {} before, {} now",
                f64::from_bits(*x),
                f64::from_bits(*y)
            );
        }
    }
}
