//! Experiments: learning curves over trials and the learning loop that produces them.

pub mod curve;
pub mod runner;
