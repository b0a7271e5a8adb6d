//! Benchmarks of `volume` (being written).
fn main() {}
