//! Policy-search learners behind one [`Learner`] trait: contextual REPS, HiREPS
//! (mixture policies), sequential REPS, GPREPS (model-based) and the
//! baselines (GP direct, CrKR, RWR, CMA-ES); [`policy_kinds`] names the policy kinds they
//! produce.
//!
//! An update maps the policy that produced a [`Batch`] of rollouts to a new
//! policy, through the [`Policy`] trait object: a learner that needs its own
//! kind asks for it with [`crate::policy::expect_kind`] (REPS, RWR and CMA-ES
//! fit linear-Gaussian policies; CrKR's policy is its data set, a
//! [`crkr::CrkrPolicy`], which [`Learner::start`] makes from the initial
//! policy). The [`UpdateContext`] carries the trial's own random stream and
//! the task, whose [`TaskModel`] (if it offers one) model-based learners use.

pub mod batch;
pub mod cmaes;
pub mod crkr;
pub mod gpreps;
pub mod hireps;
pub mod reps;
pub mod rwr;
pub mod samples;
pub mod sequential;

use crate::error::{Error, Result};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::policy::{Policy, PolicyKinds};
use crate::rng::Rng;
use crate::task::{Task, TaskModel};
pub use batch::Batch;
use serde::{Deserialize, Serialize};

/// The policy kinds the built-in learners use: `linear_gaussian`, `mixture`
/// (HiREPS), `crkr`, `per_step` and `shared_step` (sequential REPS's
/// policies over decision steps).
pub fn policy_kinds() -> PolicyKinds {
    PolicyKinds::empty()
        .with::<LinearGaussian>("linear_gaussian")
        .with::<crate::policy::mixture::Mixture>("mixture")
        .with::<crkr::CrkrPolicy>("crkr")
        .with::<crate::policy::per_step::PerStep>("per_step")
        .with::<crate::policy::per_step::SharedStep>("shared_step")
}

/// Named numbers describing a learner's last update (e.g. `eta`, `kl`,
/// `feature_error`, `ess` for REPS). Flags are 0 or 1 (`degenerate`).
pub type Stats = Vec<(String, f64)>;

/// What an update may use besides the policy and the batch.
pub struct UpdateContext<'a> {
    /// The trial's own random stream for this update (GPREPS draws virtual
    /// samples from it), independent of the episodes' streams.
    pub rng: &'a mut Rng,
    /// The task the batch came from, when the update runs inside the learning
    /// loop (None for a script's `learner.update(policy, samples)`).
    pub task: Option<&'a dyn Task>,
    /// The trial (0-based).
    pub trial: usize,
    /// The iteration (0-based) whose batch this is.
    pub iteration: usize,
}

impl<'a> UpdateContext<'a> {
    /// A context without a task (updates from samples alone).
    pub fn detached(rng: &'a mut Rng) -> Self {
        UpdateContext {
            rng,
            task: None,
            trial: 0,
            iteration: 0,
        }
    }

    /// The task's model, if the update runs on a task that offers one.
    pub fn model(&self) -> Option<&'a dyn TaskModel> {
        self.task.and_then(|t| t.model())
    }
}

/// The body of [`Learner::update`] for a learner that fits linear-Gaussian
/// policies from samples alone (REPS, RWR, CMA-ES): the policy as a
/// [`LinearGaussian`] (an error naming `who` otherwise), then `fit` on the
/// batch's samples.
pub fn update_linear_gaussian(
    policy: &dyn Policy,
    batch: &Batch,
    who: &str,
    fit: impl FnOnce(&LinearGaussian, &samples::Samples) -> Result<LinearGaussian>,
) -> Result<Box<dyn Policy>> {
    let p = crate::policy::expect_kind::<LinearGaussian>(policy, who, "linear_gaussian")?;
    Ok(Box::new(fit(p, &batch.samples)?))
}

/// A policy-search learner: one update maps a policy and a batch of rollouts
/// drawn from it to a new policy.
///
/// Learners may keep state between updates (CMA-ES keeps its evolution paths
/// and step size); [`Learner::state`] and [`Learner::restore`] let the
/// learning loop checkpoint it, and [`Learner::clone_box`] gives each trial a
/// fresh copy.
pub trait Learner: Send + Sync {
    /// A short label, e.g. `REPS (ε = 1)`.
    fn name(&self) -> String;

    /// The policy to explore with at the start of learning (CMA-ES rescales
    /// the covariance to its σ; CrKR wraps it into its prior). Default: unchanged.
    fn start(&mut self, policy: &dyn Policy) -> Result<Box<dyn Policy>> {
        Ok(policy.clone_box())
    }

    /// One update from a batch of rollouts drawn from `policy`.
    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>>;

    /// Statistics of the last update (empty before the first).
    fn stats(&self) -> Stats;

    /// The number of episodes per update the learner asks for when the caller
    /// does not say, for θ of dimension `param_dim` (CMA-ES: its population size).
    fn episodes_hint(&self, _param_dim: usize) -> Option<usize> {
        None
    }

    /// The number of real rollouts to draw for update `iteration` (0-based)
    /// of a run whose episodes per iteration are `episodes`. Default:
    /// `episodes` every time. A model-based learner asks for a few at first
    /// and one per iteration afterwards (GPREPS: `initial_rollouts`, then
    /// `rollouts_per_iteration`); the curve's x counts these real rollouts.
    /// It must depend on the learner's options only, never on its state, so
    /// that a resumed run draws what an uninterrupted one does.
    fn episodes_at(&self, _iteration: usize, episodes: usize) -> usize {
        episodes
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
/// learner in the error for a checkpoint of another kind. Use it inside the
/// `impl Learner for T` block: `modpol::learner_plumbing!("My learner");`.
#[macro_export]
macro_rules! learner_plumbing {
    ($label:expr) => {
        fn stats(&self) -> $crate::learn::Stats {
            self.last.clone()
        }

        fn state(&self) -> $crate::error::Result<$crate::__serde_json::Value> {
            $crate::learn::to_state(self)
        }

        fn restore(&mut self, state: &$crate::__serde_json::Value) -> $crate::error::Result<()> {
            *self = $crate::learn::from_state(state, $label)?;
            Ok(())
        }

        fn clone_box(&self) -> Box<dyn $crate::learn::Learner> {
            Box::new(self.clone())
        }
    };
}

/// `state`/`restore` through serde for a learner that is itself serialisable.
pub fn to_state<T: Serialize>(x: &T) -> Result<serde_json::Value> {
    serde_json::to_value(x)
        .map_err(|e| Error::invalid(format!("cannot serialise the learner: {e}")))
}

/// The inverse of [`to_state`].
pub fn from_state<T: for<'de> Deserialize<'de>>(v: &serde_json::Value, what: &str) -> Result<T> {
    serde_json::from_value(v.clone())
        .map_err(|e| Error::invalid(format!("the checkpoint's {what} state is malformed: {e}")))
}
