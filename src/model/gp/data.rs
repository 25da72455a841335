//! Preparing a GP's data: per-column standardisation, the checks on data
//! and on given hyper-parameters, the conversion of hyper-parameters to
//! standardised units, and the rows the hyper-parameters are fitted on.

use super::kernel::Theta;
use super::{Hyper, LOG_ZERO};
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};

/// Mean and scale per column; a constant column gets scale 1 (it carries no
/// information, and dividing by its zero spread would make NaNs).
pub(super) fn standardiser(m: &Matrix) -> (Vector, Vector) {
    let n = m.nrows() as f64;
    let mean = Vector::from_fn(m.ncols(), |j, _| m.column(j).sum() / n);
    let scale = Vector::from_fn(m.ncols(), |j, _| {
        let s = (m
            .column(j)
            .iter()
            .map(|v| (v - mean[j]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        if s > 1e-12 * mean[j].abs().max(f64::MIN_POSITIVE) && s.is_finite() {
            s
        } else {
            1.0
        }
    });
    (mean, scale)
}

pub(super) fn apply(m: &Matrix, mean: &Vector, scale: &Vector) -> Matrix {
    Matrix::from_fn(m.nrows(), m.ncols(), |i, j| {
        (m[(i, j)] - mean[j]) / scale[j]
    })
}

pub(super) fn check_data(inputs: &Matrix, targets: &Matrix) -> Result<()> {
    let (n, d) = inputs.shape();
    if n == 0 {
        return Err(Error::invalid(
            "GP fit: needs at least one data point, got 0 rows",
        ));
    }
    if d == 0 {
        return Err(Error::invalid(
            "GP fit: the inputs need at least one column, got 0",
        ));
    }
    if targets.nrows() != n {
        return Err(Error::invalid(format!(
            "GP fit: inputs and targets must have one row per point, got {n} input rows and {} target rows",
            targets.nrows()
        )));
    }
    if targets.ncols() == 0 {
        return Err(Error::invalid(
            "GP fit: the targets need at least one column, got 0",
        ));
    }
    if let Some(k) = inputs.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "GP fit: input row {}, column {} is {}; inputs must be finite numbers",
            k % n,
            k / n,
            inputs[k]
        )));
    }
    if let Some(k) = targets.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "GP fit: target row {}, column {} is {}; targets must be finite numbers",
            k % n,
            k / n,
            targets[k]
        )));
    }
    Ok(())
}

/// The `m` of `n` rows the hyper-parameters are fitted on, in increasing
/// order: the rows with the `m` smallest seeded random keys, row i's key
/// drawn from its own stream (seed, u64::MAX, i). A row keeps its key as
/// data are added, so the subset of n + 1 rows is that of n with at most
/// one row exchanged for the new one: a refit from the previous
/// hyper-parameters ([`super::Gp::fit_from`]) then meets nearly the same
/// likelihood, not a fresh sample of it.
pub(super) fn hyper_subset_rows(n: usize, m: usize, seed: u64) -> Vec<usize> {
    use rand::RngCore as _;
    let mut keyed: Vec<(u64, usize)> = (0..n)
        .map(|i| (crate::rng::stream(seed, u64::MAX, i as u64).next_u64(), i))
        .collect();
    keyed.select_nth_unstable(m - 1);
    let mut idx: Vec<usize> = keyed[..m].iter().map(|&(_, i)| i).collect();
    idx.sort_unstable();
    idx
}

/// `hyper` after checking that it has one entry per output (`p`), d
/// length-scales each, finite positive length-scales and σ_f, and a finite
/// σ_n ≥ 0.
pub(super) fn check_hyper<'a>(
    hyper: &'a [Hyper],
    d: usize,
    p: usize,
    who: &str,
) -> Result<&'a [Hyper]> {
    if hyper.len() != p {
        return Err(Error::invalid(format!(
            "{who}: needs one set of hyper-parameters per output: {p} outputs, got {}",
            hyper.len()
        )));
    }
    for (o, h) in hyper.iter().enumerate() {
        if h.lengthscales.len() != d {
            return Err(Error::invalid(format!(
                "{who}: output {o} has {} length-scales for {d} input dimensions",
                h.lengthscales.len()
            )));
        }
        let ok = h.lengthscales.iter().all(|l| l.is_finite() && *l > 0.0)
            && h.signal_std.is_finite()
            && h.signal_std > 0.0
            && h.noise_std.is_finite()
            && h.noise_std >= 0.0;
        if !ok {
            return Err(Error::invalid(format!(
                "{who}: output {o}: length-scales and signal_std must be finite and positive, noise_std finite and ≥ 0; got lengthscales {:?}, signal_std {}, noise_std {}",
                h.lengthscales.as_slice(),
                h.signal_std,
                h.noise_std
            )));
        }
    }
    Ok(hyper)
}

/// θ in standardised units of the hyper-parameters `h` in data units, for
/// inputs scaled by `x_scale` and an output scaled by `y_scale`.
pub(super) fn standardised_theta(h: &Hyper, x_scale: &Vector, y_scale: f64) -> Theta {
    Theta {
        log_ell: (0..x_scale.len())
            .map(|t| (h.lengthscales[t] / x_scale[t]).ln())
            .collect(),
        log_sf: (h.signal_std / y_scale).ln(),
        // A noise-free GP keeps a finite logarithm whose exp is 0.
        log_sn: (h.noise_std / y_scale).ln().max(LOG_ZERO),
    }
}

/// The first pair of rows with equal inputs and different targets.
pub(super) fn contradicting_duplicates(x: &Matrix, y: &Vector) -> Option<(usize, usize)> {
    let n = x.nrows();
    let mut order: Vec<usize> = (0..n).collect();
    let row = |i: usize| x.row(i).iter().copied().collect::<Vec<f64>>();
    order.sort_by(|&a, &b| {
        row(a)
            .partial_cmp(&row(b))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.cmp(&b))
    });
    order.windows(2).find_map(|w| {
        (row(w[0]) == row(w[1]) && y[w[0]] != y[w[1]]).then(|| (w[0].min(w[1]), w[0].max(w[1])))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hyper-parameter subset has m distinct rows in increasing order,
    /// depends on the seed, and grows by exchange: one row more data changes
    /// at most one of its rows, and every row it drops had not been chosen
    /// before or is given up for the new row.
    #[test]
    fn the_hyper_parameter_subset_changes_by_at_most_one_row_per_added_row() {
        let m = 50;
        let mut prev = hyper_subset_rows(120, m, 4);
        assert_eq!(prev.len(), m);
        assert!(prev.windows(2).all(|w| w[0] < w[1]) && prev[m - 1] < 120);
        assert_ne!(prev, hyper_subset_rows(120, m, 5));
        for n in 121..400 {
            let next = hyper_subset_rows(n, m, 4);
            let dropped = prev.iter().filter(|i| !next.contains(i)).count();
            assert!(dropped <= 1, "n = {n}: {dropped} rows dropped");
            if dropped == 1 {
                assert_eq!(next[m - 1], n - 1, "n = {n}: a row left for the new one");
            } else {
                assert_eq!(next, prev);
            }
            prev = next;
        }
    }
}
