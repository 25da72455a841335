//! Hyper-parameters by type-II maximum likelihood: L-BFGS on the negative
//! log marginal likelihood with its analytic gradient, from a data-driven
//! start and `restarts` random ones, inside bounds on the log-parameters
//! (kept by projection, [`super::bounded`]: the likelihood is only ever
//! evaluated inside the box).

use super::bounded::{Search, Settings};
use super::exact::nll;
use super::kernel::Theta;
use super::GpOptions;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use rand::Rng as _;
use rayon::prelude::*;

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

/// The optimiser's settings for `n` points and `max_iterations` iterations.
/// The likelihood is a sum over n points, so the tolerances scale with n.
/// The first step, before any curvature is known, moves the log-parameter
/// with the largest gradient by 1 (a factor e), whatever the gradient's
/// size (hundreds on a few hundred points).
fn settings(n: usize, max_iterations: usize) -> Settings {
    Settings {
        max_iterations,
        tol_grad: 1e-6 * n as f64,
        tol_cost: 1e-9 * n as f64,
        first_step: 1.0,
    }
}

/// −log p(y | X, θ) and its gradient as a function of the log-parameters.
fn likelihood<'a>(x: &'a Matrix, y: &'a Vector) -> impl Fn(&[f64]) -> Result<(f64, Vec<f64>)> + 'a {
    move |p| {
        let (f, g) = nll(x, y, &Theta::from_slice(p), true)?;
        Ok((f, g.unwrap_or_default()))
    }
}

/// Start an L-BFGS search (projected L-BFGS inside the bounds,
/// [`super::bounded`]) at `init` and run it for `iterations`.
fn search(
    x: &Matrix,
    y: &Vector,
    init: &[f64],
    lo: &[f64],
    hi: &[f64],
    iterations: usize,
) -> Result<Search> {
    let mut s = Search::start(likelihood(x, y), init, lo, hi)?;
    s.iterate(likelihood(x, y), lo, hi, settings(x.nrows(), iterations));
    Ok(s)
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
/// (ties to the lower start) continues for the rest of `max_iterations`,
/// with the curvature pairs it has gathered (one run cut in two, not a
/// fresh start). A poor basin shows within a few steps, and a restart then
/// costs a fifth of a full run. The starts are independent, so running them
/// in parallel gives the same result as in turn.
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
        // The search projects it into the bounds: a noise level below this
        // fit's floor, say, starts at the floor.
        let s = search(x, y, w, &lo, &hi, max_iterations).map_err(|e| {
            Error::numerical(format!(
                "GP fit: the warm start did not reach a finite likelihood: {e}"
            ))
        })?;
        return Ok(Theta::from_slice(&s.x));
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
    let results: Vec<Result<Search>> = inits
        .into_par_iter()
        .map(|init| search(x, y, &init, &lo, &hi, screen))
        .collect();
    let mut best: Option<Search> = None;
    let mut first_err = None;
    for r in results {
        match r {
            Ok(s) => {
                if best.as_ref().is_none_or(|b| s.value < b.value) {
                    best = Some(s);
                }
            }
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    let Some(mut best) = best else {
        return Err(first_err.unwrap_or_else(|| {
            Error::numerical("GP fit: no start of the optimiser reached a finite likelihood")
        }));
    };
    if max_iterations > screen {
        // The search only ever accepts a lower likelihood, and a trial
        // point where K is singular only shortens its step: the
        // continuation cannot lose the screening's point.
        best.iterate(
            likelihood(x, y),
            &lo,
            &hi,
            settings(x.nrows(), max_iterations - screen),
        );
    }
    Ok(Theta::from_slice(&best.x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fit run to convergence ends at a KKT point of the bounded problem,
    /// checked on the likelihood's own gradient: a parameter at a bound has
    /// its gradient pushing out of the box, a free one a gradient component
    /// of at most 1e-4·n. (The search stops when the projected gradient is
    /// 1e-6·n, or on a full quasi-Newton step that gains less than 1e-9·n,
    /// which can leave a gradient of √(2·curvature·1e-9·n) ≈ 3e-3 for a
    /// curvature of order n = 60; 1e-4·n is 6e-3. The fit here stops the
    /// second way, with a largest free component of 3.8e-4.) The data make
    /// both bounds occur: input 2 is irrelevant (log ℓ₂ at its upper bound)
    /// and the targets are noise-free (σ_n at its floor).
    #[test]
    fn a_converged_fit_is_a_kkt_point_of_the_bounded_likelihood() {
        let n = 60;
        let x = Matrix::from_fn(n, 3, |i, j| {
            ((i * (j + 5) * 7919 + 13 * j) % 97) as f64 / 48.0 - 1.0
        });
        let raw = Vector::from_fn(n, |i, _| (2.0 * x[(i, 0)]).sin() + 0.5 * x[(i, 1)]);
        let y = (&raw - Vector::repeat(n, raw.mean())) / raw.variance().sqrt();
        let opts = GpOptions {
            max_iterations: 500,
            ..GpOptions::default()
        };
        let theta = optimise(&x, &y, &opts, 0, None).unwrap();
        let p = theta.to_vec();
        let (lo, hi) = bounds(3, opts.noise_floor);
        let (_, g) = nll(&x, &y, &theta, true).unwrap();
        let g = g.unwrap();
        let mut at_bound = 0;
        for i in 0..p.len() {
            if p[i] == lo[i] {
                at_bound += 1;
                assert!(
                    g[i] >= 0.0,
                    "parameter {i} at its lower bound, gradient {}",
                    g[i]
                );
            } else if p[i] == hi[i] {
                at_bound += 1;
                assert!(
                    g[i] <= 0.0,
                    "parameter {i} at its upper bound, gradient {}",
                    g[i]
                );
            } else {
                assert!(
                    g[i].abs() <= 1e-4 * n as f64,
                    "parameter {i} = {}: gradient {}",
                    p[i],
                    g[i]
                );
            }
        }
        assert_eq!(
            (p[2], p[4]),
            (hi[2], lo[4]),
            "log ℓ₂ and log σ_n at their bounds"
        );
        assert!(at_bound == 2);
    }
}
