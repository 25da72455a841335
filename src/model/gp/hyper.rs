//! Hyper-parameters by type-II maximum likelihood: L-BFGS (argmin) on the
//! negative log marginal likelihood with its analytic gradient, from a
//! data-driven start and `restarts` random ones, inside bounds on the
//! log-parameters.
//!
//! Bounds are kept by evaluating the likelihood at the parameters clamped
//! into the box and extending it outside linearly plus a quadratic wall:
//! the objective stays continuously differentiable (L-BFGS needs that),
//! and the likelihood is never evaluated at a length-scale of 10⁴⁰.

use super::exact::nll;
use super::kernel::Theta;
use super::GpOptions;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use rand::Rng as _;
use rayon::prelude::*;
use std::sync::Mutex;

/// Length-scales between 1e-2 and 1e3 standard deviations of their input:
/// shorter would interpolate noise between neighbours, longer is already a
/// flat (irrelevant) direction.
pub(crate) const LOG_ELL_BOUNDS: (f64, f64) = (-4.605_170_185_988_091, 6.907_755_278_982_137);
/// σ_f between 1e-3 and 1e2 target standard deviations.
pub(crate) const LOG_SF_BOUNDS: (f64, f64) = (-6.907_755_278_982_137, 4.605_170_185_988_091);
/// σ_n at most 10 target standard deviations; its lower bound is the noise floor.
pub(crate) const LOG_SN_MAX: f64 = std::f64::consts::LN_10;
/// The smallest σ_n (in target standard deviations) even with a zero noise floor.
pub(crate) const SN_MIN: f64 = 1e-6;

/// Lower and upper bounds of [log ℓ, log σ_f, log σ_n] for `d` inputs.
pub(crate) fn bounds(d: usize, noise_floor: f64) -> (Vec<f64>, Vec<f64>) {
    let lo_sn = noise_floor.max(SN_MIN).ln();
    let mut lo = vec![LOG_ELL_BOUNDS.0; d];
    let mut hi = vec![LOG_ELL_BOUNDS.1; d];
    lo.extend([LOG_SF_BOUNDS.0, lo_sn]);
    hi.extend([LOG_SF_BOUNDS.1, LOG_SN_MAX.max(lo_sn)]);
    (lo, hi)
}

/// The data-driven start: ℓ_d = √d standard deviations (so that a typical
/// pair of points is about one length-scale apart in all d dimensions
/// together), σ_f = 1, σ_n = 0.1 (both in target standard deviations).
pub(crate) fn start(d: usize) -> Vec<f64> {
    let mut v = vec![0.5 * (d as f64).ln(); d];
    v.extend([0.0, 0.1f64.ln()]);
    v
}

struct Objective<'a> {
    x: &'a Matrix,
    y: &'a Vector,
    lo: Vec<f64>,
    hi: Vec<f64>,
    wall: f64,
    /// The last evaluation: the line search asks for the cost and the
    /// gradient at the same point, and one evaluation gives both.
    last: Mutex<Option<(Vector, f64, Vector)>>,
}

impl Objective<'_> {
    fn eval(&self, p: &Vector) -> std::result::Result<(f64, Vector), argmin::core::Error> {
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((q, f, g)) = last.as_ref() {
            if q == p {
                return Ok((*f, g.clone()));
            }
        }
        let clamped: Vec<f64> = p
            .iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
            .collect();
        let (mut f, g) = nll(self.x, self.y, &Theta::from_slice(&clamped), true)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        let mut g = Vector::from_vec(g.unwrap_or_default());
        for i in 0..p.len() {
            let out = p[i] - clamped[i];
            if out != 0.0 {
                f += g[i] * out + self.wall * out * out;
                g[i] += 2.0 * self.wall * out;
            }
        }
        if !f.is_finite() || g.iter().any(|v| !v.is_finite()) {
            return Err(argmin::core::Error::msg("non-finite marginal likelihood"));
        }
        *last = Some((p.clone(), f, g.clone()));
        Ok((f, g))
    }
}

impl CostFunction for Objective<'_> {
    type Param = Vector;
    type Output = f64;
    fn cost(&self, p: &Vector) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(p)?.0)
    }
}

impl Gradient for Objective<'_> {
    type Param = Vector;
    type Gradient = Vector;
    fn gradient(&self, p: &Vector) -> std::result::Result<Vector, argmin::core::Error> {
        Ok(self.eval(p)?.1)
    }
}

/// One L-BFGS run from `init`: the best parameters found (clamped into the
/// bounds) and the negative log likelihood there.
fn run(
    x: &Matrix,
    y: &Vector,
    init: Vec<f64>,
    lo: &[f64],
    hi: &[f64],
    max_iterations: usize,
) -> Result<(f64, Vec<f64>)> {
    let n = x.nrows() as f64;
    let clamp = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(lo.iter().zip(hi))
            .map(|(v, (l, h))| v.clamp(*l, *h))
            .collect()
    };
    let init = clamp(&init);
    let mut best = init.clone();
    if max_iterations > 0 {
        let problem = Objective {
            x,
            y,
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            wall: n.max(10.0),
            last: Mutex::new(None),
        };
        // The likelihood is a sum over n points: tolerances scale with n.
        // Moré–Thuente rather than plain backtracking: L-BFGS's first step
        // is the raw gradient, hundreds long here, and backtracking from it
        // walked far outside the bounds.
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), 10)
            .with_tolerance_grad(1e-5 * n)
            .and_then(|s| s.with_tolerance_cost(1e-9 * n))
            .map_err(|e| Error::numerical(format!("GP fit: optimiser set-up: {e}")))?;
        let result = Executor::new(problem, solver)
            .configure(|s| {
                s.param(Vector::from_vec(init))
                    .max_iters(max_iterations as u64)
            })
            .run()
            .map_err(|e| Error::numerical(format!("GP fit: the optimiser failed: {e}")))?;
        if let Some(p) = result.state().get_best_param() {
            best = clamp(p.as_slice());
        }
    }
    let (value, _) = nll(x, y, &Theta::from_slice(&best), false)?;
    Ok((value, best))
}

/// L-BFGS iterations every start gets before the starts are compared.
pub(crate) const SCREEN_ITERATIONS: usize = 10;

/// The maximum-likelihood θ of one output's standardised data, with the
/// restarts, iterations, noise floor and seed of `opts`.
///
/// With `warm` (a refit, [`super::Gp::fit_from`]), L-BFGS runs from there
/// alone for `max_iterations`. Otherwise:
/// Start 0 is [`start`], starts 1..=restarts are random points drawn from
/// `crate::rng::stream(seed, stream, start)` (log ℓ within ±2 of the data-driven
/// start, σ_f in [0.3, 3], σ_n between the floor and 0.5). Every start gets
/// [`SCREEN_ITERATIONS`] L-BFGS iterations (in parallel); the best of them
/// (ties to the lower start) continues for the rest of `max_iterations`.
/// A poor basin shows within a few steps, and a restart then costs a tenth
/// of a full run. The starts are independent, so running them in parallel
/// gives the same result as in turn.
pub(crate) fn optimise(
    x: &Matrix,
    y: &Vector,
    opts: &GpOptions,
    stream: u64,
    warm: Option<&[f64]>,
) -> Result<Theta> {
    let (restarts, max_iterations, noise_floor, seed) = (
        opts.restarts,
        opts.max_iterations,
        opts.noise_floor,
        opts.seed,
    );
    let d = x.ncols();
    let (lo, hi) = bounds(d, noise_floor);
    if let Some(w) = warm {
        // A warm start runs alone for all its iterations (see Gp::fit_from).
        // `run` clamps it into the bounds: a noise level below this fit's
        // floor, say, starts at the floor.
        let (value, p) = run(x, y, w.to_vec(), &lo, &hi, max_iterations)?;
        if !value.is_finite() {
            return Err(Error::numerical(
                "GP fit: the warm start did not reach a finite likelihood",
            ));
        }
        return Ok(Theta::from_slice(&p));
    }
    let inits: Vec<Vec<f64>> = (0..=restarts)
        .map(|r| {
            let mut v = start(d);
            if r > 0 {
                let mut g = crate::rng::stream(seed, stream, r as u64);
                for t in v.iter_mut().take(d) {
                    *t += g.random_range(-2.0..2.0);
                }
                v[d] = g.random_range(0.3f64.ln()..3.0f64.ln());
                v[d + 1] = g.random_range(lo[d + 1].min(0.5f64.ln())..=0.5f64.ln());
            }
            v
        })
        .collect();
    let screen = SCREEN_ITERATIONS.min(max_iterations);
    let results: Vec<Result<(f64, Vec<f64>)>> = inits
        .into_par_iter()
        .map(|init| run(x, y, init, &lo, &hi, screen))
        .collect();
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut first_err = None;
    for r in results {
        match r {
            Ok((v, p)) if v.is_finite() => {
                if best.as_ref().is_none_or(|(b, _)| v < *b) {
                    best = Some((v, p));
                }
            }
            Ok(_) => {}
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    match best {
        Some((v, p)) => {
            if max_iterations > screen {
                // The continuation may fail where the screening run did not
                // (a step into a region where K is singular): keep the best
                // point found then.
                if let Ok((w, q)) = run(x, y, p.clone(), &lo, &hi, max_iterations - screen) {
                    if w.is_finite() && w <= v {
                        return Ok(Theta::from_slice(&q));
                    }
                }
            }
            Ok(Theta::from_slice(&p))
        }
        None => Err(first_err.unwrap_or_else(|| {
            Error::numerical("GP fit: no start of the optimiser reached a finite likelihood")
        })),
    }
}
