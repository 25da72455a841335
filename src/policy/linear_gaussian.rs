//! The linear-Gaussian upper-level policy π(θ|s) = N(θ | a + Aφ(s), Σ) and its
//! weighted maximum-likelihood fit (algorithms.md §2): weighted ridge regression
//! of [a A] on [1, φ(s)], Σ from the residuals of the NEW mean with the unbiased
//! normaliser Z = Σp − Σp²/Σp, then shrinkage towards the old Σ and an
//! eigenvalue floor so that Σ stays positive definite.

use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::linalg::{
    cholesky_jitter, floor_eigenvalues, log_det_chol, sample_mvn, spd_solve, symmetrize,
};
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// π(θ|s) = N(θ | a + Aφ(s), Σ).
///
/// The Cholesky factor of Σ is computed once at construction (the policy is
/// immutable, so the cache can never go stale).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "LinearGaussianData", into = "LinearGaussianData")]
pub struct LinearGaussian {
    a: Vector,
    big_a: Matrix,
    cov: Matrix,
    context_dim: usize,
    features: Features,
    chol: Matrix,
}

/// The serialised form of a [`LinearGaussian`] (without the cached factor).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LinearGaussianData {
    /// The offset a.
    pub a: Vector,
    /// The gain A (dim θ × dim φ).
    pub big_a: Matrix,
    /// The covariance Σ.
    pub cov: Matrix,
    /// The context dimension.
    pub context_dim: usize,
    /// The features φ.
    pub features: Features,
}

impl TryFrom<LinearGaussianData> for LinearGaussian {
    type Error = Error;
    fn try_from(d: LinearGaussianData) -> Result<Self> {
        LinearGaussian::new(d.a, d.big_a, d.cov, d.context_dim, d.features)
    }
}

impl From<LinearGaussian> for LinearGaussianData {
    fn from(p: LinearGaussian) -> Self {
        LinearGaussianData {
            a: p.a,
            big_a: p.big_a,
            cov: p.cov,
            context_dim: p.context_dim,
            features: p.features,
        }
    }
}

impl PartialEq for LinearGaussian {
    fn eq(&self, o: &Self) -> bool {
        self.a == o.a
            && self.big_a == o.big_a
            && self.cov == o.cov
            && self.context_dim == o.context_dim
            && self.features == o.features
    }
}

/// Options of the weighted maximum-likelihood fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeightedMl {
    /// Ridge on the gain A, relative to the mean weighted second moment of φ
    /// (the offset a is not regularised).
    pub ridge: f64,
    /// Absolute floor on the eigenvalues of the new Σ.
    pub min_eig: f64,
    /// Shrinkage β ∈ [0, 1]: Σ = (1 − β) Σ_ML + β Σ_old.
    pub shrink: f64,
    /// Entropy-loss bound γ ≥ 0 (nats per update), or `None` for no bound:
    /// if the fitted Σ has H(π_new) < H(π_old) − γ, Σ is scaled by
    /// c = exp(2 (H(π_old) − γ − H(π_new)) / d), so that the entropy falls by
    /// exactly γ and Σ keeps its shape. The KL bound of REPS limits how far
    /// the sample distribution moves, not how fast Σ contracts: with many
    /// cheap samples (GPREPS's virtual ones) it can spend the whole bound on
    /// shrinking Σ, and the mean then stalls, since each update moves it by
    /// about σ√(2ε). Bounding the entropy loss is MORE's remedy (Abdolmaleki
    /// et al. 2015), applied here after the weighted ML fit.
    #[serde(default)]
    pub entropy_loss: Option<f64>,
}

impl Default for WeightedMl {
    fn default() -> Self {
        WeightedMl {
            ridge: 1e-6,
            min_eig: 1e-10,
            shrink: 0.0,
            entropy_loss: None,
        }
    }
}

impl WeightedMl {
    /// Check the options once (ridge ≥ 0, min_eig > 0, shrink in [0, 1],
    /// entropy_loss ≥ 0).
    pub fn validate(&self) -> Result<()> {
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid(format!(
                "the ridge must be a non-negative number, got {}",
                self.ridge
            )));
        }
        if !(self.min_eig.is_finite() && self.min_eig > 0.0) {
            return Err(Error::invalid(format!(
                "the covariance floor must be a positive number, got {}",
                self.min_eig
            )));
        }
        if !(0.0..=1.0).contains(&self.shrink) {
            return Err(Error::invalid(format!(
                "the shrinkage must lie in [0, 1], got {}",
                self.shrink
            )));
        }
        if let Some(gamma) = self.entropy_loss {
            if !(gamma.is_finite() && gamma >= 0.0) {
                return Err(Error::invalid(format!(
                    "the entropy-loss bound must be a non-negative number of nats per update, got {gamma}"
                )));
            }
        }
        Ok(())
    }
}

/// ½ (d (1 + ln 2π) + log det Σ) = ½ log det(2πe Σ), the differential
/// entropy of a d-dimensional Gaussian, from log det Σ.
fn entropy_from_log_det(dim: usize, log_det: f64) -> f64 {
    0.5 * (dim as f64 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + log_det)
}

/// The differential entropy of N(·, Σ).
fn gaussian_entropy(cov: &Matrix, what: &str) -> Result<f64> {
    let c = cholesky_jitter(cov, what)?;
    Ok(entropy_from_log_det(cov.nrows(), log_det_chol(&c)))
}

impl LinearGaussian {
    /// π(θ|s) = N(a + Aφ(s), Σ); checks shapes, finiteness and that Σ is
    /// symmetric positive definite.
    pub fn new(
        a: Vector,
        big_a: Matrix,
        cov: Matrix,
        context_dim: usize,
        features: Features,
    ) -> Result<Self> {
        let n = a.len();
        if n == 0 {
            return Err(Error::invalid(
                "a linear-Gaussian policy needs at least one parameter",
            ));
        }
        features.check(context_dim)?;
        let k = features.dim(context_dim);
        if big_a.nrows() != n || big_a.ncols() != k {
            return Err(Error::invalid(format!(
                "the gain A must be {n}x{k} ({} features of a {context_dim}-D context), got {}x{}",
                features.name(),
                big_a.nrows(),
                big_a.ncols()
            )));
        }
        if cov.nrows() != n || cov.ncols() != n {
            return Err(Error::invalid(format!(
                "the covariance must be {n}x{n}, got {}x{}",
                cov.nrows(),
                cov.ncols()
            )));
        }
        if a.iter().chain(big_a.iter()).any(|x| !x.is_finite()) {
            return Err(Error::invalid("the policy mean contains NaN or infinity"));
        }
        let scale = cov.amax().max(1e-300);
        if (&cov - cov.transpose()).amax() > 1e-9 * scale {
            return Err(Error::invalid("the covariance must be symmetric"));
        }
        let cov = symmetrize(&cov);
        let chol = cholesky_jitter(&cov, "the policy covariance")?.l();
        Ok(LinearGaussian {
            a,
            big_a,
            cov,
            context_dim,
            features,
            chol,
        })
    }

    /// A policy whose mean does not depend on the context yet (A = 0).
    pub fn from_mean(
        mean: Vector,
        cov: Matrix,
        context_dim: usize,
        features: Features,
    ) -> Result<Self> {
        let k = features.dim(context_dim);
        let n = mean.len();
        Self::new(mean, Matrix::zeros(n, k), cov, context_dim, features)
    }

    /// The offset a.
    pub fn offset(&self) -> &Vector {
        &self.a
    }

    /// The gain A (dim θ × dim φ).
    pub fn gain(&self) -> &Matrix {
        &self.big_a
    }

    /// The features φ.
    pub fn features(&self) -> &Features {
        &self.features
    }

    /// The mean a + Aφ(s).
    pub fn mean(&self, s: &Vector) -> Result<Vector> {
        let phi = self.features.phi_checked(s, self.context_dim)?;
        Ok(self.mean_phi(&phi))
    }

    /// The mean a + Aφ for precomputed features φ (of the right length).
    pub fn mean_phi(&self, phi: &Vector) -> Vector {
        if self.big_a.ncols() == 0 {
            self.a.clone()
        } else {
            &self.a + &self.big_a * phi
        }
    }

    /// The covariance Σ.
    pub fn cov(&self) -> &Matrix {
        &self.cov
    }

    /// The lower Cholesky factor L of Σ = L Lᵀ.
    pub fn chol(&self) -> &Matrix {
        &self.chol
    }

    /// Dimension of θ.
    pub fn dim(&self) -> usize {
        self.a.len()
    }

    /// Dimension of the context s.
    pub fn context_dim(&self) -> usize {
        self.context_dim
    }

    /// A draw θ ~ π(θ|s).
    pub fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        let m = self.mean(s)?;
        Ok(sample_mvn(&m, &self.chol, rng))
    }

    /// The differential entropy ½ log det(2πe Σ) (independent of s).
    pub fn entropy(&self) -> f64 {
        let ld = 2.0 * self.chol.diagonal().iter().map(|x| x.ln()).sum::<f64>();
        entropy_from_log_det(self.dim(), ld)
    }

    /// log π(θ|s).
    pub fn log_pdf(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        if theta.len() != self.dim() {
            return Err(Error::invalid(format!(
                "expected θ of dimension {}, got {}",
                self.dim(),
                theta.len()
            )));
        }
        let e = theta - self.mean(s)?;
        let z = self
            .chol
            .solve_lower_triangular(&e)
            .ok_or_else(|| Error::numerical("the policy covariance factor is singular"))?;
        let n = self.dim() as f64;
        let ld = 2.0 * self.chol.diagonal().iter().map(|x| x.ln()).sum::<f64>();
        Ok(-0.5 * (z.norm_squared() + ld + n * (2.0 * std::f64::consts::PI).ln()))
    }

    /// The same mean with a new covariance.
    pub fn with_cov(&self, cov: Matrix) -> Result<Self> {
        Self::new(
            self.a.clone(),
            self.big_a.clone(),
            cov,
            self.context_dim,
            self.features.clone(),
        )
    }

    /// Weighted maximum likelihood: a new policy with the same features fitted to
    /// contexts (rows, N × context_dim), parameters (rows, N × dim θ) and
    /// non-negative weights p_i.
    ///
    /// [a A] solves the weighted ridge normal equations through a Cholesky solve;
    /// Σ = Σ p_i e_i e_iᵀ / Z uses the residuals e_i of the new mean and
    /// Z = Σp − Σp²/Σp. If Z vanishes (all weight on one sample) the old Σ is
    /// kept instead of a zero matrix. Then Σ ← (1 − β) Σ + β Σ_old and its
    /// eigenvalues are floored at `min_eig`.
    pub fn fit_weighted(
        &self,
        contexts: &Matrix,
        params: &Matrix,
        weights: &Vector,
        ml: &WeightedMl,
    ) -> Result<Self> {
        if contexts.nrows() != params.nrows() || contexts.ncols() != self.context_dim {
            return Err(Error::invalid(format!(
                "expected {} contexts of dimension {}, got {}x{}",
                params.nrows(),
                self.context_dim,
                contexts.nrows(),
                contexts.ncols()
            )));
        }
        let phi = self.features.matrix(contexts)?;
        self.fit_weighted_phi(&phi, params, weights, ml)
    }

    /// [`LinearGaussian::fit_weighted`] with the feature matrix Φ (N × dim φ,
    /// rows φ(s_i) of this policy's features) already computed.
    pub fn fit_weighted_phi(
        &self,
        phi: &Matrix,
        params: &Matrix,
        weights: &Vector,
        ml: &WeightedMl,
    ) -> Result<Self> {
        ml.validate()?;
        let n_s = params.nrows();
        let n = self.dim();
        if params.ncols() != n {
            return Err(Error::invalid(format!(
                "the samples' θ have dimension {} but the policy has {n}",
                params.ncols()
            )));
        }
        let k = self.big_a.ncols();
        if phi.nrows() != n_s || phi.ncols() != k {
            return Err(Error::invalid(format!(
                "expected a {n_s}x{k} feature matrix, got {}x{}",
                phi.nrows(),
                phi.ncols()
            )));
        }
        if weights.len() != n_s {
            return Err(Error::invalid(format!(
                "expected {n_s} weights, got {}",
                weights.len()
            )));
        }
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return Err(Error::numerical(
                "sample weights must be finite and non-negative",
            ));
        }
        let sum_p: f64 = weights.sum();
        if sum_p <= 0.0 {
            return Err(Error::numerical("sample weights sum to zero"));
        }
        // Normalised weights: the fit is invariant to their scale.
        let p = weights / sum_p;
        // X = [1, φ] (N × (1+k)); normal equations (XᵀPX + λ R) β = XᵀPΘ.
        let mut x = Matrix::zeros(n_s, 1 + k);
        x.column_mut(0).fill(1.0);
        if k > 0 {
            x.view_mut((0, 1), (n_s, k)).copy_from(phi);
        }
        // Rows scaled by p, done column by column (contiguous).
        let scale_rows = |m: &Matrix| {
            let mut out = m.clone();
            for mut col in out.column_iter_mut() {
                col.component_mul_assign(&p);
            }
            out
        };
        let xp = scale_rows(&x);
        let mut g = xp.tr_mul(&x);
        if k > 0 {
            let mean_diag = (1..=k).map(|j| g[(j, j)]).sum::<f64>() / k as f64;
            let lambda = ml.ridge * mean_diag.max(1e-12);
            for j in 1..=k {
                g[(j, j)] += lambda;
            }
        }
        let rhs = xp.tr_mul(params);
        let beta = spd_solve(&g, &rhs, "the weighted regression matrix")?;
        let a = beta.row(0).transpose();
        let big_a = if k > 0 {
            beta.rows(1, k).transpose()
        } else {
            Matrix::zeros(n, 0)
        };
        // Residuals of the NEW mean.
        let resid = params - &x * &beta;
        let z = 1.0 - p.norm_squared();
        let ml_cov = if z > 1e-12 {
            symmetrize(&scale_rows(&resid).tr_mul(&resid)) / z
        } else {
            self.cov.clone()
        };
        let shrunk = &ml_cov * (1.0 - ml.shrink) + &self.cov * ml.shrink;
        let mut cov = floor_eigenvalues(&shrunk, ml.min_eig);
        if let Some(gamma) = ml.entropy_loss {
            // H = ½ log det(2πe Σ), so H(cΣ) = H(Σ) + (d/2) ln c.
            let h_old = self.entropy();
            let h_new = gaussian_entropy(&cov, "the fitted covariance")?;
            if h_new < h_old - gamma {
                cov *= (2.0 * (h_old - gamma - h_new) / n as f64).exp();
            }
        }
        if cov.iter().any(|v| !v.is_finite()) || a.iter().any(|v| !v.is_finite()) {
            return Err(Error::numerical(
                "the weighted fit produced NaN or infinity",
            ));
        }
        Self::new(a, big_a, cov, self.context_dim, self.features.clone())
    }

    /// KL(self(·|s) ‖ other(·|s)) for one context.
    pub fn kl_to(&self, other: &LinearGaussian, s: &Vector) -> Result<f64> {
        if other.dim() != self.dim() {
            return Err(Error::invalid(
                "KL between policies of different dimensions",
            ));
        }
        let c2 = cholesky_jitter(&other.cov, "the policy covariance")?;
        let dm = other.mean(s)? - self.mean(s)?;
        let tr = c2.solve(&self.cov).trace();
        let maha = dm.dot(&c2.solve(&dm));
        let c1 = cholesky_jitter(&self.cov, "the policy covariance")?;
        Ok(0.5 * (tr + maha - self.dim() as f64 + log_det_chol(&c2) - log_det_chol(&c1)))
    }
}

impl crate::policy::Policy for LinearGaussian {
    crate::policy_plumbing!("linear_gaussian");

    fn context_dim(&self) -> usize {
        LinearGaussian::context_dim(self)
    }
    fn dim(&self) -> usize {
        LinearGaussian::dim(self)
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        LinearGaussian::mean(self, s)
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        LinearGaussian::sample(self, s, rng)
    }
    fn log_density(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        self.log_pdf(s, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::linalg::randn_vector;
    use crate::rng::from_seed;

    fn policy() -> LinearGaussian {
        let a = Vector::from_vec(vec![1.0, -1.0]);
        let big_a = Matrix::from_row_slice(2, 1, &[2.0, 0.5]);
        let cov = Matrix::from_row_slice(2, 2, &[0.5, 0.1, 0.1, 0.2]);
        LinearGaussian::new(a, big_a, cov, 1, Features::Linear).unwrap()
    }

    #[test]
    fn shapes_are_checked() {
        let e = LinearGaussian::new(
            Vector::zeros(2),
            Matrix::zeros(2, 2),
            Matrix::identity(2, 2),
            1,
            Features::Linear,
        );
        assert!(e.is_err());
        let neg = Matrix::from_diagonal(&Vector::from_vec(vec![1.0, -1.0]));
        assert!(LinearGaussian::from_mean(Vector::zeros(2), neg, 0, Features::Constant).is_err());
        let p = policy();
        assert!(p.mean(&Vector::zeros(2)).is_err());
        assert_eq!(
            p.mean(&Vector::from_vec(vec![1.0])).unwrap().as_slice(),
            &[3.0, -0.5]
        );
    }

    #[test]
    fn entropy_and_log_pdf_are_analytic() {
        let p = policy();
        let det: f64 = 0.5 * 0.2 - 0.01;
        let h = 0.5 * (2.0 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + det.ln());
        assert!((p.entropy() - h).abs() < 1e-12);
        let s = Vector::from_vec(vec![0.3]);
        let m = p.mean(&s).unwrap();
        let lp = p.log_pdf(&s, &m).unwrap();
        assert!((lp - (-(2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln())).abs() < 1e-12);
        assert!(p.kl_to(&p, &s).unwrap().abs() < 1e-12);
    }

    #[test]
    fn weighted_ml_recovers_the_generating_policy() {
        let truth = policy();
        let mut rng = from_seed(3);
        let n = 4000;
        let contexts = Matrix::from_fn(n, 1, |_, _| randn_vector(1, &mut rng)[0]);
        let mut params = Matrix::zeros(n, 2);
        for i in 0..n {
            let s = contexts.row(i).transpose();
            params
                .row_mut(i)
                .copy_from(&truth.sample(&s, &mut rng).unwrap().transpose());
        }
        // Arbitrary positive weights that do not depend on θ leave the ML
        // estimate unbiased.
        let w = Vector::from_fn(n, |i, _| 1.0 + (i % 7) as f64);
        let start = LinearGaussian::from_mean(
            Vector::zeros(2),
            Matrix::identity(2, 2),
            1,
            Features::Linear,
        )
        .unwrap();
        let fit = start
            .fit_weighted(&contexts, &params, &w, &WeightedMl::default())
            .unwrap();
        assert!((fit.offset() - truth.offset()).amax() < 0.05);
        assert!((fit.gain() - truth.gain()).amax() < 0.05);
        assert!((fit.cov() - truth.cov()).amax() < 0.05);
    }

    #[test]
    fn unbiased_normaliser_on_two_samples() {
        // Two equally weighted samples, constant features: mean = midpoint and
        // Σ = Σp e eᵀ / (1 − Σp²) = the unbiased sample variance (n − 1).
        let start = LinearGaussian::from_mean(
            Vector::zeros(1),
            Matrix::identity(1, 1),
            0,
            Features::Constant,
        )
        .unwrap();
        let params = Matrix::from_row_slice(2, 1, &[1.0, 3.0]);
        let fit = start
            .fit_weighted(
                &Matrix::zeros(2, 0),
                &params,
                &Vector::from_vec(vec![1.0, 1.0]),
                &WeightedMl::default(),
            )
            .unwrap();
        assert!((fit.offset()[0] - 2.0).abs() < 1e-12);
        assert!((fit.cov()[(0, 0)] - 2.0).abs() < 1e-12);
        // One dominant sample: the old Σ is kept rather than a zero matrix.
        let one = start
            .fit_weighted(
                &Matrix::zeros(2, 0),
                &params,
                &Vector::from_vec(vec![1.0, 0.0]),
                &WeightedMl::default(),
            )
            .unwrap();
        assert!((one.offset()[0] - 1.0).abs() < 1e-12);
        assert!((one.cov()[(0, 0)] - 1.0).abs() < 1e-12);
        assert!(start
            .fit_weighted(
                &Matrix::zeros(2, 0),
                &params,
                &Vector::from_vec(vec![f64::NAN, 1.0]),
                &WeightedMl::default()
            )
            .is_err());
    }

    #[test]
    fn covariance_floor_keeps_pd() {
        // Samples on a line in 2-D: the ML covariance is singular.
        let start = LinearGaussian::from_mean(
            Vector::zeros(2),
            Matrix::identity(2, 2),
            0,
            Features::Constant,
        )
        .unwrap();
        let params = Matrix::from_row_slice(3, 2, &[0.0, 0.0, 1.0, 1.0, 2.0, 2.0]);
        let ml = WeightedMl {
            min_eig: 1e-4,
            ..Default::default()
        };
        let fit = start
            .fit_weighted(
                &Matrix::zeros(3, 0),
                &params,
                &Vector::from_element(3, 1.0),
                &ml,
            )
            .unwrap();
        let e = nalgebra::SymmetricEigen::new(fit.cov().clone()).eigenvalues;
        assert!((e.min() - 1e-4).abs() < 1e-10);
        assert!(crate::math::linalg::is_positive_definite(fit.cov()));
    }

    #[test]
    fn the_entropy_loss_bound_scales_sigma_to_lose_exactly_gamma() {
        // 3-D, N(0, I); the 40 samples are weighted towards (½, ½, ½), so the
        // unbounded fit contracts Σ by more than a nat.
        let start = LinearGaussian::from_mean(
            Vector::zeros(3),
            Matrix::identity(3, 3),
            0,
            Features::Constant,
        )
        .unwrap();
        let mut rng = crate::rng::from_seed(11);
        let n = 40;
        let params = Matrix::from_vec(
            n,
            3,
            crate::math::linalg::randn_vector(3 * n, &mut rng)
                .as_slice()
                .to_vec(),
        );
        let weights = Vector::from_fn(n, |i, _| {
            (-4.0 * params.row(i).add_scalar(-0.5).norm_squared()).exp()
        });
        let fit = |entropy_loss| {
            start
                .fit_weighted(
                    &Matrix::zeros(n, 0),
                    &params,
                    &weights,
                    &WeightedMl {
                        entropy_loss,
                        ..Default::default()
                    },
                )
                .unwrap()
        };
        let free = fit(None);
        let free_loss = start.entropy() - free.entropy();
        assert!(free_loss > 1.0, "the unbounded fit loses {free_loss} nats");
        let bounded = fit(Some(0.25));
        // The entropy falls by exactly γ (to rounding of the log-determinant).
        assert!(
            (start.entropy() - bounded.entropy() - 0.25).abs() < 1e-12,
            "loss {}",
            start.entropy() - bounded.entropy()
        );
        // Same mean, same shape: Σ_bounded = c Σ_free with c > 1.
        assert_eq!(bounded.offset(), free.offset());
        let c = bounded.cov()[(0, 0)] / free.cov()[(0, 0)];
        assert!(c > 1.0);
        assert!((bounded.cov() - free.cov() * c).amax() < 1e-12 * c);
        // A bound that does not bind leaves the fit as it is, bit for bit.
        assert_eq!(fit(Some(free_loss + 0.1)), free);
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let ml = WeightedMl {
                entropy_loss: Some(bad),
                ..Default::default()
            };
            let e = ml.validate().unwrap_err().to_string();
            assert!(e.contains("entropy-loss bound"), "{e}");
        }
        // Options saved before the bound existed still load, unbounded.
        let old: WeightedMl =
            serde_json::from_str(r#"{"ridge":1e-6,"min_eig":1e-10,"shrink":0.0}"#).unwrap();
        assert_eq!(old, WeightedMl::default());
    }

    #[test]
    fn serde_roundtrip_rebuilds_the_factor() {
        let p = policy();
        let j = serde_json::to_string(&p).unwrap();
        let q: LinearGaussian = serde_json::from_str(&j).unwrap();
        assert_eq!(p, q);
        assert!((p.chol() - q.chol()).amax() < 1e-15);
    }
}
