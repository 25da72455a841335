//! The ARD squared-exponential kernel in standardised units,
//! k(x, x') = σ_f² exp(−½ Σ_d (x_d − x'_d)² / ℓ_d²),
//! with its parameters kept as logarithms (log ℓ_d, log σ_f, log σ_n) so that
//! the optimiser works on an unconstrained, well-scaled space.

use crate::math::Matrix;
use serde::{Deserialize, Serialize};

/// The kernel's and the noise's parameters of one output, as logarithms, in
/// standardised units (inputs and targets scaled to unit standard deviation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Theta {
    /// log ℓ_d, one per input dimension.
    pub log_ell: Vec<f64>,
    /// log σ_f, the signal standard deviation.
    pub log_sf: f64,
    /// log σ_n, the noise standard deviation.
    pub log_sn: f64,
}

impl Theta {
    /// The parameters as one vector [log ℓ_1 .. log ℓ_d, log σ_f, log σ_n]
    /// (the optimiser's order).
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = self.log_ell.clone();
        v.push(self.log_sf);
        v.push(self.log_sn);
        v
    }

    /// The inverse of [`Theta::to_vec`].
    pub fn from_slice(v: &[f64]) -> Theta {
        let d = v.len() - 2;
        Theta {
            log_ell: v[..d].to_vec(),
            log_sf: v[d],
            log_sn: v[d + 1],
        }
    }

    /// 1 / ℓ_d per dimension.
    pub fn inv_ell(&self) -> Vec<f64> {
        self.log_ell.iter().map(|l| (-l).exp()).collect()
    }

    /// σ_f².
    pub fn sf2(&self) -> f64 {
        (2.0 * self.log_sf).exp()
    }

    /// σ_n².
    pub fn sn2(&self) -> f64 {
        (2.0 * self.log_sn).exp()
    }

    /// True when every parameter is a finite number.
    pub fn is_finite(&self) -> bool {
        self.to_vec().iter().all(|x| x.is_finite())
    }
}

/// The rows of `x` divided by the length-scales, row after row in one flat
/// buffer (n·d), so that a pair's distance reads two contiguous rows.
pub(crate) fn scaled_rows(x: &Matrix, inv_ell: &[f64]) -> Vec<f64> {
    let (n, d) = x.shape();
    let mut out = vec![0.0; n * d];
    for j in 0..d {
        for i in 0..n {
            out[i * d + j] = x[(i, j)] * inv_ell[j];
        }
    }
    out
}

/// The kernel matrix of the points in `xs` (scaled rows, see
/// [`scaled_rows`]) with themselves, without noise. The squared distances
/// come from one product, ‖a‖² + ‖b‖² − 2aᵀb (clamped at 0, the diagonal
/// set exactly): the loop over pairs is then one exponential each, which
/// matters inside the optimiser, where this runs at every step. The
/// round-off is relative to ‖a‖² (≈ d after standardisation), far below
/// the noise floor's effect on K.
pub(crate) fn gram(xs: &[f64], n: usize, d: usize, sf2: f64) -> Matrix {
    let x = Matrix::from_row_slice(n, d, xs);
    let norms: Vec<f64> = (0..n).map(|i| x.row(i).norm_squared()).collect();
    let mut k = Matrix::zeros(n, n);
    k.gemm(-2.0, &x, &x.transpose(), 0.0);
    for j in 0..n {
        k[(j, j)] = sf2;
        for i in j + 1..n {
            let s = (k[(i, j)] + norms[i] + norms[j]).max(0.0);
            let v = sf2 * (-0.5 * s).exp();
            k[(i, j)] = v;
            k[(j, i)] = v;
        }
    }
    k
}

/// The kernel between `basis` points (nb × d, standardised) and `queries`
/// (nq × d, standardised) as an nb × nq matrix: one column per query point.
///
/// For many queries the squared distances come from one matrix product,
/// ‖a‖² + ‖b‖² − 2aᵀb (clamped at 0): a prediction of 10 000 points then
/// costs a product, not 10 000 · nb · d scalar loops. The round-off this
/// adds is relative to ‖a‖², far below the tolerance of any prediction.
pub(crate) fn cross(basis: &Matrix, queries: &Matrix, inv_ell: &[f64], sf2: f64) -> Matrix {
    let d = basis.ncols();
    let nb = basis.nrows();
    let nq = queries.nrows();
    let b = Matrix::from_fn(nb, d, |i, j| basis[(i, j)] * inv_ell[j]);
    let qt = Matrix::from_fn(d, nq, |j, i| queries[(i, j)] * inv_ell[j]);
    let bn: Vec<f64> = (0..nb).map(|i| b.row(i).norm_squared()).collect();
    let qn: Vec<f64> = (0..nq).map(|i| qt.column(i).norm_squared()).collect();
    let mut k = Matrix::zeros(nb, nq);
    k.gemm(-2.0, &b, &qt, 0.0);
    for (c, q) in qn.iter().enumerate() {
        let col = k.column_mut(c);
        for (r, v) in col.into_iter().enumerate() {
            let s = (*v + bn[r] + q).max(0.0);
            *v = sf2 * (-0.5 * s).exp();
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_and_gram_agree() {
        let x = Matrix::from_fn(7, 3, |i, j| ((i * 3 + j * 5) % 7) as f64 * 0.3 - 1.0);
        let th = Theta {
            log_ell: vec![0.1, -0.3, 0.5],
            log_sf: 0.2,
            log_sn: -2.0,
        };
        let inv = th.inv_ell();
        let g = gram(&scaled_rows(&x, &inv), 7, 3, th.sf2());
        let c = cross(&x, &x, &inv, th.sf2());
        assert!((&g - &c).amax() < 1e-13);
        assert_eq!(Theta::from_slice(&th.to_vec()), th);
    }
}
