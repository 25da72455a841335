//! The learning loop's bindings: `learn`, `evaluate` and the `Run` value
//! (curve, final policies, learner statistics and the per-iteration history
//! of what the rollouts produced). The tasks they take are in
//! `script::tasks` (a script-defined task, a benchmark, or any registered
//! Rust task).

use super::super::core::{err, guard, Opts, RResult, Registrar, ScriptEnv};
use super::super::tasks::{task_arg, with_task};
use super::sequential::policy_for;
use super::{policy_value, stats_map, LearnerValue};
use crate::experiment::history::IterationRecord;
use crate::experiment::runner::{evaluate, learn, LearnOptions, Run};
use crate::sandbox::Access;
use rhai::{Array, Dynamic, Map, NativeCallContext};
use std::sync::Arc;

/// The result of `learn` as a script value.
#[derive(Clone)]
pub struct RunValue(pub Arc<Run>);

fn learn_opts(m: &Map, env: &ScriptEnv) -> RResult<LearnOptions> {
    let o = Opts::new(
        m,
        "learn",
        &[
            "iterations",
            "episodes",
            "trials",
            "seed",
            "checkpoint",
            "eval_episodes",
            "label",
        ],
    )?;
    let d = LearnOptions::default();
    let (iterations, episodes, trials) = (
        o.usize("iterations", d.iterations)?,
        o.usize_opt("episodes")?,
        o.usize("trials", d.trials)?,
    );
    // Each trial keeps its policy and a curve point per iteration, each
    // iteration a batch of episodes (θ, s and the outcome's terms): counts
    // near the integer limit would overflow the buffers' capacity.
    crate::memory::check(
        "learn(trials)",
        &[trials, iterations.saturating_add(1), 8],
        8,
    )?;
    crate::memory::check("learn(episodes)", &[episodes.unwrap_or(0), 64], 8)?;
    Ok(LearnOptions {
        iterations,
        episodes,
        trials,
        seed: env.seed_from(&o, "seed")?,
        eval_episodes: o.usize("eval_episodes", d.eval_episodes)?,
        // A checkpoint is read back and rewritten: it needs a writable folder.
        checkpoint: match o.string_opt("checkpoint")? {
            Some(p) => Some(env.gate("learn", &p, Access::Write)?),
            None => None,
        },
        label: o.string_opt("label")?,
        kinds: env.kinds().policies.clone(),
    })
}

fn do_learn(
    ctx: &NativeCallContext,
    env: &ScriptEnv,
    t: Dynamic,
    p: Dynamic,
    l: Dynamic,
    m: Map,
) -> RResult<RunValue> {
    let task = task_arg(env, &t)?;
    let learner = l.try_cast::<LearnerValue>().ok_or_else(|| {
        err("learn: the third argument must be a learner (reps(), seq_reps(), hireps(), crkr(), rwr(), cmaes())")
    })?;
    let o = learn_opts(&m, env)?;
    let run = with_task(ctx.engine(), env, &task, |tk| -> RResult<Run> {
        let policy = policy_for(env, &p, tk, "learn: the policy")?;
        Ok(learn(tk, policy.as_ref(), learner.0.as_ref(), &o)?)
    })?;
    Ok(RunValue(Arc::new(run)))
}

fn do_evaluate(
    ctx: &NativeCallContext,
    env: &ScriptEnv,
    t: Dynamic,
    p: Dynamic,
    m: Map,
) -> RResult<f64> {
    let task = task_arg(env, &t)?;
    let o = Opts::new(&m, "evaluate", &["episodes", "seed"])?;
    let episodes = o.usize("episodes", 100)?;
    crate::memory::check("evaluate(episodes)", &[episodes, 64], 8)?;
    let seed = env.seed_from(&o, "seed")?;
    with_task(ctx.engine(), env, &task, |tk| -> RResult<f64> {
        let policy = policy_for(env, &p, tk, "evaluate: the policy")?;
        Ok(evaluate(tk, policy.as_ref(), episodes, seed)?)
    })
}

/// An iteration's record as a script map (keys: iteration, interactions,
/// episodes, mean_reward, terms, notes; for a mixture policy also options
/// and option_labels).
fn record_map(h: &IterationRecord) -> Map {
    let mut m = Map::new();
    m.insert("iteration".into(), Dynamic::from_int(h.iteration as i64));
    m.insert(
        "interactions".into(),
        Dynamic::from_int(h.interactions as i64),
    );
    m.insert("episodes".into(), Dynamic::from_int(h.episodes as i64));
    m.insert("mean_reward".into(), Dynamic::from_float(h.mean_reward));
    let terms: Map = h
        .terms
        .iter()
        .map(|(k, v)| (k.as_str().into(), Dynamic::from_float(*v)))
        .collect();
    m.insert("terms".into(), Dynamic::from_map(terms));
    let notes: Map = h
        .notes
        .iter()
        .map(|(k, counts)| {
            let c: Map = counts
                .iter()
                .map(|(v, n)| (v.as_str().into(), Dynamic::from_int(*n as i64)))
                .collect();
            (k.as_str().into(), Dynamic::from_map(c))
        })
        .collect();
    m.insert("notes".into(), Dynamic::from_map(notes));
    if let Some(n) = h.options {
        m.insert("options".into(), Dynamic::from_int(n as i64));
        let labels: Map = h
            .option_labels
            .iter()
            .map(|(v, n)| (v.as_str().into(), Dynamic::from_int(*n as i64)))
            .collect();
        m.insert("option_labels".into(), Dynamic::from_map(labels));
    }
    m
}

/// Register `learn`, `evaluate` and the `Run` value's properties.
pub(super) fn register(r: &mut Registrar) {
    r.ty::<RunValue>("Run");
    let env = r.env();
    r.func(
        "learn",
        "learn(task, policy, learner, #{ iterations, episodes, trials, seed, checkpoint, eval_episodes, label }) -> Run",
        "run the learning loop (trials and episodes in parallel, bit-identical at any thread count); resumes from checkpoint; on a sequential task with per-step policies ([p1, ..], a PerStep, or one step policy copied) an episode is K decision steps and the curve's x counts episodes",
        move |ctx: NativeCallContext, t: Dynamic, p: Dynamic, l: Dynamic, m: Map| -> RResult<RunValue> {
            guard(|| do_learn(&ctx, &env, t, p, l, m))
        },
    );
    let env = r.env();
    r.func(
        "learn",
        "learn(task, policy, learner) -> Run",
        "learn with default options (50 iterations, 1 trial)",
        move |ctx: NativeCallContext, t: Dynamic, p: Dynamic, l: Dynamic| -> RResult<RunValue> {
            guard(|| do_learn(&ctx, &env, t, p, l, Map::new()))
        },
    );
    let env = r.env();
    r.func(
        "evaluate",
        "evaluate(task, policy, #{ episodes, seed }) -> float",
        "the mean return of the policy's mean action over episodes contexts (no exploration; 100 by default)",
        move |ctx: NativeCallContext, t: Dynamic, p: Dynamic, m: Map| -> RResult<f64> {
            guard(|| do_evaluate(&ctx, &env, t, p, m))
        },
    );
    let env = r.env();
    r.func(
        "evaluate",
        "evaluate(task, policy) -> float",
        "evaluate with 100 episodes",
        move |ctx: NativeCallContext, t: Dynamic, p: Dynamic| -> RResult<f64> {
            guard(|| do_evaluate(&ctx, &env, t, p, Map::new()))
        },
    );
    r.engine
        .register_get("curve", |r: &mut RunValue| r.0.curve.clone());
    let env = r.env();
    r.engine
        .register_get("policy", move |r: &mut RunValue| -> RResult<Dynamic> {
            policy_value(&env, r.0.policy())
        });
    let env = r.env();
    r.engine
        .register_get("policies", move |r: &mut RunValue| -> RResult<Array> {
            r.0.policies
                .iter()
                .map(|p| policy_value(&env, p.as_ref()))
                .collect()
        });
    r.engine
        .register_get("history", |r: &mut RunValue| -> Array {
            r.0.merged_history()
                .iter()
                .map(|h| Dynamic::from_map(record_map(h)))
                .collect()
        });
    r.engine
        .register_get("trial_history", |r: &mut RunValue| -> Array {
            r.0.history
                .iter()
                .map(|t| {
                    Dynamic::from_array(
                        t.iter().map(|h| Dynamic::from_map(record_map(h))).collect(),
                    )
                })
                .collect()
        });
    r.doc(
        "history",
        "run.history -> array of maps",
        "per iteration, what the rollouts produced, merged over trials: #{ iteration, interactions, episodes, mean_reward, terms: #{ name: mean }, notes: #{ key: #{ value: count } } }; for a mixture policy also options (alive after the update, summed over trials) and option_labels: #{ label: count } (the task's solution of each option's mean)",
    );
    r.doc(
        "trial_history",
        "run.trial_history -> array",
        "per trial, per iteration, the same records as run.history",
    );
    r.engine.register_get("stats", |r: &mut RunValue| -> Array {
        r.0.mean_stats()
            .iter()
            .map(|s| Dynamic::from_map(stats_map(s)))
            .collect()
    });
    r.engine
        .register_get("trial_stats", |r: &mut RunValue| -> Array {
            r.0.stats
                .iter()
                .map(|t| {
                    Dynamic::from_array(t.iter().map(|s| Dynamic::from_map(stats_map(s))).collect())
                })
                .collect()
        });
    r.engine
        .register_get("episodes", |r: &mut RunValue| r.0.episodes as i64);
    r.doc(
        "episodes",
        "run.episodes -> int",
        "the episodes per iteration the run used",
    );
    r.doc(
        "curve",
        "run.curve -> Curve",
        "mean ± std over trials of the mean action's return vs real interactions",
    );
    r.doc(
        "policy",
        "run.policy -> policy",
        "the final policy of the first trial",
    );
    r.doc(
        "policies",
        "run.policies -> array",
        "the final policy of every trial",
    );
    r.doc(
        "stats",
        "run.stats -> array of maps",
        "per iteration, the learner's statistics averaged over trials",
    );
    r.doc(
        "trial_stats",
        "run.trial_stats -> array",
        "per trial, per iteration, the learner's statistics",
    );
    r.display(
        "r",
        "how a RunValue prints",
        |r: &mut RunValue| {
            let last = r.0.curve.mean.last().copied().unwrap_or(f64::NAN);
            format!(
                "Run(\"{}\", {} trials, {} points, final return {last:.4})",
                r.0.curve.label,
                r.0.policies.len(),
                r.0.curve.len()
            )
        },
        |r: &mut RunValue| format!("Run(\"{}\")", r.0.curve.label),
    );
}
