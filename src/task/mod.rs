//! Tasks: a context distribution μ(s), a parameter space for θ and a rollout that
//! turns (s, θ) into an [`Outcome`] with a reward. Episodic tasks implement
//! [`Task`]; multi-step games additionally implement [`SequentialTask`], whose
//! decision steps each take their own context and θ. Learners see only these
//! traits, never a concrete task.

pub mod benchmarks;
pub mod hockey;
pub mod tetherball;

use crate::error::Result;
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// What one rollout produced: the reward, the terms that make it up, paths for
/// plotting, and short notes (e.g. which way the ball wound).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The scalar reward R(s, θ).
    pub reward: f64,
    /// Named terms of the reward (e.g. `min_distance`, `displacement_error`).
    pub terms: Vec<(String, f64)>,
    /// Named paths, rows = time steps (e.g. `control_puck` as t, x, y).
    pub paths: Vec<(String, Matrix)>,
    /// Named textual facts about the rollout (e.g. `direction: "left"`).
    pub notes: Vec<(String, String)>,
}

impl Outcome {
    /// An outcome with just a reward.
    pub fn from_reward(reward: f64) -> Self {
        Outcome {
            reward,
            ..Default::default()
        }
    }

    /// The term named `name`, if present.
    pub fn term(&self, name: &str) -> Option<f64> {
        self.terms.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// The path named `name`, if present.
    pub fn path(&self, name: &str) -> Option<&Matrix> {
        self.paths.iter().find(|(n, _)| n == name).map(|(_, m)| m)
    }
}

/// An episodic (contextual) task: draw s ~ μ(s), choose θ, observe R(s, θ).
///
/// Implementations must be deterministic given the generator: the same s, θ
/// and generator state give a bit-identical outcome.
pub trait Task: Send + Sync {
    /// A short name for messages and plots.
    fn name(&self) -> String;
    /// Dimension of the context s (0 for a non-contextual task).
    fn context_dim(&self) -> usize;
    /// Dimension of θ.
    fn param_dim(&self) -> usize;
    /// A name per entry of θ (defaults to `theta[i]`).
    fn param_names(&self) -> Vec<String> {
        (0..self.param_dim())
            .map(|i| format!("theta[{i}]"))
            .collect()
    }
    /// Draw a context from μ(s).
    fn sample_context(&self, rng: &mut Rng) -> Vector;
    /// Draw a context, or say why none could be drawn (a script-defined
    /// context closure can fail). The learning loop calls this; the default
    /// forwards to [`Task::sample_context`].
    fn try_sample_context(&self, rng: &mut Rng) -> Result<Vector> {
        Ok(self.sample_context(rng))
    }
    /// Run one episode with context `s` and parameters `theta`.
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> Result<Outcome>;
}

/// One decision step of a [`SequentialTask`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepOutcome {
    /// The step reward r_k.
    pub reward: f64,
    /// The context s_{k+1} the next step starts from.
    pub next_context: Vector,
    /// Details of the step (terms, paths) for plotting.
    pub outcome: Outcome,
}

/// A finite-horizon task of K decision steps; the context of step k+1 is the
/// state reached after step k, and a final reward R_{K+1}(s_{K+1}) ends it.
pub trait SequentialTask: Send + Sync {
    /// The number K of decision steps.
    fn horizon(&self) -> usize;
    /// Dimension of each step's context.
    fn step_context_dim(&self) -> usize;
    /// Dimension of each step's θ.
    fn step_param_dim(&self) -> usize;
    /// Draw the first step's context.
    fn initial_context(&self, rng: &mut Rng) -> Vector;
    /// Execute step `k` (0-based) from context `s` with parameters `theta`.
    fn step(&self, k: usize, s: &Vector, theta: &Vector, rng: &mut Rng) -> Result<StepOutcome>;
    /// The final reward R_{K+1} of the state reached after the last step.
    fn final_reward(&self, s: &Vector) -> f64;
}
