//! The crate's typed error.

/// Everything that can be wrong with the arguments of a `camera` function.
///
/// Each variant's `Display` says what was wrong and with which value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A focal length (`fx`, `fy` or `f`) is not finite or not > 0.
    #[error("focal length {name} must be finite and > 0, got {value}")]
    InvalidFocal {
        /// Which focal length (`"fx"`, `"fy"`, `"f"`).
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// A principal point coordinate is not finite.
    #[error("principal point {name} must be finite, got {value}")]
    InvalidPrincipalPoint {
        /// `"cx"` or `"cy"`.
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// The image has zero width or height.
    #[error("image size must be at least 1x1, got {width}x{height}")]
    InvalidImageSize {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// A field of view outside (0, pi).
    #[error("field of view must be finite and in (0, pi) radians, got {0}")]
    InvalidFov(f32),
    /// A scale factor that is not finite or not > 0, or that overflows the image size.
    #[error("scale factor must be finite and > 0 (and keep the size within u32), got {0}")]
    InvalidScale(f32),
    /// A pose matrix holds NaN or an infinity.
    #[error("pose matrix entry ({row}, {col}) must be finite, got {value}")]
    NonFinitePose {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The value found.
        value: f64,
    },
    /// The bottom row of a 4x4 pose is not (0, 0, 0, 1).
    #[error("pose bottom row must be (0, 0, 0, 1) within {tolerance}, got {row:?}")]
    BadBottomRow {
        /// The row found.
        row: [f64; 4],
        /// The tolerance used ([`crate::RIGIDITY_TOLERANCE`]).
        tolerance: f64,
    },
    /// The rotation block has determinant <= 0: a reflection (det -1) or a singular matrix.
    #[error("pose rotation must have det +1, got det = {det} (a reflection or a singular matrix)")]
    NotProperRotation {
        /// Determinant of the 3x3 rotation block.
        det: f64,
    },
    /// The rotation block is not orthonormal (scaled or sheared).
    #[error(
        "pose rotation must be orthonormal: max |R^T R - I| = {deviation} exceeds tolerance {tolerance}"
    )]
    NotOrthonormal {
        /// Largest absolute entry of `R^T R - I`.
        deviation: f64,
        /// The tolerance used ([`crate::RIGIDITY_TOLERANCE`]).
        tolerance: f64,
    },
    /// A flat pose slice whose length is neither 16 (4x4) nor 12 (3x4).
    #[error("pose slice must hold 16 (4x4) or 12 (3x4) row-major values, got {0}")]
    BadPoseLength(usize),
    /// A flat array whose length is not a multiple of its row width.
    #[error("{name} has length {len}, which is not a multiple of {width} (shape [n, {width}])")]
    BadShape {
        /// Argument name.
        name: &'static str,
        /// Length given.
        len: usize,
        /// Expected row width.
        width: usize,
    },
    /// Two arrays that must have the same number of rows do not.
    #[error("{name} has {got} rows, expected {expected}")]
    LengthMismatch {
        /// Argument name.
        name: &'static str,
        /// Number of rows expected.
        expected: usize,
        /// Number of rows given.
        got: usize,
    },
    /// An array entry is NaN or infinite.
    #[error("{name}[{index}] must be finite, got {value}")]
    NonFinite {
        /// Argument name.
        name: &'static str,
        /// Flat index of the entry.
        index: usize,
        /// The value found.
        value: f32,
    },
    /// A depth that is negative or not finite.
    #[error("depth s[{index}] must be finite and >= 0, got {value}")]
    InvalidDepth {
        /// Index of the depth.
        index: usize,
        /// The value found.
        value: f32,
    },
    /// A point that cannot be projected: its camera-frame z is not finite and > 0.
    #[error("point {index} has camera depth z = {z}; projection needs a finite z > 0")]
    BehindCamera {
        /// Index of the point (0 for a single point).
        index: usize,
        /// Its camera-frame z.
        z: f32,
    },
    /// A 3-vector argument holds NaN or an infinity.
    #[error("{name} must be finite, got {value:?}")]
    NonFiniteVector {
        /// Argument name.
        name: &'static str,
        /// The vector given.
        value: [f32; 3],
    },
    /// `look_at` with the eye on the target.
    #[error("look_at: eye and target coincide at {eye:?}, so there is no view direction")]
    EyeAtTarget {
        /// The eye position.
        eye: [f32; 3],
    },
    /// `look_at` with a zero up vector or one parallel to the view direction.
    #[error("look_at: up {up:?} is zero or parallel to the view direction {forward:?}")]
    DegenerateUp {
        /// The up vector given.
        up: [f32; 3],
        /// The unit view direction.
        forward: [f32; 3],
    },
    /// A box with `min > max` on some axis.
    #[error("box min must be <= max on every axis, got min {min} > max {max} on axis {axis}")]
    BoxMinAboveMax {
        /// The axis (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The minimum on that axis.
        min: f32,
        /// The maximum on that axis.
        max: f32,
    },
    /// A ray whose direction is the zero vector.
    #[error("ray direction must be non-zero, got (0, 0, 0)")]
    ZeroDirection,
    /// An orbit radius that is not finite or not > 0.
    #[error("orbit radius must be finite and > 0, got {0}")]
    InvalidRadius(f32),
    /// An orbit elevation that is not finite or not strictly within (-pi/2, pi/2).
    #[error("orbit elevation must be finite and strictly between -pi/2 and pi/2 radians, got {0}")]
    InvalidElevation(f32),
    /// An orbit of zero poses.
    #[error("orbit needs at least one pose, got n = 0")]
    ZeroPoses,
    /// An orbit like a set of cameras ([`crate::Pose::orbit_like`]) without any camera.
    #[error("no cameras to place an orbit by")]
    NoCameras,
    /// A rotation quaternion with a non-finite entry or a norm too close to 0 to normalise.
    #[error("quaternion (w, x, y, z) = {0:?} must be finite with a norm > 0")]
    InvalidQuaternion([f64; 4]),
    /// An integer pixel outside the image.
    #[error("pixel ({u}, {v}) lies outside the {width}x{height} image")]
    PixelOutOfBounds {
        /// Column.
        u: u32,
        /// Row.
        v: u32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A lens distortion coefficient (`k1`, `k2`, `p1`, `p2`) is NaN or infinite.
    #[error("distortion coefficient {name} must be finite, got {value}")]
    InvalidDistortion {
        /// `"k1"`, `"k2"`, `"p1"` or `"p2"`.
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// Undistortion (Newton's method) found no valid preimage of a distorted point: the
    /// iteration did not converge, or converged where the distortion folds over (Jacobian
    /// determinant <= 0), as happens with extreme coefficients or points far outside the image.
    #[error(
        "cannot undistort normalised point ({xd}, {yd}) with k1 = {k1}, k2 = {k2}, p1 = {p1}, p2 = {p2}: {reason}"
    )]
    UndistortFailed {
        /// Distorted normalised x.
        xd: f32,
        /// Distorted normalised y.
        yd: f32,
        /// Radial coefficient k1.
        k1: f32,
        /// Radial coefficient k2.
        k2: f32,
        /// Tangential coefficient p1.
        p1: f32,
        /// Tangential coefficient p2.
        p2: f32,
        /// Why (no convergence, fold-over).
        reason: String,
    },
}

/// Shorthand for `Result<T, camera::Error>`.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `len` is a multiple of `width` and returns the number of rows.
pub(crate) fn rows(name: &'static str, len: usize, width: usize) -> Result<usize> {
    if !len.is_multiple_of(width) {
        return Err(Error::BadShape { name, len, width });
    }
    Ok(len / width)
}

/// Checks that every entry of `x` is finite.
pub(crate) fn check_finite(name: &'static str, x: &[f32]) -> Result<()> {
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            name,
            index,
            value: x[index],
        }),
    }
}

/// Checks that a 3-vector is finite.
pub(crate) fn check_vec3(name: &'static str, value: [f32; 3]) -> Result<()> {
    if value.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFiniteVector { name, value })
    }
}
