//! Shared helpers of the benchmarks (being written).
