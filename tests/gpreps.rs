//! Issue 14, model-based policy search: GPREPS learns the plant benchmark's
//! optimum from far fewer real rollouts than model-free REPS; GP direct runs
//! the same loop; the curve's x counts real rollouts only; a run is
//! bit-identical at any thread count; bad input is a clear error.

mod common;
use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::gpreps::{Gpreps, GprepsOptions, ModelKind};
use modpol::learn::reps::Reps;
use modpol::math::features::Features;
use modpol::math::{Matrix, Vector};
use modpol::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use modpol::task::benchmarks::Benchmark;

/// The plant benchmark the tests learn: 1-D context, 2-D θ, no noise.
fn plant() -> Benchmark {
    Benchmark::contextual_plant(2, 4, 3, 0.0).unwrap()
}

fn start() -> LinearGaussian {
    LinearGaussian::from_mean(
        Vector::zeros(4),
        Matrix::identity(4, 4) * 0.5,
        2,
        Features::Linear,
    )
    .unwrap()
}

fn gpreps_options() -> GprepsOptions {
    GprepsOptions {
        epsilon: 1.0,
        virtual_samples: 300,
        model_rollouts: 5,
        ..GprepsOptions::default()
    }
}

/// The first x at which the curve's mean return reaches `threshold`.
fn interactions_to(x: &[f64], mean: &[f64], threshold: f64) -> Option<f64> {
    x.iter()
        .zip(mean)
        .find(|(_, m)| **m >= threshold)
        .map(|(x, _)| *x)
}

/// The plant benchmark with a 2-D context and 4-D θ, from N(0, 0.5 I): the
/// interactions each learner needs until its mean greedy return (50
/// evaluation contexts, 2 trials) reaches −1e-3 (from −17.9). Measured:
/// GPREPS 30 real rollouts (20, then 1 per update; M = 300, L = 5), REPS
/// (ε = 0.5, 100 episodes per update) 1200: a factor of 40; the test asks
/// for 20. REPS with ε = 1 and 60 episodes stalled at −0.017. GPREPS
/// plateaus near −3e-4: its GPs keep a noise floor of 1e-2 × the targets'
/// std, which bounds how exactly the model's optimum matches the plant's.
#[test]
fn gpreps_reaches_the_plant_optimum_with_far_fewer_real_rollouts_than_reps() {
    let task = plant();
    let p0 = start();
    let gp = Gpreps::new(ModelKind::Stages, gpreps_options()).unwrap();
    let run = learn(
        &task,
        &p0,
        &gp,
        &LearnOptions {
            iterations: 30,
            trials: 2,
            seed: 1,
            eval_episodes: 50,
            ..LearnOptions::default()
        },
    )
    .unwrap();
    let c = &run.curve;
    // x counts real rollouts only: 20 before the first update, 1 after.
    assert_eq!(c.x[0], 0.0);
    assert_eq!(c.x[1], 20.0);
    assert_eq!(c.x[30], 49.0);
    let threshold = -1e-3;
    let gp_at = interactions_to(&c.x, &c.mean, threshold)
        .unwrap_or_else(|| panic!("GPREPS never reached {threshold}: {:?}", c.mean));

    let reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
    let run = learn(
        &task,
        &p0,
        &reps,
        &LearnOptions {
            iterations: 100,
            episodes: Some(100),
            trials: 2,
            seed: 1,
            eval_episodes: 50,
            ..LearnOptions::default()
        },
    )
    .unwrap();
    let c = &run.curve;
    let reps_at = interactions_to(&c.x, &c.mean, threshold).unwrap_or(f64::INFINITY);
    println!("to reach {threshold}: GPREPS {gp_at} real rollouts, REPS {reps_at}");
    assert!(
        reps_at >= 20.0 * gp_at,
        "GPREPS {gp_at}, REPS {reps_at}: expected a factor of 20 or more"
    );
}

/// Common scenarios (`common_noise`): GPREPS still comes close to the
/// plant's optimum (0, from −18) within 30 updates: measured −1.0e-3 at the
/// end with common scenarios, −7.8e-4 with independent draws; asserted that
/// it passes −2e-3. The run is the same at 1 and 2 threads bit for bit, and
/// it is not the run with independent draws (the option is used).
#[test]
fn gpreps_with_common_scenarios_learns_and_is_bit_identical() {
    let task = plant();
    let opts = |common_noise| GprepsOptions {
        common_noise,
        ..gpreps_options()
    };
    let o = LearnOptions {
        iterations: 30,
        trials: 1,
        seed: 1,
        eval_episodes: 50,
        ..LearnOptions::default()
    };
    let run_in = |threads: usize, common: bool| {
        let gp = Gpreps::new(ModelKind::Stages, opts(common)).unwrap();
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| learn(&task, &start(), &gp, &o).unwrap())
    };
    let a = run_in(1, true);
    let b = run_in(2, true);
    assert_eq!(a.curve, b.curve);
    assert_eq!(a.policies, b.policies);
    let independent = run_in(2, false);
    assert_ne!(independent.policies, a.policies);
    let last = |c: &modpol::experiment::curve::Curve| c.mean[c.mean.len() - 1];
    println!(
        "final return: common {} independent {}",
        last(&a.curve),
        last(&independent.curve)
    );
    let c = &a.curve;
    assert!(
        interactions_to(&c.x, &c.mean, -2e-3).is_some(),
        "GPREPS with common scenarios never reached -2e-3: {:?}",
        c.mean
    );
}

fn small_options(iterations: usize) -> LearnOptions {
    LearnOptions {
        iterations,
        trials: 2,
        seed: 4,
        eval_episodes: 10,
        ..LearnOptions::default()
    }
}

fn small_gpreps(kind: ModelKind) -> Gpreps {
    Gpreps::new(
        kind,
        GprepsOptions {
            initial_rollouts: 12,
            rollouts_per_iteration: 2,
            virtual_samples: 60,
            model_rollouts: 3,
            ..GprepsOptions::default()
        },
    )
    .unwrap()
}

/// GP direct runs the same loop (x counts its real rollouts) and improves on
/// the initial policy (slowly: the paper found it fast but poor); the run records how many real rollouts each update
/// had used.
#[test]
fn gp_direct_learns_through_the_same_loop() {
    let task = plant();
    let run = learn(
        &task,
        &start(),
        &small_gpreps(ModelKind::Direct),
        &small_options(6),
    )
    .unwrap();
    assert_eq!(run.curve.x, vec![0.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0]);
    // From 22 real rollouts of a 6-D input ([s, θ]) the return model is
    // rough: measured −15.5 → −10.0; it must gain at least a quarter.
    let last = *run.curve.mean.last().unwrap();
    assert!(
        last > 0.75 * run.curve.mean[0],
        "GP direct: {:?}",
        run.curve.mean
    );
    let used: Vec<f64> = run.stats[0]
        .iter()
        .map(|st| st.iter().find(|(k, _)| k == "real_rollouts").unwrap().1)
        .collect();
    assert_eq!(used, vec![12.0, 14.0, 16.0, 18.0, 20.0, 22.0]);
}

/// Same seed at 1 and 2 threads: the same curve and policies, bit for bit;
/// and a run resumed from its checkpoint (the learner's real data included)
/// ends where an uninterrupted run ends.
#[test]
fn gpreps_runs_are_bit_identical_and_resume_from_checkpoints() {
    let task = plant();
    let learner = small_gpreps(ModelKind::Stages);
    let run_in = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| learn(&task, &start(), &learner, &small_options(4)).unwrap())
    };
    let a = run_in(1);
    let b = run_in(2);
    assert_eq!(a.curve, b.curve);
    assert_eq!(a.policies, b.policies);

    let dir = tempfile::tempdir().unwrap();
    let mut o = small_options(2);
    o.checkpoint = Some(dir.path().join("gpreps.json"));
    learn(&task, &start(), &learner, &o).unwrap();
    o.iterations = 4;
    let resumed = learn(&task, &start(), &learner, &o).unwrap();
    assert_eq!(resumed.resumed_from, Some(2));
    assert_eq!(resumed.curve, a.curve);
    assert_eq!(resumed.policies, a.policies);
}

/// A task without a task model is a clear error for GPREPS (GP direct needs
/// none), and bad options are refused.
#[test]
fn gpreps_without_a_task_model_or_with_bad_options_is_a_clear_error() {
    let task = Benchmark::contextual_quadratic(2, 4, 1, 0.0).unwrap();
    let e = match learn(
        &task,
        &start(),
        &small_gpreps(ModelKind::Stages),
        &small_options(1),
    ) {
        Ok(_) => panic!("gpreps on a task without a model must fail"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("needs a task with a task model"), "{e}");
    learn(
        &task,
        &start(),
        &small_gpreps(ModelKind::Direct),
        &small_options(1),
    )
    .unwrap();
    // `episodes` does not apply to a learner with its own schedule.
    let mut o = small_options(1);
    o.episodes = Some(50);
    let e = match learn(&plant(), &start(), &small_gpreps(ModelKind::Stages), &o) {
        Ok(_) => panic!("gpreps with `episodes` must fail"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("chooses its own numbers of real rollouts per update (12 first, then 2)"),
        "{e}"
    );
    for bad in [
        GprepsOptions {
            virtual_samples: 1,
            ..GprepsOptions::default()
        },
        GprepsOptions {
            initial_rollouts: 0,
            ..GprepsOptions::default()
        },
        GprepsOptions {
            epsilon: -1.0,
            ..GprepsOptions::default()
        },
    ] {
        assert!(Gpreps::new(ModelKind::Stages, bad).is_err());
    }
}

/// The script layer: gpreps and gp_direct learn through `learn`, t.model
/// fits the plant's model from real rollouts and predicts the simulated
/// reward; bad input arrives with its position in the script.
#[test]
fn scripts_learn_with_gpreps_and_query_a_task_model() {
    let mut rt = modpol::Runtime::new();
    let v = rt
        .eval(
            r#"
            let t = contextual_plant(#{ context_dim: 1, param_dim: 2, seed: 3 });
            let p = linear_gaussian(#{ mean: [0.0, 0.0], std: 0.7, context_dim: 1 });
            let run = learn(t, p, gpreps(#{ initial_rollouts: 10, virtual_samples: 50, model_rollouts: 2, common_noise: true }),
                            #{ iterations: 3, trials: 1, seed: 2, eval_episodes: 5 });
            let d = learn(t, p, gp_direct(#{ initial_rollouts: 10, virtual_samples: 50 }),
                          #{ iterations: 2, trials: 1, seed: 2, eval_episodes: 5 });
            // 40 real rollouts on a grid of θ, then the model's prediction at
            // a θ between them against the simulator's reward.
            let ths = []; let ss = [];
            for i in 0..40 { ths.push([(i % 8) * 0.5 - 2.0, (i / 8) * 0.8 - 2.0]); ss.push([0.3]); }
            let m = t.model(#{ contexts: ss, params: ths, seed: 1 });
            let pr = m.predict([0.3], [0.1, -0.3], #{ samples: 50, seed: 1 });
            let sim = t.reward([0.3], [0.1, -0.3]);
            let g = m.gp(m.stages()[0].name);
            // The plant does not declare linear physics; `mean` overrides.
            let ml = t.model(#{ contexts: ss, params: ths, seed: 1, mean: "linear" });
            [run.curve.x, d.curve.x, m.rollouts(), m.stages()[0].points, pr.reward, sim, pr.reward_std,
             g.hyper()[0].lengthscales.len(), m.stages()[0].inputs.len(), g.log_likelihood(),
             m.stages()[0].linear, `${g}`, `${ml.gp("plant")}`]
            "#,
        )
        .unwrap();
    let a: rhai::Array = v.cast();
    let xs = |d: &rhai::Dynamic| -> Vec<f64> {
        d.clone()
            .cast::<rhai::Array>()
            .iter()
            .map(|x| x.as_float().unwrap())
            .collect()
    };
    assert_eq!(xs(&a[0]), vec![0.0, 10.0, 11.0, 12.0]);
    assert_eq!(xs(&a[1]), vec![0.0, 10.0, 11.0]);
    assert_eq!(a[2].as_int().unwrap(), 40);
    assert_eq!(a[3].as_int().unwrap(), 40);
    let (pred, sim, spread) = (
        a[4].as_float().unwrap(),
        a[5].as_float().unwrap(),
        a[6].as_float().unwrap(),
    );
    println!("model {pred} ± {spread}, simulator {sim}");
    // m.gp gives the stage's GP: one length-scale per stage input, fitted
    // by marginal likelihood (40 points ≥ d + 2).
    assert_eq!(a[7].as_int().unwrap(), a[8].as_int().unwrap());
    assert!(a[9].as_float().unwrap().is_finite());
    assert!(!a[10].as_bool().unwrap());
    let shown = |i: usize| a[i].clone().into_string().unwrap();
    assert!(!shown(11).contains("linear mean"), "{}", shown(11));
    assert!(shown(12).ends_with(", linear mean)"), "{}", shown(12));
    assert!(
        (pred - sim).abs() < 0.05 * sim.abs().max(0.1),
        "model {pred}, simulator {sim}"
    );

    for (src, want) in [
        ("gpreps(#{ virtual_samples: 0 })", "virtual_samples must lie in"),
        ("gpreps(#{ virtual: 10 })", "virtual"),
        (
            "gpreps(#{ mean: \"quadratic\" })",
            "gpreps: option `mean` must be one of \"stages\", \"constant\", \"linear\", got \"quadratic\"",
        ),
        (
            "let t = task(#{ param_dim: 2, reward: |s, th| 0.0 }); t.model(#{ params: [[0.0, 0.0]] })",
            "has no task model",
        ),
        (
            "contextual_plant(#{ context_dim: 1, param_dim: 2 }).model(#{ params: [[0.0, 0.0]], contexts: [] })",
            "contexts for 1",
        ),
        (
            "let t = contextual_plant(#{ context_dim: 1, param_dim: 2 }); t.model(#{ params: [[0.0, 0.0]], contexts: [[0.0]] }).gp(\"slide\")",
            "the model has no stage `slide`; its stages are plant",
        ),
        (
            "learn(contextual_quadratic(), linear_gaussian(#{ mean: zeros(10), context_dim: 3 }), gpreps(), #{ iterations: 1 })",
            "needs a task with a task model",
        ),
    ] {
        let e = modpol::Runtime::new()
            .eval(&format!("\n{src}"))
            .expect_err(src);
        assert!(e.message.contains(want), "{src}: {}", e.message);
        assert_eq!(e.line, Some(2), "{src}: the error has the script's position");
    }
}

/// The README's GPREPS example runs and prints the real-rollout axis it
/// promises.
#[test]
fn the_readme_gpreps_example_runs() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let at = readme
        .find("**Model-based policy search (GPREPS).**")
        .expect("the README has a GPREPS section");
    let start = at + readme[at..].find("```rhai\n").unwrap() + "```rhai\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let src = readme[start..end].replace("print(run.curve.x);", "run.curve.x");
    let x: Vec<f64> = modpol::Runtime::new()
        .eval(&src)
        .unwrap_or_else(|e| panic!("the README's GPREPS example fails: {e}"))
        .cast::<rhai::Array>()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    let want: Vec<f64> = std::iter::once(0.0)
        .chain((20..30).map(f64::from))
        .collect();
    assert_eq!(x, want);
}

/// Issue 14's Fig. 2 script: REPS adapts a 10-basis DMP's weights to a 1-D
/// context; the learned policy's mean movements pass their via-points
/// (measured in the reduced mode: 1.9e-3 at worst over 11 contexts; the test
/// allows 1e-2) and are drawn coloured by the context: the colour bar runs
/// from viridis(0) to viridis(1), and the movements of both end contexts
/// are in the picture in those colours.
#[test]
fn dmp_context_adaptation_draws_movements_coloured_by_context() {
    let run = common::run_script("dmp_context_adaptation.rhai");
    let miss: f64 = run
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("largest via-point miss over 11 contexts: "))
        .expect("the script prints its largest miss")
        .trim()
        .parse()
        .unwrap();
    assert!(miss < 1e-2, "largest via-point miss {miss}");
    let img = image::open(run.out.path().join("dmp_context_adaptation.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(img.dimensions(), (900, 310));
    let near = |p: &image::Rgb<u8>, c: [u8; 3]| p.0.iter().zip(c).all(|(a, b)| a.abs_diff(b) <= 12);
    let (dark, yellow) = ([68u8, 1, 84], [253u8, 231, 37]);
    // The bar: 225..675 px across, at 10..28 px from the top.
    assert!(
        near(img.get_pixel(227, 19), dark),
        "{:?}",
        img.get_pixel(227, 19)
    );
    assert!(
        near(img.get_pixel(672, 19), yellow),
        "{:?}",
        img.get_pixel(672, 19)
    );
    let count = |c: [u8; 3]| {
        img.enumerate_pixels()
            .filter(|(_, y, p)| *y > 50 && near(p, c))
            .count()
    };
    let (n_dark, n_yellow) = (count(dark), count(yellow));
    assert!(
        n_dark > 300 && n_yellow > 300,
        "end-context lines: {n_dark} and {n_yellow} pixels"
    );
}

/// The hockey comparison script runs in its reduced mode: four learners on
/// one curve picture (decoded: not blank), each reporting its real
/// interactions (GPREPS and GP direct: 10 initial + 1 per update), the task
/// model's check against the simulator, and the scenes.
#[test]
fn hockey_target_gpreps_script_runs_in_reduced_mode() {
    let run = common::run_script("hockey_target_gpreps.rhai");
    for (name, interactions) in [
        ("GPREPS", "11"),
        ("GP direct", "11"),
        ("REPS", "10"),
        ("CrKR", "10"),
    ] {
        let line = run
            .stdout
            .lines()
            .find(|l| l.starts_with(&format!("{name}: ")))
            .unwrap_or_else(|| panic!("no line for {name}:\n{}", run.stdout));
        assert!(
            line.starts_with(&format!("{name}: {interactions} real interactions")),
            "{line}"
        );
    }
    assert!(
        run.stdout.contains("task model from 20 rollouts"),
        "{}",
        run.stdout
    );
    for f in ["hockey_target_gpreps_curves.png", "hockey_target_model.png"] {
        let img = image::open(run.out.path().join(f)).unwrap().to_rgb8();
        let (w, h) = img.dimensions();
        assert!(w >= 400 && h >= 300, "{f}: {w}×{h}");
        let inked = img
            .pixels()
            .filter(|p| p.0.iter().any(|&c| c < 200))
            .count();
        assert!(
            inked as f64 > 0.01 * (w * h) as f64,
            "{f} is nearly blank ({inked} dark pixels)"
        );
    }
    assert_eq!(
        std::fs::read_dir(run.out.path())
            .unwrap()
            .filter(|e| e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("hockey_target_gpreps_b"))
            .count(),
        2
    );
}
