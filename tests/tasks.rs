//! Acceptance tests of issue 5: the tetherball world (physics), the task built
//! on it, the task bindings (hockey and tetherball) and the tetherball script.
//! Hockey's own tests are in tests/hockey.rs.

mod common;
use common::run_script;
use nalgebra::Vector3;

// ---------------------------------------------------------- tetherball ----

use modpol::sim::tetherball::{self, TetherScene};

/// Pushed tangentially, the ball winds around the pole (more than a full turn in
/// 3 s) in the push's direction, and the string (a chain of links) never stretches.
#[test]
fn tetherball_ball_winds_around_the_pole_both_ways() {
    let scene = TetherScene::default();
    let mut speeds = Vec::new();
    for v in [-8.0, -5.0, -3.0, 3.0, 5.0, 8.0] {
        let run = tetherball::simulate(&scene, None, &Vector3::new(0.0, v, 0.0)).unwrap();
        let anchor = scene.anchor();
        let max_len = run
            .ball
            .iter()
            .map(|p| (p - anchor).norm())
            .fold(0.0, f64::max);
        let r_end = run.ball.last().unwrap().xy().norm();
        eprintln!(
            "v = {v}: winding {:.2} rad, speed {:.2} rad/s, max len {:.3}, r_end {:.3}, min z {:.3}",
            run.total_winding(),
            run.winding_speed(),
            max_len,
            r_end,
            run.ball.iter().map(|p| p.z).fold(9.0, f64::min)
        );
        assert!(max_len < scene.string_length + scene.ball_radius + 0.02);
        assert_eq!(run.total_winding().signum(), v.signum());
        assert!(run.total_winding().abs() > 2.0 * std::f64::consts::PI);
        speeds.push(run.winding_speed());
    }
    // Mirror symmetry of the scene about the x-z plane: ±v wind at opposite, equal rates.
    for (a, b) in speeds.iter().zip(speeds.iter().rev()).take(3) {
        assert!((a + b).abs() < 0.05 * a.abs(), "{speeds:?}");
    }
}

// ------------------------------------------------------------ tasks ----

use modpol::math::Vector;
use modpol::task::tetherball::{TetherOptions, Tetherball};
use modpol::task::Task;

fn rng() -> modpol::rng::Rng {
    modpol::rng::from_seed(7)
}

/// The demonstration hits from one side and its hand-set mirror image from
/// the other: the ball winds both ways; the reward is the winding speed, so
/// the faster wind of several θ earns the higher reward.
#[test]
fn tetherball_winds_both_ways_and_rewards_speed() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let s = Vector::zeros(0);
    let a = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    let b = task
        .rollout(&s, &task.mirrored_theta(), &mut rng())
        .unwrap();
    let dir = |o: &modpol::task::Outcome| {
        o.notes
            .iter()
            .find(|(k, _)| k == "direction")
            .unwrap()
            .1
            .clone()
    };
    assert_eq!(dir(&a), "anticlockwise");
    assert_eq!(dir(&b), "clockwise");
    assert!(a.term("winding").unwrap() > std::f64::consts::PI);
    assert!(b.term("winding").unwrap() < -std::f64::consts::PI);
    let mut slow = task.demo_theta();
    let n = slow.len();
    slow[n - 1] = 1.6; // a slower hit
    let c = task.rollout(&s, &slow, &mut rng()).unwrap();
    let mut all = [a, b, c];
    all.sort_by(|x, y| x.reward.partial_cmp(&y.reward).unwrap());
    for w in all.windows(2) {
        let (s0, s1) = (
            w[0].term("winding_speed").unwrap().abs(),
            w[1].term("winding_speed").unwrap().abs(),
        );
        assert!(
            s0 < s1,
            "reward order disagrees with winding speed: {s0} vs {s1}"
        );
    }
    assert!(all.iter().all(|o| o.reward > 0.5));
}

#[test]
fn same_theta_and_seed_give_bit_identical_outcomes() {
    // Hockey's determinism is tested in tests/hockey.rs.
    let t = Tetherball::new(TetherOptions::default()).unwrap();
    let e = Vector::zeros(0);
    assert_eq!(
        t.rollout(&e, &t.demo_theta(), &mut rng()).unwrap(),
        t.rollout(&e, &t.demo_theta(), &mut rng()).unwrap()
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    // Hockey's bad input is tested in tests/hockey.rs.
    let mut r = rng();
    let t = Tetherball::new(TetherOptions::default()).unwrap();
    let e = t
        .rollout(&Vector::from_vec(vec![1.0]), &t.demo_theta(), &mut r)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no context"), "{e}");
    let mut th = t.demo_theta();
    let n = th.len();
    th[n - 1] = -1.0;
    assert!(t.rollout(&Vector::zeros(0), &th, &mut r).is_err());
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
fn the_tetherball_script_runs_in_reduced_mode() {
    let d = run_script("tetherball.rhai");
    assert!(d.path().join("tetherball_demo.png").exists());
    assert!(d.path().join("tetherball_mirrored.png").exists());
}
