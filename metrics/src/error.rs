//! The crate's error type: every variant says which argument was wrong and with which value.

/// Bad arguments to a metric.
///
/// The `Display` form is one readable line, e.g.
/// `pred has 12 values but target has 9` or
/// `pred[4] is NaN (every value must be finite)`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Two arrays that must be the same length are not.
    #[error("{left} has {left_len} values but {right} has {right_len}")]
    LengthMismatch {
        /// The first argument's name ("pred").
        left: &'static str,
        /// Its length.
        left_len: usize,
        /// The second argument's name ("target", "mask").
        right: &'static str,
        /// Its length.
        right_len: usize,
    },
    /// An array does not hold `height * width * channels` values.
    #[error("{what} has {len} values, expected {height} x {width} x {channels} = {expected}")]
    ShapeMismatch {
        /// The argument's name.
        what: &'static str,
        /// Its length.
        len: usize,
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
        /// Channels per pixel.
        channels: usize,
        /// `height * width * channels` (saturating).
        expected: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}[{index}] is {value} (every value must be finite)")]
    NonFinite {
        /// The argument's name.
        what: &'static str,
        /// The position of the first offending value.
        index: usize,
        /// The value itself.
        value: f32,
    },
    /// There is nothing to average: empty images, or a mask that selects no pixel.
    #[error("{what} is empty: nothing to average")]
    Empty {
        /// What was empty ("pred", "mask selection", "summary").
        what: &'static str,
    },
    /// The image is smaller than the SSIM window in at least one direction.
    #[error(
        "image is {width} x {height} pixels, smaller than the {window} x {window} SSIM window"
    )]
    TooSmall {
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
        /// The window's side in pixels (11).
        window: usize,
    },
    /// A mean squared error that is negative or not finite (so it has no PSNR).
    #[error("mse must be finite and >= 0, got {value}")]
    InvalidMse {
        /// The value given.
        value: f64,
    },
    /// An opacity threshold that is NaN or infinite.
    #[error("opacity threshold must be finite, got {value}")]
    InvalidThreshold {
        /// The value given.
        value: f32,
    },
    /// An image with zero channels.
    #[error("an image needs at least one channel, got {channels}")]
    NoChannels {
        /// The channel count given.
        channels: usize,
    },
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Both slices have the same length.
pub(crate) fn same_len(left: &'static str, a: usize, right: &'static str, b: usize) -> Result<()> {
    if a != b {
        return Err(Error::LengthMismatch {
            left,
            left_len: a,
            right,
            right_len: b,
        });
    }
    Ok(())
}

/// Every value is finite.
pub(crate) fn all_finite(what: &'static str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}
