//! Cost-regularised kernel regression (Kober, Oztop & Peters 2010), the source
//! paper's contextual baseline.
//!
//! CrKR is non-parametric: its policy is the data set. With kernel k over
//! contexts, Gram matrix K, costs C = diag(c_i) and targets Γ (rows θ_i minus
//! the prior mean at s_i):
//!   mean(s) = μ₀(s) + k(s)ᵀ (K + λC)⁻¹ Γ,
//!   σ²(s)   = k(s,s) + λ − k(s)ᵀ (K + λC)⁻¹ k(s),
//! and exploration is diagonal: Σ(s) = σ²(s)/(1 + λ) · diag(Σ₀), so that with no
//! data (σ² = 1 + λ) it is the initial policy's diagonal. High cost ⇒ less
//! trust. The costs come from the returns by c_i = exp((R_max − R_i)/(κ·std R))
//! with κ = `cost_scale` (the best sample costs 1). (K + λC) is symmetric
//! positive definite (K ⪰ 0, λC ≻ 0) and is only ever used through its
//! Cholesky factor — never inverted.
//!
//! In the learning loop, [`Learner::start`] wraps the initial linear-Gaussian
//! policy into the prior (μ₀, Σ₀) of a [`CrkrPolicy`] without data, and every
//! update appends the new samples (keeping the most recent `max_samples`).

use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::linalg::{cholesky_jitter, randn_vector};
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::policy::{downcast, Policy};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// The kernel over contexts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Kernel {
    /// exp(−‖s − s'‖² / (2 h²)).
    Gaussian,
    /// exp(−‖s − s'‖ / h).
    Laplace,
}

impl Kernel {
    /// The kernel by name: "gaussian" or "laplace".
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "gaussian" | "rbf" => Ok(Kernel::Gaussian),
            "laplace" | "exponential" => Ok(Kernel::Laplace),
            other => Err(Error::invalid(format!(
                "crkr: kernel must be \"gaussian\" or \"laplace\", got \"{other}\""
            ))),
        }
    }

    fn eval(&self, a: &Vector, b: &Vector, h: f64) -> f64 {
        let d2 = (a - b).norm_squared();
        match self {
            Kernel::Gaussian => (-d2 / (2.0 * h * h)).exp(),
            Kernel::Laplace => (-d2.sqrt() / h).exp(),
        }
    }
}

/// CrKR's hyper-parameters (validated once).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrkrParams {
    /// λ > 0, the cost regulariser.
    pub lambda: f64,
    /// The kernel.
    pub kernel: Kernel,
    /// The kernel bandwidth h > 0 (in context units).
    pub bandwidth: f64,
    /// κ > 0 in the cost transformation.
    pub cost_scale: f64,
    /// The number of most recent samples kept.
    pub max_samples: usize,
}

impl Default for CrkrParams {
    fn default() -> Self {
        CrkrParams {
            lambda: 1.0,
            kernel: Kernel::Gaussian,
            bandwidth: 1.0,
            cost_scale: 1.0,
            max_samples: 300,
        }
    }
}

impl CrkrParams {
    /// Check the ranges.
    pub fn validate(&self) -> Result<()> {
        for (name, x) in [
            ("lambda", self.lambda),
            ("bandwidth", self.bandwidth),
            ("cost_scale", self.cost_scale),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(Error::invalid(format!(
                    "crkr: {name} must be a positive number, got {x}"
                )));
            }
        }
        if self.max_samples < 1 {
            return Err(Error::invalid("crkr: max_samples must be at least 1"));
        }
        Ok(())
    }
}

/// A CrKR policy: the prior plus the data, with the Cholesky factor of K + λC
/// and the regression weights computed at construction (immutable).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "CrkrData", into = "CrkrData")]
pub struct CrkrPolicy {
    data: CrkrData,
    chol_l: Matrix,
    alpha: Matrix,
}

/// The serialised content of a [`CrkrPolicy`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrkrData {
    /// The prior μ₀(s), Σ₀ (the initial policy).
    pub prior: LinearGaussian,
    /// Hyper-parameters.
    pub params: CrkrParams,
    /// The samples kept (contexts, θ, returns).
    pub samples: Option<Samples>,
}

impl TryFrom<CrkrData> for CrkrPolicy {
    type Error = Error;
    fn try_from(d: CrkrData) -> Result<Self> {
        CrkrPolicy::new(d.prior, d.params, d.samples)
    }
}

impl From<CrkrPolicy> for CrkrData {
    fn from(p: CrkrPolicy) -> Self {
        p.data
    }
}

impl PartialEq for CrkrPolicy {
    fn eq(&self, o: &Self) -> bool {
        self.data == o.data
    }
}

impl CrkrPolicy {
    /// A CrKR policy over `samples` (None: the prior alone).
    pub fn new(
        prior: LinearGaussian,
        params: CrkrParams,
        samples: Option<Samples>,
    ) -> Result<Self> {
        params.validate()?;
        let (chol_l, alpha) = match &samples {
            None => (Matrix::zeros(0, 0), Matrix::zeros(0, prior.dim())),
            Some(s) => {
                s.check_dims(prior.context_dim(), prior.dim())?;
                let n = s.len();
                let r = &s.returns;
                let best = r.max();
                let mean = r.mean();
                let sd = (r.map(|x| (x - mean) * (x - mean)).sum() / n as f64).sqrt();
                let costs: Vector = if sd > 1e-12 * r.amax().max(1e-300) {
                    // Clamp the exponent so a far outlier cannot overflow the cost.
                    r.map(|ri| ((best - ri) / (params.cost_scale * sd)).min(50.0).exp())
                } else {
                    Vector::from_element(n, 1.0)
                };
                let ctx: Vec<Vector> = (0..n).map(|i| s.context(i)).collect();
                let mut k = Matrix::from_fn(n, n, |i, j| {
                    params.kernel.eval(&ctx[i], &ctx[j], params.bandwidth)
                });
                for i in 0..n {
                    k[(i, i)] += params.lambda * costs[i];
                }
                let chol = cholesky_jitter(&k, "the CrKR matrix K + λC")?;
                let mut gamma = s.params.clone();
                for (i, si) in ctx.iter().enumerate() {
                    let m0 = prior.mean(si)?;
                    gamma.row_mut(i).copy_from(&(s.param(i) - m0).transpose());
                }
                let alpha = chol.solve(&gamma);
                (chol.l(), alpha)
            }
        };
        Ok(CrkrPolicy {
            data: CrkrData {
                prior,
                params,
                samples,
            },
            chol_l,
            alpha,
        })
    }

    /// The number of samples the policy holds.
    pub fn len(&self) -> usize {
        self.data.samples.as_ref().map(|s| s.len()).unwrap_or(0)
    }

    /// True when it holds no samples (the prior alone).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The prior policy.
    pub fn prior(&self) -> &LinearGaussian {
        &self.data.prior
    }

    fn kvec(&self, s: &Vector) -> Vector {
        match &self.data.samples {
            None => Vector::zeros(0),
            Some(d) => Vector::from_fn(d.len(), |i, _| {
                self.data
                    .params
                    .kernel
                    .eval(s, &d.context(i), self.data.params.bandwidth)
            }),
        }
    }

    /// The predictive variance factor σ²(s) = k(s,s) + λ − k(s)ᵀ(K + λC)⁻¹k(s) (≥ λ/1000).
    pub fn variance(&self, s: &Vector) -> Result<f64> {
        self.check_context(s)?;
        let lam = self.data.params.lambda;
        let k = self.kvec(s);
        let q = if k.is_empty() {
            0.0
        } else {
            self.chol_l
                .solve_lower_triangular(&k)
                .ok_or_else(|| Error::numerical("the CrKR Cholesky factor is singular"))?
                .norm_squared()
        };
        Ok((1.0 + lam - q).max(lam * 1e-3))
    }

    /// The diagonal exploration covariance Σ(s) = σ²(s)/(1 + λ) · diag(Σ₀).
    pub fn cov(&self, s: &Vector) -> Result<Matrix> {
        let f = self.variance(s)? / (1.0 + self.data.params.lambda);
        Ok(Matrix::from_diagonal(
            &(self.data.prior.cov().diagonal() * f),
        ))
    }

    fn check_context(&self, s: &Vector) -> Result<()> {
        if s.len() != self.data.prior.context_dim() {
            return Err(Error::invalid(format!(
                "expected a context of dimension {}, got {}",
                self.data.prior.context_dim(),
                s.len()
            )));
        }
        Ok(())
    }

    /// The policy with `new` samples appended (the most recent `max_samples` kept).
    pub fn with_samples(&self, new: &Samples) -> Result<Self> {
        new.check_dims(self.data.prior.context_dim(), self.data.prior.dim())?;
        let merged = match &self.data.samples {
            None => new.clone(),
            Some(old) => {
                let n = old.len() + new.len();
                let cat = |a: &Matrix, b: &Matrix| {
                    Matrix::from_fn(n, a.ncols(), |i, j| {
                        if i < a.nrows() {
                            a[(i, j)]
                        } else {
                            b[(i - a.nrows(), j)]
                        }
                    })
                };
                let r = Vector::from_fn(n, |i, _| {
                    if i < old.len() {
                        old.returns[i]
                    } else {
                        new.returns[i - old.len()]
                    }
                });
                Samples::new(
                    cat(&old.contexts, &new.contexts),
                    cat(&old.params, &new.params),
                    r,
                )?
            }
        };
        let keep = self.data.params.max_samples;
        let merged = if merged.len() > keep {
            let from = merged.len() - keep;
            Samples::new(
                merged.contexts.rows(from, keep).into_owned(),
                merged.params.rows(from, keep).into_owned(),
                merged.returns.rows(from, keep).into_owned(),
            )?
        } else {
            merged
        };
        CrkrPolicy::new(
            self.data.prior.clone(),
            self.data.params.clone(),
            Some(merged),
        )
    }
}

impl Policy for CrkrPolicy {
    crate::policy_plumbing!("crkr");
    fn context_dim(&self) -> usize {
        self.data.prior.context_dim()
    }
    fn dim(&self) -> usize {
        self.data.prior.dim()
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        let m0 = self.data.prior.mean(s)?;
        let k = self.kvec(s);
        if k.is_empty() {
            return Ok(m0);
        }
        Ok(m0 + self.alpha.transpose() * k)
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        let m = self.mean(s)?;
        let sd = self.cov(s)?.diagonal().map(|x| x.sqrt());
        Ok(m + sd.component_mul(&randn_vector(self.dim(), rng)))
    }
    /// log N(θ | mean(s), Σ(s)) with the diagonal exploration Σ(s).
    fn log_density(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        if theta.len() != self.dim() {
            return Err(Error::invalid(format!(
                "expected θ of dimension {}, got {}",
                self.dim(),
                theta.len()
            )));
        }
        let m = self.mean(s)?;
        let var = self.cov(s)?.diagonal();
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        Ok((0..self.dim())
            .map(|i| -0.5 * ((theta[i] - m[i]).powi(2) / var[i] + var[i].ln() + ln2pi))
            .sum())
    }
}

/// The CrKR learner.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Crkr {
    params: CrkrParams,
    last: Stats,
}

impl Crkr {
    /// A CrKR learner with checked hyper-parameters.
    pub fn new(params: CrkrParams) -> Result<Self> {
        params.validate()?;
        Ok(Crkr {
            params,
            last: Vec::new(),
        })
    }
}

impl Crkr {
    /// The CrKR policy a policy stands for: itself, or a linear-Gaussian
    /// policy as the prior without data.
    fn kernel_policy(&self, policy: &dyn Policy) -> Result<CrkrPolicy> {
        if let Some(k) = downcast::<CrkrPolicy>(policy) {
            return Ok(k.clone());
        }
        if let Some(p) = downcast::<LinearGaussian>(policy) {
            return CrkrPolicy::new(p.clone(), self.params.clone(), None);
        }
        Err(Error::invalid(format!(
            "crkr starts from a linear_gaussian or a crkr policy, got a {} policy",
            policy.kind()
        )))
    }
}

impl Learner for Crkr {
    fn name(&self) -> String {
        format!("CrKR (λ = {})", self.params.lambda)
    }

    /// A linear-Gaussian policy becomes the prior (μ₀, Σ₀) of a CrKR policy
    /// without data; a CrKR policy is kept.
    fn start(&mut self, policy: &dyn Policy) -> Result<Box<dyn Policy>> {
        Ok(Box::new(self.kernel_policy(policy)?))
    }

    /// Append the batch's samples to the CrKR policy's data.
    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        let base = self.kernel_policy(policy)?;
        let samples = &batch.samples;
        let new = base.with_samples(samples)?;
        self.last = vec![
            ("samples".into(), new.len() as f64),
            ("mean_return".into(), samples.mean_return()),
        ];
        Ok(Box::new(new))
    }

    crate::learner_plumbing!("CrKR");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::features::Features;

    #[test]
    fn interpolates_cheap_samples_and_shrinks_variance_near_data() {
        let prior = LinearGaussian::from_mean(
            Vector::zeros(1),
            Matrix::identity(1, 1),
            1,
            Features::Linear,
        )
        .unwrap();
        let ctx: Vec<Vector> = (0..5).map(|i| Vector::from_vec(vec![i as f64])).collect();
        let th: Vec<Vector> = (0..5)
            .map(|i| Vector::from_vec(vec![2.0 * i as f64]))
            .collect();
        let s = Samples::from_rows(&ctx, &th, &[1.0; 5]).unwrap();
        let params = CrkrParams {
            lambda: 1e-3,
            bandwidth: 1.0,
            ..Default::default()
        };
        let p = CrkrPolicy::new(prior.clone(), params, None)
            .unwrap()
            .with_samples(&s)
            .unwrap();
        // Small λ, equal costs: (close to) interpolation of the data.
        assert!((p.mean(&ctx[2]).unwrap()[0] - 4.0).abs() < 0.05);
        assert!(p.variance(&ctx[2]).unwrap() < 0.01);
        // Far from the data: back to the prior.
        let far = Vector::from_vec(vec![100.0]);
        assert!(p.mean(&far).unwrap()[0].abs() < 1e-9);
        assert!((p.cov(&far).unwrap()[(0, 0)] - 1.0).abs() < 1e-9);
        // Serialisation rebuilds the factor.
        let j = serde_json::to_string(&p).unwrap();
        let q: CrkrPolicy = serde_json::from_str(&j).unwrap();
        assert_eq!(q.mean(&ctx[1]).unwrap(), p.mean(&ctx[1]).unwrap());
    }

    #[test]
    fn costly_samples_are_trusted_less() {
        let prior = LinearGaussian::from_mean(
            Vector::zeros(1),
            Matrix::identity(1, 1),
            0,
            Features::Constant,
        )
        .unwrap();
        let th = [Vector::from_vec(vec![1.0]), Vector::from_vec(vec![-1.0])];
        let s =
            Samples::from_rows(&[Vector::zeros(0), Vector::zeros(0)], &th, &[0.0, -3.0]).unwrap();
        let p = CrkrPolicy::new(prior, CrkrParams::default(), None)
            .unwrap()
            .with_samples(&s)
            .unwrap();
        assert!(p.mean(&Vector::zeros(0)).unwrap()[0] > 0.2);
    }
}
