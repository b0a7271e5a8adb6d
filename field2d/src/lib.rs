//! The 2D neural field: positional encoding + MLP fitted to one photograph.
//!
//! This crate is a skeleton: the core crates it composes ([`encoding`], [`mlp`]) exist, and
//! the pixel sampler, model, training loop and reconstruction arrive with issue 3
//! ("The 2D neural field: `field2d` and `nerf fit-image`").
#![deny(missing_docs)]

pub use encoding;
pub use mlp;
