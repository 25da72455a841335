//! How a DMP stroke generalises to a new start and goal (issue 12): the
//! Ijspeert formulation maps the demonstration affinely from the rollout's own
//! start (scaled, mirrored for a goal on the other side), the Pastor
//! formulation keeps the stroke for a goal at the start; and the final-velocity
//! DMP ends with the velocity it is asked for, also under temporal scaling.

use modpol::math::{Matrix, Vector};
use modpol::primitives::dmp::{Dmp, DmpFormulation, DmpKind, DmpOptions, DmpParam, RolloutSpec};
use modpol::primitives::trajectory::Trajectory;
use std::f64::consts::PI;

fn min_jerk(s: f64) -> f64 {
    10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
}

/// Tetherball's hit: joint 1 sweeps +0.45 → −0.45 rad in 0.5 s (minimum jerk,
/// 0.01 s samples; peak speed 1.875 · 0.9 / 0.5 = 3.375 rad/s at 0.25 s), and a
/// second DOF reaches with a bump.
fn hit_demo() -> Trajectory {
    let n = 51;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let pos = Matrix::from_fn(n, 2, |i, d| {
        let s = times[i] / 0.5;
        if d == 0 {
            0.45 - 0.9 * min_jerk(s)
        } else {
            0.2 + 0.8 * min_jerk(s) + 0.3 * (PI * s).sin().powi(2) * (2.0 * PI * s).sin()
        }
    });
    Trajectory::new(times, pos).unwrap()
}

fn fit(demo: &Trajectory, kind: DmpKind, formulation: DmpFormulation, basis: usize) -> Dmp {
    Dmp::fit(
        demo,
        &DmpOptions {
            basis,
            kind,
            formulation,
            ..Default::default()
        },
    )
    .unwrap()
}

fn roll(dmp: &Dmp, start: &[f64], goal: &[f64]) -> Trajectory {
    dmp.rollout(&RolloutSpec {
        start: Some(Vector::from_column_slice(start)),
        goal: Some(Vector::from_column_slice(goal)),
        dt: Some(0.002),
        ..Default::default()
    })
    .unwrap()
}

/// (peak |ẏ|, its time) of DOF d.
fn peak_speed(t: &Trajectory, d: usize) -> (f64, f64) {
    let v = t.given_velocities().unwrap();
    (0..t.len())
        .map(|k| (v[(k, d)].abs(), t.times()[k]))
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

#[test]
fn ijspeert_maps_the_demonstration_affinely_from_the_rollouts_own_start() {
    let demo = hit_demo();
    let dmp = fit(&demo, DmpKind::Discrete, DmpFormulation::Ijspeert, 10);
    assert_eq!(dmp.formulation(), DmpFormulation::Ijspeert);
    let (y0, g) = (dmp.start().clone(), dmp.goal().clone());
    let base = roll(&dmp, y0.as_slice(), g.as_slice());
    let (pb, vb) = (base.positions(), base.given_velocities().unwrap());
    // The fitted movement imitates the demonstration's speed profile.
    let (peak, when) = peak_speed(&base, 0);
    assert!(
        (peak - 3.375).abs() < 0.02 && (when - 0.25).abs() < 0.005,
        "{peak} at {when}"
    );
    // Tetherball's mirrored hit: it starts where the mirrored swing-in ended
    // (−0.45, the demonstrated goal) and aims at +0.45 (the demonstrated
    // start). Scaled from the demonstration's start the forcing vanished here
    // and a bare spring peaked at 8.3 rad/s after 0.045 s.
    // (start, goal, k): y(t) = start + k (y_fit(t) − y₀) for every DOF.
    let cases = [
        ([-0.45, 1.0], [0.45, 0.2], -1.0),
        ([0.0, 0.0], [0.45, -0.4], -0.5),
        ([1.0, -2.0], [2.8, -3.6], -2.0),
        ([0.3, 0.7], [-0.6, 1.5], 1.0),
    ];
    for (s, goal, k) in cases {
        let out = roll(&dmp, &s, &goal);
        let (p, v) = (out.positions(), out.given_velocities().unwrap());
        for d in 0..2 {
            // Every case has the same factor in both DOFs.
            assert!(((goal[d] - s[d]) - k * (g[d] - y0[d])).abs() < 1e-12);
            for r in 0..out.len() {
                let want = s[d] + k * (pb[(r, d)] - y0[d]);
                assert!(
                    (p[(r, d)] - want).abs() < 1e-9,
                    "{s:?}→{goal:?} d{d} row {r}"
                );
                assert!((v[(r, d)] - k * vb[(r, d)]).abs() < 1e-8);
            }
        }
        let (pk, at) = peak_speed(&out, 0);
        assert!((pk - k.abs() * peak).abs() < 1e-8 && (at - when).abs() < 1e-12);
    }
    // The price of mirroring: a goal at the start asks for no movement.
    let still = roll(&dmp, &[0.1, 0.5], &[0.1, 0.5]);
    assert!(still.positions().column(0).add_scalar(-0.1).amax() < 1e-12);
}

#[test]
fn pastor_keeps_the_stroke_for_a_goal_at_the_start() {
    let demo = hit_demo();
    let dmp = fit(&demo, DmpKind::Discrete, DmpFormulation::Pastor, 10);
    let (y0, g) = (dmp.start().clone(), dmp.goal().clone());
    let base = roll(&dmp, y0.as_slice(), g.as_slice());
    let (pb, vb) = (base.positions(), base.given_velocities().unwrap());
    let (peak, when) = peak_speed(&base, 0);
    assert!(
        (peak - 3.375).abs() < 0.02 && (when - 0.25).abs() < 0.005,
        "{peak} at {when}"
    );
    // The spring's own transition: the same DMP without its forcing term.
    let zero = Vector::zeros(dmp.param_count(&[DmpParam::Weights]));
    let bare = dmp.with_params(&zero, &[DmpParam::Weights]).unwrap();
    let tr = roll(&bare, y0.as_slice(), g.as_slice());
    let (pt, vt) = (tr.positions(), tr.given_velocities().unwrap());
    // Goal = start: the demonstrated shape less its start-to-goal transition,
    // y(t) − y₀ = (y_fit(t) − y₀) − (y_tr(t) − y₀), and likewise the speeds.
    let s = [0.7, -0.3];
    let out = roll(&dmp, &s, &s);
    let (p, v) = (out.positions(), out.given_velocities().unwrap());
    for d in 0..2 {
        for r in 0..out.len() {
            let want = s[d] + (pb[(r, d)] - y0[d]) - (pt[(r, d)] - y0[d]);
            assert!((p[(r, d)] - want).abs() < 1e-9, "d{d} row {r}");
            assert!((v[(r, d)] - (vb[(r, d)] - vt[(r, d)])).abs() < 1e-8);
        }
    }
    // A real stroke, not a spring at rest: the swing keeps a peak speed of the
    // demonstration's order.
    let (pk, _) = peak_speed(&out, 0);
    assert!(pk > 0.5 * peak, "peak {pk} vs {peak}");
    // Start and goal shifted together: the fitted movement translated.
    let out = roll(&dmp, &[y0[0] + 1.0, y0[1] - 2.0], &[g[0] + 1.0, g[1] - 2.0]);
    let shift = Matrix::from_fn(out.len(), 2, |_, d| if d == 0 { 1.0 } else { -2.0 });
    assert!((out.positions() - pb - shift).amax() < 1e-9);
}

#[test]
fn both_formulations_imitate_the_demonstration() {
    let demo = hit_demo();
    let mut fitted = Vec::new();
    for f in [DmpFormulation::Ijspeert, DmpFormulation::Pastor] {
        let dmp = fit(&demo, DmpKind::Discrete, f, 30);
        let out = dmp.rollout(&RolloutSpec::default()).unwrap();
        let e = (out.positions() - demo.positions()).amax();
        assert!(e < 2e-3, "{f:?}: max error {e}");
        fitted.push(out);
    }
    // A new goal from the demonstration's start is reached either way.
    for f in [DmpFormulation::Ijspeert, DmpFormulation::Pastor] {
        let dmp = fit(&demo, DmpKind::Discrete, f, 30);
        let out = dmp
            .rollout(&RolloutSpec {
                goal: Some(Vector::from_vec(vec![-0.9, 1.4])),
                duration: Some(1.0),
                ..Default::default()
            })
            .unwrap();
        let last = out.positions().row(out.len() - 1).transpose();
        assert!((last - Vector::from_vec(vec![-0.9, 1.4])).amax() < 1e-3);
    }
}

/// The peer library's final-velocity case: [cos πt, −cos πt] over 1 s, 0.01 s
/// samples, 10 bases; its end velocity is 0 (and its end acceleration ±π²).
fn cos_demo() -> Trajectory {
    let n = 101;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let pos = Matrix::from_fn(n, 2, |i, d| {
        let c = (PI * times[i]).cos();
        if d == 0 {
            c
        } else {
            -c
        }
    });
    Trajectory::new(times, pos).unwrap()
}

/// The peer library asks its final-velocity DMP for 0.015 on the one-sided
/// finite difference; with the goal path of Mülling et al. 2013 (the
/// boundary conditions in the attractor, F's target zero at both ends) ten
/// bases give y(T) to 1.1e-4, ẏ(T) to 1.2e-3 and the second-order difference
/// to 2.1e-3 at every τ and ġ here (the linearly moving goal was off by
/// 0.06–0.13 in ẏ(T)), so the bounds are a small multiple of those.
#[test]
fn final_velocity_dmp_ends_with_the_asked_velocity_also_under_tau() {
    for f in [DmpFormulation::Ijspeert, DmpFormulation::Pastor] {
        let dmp = fit(&cos_demo(), DmpKind::FinalVelocity, f, 10);
        // The demonstration's own end velocity (0), not a one-sided
        // difference's −0.049.
        assert!(dmp.goal_vel().amax() < 1e-4, "{:?}", dmp.goal_vel());
        for tau in [0.5, 1.0, 2.0] {
            for gv in [0.0, 1.0, 2.0] {
                let h = 0.01 * tau;
                let out = dmp
                    .rollout(&RolloutSpec {
                        goal_vel: Some(Vector::from_element(2, gv)),
                        tau: Some(tau),
                        dt: Some(h),
                        ..Default::default()
                    })
                    .unwrap();
                let k = out.len() - 1;
                assert!((out.times()[k] - tau).abs() < 1e-12);
                let (p, v) = (out.positions(), out.given_velocities().unwrap());
                for d in 0..2 {
                    let g = dmp.goal()[d];
                    let ctx = format!("{f:?} tau {tau} ġ {gv} d{d}");
                    assert!((p[(k, d)] - g).abs() < 5e-4, "{ctx}: y(T) {}", p[(k, d)]);
                    assert!((v[(k, d)] - gv).abs() < 2.5e-3, "{ctx}: ẏ(T) {}", v[(k, d)]);
                    // From the positions alone: the second-order backward difference.
                    let fd = (3.0 * p[(k, d)] - 4.0 * p[(k - 1, d)] + p[(k - 2, d)]) / (2.0 * h);
                    assert!((fd - gv).abs() < 5e-3, "{ctx}: finite difference {fd}");
                }
            }
        }
    }
}
