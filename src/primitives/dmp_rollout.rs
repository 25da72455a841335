//! The DMP rollout: the transformation system integrated exactly, step by
//! step, with the matrix exponential of the augmented linear system.

use super::{check_vec, Dmp, DmpFormulation, DmpKind, GoalPath, RolloutSpec};
use crate::error::{Error, Result};
use crate::math::Matrix;
use crate::primitives::trajectory::Trajectory;

impl Dmp {
    /// Integrate the DMP and return the movement, velocities filled in.
    ///
    /// The transformation system is linear in (y, ẏ) with a known input
    /// u(t) = (αβ g_m(t) + ατₑ ġ_m(t) + F(t))/τₑ² + g̈_m(t), so each step is taken exactly
    /// with the matrix exponential of the augmented system (first-order hold
    /// on u between grid points): no integration drift, stable for any step.
    /// Steps coarser than the bases are subdivided internally. The forcing
    /// term F follows the rollout's own start y₀ (see [`DmpFormulation`]).
    pub fn rollout(&self, spec: &RolloutSpec) -> Result<Trajectory> {
        let dof = self.dof();
        let start = spec.start.clone().unwrap_or_else(|| self.start.clone());
        check_vec(&start, dof, "rollout start")?;
        let goal = spec.goal.clone().unwrap_or_else(|| self.goal.clone());
        check_vec(&goal, dof, "rollout goal")?;
        let goal_vel = match &spec.goal_vel {
            Some(gv) => {
                if self.kind != DmpKind::FinalVelocity {
                    return Err(Error::invalid(format!(
                        "goal_vel needs a final_velocity DMP, but this one is {}",
                        self.kind.name()
                    )));
                }
                gv.clone()
            }
            None => self.goal_vel.clone(),
        };
        check_vec(&goal_vel, dof, "rollout goal_vel")?;
        let tau = spec.tau.unwrap_or(self.tau);
        if !(tau.is_finite() && tau > 0.0) {
            return Err(Error::invalid(format!(
                "temporal scaling tau must be positive, got {tau}"
            )));
        }
        let duration = spec.duration.unwrap_or(self.length * tau);
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(format!(
                "rollout duration must be positive, got {duration}"
            )));
        }
        let dt = spec.dt.unwrap_or(self.dt * tau);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::invalid(format!(
                "rollout dt must be positive, got {dt}"
            )));
        }
        let steps_f = (duration / dt).round().max(1.0);
        if steps_f > 1e7 {
            return Err(Error::invalid(format!(
                "a rollout of {duration} s with dt = {dt} would take {steps_f} steps; at most 10 million are allowed"
            )));
        }
        let steps = steps_f as usize;
        let h_out = duration / steps as f64;
        // Internal steps no coarser than an eighth of the basis spacing in time.
        let spacing = tau * self.period / self.basis.len().max(1) as f64;
        let sub_f = (h_out / (spacing / 8.0)).ceil().max(1.0);
        // A tiny τ (or a period of 0) shrinks the spacing without bound: the
        // integration would never finish (tau 1e-9 hung).
        if !(sub_f.is_finite() && sub_f * steps_f <= 1e8) {
            return Err(Error::invalid(format!(
                "at tau = {tau} the bases are {spacing:e} s apart: integrating {duration} s at an eighth of that would take {:e} steps; at most 100 million are allowed",
                sub_f * steps_f
            )));
        }
        let sub = sub_f as usize;
        let h = h_out / sub as f64;

        let dmp = Dmp {
            goal,
            goal_vel,
            ..self.clone()
        };
        let te = dmp.time_constant(tau);
        let (alpha, beta) = (dmp.alpha, dmp.beta);
        let k = alpha * beta / (te * te);
        let c = alpha / te;
        // exp of the augmented system [y, v, u, u̇]:
        // ẏ = v, v̇ = −k y − c v + u, u̇ = const.
        let mut m = Matrix::zeros(4, 4);
        m[(0, 1)] = 1.0;
        m[(1, 0)] = -k;
        m[(1, 1)] = -c;
        m[(1, 2)] = 1.0;
        m[(2, 3)] = 1.0;
        let e = (m * h).exp();
        // F = x·(Σψw·amp − shift): amp = g − y₀ or 1 (Ijspeert), and Pastor's
        // sliding attractor shift = αβ(g_m(0) − y₀), both from this rollout's start.
        let stroke = dmp.kind != DmpKind::Rhythmic;
        let pastor = stroke && dmp.formulation == DmpFormulation::Pastor;
        let amp: Vec<f64> = (0..dof)
            .map(|d| dmp.amplitude(d, start[d], dmp.goal[d]))
            .collect();
        let paths: Vec<GoalPath> = (0..dof)
            .map(|d| self.goal_path(d, start[d], dmp.goal[d], dmp.goal_vel[d], tau))
            .collect();
        let shift: Vec<f64> = (0..dof)
            .map(|d| {
                if pastor {
                    alpha * beta * (paths[d].at(0.0).0 - start[d])
                } else {
                    0.0
                }
            })
            .collect();
        let nb = dmp.basis.len();
        let basis_spacing = dmp.basis.uniform_spacing();
        let mut psi = vec![0.0; nb];
        let w = &dmp.weights;
        let mut input = |t: f64, out: &mut [f64]| {
            let sc = dmp.features(t, tau, basis_spacing, &mut psi);
            for d in 0..dof {
                let mut f = 0.0;
                for (i, p) in psi.iter().enumerate() {
                    f += w[(d, i)] * p;
                }
                let (gm, gmd, gmdd) = paths[d].at(t);
                out[d] = (alpha * beta * gm + alpha * te * gmd + (f * amp[d] - shift[d]) * sc)
                    / (te * te)
                    + gmdd;
            }
        };
        let rows = steps + 1;
        let mut pos = Matrix::zeros(rows, dof);
        let mut vel = Matrix::zeros(rows, dof);
        let mut yv: Vec<f64> = start.iter().copied().collect();
        let mut vv: Vec<f64> = match dmp.kind {
            DmpKind::Rhythmic => dmp.start_vel.iter().map(|x| x / tau).collect(),
            _ => vec![0.0; dof],
        };
        let mut u0 = vec![0.0; dof];
        let mut u1 = vec![0.0; dof];
        input(0.0, &mut u0);
        for d in 0..dof {
            pos[(0, d)] = yv[d];
            vel[(0, d)] = vv[d];
        }
        let mut times = Vec::with_capacity(rows);
        times.push(0.0);
        for s in 1..rows {
            for j in 1..=sub {
                let t1 = ((s - 1) * sub + j) as f64 * h;
                input(t1, &mut u1);
                for d in 0..dof {
                    let du = (u1[d] - u0[d]) / h;
                    let y1 =
                        e[(0, 0)] * yv[d] + e[(0, 1)] * vv[d] + e[(0, 2)] * u0[d] + e[(0, 3)] * du;
                    let v1 =
                        e[(1, 0)] * yv[d] + e[(1, 1)] * vv[d] + e[(1, 2)] * u0[d] + e[(1, 3)] * du;
                    yv[d] = y1;
                    vv[d] = v1;
                }
                std::mem::swap(&mut u0, &mut u1);
            }
            times.push(s as f64 * h_out);
            for d in 0..dof {
                pos[(s, d)] = yv[d];
                vel[(s, d)] = vv[d];
            }
        }
        if pos.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the DMP rollout diverged to NaN or infinity",
            ));
        }
        Trajectory::with_velocities(times, pos, Some(vel))
    }
}
