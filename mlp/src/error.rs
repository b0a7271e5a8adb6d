//! The crate's typed error.

/// What was wrong with the arguments of a call into this crate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Error {
    /// An MLP needs at least an input and an output width.
    #[error("an MLP needs at least 2 widths (input and output), got {got}")]
    TooFewWidths {
        /// How many widths were given.
        got: usize,
    },
    /// A layer width of zero.
    #[error("width {index} of the MLP is 0; every width must be >= 1")]
    ZeroWidth {
        /// Index into `MlpConfig::widths`.
        index: usize,
    },
    /// A skip index that names no layer that could take the input again.
    #[error("skip index {skip} is out of range: it must be in 1..{layers} (the number of layers)")]
    SkipOutOfRange {
        /// The offending index.
        skip: usize,
        /// The number of layers.
        layers: usize,
    },
    /// The same skip index listed twice.
    #[error("skip index {skip} is listed more than once")]
    DuplicateSkip {
        /// The repeated index.
        skip: usize,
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
    /// A hyper-parameter outside its domain.
    #[error("{what} must be {requirement}, got {value}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// What it must be.
        requirement: &'static str,
        /// The value given.
        value: f64,
    },
    /// A cache was passed to `backward` that does not come from a forward pass of this MLP
    /// (or no forward pass has filled it yet).
    #[error("the cache does not match this MLP: {detail}")]
    CacheMismatch {
        /// What did not match.
        detail: String,
    },
}

/// Checks that a buffer has the expected length.
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), Error> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::Length {
            what,
            expected,
            got,
        })
    }
}
