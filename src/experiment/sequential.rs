//! The learning loop's sequential side: which tasks and policies play
//! decision steps ([`sequential_of`]: per-step or shared step policies on a
//! task whose `Task::as_sequential` is Some), and one iteration's episodes of
//! K steps as a batch with one sample row per step ([`collect`]).

use crate::error::{Error, Result};
use crate::learn::samples::Samples;
use crate::learn::Batch;
use crate::math::Vector;
use crate::policy::per_step::{step_shape, PerStep};
use crate::policy::Policy;
use crate::task::play::{play, Episode};
use crate::task::{Outcome, SequentialTask, Task};
use rayon::prelude::*;

/// The sequential face of `task` when `policy` is a per-step policy (the
/// loop then plays decision steps), after checking that they fit; None for an
/// episodic policy.
pub fn sequential_of<'a>(
    task: &'a dyn Task,
    policy: &dyn Policy,
) -> Result<Option<&'a dyn SequentialTask>> {
    let Some((horizon, step_context_dim, dim)) = step_shape(policy) else {
        return Ok(None);
    };
    let Some(seq) = task.as_sequential() else {
        return Err(Error::invalid(format!(
            "per-step policies play the decision steps of a sequential task, but {} is episodic: use one policy over its θ",
            task.name()
        )));
    };
    if horizon != seq.horizon() {
        return Err(Error::invalid(format!(
            "{} has {} decision steps but the per-step policies have {horizon}",
            task.name(),
            seq.horizon(),
        )));
    }
    if dim != seq.step_param_dim() || step_context_dim != seq.step_context_dim() {
        return Err(Error::invalid(format!(
            "each step of {} takes θ of dimension {} and a context of {}, but the step policies have {dim} and {step_context_dim}",
            task.name(),
            seq.step_param_dim(),
            seq.step_context_dim()
        )));
    }
    Ok(Some(seq))
}

/// One decision step as the loop records it: ([s_k, k], θ_k, r_k,
/// [s_{k+1}, k+1], the step's outcome without paths); the final reward
/// R_{K+1} is added to the last step's reward and recorded as the last
/// outcome's term `final_reward`.
type StepRow = (Vector, Vector, f64, Vector, Outcome);

fn step_rows(ep: Episode) -> Vec<StepRow> {
    let k_last = ep.steps.len().saturating_sub(1);
    ep.steps
        .into_iter()
        .enumerate()
        .map(|(k, st)| {
            let mut out = st.outcome;
            out.paths = Vec::new();
            let mut r = st.reward;
            if k == k_last {
                r += ep.final_reward;
                out.terms.push(("final_reward".into(), ep.final_reward));
            }
            out.reward = r;
            (
                PerStep::context(&st.context, k),
                st.theta,
                r,
                PerStep::context(&st.next_context, k + 1),
                out,
            )
        })
        .collect()
}

/// A sequential iteration's rollouts: `episodes` episodes of K decision steps,
/// one sample row per step (episode-major), with next contexts and steps.
pub(super) fn collect(
    seq: &dyn SequentialTask,
    policy: &dyn Policy,
    seed: u64,
    trial: usize,
    iteration: usize,
    episodes: usize,
) -> Result<Batch> {
    let budget = crate::memory::budget();
    let played: Vec<Result<Vec<StepRow>>> = (0..episodes)
        .into_par_iter()
        .map(|e| {
            let _budget = crate::memory::budget_scope(budget);
            let what = format!("trial {trial}, iteration {iteration}, episode {e}");
            let mut rng = super::runner::episode_rng(seed, trial, iteration, e);
            play(seq, policy, false, &mut rng, &what).map(step_rows)
        })
        .collect();
    let mut ctx = Vec::new();
    let mut th = Vec::new();
    let mut r = Vec::new();
    let mut next = Vec::new();
    let mut steps = Vec::new();
    let mut outcomes = Vec::new();
    for rows in played {
        for (k, (c, t, rk, n, o)) in rows?.into_iter().enumerate() {
            ctx.push(c);
            th.push(t);
            r.push(rk);
            next.push(n);
            steps.push(k);
            outcomes.push(o);
        }
    }
    let cols = ctx.first().map(|c| c.len()).unwrap_or(0);
    let next = crate::math::Matrix::from_fn(next.len(), cols, |i, j| next[i][j]);
    let samples = Samples::from_rows(&ctx, &th, &r)?.with_next(next, steps)?;
    Batch::new(samples, outcomes)
}
