//! The REPL (placeholder until the REPL lands).
use crate::Runtime;
/// Run the REPL.
pub fn run(_rt: &mut Runtime) -> std::io::Result<()> {
    Ok(())
}
