//! The GP's prior mean m(x): a constant (the targets' mean, 0 in
//! standardised units) or a linear function h(x)ᵀβ with h(x) = [1, x],
//! Rasmussen & Williams (2006) §2.7, "explicit basis functions".
//!
//! A zero-mean GP extrapolates towards the data's mean: beyond the inputs
//! it has seen, its prediction falls back to the average output. For a map
//! that is close to linear (the velocity of a sliding puck after a time
//! step, or the momentum a contact passes on, both linear in the incoming
//! speed) that is the wrong direction: a linear mean with the GP on the
//! residual y − h(x)ᵀβ extrapolates along the line and keeps the GP for what
//! the line misses.
//!
//! β is fixed at its least-squares value on the standardised data, and the
//! GP's hyper-parameters are fitted to the residual. R&W's eq. 2.42 instead
//! integrates β out under a vague prior, which adds a variance term growing
//! away from the data; with β fixed, the predictive variance far from the
//! data is the residual GP's σ_f², which trusts the line there. That is
//! what the stages it is meant for (near-linear physics) warrant, and it
//! keeps the exact and FITC posteriors unchanged.

use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// The prior mean of a [`super::Gp`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Mean {
    /// The targets' mean (the default).
    #[default]
    Constant,
    /// [1, x]ᵀβ by least squares, the GP on the residual. It needs at least
    /// two points per coefficient, 2(d + 1); with fewer, the fit uses the
    /// constant mean (a line through d + 1 points passes through each of
    /// them, and extrapolates whatever their noise says).
    Linear,
}

/// The points a linear mean of `d` inputs needs (see [`Mean::Linear`]).
pub fn linear_needs(d: usize) -> usize {
    2 * (d + 1)
}

/// β ((d + 1) × p, the intercept first) of the least-squares fit of every
/// column of `y` on [1, x] (both standardised), or `None` when there are
/// fewer than [`linear_needs`] points. A ridge of 1e-9 · n on the slopes
/// keeps the normal equations positive definite when inputs are collinear
/// (a constant input, standardised to 0), at no visible cost otherwise:
/// each standardised column contributes n to the diagonal.
pub(super) fn fit_linear(x: &Matrix, y: &Matrix) -> Option<Matrix> {
    let (n, d) = x.shape();
    if n < linear_needs(d) {
        return None;
    }
    let h = design(x);
    let mut normal = h.transpose() * &h;
    for t in 1..=d {
        normal[(t, t)] += 1e-9 * n as f64;
    }
    let chol = nalgebra::Cholesky::new(normal)?;
    let beta = chol.solve(&(h.transpose() * y));
    beta.iter().all(|v| v.is_finite()).then_some(beta)
}

/// [1, x] for every row of `x`.
fn design(x: &Matrix) -> Matrix {
    let (n, d) = x.shape();
    Matrix::from_fn(n, d + 1, |i, j| if j == 0 { 1.0 } else { x[(i, j - 1)] })
}

/// h(x)ᵀβ of every row of `x`: n × p.
pub(super) fn at_rows(beta: &Matrix, x: &Matrix) -> Matrix {
    design(x) * beta
}

/// h(q)ᵀβ of output `o` at one standardised point `q`.
pub(super) fn at_point(beta: &Matrix, q: &[f64], o: usize) -> f64 {
    beta[(0, o)]
        + q.iter()
            .enumerate()
            .map(|(t, v)| beta[(t + 1, o)] * v)
            .sum::<f64>()
}

/// True when β fits `d` inputs and `p` outputs and is finite.
pub(super) fn consistent(beta: &Matrix, d: usize, p: usize) -> bool {
    beta.shape() == (d + 1, p) && beta.iter().all(|v| v.is_finite())
}

/// The slopes of output `o` in data units (∂y/∂x_t), for reports.
pub(super) fn slopes(beta: &Matrix, o: usize, x_scale: &Vector, y_scale: f64) -> Vector {
    Vector::from_fn(x_scale.len(), |t, _| {
        beta[(t + 1, o)] * y_scale / x_scale[t]
    })
}
