//! Contextual episodic REPS (Peters et al. 2010; Daniel et al. 2012; Kupcsik et
//! al. 2013): sample weights p_i ∝ exp((R_i − vᵀφ(s_i))/η) from the dual of
//! [`crate::math::dual`], then weighted ML of the linear-Gaussian policy.
//! With context_dim 0 (or constant features) it is plain episodic REPS.

use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::dual::{Dual, DualOptions};
use crate::math::features::Features;
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::Policy;
use serde::{Deserialize, Serialize};

/// The REPS learner; options are validated once in [`Reps::new`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Reps {
    epsilon: f64,
    features: Option<Features>,
    ml: WeightedMl,
    last: Stats,
}

impl Reps {
    /// REPS with KL bound ε > 0. `features` are the value-function features
    /// φ(s) of V(s) = vᵀφ(s) (default: the policy's own features).
    pub fn new(epsilon: f64, features: Option<Features>, ml: WeightedMl) -> Result<Self> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(Error::invalid(format!(
                "reps: epsilon (the KL bound) must be a positive number, got {epsilon}"
            )));
        }
        ml.validate()?;
        Ok(Reps {
            epsilon,
            features,
            ml,
            last: Vec::new(),
        })
    }

    /// The KL bound ε.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Solve the dual, then fit the policy by weighted ML.
    ///
    /// All-equal returns (a degenerate dual) carry no information about which
    /// θ is better: the policy is returned unchanged and `stats()` reports
    /// `degenerate = 1`, `eta = 0`, `kl = 0`.
    pub fn update_linear(
        &mut self,
        policy: &LinearGaussian,
        samples: &Samples,
    ) -> Result<LinearGaussian> {
        samples.check_dims(policy.context_dim(), policy.dim())?;
        let features = self.features.as_ref().unwrap_or(policy.features());
        let phi = features.matrix(&samples.contexts)?;
        let sol =
            Dual::reps(&samples.returns, &phi, self.epsilon)?.solve(&DualOptions::default())?;
        let new = if sol.degenerate {
            policy.clone()
        } else if features == policy.features() {
            policy.fit_weighted_phi(&phi, &samples.params, &sol.weights, &self.ml)?
        } else {
            policy.fit_weighted(&samples.contexts, &samples.params, &sol.weights, &self.ml)?
        };
        self.last = vec![
            ("eta".into(), sol.eta),
            ("kl".into(), sol.kl),
            ("feature_error".into(), sol.feature_error),
            ("ess".into(), sol.ess),
            ("dual".into(), sol.value),
            ("iterations".into(), sol.iterations as f64),
            ("converged".into(), if sol.converged { 1.0 } else { 0.0 }),
            ("degenerate".into(), if sol.degenerate { 1.0 } else { 0.0 }),
            ("mean_return".into(), samples.mean_return()),
            ("entropy".into(), new.entropy()),
        ];
        Ok(new)
    }
}

impl Learner for Reps {
    fn name(&self) -> String {
        format!("REPS (ε = {})", self.epsilon)
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        super::update_linear_gaussian(policy, batch, "reps", |p, s| self.update_linear(p, s))
    }

    crate::learner_plumbing!("REPS");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Matrix, Vector};
    use crate::rng::from_seed;

    #[test]
    fn kl_of_the_update_meets_the_bound_and_mean_moves_uphill() {
        // R(θ) = −‖θ − 1‖²; from N(0, I) the mean must move towards 1.
        let p = LinearGaussian::from_mean(
            Vector::zeros(3),
            Matrix::identity(3, 3),
            0,
            Features::Constant,
        )
        .unwrap();
        let mut rng = from_seed(5);
        let n = 400;
        let params: Vec<Vector> = (0..n)
            .map(|_| p.sample(&Vector::zeros(0), &mut rng).unwrap())
            .collect();
        let returns: Vec<f64> = params
            .iter()
            .map(|t| -(t.add_scalar(-1.0)).norm_squared())
            .collect();
        let s = Samples::from_rows(&vec![Vector::zeros(0); n], &params, &returns).unwrap();
        let mut reps = Reps::new(0.5, None, WeightedMl::default()).unwrap();
        let q = reps.update_linear(&p, &s).unwrap();
        let st: std::collections::HashMap<_, _> = reps.stats().into_iter().collect();
        // The dual is solved to |∂g/∂η| = |ε − KL| ≤ 1e-9.
        assert!((st["kl"] - 0.5).abs() < 1e-6, "kl {}", st["kl"]);
        assert!(q.offset().iter().all(|m| *m > 0.1 && *m < 1.0));
        assert!(q.entropy() < p.entropy());
        assert!(Reps::new(0.0, None, WeightedMl::default()).is_err());
        assert!(Reps::new(-1.0, None, WeightedMl::default()).is_err());
    }

    #[test]
    fn degenerate_returns_leave_the_policy_unchanged() {
        let p = LinearGaussian::from_mean(
            Vector::zeros(2),
            Matrix::identity(2, 2),
            1,
            Features::Linear,
        )
        .unwrap();
        let ctx: Vec<Vector> = (0..10).map(|i| Vector::from_vec(vec![i as f64])).collect();
        let th: Vec<Vector> = (0..10)
            .map(|i| Vector::from_vec(vec![i as f64, 1.0]))
            .collect();
        let s = Samples::from_rows(&ctx, &th, &[3.0; 10]).unwrap();
        let mut reps = Reps::new(1.0, None, WeightedMl::default()).unwrap();
        let q = reps.update_linear(&p, &s).unwrap();
        assert_eq!(p, q);
        assert!(reps
            .stats()
            .iter()
            .any(|(k, v)| k == "degenerate" && *v == 1.0));
        assert!(reps.stats().iter().all(|(_, v)| v.is_finite()));
    }
}
