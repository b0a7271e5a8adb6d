//! Benchmarks of `camera` (being written).
fn main() {}
