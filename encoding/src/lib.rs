//! The `encoding` crate (being written).
