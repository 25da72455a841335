//! Integration tests of issue 4: REPS on the benchmarks, the baselines, the
//! learning loop's determinism and checkpoints, the script bindings and their
//! error messages, and regression tests named after the failure modes of
//! published implementations.

mod common;
mod pictures;
use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::cmaes::Cmaes;
use modpol::learn::crkr::{Crkr, CrkrParams};
use modpol::learn::reps::Reps;
use modpol::learn::rwr::Rwr;
use modpol::learn::samples::Samples;
use modpol::learn::Learner;
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::rng::Rng;
use modpol::task::benchmarks::Benchmark;
use modpol::task::{Outcome, Task};
use modpol::Runtime;
use std::sync::atomic::{AtomicUsize, Ordering};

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

fn rises(c: &modpol::experiment::curve::Curve, fraction: f64) -> bool {
    let first = c.mean[0];
    let last = *c.mean.last().unwrap();
    // Closed at least `fraction` of the gap to the optimum 0.
    last > first && (0.0 - last) <= (1.0 - fraction) * (0.0 - first)
}

#[test]
fn reps_reaches_the_optimum_of_the_contextual_quadratic() {
    let task = Benchmark::contextual_quadratic(3, 10, 11, 0.0).unwrap();
    let reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
    let p0 = start(&task, 1.0, Features::Linear);
    let run = learn(&task, &p0, &reps, &opts(30, 200, 1, 1)).unwrap();
    let p = modpol::policy::downcast::<LinearGaussian>(run.policy()).unwrap();
    let (b, m) = task.optimal_linear_map();
    let j0 = task
        .expected_return_linear(&Vector::zeros(10), &Matrix::zeros(10, 3))
        .unwrap();
    let j = task.expected_return_linear(p.offset(), p.gain()).unwrap();
    // Within 1 % of the optimal expected return 0, measured against the gap of the start.
    assert!(
        (task.optimal_return() - j) <= 0.01 * (task.optimal_return() - j0),
        "J = {j}, J0 = {j0}"
    );
    // The mean map a + Aφ(s) approaches the optimal linear map b + M s.
    assert!(
        (p.gain() - &m).norm() < 0.01 * m.norm(),
        "A − M = {}",
        (p.gain() - &m).norm()
    );
    assert!((p.offset() - &b).norm() < 0.01 * b.norm());
    // The curve reports the same: its last point is near 0.
    assert!(rises(&run.curve, 0.99));
    // Every update kept its KL at the bound while it was active: the dual is
    // solved to |∂g/∂η| = |ε − KL| ≤ 1e-9.
    for s in &run.stats[0][..10] {
        let kl = s.iter().find(|(k, _)| k == "kl").unwrap().1;
        assert!((kl - 0.5).abs() < 1e-6, "kl {kl}");
    }
}

#[test]
fn non_contextual_reps_solves_a_20d_sphere() {
    let task = Benchmark::sphere(20, 4, 0.0).unwrap();
    // Shrinking Σ halfway to the old Σ keeps the full 20-D covariance from
    // collapsing on ~55 effective samples (with shrink 0 it stalls near −0.8).
    let ml = WeightedMl {
        shrink: 0.5,
        ..Default::default()
    };
    let reps = Reps::new(1.0, None, ml).unwrap();
    let p0 = start(&task, 0.5, Features::Constant);
    let run = learn(&task, &p0, &reps, &opts(60, 150, 1, 2)).unwrap();
    let c = &run.curve;
    let last = *c.mean.last().unwrap();
    assert!(last > -1e-3, "final return {last}, start {}", c.mean[0]);
}

/// The run's per-update entropies H(π) (stats key `entropy`) of trial 0.
fn entropies(run: &modpol::experiment::runner::Run) -> Vec<f64> {
    run.stats[0]
        .iter()
        .map(|s| s.iter().find(|(k, _)| k == "entropy").unwrap().1)
        .collect()
}

#[test]
fn the_entropy_loss_bound_keeps_reps_from_collapsing_on_a_20d_sphere() {
    // The same run as above without shrinkage: plain weighted ML estimates a
    // 20-D Σ from ~55 effective samples, underestimates its small
    // eigenvalues, and spends the KL bound on contracting Σ, so the mean
    // stops short. Bounding the entropy loss per update (MORE's remedy) to
    // γ = 1 nat lets it arrive: 60 nats over 60 updates, σ from 0.5 to ~0.025.
    let task = Benchmark::sphere(20, 4, 0.0).unwrap();
    let p0 = start(&task, 0.5, Features::Constant);
    let run_with = |entropy_loss| {
        let ml = WeightedMl {
            entropy_loss,
            ..Default::default()
        };
        learn(
            &task,
            &p0,
            &Reps::new(1.0, None, ml).unwrap(),
            &opts(60, 150, 1, 2),
        )
        .unwrap()
    };
    let free = run_with(None);
    let gamma = 1.0;
    let bounded = run_with(Some(gamma));
    let last = |r: &modpol::experiment::runner::Run| *r.curve.mean.last().unwrap();
    // Measured: −0.836 unbounded (flat since update 30), −0.0014 bounded.
    assert!(last(&free) < -0.5, "unbounded final return {}", last(&free));
    assert!(
        last(&bounded) > -5e-3,
        "bounded final return {}",
        last(&bounded)
    );
    // Every update lost at most γ nats (exactly γ where the bound bound), and
    // the unbounded run lost more than γ in at least one.
    let h = std::iter::once(p0.entropy()).chain(entropies(&bounded));
    let losses: Vec<f64> = h.clone().zip(h.skip(1)).map(|(a, b)| a - b).collect();
    assert!(losses.iter().all(|l| *l <= gamma + 1e-9), "{losses:?}");
    assert!(
        losses.iter().any(|l| (l - gamma).abs() < 1e-9),
        "{losses:?}"
    );
    let h = std::iter::once(p0.entropy()).chain(entropies(&free));
    assert!(h.clone().zip(h.skip(1)).any(|(a, b)| a - b > gamma));
}

#[test]
fn crkr_rwr_and_cmaes_improve() {
    let task = Benchmark::contextual_quadratic(3, 10, 11, 0.0).unwrap();
    let p0 = start(&task, 1.0, Features::Linear);
    let crkr = Crkr::new(CrkrParams::default()).unwrap();
    let run = learn(&task, &p0, &crkr, &opts(15, 20, 1, 3)).unwrap();
    assert!(rises(&run.curve, 0.4), "CrKR {:?}", run.curve.mean);
    let rwr = Rwr::new(0.5, WeightedMl::default()).unwrap();
    let run = learn(&task, &p0, &rwr, &opts(20, 200, 1, 3)).unwrap();
    assert!(rises(&run.curve, 0.9), "RWR {:?}", run.curve.mean);
    let sphere = Benchmark::sphere(10, 4, 0.0).unwrap();
    let cma = Cmaes::new(Some(0.3), None).unwrap();
    let run = learn(
        &sphere,
        &start(&sphere, 1.0, Features::Constant),
        &cma,
        &opts(150, 10, 1, 3),
    )
    .unwrap();
    assert!(
        rises(&run.curve, 0.999),
        "CMA-ES {:?}",
        run.curve.mean.last()
    );
}

#[test]
fn curves_are_identical_with_one_and_two_threads() {
    let task = Benchmark::contextual_quadratic(2, 4, 5, 0.1).unwrap();
    let p0 = start(&task, 1.0, Features::Linear);
    let reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
    let run_in = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| learn(&task, &p0, &reps, &opts(5, 30, 3, 9)).unwrap())
    };
    let a = run_in(1);
    let b = run_in(2);
    assert_eq!(a.curve, b.curve);
    assert_eq!(a.policies, b.policies);
    // Different seeds give different curves (the test can fail).
    let c = learn(&task, &p0, &reps, &opts(5, 30, 3, 10)).unwrap();
    assert_ne!(a.curve.mean, c.curve.mean);
}

/// A task that fails after a number of rollouts, like a run killed mid-way.
struct Killed<'a> {
    inner: &'a Benchmark,
    left: AtomicUsize,
}

impl Task for Killed<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn context_dim(&self) -> usize {
        self.inner.context_dim()
    }
    fn param_dim(&self) -> usize {
        self.inner.param_dim()
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        self.inner.sample_context(rng)
    }
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> modpol::Result<Outcome> {
        if self.left.fetch_sub(1, Ordering::SeqCst) == 0 {
            self.left.store(0, Ordering::SeqCst);
            return Err(modpol::Error::invalid("killed"));
        }
        self.inner.rollout(s, theta, rng)
    }
}

#[test]
fn a_killed_run_resumed_from_its_checkpoint_ends_with_the_same_curve() {
    let dir = tempfile::tempdir().unwrap();
    let task = Benchmark::contextual_quadratic(2, 3, 5, 0.05).unwrap();
    let p0 = start(&task, 1.0, Features::Linear);
    for learner in [
        Box::new(Reps::new(0.5, None, WeightedMl::default()).unwrap()) as Box<dyn Learner>,
        Box::new(Crkr::new(CrkrParams::default()).unwrap()),
    ] {
        let full = learn(&task, &p0, learner.as_ref(), &opts(8, 20, 2, 21)).unwrap();
        let path = dir.path().join(format!(
            "cp_{}.json",
            full.curve
                .label
                .replace(|c: char| !c.is_ascii_alphanumeric(), "_")
        ));
        let mut o = opts(8, 20, 2, 21);
        o.checkpoint = Some(path.clone());
        // Killed during iteration 4 (evaluation rollouts count too).
        let killed = Killed {
            inner: &task,
            left: AtomicUsize::new(2 * 50 + 3 * 2 * (20 + 50) + 7),
        };
        let e = learn(&killed, &p0, learner.as_ref(), &o).unwrap_err();
        assert!(e.to_string().contains("killed"));
        let resumed = learn(&task, &p0, learner.as_ref(), &o).unwrap();
        assert_eq!(resumed.resumed_from, Some(3));
        assert_eq!(resumed.curve, full.curve);
        assert_eq!(resumed.policies, full.policies);
        // A checkpoint of another run is refused, not silently reused.
        let mut other = o.clone();
        other.seed = 22;
        assert!(learn(&task, &p0, learner.as_ref(), &other).is_err());
    }
    // CMA-ES carries state (σ, paths) in the learner: resuming must restore it.
    let sphere = Benchmark::sphere(4, 1, 0.0).unwrap();
    let p0 = start(&sphere, 1.0, Features::Constant);
    let cma = Cmaes::new(None, None).unwrap();
    let full = learn(&sphere, &p0, &cma, &opts(12, 8, 1, 5)).unwrap();
    let mut o = opts(6, 8, 1, 5);
    o.checkpoint = Some(dir.path().join("cma.json"));
    learn(&sphere, &p0, &cma, &o).unwrap();
    o.iterations = 12;
    let resumed = learn(&sphere, &p0, &cma, &o).unwrap();
    assert_eq!(resumed.resumed_from, Some(6));
    assert_eq!(resumed.curve, full.curve);
}

// ------------------------------------------- failure modes of published code ----

#[test]
fn regression_covariance_from_the_new_mean_not_the_old() {
    // Samples tightly around 5 while the old mean is 0: the covariance of the
    // residuals about the OLD mean would be ~25; about the new mean it is ~0.01.
    let p = LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1),
        0,
        Features::Constant,
    )
    .unwrap();
    let params = Matrix::from_fn(100, 1, |i, _| 5.0 + 0.1 * ((i % 10) as f64 - 4.5) / 2.87);
    let w = Vector::from_element(100, 1.0);
    let q = p
        .fit_weighted(&Matrix::zeros(100, 0), &params, &w, &WeightedMl::default())
        .unwrap();
    assert!((q.offset()[0] - 5.0).abs() < 1e-9);
    assert!(q.cov()[(0, 0)] < 0.02, "Σ = {}", q.cov()[(0, 0)]);
}

#[test]
fn regression_no_explicit_inverse_of_ill_conditioned_features() {
    // Nearly collinear contexts: [s, s + 1e-9 u]. The regression matrix has a
    // condition number ~1e18; an explicit inverse gives garbage, the ridge + Cholesky
    // solve gives a finite policy that predicts the data.
    let n = 200;
    let ctx = Matrix::from_fn(n, 2, |i, j| {
        let s = i as f64 / n as f64;
        if j == 0 {
            s
        } else {
            s + 1e-9 * ((i * 7 % 13) as f64)
        }
    });
    let params = Matrix::from_fn(n, 1, |i, _| 1.0 + 2.0 * ctx[(i, 0)]);
    let p = LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1),
        2,
        Features::Linear,
    )
    .unwrap();
    let q = p
        .fit_weighted(
            &ctx,
            &params,
            &Vector::from_element(n, 1.0),
            &WeightedMl::default(),
        )
        .unwrap();
    let pred = q.mean(&Vector::from_vec(vec![0.5, 0.5])).unwrap()[0];
    assert!((pred - 2.0).abs() < 1e-3, "prediction {pred}");
    assert!(q.gain().iter().all(|g| g.abs() < 10.0));
}

#[test]
fn regression_eta_does_not_overflow_for_huge_returns() {
    let p = LinearGaussian::from_mean(
        Vector::zeros(2),
        Matrix::identity(2, 2),
        0,
        Features::Constant,
    )
    .unwrap();
    let th: Vec<Vector> = (0..50)
        .map(|i| Vector::from_vec(vec![i as f64 / 50.0, 0.0]))
        .collect();
    let r: Vec<f64> = (0..50).map(|i| 1e300 * (i as f64 / 50.0) - 5e299).collect();
    let s = Samples::from_rows(&vec![Vector::zeros(0); 50], &th, &r).unwrap();
    let mut reps = Reps::new(1.0, None, WeightedMl::default()).unwrap();
    let q = reps.update_linear(&p, &s).unwrap();
    assert!(q.offset().iter().all(|x| x.is_finite()) && q.offset()[0] > 0.5);
    assert!(reps.stats().iter().all(|(_, v)| v.is_finite()));
}

// ------------------------------------------------------------ scripts ----

fn eval(src: &str) -> Result<rhai::Dynamic, modpol::ScriptError> {
    Runtime::new().eval(src)
}

fn eval_err(src: &str) -> String {
    eval(src).expect_err("expected an error").message
}

#[test]
fn script_task_learns_and_matches_the_builtin_shape() {
    let v = eval(
        r#"
        let t = task(#{ context_dim: 1, param_dim: 2,
                        context: || [rand() * 2.0 - 1.0],
                        reward: |s, theta| -((theta[0] - s[0]) ** 2) - (theta[1] - 0.5) ** 2 });
        let p = linear_gaussian(#{ mean: [0, 0], std: 1, context_dim: 1, features: "linear" });
        let run = learn(t, p, reps(#{ epsilon: 0.5 }), #{ iterations: 15, episodes: 60, seed: 3, eval_episodes: 20 });
        let c = run.curve;
        [c.mean[0], c.mean[c.len() - 1], run.stats.len(), run.policy.mean([0.5])[0]]
        "#,
    )
    .unwrap();
    let a = v.into_typed_array::<rhai::Dynamic>().unwrap();
    let first = a[0].as_float().unwrap();
    let last = a[1].as_float().unwrap();
    assert!(last > first && last > -0.01, "{first} -> {last}");
    assert_eq!(a[2].as_int().unwrap(), 15);
    assert!((a[3].as_float().unwrap() - 0.5).abs() < 0.05);
}

#[test]
fn a_script_bounds_the_entropy_loss_of_reps() {
    // Integers are accepted for the bound; each of the three updates of the
    // 20-D sphere would lose ~6 nats unbounded (see the test above).
    let v = eval(
        r#"
        let m = [];
        for i in 0..20 { m.push(0.0); }
        let p = linear_gaussian(#{ mean: m, std: 0.5 });
        let run = learn(sphere(#{ dim: 20 }), p, reps(#{ epsilon: 1, entropy_loss: 1 }),
                        #{ iterations: 3, episodes: 150, seed: 2 });
        [p.entropy(), run.stats[0].entropy, run.stats[2].entropy]
        "#,
    )
    .unwrap();
    let h: Vec<f64> = v.into_typed_array::<f64>().unwrap();
    assert!((h[0] - h[1] - 1.0).abs() < 1e-9, "{h:?}");
    assert!((h[0] - h[2] - 3.0).abs() < 1e-9, "{h:?}");
}

#[test]
fn script_task_is_deterministic_across_thread_counts() {
    let src = r#"
        let t = task(#{ context_dim: 1, param_dim: 1, context: || [randn()],
                        reward: |s, theta| -((theta[0] - 2.0 * s[0]) ** 2) });
        let p = linear_gaussian(#{ mean: [0], std: 1, context_dim: 1 });
        learn(t, p, reps(), #{ iterations: 3, episodes: 16, trials: 2, seed: 1, eval_episodes: 8 }).curve.mean
    "#;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| format!("{:?}", eval(src).unwrap()));
    let b = two.install(|| format!("{:?}", eval(src).unwrap()));
    assert_eq!(a, b);
}

#[test]
fn noisy_script_reward_is_deterministic_across_thread_counts() {
    // rand()/randn() inside a reward closure draw from the episode's own
    // stream, not from a generator shared by the rayon workers.
    let src = r#"
        let t = task(#{ context_dim: 1, param_dim: 1, context: || [randn()],
                        reward: |s, theta| -((theta[0] - 2.0 * s[0]) ** 2) + 0.3 * randn() });
        let p = linear_gaussian(#{ mean: [0], std: 1, context_dim: 1, features: "linear" });
        learn(t, p, reps(), #{ iterations: 4, episodes: 32, trials: 2, seed: 5, eval_episodes: 8 }).curve.mean
    "#;
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let a = pool(1).install(|| format!("{:?}", eval(src).unwrap()));
    let b = pool(2).install(|| format!("{:?}", eval(src).unwrap()));
    let c = pool(2).install(|| format!("{:?}", eval(src).unwrap()));
    assert_eq!(a, b);
    assert_eq!(b, c);
}

#[test]
fn bad_rewards_and_inputs_give_clear_errors() {
    let mk = |reward: &str| {
        format!(
            r#"let t = task(#{{ param_dim: 2, reward: {reward} }});
               learn(t, linear_gaussian(#{{ mean: [0, 0] }}), reps(), #{{ iterations: 2, episodes: 5 }})"#
        )
    };
    let e = eval_err(&mk(r#"|s, theta| "high""#));
    assert!(
        e.contains("returned a string") && e.contains("episode"),
        "{e}"
    );
    let e = eval_err(&mk("|s, theta| 0.0 / 0.0"));
    assert!(e.contains("NaN") && e.contains("episode"), "{e}");
    let e = eval_err(&mk("|s, theta| 1.0 / 0.0"));
    assert!(e.contains("inf") && e.contains("episode"), "{e}");
    // θ of the wrong size.
    let e = eval_err(
        r#"learn(contextual_quadratic(), linear_gaussian(#{ mean: [0, 0], context_dim: 3 }), reps())"#,
    );
    assert!(
        e.contains("dimension 10") && e.contains("dimension 2"),
        "{e}"
    );
    let e = eval_err(r#"sphere(#{ dim: 3 }).reward((), [1, 2])"#);
    assert!(e.contains("θ of dimension 3"), "{e}");
    // ε ≤ 0.
    assert!(eval_err("reps(#{ epsilon: 0 })").contains("epsilon"));
    assert!(eval_err("reps(#{ epsilon: -1.5 })").contains("positive"));
    // Unknown option names the accepted ones.
    assert!(eval_err("reps(#{ eps: 1 })").contains("accepted options are: epsilon"));
    // A negative entropy-loss bound, for every learner that fits by weighted ML.
    for l in ["reps", "rwr", "seq_reps", "hireps", "gpreps", "gp_direct"] {
        let e = eval_err(&format!("{l}(#{{ entropy_loss: -1 }})"));
        assert!(
            e.contains("entropy-loss bound") && e.contains("-1"),
            "{l}: {e}"
        );
    }
    // All-equal returns: defined behaviour, the policy is unchanged.
    let v = eval(
        r#"
        let p = linear_gaussian(#{ mean: [0, 0] });
        let l = reps();
        let q = l.update(p, samples([[1, 2], [3, 4], [5, 6]], [7, 7, 7]));
        let st = l.stats();
        [st.degenerate, q.mean()[0], q.cov().to_array()[0][0]]
        "#,
    )
    .unwrap();
    assert_eq!(format!("{v:?}"), "[1.0, 0.0, 1.0]");
    // A context closure returning the wrong size.
    let e = eval_err(
        r#"let t = task(#{ context_dim: 2, param_dim: 1, context: || [1.0], reward: |s, th| 0.0 });
           evaluate(t, linear_gaussian(#{ mean: [0], context_dim: 2 }))"#,
    );
    assert!(e.contains("context closure returned 1 values"), "{e}");
}

#[test]
fn script_bindings_cover_policies_learners_and_tasks() {
    let v = eval(
        r#"
        let f = features("quadratic");
        let p = linear_gaussian(#{ mean: [1, 2], cov: [[1, 0.5], [0.5, 2]], context_dim: 2, features: f });
        let ok = p.dim() == 2 && p.context_dim() == 2 && f.dim(2) == 5 && p.gain().rows() == 2;
        let t = contextual_quadratic(#{ context_dim: 1, param_dim: 2, seed: 3 });
        let q = linear_gaussian(#{ mean: [0, 0], std: [1, 1], context_dim: 1 });
        let crk = learn(t, q, crkr(#{ bandwidth: 0.3 }), #{ iterations: 3, episodes: 10 }).policy;
        let th = crk.mean([0.2]);
        let cm = learn(sphere(#{ dim: 3 }), linear_gaussian(#{ mean: [0, 0, 0] }), cmaes(#{ sigma: 0.5 }), #{ iterations: 20 });
        let rw = learn(t, q, rwr(), #{ iterations: 3, episodes: 30 });
        let e = evaluate(t, q, #{ episodes: 10, seed: 1 });
        let r = rbf_features([[0.0], [1.0]], 0.5);
        [ok, th.len(), crk.len(), cm.episodes, rw.curve.len(), e < 0.0, r.dim(1), t.optimal_return()]
        "#,
    )
    .unwrap();
    assert_eq!(format!("{v:?}"), "[true, 2, 30, 7, 4, true, 2, 0.0]");
}

#[test]
fn the_benchmark_script_runs_in_reduced_mode() {
    let dir = common::run_script("reps_benchmark.rhai");
    pictures::assert_drawn(&dir.path().join("reps_benchmark_quadratic.png"), None);
    pictures::assert_drawn(&dir.path().join("reps_benchmark_sphere.png"), None);
}

#[test]
fn learn_accepts_the_tasks_of_other_modules() {
    // Robot hockey registers itself with register_task_type: learn() and
    // evaluate() take it like a benchmark (a tiny run; rollouts are physics).
    let v = eval(
        r#"
        let t = hockey_target();
        let p = t.initial_policy(#{ std: 0.02 });
        let run = learn(t, p, reps(), #{ iterations: 1, episodes: 4, eval_episodes: 2, seed: 1 });
        [run.curve.len(), run.curve.x[1], type_of(run.policy)]
        "#,
    )
    .unwrap();
    assert_eq!(format!("{v:?}"), r#"[2, 4.0, "LinearGaussian"]"#);
}

#[test]
fn script_update_loop_keeps_the_learner_state() {
    // A hand-written generation loop: CMA-ES must carry σ and its paths from
    // one update() to the next (generation counts up, the sphere is solved).
    let v = eval(
        r#"
        let t = sphere(#{ dim: 4, seed: 2 });
        let p = linear_gaussian(#{ mean: [0, 0, 0, 0], std: 0.5 });
        let es = cmaes();
        for g in 0..120 {
            let th = [];
            let r = [];
            for i in 0..8 { let x = p.sample(); th.push(x); r.push(t.reward((), x)); }
            p = es.update(p, samples(th, r));
        }
        [es.stats().generation, evaluate(t, p, #{ episodes: 1 }) > -1e-8]
        "#,
    )
    .unwrap();
    assert_eq!(format!("{v:?}"), "[120.0, true]");
}
