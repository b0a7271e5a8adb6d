//! The `volume` crate (being written).
