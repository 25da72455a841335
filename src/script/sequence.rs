//! Movement sequences in scripts: `sequence([d1, d2, ...], #{ names, select,
//! dof_names })` exposes the learning core's [`Sequence`]: each part starts
//! from the position and velocity at which the previous one ended, one θ runs
//! over the parts (`seq.params()`, `seq.with_params(θ)`, `seq.param_names()`
//! with part-prefixed names) and `seq.rollout(#{ dt, start, start_vel,
//! horizon })` gives one trajectory, which plots and tasks take like any
//! other. A part is a DMP (θ: its `select`ed parameters, default goal,
//! goal_vel, tau), a ProMP (θ: its mean weights; it follows its own mean, so
//! its start is not imposed) or another sequence.

use super::core::{count, err, guard, type_name, vector, Opts, RResult, Registrar};
use crate::math::Vector;
use crate::primitives::dmp::{Dmp, DmpParam};
use crate::primitives::movement::{
    Movement, Parameterized, Part, Selected, Sequence, State, TimeGrid,
};
use crate::primitives::promp::ProMp;
use crate::primitives::trajectory::Trajectory;
use rhai::{Array, Dynamic, Map, INT};
use std::sync::Arc;

/// A [`Sequence`] as a script value, with the position its rollouts start
/// from by default: the first part's own start (a DMP's start, a ProMP's mean
/// at t = 0), at rest.
#[derive(Clone, Debug)]
pub struct ScriptSequence {
    seq: Sequence,
    start: Vector,
}

impl ScriptSequence {
    /// The sequence.
    pub fn sequence(&self) -> &Sequence {
        &self.seq
    }
    /// Where rollouts start unless told otherwise.
    pub fn default_start(&self) -> &Vector {
        &self.start
    }
}

/// Output step of a rollout without `dt` (s).
const DEFAULT_DT: f64 = 0.01;
/// As for a DMP's rollout: more samples than this are refused up front.
const MAX_STEPS: f64 = 1e7;

fn selection(o: &Opts) -> RResult<Vec<DmpParam>> {
    match o.strings_opt("select")? {
        None => Ok(super::dmp::DEFAULT_SELECT.to_vec()),
        Some(names) if names.is_empty() => Err(err(
            "sequence: option `select` is empty; choose from \"goal\", \"goal_vel\", \"tau\", \"weights\"",
        )),
        Some(names) => names
            .iter()
            .map(|n| DmpParam::parse(n).map_err(|e| err(format!("sequence: {e}"))))
            .collect(),
    }
}

/// One part from a script value: (the part, its own start position).
fn part(x: &Dynamic, i: usize, select: &[DmpParam]) -> RResult<(Arc<dyn Part>, Vector)> {
    if let Some(d) = x.read_lock::<Dmp>() {
        let start = d.start().clone();
        return Ok((Arc::new(Selected::new(d.clone(), select.to_vec())), start));
    }
    if let Some(p) = x.read_lock::<ProMp>() {
        let start = p.mean(0.0)?;
        let all: Vec<usize> = (0..p.dof()).collect();
        return Ok((Arc::new(Selected::new(p.clone(), all)), start));
    }
    if let Some(s) = x.read_lock::<ScriptSequence>() {
        return Ok((Arc::new(s.seq.clone()), s.start.clone()));
    }
    Err(err(format!(
        "sequence: parts[{i}] must be a movement (a DMP, a ProMP or a sequence), got {}",
        type_name(x)
    )))
}

fn make(parts: &Dynamic, map: &Map) -> RResult<ScriptSequence> {
    let o = Opts::new(map, "sequence", &["names", "select", "dof_names"])?;
    let list = parts.clone().try_cast::<Array>().ok_or_else(|| {
        err(format!(
            "sequence: the parts must be an array of movements (DMPs, ProMPs, sequences), got {}",
            type_name(parts)
        ))
    })?;
    if list.is_empty() {
        return Err(err(
            "sequence needs at least one movement, got an empty array",
        ));
    }
    let names = match o.strings_opt("names")? {
        None => (0..list.len()).map(|k| format!("part{k}")).collect(),
        Some(n) if n.len() != list.len() => {
            return Err(err(format!(
                "sequence: option `names` needs one name per part: {} parts but {} names",
                list.len(),
                n.len()
            )))
        }
        Some(n) => n,
    };
    if let Some(bad) = names.iter().find(|n| n.is_empty() || n.contains('.')) {
        return Err(err(format!(
            "sequence: part names must be non-empty and without `.` (it separates the part from the parameter in θ's names), got \"{bad}\""
        )));
    }
    let select = selection(&o)?;
    let mut built = Vec::with_capacity(list.len());
    let mut start = Vector::zeros(0);
    for (i, (x, name)) in list.iter().zip(&names).enumerate() {
        let (p, s) = part(x, i, &select)?;
        if i == 0 {
            start = s;
        }
        built.push((name.clone(), p));
    }
    let mut seq = Sequence::new(built).map_err(|e| err(format!("sequence: {e}")))?;
    if let Some(d) = o.strings_opt("dof_names")? {
        seq = seq
            .with_dof_names(d)
            .map_err(|e| err(format!("sequence: option `dof_names`: {e}")))?;
    }
    Ok(ScriptSequence { seq, start })
}

fn rollout(s: &ScriptSequence, map: &Map) -> RResult<Trajectory> {
    let o = Opts::new(map, "rollout", &["dt", "start", "start_vel", "horizon"])?;
    let dof = s.seq.dof();
    let dt = o.f64("dt", DEFAULT_DT)?;
    let horizon = o.f64("horizon", f64::INFINITY)?;
    let grid = TimeGrid { dt, horizon };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(err(format!(
            "rollout: option `dt` must be a positive number of seconds, got {dt}"
        )));
    }
    if horizon.is_nan() || horizon <= 0.0 {
        return Err(err(format!(
            "rollout: option `horizon` must be a positive number of seconds, got {horizon}"
        )));
    }
    // Every part's samples are joined into one trajectory: refuse a grid the
    // machine cannot hold before any part allocates it.
    let steps = (s.seq.duration().min(horizon) / dt).round() + s.seq.parts().len() as f64;
    if steps > MAX_STEPS {
        return Err(err(format!(
            "rollout: a sequence of {} s with dt = {dt} would take {steps} steps; at most 10 million are allowed",
            s.seq.duration()
        )));
    }
    crate::memory::check("rollout of a sequence", &[steps as usize, 3 * dof + 1], 8)?;
    let check = |v: Option<Vector>, what: &str| -> RResult<Option<Vector>> {
        match v {
            Some(v) if v.len() != dof => Err(err(format!(
                "rollout: option `{what}` needs one entry per degree of freedom ({dof}), got {}",
                v.len()
            ))),
            Some(v) if v.iter().any(|x| !x.is_finite()) => Err(err(format!(
                "rollout: option `{what}` must hold finite numbers, got {v}"
            ))),
            v => Ok(v),
        }
    };
    let position = check(o.vector_opt("start")?, "start")?.unwrap_or_else(|| s.start.clone());
    let velocity = check(o.vector_opt("start_vel")?, "start_vel")?.unwrap_or(Vector::zeros(dof));
    Ok(s.seq.rollout(&State { position, velocity }, &grid)?)
}

fn describe(s: &ScriptSequence) -> String {
    let names: Vec<&str> = s.seq.parts().iter().map(|(n, _)| n.as_str()).collect();
    format!(
        "Sequence({} parts [{}], {} DOF, {} s, {} parameters)",
        names.len(),
        names.join(", "),
        s.seq.dof(),
        s.seq.duration(),
        s.seq.params(&()).len()
    )
}

/// Register this domain's functions.
pub fn register(r: &mut Registrar) {
    r.domain("sequences");
    r.ty::<ScriptSequence>("Sequence");
    r.func(
        "sequence",
        "sequence([d1, d2, ...], #{ names, select, dof_names }) -> Sequence",
        "movements one after the other, each starting from the position and velocity where the previous ended; parts are DMPs (θ: the `select`ed parameters, default goal, goal_vel, tau), ProMPs (θ: mean weights; a ProMP follows its own mean) or sequences; names (default part0, part1, ...) prefix θ's names, dof_names replace DOF indices in them",
        |parts: Dynamic, m: Map| -> RResult<ScriptSequence> { guard(|| make(&parts, &m)) },
    );
    r.func(
        "sequence",
        "sequence([d1, d2, ...]) -> Sequence",
        "a sequence of the movements named part0, part1, ...",
        |parts: Dynamic| -> RResult<ScriptSequence> { guard(|| make(&parts, &Map::new())) },
    );
    r.func(
        "rollout",
        "seq.rollout(#{ dt, start, start_vel, horizon }) -> Trajectory",
        "the parts rolled out in turn on a grid of step dt (default 0.01 s) from start (default the first part's start) and start_vel (default 0); horizon cuts the whole sequence",
        |s: &mut ScriptSequence, m: Map| -> RResult<Trajectory> { guard(|| rollout(s, &m)) },
    );
    r.func(
        "rollout",
        "seq.rollout() -> Trajectory",
        "the sequence from its first part's start, at rest, every 0.01 s",
        |s: &mut ScriptSequence| -> RResult<Trajectory> { guard(|| rollout(s, &Map::new())) },
    );
    r.func(
        "params",
        "seq.params() -> Vector",
        "θ: the parts' θ one after the other",
        |s: &mut ScriptSequence| -> Vector { s.seq.params(&()) },
    );
    r.func(
        "with_params",
        "seq.with_params(theta) -> Sequence",
        "a new sequence with every part's θ set from its slice of theta (the layout of params)",
        |s: &mut ScriptSequence, th: Dynamic| -> RResult<ScriptSequence> {
            guard(|| {
                let theta = vector(&th, "with_params: theta")?;
                Ok(ScriptSequence {
                    seq: s.seq.with_params(&theta, &())?,
                    start: s.start.clone(),
                })
            })
        },
    );
    r.func(
        "param_names",
        "seq.param_names() -> [string]",
        "the name of each entry of params, prefixed by its part: hit.goal[0], hit.tau",
        |s: &mut ScriptSequence| -> Array {
            s.seq
                .param_names(&())
                .into_iter()
                .map(Dynamic::from)
                .collect()
        },
    );
    r.func(
        "part_names",
        "seq.part_names() -> [string]",
        "the parts' names, in order",
        |s: &mut ScriptSequence| -> Array {
            s.seq
                .parts()
                .iter()
                .map(|(n, _)| Dynamic::from(n.clone()))
                .collect()
        },
    );
    r.func(
        "part_duration",
        "seq.part_duration(k) -> float",
        "the duration of part k (from 0): where it ends is the sum of the durations before and its own",
        |s: &mut ScriptSequence, k: Dynamic| -> RResult<f64> {
            guard(|| {
                let k = count(&k, "part_duration: k")?;
                let parts = s.seq.parts();
                parts.get(k).map(|(_, p)| p.duration()).ok_or_else(|| {
                    err(format!(
                        "part_duration: k must be below the number of parts ({}), got {k}",
                        parts.len()
                    ))
                })
            })
        },
    );
    r.func(
        "dof",
        "seq.dof() -> int",
        "number of degrees of freedom",
        |s: &mut ScriptSequence| -> INT { s.seq.dof() as INT },
    );
    r.func(
        "duration",
        "seq.duration() -> float",
        "the parts' durations added up",
        |s: &mut ScriptSequence| -> f64 { s.seq.duration() },
    );
    r.display::<ScriptSequence>(
        "seq",
        "a sequence prints as its parts, DOFs, duration and θ's size",
        |s| describe(s),
        |s| describe(s),
    );
}
