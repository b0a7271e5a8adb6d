//! The `camera` crate (being written).
