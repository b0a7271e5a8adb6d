//! The crate's typed error.

/// What was wrong with the arguments of a `volume` function.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The number of samples per ray was zero.
    #[error("samples per ray must be > 0, got 0")]
    ZeroSamples,
    /// An array's length is not a whole number of rays.
    #[error("{name} has length {len}, which is not a multiple of {samples} samples per ray")]
    NotWholeRays {
        /// Which argument.
        name: &'static str,
        /// Its length.
        len: usize,
        /// Samples per ray.
        samples: usize,
    },
    /// An array's length does not match the shape implied by the others.
    #[error("{name} has length {got}, expected {expected} (shape {shape})")]
    Length {
        /// Which argument.
        name: &'static str,
        /// Its length.
        got: usize,
        /// The length implied by the other arguments.
        expected: usize,
        /// The expected shape, such as `"[rays, samples, 3]"`.
        shape: &'static str,
    },
    /// A value is outside the range the function accepts.
    #[error("{name}[{index}] must be {requirement}, got {value}")]
    Value {
        /// Which argument.
        name: &'static str,
        /// Flat index of the offending element.
        index: usize,
        /// The offending value.
        value: f32,
        /// What was required, such as `"finite and >= 0"`.
        requirement: &'static str,
    },
    /// A depth gradient was given but the input carries no sample distances `t`.
    #[error(
        "grad_depth was given but the input has no sample distances t (depth was not rendered)"
    )]
    DepthWithoutT,
    /// The distortion loss was asked of an input that carries no sample distances `t`.
    #[error("the distortion loss needs the sample distances t, and the input has none")]
    DistortionWithoutT,
    /// Packed rays: `ray_offsets` is empty (it needs `rays + 1` entries).
    #[error("ray_offsets must have rays + 1 >= 1 entries, got none")]
    NoOffsets,
    /// Packed rays: `ray_offsets[0]` is not 0.
    #[error("ray_offsets[0] must be 0, got {0}")]
    OffsetsStart(u32),
    /// Packed rays: `ray_offsets` decreases somewhere.
    #[error(
        "ray_offsets must be non-decreasing, got ray_offsets[{index}] = {value} after {previous}"
    )]
    OffsetsDecrease {
        /// The first index where it decreases.
        index: usize,
        /// `ray_offsets[index]`.
        value: u32,
        /// `ray_offsets[index - 1]`.
        previous: u32,
    },
}
