//! Upper-level policies π(θ|s): the linear-Gaussian policy (mixtures arrive with HiREPS).

pub mod linear_gaussian;
