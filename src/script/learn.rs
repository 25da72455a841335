//! Bindings of policy search: context features, the linear-Gaussian policy,
//! samples, learners (REPS, CrKR, RWR, CMA-ES), tasks (script-defined and the
//! built-in benchmarks), `learn` and `evaluate`.
//!
//! Script-defined tasks hold Rhai closures. `learn`/`evaluate` wrap them into a
//! [`ScriptTask`] that borrows the calling engine and the running AST for the
//! duration of the call and implements [`Task`], so the learning loop calls the
//! closures from rayon threads. Context closures are called one at a time with
//! the runtime generator temporarily re-seeded from the episode's own stream,
//! so `rand()`/`randn()` inside them are reproducible at any thread count;
//! reward closures run in parallel and must be deterministic in (s, θ).
//!
//! Tasks of other modules (robot hockey, tetherball) become usable by `learn`
//! through [`register_task_type`].

use super::core::{
    err, guard, matrix, num, type_name, vector, Opts, RResult, Registrar, ScriptEnv,
};
use crate::experiment::runner::{evaluate, learn, LearnOptions, Run};
use crate::learn::cmaes::Cmaes;
use crate::learn::crkr::{Crkr, CrkrParams, CrkrPolicy, Kernel};
use crate::learn::reps::Reps;
use crate::learn::rwr::Rwr;
use crate::learn::samples::Samples;
use crate::learn::{Learner, Policy, Stats, UpperPolicy};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::rng::Rng;
use crate::task::benchmarks::Benchmark;
use crate::task::{Outcome, Task};
use rand::RngCore;
use rhai::{Array, Dynamic, Engine, FnPtr, ImmutableString, Map, NativeCallContext, Variant, AST};
use std::sync::{Arc, Mutex, RwLock};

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
    env: ScriptEnv,
}

/// Serialises context closures (they run with the runtime generator re-seeded).
static CONTEXT_LOCK: Mutex<()> = Mutex::new(());

impl<'e> ScriptTask<'e> {
    fn call_context(&self, f: &FnPtr, seed: u64) -> Result<Vector, String> {
        let _lock = CONTEXT_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        let saved: Rng = self.env.with_rng(|g| g.clone());
        self.env.reseed(seed);
        let out = f.call::<Dynamic>(self.engine, &self.ast, ());
        self.env.with_rng(|g| *g = saved);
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
    fn rollout(&self, s: &Vector, theta: &Vector, _rng: &mut Rng) -> crate::Result<Outcome> {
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
        let d = self
            .spec
            .reward
            .call::<Dynamic>(self.engine, &self.ast, (s.clone(), theta.clone()))
            .map_err(|e| crate::Error::invalid(format!("the reward closure failed: {e}")))?;
        let r = if let Some(x) = d.clone().try_cast::<f64>() {
            x
        } else if let Some(i) = d.clone().try_cast::<i64>() {
            i as f64
        } else {
            return Err(crate::Error::invalid(format!(
                "the reward closure returned a {} ({d}), expected a number",
                type_name(&d)
            )));
        };
        if !r.is_finite() {
            return Err(crate::Error::invalid(format!(
                "the reward closure returned {r}, expected a finite number"
            )));
        }
        Ok(Outcome::from_reward(r))
    }
}

type Caster = fn(&Dynamic) -> Option<Arc<dyn Task>>;
static CASTERS: RwLock<Vec<Caster>> = RwLock::new(Vec::new());

fn cast_task<T: Task + Variant + Clone>(d: &Dynamic) -> Option<Arc<dyn Task>> {
    d.read_lock::<T>()
        .map(|t| Arc::new(t.clone()) as Arc<dyn Task>)
}

/// Let `learn`, `evaluate` and the other task functions of this module accept
/// script values of the Rust type `T` (call it from the register function of
/// the module that defines the task; registering twice is harmless).
pub fn register_task_type<T: Task + Variant + Clone>() {
    let mut c = CASTERS.write().unwrap_or_else(|p| p.into_inner());
    let f: Caster = cast_task::<T>;
    if !c.iter().any(|g| std::ptr::fn_addr_eq(*g, f)) {
        c.push(f);
    }
}

fn task_arg(d: &Dynamic) -> RResult<TaskValue> {
    if let Some(t) = d.clone().try_cast::<TaskValue>() {
        return Ok(t);
    }
    let casters = CASTERS.read().unwrap_or_else(|p| p.into_inner());
    for c in casters.iter() {
        if let Some(t) = c(d) {
            return Ok(TaskValue::Native(t));
        }
    }
    Err(err(format!(
        "expected a task (task(#{{...}}), contextual_quadratic(), sphere(), ...), got {}",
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
                env: env.clone(),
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

// ------------------------------------------------------------- policies ----

fn features_arg(d: &Dynamic, what: &str) -> RResult<Features> {
    if let Some(f) = d.clone().try_cast::<Features>() {
        return Ok(f);
    }
    if let Ok(s) = d.clone().into_string() {
        return Ok(Features::from_name(&s)?);
    }
    Err(err(format!(
        "{what} must be features(\"linear\"), a feature name or rbf_features(...), got {}",
        type_name(d)
    )))
}

fn linear_gaussian(m: &Map) -> RResult<LinearGaussian> {
    let o = Opts::new(
        m,
        "linear_gaussian",
        &["mean", "std", "cov", "context_dim", "features", "gain"],
    )?;
    let mean = o
        .vector_opt("mean")?
        .ok_or_else(|| err("linear_gaussian: option `mean` (the offset a) is required"))?;
    let n = mean.len();
    let context_dim = o.usize("context_dim", 0)?;
    let features = match o.get("features") {
        Some(d) => features_arg(d, "linear_gaussian: option `features`")?,
        None if context_dim > 0 => Features::Linear,
        None => Features::Constant,
    };
    let cov = match (o.get("cov"), o.get("std")) {
        (Some(_), Some(_)) => {
            return Err(err("linear_gaussian: give either `cov` or `std`, not both"))
        }
        (Some(c), None) => super::core::matrix_or_scalar(c, n, "linear_gaussian: option `cov`")?,
        (None, Some(s)) => {
            let sd = if s.is::<f64>() || s.is::<i64>() {
                Vector::from_element(n, num(s, "linear_gaussian: option `std`")?)
            } else {
                vector(s, "linear_gaussian: option `std`")?
            };
            if sd.len() != n {
                return Err(err(format!(
                    "linear_gaussian: `std` has {} entries but `mean` has {n}",
                    sd.len()
                )));
            }
            if sd.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(err(
                    "linear_gaussian: every `std` must be a positive number",
                ));
            }
            Matrix::from_diagonal(&sd.map(|x| x * x))
        }
        (None, None) => Matrix::identity(n, n),
    };
    let k = features.dim(context_dim);
    let gain = match o.matrix_opt("gain")? {
        Some(g) if g.nrows() == 0 && k == 0 => Matrix::zeros(n, 0),
        Some(g) => g,
        None => Matrix::zeros(n, k),
    };
    Ok(LinearGaussian::new(mean, gain, cov, context_dim, features)?)
}

/// A policy argument: a LinearGaussian or a CrkrPolicy.
fn policy_arg(d: &Dynamic, what: &str) -> RResult<UpperPolicy> {
    if let Some(p) = d.clone().try_cast::<LinearGaussian>() {
        return Ok(UpperPolicy::Linear(p));
    }
    if let Some(p) = d.clone().try_cast::<CrkrPolicy>() {
        return Ok(UpperPolicy::Kernel(p));
    }
    Err(err(format!(
        "{what} must be a policy (linear_gaussian(...) or a CrKR policy), got {}",
        type_name(d)
    )))
}

fn policy_value(p: UpperPolicy) -> Dynamic {
    match p {
        UpperPolicy::Linear(l) => Dynamic::from(l),
        UpperPolicy::Kernel(k) => Dynamic::from(k),
    }
}

fn ctx_arg(p: &dyn Policy, s: &Dynamic) -> RResult<Vector> {
    let v = if s.is_unit() {
        Vector::zeros(0)
    } else {
        vector(s, "the context")?
    };
    if v.len() != p.context_dim() {
        return Err(err(format!(
            "expected a context of dimension {}, got {}",
            p.context_dim(),
            v.len()
        )));
    }
    Ok(v)
}

fn stats_map(s: &Stats) -> Map {
    s.iter()
        .map(|(k, v)| (k.as_str().into(), Dynamic::from_float(*v)))
        .collect()
}

// -------------------------------------------------------------- samples ----

fn samples_from(contexts: &Dynamic, params: &Dynamic, returns: &Dynamic) -> RResult<Samples> {
    let params = matrix(params, "samples: params")?;
    let returns = vector(returns, "samples: returns")?;
    let n = returns.len();
    let c = if contexts.is_unit() {
        Matrix::zeros(n, 0)
    } else {
        let c = matrix(contexts, "samples: contexts")?;
        if c.ncols() == 0 {
            Matrix::zeros(n, 0)
        } else {
            c
        }
    };
    // Non-contextual samples may pass one empty context per sample.
    Ok(Samples::new(c, params, returns)?)
}

// -------------------------------------------------------------- learners ----

/// A learner as a script value (each clone has its own state).
#[derive(Clone)]
pub struct LearnerValue(pub Box<dyn Learner>);

fn ml_opts(o: &Opts) -> RResult<WeightedMl> {
    let d = WeightedMl::default();
    Ok(WeightedMl {
        ridge: o.f64("ridge", d.ridge)?,
        min_eig: o.f64("min_eig", d.min_eig)?,
        shrink: o.f64("shrink", d.shrink)?,
    })
}

fn make_reps(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(
        m,
        "reps",
        &["epsilon", "features", "ridge", "min_eig", "shrink"],
    )?;
    let eps = o.f64("epsilon", 1.0)?;
    let features = o
        .get("features")
        .map(|d| features_arg(d, "reps: option `features`"))
        .transpose()?;
    Ok(LearnerValue(Box::new(Reps::new(
        eps,
        features,
        ml_opts(&o)?,
    )?)))
}

fn make_rwr(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(m, "rwr", &["temperature", "ridge", "min_eig", "shrink"])?;
    Ok(LearnerValue(Box::new(Rwr::new(
        o.f64("temperature", 0.5)?,
        ml_opts(&o)?,
    )?)))
}

fn make_cmaes(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(m, "cmaes", &["sigma", "popsize"])?;
    Ok(LearnerValue(Box::new(Cmaes::new(
        o.f64_opt("sigma")?,
        o.usize_opt("popsize")?,
    )?)))
}

fn make_crkr(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(
        m,
        "crkr",
        &["lambda", "kernel", "bandwidth", "cost_scale", "max_samples"],
    )?;
    let d = CrkrParams::default();
    let kernel = Kernel::from_name(&o.choice("kernel", &["gaussian", "laplace"], "gaussian")?)?;
    let p = CrkrParams {
        lambda: o.f64("lambda", d.lambda)?,
        kernel,
        bandwidth: o.f64("bandwidth", d.bandwidth)?,
        cost_scale: o.f64("cost_scale", d.cost_scale)?,
        max_samples: o.usize("max_samples", d.max_samples)?,
    };
    Ok(LearnerValue(Box::new(Crkr::new(p)?)))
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
    let task = task_arg(&t)?;
    let policy = policy_arg(&p, "learn: the policy")?;
    let learner = l.try_cast::<LearnerValue>().ok_or_else(|| {
        err("learn: the third argument must be a learner (reps(), crkr(), rwr(), cmaes())")
    })?;
    let o = learn_opts(&m, env)?;
    let run = with_task(ctx.engine(), env, &task, |tk| {
        learn(tk, &policy, learner.0.as_ref(), &o)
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
    let task = task_arg(&t)?;
    let policy = policy_arg(&p, "evaluate: the policy")?;
    let o = Opts::new(&m, "evaluate", &["episodes", "seed"])?;
    let episodes = o.usize("episodes", 100)?;
    let seed = env.seed_from(&o, "seed")?;
    Ok(with_task(ctx.engine(), env, &task, |tk| {
        evaluate(tk, &policy, episodes, seed)
    })?)
}

/// Register this domain's functions.
pub fn register(r: &mut Registrar) {
    register_features(r);
    register_policy(r);
    register_learners(r);
    register_tasks(r);
    register_learn(r);
}

fn register_features(r: &mut Registrar) {
    r.domain("policy search");
    r.ty::<Features>("Features")
        .saveable::<Features>("Features");
    r.func(
        "features",
        "features(name) -> Features",
        "context features φ(s): \"constant\" (none), \"linear\" (s) or \"quadratic\" (s and s_i s_j)",
        |name: ImmutableString| -> RResult<Features> { guard(|| Ok(Features::from_name(name.as_str())?)) },
    );
    r.func(
        "rbf_features",
        "rbf_features(centres, width) -> Features",
        "radial-basis features exp(−‖s − c_k‖²/(2 w²)), one per row of centres",
        |c: Dynamic, w: Dynamic| -> RResult<Features> {
            guard(|| {
                Ok(Features::rbf(
                    matrix(&c, "rbf_features: centres")?,
                    num(&w, "rbf_features: width")?,
                )?)
            })
        },
    );
    r.func(
        "dim",
        "f.dim(context_dim) -> int",
        "the number of features for a context of that dimension",
        |f: &mut Features, d: Dynamic| -> RResult<i64> {
            guard(|| Ok(f.dim(super::core::count(&d, "context_dim")?) as i64))
        },
    );
    r.func(
        "phi",
        "f.phi(s) -> Vector",
        "the feature vector φ(s)",
        |f: &mut Features, s: Dynamic| -> RResult<Vector> {
            guard(|| {
                let s = vector(&s, "the context")?;
                Ok(f.phi_checked(&s, s.len())?)
            })
        },
    );
    r.engine.register_fn("to_string", |f: &mut Features| {
        format!("Features({})", f.name())
    });
    r.engine.register_fn("to_debug", |f: &mut Features| {
        format!("Features({})", f.name())
    });
}

fn register_policy(r: &mut Registrar) {
    r.ty::<LinearGaussian>("LinearGaussian")
        .saveable::<LinearGaussian>("LinearGaussian");
    r.ty::<CrkrPolicy>("CrkrPolicy")
        .saveable::<CrkrPolicy>("CrkrPolicy");
    r.func(
        "linear_gaussian",
        "linear_gaussian(#{ mean, std, cov, context_dim, features, gain }) -> LinearGaussian",
        "π(θ|s) = N(a + Aφ(s), Σ): mean = a, gain = A (default 0), std (scalar/vector) or cov (default I)",
        |m: Map| -> RResult<LinearGaussian> { guard(|| linear_gaussian(&m)) },
    );
    let env = r.env();
    r.func(
        "sample",
        "p.sample(s) -> Vector",
        "a draw θ ~ π(θ|s) from the runtime generator",
        move |p: &mut LinearGaussian, s: Dynamic| -> RResult<Vector> {
            guard(|| {
                let s = ctx_arg(p, &s)?;
                Ok(env.with_rng(|g| p.sample(&s, g))?)
            })
        },
    );
    let env = r.env();
    r.func(
        "sample",
        "p.sample() -> Vector",
        "a draw θ ~ π(θ) of a non-contextual policy",
        move |p: &mut LinearGaussian| -> RResult<Vector> {
            guard(|| Ok(env.with_rng(|g| p.sample(&Vector::zeros(p.context_dim()), g))?))
        },
    );
    r.func(
        "mean",
        "p.mean(s) -> Vector",
        "the mean a + Aφ(s)",
        |p: &mut LinearGaussian, s: Dynamic| -> RResult<Vector> {
            guard(|| Ok(LinearGaussian::mean(p, &ctx_arg(p, &s)?)?))
        },
    );
    r.func(
        "mean",
        "p.mean() -> Vector",
        "the mean of a non-contextual policy",
        |p: &mut LinearGaussian| -> RResult<Vector> {
            guard(|| Ok(LinearGaussian::mean(p, &ctx_arg(p, &Dynamic::UNIT)?)?))
        },
    );
    r.func(
        "cov",
        "p.cov() -> Matrix",
        "the covariance Σ",
        |p: &mut LinearGaussian| -> Matrix { p.cov().clone() },
    );
    r.func(
        "entropy",
        "p.entropy() -> float",
        "the differential entropy ½ log det(2πe Σ)",
        |p: &mut LinearGaussian| -> f64 { p.entropy() },
    );
    r.func(
        "dim",
        "p.dim() -> int",
        "the dimension of θ",
        |p: &mut LinearGaussian| -> i64 { p.dim() as i64 },
    );
    r.func(
        "context_dim",
        "p.context_dim() -> int",
        "the dimension of the context s",
        |p: &mut LinearGaussian| -> i64 { LinearGaussian::context_dim(p) as i64 },
    );
    r.func(
        "offset",
        "p.offset() -> Vector",
        "the offset a",
        |p: &mut LinearGaussian| -> Vector { p.offset().clone() },
    );
    r.func(
        "gain",
        "p.gain() -> Matrix",
        "the gain A (dim θ × dim φ)",
        |p: &mut LinearGaussian| -> Matrix { p.gain().clone() },
    );
    r.func(
        "log_pdf",
        "p.log_pdf(s, theta) -> float",
        "log π(θ|s)",
        |p: &mut LinearGaussian, s: Dynamic, th: Dynamic| -> RResult<f64> {
            guard(|| Ok(p.log_pdf(&ctx_arg(p, &s)?, &vector(&th, "theta")?)?))
        },
    );
    r.engine.register_fn("to_string", |p: &mut LinearGaussian| {
        format!(
            "LinearGaussian(dim θ = {}, context_dim = {}, features = {}, entropy = {:.4})",
            p.dim(),
            LinearGaussian::context_dim(p),
            p.features().name(),
            p.entropy()
        )
    });
    r.engine.register_fn("to_debug", |p: &mut LinearGaussian| {
        format!("LinearGaussian(dim θ = {})", p.dim())
    });

    r.func(
        "mean",
        "k.mean(s) -> Vector",
        "the CrKR mean μ₀(s) + k(s)ᵀ(K + λC)⁻¹Γ",
        |p: &mut CrkrPolicy, s: Dynamic| -> RResult<Vector> {
            guard(|| Ok(Policy::mean(p, &ctx_arg(p, &s)?)?))
        },
    );
    let env = r.env();
    r.func(
        "sample",
        "k.sample(s) -> Vector",
        "a draw from the CrKR policy's diagonal Gaussian at s",
        move |p: &mut CrkrPolicy, s: Dynamic| -> RResult<Vector> {
            guard(|| {
                let s = ctx_arg(p, &s)?;
                Ok(env.with_rng(|g| Policy::sample(p, &s, g))?)
            })
        },
    );
    r.func(
        "cov",
        "k.cov(s) -> Matrix",
        "the CrKR exploration covariance at s (diagonal)",
        |p: &mut CrkrPolicy, s: Dynamic| -> RResult<Matrix> {
            guard(|| Ok(p.cov(&ctx_arg(p, &s)?)?))
        },
    );
    r.func(
        "dim",
        "k.dim() -> int",
        "the dimension of θ",
        |p: &mut CrkrPolicy| -> i64 { Policy::dim(p) as i64 },
    );
    r.func(
        "len",
        "k.len() -> int",
        "the number of samples the CrKR policy holds",
        |p: &mut CrkrPolicy| -> i64 { p.len() as i64 },
    );
    r.engine.register_fn("to_string", |p: &mut CrkrPolicy| {
        format!(
            "CrkrPolicy(dim θ = {}, {} samples)",
            Policy::dim(p),
            p.len()
        )
    });
    r.engine.register_fn("to_debug", |p: &mut CrkrPolicy| {
        format!("CrkrPolicy({} samples)", p.len())
    });

    r.ty::<Samples>("Samples").saveable::<Samples>("Samples");
    r.func(
        "samples",
        "samples(contexts, params, returns) -> Samples",
        "N samples (s_i, θ_i, R_i): contexts and params are arrays of rows (contexts may be [] or ())",
        |c: Dynamic, p: Dynamic, ret: Dynamic| -> RResult<Samples> { guard(|| samples_from(&c, &p, &ret)) },
    );
    r.func(
        "samples",
        "samples(params, returns) -> Samples",
        "non-contextual samples (θ_i, R_i)",
        |p: Dynamic, ret: Dynamic| -> RResult<Samples> {
            guard(|| samples_from(&Dynamic::UNIT, &p, &ret))
        },
    );
    r.func(
        "len",
        "x.len() -> int",
        "the number of samples",
        |s: &mut Samples| -> i64 { s.len() as i64 },
    );
    r.engine
        .register_get("contexts", |s: &mut Samples| s.contexts.clone());
    r.engine
        .register_get("params", |s: &mut Samples| s.params.clone());
    r.engine
        .register_get("returns", |s: &mut Samples| s.returns.clone());
    r.doc(
        "contexts",
        "x.contexts -> Matrix",
        "the samples' contexts (rows)",
    );
    r.doc("params", "x.params -> Matrix", "the samples' θ (rows)");
    r.doc("returns", "x.returns -> Vector", "the samples' returns");
    r.engine.register_fn("to_string", |s: &mut Samples| {
        format!(
            "Samples({} × (s: {}, θ: {}))",
            s.len(),
            s.context_dim(),
            s.param_dim()
        )
    });
    r.engine.register_fn("to_debug", |s: &mut Samples| {
        format!("Samples({})", s.len())
    });
}

fn register_learners(r: &mut Registrar) {
    r.ty::<LearnerValue>("Learner");
    r.func(
        "reps",
        "reps(#{ epsilon, features, ridge, min_eig, shrink }) -> Learner",
        "contextual episodic REPS with KL bound epsilon (default 1); features of V(s) default to the policy's",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_reps(&m)) },
    );
    r.func(
        "reps",
        "reps() -> Learner",
        "REPS with epsilon = 1",
        || -> RResult<LearnerValue> { guard(|| make_reps(&Map::new())) },
    );
    r.func(
        "crkr",
        "crkr(#{ lambda, kernel, bandwidth, cost_scale, max_samples }) -> Learner",
        "cost-regularised kernel regression (Kober 2010): lambda 1, kernel \"gaussian\", bandwidth 1",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_crkr(&m)) },
    );
    r.func(
        "crkr",
        "crkr() -> Learner",
        "CrKR with default options",
        || -> RResult<LearnerValue> { guard(|| make_crkr(&Map::new())) },
    );
    r.func(
        "rwr",
        "rwr(#{ temperature, ridge, min_eig, shrink }) -> Learner",
        "reward-weighted regression: weights exp((R − max R)/(temperature·std R)), temperature 0.5",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_rwr(&m)) },
    );
    r.func(
        "rwr",
        "rwr() -> Learner",
        "RWR with default options",
        || -> RResult<LearnerValue> { guard(|| make_rwr(&Map::new())) },
    );
    r.func(
        "cmaes",
        "cmaes(#{ sigma, popsize }) -> Learner",
        "CMA-ES (non-contextual): initial step size sigma, population size (default 4 + 3 ln n)",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_cmaes(&m)) },
    );
    r.func(
        "cmaes",
        "cmaes() -> Learner",
        "CMA-ES with default options",
        || -> RResult<LearnerValue> { guard(|| make_cmaes(&Map::new())) },
    );
    r.func(
        "update",
        "learner.update(policy, samples) -> policy",
        "one policy update from samples drawn from the policy (the learner keeps its state)",
        |l: &mut LearnerValue, p: Dynamic, s: Dynamic| -> RResult<Dynamic> {
            guard(|| {
                let policy = policy_arg(&p, "update: the policy")?;
                let s = s
                    .try_cast::<Samples>()
                    .ok_or_else(|| err("update: the second argument must be samples(...)"))?;
                let start = l.0.start(&policy)?;
                let start = match (&policy, &start) {
                    // A CMA-ES start only rescales Σ; updating from the caller's policy keeps
                    // the samples consistent with the distribution they were drawn from.
                    (UpperPolicy::Linear(_), UpperPolicy::Linear(_)) => policy.clone(),
                    _ => start,
                };
                Ok(policy_value(l.0.update_policy(&start, &s)?))
            })
        },
    );
    r.func(
        "stats",
        "learner.stats() -> map",
        "statistics of the last update (REPS: eta, kl, feature_error, ess, degenerate, ...)",
        |l: &mut LearnerValue| -> Map { stats_map(&l.0.stats()) },
    );
    r.func(
        "name",
        "learner.name() -> string",
        "the learner's label",
        |l: &mut LearnerValue| -> String { l.0.name() },
    );
    r.engine
        .register_fn("to_string", |l: &mut LearnerValue| l.0.name());
    r.engine
        .register_fn("to_debug", |l: &mut LearnerValue| l.0.name());
}

fn register_tasks(r: &mut Registrar) {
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

fn bench_of(t: &TaskValue) -> RResult<Arc<Benchmark>> {
    match t {
        TaskValue::Bench(b) => Ok(b.clone()),
        _ => Err(err("only the benchmark tasks know their optimum")),
    }
}

fn register_learn(r: &mut Registrar) {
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
    r.engine.register_get("policy", |r: &mut RunValue| {
        policy_value(r.0.policy().clone())
    });
    r.engine
        .register_get("policies", |r: &mut RunValue| -> Array {
            r.0.policies.iter().cloned().map(policy_value).collect()
        });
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
    r.engine.register_fn("to_string", |r: &mut RunValue| {
        let last = r.0.curve.mean.last().copied().unwrap_or(f64::NAN);
        format!(
            "Run(\"{}\", {} trials, {} points, final return {last:.4})",
            r.0.curve.label,
            r.0.policies.len(),
            r.0.curve.len()
        )
    });
    r.engine.register_fn("to_debug", |r: &mut RunValue| {
        format!("Run(\"{}\")", r.0.curve.label)
    });
}
