//! DMPs in scripts: `dmp_fit(traj, #{ basis, kind, formulation, alpha, beta, ridge, period })`,
//! `d.rollout(#{ start, goal, goal_vel, tau, dt, duration })`, and the θ
//! interface `d.params`, `d.with_params`, `d.param_names` with
//! `#{ select: [...] }` out of "goal", "goal_vel", "tau", "weights".
//!
//! The default selection is the meta-parameters ["goal", "goal_vel", "tau"]
//! (goal_vel counts only for final_velocity DMPs); select "weights" to learn
//! the shape. Entries come in the order goal, goal_vel, tau, weights whatever
//! the order in `select`.

use super::core::{err, guard, vector, Opts, RResult, Registrar};
use crate::math::Vector;
use crate::primitives::dmp::{Dmp, DmpFormulation, DmpKind, DmpOptions, DmpParam, RolloutSpec};
use crate::primitives::trajectory::Trajectory;
use rhai::{Array, Dynamic, Map, INT};

/// The default θ selection of the script API.
pub const DEFAULT_SELECT: [DmpParam; 3] = [DmpParam::Goal, DmpParam::GoalVel, DmpParam::Tau];

fn fit(traj: &Trajectory, map: &Map) -> RResult<Dmp> {
    let o = Opts::new(
        map,
        "dmp_fit",
        &[
            "basis",
            "kind",
            "formulation",
            "alpha",
            "beta",
            "ridge",
            "period",
        ],
    )?;
    let kind = DmpKind::parse(&o.choice(
        "kind",
        &["discrete", "final_velocity", "rhythmic"],
        "discrete",
    )?)?;
    let formulation = DmpFormulation::parse(&o.choice(
        "formulation",
        &["ijspeert", "pastor"],
        DmpFormulation::default().name(),
    )?)?;
    let alpha = o.positive("alpha", 25.0)?;
    let opts = DmpOptions {
        basis: o.usize("basis", 10)?,
        kind,
        formulation,
        alpha,
        beta: o.positive("beta", alpha / 4.0)?,
        ridge: o.f64("ridge", DmpOptions::default().ridge)?,
    };
    if opts.basis == 0 {
        return Err(err("dmp_fit: option `basis` must be at least 1, got 0"));
    }
    let period = o.f64_opt("period")?;
    if period.is_some() && kind != DmpKind::Rhythmic {
        return Err(err("dmp_fit: option `period` needs kind: \"rhythmic\""));
    }
    Ok(match kind {
        DmpKind::Rhythmic => Dmp::fit_rhythmic(traj, &opts, period)?,
        _ => Dmp::fit(traj, &opts)?,
    })
}

fn spec(map: &Map) -> RResult<RolloutSpec> {
    let o = Opts::new(
        map,
        "rollout",
        &["start", "goal", "goal_vel", "tau", "dt", "duration"],
    )?;
    Ok(RolloutSpec {
        start: o.vector_opt("start")?,
        goal: o.vector_opt("goal")?,
        goal_vel: o.vector_opt("goal_vel")?,
        tau: o.f64_opt("tau")?,
        dt: o.f64_opt("dt")?,
        duration: o.f64_opt("duration")?,
    })
}

fn select(map: &Map, func: &str) -> RResult<Vec<DmpParam>> {
    let o = Opts::new(map, func, &["select"])?;
    match o.strings_opt("select")? {
        None => Ok(DEFAULT_SELECT.to_vec()),
        Some(names) => {
            if names.is_empty() {
                return Err(err(format!(
                    "{func}: option `select` is empty; choose from \"goal\", \"goal_vel\", \"tau\", \"weights\""
                )));
            }
            names
                .iter()
                .map(|n| DmpParam::parse(n).map_err(|e| err(format!("{func}: {e}"))))
                .collect()
        }
    }
}

fn describe(d: &Dmp) -> String {
    format!(
        "DMP({}, {}, {} DOF, {} bases, tau {}, duration {} s)",
        d.kind().name(),
        d.formulation().name(),
        d.dof(),
        d.basis_count(),
        d.tau(),
        d.duration()
    )
}

/// Register this domain's functions.
pub fn register(r: &mut Registrar) {
    r.domain("DMP");
    r.ty::<Dmp>("DMP")
        .saveable_checked::<Dmp>("DMP", Dmp::validate);
    r.func(
        "dmp_fit",
        "dmp_fit(traj, #{ basis, kind, formulation, alpha, beta, ridge, period }) -> DMP",
        "imitate a demonstration; kind \"discrete\" | \"final_velocity\" | \"rhythmic\"; formulation \"ijspeert\" (forcing × (g − y0): scales and mirrors, vanishes as the goal nears the start) | \"pastor\" (translates, never vanishes) (defaults: 10 bases, ijspeert, alpha 25, beta alpha/4)",
        |t: Trajectory, m: Map| -> RResult<Dmp> { guard(|| fit(&t, &m)) },
    );
    r.func(
        "dmp_fit",
        "dmp_fit(traj) -> DMP",
        "imitate a demonstration with a discrete DMP of 10 bases",
        |t: Trajectory| -> RResult<Dmp> { guard(|| fit(&t, &Map::new())) },
    );
    r.func(
        "rollout",
        "d.rollout(#{ start, goal, goal_vel, tau, dt, duration }) -> Trajectory",
        "integrate the DMP (exactly; velocities filled in); unset options keep the DMP's own values",
        |d: &mut Dmp, m: Map| -> RResult<Trajectory> { guard(|| Ok(d.rollout(&spec(&m)?)?)) },
    );
    r.func(
        "rollout",
        "d.rollout() -> Trajectory",
        "integrate the DMP as fitted",
        |d: &mut Dmp| -> RResult<Trajectory> { guard(|| Ok(d.rollout(&RolloutSpec::default())?)) },
    );
    r.func(
        "params",
        "d.params(#{ select }) -> Vector",
        "θ: the selected parts (\"goal\", \"goal_vel\", \"tau\", \"weights\"; default all but weights)",
        |d: &mut Dmp, m: Map| -> RResult<Vector> {
            guard(|| Ok(d.params(&select(&m, "params")?)))
        },
    );
    r.func(
        "params",
        "d.params() -> Vector",
        "θ of the meta-parameters goal, goal_vel (final_velocity only), tau",
        |d: &mut Dmp| -> Vector { d.params(&DEFAULT_SELECT) },
    );
    r.func(
        "with_params",
        "d.with_params(theta, #{ select }) -> DMP",
        "a new DMP with the selected parts set from θ (the layout of params)",
        |d: &mut Dmp, th: Dynamic, m: Map| -> RResult<Dmp> {
            guard(|| {
                let theta = vector(&th, "with_params: theta")?;
                Ok(d.with_params(&theta, &select(&m, "with_params")?)?)
            })
        },
    );
    r.func(
        "with_params",
        "d.with_params(theta) -> DMP",
        "a new DMP with goal, goal_vel (final_velocity only), tau set from θ",
        |d: &mut Dmp, th: Dynamic| -> RResult<Dmp> {
            guard(|| {
                let theta = vector(&th, "with_params: theta")?;
                Ok(d.with_params(&theta, &DEFAULT_SELECT)?)
            })
        },
    );
    let names = |d: &Dmp, sel: &[DmpParam]| -> Array {
        d.param_names(sel).into_iter().map(Dynamic::from).collect()
    };
    r.func(
        "param_names",
        "d.param_names(#{ select }) -> [string]",
        "the name of each entry of params: goal[d], goal_vel[d], tau, w[d][i]",
        move |d: &mut Dmp, m: Map| -> RResult<Array> {
            guard(|| Ok(names(d, &select(&m, "param_names")?)))
        },
    );
    r.func(
        "param_names",
        "d.param_names() -> [string]",
        "the names of the default θ entries",
        move |d: &mut Dmp| -> Array { names(d, &DEFAULT_SELECT) },
    );
    r.func(
        "dof",
        "d.dof() -> int",
        "number of degrees of freedom",
        |d: &mut Dmp| -> INT { d.dof() as INT },
    );
    r.func(
        "start",
        "d.start() -> Vector",
        "the start position",
        |d: &mut Dmp| -> Vector { d.start().clone() },
    );
    r.func(
        "goal",
        "d.goal() -> Vector",
        "the goal (rhythmic: the centre of the oscillation)",
        |d: &mut Dmp| -> Vector { d.goal().clone() },
    );
    r.func(
        "goal_vel",
        "d.goal_vel() -> Vector",
        "the final velocity (zero unless final_velocity)",
        |d: &mut Dmp| -> Vector { d.goal_vel().clone() },
    );
    r.func(
        "tau",
        "d.tau() -> float",
        "the temporal scaling",
        |d: &mut Dmp| -> f64 { d.tau() },
    );
    r.func(
        "duration",
        "d.duration() -> float",
        "the default rollout duration: tau times the demonstration's",
        |d: &mut Dmp| -> f64 { d.duration() },
    );
    r.func(
        "period",
        "d.period() -> float",
        "the period at the current tau (rhythmic DMPs)",
        |d: &mut Dmp| -> f64 { d.period() },
    );
    r.func(
        "formulation",
        "d.formulation() -> string",
        "\"ijspeert\" or \"pastor\": how the forcing term follows a new start or goal",
        |d: &mut Dmp| -> String { d.formulation().name().to_string() },
    );
    r.func(
        "kind",
        "d.kind() -> string",
        "\"discrete\", \"final_velocity\" or \"rhythmic\"",
        |d: &mut Dmp| -> String { d.kind().name().to_string() },
    );
    r.display::<Dmp>(
        "d",
        "a DMP prints as its kind, DOFs, bases, τ and duration",
        |d| describe(d),
        |d| describe(d),
    );
}
