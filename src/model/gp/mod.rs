//! Gaussian-process regression: the forward models of model-based policy
//! search (GPREPS, Kupcsik et al. 2013, 2017).
//!
//! [`Gp`] is a multi-output GP, one independent GP per output dimension, with
//! an ARD squared-exponential kernel k(x, x') = σ_f² exp(−½ Σ_d (x_d − x'_d)²/ℓ_d²)
//! and Gaussian noise σ_n². Inputs are standardised per dimension and targets
//! per output, internally; everything a caller sees (predictions, samples,
//! [`Hyper`], the log-likelihood) is in the data's own units.
//!
//! - Exact GP: the Cholesky factor of K + σ_n²I and α = (K + σ_n²I)⁻¹y are
//!   computed once; predictions of many points are matrix products.
//! - Hyper-parameters maximise the marginal likelihood (L-BFGS with the
//!   analytic gradient, restarts, bounds, a noise floor: see [`GpOptions`]).
//! - Sparse GP: FITC with fixed inducing inputs (greedy farthest points of
//!   the data), used above [`GpOptions::sparse_above`] points. Its
//!   hyper-parameters come from an exact GP on a subset of the data.
//!
//! Files: `data.rs` (standardising and checking data and hyper-parameters,
//! the hyper-parameter subset), `kernel.rs` (the kernel, log-parameters), `dense.rs` (blocked
//! Cholesky and triangular inverse), `exact.rs` (likelihood, gradient,
//! exact posterior), `fitc.rs`, `hyper.rs` (the optimiser),
//! `posterior.rs` (prediction), `lanes.rs` (the one-point prediction of a
//! small GP, outputs in SIMD lanes), `sample.rs` (posterior draws).

mod bounded;
mod data;
mod dense;
mod exact;
mod fitc;
mod hyper;
mod kernel;
mod lanes;
mod mean;
mod posterior;
mod sample;

use self::data::{
    apply, check_data, check_hyper, contradicting_duplicates, hyper_subset_rows,
    standardised_theta, standardiser,
};
use self::kernel::Theta;
pub use self::mean::{linear_needs, Mean};
use self::posterior::Posterior;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// log σ_n of a noise-free GP: exp(2 · −800) is exactly 0 in f64, and the
/// parameter stays a finite number (which JSON can hold).
const LOG_ZERO: f64 = -800.0;

/// When the sparse approximation (FITC) replaces the exact GP.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sparse {
    /// Sparse once the data has more than [`GpOptions::sparse_above`] points.
    Auto,
    /// Always FITC (with all points as inducing inputs when there are fewer
    /// than [`GpOptions::inducing`]).
    Always,
    /// Always the exact GP, whatever the size.
    Never,
}

/// How a [`Gp`] is fitted. The defaults follow what GPREPS used for robot
/// hockey (AIJ 2017, §5–6): ARD, a little noise for conditioning, a few
/// hundred inducing inputs beyond a thousand points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpOptions {
    /// Random starts of the optimiser besides the data-driven one (default
    /// 1). Every start gets 10 L-BFGS iterations, in parallel; the best one
    /// continues to `max_iterations`.
    pub restarts: usize,
    /// With [`Sparse::Auto`], the number of points above which FITC is used
    /// (default 1000).
    pub sparse_above: usize,
    /// FITC's number of inducing inputs m (default 200).
    pub inducing: usize,
    /// The hyper-parameters are fitted on at most this many points, a
    /// seeded random subset when there are more, which keeps its points as
    /// data are added (default 500); the model
    /// itself is then built on all points with them.
    pub hyper_subset: usize,
    /// L-BFGS iterations of the best start, its first 10 included (default
    /// 50; the paper's optimiser took 50–150 steps, and on 500 points of 18
    /// inputs the likelihood gains less than 0.2% of its value after 50).
    pub max_iterations: usize,
    /// Seed of the restarts and of the hyper-parameter subset (default 0).
    pub seed: u64,
    /// The smallest noise standard deviation the fit may choose, as a
    /// fraction of each target's standard deviation (default 1e-2, as in the
    /// paper: it keeps K + σ_n²I well conditioned).
    pub noise_floor: f64,
    /// Exact or sparse (default [`Sparse::Auto`]).
    pub sparse: Sparse,
    /// The prior mean. `None` (the default) is [`Mean::Constant`] for a
    /// single GP; a forward model then uses what each stage declares
    /// ([`crate::task::StageSpec::linear`]), and `Some` overrides every stage.
    #[serde(default)]
    pub mean: Option<Mean>,
}

impl Default for GpOptions {
    fn default() -> Self {
        GpOptions {
            restarts: 1,
            sparse_above: 1000,
            inducing: 200,
            hyper_subset: 500,
            max_iterations: 50,
            seed: 0,
            noise_floor: 1e-2,
            sparse: Sparse::Auto,
            mean: None,
        }
    }
}

impl GpOptions {
    fn check(&self) -> Result<()> {
        if !(self.noise_floor.is_finite() && self.noise_floor >= 0.0) {
            return Err(Error::invalid(format!(
                "GP options: noise_floor must be a finite number ≥ 0, got {}",
                self.noise_floor
            )));
        }
        if self.inducing == 0 {
            return Err(Error::invalid(
                "GP options: inducing must be at least 1, got 0",
            ));
        }
        if self.hyper_subset < 2 {
            return Err(Error::invalid(format!(
                "GP options: hyper_subset must be at least 2, got {}",
                self.hyper_subset
            )));
        }
        Ok(())
    }
}

/// The hyper-parameters of one output, in the data's units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    /// ℓ_d, one per input dimension, in that input's units.
    pub lengthscales: Vector,
    /// σ_f, the prior standard deviation of the latent function (target units).
    pub signal_std: f64,
    /// σ_n, the standard deviation of the observation noise (target units).
    pub noise_std: f64,
}

/// How data units map to the standardised ones a GP works in, and the
/// linear mean's β there (see [`Gp`]'s fields).
struct Scales {
    x_mean: Vector,
    x_scale: Vector,
    y_mean: Vector,
    y_scale: Vector,
    linear: Option<Matrix>,
}

/// The standardised inputs, the standardised targets the GP models
/// (residuals about the line with [`Mean::Linear`], see [`prior_mean`]), and
/// the scales and β that map them back.
fn standardise(inputs: &Matrix, targets: &Matrix, opts: &GpOptions) -> (Matrix, Matrix, Scales) {
    let (x_mean, x_scale) = standardiser(inputs);
    let (y_mean, y_scale) = standardiser(targets);
    let x = apply(inputs, &x_mean, &x_scale);
    let (y, linear) = prior_mean(&x, apply(targets, &y_mean, &y_scale), opts);
    let scales = Scales {
        x_mean,
        x_scale,
        y_mean,
        y_scale,
        linear,
    };
    (x, y, scales)
}

/// The targets the GP models and the linear mean's β: with
/// [`Mean::Linear`] and enough points, the residuals about the
/// least-squares line; otherwise `y` itself (the constant mean).
fn prior_mean(x: &Matrix, y: Matrix, opts: &GpOptions) -> (Matrix, Option<Matrix>) {
    if opts.mean != Some(Mean::Linear) {
        return (y, None);
    }
    match mean::fit_linear(x, &y) {
        Some(beta) => {
            let r = &y - mean::at_rows(&beta, x);
            (r, Some(beta))
        }
        None => (y, None),
    }
}

/// One output's fitted model: θ in standardised units and its posterior.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Output {
    theta: Theta,
    post: Posterior,
    /// −log p(y) of the standardised targets.
    nll: f64,
}

/// A fitted multi-output Gaussian process (see the module documentation).
/// A value: fitting again builds a new one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Gp {
    x_mean: Vector,
    x_scale: Vector,
    y_mean: Vector,
    y_scale: Vector,
    n: usize,
    /// The standardised basis points of every output's posterior: the
    /// training inputs, or FITC's inducing inputs.
    basis: Matrix,
    sparse: bool,
    outputs: Vec<Output>,
    /// The smallest σ_n the fit could choose, in target standard deviations
    /// ([`GpOptions::noise_floor`], at least [`hyper::SN_MIN`]); 0 in files
    /// saved before it was kept.
    #[serde(default)]
    noise_floor: f64,
    /// β of a linear prior mean ((d + 1) × p, standardised units; see
    /// `mean.rs`): every output's GP models y − [1, x]ᵀβ. `None`: the
    /// constant mean (and every GP saved before there was a choice).
    #[serde(default)]
    linear: Option<Matrix>,
    /// The outputs' posteriors interleaved for [`Gp::predict_point`], built
    /// on its first call (`None` for a basis above `lanes::MAX_BASIS`).
    #[serde(skip)]
    lanes: std::sync::OnceLock<Option<lanes::Lanes>>,
}

impl Gp {
    /// Fit a GP with hyper-parameters by maximum marginal likelihood.
    /// `inputs` has one point per row (n × d), `targets` one row per point
    /// (n × p, one GP per column). Needs at least max(d, 2) points.
    pub fn fit(inputs: &Matrix, targets: &Matrix, opts: &GpOptions) -> Result<Gp> {
        Self::fit_inner(inputs, targets, opts, None)
    }

    /// A refit from earlier hyper-parameters (one [`Hyper`] per output, in
    /// data units, e.g. [`Gp::hyper`] of the previous fit to most of the same
    /// data): L-BFGS starts there alone, without the data-driven start and
    /// the random restarts. The previous fit already chose among the
    /// likelihood's basins, and a few more points move its optimum a
    /// little, so the run converges within a few iterations — what a learner
    /// that refits its models after every rollout wants (GPREPS).
    pub fn fit_from(
        inputs: &Matrix,
        targets: &Matrix,
        opts: &GpOptions,
        start: &[Hyper],
    ) -> Result<Gp> {
        Self::fit_inner(inputs, targets, opts, Some(start))
    }

    fn fit_inner(
        inputs: &Matrix,
        targets: &Matrix,
        opts: &GpOptions,
        start: Option<&[Hyper]>,
    ) -> Result<Gp> {
        opts.check()?;
        check_data(inputs, targets)?;
        let (n, d) = inputs.shape();
        if n < d.max(2) {
            return Err(Error::invalid(format!(
                "GP fit: fitting hyper-parameters needs at least as many points as input dimensions (and at least 2): got {n} points of {d} dimensions"
            )));
        }
        let (x, y, scales) = standardise(inputs, targets, opts);
        let starts: Option<Vec<Vec<f64>>> = match start {
            None => None,
            Some(hs) => Some(
                check_hyper(hs, d, targets.ncols(), "GP fit_from")?
                    .iter()
                    .enumerate()
                    .map(|(o, h)| {
                        standardised_theta(h, &scales.x_scale, scales.y_scale[o]).to_vec()
                    })
                    .collect(),
            ),
        };
        // The subset the hyper-parameters are fitted on: the same for every
        // output, in the data's order (see `hyper_subset_rows`).
        let (xh, yh) = if n > opts.hyper_subset {
            let idx = hyper_subset_rows(n, opts.hyper_subset, opts.seed);
            (x.select_rows(idx.iter()), y.select_rows(idx.iter()))
        } else {
            (x.clone(), y.clone())
        };
        let m = xh.nrows();
        crate::memory::check(
            "a GP hyper-parameter fit (the n × n kernel matrix, several copies)",
            &[m, m, 6],
            8,
        )?;
        let thetas: Vec<Result<Theta>> = (0..targets.ncols())
            .into_par_iter()
            .map(|o| {
                let yo = yh.column(o).into_owned();
                hyper::optimise(
                    &xh,
                    &yo,
                    opts,
                    o as u64,
                    starts.as_ref().map(|w| w[o].as_slice()),
                )
            })
            .collect();
        let thetas = thetas.into_iter().collect::<Result<Vec<_>>>()?;
        Self::build(x, y, scales, thetas, opts)
    }

    /// A GP with the given hyper-parameters (one [`Hyper`] per output, in
    /// data units), without optimisation: a refit with more data that keeps
    /// earlier hyper-parameters. The noise floor does not apply here; a
    /// `noise_std` of 0 gives a noise-free GP (repeated inputs with different
    /// targets are then an error).
    pub fn with_hyper(
        inputs: &Matrix,
        targets: &Matrix,
        hyper: &[Hyper],
        opts: &GpOptions,
    ) -> Result<Gp> {
        opts.check()?;
        check_data(inputs, targets)?;
        let d = inputs.ncols();
        let hyper = check_hyper(hyper, d, targets.ncols(), "GP with_hyper")?;
        let (x, y, scales) = standardise(inputs, targets, opts);
        let mut thetas = Vec::with_capacity(hyper.len());
        for (o, h) in hyper.iter().enumerate() {
            if h.noise_std == 0.0 {
                if let Some((i, j)) =
                    contradicting_duplicates(inputs, &targets.column(o).into_owned())
                {
                    return Err(Error::invalid(format!(
                        "GP with_hyper: output {o} has noise_std 0, but rows {i} and {j} have the same inputs and different targets, which a noise-free GP cannot fit; give noise_std > 0"
                    )));
                }
            }
            let theta = standardised_theta(h, &scales.x_scale, scales.y_scale[o]);
            if !theta.is_finite() {
                return Err(Error::invalid(format!(
                    "GP with_hyper: output {o}: the hyper-parameters are out of range for these data"
                )));
            }
            thetas.push(theta);
        }
        Self::build(x, y, scales, thetas, opts)
    }

    /// The GP on standardised inputs `x` and targets `y` (residuals about
    /// the linear mean, if there is one).
    fn build(
        x: Matrix,
        y: Matrix,
        scales: Scales,
        thetas: Vec<Theta>,
        opts: &GpOptions,
    ) -> Result<Gp> {
        let Scales {
            x_mean,
            x_scale,
            y_mean,
            y_scale,
            linear,
        } = scales;
        let n = x.nrows();
        let sparse = match opts.sparse {
            Sparse::Auto => n > opts.sparse_above,
            Sparse::Always => true,
            Sparse::Never => false,
        };
        let basis = if sparse {
            let idx = fitc::farthest_points(&x, opts.inducing);
            x.select_rows(idx.iter())
        } else {
            x.clone()
        };
        let outputs: Vec<Result<Output>> = thetas
            .into_par_iter()
            .enumerate()
            .map(|(o, theta)| {
                let yo = y.column(o).into_owned();
                let (nll, post) = if sparse {
                    fitc::posterior(&x, &yo, &basis, &theta)?
                } else {
                    exact::posterior(&x, &yo, &theta)?
                };
                Ok(Output { theta, post, nll })
            })
            .collect();
        Ok(Gp {
            x_mean,
            x_scale,
            y_mean,
            y_scale,
            n,
            basis,
            sparse,
            outputs: outputs.into_iter().collect::<Result<Vec<_>>>()?,
            noise_floor: opts.noise_floor.max(hyper::SN_MIN),
            linear,
            lanes: Default::default(),
        })
    }

    /// The number of input dimensions d.
    pub fn input_dim(&self) -> usize {
        self.x_mean.len()
    }

    /// The number of outputs p (independent GPs).
    pub fn output_dim(&self) -> usize {
        self.outputs.len()
    }

    /// The number of training points n.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when the GP holds no data (never, for a fitted GP).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// True when the GP is FITC-sparse rather than exact.
    pub fn is_sparse(&self) -> bool {
        self.sparse
    }

    /// FITC's inducing inputs in data units (m × d), if sparse.
    pub fn inducing_inputs(&self) -> Option<Matrix> {
        self.sparse.then(|| {
            Matrix::from_fn(self.basis.nrows(), self.basis.ncols(), |i, j| {
                self.basis[(i, j)] * self.x_scale[j] + self.x_mean[j]
            })
        })
    }

    /// Check that the parts agree in size and hold finite numbers (what
    /// `load` runs on a GP read from a file; predict and sample check the
    /// sizes again before use).
    pub fn validate(&self) -> Result<()> {
        self.check_self()?;
        let finite = self
            .x_mean
            .iter()
            .chain(self.x_scale.iter())
            .chain(self.y_mean.iter())
            .chain(self.y_scale.iter())
            .all(|v| v.is_finite())
            && self
                .x_scale
                .iter()
                .chain(self.y_scale.iter())
                .all(|v| *v > 0.0)
            && self.basis.iter().all(|v| v.is_finite())
            && self.outputs.iter().all(|o| {
                o.theta.is_finite()
                    && o.nll.is_finite()
                    && o.post.alpha.iter().all(|v| v.is_finite())
                    && o.post.triangular()
            });
        if finite && self.n > 0 {
            Ok(())
        } else {
            Err(Error::invalid(
                "GP: the model holds non-finite or non-positive scales or parameters",
            ))
        }
    }

    /// Sizes agree (a value read from a file could say otherwise).
    fn check_self(&self) -> Result<()> {
        let d = self.x_mean.len();
        let p = self.y_mean.len();
        let nb = self.basis.nrows();
        let ok = self.x_scale.len() == d
            && self.y_scale.len() == p
            && self
                .linear
                .as_ref()
                .is_none_or(|b| mean::consistent(b, d, p))
            && self.outputs.len() == p
            && self.basis.ncols() == d
            && self
                .outputs
                .iter()
                .all(|o| o.theta.log_ell.len() == d && o.post.consistent(nb));
        if ok {
            Ok(())
        } else {
            Err(Error::invalid("GP: the model's parts do not agree in size"))
        }
    }

    /// The rows of `xs` standardised, after checking their width and values.
    fn queries(&self, xs: &Matrix, what: &str) -> Result<Matrix> {
        self.check_self()?;
        let d = self.input_dim();
        if xs.ncols() != d {
            return Err(Error::invalid(format!(
                "GP {what}: expected points with {d} input dimensions (one per column), got {} columns",
                xs.ncols()
            )));
        }
        if let Some(k) = xs.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "GP {what}: point {}, coordinate {} is {}; points must be finite",
                k % xs.nrows(),
                k / xs.nrows(),
                xs[k]
            )));
        }
        Ok(apply(xs, &self.x_mean, &self.x_scale))
    }

    /// The predictive mean and latent variance (of f, without the noise: add
    /// [`Gp::noise_variance`] for a noisy observation) at every row of `xs`
    /// (n* × d), both n* × p, in data units.
    pub fn predict(&self, xs: &Matrix) -> Result<(Matrix, Matrix)> {
        let q = self.queries(xs, "predict")?;
        let nq = q.nrows();
        let p = self.output_dim();
        crate::memory::check(
            "GP predict (the query kernel)",
            &[nq.max(1), self.basis.nrows().max(1), 3],
            8,
        )?;
        let parts: Vec<(Vector, Vector)> = self
            .outputs
            .par_iter()
            .map(|o| o.post.predict(&self.basis, &q, &o.theta))
            .collect();
        let line = self.linear.as_ref().map(|b| mean::at_rows(b, &q));
        let mut mean = Matrix::zeros(nq, p);
        let mut var = Matrix::zeros(nq, p);
        for (o, (mut m, v)) in parts.into_iter().enumerate() {
            if let Some(l) = &line {
                m += l.column(o);
            }
            let (mu, s) = (self.y_mean[o], self.y_scale[o]);
            mean.set_column(o, &m.map(|v| mu + s * v));
            var.set_column(o, &v.map(|v| s * s * v));
        }
        Ok((mean, var))
    }

    /// The predictive mean and latent variance at one point `x` (d numbers),
    /// one entry per output, in data units: what [`Gp::predict`] gives for a
    /// one-row matrix, by the single-point path (no matrix products, no
    /// threads; `lanes.rs` for a basis of at most 256 points, four outputs
    /// at a time, else `Posterior::predict_point`), for callers that ask one
    /// point at a time, such as a model rollout.
    pub fn predict_point(&self, x: &[f64]) -> Result<(Vector, Vector)> {
        self.check_self()?;
        let d = self.input_dim();
        if x.len() != d {
            return Err(Error::invalid(format!(
                "GP predict: expected a point with {d} input dimensions, got {}",
                x.len()
            )));
        }
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "GP predict: coordinate {k} of the point is {}; points must be finite",
                x[k]
            )));
        }
        let q: Vec<f64> = (0..d)
            .map(|t| (x[t] - self.x_mean[t]) / self.x_scale[t])
            .collect();
        let p = self.output_dim();
        let mut mean = Vector::zeros(p);
        let mut var = Vector::zeros(p);
        let lanes = self.lanes.get_or_init(|| {
            let outputs: Vec<_> = self.outputs.iter().map(|o| (&o.theta, &o.post)).collect();
            lanes::Lanes::new(&outputs, self.basis.nrows())
        });
        match lanes {
            Some(l) => l.predict(&self.basis, &q, mean.as_mut_slice(), var.as_mut_slice()),
            None => {
                for (o, out) in self.outputs.iter().enumerate() {
                    (mean[o], var[o]) = out.post.predict_point(&self.basis, &q, &out.theta);
                }
            }
        }
        for o in 0..p {
            if let Some(b) = &self.linear {
                mean[o] += mean::at_point(b, &q, o);
            }
            let s = self.y_scale[o];
            mean[o] = self.y_mean[o] + s * mean[o];
            var[o] *= s * s;
        }
        Ok((mean, var))
    }

    /// σ_n² per output, in data units: the variance to add to
    /// [`Gp::predict`]'s latent variance for a noisy observation y*.
    pub fn noise_variance(&self) -> Vector {
        Vector::from_fn(self.output_dim(), |o, _| {
            self.outputs[o].theta.sn2() * self.y_scale[o].powi(2)
        })
    }

    /// The part of σ_n² above the noise floor per output, in data units:
    /// max(σ_n² − (floor · std y)², 0), the observation noise the data
    /// shows beyond the little that [`GpOptions::noise_floor`] adds for
    /// conditioning. A deterministic map (a simulated stage) fitted at the
    /// floor has none; drawing the floor's noise at every step of a chained
    /// prediction would add a random walk the system does not have.
    pub fn excess_noise_variance(&self) -> Vector {
        let floor2 = self.noise_floor * self.noise_floor;
        Vector::from_fn(self.output_dim(), |o, _| {
            (self.outputs[o].theta.sn2() - floor2).max(0.0) * self.y_scale[o].powi(2)
        })
    }

    /// log p(y | X, θ), summed over outputs, of the targets in data units:
    /// the exact marginal likelihood, or FITC's approximation to it. With a
    /// linear mean, of the residuals about it (β fixed, not integrated out).
    pub fn log_likelihood(&self) -> f64 {
        let n = self.n as f64;
        self.outputs
            .iter()
            .zip(self.y_scale.iter())
            .map(|(o, s)| -o.nll - n * s.ln())
            .sum()
    }

    /// The prior mean the GP was built with (a linear fit asked for on too
    /// few points is [`Mean::Constant`]).
    pub fn mean(&self) -> Mean {
        if self.linear.is_some() {
            Mean::Linear
        } else {
            Mean::Constant
        }
    }

    /// The linear mean's slopes ∂m/∂x_t in data units, one vector of d per
    /// output; `None` for the constant mean.
    pub fn mean_slopes(&self) -> Option<Vec<Vector>> {
        let b = self.linear.as_ref()?;
        Some(
            (0..self.output_dim())
                .map(|o| mean::slopes(b, o, &self.x_scale, self.y_scale[o]))
                .collect(),
        )
    }

    /// The hyper-parameters of every output, in data units.
    pub fn hyper(&self) -> Vec<Hyper> {
        self.outputs
            .iter()
            .enumerate()
            .map(|(o, out)| Hyper {
                lengthscales: Vector::from_fn(self.input_dim(), |t, _| {
                    out.theta.log_ell[t].exp() * self.x_scale[t]
                }),
                signal_std: out.theta.log_sf.exp() * self.y_scale[o],
                noise_std: out.theta.log_sn.exp() * self.y_scale[o],
            })
            .collect()
    }
}
