//! One episode of any [`SequentialTask`] played with per-step policies
//! ([`PerStep`], or any policy over [s, k]): the generic play that the learning
//! loop, `evaluate`, the hockey game's `play` and scripts' `play` share.

use super::{Outcome, SequentialTask};
use crate::error::{Error, Result};
use crate::math::Vector;
use crate::policy::per_step::PerStep;
use crate::policy::Policy;
use crate::rng::Rng;

/// One decision step as played.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    /// The step's context s_k.
    pub context: Vector,
    /// θ_k.
    pub theta: Vector,
    /// The step reward r_k.
    pub reward: f64,
    /// The context s_{k+1} it led to.
    pub next_context: Vector,
    /// The step's outcome (terms, notes, paths).
    pub outcome: Outcome,
}

/// One played episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// The K steps in order.
    pub steps: Vec<StepRecord>,
    /// The final reward R_{K+1} of the last state.
    pub final_reward: f64,
}

impl Episode {
    /// The return Σ_k r_k + R_{K+1}.
    pub fn total(&self) -> f64 {
        self.steps.iter().map(|s| s.reward).sum::<f64>() + self.final_reward
    }
}

/// `r` if it is a finite number, else an error naming `what` (the episode or
/// step) and the value: a NaN reward must never reach a learner.
pub fn finite_reward(r: f64, what: &str) -> Result<f64> {
    if r.is_finite() {
        Ok(r)
    } else {
        Err(Error::invalid(format!(
            "{what}: the reward is {r}, expected a finite number"
        )))
    }
}

/// Play one episode: s_1 from the task, then for k = 0..K θ_k from `policy`
/// at [s_k, k] (its mean if `greedy`, a draw otherwise) and the task's step.
/// `what` names the episode in errors (e.g. "trial 0, iteration 3, episode 7").
pub fn play(
    seq: &dyn SequentialTask,
    policy: &dyn Policy,
    greedy: bool,
    rng: &mut Rng,
    what: &str,
) -> Result<Episode> {
    let mut s = seq
        .try_initial_context(rng)
        .map_err(|err| Error::invalid(format!("{what}: {err}")))?;
    let horizon = seq.horizon();
    let mut steps = Vec::with_capacity(horizon);
    for k in 0..horizon {
        let c = PerStep::context(&s, k);
        let theta = if greedy {
            policy.mean(&c)?
        } else {
            policy.sample(&c, rng)?
        };
        let st = seq
            .step(k, &s, &theta, rng)
            .map_err(|err| Error::invalid(format!("{what}, step {k}: {err}")))?;
        finite_reward(st.reward, &format!("{what}, step {k}"))?;
        let next = st.next_context.clone();
        steps.push(StepRecord {
            context: s,
            theta,
            reward: st.reward,
            next_context: st.next_context,
            outcome: st.outcome,
        });
        s = next;
    }
    let fin = seq
        .try_final_reward(&s)
        .map_err(|err| Error::invalid(format!("{what}, final reward: {err}")))?;
    let final_reward = finite_reward(fin, &format!("{what}, final reward"))?;
    Ok(Episode {
        steps,
        final_reward,
    })
}
