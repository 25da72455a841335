//! Robots in scripts: `robot(path_or_builtin)` and its kinematics (`dof`,
//! `joint_names`, `limits`, `fk`, `fk_pose`, `link_positions`, `jacobian`,
//! `ik`), the via-point demonstration generator `via_point_demos`, and
//! `plot_arm`.
//!
//! Conventions: joint vectors are Vectors or arrays; `fk_pose` is the 4×4
//! homogeneous transform of the end-effector frame in the base frame;
//! `link_positions` is a (dof + 2) × 3 Matrix (base, each joint, tip); `ik`
//! returns `#{ q, error, converged, iterations }` and accepts a 2-D target
//! (z = 0) for planar arms.

use super::core::{err, guard, vector, Opts, RResult, Registrar, ScriptEnv};
use super::trajectory::trajectories;
use crate::math::{Matrix, Vector};
use crate::plot::arm::{plot_arm, ArmPlot};
use crate::sandbox::Access;
use crate::sim::planner::{via_point_demos, ViaPointSpec};
use crate::sim::robot::{IkOptions, Robot};
use rhai::{Array, Dynamic, ImmutableString, Map, INT};

fn joints(r: &Robot, q: &Dynamic, what: &str) -> RResult<Vec<f64>> {
    let v = vector(q, what)?;
    if v.len() != r.dof() {
        return Err(err(format!(
            "{what} must have {} entries (one per joint of {}), got {}",
            r.dof(),
            r.name(),
            v.len()
        )));
    }
    Ok(v.as_slice().to_vec())
}

/// `robot(path_or_name, opts)`: a built-in name needs no file; a path passes
/// the runtime's file gate before it is read.
fn open(env: &ScriptEnv, path: &str, map: &Map) -> RResult<Robot> {
    let o = Opts::new(map, "robot", &["tip"])?;
    let tip = o.string_opt("tip")?;
    let xml = match crate::sim::robot::BUILTIN.iter().find(|(n, _)| *n == path) {
        Some(_) if tip.is_none() => return Ok(Robot::builtin(path)?),
        Some((_, xml)) => xml.to_string(),
        None => {
            let file = env.gate("robot", path, Access::Read)?;
            std::fs::read_to_string(&file).map_err(|e| crate::Error::io(path, e))?
        }
    };
    Ok(Robot::from_urdf_str_to(&xml, path, tip.as_deref())?)
}

fn point2(d: &Dynamic, what: &str) -> RResult<[f64; 2]> {
    let v = vector(d, what)?;
    if v.len() != 2 {
        return Err(err(format!(
            "{what} must be an [x, y] point, got {} numbers",
            v.len()
        )));
    }
    Ok([v[0], v[1]])
}

/// `via_point` as one [x, y] or an array of them; `via_time` as one number or an array.
fn via_list(o: &Opts) -> RResult<Vec<(f64, [f64; 2])>> {
    let (Some(tv), Some(pv)) = (o.get("via_time"), o.get("via_point")) else {
        if o.has("via_time") || o.has("via_point") {
            return Err(err("via_point_demos: give both `via_time` and `via_point`"));
        }
        return Ok(ViaPointSpec::default().via);
    };
    let times: Vec<f64> = vector(tv, "via_point_demos: option `via_time`")?
        .iter()
        .copied()
        .collect();
    let points: Vec<[f64; 2]> = match pv.clone().try_cast::<Array>() {
        Some(a)
            if a.first()
                .is_some_and(|x| x.is::<Array>() || x.is::<Vector>()) =>
        {
            a.iter()
                .enumerate()
                .map(|(i, p)| point2(p, &format!("via_point_demos: via_point[{i}]")))
                .collect::<RResult<_>>()?
        }
        _ => vec![point2(pv, "via_point_demos: option `via_point`")?],
    };
    if times.len() != points.len() {
        return Err(err(format!(
            "via_point_demos: {} via times but {} via points",
            times.len(),
            points.len()
        )));
    }
    Ok(times.into_iter().zip(points).collect())
}

fn demos(robot: &Robot, map: &Map, seed: u64) -> RResult<Array> {
    let o = Opts::new(
        map,
        "via_point_demos",
        &[
            "n",
            "via_time",
            "via_point",
            "target",
            "duration",
            "dt",
            "noise",
            "noise_width",
            "q0",
            "seed",
        ],
    )?;
    let d = ViaPointSpec::default();
    let spec = ViaPointSpec {
        duration: o.positive("duration", d.duration)?,
        dt: o.positive("dt", d.dt)?,
        q0: o.floats_opt("q0")?,
        via: via_list(&o)?,
        target: match o.get("target") {
            Some(t) => point2(t, "via_point_demos: option `target`")?,
            None => d.target,
        },
        noise: o.f64("noise", d.noise)?,
        noise_width: o.positive("noise_width", d.noise_width)?,
    };
    let n = o.usize("n", 10)?;
    let mut rng = crate::rng::from_seed(seed);
    Ok(via_point_demos(robot, &spec, n, &mut rng)?
        .into_iter()
        .map(Dynamic::from)
        .collect())
}

fn ik(r: &Robot, target: &Dynamic, q0: &Dynamic, map: &Map) -> RResult<Map> {
    let o = Opts::new(map, "ik", &["tolerance", "max_iterations", "damping"])?;
    let d = IkOptions::default();
    let opts = IkOptions {
        tolerance: o.positive("tolerance", d.tolerance)?,
        max_iterations: o.usize("max_iterations", d.max_iterations)?,
        damping: o.positive("damping", d.damping)?,
    };
    let t = vector(target, "ik: target")?;
    let t = match t.len() {
        2 => nalgebra::Vector3::new(t[0], t[1], 0.0),
        3 => nalgebra::Vector3::new(t[0], t[1], t[2]),
        n => {
            return Err(err(format!(
                "ik: target must be [x, y] or [x, y, z], got {n} numbers"
            )))
        }
    };
    let q0 = joints(r, q0, "ik: q0")?;
    let res = r.ik(&t, &q0, &opts)?;
    let mut m = Map::new();
    m.insert("q".into(), Dynamic::from(Vector::from_vec(res.q)));
    m.insert("error".into(), Dynamic::from_float(res.error));
    m.insert("converged".into(), Dynamic::from_bool(res.converged));
    m.insert(
        "iterations".into(),
        Dynamic::from_int(res.iterations as INT),
    );
    Ok(m)
}

fn arm(env: &ScriptEnv, robot: &Robot, trajs: &Dynamic, path: &str, map: &Map) -> RResult<()> {
    let file = env.gate("plot_arm", path, Access::Write)?;
    let o = Opts::new(map, "plot_arm", &["every", "points", "title"])?;
    let ts = trajectories(trajs, "plot_arm: trajs")?;
    let mut opts = ArmPlot {
        every: o.usize_opt("every")?,
        ..Default::default()
    };
    if let Some(p) = o.get("points") {
        let a = p
            .clone()
            .try_cast::<Array>()
            .ok_or_else(|| err("plot_arm: option `points` must be an array of [x, y] points"))?;
        opts.points = a
            .iter()
            .enumerate()
            .map(|(i, p)| point2(p, &format!("plot_arm: points[{i}]")))
            .collect::<RResult<_>>()?;
    }
    if let Some(t) = o.string_opt("title")? {
        opts.title = t;
    }
    Ok(plot_arm(robot, &ts, &file, &opts)?)
}

fn describe(r: &Robot) -> String {
    format!(
        "Robot({}, {} joints, tip {})",
        r.name(),
        r.dof(),
        r.tip_link()
    )
}

/// Register this domain's functions.
pub fn register(r: &mut Registrar) {
    r.domain("robots");
    r.ty::<Robot>("Robot");
    let env = r.env();
    r.func(
        "robot",
        "robot(path_or_name) -> Robot",
        "load a URDF file or a built-in robot (\"planar7\", \"kuka_lwr4\", \"barrett_wam\"); chain root → deepest leaf",
        move |p: ImmutableString| -> RResult<Robot> {
            guard(|| open(&env, p.as_str(), &Map::new()))
        },
    );
    let env = r.env();
    r.func(
        "robot",
        "robot(path_or_name, #{ tip })",
        "load a robot whose chain ends at the link named `tip`",
        move |p: ImmutableString, m: Map| -> RResult<Robot> {
            guard(|| open(&env, p.as_str(), &m))
        },
    );
    r.func(
        "dof",
        "r.dof() -> int",
        "number of movable joints",
        |r: &mut Robot| -> INT { r.dof() as INT },
    );
    r.func(
        "joint_names",
        "r.joint_names() -> [string]",
        "the movable joints, base to tip",
        |r: &mut Robot| -> Array { r.joint_names().iter().cloned().map(Dynamic::from).collect() },
    );
    r.func(
        "limits",
        "r.limits() -> Matrix",
        "dof × 2: lower and upper joint limits (±inf for continuous joints)",
        |r: &mut Robot| -> Matrix {
            let l = r.limits();
            Matrix::from_fn(l.len(), 2, |i, j| if j == 0 { l[i].0 } else { l[i].1 })
        },
    );
    r.func(
        "velocity_limits",
        "r.velocity_limits() -> Vector",
        "joint velocity limits",
        |r: &mut Robot| -> Vector { Vector::from_column_slice(r.velocity_limits()) },
    );
    r.func(
        "fk",
        "r.fk(q) -> Vector",
        "end-effector position [x, y, z] in the base frame",
        |r: &mut Robot, q: Dynamic| -> RResult<Vector> {
            guard(|| {
                let p = r.fk(&joints(r, &q, "fk: q")?)?;
                Ok(Vector::from_column_slice(p.as_slice()))
            })
        },
    );
    r.func(
        "fk_pose",
        "r.fk_pose(q) -> Matrix",
        "4×4 homogeneous transform of the end-effector frame in the base frame",
        |r: &mut Robot, q: Dynamic| -> RResult<Matrix> {
            guard(|| {
                let h = r.fk_pose(&joints(r, &q, "fk_pose: q")?)?.to_homogeneous();
                Ok(Matrix::from_fn(4, 4, |i, j| h[(i, j)]))
            })
        },
    );
    r.func(
        "link_positions",
        "r.link_positions(q) -> Matrix",
        "(dof + 2) × 3: the base, each joint and the tip, for drawing",
        |r: &mut Robot, q: Dynamic| -> RResult<Matrix> {
            guard(|| {
                let pts = r.link_positions(&joints(r, &q, "link_positions: q")?)?;
                Ok(Matrix::from_fn(pts.len(), 3, |i, j| pts[i][j]))
            })
        },
    );
    r.func(
        "jacobian",
        "r.jacobian(q) -> Matrix",
        "6 × dof geometric Jacobian: linear rows 0..3, angular rows 3..6",
        |r: &mut Robot, q: Dynamic| -> RResult<Matrix> {
            guard(|| Ok(r.jacobian(&joints(r, &q, "jacobian: q")?)?))
        },
    );
    r.func(
        "ik",
        "r.ik(target, q0, #{ tolerance, max_iterations, damping }) -> map",
        "damped least squares within the joint limits: #{ q, error, converged, iterations }",
        |r: &mut Robot, t: Dynamic, q0: Dynamic, m: Map| -> RResult<Map> {
            guard(|| ik(r, &t, &q0, &m))
        },
    );
    r.func(
        "ik",
        "r.ik(target, q0) -> map",
        "inverse kinematics for a position ([x, y] for planar arms)",
        |r: &mut Robot, t: Dynamic, q0: Dynamic| -> RResult<Map> {
            guard(|| ik(r, &t, &q0, &Map::new()))
        },
    );
    r.display::<Robot>(
        "r",
        "a robot prints as its name, joint count and tip link",
        |r| describe(r),
        |r| describe(r),
    );

    let env = r.env();
    r.func(
        "via_point_demos",
        "via_point_demos(robot, #{ n, via_time, via_point, target, duration, dt, noise, noise_width, q0, seed }) -> [Trajectory]",
        "demonstrations from a stochastic minimum-intervention controller that passes the via-point(s) and ends at rest at the target",
        move |r: Robot, m: Map| -> RResult<Array> {
            guard(|| {
                let o = Opts::new(&m, "via_point_demos", &[
                    "n", "via_time", "via_point", "target", "duration", "dt", "noise",
                    "noise_width", "q0", "seed",
                ])?;
                let seed = env.seed_from(&o, "seed")?;
                demos(&r, &m, seed)
            })
        },
    );

    r.domain("plots");
    let env = r.env();
    r.func(
        "plot_arm",
        "plot_arm(robot, trajs, path, #{ every, points, title })",
        "top view of the arm's postures every few steps with the end-effector paths; `points` marks [x, y] points",
        move |r: Robot, t: Dynamic, p: ImmutableString, m: Map| -> RResult<()> {
            guard(|| arm(&env, &r, &t, p.as_str(), &m))
        },
    );
    let env = r.env();
    r.func(
        "plot_arm",
        "plot_arm(robot, trajs, path)",
        "plot_arm with about 10 postures per movement",
        move |r: Robot, t: Dynamic, p: ImmutableString| -> RResult<()> {
            guard(|| arm(&env, &r, &t, p.as_str(), &Map::new()))
        },
    );
}
