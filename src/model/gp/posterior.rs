//! The cached posterior of one output, shared by the exact GP and FITC: for
//! basis points B (the training inputs, or FITC's inducing inputs) and
//! k* = k(B, x*), the mean is k*ᵀα and the latent variance is
//! k** − ‖A k*‖² + ‖C k*‖² (exact: A = L⁻¹, no C; FITC: A = Lm⁻¹,
//! C = La⁻¹Lm⁻¹, algorithms.md §6). A and C are stored explicitly so that
//! predicting many points is a matrix product instead of triangular solves.

use super::kernel::{cross, gram, scaled_rows, Theta};
use crate::math::{Matrix, Vector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Query points per block of a prediction: blocks are formed the same way
/// whatever the thread count, so results are bit-identical on any machine.
const BLOCK: usize = 512;

/// The posterior of one output in standardised units.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct Posterior {
    /// α, one weight per basis point.
    pub alpha: Vector,
    /// A: the subtracted part of the variance (nb × nb).
    pub minus: Matrix,
    /// C: FITC's added-back part (nb × nb); none for the exact GP.
    pub plus: Option<Matrix>,
}

impl Posterior {
    /// True when the parts' sizes agree with `nb` basis points (a
    /// deserialised value is checked before it is used).
    pub fn consistent(&self, nb: usize) -> bool {
        self.alpha.len() == nb
            && self.minus.shape() == (nb, nb)
            && self.plus.as_ref().is_none_or(|c| c.shape() == (nb, nb))
    }

    /// True when A and C are lower triangular, as
    /// [`Posterior::predict_point`] assumes (checked once, when a GP is
    /// loaded: O(nb²), too much for every prediction).
    pub fn triangular(&self) -> bool {
        let lower = |a: &Matrix| {
            let n = a.nrows();
            (0..a.ncols()).all(|j| (0..j.min(n)).all(|i| a[(i, j)] == 0.0))
        };
        lower(&self.minus) && self.plus.as_ref().is_none_or(lower)
    }

    /// Mean and latent variance at one standardised point `q`, without a
    /// matrix product. A model rollout asks its stages one point at a time,
    /// hundreds of thousands of times per GPREPS update, and there the
    /// dense path's set-up (scaling the basis, a product for the distances,
    /// dense A k*) costs more than the arithmetic: here k* comes straight
    /// from the distances and A k*, C k* are lower-triangular products (A
    /// and C are L⁻¹, Lm⁻¹ and La⁻¹Lm⁻¹), half a dense product's work.
    /// [`super::Gp::predict_point`] uses this one output at a time only for a
    /// basis above `lanes::MAX_BASIS`; a smaller one goes through `lanes.rs`.
    pub fn predict_point(&self, basis: &Matrix, q: &[f64], theta: &Theta) -> (f64, f64) {
        let (nb, d) = basis.shape();
        let sf2 = theta.sf2();
        // The squared scaled distances, then k* in the same buffer: this
        // runs once per output per stage call of every model rollout, so it
        // allocates nothing it can avoid (1/ℓ_t as Theta::inv_ell computes it).
        let mut ks = vec![0.0; nb];
        for (t, &qt) in q.iter().enumerate().take(d) {
            let it = (-theta.log_ell[t]).exp();
            for (s, &b) in ks.iter_mut().zip(basis.column(t).iter()) {
                let z = (b - qt) * it;
                *s += z * z;
            }
        }
        for k in ks.iter_mut() {
            *k = sf2 * (-0.5 * *k).exp();
        }
        let mean = ks.iter().zip(self.alpha.iter()).map(|(k, a)| k * a).sum();
        let mut var = sf2
            - lower_times(&self.minus, &ks)
                .iter()
                .map(|u| u * u)
                .sum::<f64>();
        if let Some(c) = &self.plus {
            var += lower_times(c, &ks).iter().map(|w| w * w).sum::<f64>();
        }
        (mean, var.max(0.0))
    }

    /// Mean and latent variance at every row of `queries` (standardised).
    pub fn predict(&self, basis: &Matrix, queries: &Matrix, theta: &Theta) -> (Vector, Vector) {
        let nq = queries.nrows();
        let starts: Vec<usize> = (0..nq).step_by(BLOCK).collect();
        let parts: Vec<(Vector, Vector)> = starts
            .par_iter()
            .map(|&s| {
                let len = BLOCK.min(nq - s);
                self.predict_block(basis, &queries.rows(s, len).into_owned(), theta)
            })
            .collect();
        let mut mean = Vector::zeros(nq);
        let mut var = Vector::zeros(nq);
        for (&s, (m, v)) in starts.iter().zip(parts) {
            mean.rows_mut(s, m.len()).copy_from(&m);
            var.rows_mut(s, v.len()).copy_from(&v);
        }
        (mean, var)
    }

    fn predict_block(&self, basis: &Matrix, q: &Matrix, theta: &Theta) -> (Vector, Vector) {
        let sf2 = theta.sf2();
        let ks = cross(basis, q, &theta.inv_ell(), sf2);
        let mean = ks.tr_mul(&self.alpha);
        let a = &self.minus * &ks;
        let mut var = Vector::from_fn(q.nrows(), |c, _| sf2 - a.column(c).norm_squared());
        if let Some(c) = &self.plus {
            let w = c * &ks;
            for i in 0..q.nrows() {
                var[i] += w.column(i).norm_squared();
            }
        }
        // The difference of two sums of squares can round below zero at a
        // training point of a nearly noise-free GP.
        var.apply(|v| *v = v.max(0.0));
        (mean, var)
    }

    /// The mean and the joint latent covariance of the rows of `queries`.
    pub fn joint(&self, basis: &Matrix, queries: &Matrix, theta: &Theta) -> (Vector, Matrix) {
        let (nq, d) = queries.shape();
        let sf2 = theta.sf2();
        let inv = theta.inv_ell();
        let ks = cross(basis, queries, &inv, sf2);
        let mean = ks.tr_mul(&self.alpha);
        let mut cov = gram(&scaled_rows(queries, &inv), nq, d, sf2);
        let a = &self.minus * &ks;
        cov.gemm_tr(-1.0, &a, &a, 1.0);
        if let Some(c) = &self.plus {
            let w = c * &ks;
            cov.gemm_tr(1.0, &w, &w, 1.0);
        }
        crate::math::linalg::symmetrize_in_place(&mut cov);
        (mean, cov)
    }
}

/// L x for a lower-triangular L (column-major, its upper part zero): column
/// by column, each from its diagonal down (an axpy per column).
///
/// The build targets baseline x86-64 (SSE2, two f64 per instruction); this
/// loop is a quarter of a GPREPS update on a large basis, so it is compiled
/// for AVX-512 and AVX2 too and the widest version the CPU has runs
/// (`multiversion`, as matrixmultiply does for its kernels). Every version
/// performs the same element-wise multiply-adds in the same order (Rust
/// does not fuse them), so all give the same bits.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx+avx2"))]
fn lower_times(l: &Matrix, x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut out = vec![0.0; n];
    let data = l.as_slice();
    let col = |j: usize| &data[j * n..(j + 1) * n];
    // Four columns per pass below their diagonal block: one load and store
    // of `out` per four multiply-adds instead of per one (the loop is
    // bound by memory traffic, not arithmetic).
    let mut j = 0;
    while j + 4 <= n {
        let (c0, c1, c2, c3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
        let (x0, x1, x2, x3) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        for i in j..j + 4 {
            for (t, &xt) in x.iter().enumerate().take(i + 1).skip(j) {
                out[i] += data[t * n + i] * xt;
            }
        }
        for i in j + 4..n {
            out[i] += c0[i] * x0 + c1[i] * x1 + c2[i] * x2 + c3[i] * x3;
        }
        j += 4;
    }
    for (t, &xt) in x.iter().enumerate().skip(j) {
        for (o, &a) in out[t..].iter_mut().zip(&col(t)[t..]) {
            *o += a * xt;
        }
    }
    out
}
