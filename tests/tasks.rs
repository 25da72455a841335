//! Acceptance tests of issue 5: the hockey and tetherball worlds (physics), the
//! tasks built on them, their bindings and scripts.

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
    for i in 0..3 {
        assert!(
            (speeds[i] + speeds[5 - i]).abs() < 0.05 * speeds[i].abs(),
            "{speeds:?}"
        );
    }
}

// ------------------------------------------------------------ hockey tasks ----

use modpol::task::hockey::{HockeyOptions, HockeyTarget};
use modpol::task::Task;

#[test]
fn initial_hockey_strike_hits_the_control_puck_towards_the_target() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let theta = task.demo_theta();
    let mut rng = modpol::rng::from_seed(1);
    let out = task.rollout(&s, &theta, &mut rng).unwrap();
    let c = out.path("control_puck").unwrap();
    let last = c.row(c.nrows() - 1);
    eprintln!(
        "start {:?} reward {:.3} terms {:?} notes {:?} control end ({:.2}, {:.2}) steps {}",
        task.rig().control_start(),
        out.reward,
        out.terms,
        out.notes,
        last[1],
        last[2],
        c.nrows()
    );
    assert_eq!(
        out.notes.iter().find(|(n, _)| n == "stick_hit").unwrap().1,
        "yes"
    );
    assert!(out.term("min_distance").unwrap() < 0.3);
}
