//! Policy-search learners behind one [`Learner`] trait: contextual REPS and the
//! baselines (CrKR, RWR, CMA-ES), and the [`Policy`] face that both kinds of
//! upper-level policy show to the learning loop.
//!
//! Parametric learners (REPS, RWR, CMA-ES) map a [`LinearGaussian`] and a batch
//! of [`Samples`] to a new `LinearGaussian` ([`Learner::update`]). CrKR is
//! non-parametric: its policy *is* its data set, so it produces a
//! [`crkr::CrkrPolicy`]. The learning loop therefore works with
//! [`UpperPolicy`] (an enum of the two) through [`Learner::update_policy`],
//! whose default forwards linear-Gaussian policies to `update`; CrKR overrides
//! it, and its [`Learner::start`] turns the initial linear-Gaussian policy into
//! the CrKR prior.

pub mod cmaes;
pub mod crkr;
pub mod reps;
pub mod rwr;
pub mod samples;

use crate::error::{Error, Result};
use crate::math::Vector;
use crate::policy::linear_gaussian::LinearGaussian;
use crate::rng::Rng;
use samples::Samples;
use serde::{Deserialize, Serialize};

/// What the learning loop needs from an upper-level policy π(θ|s).
pub trait Policy: Send + Sync {
    /// Dimension of the context s.
    fn context_dim(&self) -> usize;
    /// Dimension of θ.
    fn dim(&self) -> usize;
    /// The mean (greedy) parameters for context s — what evaluation uses.
    fn mean(&self, s: &Vector) -> Result<Vector>;
    /// A draw θ ~ π(θ|s) — what exploration uses.
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector>;
}

impl Policy for LinearGaussian {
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
}

/// Either kind of upper-level policy a learner can produce.
// The CrKR variant is larger, but a policy is moved once per iteration: boxing
// it would buy nothing measurable.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum UpperPolicy {
    /// π(θ|s) = N(a + Aφ(s), Σ).
    Linear(LinearGaussian),
    /// Cost-regularised kernel regression over the samples seen so far.
    Kernel(crkr::CrkrPolicy),
}

impl UpperPolicy {
    /// The linear-Gaussian policy, if this is one.
    pub fn as_linear(&self) -> Option<&LinearGaussian> {
        match self {
            UpperPolicy::Linear(p) => Some(p),
            UpperPolicy::Kernel(_) => None,
        }
    }

    fn inner(&self) -> &dyn Policy {
        match self {
            UpperPolicy::Linear(p) => p,
            UpperPolicy::Kernel(p) => p,
        }
    }
}

impl Policy for UpperPolicy {
    fn context_dim(&self) -> usize {
        self.inner().context_dim()
    }
    fn dim(&self) -> usize {
        self.inner().dim()
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        self.inner().mean(s)
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        self.inner().sample(s, rng)
    }
}

/// Named numbers describing a learner's last update (e.g. `eta`, `kl`,
/// `feature_error`, `ess` for REPS). Flags are 0 or 1 (`degenerate`).
pub type Stats = Vec<(String, f64)>;

/// A policy-search learner: one update maps a policy and a batch of samples
/// drawn from it to a new policy.
///
/// Learners may keep state between updates (CMA-ES keeps its evolution paths
/// and step size); [`Learner::state`] and [`Learner::restore`] let the
/// learning loop checkpoint it, and [`Learner::clone_box`] gives each trial a
/// fresh copy.
pub trait Learner: Send + Sync {
    /// A short label, e.g. `REPS (ε = 1)`.
    fn name(&self) -> String;

    /// One update of a linear-Gaussian policy from samples drawn from it.
    fn update(&mut self, policy: &LinearGaussian, samples: &Samples) -> Result<LinearGaussian>;

    /// Statistics of the last update (empty before the first).
    fn stats(&self) -> Stats;

    /// The policy to explore with at the start of learning (CMA-ES rescales
    /// the covariance to its σ; CrKR wraps it into its prior). Default: unchanged.
    fn start(&mut self, policy: &UpperPolicy) -> Result<UpperPolicy> {
        Ok(policy.clone())
    }

    /// One update of either kind of policy. The default handles linear-Gaussian
    /// policies through [`Learner::update`].
    fn update_policy(&mut self, policy: &UpperPolicy, samples: &Samples) -> Result<UpperPolicy> {
        match policy {
            UpperPolicy::Linear(p) => Ok(UpperPolicy::Linear(self.update(p, samples)?)),
            UpperPolicy::Kernel(_) => Err(Error::invalid(format!(
                "{} updates linear-Gaussian policies, got a CrKR policy",
                self.name()
            ))),
        }
    }

    /// The number of episodes per update the learner asks for when the caller
    /// does not say, for θ of dimension `param_dim` (CMA-ES: its population size).
    fn episodes_hint(&self, _param_dim: usize) -> Option<usize> {
        None
    }

    /// The learner's internal state as JSON, for checkpoints.
    fn state(&self) -> Result<serde_json::Value>;

    /// Restore a state written by [`Learner::state`].
    fn restore(&mut self, state: &serde_json::Value) -> Result<()>;

    /// A boxed copy (a fresh learner for every trial).
    fn clone_box(&self) -> Box<dyn Learner>;
}

impl Clone for Box<dyn Learner> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// The `Learner` methods every serde-able learner with a `last: Stats` field
/// shares: its statistics, its checkpoint state and boxing. `$label` names the
/// learner in the error for a checkpoint of another kind.
macro_rules! learner_plumbing {
    ($label:expr) => {
        fn stats(&self) -> Stats {
            self.last.clone()
        }

        fn state(&self) -> Result<serde_json::Value> {
            to_state(self)
        }

        fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
            *self = from_state(state, $label)?;
            Ok(())
        }

        fn clone_box(&self) -> Box<dyn Learner> {
            Box::new(self.clone())
        }
    };
}
pub(crate) use learner_plumbing;

/// `state`/`restore` through serde for a learner that is itself serialisable.
pub(crate) fn to_state<T: Serialize>(x: &T) -> Result<serde_json::Value> {
    serde_json::to_value(x)
        .map_err(|e| Error::invalid(format!("cannot serialise the learner: {e}")))
}

/// The inverse of [`to_state`].
pub(crate) fn from_state<T: for<'de> Deserialize<'de>>(
    v: &serde_json::Value,
    what: &str,
) -> Result<T> {
    serde_json::from_value(v.clone())
        .map_err(|e| Error::invalid(format!("the checkpoint's {what} state is malformed: {e}")))
}
