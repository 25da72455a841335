//! The θ interface of a DMP (as dmpbbo's parameter selection): which parts a
//! learner may adapt (goal, goal velocity, τ, weights), packed into one
//! vector in a fixed order, with a name for every entry; and the rollout from
//! a start state (position and velocity) that a movement sequence needs.

use super::{Dmp, DmpKind};
use crate::error::{Error, Result};
use crate::math::Vector;

/// The parts of a DMP a learner may adapt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DmpParam {
    /// The goal g, one entry per degree of freedom.
    Goal,
    /// The final velocity ġ (only final-velocity DMPs have it; skipped otherwise).
    GoalVel,
    /// The temporal scaling τ (one entry).
    Tau,
    /// The basis weights, degree of freedom by degree of freedom.
    Weights,
}

impl DmpParam {
    /// Parse a script name: "goal", "goal_vel", "tau" or "weights".
    pub fn parse(s: &str) -> Result<DmpParam> {
        match s {
            "goal" => Ok(DmpParam::Goal),
            "goal_vel" => Ok(DmpParam::GoalVel),
            "tau" => Ok(DmpParam::Tau),
            "weights" => Ok(DmpParam::Weights),
            other => Err(Error::invalid(format!(
                "a DMP parameter is \"goal\", \"goal_vel\", \"tau\" or \"weights\", got \"{other}\""
            ))),
        }
    }

    /// The order in which selected parts appear in θ, whatever the order of `select`.
    pub const ORDER: [DmpParam; 4] = [
        DmpParam::Goal,
        DmpParam::GoalVel,
        DmpParam::Tau,
        DmpParam::Weights,
    ];
}

impl Dmp {
    /// The selected parameters packed into θ, in the order goal, goal_vel,
    /// tau, weights (goal_vel only for final-velocity DMPs).
    pub fn params(&self, select: &[DmpParam]) -> Vector {
        let mut out = Vec::new();
        for p in self.selected(select) {
            match p {
                DmpParam::Goal => out.extend(self.goal.iter()),
                DmpParam::GoalVel => out.extend(self.goal_vel.iter()),
                DmpParam::Tau => out.push(self.tau),
                DmpParam::Weights => {
                    for d in 0..self.dof() {
                        out.extend(self.weights.row(d).iter());
                    }
                }
            }
        }
        Vector::from_vec(out)
    }

    /// The name of each entry of [`Dmp::params`]: `goal[d]`, `goal_vel[d]`,
    /// `tau`, `w[d][i]`.
    pub fn param_names(&self, select: &[DmpParam]) -> Vec<String> {
        let mut out = Vec::new();
        for p in self.selected(select) {
            match p {
                DmpParam::Goal => out.extend((0..self.dof()).map(|d| format!("goal[{d}]"))),
                DmpParam::GoalVel => out.extend((0..self.dof()).map(|d| format!("goal_vel[{d}]"))),
                DmpParam::Tau => out.push("tau".into()),
                DmpParam::Weights => {
                    for d in 0..self.dof() {
                        out.extend((0..self.basis.len()).map(|i| format!("w[{d}][{i}]")));
                    }
                }
            }
        }
        out
    }

    /// A new DMP with the selected parameters replaced by θ (the layout of
    /// [`Dmp::params`]). A wrong length, NaN, or τ ≤ 0 is an error.
    pub fn with_params(&self, theta: &Vector, select: &[DmpParam]) -> Result<Dmp> {
        let want = self.param_count(select);
        if theta.len() != want {
            return Err(Error::invalid(format!(
                "theta must have {want} entries for the selected DMP parameters ({}), got {}",
                self.selected(select)
                    .iter()
                    .map(|p| format!("{p:?}").to_lowercase())
                    .collect::<Vec<_>>()
                    .join(", "),
                theta.len()
            )));
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("theta contains NaN or infinity"));
        }
        let mut out = self.clone();
        let dof = self.dof();
        let mut k = 0;
        for p in self.selected(select) {
            match p {
                DmpParam::Goal => {
                    out.goal = theta.rows(k, dof).into_owned();
                    k += dof;
                }
                DmpParam::GoalVel => {
                    out.goal_vel = theta.rows(k, dof).into_owned();
                    k += dof;
                }
                DmpParam::Tau => {
                    if theta[k] <= 0.0 {
                        return Err(Error::invalid(format!(
                            "theta sets tau = {}, but tau must be positive",
                            theta[k]
                        )));
                    }
                    out.tau = theta[k];
                    k += 1;
                }
                DmpParam::Weights => {
                    let nb = self.basis.len();
                    for d in 0..dof {
                        for i in 0..nb {
                            out.weights[(d, i)] = theta[k + d * nb + i];
                        }
                    }
                    k += dof * nb;
                }
            }
        }
        Ok(out)
    }

    /// Number of entries of θ for `select`.
    pub fn param_count(&self, select: &[DmpParam]) -> usize {
        self.selected(select)
            .iter()
            .map(|p| match p {
                DmpParam::Goal | DmpParam::GoalVel => self.dof(),
                DmpParam::Tau => 1,
                DmpParam::Weights => self.dof() * self.basis.len(),
            })
            .sum()
    }

    /// `select` deduplicated, in canonical order, without goal_vel unless final-velocity.
    fn selected(&self, select: &[DmpParam]) -> Vec<DmpParam> {
        DmpParam::ORDER
            .iter()
            .copied()
            .filter(|p| select.contains(p))
            .filter(|p| *p != DmpParam::GoalVel || self.kind == DmpKind::FinalVelocity)
            .collect()
    }
}

impl Dmp {
    /// Roll out from a start state: position `start` and velocity `start_vel`
    /// (the rest of `spec` as in [`Dmp::rollout`], whose `start` it overrides).
    ///
    /// The transformation system is linear in (y, ẏ) with an input that does
    /// not depend on the state, so the movement from (y₀, v₀) is the one from
    /// (y₀, v_own) (v_own = 0 for strokes, the demonstrated start velocity for
    /// rhythmic DMPs) plus the free response of ÿ = −k y − c ẏ (k = αβ/τₑ²,
    /// c = α/τₑ) to the initial velocity v₀ − v_own, taken exactly with the
    /// matrix exponential at each output time. Lives here, beside θ, because
    /// dmp.rs's rollout has no start velocity; a start at v_own returns
    /// [`Dmp::rollout`]'s result bit for bit.
    pub fn rollout_from_state(
        &self,
        start: &Vector,
        start_vel: &Vector,
        spec: &super::RolloutSpec,
    ) -> Result<super::Trajectory> {
        super::check_vec(start_vel, self.dof(), "rollout start velocity")?;
        let spec = super::RolloutSpec {
            start: Some(start.clone()),
            ..spec.clone()
        };
        let traj = self.rollout(&spec)?;
        let tau = spec.tau.unwrap_or(self.tau);
        let dv: Vec<f64> = (0..self.dof())
            .map(|d| match self.kind {
                DmpKind::Rhythmic => start_vel[d] - self.start_vel[d] / tau,
                _ => start_vel[d],
            })
            .collect();
        if dv.iter().all(|x| *x == 0.0) {
            return Ok(traj);
        }
        let te = self.time_constant(tau);
        let m = nalgebra::Matrix2::new(
            0.0,
            1.0,
            -self.alpha * self.beta / (te * te),
            -self.alpha / te,
        );
        let mut pos = traj.positions().clone();
        let mut vel = traj.velocities();
        for (s, &t) in traj.times().iter().enumerate() {
            let e = (m * t).exp();
            for (d, v0) in dv.iter().enumerate() {
                pos[(s, d)] += e[(0, 1)] * v0;
                vel[(s, d)] += e[(1, 1)] * v0;
            }
        }
        super::Trajectory::with_velocities(traj.times().to_vec(), pos, Some(vel))
    }
}
