//! Movements as one abstraction (issue 11, item 5): a DMP started from a
//! moving state, a `Sequence` of DMPs continuous in position and velocity at
//! the joint, and θ round trips and names over DMPs, ProMPs and sequences.

use modpol::math::gaussian::Gaussian;
use modpol::math::{Matrix, Vector};
use modpol::primitives::basis::BasisSet;
use modpol::primitives::dmp::{Dmp, DmpKind, DmpOptions, DmpParam};
use modpol::primitives::movement::{
    Movement, Parameterized, Part, Selected, Sequence, State, TimeGrid,
};
use modpol::primitives::promp::ProMp;
use modpol::primitives::trajectory::Trajectory;
use std::sync::Arc;

/// A demonstration over [0, 1] s sampled every 0.01 s.
fn demo(f: impl Fn(f64, usize) -> f64, dof: usize) -> Trajectory {
    let times: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
    let q = Matrix::from_fn(times.len(), dof, |i, j| f(times[i], j));
    Trajectory::new(times, q).unwrap()
}

fn fit(kind: DmpKind, f: impl Fn(f64, usize) -> f64, dof: usize) -> Dmp {
    let o = DmpOptions {
        kind,
        ..Default::default()
    };
    Dmp::fit(&demo(f, dof), &o).unwrap()
}

/// The same DMP without forcing term: weights set to 0 through θ.
fn unforced(d: &Dmp) -> Dmp {
    let sel = vec![DmpParam::Weights];
    let n = d.param_count(&sel);
    Parameterized::with_params(d, &Vector::zeros(n), &sel).unwrap()
}

/// The critically damped spring e'' = −ω² e − 2ω e' (α = 25, β = α/4, τₑ = 1 s:
/// ω = α/2τₑ = 12.5/s) from e(0) = e0, e'(0) = v0: (e, e') at t.
fn spring(e0: f64, v0: f64, t: f64) -> (f64, f64) {
    let w = 12.5;
    let x = (-w * t).exp();
    (
        (e0 + (v0 + w * e0) * t) * x,
        (v0 - w * (v0 + w * e0) * t) * x,
    )
}

/// Without forcing term a discrete DMP is the spring above about its goal; a
/// start velocity must enter exactly (the rollout integrates exactly, so the
/// tolerance is rounding over 100 steps).
#[test]
fn a_dmp_started_moving_follows_the_exact_spring_damper() {
    let d = unforced(&fit(DmpKind::Discrete, |t, j| t * t * (j + 1) as f64, 2));
    let g = d.goal().clone();
    let start = State {
        position: Vector::from_vec(vec![0.3, -0.2]),
        velocity: Vector::from_vec(vec![2.0, -1.5]),
    };
    let tr = Movement::rollout(&d, &start, &TimeGrid::step(0.01)).unwrap();
    assert_eq!(tr.len(), 101);
    let v = tr.velocities();
    let mut worst: f64 = 0.0;
    for (k, &t) in tr.times().iter().enumerate() {
        for j in 0..2 {
            let (e, de) = spring(start.position[j] - g[j], start.velocity[j], t);
            worst = worst
                .max((tr.positions()[(k, j)] - g[j] - e).abs())
                .max((v[(k, j)] - de).abs());
        }
    }
    assert!(
        worst < 1e-12,
        "largest deviation from the exact spring: {worst:e}"
    );
}

/// Part 1 ends moving (a final-velocity DMP reaching ġ ≈ [2 cos 2, 2]), part 2
/// is an unforced discrete DMP: after the joint the sequence is exactly the
/// spring started from the joint's position and velocity, and the first step
/// after the joint moves at the joint's velocity (a restart at rest would not).
#[test]
fn a_sequence_is_continuous_in_position_and_velocity_at_the_joint() {
    let f = |t: f64, j: usize| if j == 0 { (2.0 * t).sin() } else { t * t };
    let a = fit(DmpKind::FinalVelocity, f, 2);
    let b = unforced(&fit(DmpKind::Discrete, |t, j| 1.0 + t * j as f64, 2));
    let seq = Sequence::new(vec![
        Selected::new(a.clone(), vec![DmpParam::Goal]).named("a"),
        Selected::new(b.clone(), vec![DmpParam::Goal]).named("b"),
    ])
    .unwrap();
    let h = 0.002;
    let start = State::rest(a.start().clone());
    let tr = seq.rollout(&start, &TimeGrid::step(h)).unwrap();
    let k = 500; // the joint: part 1 spans 1 s = 500 steps
    assert_eq!(tr.len(), 1001);
    assert!((tr.times()[k] - 1.0).abs() < 1e-12 && (tr.times()[1000] - 2.0).abs() < 1e-12);
    let part1 = Movement::rollout(&a, &start, &TimeGrid::step(h)).unwrap();
    let (p, v) = (tr.positions(), tr.velocities());
    assert_eq!(p.rows(0, k + 1), part1.positions().rows(0, k + 1));
    let vk = v.row(k).transpose();
    assert!(vk.norm() > 1.5, "part 1 should end moving, v = {vk}");
    let g = b.goal();
    let mut worst: f64 = 0.0;
    for i in k..=1000 {
        let t = tr.times()[i] - tr.times()[k];
        for j in 0..2 {
            let (e, de) = spring(p[(k, j)] - g[j], vk[j], t);
            worst = worst
                .max((p[(i, j)] - g[j] - e).abs())
                .max((v[(i, j)] - de).abs());
        }
    }
    assert!(
        worst < 1e-12,
        "part 2 deviates from the spring from the joint state by {worst:e}"
    );
    // Mean value theorem over the first step: |Δy/h − v_k| ≤ h·max|ÿ| (ÿ ≤ 200 here).
    for j in 0..2 {
        let slope = (p[(k + 1, j)] - p[(k, j)]) / h;
        assert!(
            (slope - vk[j]).abs() < h * 200.0,
            "DOF {j}: {slope} vs {}",
            vk[j]
        );
    }
}

#[test]
fn sequence_theta_round_trips_and_its_names_are_unique_and_in_order() {
    let a = fit(DmpKind::Discrete, |t, j| t * (j + 1) as f64, 2);
    let b = fit(DmpKind::FinalVelocity, |t, j| t * t - j as f64, 2);
    let seq = Sequence::new(vec![
        Selected::new(a, vec![DmpParam::Goal]).named("swing"),
        Selected::new(b, vec![DmpParam::Tau, DmpParam::Goal, DmpParam::GoalVel]).named("hit"),
    ])
    .unwrap()
    .with_dof_names(vec!["j1".into(), "j2".into()])
    .unwrap();
    let names = seq.param_names(&());
    let want = [
        "swing.goal[j1]",
        "swing.goal[j2]",
        "hit.goal[j1]",
        "hit.goal[j2]",
        "hit.goal_vel[j1]",
        "hit.goal_vel[j2]",
        "hit.tau",
    ];
    assert_eq!(names, want);
    let th = seq.params(&());
    assert_eq!(th.len(), names.len());
    let same = seq.with_params(&th, &()).unwrap();
    assert_eq!(same.params(&()), th);
    let grid = TimeGrid::step(0.01);
    let s0 = State::rest(Vector::zeros(2));
    assert_eq!(
        same.rollout(&s0, &grid).unwrap(),
        seq.rollout(&s0, &grid).unwrap()
    );
    // A changed entry lands in its part: hit.tau = 2 doubles the hit's duration.
    let mut th2 = th.clone();
    th2[6] = 2.0;
    let slow = seq.with_params(&th2, &()).unwrap();
    assert!((slow.duration() - 3.0).abs() < 1e-12, "{}", slow.duration());
    assert_eq!(slow.params(&()), th2);
    let err = seq
        .with_params(&Vector::zeros(6), &())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("7 entries") && err.contains("swing: 2, hit: 5"),
        "{err}"
    );
    // A sequence nests as a part; duplicate part names are refused.
    let outer = Sequence::new(vec![("s".into(), Arc::new(seq.clone()) as Arc<dyn Part>)]).unwrap();
    assert_eq!(outer.param_names(&())[6], "s.hit.tau");
    assert!(Sequence::new(vec![
        ("x".into(), Arc::new(seq.clone()) as Arc<dyn Part>),
        ("x".into(), Arc::new(seq) as Arc<dyn Part>),
    ])
    .is_err());
}

/// A ProMP's θ is the mean weights of the selected DOFs; its rollout is the mean.
#[test]
fn promp_mean_weights_round_trip_and_its_rollout_is_the_mean() {
    let basis = BasisSet::gaussian(5, None).unwrap();
    let mean = Vector::from_fn(10, |i, _| (i as f64 * 0.7).sin());
    let cov = Matrix::from_fn(10, 10, |i, j| if i == j { 0.1 } else { 0.01 });
    let p = ProMp::new(
        basis,
        2,
        1.5,
        Gaussian::new(mean.clone(), cov).unwrap(),
        Vector::from_vec(vec![1e-4, 1e-4]),
    )
    .unwrap();
    let sel = vec![1];
    let names = p.param_names(&sel);
    assert_eq!(names.len(), 5);
    assert_eq!(names[0], "mean_w[1][0]");
    let th = p.params(&sel);
    assert_eq!(th, mean.rows(5, 5).into_owned());
    assert_eq!(p.with_params(&th, &sel).unwrap(), p);
    let q = p.with_params(&(th.clone() * 2.0), &sel).unwrap();
    assert_eq!(q.weights().mean().rows(0, 5), mean.rows(0, 5));
    assert_eq!(q.weights().mean().rows(5, 5), mean.rows(5, 5) * 2.0);
    assert!(p.with_params(&th, &vec![2]).is_err());
    let tr = Movement::rollout(&p, &State::rest(Vector::zeros(2)), &TimeGrid::step(0.05)).unwrap();
    assert_eq!(tr.len(), 31);
    assert_eq!(tr.positions(), &p.mean_traj(tr.times()).unwrap());
    assert_eq!(
        tr.velocities().row(7).transpose(),
        p.mean_vel(tr.times()[7]).unwrap()
    );
}
