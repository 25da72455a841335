//! Experiments: learning curves over trials, the per-iteration history of what
//! the rollouts produced, the learning loop that produces both (with its
//! sequential side: decision steps played by step policies), parameter
//! sweeps with their result store, and SLURM job arrays of sweeps.

pub mod curve;
pub mod history;
pub mod runner;
pub mod sequential;
pub mod submit;
pub mod sweep;
