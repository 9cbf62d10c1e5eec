//! The `tire` tool.
fn main() {}
