//! modpol — a scriptable runtime for learning modular robot policies.
//!
//! Movement primitives (DMPs, ProMPs), upper-level policies (linear-Gaussian,
//! CrKR's kernel policy), policy search (contextual episodic REPS, with CrKR,
//! RWR and CMA-ES as baselines) and physics-simulated tasks are plain Rust
//! values in the layers below. REPS's hierarchical (HiREPS), sequential and
//! model-based (GPREPS) variants are planned, not implemented yet. The
//! [`script`] layer exposes them to Rhai scripts, and [`Runtime`] is the embeddable
//! entry point. See `ARCHITECTURE.md` for the layering rules.

pub mod error;
pub mod experiment;
pub mod host;
pub mod io;
pub mod learn;
pub mod math;
pub mod memory;
pub mod model;
pub mod plot;
pub mod policy;
pub mod primitives;
pub mod progress;
pub mod repl;
pub mod rng;
pub mod sandbox;
pub mod script;
pub mod sim;
pub mod task;

pub use error::{Error, Result};
pub use sandbox::FileAccess;
pub use script::{Limits, Runtime, ScriptError};

/// serde_json, for the exported `policy_plumbing!` and `learner_plumbing!`
/// macros (so a host crate needs no serde_json of its own to use them).
#[doc(hidden)]
pub use serde_json as __serde_json;
