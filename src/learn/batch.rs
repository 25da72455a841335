//! What one update learns from: the [`Samples`] (contexts, θ, returns, and for
//! sequential problems next contexts and decision steps) and every rollout's
//! kept [`Outcome`] (its reward terms, notes such as tetherball's winding
//! side, and the stage records a forward model learns from). Paths (for
//! pictures) are dropped before a batch is formed: they are large and no
//! learner needs them.

use super::samples::Samples;
use crate::error::{Error, Result};
use crate::task::Outcome;

/// N rollouts as a learner sees them.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// (s_i, θ_i, R_i) as matrices.
    pub samples: Samples,
    /// The outcome of rollout i, without its paths; empty when the samples did
    /// not come from rollouts (a script's `learner.update(policy, samples)`).
    pub outcomes: Vec<Outcome>,
}

impl Batch {
    /// A batch of samples with one outcome each.
    pub fn new(samples: Samples, outcomes: Vec<Outcome>) -> Result<Self> {
        if !outcomes.is_empty() && outcomes.len() != samples.len() {
            return Err(Error::invalid(format!(
                "a batch needs one outcome per sample: {} samples, {} outcomes",
                samples.len(),
                outcomes.len()
            )));
        }
        Ok(Batch { samples, outcomes })
    }

    /// A batch of samples that did not come from rollouts (no outcomes).
    pub fn from_samples(samples: Samples) -> Self {
        Batch {
            samples,
            outcomes: Vec::new(),
        }
    }

    /// Number of samples N.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}
