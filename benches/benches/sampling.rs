//! Benchmarks of `sampling` (being written).
fn main() {}
