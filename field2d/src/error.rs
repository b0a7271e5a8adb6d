//! The crate's typed error.

/// What was wrong with the arguments of a call into this crate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image with no pixels.
    #[error("the image is empty ({width}x{height} pixels); it needs at least one pixel")]
    EmptyImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// A buffer whose length does not match the shapes.
    #[error("{what} has length {got}, expected {expected}")]
    Length {
        /// Which buffer.
        what: &'static str,
        /// The length the shapes imply.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A configuration value (of [`FieldConfig`](crate::FieldConfig), the sampler or the
    /// sweep) outside its domain.
    #[error("{what} must be {requirement}, got {value}")]
    InvalidConfig {
        /// Which value (`"width"`, `"depth"`, `"batch"`, `"lr"`, `"freqs"`, ...).
        what: &'static str,
        /// What it must be.
        requirement: String,
        /// The value given, as written.
        value: String,
    },
    /// A coordinate outside the image's `[0, 1]^2` square (or not finite).
    #[error("coordinate ({x}, {y}) is outside [0, 1] x [0, 1]")]
    CoordinateOutOfRange {
        /// Horizontal coordinate (column direction).
        x: f32,
        /// Vertical coordinate (row direction).
        y: f32,
    },
    /// Training produced a non-finite loss.
    #[error("training diverged at step {step}: the batch loss is {loss}")]
    Diverged {
        /// The step (1-based) whose loss was not finite.
        step: u64,
        /// The loss.
        loss: f64,
    },
    /// Training produced a non-finite gradient (the loss was finite).
    #[error("training diverged at step {step}: a gradient is not finite (batch loss {loss})")]
    NonFiniteGradient {
        /// The step (1-based).
        step: u64,
        /// The batch loss.
        loss: f64,
    },
    /// An error of the positional encoding.
    #[error("positional encoding: {0}")]
    Encoding(#[from] encoding::Error),
    /// An error of the MLP or the optimiser.
    #[error("MLP: {0}")]
    Mlp(#[from] mlp::Error),
}

impl Error {
    /// An [`Error::InvalidConfig`].
    pub(crate) fn config(
        what: &'static str,
        requirement: impl Into<String>,
        value: impl std::fmt::Display,
    ) -> Error {
        Error::InvalidConfig {
            what,
            requirement: requirement.into(),
            value: value.to_string(),
        }
    }
}
