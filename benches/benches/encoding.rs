//! Benchmarks of `encoding` (being written).
fn main() {}
