//! Bindings of model-based policy search: the learners `gpreps` and
//! `gp_direct`, and `t.model(...)`, a task's forward model fitted from real
//! rollouts and queried from scripts (predicted against simulated outcomes).

use super::super::core::{err, guard, matrix, vector, Opts, RResult, Registrar, ScriptEnv};
use super::super::tasks::{task_arg, TaskValue};
use super::{features_arg, ml_opts, with_ml_keys, LearnerValue};
use crate::learn::gpreps::{Gpreps, GprepsOptions, ModelKind};
use crate::math::Vector;
use crate::model::forward::{ForwardModel, StageDataset};
use crate::model::gp::{GpOptions, Mean, Sparse};
use crate::rng::stream;
use crate::task::Task;
use rayon::prelude::*;
use rhai::{Array, Dynamic, ImmutableString, Map};
use std::sync::Arc;

/// The GP options a script may set (on gpreps, gp_direct and t.model).
const GP_KEYS: [&str; 6] = [
    "restarts",
    "sparse",
    "sparse_above",
    "inducing",
    "hyper_subset",
    "mean",
];

fn gp_options(o: &Opts, seed: u64) -> RResult<GpOptions> {
    let d = GpOptions::default();
    let sparse = match o.get("sparse") {
        None => d.sparse,
        Some(v) if v.is_bool() => {
            if v.as_bool().unwrap_or(false) {
                Sparse::Always
            } else {
                Sparse::Never
            }
        }
        Some(_) => match o
            .choice("sparse", &["auto", "always", "never"], "auto")?
            .as_str()
        {
            "always" => Sparse::Always,
            "never" => Sparse::Never,
            _ => Sparse::Auto,
        },
    };
    Ok(GpOptions {
        restarts: o.usize("restarts", d.restarts)?,
        sparse_above: o.usize("sparse_above", d.sparse_above)?,
        inducing: o.usize("inducing", d.inducing)?,
        hyper_subset: o.usize("hyper_subset", d.hyper_subset)?,
        sparse,
        seed,
        mean: match o
            .choice("mean", &["stages", "constant", "linear"], "stages")?
            .as_str()
        {
            "linear" => Some(Mean::Linear),
            "constant" => Some(Mean::Constant),
            _ => None,
        },
        ..d
    })
}

fn make_gpreps(m: &Map, kind: ModelKind) -> RResult<LearnerValue> {
    let func = match kind {
        ModelKind::Stages => "gpreps",
        ModelKind::Direct => "gp_direct",
    };
    let mut keys = with_ml_keys(&[
        "epsilon",
        "features",
        "initial_rollouts",
        "rollouts_per_iteration",
        "virtual_samples",
        "warm_start",
    ]);
    if kind == ModelKind::Stages {
        keys.extend(["model_rollouts", "common_noise"]);
    }
    keys.extend(GP_KEYS);
    let o = Opts::new(m, func, &keys)?;
    let d = GprepsOptions::default();
    let features = o
        .get("features")
        .map(|f| features_arg(f, &format!("{func}: option `features`")))
        .transpose()?;
    let opts = GprepsOptions {
        epsilon: o.f64("epsilon", d.epsilon)?,
        features,
        initial_rollouts: o.usize("initial_rollouts", d.initial_rollouts)?,
        rollouts_per_iteration: o.usize("rollouts_per_iteration", d.rollouts_per_iteration)?,
        virtual_samples: o.usize("virtual_samples", d.virtual_samples)?,
        model_rollouts: o.usize("model_rollouts", d.model_rollouts)?,
        gp: gp_options(&o, 0)?,
        ml: ml_opts(&o)?,
        warm_start: o.bool("warm_start", d.warm_start)?,
        common_noise: o.bool("common_noise", d.common_noise)?,
    };
    Ok(LearnerValue(Box::new(Gpreps::new(kind, opts)?)))
}

/// A task's forward model fitted from real rollouts, as a script value.
#[derive(Clone)]
pub struct TaskModelValue {
    task: Arc<dyn Task>,
    data: StageDataset,
    model: ForwardModel,
}

fn native(t: &TaskValue, what: &str) -> RResult<Arc<dyn Task>> {
    match t {
        TaskValue::Native(n) => Ok(n.clone()),
        TaskValue::Bench(b) => Ok(b.clone()),
        _ => Err(err(format!(
            "{what}: a task defined in the script has no task model (its reward is one closure)"
        ))),
    }
}

fn fit_model(env: &ScriptEnv, t: &Dynamic, m: &Map) -> RResult<TaskModelValue> {
    let mut keys = vec!["contexts", "params", "seed"];
    keys.extend(GP_KEYS);
    let o = Opts::new(m, "t.model", &keys)?;
    let task = native(&task_arg(env, t)?, "t.model")?;
    let model = task.model().ok_or_else(|| {
        err(format!(
            "t.model: {} has no task model (no learnable stages)",
            task.name()
        ))
    })?;
    let params = matrix(
        o.get("params").ok_or_else(|| {
            err("t.model: option `params` (the real rollouts' θ, one row each) is required")
        })?,
        "t.model: params",
    )?;
    let n = params.nrows();
    if n == 0 {
        return Err(err("t.model: params must hold at least one θ"));
    }
    let contexts = match o.get("contexts") {
        Some(c) => matrix(c, "t.model: contexts")?,
        None if task.context_dim() == 0 => crate::math::Matrix::zeros(n, 0),
        None => {
            return Err(err(format!(
                "t.model: option `contexts` (one context of {} numbers per θ) is required",
                task.context_dim()
            )))
        }
    };
    let contexts = if contexts.nrows() == 0 && task.context_dim() == 0 {
        crate::math::Matrix::zeros(n, 0)
    } else {
        contexts
    };
    if contexts.nrows() != n {
        return Err(err(format!(
            "t.model: {} contexts for {n} θ; give one context per θ",
            contexts.nrows()
        )));
    }
    let seed = env.seed_from(&o, "seed")?;
    let budget = crate::memory::budget();
    let outcomes: Vec<crate::Result<crate::task::Outcome>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let _budget = crate::memory::budget_scope(budget);
            let mut rng = stream(seed, 0, i as u64);
            let s = contexts.row(i).transpose();
            let th = params.row(i).transpose();
            task.rollout(&s, &th, &mut rng)
        })
        .collect();
    let mut data = StageDataset::for_model(model);
    for (i, out) in outcomes.into_iter().enumerate() {
        let out = out.map_err(|e| err(format!("t.model: real rollout {i}: {e}")))?;
        data.add_rollout(&out.stages)?;
    }
    let fm = ForwardModel::fit(&data, &gp_options(&o, seed)?)?;
    Ok(TaskModelValue {
        task,
        data,
        model: fm,
    })
}

fn predict(tm: &TaskModelValue, s: &Dynamic, th: &Dynamic, m: &Map) -> RResult<Map> {
    let o = Opts::new(m, "m.predict", &["samples", "seed"])?;
    let s = if s.is_unit() {
        Vector::zeros(0)
    } else {
        vector(s, "m.predict: the context")?
    };
    let th = vector(th, "m.predict: θ")?;
    let samples = o.usize("samples", 20)?;
    let mut rng = stream(o.seed_opt("seed")?.unwrap_or(0), 0, 0);
    let model = tm
        .task
        .model()
        .ok_or_else(|| err("m.predict: the task lost its model"))?;
    let p = tm.model.predict(model, &s, &th, samples, &mut rng)?;
    let mut out = Map::new();
    out.insert("reward".into(), Dynamic::from_float(p.reward));
    out.insert("reward_std".into(), Dynamic::from_float(p.reward_std));
    let mut terms = Map::new();
    for (k, v) in p.terms {
        terms.insert(k.as_str().into(), Dynamic::from_float(v));
    }
    out.insert("terms".into(), terms.into());
    let rewards: Array = p.rewards.into_iter().map(Dynamic::from_float).collect();
    out.insert("rewards".into(), rewards.into());
    Ok(out)
}

pub(super) fn register(r: &mut Registrar) {
    r.func(
        "gpreps",
        "gpreps(#{ epsilon, features, initial_rollouts, rollouts_per_iteration, virtual_samples, model_rollouts, restarts, sparse, sparse_above, inducing, hyper_subset, mean, warm_start, common_noise, ridge, min_eig, shrink, entropy_loss }) -> Learner",
        "GPREPS (Kupcsik et al.): GP forward models of the task model's stages from all real rollouts (initial_rollouts 20 before the first update, then rollouts_per_iteration 1; giving learn an `episodes` is an error), virtual_samples 500 pairs (s, θ) from μ(s) and the policy, each scored by the mean reward of model_rollouts 15 rollouts sampled through the models (common_noise false; true: all pairs of an update meet the same 15 noise scenarios, common random numbers, so that their differences in return are the model's and not the sampling noise), REPS with KL bound epsilon (1) on them; GPs sparse (FITC) above sparse_above 1000 points; after the first update each GP is refitted from the previous update's hyper-parameters (warm_start true) rather than from scratch; mean \"stages\" (each stage's GP with the prior mean its task declares: linear for hockey's slide and contact, whose physics is linear in the incoming speed, constant otherwise) | \"constant\" | \"linear\" (every stage); the curve's x counts real rollouts",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_gpreps(&m, ModelKind::Stages)) },
    );
    r.func(
        "gpreps",
        "gpreps() -> Learner",
        "GPREPS with default options",
        || -> RResult<LearnerValue> { guard(|| make_gpreps(&Map::new(), ModelKind::Stages)) },
    );
    r.func(
        "gp_direct",
        "gp_direct(#{ epsilon, features, initial_rollouts, rollouts_per_iteration, virtual_samples, restarts, sparse, sparse_above, inducing, hyper_subset, mean, ridge, min_eig, shrink, entropy_loss }) -> Learner",
        "the \"GP direct\" baseline: GPREPS's loop with one GP from [s, θ] straight to the return (its predictive mean scores the virtual samples); works on any task; mean \"constant\" (\"stages\", the default, is constant here) or \"linear\" in [s, θ]",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_gpreps(&m, ModelKind::Direct)) },
    );
    r.func(
        "gp_direct",
        "gp_direct() -> Learner",
        "GP direct with default options",
        || -> RResult<LearnerValue> { guard(|| make_gpreps(&Map::new(), ModelKind::Direct)) },
    );
    r.ty::<TaskModelValue>("TaskModel");
    let env = r.env();
    r.func(
        "model",
        "t.model(#{ contexts, params, seed, restarts, sparse, sparse_above, inducing, hyper_subset, mean }) -> TaskModel",
        "the task's forward model (GPREPS's): the simulator runs each real (s, θ) (contexts and params: one row each), and a GP is fitted to every stage the rollouts passed; mean \"stages\" | \"constant\" | \"linear\" as in gpreps",
        move |t: Dynamic, m: Map| -> RResult<TaskModelValue> { guard(|| fit_model(&env, &t, &m)) },
    );
    r.func(
        "predict",
        "m.predict(s, theta, #{ samples, seed }) -> map",
        "the model's prediction of the outcome of (s, θ) (s = () without a context): #{ reward, reward_std, terms, rewards } over `samples` (20) rollouts sampled through the stage GPs",
        |tm: &mut TaskModelValue, s: Dynamic, th: Dynamic, m: Map| -> RResult<Map> {
            guard(|| predict(tm, &s, &th, &m))
        },
    );
    r.func(
        "predict",
        "m.predict(s, theta) -> map",
        "the prediction with 20 sampled rollouts, seed 0",
        |tm: &mut TaskModelValue, s: Dynamic, th: Dynamic| -> RResult<Map> {
            guard(|| predict(tm, &s, &th, &Map::new()))
        },
    );
    r.func(
        "stages",
        "m.stages() -> array",
        "the model's stages: #{ name, inputs, outputs, points, linear } each (points: the real passes it was fitted to; linear: the stage declares near-linear physics, so its GP has a linear prior mean unless the model's `mean` option says otherwise)",
        |tm: &mut TaskModelValue| -> Array {
            tm.data
                .specs()
                .iter()
                .zip(tm.data.counts())
                .map(|(s, n)| {
                    let mut m = Map::new();
                    m.insert("name".into(), Dynamic::from(s.name.clone()));
                    let names = |v: &[String]| -> Array { v.iter().cloned().map(Dynamic::from).collect() };
                    m.insert("inputs".into(), names(&s.inputs).into());
                    m.insert("outputs".into(), names(&s.outputs).into());
                    m.insert("points".into(), Dynamic::from_int(n as i64));
                    m.insert("linear".into(), Dynamic::from_bool(s.linear));
                    m.into()
                })
                .collect()
        },
    );
    r.func(
        "gp",
        "m.gp(stage) -> GP",
        "the GP fitted to stage `stage` (its name, as m.stages() lists them), to query or inspect with g.predict, g.hyper, g.log_likelihood",
        |tm: &mut TaskModelValue, stage: ImmutableString| -> RResult<crate::model::gp::Gp> {
            guard(|| {
                let names = tm.data.names();
                let i = names.iter().position(|n| n == stage.as_str()).ok_or_else(|| {
                    err(format!(
                        "m.gp: the model has no stage `{stage}`; its stages are {}",
                        names.join(", ")
                    ))
                })?;
                tm.model.stage_gp(i).cloned().ok_or_else(|| {
                    err(format!(
                        "m.gp: no real rollout passed stage `{stage}`, so it has no GP yet"
                    ))
                })
            })
        },
    );
    r.func(
        "rollouts",
        "m.rollouts() -> int",
        "the number of real rollouts the model was fitted from",
        |tm: &mut TaskModelValue| -> i64 { tm.data.rollouts() as i64 },
    );
}
