//! Experiments: learning curves over trials, the per-iteration history of what
//! the rollouts produced, and the learning loop that produces both.

pub mod curve;
pub mod history;
pub mod runner;
