//! Robots from URDF: forward kinematics against closed forms and the published
//! DH tables, Jacobians against finite differences, inverse kinematics, and
//! malformed URDFs rejected with a reason.

mod pictures;
use modpol::sim::robot::{IkOptions, Robot};
use nalgebra::{Matrix4, Vector3};

fn planar_closed_form(q: &[f64], l: f64) -> (f64, f64) {
    let (mut x, mut y, mut a) = (0.0, 0.0, 0.0);
    for qi in q {
        a += qi;
        x += l * a.cos();
        y += l * a.sin();
    }
    (x, y)
}

#[test]
fn planar_fk_matches_closed_form() {
    let r = Robot::builtin("planar7").unwrap();
    assert_eq!(r.dof(), 7);
    for k in 0..20 {
        let q: Vec<f64> = (0..7)
            .map(|i| ((k * 7 + i) as f64 * 0.77).sin() * 1.5)
            .collect();
        let p = r.fk(&q).unwrap();
        let (x, y) = planar_closed_form(&q, 0.25);
        assert!((p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12 && p.z.abs() < 1e-12);
        let pts = r.link_positions(&q).unwrap();
        assert_eq!(pts.len(), 9);
        assert!((pts[8] - p).norm() < 1e-12);
        // Consecutive joints are one link length apart (joint 1 sits on the base).
        for w in pts[1..].windows(2) {
            assert!(((w[1] - w[0]).norm() - 0.25).abs() < 1e-12);
        }
    }
}

/// Standard DH (Spong): T = Rz(θ) Tz(d) Tx(a) Rx(α).
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (ct, st) = (theta.cos(), theta.sin());
    let (ca, sa) = (alpha.cos(), alpha.sin());
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

#[test]
fn wam_fk_matches_published_dh_table() {
    use std::f64::consts::FRAC_PI_2 as P;
    let table = [
        (0.0, -P, 0.0),
        (0.0, P, 0.0),
        (0.045, -P, 0.55),
        (-0.045, P, 0.0),
        (0.0, -P, 0.3),
        (0.0, P, 0.0),
        (0.0, 0.0, 0.06),
    ];
    let r = Robot::builtin("barrett_wam").unwrap();
    assert_eq!(r.limits()[3], (-0.9, 3.1));
    for k in 0..10 {
        let q: Vec<f64> = (0..7).map(|i| ((k * 3 + i) as f64 * 1.3).cos()).collect();
        let mut t = Matrix4::identity();
        for (i, (a, al, d)) in table.iter().enumerate() {
            t *= dh(q[i], *d, *a, *al);
        }
        let pose = r.fk_pose(&q).unwrap().to_homogeneous();
        assert!((pose - t).amax() < 1e-12, "q = {q:?}");
    }
}

#[test]
fn lwr4_zero_posture_is_straight_up() {
    let r = Robot::builtin("kuka_lwr4").unwrap();
    let p = r.fk(&[0.0; 7]).unwrap();
    assert!((p - Vector3::new(0.0, 0.0, 1.1785)).norm() < 1e-12);
    // Bending A4 by 90° puts the wrist 0.39 + 0.078 m out sideways from the elbow at 0.7105 m.
    let p = r
        .fk(&[0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0])
        .unwrap();
    assert!((p.z - 0.7105).abs() < 1e-12);
    assert!(((p.x * p.x + p.y * p.y).sqrt() - 0.468).abs() < 1e-12);
}

#[test]
fn jacobians_match_finite_differences() {
    for name in ["planar7", "kuka_lwr4", "barrett_wam"] {
        let r = Robot::builtin(name).unwrap();
        let q: Vec<f64> = (0..r.dof()).map(|i| 0.3 + 0.2 * i as f64).collect();
        let j = r.jacobian(&q).unwrap();
        assert_eq!(j.shape(), (6, r.dof()));
        let h = 1e-6;
        let pose = r.fk_pose(&q).unwrap();
        for i in 0..r.dof() {
            let mut qp = q.clone();
            qp[i] += h;
            let mut qm = q.clone();
            qm[i] -= h;
            let (pp, pm) = (r.fk_pose(&qp).unwrap(), r.fk_pose(&qm).unwrap());
            let dp = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
            // Angular velocity from the rotation increment R(q+h) R(q)ᵀ ≈ I + [ω h]×.
            let w = (pp.rotation * pose.rotation.inverse()).scaled_axis()
                - (pm.rotation * pose.rotation.inverse()).scaled_axis();
            let w = w / (2.0 * h);
            for k in 0..3 {
                assert!((j[(k, i)] - dp[k]).abs() < 1e-7, "{name} lin {k},{i}");
                assert!((j[(k + 3, i)] - w[k]).abs() < 1e-7, "{name} ang {k},{i}");
            }
        }
    }
}

#[test]
fn ik_reaches_reachable_and_reports_unreachable() {
    let r = Robot::builtin("planar7").unwrap();
    let q0 = vec![0.3; 7];
    for target in [[0.8, 0.6], [-0.5, 1.0], [1.2, -0.4], [0.3, 0.2]] {
        let t = Vector3::new(target[0], target[1], 0.0);
        let res = r.ik(&t, &q0, &IkOptions::default()).unwrap();
        assert!(res.converged, "{target:?}: error {}", res.error);
        assert!((r.fk(&res.q).unwrap() - t).norm() < 1e-5);
        for (q, (lo, hi)) in res.q.iter().zip(r.limits()) {
            assert!(q >= lo && q <= hi);
        }
    }
    let far = Vector3::new(3.0, 0.0, 0.0);
    let res = r.ik(&far, &q0, &IkOptions::default()).unwrap();
    assert!(!res.converged);
    assert!(res.error > 1.2);
    // Out of the plane is unreachable for a planar arm.
    let res = r
        .ik(&Vector3::new(0.5, 0.5, 0.3), &q0, &IkOptions::default())
        .unwrap();
    assert!(!res.converged && (res.error - 0.3).abs() < 1e-3);
    // The 3-D arms reach a point in front of them.
    for name in ["kuka_lwr4", "barrett_wam"] {
        let r = Robot::builtin(name).unwrap();
        let t = Vector3::new(0.4, 0.2, 0.6);
        let res = r.ik(&t, &[0.1; 7], &IkOptions::default()).unwrap();
        assert!(res.converged, "{name}: {}", res.error);
    }
    assert!(r.ik(&far, &[0.0; 3], &IkOptions::default()).is_err());
}

fn joint(name: &str, parent: &str, child: &str, ty: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{ty}"><parent link="{parent}"/><child link="{child}"/>
           <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
    )
}

fn urdf(links: &[&str], joints: &[String]) -> String {
    let mut s = String::from(r#"<robot name="t">"#);
    for l in links {
        s += &format!(r#"<link name="{l}"/>"#);
    }
    for j in joints {
        s += j;
    }
    s + "</robot>"
}

#[test]
fn malformed_urdfs_say_why() {
    let cases: Vec<(String, &str)> = vec![
        ("<robot name=\"x\"><link name=".into(), "not a valid URDF"),
        (
            urdf(&["a", "b"], &[joint("j", "a", "nope", "revolute")]),
            "child link \"nope\", which is not defined",
        ),
        (
            urdf(
                &["a", "b"],
                &[
                    joint("j1", "a", "b", "revolute"),
                    joint("j2", "b", "a", "revolute"),
                ],
            ),
            "loop",
        ),
        (
            urdf(&["a", "b"], &[joint("j", "a", "b", "fixed")]),
            "no movable joint",
        ),
        (
            urdf(&["a", "b"], &[joint("j", "a", "b", "floating")]),
            "cannot use",
        ),
        (
            urdf(&["a", "b", "c"], &[joint("j", "a", "b", "revolute")]),
            "2 root links",
        ),
        (
            urdf(
                &["a", "b", "c"],
                &[
                    joint("j1", "a", "b", "revolute"),
                    joint("j2", "c", "b", "revolute"),
                ],
            ),
            "child of two joints",
        ),
    ];
    for (xml, want) in cases {
        let e = Robot::from_urdf_str(&xml, "bad.urdf")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(want) && e.contains("bad.urdf"),
            "{e:?} should say {want:?}"
        );
    }
    assert!(Robot::builtin("r2d2")
        .unwrap_err()
        .to_string()
        .contains("planar7"));
    assert!(Robot::from_urdf_file(std::path::Path::new("/nonexistent.urdf")).is_err());
}

#[test]
fn tip_link_option_and_prismatic_joint() {
    let xml = urdf(
        &["a", "b", "c", "d"],
        &[
            joint("j1", "a", "b", "revolute"),
                r#"<joint name="slide" type="prismatic"><origin xyz="1 0 0"/><parent link="b"/><child link="c"/>
                   <axis xyz="1 0 0"/><limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>"#
            .to_string(),
            joint("j3", "a", "d", "revolute"),
        ],
    );
    let r = Robot::from_urdf_str(&xml, "t.urdf").unwrap();
    assert_eq!(r.joint_names(), &["j1".to_string(), "slide".to_string()]);
    let p = r.fk(&[std::f64::consts::FRAC_PI_2, 0.25]).unwrap();
    assert!((p - Vector3::new(0.0, 1.25, 0.0)).norm() < 1e-12);
    let r = Robot::from_urdf_str_to(&xml, "t.urdf", Some("d")).unwrap();
    assert_eq!(r.dof(), 1);
}

mod via_points {
    use modpol::sim::planner::{via_point_demos, ViaPointSpec};
    use modpol::sim::robot::Robot;

    fn std_of(xs: &[f64]) -> f64 {
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
    }

    #[test]
    fn demos_pass_the_via_point_and_target_with_minimum_intervention() {
        let robot = Robot::builtin("planar7").unwrap();
        let spec = ViaPointSpec::default();
        let mut rng = modpol::rng::from_seed(7);
        let demos = via_point_demos(&robot, &spec, 20, &mut rng).unwrap();
        assert_eq!(demos.len(), 20);
        let (tv, pv) = spec.via[0];
        let kv = (tv / spec.dt).round() as usize;
        let mut ee = [Vec::new(), Vec::new()];
        let mut joints = vec![Vec::new(); 7];
        for d in &demos {
            assert_eq!(d.len(), 101);
            let q_via: Vec<f64> = d.positions().row(kv).iter().copied().collect();
            let x = robot.fk(&q_via).unwrap();
            assert!(((x.x - pv[0]).powi(2) + (x.y - pv[1]).powi(2)).sqrt() < 5e-3);
            let q_end: Vec<f64> = d.positions().row(100).iter().copied().collect();
            let xe = robot.fk(&q_end).unwrap();
            let err = ((xe.x - spec.target[0]).powi(2) + (xe.y - spec.target[1]).powi(2)).sqrt();
            assert!(err < 5e-3);
            // Starts at q0 and ends at rest.
            assert!(d.given_velocities().unwrap().row(100).amax() < 1e-6);
            // Mid-way between the constraints the end effector is free to vary.
            let q_mid: Vec<f64> = d.positions().row(60).iter().copied().collect();
            let xm = robot.fk(&q_mid).unwrap();
            ee[0].push(xm.x);
            ee[1].push(xm.y);
            for (j, q) in q_via.iter().enumerate() {
                joints[j].push(*q);
            }
        }
        let joint_sd = joints.iter().map(|j| std_of(j)).sum::<f64>() / 7.0;
        // Task-space spread at the via-point is ~0 (< 5 mm by construction);
        // joint spread must be large: at least 0.05 rad on average.
        assert!(joint_sd > 0.05, "joint std at the via-point {joint_sd}");
        // The end effector does vary away from the constraints (the demos differ).
        assert!(std_of(&ee[0]) + std_of(&ee[1]) > 0.01);
        // Same seed, same demos.
        let again = via_point_demos(&robot, &spec, 20, &mut modpol::rng::from_seed(7)).unwrap();
        assert_eq!(again, demos);
    }

    #[test]
    fn demos_for_a_late_via_point_and_other_seeds() {
        // Set B of the experiment: the via-point at t = 0.75 s.
        let robot = Robot::builtin("planar7").unwrap();
        let spec = ViaPointSpec {
            via: vec![(0.75, [0.6, 0.9])],
            ..Default::default()
        };
        for seed in [1, 2] {
            let demos =
                via_point_demos(&robot, &spec, 10, &mut modpol::rng::from_seed(seed)).unwrap();
            for d in &demos {
                let q: Vec<f64> = d.positions().row(75).iter().copied().collect();
                let x = robot.fk(&q).unwrap();
                assert!(((x.x - 0.6).powi(2) + (x.y - 0.9).powi(2)).sqrt() < 5e-3);
            }
        }
    }

    #[test]
    fn bad_specs_are_errors() {
        let robot = Robot::builtin("planar7").unwrap();
        let mut rng = modpol::rng::from_seed(1);
        assert!(via_point_demos(&robot, &ViaPointSpec::default(), 0, &mut rng).is_err());
        let far = ViaPointSpec {
            target: [5.0, 0.0],
            ..Default::default()
        };
        let e = via_point_demos(&robot, &far, 1, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(e.contains("reachable"), "{e}");
        let late = ViaPointSpec {
            via: vec![(1.5, [0.5, 0.5])],
            ..Default::default()
        };
        assert!(via_point_demos(&robot, &late, 1, &mut rng).is_err());
    }
}

mod script {
    use modpol::Runtime;

    fn err_of(rt: &mut Runtime, src: &str) -> String {
        match rt.eval(src) {
            Ok(v) => panic!("expected an error from {src:?}, got {v:?}"),
            Err(e) => e.message,
        }
    }

    #[test]
    fn robot_kinematics_from_a_script() {
        let mut rt = Runtime::new();
        let v = rt
            .eval(
                r#"
                let r = robot("planar7");
                let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7];
                let p = r.fk(q);
                let h = r.fk_pose(q);
                let j = r.jacobian(q);
                let res = r.ik([0.8, 0.7], [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]);
                let bad = r.ik([4, 0], [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]);
                [r.dof(), p[0], h.get(0, 3), j.rows(), j.cols(), res.converged, bad.converged,
                 r.link_positions(q).rows(), r.joint_names()[6], robot("kuka_lwr4").dof(),
                 r.fk(res.q)[1], r.limits().get(0, 1)]
                "#,
            )
            .unwrap()
            .into_array()
            .unwrap();
        assert_eq!(v[0].as_int().unwrap(), 7);
        let x: f64 = (1..=7)
            .map(|i| 0.25 * (0.1 * (i * (i + 1) / 2) as f64).cos())
            .sum();
        assert!((v[1].as_float().unwrap() - x).abs() < 1e-12);
        assert!((v[2].as_float().unwrap() - x).abs() < 1e-12);
        assert_eq!(v[3].as_int().unwrap(), 6);
        assert_eq!(v[4].as_int().unwrap(), 7);
        assert!(v[5].as_bool().unwrap());
        assert!(!v[6].as_bool().unwrap());
        assert_eq!(v[7].as_int().unwrap(), 9);
        assert_eq!(v[8].clone().into_string().unwrap(), "joint7");
        assert_eq!(v[9].as_int().unwrap(), 7);
        assert!((v[10].as_float().unwrap() - 0.7).abs() < 1e-4);
        assert_eq!(v[11].as_float().unwrap(), 2.9);
    }

    #[test]
    fn via_point_demos_and_plot_arm_from_a_script() {
        let dir = tempfile::tempdir().unwrap();
        let svg = dir.path().join("arm.svg");
        let mut rt = Runtime::new();
        let v = rt
            .eval(&format!(
                r#"
                let r = robot("planar7");
                let ds = via_point_demos(r, #{{ n: 3, via_time: 0.5, via_point: [0.7, 0.9], target: [0.3, 1.1], seed: 3 }});
                let again = via_point_demos(r, #{{ n: 3, via_time: 0.5, via_point: [0.7, 0.9], target: [0.3, 1.1], seed: 3 }});
                plot_arm(r, ds, "{}", #{{ every: 10, points: [[0.7, 0.9], [0.3, 1.1]] }});
                [ds.len(), r.fk(ds[1].at(0.5))[0], r.fk(ds[2].at(1.0))[1], ds[0].positions() == again[0].positions()]
                "#,
                svg.display()
            ))
            .unwrap()
            .into_array()
            .unwrap();
        assert_eq!(v[0].as_int().unwrap(), 3);
        assert!((v[1].as_float().unwrap() - 0.7).abs() < 5e-3);
        assert!((v[2].as_float().unwrap() - 1.1).abs() < 5e-3);
        assert!(v[3].as_bool().unwrap());
        crate::pictures::assert_svg(&svg, 10);
    }

    #[test]
    fn bad_robot_input_is_a_clear_script_error() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.urdf");
        std::fs::write(
            &bad,
            r#"<robot name="b"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="ghost"/></joint></robot>"#,
        )
        .unwrap();
        let xml = dir.path().join("broken.urdf");
        std::fs::write(&xml, "<robot name=\"b\"><link").unwrap();
        let mut rt = Runtime::new();
        let _ = rt.eval("let r = robot(\"planar7\");").unwrap();
        let cases = [
            (
                format!("robot(\"{}\")", bad.display()),
                "names child link \"ghost\", which is not defined".to_string(),
            ),
            (
                format!("robot(\"{}\")", xml.display()),
                "not a valid URDF".to_string(),
            ),
            ("robot(\"nope.urdf\")".into(), "nope.urdf".into()),
            ("r.fk([1, 2])".into(), "must have 7 entries".into()),
            (
                "r.ik([1, 2, 3, 4], [0, 0, 0, 0, 0, 0, 0])".into(),
                "[x, y] or [x, y, z]".into(),
            ),
            (
                "via_point_demos(r, #{ n: 0 })".into(),
                "n >= 1 demonstrations, got 0".into(),
            ),
            (
                "via_point_demos(r, #{ n: 1, via_time: [0.2, 0.4], via_point: [0.5, 0.5] })".into(),
                "2 via times but 1 via points".into(),
            ),
            (
                "via_point_demos(r, #{ m: 1 })".into(),
                "accepted options are".into(),
            ),
            (
                "plot_arm(r, [], \"x.svg\")".into(),
                "at least one trajectory, got 0".into(),
            ),
            (
                "plot_arm(r, [trajectory([0, 1], [[0], [1]])], \"x.svg\")".into(),
                "1 degrees of freedom, but the robot has 7".into(),
            ),
        ];
        for (src, want) in cases {
            let e = err_of(&mut rt, &src);
            assert!(e.contains(&want), "{src}: {e:?} should contain {want:?}");
            assert!(e.starts_with("<eval>:1:"), "{e}");
        }
    }
}
