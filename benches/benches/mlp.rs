//! Benchmarks of `mlp` (being written).
fn main() {}
