//! Sequential REPS in the learning loop: on the linear-quadratic chain, whose
//! optimal sequential policy the Riccati recursion gives, the learned per-step
//! policies approach the optimal gains and return, the value functions
//! approach the optimal ones, each step's KL stays at its bound, and the run
//! is bit-identical at any thread count.

use modpol::experiment::runner::{evaluate, learn, LearnOptions};
use modpol::learn::sequential::SeqReps;
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::downcast;
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::policy::per_step::PerStep;
use modpol::task::lq_chain::LqChain;

fn start(chain: &LqChain) -> PerStep {
    let p = LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1) * 0.25,
        1,
        Features::Linear,
    )
    .unwrap();
    PerStep::repeated(&p, modpol::task::SequentialTask::horizon(chain)).unwrap()
}

fn opts(iterations: usize, episodes: usize) -> LearnOptions {
    LearnOptions {
        iterations,
        episodes: Some(episodes),
        eval_episodes: 200,
        seed: 11,
        ..Default::default()
    }
}

/// The Riccati policy θ_k = −L_k s_k as per-step policies (no exploration).
fn riccati_policy(chain: &LqChain) -> PerStep {
    let steps = chain
        .optimal_gains()
        .iter()
        .map(|l| {
            LinearGaussian::new(
                Vector::zeros(1),
                Matrix::from_element(1, 1, -l),
                Matrix::identity(1, 1) * 1e-12,
                1,
                Features::Linear,
            )
            .unwrap()
        })
        .collect();
    PerStep::new(steps).unwrap()
}

fn learner(epsilon: f64) -> SeqReps {
    // A variance floor of 1e-8 (std 1e-4) keeps exploration from collapsing
    // below the precision at which the dual can still tell samples apart.
    let ml = WeightedMl {
        min_eig: 1e-8,
        ..Default::default()
    };
    SeqReps::new(epsilon, Some(Features::Quadratic), ml).unwrap()
}

/// ρ = 0.5, q = 4, K = 3: P = (0.16, 0.2353, 0.4444, 4), gains L = (0.32,
/// 0.4706, 0.8889), optimal return −P_1/3 = −0.0533. From N(0, 0.25) per
/// step, 30 updates of 150 episodes (ε = 0.3) learn every gain to within
/// 1e-3 of Riccati's (measured: 5e-6) and a greedy return within 1e-4 of the
/// Riccati policy's on the same 2000 contexts; every update's dual converges
/// with each step's KL at ε to 1e-6 (the dual is solved to 1e-9).
#[test]
fn sequential_reps_approaches_the_riccati_optimum_of_the_lq_chain() {
    let chain = LqChain::new(1, 3, 0.5, 4.0).unwrap();
    let p0 = start(&chain);
    let r0 = evaluate(&chain, &p0, 2000, 5).unwrap();
    let run = learn(&chain, &p0, &learner(0.3), &opts(30, 150)).unwrap();
    let pol = downcast::<PerStep>(run.policy()).unwrap();
    let best = evaluate(&chain, &riccati_policy(&chain), 2000, 5).unwrap();
    let r = evaluate(&chain, pol, 2000, 5).unwrap();
    assert!(
        (best - chain.optimal_return()).abs() < 0.003,
        "Monte Carlo of the optimum: {best}"
    );
    assert!(
        r0 < best - 1.0,
        "the start is far from the optimum: {r0} vs {best}"
    );
    assert!(
        (r - best).abs() < 1e-4,
        "greedy return {r} vs the Riccati policy's {best} (start {r0})"
    );
    for (k, l) in chain.optimal_gains().iter().enumerate() {
        let learned = -pol.step(k).unwrap().gain()[(0, 0)];
        assert!(
            (learned - l).abs() < 1e-3,
            "step {k}: gain {learned} vs Riccati {l}"
        );
    }
    for (it, st) in run.stats[0].iter().enumerate() {
        let get = |n: &str| st.iter().find(|(k, _)| k == n).unwrap().1;
        assert_eq!(get("converged"), 1.0, "iteration {it}: {st:?}");
        for k in 1..=3 {
            let kl = get(&format!("kl{k}"));
            assert!((kl - 0.3).abs() < 1e-6, "iteration {it}, step {k}: KL {kl}");
        }
    }
}

/// The value functions V_k(s) = v_kᵀ[s, s²] learned in the last update: their
/// curvature approaches the optimal −P_k (the policy is near-optimal and its
/// exploration small by then).
#[test]
fn the_value_functions_approach_the_optimal_ones() {
    let chain = LqChain::new(1, 3, 0.5, 4.0).unwrap();
    let p0 = start(&chain);
    let mut learner = SeqReps::new(0.5, Some(Features::Quadratic), WeightedMl::default()).unwrap();
    let run = learn(&chain, &p0, &learner, &opts(40, 150)).unwrap();
    // One more update from the learned policy, to read its value functions
    // (the loop's learners are copies).
    let pol = downcast::<PerStep>(run.policy()).unwrap().clone();
    let p = chain.riccati();
    let samples = modpol::experiment::runner::sample_batch(&chain, &pol, 400, 3)
        .unwrap()
        .samples;
    learner.update_per_step(&pol, &samples).unwrap();
    for (k, v) in learner.value_weights().iter().enumerate() {
        let curvature = v[1];
        assert!(
            (curvature + p[k]).abs() < 0.15 * p[k],
            "V_{}: s² coefficient {curvature} vs −P = {}",
            k + 1,
            -p[k]
        );
    }
}

/// Same seed, 1 or 2 threads: bit-identical curves and policies.
#[test]
fn a_sequential_run_is_bit_identical_at_any_thread_count() {
    let chain = LqChain::new(2, 3, 0.5, 4.0).unwrap();
    let p = LinearGaussian::from_mean(
        Vector::zeros(2),
        Matrix::identity(2, 2) * 0.25,
        2,
        Features::Linear,
    )
    .unwrap();
    let p0 = PerStep::repeated(&p, 3).unwrap();
    let learner = SeqReps::new(0.5, None, WeightedMl::default()).unwrap();
    let run_in = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| learn(&chain, &p0, &learner, &opts(5, 40)).unwrap())
    };
    let a = run_in(1);
    let b = run_in(2);
    assert_eq!(a.curve, b.curve);
    assert!(a.policies[0].to_json().unwrap() == b.policies[0].to_json().unwrap());
}

/// Per-step policies on an episodic task, a wrong horizon, and an episodic
/// policy handed to seq_reps are clear errors.
#[test]
fn mismatched_policies_and_tasks_are_clear_errors() {
    let chain = LqChain::new(1, 3, 0.5, 4.0).unwrap();
    let learner = SeqReps::new(0.5, None, WeightedMl::default()).unwrap();
    let p = LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1),
        1,
        Features::Linear,
    )
    .unwrap();
    let two = PerStep::repeated(&p, 2).unwrap();
    let e = learn(&chain, &two, &learner, &opts(1, 10))
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 decision steps") && e.contains("2"), "{e}");
    let stacked = LinearGaussian::from_mean(
        Vector::zeros(3),
        Matrix::identity(3, 3),
        1,
        Features::Linear,
    )
    .unwrap();
    let e = learn(&chain, &stacked, &learner, &opts(1, 10))
        .unwrap_err()
        .to_string();
    assert!(e.contains("per_step"), "{e}");
    let bench = modpol::task::benchmarks::Benchmark::sphere(1, 0, 0.0).unwrap();
    let one = PerStep::repeated(&p, 1).unwrap();
    let e = evaluate(&bench, &one, 5, 0).unwrap_err().to_string();
    assert!(e.contains("episodic"), "{e}");
    assert!(SeqReps::new(0.0, None, WeightedMl::default()).is_err());
}

// ------------------------------------------------------------ scripts ----

fn eval(src: &str) -> Result<rhai::Dynamic, modpol::ScriptError> {
    modpol::Runtime::new().eval(src)
}

/// The LQ chain written as a script's sequential_task learns like the
/// built-in one: the same optimum from the same Riccati numbers, reached by
/// seq_reps from one step policy copied per step; `play` gives K + 1
/// contexts and a total equal to the rewards plus the final reward.
#[test]
fn a_script_sequential_task_is_learned_by_seq_reps() {
    let v = eval(
        r#"
        let t = sequential_task(#{ name: "chain", horizon: 3, context_dim: 1, param_dim: 1,
            initial_context: || [rand() * 2.0 - 1.0],
            step: |k, s, theta| #{ reward: -0.5 * theta[0] * theta[0], next: [s[0] + theta[0]] },
            final_reward: |s| -4.0 * s[0] * s[0] });
        let p = linear_gaussian(#{ mean: [0.0], std: 0.5, context_dim: 1, features: "linear" });
        let g = play(t, p, #{ seed: 1 });
        let check = g.contexts.len() == 4 && (g.total - (g.rewards[0] + g.rewards[1] + g.rewards[2] + g.final_reward)).abs() < 1e-12;
        let run = learn(t, p, seq_reps(#{ epsilon: 0.3, features: "quadratic", min_eig: 1e-8 }),
                        #{ iterations: 25, episodes: 150, seed: 11, eval_episodes: 50 });
        let chain = lq_chain();
        let gains = run.policy.steps().map(|q| -q.gain().get(0, 0));
        let riccati = per_step(chain.optimal_gains().map(|l| linear_gaussian(#{ mean: [0.0], std: 1e-6, context_dim: 1, features: "linear", gain: [[-l]] })));
        [check, evaluate(t, run.policy, #{ episodes: 500, seed: 2 }), evaluate(t, riccati, #{ episodes: 500, seed: 2 }),
         gains, chain.optimal_gains(), evaluate(t, p, #{ episodes: 500, seed: 2 }), run.policy.horizon()]
        "#,
    )
    .unwrap();
    let a = v.into_typed_array::<rhai::Dynamic>().unwrap();
    assert!(a[0].as_bool().unwrap(), "play's shape");
    let learned = a[1].as_float().unwrap();
    let best = a[2].as_float().unwrap();
    let start = a[5].as_float().unwrap();
    // 500 evaluation contexts: the Monte Carlo error of E[s²] is 1.3 %, so
    // compare within 5 % of the optimum (the start is 20× worse).
    assert!(
        (learned - best).abs() < 0.05 * best.abs(),
        "{learned} vs {best} (start {start})"
    );
    assert!(start < 10.0 * best);
    let gains: Vec<f64> = a[3].clone().into_typed_array::<f64>().unwrap();
    let opt: Vec<f64> = a[4].clone().into_typed_array::<f64>().unwrap();
    for (g, o) in gains.iter().zip(&opt) {
        assert!((g - o).abs() < 1e-3, "gains {gains:?} vs Riccati {opt:?}");
    }
    assert_eq!(a[6].as_int().unwrap(), 3);
}

/// Bad sequential tasks and policies are script errors that say what was
/// expected, with the script position.
#[test]
fn bad_sequential_scripts_are_clear_errors() {
    let cases = [
        ("sequential_task(#{ horizon: 3, context_dim: 1, param_dim: 1, step: |k, s, t| #{ reward: 0, next: s } })", "initial_context"),
        ("sequential_task(#{ horizon: 0, context_dim: 1, param_dim: 1, initial_context: || [0.0], step: |k, s, t| 0 })", "at least 1"),
        ("sequential_task(#{ horizon: 2, context_dim: 1, param_dim: 1, initial_context: || [0.0], step: |k, s, t| 0, colour: 1 })", "colour"),
        ("let t = sequential_task(#{ horizon: 2, context_dim: 1, param_dim: 1, initial_context: || [0.0], step: |k, s, t| 5 }); play(t, linear_gaussian(#{ mean: [0.0], context_dim: 1 }))", "#{ reward, next }"),
        ("let t = sequential_task(#{ horizon: 2, context_dim: 1, param_dim: 1, initial_context: || [0.0], step: |k, s, t| #{ reward: 1.0, next: [0.0, 1.0] } }); play(t, linear_gaussian(#{ mean: [0.0], context_dim: 1 }))", "context_dim"),
        ("let t = lq_chain(); learn(t, [linear_gaussian(#{ mean: [0.0], context_dim: 1 })], seq_reps(), #{ iterations: 1 })", "3 decision steps"),
        ("let t = lq_chain(); learn(t, linear_gaussian(#{ mean: [0.0, 0.0, 0.0], context_dim: 1 }), seq_reps(), #{ iterations: 1 })", "per_step"),
        ("play(sphere(#{ dim: 1 }), linear_gaussian(#{ mean: [0.0] }))", "not a sequential task"),
        ("seq_reps(#{ epsilon: -1 })", "epsilon"),
    ];
    for (src, want) in cases {
        let e = eval(src).expect_err(src);
        assert!(e.message.contains(want), "{src}: {}", e.message);
        assert!(e.line.is_some(), "{src}: no position in {e:?}");
    }
}

/// A sequential run checkpoints like an episodic one: three iterations, then
/// the same run asked for six resumes after the third and ends where an
/// uninterrupted six-iteration run ends (curve and per-step policies equal).
#[test]
fn a_sequential_run_resumes_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let chain = LqChain::new(1, 3, 0.5, 4.0).unwrap();
    let p0 = start(&chain);
    let full = learn(&chain, &p0, &learner(0.3), &opts(6, 40)).unwrap();
    let mut o = opts(3, 40);
    o.checkpoint = Some(dir.path().join("seq.json"));
    learn(&chain, &p0, &learner(0.3), &o).unwrap();
    o.iterations = 6;
    let resumed = learn(&chain, &p0, &learner(0.3), &o).unwrap();
    assert_eq!(resumed.resumed_from, Some(3));
    assert_eq!(resumed.curve, full.curve);
    assert_eq!(resumed.policies, full.policies);
}

/// The shared option: one linear-Gaussian over [s, k] with quadratic
/// features (so its gain on s is affine in k) learned by seq_reps from every
/// step's samples. The Riccati gains (0.32, 0.47, 0.89) are not affine in k,
/// so it cannot reach the optimum; it must still come within 0.005 of it
/// (measured: −0.0578 against −0.0541, from −1.35) and not above it, on the
/// same 2000 contexts.
#[test]
fn a_shared_step_policy_learns_the_chain_too() {
    use modpol::policy::per_step::SharedStep;
    let chain = LqChain::new(1, 3, 0.5, 4.0).unwrap();
    let p = LinearGaussian::from_mean(
        Vector::zeros(1),
        Matrix::identity(1, 1) * 0.25,
        2,
        Features::Quadratic,
    )
    .unwrap();
    let p0 = SharedStep::new(p, 3).unwrap();
    let ml = WeightedMl {
        min_eig: 1e-8,
        ..Default::default()
    };
    let l = SeqReps::new(0.3, Some(Features::Quadratic), ml).unwrap();
    let run = learn(&chain, &p0, &l, &opts(30, 150)).unwrap();
    let shared = evaluate(&chain, run.policy(), 2000, 5).unwrap();
    let best = evaluate(&chain, &riccati_policy(&chain), 2000, 5).unwrap();
    let start = evaluate(&chain, &p0, 2000, 5).unwrap();
    assert!(shared <= best + 1e-9, "{shared} vs {best}");
    assert!(
        shared > best - 0.005,
        "shared {shared} vs optimum {best} (start {start})"
    );
}
