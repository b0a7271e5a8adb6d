//! The `sampling` crate (being written).
