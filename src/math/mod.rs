//! Numerical building blocks shared by every layer: vector and matrix aliases,
//! numerically safe linear algebra (Cholesky solves with jitter, eigenvalue
//! floors), Gaussians, context features φ(s) and the REPS dual kernel.

pub mod dual;
pub mod features;
pub mod format;
pub mod gaussian;
pub mod linalg;

/// A dense column vector of `f64` (nalgebra), the `Vector` type of scripts.
pub type Vector = nalgebra::DVector<f64>;
/// A dense matrix of `f64` (nalgebra), the `Matrix` type of scripts.
pub type Matrix = nalgebra::DMatrix<f64>;
