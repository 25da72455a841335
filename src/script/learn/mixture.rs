//! Bindings of learning to select: the mixture policy (`mixture`,
//! `mixture_around` and its methods) and the HiREPS learner (`hireps`).

use super::super::core::{err, guard, num, type_name, vector, Opts, RResult, Registrar, ScriptEnv};
use super::super::kinds::context_of;
use super::{features_arg, ml_opts_from, with_ml_keys, LearnerValue};
use crate::learn::hireps::{Hireps, Kappa, DEFAULT_EM_ITERATIONS, DEFAULT_KAPPA};
use crate::math::features::Features;
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::mixture::{Gating, Mixture};
use crate::policy::Policy;
use rhai::{Array, Dynamic, Map};

/// The options of `mixture(options, ...)`: an array of linear_gaussian policies.
fn options_arg(d: &Dynamic) -> RResult<Vec<LinearGaussian>> {
    let arr = d.clone().into_array().map_err(|_| {
        err(format!(
            "mixture: the options must be an array of linear_gaussian policies, got {}",
            type_name(d)
        ))
    })?;
    if arr.is_empty() {
        return Err(err(
            "mixture: needs at least one option, got an empty array",
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            x.clone().try_cast::<LinearGaussian>().ok_or_else(|| {
                err(format!(
                    "mixture: option {i} must be a linear_gaussian policy, got {}",
                    type_name(x)
                ))
            })
        })
        .collect()
}

fn make_mixture(options: &Dynamic, m: &Map) -> RResult<Mixture> {
    let o = Opts::new(m, "mixture", &["gating", "features"])?;
    let options = options_arg(options)?;
    let d = options[0].context_dim();
    let features = o
        .get("features")
        .map(|f| features_arg(f, "mixture: option `features`"))
        .transpose()?;
    let k = options.len();
    let gating = match o.get("gating") {
        Some(g) if g.is_array() => Gating::Prior {
            priors: o
                .floats_opt("gating")?
                .ok_or_else(|| err("mixture: `gating` must be an array of numbers"))?,
        },
        Some(g) => match g.clone().into_string().ok().as_deref() {
            Some("prior") => Gating::Prior {
                priors: vec![1.0 / k as f64; k],
            },
            Some("softmax") => {
                let f = features.unwrap_or(Features::Linear);
                let cols = 1 + f.dim(d);
                Gating::Softmax {
                    features: f,
                    weights: crate::math::Matrix::zeros(k, cols),
                }
            }
            _ => {
                return Err(err(format!(
                "mixture: `gating` must be \"prior\", \"softmax\" or an array of priors, got {}",
                type_name(g)
            )))
            }
        },
        None => return Ok(Mixture::uniform(options, features)?),
    };
    Ok(Mixture::new(options, gating)?)
}

fn make_around(env: &ScriptEnv, p: &Dynamic, m: &Map) -> RResult<Mixture> {
    let policy = p.clone().try_cast::<LinearGaussian>().ok_or_else(|| {
        err(format!(
            "mixture_around: the policy must be a linear_gaussian, got {}",
            type_name(p)
        ))
    })?;
    let o = Opts::new(m, "mixture_around", &["options", "spread", "seed"])?;
    let n = o.usize("options", 15)?;
    if n == 0 {
        return Err(err("mixture_around: `options` must be at least 1, got 0"));
    }
    crate::memory::check(
        "mixture_around(options)",
        &[n, policy.dim(), policy.dim().max(1)],
        8,
    )?;
    let spread = o.f64("spread", 1.0)?;
    let mut rng = crate::rng::from_seed(env.seed_from(&o, "seed")?);
    Ok(Mixture::around(&policy, n, spread, &mut rng)?)
}

fn make_hireps(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(
        m,
        "hireps",
        &with_ml_keys(&[
            "epsilon",
            "kappa",
            "kappa_mode",
            "features",
            "em_iterations",
            "prune_below",
            "sampling",
            "gating_step",
        ]),
    )?;
    let sampling = o.choice("sampling", &["balanced", "gating"], "gating")?;
    let mode = o.choice("kappa_mode", &["relative", "absolute"], "relative")?;
    let default = match DEFAULT_KAPPA {
        Kappa::Absolute(k) | Kappa::Relative(k) => k,
    };
    let k = o.f64("kappa", default)?;
    let kappa = if mode == "absolute" {
        Kappa::Absolute(k)
    } else {
        Kappa::Relative(k)
    };
    let features = o
        .get("features")
        .map(|d| features_arg(d, "hireps: option `features`"))
        .transpose()?;
    // A variance floor per option (1e-8 rather than the fit's 1e-10): an
    // option that takes few samples would otherwise collapse onto them.
    let ml = ml_opts_from(
        &o,
        WeightedMl {
            min_eig: 1e-8,
            ..WeightedMl::default()
        },
    )?;
    Ok(LearnerValue(Box::new(
        Hireps::new(
            o.f64("epsilon", 1.0)?,
            kappa,
            features,
            o.usize("em_iterations", DEFAULT_EM_ITERATIONS)?,
            o.f64("prune_below", 0.001)?,
            ml,
        )?
        .with_balanced_sampling(sampling == "balanced")
        .with_gating_step(
            o.get("gating_step")
                .map(|_| o.f64("gating_step", 0.0))
                .transpose()?,
        )?,
    )))
}

fn floats(v: Vec<f64>) -> Array {
    v.into_iter().map(Dynamic::from_float).collect()
}

fn sample_map(env: &ScriptEnv, p: &Mixture, s: &Dynamic) -> RResult<Map> {
    let s = context_of(p, s)?;
    let (th, o) = env.with_rng(|g| p.sample_option(&s, g))?;
    let mut m = Map::new();
    m.insert("theta".into(), Dynamic::from(th));
    m.insert("option".into(), Dynamic::from_int(o as i64));
    Ok(m)
}

/// Register the mixture policy and HiREPS.
pub(super) fn register(r: &mut Registrar) {
    r.policy_kind_with::<Mixture>("Mixture", "mixture", false);
    r.func(
        "mixture",
        "mixture(options, #{ gating, features }) -> Mixture",
        "π(θ|s) = Σ_o π(o|s) π(θ|s,o) over an array of linear_gaussian options; gating \"prior\" (context-free, uniform; default without context), an array of priors, or \"softmax\" of [1, φ(s)] with features (default \"linear\"; default with a context)",
        |o: Dynamic, m: Map| -> RResult<Mixture> { guard(|| make_mixture(&o, &m)) },
    );
    r.func(
        "mixture",
        "mixture(options) -> Mixture",
        "a uniform mixture of the options",
        |o: Dynamic| -> RResult<Mixture> { guard(|| make_mixture(&o, &Map::new())) },
    );
    let env = r.env();
    r.func(
        "mixture_around",
        "mixture_around(policy, #{ options, spread, seed }) -> Mixture",
        "options (default 15) with the linear_gaussian's Σ and gain, offsets a + spread·Lε (Σ = LLᵀ, spread 1), uniform gating",
        move |p: Dynamic, m: Map| -> RResult<Mixture> { guard(|| make_around(&env, &p, &m)) },
    );
    let env = r.env();
    r.func(
        "sample",
        "m.sample(s) -> #{ theta, option }  (Mixture)",
        "a draw: the option o ~ π(o|s) (0-based), then θ ~ π(θ|s,o), from the runtime generator",
        move |p: &mut Mixture, s: Dynamic| -> RResult<Map> { guard(|| sample_map(&env, p, &s)) },
    );
    let env = r.env();
    r.func(
        "sample",
        "m.sample() -> #{ theta, option }  (Mixture)",
        "a draw of a non-contextual mixture",
        move |p: &mut Mixture| -> RResult<Map> { guard(|| sample_map(&env, p, &Dynamic::UNIT)) },
    );
    r.func(
        "responsibilities",
        "m.responsibilities(s, theta) -> array",
        "p(o|s,θ) ∝ π(o|s) π(θ|s,o) for every option (s = () without context)",
        |p: &mut Mixture, s: Dynamic, th: Dynamic| -> RResult<Array> {
            guard(|| {
                let s = context_of(p, &s)?;
                let th = vector(&th, "responsibilities: theta")?;
                if th.len() != Policy::dim(p) {
                    return Err(err(format!(
                        "responsibilities: expected θ of dimension {}, got {}",
                        Policy::dim(p),
                        th.len()
                    )));
                }
                Ok(floats(p.responsibilities(&s, &th)?))
            })
        },
    );
    r.func(
        "options",
        "m.options() -> array",
        "the live options, each a linear_gaussian",
        |p: &mut Mixture| -> Array { p.options().iter().cloned().map(Dynamic::from).collect() },
    );
    r.func(
        "priors",
        "m.priors() -> array",
        "the options' gating probabilities π(o) (a softmax gating's at s = 0)",
        |p: &mut Mixture| -> RResult<Array> { guard(|| Ok(floats(p.mass(None)?))) },
    );
    r.func(
        "priors",
        "m.priors(s) -> array",
        "the gating probabilities π(o|s) at context s",
        |p: &mut Mixture, s: Dynamic| -> RResult<Array> {
            guard(|| Ok(floats(p.priors(&context_of(p, &s)?)?)))
        },
    );
    r.func(
        "prune",
        "m.prune(threshold) -> Mixture",
        "the mixture without the options whose π(o) (see priors()) is below threshold, priors renormalised; the most probable option stays",
        |p: &mut Mixture, t: Dynamic| -> RResult<Mixture> {
            guard(|| Ok(p.prune(num(&t, "prune: threshold")?, None)?))
        },
    );
    r.func(
        "len",
        "m.len() -> int",
        "the number of live options",
        |p: &mut Mixture| -> i64 { p.len() as i64 },
    );
    r.display(
        "m",
        "how a Mixture prints",
        |p: &mut Mixture| {
            let pri = p.mass(None).unwrap_or_default();
            let pri: Vec<String> = pri.iter().map(|x| format!("{x:.3}")).collect();
            format!(
                "Mixture({} options, dim θ = {}, context_dim = {}, priors [{}])",
                p.len(),
                Policy::dim(p),
                Policy::context_dim(p),
                pri.join(", ")
            )
        },
        |p: &mut Mixture| format!("Mixture({} options)", p.len()),
    );
    r.func(
        "hireps",
        "hireps(#{ epsilon, kappa, kappa_mode, features, em_iterations, prune_below, sampling, gating_step, ridge, min_eig, shrink, entropy_loss }) -> Learner",
        "HiREPS (learning to select) for mixture policies: KL bound epsilon (1), entropy bound kappa (0.95) of the responsibilities, relative to their current mean entropy (kappa_mode \"relative\", default) or in nats (\"absolute\"); em_iterations 1, options deleted below prune_below 0.001, min_eig the options' variance floor (1e-8); sampling \"gating\" (default) or \"balanced\" (batches draw the options in turn and the update is importance-weighted back to the mixture); gating_step δ (off by default): no option's prior changes by more than a factor e^±δ per update",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_hireps(&m)) },
    );
    r.func(
        "hireps",
        "hireps() -> Learner",
        "HiREPS with default options",
        || -> RResult<LearnerValue> { guard(|| make_hireps(&Map::new())) },
    );
}
