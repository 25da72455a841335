//! Tasks as script values and the learning loop's bindings: script-defined
//! tasks, the built-in benchmarks, `learn`, `evaluate` and the `Run` value.
//!
//! Script-defined tasks hold Rhai closures. `learn`/`evaluate` wrap them into a
//! [`ScriptTask`] that borrows the calling engine and the running AST for the
//! duration of the call and implements [`Task`], so the learning loop calls the
//! closures from rayon threads. Context and reward closures run with the
//! episode's own stream standing in for the runtime generator on their thread
//! (`core::with_thread_rng`), so `rand()`/`randn()` inside them are
//! reproducible at any thread count.
//!
//! Tasks of other modules (robot hockey, tetherball, a host program's) become
//! usable by `learn` through `Registrar::task_type`, which records them in the
//! runtime's own kinds (`script::kinds`).

use super::super::core::{
    err, guard, type_name, vector, with_thread_rng, Opts, RResult, Registrar, ScriptEnv,
};
use super::{policy_arg, policy_value, stats_map, LearnerValue};
use crate::experiment::history::IterationRecord;
use crate::experiment::runner::{evaluate, learn, LearnOptions, Run};
use crate::math::Vector;
use crate::rng::Rng;
use crate::task::benchmarks::Benchmark;
use crate::task::{Outcome, Task};
use rand::RngCore;
use rhai::{Array, Dynamic, Engine, FnPtr, Map, NativeCallContext, AST};
use std::sync::Arc;

// ---------------------------------------------------------------- tasks ----

/// A task as a script value: built in (any Rust [`Task`]) or defined by closures.
#[derive(Clone)]
pub enum TaskValue {
    /// A Rust task.
    Native(Arc<dyn Task>),
    /// A built-in benchmark (knows its optimum).
    Bench(Arc<Benchmark>),
    /// A task defined in the script with `task(#{ ... })`.
    Script(ScriptTaskSpec),
}

/// The parts of a script-defined task.
#[derive(Clone)]
pub struct ScriptTaskSpec {
    name: String,
    context_dim: usize,
    param_dim: usize,
    context: Option<FnPtr>,
    reward: FnPtr,
}

/// A script-defined task bound to an engine and AST for one `learn`/`evaluate` call.
pub struct ScriptTask<'e> {
    engine: &'e Engine,
    ast: Arc<AST>,
    spec: ScriptTaskSpec,
}

impl<'e> ScriptTask<'e> {
    fn call_context(&self, f: &FnPtr, seed: u64) -> Result<Vector, String> {
        // rand()/randn() inside the closure draw from this episode's stream.
        let out = with_thread_rng(crate::rng::from_seed(seed), || {
            f.call::<Dynamic>(self.engine, &self.ast, ())
        });
        let d = out.map_err(|e| format!("the context closure failed: {e}"))?;
        let v = vector(&d, "the context closure's result").map_err(|e| e.to_string())?;
        if v.len() != self.spec.context_dim {
            return Err(format!(
                "the context closure returned {} values, expected context_dim = {}",
                v.len(),
                self.spec.context_dim
            ));
        }
        Ok(v)
    }
}

impl Task for ScriptTask<'_> {
    fn name(&self) -> String {
        self.spec.name.clone()
    }
    fn context_dim(&self) -> usize {
        self.spec.context_dim
    }
    fn param_dim(&self) -> usize {
        self.spec.param_dim
    }
    fn try_sample_context(&self, rng: &mut Rng) -> crate::Result<Vector> {
        let seed = rng.next_u64();
        match &self.spec.context {
            None => Ok(Vector::zeros(self.spec.context_dim)),
            Some(f) => self.call_context(f, seed).map_err(crate::Error::invalid),
        }
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        // Infallible face of `try_sample_context`: NaNs mark a failed closure.
        self.try_sample_context(rng)
            .unwrap_or_else(|_| Vector::from_element(self.spec.context_dim, f64::NAN))
    }
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> crate::Result<Outcome> {
        if s.len() != self.spec.context_dim || s.iter().any(|x| !x.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "the context must be {} finite numbers, got {:?}",
                self.spec.context_dim,
                s.as_slice()
            )));
        }
        if theta.len() != self.spec.param_dim {
            return Err(crate::Error::invalid(format!(
                "θ has dimension {}, the task expects param_dim = {}",
                theta.len(),
                self.spec.param_dim
            )));
        }
        // A noisy reward may use rand()/randn(): they draw from the episode's
        // own stream, so the run stays reproducible at any thread count.
        let episode_rng = crate::rng::from_seed(rng.next_u64());
        let d = with_thread_rng(episode_rng, || {
            self.spec
                .reward
                .call::<Dynamic>(self.engine, &self.ast, (s.clone(), theta.clone()))
        })
        .map_err(|e| crate::Error::invalid(format!("the reward closure failed: {e}")))?;
        outcome_of(d)
    }
}

/// The outcome a reward closure returned: a number (the reward), or a map
/// `#{ reward, terms: #{ name: number }, notes: #{ name: string } }` whose
/// terms and notes the learning loop keeps in `run.history`.
fn outcome_of(d: Dynamic) -> crate::Result<Outcome> {
    // `key`: where in a returned map the number was (None: the result itself).
    let number = |d: &Dynamic, key: Option<&str>| -> crate::Result<f64> {
        let at = key.map(|k| format!(" for `{k}`")).unwrap_or_default();
        let r = if let Some(x) = d.clone().try_cast::<f64>() {
            x
        } else if let Some(i) = d.clone().try_cast::<i64>() {
            i as f64
        } else {
            return Err(crate::Error::invalid(format!(
                "the reward closure returned a {} ({d}){at}, expected a number",
                type_name(d)
            )));
        };
        if r.is_finite() {
            Ok(r)
        } else {
            Err(crate::Error::invalid(format!(
                "the reward closure returned {r}{at}, expected a finite number"
            )))
        }
    };
    let Some(m) = d.clone().try_cast::<Map>() else {
        return Ok(Outcome::from_reward(number(&d, None)?));
    };
    for k in m.keys() {
        if !["reward", "terms", "notes"].contains(&k.as_str()) {
            return Err(crate::Error::invalid(format!(
                "the reward closure's map has the unknown key `{k}`; it may have reward, terms, notes"
            )));
        }
    }
    let reward = m.get("reward").ok_or_else(|| {
        crate::Error::invalid("the reward closure returned a map without `reward`")
    })?;
    let mut out = Outcome::from_reward(number(reward, Some("reward"))?);
    let sub = |key: &str| -> crate::Result<Option<Map>> {
        match m.get(key) {
            None => Ok(None),
            Some(v) => v.clone().try_cast::<Map>().map(Some).ok_or_else(|| {
                crate::Error::invalid(format!(
                    "the reward closure's `{key}` must be a map, got {}",
                    type_name(v)
                ))
            }),
        }
    };
    if let Some(terms) = sub("terms")? {
        for (k, v) in terms {
            let x = number(&v, Some(&format!("terms.{k}")))?;
            out.terms.push((k.to_string(), x));
        }
    }
    if let Some(notes) = sub("notes")? {
        for (k, v) in notes {
            out.notes.push((k.to_string(), v.to_string()));
        }
    }
    Ok(out)
}

fn task_arg(env: &ScriptEnv, d: &Dynamic) -> RResult<TaskValue> {
    if let Some(t) = d.clone().try_cast::<TaskValue>() {
        return Ok(t);
    }
    let kinds = env.kinds();
    if let Some(t) = kinds.task(d) {
        return Ok(TaskValue::Native(t));
    }
    Err(err(format!(
        "expected a task (task(#{{...}}), contextual_quadratic(), sphere(), {}), got {}",
        kinds.task_types().join(", "),
        type_name(d)
    )))
}

/// Run `f` with the task as a `&dyn Task` (a script task borrows `engine`).
fn with_task<R>(
    engine: &Engine,
    env: &ScriptEnv,
    t: &TaskValue,
    f: impl FnOnce(&dyn Task) -> R,
) -> R {
    match t {
        TaskValue::Native(n) => f(n.as_ref()),
        TaskValue::Bench(b) => f(b.as_ref()),
        TaskValue::Script(spec) => {
            let st = ScriptTask {
                engine,
                ast: env.current_ast(),
                spec: spec.clone(),
            };
            f(&st)
        }
    }
}

fn script_task(m: &Map) -> RResult<TaskValue> {
    let o = Opts::new(
        m,
        "task",
        &["name", "context_dim", "param_dim", "context", "reward"],
    )?;
    let context_dim = o.usize("context_dim", 0)?;
    let param_dim = o
        .usize_opt("param_dim")?
        .ok_or_else(|| err("task: option `param_dim` (the dimension of θ) is required"))?;
    if param_dim == 0 {
        return Err(err("task: param_dim must be at least 1"));
    }
    let fnptr = |key: &str| -> RResult<Option<FnPtr>> {
        match o.get(key) {
            None => Ok(None),
            Some(d) => d.clone().try_cast::<FnPtr>().map(Some).ok_or_else(|| {
                err(format!(
                    "task: option `{key}` must be a closure, got {}",
                    type_name(d)
                ))
            }),
        }
    };
    let reward = fnptr("reward")?
        .ok_or_else(|| err("task: option `reward` (a closure |s, theta| ...) is required"))?;
    let context = fnptr("context")?;
    if context.is_none() && context_dim > 0 {
        return Err(err(format!(
            "task: context_dim is {context_dim} but no `context` closure (|| [...]) draws the contexts"
        )));
    }
    Ok(TaskValue::Script(ScriptTaskSpec {
        name: o.string_opt("name")?.unwrap_or_else(|| "task".into()),
        context_dim,
        param_dim,
        context,
        reward,
    }))
}

fn benchmark(m: &Map, func: &str, env: &ScriptEnv) -> RResult<TaskValue> {
    let sphere = func == "sphere";
    let keys: &[&str] = if sphere {
        &["dim", "param_dim", "seed", "noise"]
    } else {
        &["context_dim", "param_dim", "seed", "noise"]
    };
    let o = Opts::new(m, func, keys)?;
    let seed = env.seed_from(&o, "seed")?;
    let noise = o.f64("noise", 0.0)?;
    let t = if sphere {
        let n = match o.usize_opt("dim")? {
            Some(n) => n,
            None => o.usize("param_dim", 20)?,
        };
        Benchmark::sphere(n, seed, noise)?
    } else {
        let d = o.usize("context_dim", 3)?;
        let n = o.usize("param_dim", 10)?;
        if func == "contextual_quadratic" {
            Benchmark::contextual_quadratic(d, n, seed, noise)?
        } else {
            Benchmark::contextual_nonlinear(d, n, seed, noise)?
        }
    };
    Ok(TaskValue::Bench(Arc::new(t)))
}

// ------------------------------------------------------------------ runs ----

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
    Ok(LearnOptions {
        iterations: o.usize("iterations", d.iterations)?,
        episodes: o.usize_opt("episodes")?,
        trials: o.usize("trials", d.trials)?,
        seed: env.seed_from(&o, "seed")?,
        eval_episodes: o.usize("eval_episodes", d.eval_episodes)?,
        checkpoint: o.string_opt("checkpoint")?.map(Into::into),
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
    let policy = policy_arg(env, &p, "learn: the policy")?;
    let learner = l.try_cast::<LearnerValue>().ok_or_else(|| {
        err("learn: the third argument must be a learner (reps(), crkr(), rwr(), cmaes())")
    })?;
    let o = learn_opts(&m, env)?;
    let run = with_task(ctx.engine(), env, &task, |tk| {
        learn(tk, policy.as_ref(), learner.0.as_ref(), &o)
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
    let policy = policy_arg(env, &p, "evaluate: the policy")?;
    let o = Opts::new(&m, "evaluate", &["episodes", "seed"])?;
    let episodes = o.usize("episodes", 100)?;
    let seed = env.seed_from(&o, "seed")?;
    Ok(with_task(ctx.engine(), env, &task, |tk| {
        evaluate(tk, policy.as_ref(), episodes, seed)
    })?)
}

/// Register this domain's functions.
pub(super) fn register_tasks(r: &mut Registrar) {
    r.ty::<TaskValue>("Task");
    r.func(
        "task",
        "task(#{ name, context_dim, param_dim, context: || [...], reward: |s, theta| ... }) -> Task",
        "a task defined by closures; the context closure may use rand()/randn() (reproducible per episode)",
        |m: Map| -> RResult<TaskValue> { guard(|| script_task(&m)) },
    );
    for (name, help) in [
        ("contextual_quadratic", "benchmark: s ~ U[−1,1]^d, R = −(θ − b − Ms)ᵀH(θ − b − Ms), optimum 0 (defaults d = 3, n = 10)"),
        ("contextual_nonlinear", "benchmark with a non-linear optimum θ*(s) and a quartic reward, optimum 0"),
    ] {
        let env = r.env();
        let n = name.to_string();
        r.func(
            name,
            &format!("{name}(#{{ context_dim, param_dim, seed, noise }}) -> Task"),
            help,
            move |m: Map| -> RResult<TaskValue> { guard(|| benchmark(&m, &n, &env)) },
        );
        let env = r.env();
        let n = name.to_string();
        r.func(name, &format!("{name}() -> Task"), "the benchmark with default options", move || -> RResult<TaskValue> {
            guard(|| benchmark(&Map::new(), &n, &env))
        });
    }
    let env = r.env();
    r.func(
        "sphere",
        "sphere(#{ dim, seed, noise }) -> Task",
        "non-contextual benchmark R(θ) = −‖θ − c‖² (dim 20 by default)",
        move |m: Map| -> RResult<TaskValue> { guard(|| benchmark(&m, "sphere", &env)) },
    );
    r.func(
        "name",
        "t.name() -> string",
        "the task's name",
        |t: &mut TaskValue| -> String {
            match t {
                TaskValue::Native(n) => n.name(),
                TaskValue::Bench(b) => b.name(),
                TaskValue::Script(s) => s.name.clone(),
            }
        },
    );
    r.func(
        "context_dim",
        "t.context_dim() -> int",
        "the dimension of the context",
        |t: &mut TaskValue| -> i64 {
            match t {
                TaskValue::Native(n) => n.context_dim() as i64,
                TaskValue::Bench(b) => b.context_dim() as i64,
                TaskValue::Script(s) => s.context_dim as i64,
            }
        },
    );
    r.func(
        "param_dim",
        "t.param_dim() -> int",
        "the dimension of θ",
        |t: &mut TaskValue| -> i64 {
            match t {
                TaskValue::Native(n) => n.param_dim() as i64,
                TaskValue::Bench(b) => b.param_dim() as i64,
                TaskValue::Script(s) => s.param_dim as i64,
            }
        },
    );
    let env = r.env();
    r.func(
        "reward",
        "t.reward(s, theta) -> float",
        "one rollout's reward R(s, θ) (noise from the runtime generator)",
        move |ctx: NativeCallContext, t: &mut TaskValue, s: Dynamic, th: Dynamic| -> RResult<f64> {
            guard(|| {
                let s = if s.is_unit() {
                    Vector::zeros(0)
                } else {
                    vector(&s, "the context")?
                };
                let th = vector(&th, "theta")?;
                let mut rng = crate::rng::from_seed(env.next_seed());
                Ok(with_task(ctx.engine(), &env, t, |tk| tk.rollout(&s, &th, &mut rng))?.reward)
            })
        },
    );
    let env = r.env();
    r.func(
        "sample_context",
        "t.sample_context() -> Vector",
        "a context drawn from the task's distribution (runtime generator)",
        move |ctx: NativeCallContext, t: &mut TaskValue| -> RResult<Vector> {
            guard(|| {
                let mut rng = crate::rng::from_seed(env.next_seed());
                let s = with_task(ctx.engine(), &env, t, |tk| tk.sample_context(&mut rng));
                if s.iter().any(|x| !x.is_finite()) {
                    return Err(err(
                        "the task's context closure failed or returned non-finite values",
                    ));
                }
                Ok(s)
            })
        },
    );
    r.func(
        "optimal_params",
        "t.optimal_params(s) -> Vector",
        "the optimal θ*(s) of a benchmark task",
        |t: &mut TaskValue, s: Dynamic| -> RResult<Vector> {
            guard(|| {
                let s = if s.is_unit() {
                    Vector::zeros(0)
                } else {
                    vector(&s, "the context")?
                };
                bench_of(t)?.optimal_params(&s).map_err(Into::into)
            })
        },
    );
    r.func(
        "optimal_return",
        "t.optimal_return() -> float",
        "the optimal expected return of a benchmark task",
        |t: &mut TaskValue| -> RResult<f64> { guard(|| Ok(bench_of(t)?.optimal_return())) },
    );
}

/// An iteration's record as a script map (keys: iteration, interactions,
/// episodes, mean_reward, terms, notes).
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
    m
}

fn bench_of(t: &TaskValue) -> RResult<Arc<Benchmark>> {
    match t {
        TaskValue::Bench(b) => Ok(b.clone()),
        _ => Err(err("only the benchmark tasks know their optimum")),
    }
}

pub(super) fn register_learn(r: &mut Registrar) {
    r.ty::<RunValue>("Run");
    let env = r.env();
    r.func(
        "learn",
        "learn(task, policy, learner, #{ iterations, episodes, trials, seed, checkpoint, eval_episodes, label }) -> Run",
        "run the learning loop (trials and episodes in parallel, bit-identical at any thread count); resumes from checkpoint",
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
        "per iteration, what the rollouts produced, merged over trials: #{ iteration, interactions, episodes, mean_reward, terms: #{ name: mean }, notes: #{ key: #{ value: count } } }",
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
