//! The `eatc` binary.
fn main() {}
