//! Sinusoidal positional encoding (NeRF's `gamma`), forward and backward.

use crate::sincospi::sincos_pi_pow2;
use crate::{validate, Encoding, Error};

/// The largest accepted number of frequencies `L`.
///
/// The top frequency is `2^(L-1) pi`. An `f32` input in `[1, 2)` has 23 fraction bits, so for
/// `k >= 24` every `2^k x` is an integer and the terms are constant; beyond `L = 30` the
/// frequencies carry no information for any input of ordinary size, and `2^k` itself heads
/// towards the limits of `f32`. Larger `L` is almost certainly a mistake, so it is an error.
pub const MAX_FREQS: usize = 30;

/// Rows per parallel task (the split is fixed, so results do not depend on the thread count).
const ROWS_PER_TASK: usize = 1024;
/// Input values per inner block: the sin/cos of one frequency for a block are computed in one
/// contiguous (vectorisable) loop into a small buffer, then placed into the output rows.
const BLOCK_VALUES: usize = 192;

/// How the arguments `2^k pi x` of the sin/cos terms are formed.
///
/// [`ArgumentReduction::Exact`] (the default, and what every model in the workspace uses)
/// never forms the argument: it reduces `2^(k+1) x` exactly and evaluates on the reduced
/// quarter period (see the [crate docs](crate#accuracy)), so every term is accurate to about
/// 1e-7 whatever `k`. [`ArgumentReduction::NaiveF32`] is the textbook formula
/// `((2^k * PI) * x).sin()` with the product rounded to `f32`; its error grows as
/// `|2^k pi x| * 2^-24` (about 0.05 at `k = 19`, `x = 1`, and the terms are noise from
/// `k ~ 23` on). It exists so that the accuracy study (`docs/stability.md`) can train the
/// same model with either; do not use it otherwise.
///
/// ```
/// use encoding::{ArgumentReduction, Encoding, PositionalEncoding};
///
/// let x = [0.3f32];
/// let exact = PositionalEncoding::new(1, 20)?;
/// let naive = exact.with_reduction(ArgumentReduction::NaiveF32);
/// let (e, n) = (exact.encode(&x)?, naive.encode(&x)?);
/// // sin(2^19 pi x) is the last-but-one term: index 1 + 2 * 19.
/// let want = ((1u64 << 19) as f64 * std::f64::consts::PI * x[0] as f64).sin();
/// assert!((e[39] as f64 - want).abs() < 1e-6);
/// assert!((n[39] as f64 - want).abs() > 1e-3);
/// # Ok::<(), encoding::Error>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ArgumentReduction {
    /// Exact argument reduction: about 1e-7 absolute error at every frequency.
    #[default]
    Exact,
    /// `sin(fl(fl(2^k pi) x))` in `f32` (the naive formula), for studies of its error only.
    NaiveF32,
}

/// Sinusoidal positional encoding of `d`-dimensional points with `L` frequencies.
///
/// For an input row `x = (x_1, ..., x_d)` the output row is, in the course's (and NeRF's)
/// order, blocks of `d` values each:
///
/// ```text
/// [ x_1..x_d,                                   (only if include_input)
///   sin(2^0 pi x_1)..sin(2^0 pi x_d),  cos(2^0 pi x_1)..cos(2^0 pi x_d),
///   sin(2^1 pi x_1)..sin(2^1 pi x_d),  cos(2^1 pi x_1)..cos(2^1 pi x_d),
///   ...
///   sin(2^(L-1) pi x_1)..,             cos(2^(L-1) pi x_1).. ]
/// ```
///
/// so `output_dim = d * (1 + 2L)` with the raw input (63 for `d = 3, L = 10`; 27 for
/// `d = 3, L = 4`; 42 for `d = 2, L = 10`), `d * 2L` without it. Index of a term:
/// `sin(2^k pi x_j)` is at `o + 2kd + j` and `cos(2^k pi x_j)` at `o + (2k+1)d + j`, where
/// `o = d` with the raw input and 0 without. `L = 0` gives only the raw input.
///
/// Arguments are reduced exactly (see the [crate docs](crate#accuracy)), so the terms are
/// accurate to about 1e-7 at every frequency ([`ArgumentReduction`] selects the naive `f32`
/// formula instead, for studies). The backward is
/// `dL/dx_j = g[x_j] + sum_k 2^k pi (g[sin_kj] cos(2^k pi x_j) - g[cos_kj] sin(2^k pi x_j))`,
/// using the same reduction. Batches are split into fixed chunks of rows run in parallel with
/// rayon; the result is bit-for-bit independent of the thread count and of how the caller
/// splits a batch.
///
/// ```
/// use encoding::{Encoding, PositionalEncoding};
///
/// let pe = PositionalEncoding::new(2, 1)?;
/// // x = (0.5, 1): [x, sin(pi x), cos(pi x)] = [0.5, 1, 1, 0, 0, -1]
/// let y = pe.encode(&[0.5, 1.0])?;
/// let want = [0.5, 1.0, 1.0, 0.0, 0.0, -1.0];
/// assert!(y.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6));
/// # Ok::<(), encoding::Error>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PositionalEncoding {
    dims: usize,
    num_freqs: usize,
    include_input: bool,
    reduction: ArgumentReduction,
}

impl PositionalEncoding {
    /// Encoding of `dims`-dimensional inputs with `num_freqs` frequencies, raw input kept.
    ///
    /// Errors: `dims == 0`, `num_freqs > MAX_FREQS`.
    pub fn new(dims: usize, num_freqs: usize) -> Result<Self, Error> {
        Self::with_options(dims, num_freqs, true)
    }

    /// Encoding with the raw input kept (`include_input`) or left out.
    ///
    /// Errors: `dims == 0`, `num_freqs > MAX_FREQS`, or no output at all
    /// (`num_freqs == 0` without the raw input).
    pub fn with_options(dims: usize, num_freqs: usize, include_input: bool) -> Result<Self, Error> {
        if dims == 0 {
            return Err(Error::ZeroDims);
        }
        if num_freqs > MAX_FREQS {
            return Err(Error::TooManyFrequencies {
                got: num_freqs,
                max: MAX_FREQS,
            });
        }
        if num_freqs == 0 && !include_input {
            return Err(Error::EmptyOutput);
        }
        Ok(PositionalEncoding {
            dims,
            num_freqs,
            include_input,
            reduction: ArgumentReduction::Exact,
        })
    }

    /// The same encoding with the sin/cos arguments formed as `reduction` says (the default
    /// is [`ArgumentReduction::Exact`]; the naive `f32` formula is for accuracy studies).
    pub fn with_reduction(mut self, reduction: ArgumentReduction) -> Self {
        self.reduction = reduction;
        self
    }

    /// How the sin/cos arguments are formed.
    pub fn reduction(&self) -> ArgumentReduction {
        self.reduction
    }

    /// `sin[i], cos[i] = sin, cos(2^k pi x[i])` by this encoding's argument reduction.
    #[inline]
    fn sincos(&self, x: &[f32], k: u32, sin: &mut [f32], cos: &mut [f32]) {
        match self.reduction {
            ArgumentReduction::Exact => sincos_pi_pow2(x, k, sin, cos),
            ArgumentReduction::NaiveF32 => {
                let w = std::f32::consts::PI * (1u32 << k) as f32; // exact: a power of two
                for ((s, c), &x) in sin.iter_mut().zip(cos.iter_mut()).zip(x) {
                    let arg = w * x;
                    (*s, *c) = (arg.sin(), arg.cos());
                }
            }
        }
    }

    /// Input dimension `d`.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Number of frequencies `L`.
    pub fn num_freqs(&self) -> usize {
        self.num_freqs
    }

    /// Whether the raw input leads each output row.
    pub fn include_input(&self) -> bool {
        self.include_input
    }

    /// Offset of the first sin block in an output row (`d` with the raw input, else 0).
    fn offset(&self) -> usize {
        if self.include_input {
            self.dims
        } else {
            0
        }
    }

    /// Rows per inner block.
    fn block_rows(&self) -> usize {
        (BLOCK_VALUES / self.dims).max(1)
    }

    /// Forward over whole rows; inputs already validated. `x: [m, d]`, `out: [m, od]`.
    fn forward_rows(&self, x: &[f32], out: &mut [f32]) {
        let (d, od, o) = (self.dims, self.output_dim(), self.offset());
        let br = self.block_rows();
        let mut sin = vec![0.0f32; br * d];
        let mut cos = vec![0.0f32; br * d];
        for (xb, ob) in x.chunks(br * d).zip(out.chunks_mut(br * od)) {
            let m = xb.len();
            if self.include_input {
                for (xr, or) in xb.chunks_exact(d).zip(ob.chunks_exact_mut(od)) {
                    copy_small(&mut or[..d], xr);
                }
            }
            for k in 0..self.num_freqs {
                self.sincos(xb, k as u32, &mut sin[..m], &mut cos[..m]);
                let (so, co) = (o + 2 * k * d, o + (2 * k + 1) * d);
                for ((sr, cr), or) in sin[..m]
                    .chunks_exact(d)
                    .zip(cos[..m].chunks_exact(d))
                    .zip(ob.chunks_exact_mut(od))
                {
                    copy_small(&mut or[so..so + d], sr);
                    copy_small(&mut or[co..co + d], cr);
                }
            }
        }
    }

    /// Backward over whole rows; inputs already validated. `x, gx: [m, d]`, `g: [m, od]`.
    fn backward_rows(&self, x: &[f32], g: &[f32], gx: &mut [f32]) {
        let (d, od, o) = (self.dims, self.output_dim(), self.offset());
        let br = self.block_rows();
        let mut sin = vec![0.0f32; br * d];
        let mut cos = vec![0.0f32; br * d];
        for ((xb, gb), gxb) in x
            .chunks(br * d)
            .zip(g.chunks(br * od))
            .zip(gx.chunks_mut(br * d))
        {
            let m = xb.len();
            if self.include_input {
                for (gr, gxr) in gb.chunks_exact(od).zip(gxb.chunks_exact_mut(d)) {
                    copy_small(gxr, &gr[..d]);
                }
            } else {
                gxb.fill(0.0);
            }
            for k in 0..self.num_freqs {
                self.sincos(xb, k as u32, &mut sin[..m], &mut cos[..m]);
                // d/dx sin(w x) = w cos(w x), d/dx cos(w x) = -w sin(w x), w = 2^k pi.
                let w = std::f32::consts::PI * (1u32 << k) as f32;
                let (so, co) = (o + 2 * k * d, o + (2 * k + 1) * d);
                for (((sr, cr), gr), gxr) in sin[..m]
                    .chunks_exact(d)
                    .zip(cos[..m].chunks_exact(d))
                    .zip(gb.chunks_exact(od))
                    .zip(gxb.chunks_exact_mut(d))
                {
                    let (gs, gc) = (&gr[so..so + d], &gr[co..co + d]);
                    for j in 0..d {
                        gxr[j] += w * (gs[j] * cr[j] - gc[j] * sr[j]);
                    }
                }
            }
        }
    }
}

/// `dst.copy_from_slice(src)` without a `memcpy` call for the short rows (d <= 4) that
/// dominate (a call per 3 values would cost more than the values).
#[inline(always)]
fn copy_small(dst: &mut [f32], src: &[f32]) {
    match (dst, src) {
        ([a], [x]) => *a = *x,
        ([a, b], [x, y]) => (*a, *b) = (*x, *y),
        ([a, b, c], [x, y, z]) => (*a, *b, *c) = (*x, *y, *z),
        ([a, b, c, e], [x, y, z, w]) => (*a, *b, *c, *e) = (*x, *y, *z, *w),
        (dst, src) => dst.copy_from_slice(src),
    }
}

impl Encoding for PositionalEncoding {
    fn input_dim(&self) -> usize {
        self.dims
    }

    fn output_dim(&self) -> usize {
        self.dims * (usize::from(self.include_input) + 2 * self.num_freqs)
    }

    validate::row_wise_forward_backward!(ROWS_PER_TASK);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_dims_of_the_course_presets() {
        let od = |d, l| PositionalEncoding::new(d, l).unwrap().output_dim();
        assert_eq!(od(3, 10), 63);
        assert_eq!(od(3, 4), 27);
        assert_eq!(od(2, 10), 42);
        assert_eq!(od(3, 0), 3);
        let no_input = PositionalEncoding::with_options(3, 10, false).unwrap();
        assert_eq!(no_input.output_dim(), 60);
    }

    #[test]
    fn bad_configurations_are_errors() {
        assert_eq!(PositionalEncoding::new(0, 4), Err(Error::ZeroDims));
        assert_eq!(
            PositionalEncoding::new(3, 31),
            Err(Error::TooManyFrequencies { got: 31, max: 30 })
        );
        assert!(PositionalEncoding::new(3, 30).is_ok());
        assert_eq!(
            PositionalEncoding::with_options(3, 0, false),
            Err(Error::EmptyOutput)
        );
    }

    #[test]
    fn bad_arguments_are_errors() {
        let pe = PositionalEncoding::new(3, 2).unwrap();
        let mut out = vec![0.0; 15];
        assert!(matches!(
            pe.forward(&[0.0; 4], &mut out),
            Err(Error::NotWholeRows {
                name: "x",
                len: 4,
                width: 3
            })
        ));
        assert!(matches!(
            pe.forward(&[0.0; 3], &mut out[..14]),
            Err(Error::WrongLength {
                name: "out",
                expected: 15,
                got: 14,
                ..
            })
        ));
        let e = pe.forward(&[0.0, f32::NAN, 1.0], &mut out).unwrap_err();
        assert!(matches!(
            e,
            Error::NonFinite {
                name: "x",
                index: 1,
                ..
            }
        ));
        assert_eq!(e.to_string(), "x[1] must be finite, got NaN");
        let mut gx = [0.0; 3];
        assert!(matches!(
            pe.backward(&[0.0; 3], &[0.0; 14], Some(&mut gx), &mut []),
            Err(Error::WrongLength {
                name: "grad_out",
                ..
            })
        ));
        assert!(matches!(
            pe.backward(&[0.0; 3], &[0.0; 15], Some(&mut gx[..2]), &mut []),
            Err(Error::WrongLength { name: "grad_x", .. })
        ));
        assert!(matches!(
            pe.backward(&[0.0; 3], &[0.0; 15], Some(&mut gx), &mut [0.0]),
            Err(Error::ParamsLength {
                expected: 0,
                got: 1
            })
        ));
        assert!(matches!(
            pe.backward(
                &[f32::INFINITY, 0.0, 0.0],
                &[0.0; 15],
                Some(&mut gx),
                &mut []
            ),
            Err(Error::NonFinite { index: 0, .. })
        ));
    }

    #[test]
    fn backward_without_grad_x_still_rejects_non_finite_x() {
        let pe = PositionalEncoding::new(3, 2).unwrap();
        // n = 1 row, output_dim = 3 * (1 + 2 * 2) = 15
        assert!(matches!(
            pe.backward(&[0.0, f32::NAN, 0.0], &[0.0; 15], None, &mut []),
            Err(Error::NonFinite { index: 1, .. })
        ));
        assert_eq!(pe.backward(&[0.0; 3], &[0.0; 15], None, &mut []), Ok(()));
    }

    #[test]
    fn non_finite_input_far_into_a_big_batch_is_found() {
        let pe = PositionalEncoding::new(3, 1).unwrap();
        let mut x = vec![0.5f32; 3 * 50_000];
        x[123_456] = f32::NEG_INFINITY;
        x[140_000] = f32::NAN;
        let e = pe.encode(&x).unwrap_err();
        assert!(matches!(e, Error::NonFinite { index: 123_456, .. }), "{e}");
    }

    #[test]
    fn empty_batch_is_fine() {
        let pe = PositionalEncoding::new(3, 4).unwrap();
        assert_eq!(pe.encode(&[]).unwrap(), Vec::<f32>::new());
    }
}
