//! Bindings of Gaussian-process regression (model::gp): `gp_fit` and the
//! GP's methods `predict`, `sample`, `log_likelihood`, `hyper`.
//!
//! Points: a Matrix or an array of rows is many points; a Vector or an
//! array of numbers is one point of d numbers, except for a GP of one input,
//! whose point is one number (so a Vector there is many points, as
//! `linspace` gives them). One point gives numbers back (a float per output
//! for one output, a Vector of the outputs for several); many points give a
//! Vector (one output) or a Matrix with a column per output.

use super::core::{err, guard, num, type_name, Opts, RResult, Registrar, ScriptEnv};
use crate::math::{Matrix, Vector};
use crate::model::gp::{Gp, GpOptions, Hyper, Mean, Sparse};
use rhai::{Array, Dynamic, Map};

const FIT_KEYS: &[&str] = &[
    "kernel",
    "sparse",
    "inducing",
    "sparse_above",
    "restarts",
    "hyper_subset",
    "max_iterations",
    "noise_floor",
    "seed",
    "hyper",
    "start",
    "mean",
];

/// Numbers (an array or a Vector) as a column: n points of one input, or
/// n targets of one output.
fn numbers(d: &Dynamic) -> Option<Vector> {
    if let Some(v) = d.read_lock::<Vector>() {
        return Some(v.clone());
    }
    let a = d.read_lock::<Array>()?;
    if a.is_empty() || !a.iter().all(|x| x.is_float() || x.is_int()) {
        return None;
    }
    Some(Vector::from_iterator(
        a.len(),
        a.iter().map(|x| {
            x.as_float()
                .unwrap_or_else(|_| x.as_int().unwrap_or(0) as f64)
        }),
    ))
}

/// A data matrix with a row per point: a Matrix, an array of rows, or
/// numbers (one column).
fn rows_arg(d: &Dynamic, what: &str) -> RResult<Matrix> {
    if let Some(v) = numbers(d) {
        return Ok(Matrix::from_column_slice(v.len(), 1, v.as_slice()));
    }
    super::core::matrix(d, what).map_err(|_| {
        err(format!(
            "{what} must be a Matrix, an array of rows or an array of numbers, got {}",
            type_name(d)
        ))
    })
}

fn hyper_arg(d: &Dynamic, what: &str) -> RResult<Hyper> {
    let m = d.read_lock::<Map>().map(|m| m.clone()).ok_or_else(|| {
        err(format!(
            "{what} must be a map #{{ lengthscales, signal_std, noise_std }}, got {}",
            type_name(d)
        ))
    })?;
    let o = Opts::new(&m, what, &["lengthscales", "signal_std", "noise_std"])?;
    let need = |k: &str| err(format!("{what}: `{k}` is required"));
    Ok(Hyper {
        lengthscales: o
            .vector_opt("lengthscales")?
            .ok_or_else(|| need("lengthscales"))?,
        signal_std: o.f64_opt("signal_std")?.ok_or_else(|| need("signal_std"))?,
        noise_std: o.f64_opt("noise_std")?.ok_or_else(|| need("noise_std"))?,
    })
}

fn fit(env: &ScriptEnv, x: &Dynamic, y: &Dynamic, m: &Map) -> RResult<Gp> {
    let o = Opts::new(m, "gp_fit", FIT_KEYS)?;
    o.choice("kernel", &["ard_se"], "ard_se")?;
    let d = GpOptions::default();
    let sparse = match o.get("sparse") {
        None => Sparse::Auto,
        Some(v) if v.is_bool() => {
            if v.as_bool().unwrap_or(false) {
                Sparse::Always
            } else {
                Sparse::Never
            }
        }
        Some(v) if v.clone().into_string().ok().as_deref() == Some("auto") => Sparse::Auto,
        Some(v) => {
            return Err(err(format!(
                "gp_fit: option `sparse` must be true, false or \"auto\", got {}",
                type_name(v)
            )))
        }
    };
    let opts = GpOptions {
        restarts: o.usize("restarts", d.restarts)?,
        sparse_above: o.usize("sparse_above", d.sparse_above)?,
        inducing: o.usize("inducing", d.inducing)?,
        hyper_subset: o.usize("hyper_subset", d.hyper_subset)?,
        max_iterations: o.usize("max_iterations", d.max_iterations)?,
        seed: env.seed_from(&o, "seed")?,
        noise_floor: o.f64("noise_floor", d.noise_floor)?,
        sparse,
        mean: Some(
            match o
                .choice("mean", &["constant", "linear"], "constant")?
                .as_str()
            {
                "linear" => Mean::Linear,
                _ => Mean::Constant,
            },
        ),
    };
    // Restarts and iterations multiply the cost: refuse absurd counts
    // before spending minutes on them.
    if opts.restarts > 1000 || opts.max_iterations > 100_000 {
        return Err(err(format!(
            "gp_fit: at most 1000 restarts and 100000 max_iterations, got {} and {}",
            opts.restarts, opts.max_iterations
        )));
    }
    let inputs = rows_arg(x, "gp_fit: inputs")?;
    let targets = rows_arg(y, "gp_fit: targets")?;
    let hypers = |key: &str| -> RResult<Option<Vec<Hyper>>> {
        let Some(h) = o.get(key) else {
            return Ok(None);
        };
        let hs = if let Some(a) = h.read_lock::<Array>() {
            a.iter()
                .enumerate()
                .map(|(i, h)| hyper_arg(h, &format!("gp_fit: option `{key}`[{i}]")))
                .collect::<RResult<Vec<_>>>()?
        } else {
            vec![hyper_arg(h, &format!("gp_fit: option `{key}`"))?]
        };
        Ok(Some(hs))
    };
    match (hypers("hyper")?, hypers("start")?) {
        (Some(_), Some(_)) => Err(err(
            "gp_fit: give `hyper` (fixed hyper-parameters) or `start` (where the fit starts), not both",
        )),
        (Some(hs), None) => Ok(Gp::with_hyper(&inputs, &targets, &hs, &opts)?),
        (None, Some(hs)) => Ok(Gp::fit_from(&inputs, &targets, &opts, &hs)?),
        (None, None) => Ok(Gp::fit(&inputs, &targets, &opts)?),
    }
}

/// Query points, and whether they were one point.
fn query(g: &Gp, x: &Dynamic, what: &str) -> RResult<(Matrix, bool)> {
    let d = g.input_dim();
    if x.is_float() || x.is_int() {
        if d != 1 {
            return Err(err(format!(
                "{what}: a GP of {d} inputs needs points of {d} numbers, got one number"
            )));
        }
        return Ok((Matrix::from_element(1, 1, num(x, what)?), true));
    }
    if let Some(v) = numbers(x) {
        if d == 1 {
            return Ok((Matrix::from_column_slice(v.len(), 1, v.as_slice()), false));
        }
        if v.len() != d {
            return Err(err(format!(
                "{what}: a point of this GP has {d} numbers, got {} (many points go as rows of a Matrix or an array of rows)",
                v.len()
            )));
        }
        return Ok((Matrix::from_row_slice(1, d, v.as_slice()), true));
    }
    let m = super::core::matrix(x, what)?;
    if m.nrows() == 0 && m.ncols() == 0 {
        return Ok((Matrix::zeros(0, d), false));
    }
    Ok((m, false))
}

/// Results in the shape the query asked for (see the module documentation).
fn shaped(values: Matrix, one: bool) -> Dynamic {
    match (one, values.ncols()) {
        (true, 1) => Dynamic::from_float(values[(0, 0)]),
        (true, _) => Dynamic::from(values.row(0).transpose()),
        (false, 1) => Dynamic::from(values.column(0).into_owned()),
        (false, _) => Dynamic::from(values),
    }
}

fn predict(g: &Gp, x: &Dynamic) -> RResult<Map> {
    let (q, one) = query(g, x, "predict: x")?;
    let (mean, var) = g.predict(&q)?;
    let mut m = Map::new();
    m.insert("mean".into(), shaped(mean, one));
    m.insert("variance".into(), shaped(var, one));
    Ok(m)
}

fn sample(env: &ScriptEnv, g: &Gp, x: &Dynamic, m: &Map) -> RResult<Dynamic> {
    let o = Opts::new(m, "sample", &["seed", "joint"])?;
    let joint = o.bool("joint", false)?;
    let (q, one) = query(g, x, "sample: xs")?;
    let s = match o.seed_opt("seed")? {
        Some(seed) => g.sample(&q, joint, &mut crate::rng::from_seed(seed))?,
        None => env.with_rng(|r| g.sample(&q, joint, r))?,
    };
    Ok(shaped(s, one))
}

fn hyper_value(g: &Gp) -> Dynamic {
    let maps: Vec<Dynamic> = g
        .hyper()
        .into_iter()
        .map(|h| {
            let mut m = Map::new();
            m.insert("lengthscales".into(), Dynamic::from(h.lengthscales));
            m.insert("signal_std".into(), Dynamic::from_float(h.signal_std));
            m.insert("noise_std".into(), Dynamic::from_float(h.noise_std));
            Dynamic::from_map(m)
        })
        .collect();
    if maps.len() == 1 {
        maps.into_iter().next().unwrap_or(Dynamic::UNIT)
    } else {
        Dynamic::from_array(maps)
    }
}

/// Register Gaussian-process regression.
pub(super) fn register(r: &mut Registrar) {
    r.domain("Gaussian processes");
    r.ty::<Gp>("GP").saveable_checked::<Gp>("GP", Gp::validate);
    let env = r.env();
    r.func(
        "gp_fit",
        "gp_fit(inputs, targets, #{ kernel, sparse, inducing, sparse_above, restarts, hyper_subset, max_iterations, noise_floor, seed, hyper, start, mean }) -> GP",
        "GP regression, one GP per target column: inputs a Matrix or array of rows (numbers: one input), targets a Vector/array (one output) or Matrix/array of rows; kernel \"ard_se\" (σ_f² exp(−½ Σ (x_d − x'_d)²/ℓ_d²), the only one); hyper-parameters by marginal likelihood (L-BFGS from the data-driven start and restarts (1) random ones, each for 10 iterations, the best continued to max_iterations (50); σ_n ≥ noise_floor (1e-2) × the target's std, on a seeded subset of hyper_subset (500) points), or fixed by hyper: #{ lengthscales, signal_std, noise_std } (an array of them for several outputs); start: hyper-parameters of the same form (e.g. an earlier fit's g.hyper()) to refit from, one L-BFGS run from there instead of the starts and restarts; sparse true | false | \"auto\" (FITC above sparse_above = 1000 points with inducing = 200 farthest-point inducing inputs); mean \"constant\" (the targets' mean) | \"linear\" (a least-squares line [1, x]ᵀβ, the GP on its residual, so that predictions beyond the data follow the line; from 2(d + 1) points, below that constant; hyper() then describes the residual's GP)",
        move |x: Dynamic, y: Dynamic, m: Map| -> RResult<Gp> { guard(|| fit(&env, &x, &y, &m)) },
    );
    let env = r.env();
    r.func(
        "gp_fit",
        "gp_fit(inputs, targets) -> GP",
        "a GP with default options (see gp_fit with options)",
        move |x: Dynamic, y: Dynamic| -> RResult<Gp> { guard(|| fit(&env, &x, &y, &Map::new())) },
    );
    r.func(
        "predict",
        "g.predict(x) -> #{ mean, variance }",
        "the posterior mean and latent variance (without noise; add hyper().noise_std²) at x: one point (d numbers; a number for one input) gives floats (Vectors over outputs for several), many points (Matrix or array of rows; a Vector for one input) give Vectors (Matrices with a column per output)",
        |g: &mut Gp, x: Dynamic| -> RResult<Map> { guard(|| predict(g, &x)) },
    );
    let env = r.env();
    r.func(
        "sample",
        "g.sample(xs, #{ seed, joint }) -> Vector",
        "draws of the latent function at xs (shaped as predict's mean): joint false (default) draws each point from its own marginal, joint true from the points' joint posterior; seed (default: the runtime generator)",
        move |g: &mut Gp, x: Dynamic, m: Map| -> RResult<Dynamic> { guard(|| sample(&env, g, &x, &m)) },
    );
    let env = r.env();
    r.func(
        "sample",
        "g.sample(xs) -> Vector",
        "per-point draws of the latent function at xs from the runtime generator",
        move |g: &mut Gp, x: Dynamic| -> RResult<Dynamic> {
            guard(|| sample(&env, g, &x, &Map::new()))
        },
    );
    r.func(
        "log_likelihood",
        "g.log_likelihood() -> float",
        "log p(y | X, hyper-parameters) of the training targets in their units, summed over outputs (FITC's approximation when sparse)",
        |g: &mut Gp| -> f64 { g.log_likelihood() },
    );
    r.func(
        "hyper",
        "g.hyper() -> #{ lengthscales, signal_std, noise_std }",
        "the hyper-parameters in the data's units: lengthscales a Vector (one per input, in its units), signal_std and noise_std in the target's units; an array of such maps for several outputs",
        |g: &mut Gp| -> Dynamic { hyper_value(g) },
    );
    r.func(
        "len",
        "g.len() -> int",
        "the number of training points",
        |g: &mut Gp| -> i64 { g.len() as i64 },
    );
    r.func(
        "is_sparse",
        "g.is_sparse() -> bool",
        "true when the GP is FITC-sparse rather than exact",
        |g: &mut Gp| -> bool { g.is_sparse() },
    );
    r.display(
        "g",
        "how a GP prints",
        |g: &mut Gp| {
            format!(
                "GP({} points, {} inputs → {} output{}, {}{})",
                g.len(),
                g.input_dim(),
                g.output_dim(),
                if g.output_dim() == 1 { "" } else { "s" },
                if g.is_sparse() { "FITC" } else { "exact" },
                if g.mean() == Mean::Linear {
                    ", linear mean"
                } else {
                    ""
                }
            )
        },
        |g: &mut Gp| format!("GP({} points)", g.len()),
    );
}
