//! DMP acceptance: imitation, new goals, temporal scaling, the final-velocity
//! variant, rhythmic reproduction over several periods, and the θ interface.

mod pictures;
use modpol::math::{Matrix, Vector};
use modpol::primitives::dmp::{Dmp, DmpKind, DmpOptions, DmpParam, RolloutSpec};
use modpol::primitives::trajectory::Trajectory;
use std::f64::consts::PI;

fn min_jerk(s: f64) -> f64 {
    10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)
}

/// Two DOFs over 1 s, 1001 samples, starting and ending at rest: a
/// minimum-jerk reach with a bump, and a reach that overshoots and returns.
fn stroke_demo() -> Trajectory {
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let pos = Matrix::from_fn(n, 2, |i, d| {
        let s = times[i];
        let bump = (PI * s).sin().powi(2) * (2.0 * PI * s).sin();
        if d == 0 {
            0.2 + 0.8 * min_jerk(s) + 0.3 * bump
        } else {
            -0.5 * min_jerk(s) + 0.4 * (PI * s).sin().powi(4)
        }
    });
    Trajectory::new(times, pos).unwrap()
}

fn rmse_rel(a: &Trajectory, b: &Trajectory) -> f64 {
    let (pa, pb) = (a.positions(), b.positions());
    assert_eq!(pa.shape(), pb.shape());
    let mut worst: f64 = 0.0;
    for d in 0..pa.ncols() {
        let range = pb.column(d).max() - pb.column(d).min();
        let e = (pa.column(d) - pb.column(d)).norm() / (pa.nrows() as f64).sqrt();
        worst = worst.max(e / range);
    }
    worst
}

fn opts(basis: usize, kind: DmpKind) -> DmpOptions {
    DmpOptions {
        basis,
        kind,
        ..DmpOptions::default()
    }
}

#[test]
fn imitation_reproduces_the_demonstration() {
    let demo = stroke_demo();
    let dmp = Dmp::fit(&demo, &opts(30, DmpKind::Discrete)).unwrap();
    let out = dmp.rollout(&RolloutSpec::default()).unwrap();
    assert_eq!(out.len(), demo.len());
    let e = rmse_rel(&out, &demo);
    assert!(e < 0.01, "relative RMSE {e}");
    // With too few bases the bump cannot be represented: the test can fail.
    let coarse = Dmp::fit(&demo, &opts(2, DmpKind::Discrete)).unwrap();
    assert!(rmse_rel(&coarse.rollout(&RolloutSpec::default()).unwrap(), &demo) > 0.01);
    // Velocities are the integrator's own, consistent with the positions.
    let v = out.given_velocities().unwrap();
    let fd = modpol::primitives::trajectory::finite_differences(out.times(), out.positions());
    assert!((v - fd).rows(1, out.len() - 2).amax() < 1e-3);
}

#[test]
fn a_new_goal_is_reached() {
    let dmp = Dmp::fit(&stroke_demo(), &opts(30, DmpKind::Discrete)).unwrap();
    let g = Vector::from_vec(vec![1.7, 0.3]);
    let out = dmp
        .rollout(&RolloutSpec {
            goal: Some(g.clone()),
            duration: Some(1.5),
            ..Default::default()
        })
        .unwrap();
    let last = out.positions().row(out.len() - 1).transpose();
    assert!((&last - &g).amax() < 1e-3, "{last:?}");
    // And a new start.
    let out = dmp
        .rollout(&RolloutSpec {
            start: Some(Vector::from_vec(vec![-0.4, 0.9])),
            goal: Some(g.clone()),
            duration: Some(1.5),
            ..Default::default()
        })
        .unwrap();
    assert!((out.positions()[(0, 1)] - 0.9).abs() < 1e-15);
    let last = out.positions().row(out.len() - 1).transpose();
    assert!((last - g).amax() < 1e-3);
}

#[test]
fn tau_two_doubles_the_duration_along_the_same_path() {
    let dmp = Dmp::fit(&stroke_demo(), &opts(20, DmpKind::Discrete)).unwrap();
    let a = dmp
        .rollout(&RolloutSpec {
            dt: Some(0.002),
            ..Default::default()
        })
        .unwrap();
    let b = dmp
        .rollout(&RolloutSpec {
            tau: Some(2.0),
            dt: Some(0.004),
            ..Default::default()
        })
        .unwrap();
    assert!((b.duration() - 2.0 * a.duration()).abs() < 1e-12);
    assert_eq!(a.len(), b.len());
    assert!((a.positions() - b.positions()).amax() < 1e-9);
    assert!((a.given_velocities().unwrap() - b.given_velocities().unwrap() * 2.0).amax() < 1e-8);
    // The default rollout of a DMP whose θ sets τ = 2 lasts twice as long.
    let slow = dmp
        .with_params(&Vector::from_vec(vec![2.0]), &[DmpParam::Tau])
        .unwrap();
    assert!((slow.duration() - 2.0).abs() < 1e-12);
    assert!((slow.rollout(&RolloutSpec::default()).unwrap().duration() - 2.0).abs() < 1e-12);
}

#[test]
fn final_velocity_variant_ends_at_the_goal_with_the_goal_velocity() {
    // A hitting demo: accelerates and passes x = 1 at t = 1 with velocity 1.5.
    let n = 501;
    let times: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let pos = Matrix::from_fn(n, 1, |i, _| {
        let s = times[i];
        // y(0)=0, y'(0)=0, y(1)=1, y'(1)=1.5: cubic Hermite.
        (3.0 * s * s - 2.0 * s * s * s) + 1.5 * (s * s * s - s * s)
    });
    let demo = Trajectory::new(times, pos).unwrap();
    let dmp = Dmp::fit(&demo, &opts(20, DmpKind::FinalVelocity)).unwrap();
    assert!((dmp.goal_vel()[0] - 1.5).abs() < 1e-2);
    for (g, gd) in [(1.0, 1.5), (1.3, 0.5), (0.8, 2.5), (1.0, -0.5)] {
        let out = dmp
            .rollout(&RolloutSpec {
                goal: Some(Vector::from_element(1, g)),
                goal_vel: Some(Vector::from_element(1, gd)),
                ..Default::default()
            })
            .unwrap();
        let k = out.len() - 1;
        assert!((out.times()[k] - 1.0).abs() < 1e-12);
        let (y, v) = (
            out.positions()[(k, 0)],
            out.given_velocities().unwrap()[(k, 0)],
        );
        assert!((y - g).abs() < 1e-3, "g={g} ġ={gd}: y(T)={y}");
        assert!((v - gd).abs() < 1e-2, "g={g} ġ={gd}: ẏ(T)={v}");
    }
    // A discrete DMP has no goal velocity.
    let d = Dmp::fit(&demo, &opts(20, DmpKind::Discrete)).unwrap();
    let spec = RolloutSpec {
        goal_vel: Some(Vector::from_element(1, 1.0)),
        ..Default::default()
    };
    assert!(d
        .rollout(&spec)
        .unwrap_err()
        .to_string()
        .contains("final_velocity"));
}

fn periodic_demo(periods: f64, period: f64) -> Trajectory {
    let n = (periods * 200.0) as usize + 1;
    let dur = periods * period;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * dur / (n - 1) as f64).collect();
    let pos = Matrix::from_fn(n, 2, |i, d| {
        let w = 2.0 * PI * times[i] / period;
        if d == 0 {
            0.3 + w.sin() + 0.3 * (2.0 * w).cos()
        } else {
            -1.0 + 0.5 * (w + 0.4).cos() + 0.2 * (3.0 * w).sin()
        }
    });
    Trajectory::new(times, pos).unwrap()
}

#[test]
fn rhythmic_dmp_reproduces_several_periods() {
    let demo = periodic_demo(5.0, 0.8);
    let dmp = Dmp::fit(&demo, &opts(25, DmpKind::Rhythmic)).unwrap();
    assert!(
        (dmp.period() - 0.8).abs() < 0.8 * 1e-3,
        "period {}",
        dmp.period()
    );
    let out = dmp.rollout(&RolloutSpec::default()).unwrap();
    let e = rmse_rel(&out, &demo);
    assert!(e < 0.01, "relative RMSE {e}");
    // No drift: the last period is as good as the first.
    let m = out.len();
    let last = (out.positions().rows(m - 200, 200) - demo.positions().rows(m - 200, 200)).amax();
    assert!(last < 0.03, "last period max error {last}");
    // Ten more periods keep the same orbit (periodic with the period).
    let long = dmp
        .rollout(&RolloutSpec {
            duration: Some(12.0),
            dt: Some(0.004),
            ..Default::default()
        })
        .unwrap();
    let p = dmp.period();
    for t in [3.0, 3.3, 3.55] {
        let a = long.at(t).unwrap();
        let b = long.at(t + 10.0 * p).unwrap();
        assert!((a - b).amax() < 1e-3, "t = {t}");
    }
    // A given period works as well, and the goal shifts the centre.
    let given = Dmp::fit_rhythmic(&demo, &opts(25, DmpKind::Rhythmic), Some(0.8)).unwrap();
    let shifted = given
        .rollout(&RolloutSpec {
            goal: Some(given.goal() + Vector::from_vec(vec![1.0, 0.0])),
            duration: Some(4.0),
            ..Default::default()
        })
        .unwrap();
    let tail = shifted
        .positions()
        .rows(shifted.len() - 200, 200)
        .column(0)
        .mean();
    let demo_tail = demo
        .positions()
        .rows(demo.len() - 200, 200)
        .column(0)
        .mean();
    assert!((tail - demo_tail - 1.0).abs() < 0.02);
    // Too short to find a period.
    let short = periodic_demo(0.6, 1.0);
    assert!(Dmp::fit(&short, &opts(10, DmpKind::Rhythmic)).is_err());
}

#[test]
fn with_params_of_params_is_the_identity() {
    let all = [
        DmpParam::Goal,
        DmpParam::GoalVel,
        DmpParam::Tau,
        DmpParam::Weights,
    ];
    for kind in [DmpKind::Discrete, DmpKind::FinalVelocity] {
        let dmp = Dmp::fit(&stroke_demo(), &opts(7, kind)).unwrap();
        for sel in [
            &all[..],
            &[DmpParam::Weights],
            &[DmpParam::Tau, DmpParam::Goal],
        ] {
            let th = dmp.params(sel);
            assert_eq!(th.len(), dmp.param_names(sel).len());
            let back = dmp.with_params(&th, sel).unwrap();
            assert_eq!(back, dmp);
        }
        let names = dmp.param_names(&all);
        let n_gv = if kind == DmpKind::FinalVelocity { 2 } else { 0 };
        assert_eq!(names.len(), 2 + n_gv + 1 + 14);
        assert_eq!(names[0], "goal[0]");
        assert_eq!(names.last().unwrap(), "w[1][6]");
        // Changing θ changes the movement (weights) and the goal.
        let mut th = dmp.params(&[DmpParam::Goal]);
        th[0] += 0.5;
        let moved = dmp.with_params(&th, &[DmpParam::Goal]).unwrap();
        assert!((moved.goal()[0] - dmp.goal()[0] - 0.5).abs() < 1e-15);
        // Wrong length, NaN, tau <= 0.
        assert!(dmp
            .with_params(&Vector::zeros(3), &[DmpParam::Goal])
            .is_err());
        assert!(dmp
            .with_params(&Vector::from_vec(vec![f64::NAN, 0.0]), &[DmpParam::Goal])
            .is_err());
        assert!(dmp
            .with_params(&Vector::from_vec(vec![0.0]), &[DmpParam::Tau])
            .is_err());
    }
}

#[test]
fn bad_input_is_an_error() {
    let demo = stroke_demo();
    let two = Trajectory::new(vec![0.0, 1.0], Matrix::zeros(2, 1)).unwrap();
    assert!(Dmp::fit(&two, &DmpOptions::default()).is_err());
    assert!(Dmp::fit(&demo, &opts(0, DmpKind::Discrete)).is_err());
    let dmp = Dmp::fit(&demo, &DmpOptions::default()).unwrap();
    for spec in [
        RolloutSpec {
            goal: Some(Vector::zeros(3)),
            ..Default::default()
        },
        RolloutSpec {
            tau: Some(-1.0),
            ..Default::default()
        },
        RolloutSpec {
            dt: Some(0.0),
            ..Default::default()
        },
        RolloutSpec {
            duration: Some(f64::NAN),
            ..Default::default()
        },
        RolloutSpec {
            dt: Some(1e-9),
            duration: Some(100.0),
            ..Default::default()
        },
    ] {
        assert!(dmp.rollout(&spec).is_err(), "{spec:?}");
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
    fn dmp_from_a_script() {
        let mut rt = Runtime::new();
        let v = rt
            .eval(
                r#"
                let ts = []; let ps = [];
                // Minimum-jerk reaches: at rest (also in acceleration) at both ends.
                for i in 0..201 { let t = i / 200.0; let s = t * t * t * (10 - 15 * t + 6 * t * t); ts.push(t); ps.push([s, 0.5 * s]); }
                let demo = trajectory(ts, ps);
                let d = dmp_fit(demo, #{ basis: 15, kind: "discrete" });
                let out = d.rollout(#{ goal: [2, 1], duration: 1.5 });
                let last = out.at(1.5);
                let th = d.params(#{ select: ["goal", "tau", "weights"] });
                let same = d.with_params(th, #{ select: ["weights", "tau", "goal"] });
                [last[0], last[1], th.len(), d.param_names().len(), same.params()[2],
                 d.with_params([1, 1, 2]).duration(), d.kind(), out.len()]
                "#,
            )
            .unwrap()
            .into_array()
            .unwrap();
        assert!((v[0].as_float().unwrap() - 2.0).abs() < 1e-3);
        assert!((v[1].as_float().unwrap() - 1.0).abs() < 1e-3);
        assert_eq!(v[2].as_int().unwrap(), 2 + 1 + 30);
        assert_eq!(v[3].as_int().unwrap(), 3); // default: goal (2) + tau
        assert_eq!(v[4].as_float().unwrap(), 1.0);
        assert_eq!(v[5].as_float().unwrap(), 2.0);
        assert_eq!(v[6].clone().into_string().unwrap(), "discrete");
        assert_eq!(v[7].as_int().unwrap(), 301);
        // Saveable.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.json").display().to_string();
        let v = rt
            .eval(&format!(
                r#"save(d, "{p}"); let e = load("{p}"); e.params() == d.params()"#
            ))
            .unwrap();
        assert!(v.as_bool().unwrap());
    }

    #[test]
    fn dmp_script_errors_say_what_was_expected() {
        let mut rt = Runtime::new();
        let _ = rt
            .eval("let demo = trajectory([0, 0.5, 1], [[0], [0.5], [1]]);")
            .unwrap();
        let cases = [
            (
                "dmp_fit(demo, #{ bases: 3 })",
                "accepted options are: basis",
            ),
            ("dmp_fit(demo, #{ kind: \"wavy\" })", "discrete"),
            ("dmp_fit(demo, #{ period: 1 })", "rhythmic"),
            (
                "dmp_fit(demo).rollout(#{ goal: [1, 2] })",
                "one entry per degree of freedom (1)",
            ),
            (
                "dmp_fit(demo).rollout(#{ goal_vel: [1] })",
                "final_velocity",
            ),
            (
                "dmp_fit(demo).with_params([1, 2, 3])",
                "theta must have 2 entries",
            ),
            (
                "dmp_fit(demo).params(#{ select: [\"speed\"] })",
                "\"goal\", \"goal_vel\"",
            ),
            (
                "dmp_fit(demo).rollout(#{ tau: -1 })",
                "tau must be positive",
            ),
            (
                "trajectory([0, 1, 1], [[0], [1], [2]])",
                "times must increase",
            ),
            ("trajectory([0, 1], [[0], [1, 2]])", "rows of equal length"),
        ];
        for (src, want) in cases {
            let e = err_of(&mut rt, src);
            assert!(e.contains(want), "{src}: {e:?} should contain {want:?}");
            assert!(e.starts_with("<eval>:1:"), "{e}");
        }
    }

    #[test]
    fn malformed_csv_files_are_script_errors_naming_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("ragged.csv", "t,q1\n0,1\n1,2,3\n", ":3: expected 2 fields"),
            (
                "nan.csv",
                "t,q1\n0,1\n1,x\n",
                ":3: column `q1` must be a finite number",
            ),
            (
                "no_t.csv",
                "time,q1\n0,1\n",
                ":1: the header has no `t` column",
            ),
            (
                "back.csv",
                "t,q1\n0,1\n2,1\n1,1\n",
                ":4: time must increase",
            ),
            (
                "empty.csv",
                "t,q1\n",
                ":1: the file has a header but no data rows",
            ),
        ];
        let mut rt = Runtime::new();
        for (name, text, want) in cases {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            let e = err_of(&mut rt, &format!("load_demos(\"{}\")", p.display()));
            assert!(
                e.contains(&format!("{name}{want}")),
                "{e:?} should contain {name}{want}"
            );
        }
        // Round trip through save_demos, and a glob over several files.
        let p = dir.path().join("ok1.csv").display().to_string();
        let q = dir.path().join("ok2.csv").display().to_string();
        let g = dir.path().join("ok*.csv").display().to_string();
        let v = rt
            .eval(&format!(
                r#"let a = trajectory([0, 0.1, 0.2], [[1, 2], [3, 4], [5, 6.5]]);
                   save_demos([a, a], "{p}"); save_demos(a, "{q}");
                   let ds = load_demos("{g}");
                   [ds.len(), ds[2].positions() == a.positions(), ds[0].times() == a.times()]"#
            ))
            .unwrap()
            .into_array()
            .unwrap();
        assert_eq!(v[0].as_int().unwrap(), 3);
        assert!(v[1].as_bool().unwrap() && v[2].as_bool().unwrap());
        let e = err_of(
            &mut rt,
            &format!("load_demos(\"{}/none*.csv\")", dir.path().display()),
        );
        assert!(e.contains("no demonstration files match"));
        let e = err_of(&mut rt, "save_demos([], \"x.csv\")");
        assert!(e.contains("at least one trajectory, got 0"), "{e}");
    }

    #[test]
    fn trajectory_plot_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.svg");
        let mut rt = Runtime::new();
        let _ = rt
            .eval(&format!(
                r#"let a = trajectory([0, 0.5, 1], [[0, 1], [0.5, 0], [1, 2]]);
               plot_trajectories([a, a], "{}", #{{ dofs: [1] }});"#,
                p.display()
            ))
            .unwrap();
        let svg = crate::pictures::assert_svg(&p, 10);
        assert!(svg.contains("q2"), "the legend names the plotted DOF");
        let png = dir.path().join("t.png");
        let _ = rt
            .eval(&format!(r#"plot_trajectories(a, "{}");"#, png.display()))
            .unwrap();
        crate::pictures::assert_drawn(&png, None);
        let e = err_of(
            &mut rt,
            &format!(
                r#"plot_trajectories(a, "{}", #{{ dofs: [5] }})"#,
                p.display()
            ),
        );
        assert!(e.contains("degree of freedom 5 does not exist"));
    }
}
