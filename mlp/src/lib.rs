//! The `mlp` crate (being written).
pub mod gemm;
