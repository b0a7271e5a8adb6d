//! The crate's typed error.

/// What was wrong with the arguments of a `sampling` function.
///
/// Every public function that can receive bad input returns `Result<_, Error>`; the
/// `Display` of each variant says what was wrong and with which value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// `near >= far` (for one ray when `ray` is `Some`).
    #[error("near must be < far, got near {near} and far {far}{}", ray_suffix(*ray))]
    NearNotBelowFar {
        /// The near bound.
        near: f32,
        /// The far bound.
        far: f32,
        /// The ray, for per-ray bounds.
        ray: Option<usize>,
    },
    /// `near < 0`: samples behind the ray origin are refused.
    #[error("near must be >= 0 (samples behind the origin are refused), got {near}{}", ray_suffix(*ray))]
    NegativeNear {
        /// The near bound.
        near: f32,
        /// The ray, for per-ray bounds.
        ray: Option<usize>,
    },
    /// The bins are too narrow for `f32` to tell their edges apart.
    #[error(
        "bins too narrow for f32: [{near}, {far}] split into {n_samples} bins of width {}{}",
        (far - near) / *n_samples as f32,
        ray_suffix(*ray)
    )]
    BinsTooNarrow {
        /// The near bound.
        near: f32,
        /// The far bound.
        far: f32,
        /// The number of bins.
        n_samples: usize,
        /// The ray, for per-ray bounds.
        ray: Option<usize>,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{what} must be finite, got {value} at index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Flat index of the value in its array (0 for a scalar).
        index: usize,
        /// The value.
        value: f32,
    },
    /// A count that must be positive is zero.
    #[error("{what} must be > 0, got 0")]
    Zero {
        /// Which count (`"n_samples"`, ...).
        what: &'static str,
    },
    /// An array does not have the length its shape requires.
    #[error("{what} must have length {expected}, got {got}")]
    LengthMismatch {
        /// Which array, with its shape (`"rays_d [n, 3]"`).
        what: &'static str,
        /// The length the other arguments imply.
        expected: usize,
        /// The length received.
        got: usize,
    },
    /// An array length is not a multiple of its row width.
    #[error("{what} length must be a multiple of {width}, got {got}")]
    NotMultiple {
        /// Which array.
        what: &'static str,
        /// Row width.
        width: usize,
        /// The length received.
        got: usize,
    },
    /// Values along a ray that must be non-decreasing are not.
    #[error(
        "{what} must be non-decreasing along each ray, but ray {ray} has {prev} before {next}"
    )]
    NotSorted {
        /// Which array.
        what: &'static str,
        /// The ray.
        ray: usize,
        /// The earlier value.
        prev: f32,
        /// The later, smaller value.
        next: f32,
    },
    /// A value that must be >= 0 is negative.
    #[error("{what} must be >= 0, got {value} at index {index}")]
    Negative {
        /// Which argument.
        what: &'static str,
        /// Flat index of the value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// `n_rays * n_samples` of a hand-built [`Samples`](crate::Samples) overflows `usize`.
    #[error("n_rays * n_samples overflows usize, got n_rays {n_rays} and n_samples {n_samples}")]
    ShapeTooLarge {
        /// Number of rays.
        n_rays: usize,
        /// Samples per ray.
        n_samples: usize,
    },
    /// A ray index past the last ray.
    #[error("ray index must be < n_rays = {n_rays}, got {ray}")]
    RayOutOfRange {
        /// The index asked for.
        ray: usize,
        /// Number of rays.
        n_rays: usize,
    },
    /// [`Marcher::next`](crate::Marcher::next): a ray named twice in one call.
    #[error("ray {ray} is named twice, at indices {first} and {index} of the rays")]
    RepeatedRay {
        /// The ray.
        ray: usize,
        /// Where it is named first.
        first: usize,
        /// Where it is named again.
        index: usize,
    },
    /// A ray whose direction is the zero vector.
    #[error("ray direction must be non-zero, got (0, 0, 0) for ray {ray}")]
    ZeroDirection {
        /// The ray.
        ray: usize,
    },
    /// Packed samples: `ray_offsets` is empty (it needs `n_rays + 1` entries).
    #[error("ray_offsets must have n_rays + 1 >= 1 entries, got none")]
    EmptyOffsets,
    /// Packed samples: `ray_offsets[0]` is not 0.
    #[error("ray_offsets[0] must be 0, got {0}")]
    OffsetsStart(u32),
    /// Packed samples: `ray_offsets` decreases somewhere.
    #[error(
        "ray_offsets must be non-decreasing, got ray_offsets[{index}] = {value} after {previous}"
    )]
    OffsetsDecreasing {
        /// The position in `ray_offsets`.
        index: usize,
        /// `ray_offsets[index]`.
        value: u32,
        /// `ray_offsets[index - 1]`.
        previous: u32,
    },
    /// Packed samples: `ray_indices[sample]` names another ray than the offsets give it.
    #[error("ray_indices[{sample}] must be {expected} (from ray_offsets), got {got}")]
    RayIndexMismatch {
        /// The sample.
        sample: usize,
        /// The ray that `ray_offsets` puts the sample in.
        expected: u32,
        /// The ray index stored.
        got: u32,
    },
    /// More samples (or cells) than a `u32` index can address.
    #[error("{what} must be at most {max}, got {got}")]
    TooLarge {
        /// Which count.
        what: &'static str,
        /// The largest allowed.
        max: usize,
        /// The count received.
        got: usize,
    },
    /// A value that must be > 0 is zero or negative.
    #[error("{what} must be > 0, got {value}")]
    NotPositive {
        /// Which argument.
        what: &'static str,
        /// The value.
        value: f32,
    },
    /// A value outside the closed interval it must lie in.
    #[error("{what} must be in [{lo}, {hi}], got {value}")]
    OutOfRange {
        /// Which argument.
        what: &'static str,
        /// The value.
        value: f32,
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
    /// An occupancy-grid box with no extent on some axis.
    #[error(
        "occupancy grid box must have max > min on every axis, got {min} = {max} on axis {axis}"
    )]
    FlatBox {
        /// The axis (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The minimum on that axis.
        min: f32,
        /// The maximum on that axis.
        max: f32,
    },
    /// A cell index past the last cell of an occupancy grid.
    #[error("cell index must be < n_cells = {n_cells}, got {cell} at index {index}")]
    CellOutOfRange {
        /// The cell index received.
        cell: u32,
        /// Number of cells, `resolution^3`.
        n_cells: usize,
        /// Position in the argument array.
        index: usize,
    },
}

fn ray_suffix(ray: Option<usize>) -> String {
    match ray {
        Some(r) => format!(" (ray {r})"),
        None => String::new(),
    }
}

/// Checks that every value of `values` is finite.
pub(crate) fn check_finite(what: &'static str, values: &[f32]) -> Result<(), Error> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Checks `values.len() == expected`.
pub(crate) fn check_len(what: &'static str, values: &[f32], expected: usize) -> Result<(), Error> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::LengthMismatch {
            what,
            expected,
            got: values.len(),
        })
    }
}

/// Checks that each row of `values` ([n, width]) is non-decreasing.
pub(crate) fn check_sorted_rows(
    what: &'static str,
    values: &[f32],
    width: usize,
) -> Result<(), Error> {
    for (ray, row) in values.chunks_exact(width).enumerate() {
        for pair in row.windows(2) {
            if pair[1] < pair[0] {
                return Err(Error::NotSorted {
                    what,
                    ray,
                    prev: pair[0],
                    next: pair[1],
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_the_values() {
        let e = Error::NearNotBelowFar {
            near: 6.0,
            far: 2.0,
            ray: Some(3),
        };
        assert_eq!(
            e.to_string(),
            "near must be < far, got near 6 and far 2 (ray 3)"
        );
    }
}
