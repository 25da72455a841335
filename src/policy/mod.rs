//! Upper-level policies π(θ|s): linear-Gaussian and mixtures of them.

pub mod linear_gaussian;
pub mod mixture;
