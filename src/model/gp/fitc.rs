//! FITC, the fully independent training conditional (Snelson & Ghahramani
//! 2006; Quiñonero-Candela & Rasmussen 2005), in the Cholesky form of
//! algorithms.md §6, with fixed inducing inputs Z:
//! Lm = chol(Kmm + εI), V = Lm⁻¹Kmn, Λ_i = k(x_i,x_i) − ‖V_:,i‖² + σ_n²,
//! La = chol(I + VΛ⁻¹Vᵀ), β = La⁻¹VΛ⁻¹y, α = Lm⁻ᵀLa⁻ᵀβ.
//! The cost is O(n m²) instead of the exact GP's O(n³).

use super::dense::lower_inverse;
use super::exact::factor_with_jitter;
use super::kernel::{cross, gram, scaled_rows, Theta};
use super::posterior::Posterior;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};

/// The greedy farthest-point choice of `m` inducing inputs among the rows
/// of the standardised `x`: first the row nearest the data's mean (the
/// origin after standardisation), then, repeatedly, the row farthest from
/// every row chosen so far (Euclidean, in standardised units; ties go to the
/// lower index). Deterministic, and it spreads the inducing inputs over the
/// whole of the data rather than the dense middle. All rows when m ≥ n.
pub(crate) fn farthest_points(x: &Matrix, m: usize) -> Vec<usize> {
    let n = x.nrows();
    if m >= n {
        return (0..n).collect();
    }
    let mut chosen = Vec::with_capacity(m);
    let mut dist: Vec<f64> = (0..n).map(|i| x.row(i).norm_squared()).collect();
    // The first pick is the argmin of the norm: reuse `dist` for it.
    let first = argbest(&dist, |a, b| a < b);
    chosen.push(first);
    let sq = |i: usize, j: usize| (x.row(i) - x.row(j)).norm_squared();
    for (i, di) in dist.iter_mut().enumerate() {
        *di = sq(i, first);
    }
    while chosen.len() < m {
        let next = argbest(&dist, |a, b| a > b);
        chosen.push(next);
        for (i, di) in dist.iter_mut().enumerate() {
            let s = sq(i, next);
            if s < *di {
                *di = s;
            }
        }
    }
    chosen
}

/// The first index whose value beats all others under `better`.
fn argbest(v: &[f64], better: impl Fn(f64, f64) -> bool) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if better(x, v[best]) {
            best = i;
        }
    }
    best
}

/// The FITC posterior of standardised data at fixed θ with inducing inputs
/// `z` (m × d, standardised), and the negative log of FITC's approximate
/// marginal likelihood.
pub(crate) fn posterior(
    x: &Matrix,
    y: &Vector,
    z: &Matrix,
    theta: &Theta,
) -> Result<(f64, Posterior)> {
    let n = x.nrows();
    let (m, d) = z.shape();
    crate::memory::check(
        "a sparse GP fit (the m × n cross-kernel, twice)",
        &[m, n, 2],
        8,
    )?;
    let inv = theta.inv_ell();
    let sf2 = theta.sf2();
    let sn2 = theta.sn2();
    let kmm = gram(&scaled_rows(z, &inv), m, d, sf2);
    let (lm, _) = factor_with_jitter(&kmm, 0.0, "sparse GP fit (inducing inputs)")?;
    let lm_inv = lower_inverse(&lm);
    let kmn = cross(z, x, &inv, sf2);
    let mut v = &lm_inv * &kmn;
    // Λ_i is k_ii − Q_ii + σ_n², and k_ii − Q_ii ≥ 0 in exact arithmetic;
    // clamping it restores that where round-off (or an inducing input equal
    // to x_i) leaves a tiny negative value.
    let lambda: Vec<f64> = (0..n)
        .map(|i| (sf2 - v.column(i).norm_squared()).max(0.0) + sn2)
        .collect();
    let y_over: Vector = Vector::from_fn(n, |i, _| y[i] / lambda[i]);
    let vy = &v * &y_over;
    for (i, &l) in lambda.iter().enumerate() {
        v.column_mut(i).scale_mut(1.0 / l.sqrt());
    }
    let mut a = Matrix::identity(m, m);
    a.gemm(1.0, &v, &v.transpose(), 1.0);
    let (la, _) = factor_with_jitter(&a, 0.0, "sparse GP fit")?;
    let la_inv = lower_inverse(&la);
    let beta = &la_inv * vy;
    let alpha = lm_inv.tr_mul(&la_inv.tr_mul(&beta));
    let quad = y.dot(&y_over) - beta.norm_squared();
    let log_det_a: f64 = (0..m).map(|i| la[(i, i)].ln()).sum();
    let log_lambda: f64 = lambda.iter().map(|l| l.ln()).sum();
    let value = 0.5 * quad
        + log_det_a
        + 0.5 * log_lambda
        + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    if !value.is_finite() || alpha.iter().any(|a| !a.is_finite()) {
        return Err(Error::numerical(
            "sparse GP fit: the marginal likelihood is not finite (the data are singular for this model)",
        ));
    }
    let plus = &la_inv * &lm_inv;
    Ok((
        value,
        Posterior {
            alpha,
            minus: lm_inv,
            plus: Some(plus),
        },
    ))
}
