//! Trajectories: sampled joint (or task-space) paths with their times, one
//! column per degree of freedom, and the demonstration files they come from.

use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A sampled movement: strictly increasing times, positions (rows = times,
/// columns = degrees of freedom) and optionally the velocities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Shared, because the draws of one `sample` call (and their copies in a
    /// script) all have the same times: one allocation instead of one each.
    /// Serialised as a plain list.
    times: Arc<[f64]>,
    positions: Matrix,
    velocities: Option<Matrix>,
}

impl AsRef<Trajectory> for Trajectory {
    fn as_ref(&self) -> &Trajectory {
        self
    }
}

impl Trajectory {
    /// A trajectory from times and positions (one row per time).
    pub fn new(times: Vec<f64>, positions: Matrix) -> Result<Self> {
        Self::with_velocities(times, positions, None)
    }

    /// A trajectory whose parts are consistent by construction (draws from a
    /// distribution on a checked time grid): the checks of [`with_velocities`]
    /// run only in debug builds, so that sampling many trajectories does not
    /// re-scan every value.
    ///
    /// [`with_velocities`]: Trajectory::with_velocities
    pub(crate) fn trusted(
        times: Arc<[f64]>,
        positions: Matrix,
        velocities: Option<Matrix>,
    ) -> Self {
        debug_assert!(
            Self::with_velocities(times.to_vec(), positions.clone(), velocities.clone()).is_ok()
        );
        Trajectory {
            times,
            positions,
            velocities,
        }
    }

    /// Check what [`Trajectory::with_velocities`] checks, on a value made
    /// otherwise (read from a file): `load` builds nothing `new` would refuse.
    pub fn validate(&self) -> Result<()> {
        Self::with_velocities(
            self.times.to_vec(),
            self.positions.clone(),
            self.velocities.clone(),
        )
        .map(|_| ())
    }

    /// A trajectory with given velocities (same shape as the positions).
    pub fn with_velocities(
        times: Vec<f64>,
        positions: Matrix,
        velocities: Option<Matrix>,
    ) -> Result<Self> {
        if times.is_empty() {
            return Err(Error::invalid("a trajectory needs at least one time step"));
        }
        if positions.nrows() != times.len() {
            return Err(Error::invalid(format!(
                "a trajectory needs one row of positions per time: {} times but {} rows",
                times.len(),
                positions.nrows()
            )));
        }
        if positions.ncols() == 0 {
            return Err(Error::invalid(
                "a trajectory needs at least one degree of freedom",
            ));
        }
        if let Some(v) = &velocities {
            if v.shape() != positions.shape() {
                return Err(Error::invalid(format!(
                    "velocities must have the positions' shape {}x{}, got {}x{}",
                    positions.nrows(),
                    positions.ncols(),
                    v.nrows(),
                    v.ncols()
                )));
            }
        }
        if times.iter().any(|t| !t.is_finite()) || positions.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("a trajectory contains NaN or infinity"));
        }
        if let Some(i) = (1..times.len()).find(|&i| times[i] <= times[i - 1]) {
            return Err(Error::invalid(format!(
                "trajectory times must increase, but t[{}] = {} follows t[{}] = {}",
                i,
                times[i],
                i - 1,
                times[i - 1]
            )));
        }
        Ok(Trajectory {
            times: times.into(),
            positions,
            velocities,
        })
    }

    /// The sample times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Positions, rows = times, columns = degrees of freedom.
    pub fn positions(&self) -> &Matrix {
        &self.positions
    }

    /// The velocities that were given, if any.
    pub fn given_velocities(&self) -> Option<&Matrix> {
        self.velocities.as_ref()
    }

    /// Number of time steps.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Always false: a trajectory has at least one step.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.positions.ncols()
    }

    /// Last time minus first time.
    pub fn duration(&self) -> f64 {
        self.times[self.times.len() - 1] - self.times[0]
    }

    /// Velocities: the given ones, or finite differences of the positions
    /// (central in the interior, for uneven spacing the three-point formula;
    /// one-sided at the two ends; zero for a single sample).
    pub fn velocities(&self) -> Matrix {
        match &self.velocities {
            Some(v) => v.clone(),
            None => finite_differences(&self.times, &self.positions),
        }
    }

    /// The positions at time `t`, linearly interpolated between samples.
    ///
    /// Outside [first time, last time] the end posture is held (a movement
    /// that has finished stays where it ended). NaN is an error.
    pub fn at(&self, t: f64) -> Result<Vector> {
        if !t.is_finite() {
            return Err(Error::invalid(format!(
                "a trajectory can be read at a finite time, got {t}"
            )));
        }
        let ts = &self.times;
        let n = ts.len();
        if t <= ts[0] {
            return Ok(self.positions.row(0).transpose());
        }
        if t >= ts[n - 1] {
            return Ok(self.positions.row(n - 1).transpose());
        }
        // First index with ts[i] > t; 1 <= i <= n-1 here.
        let i = ts.partition_point(|&x| x <= t);
        let (t0, t1) = (ts[i - 1], ts[i]);
        let a = (t - t0) / (t1 - t0);
        Ok((self.positions.row(i - 1) * (1.0 - a) + self.positions.row(i) * a).transpose())
    }

    /// A copy with the times shifted so that the first one is 0.
    pub fn from_zero(&self) -> Trajectory {
        let t0 = self.times[0];
        Trajectory {
            times: self.times.iter().map(|t| t - t0).collect::<Vec<_>>().into(),
            positions: self.positions.clone(),
            velocities: self.velocities.clone(),
        }
    }
}

/// d/dt of the columns of `x` sampled at increasing `times`.
///
/// Interior: the second-order three-point formula for uneven steps
/// h₋ = tᵢ − tᵢ₋₁, h₊ = tᵢ₊₁ − tᵢ:
/// ẋᵢ ≈ (h₋² xᵢ₊₁ − h₊² xᵢ₋₁ + (h₊² − h₋²) xᵢ) / (h₋ h₊ (h₋ + h₊)),
/// which is the central difference for even steps. Ends: one-sided.
pub fn finite_differences(times: &[f64], x: &Matrix) -> Matrix {
    let n = times.len();
    let mut d = Matrix::zeros(x.nrows(), x.ncols());
    if n < 2 {
        return d;
    }
    for c in 0..x.ncols() {
        d[(0, c)] = (x[(1, c)] - x[(0, c)]) / (times[1] - times[0]);
        d[(n - 1, c)] = (x[(n - 1, c)] - x[(n - 2, c)]) / (times[n - 1] - times[n - 2]);
        for i in 1..n - 1 {
            let hm = times[i] - times[i - 1];
            let hp = times[i + 1] - times[i];
            d[(i, c)] = (hm * hm * x[(i + 1, c)] - hp * hp * x[(i - 1, c)]
                + (hp * hp - hm * hm) * x[(i, c)])
                / (hm * hp * (hm + hp));
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Trajectory {
        // Uneven times; x = t², so ẋ = 2t exactly in the interior.
        let times = vec![0.0, 0.1, 0.25, 0.3, 0.5, 0.8];
        let pos = Matrix::from_fn(times.len(), 2, |i, j| times[i] * times[i] * (j + 1) as f64);
        Trajectory::new(times, pos).unwrap()
    }

    #[test]
    fn finite_differences_exact_for_quadratics() {
        let tr = quad();
        let v = tr.velocities();
        for i in 1..tr.len() - 1 {
            let t = tr.times()[i];
            assert!((v[(i, 0)] - 2.0 * t).abs() < 1e-12);
            assert!((v[(i, 1)] - 4.0 * t).abs() < 1e-12);
        }
        // One-sided ends: the secant slope.
        assert!((v[(0, 0)] - 0.1).abs() < 1e-12);
        let given = Trajectory::with_velocities(
            vec![0.0, 1.0],
            Matrix::zeros(2, 1),
            Some(Matrix::from_element(2, 1, 3.0)),
        )
        .unwrap();
        assert_eq!(given.velocities()[(1, 0)], 3.0);
    }

    #[test]
    fn at_interpolates_and_holds_the_ends() {
        let tr = quad();
        let x = tr.at(0.2).unwrap();
        // Between (0.1, 0.01) and (0.25, 0.0625): 2/3 of the way.
        assert!((x[0] - (0.01 + (0.0625 - 0.01) * (0.1 / 0.15))).abs() < 1e-12);
        assert!((tr.at(0.25).unwrap()[1] - 0.125).abs() < 1e-12);
        assert_eq!(tr.at(-1.0).unwrap()[0], 0.0);
        assert!((tr.at(9.0).unwrap()[0] - 0.64).abs() < 1e-12);
        assert!(tr.at(f64::NAN).is_err());
    }
}
