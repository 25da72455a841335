//! Bindings of policy search: context features, the linear-Gaussian and CrKR
//! policies, samples and the learners (REPS, CrKR, RWR, CMA-ES); the mixture
//! policy and HiREPS are in [`mixture`]. `learn`,
//! `evaluate` and the `Run` value are in the [`run`] submodule; the tasks
//! they take are in `script::tasks`.

mod gpreps;
mod mixture;
mod run;
mod sequential;

pub use run::RunValue;

use super::core::{
    err, guard, matrix, num, type_name, vector, Opts, RResult, Registrar, ScriptEnv,
};
use super::kinds::context_of;
use crate::learn::cmaes::Cmaes;
use crate::learn::crkr::{Crkr, CrkrParams, CrkrPolicy, Kernel};
use crate::learn::reps::Reps;
use crate::learn::rwr::Rwr;
use crate::learn::samples::Samples;
use crate::learn::{Batch, Learner, Stats, UpdateContext};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::Policy;
use rhai::{Dynamic, ImmutableString, Map};

// ------------------------------------------------------------- policies ----

pub(super) fn features_arg(d: &Dynamic, what: &str) -> RResult<Features> {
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
    // The policy holds Σ and its Cholesky factor, n × n each (and a copy while
    // it is built): refuse a size the memory cannot hold before allocating.
    crate::memory::check("linear_gaussian(mean)", &[n, n, 3], 8)?;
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

/// A policy argument: a value of any policy kind this runtime knows.
pub(super) fn policy_arg(env: &ScriptEnv, d: &Dynamic, what: &str) -> RResult<Box<dyn Policy>> {
    let kinds = env.kinds();
    kinds.policy(d).ok_or_else(|| {
        err(format!(
            "{what} must be a policy ({}), got {}",
            kinds.policy_types().join(", "),
            type_name(d)
        ))
    })
}

/// A policy as a script value of its kind's script type.
pub(super) fn policy_value(env: &ScriptEnv, p: &dyn Policy) -> RResult<Dynamic> {
    env.kinds().value(p)
}

pub(super) fn stats_map(s: &Stats) -> Map {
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

/// The option keys of the weighted-ML fit ([`WeightedMl`]), accepted by
/// every learner that fits a linear-Gaussian policy by weighted ML.
const ML_KEYS: [&str; 4] = ["ridge", "min_eig", "shrink", "entropy_loss"];

/// A learner's own option keys followed by [`ML_KEYS`].
pub(super) fn with_ml_keys<'a>(own: &[&'a str]) -> Vec<&'a str> {
    own.iter().copied().chain(ML_KEYS).collect()
}

/// The weighted-ML options, with the default ones.
pub(super) fn ml_opts(o: &Opts) -> RResult<WeightedMl> {
    ml_opts_from(o, WeightedMl::default())
}

/// The weighted-ML options; keys the script leaves out take `d`'s values.
pub(super) fn ml_opts_from(o: &Opts, d: WeightedMl) -> RResult<WeightedMl> {
    Ok(WeightedMl {
        ridge: o.f64("ridge", d.ridge)?,
        min_eig: o.f64("min_eig", d.min_eig)?,
        shrink: o.f64("shrink", d.shrink)?,
        entropy_loss: o.f64_opt("entropy_loss")?.or(d.entropy_loss),
    })
}

fn make_reps(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(m, "reps", &with_ml_keys(&["epsilon", "features"]))?;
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
    let o = Opts::new(m, "rwr", &with_ml_keys(&["temperature"]))?;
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

pub fn register(r: &mut Registrar) {
    register_features(r);
    register_policy(r);
    register_learners(r);
    mixture::register(r);
    gpreps::register(r);
    run::register(r);
    sequential::register(r);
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
            guard(|| {
                let n = f.dim(super::core::count(&d, "context_dim")?);
                i64::try_from(n)
                    .ok()
                    .filter(|n| *n < i64::MAX)
                    .ok_or_else(|| {
                        super::core::err("f.dim: the number of features does not fit an integer")
                    })
            })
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
    r.display(
        "f",
        "how a Features prints",
        |f: &mut Features| format!("Features({})", f.name()),
        |f: &mut Features| format!("Features({})", f.name()),
    );
}

fn register_policy(r: &mut Registrar) {
    // sample, mean, log_pdf, dim, context_dim and kind come with the kind.
    r.policy_kind::<LinearGaussian>("LinearGaussian", "linear_gaussian");
    r.policy_kind::<CrkrPolicy>("CrkrPolicy", "crkr");
    r.func(
        "linear_gaussian",
        "linear_gaussian(#{ mean, std, cov, context_dim, features, gain }) -> LinearGaussian",
        "π(θ|s) = N(a + Aφ(s), Σ): mean = a, gain = A (default 0), std (scalar/vector) or cov (default I)",
        |m: Map| -> RResult<LinearGaussian> { guard(|| linear_gaussian(&m)) },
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
    r.display(
        "p",
        "how a LinearGaussian prints",
        |p: &mut LinearGaussian| {
            format!(
                "LinearGaussian(dim θ = {}, context_dim = {}, features = {}, entropy = {:.4})",
                p.dim(),
                LinearGaussian::context_dim(p),
                p.features().name(),
                p.entropy()
            )
        },
        |p: &mut LinearGaussian| format!("LinearGaussian(dim θ = {})", p.dim()),
    );

    r.func(
        "cov",
        "k.cov(s) -> Matrix",
        "the CrKR exploration covariance at s (diagonal)",
        |p: &mut CrkrPolicy, s: Dynamic| -> RResult<Matrix> {
            guard(|| Ok(p.cov(&context_of(p, &s)?)?))
        },
    );
    r.func(
        "len",
        "k.len() -> int",
        "the number of samples the CrKR policy holds",
        |p: &mut CrkrPolicy| -> i64 { p.len() as i64 },
    );
    r.display(
        "p",
        "how a CrkrPolicy prints",
        |p: &mut CrkrPolicy| {
            format!(
                "CrkrPolicy(dim θ = {}, {} samples)",
                Policy::dim(p),
                p.len()
            )
        },
        |p: &mut CrkrPolicy| format!("CrkrPolicy({} samples)", p.len()),
    );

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
    r.display(
        "s",
        "how a Samples prints",
        |s: &mut Samples| {
            format!(
                "Samples({} × (s: {}, θ: {}))",
                s.len(),
                s.context_dim(),
                s.param_dim()
            )
        },
        |s: &mut Samples| format!("Samples({})", s.len()),
    );
}

fn register_learners(r: &mut Registrar) {
    r.ty::<LearnerValue>("Learner");
    r.func(
        "reps",
        "reps(#{ epsilon, features, ridge, min_eig, shrink, entropy_loss }) -> Learner",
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
        "rwr(#{ temperature, ridge, min_eig, shrink, entropy_loss }) -> Learner",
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
    let env = r.env();
    r.func(
        "update",
        "learner.update(policy, samples) -> policy",
        "one policy update from samples drawn from the policy (the learner keeps its state)",
        move |l: &mut LearnerValue, p: Dynamic, s: Dynamic| -> RResult<Dynamic> {
            guard(|| {
                let policy = policy_arg(&env, &p, "update: the policy")?;
                let s = s
                    .try_cast::<Samples>()
                    .ok_or_else(|| err("update: the second argument must be samples(...)"))?;
                s.check_dims(policy.context_dim(), policy.dim())?;
                // Outside the learning loop: no task, a stream from the runtime generator.
                let mut rng = crate::rng::from_seed(env.next_seed());
                let new = l.0.update(
                    policy.as_ref(),
                    &Batch::from_samples(s),
                    &mut UpdateContext::detached(&mut rng),
                )?;
                policy_value(&env, new.as_ref())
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
    r.display(
        "l",
        "how a LearnerValue prints",
        |l: &mut LearnerValue| l.0.name(),
        |l: &mut LearnerValue| l.0.name(),
    );
}
