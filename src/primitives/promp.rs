//! Probabilistic movement primitives (Paraschos et al. 2013): the type and its
//! queries. A ProMP is a Gaussian over the weights w = [w_1; …; w_n] of all n
//! degrees of freedom together (so the coupling between joints is kept); the
//! observation at time t is y_t = Ψ_tᵀ w with Ψ_t stacking ψ(z_t) (positions)
//! and ψ̇(z_t) = ψ'(z_t)·ż (velocities, ż = 1/T) block-diagonally over DOFs.
//!
//! Marginals: p(y_t) = N(Ψ_tᵀ μ_w, Ψ_tᵀ Σ_w Ψ_t) for the movement itself; the
//! observation noise Σ_y (estimated when fitting) is added only where data are
//! scored (`log_likelihood`). Fitting lives in `promp_fit.rs`, the operators
//! (conditioning, products, blending) in `promp_ops.rs`.
//!
//! Ψ_t is never formed: each observed quantity is a row (DOF d, coefficients
//! over d's block of B weights), so Σ_w Ψ_t costs n·B per row instead of n².

use super::basis::BasisSet;
use super::trajdist::TrajDist;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::gaussian::Gaussian;
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// A probabilistic movement primitive over `dof` degrees of freedom.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProMp {
    basis: BasisSet,
    dof: usize,
    duration: f64,
    weights: Gaussian,
    noise: Vector,
}

/// Which derivative of a DOF an observation row reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deriv {
    /// The position q_d.
    Pos,
    /// The velocity q̇_d.
    Vel,
}

/// One observed quantity: coefficients over the weight block of DOF `dof`.
#[derive(Clone, Debug)]
pub(crate) struct ObsRow {
    pub(crate) dof: usize,
    pub(crate) coef: Vector,
}

impl ProMp {
    /// A ProMP from its parts. `weights` has dimension `dof · basis.len()`,
    /// ordered DOF by DOF; `noise` holds the observation noise variance of each
    /// DOF's position.
    pub fn new(
        basis: BasisSet,
        dof: usize,
        duration: f64,
        weights: Gaussian,
        noise: Vector,
    ) -> Result<Self> {
        if dof == 0 {
            return Err(Error::invalid(
                "a ProMP needs at least one degree of freedom",
            ));
        }
        if weights.dim() != dof * basis.len() {
            return Err(Error::invalid(format!(
                "a ProMP with {dof} DOFs and {} bases needs {} weights, got {}",
                basis.len(),
                dof * basis.len(),
                weights.dim()
            )));
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(format!(
                "a ProMP's duration must be positive, got {duration}"
            )));
        }
        if noise.len() != dof || noise.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error::invalid(format!(
                "a ProMP needs {dof} non-negative noise variances, got {:?}",
                noise.as_slice()
            )));
        }
        Ok(ProMp {
            basis,
            dof,
            duration,
            weights,
            noise,
        })
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The basis functions (shared by every DOF).
    pub fn basis(&self) -> &BasisSet {
        &self.basis
    }

    /// The movement's duration T (the mean duration of the demonstrations).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The weight Gaussian N(μ_w, Σ_w).
    pub fn weights(&self) -> &Gaussian {
        &self.weights
    }

    /// The observation noise variance of each DOF's position (diagonal of Σ_y).
    pub fn noise(&self) -> &Vector {
        &self.noise
    }

    /// The same ProMP with other weights (same basis, DOFs, duration, noise).
    pub(crate) fn with_weights(&self, weights: Gaussian, noise: Vector) -> Result<Self> {
        ProMp::new(self.basis.clone(), self.dof, self.duration, weights, noise)
    }

    /// The phase z = t/T, or an error when t lies outside [0, T].
    pub fn phase(&self, t: f64) -> Result<f64> {
        let slack = 1e-9 * self.duration;
        if !t.is_finite() || t < -slack || t > self.duration + slack {
            return Err(Error::invalid(format!(
                "t must lie within the movement [0, {}], got {t}",
                self.duration
            )));
        }
        Ok((t / self.duration).clamp(0.0, 1.0))
    }

    /// The observation rows for the given (DOF, derivative) pairs at time t.
    pub(crate) fn rows(&self, t: f64, items: &[(usize, Deriv)]) -> Result<Vec<ObsRow>> {
        let z = self.phase(t)?;
        let (psi, dpsi) = self.basis.eval_with_derivative(z);
        let zdot = 1.0 / self.duration;
        items
            .iter()
            .map(|&(d, k)| {
                if d >= self.dof {
                    return Err(Error::invalid(format!(
                        "DOF index {d} is out of range for a ProMP with {} DOFs",
                        self.dof
                    )));
                }
                Ok(ObsRow {
                    dof: d,
                    coef: match k {
                        Deriv::Pos => psi.clone(),
                        Deriv::Vel => &dpsi * zdot,
                    },
                })
            })
            .collect()
    }

    /// The state rows [q_1..q_n, q̇_1..q̇_n] at time t.
    pub(crate) fn state_rows(&self, t: f64) -> Result<Vec<ObsRow>> {
        let items: Vec<(usize, Deriv)> = (0..self.dof)
            .map(|d| (d, Deriv::Pos))
            .chain((0..self.dof).map(|d| (d, Deriv::Vel)))
            .collect();
        self.rows(t, &items)
    }

    /// H Σ_w (m × n) for the observation operator H of `rows`: each row of H
    /// has B non-zeros (its DOF's block), so row r is coef_rᵀ Σ_w[block, :],
    /// read down contiguous columns of the column-major Σ_w.
    fn h_sigma(&self, rows: &[ObsRow]) -> Matrix {
        let b = self.basis.len();
        let cov = self.weights.cov();
        let n = cov.nrows();
        let data = cov.as_slice();
        let mut hs = Matrix::zeros(rows.len(), n);
        for j in 0..n {
            let col = &data[j * n..(j + 1) * n];
            for (r, row) in rows.iter().enumerate() {
                let blk = &col[row.dof * b..(row.dof + 1) * b];
                hs[(r, j)] = row.coef.iter().zip(blk).map(|(c, x)| c * x).sum();
            }
        }
        hs
    }

    /// H μ_w and H Σ_w Hᵀ from H Σ_w.
    fn finish(&self, rows: &[ObsRow], hs: &Matrix) -> (Vector, Matrix) {
        let b = self.basis.len();
        let mu = self.weights.mean();
        let m = rows.len();
        let hmu = Vector::from_fn(m, |r, _| {
            let blk = &mu.as_slice()[rows[r].dof * b..(rows[r].dof + 1) * b];
            rows[r].coef.iter().zip(blk).map(|(c, x)| c * x).sum()
        });
        let hsh = Matrix::from_fn(m, m, |r, s| {
            let d = rows[s].dof * b;
            (0..b).map(|k| rows[s].coef[k] * hs[(r, d + k)]).sum()
        });
        (hmu, crate::math::linalg::symmetrize(&hsh))
    }

    /// H μ_w, Σ_w Hᵀ and H Σ_w Hᵀ for the observation operator H given by `rows`.
    pub(crate) fn project(&self, rows: &[ObsRow]) -> (Vector, Matrix, Matrix) {
        let hs = self.h_sigma(rows);
        let (hmu, hsh) = self.finish(rows, &hs);
        // Σ_w Hᵀ = (H Σ_w)ᵀ because Σ_w is symmetric.
        (hmu, hs.transpose(), hsh)
    }

    /// Mean and covariance of H w for the rows.
    fn marginal(&self, rows: &[ObsRow]) -> (Vector, Matrix) {
        let hs = self.h_sigma(rows);
        self.finish(rows, &hs)
    }

    /// Mean positions at time t.
    pub fn mean(&self, t: f64) -> Result<Vector> {
        self.marginal_means(t, Deriv::Pos)
    }

    /// Mean velocities at time t.
    pub fn mean_vel(&self, t: f64) -> Result<Vector> {
        self.marginal_means(t, Deriv::Vel)
    }

    fn marginal_means(&self, t: f64, k: Deriv) -> Result<Vector> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, k)).collect();
        let rows = self.rows(t, &items)?;
        let b = self.basis.len();
        let mu = self.weights.mean();
        Ok(Vector::from_fn(self.dof, |d, _| {
            rows[d].coef.dot(&mu.rows(d * b, b))
        }))
    }

    /// Covariance of the positions at time t (dof × dof).
    pub fn cov(&self, t: f64) -> Result<Matrix> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, Deriv::Pos)).collect();
        Ok(self.marginal(&self.rows(t, &items)?).1)
    }

    /// Standard deviation of each position at time t.
    pub fn std(&self, t: f64) -> Result<Vector> {
        self.marginal_stds(t, Deriv::Pos)
    }

    /// Standard deviation of each velocity at time t.
    pub fn std_vel(&self, t: f64) -> Result<Vector> {
        self.marginal_stds(t, Deriv::Vel)
    }

    fn marginal_stds(&self, t: f64, k: Deriv) -> Result<Vector> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, k)).collect();
        let rows = self.rows(t, &items)?;
        let b = self.basis.len();
        let cov = self.weights.cov();
        Ok(Vector::from_fn(self.dof, |d, _| {
            let block = cov.view((d * b, d * b), (b, b));
            rows[d].coef.dot(&(block * &rows[d].coef)).max(0.0).sqrt()
        }))
    }

    /// Mean and covariance of the full state [q; q̇] (2·dof) at time t.
    pub fn state(&self, t: f64) -> Result<(Vector, Matrix)> {
        Ok(self.marginal(&self.state_rows(t)?))
    }

    /// Joint mean and covariance of the states at t0 and t1 (4·dof): the
    /// cross-covariance C = Ψ_{t0}ᵀ Σ_w Ψ_{t1} that the controller needs.
    pub fn state_pair(&self, t0: f64, t1: f64) -> Result<(Vector, Matrix)> {
        let mut rows = self.state_rows(t0)?;
        rows.extend(self.state_rows(t1)?);
        Ok(self.marginal(&rows))
    }

    /// Mean positions at each time (rows = times, columns = DOFs): Φ μ_d per DOF.
    pub fn mean_traj(&self, times: &[f64]) -> Result<Matrix> {
        let (phi, _) = self.design(times)?;
        let b = self.basis.len();
        let mu = self.weights.mean();
        let mut out = Matrix::zeros(times.len(), self.dof);
        for d in 0..self.dof {
            out.set_column(d, &(&phi * mu.rows(d * b, b)));
        }
        Ok(out)
    }

    /// Position standard deviations at each time (rows = times, columns =
    /// DOFs): the row sums of (Φ Σ_dd) ∘ Φ, one product per DOF.
    pub fn std_traj(&self, times: &[f64]) -> Result<Matrix> {
        let (phi, _) = self.design(times)?;
        let b = self.basis.len();
        let cov = self.weights.cov();
        let mut out = Matrix::zeros(times.len(), self.dof);
        for d in 0..self.dof {
            let ps = &phi * cov.view((d * b, d * b), (b, b));
            for k in 0..times.len() {
                out[(k, d)] = ps.row(k).dot(&phi.row(k)).max(0.0).sqrt();
            }
        }
        Ok(out)
    }

    /// `n + 1` evenly spaced times over [0, T].
    pub fn default_times(&self, n: usize) -> Vec<f64> {
        let n = n.max(1);
        (0..=n)
            .map(|k| self.duration * k as f64 / n as f64)
            .collect()
    }

    /// The basis matrices Φ (K×B) and Φ̇ (K×B) at the given times.
    pub(crate) fn design(&self, times: &[f64]) -> Result<(Matrix, Matrix)> {
        let b = self.basis.len();
        let mut phi = Matrix::zeros(times.len(), b);
        let mut dphi = Matrix::zeros(times.len(), b);
        let zdot = 1.0 / self.duration;
        for (k, &t) in times.iter().enumerate() {
            let (p, dp) = self.basis.eval_with_derivative(self.phase(t)?);
            phi.set_row(k, &p.transpose());
            dphi.set_row(k, &(dp * zdot).transpose());
        }
        Ok((phi, dphi))
    }

    /// `n` movements drawn from the ProMP (w ~ N(μ_w, Σ_w), y = Ψᵀ w), with
    /// their velocities, at the given times.
    pub fn sample(&self, n: usize, times: &[f64], rng: &mut Rng) -> Result<Vec<Trajectory>> {
        if times.is_empty() {
            return Err(Error::invalid("sampling needs at least one time"));
        }
        let (phi, dphi) = self.design(times)?;
        let b = self.basis.len();
        let w = self.weights.sample_columns(n, rng)?;
        // One product per DOF for all samples: Y_d = Φ W_d (K × n).
        let mut pos = Vec::with_capacity(self.dof);
        let mut vel = Vec::with_capacity(self.dof);
        for d in 0..self.dof {
            let wd = w.rows(d * b, b);
            pos.push(&phi * wd);
            vel.push(&dphi * wd);
        }
        let k = times.len();
        (0..n)
            .map(|i| {
                let p = Matrix::from_fn(k, self.dof, |r, d| pos[d][(r, i)]);
                let v = Matrix::from_fn(k, self.dof, |r, d| vel[d][(r, i)]);
                Trajectory::with_velocities(times.to_vec(), p, Some(v))
            })
            .collect()
    }

    /// The state distribution on a time grid with the exact transitions between
    /// consecutive steps (for the feedback controller and plotting).
    pub fn trajdist(&self, times: &[f64]) -> Result<TrajDist> {
        if times.len() < 2 {
            return Err(Error::invalid(
                "a trajectory distribution needs at least two times",
            ));
        }
        let n = 2 * self.dof;
        let mut means = Vec::with_capacity(times.len());
        let mut covs = Vec::with_capacity(times.len());
        let mut trans = Vec::with_capacity(times.len() - 1);
        for k in 0..times.len() {
            if k + 1 < times.len() {
                let (m, c) = self.state_pair(times[k], times[k + 1])?;
                let sa = c.view((0, 0), (n, n)).into_owned();
                let cross = c.view((0, n), (n, n)).into_owned();
                trans.push(super::trajdist::regression(&sa, &cross)?);
                means.push(m.rows(0, n).into_owned());
                covs.push(sa);
            } else {
                let (m, c) = self.state(times[k])?;
                means.push(m);
                covs.push(c);
            }
        }
        let process = super::trajdist::Process {
            means: means.clone(),
            covs: covs.clone(),
            transitions: trans,
        };
        TrajDist::new(self.dof, times.to_vec(), means, covs, Some(process))
    }
}
