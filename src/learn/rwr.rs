//! Reward-weighted regression, PoWER-style EM (Peters & Schaal 2007; Kober &
//! Peters 2009): weights from an exponential transformation of the returns,
//! p_i ∝ exp((R_i − max R)/τ) with τ = temperature · std(R), then the same
//! weighted ML as REPS. Unlike REPS the step size is not bounded by a KL; the
//! temperature sets it.

use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::dual::{ess, kl_uniform, lse_weights};
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::Policy;
use serde::{Deserialize, Serialize};

/// The RWR learner.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rwr {
    temperature: f64,
    ml: WeightedMl,
    last: Stats,
}

impl Rwr {
    /// RWR with a relative temperature > 0 (τ = temperature · std R).
    pub fn new(temperature: f64, ml: WeightedMl) -> Result<Self> {
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(Error::invalid(format!(
                "rwr: the temperature must be a positive number, got {temperature}"
            )));
        }
        ml.validate()?;
        Ok(Rwr {
            temperature,
            ml,
            last: Vec::new(),
        })
    }
}

impl Rwr {
    /// Exponentially transformed returns as weights, then weighted ML. All-equal
    /// returns leave the policy unchanged (`degenerate = 1`).
    pub fn update_linear(
        &mut self,
        policy: &LinearGaussian,
        samples: &Samples,
    ) -> Result<LinearGaussian> {
        samples.check_dims(policy.context_dim(), policy.dim())?;
        let r = &samples.returns;
        let n = r.len() as f64;
        let scale = r.amax().max(1e-300);
        let rn = r / scale;
        let m = rn.mean();
        let sd = (rn.map(|x| (x - m) * (x - m)).sum() / n).sqrt();
        if sd <= 1e-12 {
            self.last = vec![
                ("degenerate".into(), 1.0),
                ("ess".into(), n),
                ("kl".into(), 0.0),
                ("mean_return".into(), samples.mean_return()),
            ];
            return Ok(policy.clone());
        }
        let w = lse_weights(&rn, self.temperature * sd).weights;
        let new = policy.fit_weighted(&samples.contexts, &samples.params, &w, &self.ml)?;
        self.last = vec![
            ("degenerate".into(), 0.0),
            ("ess".into(), ess(&w)),
            ("kl".into(), kl_uniform(&w)),
            ("tau".into(), self.temperature * sd * scale),
            ("mean_return".into(), samples.mean_return()),
            ("entropy".into(), new.entropy()),
        ];
        Ok(new)
    }
}

impl Learner for Rwr {
    fn name(&self) -> String {
        format!("RWR (T = {})", self.temperature)
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        super::update_linear_gaussian(policy, batch, "rwr", |p, s| self.update_linear(p, s))
    }

    crate::learner_plumbing!("RWR");
}
