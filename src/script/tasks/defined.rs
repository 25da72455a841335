//! Tasks a script defines or picks from the built-in benchmarks, as one
//! script value ([`TaskValue`]): `task(#{ ... })` with closures,
//! `contextual_quadratic`, `contextual_nonlinear`, `sphere`, and their methods.
//!
//! Script-defined tasks hold Rhai closures. `learn`/`evaluate` wrap them into a
//! [`ScriptTask`] that borrows the calling engine and the running AST for the
//! duration of the call and implements [`Task`], so the learning loop calls the
//! closures from rayon threads. Context and reward closures run with the
//! episode's own stream standing in for the runtime generator on their thread
//! (`core::with_thread_rng`), so `rand()`/`randn()` inside them are
//! reproducible at any thread count.
//!
//! Tasks of other modules (robot hockey, tetherball, a host program's) are
//! recognised through the runtime's own kinds (`script::kinds`): `task_arg`
//! accepts them too.

use super::super::core::{
    err, guard, type_name, vector, with_thread_rng, Opts, RResult, Registrar, ScriptEnv,
};
use super::defined_seq::{script_seq_task, ScriptSeqSpec, ScriptSeqTask};
use super::outcome::outcome_of;
use crate::math::Vector;
use crate::rng::Rng;
use crate::task::benchmarks::Benchmark;
use crate::task::lq_chain::LqChain;
use crate::task::{Outcome, Task};
use rand::RngCore;
use rhai::{Array, Dynamic, Engine, FnPtr, Map, NativeCallContext, AST};
use std::sync::Arc;

/// A task as a script value: built in (any Rust [`Task`]) or defined by closures.
#[derive(Clone)]
pub enum TaskValue {
    /// A Rust task.
    Native(Arc<dyn Task>),
    /// A built-in benchmark (knows its optimum).
    Bench(Arc<Benchmark>),
    /// A task defined in the script with `task(#{ ... })`.
    Script(ScriptTaskSpec),
    /// A sequential task defined in the script with `sequential_task(#{ ... })`.
    Sequential(ScriptSeqSpec),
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

pub(crate) fn task_arg(env: &ScriptEnv, d: &Dynamic) -> RResult<TaskValue> {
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
pub(crate) fn with_task<R>(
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
        TaskValue::Sequential(spec) => {
            let st = ScriptSeqTask {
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
        // H is n × n.
        crate::memory::check(
            &format!("{func}({n} dimensions)"),
            &[n, n.saturating_add(2)],
            8,
        )?;
        Benchmark::sphere(n, seed, noise)?
    } else {
        let d = o.usize("context_dim", 3)?;
        let n = o.usize("param_dim", 10)?;
        // H is n × n, M is n × d (and the features of the context).
        crate::memory::check(
            &format!("{func}(param_dim {n}, context_dim {d})"),
            &[n.saturating_add(d), n.saturating_add(d).saturating_add(2)],
            8,
        )?;
        if func == "contextual_quadratic" {
            Benchmark::contextual_quadratic(d, n, seed, noise)?
        } else if func == "contextual_plant" {
            Benchmark::contextual_plant(d, n, seed, noise)?
        } else {
            Benchmark::contextual_nonlinear(d, n, seed, noise)?
        }
    };
    Ok(TaskValue::Bench(Arc::new(t)))
}

fn bimodal(m: &Map, env: &ScriptEnv) -> RResult<TaskValue> {
    let o = Opts::new(m, "bimodal", &["dim", "separation", "seed", "noise"])?;
    let n = o.usize("dim", 2)?;
    crate::memory::check(
        &format!("bimodal({n} dimensions)"),
        &[n, n.saturating_add(2)],
        8,
    )?;
    Ok(TaskValue::Bench(Arc::new(Benchmark::bimodal(
        n,
        o.f64("separation", 4.0)?,
        env.seed_from(&o, "seed")?,
        o.f64("noise", 0.0)?,
    )?)))
}

fn bench_of(t: &TaskValue) -> RResult<Arc<Benchmark>> {
    match t {
        TaskValue::Bench(b) => Ok(b.clone()),
        _ => Err(err("only the benchmark tasks know their optimum")),
    }
}

/// Register this domain's functions.
pub(super) fn register(r: &mut Registrar) {
    r.ty::<TaskValue>("Task");
    r.ty::<LqChain>("LqChain").task_type::<LqChain>("LqChain");
    r.func(
        "task",
        "task(#{ name, context_dim, param_dim, context: || [...], reward: |s, theta| ... }) -> Task",
        "a task defined by closures; the context closure may use rand()/randn() (reproducible per episode)",
        |m: Map| -> RResult<TaskValue> { guard(|| script_task(&m)) },
    );
    r.func(
        "sequential_task",
        "sequential_task(#{ name, horizon, context_dim, param_dim, initial_context: || [...], step: |k, s, theta| #{ reward, next }, final_reward: |s| ... }) -> Task",
        "a sequential task of `horizon` decision steps defined by closures (k counts from 0; context_dim and param_dim are one step's); learn it with per-step policies and seq_reps(), or as an episodic task with the steps' θ stacked",
        |m: Map| -> RResult<TaskValue> { guard(|| Ok(TaskValue::Sequential(script_seq_task(&m)?))) },
    );
    r.func(
        "lq_chain",
        "lq_chain(#{ dim, horizon, rho, q }) -> LqChain",
        "benchmark sequential task with a known optimum: s_{k+1} = s_k + θ_k, r_k = −rho‖θ_k‖², R_{K+1} = −q‖s_{K+1}‖², s_1 ~ U[−1,1]^dim (defaults 1, 3, 0.5, 4); t.optimal_return() and t.optimal_gains() from the Riccati recursion",
        |m: Map| -> RResult<LqChain> {
            guard(|| {
                let o = Opts::new(&m, "lq_chain", &["dim", "horizon", "rho", "q"])?;
                Ok(LqChain::new(
                    o.usize("dim", 1)?,
                    o.usize("horizon", 3)?,
                    o.f64("rho", 0.5)?,
                    o.f64("q", 4.0)?,
                )?)
            })
        },
    );
    r.func(
        "lq_chain",
        "lq_chain() -> LqChain",
        "the LQ chain with default options (1-D, 3 steps, rho 0.5, q 4)",
        || -> RResult<LqChain> { guard(|| Ok(LqChain::new(1, 3, 0.5, 4.0)?)) },
    );
    r.func(
        "optimal_return",
        "t.optimal_return() -> float",
        "the LQ chain's optimal expected return −P_1 dim / 3 (Riccati)",
        |t: &mut LqChain| -> f64 { t.optimal_return() },
    );
    r.func(
        "optimal_gains",
        "t.optimal_gains() -> array",
        "the LQ chain's optimal gains L_k (θ*_k = −L_k s_k), one per step",
        |t: &mut LqChain| -> Array {
            t.optimal_gains()
                .into_iter()
                .map(Dynamic::from_float)
                .collect()
        },
    );
    for (name, help) in [
        ("contextual_quadratic", "benchmark: s ~ U[−1,1]^d, R = −(θ − b − Ms)ᵀH(θ − b − Ms), optimum 0 (defaults d = 3, n = 10)"),
        ("contextual_nonlinear", "benchmark with a non-linear optimum θ*(s) and a quartic reward, optimum 0"),
        ("contextual_plant", "model-learnable benchmark (GPREPS): θ drives a smooth one-to-one plant y = f(θ), R = −(y − f(b + Ms))ᵀH(y − f(b + Ms)), optimum 0 at θ = b + Ms; one task-model stage `plant` (θ → y, sensor noise std `noise`)"),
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
    let env = r.env();
    r.func(
        "bimodal",
        "bimodal(#{ dim, separation, seed, noise }) -> Task",
        "non-contextual benchmark with two equally good optima ±c: R(θ) = −min(‖θ − c‖², ‖θ + c‖²), ‖2c‖ = separation (dim 2, separation 4)",
        move |m: Map| -> RResult<TaskValue> { guard(|| bimodal(&m, &env)) },
    );
    let env = r.env();
    r.func(
        "bimodal",
        "bimodal() -> Task",
        "the bimodal benchmark with default options",
        move || -> RResult<TaskValue> { guard(|| bimodal(&Map::new(), &env)) },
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
                TaskValue::Sequential(s) => s.name.clone(),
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
                TaskValue::Sequential(s) => s.context_dim as i64,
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
                TaskValue::Sequential(s) => s.stacked_dim() as i64,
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
