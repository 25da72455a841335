//! The time-varying stochastic linear feedback controller that reproduces a
//! trajectory distribution (Paraschos et al. 2013, 2018):
//! u_t = K_t y_t + k_t + ε_u, ε_u ~ N(0, Σ_u), for the double integrator
//! ẏ = A y + B u with y = [q; q̇], A = [[0, I], [0, 0]], B = [0; I] (what a robot
//! is under inverse-dynamics control).
//!
//! Discretisation (derived for this integrator, not copied): over a step dt the
//! control is held, so q' = q + q̇ dt + ½ u dt² and q̇' = q̇ + u dt. The target is
//! the conditional of the distribution p(y_{t+dt} | y_t) =
//! N(μ_{t+dt} + M_t (y_t − μ_t), Σ_{t+dt} − M_t Σ_t M_tᵀ), M_t = C_tᵀ Σ_t⁻¹,
//! C_t = Cov(y_t, y_{t+dt}). Matching the velocity rows (the ones B reaches):
//! - K_t = B⁺ ((M_t − I)/dt − A)   (the discrete form of
//!   B⁺((Ψ̇ᵀΣ_wΨ − ½Σ_s)Σ_t⁻¹ − A): both agree to first order in dt),
//! - k_t = B⁺ (μ_{t+dt} − M_t μ_t)/dt,
//! - B Σ_u Bᵀ dt² = Σ_s dt with Σ_s = (Σ_{t+dt} − M_t Σ_t M_tᵀ)/dt, so
//!   Σ_u = B⁺ Σ_s B⁺ᵀ / dt = (velocity block of the conditional covariance)/dt².
//!
//! Then a state drawn from N(μ_t, Σ_t) lands, in its velocities, exactly on
//! N(μ_{t+dt}, Σ_{t+dt}); positions follow by the (trapezoidal) integration.
//! Guards: Σ_t is regularised in the regression (see `trajdist::regression`),
//! and the conditional covariance is floored at 0 (round-off near the end of
//! the movement, where the distribution narrows, can make it indefinite).

use super::trajdist::TrajDist;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::linalg::{cholesky_jitter, floor_eigenvalues, randn_vector, symmetrize};
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// The controlled system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum System {
    /// One double integrator per DOF (q̈ = u).
    DoubleIntegrator,
}

/// The gains of one time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    /// Start time of the step.
    pub t: f64,
    /// Step length dt.
    pub dt: f64,
    /// Feedback gain K_t (dof × 2·dof).
    pub k_mat: Matrix,
    /// Feed-forward term k_t (dof).
    pub k_vec: Vector,
    /// Control noise covariance Σ_u (dof × dof, positive semi-definite).
    pub sigma_u: Matrix,
    /// A square root F of Σ_u (F Fᵀ = Σ_u), for sampling.
    noise_root: Matrix,
}

/// A time-varying stochastic linear feedback controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeedbackController {
    dof: usize,
    system: System,
    times: Vec<f64>,
    gains: Vec<Gains>,
    start_mean: Vector,
    start_cov: Matrix,
}

/// A square root V √Λ of a positive semi-definite matrix (negative eigenvalues floored at 0).
fn psd_root(m: &Matrix) -> Matrix {
    let eig = nalgebra::SymmetricEigen::new(symmetrize(m));
    let s = eig.eigenvalues.map(|l| {
        if l.is_finite() {
            l.max(0.0).sqrt()
        } else {
            0.0
        }
    });
    &eig.eigenvectors * Matrix::from_diagonal(&s)
}

impl FeedbackController {
    /// The controller that follows `dist` on its time grid.
    pub fn new(dist: &TrajDist, system: System) -> Result<Self> {
        let proc = dist.process().ok_or_else(|| {
            Error::invalid("this trajectory distribution has no transitions and cannot be followed")
        })?;
        let dof = dist.dof();
        let times = dist.times().to_vec();
        let mut gains = Vec::with_capacity(times.len() - 1);
        for k in 0..times.len() - 1 {
            let dt = times[k + 1] - times[k];
            let m = &proc.transitions[k];
            let mv = m.rows(dof, dof);
            // (M_v − [0 I]) / dt: the velocity rows of (M − I)/dt − A.
            let mut k_mat = mv.into_owned();
            for d in 0..dof {
                k_mat[(d, dof + d)] -= 1.0;
            }
            k_mat /= dt;
            let k_vec = (proc.means[k + 1].rows(dof, dof) - mv * &proc.means[k]) / dt;
            let cond = &proc.covs[k + 1] - m * &proc.covs[k] * m.transpose();
            let cond_v = floor_eigenvalues(&cond.view((dof, dof), (dof, dof)).into_owned(), 0.0);
            let sigma_u = cond_v / (dt * dt);
            let noise_root = psd_root(&sigma_u);
            gains.push(Gains {
                t: times[k],
                dt,
                k_mat,
                k_vec,
                sigma_u,
                noise_root,
            });
        }
        Ok(FeedbackController {
            dof,
            system,
            times,
            start_mean: proc.means[0].clone(),
            start_cov: proc.covs[0].clone(),
            gains,
        })
    }

    /// Check the shapes [`FeedbackController::new`] gives its parts, on a
    /// value read from a file: at least one DOF and two increasing times, one
    /// gain per step (K_t dof × 2·dof, k_t dof, Σ_u and its root dof × dof,
    /// dt > 0), a start state of 2·dof.
    pub fn validate(&self) -> Result<()> {
        let (dof, n) = (self.dof, self.times.len());
        let bad = |what: String| {
            Err(Error::invalid(format!(
                "a controller over {dof} DOFs {what}"
            )))
        };
        if dof == 0 || n < 2 {
            return bad(format!(
                "needs at least one DOF and two times, got {n} times"
            ));
        }
        if let Some(i) = (1..n).find(|&i| {
            self.times[i].partial_cmp(&self.times[i - 1]) != Some(std::cmp::Ordering::Greater)
        }) {
            return bad(format!(
                "needs increasing times: t[{i}] = {}",
                self.times[i]
            ));
        }
        if self.gains.len() + 1 != n {
            return bad(format!(
                "needs one gain per step: {n} times, {} gains",
                self.gains.len()
            ));
        }
        for (k, g) in self.gains.iter().enumerate() {
            let ok = g.k_mat.shape() == (dof, 2 * dof)
                && g.k_vec.len() == dof
                && g.sigma_u.shape() == (dof, dof)
                && g.noise_root.shape() == (dof, dof)
                && g.dt.is_finite()
                && g.dt > 0.0;
            if !ok {
                return bad(format!("has a gain of the wrong shape at step {k}"));
            }
        }
        if self.start_mean.len() != 2 * dof || self.start_cov.shape() != (2 * dof, 2 * dof) {
            return bad(format!("needs a start state of {}", 2 * dof));
        }
        Ok(())
    }

    /// The controller that follows a ProMP on a grid of step `dt` (rounded so
    /// that the steps end exactly at T).
    pub fn for_promp(p: &super::promp::ProMp, dt: f64, system: System) -> Result<Self> {
        if !(dt.is_finite() && dt > 0.0 && dt <= p.duration()) {
            return Err(Error::invalid(format!(
                "dt must be positive and at most the duration {} s, got {dt}",
                p.duration()
            )));
        }
        let n_f = (p.duration() / dt - 1e-9).ceil().max(1.0);
        // A gain set (K_t, k_t, Σ_u) and a state distribution per step.
        let state = 2 * p.dof();
        crate::memory::check(
            &format!("a controller with dt = {dt:e}"),
            &[
                n_f.min(usize::MAX as f64) as usize,
                state.saturating_mul(state).saturating_mul(4),
            ],
            8,
        )?;
        let n = n_f as usize;
        Self::new(&p.trajdist(&p.default_times(n))?, system)
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The controlled system.
    pub fn system(&self) -> System {
        self.system
    }

    /// The time grid.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The gains in force at time t (the step that contains t; the last step's
    /// gains from its start to the end of the movement).
    pub fn gains(&self, t: f64) -> Result<&Gains> {
        let (t0, t1) = (self.times[0], self.times[self.times.len() - 1]);
        let slack = 1e-9 * (t1 - t0);
        if !t.is_finite() || t < t0 - slack || t > t1 + slack {
            return Err(Error::invalid(format!(
                "t must lie within the movement [{t0}, {t1}], got {t}"
            )));
        }
        let k = self
            .times
            .iter()
            .rposition(|&s| s <= t + slack)
            .unwrap_or(0)
            .min(self.gains.len() - 1);
        Ok(&self.gains[k])
    }

    /// Roll out the closed loop `n` times. `y0` is the start state [q; q̇]
    /// (None: each rollout draws it from the distribution at the start);
    /// rollout i uses the random stream (seed, 0, i).
    pub fn simulate(&self, n: usize, y0: Option<&Vector>, seed: u64) -> Result<Vec<Trajectory>> {
        let dof = self.dof;
        if let Some(y) = y0 {
            if y.len() != 2 * dof {
                return Err(Error::invalid(format!(
                    "y0 must hold {} positions and {} velocities ({} values), got {}",
                    dof,
                    dof,
                    2 * dof,
                    y.len()
                )));
            }
        }
        let steps = self.times.len();
        // Each rollout keeps its times, positions and velocities.
        crate::memory::check(
            &format!("simulate({n})"),
            &[n, steps.saturating_mul(1 + 2 * dof)],
            8,
        )?;
        let start_l = cholesky_jitter(&self.start_cov, "the start covariance")?.l();
        (0..n)
            .map(|i| {
                // A Ctrl-C or the script's deadline stops between rollouts
                // (100 000 of them take ~5 s).
                if let Some(why) = crate::host::stop_reason() {
                    return Err(Error::invalid(format!("{why} after {i} of {n} rollouts")));
                }
                let mut rng = crate::rng::stream(seed, 0, i as u64);
                let mut y = match y0 {
                    Some(y) => y.clone(),
                    None => crate::math::linalg::sample_mvn(&self.start_mean, &start_l, &mut rng),
                };
                let mut pos = Matrix::zeros(steps, dof);
                let mut vel = Matrix::zeros(steps, dof);
                for k in 0..steps {
                    pos.set_row(k, &y.rows(0, dof).transpose());
                    vel.set_row(k, &y.rows(dof, dof).transpose());
                    if k + 1 == steps {
                        break;
                    }
                    let g = &self.gains[k];
                    let u = &g.k_mat * &y + &g.k_vec + &g.noise_root * randn_vector(dof, &mut rng);
                    let dt = g.dt;
                    let (q, qd) = (y.rows(0, dof).into_owned(), y.rows(dof, dof).into_owned());
                    let q_next = &q + &qd * dt + &u * (0.5 * dt * dt);
                    let qd_next = &qd + &u * dt;
                    y.rows_mut(0, dof).copy_from(&q_next);
                    y.rows_mut(dof, dof).copy_from(&qd_next);
                }
                Trajectory::with_velocities(self.times.clone(), pos, Some(vel))
            })
            .collect()
    }
}
