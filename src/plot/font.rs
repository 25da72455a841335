//! The shipped font. (filled in by the foundation issue)
