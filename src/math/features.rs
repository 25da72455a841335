//! Context features φ(s) for upper-level policies and REPS value functions:
//! constant, linear, quadratic and radial-basis features of a context s.
//!
//! φ(s) never contains the constant 1: the policy mean a + Aφ(s) carries its own
//! offset a, and the REPS dual is invariant to a constant in V(s) = vᵀφ(s) (a
//! constant column would only make its Hessian singular). `Constant` is
//! therefore the empty feature vector, which turns contextual REPS into plain
//! episodic REPS.

use super::{Matrix, Vector};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// A context feature map φ(s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Features {
    /// φ(s) = [] (no context dependence; the policy is N(a, Σ)).
    Constant,
    /// φ(s) = s.
    Linear,
    /// φ(s) = [s, s_i s_j for i ≤ j]: d + d(d+1)/2 features.
    Quadratic,
    /// φ_k(s) = exp(−‖s − c_k‖² / (2 w²)) for each centre c_k (a row of `centres`).
    Rbf {
        /// One centre per row, `context_dim` columns.
        centres: Matrix,
        /// The bandwidth w (> 0).
        width: f64,
    },
}

impl Features {
    /// The feature kind by name: "constant", "linear" or "quadratic".
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "constant" | "none" => Ok(Features::Constant),
            "linear" => Ok(Features::Linear),
            "quadratic" => Ok(Features::Quadratic),
            other => Err(Error::invalid(format!(
                "features must be \"constant\", \"linear\" or \"quadratic\" (or rbf_features(centres, width)), got \"{other}\""
            ))),
        }
    }

    /// RBF features, checking the bandwidth and the centres.
    pub fn rbf(centres: Matrix, width: f64) -> Result<Self> {
        if !(width.is_finite() && width > 0.0) {
            return Err(Error::invalid(format!(
                "the RBF width must be a positive number, got {width}"
            )));
        }
        if centres.nrows() == 0 {
            return Err(Error::invalid("RBF features need at least one centre"));
        }
        if centres.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("RBF centres must be finite numbers"));
        }
        Ok(Features::Rbf { centres, width })
    }

    /// A short name for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Features::Constant => "constant",
            Features::Linear => "linear",
            Features::Quadratic => "quadratic",
            Features::Rbf { .. } => "rbf",
        }
    }

    /// Number of features for a context of dimension `context_dim`.
    pub fn dim(&self, context_dim: usize) -> usize {
        match self {
            Features::Constant => 0,
            Features::Linear => context_dim,
            // Saturating: a context too large for its features to be counted
            // is refused by whatever would allocate them, not wrapped around.
            Features::Quadratic => context_dim
                .saturating_add(context_dim.saturating_mul(context_dim.saturating_add(1)) / 2),
            Features::Rbf { centres, .. } => centres.nrows(),
        }
    }

    /// Check that these features can be computed for contexts of `context_dim`.
    pub fn check(&self, context_dim: usize) -> Result<()> {
        if let Features::Rbf { centres, .. } = self {
            if centres.ncols() != context_dim {
                return Err(Error::invalid(format!(
                    "RBF centres have {} columns but the context has dimension {context_dim}",
                    centres.ncols()
                )));
            }
        }
        Ok(())
    }

    /// φ(s). The caller guarantees that `s` has the dimension the features were
    /// made for (see [`Features::phi_checked`]); for RBF features a mismatched
    /// context is compared on the common coordinates only, never a panic.
    pub fn phi(&self, s: &Vector) -> Vector {
        match self {
            Features::Constant => Vector::zeros(0),
            Features::Linear => s.clone(),
            Features::Quadratic => {
                let d = s.len();
                let mut out = Vec::with_capacity(self.dim(d));
                out.extend(s.iter().copied());
                for i in 0..d {
                    for j in i..d {
                        out.push(s[i] * s[j]);
                    }
                }
                Vector::from_vec(out)
            }
            Features::Rbf { centres, width } => {
                let inv = 1.0 / (2.0 * width * width);
                Vector::from_fn(centres.nrows(), |k, _| {
                    let d2: f64 = centres
                        .row(k)
                        .iter()
                        .zip(s.iter())
                        .map(|(c, x)| (x - c) * (x - c))
                        .sum();
                    (-d2 * inv).exp()
                })
            }
        }
    }

    /// φ(s) after checking the context's dimension against `context_dim`.
    pub fn phi_checked(&self, s: &Vector, context_dim: usize) -> Result<Vector> {
        if s.len() != context_dim {
            return Err(Error::invalid(format!(
                "expected a context of dimension {context_dim}, got {}",
                s.len()
            )));
        }
        if s.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("the context contains NaN or infinity"));
        }
        self.check(context_dim)?;
        // Quadratic features grow as d²/2: refuse what memory cannot hold.
        crate::memory::check("features: φ(s)", &[self.dim(context_dim)], 8)?;
        Ok(self.phi(s))
    }

    /// The feature matrix Φ (N × dim φ) of the contexts in the rows of `contexts`.
    pub fn matrix(&self, contexts: &Matrix) -> Result<Matrix> {
        let d = contexts.ncols();
        self.check(d)?;
        let k = self.dim(d);
        let n = contexts.nrows();
        crate::memory::check("features: Φ (contexts × features)", &[n, k], 8)?;
        // Filled column by column (contiguous) rather than through one φ(s) per row.
        Ok(match self {
            Features::Constant => Matrix::zeros(n, 0),
            Features::Linear => contexts.clone(),
            Features::Quadratic => {
                let mut out = Matrix::zeros(n, k);
                out.columns_mut(0, d).copy_from(contexts);
                let mut j = d;
                for a in 0..d {
                    for b in a..d {
                        let col = contexts.column(a).component_mul(&contexts.column(b));
                        out.column_mut(j).copy_from(&col);
                        j += 1;
                    }
                }
                out
            }
            Features::Rbf { .. } => {
                let mut out = Matrix::zeros(n, k);
                for i in 0..n {
                    let s = contexts.row(i).transpose();
                    out.row_mut(i).copy_from(&self.phi(&s).transpose());
                }
                out
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dims_and_values() {
        let s = Vector::from_vec(vec![1.0, 2.0, 3.0]);
        assert_eq!(Features::Constant.phi(&s).len(), 0);
        assert_eq!(Features::Linear.phi(&s), s);
        let q = Features::Quadratic.phi(&s);
        assert_eq!(q.len(), Features::Quadratic.dim(3));
        assert_eq!(q.len(), 9);
        // [s, s1s1, s1s2, s1s3, s2s2, s2s3, s3s3]
        assert_eq!(q.as_slice(), &[1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 4.0, 6.0, 9.0]);
        let c = Matrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 1.0, 2.0, 5.0]);
        let r = Features::rbf(c, 2.0).unwrap();
        let p = r.phi(&s);
        assert!((p[0] - 1.0).abs() < 1e-15);
        assert!((p[1] - (-4.0f64 / 8.0).exp()).abs() < 1e-15);
        assert!(r.phi_checked(&Vector::zeros(2), 2).is_err());
        assert!(Features::rbf(Matrix::zeros(1, 1), 0.0).is_err());
        assert!(Features::from_name("cubic").is_err());
    }

    #[test]
    fn feature_matrix_rows() {
        let ctx = Matrix::from_row_slice(2, 2, &[1.0, 2.0, -1.0, 0.5]);
        let m = Features::Quadratic.matrix(&ctx).unwrap();
        assert_eq!((m.nrows(), m.ncols()), (2, 5));
        assert_eq!(
            m.row(1).iter().copied().collect::<Vec<_>>(),
            vec![-1.0, 0.5, 1.0, -0.5, 0.25]
        );
    }
}
