//! Learning-curve plots. (filled in by the foundation issue)
