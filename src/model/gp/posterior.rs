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
