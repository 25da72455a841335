//! Multivariate Gaussians N(μ, Σ) with a cached Cholesky factor: sampling,
//! log-density, KL divergence, (tempered) products and conditioning on a linear
//! observation.
//!
//! Products are taken pairwise in moment form,
//! N(μ_a, Σ_a)·N(μ_b, Σ_b) ∝ N(μ_a + Σ_a S⁻¹(μ_b − μ_a), Σ_a S⁻¹ Σ_b), S = Σ_a + Σ_b,
//! which equals the information form Λ = Σ_a⁻¹ + Σ_b⁻¹, μ = Λ⁻¹(Σ_a⁻¹μ_a + Σ_b⁻¹μ_b)
//! but needs only a solve with the well-conditioned sum S, never the inverse of
//! a (possibly nearly singular) covariance. A tempered factor p(x)^α is the
//! Gaussian with covariance Σ/α.

use super::linalg::{cholesky_jitter, symmetric_downdate, symmetrize, symmetrize_in_place};
use super::{Matrix, Vector};
use crate::error::{Error, Result};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// A multivariate Gaussian N(μ, Σ).
///
/// The lower Cholesky factor L (Σ ≈ L Lᵀ, with jitter when Σ is positive
/// definite only up to round-off) is computed once, on first use, and kept.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "GaussianData", into = "GaussianData")]
pub struct Gaussian {
    mean: Vector,
    cov: Matrix,
    chol: OnceLock<Matrix>,
}

/// The serialised form: mean and covariance only (the factor is recomputed).
#[derive(Serialize, Deserialize)]
struct GaussianData {
    mean: Vector,
    cov: Matrix,
}

impl TryFrom<GaussianData> for Gaussian {
    type Error = Error;
    fn try_from(d: GaussianData) -> Result<Self> {
        Gaussian::new(d.mean, d.cov)
    }
}

impl From<Gaussian> for GaussianData {
    fn from(g: Gaussian) -> Self {
        GaussianData {
            mean: g.mean,
            cov: g.cov,
        }
    }
}

impl PartialEq for Gaussian {
    fn eq(&self, other: &Self) -> bool {
        self.mean == other.mean && self.cov == other.cov
    }
}

impl Gaussian {
    /// N(mean, cov); fails unless `cov` is square, matches `mean` and is
    /// positive definite (up to a small jitter).
    pub fn new(mean: Vector, cov: Matrix) -> Result<Self> {
        let g = Self::unchecked(mean, cov)?;
        g.factor()?;
        Ok(g)
    }

    /// N(mean, cov) whose covariance is positive definite by construction (a
    /// product or a conditioning result); the factor is computed lazily.
    pub(crate) fn unchecked(mean: Vector, cov: Matrix) -> Result<Self> {
        Self::check_parts(&mean, &cov)?;
        let mut cov = cov;
        symmetrize_in_place(&mut cov);
        Ok(Gaussian {
            mean,
            cov,
            chol: OnceLock::new(),
        })
    }

    /// N(mean, cov) for a covariance that is exactly symmetric and positive
    /// definite by construction (no symmetrising pass); dimensions and a finite
    /// mean are still checked.
    pub(crate) fn from_symmetric(mean: Vector, cov: Matrix) -> Result<Self> {
        Self::check_parts(&mean, &cov)?;
        Ok(Gaussian {
            mean,
            cov,
            chol: OnceLock::new(),
        })
    }

    fn check_parts(mean: &Vector, cov: &Matrix) -> Result<()> {
        if cov.nrows() != mean.len() || cov.ncols() != mean.len() {
            return Err(Error::invalid(format!(
                "a Gaussian of dimension {} needs a {}x{} covariance, got {}x{}",
                mean.len(),
                mean.len(),
                mean.len(),
                cov.nrows(),
                cov.ncols()
            )));
        }
        if mean.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "a Gaussian's mean contains NaN or infinity",
            ));
        }
        Ok(())
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean μ.
    pub fn mean(&self) -> &Vector {
        &self.mean
    }

    /// The covariance Σ.
    pub fn cov(&self) -> &Matrix {
        &self.cov
    }

    /// The lower Cholesky factor L of Σ (computed on first use).
    pub fn factor(&self) -> Result<&Matrix> {
        if let Some(l) = self.chol.get() {
            return Ok(l);
        }
        let l = cholesky_jitter(&self.cov, "the covariance")?.l();
        Ok(self.chol.get_or_init(|| l))
    }

    /// One draw x = μ + L ε, ε ~ N(0, I).
    pub fn sample(&self, rng: &mut Rng) -> Result<Vector> {
        Ok(super::linalg::sample_mvn(&self.mean, self.factor()?, rng))
    }

    /// log N(x | μ, Σ).
    pub fn log_pdf(&self, x: &Vector) -> Result<f64> {
        if x.len() != self.dim() {
            return Err(Error::invalid(format!(
                "log_pdf needs a point of dimension {}, got {}",
                self.dim(),
                x.len()
            )));
        }
        let l = self.factor()?;
        let e = l
            .solve_lower_triangular(&(x - &self.mean))
            .ok_or_else(|| Error::numerical("the covariance factor is singular"))?;
        let log_det: f64 = 2.0 * l.diagonal().iter().map(|v| v.ln()).sum::<f64>();
        let n = self.dim() as f64;
        Ok(-0.5 * (n * (2.0 * std::f64::consts::PI).ln() + log_det + e.norm_squared()))
    }

    /// KL(self ‖ other) = ½[tr(Σ₂⁻¹Σ₁) + (μ₂−μ₁)ᵀΣ₂⁻¹(μ₂−μ₁) − n + ln|Σ₂| − ln|Σ₁|],
    /// with tr(Σ₂⁻¹Σ₁) = ‖L₂⁻¹L₁‖²_F so that no inverse is formed.
    pub fn kl(&self, other: &Gaussian) -> Result<f64> {
        if other.dim() != self.dim() {
            return Err(Error::invalid(format!(
                "KL needs Gaussians of equal dimension, got {} and {}",
                self.dim(),
                other.dim()
            )));
        }
        let l1 = self.factor()?;
        let l2 = other.factor()?;
        let singular = || Error::numerical("the covariance factor is singular");
        let a = l2.solve_lower_triangular(l1).ok_or_else(singular)?;
        let b = l2
            .solve_lower_triangular(&(&other.mean - &self.mean))
            .ok_or_else(singular)?;
        let ld1: f64 = l1.diagonal().iter().map(|v| v.ln()).sum();
        let ld2: f64 = l2.diagonal().iter().map(|v| v.ln()).sum();
        Ok(0.5 * (a.norm_squared() + b.norm_squared() - self.dim() as f64) + ld2 - ld1)
    }

    /// The tempered product Π_i p_i(x)^{α_i}, normalised.
    ///
    /// In information form Λ* = Σ_i α_i Σ_i⁻¹ and μ* = Σ* Σ_i α_i Σ_i⁻¹ μ_i (the
    /// factor in front is Σ* = Λ*⁻¹ itself); computed here pairwise in moment
    /// form (see the module comment). Factors with α = 0 drop out; negative or
    /// all-zero activations are an error.
    pub fn product(factors: &[(&Gaussian, f64)]) -> Result<Gaussian> {
        let mut acc: Option<(Vector, Matrix)> = None;
        for (i, (g, a)) in factors.iter().enumerate() {
            if !(a.is_finite() && *a >= 0.0) {
                return Err(Error::invalid(format!(
                    "activations must be non-negative numbers, but activation {i} is {a}"
                )));
            }
            if *a == 0.0 {
                continue;
            }
            let cov_i = g.cov() / *a;
            acc = Some(match acc {
                None => (g.mean().clone(), cov_i),
                Some((m, c)) => {
                    if m.len() != g.dim() {
                        return Err(Error::invalid(format!(
                            "a product needs Gaussians of equal dimension, got {} and {}",
                            m.len(),
                            g.dim()
                        )));
                    }
                    product_pair(&m, &c, g.mean(), &cov_i)?
                }
            });
        }
        match acc {
            Some((m, c)) => Gaussian::unchecked(m, c),
            None => Err(Error::invalid(
                "a product needs at least one positive activation, but all are zero",
            )),
        }
    }

    /// Condition on a linear observation y = H x + ν, ν ~ N(0, R), given the
    /// projections the caller computed for its H: `sh` = Σ Hᵀ (n×m),
    /// `hsh` = H Σ Hᵀ (m×m), `hmu` = H μ.
    ///
    /// K = Σ Hᵀ (R + H Σ Hᵀ)⁻¹, μ' = μ + K (y − H μ), Σ' = Σ − K H Σ, with the
    /// gain computed by a Cholesky solve.
    pub fn condition_projected(
        &self,
        sh: &Matrix,
        hsh: &Matrix,
        hmu: &Vector,
        y: &Vector,
        r: &Matrix,
    ) -> Result<Gaussian> {
        let m = y.len();
        if hmu.len() != m || r.shape() != (m, m) || hsh.shape() != (m, m) {
            return Err(Error::invalid(format!(
                "conditioning on {m} values needs a {m}x{m} accuracy matrix, got {}x{}",
                r.nrows(),
                r.ncols()
            )));
        }
        let s = hsh + r;
        // S = R + H Σ Hᵀ is small (m × m, one row per observed value) and well
        // conditioned (R ≻ 0), so its inverse from the Cholesky factor is as
        // accurate as m triangular solves per column of Σ Hᵀ and turns the
        // gain into one matrix product: K = (Σ Hᵀ) S⁻¹.
        let s_inv = cholesky_jitter(&s, "the innovation covariance R + H Σ Hᵀ")?.inverse();
        let gain = sh * s_inv;
        let mean = &self.mean + &gain * (y - hmu);
        // Σ' = Σ − K (Σ Hᵀ)ᵀ, a symmetric rank-m update.
        let cov = symmetric_downdate(&self.cov, &gain, sh);
        Gaussian::from_symmetric(mean, cov)
    }

    /// Condition on y = H x + ν, ν ~ N(0, R).
    pub fn condition(&self, h: &Matrix, y: &Vector, r: &Matrix) -> Result<Gaussian> {
        if h.ncols() != self.dim() || h.nrows() != y.len() {
            return Err(Error::invalid(format!(
                "the observation matrix must be {}x{}, got {}x{}",
                y.len(),
                self.dim(),
                h.nrows(),
                h.ncols()
            )));
        }
        let sh = &self.cov * h.transpose();
        let hsh = h * &sh;
        let hmu = h * &self.mean;
        self.condition_projected(&sh, &hsh, &hmu, y, r)
    }
}

/// The moment-form product of two Gaussians (see the module comment).
pub(crate) fn product_pair(
    ma: &Vector,
    ca: &Matrix,
    mb: &Vector,
    cb: &Matrix,
) -> Result<(Vector, Matrix)> {
    let chol = cholesky_jitter(&(ca + cb), "the sum of the factors' covariances")?;
    let mean = ma + ca * chol.solve(&(mb - ma));
    let cov = symmetrize(&(ca * chol.solve(cb)));
    Ok((mean, cov))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g1(m: f64, v: f64) -> Gaussian {
        Gaussian::new(Vector::from_element(1, m), Matrix::from_element(1, 1, v)).unwrap()
    }

    /// The tempered product of two 1-D Gaussians against brute-force moments on
    /// a grid; catches the (Σ*)⁻¹ typo in the printed blending formula.
    #[test]
    fn product_matches_grid() {
        let (a, b) = (g1(-1.0, 0.5), g1(2.0, 2.0));
        for (wa, wb) in [(1.0, 1.0), (0.3, 0.7), (2.0, 0.5)] {
            let p = Gaussian::product(&[(&a, wa), (&b, wb)]).unwrap();
            let (mut z, mut m1, mut m2) = (0.0, 0.0, 0.0);
            let n = 40001;
            for k in 0..n {
                let x = -20.0 + 40.0 * k as f64 / (n - 1) as f64;
                let xv = Vector::from_element(1, x);
                let d = (wa * a.log_pdf(&xv).unwrap() + wb * b.log_pdf(&xv).unwrap()).exp();
                z += d;
                m1 += d * x;
                m2 += d * x * x;
            }
            let mean = m1 / z;
            let var = m2 / z - mean * mean;
            assert!((p.mean()[0] - mean).abs() < 1e-6, "{wa},{wb}");
            assert!((p.cov()[(0, 0)] - var).abs() < 1e-6, "{wa},{wb}");
        }
        // Zero activation gives back the other factor.
        let p = Gaussian::product(&[(&a, 1.0), (&b, 0.0)]).unwrap();
        assert_eq!(p.mean()[0], -1.0);
        assert!(Gaussian::product(&[(&a, 0.0), (&b, 0.0)]).is_err());
        assert!(Gaussian::product(&[(&a, -1.0), (&b, 1.0)]).is_err());
    }

    #[test]
    fn log_pdf_and_kl() {
        let m = Vector::from_vec(vec![1.0, -2.0]);
        let c = Matrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
        let g = Gaussian::new(m.clone(), c.clone()).unwrap();
        // At the mean: −½(2 ln 2π + ln det Σ), det Σ = 1.75.
        let expect = -(2.0 * std::f64::consts::PI).ln() - 0.5 * 1.75f64.ln();
        assert!((g.log_pdf(&m).unwrap() - expect).abs() < 1e-12);
        assert!(g.kl(&g).unwrap().abs() < 1e-12);
        // 1-D closed form: KL(N(0,1) ‖ N(1,4)) = ln 2 + (1 + 1)/8 − ½.
        let kl = g1(0.0, 1.0).kl(&g1(1.0, 4.0)).unwrap();
        assert!((kl - (2f64.ln() + 0.25 - 0.5)).abs() < 1e-12);
        assert!(Gaussian::new(m, Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])).is_err());
    }

    #[test]
    fn conditioning_matches_closed_form() {
        // x ~ N(0, [[1, .8], [.8, 1]]); observe x₀ = 1 exactly-ish.
        let g = Gaussian::new(
            Vector::zeros(2),
            Matrix::from_row_slice(2, 2, &[1.0, 0.8, 0.8, 1.0]),
        )
        .unwrap();
        let h = Matrix::from_row_slice(1, 2, &[1.0, 0.0]);
        let c = g
            .condition(
                &h,
                &Vector::from_element(1, 1.0),
                &Matrix::from_element(1, 1, 1e-12),
            )
            .unwrap();
        assert!((c.mean()[0] - 1.0).abs() < 1e-9);
        assert!((c.mean()[1] - 0.8).abs() < 1e-9);
        assert!((c.cov()[(1, 1)] - 0.36).abs() < 1e-9);
    }

    #[test]
    fn serde_roundtrip() {
        let g = g1(0.5, 2.0);
        let s = serde_json::to_string(&g).unwrap();
        let back: Gaussian = serde_json::from_str(&s).unwrap();
        assert_eq!(g, back);
    }
}
