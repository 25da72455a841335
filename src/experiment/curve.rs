//! Learning curves: the expected return against the number of real
//! interactions, as mean ± std over independent trials, keeping every trial's
//! values so that other statistics can be computed later.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// A learning curve over trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    /// The legend label.
    pub label: String,
    /// Interaction counts (the x axis).
    pub x: Vec<f64>,
    /// Mean over trials at each x.
    pub mean: Vec<f64>,
    /// Standard deviation over trials at each x (0 for a single trial).
    pub std: Vec<f64>,
    /// Per-trial values: `trials[k][i]` is trial k at `x[i]` (may be empty for
    /// a curve made by hand from mean and std).
    pub trials: Vec<Vec<f64>>,
}

impl Curve {
    /// A curve from its parts, checking that the lengths agree.
    pub fn new(
        label: impl Into<String>,
        x: Vec<f64>,
        mean: Vec<f64>,
        std: Vec<f64>,
    ) -> Result<Self> {
        if mean.len() != x.len() || std.len() != x.len() {
            return Err(Error::invalid(format!(
                "a curve needs x, mean and std of equal length, got {}, {} and {}",
                x.len(),
                mean.len(),
                std.len()
            )));
        }
        if std.iter().any(|s| *s < 0.0) {
            return Err(Error::invalid("a curve's std must not be negative"));
        }
        Ok(Curve {
            label: label.into(),
            x,
            mean,
            std,
            trials: Vec::new(),
        })
    }

    /// Check what [`Curve::new`] checks, and that each trial has a value per
    /// x, on a value read from a file.
    pub fn validate(&self) -> Result<()> {
        Curve::new(
            self.label.clone(),
            self.x.clone(),
            self.mean.clone(),
            self.std.clone(),
        )?;
        if let Some((i, t)) = self
            .trials
            .iter()
            .enumerate()
            .find(|(_, t)| t.len() != self.x.len())
        {
            return Err(Error::invalid(format!(
                "a curve's trial {i} has {} values for {} x positions",
                t.len(),
                self.x.len()
            )));
        }
        Ok(())
    }

    /// A curve from per-trial values at shared x positions: the mean and the
    /// sample standard deviation (n − 1; 0 with one trial) at each x.
    pub fn from_trials(
        label: impl Into<String>,
        x: Vec<f64>,
        trials: Vec<Vec<f64>>,
    ) -> Result<Self> {
        if trials.is_empty() {
            return Err(Error::invalid("a curve needs at least one trial"));
        }
        if let Some((k, t)) = trials.iter().enumerate().find(|(_, t)| t.len() != x.len()) {
            return Err(Error::invalid(format!(
                "trial {k} has {} values but the curve has {} x positions",
                t.len(),
                x.len()
            )));
        }
        let n = trials.len() as f64;
        let mean: Vec<f64> = (0..x.len())
            .map(|i| trials.iter().map(|t| t[i]).sum::<f64>() / n)
            .collect();
        let std: Vec<f64> = (0..x.len())
            .map(|i| {
                if trials.len() < 2 {
                    0.0
                } else {
                    let ss: f64 = trials.iter().map(|t| (t[i] - mean[i]).powi(2)).sum();
                    (ss / (n - 1.0)).sqrt()
                }
            })
            .collect();
        Ok(Curve {
            label: label.into(),
            x,
            mean,
            std,
            trials,
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the curve has no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The curve as CSV: `x,mean,std,trial_0,trial_1,...`.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("x,mean,std");
        for k in 0..self.trials.len() {
            out.push_str(&format!(",trial_{k}"));
        }
        out.push('\n');
        for i in 0..self.x.len() {
            out.push_str(&format!("{},{},{}", self.x[i], self.mean[i], self.std[i]));
            for t in &self.trials {
                out.push_str(&format!(",{}", t[i]));
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std() {
        let c = Curve::from_trials("a", vec![10.0, 20.0], vec![vec![1.0, 2.0], vec![3.0, 6.0]])
            .unwrap();
        assert_eq!(c.mean, vec![2.0, 4.0]);
        assert!((c.std[0] - 2f64.sqrt()).abs() < 1e-12);
        assert!((c.std[1] - 8f64.sqrt()).abs() < 1e-12);
        assert!(c.to_csv().starts_with("x,mean,std,trial_0,trial_1\n10,2,"));
        assert!(Curve::from_trials("a", vec![1.0], vec![vec![1.0, 2.0]]).is_err());
        assert!(Curve::new("a", vec![1.0], vec![], vec![]).is_err());
    }
}
