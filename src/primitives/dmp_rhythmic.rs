//! Helpers of the rhythmic DMP: estimating the period of a periodic
//! demonstration from its autocorrelation.

use super::trajectory::Trajectory;
use crate::error::{Error, Result};

/// The period of a periodic demonstration.
///
/// The demonstration is resampled evenly (at most 4000 points), each degree of
/// freedom is centred and scaled to unit variance, and the summed
/// autocorrelation r(ℓ) (normalised by the overlap) is searched for its first
/// peak after it has gone negative; a parabola through the peak and its
/// neighbours refines the lag. Needs at least about 1.5 periods.
pub fn estimate_period(demo: &Trajectory) -> Result<f64> {
    let m = demo.len().clamp(16, 4000);
    let t0 = demo.times()[0];
    let dur = demo.duration();
    let step = dur / (m - 1) as f64;
    let dof = demo.dof();
    let samples = (0..m)
        .map(|k| demo.at(t0 + k as f64 * step))
        .collect::<Result<Vec<_>>>()?;
    let mut xs: Vec<Vec<f64>> = (0..dof)
        .map(|d| samples.iter().map(|p| p[d]).collect())
        .collect();
    let mut signals = Vec::new();
    for x in &mut xs {
        let mean = x.iter().sum::<f64>() / m as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m as f64;
        if var > 1e-24 {
            let sd = var.sqrt();
            signals.push(x.iter().map(|v| (v - mean) / sd).collect::<Vec<f64>>());
        }
    }
    let none = || {
        Error::invalid(
            "cannot find a period in the demonstration (it needs about 1.5 periods or more); give it as #{ period: P }",
        )
    };
    if signals.is_empty() {
        return Err(none());
    }
    let max_lag = (m * 3) / 4;
    let r: Vec<f64> = (0..max_lag)
        .map(|l| {
            let mut s = 0.0;
            for x in &signals {
                for k in 0..m - l {
                    s += x[k] * x[k + l];
                }
            }
            s / (m - l) as f64
        })
        .collect();
    let first_neg = r.iter().position(|&v| v < 0.0).ok_or_else(none)?;
    let mut best = None;
    for l in first_neg.max(1)..max_lag - 1 {
        if r[l] > 0.0 && r[l] >= r[l - 1] && r[l] >= r[l + 1] {
            best = Some(l);
            break;
        }
    }
    let l = best.ok_or_else(none)?;
    let (a, b, c) = (r[l - 1], r[l], r[l + 1]);
    let denom = a - 2.0 * b + c;
    let shift = if denom.abs() > 1e-300 {
        (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Ok((l as f64 + shift) * step)
}
