//! The `modpol` command line.
fn main() {}
