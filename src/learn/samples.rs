//! Samples for policy search: one row per episode (or decision step) with its
//! context s_i, parameters θ_i and return R_i, plus optional fields for the
//! next context s'_i and the decision step k_i of sequential decision
//! problems (kept and checked, but no learner reads them yet: sequential REPS
//! is planned).

use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

/// N samples (s_i, θ_i, R_i), stored as matrices with one row per sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// Contexts, N × dim s (dim s may be 0).
    pub contexts: Matrix,
    /// Parameters, N × dim θ.
    pub params: Matrix,
    /// Returns R_i.
    pub returns: Vector,
    /// Next contexts s'_i (N × dim s), for sequential decision problems.
    pub next_contexts: Option<Matrix>,
    /// Decision step k_i of each sample (0-based), for sequential problems.
    pub steps: Option<Vec<usize>>,
}

impl Samples {
    /// Samples from matrices, checking that the row counts agree and that every
    /// value is finite (a NaN return names its sample).
    pub fn new(contexts: Matrix, params: Matrix, returns: Vector) -> Result<Self> {
        let n = returns.len();
        if n == 0 {
            return Err(Error::invalid("samples need at least one episode"));
        }
        if contexts.nrows() != n || params.nrows() != n {
            return Err(Error::invalid(format!(
                "samples need one context and one θ per return: got {} contexts, {} θ and {n} returns",
                contexts.nrows(),
                params.nrows()
            )));
        }
        if params.ncols() == 0 {
            return Err(Error::invalid("samples need θ of at least one dimension"));
        }
        if let Some(i) = returns.iter().position(|r| !r.is_finite()) {
            return Err(Error::invalid(format!(
                "the return of sample {i} is {} (returns must be finite numbers)",
                returns[i]
            )));
        }
        if let Some(i) = (0..n).find(|&i| params.row(i).iter().any(|x| !x.is_finite())) {
            return Err(Error::invalid(format!(
                "θ of sample {i} contains NaN or infinity"
            )));
        }
        if let Some(i) = (0..n).find(|&i| contexts.row(i).iter().any(|x| !x.is_finite())) {
            return Err(Error::invalid(format!(
                "the context of sample {i} contains NaN or infinity"
            )));
        }
        Ok(Samples {
            contexts,
            params,
            returns,
            next_contexts: None,
            steps: None,
        })
    }

    /// Samples from per-episode vectors (all contexts of one length, all θ of one length).
    pub fn from_rows(contexts: &[Vector], params: &[Vector], returns: &[f64]) -> Result<Self> {
        let n = returns.len();
        if contexts.len() != n || params.len() != n {
            return Err(Error::invalid(format!(
                "samples need one context and one θ per return: got {} contexts, {} θ and {n} returns",
                contexts.len(),
                params.len()
            )));
        }
        let dc = contexts.first().map(|c| c.len()).unwrap_or(0);
        let dp = params.first().map(|p| p.len()).unwrap_or(0);
        if let Some(i) = contexts.iter().position(|c| c.len() != dc) {
            return Err(Error::invalid(format!(
                "context {i} has dimension {} but context 0 has {dc}",
                contexts[i].len()
            )));
        }
        if let Some(i) = params.iter().position(|p| p.len() != dp) {
            return Err(Error::invalid(format!(
                "θ {i} has dimension {} but θ 0 has {dp}",
                params[i].len()
            )));
        }
        let c = Matrix::from_fn(n, dc, |i, j| contexts[i][j]);
        let p = Matrix::from_fn(n, dp, |i, j| params[i][j]);
        Samples::new(c, p, Vector::from_column_slice(returns))
    }

    /// The same samples with next contexts and decision steps attached.
    pub fn with_next(mut self, next_contexts: Matrix, steps: Vec<usize>) -> Result<Self> {
        if next_contexts.nrows() != self.len() || steps.len() != self.len() {
            return Err(Error::invalid(format!(
                "expected {} next contexts and steps, got {} and {}",
                self.len(),
                next_contexts.nrows(),
                steps.len()
            )));
        }
        self.next_contexts = Some(next_contexts);
        self.steps = Some(steps);
        Ok(self)
    }

    /// Number of samples N.
    pub fn len(&self) -> usize {
        self.returns.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.returns.is_empty()
    }

    /// Dimension of the contexts.
    pub fn context_dim(&self) -> usize {
        self.contexts.ncols()
    }

    /// Dimension of θ.
    pub fn param_dim(&self) -> usize {
        self.params.ncols()
    }

    /// Context s_i.
    pub fn context(&self, i: usize) -> Vector {
        self.contexts.row(i).transpose()
    }

    /// Parameters θ_i.
    pub fn param(&self, i: usize) -> Vector {
        self.params.row(i).transpose()
    }

    /// Check that these samples fit a policy of the given dimensions.
    pub fn check_dims(&self, context_dim: usize, param_dim: usize) -> Result<()> {
        if self.param_dim() != param_dim {
            return Err(Error::invalid(format!(
                "the samples' θ have dimension {} but the policy's θ has {param_dim}",
                self.param_dim()
            )));
        }
        if self.context_dim() != context_dim {
            return Err(Error::invalid(format!(
                "the samples' contexts have dimension {} but the policy expects {context_dim}",
                self.context_dim()
            )));
        }
        Ok(())
    }

    /// Mean return.
    pub fn mean_return(&self) -> f64 {
        self.returns.mean()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn construction_checks() {
        let s = Samples::from_rows(
            &[Vector::from_vec(vec![1.0]), Vector::from_vec(vec![2.0])],
            &[
                Vector::from_vec(vec![0.0, 1.0]),
                Vector::from_vec(vec![1.0, 1.0]),
            ],
            &[1.0, 2.0],
        )
        .unwrap();
        assert_eq!((s.len(), s.context_dim(), s.param_dim()), (2, 1, 2));
        assert_eq!(s.param(1).as_slice(), &[1.0, 1.0]);
        assert!(s.check_dims(1, 3).is_err());
        let e =
            Samples::from_rows(&[Vector::zeros(0)], &[Vector::zeros(1)], &[f64::NAN]).unwrap_err();
        assert!(e.to_string().contains("sample 0"));
        assert!(Samples::from_rows(&[Vector::zeros(0)], &[Vector::zeros(1)], &[1.0, 2.0]).is_err());
    }
}
