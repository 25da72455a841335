//! Tasks: a context distribution μ(s), a parameter space for θ and a rollout that
//! turns (s, θ) into an [`Outcome`] with a reward. Episodic tasks implement
//! [`Task`]; multi-step games additionally implement [`SequentialTask`], whose
//! decision steps each take their own context and θ. Learners see only these
//! traits, never a concrete task.

pub mod benchmarks;
pub mod hockey;
pub mod lq_chain;
pub mod play;
pub mod tetherball;

use crate::error::{Error, Result};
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
    /// What each learnable stage of the rollout received and produced, in the
    /// order the rollout passed them (empty for a task without a [`TaskModel`]).
    /// A stage may be passed several times (each puck contact) or not at all.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageRecord>,
}

/// One pass of a rollout through a learnable stage: its input and output
/// vectors, laid out as the stage's [`StageSpec`] names them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// The stage's name, one of [`TaskModel::stages`].
    pub stage: String,
    /// The stage's input (e.g. θ, or the pucks' states before a contact).
    pub input: Vector,
    /// The stage's output (e.g. the control puck's state once it left the stick).
    pub output: Vector,
}

/// A learnable stage of a task's rollout: a map from `inputs` to `outputs`
/// that a forward model (a GP per output, GPREPS) can learn from the
/// [`StageRecord`]s of real rollouts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageSpec {
    /// The stage's name (e.g. `strike`, `slide`, `contact`).
    pub name: String,
    /// One name per entry of the stage's input.
    pub inputs: Vec<String>,
    /// One name per entry of the stage's output.
    pub outputs: Vec<String>,
    /// What the stage models, for `modpol doc` and scripts.
    pub doc: String,
    /// The outputs are close to linear in the inputs (the physics says so:
    /// a free slide's velocity falls by μ g Δt per step, a contact's
    /// momentum transfer scales with the incoming speed). A forward model
    /// then gives the stage's GP a linear prior mean
    /// ([`crate::model::gp::Mean::Linear`]), so that it extrapolates along
    /// the line instead of back to the data's mean.
    #[serde(default)]
    pub linear: bool,
}

/// The predictor a [`TaskModel`] calls for each learnable stage: given the
/// stage's index in [`TaskModel::stages`] and its input, the stage's output
/// (a draw from a learned model, or a recorded output when replaying).
pub type StagePredictor<'a> = dyn FnMut(usize, &Vector) -> Result<Vector> + 'a;

/// The hook model-based learners build on (GPREPS, algorithms.md §6): a task's
/// rollout decomposed into learnable stages and known parts (geometry, the
/// reward). [`TaskModel::predict_outcome`] runs one episode with every
/// learnable stage replaced by `predict`, so that a learned forward model
/// predicts R(s, θ) without the simulator. Replaying a real rollout's own
/// [`Outcome::stages`] through it reproduces that rollout's reward.
pub trait TaskModel: Send + Sync {
    /// The learnable stages, in the order a rollout passes them.
    fn stages(&self) -> Vec<StageSpec>;
    /// One episode from context `s` with parameters `theta`, every learnable
    /// stage's output taken from `predict`; the known parts are computed as
    /// the simulation does. The outcome has the reward, its terms, and the
    /// stages it passed (with the predicted outputs).
    fn predict_outcome(
        &self,
        s: &Vector,
        theta: &Vector,
        predict: &mut StagePredictor<'_>,
    ) -> Result<Outcome>;
}

/// A predictor that replays the outputs a rollout recorded, in order, and
/// checks that each stage is asked for with the input that was recorded (to
/// `tol` in the largest entry): the test that a [`TaskModel`]'s known parts
/// match the simulation.
pub fn replay<'a>(
    model: &'a dyn TaskModel,
    recorded: &'a [StageRecord],
    tol: f64,
) -> impl FnMut(usize, &Vector) -> Result<Vector> + 'a {
    let names: Vec<String> = model.stages().into_iter().map(|s| s.name).collect();
    let mut next = 0usize;
    move |stage: usize, input: &Vector| {
        let name = names
            .get(stage)
            .ok_or_else(|| Error::invalid(format!("the task model has no stage {stage}")))?;
        let rec = recorded.get(next).ok_or_else(|| {
            Error::invalid(format!(
                "the model asked for stage `{name}` after the {next} recorded stages ran out"
            ))
        })?;
        next += 1;
        if &rec.stage != name {
            return Err(Error::invalid(format!(
                "the model asked for stage `{name}` where the rollout recorded `{}`",
                rec.stage
            )));
        }
        let gap = if rec.input.len() == input.len() {
            (&rec.input - input).amax()
        } else {
            f64::INFINITY
        };
        if gap.is_nan() || gap > tol {
            return Err(Error::invalid(format!(
                "stage `{name}` was asked with an input {gap:e} away from the recorded one"
            )));
        }
        Ok(rec.output.clone())
    }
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
    /// The task's decomposition into learnable stages, if it offers one
    /// (model-based learners need it; see [`TaskModel`]).
    fn model(&self) -> Option<&dyn TaskModel> {
        None
    }

    /// The task as a sequential one, if it is: the learning loop then plays
    /// its decision steps with per-step policies
    /// ([`crate::policy::per_step::PerStep`]) instead of rolling out one θ.
    /// Default: None (an episodic task only).
    fn as_sequential(&self) -> Option<&dyn SequentialTask> {
        None
    }

    /// Which of the task's known solutions θ belongs to (tetherball: the side
    /// the ball winds round; a bimodal benchmark: the optimum it is near), if
    /// the task tells its solutions apart. The learning loop labels the mean
    /// of every live option of a mixture policy with it per iteration.
    fn solution_label(&self, _s: &Vector, _theta: &Vector) -> Result<Option<String>> {
        Ok(None)
    }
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
    /// [`SequentialTask::initial_context`] for a task that can fail to draw
    /// one (a script closure): the learning loop calls this one.
    fn try_initial_context(&self, rng: &mut Rng) -> Result<Vector> {
        Ok(self.initial_context(rng))
    }
    /// [`SequentialTask::final_reward`] for a task whose final reward can fail
    /// (a script closure): the learning loop calls this one.
    fn try_final_reward(&self, s: &Vector) -> Result<f64> {
        Ok(self.final_reward(s))
    }
}
