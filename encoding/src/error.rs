//! The crate's error type.

/// Why an encoding could not be built or evaluated.
///
/// Every public constructor and every [`Encoding`](crate::Encoding) method that receives
/// arguments returns this instead of panicking. The enum is `#[non_exhaustive]` so that later
/// encodings (hash grid, spherical harmonics) can add their own cases.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The input dimension `d` was 0.
    #[error("input dimension must be at least 1, got 0")]
    ZeroDims,
    /// The number of frequencies `L` exceeds [`MAX_FREQS`](crate::MAX_FREQS).
    #[error("number of frequencies must be at most {max}, got {got}")]
    TooManyFrequencies {
        /// The requested `L`.
        got: usize,
        /// The largest accepted `L`.
        max: usize,
    },
    /// The encoding would produce no output (`include_input = false` and `L = 0`).
    #[error("encoding has no outputs: include_input is false and num_freqs is 0")]
    EmptyOutput,
    /// An array's length is not a whole number of rows.
    #[error("{name} has length {len}, which is not a multiple of its row width {width}")]
    NotWholeRows {
        /// Which argument (`"x"`, `"grad_out"`, ...).
        name: &'static str,
        /// Its length.
        len: usize,
        /// The row width it must be a multiple of.
        width: usize,
    },
    /// An array has the wrong length for the number of rows of the input.
    #[error("{name} must have length {expected} ({rows} rows x {width}), got {got}")]
    WrongLength {
        /// Which argument (`"out"`, `"grad_out"`, `"grad_x"`, `"grad_params"`).
        name: &'static str,
        /// The length it must have.
        expected: usize,
        /// Rows of the input.
        rows: usize,
        /// Row width of this argument.
        width: usize,
        /// The length it has.
        got: usize,
    },
    /// The parameter-gradient buffer does not have `num_params` values.
    #[error("grad_params must have length {expected} (the number of parameters), got {got}")]
    ParamsLength {
        /// `num_params` of the encoding.
        expected: usize,
        /// The buffer's length.
        got: usize,
    },
    /// An input value is NaN or infinite.
    #[error("{name}[{index}] must be finite, got {value}")]
    NonFinite {
        /// Which argument.
        name: &'static str,
        /// Flat index of the first offending value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A configuration value is outside its accepted range (hash grid, spherical harmonics).
    #[error("{name} must be {expected}, got {got}")]
    OutOfRange {
        /// Which setting (`"levels"`, `"log2_table_size"`, `"degree"`, ...).
        name: &'static str,
        /// What it must be (`"in 1..=32"`, `"one of 1, 2, 4, 8"`, ...).
        expected: &'static str,
        /// The value given.
        got: f64,
    },
    /// The hash grid's box is empty or not finite on an axis.
    #[error("aabb must have finite min < max on every axis; axis {axis} has min {min}, max {max}")]
    BadAabb {
        /// The offending axis (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The box's lower bound on that axis.
        min: f32,
        /// The box's upper bound on that axis.
        max: f32,
    },
    /// A kernel path was asked for explicitly (`forward_on`, `backward_on`) that this CPU
    /// cannot run.
    #[error("the {path} kernels cannot run on this CPU (supported here: {here})")]
    UnsupportedPath {
        /// The path asked for.
        path: simd::Path,
        /// The paths this CPU supports, comma-separated.
        here: String,
    },
}
