//! GPREPS — model-based contextual REPS (Kupcsik et al. 2013, 2017;
//! algorithms.md §6), and the "GP direct" baseline.
//!
//! Every update:
//! 1. adds the batch's real rollouts to the learner's data (GPREPS: the
//!    stage records its task's [`crate::task::TaskModel`] names; GP direct:
//!    (s, θ, R));
//! 2. refits the forward models by marginal likelihood (GPREPS: one GP per
//!    stage, [`ForwardModel`]; GP direct: one GP from [s, θ] to R);
//! 3. draws M virtual pairs s ~ μ(s), θ ~ π(θ|s) from the update's own random
//!    stream, and gives each the mean reward of L rollouts sampled through the
//!    models (GP direct: the GP's predictive mean of R);
//! 4. runs contextual REPS (the shared dual) on the virtual samples only and
//!    fits the policy by weighted ML.
//!
//! The real rollouts are the learner's own schedule ([`Learner::episodes_at`]):
//! `initial_rollouts` for the first update, `rollouts_per_iteration` after;
//! the curve's x counts only these. Virtual pair j of an update is drawn from
//! the stream `rng::stream(seed, 0, j)` and its model rollouts from
//! `rng::stream(seed, 1, j)`, with `seed` drawn from the update's stream
//! (with `common_noise`, every pair's rollouts share the scenarios of
//! [`ForwardModel::predict_common`] instead); the M samples are computed in
//! parallel and collected in order, so a run is bit-identical at any thread
//! count.

use super::reps::Reps;
use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::model::forward::{fit_gp, fits_hyper, rows, ForwardModel, StageDataset};
use crate::model::gp::{GpOptions, Hyper};
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::Policy;
use crate::rng::stream;
use crate::task::Task;
use rand::RngCore;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Default real rollouts before the first update (the paper: 20).
pub const DEFAULT_INITIAL_ROLLOUTS: usize = 20;
/// Default real rollouts per later update (the paper: 1).
pub const DEFAULT_ROLLOUTS_PER_ITERATION: usize = 1;
/// Default virtual samples per update, M (the paper: 500).
pub const DEFAULT_VIRTUAL_SAMPLES: usize = 500;
/// Default sampled model rollouts per virtual sample, L (the paper: 15–20).
pub const DEFAULT_MODEL_ROLLOUTS: usize = 15;

/// What the learner models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ModelKind {
    /// GPREPS: the task model's stages, composed with its known parts.
    Stages,
    /// GP direct: one GP from [s, θ] straight to the return.
    Direct,
}

/// GPREPS's options (validated by [`Gpreps::new`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GprepsOptions {
    /// The KL bound ε of the REPS step on the virtual samples.
    pub epsilon: f64,
    /// Value-function features φ(s) (default: the policy's).
    pub features: Option<Features>,
    /// Real rollouts before the first update.
    pub initial_rollouts: usize,
    /// Real rollouts before every later update.
    pub rollouts_per_iteration: usize,
    /// Virtual samples M per update.
    pub virtual_samples: usize,
    /// Sampled model rollouts L per virtual sample (GPREPS only).
    pub model_rollouts: usize,
    /// The GPs' options (restarts, the sparse threshold, ...).
    pub gp: GpOptions,
    /// The weighted-ML options of the policy fit.
    pub ml: WeightedMl,
    /// Refit every update's GPs from the previous update's hyper-parameters
    /// (one L-BFGS run from there, [`crate::model::Gp::fit_from`]) rather
    /// than from scratch with restarts (default true; the first fit is
    /// always from scratch). One rollout more moves the likelihood's optimum
    /// a little, and the refit is then a few iterations instead of a search.
    #[serde(default = "warm_start_default")]
    pub warm_start: bool,
    /// Score all M virtual pairs of an update with the same L noise
    /// scenarios ([`ForwardModel::predict_common`], common random numbers)
    /// rather than with independent draws per pair (default false). REPS
    /// weighs the pairs by their differences in return; with independent
    /// draws the sampling noise of a mean of L rollouts is part of those
    /// differences, and at a learned hockey policy it is as large as the part
    /// that θ makes (5 of 6 contexts: 4–7·10⁻⁴ against 9–23·10⁻⁴ across θ).
    /// Common scenarios remove it (the difference of two nearby θ's rewards
    /// varies 45 times less on the plant benchmark), but on hockey they did
    /// not change what GPREPS learns: 10 seeds, mean displacement error
    /// 0.108 m against 0.118 m, paired differences −0.010 ± 0.072 m. So the
    /// default stays the paper's independent trajectory sampling. Each
    /// update draws new scenarios, so no scenario's luck persists.
    #[serde(default)]
    pub common_noise: bool,
}

fn warm_start_default() -> bool {
    true
}

impl Default for GprepsOptions {
    fn default() -> Self {
        GprepsOptions {
            epsilon: 1.0,
            features: None,
            initial_rollouts: DEFAULT_INITIAL_ROLLOUTS,
            rollouts_per_iteration: DEFAULT_ROLLOUTS_PER_ITERATION,
            virtual_samples: DEFAULT_VIRTUAL_SAMPLES,
            model_rollouts: DEFAULT_MODEL_ROLLOUTS,
            gp: GpOptions::default(),
            ml: WeightedMl::default(),
            warm_start: true,
            common_noise: false,
        }
    }
}

/// The GPREPS (or GP-direct) learner and its real data.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Gpreps {
    kind: ModelKind,
    o: GprepsOptions,
    /// GPREPS's real stage data (empty until the first update).
    stages: Option<StageDataset>,
    /// GP direct's real data: [s, θ] rows and their returns.
    direct_inputs: Vec<Vector>,
    direct_returns: Vec<f64>,
    real_rollouts: usize,
    /// The last fit's hyper-parameters, where the next refit starts when
    /// `warm_start` (GPREPS: per stage; GP direct: the return model's).
    #[serde(default)]
    stage_start: Vec<Option<Vec<Hyper>>>,
    #[serde(default)]
    direct_start: Option<Vec<Hyper>>,
    reps: Reps,
    last: Stats,
}

impl Gpreps {
    /// A GPREPS (`ModelKind::Stages`) or GP-direct learner.
    pub fn new(kind: ModelKind, o: GprepsOptions) -> Result<Self> {
        let who = match kind {
            ModelKind::Stages => "gpreps",
            ModelKind::Direct => "gp_direct",
        };
        for (name, v) in [
            ("initial_rollouts", o.initial_rollouts),
            ("rollouts_per_iteration", o.rollouts_per_iteration),
            ("virtual_samples", o.virtual_samples),
            ("model_rollouts", o.model_rollouts),
        ] {
            if v == 0 || v > 1_000_000 {
                return Err(Error::invalid(format!(
                    "{who}: {name} must lie in [1, 1000000], got {v}"
                )));
            }
        }
        if o.virtual_samples < 2 {
            return Err(Error::invalid(format!(
                "{who}: virtual_samples must be at least 2 (REPS weighs samples against each other)"
            )));
        }
        let reps = Reps::new(o.epsilon, o.features.clone(), o.ml.clone())
            .map_err(|e| Error::invalid(format!("{who}: {e}")))?;
        Ok(Gpreps {
            kind,
            o,
            stages: None,
            direct_inputs: Vec::new(),
            direct_returns: Vec::new(),
            real_rollouts: 0,
            stage_start: Vec::new(),
            direct_start: None,
            reps,
            last: Vec::new(),
        })
    }

    /// The real rollouts the learner has used so far.
    pub fn real_rollouts(&self) -> usize {
        self.real_rollouts
    }

    fn who(&self) -> &'static str {
        match self.kind {
            ModelKind::Stages => "gpreps",
            ModelKind::Direct => "gp_direct",
        }
    }

    /// Add the batch's real rollouts to the data.
    fn add_batch(&mut self, task: &dyn Task, batch: &Batch) -> Result<()> {
        let who = self.who();
        if batch.outcomes.len() != batch.len() {
            return Err(Error::invalid(format!(
                "{who} learns from real rollouts inside learn(...); these samples came without their rollouts' outcomes"
            )));
        }
        match self.kind {
            ModelKind::Stages => {
                let model = task.model().ok_or_else(|| {
                    Error::invalid(format!(
                        "gpreps needs a task with a task model (learnable stages and known parts); {} has none — gp_direct models the return directly",
                        task.name()
                    ))
                })?;
                let data = self
                    .stages
                    .get_or_insert_with(|| StageDataset::for_model(model));
                for o in &batch.outcomes {
                    data.add_rollout(&o.stages)?;
                }
            }
            ModelKind::Direct => {
                let s = &batch.samples;
                for i in 0..s.len() {
                    let x: Vec<f64> = s
                        .contexts
                        .row(i)
                        .iter()
                        .chain(s.params.row(i).iter())
                        .copied()
                        .collect();
                    self.direct_inputs.push(Vector::from_vec(x));
                    self.direct_returns.push(s.returns[i]);
                }
            }
        }
        self.real_rollouts += batch.len();
        Ok(())
    }

    /// The M virtual (s, θ) pairs of this update, each from its own stream.
    fn virtual_pairs(
        &self,
        task: &dyn Task,
        policy: &LinearGaussian,
        seed: u64,
    ) -> Result<Vec<(Vector, Vector)>> {
        let pairs: Vec<Result<(Vector, Vector)>> = (0..self.o.virtual_samples)
            .into_par_iter()
            .map(|j| {
                let mut rng = stream(seed, 0, j as u64);
                let s = task.try_sample_context(&mut rng)?;
                let th = policy.sample(&s, &mut rng)?;
                Ok((s, th))
            })
            .collect();
        pairs.into_iter().collect()
    }

    /// The virtual returns of the pairs under the refitted models, and a few
    /// statistics of the models.
    fn virtual_returns(
        &mut self,
        task: &dyn Task,
        pairs: &[(Vector, Vector)],
        seed: u64,
        scenarios: Option<u64>,
    ) -> Result<(Vec<f64>, Stats)> {
        let budget = crate::memory::budget();
        match self.kind {
            ModelKind::Stages => {
                let model = task.model().ok_or_else(|| {
                    Error::invalid(format!("gpreps: {} has no task model", task.name()))
                })?;
                let data = self.stages.as_ref().ok_or_else(|| {
                    Error::invalid("gpreps: no real data yet (the first update adds it)")
                })?;
                let fm = ForwardModel::fit_from(data, &self.o.gp, &self.stage_start)?;
                if self.o.warm_start {
                    self.stage_start = fm.refit_start();
                }
                let l = self.o.model_rollouts;
                let preds: Vec<Result<f64>> = pairs
                    .par_iter()
                    .enumerate()
                    .map(|(j, (s, th))| {
                        let _budget = crate::memory::budget_scope(budget);
                        let p = match scenarios {
                            // Every pair meets the same L scenarios.
                            Some(common) => fm.predict_common(model, s, th, l, common)?,
                            None => {
                                // stream(seed, 0, j) drew pair j; its model
                                // rollouts use stream(seed, 1, j).
                                let mut rng = stream(seed, 1, j as u64);
                                fm.predict(model, s, th, l, &mut rng)?
                            }
                        };
                        Ok(p.reward)
                    })
                    .collect();
                let returns: Result<Vec<f64>> = preds.into_iter().collect();
                let mut stats: Stats = Vec::new();
                for (i, spec) in fm.specs().iter().enumerate() {
                    if let Some(gp) = fm.stage_gp(i) {
                        stats.push((format!("{}_points", spec.name), gp.len() as f64));
                        stats.push((format!("{}_log_likelihood", spec.name), gp.log_likelihood()));
                    }
                }
                Ok((returns?, stats))
            }
            ModelKind::Direct => {
                let d = self.direct_inputs.first().map_or(0, |x| x.len());
                let x = rows(&self.direct_inputs, d);
                let y =
                    Matrix::from_column_slice(self.direct_returns.len(), 1, &self.direct_returns);
                let gp = fit_gp(&x, &y, &self.o.gp, self.direct_start.as_deref())
                    .map_err(|e| Error::invalid(format!("gp_direct: the return model: {e}")))?;
                // As for a stage (ForwardModel::refit_start): hyper-parameters
                // fitted with the constant mean while a linear one waits for
                // its 2(d + 1) points are no start for the first fit with it.
                let settled = gp.mean() == self.o.gp.mean.unwrap_or_default();
                self.direct_start =
                    (self.o.warm_start && fits_hyper(&x) && settled).then(|| gp.hyper());
                let xs = Matrix::from_fn(pairs.len(), d, |i, j| {
                    let (s, th) = &pairs[i];
                    if j < s.len() {
                        s[j]
                    } else {
                        th[j - s.len()]
                    }
                });
                let (mean, _) = gp.predict(&xs)?;
                let stats = vec![
                    ("return_points".into(), gp.len() as f64),
                    ("return_log_likelihood".into(), gp.log_likelihood()),
                ];
                Ok((mean.column(0).iter().copied().collect(), stats))
            }
        }
    }
}

impl Learner for Gpreps {
    fn name(&self) -> String {
        match self.kind {
            ModelKind::Stages => format!("GPREPS (ε = {})", self.o.epsilon),
            ModelKind::Direct => format!("GP direct (ε = {})", self.o.epsilon),
        }
    }

    fn episodes_at(&self, iteration: usize, _episodes: usize) -> usize {
        if iteration == 0 {
            self.o.initial_rollouts
        } else {
            self.o.rollouts_per_iteration
        }
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        let who = self.who();
        let p = crate::policy::expect_kind::<LinearGaussian>(policy, who, "linear_gaussian")?;
        let task = cx.task.ok_or_else(|| {
            Error::invalid(format!(
                "{who} learns inside learn(task, ...): it needs the task to draw virtual contexts and to know its model"
            ))
        })?;
        self.add_batch(task, batch)?;
        let seed = cx.rng.next_u64();
        // The scenarios' seed is drawn only when they are used, so that
        // `common_noise: false` reproduces the runs from before the option.
        let scenarios =
            (self.o.common_noise && self.kind == ModelKind::Stages).then(|| cx.rng.next_u64());
        let pairs = self.virtual_pairs(task, p, seed)?;
        let (returns, model_stats) = self.virtual_returns(task, &pairs, seed, scenarios)?;
        let (contexts, params): (Vec<Vector>, Vec<Vector>) = pairs.into_iter().unzip();
        let virtual_samples = Samples::from_rows(&contexts, &params, &returns)?;
        let new = self.reps.update_linear(p, &virtual_samples)?;
        let mut stats = self.reps.stats();
        // REPS's mean_return is the virtual samples' mean predicted return.
        for (k, _) in stats.iter_mut() {
            if k == "mean_return" {
                *k = "virtual_mean_return".into();
            }
        }
        stats.push(("real_rollouts".into(), self.real_rollouts as f64));
        stats.push(("mean_return".into(), batch.samples.mean_return()));
        stats.extend(model_stats);
        self.last = stats;
        Ok(Box::new(new))
    }

    crate::learner_plumbing!("GPREPS");
}
