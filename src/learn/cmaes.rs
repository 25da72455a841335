//! CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial"): the standard
//! (μ/μ_w, λ) strategy with cumulative step-size adaptation (CSA) and the
//! rank-one plus rank-μ covariance update, for non-contextual search.
//!
//! The search distribution N(m, σ²C) is exposed as a context-independent
//! linear-Gaussian policy (mean m, covariance σ²C), so the learning loop samples
//! from it like from any other policy; σ, C and the evolution paths p_σ, p_c
//! live in the learner and are checkpointed with it. λ is the number of samples
//! of each update; μ = ⌊λ/2⌋ with the default log-rank weights.

use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::linalg::{floor_eigenvalues, symmetrize};
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::policy::{expect_kind, Policy};
use serde::{Deserialize, Serialize};

/// The CMA-ES learner.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Cmaes {
    sigma0: Option<f64>,
    popsize: Option<usize>,
    state: Option<CmaState>,
    last: Stats,
}

/// The strategy's state between generations.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct CmaState {
    sigma: f64,
    c: Matrix,
    ps: Vector,
    pc: Vector,
    generation: u64,
    /// The policy this state produced (an update from any other policy restarts).
    policy: LinearGaussian,
}

impl Cmaes {
    /// CMA-ES with an optional initial step size σ₀ (> 0; default: the root of the
    /// initial policy's mean variance) and population size λ (≥ 2; default
    /// 4 + ⌊3 ln n⌋, used when the learning loop is not told `episodes`).
    pub fn new(sigma0: Option<f64>, popsize: Option<usize>) -> Result<Self> {
        if let Some(s) = sigma0 {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::invalid(format!(
                    "cmaes: sigma must be a positive number, got {s}"
                )));
            }
        }
        if let Some(p) = popsize {
            if p < 2 {
                return Err(Error::invalid(format!(
                    "cmaes: popsize must be at least 2, got {p}"
                )));
            }
        }
        Ok(Cmaes {
            sigma0,
            popsize,
            state: None,
            last: Vec::new(),
        })
    }

    /// The default population size 4 + ⌊3 ln n⌋.
    pub fn default_popsize(n: usize) -> usize {
        4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
    }

    /// A fresh state from `policy`: σ² = mean variance of Σ, C = Σ/σ² — or, with
    /// `use_sigma0` and a given σ₀, C = Σ/mean variance and σ = σ₀.
    fn init(&self, policy: &LinearGaussian, use_sigma0: bool) -> Result<CmaState> {
        if policy.gain().ncols() > 0 {
            return Err(Error::invalid(
                "cmaes searches a context-independent θ: give it a policy with constant features (use reps or crkr for contextual policies)",
            ));
        }
        let n = policy.dim();
        let mean_var = policy.cov().trace() / n as f64;
        let sigma = match self.sigma0 {
            Some(s) if use_sigma0 => s,
            _ => mean_var.sqrt(),
        };
        let c = policy.cov() / mean_var;
        let start = policy.with_cov(&c * (sigma * sigma))?;
        Ok(CmaState {
            sigma,
            c,
            ps: Vector::zeros(n),
            pc: Vector::zeros(n),
            generation: 0,
            policy: start,
        })
    }
}

impl Cmaes {
    /// The search distribution to start from: `policy` with its covariance
    /// rescaled to σ₀² C (what [`Learner::start`] returns).
    pub fn start_linear(&mut self, policy: &LinearGaussian) -> Result<LinearGaussian> {
        let st = self.init(policy, true)?;
        let out = st.policy.clone();
        self.state = Some(st);
        Ok(out)
    }

    /// One generation: recombine the best μ of the λ samples, update p_σ, σ, p_c
    /// and C. If `policy` is not the one the last generation produced, the
    /// strategy restarts from it (σ and C taken from its covariance, since the
    /// samples were drawn from it).
    pub fn update_linear(
        &mut self,
        policy: &LinearGaussian,
        samples: &Samples,
    ) -> Result<LinearGaussian> {
        samples.check_dims(policy.context_dim(), policy.dim())?;
        let mut st = match &self.state {
            Some(s) if &s.policy == policy => s.clone(),
            _ => self.init(policy, false)?,
        };
        let n = policy.dim();
        let nf = n as f64;
        let lambda = samples.len();
        if lambda < 2 {
            return Err(Error::invalid(format!(
                "cmaes needs at least 2 samples per generation, got {lambda}"
            )));
        }
        let mu = (lambda / 2).max(1);
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sw: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / sw).collect();
        let mueff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let ds = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

        // Rank by return (maximisation); ties keep sample order, so it is deterministic.
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&i, &j| {
            samples.returns[j]
                .partial_cmp(&samples.returns[i])
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let m = policy.offset().clone();
        let ys: Vec<Vector> = order[..mu]
            .iter()
            .map(|&i| (samples.param(i) - &m) / st.sigma)
            .collect();
        let mut yw = Vector::zeros(n);
        for (wi, y) in w.iter().zip(&ys) {
            yw += y * *wi;
        }
        let new_mean = &m + &yw * st.sigma;

        // C^{-1/2} ȳ_w through the eigendecomposition C = B D² Bᵀ.
        let eig = nalgebra::SymmetricEigen::new(symmetrize(&st.c));
        let dinv = eig.eigenvalues.map(|l| 1.0 / l.max(1e-300).sqrt());
        let b = &eig.eigenvectors;
        let c_inv_sqrt_y = b * Matrix::from_diagonal(&dinv) * (b.transpose() * &yw);
        st.ps = &st.ps * (1.0 - cs) + c_inv_sqrt_y * (cs * (2.0 - cs) * mueff).sqrt();
        let gen = st.generation as i32 + 1;
        let ps_norm = st.ps.norm();
        let hsig =
            ps_norm / (1.0 - (1.0 - cs).powi(2 * gen)).sqrt() / chi_n < 1.4 + 2.0 / (nf + 1.0);
        let h = if hsig { 1.0 } else { 0.0 };
        st.pc = &st.pc * (1.0 - cc) + &yw * (h * (cc * (2.0 - cc) * mueff).sqrt());
        let mut rank_mu = Matrix::zeros(n, n);
        for (wi, y) in w.iter().zip(&ys) {
            rank_mu += y * y.transpose() * *wi;
        }
        let delta = (1.0 - h) * cc * (2.0 - cc);
        let c_new = &st.c * (1.0 - c1 - cmu)
            + (&st.pc * st.pc.transpose() + &st.c * delta) * c1
            + rank_mu * cmu;
        st.c = floor_eigenvalues(&symmetrize(&c_new), 1e-20);
        st.sigma *= ((cs / ds) * (ps_norm / chi_n - 1.0)).exp();
        if !(st.sigma.is_finite() && st.sigma > 0.0) || st.c.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "cmaes: the step size or covariance became non-finite",
            ));
        }
        st.generation += 1;
        let cov = &st.c * (st.sigma * st.sigma);
        let new = LinearGaussian::from_mean(
            new_mean,
            cov,
            policy.context_dim(),
            policy.features().clone(),
        )?;
        st.policy = new.clone();
        self.last = vec![
            ("sigma".into(), st.sigma),
            ("ps_norm".into(), ps_norm),
            ("generation".into(), st.generation as f64),
            ("best_return".into(), samples.returns[order[0]]),
            ("mean_return".into(), samples.mean_return()),
        ];
        self.state = Some(st);
        Ok(new)
    }
}

impl Learner for Cmaes {
    fn name(&self) -> String {
        "CMA-ES".into()
    }

    fn start(&mut self, policy: &dyn Policy) -> Result<Box<dyn Policy>> {
        let p = expect_kind::<LinearGaussian>(policy, "cmaes", "linear_gaussian")?;
        Ok(Box::new(self.start_linear(p)?))
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        super::update_linear_gaussian(policy, batch, "cmaes", |p, s| self.update_linear(p, s))
    }

    crate::learner_plumbing!("CMA-ES");

    fn episodes_hint(&self, param_dim: usize) -> Option<usize> {
        Some(
            self.popsize
                .unwrap_or_else(|| Self::default_popsize(param_dim)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::features::Features;
    use crate::rng::from_seed;

    #[test]
    fn solves_a_rotated_ellipsoid() {
        // f(θ) = −Σ 10^{3i/(n−1)} θ_i² (condition 1000): CMA-ES must reach 1e-8.
        let n = 6;
        let f = |t: &Vector| -> f64 {
            -(0..n)
                .map(|i| 10f64.powf(3.0 * i as f64 / (n as f64 - 1.0)) * t[i] * t[i])
                .sum::<f64>()
        };
        let mut cma = Cmaes::new(Some(0.5), None).unwrap();
        let p0 = LinearGaussian::from_mean(
            Vector::from_element(n, 1.0),
            Matrix::identity(n, n),
            0,
            Features::Constant,
        )
        .unwrap();
        let mut p = cma.start_linear(&p0).unwrap();
        let lambda = Cmaes::default_popsize(n);
        let mut rng = from_seed(1);
        for _ in 0..400 {
            let th: Vec<Vector> = (0..lambda)
                .map(|_| p.sample(&Vector::zeros(0), &mut rng).unwrap())
                .collect();
            let r: Vec<f64> = th.iter().map(f).collect();
            let s = Samples::from_rows(&vec![Vector::zeros(0); lambda], &th, &r).unwrap();
            p = cma.update_linear(&p, &s).unwrap();
        }
        assert!(f(p.offset()) > -1e-8, "f = {}", f(p.offset()));
    }
}
