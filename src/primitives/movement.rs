//! Movements as one abstraction (dmpbbo's "parameterizable" trajectories):
//! a [`Movement`] rolls out from a start state on a time grid, a
//! [`Parameterized`] one packs a selection of its parameters into θ and back.
//! `Dmp` (goal, goal velocity, τ, weights: the selection of `dmp_params.rs`),
//! `ProMp` (its mean trajectory; the mean weights of selected DOFs) and a
//! [`Sequence`] of movements implement both. A sequence starts each part from
//! the position and velocity where the previous one ended and spreads one θ
//! over its parts, the names prefixed by the part (`hit.goal[j1]`), so a task
//! takes its θ layout from the movement instead of by hand.

use super::dmp::{Dmp, DmpParam, RolloutSpec};
use super::promp::ProMp;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use std::fmt::Debug;
use std::sync::Arc;

/// A state to start a movement from: joint positions and velocities.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Positions, one per DOF.
    pub position: Vector,
    /// Velocities, one per DOF.
    pub velocity: Vector,
}

impl State {
    /// At rest at `position`.
    pub fn rest(position: Vector) -> Self {
        let n = position.len();
        State {
            position,
            velocity: Vector::zeros(n),
        }
    }
}

/// The output grid of a rollout: a step, and a horizon beyond which the
/// movement is cut (a task's episode length).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeGrid {
    /// Output time step (s); adjusted so that whole steps span the duration.
    pub dt: f64,
    /// The rollout covers [0, min(duration, horizon)].
    pub horizon: f64,
}

impl TimeGrid {
    /// Step `dt`, no horizon.
    pub fn step(dt: f64) -> Self {
        TimeGrid {
            dt,
            horizon: f64::INFINITY,
        }
    }
}

/// Something that produces a joint trajectory from a start state.
pub trait Movement: Debug + Send + Sync {
    /// Degrees of freedom.
    fn dof(&self) -> usize;
    /// The movement's own duration (s).
    fn duration(&self) -> f64;
    /// The movement from `start` on `grid`, velocities filled in; times start at 0.
    fn rollout(&self, start: &State, grid: &TimeGrid) -> Result<Trajectory>;
}

/// A movement whose selected parameters form a vector θ with a name per entry.
pub trait Parameterized: Sized {
    /// What may be selected (e.g. goal and τ of a DMP).
    type Selection: Clone + Debug + Send + Sync;
    /// One name per entry of [`Parameterized::params`], in order.
    fn param_names(&self, select: &Self::Selection) -> Vec<String>;
    /// The selected parameters, packed.
    fn params(&self, select: &Self::Selection) -> Vector;
    /// A copy with the selected parameters replaced by θ (the layout of `params`).
    fn with_params(&self, theta: &Vector, select: &Self::Selection) -> Result<Self>;
}

fn check_start(start: &State, dof: usize) -> Result<()> {
    if start.position.len() != dof || start.velocity.len() != dof {
        return Err(Error::invalid(format!(
            "a movement of {dof} DOFs needs a start state of {dof} positions and velocities, got {} and {}",
            start.position.len(),
            start.velocity.len()
        )));
    }
    Ok(())
}

fn check_grid(grid: &TimeGrid) -> Result<()> {
    if !(grid.dt.is_finite() && grid.dt > 0.0 && grid.horizon > 0.0) {
        return Err(Error::invalid(format!(
            "a rollout grid needs a positive step and horizon, got dt = {} and horizon = {}",
            grid.dt, grid.horizon
        )));
    }
    Ok(())
}

// ------------------------------------------------------------------ DMP ----

impl Movement for Dmp {
    fn dof(&self) -> usize {
        Dmp::dof(self)
    }
    fn duration(&self) -> f64 {
        Dmp::duration(self)
    }
    fn rollout(&self, start: &State, grid: &TimeGrid) -> Result<Trajectory> {
        check_start(start, Dmp::dof(self))?;
        check_grid(grid)?;
        let spec = RolloutSpec {
            dt: Some(grid.dt),
            duration: Some(Dmp::duration(self).min(grid.horizon)),
            ..Default::default()
        };
        self.rollout_from_state(&start.position, &start.velocity, &spec)
    }
}

impl Parameterized for Dmp {
    type Selection = Vec<DmpParam>;
    fn param_names(&self, select: &Vec<DmpParam>) -> Vec<String> {
        Dmp::param_names(self, select)
    }
    fn params(&self, select: &Vec<DmpParam>) -> Vector {
        Dmp::params(self, select)
    }
    fn with_params(&self, theta: &Vector, select: &Vec<DmpParam>) -> Result<Dmp> {
        Dmp::with_params(self, theta, select)
    }
}

// ---------------------------------------------------------------- ProMP ----

impl Movement for ProMp {
    fn dof(&self) -> usize {
        ProMp::dof(self)
    }
    fn duration(&self) -> f64 {
        ProMp::duration(self)
    }
    /// The mean trajectory on the grid. The start state is checked but not
    /// imposed: a ProMP's mean is what it encodes (condition it on a start
    /// state first to move from there).
    fn rollout(&self, start: &State, grid: &TimeGrid) -> Result<Trajectory> {
        check_start(start, ProMp::dof(self))?;
        check_grid(grid)?;
        let d = ProMp::duration(self).min(grid.horizon);
        let steps = (d / grid.dt).round().max(1.0) as usize;
        let times: Vec<f64> = (0..=steps).map(|k| k as f64 * d / steps as f64).collect();
        let pos = self.mean_traj(&times)?;
        let mut vel = Matrix::zeros(times.len(), ProMp::dof(self));
        for (k, &t) in times.iter().enumerate() {
            vel.set_row(k, &self.mean_vel(t)?.transpose());
        }
        Trajectory::with_velocities(times, pos, Some(vel))
    }
}

/// The DOFs of a ProMP whose mean weights form θ (sorted, duplicates and
/// DOFs beyond the ProMP's ignored).
fn promp_dofs(p: &ProMp, select: &[usize]) -> Vec<usize> {
    (0..ProMp::dof(p)).filter(|d| select.contains(d)).collect()
}

impl Parameterized for ProMp {
    /// The DOFs whose mean weights μ_w are selected (the covariance stays).
    type Selection = Vec<usize>;
    fn param_names(&self, select: &Vec<usize>) -> Vec<String> {
        let b = self.basis().len();
        promp_dofs(self, select)
            .into_iter()
            .flat_map(|d| (0..b).map(move |i| format!("mean_w[{d}][{i}]")))
            .collect()
    }
    fn params(&self, select: &Vec<usize>) -> Vector {
        let b = self.basis().len();
        let mu = self.weights().mean();
        let v: Vec<f64> = promp_dofs(self, select)
            .into_iter()
            .flat_map(|d| mu.rows(d * b, b).iter().copied().collect::<Vec<_>>())
            .collect();
        Vector::from_vec(v)
    }
    fn with_params(&self, theta: &Vector, select: &Vec<usize>) -> Result<ProMp> {
        if let Some(d) = select.iter().find(|d| **d >= ProMp::dof(self)) {
            return Err(Error::invalid(format!(
                "the ProMP has {} DOFs, so DOF {d} cannot be selected",
                ProMp::dof(self)
            )));
        }
        let dofs = promp_dofs(self, select);
        let b = self.basis().len();
        if theta.len() != dofs.len() * b || theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "theta must have {} finite entries (the mean weights of DOFs {dofs:?}), got {}",
                dofs.len() * b,
                theta.len()
            )));
        }
        let mut mu = self.weights().mean().clone();
        for (k, d) in dofs.iter().enumerate() {
            mu.rows_mut(d * b, b).copy_from(&theta.rows(k * b, b));
        }
        let w = crate::math::gaussian::Gaussian::unchecked(mu, self.weights().cov().clone())?;
        self.with_weights(w, self.noise().clone())
    }
}

// ------------------------------------------------------------- sequence ----

/// A movement bound to its parameter selection: the object-safe face of
/// `Movement + Parameterized` that a [`Sequence`] holds its parts by.
pub trait Part: Movement {
    /// The names of the part's θ entries.
    fn names(&self) -> Vec<String>;
    /// The part's θ.
    fn theta(&self) -> Vector;
    /// The part with θ replaced.
    fn adapted(&self, theta: &Vector) -> Result<Arc<dyn Part>>;
}

/// A movement with the selection of parameters that θ adapts.
#[derive(Clone, Debug)]
pub struct Selected<M: Parameterized> {
    /// The movement.
    pub movement: M,
    /// Which of its parameters θ holds.
    pub select: M::Selection,
}

impl<M: Parameterized> Selected<M> {
    /// `movement` adapted through `select`.
    pub fn new(movement: M, select: M::Selection) -> Self {
        Selected { movement, select }
    }
}

impl<M: Movement + Parameterized + Clone + 'static> Selected<M> {
    /// This movement as a named part of a [`Sequence`].
    pub fn named(self, name: &str) -> (String, Arc<dyn Part>) {
        (name.to_string(), Arc::new(self))
    }
}

impl<M: Movement + Parameterized + Clone + 'static> Movement for Selected<M> {
    fn dof(&self) -> usize {
        self.movement.dof()
    }
    fn duration(&self) -> f64 {
        self.movement.duration()
    }
    fn rollout(&self, start: &State, grid: &TimeGrid) -> Result<Trajectory> {
        self.movement.rollout(start, grid)
    }
}

impl<M: Movement + Parameterized + Clone + 'static> Part for Selected<M> {
    fn names(&self) -> Vec<String> {
        self.movement.param_names(&self.select)
    }
    fn theta(&self) -> Vector {
        self.movement.params(&self.select)
    }
    fn adapted(&self, theta: &Vector) -> Result<Arc<dyn Part>> {
        Ok(Arc::new(Selected {
            movement: self.movement.with_params(theta, &self.select)?,
            select: self.select.clone(),
        }))
    }
}

/// Movements one after the other: part k + 1 starts from the position and
/// velocity at which part k ended; θ is the parts' θ concatenated, each name
/// prefixed by its part's name (`swing.goal[j1]`). Cheap to clone.
#[derive(Clone, Debug)]
pub struct Sequence {
    parts: Vec<(String, Arc<dyn Part>)>,
    /// Names that replace DOF indices in the parts' names (`goal[0]` → `goal[j1]`).
    dof_names: Option<Vec<String>>,
}

impl Sequence {
    /// The parts in order, each with a name; all must have the same DOFs and
    /// distinct names.
    pub fn new(parts: Vec<(String, Arc<dyn Part>)>) -> Result<Self> {
        let Some(first) = parts.first() else {
            return Err(Error::invalid(
                "a movement sequence needs at least one part",
            ));
        };
        let dof = first.1.dof();
        for (k, (name, p)) in parts.iter().enumerate() {
            if p.dof() != dof {
                return Err(Error::invalid(format!(
                    "every part of a movement sequence needs {dof} DOFs, but part `{name}` has {}",
                    p.dof()
                )));
            }
            if parts[..k].iter().any(|(n, _)| n == name) {
                return Err(Error::invalid(format!(
                    "the parts of a movement sequence need distinct names, `{name}` appears twice"
                )));
            }
        }
        Ok(Sequence {
            parts,
            dof_names: None,
        })
    }

    /// Name the DOFs in θ's names (e.g. by joint): `goal[0]` becomes `goal[j1]`.
    pub fn with_dof_names(mut self, names: Vec<String>) -> Result<Self> {
        if names.len() != self.dof() {
            return Err(Error::invalid(format!(
                "a movement of {} DOFs needs {} DOF names, got {}",
                self.dof(),
                self.dof(),
                names.len()
            )));
        }
        self.dof_names = Some(names);
        Ok(self)
    }

    /// The parts, in order.
    pub fn parts(&self) -> &[(String, Arc<dyn Part>)] {
        &self.parts
    }

    fn rename(&self, name: &str) -> String {
        let Some(names) = &self.dof_names else {
            return name.to_string();
        };
        // The first bracket holds the DOF index in every primitive's names.
        if let (Some(a), Some(b)) = (name.find('['), name.find(']')) {
            if let Ok(d) = name[a + 1..b].parse::<usize>() {
                if let Some(n) = names.get(d) {
                    return format!("{}[{n}]{}", &name[..a], &name[b + 1..]);
                }
            }
        }
        name.to_string()
    }
}

impl Movement for Sequence {
    fn dof(&self) -> usize {
        self.parts[0].1.dof()
    }
    fn duration(&self) -> f64 {
        self.parts.iter().map(|(_, p)| p.duration()).sum()
    }
    /// The parts' rollouts joined: each part's first sample is the previous
    /// part's last (same state), so it is kept once; the parts' times are
    /// shifted to follow each other. The horizon cuts the whole sequence.
    fn rollout(&self, start: &State, grid: &TimeGrid) -> Result<Trajectory> {
        check_grid(grid)?;
        let dof = self.dof();
        let mut times: Vec<f64> = Vec::new();
        let mut pos: Vec<f64> = Vec::new();
        let mut vel: Vec<f64> = Vec::new();
        let mut state = start.clone();
        for (_, part) in &self.parts {
            let shift = times.last().copied().unwrap_or(0.0);
            let left = grid.horizon - shift;
            if !times.is_empty() && left <= 0.0 {
                break;
            }
            let tr = part.rollout(
                &state,
                &TimeGrid {
                    horizon: left,
                    ..*grid
                },
            )?;
            let skip = usize::from(!times.is_empty());
            let t0 = tr.times()[0];
            let (p, v) = (tr.positions(), tr.velocities());
            for k in skip..tr.len() {
                times.push(tr.times()[k] - t0 + shift);
                pos.extend(p.row(k).iter());
                vel.extend(v.row(k).iter());
            }
            let n = tr.len() - 1;
            state = State {
                position: p.row(n).transpose(),
                velocity: v.row(n).transpose(),
            };
        }
        let rows = times.len();
        Trajectory::with_velocities(
            times,
            Matrix::from_row_slice(rows, dof, &pos),
            Some(Matrix::from_row_slice(rows, dof, &vel)),
        )
    }
}

impl Parameterized for Sequence {
    /// The selection lives in the parts ([`Selected`]).
    type Selection = ();
    fn param_names(&self, _: &()) -> Vec<String> {
        self.parts
            .iter()
            .flat_map(|(name, p)| {
                p.names()
                    .into_iter()
                    .map(|n| format!("{name}.{}", self.rename(&n)))
                    .collect::<Vec<_>>()
            })
            .collect()
    }
    fn params(&self, _: &()) -> Vector {
        let all: Vec<f64> = self
            .parts
            .iter()
            .flat_map(|(_, p)| p.theta().iter().copied().collect::<Vec<_>>())
            .collect();
        Vector::from_vec(all)
    }
    fn with_params(&self, theta: &Vector, _: &()) -> Result<Sequence> {
        let sizes: Vec<usize> = self.parts.iter().map(|(_, p)| p.theta().len()).collect();
        let want: usize = sizes.iter().sum();
        if theta.len() != want {
            return Err(Error::invalid(format!(
                "theta must have {want} entries for the movement sequence ({}), got {}",
                self.parts
                    .iter()
                    .zip(&sizes)
                    .map(|((n, _), k)| format!("{n}: {k}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                theta.len()
            )));
        }
        let mut k = 0;
        let mut parts = Vec::with_capacity(self.parts.len());
        for ((name, p), n) in self.parts.iter().zip(&sizes) {
            parts.push((name.clone(), p.adapted(&theta.rows(k, *n).into_owned())?));
            k += n;
        }
        Ok(Sequence {
            parts,
            dof_names: self.dof_names.clone(),
        })
    }
}

impl Part for Sequence {
    fn names(&self) -> Vec<String> {
        self.param_names(&())
    }
    fn theta(&self) -> Vector {
        self.params(&())
    }
    fn adapted(&self, theta: &Vector) -> Result<Arc<dyn Part>> {
        Ok(Arc::new(self.with_params(theta, &())?))
    }
}
