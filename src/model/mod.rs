//! Learned forward models for model-based learners: what GPREPS fits to the
//! stage data of real rollouts and then samples instead of the simulator.
//!
//! [`gp`] holds Gaussian-process regression (exact and FITC-sparse) with an
//! ARD squared-exponential kernel and hyper-parameters by marginal likelihood;
//! [`forward`] composes one GP per learnable stage of a task's
//! [`crate::task::TaskModel`] into a model of the whole rollout.

pub mod forward;
pub mod gp;

pub use gp::{Gp, GpOptions, Hyper, Sparse};
