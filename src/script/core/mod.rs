//! The conventions every binding follows, in one place: how a domain registers
//! functions with their one-line help (`Registrar`), how options maps are
//! checked (`Opts`), how script values become vectors and matrices (numbers may
//! be integers or floats), how crate errors become Rhai errors, and `guard`,
//! which turns a panic inside a native function into a script error instead of
//! letting it cross into the engine.
//!
//! One file per concern: `guard.rs` (panics become script errors),
//! `convert.rs` (script values to vectors, matrices, numbers), `opts.rs`
//! (options maps), `env.rs` (the seeded generator and the running AST),
//! `docs.rs` (`modpol doc`'s entries), `registrar.rs` (registration and the
//! saveable types).

mod convert;
mod docs;
mod env;
mod guard;
mod opts;
mod registrar;

pub use convert::*;
pub use docs::{DocEntry, Docs, OptionDoc};
pub use env::{with_thread_rng, ScriptEnv, SweepState};
pub use guard::{guard, install_panic_hook};
pub use opts::Opts;
pub use registrar::{Registrar, Saveables};

use rhai::{Dynamic, EvalAltResult, Position};

/// The result type of every native function.
pub type RResult<T> = Result<T, Box<EvalAltResult>>;

/// A script error with a message (the engine adds the position of the call).
pub fn err(msg: impl Into<String>) -> Box<EvalAltResult> {
    EvalAltResult::ErrorRuntime(Dynamic::from(msg.into()), Position::NONE).into()
}

impl From<crate::Error> for Box<EvalAltResult> {
    fn from(e: crate::Error) -> Self {
        err(e.to_string())
    }
}
