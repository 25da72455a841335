//! Trajectory distributions: a Gaussian over the state y_t = [q_t; q̇_t] at each
//! step of a time grid (the marginals that queries and plots use), plus the
//! Gauss–Markov process a feedback controller follows: state means and
//! covariances and the regression M_k = C_kᵀ Σ_k⁻¹ of y_{k+1} on y_k
//! (C_k = Cov(y_k, y_{k+1})).
//!
//! For a ProMP the process is the ProMP itself (exact transitions). A blend's
//! marginals (a per-time-step product) are not kinematically consistent — the
//! blended position mean is not the integral of the blended velocity mean while
//! activations hand over — so no controller can reproduce both; its process is
//! built to reproduce the blended *positions* exactly (see `promp_ops::blend`).
//! Between grid points the marginals are interpolated linearly (a convex
//! combination of covariances stays positive semi-definite).

use crate::error::{Error, Result};
use crate::math::linalg::cholesky_jitter;
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// Per-step state Gaussians over a time grid and the process a controller follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajDist {
    dof: usize,
    times: Vec<f64>,
    means: Vec<Vector>,
    covs: Vec<Matrix>,
    process: Option<Process>,
}

/// A Gauss–Markov state process on the grid: means, covariances and the
/// transitions M_k (one per step but the last).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Process {
    /// State means [q; q̇] per grid time.
    pub means: Vec<Vector>,
    /// State covariances per grid time.
    pub covs: Vec<Matrix>,
    /// M_k = C_kᵀ Σ_k⁻¹, k = 0 … N−1.
    pub transitions: Vec<Matrix>,
}

/// M = Cᵀ Σ_a⁻¹, the regression of the next state on the current one.
///
/// Σ_a can be singular (a velocity with no variance, a state pinned by
/// conditioning), so it gets a relative ridge of 1e-9·mean(diag) before the
/// Cholesky solve; that only damps directions that carry no variance.
pub fn regression(cov_a: &Matrix, cross: &Matrix) -> Result<Matrix> {
    let n = cov_a.nrows();
    let scale = (cov_a.trace() / n.max(1) as f64).abs().max(1e-300);
    let reg = cov_a + Matrix::identity(n, n) * (1e-9 * scale);
    Ok(cholesky_jitter(&reg, "the state covariance Σ_t")?
        .solve(cross)
        .transpose())
}

impl TrajDist {
    /// Check what [`TrajDist::new`] checks, on a value read from a file.
    pub fn validate(&self) -> Result<()> {
        Self::new(
            self.dof,
            self.times.clone(),
            self.means.clone(),
            self.covs.clone(),
            self.process.clone(),
        )
        .map(|_| ())
    }

    /// A distribution from its marginals and, optionally, the process a
    /// controller follows.
    pub fn new(
        dof: usize,
        times: Vec<f64>,
        means: Vec<Vector>,
        covs: Vec<Matrix>,
        process: Option<Process>,
    ) -> Result<Self> {
        let n = 2 * dof;
        if dof == 0 || times.len() < 2 {
            return Err(Error::invalid(
                "a trajectory distribution needs at least one DOF and two times",
            ));
        }
        if let Some(i) = (1..times.len()).find(|&i| times[i] <= times[i - 1]) {
            return Err(Error::invalid(format!(
                "times must increase, but t[{i}] = {} follows t[{}] = {}",
                times[i],
                i - 1,
                times[i - 1]
            )));
        }
        let ok = |means: &[Vector], covs: &[Matrix]| {
            means.len() == times.len()
                && covs.len() == times.len()
                && means.iter().all(|m| m.len() == n)
                && covs.iter().all(|c| c.shape() == (n, n))
        };
        let shapes_ok = ok(&means, &covs)
            && process.as_ref().is_none_or(|p| {
                ok(&p.means, &p.covs)
                    && p.transitions.len() + 1 == times.len()
                    && p.transitions.iter().all(|m| m.shape() == (n, n))
            });
        if !shapes_ok {
            return Err(Error::invalid(format!(
                "a trajectory distribution over {dof} DOFs needs a {n}-D mean and a {n}x{n} covariance per time"
            )));
        }
        Ok(TrajDist {
            dof,
            times,
            means,
            covs,
            process,
        })
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The time grid.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// First time of the grid.
    pub fn start(&self) -> f64 {
        self.times[0]
    }

    /// Last time of the grid.
    pub fn end(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// The state mean at grid step k.
    pub fn mean_at(&self, k: usize) -> &Vector {
        &self.means[k]
    }

    /// The state covariance at grid step k.
    pub fn cov_at(&self, k: usize) -> &Matrix {
        &self.covs[k]
    }

    /// The process a controller follows, if the distribution has one.
    pub fn process(&self) -> Option<&Process> {
        self.process.as_ref()
    }

    /// The state mean and covariance at time t (linear interpolation).
    pub fn state(&self, t: f64) -> Result<(Vector, Matrix)> {
        let (t0, t1) = (self.start(), self.end());
        let slack = 1e-9 * (t1 - t0);
        if !t.is_finite() || t < t0 - slack || t > t1 + slack {
            return Err(Error::invalid(format!(
                "t must lie within the movement [{t0}, {t1}], got {t}"
            )));
        }
        let k = match self.times.iter().position(|&s| s > t) {
            None => {
                return Ok((
                    self.means[self.times.len() - 1].clone(),
                    self.covs[self.times.len() - 1].clone(),
                ))
            }
            Some(0) => return Ok((self.means[0].clone(), self.covs[0].clone())),
            Some(k) => k,
        };
        let a = (t - self.times[k - 1]) / (self.times[k] - self.times[k - 1]);
        Ok((
            &self.means[k - 1] * (1.0 - a) + &self.means[k] * a,
            &self.covs[k - 1] * (1.0 - a) + &self.covs[k] * a,
        ))
    }

    /// Mean positions at time t.
    pub fn mean(&self, t: f64) -> Result<Vector> {
        Ok(self.state(t)?.0.rows(0, self.dof).into_owned())
    }

    /// Mean velocities at time t.
    pub fn mean_vel(&self, t: f64) -> Result<Vector> {
        Ok(self.state(t)?.0.rows(self.dof, self.dof).into_owned())
    }

    /// Position covariance at time t.
    pub fn cov(&self, t: f64) -> Result<Matrix> {
        Ok(self
            .state(t)?
            .1
            .view((0, 0), (self.dof, self.dof))
            .into_owned())
    }

    /// Position standard deviations at time t.
    pub fn std(&self, t: f64) -> Result<Vector> {
        Ok(self.cov(t)?.diagonal().map(|v| v.max(0.0).sqrt()))
    }

    /// Velocity standard deviations at time t.
    pub fn std_vel(&self, t: f64) -> Result<Vector> {
        let c = self.state(t)?.1;
        Ok(Vector::from_fn(self.dof, |d, _| {
            c[(self.dof + d, self.dof + d)].max(0.0).sqrt()
        }))
    }

    /// Mean positions at each time (rows = times).
    pub fn mean_traj(&self, times: &[f64]) -> Result<Matrix> {
        let mut out = Matrix::zeros(times.len(), self.dof);
        for (i, &t) in times.iter().enumerate() {
            out.set_row(i, &self.mean(t)?.transpose());
        }
        Ok(out)
    }

    /// Position standard deviations at each time (rows = times).
    pub fn std_traj(&self, times: &[f64]) -> Result<Matrix> {
        let mut out = Matrix::zeros(times.len(), self.dof);
        for (i, &t) in times.iter().enumerate() {
            out.set_row(i, &self.std(t)?.transpose());
        }
        Ok(out)
    }
}
