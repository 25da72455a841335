//! Learning a ProMP from demonstrations, and scoring a demonstration under one.
//!
//! Time is normalised per demonstration to the phase z = (t − t₀)/T_i, so demos
//! of different durations share the bases; the ProMP keeps the mean duration.
//!
//! - Least squares: each demo's weights by ridge regression
//!   w_d = (ΦᵀΦ + λI)⁻¹ Φᵀ y_d, then the sample mean and covariance (n − 1),
//!   plus λI so that Σ_w stays positive definite with few demos. The noise Σ_y
//!   (one variance per DOF) is the mean squared residual.
//! - EM (weights as latent variables, y_i = Φ_i w_i + ν, w_i ~ N(μ_w, Σ_w)) with
//!   an inverse-Wishart prior on Σ_w (Lazaric & Ghavamzadeh 2010) centred on
//!   s₀I, s₀ = tr(Σ_lsq)/n, with the weight of `prior` pseudo-demonstrations:
//!   Σ_w = (ν₀ s₀ I + Σ_i [(m_i − μ)(m_i − μ)ᵀ + S_i]) / (N + ν₀).
//!   The E-step posterior is written with the factor Σ_w = L Lᵀ,
//!   S_i = L (I + Lᵀ D_i L)⁻¹ Lᵀ, D_i = Φ_iᵀ Σ_y⁻¹ Φ_i (block-diagonal), which
//!   needs no inverse of Σ_w; demos on the same phase grid share S_i.

use super::basis::BasisSet;
use super::promp::ProMp;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::gaussian::Gaussian;
use crate::math::linalg::{cholesky_jitter, symmetrize};
use crate::math::{Matrix, Vector};

/// How the weight distribution is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitMethod {
    /// Per-demo ridge regression, then mean and covariance.
    Lsq,
    /// Expectation-maximisation with an inverse-Wishart prior.
    Em,
}

/// Options of [`fit`], checked by the caller.
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// Bases per DOF.
    pub basis: usize,
    /// Basis variance h in phase units² (None: from the spacing).
    pub width: Option<f64>,
    /// Ridge λ of the regression, also added to Σ_w's diagonal.
    pub ridge: f64,
    /// The estimator.
    pub method: FitMethod,
    /// A fixed observation noise variance (None: estimated).
    pub noise: Option<f64>,
    /// EM: weight ν₀ of the inverse-Wishart prior, in pseudo-demonstrations.
    pub prior: f64,
    /// EM: maximum number of iterations.
    pub iterations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            basis: 10,
            width: None,
            ridge: 1e-6,
            method: FitMethod::Lsq,
            noise: None,
            prior: 1.0,
            iterations: 100,
        }
    }
}

/// The basis matrix of one phase grid and its Gram matrix.
struct Design {
    z: Vec<f64>,
    phi: Matrix,
    gram: Matrix,
}

fn normalised_phase(tr: &Trajectory, what: &str) -> Result<Vec<f64>> {
    let d = tr.duration();
    if d.is_nan() || d <= 0.0 || tr.len() < 2 {
        return Err(Error::invalid(format!(
            "{what} needs at least two time steps and a positive duration, got {} steps over {d} s",
            tr.len()
        )));
    }
    let t0 = tr.times()[0];
    Ok(tr.times().iter().map(|t| (t - t0) / d).collect())
}

fn design(basis: &BasisSet, z: Vec<f64>) -> Design {
    let phi = Matrix::from_fn(z.len(), basis.len(), |_, _| 0.0);
    let mut phi = phi;
    for (k, &zk) in z.iter().enumerate() {
        phi.set_row(k, &basis.eval(zk).transpose());
    }
    let gram = phi.tr_mul(&phi);
    Design { z, phi, gram }
}

/// Learn a ProMP from demonstrations (owned trajectories or references to
/// them, so that a script's array is read in place rather than copied).
pub fn fit<D: AsRef<Trajectory>>(demos: &[D], o: &FitOptions) -> Result<ProMp> {
    let demos: Vec<&Trajectory> = demos.iter().map(AsRef::as_ref).collect();
    let demos = demos.as_slice();
    if demos.is_empty() {
        return Err(Error::invalid(
            "promp_fit needs at least one demonstration, got 0",
        ));
    }
    let dof = demos[0].dof();
    // Σ_w is (basis · dof)², and the design of each demonstration steps × basis.
    let nw = o.basis.saturating_mul(dof);
    crate::memory::check("promp_fit(#{ basis })", &[nw, nw.saturating_mul(2)], 8)?;
    if let Some((i, d)) = demos.iter().enumerate().find(|(_, d)| d.dof() != dof) {
        return Err(Error::invalid(format!(
            "all demonstrations must have the same number of DOFs: demo 0 has {dof}, demo {i} has {}",
            d.dof()
        )));
    }
    if !(o.ridge.is_finite() && o.ridge >= 0.0) {
        return Err(Error::invalid(format!(
            "the ridge must be a non-negative number, got {}",
            o.ridge
        )));
    }
    if let Some(v) = o.noise {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "the noise variance must be positive, got {v}"
            )));
        }
    }
    let basis = BasisSet::gaussian(o.basis, o.width)?;
    let b = basis.len();
    let n = dof * b;

    // One design per distinct phase grid; demo i uses designs[group[i]].
    let mut designs: Vec<Design> = Vec::new();
    let mut group = Vec::with_capacity(demos.len());
    for (i, d) in demos.iter().enumerate() {
        let z = normalised_phase(d, &format!("demonstration {i}"))?;
        match designs.iter().position(|g| g.z == z) {
            Some(g) => group.push(g),
            None => {
                designs.push(design(&basis, z));
                group.push(designs.len() - 1);
            }
        }
    }

    // Least squares per demo.
    let solvers = designs
        .iter()
        .map(|g| {
            cholesky_jitter(
                &(&g.gram + Matrix::identity(b, b) * o.ridge),
                "the regression matrix ΦᵀΦ + λI",
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let mut ws = Vec::with_capacity(demos.len());
    let mut sq = Vector::zeros(dof);
    let mut count = 0usize;
    for (i, d) in demos.iter().enumerate() {
        let g = &designs[group[i]];
        let y = d.positions();
        let w = solvers[group[i]].solve(&g.phi.tr_mul(y)); // B × dof
        let r = y - &g.phi * &w;
        for c in 0..dof {
            sq[c] += r.column(c).norm_squared();
        }
        count += y.nrows();
        // Column-major B × dof is exactly [w_1; …; w_n].
        ws.push(Vector::from_column_slice(w.as_slice()));
    }
    let noise = match o.noise {
        Some(v) => Vector::from_element(dof, v),
        None => sq.map(|s| (s / count as f64).max(1e-12)),
    };
    let nd = demos.len() as f64;
    let mean = ws.iter().fold(Vector::zeros(n), |a, w| a + w) / nd;
    let mut cov = Matrix::identity(n, n) * o.ridge;
    if demos.len() > 1 {
        let mut scatter = Matrix::zeros(n, n);
        for w in &ws {
            let e = w - &mean;
            scatter.ger(1.0, &e, &e, 1.0);
        }
        cov += scatter / (nd - 1.0);
    }
    let duration = demos.iter().map(|d| d.duration()).sum::<f64>() / nd;
    let lsq = ProMp::new(
        basis.clone(),
        dof,
        duration,
        Gaussian::new(mean, cov)?,
        noise,
    )?;
    match o.method {
        FitMethod::Lsq => Ok(lsq),
        FitMethod::Em => em(demos, &designs, &group, lsq, o),
    }
}

/// The E-step quantities of one phase grid: X with S = X Xᵀ.
fn posterior_factor(l: &Matrix, g: &Design, noise: &Vector, b: usize) -> Result<Matrix> {
    let n = l.nrows();
    let dof = noise.len();
    // D L, D block-diagonal with blocks ΦᵀΦ/σ_d².
    let mut dl = Matrix::zeros(n, n);
    for d in 0..dof {
        let rows = &g.gram * l.rows(d * b, b) / noise[d];
        dl.rows_mut(d * b, b).copy_from(&rows);
    }
    let a = Matrix::identity(n, n) + l.tr_mul(&dl);
    let c = cholesky_jitter(&a, "I + Lᵀ D L")?;
    // X = L C⁻ᵀ, i.e. Xᵀ = C⁻¹ Lᵀ.
    let xt = c
        .l()
        .solve_lower_triangular(&l.transpose())
        .ok_or_else(|| Error::numerical("the E-step factor is singular"))?;
    Ok(xt.transpose())
}

fn em(
    demos: &[&Trajectory],
    designs: &[Design],
    group: &[usize],
    init: ProMp,
    o: &FitOptions,
) -> Result<ProMp> {
    if !(o.prior.is_finite() && o.prior >= 0.0) {
        return Err(Error::invalid(format!(
            "the EM prior weight must be a non-negative number, got {}",
            o.prior
        )));
    }
    let dof = init.dof();
    let b = init.basis().len();
    let n = dof * b;
    let nd = demos.len() as f64;
    let s0 = init.weights().cov().trace() / n as f64;
    let prior = Matrix::identity(n, n) * (o.prior * s0);
    let mut mean = init.weights().mean().clone();
    let mut cov = init.weights().cov().clone();
    let mut noise = init.noise().clone();
    let total: usize = demos.iter().map(|d| d.len()).sum();
    for _ in 0..o.iterations.max(1) {
        let l = cholesky_jitter(&cov, "Σ_w")?.l();
        let xs = designs
            .iter()
            .map(|g| posterior_factor(&l, g, &noise, b))
            .collect::<Result<Vec<_>>>()?;
        let ss: Vec<Matrix> = xs.iter().map(|x| x * x.transpose()).collect();
        // E-step: posterior means m_i = μ + S Hᵀ Σ_y⁻¹ (y − H μ).
        let mut ms = Vec::with_capacity(demos.len());
        for (i, d) in demos.iter().enumerate() {
            let g = &designs[group[i]];
            let y = d.positions();
            let mut rhs = Vector::zeros(n);
            for c in 0..dof {
                let e = y.column(c) - &g.phi * mean.rows(c * b, b);
                rhs.rows_mut(c * b, b)
                    .copy_from(&(g.phi.tr_mul(&e) / noise[c]));
            }
            ms.push(&mean + &ss[group[i]] * rhs);
        }
        // M-step.
        let new_mean = ms.iter().fold(Vector::zeros(n), |a, m| a + m) / nd;
        let mut acc = prior.clone();
        let mut sq = Vector::zeros(dof);
        for (i, m) in ms.iter().enumerate() {
            let e = m - &new_mean;
            acc.ger(1.0, &e, &e, 1.0);
            acc += &ss[group[i]];
            let g = &designs[group[i]];
            let y = demos[i].positions();
            let s = &ss[group[i]];
            for c in 0..dof {
                let r = y.column(c) - &g.phi * m.rows(c * b, b);
                let sdd = s.view((c * b, c * b), (b, b));
                sq[c] += r.norm_squared() + (&g.gram * sdd).trace();
            }
        }
        let new_cov = symmetrize(&(acc / (nd + o.prior)));
        let new_noise = match o.noise {
            Some(v) => Vector::from_element(dof, v),
            None => sq.map(|s| (s / total as f64).max(1e-12)),
        };
        let dm = (&new_mean - &mean).amax() / (1.0 + mean.amax());
        let dc = (&new_cov - &cov).amax() / cov.amax().max(1e-300);
        mean = new_mean;
        cov = new_cov;
        noise = new_noise;
        if dm < 1e-8 && dc < 1e-6 {
            break;
        }
    }
    init.with_weights(Gaussian::new(mean, cov)?, noise)
}

impl ProMp {
    /// log p(Y | ProMP) of a demonstration, with the observation noise:
    /// vec Y ~ N(H μ_w, H Σ_w Hᵀ + Σ_y ⊗ I). Time is normalised as in `fit`.
    ///
    /// Evaluated in weight space with Σ_w = L Lᵀ and A = I + Lᵀ Hᵀ R⁻¹ H L:
    /// log|R + HΣHᵀ| = log|R| + log|A| and
    /// eᵀ(R + HΣHᵀ)⁻¹e = eᵀR⁻¹e − vᵀA⁻¹v, v = Lᵀ Hᵀ R⁻¹ e.
    pub fn log_likelihood(&self, traj: &Trajectory) -> Result<f64> {
        if traj.dof() != self.dof() {
            return Err(Error::invalid(format!(
                "log_likelihood needs a trajectory with {} DOFs, got {}",
                self.dof(),
                traj.dof()
            )));
        }
        let dof = self.dof();
        let b = self.basis().len();
        let n = dof * b;
        let g = design(self.basis(), normalised_phase(traj, "the trajectory")?);
        let noise = self.noise().map(|v| v.max(1e-12));
        let l = self.weights().factor()?;
        let mu = self.weights().mean();
        let y = traj.positions();
        let mut dl = Matrix::zeros(n, n);
        let mut hre = Vector::zeros(n);
        let mut quad = 0.0;
        let mut log_r = 0.0;
        for c in 0..dof {
            let e = y.column(c) - &g.phi * mu.rows(c * b, b);
            quad += e.norm_squared() / noise[c];
            log_r += y.nrows() as f64 * noise[c].ln();
            hre.rows_mut(c * b, b)
                .copy_from(&(g.phi.tr_mul(&e) / noise[c]));
            dl.rows_mut(c * b, b)
                .copy_from(&(&g.gram * l.rows(c * b, b) / noise[c]));
        }
        let a = Matrix::identity(n, n) + l.tr_mul(&dl);
        let ca = cholesky_jitter(&a, "I + Lᵀ D L")?;
        let v = l.tr_mul(&hre);
        let quad = quad - v.dot(&ca.solve(&v));
        let log_det = log_r + crate::math::linalg::log_det_chol(&ca);
        let m = (y.nrows() * dof) as f64;
        Ok(-0.5 * (m * (2.0 * std::f64::consts::PI).ln() + log_det + quad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::gaussian::Gaussian;

    /// log_likelihood against the dense formula for a small case.
    #[test]
    fn log_likelihood_matches_dense() {
        let basis = BasisSet::gaussian(3, None).unwrap();
        let mut c = Matrix::identity(6, 6) * 0.1;
        c[(0, 4)] = 0.05;
        c[(4, 0)] = 0.05;
        let w = Gaussian::new(Vector::from_fn(6, |i, _| i as f64 * 0.1), c.clone()).unwrap();
        let p = ProMp::new(basis.clone(), 2, 1.0, w, Vector::from_vec(vec![0.01, 0.02])).unwrap();
        let times: Vec<f64> = (0..5).map(|k| k as f64 * 0.25).collect();
        let y = Matrix::from_fn(5, 2, |r, c| (r as f64 * 0.3 + c as f64).sin());
        let tr = Trajectory::new(times.clone(), y.clone()).unwrap();
        // Dense: H is (5·2) × 6, rows ordered DOF by DOF like vec(Y).
        let mut h = Matrix::zeros(10, 6);
        for (k, &t) in times.iter().enumerate() {
            let psi = basis.eval(t);
            for d in 0..2 {
                for j in 0..3 {
                    h[(d * 5 + k, d * 3 + j)] = psi[j];
                }
            }
        }
        let mut r = Matrix::zeros(10, 10);
        for i in 0..10 {
            r[(i, i)] = if i < 5 { 0.01 } else { 0.02 };
        }
        let dense = Gaussian::new(
            &h * Vector::from_fn(6, |i, _| i as f64 * 0.1),
            &h * &c * h.transpose() + r,
        )
        .unwrap();
        let yv = Vector::from_column_slice(y.as_slice());
        let expect = dense.log_pdf(&yv).unwrap();
        assert!((p.log_likelihood(&tr).unwrap() - expect).abs() < 1e-8);
    }
}
