//! Input encodings with forward and backward, over batches of points.
//!
//! An encoding maps each row of `x: [n, d]` (contiguous row-major `f32`) to a longer feature
//! row that a small MLP can fit high-frequency detail from. Every encoding implements
//! [`Encoding`]: `forward` (x -> features), `backward` (dL/dfeatures -> dL/dx, and parameter
//! gradients added into a buffer for encodings that have parameters, such as the hash grid of
//! a later issue). Bad arguments are typed [`Error`]s, never panics.
//!
//! [`PositionalEncoding`] is NeRF's `gamma`:
//! `[x, sin(2^0 pi x), cos(2^0 pi x), ..., sin(2^(L-1) pi x), cos(2^(L-1) pi x)]`, each
//! term a block of `d` values (see its docs for the exact layout), `d (1 + 2L)` outputs.
//!
//! [`HashGrid`]: Instant-NGP's multiresolution hash grid over a box (trainable, sparse backward).
//! Allocate its gradient buffer with [`huge_page_buffer`] (2 MiB pages on Linux: faster lookups).
//! Its kernels come in one family per [`simd::Path`] (scalar, AVX2 + FMA, AVX-512, NEON) with
//! identical results: the trait methods run [`simd::active()`], and
//! [`HashGrid::forward_on`] / [`HashGrid::backward_on`] name the path.
//!
//! [`SphericalHarmonics`]: real spherical harmonics of unit directions, 1 to 4 bands (1-16 outs).
//!
//! ```
//! use encoding::{Encoding, PositionalEncoding};
//!
//! // x = 0.25, L = 2: [x, sin(pi/4), cos(pi/4), sin(pi/2), cos(pi/2)]
//! let pe = PositionalEncoding::new(1, 2)?;
//! let y = pe.encode(&[0.25])?;
//! let h = std::f32::consts::FRAC_1_SQRT_2;
//! let want = [0.25, h, h, 1.0, 0.0];
//! assert!(y.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6));
//!
//! // The NeRF position encoding: 3 dims, L = 10 -> 63 features a point.
//! let pe = PositionalEncoding::new(3, 10)?;
//! let x = [0.1f32, -0.2, 0.3, 1.0, 2.0, -3.0]; // two points
//! let y = pe.encode(&x)?;
//! assert_eq!(y.len(), 2 * 63);
//!
//! // Backward: dL/dx from dL/dy (here L = sum of the outputs).
//! let mut grad_x = vec![0.0; x.len()];
//! pe.backward(&x, &vec![1.0; y.len()], Some(&mut grad_x), &mut [])?;
//! assert!(grad_x.iter().all(|g| g.is_finite()));
//!
//! // Bad input is an error, not a panic.
//! assert!(pe.encode(&[0.0, f32::NAN, 0.0]).is_err());
//! # Ok::<(), encoding::Error>(())
//! ```
//!
//! # Accuracy
//!
//! The obvious `f32` formula `((2^k * PI) * x).sin()` first rounds its argument: half an ulp
//! of `|2^k pi x|`, about `|arg| * 2^-24`, plus the rounding of `PI` itself (relative 2.8e-8)
//! scaled by `|arg|`. At `L = 16` and `|x| = 4`, `arg ~ 2^15 pi 4 ~ 4.1e5`, so about
//! 0.016 + 0.011 rad: the top frequencies are partly noise. This crate never forms that
//! argument. With `t = 2^(k+1) x` (exact: a power-of-two scaling), `n = round(t)` and
//! `u = t - n` (exact), it evaluates `sin(pi/2 u)`, `cos(pi/2 u)` for `|u| <= 1/2` by
//! polynomials and rotates them by the quadrant `n mod 4`. The only error left is a few `f32`
//! roundings of a result in `[-1, 1]` (under 2 ulp, whatever `L`). The backward uses the same
//! reduction.
//!
//! Measured against an `f64` reference computed from the same `f32` inputs, max absolute error
//! over all sin/cos terms, 400,001 inputs evenly spaced in `[-4, 4]`
//! (test `accuracy_at_l10_and_l16` in `tests/accuracy.rs`):
//!
//! | L | naive `f32` | this crate |
//! | --- | --- | --- |
//! | 10 | 4.2e-4 | 9.8e-8 |
//! | 16 | 2.7e-2 | 9.8e-8 |
//!
//! # Speed
//!
//! Rows are split into fixed chunks of 1,024 run in parallel with rayon (results do not depend
//! on the thread count); within a chunk the sin/cos of one frequency for a block of values is a
//! branch-free contiguous loop that the compiler vectorises, with no allocation per row.
//! The benches `pe_forward_L10_65536x3`, `pe_backward_L10_65536x3` and `pe_forward_L4_65536x3`
//! (`cargo bench -p benches --bench encoding`) measure it.
//!
//! The positional encoding and the spherical harmonics have this one portable family on
//! every [`simd::Path`]; only the hash grid has a family per path (see [`HashGrid`]). In a
//! profile of the fast preset on the AMD EPYC Zen 3 machine (AVX2 path, 2026-12-17) the
//! hash grid took about 29% of the samples and the spherical harmonics 0.01% (the fast
//! preset has no positional encoding; the spec preset's step is its networks' matrix
//! products), so they were left as they are.
#![deny(missing_docs)]

mod error;
mod hashgrid;
mod positional;
mod sh;
mod sincospi;
mod traits;
mod validate;

pub use error::Error;
pub use hashgrid::{
    huge_page_buffer, HashGrid, HashGridConfig, MAX_LEVELS, MAX_LOG2_TABLE_SIZE, MAX_RESOLUTION,
};
pub use positional::{ArgumentReduction, PositionalEncoding, MAX_FREQS};
pub use sh::{SphericalHarmonics, MAX_SH_DEGREE};
pub use traits::Encoding;
