//! Issue 11's acceptance test for embedding: a program outside the crate adds
//! its own policy kind and learner (and a task) with nothing but the public
//! API, learns the contextual benchmark with `learn`, checkpoints, resumes bit
//! for bit, and saves and loads the policy — from Rust and from a script.

#[path = "../examples/embed_learner/ext.rs"]
mod ext;

use ext::{DiagGaussian, DiagRwr};
use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::policy_kinds;
use modpol::math::Vector;
use modpol::policy::{downcast, TaggedPolicy};
use modpol::task::benchmarks::Benchmark;
use modpol::task::Task;
use modpol::Runtime;

fn options(iterations: usize, checkpoint: Option<std::path::PathBuf>) -> LearnOptions {
    LearnOptions {
        iterations,
        episodes: Some(60),
        trials: 2,
        seed: 5,
        eval_episodes: 30,
        checkpoint,
        kinds: policy_kinds().with::<DiagGaussian>("diag_gaussian"),
        ..Default::default()
    }
}

fn start(task: &Benchmark) -> DiagGaussian {
    DiagGaussian::new(
        Vector::zeros(task.param_dim()),
        task.context_dim(),
        Vector::from_element(task.param_dim(), 0.7),
    )
    .unwrap()
}

#[test]
fn a_host_policy_and_learner_learn_the_contextual_benchmark() {
    let task = Benchmark::contextual_quadratic(2, 4, 3, 0.0).unwrap();
    let learner = DiagRwr::new(0.5, 1e-3).unwrap();
    let run = learn(&task, &start(&task), &learner, &options(25, None)).unwrap();
    let (first, last) = (run.curve.mean[0], *run.curve.mean.last().unwrap());
    // The optimum is 0: the host's learner closes at least 90 % of the gap.
    assert!(last > first && -last < 0.1 * -first, "{first} → {last}");
    // The loop handed back the host's own kind, which the host can downcast.
    let p = downcast::<DiagGaussian>(run.policy()).expect("a DiagGaussian");
    assert_eq!(p.gain.shape(), (4, 2));
    assert_eq!(run.history[0].len(), 25);
}

#[test]
fn a_resumed_run_of_a_host_learner_is_bit_identical() {
    let task = Benchmark::contextual_quadratic(2, 4, 3, 0.0).unwrap();
    let learner = DiagRwr::new(0.5, 1e-3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cp = dir.path().join("run.json");
    let whole = learn(&task, &start(&task), &learner, &options(6, None)).unwrap();
    // Three iterations, then stop; then the same call with six resumes at 3.
    learn(
        &task,
        &start(&task),
        &learner,
        &options(3, Some(cp.clone())),
    )
    .unwrap();
    let resumed = learn(&task, &start(&task), &learner, &options(6, Some(cp))).unwrap();
    assert_eq!(resumed.resumed_from, Some(3));
    assert_eq!(resumed.curve, whole.curve);
    assert_eq!(resumed.history, whole.history);
    for (a, b) in resumed.policies.iter().zip(&whole.policies) {
        assert_eq!(
            TaggedPolicy::of(a.as_ref()).unwrap(),
            TaggedPolicy::of(b.as_ref()).unwrap()
        );
    }
}

#[test]
fn a_host_policy_saves_and_loads_through_its_kind() {
    let task = Benchmark::contextual_quadratic(2, 4, 3, 0.0).unwrap();
    let p = start(&task);
    let tagged = TaggedPolicy::of(&p).unwrap();
    assert_eq!(tagged.kind, "diag_gaussian");
    let text = serde_json::to_string(&tagged).unwrap();
    let back: TaggedPolicy = serde_json::from_str(&text).unwrap();
    let kinds = policy_kinds().with::<DiagGaussian>("diag_gaussian");
    let q = kinds.decode(&back).unwrap();
    assert_eq!(downcast::<DiagGaussian>(q.as_ref()), Some(&p));
    // Without the registration the kind is refused by name.
    let e = policy_kinds().decode(&back).unwrap_err().to_string();
    assert!(e.contains("unknown policy kind \"diag_gaussian\""), "{e}");
}

/// The runtime of a host: modpol's domains plus the three kinds of ext.rs.
fn host_runtime() -> Runtime {
    let mut rt = Runtime::new();
    rt.extend(ext::register);
    rt
}

#[test]
fn a_script_learns_with_the_host_kinds_and_saves_the_policy() {
    let dir = tempfile::tempdir().unwrap();
    let mut rt = host_runtime();
    rt.scope_mut().push("DIR", dir.path().display().to_string());
    let out = rt
        .eval(
            r#"
            let t = throw_task();
            let p = diag_gaussian([4.0, 0.6], 1, [0.5, 0.1]);
            let run = learn(t, p, diag_rwr(#{ beta: 0.5 }),
                            #{ iterations: 20, episodes: 60, seed: 3, checkpoint: DIR + "/cp.json" });
            save(run.policy, DIR + "/p.json");
            let q = load(DIR + "/p.json");
            [run.curve.mean[0], run.curve.mean[20], evaluate(t, q, #{ seed: 1 }),
             evaluate(t, run.policy, #{ seed: 1 }), q.kind(), run.history[19].terms.miss]
        "#,
        )
        .unwrap()
        .into_array()
        .unwrap();
    let first = out[0].as_float().unwrap();
    let last = out[1].as_float().unwrap();
    assert!(last > first, "{first} → {last}");
    // The loaded policy is the saved one: the same evaluation, bit for bit.
    assert_eq!(out[2].as_float().unwrap(), out[3].as_float().unwrap());
    assert_eq!(out[4].clone().into_string().unwrap(), "diag_gaussian");
    // The mean miss of the last iteration's throws is small.
    assert!(out[5].as_float().unwrap() < 0.5, "{}", out[5]);
}

#[test]
fn a_host_learner_refuses_a_policy_of_another_kind() {
    let mut rt = host_runtime();
    let e = rt
        .eval(
            "learn(throw_task(), linear_gaussian(#{ mean: [4.0, 0.6], context_dim: 1 }), diag_rwr(#{}), #{ iterations: 1 })",
        )
        .unwrap_err();
    assert!(
        e.message
            .contains("diag_rwr updates diag_gaussian policies, got a linear_gaussian policy"),
        "{}",
        e.message
    );
}
