//! The ARD squared-exponential kernel written out from its definition, for
//! the GP tests that check predictions against a hand-computed posterior
//! (tests/gp.rs, tests/gp_mean.rs include this file by path).

use modpol::math::Matrix;
use modpol::model::Hyper;

/// k(a, b) in data units, written out from the definition.
pub fn k(a: &[f64], b: &[f64], h: &Hyper) -> f64 {
    let s: f64 = (0..a.len())
        .map(|t| ((a[t] - b[t]) / h.lengthscales[t]).powi(2))
        .sum();
    h.signal_std.powi(2) * (-0.5 * s).exp()
}

/// Row `i` of `m` as numbers.
pub fn row(m: &Matrix, i: usize) -> Vec<f64> {
    m.row(i).iter().copied().collect()
}
