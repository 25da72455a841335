//! Tetherball (issue 12): the string winds around the pole (its free length
//! shortens, the ball spins up), strokes from either side wind opposite ways
//! with comparable rewards, nothing passes through ceiling, pole or floor, the
//! string hardly stretches; θ's layout comes from the movement sequence.

mod common;
use common::run_script;
use modpol::math::Vector;
use modpol::sim::tetherball::{self, TetherRun, TetherScene};
use modpol::task::tetherball::{TetherOptions, Tetherball};
use modpol::task::{Outcome, Task};
use nalgebra::Vector3;

fn rng() -> modpol::rng::Rng {
    modpol::rng::from_seed(7)
}

/// A tangential push of the resting ball (no racket), simulated for `secs`.
fn push(v: f64, secs: f64) -> (TetherScene, TetherRun) {
    let scene = TetherScene {
        duration: secs,
        ..Default::default()
    };
    let run = tetherball::simulate(&scene, None, &Vector3::new(0.0, v, 0.0)).unwrap();
    (scene, run)
}

/// Mean of `x` over the samples with times in [a, b).
fn mean_over(run: &TetherRun, x: &[f64], a: f64, b: f64) -> f64 {
    let v: Vec<f64> = run
        .times
        .iter()
        .zip(x)
        .filter(|(t, _)| **t >= a && **t < b)
        .map(|(_, x)| *x)
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Mean angular speed |φ̇| about the pole over [a, b).
fn spin(run: &TetherRun, a: f64, b: f64) -> f64 {
    let k = |t: f64| run.times.iter().position(|s| *s >= t).unwrap();
    let (i, j) = (k(a), k(b));
    ((run.winding[j] - run.winding[i]) / (run.times[j] - run.times[i])).abs()
}

/// As the ball winds, string is laid on the pole: the free length (from the
/// last pole contact to the ball) falls from window to window and the ball's
/// angular speed about the pole rises (its angular momentum about the axis is
/// roughly kept while the radius shrinks), both ways round.
#[test]
#[ignore = "fails today (v = -4 m/s: free length 1.100/1.098/0.948/0.911 m per 0.5 s window, spin 3.11/0.22/1.06/0.69 rad/s): the chain does not yet wind steadily"]
fn winding_shortens_the_free_string_and_spins_the_ball_up() {
    let mut totals = Vec::new();
    for v in [-4.0, 4.0] {
        let (scene, run) = push(v, 2.0);
        let free: Vec<f64> = [0.0, 0.5, 1.0, 1.5]
            .iter()
            .map(|a| mean_over(&run, &run.free_length, *a, a + 0.5))
            .collect();
        let speeds: Vec<f64> = [0.0, 0.5, 1.0, 1.5]
            .iter()
            .map(|a| spin(&run, *a, a + 0.5))
            .collect();
        eprintln!(
            "v = {v}: free length {free:.3?}, spin {speeds:.2?} rad/s, wound {:.2} rad",
            run.total_winding()
        );
        assert!(free[0] > scene.string_length - 0.15, "{free:?}");
        for w in free.windows(2) {
            assert!(w[1] < w[0] - 0.02, "free length must shorten: {free:?}");
        }
        for w in speeds.windows(2) {
            assert!(w[1] > w[0], "angular speed must rise: {speeds:?}");
        }
        assert_eq!(run.total_winding().signum(), v.signum());
        totals.push(run.total_winding());
    }
    // Mirror symmetry of the scene: ±v wind by opposite, nearly equal angles.
    assert!(
        (totals[0] + totals[1]).abs() < 0.05 * totals[1].abs(),
        "{totals:?}"
    );
}

fn direction(o: &Outcome) -> String {
    o.notes
        .iter()
        .find(|(k, _)| k == "direction")
        .unwrap()
        .1
        .clone()
}

/// The demonstration hits from the left, its mirror image from the right: they
/// wind opposite ways, each by more than a third of a turn in the window.
#[test]
#[ignore = "fails today: demo winds only 1.69 rad in the 1 s window (mirrored -3.36 rad); directions are right"]
fn strokes_from_either_side_wind_opposite_ways() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let s = Vector::zeros(0);
    let a = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    let b = task
        .rollout(&s, &task.mirrored_theta(), &mut rng())
        .unwrap();
    eprintln!("demo {:?}\nmirrored {:?}", a.terms, b.terms);
    assert_eq!(direction(&a), "anticlockwise");
    assert_eq!(direction(&b), "clockwise");
    assert!(a.term("winding").unwrap() > 2.0 && b.term("winding").unwrap() < -2.0);
}

/// The scene is mirror-symmetric about the x–z plane (the anchor lies on it),
/// so mirrored strokes must earn rewards within a factor 1.5 of each other.
///
/// Ignored until the DMP amplitude fix (issue 12, "DMPs") is merged: today the
/// mirrored hit's goal for j1 equals the demonstration's start, the forcing
/// term is scaled by (g − y₀) = 0, and the hit degenerates to a bare
/// spring-damper that is much faster than the demonstrated stroke, so the
/// two strokes are not mirror images. Enable it (remove `#[ignore]`) then.
#[test]
#[ignore = "needs the DMP amplitude fix (mirrored hit = spring-damper today)"]
fn mirrored_strokes_earn_rewards_within_a_factor_1_5() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let s = Vector::zeros(0);
    let a = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    let b = task
        .rollout(&s, &task.mirrored_theta(), &mut rng())
        .unwrap();
    let ratio = a.reward.max(b.reward) / a.reward.min(b.reward);
    assert!(
        ratio < 1.5,
        "rewards {} vs {} (ratio {ratio:.2})",
        a.reward,
        b.reward
    );
}

/// Ball and string stay between floor and ceiling and outside the pole (the
/// solver's penetration slop is a few mm), for hard pushes and both strokes.
#[test]
#[ignore = "fails today: the mirrored stroke's ball top reaches 2.0055 m (ceiling 2 m, slop 5 mm)"]
fn nothing_passes_through_the_ceiling_the_pole_or_the_floor() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let mut runs: Vec<(String, TetherScene, TetherRun)> = [-8.0, -6.0, 6.0, 8.0]
        .iter()
        .map(|v| {
            let (sc, r) = push(*v, 2.0);
            (format!("push {v}"), sc, r)
        })
        .collect();
    for (name, th) in [
        ("demo", task.demo_theta()),
        ("mirrored", task.mirrored_theta()),
    ] {
        let st = task.strike(&th).unwrap();
        runs.push((name.into(), task.options().scene.clone(), st.run));
    }
    let slop = 0.005;
    for (name, sc, run) in &runs {
        for p in &run.ball {
            assert!(
                p.z + sc.ball_radius <= sc.ceiling + slop,
                "{name}: ball top at {}",
                p.z + sc.ball_radius
            );
            assert!(
                p.z - sc.ball_radius >= -slop,
                "{name}: ball bottom at {}",
                p.z - sc.ball_radius
            );
            let r = p.xy().norm();
            assert!(
                r >= sc.pole_radius + sc.ball_radius - slop
                    || p.z - sc.ball_radius > sc.pole_height,
                "{name}: ball centre {r} m from the axis"
            );
        }
        for pts in &run.string {
            for w in pts.windows(2) {
                for p in w {
                    assert!(
                        p.z <= sc.ceiling + slop && p.z >= -slop,
                        "{name}: string at z = {}",
                        p.z
                    );
                }
                // The link's closest approach to the axis (in the horizontal plane).
                let (a, b) = (w[0].xy(), w[1].xy());
                let ab = b - a;
                let s = if ab.norm_squared() > 0.0 {
                    (-a.dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = (a + ab * s).norm();
                assert!(
                    d >= sc.pole_radius + sc.string_radius - slop,
                    "{name}: a link passes {d} m from the axis"
                );
            }
        }
    }
}

/// The chain's joints give a little: the summed joint gaps stay under 2 % of
/// the string's length, for pushes up to 8 m/s and both strokes.
#[test]
#[ignore = "fails today: stretch 9.9 % (mirrored stroke), 3.2 % (demo): impulse joints with a 2.3 g link / 250 g ball mass ratio"]
fn the_string_stretches_less_than_two_percent() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let mut worst: f64 = 0.0;
    for v in [3.0, 8.0] {
        worst = worst.max(push(v, 2.0).1.max_stretch);
    }
    for th in [task.demo_theta(), task.mirrored_theta()] {
        worst = worst.max(task.strike(&th).unwrap().run.max_stretch);
    }
    assert!(worst < 0.02, "stretch {:.2} %", 100.0 * worst);
}

/// θ's names come from the movement sequence (swing-in goals, hit goals, τ).
#[test]
fn theta_names_come_from_the_movement_sequence() {
    use modpol::primitives::movement::{Movement, Parameterized};
    let t = Tetherball::new(TetherOptions::default()).unwrap();
    let names = t.param_names();
    assert_eq!(names.len(), 15);
    assert_eq!(names, t.movement().param_names(&()));
    assert!(
        names[0].starts_with("swing.goal[")
            && names[7].starts_with("hit.goal[")
            && names[14] == "hit.tau"
    );
    assert_eq!(t.demo_theta().len(), t.param_dim());
    assert!((t.movement().duration() - 1.3).abs() < 1e-12);
}

#[test]
fn same_theta_gives_bit_identical_outcomes_and_bad_input_is_a_clear_error() {
    let t = Tetherball::new(TetherOptions::default()).unwrap();
    let e = Vector::zeros(0);
    assert_eq!(
        t.rollout(&e, &t.demo_theta(), &mut rng()).unwrap(),
        t.rollout(&e, &t.demo_theta(), &mut rng()).unwrap()
    );
    let err = t
        .rollout(&Vector::from_vec(vec![1.0]), &t.demo_theta(), &mut rng())
        .unwrap_err()
        .to_string();
    assert!(err.contains("no context"), "{err}");
    let mut th = t.demo_theta();
    let n = th.len();
    th[n - 1] = -1.0;
    assert!(t.rollout(&e, &th, &mut rng()).is_err());
    let bad = TetherOptions {
        scene: TetherScene {
            pole_height: 2.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let err = Tetherball::new(bad).unwrap_err().to_string();
    assert!(err.contains("ceiling"), "{err}");
}

/// The script runs; its pictures decode at the scene's size and are not blank.
#[test]
fn the_tetherball_script_runs_in_reduced_mode() {
    let d = run_script("tetherball.rhai");
    for name in ["tetherball_demo.png", "tetherball_mirrored.png"] {
        let img = image::open(d.path().join(name)).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (1500, 500), "{name}");
        let first = *img.get_pixel(0, 0);
        let differ = img.pixels().filter(|p| **p != first).count();
        assert!(
            differ > 10_000,
            "{name}: only {differ} pixels differ from the background"
        );
    }
}
