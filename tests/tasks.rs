//! Acceptance tests of issue 5: the hockey world (physics), the
//! tasks built on it, their bindings and scripts (tetherball: tests/tetherball.rs).

mod common;
use common::run_script;
use modpol::sim::hockey::{simulate, HockeyScene, Stick};
use modpol::sim::physics::{Part, Shape};
use nalgebra::{Isometry3, Vector2, Vector3};

// ------------------------------------------------------------ physics ----

/// A free puck decelerates at μ g, so from speed v it slides v²/(2 μ g).
#[test]
fn struck_puck_stops_within_its_friction_distance() {
    for (mu, v0) in [(0.05, 1.5), (0.1, 2.0), (0.2, 1.0)] {
        let scene = HockeyScene {
            friction: mu,
            ..Default::default()
        };
        let run = simulate(
            &scene,
            &Vector2::new(0.0, 0.0),
            None,
            None,
            &Vector2::new(v0, 0.0),
        )
        .unwrap();
        assert!(run.rested, "μ = {mu}: the puck did not stop");
        let d = run.control_final().norm();
        let expect = v0 * v0 / (2.0 * mu * 9.81);
        // 5 %: the contact solver's friction is exact Coulomb up to the time step.
        assert!(
            (d - expect).abs() < 0.05 * expect,
            "μ = {mu}, v0 = {v0}: slid {d:.3} m, v²/(2μg) = {expect:.3} m"
        );
        // Slowing monotonically: no speed-up along the path.
        let xs: Vec<f64> = run.control.iter().map(|p| p.x).collect();
        let steps: Vec<f64> = xs.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        if let Some(i) = steps.windows(2).position(|s| s[1] > s[0] + 1e-5) {
            panic!(
                "μ = {mu}: speed-up at step {i}: {:?}",
                &steps[i.saturating_sub(2)..(i + 4).min(steps.len())]
            );
        }
    }
}

/// A head-on hit passes the control puck's momentum to the target puck.
#[test]
fn momentum_passes_to_the_target_puck() {
    let scene = HockeyScene::default();
    let m = scene.control_mass;
    let run = simulate(
        &scene,
        &Vector2::new(0.0, 0.0),
        Some(&Vector2::new(0.5, 0.0)),
        None,
        &Vector2::new(2.0, 0.0),
    )
    .unwrap();
    let hit = run.puck_hit.expect("the pucks never touched");
    let k = run.times.iter().position(|&t| t >= hit).unwrap();
    let dt = scene.dt;
    let vel = |path: &[Vector2<f64>], i: usize| (path[i + 1] - path[i]) / dt;
    // Momentum a few steps before and after the contact (friction changes it by μ g Δt per step).
    let before = m * vel(&run.control, k - 3).x;
    let after = m * vel(&run.control, k + 3).x + scene.target_mass * vel(&run.target, k + 3).x;
    let friction_loss = 2.0 * m * scene.friction * 9.81 * 6.0 * dt;
    assert!(
        (before - after).abs() < friction_loss + 0.03 * before,
        "momentum before {before:.4}, after {after:.4}"
    );
    // The target took over most of it (e = 0.6: it gets (1+e)/2 = 80 %).
    let target_share = scene.target_mass * vel(&run.target, k + 3).x / before;
    assert!(
        target_share > 0.6 && target_share < 1.0,
        "share {target_share}"
    );
    assert!(run.target_final().unwrap().x > 0.5 + 0.5);
}

fn blade() -> Stick {
    Stick {
        parts: vec![Part::new(Shape::Cuboid {
            half: Vector3::new(0.005, 0.15, 0.03),
        })
        .friction(0.1)
        .restitution(0.6)],
        tip: Vector3::zeros(),
    }
}

/// A thin blade swept at 8 m/s (8 cm, twice the puck's radius, per step) must hit
/// the puck, not pass through it; a fast puck must not pass through the other.
#[test]
fn nothing_tunnels_at_arm_speeds() {
    let scene = HockeyScene::default();
    for speed in [2.0, 5.0, 8.0] {
        let n = (1.0 / speed / scene.dt) as usize;
        let poses: Vec<Isometry3<f64>> = (0..=n)
            .map(|k| Isometry3::translation(-0.5 + speed * scene.dt * (k + 1) as f64, 0.0, 0.03))
            .collect();
        let s = blade();
        let run = simulate(
            &scene,
            &Vector2::new(0.0, 0.0),
            None,
            Some((&s, &poses)),
            &Vector2::zeros(),
        )
        .unwrap();
        assert!(run.stick_hit.is_some(), "{speed} m/s: no contact recorded");
        // The blade ends at x = 0.5; the puck must be ahead of it, moving at ≥ the blade's speed.
        let k = run
            .times
            .iter()
            .position(|&t| t > run.stick_hit.unwrap() + 0.03)
            .unwrap();
        let v = (run.control[k + 1].x - run.control[k].x) / scene.dt;
        assert!(v > 0.9 * speed, "{speed} m/s: puck speed after the hit {v}");
        assert!(
            run.control_final().x > 0.5,
            "{speed} m/s: puck behind the blade"
        );
    }
    // Puck on puck at 15 m/s (15 cm per step, more than the 8 cm of both radii).
    let run = simulate(
        &scene,
        &Vector2::new(0.0, 0.0),
        Some(&Vector2::new(1.0, 0.0)),
        None,
        &Vector2::new(15.0, 0.0),
    )
    .unwrap();
    assert!(run.puck_hit.is_some());
    assert!(run.target_final().unwrap().x > run.control_final().x);
}

#[test]
fn hockey_physics_is_bit_identical_across_runs() {
    let scene = HockeyScene::default();
    let go = || {
        simulate(
            &scene,
            &Vector2::new(0.0, 0.0),
            Some(&Vector2::new(0.7, 0.05)),
            None,
            &Vector2::new(2.0, 0.1),
        )
        .unwrap()
    };
    assert_eq!(go(), go());
}

// ------------------------------------------------------------ hockey tasks ----

use modpol::math::Vector;
use modpol::task::hockey::{HockeyOptions, HockeySequential, HockeyTarget};
use modpol::task::{SequentialTask, Task};

fn rng() -> modpol::rng::Rng {
    modpol::rng::from_seed(7)
}

/// For the mean context the demonstrated strike hits the control puck, which
/// travels towards b (its path passes within 10 cm of b; heading within 10°)
/// and knocks the target puck away.
#[test]
fn initial_hockey_strike_hits_the_control_puck_towards_the_target() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let out = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    let note = |n: &str| {
        out.notes
            .iter()
            .find(|(k, _)| k == n)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(note("stick_hit"), Some("yes"));
    assert!(out.term("min_distance").unwrap() < 0.1, "{:?}", out.terms);
    assert!(
        out.term("target_displacement").unwrap() > 0.1,
        "{:?}",
        out.terms
    );
    let c = out.path("control_puck").unwrap();
    let start = nalgebra::Vector2::new(c[(0, 1)], c[(0, 2)]);
    let k = (0..c.nrows())
        .find(|&i| (nalgebra::Vector2::new(c[(i, 1)], c[(i, 2)]) - start).norm() > 0.3)
        .expect("the control puck never left");
    let heading = nalgebra::Vector2::new(c[(k, 1)], c[(k, 2)]) - start;
    let to_b = nalgebra::Vector2::new(s[0], s[1]) - start;
    let angle = (heading.dot(&to_b) / heading.norm() / to_b.norm()).acos();
    assert!(angle < 10f64.to_radians(), "heading off by {angle} rad");
    assert_eq!(out.term("clamped_steps"), Some(0.0));
}

/// θ drawn from the initial policy (std 0.05) in random contexts gives finite rewards.
#[test]
fn hockey_rewards_are_finite_for_sampled_theta() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let pol = task.initial_policy(&[0.05]).unwrap();
    let mut r = rng();
    let mut hits = 0;
    for _ in 0..8 {
        let s = task.sample_context(&mut r);
        let th = pol.sample(&s, &mut r).unwrap();
        let o = task.rollout(&s, &th, &mut r).unwrap();
        assert!(o.reward.is_finite() && o.reward <= 0.0, "{}", o.reward);
        hits += o.notes.iter().any(|(k, v)| k == "stick_hit" && v == "yes") as usize;
    }
    assert!(hits >= 6, "only {hits}/8 sampled strikes hit the puck");
}

#[test]
fn hockey_sequential_game_and_its_episodic_face() {
    let task = HockeySequential::new(HockeyOptions::default()).unwrap();
    assert_eq!(task.horizon(), 3);
    assert_eq!(task.step_param_dim(), 7);
    assert_eq!(Task::param_dim(&task), 21);
    let mut r = rng();
    let s = task.initial_context(&mut r);
    let st = task.step(0, &s, &task.demo_step_theta(), &mut r).unwrap();
    // The demonstrated strike aims at the start box's centre: it reaches the target puck.
    assert!(st.reward > -0.5, "step reward {}", st.reward);
    assert!(
        (&st.next_context - &s).norm() > 0.05,
        "the target puck did not move"
    );
    let ep = task.rollout(&s, &task.demo_theta(), &mut r).unwrap();
    let steps: f64 = (1..=3)
        .map(|k| ep.term(&format!("step_reward{k}")).unwrap())
        .sum();
    assert!((ep.reward - steps - ep.term("zone").unwrap()).abs() < 1e-12);
    assert!(ep.path("target_puck3").is_some());
    let pol = task.initial_step_policy(&[0.02]).unwrap();
    let g = task.play(&pol, &mut r).unwrap();
    assert_eq!(g.contexts.len(), 4);
    assert_eq!(g.rewards.len(), 3);
    assert!(g.rewards.iter().all(|x| x.is_finite()));
    assert!([0.0, 1.0, 2.0, 3.0].contains(&g.final_reward));
    let opts = task.rig().options();
    assert_eq!(opts.zone_of(&nalgebra::Vector2::new(2.5, 0.5)), 1);
    assert_eq!(opts.zone_of(&nalgebra::Vector2::new(3.2, 0.3)), 3);
    assert_eq!(opts.zone_of(&nalgebra::Vector2::new(3.2, -0.3)), 0);
}

#[test]
fn same_theta_and_seed_give_bit_identical_outcomes() {
    let h = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = h.mean_context();
    let mut th = h.demo_theta();
    th[0] += 0.01;
    assert_eq!(
        h.rollout(&s, &th, &mut rng()).unwrap(),
        h.rollout(&s, &th, &mut rng()).unwrap()
    );
    let q = HockeySequential::new(HockeyOptions::default()).unwrap();
    let pol = q.initial_step_policy(&[0.05]).unwrap();
    let g1 = q.play(&pol, &mut modpol::rng::from_seed(3)).unwrap();
    let g2 = q.play(&pol, &mut modpol::rng::from_seed(3)).unwrap();
    assert_eq!(g1.outcomes, g2.outcomes);
    assert_eq!(g1.final_reward, g2.final_reward);
}

#[test]
fn bad_input_is_a_clear_error_and_limits_are_clamped_and_reported() {
    let h = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = h.mean_context();
    let mut r = rng();
    let e = h
        .rollout(&s, &Vector::zeros(3), &mut r)
        .unwrap_err()
        .to_string();
    assert!(e.contains("15 entries"), "{e}");
    let mut th = h.demo_theta();
    th[2] = f64::NAN;
    let e = h.rollout(&s, &th, &mut r).unwrap_err().to_string();
    assert!(e.contains("theta[2]"), "{e}");
    let e = h
        .rollout(
            &Vector::from_vec(vec![3.0, 0.7, 0.5]),
            &h.demo_theta(),
            &mut r,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("b_x") && e.contains("outside"), "{e}");
    let e = h
        .rollout(&Vector::zeros(2), &h.demo_theta(), &mut r)
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 entries"), "{e}");
    // a2's goal far beyond its ±2.094 rad limit: clamped and reported.
    let mut th = h.demo_theta();
    th[1] = 3.5;
    let o = h.rollout(&s, &th, &mut r).unwrap();
    assert!(o.term("clamped_steps").unwrap() > 0.0);
    let note = &o.notes.iter().find(|(k, _)| k == "clamped").unwrap().1;
    assert!(note.contains("a2"), "{note}");
    let q = HockeySequential::new(HockeyOptions::default()).unwrap();
    let e = q
        .step(
            0,
            &Vector::from_vec(vec![f64::NAN, 0.0]),
            &q.demo_step_theta(),
            &mut r,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("step context"), "{e}");
    assert!(q
        .step(3, &Vector::zeros(2), &q.demo_step_theta(), &mut r)
        .is_err());
    let bad = HockeyOptions {
        zones: [2.0, 1.0, 3.0],
        ..Default::default()
    };
    assert!(HockeyTarget::new(bad).is_err());
}

// ------------------------------------------------------------ bindings ----

use modpol::Runtime;

#[test]
fn script_bindings_roll_out_render_and_reject_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("h.png");
    let gif = dir.path().join("h.gif");
    let svg = dir.path().join("t.svg");
    let mut rt = Runtime::new();
    let src = format!(
        r#"
        let t = hockey_target(#{{ friction: 0.05 }});
        let s = t.sample_context(#{{ seed: 1 }});
        let o = t.rollout([2, 0.75, 0.5], t.demo_theta());
        t.render(o, "{png}");
        t.animate(o, "{gif}", #{{ frames: 5 }});
        let b = tetherball();
        let ob = b.rollout([], b.mirrored_theta());
        b.render(ob, "{svg}");
        let q = hockey_sequential();
        let g = q.play(q.initial_step_policy(#{{ std: 0.01 }}), #{{ seed: 2 }});
        [t.param_dim(), t.context_dim(), s.len(), o.reward, o.min_distance, ob.direction,
         q.horizon(), g.rewards.len(), t.param_names()[14], b.context_dim()]
    "#,
        png = png.display(),
        gif = gif.display(),
        svg = svg.display()
    );
    let v = rt.eval(&src).unwrap_or_else(|e| panic!("{e}"));
    let a = v.cast::<rhai::Array>();
    assert_eq!(a[0].as_int().unwrap(), 15);
    assert_eq!(a[1].as_int().unwrap(), 3);
    assert_eq!(a[2].as_int().unwrap(), 3);
    assert!(a[3].as_float().unwrap() < 0.0 && a[3].as_float().unwrap() > -0.5);
    assert!(a[4].as_float().unwrap() < 0.1);
    assert_eq!(a[5].clone().into_string().unwrap(), "clockwise");
    assert_eq!(a[6].as_int().unwrap(), 3);
    assert_eq!(a[7].as_int().unwrap(), 3);
    assert_eq!(a[8].clone().into_string().unwrap(), "tau");
    assert_eq!(a[9].as_int().unwrap(), 0);
    for p in [&png, &gif, &svg] {
        assert!(
            std::fs::metadata(p).unwrap().len() > 1000,
            "{}",
            p.display()
        );
    }
    let frames = image::codecs::gif::GifDecoder::new(std::fs::File::open(&gif).unwrap()).unwrap();
    use image::AnimationDecoder;
    assert_eq!(frames.into_frames().count(), 5);
    for (code, want) in [
        ("hockey_target().rollout([2, 0.75, 0.5], [1, 2])", "15 entries"),
        ("hockey_target().rollout([9, 0.75, 0.5], hockey_target().demo_theta())", "outside"),
        ("hockey_target(#{ frction: 0.1 })", "accepted options"),
        ("hockey_target(#{ friction: -1 })", "positive"),
        ("let t = hockey_target(); let th = t.demo_theta(); th[0] = 0.0 / 0.0; t.rollout([2, 0.75, 0.5], th)", "finite"),
        ("tetherball().initial_policy(#{ std: -1 })", "positive"),
        ("hockey_target().render(#{ reward: 1 }, \"x.png\")", "outcome map"),
        ("let q = hockey_sequential(); q.play(q.initial_policy(), #{ seed: 1 })", "per-step policy"),
    ] {
        let e = rt.eval(code).unwrap_err();
        assert!(e.message.contains(want), "{code}: {}", e.message);
        assert!(!e.message.contains("internal error"), "{code}: {}", e.message);
    }
}

// ------------------------------------------------------------- scripts ----

#[test]
fn the_hockey_target_script_runs_in_reduced_mode() {
    let d = run_script("hockey_target.rhai");
    assert!(d.path().join("hockey_target_best.png").exists());
    assert!(d.path().join("hockey_target_sample.png").exists());
}

#[test]
fn the_hockey_sequential_script_runs_in_reduced_mode() {
    let d = run_script("hockey_sequential.rhai");
    assert!(d.path().join("hockey_sequential.png").exists());
}
