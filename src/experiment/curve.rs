//! Learning curves. (filled in by the foundation issue)
