//! Trajectories: sampled joint (or task-space) paths with their times, one
//! column per degree of freedom, and the demonstration files they come from.

use crate::error::{Error, Result};
use crate::math::Matrix;
use serde::{Deserialize, Serialize};

/// A sampled movement: strictly increasing times, positions (rows = times,
/// columns = degrees of freedom) and optionally the velocities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    times: Vec<f64>,
    positions: Matrix,
    velocities: Option<Matrix>,
}

impl Trajectory {
    /// A trajectory from times and positions (one row per time).
    pub fn new(times: Vec<f64>, positions: Matrix) -> Result<Self> {
        Self::with_velocities(times, positions, None)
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
            times,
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
}
