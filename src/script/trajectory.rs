//! Trajectories in scripts: `trajectory(times, positions)`, the queries
//! (`times`, `positions`, `velocities`, `at`, `len`, `dof`, `duration`),
//! demonstration files (`load_demos`, `save_demos`) and `plot_trajectories`.

use super::core::{array_of, err, guard, matrix, num, vector, Opts, RResult, Registrar};
use crate::math::{Matrix, Vector};
use crate::plot::trajectories::{plot_trajectories, TrajectoryPlot};
use crate::primitives::demos::{load_demos_within, save_demos};
use crate::primitives::trajectory::Trajectory;
use crate::sandbox::Access;
use rhai::{Array, Dynamic, ImmutableString, Map, INT};

fn make(times: &Dynamic, pos: &Dynamic, vel: Option<&Dynamic>) -> RResult<Trajectory> {
    let t = vector(times, "trajectory: times")?;
    let p = matrix(pos, "trajectory: positions")?;
    let v = vel
        .map(|v| matrix(v, "trajectory: velocities"))
        .transpose()?;
    Ok(Trajectory::with_velocities(t.as_slice().to_vec(), p, v)?)
}

/// Trajectories from a script array (for the other bindings).
pub fn trajectories(d: &Dynamic, what: &str) -> RResult<Vec<Trajectory>> {
    if let Some(t) = d.clone().try_cast::<Trajectory>() {
        return Ok(vec![t]);
    }
    array_of::<Trajectory>(d, what, "Trajectory")
}

fn describe(t: &Trajectory) -> String {
    format!(
        "Trajectory({} steps, {} DOF, {} s)",
        t.len(),
        t.dof(),
        t.duration()
    )
}

/// Register this domain's functions.
pub fn register(r: &mut Registrar) {
    r.domain("trajectories");
    r.ty::<Trajectory>("Trajectory")
        .saveable_checked::<Trajectory>("Trajectory", Trajectory::validate);
    r.func(
        "trajectory",
        "trajectory(times, positions) -> Trajectory",
        "a sampled movement: increasing times, positions as rows (one column per DOF) or a Matrix",
        |t: Dynamic, p: Dynamic| -> RResult<Trajectory> { guard(|| make(&t, &p, None)) },
    );
    r.func(
        "trajectory",
        "trajectory(times, positions, velocities) -> Trajectory",
        "a sampled movement with given velocities (same shape as the positions)",
        |t: Dynamic, p: Dynamic, v: Dynamic| -> RResult<Trajectory> {
            guard(|| make(&t, &p, Some(&v)))
        },
    );
    r.func(
        "times",
        "tr.times() -> Vector",
        "the sample times",
        |t: &mut Trajectory| -> Vector { Vector::from_column_slice(t.times()) },
    );
    r.func(
        "positions",
        "tr.positions() -> Matrix",
        "positions, rows = times, columns = DOFs",
        |t: &mut Trajectory| -> Matrix { t.positions().clone() },
    );
    r.func(
        "velocities",
        "tr.velocities() -> Matrix",
        "the given velocities, or finite differences (central inside, one-sided at the ends)",
        |t: &mut Trajectory| -> Matrix { t.velocities() },
    );
    r.func(
        "at",
        "tr.at(t) -> Vector",
        "positions at time t, linearly interpolated (the end postures are held outside the movement)",
        |tr: &mut Trajectory, t: Dynamic| -> RResult<Vector> {
            guard(|| Ok(tr.at(num(&t, "at: t")?)?))
        },
    );
    r.func(
        "len",
        "tr.len() -> int",
        "number of time steps",
        |t: &mut Trajectory| -> INT { t.len() as INT },
    );
    r.func(
        "dof",
        "tr.dof() -> int",
        "number of degrees of freedom",
        |t: &mut Trajectory| -> INT { t.dof() as INT },
    );
    r.func(
        "duration",
        "tr.duration() -> float",
        "last time minus first time",
        |t: &mut Trajectory| -> f64 { t.duration() },
    );
    r.display::<Trajectory>(
        "tr",
        "a trajectory prints as its steps, DOFs and duration",
        |t| describe(t),
        |t| describe(t),
    );

    r.domain("files");
    let env = r.env();
    r.func(
        "load_demos",
        "load_demos(path_or_glob) -> [Trajectory]",
        "read CSV demonstrations: header row, a `t` column, optional `demo` column, one column per DOF",
        move |p: ImmutableString| -> RResult<Array> {
            guard(|| {
                Ok(load_demos_within(p.as_str(), env.files())?
                    .into_iter()
                    .map(Dynamic::from)
                    .collect())
            })
        },
    );
    let env = r.env();
    r.func(
        "save_demos",
        "save_demos(trajs, path)",
        "write trajectories as one CSV file (`demo,t,q1,..`) that load_demos reads back",
        move |trajs: Dynamic, p: ImmutableString| -> RResult<()> {
            guard(|| {
                let file = env.gate("save_demos", &p, Access::Write)?;
                let ts = trajectories(&trajs, "save_demos: trajs")?;
                Ok(save_demos(&ts, &file)?)
            })
        },
    );

    r.domain("plots");
    let env = r.env();
    let plot = move |trajs: &Dynamic, path: &str, map: &Map| -> RResult<()> {
        let file = env.gate("plot_trajectories", path, Access::Write)?;
        let o = Opts::new(
            map,
            "plot_trajectories",
            &["dofs", "title", "values", "value_label"],
        )?;
        let ts = trajectories(trajs, "plot_trajectories: trajs")?;
        let dofs = match o.get("dofs") {
            None => None,
            Some(d) => Some(
                vector(d, "plot_trajectories: option `dofs`")?
                    .iter()
                    .map(|&x| {
                        if x >= 0.0 && x.fract() == 0.0 {
                            Ok(x as usize)
                        } else {
                            Err(err(format!(
                                "plot_trajectories: option `dofs` must list DOF numbers from 0, got {x}"
                            )))
                        }
                    })
                    .collect::<RResult<Vec<usize>>>()?,
            ),
        };
        let mut opts = TrajectoryPlot {
            dofs,
            ..Default::default()
        };
        if let Some(t) = o.string_opt("title")? {
            opts.title = t;
        }
        opts.values = o.floats_opt("values")?;
        if let Some(l) = o.string_opt("value_label")? {
            opts.value_label = l;
        }
        Ok(plot_trajectories(&ts, &file, &opts)?)
    };
    let plot2 = plot.clone();
    r.func(
        "plot_trajectories",
        "plot_trajectories(trajs, path, #{ dofs, title, values, value_label })",
        "one panel per DOF with every trajectory's positions over time (PNG or SVG by extension); `values` (one number per trajectory) colours them by viridis with a colour bar labelled `value_label`",
        move |t: Dynamic, p: ImmutableString, m: Map| -> RResult<()> {
            guard(|| plot(&t, p.as_str(), &m))
        },
    );
    r.func(
        "plot_trajectories",
        "plot_trajectories(trajs, path)",
        "plot_trajectories with all DOFs",
        move |t: Dynamic, p: ImmutableString| -> RResult<()> {
            guard(|| plot2(&t, p.as_str(), &Map::new()))
        },
    );
}
