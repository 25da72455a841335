//! Script bindings for ProMPs (`promp_fit`, queries, `condition`, `*`,
//! `coactivate`, `blend`, `sigmoid`) and trajectory distributions; the
//! stochastic feedback controller's bindings are in `promp/controller.rs`,
//! `plot_promp` in `promp/plot.rs`. Thin adapters: arguments are checked and
//! converted here, the work happens in `primitives::promp*`.

mod controller;
mod handover;
mod plot;

use super::core::{
    array_of, count, err, guard, matrix_or_scalar, num, type_name, vector, vector_owned, Opts,
    RResult, Registrar,
};
use crate::math::{Matrix, Vector};
use crate::primitives::controller::FeedbackController;
use crate::primitives::promp::ProMp;
use crate::primitives::promp_fit::{fit, FitMethod, FitOptions};
use crate::primitives::promp_ops::{blend, Accuracy, ViaPoint};
use crate::primitives::trajdist::TrajDist;
use crate::primitives::trajectory::Trajectory;
use rhai::{Array, Dynamic, FnPtr, Map, NativeCallContext};

/// A time-varying activation α(t) = offset + Σ_j s_j σ((t − t0_j)/w_j), built
/// from `sigmoid(t0, width)` with `+`, `-` and `*` by numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Activation {
    offset: f64,
    terms: Vec<(f64, f64, f64)>,
}

impl Activation {
    /// α(t).
    pub fn at(&self, t: f64) -> f64 {
        self.offset
            + self
                .terms
                .iter()
                .map(|(s, t0, w)| s / (1.0 + (-(t - t0) / w).exp()))
                .sum::<f64>()
    }
    fn scaled(&self, c: f64) -> Self {
        Activation {
            offset: self.offset * c,
            terms: self
                .terms
                .iter()
                .map(|(s, t0, w)| (s * c, *t0, *w))
                .collect(),
        }
    }
    fn plus(&self, other: &Activation) -> Self {
        let mut terms = self.terms.clone();
        terms.extend(other.terms.iter().copied());
        Activation {
            offset: self.offset + other.offset,
            terms,
        }
    }
    fn constant(c: f64) -> Self {
        Activation {
            offset: c,
            terms: Vec::new(),
        }
    }
}

fn times_of(d: &Dynamic, what: &str) -> RResult<Vec<f64>> {
    with_times(d, what, |ts| Ok(ts.to_vec()))
}

/// Run `f` on a time grid given as a Vector (borrowed in place, no copy) or
/// an array of numbers.
fn with_times<R>(d: &Dynamic, what: &str, f: impl FnOnce(&[f64]) -> RResult<R>) -> RResult<R> {
    if let Some(v) = d.read_lock::<Vector>() {
        return f(v.as_slice());
    }
    f(vector(d, what)?.as_slice())
}

/// Run `f` on the trajectories of a script array, borrowed in place.
fn with_demos<R>(demos: &Array, f: impl FnOnce(&[&Trajectory]) -> RResult<R>) -> RResult<R> {
    let locks = demos
        .iter()
        .enumerate()
        .map(|(i, x)| {
            x.read_lock::<Trajectory>().ok_or_else(|| {
                err(format!(
                    "promp_fit: demos[{i}] must be a Trajectory, got {}",
                    type_name(x)
                ))
            })
        })
        .collect::<RResult<Vec<_>>>()?;
    let refs: Vec<&Trajectory> = locks.iter().map(|l| &**l).collect();
    f(&refs)
}

fn to_array<T: Clone + Send + Sync + 'static>(xs: Vec<T>) -> Array {
    xs.into_iter().map(Dynamic::from).collect()
}

fn fit_opts(o: &Opts) -> RResult<FitOptions> {
    let d = FitOptions::default();
    let method = match o.choice("method", &["lsq", "em"], "lsq")?.as_str() {
        "em" => FitMethod::Em,
        _ => FitMethod::Lsq,
    };
    // `prior` and `iterations` steer EM only: with least squares they would
    // be dropped without a word.
    if method == FitMethod::Lsq {
        if let Some(k) = ["prior", "iterations"].into_iter().find(|k| o.has(k)) {
            return Err(err(format!(
                "promp_fit: option `{k}` applies to method: \"em\" only (the least-squares fit has no prior and no iterations)"
            )));
        }
    }
    let iterations = o.usize("iterations", d.iterations)?;
    if iterations == 0 {
        return Err(err(
            "promp_fit: option `iterations` must be at least 1, got 0",
        ));
    }
    let ridge = o.f64("ridge", d.ridge)?;
    if !(ridge.is_finite() && ridge >= 0.0) {
        return Err(err(format!(
            "promp_fit: option `ridge` must be a non-negative number, got {ridge}"
        )));
    }
    Ok(FitOptions {
        basis: o.usize("basis", d.basis)?,
        width: if o.has("width") {
            Some(o.positive("width", 1.0)?)
        } else {
            None
        },
        ridge,
        method,
        noise: if o.has("noise") {
            Some(o.positive("noise", 1.0)?)
        } else {
            None
        },
        prior: o.f64("prior", d.prior)?,
        iterations,
    })
}

fn accuracy(d: &Dynamic, m: usize) -> RResult<Accuracy> {
    if d.is::<f64>() || d.is::<i64>() {
        Ok(Accuracy::Scalar(num(d, "sigma")?))
    } else {
        Ok(Accuracy::Matrix(matrix_or_scalar(d, m, "sigma")?))
    }
}

/// DOF indices from an array (or Vector) of whole numbers from 0: a negative
/// or fractional entry is an error, never rounded or clamped to a DOF that
/// was not asked for. (Whether each index exists is checked where the DOF
/// count is known.)
pub(super) fn dof_indices(d: &Dynamic, what: &str) -> RResult<Vec<usize>> {
    vector(d, what)?
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            if x.fract() == 0.0 && x >= 0.0 && x <= u32::MAX as f64 {
                Ok(x as usize)
            } else {
                Err(err(format!(
                    "{what} must hold DOF indices (whole numbers from 0), got {x} at position {i}"
                )))
            }
        })
        .collect()
}

fn via_point(p: &ProMp, map: &Map) -> RResult<ViaPoint> {
    let o = Opts::new(map, "condition", &["pos", "vel", "dofs", "sigma"])?;
    let dofs = o
        .get("dofs")
        .map(|d| dof_indices(d, "condition: option `dofs`"))
        .transpose()?;
    let pos = o.vector_opt("pos")?;
    let vel = o.vector_opt("vel")?;
    let per = dofs.as_ref().map(|d| d.len()).unwrap_or(p.dof());
    let m = per * (pos.is_some() as usize + vel.is_some() as usize);
    let sigma = match o.get("sigma") {
        None => Accuracy::Scalar(1e-6),
        Some(d) => accuracy(d, m)?,
    };
    Ok(ViaPoint {
        dofs,
        pos,
        vel,
        sigma,
    })
}

/// Evaluate one activation (closure, `sigmoid(...)` expression or number) at every time.
fn activation_values(
    ctx: &NativeCallContext,
    a: &Dynamic,
    times: &[f64],
    i: usize,
) -> RResult<Vec<f64>> {
    if let Some(f) = a.clone().try_cast::<FnPtr>() {
        times
            .iter()
            .map(|&t| {
                let v: Dynamic = f.call_within_context(ctx, (t,))?;
                num(&v, &format!("activation {i} at t = {t}"))
            })
            .collect()
    } else if let Some(s) = a.clone().try_cast::<Activation>() {
        Ok(times.iter().map(|&t| s.at(t)).collect())
    } else if a.is::<f64>() || a.is::<i64>() {
        let c = num(a, "activation")?;
        Ok(vec![c; times.len()])
    } else {
        Err(err(format!(
            "activation {i} must be a closure |t| ..., a sigmoid(...) expression or a number, got {}",
            type_name(a)
        )))
    }
}

fn promps(d: &Dynamic, what: &str) -> RResult<Vec<ProMp>> {
    array_of::<ProMp>(d, what, "ProMP")
}

/// `blend` on the grid of `o` (`times`, or `steps` over the first ProMP's
/// duration); shared with `handover` (promp/handover.rs), whose options map
/// names the function in the errors.
fn blend_impl(
    ctx: &NativeCallContext,
    ps: &Dynamic,
    acts: &Dynamic,
    o: &Opts,
) -> RResult<TrajDist> {
    let f = o.func();
    let ps = promps(ps, &format!("{f}: ProMPs"))?;
    let acts = acts.clone().try_cast::<Array>().ok_or_else(|| {
        err(format!(
            "{f}: activations must be an array, got {}",
            type_name(acts)
        ))
    })?;
    if o.has("times") && o.has("steps") {
        return Err(err(format!(
            "{f}: give either `times` (the grid itself) or `steps` (a grid of steps + 1 times over the first ProMP's duration), not both"
        )));
    }
    let times = match o.get("times") {
        Some(d) => times_of(d, &format!("{f}: option `times`"))?,
        None => {
            let p0 = ps
                .first()
                .ok_or_else(|| err(format!("{f} needs at least one ProMP, got none")))?;
            let steps = o.usize("steps", 100)?;
            // The distribution keeps a mean and a covariance per time.
            let dof = p0.dof();
            crate::memory::check(
                &format!("{f}(..., #{{ steps }})"),
                &[steps.saturating_add(1), dof.saturating_mul(dof + 1)],
                8,
            )?;
            p0.default_times(steps)
        }
    };
    let vals = acts
        .iter()
        .enumerate()
        .map(|(i, a)| activation_values(ctx, a, &times, i))
        .collect::<RResult<Vec<_>>>()?;
    Ok(blend(&ps, &vals, &times)?)
}

/// Register the ProMP domain.
pub fn register(r: &mut Registrar) {
    r.domain("ProMP");
    r.ty::<ProMp>("ProMP")
        .ty::<TrajDist>("TrajDist")
        .ty::<FeedbackController>("Controller")
        .ty::<Activation>("Activation");
    r.saveable_checked::<ProMp>("ProMP", ProMp::validate)
        .saveable_checked::<TrajDist>("TrajDist", TrajDist::validate)
        .saveable_checked::<FeedbackController>("Controller", FeedbackController::validate);

    r.func(
        "promp_fit",
        "promp_fit(demos, #{ basis, width, ridge, method: \"lsq\"|\"em\", noise, prior, iterations }) -> ProMP",
        "learn one joint weight Gaussian over all DOFs from demonstrations (time normalised per demo)",
        |demos: Dynamic, opts: Map| -> RResult<ProMp> {
            guard(|| {
                let o = Opts::new(&opts, "promp_fit", &["basis", "width", "ridge", "method", "noise", "prior", "iterations"])?;
                let demos = array_of::<Trajectory>(&demos, "promp_fit: demos", "Trajectory")?;
                Ok(fit(&demos, &fit_opts(&o)?)?)
            })
        },
    );
    // The same two, for a variable holding an array: Rhai then passes the
    // array by reference, and the demonstrations are read in place instead of
    // being copied twice (once into the argument, once out of the Dynamics).
    r.overload(
        "promp_fit",
        |demos: &mut Array, opts: Map| -> RResult<ProMp> {
            guard(|| {
                let o = Opts::new(
                    &opts,
                    "promp_fit",
                    &[
                        "basis",
                        "width",
                        "ridge",
                        "method",
                        "noise",
                        "prior",
                        "iterations",
                    ],
                )?;
                with_demos(demos, |d| Ok(fit(d, &fit_opts(&o)?)?))
            })
        },
    );
    r.overload("promp_fit", |demos: &mut Array| -> RResult<ProMp> {
        guard(|| with_demos(demos, |d| Ok(fit(d, &FitOptions::default())?)))
    });
    r.func(
        "promp_fit",
        "promp_fit(demos) -> ProMP",
        "promp_fit with 10 bases, least squares",
        |demos: Dynamic| -> RResult<ProMp> {
            guard(|| {
                let demos = array_of::<Trajectory>(&demos, "promp_fit: demos", "Trajectory")?;
                Ok(fit(&demos, &FitOptions::default())?)
            })
        },
    );

    r.func(
        "dof",
        "p.dof() -> int",
        "number of degrees of freedom",
        |p: &mut ProMp| p.dof() as i64,
    );
    r.func(
        "duration",
        "p.duration() -> float",
        "the movement's duration T",
        |p: &mut ProMp| p.duration(),
    );
    r.func(
        "n_basis",
        "p.n_basis() -> int",
        "bases per DOF",
        |p: &mut ProMp| p.basis().len() as i64,
    );
    r.func(
        "weights_mean",
        "p.weights_mean() -> Vector",
        "μ_w",
        |p: &mut ProMp| p.weights().mean().clone(),
    );
    r.func(
        "weights_cov",
        "p.weights_cov() -> Matrix",
        "Σ_w",
        |p: &mut ProMp| p.weights().cov().clone(),
    );
    r.func(
        "noise",
        "p.noise() -> Vector",
        "observation noise variance per DOF (diagonal of Σ_y)",
        |p: &mut ProMp| p.noise().clone(),
    );

    macro_rules! at_t {
        ($name:expr, $sig:expr, $help:expr, $ty:ty, $ret:ty, $f:expr) => {
            r.func(
                $name,
                $sig,
                $help,
                |p: &mut $ty, t: Dynamic| -> RResult<$ret> {
                    guard(|| {
                        let t = num(&t, "t")?;
                        let f: fn(&$ty, f64) -> crate::Result<$ret> = $f;
                        Ok(f(p, t)?)
                    })
                },
            );
        };
    }
    at_t!(
        "mean",
        "p.mean(t) -> Vector",
        "mean positions at time t",
        ProMp,
        Vector,
        |p, t| p.mean(t)
    );
    at_t!(
        "mean_vel",
        "p.mean_vel(t) -> Vector",
        "mean velocities at time t",
        ProMp,
        Vector,
        |p, t| p.mean_vel(t)
    );
    at_t!(
        "cov",
        "p.cov(t) -> Matrix",
        "covariance of the positions at time t",
        ProMp,
        Matrix,
        |p, t| p.cov(t)
    );
    at_t!(
        "std",
        "p.std(t) -> Vector",
        "standard deviation of each position at time t",
        ProMp,
        Vector,
        |p, t| p.std(t)
    );
    at_t!(
        "std_vel",
        "p.std_vel(t) -> Vector",
        "standard deviation of each velocity at time t",
        ProMp,
        Vector,
        |p, t| p.std_vel(t)
    );
    at_t!(
        "mean",
        "d.mean(t) -> Vector",
        "mean positions at time t",
        TrajDist,
        Vector,
        |p, t| p.mean(t)
    );
    at_t!(
        "mean_vel",
        "d.mean_vel(t) -> Vector",
        "mean velocities at time t",
        TrajDist,
        Vector,
        |p, t| p.mean_vel(t)
    );
    at_t!(
        "cov",
        "d.cov(t) -> Matrix",
        "covariance of the positions at time t",
        TrajDist,
        Matrix,
        |p, t| p.cov(t)
    );
    at_t!(
        "std",
        "d.std(t) -> Vector",
        "standard deviation of each position at time t",
        TrajDist,
        Vector,
        |p, t| p.std(t)
    );
    at_t!(
        "std_vel",
        "d.std_vel(t) -> Vector",
        "standard deviation of each velocity at time t",
        TrajDist,
        Vector,
        |p, t| p.std_vel(t)
    );

    macro_rules! over_times {
        ($name:expr, $sig:expr, $help:expr, $ty:ty, $f:expr) => {
            r.func(
                $name,
                $sig,
                $help,
                |p: &mut $ty, times: Dynamic| -> RResult<Matrix> {
                    guard(|| {
                        let f: fn(&$ty, &[f64]) -> crate::Result<Matrix> = $f;
                        with_times(&times, "times", |ts| Ok(f(p, ts)?))
                    })
                },
            );
        };
    }
    over_times!(
        "mean_traj",
        "p.mean_traj(times) -> Matrix",
        "mean positions, rows = times",
        ProMp,
        |p, t| p.mean_traj(t)
    );
    over_times!(
        "std_traj",
        "p.std_traj(times) -> Matrix",
        "position stds, rows = times",
        ProMp,
        |p, t| p.std_traj(t)
    );
    over_times!(
        "mean_traj",
        "d.mean_traj(times) -> Matrix",
        "mean positions, rows = times",
        TrajDist,
        |p, t| p.mean_traj(t)
    );
    over_times!(
        "std_traj",
        "d.std_traj(times) -> Matrix",
        "position stds, rows = times",
        TrajDist,
        |p, t| p.std_traj(t)
    );
    r.func(
        "dof",
        "d.dof() -> int",
        "number of degrees of freedom",
        |d: &mut TrajDist| d.dof() as i64,
    );
    r.func(
        "times",
        "d.times() -> array",
        "the distribution's time grid",
        |d: &mut TrajDist| -> Array { d.times().iter().map(|&t| Dynamic::from_float(t)).collect() },
    );
    r.func(
        "duration",
        "d.duration() -> float",
        "last minus first time of the grid",
        |d: &mut TrajDist| d.end() - d.start(),
    );

    let env = r.env();
    r.func(
        "sample",
        "p.sample(n, #{ seed, times, velocities }) -> array of Trajectory",
        "draw n movements (w ~ N(μ_w, Σ_w)) with exact velocities (velocities: false: positions only, half the work)",
        move |p: &mut ProMp, n: Dynamic, opts: Map| -> RResult<Array> {
            guard(|| {
                let o = Opts::new(&opts, "sample", &["seed", "times", "velocities"])?;
                let n = count(&n, "sample: n")?;
                let mut rng = crate::rng::from_seed(env.seed_from(&o, "seed")?);
                let with_vel = o.bool("velocities", true)?;
                // Each draw becomes a script value on the thread that made it.
                let mut draw = |times: &[f64]| -> RResult<Array> {
                    Ok(p.sample_each(n, times, &mut rng, with_vel, Dynamic::from)?)
                };
                match o.get("times") {
                    Some(d) => with_times(d, "sample: option `times`", draw),
                    None => draw(&p.default_times(100)),
                }
            })
        },
    );
    let env = r.env();
    r.func(
        "sample",
        "p.sample(n) -> array of Trajectory",
        "draw n movements at 101 times over [0, T]",
        move |p: &mut ProMp, n: Dynamic| -> RResult<Array> {
            guard(|| {
                let n = count(&n, "sample: n")?;
                let mut rng = crate::rng::from_seed(env.next_seed());
                let times = p.default_times(100);
                Ok(p.sample_each(n, &times, &mut rng, true, Dynamic::from)?)
            })
        },
    );
    r.func(
        "log_likelihood",
        "p.log_likelihood(traj) -> float",
        "log p(trajectory | ProMP) including the observation noise",
        |p: &mut ProMp, tr: Trajectory| -> RResult<f64> { guard(|| Ok(p.log_likelihood(&tr)?)) },
    );

    r.func(
        "condition",
        "p.condition(t, y, sigma) -> ProMP",
        "condition all positions at time t on y (sigma: variance or matrix)",
        |p: &mut ProMp, t: Dynamic, y: Dynamic, sigma: Dynamic| -> RResult<ProMp> {
            guard(|| {
                let t = num(&t, "condition: t")?;
                let y = vector_owned(y, "condition: y")?;
                Ok(p.condition(t, &y, &accuracy(&sigma, y.len())?)?)
            })
        },
    );
    r.func(
        "condition",
        "p.condition(t, #{ pos, vel, dofs, sigma }) -> ProMP",
        "condition any DOFs' positions and/or velocities at time t (sigma default 1e-6)",
        |p: &mut ProMp, t: Dynamic, opts: Map| -> RResult<ProMp> {
            guard(|| {
                let t = num(&t, "condition: t")?;
                let via = via_point(p, &opts)?;
                Ok(p.condition_on(t, &via)?)
            })
        },
    );
    r.overload("*", |a: ProMp, b: ProMp| -> RResult<ProMp> {
        guard(|| Ok(a.product(&b)?))
    });
    r.doc(
        "*",
        "p * q -> ProMP",
        "co-activation in weight space (product of the weight Gaussians)",
    );
    r.func(
        "coactivate",
        "coactivate([p, q, ...], [a1, a2, ...]) -> ProMP",
        "weight-space product Π p_i(w)^{a_i} with constant activations",
        |ps: Dynamic, acts: Dynamic| -> RResult<ProMp> {
            guard(|| {
                let ps = promps(&ps, "coactivate: ProMPs")?;
                let a = vector(&acts, "coactivate: activations")?;
                Ok(ProMp::coactivate(&ps, a.as_slice())?)
            })
        },
    );

    fn stack_impl(ps: &Dynamic, o: &Opts) -> RResult<ProMp> {
        let ps = promps(ps, "stack: ProMPs")?;
        let groups = match o.get("dofs") {
            None => None,
            Some(d) => {
                let arr = d.clone().try_cast::<Array>().ok_or_else(|| {
                    err(format!(
                        "stack: option `dofs` must be an array of DOF-index arrays, one per ProMP (e.g. [[0, 1], [2]]), got {}",
                        type_name(d)
                    ))
                })?;
                Some(
                    arr.iter()
                        .enumerate()
                        .map(|(i, g)| dof_indices(g, &format!("stack: option `dofs`[{i}]")))
                        .collect::<RResult<Vec<_>>>()?,
                )
            }
        };
        match o.get("demos") {
            None => Ok(ProMp::stack(&ps, groups.as_deref())?),
            Some(d) => {
                let demos = array_of::<Trajectory>(d, "stack: option `demos`", "trajectory")?;
                Ok(ProMp::stack_correlated(&ps, groups.as_deref(), &demos)?)
            }
        }
    }
    r.func(
        "stack",
        "stack([p, q, ...], #{ dofs, demos }) -> ProMP",
        "one ProMP over disjoint DOF groups (dofs: where each ProMP's DOFs go, e.g. [[0, 1], [2]]); independent groups (block-diagonal weights), or covarying as in `demos` (trajectories of all DOFs), each group's marginal kept",
        |ps: Dynamic, opts: Map| -> RResult<ProMp> {
            guard(|| {
                let o = Opts::new(&opts, "stack", &["dofs", "demos"])?;
                stack_impl(&ps, &o)
            })
        },
    );
    r.func(
        "stack",
        "stack([p, q, ...]) -> ProMP",
        "one ProMP over the DOFs of p, then q, ... (independent groups)",
        |ps: Dynamic| -> RResult<ProMp> { guard(|| stack_impl(&ps, &Opts::empty("stack"))) },
    );

    r.func(
        "blend",
        "blend([p, q, ...], [a1, a2, ...], #{ times | steps }) -> TrajDist",
        "per-time-step product of the marginals with activations |t| ..., sigmoid(t0, w) or numbers",
        |ctx: NativeCallContext, ps: Dynamic, acts: Dynamic, opts: Map| -> RResult<TrajDist> {
            guard(|| {
                let o = Opts::new(&opts, "blend", &["times", "steps"])?;
                blend_impl(&ctx, &ps, &acts, &o)
            })
        },
    );
    r.func(
        "blend",
        "blend([p, q, ...], [a1, a2, ...]) -> TrajDist",
        "blend on 101 times over the first ProMP's duration",
        |ctx: NativeCallContext, ps: Dynamic, acts: Dynamic| -> RResult<TrajDist> {
            guard(|| blend_impl(&ctx, &ps, &acts, &Opts::empty("blend")))
        },
    );

    r.func(
        "sigmoid",
        "sigmoid(t0, width) -> Activation",
        "the activation 1/(1 + exp(−(t − t0)/width)); combine with 1.0 - s, a * s, s + s",
        |t0: Dynamic, w: Dynamic| -> RResult<Activation> {
            guard(|| {
                let t0 = num(&t0, "sigmoid: t0")?;
                let w = num(&w, "sigmoid: width")?;
                if !(w.is_finite() && w > 0.0) {
                    return Err(err(format!("sigmoid: width must be positive, got {w}")));
                }
                Ok(Activation {
                    offset: 0.0,
                    terms: vec![(1.0, t0, w)],
                })
            })
        },
    );
    r.func(
        "at",
        "a.at(t) -> float",
        "an activation's value at time t",
        |a: &mut Activation, t: Dynamic| -> RResult<f64> { guard(|| Ok(a.at(num(&t, "t")?))) },
    );
    r.overload("-", |c: f64, a: Activation| {
        Activation::constant(c).plus(&a.scaled(-1.0))
    });
    r.overload("-", |c: i64, a: Activation| {
        Activation::constant(c as f64).plus(&a.scaled(-1.0))
    });
    r.overload("-", |a: Activation, c: f64| {
        a.plus(&Activation::constant(-c))
    });
    r.overload("-", |a: Activation, b: Activation| a.plus(&b.scaled(-1.0)));
    r.overload("+", |a: Activation, b: Activation| a.plus(&b));
    r.overload("+", |a: Activation, c: f64| {
        a.plus(&Activation::constant(c))
    });
    r.overload("+", |c: f64, a: Activation| {
        a.plus(&Activation::constant(c))
    });
    r.overload("*", |a: Activation, c: f64| a.scaled(c));
    r.overload("*", |c: f64, a: Activation| a.scaled(c));
    r.overload("*", |a: Activation, c: i64| a.scaled(c as f64));
    r.overload("*", |c: i64, a: Activation| a.scaled(c as f64));
    r.doc(
        "+ - *",
        "1.0 - s, s + s, s - c, 2.0 * s",
        "activations combine with numbers and each other (+, -, * by numbers)",
    );

    controller::register(r);
    handover::register(r);
    plot::register(r);
}
