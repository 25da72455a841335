//! The sequential hockey game (Daniel et al. 2013): three strikes per episode
//! on the shared [`HockeyRig`]; see the parent module for the rules.

use super::arm::{check_context, check_theta, initial_policy, uniform_box};
use super::{HockeyOptions, HockeyRig, SEQUENTIAL_START};
use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::Vector;
use crate::policy::linear_gaussian::LinearGaussian;
use crate::policy::per_step::PerStep;
use crate::primitives::dmp::DmpParam;
use crate::rng::Rng;
use crate::task::{Outcome, SequentialTask, StepOutcome, Task};
use nalgebra::Vector2;
use std::sync::Arc;

/// One game of the sequential task, as [`HockeySequential::play`] returns it.
#[derive(Clone, Debug, Default)]
pub struct Game {
    /// Contexts s_1 .. s_{K+1} (the target puck's positions).
    pub contexts: Vec<Vector>,
    /// The θ_k used.
    pub thetas: Vec<Vector>,
    /// Step rewards r_k.
    pub rewards: Vec<f64>,
    /// The final (zone) reward.
    pub final_reward: f64,
    /// Each strike's outcome (paths for plotting).
    pub outcomes: Vec<Outcome>,
}

/// Robot hockey, the sequential three-strike game (cheap to clone).
#[derive(Clone, Debug)]
pub struct HockeySequential {
    rig: Arc<HockeyRig>,
}

/// Number of strikes per episode.
pub const STRIKES: usize = 3;

impl HockeySequential {
    /// The game with the given options ([`HockeyOptions::sequential`] are the
    /// game's defaults); the demonstration aims at the centre of the target
    /// puck's start box.
    pub fn new(opts: HockeyOptions) -> Result<Self> {
        let aim = Vector2::new(
            0.5 * (SEQUENTIAL_START[0].0 + SEQUENTIAL_START[0].1),
            0.5 * (SEQUENTIAL_START[1].0 + SEQUENTIAL_START[1].1),
        );
        Ok(HockeySequential {
            rig: Arc::new(HockeyRig::new(opts, aim)?),
        })
    }

    /// The rig (robot, stick, demonstration).
    pub fn rig(&self) -> &HockeyRig {
        &self.rig
    }

    /// One step's θ of the demonstration (its joint goals).
    pub fn demo_step_theta(&self) -> Vector {
        self.rig.demo.params(&[DmpParam::Goal])
    }

    /// The episodic initial policy N(θ_demo ×3, Σ), linear features of the
    /// target puck's start: each strike explores as [`Self::initial_step_policy`].
    pub fn initial_policy(&self, std: &[f64]) -> Result<LinearGaussian> {
        let one = self.initial_step_policy(std)?;
        if std.len() != 1 {
            return initial_policy(self.demo_theta(), std, 2, Features::Linear);
        }
        // The per-strike exploration, once per strike (strikes independent).
        let n = one.dim();
        let mut cov = crate::math::Matrix::zeros(n * STRIKES, n * STRIKES);
        for k in 0..STRIKES {
            cov.view_mut((k * n, k * n), (n, n)).copy_from(one.cov());
        }
        LinearGaussian::from_mean(self.demo_theta(), cov, 2, Features::Linear)
    }

    /// The per-step initial policy N(g_demo, Σ), linear features of the target
    /// puck's position (for `play` and sequential learners); Σ explores every
    /// direction but the one that lifts the blade, as target shooting does.
    pub fn initial_step_policy(&self, std: &[f64]) -> Result<LinearGaussian> {
        self.rig
            .exploration(self.demo_step_theta(), &[DmpParam::Goal], std, 2)
    }

    /// Play one game: at each step draw θ_k ~ π(θ|s_k) and strike (the
    /// generic [`crate::task::play::play`] with the policy copied per strike).
    /// Returns the contexts s_1..s_K, s_{K+1}, the θ_k, the step rewards and
    /// the final reward.
    pub fn play(&self, policy: &LinearGaussian, rng: &mut Rng) -> Result<Game> {
        if policy.dim() != self.step_param_dim() || policy.context_dim() != 2 {
            return Err(Error::invalid(format!(
                "hockey_sequential.play needs a per-step policy over {} joint goals with a 2-D context, got one over {} parameters with a {}-D context",
                self.step_param_dim(),
                policy.dim(),
                policy.context_dim()
            )));
        }
        let per_step = PerStep::repeated(policy, STRIKES)?;
        let ep = crate::task::play::play(self, &per_step, false, rng, "hockey_sequential.play")?;
        let mut game = Game {
            final_reward: ep.final_reward,
            ..Default::default()
        };
        let last = ep.steps.last().map(|s| s.next_context.clone());
        for st in ep.steps {
            game.contexts.push(st.context);
            game.thetas.push(st.theta);
            game.rewards.push(st.reward);
            game.outcomes.push(st.outcome);
        }
        game.contexts.extend(last);
        Ok(game)
    }

    /// The episodic θ of the demonstration (three copies stacked).
    pub fn demo_theta(&self) -> Vector {
        let one = self.demo_step_theta();
        Vector::from_iterator(
            one.len() * STRIKES,
            (0..STRIKES).flat_map(|_| one.iter().copied()),
        )
    }

    fn check_state(&self, s: &Vector) -> Result<()> {
        let half = self.rig.opts.scene.field_half;
        if s.len() != 2 || !s.iter().all(|x| x.is_finite() && x.abs() < half) {
            return Err(Error::invalid(format!(
                "hockey_sequential: a step context is the target puck's position [x, y] on the field (|x|, |y| < {half} m), got {:?}",
                s.as_slice()
            )));
        }
        Ok(())
    }
}

impl SequentialTask for HockeySequential {
    fn horizon(&self) -> usize {
        STRIKES
    }
    fn step_context_dim(&self) -> usize {
        2
    }
    fn step_param_dim(&self) -> usize {
        self.rig.arm.robot.dof()
    }
    fn initial_context(&self, rng: &mut Rng) -> Vector {
        uniform_box(&SEQUENTIAL_START, rng)
    }
    fn step(&self, k: usize, s: &Vector, theta: &Vector, _rng: &mut Rng) -> Result<StepOutcome> {
        if k >= STRIKES {
            return Err(Error::invalid(format!(
                "hockey_sequential: step {k} is past the last strike ({})",
                STRIKES - 1
            )));
        }
        self.check_state(s)?;
        check_theta(theta, self.step_param_dim(), "hockey_sequential step")?;
        let dmp = self.rig.demo.with_params(theta, &[DmpParam::Goal])?;
        let y0 = Vector2::new(s[0], s[1]);
        let strike = self.rig.strike(&dmp, Some(&y0))?;
        let r = &strike.run;
        let min_d = r
            .control
            .iter()
            .zip(&r.target)
            .map(|(x, y)| (x - y).norm())
            .fold(f64::INFINITY, f64::min);
        let y_t = r.target_final().unwrap_or(y0);
        let mut out = Outcome {
            reward: -min_d,
            terms: vec![("min_distance".into(), min_d)],
            ..Default::default()
        };
        self.rig.describe(&strike, "", &mut out);
        Ok(StepOutcome {
            reward: -min_d,
            next_context: Vector::from_vec(vec![y_t.x, y_t.y]),
            outcome: out,
        })
    }
    fn final_reward(&self, s: &Vector) -> f64 {
        if s.len() != 2 {
            return 0.0;
        }
        self.rig.opts.zone_of(&Vector2::new(s[0], s[1])) as f64
    }
}

impl Task for HockeySequential {
    fn name(&self) -> String {
        "hockey_sequential".into()
    }
    fn as_sequential(&self) -> Option<&dyn SequentialTask> {
        Some(self)
    }
    fn context_dim(&self) -> usize {
        2
    }
    fn param_dim(&self) -> usize {
        self.step_param_dim() * STRIKES
    }
    fn param_names(&self) -> Vec<String> {
        let step = self.rig.param_names(&[DmpParam::Goal]);
        (1..=STRIKES)
            .flat_map(|k| step.iter().map(move |n| format!("strike{k}.{n}")))
            .collect()
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        self.initial_context(rng)
    }
    /// The episodic view: θ = the three strikes' goals stacked; R = Σ step
    /// rewards + the final zone reward.
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> Result<Outcome> {
        check_context(s, &SEQUENTIAL_START, &["x", "y"], "hockey_sequential")?;
        check_theta(theta, self.param_dim(), "hockey_sequential")?;
        let n = self.step_param_dim();
        let mut ctx = s.clone();
        let mut out = Outcome::default();
        let mut total = 0.0;
        for k in 0..STRIKES {
            let th = theta.rows(k * n, n).into_owned();
            let st = self.step(k, &ctx, &th, rng)?;
            total += st.reward;
            out.terms.push((format!("step_reward{}", k + 1), st.reward));
            for (name, m) in st.outcome.paths {
                out.paths.push((format!("{name}{}", k + 1), m));
            }
            for (name, v) in st.outcome.notes {
                out.notes.push((format!("{name}{}", k + 1), v));
            }
            ctx = st.next_context;
        }
        let zone = self.final_reward(&ctx);
        out.terms.push(("zone".into(), zone));
        out.notes.push(("zone".into(), format!("{zone}")));
        out.reward = total + zone;
        Ok(out)
    }
}
