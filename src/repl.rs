//! The REPL (rustyline). (filled in by the foundation issue)
