//! Tetherball (issue 12): the string winds around the pole (its free length
//! shortens, the ball spins up), strokes from either side wind opposite ways
//! with comparable rewards, nothing passes through ceiling, pole or floor, the
//! string does not stretch; θ's layout comes from the movement sequence.

mod common;
use common::run_script;
use modpol::math::Vector;
use modpol::sim::tetherball::{self, Launch, TetherRun, TetherScene};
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
/// nearly kept while its radius shrinks), both ways round. The ball starts on
/// a conical-pendulum orbit (string at 0.6 rad), the steady state the winding
/// sets out from; a push of the ball resting against the pole is a swing
/// instead (its angular momentum about the axis, m·r·v with r = 0.1 m, is too
/// small to carry it round), so the pushes are tested only for the other
/// properties.
#[test]
fn winding_shortens_the_free_string_and_spins_the_ball_up() {
    let scene = TetherScene {
        duration: 3.0,
        ..Default::default()
    };
    let mut totals = Vec::new();
    for sign in [-1.0, 1.0] {
        let run = tetherball::simulate_launch(&scene, &Launch::conical(&scene, 0.6, sign)).unwrap();
        let windows = [0.0, 1.0, 2.0];
        let free: Vec<f64> = windows
            .iter()
            .map(|a| mean_over(&run, &run.free_length, *a, a + 1.0))
            .collect();
        let speeds: Vec<f64> = windows
            .iter()
            .map(|a| spin(&run, *a, a + 1.0 - 1e-9))
            .collect();
        eprintln!(
            "sign {sign}: free length {free:.3?} m, spin {speeds:.2?} rad/s, wound {:.2} rad",
            run.total_winding()
        );
        for w in free.windows(2) {
            assert!(w[1] < w[0] - 0.05, "free length must shorten: {free:?}");
        }
        for w in speeds.windows(2) {
            assert!(w[1] > w[0] * 1.05, "angular speed must rise: {speeds:?}");
        }
        assert_eq!(run.total_winding().signum(), sign);
        totals.push(run.total_winding());
    }
    // Mirror symmetry of the scene: opposite launches wind by opposite,
    // nearly equal angles (f32 physics: not bit-mirrored).
    assert!(
        (totals[0] + totals[1]).abs() < 0.01 * totals[1].abs(),
        "{totals:?}"
    );
}

/// Left alone, the scene rests: every run from rest starts from the settled
/// state, so nothing moves (the string and ball stay within 0.5 mm over 1 s)
/// and a hit finds the same scene whenever it comes.
#[test]
fn the_resting_scene_is_an_equilibrium() {
    let (_, run) = push(0.0, 1.0);
    let moved = run
        .string
        .iter()
        .flat_map(|pts| pts.iter().zip(&run.string[0]).map(|(p, q)| (p - q).norm()))
        .chain(run.ball.iter().map(|p| (p - run.ball[0]).norm()))
        .fold(0.0, f64::max);
    assert!(moved < 5e-4, "the resting scene moved {moved} m");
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
/// send the ball round opposite ways, each by more than a quarter turn in the
/// window (the demonstration: 1.67 rad; its hit at 3.9 m/s swings the ball
/// round the pole without yet laying string on it, which faster strokes do).
#[test]
fn strokes_from_either_side_wind_opposite_ways() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let s = Vector::zeros(0);
    let a = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    let b = task
        .rollout(&s, &task.mirrored_theta().unwrap(), &mut rng())
        .unwrap();
    eprintln!("demo {:?}\nmirrored {:?}", a.terms, b.terms);
    assert_eq!(direction(&a), "anticlockwise");
    assert_eq!(direction(&b), "clockwise");
    let quarter = std::f64::consts::FRAC_PI_2;
    assert!(a.term("winding").unwrap() > quarter && b.term("winding").unwrap() < -quarter);
}

/// The scene is mirror-symmetric about the x–z plane (pole axis, anchor,
/// resting ball and base lie on it), so `mirror(θ)` — the goals of the joints
/// whose axes lie in the plane negated — is the same stroke from the other
/// side: for the demonstration and perturbed strokes, the ball winds the
/// other way at the same speed. Measured: the six strokes here earn exactly
/// equal rewards; other strokes differed by up to 1.1e-7 relative (the
/// physics solver can meet the contacts in another order), so the test
/// allows 1e-5. Mirroring twice gives θ back exactly.
#[test]
fn mirrored_strokes_wind_the_other_way_at_the_same_speed() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let s = Vector::zeros(0);
    let demo = task.demo_theta();
    assert_eq!(task.mirror(&demo).unwrap(), task.mirrored_theta().unwrap());
    let mut checked = 0;
    for k in 0..6 {
        // Deterministic perturbations of every goal and of the timing.
        let th = Vector::from_fn(demo.len(), |i, _| {
            demo[i] + 0.08 * (((k * 31 + i * 7) as f64) * 0.61).sin()
        });
        let m = task.mirror(&th).unwrap();
        assert_eq!(task.mirror(&m).unwrap(), th);
        let a = task.rollout(&s, &th, &mut rng()).unwrap();
        let b = task.rollout(&s, &m, &mut rng()).unwrap();
        let (da, db) = (direction(&a), direction(&b));
        if da == "none" {
            assert_eq!(db, "none");
            continue;
        }
        checked += 1;
        assert_ne!(da, db, "θ and its mirror image wound the same way");
        let rel = (a.reward - b.reward).abs() / a.reward.abs();
        assert!(
            rel < 1e-5,
            "rewards {} vs {} (relative {rel:e})",
            a.reward,
            b.reward
        );
    }
    assert!(checked >= 4, "only {checked} of 6 strokes hit the ball");
    assert!(task.mirror(&Vector::zeros(3)).is_err());
}

/// Ball and string stay between floor and ceiling and outside the pole (the
/// solver's penetration slop is a few mm), for hard pushes and both strokes.
#[test]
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
        ("mirrored", task.mirrored_theta().unwrap()),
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

/// The string does not stretch: the summed stretch of its links stays under
/// 0.1 % of its length (the issue asks for 2 %; measured 0.04 % at most, on
/// the wrapped conical orbit, and below 0.005 % for the pushes up to 8 m/s
/// and both strokes), whatever the 1 : 110 link-to-ball mass ratio.
#[test]
fn the_string_stretches_less_than_a_thousandth() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let mut worst: f64 = 0.0;
    for v in [3.0, 8.0] {
        worst = worst.max(push(v, 2.0).1.max_stretch);
    }
    for th in [task.demo_theta(), task.mirrored_theta().unwrap()] {
        worst = worst.max(task.strike(&th).unwrap().run.max_stretch);
    }
    let scene = TetherScene {
        duration: 3.0,
        ..Default::default()
    };
    let wound = tetherball::simulate_launch(&scene, &Launch::conical(&scene, 0.6, 1.0)).unwrap();
    worst = worst.max(wound.max_stretch);
    eprintln!("largest stretch {:.4} %", 100.0 * worst);
    assert!(worst < 0.001, "stretch {:.3} %", 100.0 * worst);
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
