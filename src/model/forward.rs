//! Forward models of a task's learnable stages (algorithms.md §6): one
//! multi-output GP per stage that the task's [`TaskModel`] names, fitted from
//! the [`StageRecord`]s of real rollouts, and composed with the task's known
//! parts (geometry, the reward) by [`TaskModel::predict_outcome`], so that the
//! outcome of (s, θ) is predicted, with its spread, without the simulator.
//!
//! A predicted rollout draws every stage's output from the GP's predictive
//! distribution N(μ(x), σ²_f(x) + σ²_n) — the paper's trajectory sampling
//! through the chain; L such rollouts are averaged for one virtual sample.

use super::gp::{Gp, GpOptions};
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use crate::task::{Outcome, StageRecord, StageSpec, TaskModel};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The real data of one stage: inputs and outputs, one row per pass.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageData {
    /// The stage's inputs, one per recorded pass.
    pub inputs: Vec<Vector>,
    /// The stage's outputs, in the same order.
    pub outputs: Vec<Vector>,
}

/// Every stage's real data, in the order of [`TaskModel::stages`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageDataset {
    specs: Vec<StageSpec>,
    data: Vec<StageData>,
    rollouts: usize,
}

impl StageDataset {
    /// An empty data set for the stages of `model`.
    pub fn for_model(model: &dyn TaskModel) -> Self {
        let specs = model.stages();
        let data = vec![StageData::default(); specs.len()];
        StageDataset {
            specs,
            data,
            rollouts: 0,
        }
    }

    /// Add the stage records of one real rollout. A record of a stage the
    /// model does not name, or whose sizes differ from the stage's, is an error.
    pub fn add_rollout(&mut self, records: &[StageRecord]) -> Result<()> {
        for r in records {
            let i = self
                .specs
                .iter()
                .position(|s| s.name == r.stage)
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "a rollout recorded stage `{}`, which the task model does not name (its stages: {})",
                        r.stage,
                        self.names().join(", ")
                    ))
                })?;
            let spec = &self.specs[i];
            if r.input.len() != spec.inputs.len() || r.output.len() != spec.outputs.len() {
                return Err(Error::invalid(format!(
                    "stage `{}` recorded an input of {} and an output of {} numbers; the stage has {} and {}",
                    r.stage,
                    r.input.len(),
                    r.output.len(),
                    spec.inputs.len(),
                    spec.outputs.len()
                )));
            }
            if r.input
                .iter()
                .chain(r.output.iter())
                .any(|x| !x.is_finite())
            {
                return Err(Error::numerical(format!(
                    "stage `{}` recorded a non-finite number; the rollout's data cannot train a model",
                    r.stage
                )));
            }
            self.data[i].inputs.push(r.input.clone());
            self.data[i].outputs.push(r.output.clone());
        }
        self.rollouts += 1;
        Ok(())
    }

    /// The stages' names.
    pub fn names(&self) -> Vec<String> {
        self.specs.iter().map(|s| s.name.clone()).collect()
    }

    /// The stage specifications.
    pub fn specs(&self) -> &[StageSpec] {
        &self.specs
    }

    /// The number of recorded passes through each stage.
    pub fn counts(&self) -> Vec<usize> {
        self.data.iter().map(|d| d.inputs.len()).collect()
    }

    /// The number of real rollouts added.
    pub fn rollouts(&self) -> usize {
        self.rollouts
    }

    /// The data of stage `i`.
    pub fn stage(&self, i: usize) -> &StageData {
        &self.data[i]
    }
}

/// Rows of a list of equally long vectors.
pub fn rows(v: &[Vector], cols: usize) -> Matrix {
    Matrix::from_fn(v.len(), cols, |i, j| v[i][j])
}

/// One GP per learnable stage, fitted from a [`StageDataset`].
#[derive(Clone, Debug)]
pub struct ForwardModel {
    specs: Vec<StageSpec>,
    gps: Vec<Option<Gp>>,
}

/// The predicted outcome of (s, θ): mean and standard deviation of the
/// reward over L sampled rollouts, and the mean of every reward term.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Mean reward over the sampled rollouts.
    pub reward: f64,
    /// Standard deviation of the reward over them.
    pub reward_std: f64,
    /// Mean of each reward term.
    pub terms: Vec<(String, f64)>,
    /// Each sampled rollout's reward.
    pub rewards: Vec<f64>,
}

impl ForwardModel {
    /// Fit a GP to every stage that has data. A stage nobody passed yet has no
    /// model; a predicted rollout that reaches it is an error naming it.
    pub fn fit(data: &StageDataset, opts: &GpOptions) -> Result<Self> {
        let mut gps = Vec::with_capacity(data.specs.len());
        for (spec, d) in data.specs.iter().zip(&data.data) {
            if d.inputs.is_empty() {
                gps.push(None);
                continue;
            }
            let x = rows(&d.inputs, spec.inputs.len());
            let y = rows(&d.outputs, spec.outputs.len());
            let gp = Gp::fit(&x, &y, opts)
                .map_err(|e| Error::invalid(format!("the model of stage `{}`: {e}", spec.name)))?;
            gps.push(Some(gp));
        }
        Ok(ForwardModel {
            specs: data.specs.clone(),
            gps,
        })
    }

    /// The GP of stage `i`, if it has one.
    pub fn stage_gp(&self, i: usize) -> Option<&Gp> {
        self.gps.get(i).and_then(|g| g.as_ref())
    }

    /// The stage specifications.
    pub fn specs(&self) -> &[StageSpec] {
        &self.specs
    }

    /// A draw of stage `i`'s output at `input` from its predictive
    /// distribution N(μ, σ²_f + σ²_n), every output independently.
    pub fn sample_stage(&self, i: usize, input: &Vector, rng: &mut Rng) -> Result<Vector> {
        let (mean, var) = self.predict_stage(i, input)?;
        let noise = self.gps[i].as_ref().map(|g| g.noise_variance());
        let noise = noise.unwrap_or_else(|| Vector::zeros(mean.len()));
        Ok(Vector::from_fn(mean.len(), |j, _| {
            let z: f64 = StandardNormal.sample(rng);
            mean[j] + (var[j] + noise[j]).max(0.0).sqrt() * z
        }))
    }

    /// The latent predictive mean and variance of stage `i`'s output at `input`.
    pub fn predict_stage(&self, i: usize, input: &Vector) -> Result<(Vector, Vector)> {
        let spec = self
            .specs
            .get(i)
            .ok_or_else(|| Error::invalid(format!("the task model has no stage {i}")))?;
        let gp = self.gps[i].as_ref().ok_or_else(|| {
            Error::invalid(format!(
                "no real rollout has passed stage `{}` yet, so it has no model; more real rollouts are needed before a predicted rollout can reach it",
                spec.name
            ))
        })?;
        if input.len() != spec.inputs.len() {
            return Err(Error::invalid(format!(
                "stage `{}` takes {} inputs, got {}",
                spec.name,
                spec.inputs.len(),
                input.len()
            )));
        }
        let x = Matrix::from_row_slice(1, input.len(), input.as_slice());
        let (m, v) = gp.predict(&x)?;
        Ok((m.row(0).transpose(), v.row(0).transpose()))
    }

    /// One rollout of `model` from (s, θ) with every stage drawn from its GP.
    pub fn sample_outcome(
        &self,
        model: &dyn TaskModel,
        s: &Vector,
        theta: &Vector,
        rng: &mut Rng,
    ) -> Result<Outcome> {
        let mut draw = |i: usize, x: &Vector| self.sample_stage(i, x, rng);
        model.predict_outcome(s, theta, &mut draw)
    }

    /// The mean and spread of the reward over `samples` ≥ 1 sampled rollouts.
    pub fn predict(
        &self,
        model: &dyn TaskModel,
        s: &Vector,
        theta: &Vector,
        samples: usize,
        rng: &mut Rng,
    ) -> Result<Prediction> {
        if samples == 0 {
            return Err(Error::invalid(
                "a model prediction needs at least one sampled rollout",
            ));
        }
        let mut rewards = Vec::with_capacity(samples);
        let mut terms: Vec<(String, f64)> = Vec::new();
        for _ in 0..samples {
            let o = self.sample_outcome(model, s, theta, rng)?;
            if !o.reward.is_finite() {
                return Err(Error::numerical(format!(
                    "a predicted rollout's reward is {}; the model's stage outputs led the task's reward astray",
                    o.reward
                )));
            }
            rewards.push(o.reward);
            for (k, v) in o.terms {
                match terms.iter_mut().find(|(n, _)| *n == k) {
                    Some((_, t)) => *t += v,
                    None => terms.push((k, v)),
                }
            }
        }
        let n = samples as f64;
        let mean = rewards.iter().sum::<f64>() / n;
        let var = rewards.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
        for (_, t) in terms.iter_mut() {
            *t /= n;
        }
        Ok(Prediction {
            reward: mean,
            reward_std: var.sqrt(),
            terms,
            rewards,
        })
    }
}
