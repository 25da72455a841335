//! Robot hockey: the world's physics (friction, momentum, no tunnelling,
//! determinism), the arm executing a strike (velocity and position limits,
//! braking, the blade on the ice), the learnability of target shooting (the
//! exploration touches the puck, the outcome is smooth in θ), the sequential
//! game, the scene picture, and the scripts.

mod common;
use common::run_script;
use modpol::math::Vector;
use modpol::sim::hockey::{simulate, HockeyScene, Stick};
use modpol::sim::physics::{Part, Shape};
use modpol::task::hockey::{HockeyOptions, HockeySequential, HockeyTarget};
use modpol::task::{Outcome, SequentialTask, Task};
use nalgebra::{Isometry3, Vector2, Vector3};

fn rng() -> modpol::rng::Rng {
    modpol::rng::from_seed(7)
}

fn note<'a>(o: &'a Outcome, n: &str) -> Option<&'a str> {
    o.notes
        .iter()
        .find(|(k, _)| k == n)
        .map(|(_, v)| v.as_str())
}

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
        // The recorded velocities are the path's: |v| falls by μ g per second.
        let k = 20;
        let dv = run.control_vel[k].norm() - run.control_vel[k + 10].norm();
        assert!(
            (dv - mu * 9.81 * 10.0 * scene.dt).abs() < 0.05 * dv,
            "μ = {mu}: speed fell by {dv} in 0.1 s"
        );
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

// ------------------------------------------------------- the arm's strike ----

/// For the mean context the demonstrated strike hits the control puck, which
/// travels towards b (its path passes within 10 cm of b; heading within 10°)
/// and knocks the target puck away.
#[test]
fn initial_hockey_strike_hits_the_control_puck_towards_the_target() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let out = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    assert_eq!(note(&out, "stick_hit"), Some("yes"));
    assert!(out.term("min_distance").unwrap() < 0.1, "{:?}", out.terms);
    assert!(
        out.term("target_displacement").unwrap() > 0.1,
        "{:?}",
        out.terms
    );
    let c = out.path("control_puck").unwrap();
    let start = Vector2::new(c[(0, 1)], c[(0, 2)]);
    let k = (0..c.nrows())
        .find(|&i| (Vector2::new(c[(i, 1)], c[(i, 2)]) - start).norm() > 0.3)
        .expect("the control puck never left");
    let heading = Vector2::new(c[(k, 1)], c[(k, 2)]) - start;
    let to_b = Vector2::new(s[0], s[1]) - start;
    let angle = (heading.dot(&to_b) / heading.norm() / to_b.norm()).acos();
    assert!(angle < 10f64.to_radians(), "heading off by {angle} rad");
    assert_eq!(out.term("clamped_steps"), Some(0.0));
    assert_eq!(out.term("speed_limited_steps"), Some(0.0));
}

/// The blade never passes below the ice: θ that push it down (the pitch
/// joints' goals) are lifted back onto the surface, and the lift is reported.
#[test]
fn the_blade_rides_on_the_ice_and_never_sinks() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let rig = task.rig();
    let names = task.param_names();
    let mut pushed_down = 0;
    for (i, d) in [
        (1, 0.08),
        (1, -0.08),
        (3, 0.08),
        (3, -0.08),
        (5, 0.08),
        (5, -0.08),
    ] {
        let mut th = task.demo_theta();
        th[i] += d;
        let dmp = strike_dmp(rig, &th);
        let st = rig.strike(&dmp, None).unwrap();
        let lowest = st
            .arm
            .poses
            .iter()
            .map(|p| rig.blade_clearance(p))
            .fold(f64::INFINITY, f64::min);
        assert!(
            lowest > -1e-6,
            "{} {d:+}: blade {lowest} m below the ice",
            names[i]
        );
        if st.arm.floor_depth > 0.005 {
            pushed_down += 1;
            // Lifted onto the surface, not left hovering: the lowest corner touches it.
            assert!(
                lowest < 1e-6,
                "{} {d:+}: lowest corner at {lowest}",
                names[i]
            );
            assert!(st.arm.floor_steps > 0);
        }
    }
    assert!(pushed_down >= 2, "no θ pushed the blade into the ice");
}

/// At the default exploration (std 0.05, the blade-lifting direction kept to
/// σ_h = puck height / 4), at least 90 % of strikes at the mean context touch
/// the control puck (isotropic std 0.05 touched it in 73 % before the blade
/// rode on the ice).
#[test]
fn strikes_at_the_default_exploration_touch_the_control_puck() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let pol = task.initial_policy(&[0.05]).unwrap();
    let s = task.mean_context();
    let mut r = modpol::rng::from_seed(11);
    let n = 60;
    let mut hits = 0;
    for _ in 0..n {
        let th = pol.sample(&s, &mut r).unwrap();
        let o = task.rollout(&s, &th, &mut r).unwrap();
        hits += (note(&o, "stick_hit") == Some("yes")) as usize;
    }
    assert!(
        hits * 10 >= n * 9,
        "only {hits}/{n} strikes touched the puck"
    );
    // The exploration keeps σ in the other directions: its trace is close to 15 σ².
    let tr = pol.cov().trace();
    assert!(tr > 13.5 * 0.05 * 0.05, "trace {tr}");
}

/// Sweeping each θ entry in 0.001 steps around the demonstration, the target
/// puck's displacement and the control puck's end position never jump by a
/// centimetre from one step to the next.
#[test]
fn the_outcome_is_smooth_in_theta() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let names = task.param_names();
    let th0 = task.demo_theta();
    let mut worst = (0.0, String::new());
    for i in 0..th0.len() {
        let mut prev: Option<(f64, Vector2<f64>)> = None;
        for k in -4..=4 {
            let mut th = th0.clone();
            th[i] += 0.001 * k as f64;
            let o = task.rollout(&s, &th, &mut rng()).unwrap();
            let d = o.term("target_displacement").unwrap();
            let c = o.path("control_puck").unwrap();
            let end = Vector2::new(c[(c.nrows() - 1, 1)], c[(c.nrows() - 1, 2)]);
            if let Some((pd, pe)) = prev {
                let jump = (d - pd).abs().max((end - pe).norm());
                if jump > worst.0 {
                    worst = (jump, format!("{} at step {k}", names[i]));
                }
            }
            prev = Some((d, end));
        }
    }
    assert!(
        worst.0 < 0.01,
        "largest jump {:.4} m ({})",
        worst.0,
        worst.1
    );
}

/// A final-velocity end does not stop the arm dead: the joint keeps the
/// movement's end velocity, then slows at a constant rate to rest, within the
/// position limits.
#[test]
fn the_arm_decelerates_after_a_moving_end() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let rig = task.rig();
    let mut th = task.demo_theta();
    th[7] = 1.0; // a1 ends moving at 1 rad/s
    let dmp = strike_dmp(rig, &th);
    let st = rig.strike(&dmp, None).unwrap();
    let opts = rig.options();
    let h = opts.scene.dt / opts.scene.stick_substeps as f64;
    let a1: Vec<f64> = st.arm.joints.iter().map(|q| q[0]).collect();
    let v: Vec<f64> = a1.windows(2).map(|w| (w[1] - w[0]) / h).collect();
    let m = (dmp.duration() / h).round() as usize - 1; // last step of the movement
    let v_end = v[m - 1];
    assert!(v_end > 0.5, "a1's end speed {v_end}");
    // No dead stop: the step after the movement is as fast as the one before.
    assert!(
        (v[m] - v_end).abs() < 0.05 * v_end,
        "{} then {}",
        v_end,
        v[m]
    );
    // Then a constant deceleration v_T / T_b to rest.
    let decel: Vec<f64> = v[m..].windows(2).map(|w| (w[0] - w[1]) / h).collect();
    let rate = v_end / opts.brake_time;
    for (k, d) in decel.iter().enumerate().take(decel.len() - 1) {
        assert!(
            (d - rate).abs() < 0.02 * rate,
            "step {k}: deceleration {d}, expected {rate}"
        );
    }
    // At rest at the end: the last step covers at most one step of braking.
    assert!(
        v.last().unwrap().abs() <= rate * h * (1.0 + 1e-6),
        "{}",
        v.last().unwrap()
    );
    let (lo, hi) = rig.arm().robot.limits()[0];
    assert!(a1.iter().all(|x| *x >= lo && *x <= hi));
}

/// Joint speeds never exceed the URDF's velocity limits: a strike commanded
/// at twice the demonstration's speed is limited, and the limiting reported.
#[test]
fn joint_velocity_limits_are_enforced_and_reported() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let rig = task.rig();
    let mut th = task.demo_theta();
    th[14] *= 0.3; // τ: the strike three times as fast
    let o = task.rollout(&s, &th, &mut rng()).unwrap();
    assert!(
        o.term("speed_limited_steps").unwrap() > 0.0,
        "{:?}",
        o.terms
    );
    assert!(note(&o, "speed_limited").unwrap().contains("a1"));
    let dmp = strike_dmp(rig, &th);
    let st = rig.strike(&dmp, None).unwrap();
    let opts = rig.options();
    let h = opts.scene.dt / opts.scene.stick_substeps as f64;
    let vmax = rig.arm().robot.velocity_limits();
    for w in st.arm.joints.windows(2) {
        for j in 0..7 {
            // The ice may lift a posture after limiting; a1 (vertical axis) never.
            let tol = if j == 0 { 1e-9 } else { 0.05 };
            assert!(
                ((w[1][j] - w[0][j]) / h).abs() <= vmax[j] * (1.0 + 1e-6) + tol,
                "joint {j} at {} rad/s, limit {}",
                (w[1][j] - w[0][j]) / h,
                vmax[j]
            );
        }
    }
}

// -------------------------------------------------------- reward terms ----

/// The reward's terms agree with the recorded puck paths: the closest
/// approach to b (to within the distance travelled in one recorded step), the
/// target puck's displacement from its path's ends, and R = −min − |d_T − d*|.
#[test]
fn the_reward_terms_agree_with_the_recorded_paths() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let pol = task.initial_policy(&[0.05]).unwrap();
    let mut r = rng();
    let mut seen_hit = false;
    for _ in 0..8 {
        let s = task.sample_context(&mut r);
        let th = pol.sample(&s, &mut r).unwrap();
        let o = task.rollout(&s, &th, &mut r).unwrap();
        let b = Vector2::new(s[0], s[1]);
        let c = o.path("control_puck").unwrap();
        let pts: Vec<Vector2<f64>> = (0..c.nrows())
            .map(|i| Vector2::new(c[(i, 1)], c[(i, 2)]))
            .collect();
        let step = pts
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .fold(0.0, f64::max);
        let min_path = pts
            .iter()
            .map(|p| (p - b).norm())
            .fold(f64::INFINITY, f64::min);
        let min_d = o.term("min_distance").unwrap();
        // The model's polyline (free slide sampled every 0.1 s, the contact
        // point at exactly 2r) vs the recorded path: within one recorded step
        // plus 5 mm (the contact's penetration, the lone puck's free slide).
        assert!(
            (min_d - min_path).abs() <= step + 0.005,
            "min distance {min_d}, path's {min_path}, step {step}"
        );
        let t = o.path("target_puck").unwrap();
        let n = t.nrows() - 1;
        let d_path = ((t[(n, 1)] - t[(0, 1)]).powi(2) + (t[(n, 2)] - t[(0, 2)]).powi(2)).sqrt();
        let d_t = o.term("target_displacement").unwrap();
        assert!(
            (d_t - d_path).abs() < 0.005,
            "displacement {d_t} vs path {d_path}"
        );
        seen_hit |= d_path > 0.05;
        let err = o.term("displacement_error").unwrap();
        assert!((err - (d_t - s[2]).abs()).abs() < 1e-12);
        assert!((o.reward + min_d + err).abs() < 1e-12);
    }
    assert!(seen_hit, "no sampled strike moved the target puck");
}

// ---------------------------------------------------------- determinism ----

#[test]
fn same_theta_and_seed_give_bit_identical_hockey_outcomes() {
    let h = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = h.mean_context();
    let mut th = h.demo_theta();
    th[0] += 0.01;
    assert_eq!(
        h.rollout(&s, &th, &mut rng()).unwrap(),
        h.rollout(&s, &th, &mut rng()).unwrap()
    );
    let q = HockeySequential::new(HockeyOptions::sequential()).unwrap();
    let pol = q.initial_step_policy(&[0.05]).unwrap();
    let g1 = q.play(&pol, &mut modpol::rng::from_seed(3)).unwrap();
    let g2 = q.play(&pol, &mut modpol::rng::from_seed(3)).unwrap();
    assert_eq!(g1.outcomes, g2.outcomes);
    assert_eq!(g1.final_reward, g2.final_reward);
}

// ------------------------------------------------------ sequential game ----

#[test]
fn hockey_sequential_game_and_its_episodic_face() {
    let task = HockeySequential::new(HockeyOptions::sequential()).unwrap();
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
    let z = opts.zones;
    let mid = |k: usize| z[k] + 0.5 * opts.zone_depth;
    let a = 0.5 * (opts.zone_sector.0 + opts.zone_sector.1);
    for k in 0..3 {
        let p = Vector2::new(mid(k) * a.cos(), mid(k) * a.sin());
        assert_eq!(opts.zone_of(&p), k + 1);
    }
    assert_eq!(opts.zone_of(&Vector2::new(mid(2), -0.3)), 0);
}

/// The zones are placed from the reachable single-strike distance
/// (`GAME_ZONES`): zone 3 lies beyond what one strike from the start box can
/// do, and three strikes can walk the puck there. No single strike: a
/// cross-entropy search over the strike's 7 joint goals (two fixed seeds, 15
/// generations of 40 strikes each from the start box's centre, refitted to the
/// best 8) must find strikes into zone 2, so it is a real search, yet none
/// into zone 3. Three strikes: a sequence found by greedy per-strike searches
/// (each maximising the puck's distance after its strike) moves the target
/// puck from the start box's corner through zone 1 and zone 2 into zone 3.
#[test]
fn no_single_strike_reaches_zone_3_while_three_strikes_can() {
    use modpol::math::linalg::randn_vector;
    let task = HockeySequential::new(HockeyOptions::sequential()).unwrap();
    let opts = task.rig().options().clone();
    let mut r = rng();
    let after = |s: &Vector, th: &Vector, k: usize, r: &mut modpol::rng::Rng| {
        task.step(k, s, th, r).unwrap().next_context
    };
    // Three strikes.
    let witness: [[f64; 7]; 3] = [
        [
            -0.16225685710273574,
            -1.125089756265679,
            0.6500853986557399,
            1.1702408462979728,
            0.37878574695191736,
            -0.9671660465406308,
            -0.15190664824191755,
        ],
        [
            -0.018272595538417043,
            -1.0182501017899717,
            1.2815570117454493,
            1.0910769642432623,
            0.4826797351745864,
            -1.2384972493866522,
            -0.04691884912115137,
        ],
        [
            0.2471010614801021,
            -1.1443500143650813,
            0.7132051285199531,
            1.0126571652748095,
            0.4152836691793192,
            -1.0238813097492387,
            0.022482562189965884,
        ],
    ];
    let mut s = Vector::from_vec(vec![2.0, 1.0]);
    let mut zones = vec![];
    for (k, th) in witness.iter().enumerate() {
        s = after(&s, &Vector::from_row_slice(th), k, &mut r);
        zones.push(opts.zone_of(&Vector2::new(s[0], s[1])));
    }
    assert_eq!(
        zones,
        vec![1, 2, 3],
        "zones after each strike; ends at {s:?}"
    );
    // One strike.
    let sector_mid = 0.5 * (opts.zone_sector.0 + opts.zone_sector.1);
    let mut best = 0.0f64;
    for seed in [2u64, 6] {
        let start = [1.75, 0.75];
        let s0 = Vector::from_row_slice(&start);
        let mut grng = modpol::rng::from_seed(seed);
        let mut mean = task.demo_step_theta();
        let mut std = [0.3; 7];
        for _ in 0..15 {
            let mut gen: Vec<(f64, Vector)> = (0..40)
                .map(|_| {
                    let z = randn_vector(7, &mut grng);
                    let th = Vector::from_fn(7, |i, _| mean[i] + std[i] * z[i]);
                    let y = after(&s0, &th, 0, &mut r);
                    let a = y[1].atan2(y[0]);
                    let in_sector = a >= opts.zone_sector.0 && a <= opts.zone_sector.1;
                    best = if in_sector { best.max(y.norm()) } else { best };
                    (
                        y.norm()
                            - if in_sector {
                                0.0
                            } else {
                                5.0 * (a - sector_mid).abs()
                            },
                        th,
                    )
                })
                .collect();
            gen.sort_by(|a, b| b.0.total_cmp(&a.0));
            for i in 0..7 {
                let m = gen[..8].iter().map(|e| e.1[i]).sum::<f64>() / 8.0;
                let v = gen[..8].iter().map(|e| (e.1[i] - m).powi(2)).sum::<f64>() / 8.0;
                mean[i] = m;
                std[i] = v.sqrt().max(0.01);
            }
        }
    }
    assert!(
        best >= opts.zones[1] && best < opts.zones[2],
        "the farthest single strike ends {best} m from the base (zone 2 starts at {}, zone 3 at {})",
        opts.zones[1],
        opts.zones[2]
    );
}

// ------------------------------------------------------------ bad input ----

#[test]
fn bad_hockey_input_is_a_clear_error_and_limits_are_clamped_and_reported() {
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
    // a2's goal far beyond its ±2.094 rad limit: the arm is held to its
    // limits (position or speed), and which joint is reported.
    let mut th = h.demo_theta();
    th[1] = 3.5;
    let o = h.rollout(&s, &th, &mut r).unwrap();
    let reported = [
        ("clamped", "clamped_steps"),
        ("speed_limited", "speed_limited_steps"),
    ]
    .iter()
    .any(|(n, t)| o.term(t).unwrap() > 0.0 && note(&o, n).is_some_and(|v| v.contains("a2")));
    assert!(reported, "{:?} {:?}", o.terms, o.notes);
    let q = HockeySequential::new(HockeyOptions::sequential()).unwrap();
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
    let bad = HockeyOptions {
        brake_time: -1.0,
        ..Default::default()
    };
    assert!(HockeyTarget::new(bad)
        .unwrap_err()
        .to_string()
        .contains("brake_time"));
}

// -------------------------------------------------------------- pictures ----

/// The scene picture draws the arm's postures: decoded, it has the asked
/// size, is not blank, and differs from the same scene without the arm in
/// many pixels near the robot.
#[test]
fn the_scene_picture_draws_the_arm_postures() {
    use modpol::plot::scenes::{render, SceneKind};
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = task.mean_context();
    let o = task.rollout(&s, &task.demo_theta(), &mut rng()).unwrap();
    assert!(o.path("arm").is_some());
    let dir = tempfile::tempdir().unwrap();
    let kind = SceneKind::Hockey {
        puck_radius: 0.04,
        zones: None,
        target: Some((s[0], s[1])),
    };
    let with = dir.path().join("with.png");
    let without = dir.path().join("without.png");
    render(&o, &kind, &with).unwrap();
    let mut bare = o.clone();
    bare.paths.retain(|(n, _)| n != "arm");
    render(&bare, &kind, &without).unwrap();
    let a = image::open(&with).unwrap().to_rgb8();
    let b = image::open(&without).unwrap().to_rgb8();
    assert_eq!(a.dimensions(), b.dimensions());
    assert!(a.width() >= 400 && a.height() >= 400);
    let non_white = a.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(non_white > 5000, "{non_white} non-white pixels");
    let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(differ > 500, "the arm changed only {differ} pixels");
}

// ------------------------------------------- joint trajectories as strikes ----

fn term(o: &Outcome, n: &str) -> f64 {
    o.term(n).unwrap_or_else(|| panic!("no term {n}"))
}

/// A demonstrated strike's joint path, executed as a trajectory, is the strike:
/// the same outcome, bit for bit, as the rollout of its θ (the stage records
/// aside); shifted in time it is the same strike again.
#[test]
fn a_demonstrated_trajectory_runs_as_its_strike() {
    let t = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = t.mean_context();
    let mut other = t.demo_theta();
    other[0] += 0.02;
    other[7] *= 1.1;
    let trajs = t.demonstrate(&[t.demo_theta(), other.clone()]).unwrap();
    assert_eq!(trajs.len(), 2);
    for (th, traj) in [t.demo_theta(), other].iter().zip(&trajs) {
        assert_eq!(traj.dof(), 7);
        let a = t.rollout(&s, th, &mut rng()).unwrap();
        let b = t.rollout_trajectory(&s, traj).unwrap();
        assert_eq!(a.reward, b.reward);
        assert_eq!(a.terms, b.terms);
        assert_eq!(a.paths, b.paths);
        assert!(b.stages.is_empty() && !a.stages.is_empty());
        let shifted = modpol::primitives::trajectory::Trajectory::with_velocities(
            traj.times().iter().map(|x| x + 0.25).collect(),
            traj.positions().clone(),
            traj.given_velocities().cloned(),
        )
        .unwrap();
        assert_eq!(t.rollout_trajectory(&s, &shifted).unwrap().terms, b.terms);
    }
}

/// A trajectory on another time grid is interpolated onto the stick's step:
/// the demonstration kept at every other sample (positions only) shoots the
/// target puck nearly the same distance.
#[test]
fn a_trajectory_on_a_coarser_grid_is_resampled() {
    use modpol::primitives::trajectory::Trajectory;
    let t = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = t.mean_context();
    let fine = t.demonstrate(&[t.demo_theta()]).unwrap().remove(0);
    let keep: Vec<usize> = (0..fine.len()).step_by(2).collect();
    let coarse = Trajectory::new(
        keep.iter().map(|&k| fine.times()[k]).collect(),
        modpol::math::Matrix::from_fn(keep.len(), 7, |i, j| fine.positions()[(keep[i], j)]),
    )
    .unwrap();
    let (a, b) = (
        t.rollout_trajectory(&s, &fine).unwrap(),
        t.rollout_trajectory(&s, &coarse).unwrap(),
    );
    let (da, db) = (
        term(&a, "target_displacement"),
        term(&b, "target_displacement"),
    );
    eprintln!("target displacement: fine {da}, every other sample {db}");
    assert!(da > 0.1, "the demonstration moves the target puck ({da} m)");
    // Measured: 1.9 mm apart (0.4206 vs 0.4187 m).
    assert!((da - db).abs() < 0.005, "{da} vs {db}");
}

#[test]
fn bad_trajectories_are_refused_or_clamped_and_reported() {
    use modpol::primitives::trajectory::Trajectory;
    let t = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let s = t.mean_context();
    let demo = t.demonstrate(&[t.demo_theta()]).unwrap().remove(0);
    let three = Trajectory::new(
        demo.times().to_vec(),
        demo.positions().columns(0, 3).into_owned(),
    )
    .unwrap();
    let e = t.rollout_trajectory(&s, &three).unwrap_err().to_string();
    assert!(e.contains("needs 7 joints") && e.contains("got 3"), "{e}");
    let e = t
        .rollout_trajectory(&Vector::from_vec(vec![9.0, 0.75, 0.5]), &demo)
        .unwrap_err()
        .to_string();
    assert!(e.contains("b_x"), "{e}");
    let e = t.demonstrate(&[Vector::zeros(3)]).unwrap_err().to_string();
    assert!(e.contains("demonstrate"), "{e}");
    // Joint a1 turned 6 rad over 6 s (within its speed limit): past the
    // LWR's ±2.97 rad.
    let mut q = demo.positions().clone();
    let n = q.nrows();
    for k in 0..n {
        q[(k, 0)] = demo.positions()[(0, 0)] + 6.0 * k as f64 / (n - 1) as f64;
    }
    let far = Trajectory::new(demo.times().iter().map(|x| 6.0 * x).collect(), q).unwrap();
    let o = t.rollout_trajectory(&s, &far).unwrap();
    assert!(term(&o, "clamped_steps") > 0.0, "{:?}", o.terms);
    assert!(
        note(&o, "clamped").is_some_and(|n| n.contains("a1")),
        "{:?}",
        o.notes
    );
}

#[test]
fn scripts_demonstrate_and_run_trajectories() {
    let mut rt = modpol::Runtime::new();
    let v = rt
        .eval(
            r#"
            let h = hockey_target();
            let s = [2.0, 0.75, 0.5];
            let d = h.demonstrate([h.demo_theta()]);
            let a = h.rollout(s, h.demo_theta());
            let b = h.rollout_trajectory(s, d[0]);
            [d.len(), a.reward == b.reward, b.control_final.len(),
             b.control_final[0] == a.control_final[0], type_of(d[0])]
            "#,
        )
        .unwrap();
    let v: rhai::Array = v.cast();
    assert_eq!(v[0].as_int().unwrap(), 1);
    assert!(v[1].as_bool().unwrap() && v[3].as_bool().unwrap());
    assert_eq!(v[2].as_int().unwrap(), 2);
    assert_eq!(v[4].clone().into_string().unwrap(), "Trajectory");
    let e = rt
        .eval("hockey_target().rollout_trajectory([2.0, 0.75, 0.5], 3)")
        .unwrap_err()
        .message;
    assert!(e.contains("rollout_trajectory"), "{e}");
    // A trajectory whose times do not increase cannot be made, so never run.
    let e = rt
        .eval("hockey_target().rollout_trajectory([2.0, 0.75, 0.5], trajectory([0.0, 0.5, 0.4], zeros(3, 7)))")
        .unwrap_err()
        .message;
    assert!(e.contains("times must increase"), "{e}");
}

// ------------------------------------------------------------- scripts ----

#[test]
fn the_hockey_target_script_runs_in_reduced_mode() {
    let d = run_script("hockey_target.rhai");
    for f in ["hockey_target_best.png", "hockey_target_sample.png"] {
        let img = image::open(d.path().join(f)).unwrap().to_rgb8();
        assert!(img.width() >= 400, "{f}");
        assert!(img.pixels().any(|p| p.0 != [255, 255, 255]), "{f} is blank");
    }
}

/// The ProMP co-activation experiment (tasks.md "Hockey with ProMPs"): A's
/// shots vary in distance, B's in angle, the union's in both, and the
/// product's land in the intersection with a smaller spread than either.
#[test]
fn the_hockey_promp_product_script_shows_the_intersection() {
    let run = run_script("hockey_promp_product.rhai");
    // "  NAME: distance D ± SD m, angle A ± SA rad"
    let stats: Vec<[f64; 4]> = run
        .stdout
        .lines()
        .filter(|l| l.contains(": distance "))
        .map(|l| {
            let nums: Vec<f64> = l
                .rsplit(": distance ")
                .next()
                .unwrap()
                .split([' ', ','])
                .filter_map(|w| w.parse().ok())
                .collect();
            [nums[0], nums[1], nums[2], nums[3]]
        })
        .collect();
    assert_eq!(stats.len(), 4, "{}", run.stdout);
    let [a, b, u, p] = [stats[0], stats[1], stats[2], stats[3]];
    let (dist, dist_sd, ang, ang_sd) = (0, 1, 2, 3);
    // A varies in distance, hardly in angle; B the other way round.
    assert!(
        a[dist_sd] > 0.3 && a[ang_sd] < 0.25 * b[ang_sd],
        "A {a:?} B {b:?}"
    );
    assert!(b[dist_sd] < 0.25 * a[dist_sd], "A {a:?} B {b:?}");
    // The union varies in both.
    assert!(
        u[dist_sd] > 3.0 * b[dist_sd] && u[ang_sd] > 3.0 * a[ang_sd],
        "union {u:?}"
    );
    // The product: less spread than either, in both directions ...
    assert!(p[dist_sd] < a[dist_sd].min(b[dist_sd]), "product {p:?}");
    assert!(p[ang_sd] < a[ang_sd].min(b[ang_sd]), "product {p:?}");
    // ... at the intersection: B's distance (medium) and A's angle (centre).
    assert!(
        (p[dist] - b[dist]).abs() < b[dist_sd],
        "product {p:?} B {b:?}"
    );
    assert!((p[ang] - a[ang]).abs() < a[ang_sd], "product {p:?} A {a:?}");
    let png = run.out.path().join("hockey_promp_product.png");
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (840, 840));
    // Each of the four panels holds its cloud: coloured (not grey) pixels.
    for (c, r) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let n = (r * 420..r * 420 + 420)
            .flat_map(|y| (c * 420..c * 420 + 420).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let p = img.get_pixel(x, y).0;
                p.iter().max().unwrap() - p.iter().min().unwrap() > 60
            })
            .count();
        assert!(n > 100, "panel ({c}, {r}) has {n} coloured pixels");
    }
}

#[test]
fn the_hockey_sequential_script_runs_in_reduced_mode() {
    let d = run_script("hockey_sequential.rhai");
    let img = image::open(d.path().join("hockey_sequential.png"))
        .unwrap()
        .to_rgb8();
    assert!(img.width() >= 400);
    assert!(img.pixels().any(|p| p.0 != [255, 255, 255]));
}

// ------------------------------------------------------------ task model ----

/// The task model's known parts match the simulation: replaying a rollout's
/// recorded stages through `predict_outcome` asks each stage with the
/// recorded input and gives the simulated reward to 1e-9, over contexts and θ
/// with hits and misses.
#[test]
fn the_task_model_reproduces_the_simulated_reward_from_recorded_stages() {
    use modpol::task::replay;
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let model = task.model().expect("hockey_target offers a task model");
    let names: Vec<String> = model.stages().into_iter().map(|s| s.name).collect();
    assert_eq!(names, ["strike", "slide", "contact"]);
    let pol = task.initial_policy(&[0.05]).unwrap();
    let mut r = rng();
    let (mut hits, mut misses) = (0, 0);
    let mut cases: Vec<(Vector, Vector)> = (0..6)
        .map(|_| {
            let s = task.sample_context(&mut r);
            let th = pol.sample(&s, &mut r).unwrap();
            (s, th)
        })
        .collect();
    // A sure miss: the strike's arc turned away by 0.4 rad.
    let mut away = task.demo_theta();
    away[0] -= 0.4;
    cases.push((task.mean_context(), away));
    cases.push((task.mean_context(), task.demo_theta()));
    for (s, th) in cases {
        let o = task.rollout(&s, &th, &mut r).unwrap();
        assert!(!o.stages.is_empty());
        if o.stages.iter().any(|x| x.stage == "contact") {
            hits += 1;
        } else {
            misses += 1;
        }
        let mut p = replay(model, &o.stages, 1e-12);
        let m = model.predict_outcome(&s, &th, &mut p).unwrap();
        assert!(
            (m.reward - o.reward).abs() < 1e-9,
            "model {} vs simulation {}",
            m.reward,
            o.reward
        );
        assert_eq!(m.stages.len(), o.stages.len());
    }
    assert!(hits >= 1 && misses >= 1, "{hits} hits, {misses} misses");
}

/// The strike DMP for θ = [goals, final velocities, τ] (hockey_target's layout).
fn strike_dmp(
    rig: &modpol::task::hockey::HockeyRig,
    th: &modpol::math::Vector,
) -> modpol::primitives::dmp::Dmp {
    use modpol::primitives::dmp::DmpParam;
    rig.demo_dmp()
        .with_params(th, &[DmpParam::Goal, DmpParam::GoalVel, DmpParam::Tau])
        .unwrap()
}

/// scripts/hockey_sequential_reps.rhai in reduced mode: both learners run on
/// the game, the summary lines name both, and the curve picture and the
/// scene of a learned game are drawn (decoded: full size, not blank).
#[test]
fn the_hockey_sequential_reps_script_runs_in_reduced_mode() {
    let d = run_script("hockey_sequential_reps.rhai");
    for want in [
        "sequential REPS: mean final reward",
        "episodic REPS: mean final reward",
        "shown game: return",
    ] {
        assert!(d.stdout.contains(want), "missing {want:?} in\n{}", d.stdout);
    }
    for (file, min_w) in [
        ("hockey_sequential_reps.png", 400),
        ("hockey_sequential_reps_game.png", 400),
    ] {
        let img = image::open(d.path().join(file)).unwrap().to_rgb8();
        assert!(img.width() >= min_w, "{file}: {}", img.width());
        let coloured = img
            .pixels()
            .filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 40)
            .count();
        assert!(coloured > 500, "{file}: only {coloured} coloured pixels");
    }
}

/// The invariance the task model's heading frame relies on: a free slide, and
/// a contact with the resting target puck, seen in the frame of the control
/// puck's velocity (along ê, across n̂, relative to its start or to the
/// target) are the same wherever on the field they happen and whichever way
/// the puck travels. Measured: over 2 s (up to 3 m of slide), the frames'
/// states from 5 headings and places, up to 7 m from the origin, agree to
/// 7.7e-5 m and m/s — rapier computes in f32, whose rounding at a few metres
/// from the origin is ~5e-7 m per step — against the 5 cm the learner aims at.
#[test]
fn slides_and_contacts_look_the_same_in_the_heading_frame() {
    use modpol::task::hockey::model::Frame;
    let scene = HockeyScene::default();
    let frame_path = |start: Vector2<f64>, heading: f64, target: Option<[f64; 2]>| {
        let e = Vector2::new(heading.cos(), heading.sin());
        let v = e * 2.0;
        let f = Frame::of(&[0.0, 0.0, v.x, v.y]);
        // The target at (along, across) in the control puck's frame.
        let b = target.map(|t| start + f.world(t[0], t[1]));
        let run = simulate(&scene, &start, b.as_ref(), None, &v).unwrap();
        let origin = b.unwrap_or(start);
        let k = (2.0 / scene.dt) as usize;
        let mut rows = Vec::new();
        let at =
            |p: &[Vector2<f64>], v: &[Vector2<f64>], i: usize| [p[i].x, p[i].y, v[i].x, v[i].y];
        for i in (0..k.min(run.control.len())).step_by(10) {
            rows.push(f.local_state(&at(&run.control, &run.control_vel, i), origin));
            if b.is_some() {
                rows.push(f.local_state(&at(&run.target, &run.target_vel, i), origin));
            }
        }
        (rows, run.puck_hit.is_some())
    };
    let places = [
        (Vector2::new(0.0, 0.0), 0.0),
        (Vector2::new(1.7, 0.4), 0.7),
        (Vector2::new(-3.0, 2.5), 2.1),
        (Vector2::new(0.3, -1.2), -1.9),
        (Vector2::new(5.0, 5.0), 3.3),
    ];
    for target in [None, Some([0.8, 0.0]), Some([0.8, 0.03])] {
        let (reference, hit) = frame_path(places[0].0, places[0].1, target);
        assert_eq!(hit, target.is_some());
        let mut worst = 0.0f64;
        for &(p, h) in &places[1..] {
            let (rows, _) = frame_path(p, h, target);
            assert_eq!(rows.len(), reference.len());
            for (a, b) in rows.iter().zip(&reference) {
                for j in 0..4 {
                    worst = worst.max((a[j] - b[j]).abs());
                }
            }
        }
        assert!(
            worst < 2e-4,
            "target {target:?}: the frames differ by {worst:e}"
        );
    }
}

/// The slide and contact stages declare linear physics, so their GPs have a
/// linear prior mean: a slide faster than any the real rollouts recorded is
/// predicted along the line v' = v − μgΔ, where a constant-mean GP falls back
/// towards the data's mean. Checked against the simulator's own free slide
/// at 1.6 times the fastest recorded speed (largest error over the four
/// outputs, in m and m/s).
#[test]
fn a_slide_faster_than_the_data_follows_the_line() {
    use modpol::model::forward::{ForwardModel, StageDataset};
    use modpol::model::gp::{GpOptions, Mean};
    use modpol::task::hockey::model::{SLIDE, SLIDE_STEP};
    let hockey = HockeyTarget::new(Default::default()).unwrap();
    let model = hockey.model().unwrap();
    assert!(model.stages()[SLIDE].linear);
    let p = hockey.initial_policy(&[0.05]).unwrap();
    let batch = modpol::experiment::runner::sample_batch(&hockey, &p, 8, 11).unwrap();
    let mut data = StageDataset::for_model(model);
    for o in &batch.outcomes {
        data.add_rollout(&o.stages).unwrap();
    }
    let fastest = data
        .stage(SLIDE)
        .inputs
        .iter()
        .map(|v| v[0])
        .fold(0.0, f64::max);
    let v = 1.6 * fastest;
    let scene = HockeyScene::default();
    let run = simulate(&scene, &Vector2::zeros(), None, None, &Vector2::new(v, 0.0)).unwrap();
    let k = (SLIDE_STEP / scene.dt).round() as usize;
    let truth = [
        run.control[k].x,
        run.control[k].y,
        run.control_vel[k].x,
        run.control_vel[k].y,
    ];
    let error = |opts: &GpOptions| {
        let fm = ForwardModel::fit(&data, opts).unwrap();
        let (mean, _) = fm
            .predict_stage(SLIDE, &Vector::from_element(1, v))
            .unwrap();
        (0..4)
            .map(|j| (mean[j] - truth[j]).abs())
            .fold(0.0, f64::max)
    };
    let linear = error(&GpOptions::default());
    let constant = error(&GpOptions {
        mean: Some(Mean::Constant),
        ..GpOptions::default()
    });
    eprintln!("fastest recorded {fastest:.3} m/s, asked {v:.3}: error linear {linear:e}, constant {constant:e}");
    // Measured: 3.1e-3 (the line is fitted through the slides that end
    // at rest too, whose kink at v = μgΔ tilts it a little) against 2.0
    // for the constant mean, which predicts a speed near the data's mean.
    assert!(linear < 5e-3, "linear mean: {linear:e}");
    assert!(constant > 0.5, "constant mean: {constant:e}");
}
