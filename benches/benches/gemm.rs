//! Benchmarks of `gemm` (being written).
fn main() {}
