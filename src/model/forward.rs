//! Forward models of a task's learnable stages (algorithms.md §6): one
//! multi-output GP per stage that the task's [`TaskModel`] names, fitted from
//! the [`StageRecord`]s of real rollouts, and composed with the task's known
//! parts (geometry, the reward) by [`TaskModel::predict_outcome`], so that the
//! outcome of (s, θ) is predicted, with its spread, without the simulator.
//!
//! A predicted rollout draws every stage's output from the GP's predictive
//! distribution N(μ(x), σ²_f(x) + σ²_e) — the paper's trajectory sampling
//! through the chain; L such rollouts are averaged for one virtual sample.
//! σ²_e is the fitted noise above the floor that keeps the GP well
//! conditioned (1e-2 of each target's std, the paper's "a little noise"):
//! that floor is a numerical device, not noise of the system. A simulated
//! stage is deterministic, and its fit sits at the floor; drawing the floor
//! at every step would make a predicted slide a random walk. On hockey the
//! slide's speed output has a floor of 5 mm/s per 0.1 s step; drawing it
//! spread the predicted reward of a learned policy's strikes by 1.8–8.5 cm
//! (0.7–2.3 cm without it) — as much as the precision the learner aims at.

use super::gp::{Gp, GpOptions, Hyper, Mean};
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

/// A GP fitted to (x, y) by marginal likelihood — or, with fewer points than
/// the d + 2 hyper-parameters (d length-scales, σ_f, σ_n) of each output,
/// from the data's own scales. The marginal likelihood cannot identify more
/// hyper-parameters than it has points (a stage few rollouts pass, such as
/// hockey's puck contact early on, or GP direct's [s, θ] after the first
/// rollouts): fitted anyway, it finds length-scales far below the points'
/// spacing, at which every point is its own island and the model predicts
/// the mean everywhere else (hockey's contact stage, 3 points of 3 inputs:
/// 3 mm across a 16 cm range). Such a model uses [`scale_hyper`] until it has
/// more data.
///
/// `start`: the hyper-parameters of an earlier fit by marginal likelihood
/// to refit from ([`Gp::fit_from`]); `None` fits from scratch.
pub fn fit_gp(x: &Matrix, y: &Matrix, opts: &GpOptions, start: Option<&[Hyper]>) -> Result<Gp> {
    if !fits_hyper(x) {
        Gp::with_hyper(x, y, &scale_hyper(x, y, opts.noise_floor), opts)
    } else if let Some(h) = start {
        Gp::fit_from(x, y, opts, h)
    } else {
        Gp::fit(x, y, opts)
    }
}

/// The GP options of one stage: `opts` with the prior mean the stage
/// declares ([`StageSpec::linear`]), unless `opts` sets one for every stage.
pub fn stage_options(spec: &StageSpec, opts: &GpOptions) -> GpOptions {
    let declared = if spec.linear {
        Mean::Linear
    } else {
        Mean::Constant
    };
    GpOptions {
        mean: Some(opts.mean.unwrap_or(declared)),
        ..opts.clone()
    }
}

/// True when [`fit_gp`] fits the hyper-parameters of inputs `x` by marginal
/// likelihood (at least d + 2 points) rather than from the data's scales.
pub fn fits_hyper(x: &Matrix) -> bool {
    x.nrows() >= x.ncols() + 2
}

/// Hyper-parameters from the data's own scales, for a stage with too few
/// points to fit them: every length-scale the spread (std) of its input —
/// a point's influence reaches about as far as the data extends — σ_f the
/// std of each output and σ_n the noise floor's fraction of it. A dimension
/// without spread (or a single point) gets 1 in its units.
pub fn scale_hyper(x: &Matrix, y: &Matrix, noise_floor: f64) -> Vec<Hyper> {
    let std = |c: nalgebra::DVectorView<f64>| -> f64 {
        let n = c.len() as f64;
        let m = c.sum() / n;
        let v = c.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n;
        if v.sqrt() > 1e-12 * (1.0 + m.abs()) {
            v.sqrt()
        } else {
            1.0
        }
    };
    let lengthscales = Vector::from_fn(x.ncols(), |j, _| std(x.column(j)));
    (0..y.ncols())
        .map(|o| {
            let sf = std(y.column(o));
            Hyper {
                lengthscales: lengthscales.clone(),
                signal_std: sf,
                noise_std: (noise_floor * sf).max(1e-6 * sf),
            }
        })
        .collect()
}

/// One GP per learnable stage, fitted from a [`StageDataset`].
#[derive(Clone, Debug)]
pub struct ForwardModel {
    specs: Vec<StageSpec>,
    gps: Vec<Option<Gp>>,
    /// Per stage, whether its hyper-parameters maximise the marginal
    /// likelihood (rather than coming from the data's scales) with the
    /// prior mean the stage asks for.
    fitted: Vec<bool>,
    /// Per stage, [`Gp::excess_noise_variance`] of its GP (zeros without
    /// one), kept with the fit: every draw of a predicted rollout adds it.
    excess_noise: Vec<Vector>,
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
        Self::fit_from(data, opts, &[])
    }

    /// [`ForwardModel::fit`], with every stage that has an entry in `start`
    /// (as [`ForwardModel::refit_start`] gives them) refitted from those
    /// hyper-parameters ([`Gp::fit_from`]) instead of from scratch.
    pub fn fit_from(
        data: &StageDataset,
        opts: &GpOptions,
        start: &[Option<Vec<Hyper>>],
    ) -> Result<Self> {
        let mut gps = Vec::with_capacity(data.specs.len());
        let mut fitted = Vec::with_capacity(data.specs.len());
        for (i, (spec, d)) in data.specs.iter().zip(&data.data).enumerate() {
            if d.inputs.is_empty() {
                gps.push(None);
                fitted.push(false);
                continue;
            }
            let x = rows(&d.inputs, spec.inputs.len());
            let y = rows(&d.outputs, spec.outputs.len());
            let from = start.get(i).and_then(|h| h.as_deref());
            let opts = stage_options(spec, opts);
            let gp = fit_gp(&x, &y, &opts, from)
                .map_err(|e| Error::invalid(format!("the model of stage `{}`: {e}", spec.name)))?;
            // A stage that asks for a linear mean but has too few points
            // for one was fitted with the constant mean; its σ_f describes
            // the whole output, not the residual, so the first fit with the
            // line starts from scratch rather than from there.
            let settled = opts.mean.unwrap_or_default() == gp.mean();
            fitted.push(fits_hyper(&x) && settled);
            gps.push(Some(gp));
        }
        let excess_noise = gps
            .iter()
            .zip(&data.specs)
            .map(|(g, spec)| match g {
                Some(g) => g.excess_noise_variance(),
                None => Vector::zeros(spec.outputs.len()),
            })
            .collect();
        Ok(ForwardModel {
            specs: data.specs.clone(),
            gps,
            fitted,
            excess_noise,
        })
    }

    /// Per stage, the hyper-parameters a refit with more data starts from:
    /// those of every stage fitted by marginal likelihood, `None` for the
    /// others (no data yet, or too few points, whose scales say nothing
    /// about the optimum, or too few for the linear mean it asks for).
    pub fn refit_start(&self) -> Vec<Option<Vec<Hyper>>> {
        self.gps
            .iter()
            .zip(&self.fitted)
            .map(|(g, &f)| g.as_ref().filter(|_| f).map(Gp::hyper))
            .collect()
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
    /// distribution N(μ, σ²_f + σ²_e), every output independently (σ²_e:
    /// [`Gp::excess_noise_variance`], see the module documentation).
    pub fn sample_stage(&self, i: usize, input: &Vector, rng: &mut Rng) -> Result<Vector> {
        let (mut draw, var) = self.predict_stage(i, input)?;
        let noise = &self.excess_noise[i];
        for j in 0..draw.len() {
            let z: f64 = StandardNormal.sample(rng);
            draw[j] += (var[j] + noise[j]).max(0.0).sqrt() * z;
        }
        Ok(draw)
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
        gp.predict_point(input.as_slice())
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

    /// The mean and spread of the reward over `samples` ≥ 1 sampled rollouts,
    /// every draw taken from `rng` in turn.
    pub fn predict(
        &self,
        model: &dyn TaskModel,
        s: &Vector,
        theta: &Vector,
        samples: usize,
        rng: &mut Rng,
    ) -> Result<Prediction> {
        summarise((0..samples).map(|_| self.sample_outcome(model, s, theta, rng)))
    }

    /// One rollout of `model` from (s, θ) whose draws are common random
    /// numbers: stage i's k-th call in rollout `index` is drawn with the k-th
    /// block of standard normals of the stream `rng::stream(seed, index, i)`,
    /// whatever s and θ are. Two (s, θ) scored with the same seed and index
    /// then meet the same noise at every step both pass, so the difference of
    /// their rewards is the model's difference and not the sampling noise —
    /// PEGASUS's fixed scenarios (Ng & Jordan 2000) for a GP model.
    pub fn sample_outcome_common(
        &self,
        model: &dyn TaskModel,
        s: &Vector,
        theta: &Vector,
        seed: u64,
        index: usize,
    ) -> Result<Outcome> {
        // One stream per stage: a stage's output size is fixed, so its k-th
        // call always reads the same normals, and a rollout that passes one
        // stage more often than another (a longer slide) does not shift the
        // other stages' draws.
        let mut rngs: Vec<Rng> = (0..self.specs.len())
            .map(|i| crate::rng::stream(seed, index as u64, i as u64))
            .collect();
        let mut draw = |i: usize, x: &Vector| match rngs.get_mut(i) {
            Some(rng) => self.sample_stage(i, x, rng),
            None => Err(Error::invalid(format!("the task model has no stage {i}"))),
        };
        model.predict_outcome(s, theta, &mut draw)
    }

    /// [`Self::predict`] with common random numbers: rollout l is
    /// [`Self::sample_outcome_common`] with index l, so every (s, θ) scored
    /// with one `seed` is averaged over the same L noise scenarios.
    pub fn predict_common(
        &self,
        model: &dyn TaskModel,
        s: &Vector,
        theta: &Vector,
        samples: usize,
        seed: u64,
    ) -> Result<Prediction> {
        summarise((0..samples).map(|l| self.sample_outcome_common(model, s, theta, seed, l)))
    }
}

/// The mean and spread of the rewards of sampled rollouts, and each term's mean.
fn summarise(outcomes: impl Iterator<Item = Result<Outcome>>) -> Result<Prediction> {
    let mut rewards = Vec::new();
    let mut terms: Vec<(String, f64)> = Vec::new();
    for o in outcomes {
        let o = o?;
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
    if rewards.is_empty() {
        return Err(Error::invalid(
            "a model prediction needs at least one sampled rollout",
        ));
    }
    let n = rewards.len() as f64;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::from_seed;
    use crate::task::benchmarks::Benchmark;
    use crate::task::Task;

    /// A stage asked for a linear mean gets it from 2(d + 1) points; between
    /// d + 2 and that it is fitted by marginal likelihood with the constant
    /// mean, and a refit does not start from those hyper-parameters.
    #[test]
    fn a_stage_gets_its_line_once_it_has_the_points_and_refits_from_scratch_then() {
        let t = Benchmark::contextual_plant(1, 2, 2, 0.0).unwrap();
        let model = t.model().unwrap();
        let opts = GpOptions {
            mean: Some(Mean::Linear),
            ..GpOptions::default()
        };
        let mut rng = from_seed(3);
        let mut data = StageDataset::for_model(model);
        let s = Vector::from_vec(vec![0.1]);
        let mut seen = Vec::new();
        for i in 0..6 {
            let th = Vector::from_vec(vec![0.3 * i as f64 - 0.7, 0.5 - 0.2 * (i * i % 5) as f64]);
            data.add_rollout(&t.rollout(&s, &th, &mut rng).unwrap().stages)
                .unwrap();
            let fm = ForwardModel::fit(&data, &opts).unwrap();
            let gp = fm.stage_gp(0).unwrap();
            seen.push((gp.mean(), fm.refit_start()[0].is_some()));
        }
        use Mean::{Constant, Linear};
        assert_eq!(
            seen,
            vec![
                (Constant, false),
                (Constant, false),
                (Constant, false),
                (Constant, false),
                (Constant, false),
                (Linear, true),
            ]
        );
    }

    /// Fewer passes than input dimensions: the stage still gets a model (the
    /// data's own scales), which reproduces its one point to within the
    /// noise floor's share; a stage without data, an unknown stage and a
    /// record of the wrong size are clear errors.
    #[test]
    fn a_stage_with_few_points_gets_a_model_and_bad_records_are_refused() {
        let t = Benchmark::contextual_plant(1, 4, 2, 0.0).unwrap();
        let model = t.model().unwrap();
        let mut rng = from_seed(1);
        let s = Vector::from_vec(vec![0.2]);
        let th = Vector::from_vec(vec![0.3, -0.2, 0.5, 0.1]);
        let mut data = StageDataset::for_model(model);
        let empty = ForwardModel::fit(&data, &GpOptions::default()).unwrap();
        let e = empty.predict_stage(0, &th).unwrap_err().to_string();
        assert!(
            e.contains("no real rollout has passed stage `plant`"),
            "{e}"
        );
        let out = t.rollout(&s, &th, &mut rng).unwrap();
        data.add_rollout(&out.stages).unwrap();
        let th2 = Vector::from_vec(vec![-0.4, 0.6, 0.0, 0.2]);
        data.add_rollout(&t.rollout(&s, &th2, &mut rng).unwrap().stages)
            .unwrap();
        assert_eq!(data.counts(), vec![2]);
        let fm = ForwardModel::fit(&data, &GpOptions::default()).unwrap();
        let (mean, _) = fm.predict_stage(0, &th).unwrap();
        let y = &out.stages[0].output;
        // σ_n = 1e-2 σ_f: the posterior mean at a data point is within a few
        // per cent of the output's spread of the measured value.
        let spread = (y - t.plant(&th2).unwrap()).amax();
        assert!((&mean - y).amax() < 0.03 * spread, "{mean} vs {y}");
        let bad = vec![StageRecord {
            stage: "launch".into(),
            input: th.clone(),
            output: th.clone(),
        }];
        assert!(data
            .add_rollout(&bad)
            .unwrap_err()
            .to_string()
            .contains("does not name"));
        let short = vec![StageRecord {
            stage: "plant".into(),
            input: th.clone(),
            output: Vector::zeros(2),
        }];
        assert!(data.add_rollout(&short).is_err());
        assert!(fm.predict_stage(0, &Vector::zeros(3)).is_err());
    }

    /// Common random numbers: with one seed and rollout index, two θ draw
    /// their stage output with the same standard normals, z = (y − μ)/σ
    /// equal to round-off; another index draws other normals. Over 400
    /// scenarios, the difference of two nearby θ's rewards then varies far
    /// less than with independent draws (the draws' spread is the GP's
    /// posterior variance between 30 points of a deterministic plant).
    #[test]
    fn common_scenarios_give_two_parameters_the_same_normals() {
        let t = Benchmark::contextual_plant(1, 3, 2, 0.0).unwrap();
        let model = t.model().unwrap();
        let mut rng = from_seed(3);
        let s = Vector::from_vec(vec![0.1]);
        let mut data = StageDataset::for_model(model);
        for _ in 0..30 {
            let th = Vector::from_fn(3, |_, _| rand::Rng::random_range(&mut rng, -1.0..1.0));
            data.add_rollout(&t.rollout(&s, &th, &mut rng).unwrap().stages)
                .unwrap();
        }
        let fm = ForwardModel::fit(&data, &GpOptions::default()).unwrap();
        let normals = |th: &Vector, seed: u64, index: usize| -> Vector {
            let o = fm
                .sample_outcome_common(model, &s, th, seed, index)
                .unwrap();
            let (mean, var) = fm.predict_stage(0, th).unwrap();
            let noise = fm.stage_gp(0).unwrap().excess_noise_variance();
            let y = &o.stages[0].output;
            Vector::from_fn(3, |j, _| (y[j] - mean[j]) / (var[j] + noise[j]).sqrt())
        };
        let a = Vector::from_vec(vec![0.2, -0.3, 0.4]);
        let b = Vector::from_vec(vec![0.25, -0.25, 0.35]);
        let (za, zb) = (normals(&a, 9, 4), normals(&b, 9, 4));
        assert!((&za - &zb).amax() < 1e-9, "{za} vs {zb}");
        assert!((&za - normals(&a, 9, 5)).amax() > 0.1);
        let spread = |common: bool| -> f64 {
            let d: Vec<f64> = (0..400u64)
                .map(|k| {
                    let (ra, rb) = if common {
                        (
                            fm.predict_common(model, &s, &a, 1, k).unwrap().reward,
                            fm.predict_common(model, &s, &b, 1, k).unwrap().reward,
                        )
                    } else {
                        (
                            fm.predict(model, &s, &a, 1, &mut from_seed(2 * k))
                                .unwrap()
                                .reward,
                            fm.predict(model, &s, &b, 1, &mut from_seed(2 * k + 1))
                                .unwrap()
                                .reward,
                        )
                    };
                    ra - rb
                })
                .collect();
            let m = d.iter().sum::<f64>() / d.len() as f64;
            d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (d.len() - 1) as f64
        };
        let (common, independent) = (spread(true), spread(false));
        // Measured: 3.6e-5 against 1.7e-3, a ratio of 0.022.
        assert!(common < 0.05 * independent, "{common} vs {independent}");
    }
}
