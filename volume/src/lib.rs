//! Volume compositing for neural radiance fields, and its analytic backward.
//!
//! A ray's samples carry densities `sigma_i >= 0`, colours `c_i`, interval lengths
//! `delta_i >= 0` and distances `t_i`. In nerfacc's vocabulary:
//!
//! | quantity | formula | function |
//! | --- | --- | --- |
//! | alphas | `alpha_i = 1 - exp(-sigma_i delta_i)` | [`alphas`] |
//! | trans (exclusive) | `T_i = exp(-sum_{j<i} sigma_j delta_j)` | [`transmittance`] |
//! | weights | `w_i = T_i alpha_i = T_i - T_{i+1}` | [`weights`], [`render_weight_from_density`] |
//! | colour | `C = sum_i w_i c_i + T_N b` (`b` an optional background) | [`composite`] |
//! | expected depth | `D = sum_i w_i t_i` (not normalised; [`Rendered::normalized_depth`] gives `D / A`) | [`composite`] |
//! | opacity | `A = sum_i w_i = 1 - T_N` | [`composite`] |
//!
//! | distortion loss (mip-NeRF 360) | `L = sum_{i,j} w_i w_j \|t_i - t_j\| + 1/3 sum_i w_i^2 delta_i` | [`distortion_packed`], [`distortion_packed_backward_into`] |
//! | opacity sparsity (points anywhere) | `L = 1/n sum_i (1 - exp(-sigma_i delta))` | [`opacity_sparsity`], [`opacity_sparsity_backward_into`] |
//!
//! [`composite_backward`] maps `dL/dC`, `dL/dD`, `dL/dA` to `dL/dsigma` and `dL/dc` in one
//! pass per ray (its docs give the derivation). Shapes are row-major `f32` slices:
//! sigmas, deltas, t `[rays, samples]`, rgbs `[rays, samples, 3]`, outputs rgb `[rays, 3]`,
//! depth and opacity `[rays]`.
//!
//! **Numerics.** Transmittance comes from the running optical depth (saturated where `exp`
//! underflows), alphas from `-expm1`, opacity from `-expm1(-S_N)`; the backward has no
//! division and no `exp(+x)`. Every output and gradient is finite for any `sigma` in
//! `[0, 1e30]` and `delta` in `[0, 1e3]` (tested), including `sigma = 0` and `delta = 0`.
//!
//! **Domain.** `sigma` and `delta` must be finite and `>= 0`; colours, `t`, background and
//! incoming gradients finite. Violations are an [`Error`] naming the first offending element
//! (checked on the fly inside the kernels, so validation costs no extra pass).
//!
//! **Speed.** Rays are processed in parallel with rayon, each ray independently (results do
//! not depend on the thread count), with no allocation per ray (one fixed 1 KiB scratch per
//! parallel task). Per ray and chunk of 64 samples, a scalar pass forms the running optical
//! depth (one add per sample on the dependency chain), then `T_i = exp(-S_i)`,
//! `alpha_i = -expm1(-sigma_i delta_i)` and `w_i` are evaluated in auto-vectorised loops with
//! branch-free polynomials (within 1 ulp of `f64` as measured, at most 2 ulp tested; no libm
//! call), and a last pass accumulates colour and depth. Input validation is one vectorised pass
//! over the ray. The per-ray kernels take one ray's slices of any length, so packed rays with a
//! variable number of samples can reuse them; early ray termination
//! ([`CompositeInput::early_stop`]) is supported and gives the same bits as the truncated ray.
//!
//! **Packed rays.** [`composite_packed`] and [`composite_packed_backward`] take rays with a
//! variable number of samples (0 included) in CSR layout ([`PackedInput::ray_offsets`]
//! `[rays + 1]`; ray `r` owns samples `ray_offsets[r]..ray_offsets[r + 1]`, as an occupancy
//! grid's ray marcher emits them), through the same per-ray kernels: a packed batch of equal
//! lengths gives the same bits as the dense one. With early termination
//! ([`PackedInput::early_stop`]), [`composite_packed_into`] (or [`packed_samples_used`])
//! reports how many leading samples of each ray were used, so that the network's backward can
//! skip the rest (their gradients are exactly 0), and [`packed_weights`] gives each sample's
//! compositing weight, so that a renderer can skip the colours of samples too faint to see.
//!
//! Measured with `cargo bench -p benches --bench volume` (10,000 rays x 64 samples, depth on,
//! 2 threads, AVX-512, while other jobs shared the 2 cores, so absolute figures are rough),
//! libm-based scalar kernels before, the vectorised ones after, back to back:
//!
//! | bench | before | after |
//! | --- | --- | --- |
//! | forward | 13.7 ms (1.1 GiB/s) | 1.7 ms (8.6 GiB/s) |
//! | backward | 16.2 ms (1.5 GiB/s) | 2.8 ms (8.6 GiB/s) |
//! | forward + backward | 37.4 ms (1.0 GiB/s) | 5.0 ms (7.7 GiB/s) |
//!
//! [`reference`](mod@reference) holds slow, obviously correct `f64` versions that the tests compare with.
//!
//! ```
//! use volume::{composite, composite_backward, CompositeGrads, CompositeInput};
//!
//! // Two rays of three samples.
//! let sigmas = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0];
//! let deltas = [0.5; 6];
//! let t = [2.25, 2.75, 3.25, 2.25, 2.75, 3.25];
//! let rgbs = [0.5; 18];
//! let input = CompositeInput::new(3, &sigmas, &rgbs, &deltas)
//!     .with_t(&t)
//!     .with_background([1.0, 1.0, 1.0]);
//! let out = composite(&input)?;
//! // Ray 0: optical depth 3 in total, so A = 1 - e^-3; ray 1 is empty and shows the background.
//! assert!((out.opacity[0] - (1.0 - (-3.0f32).exp())).abs() < 1e-6);
//! assert_eq!(&out.rgb[3..], &[1.0, 1.0, 1.0]);
//!
//! // Backward of L = sum of the colours.
//! let grad_rgb = [1.0; 6];
//! let g = composite_backward(&input, &CompositeGrads::rgb(&grad_rgb))?;
//! assert_eq!(g.sigmas.len(), 6);
//! // More density anywhere on ray 0 hides more of the (brighter) background: dL/dsigma < 0.
//! assert!(g.sigmas[..3].iter().all(|&d| d < 0.0));
//! # Ok::<(), volume::Error>(())
//! ```
#![deny(missing_docs)]

mod backward;
mod composite;
mod distortion;
mod error;
mod kernel;
mod math;
mod packed;
pub mod reference;
mod sparsity;
mod validate;
mod weights;

pub use backward::{composite_backward, composite_backward_into, CompositeGrads, InputGrads};
pub use composite::{composite, composite_into, CompositeInput, Rendered};
pub use distortion::{distortion_packed, distortion_packed_backward_into};
pub use error::Error;
pub use packed::{
    composite_packed, composite_packed_backward, composite_packed_backward_into,
    composite_packed_into, packed_samples_used, packed_weights, PackedInput,
};
pub use sparsity::{opacity_sparsity, opacity_sparsity_backward_into};
pub use weights::{alphas, render_weight_from_density, transmittance, weights, RenderWeights};
