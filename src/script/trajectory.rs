//! (placeholder: filled in by its issue)

use super::core::Registrar;

/// Register this domain's functions.
pub fn register(_r: &mut Registrar) {}
