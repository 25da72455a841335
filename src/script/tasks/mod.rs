//! The tasks as script values, in one module:
//!
//! - `defined.rs`: tasks a script defines with closures (`task(#{ ... })`) and
//!   the built-in benchmarks, as one `Task` value, and how `learn`/`evaluate`
//!   accept any task (also a registered Rust one);
//! - `defined_seq.rs`: sequential tasks a script defines with closures
//!   (`sequential_task(#{ ... })`) and the LQ chain benchmark;
//! - `simulated.rs`: the robot tasks (`hockey_target`, `hockey_sequential`,
//!   `tetherball`) and the methods every simulated task has;
//! - `options.rs`: their scene options, each declared once in a table (key,
//!   field, reader, doc line; the default from the struct's `Default`);
//! - `sequential.rs`: the sequential hockey game's own methods;
//! - `outcome.rs`: a rollout's outcome as a map and back.

mod defined;
mod defined_seq;
mod options;
mod outcome;
mod sequential;
mod simulated;

pub(crate) use defined::{task_arg, with_task};
pub use defined::{ScriptTask, ScriptTaskSpec, TaskValue};
pub use outcome::{outcome_from_map, outcome_to_map};

use super::core::Registrar;

/// Register every task constructor and method.
pub fn register(r: &mut Registrar) {
    r.domain("tasks");
    defined::register(r);
    simulated::register(r);
    sequential::register(r);
}
