//! Tasks: a context distribution, a parameter space and a rollout that turns
//! (s, θ) into an outcome with a reward.

pub mod benchmarks;
pub mod hockey;
pub mod tetherball;
