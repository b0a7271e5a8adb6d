//! Samples along rays for volume rendering: stratified `t` (jittered for training, bin
//! midpoints for evaluation), their interval lengths, the points `x = o + t d`, importance
//! (hierarchical) sampling by inverse CDF, and ray / axis-aligned-box intersection.
//!
//! The vocabulary is nerfacc's: `rays_o`, `rays_d` ([n, 3]), `t` and `deltas` ([n, s]; the
//! intervals are `t_starts = t`, `t_ends = t + deltas`), `stratified`. Arrays are contiguous
//! row-major `f32` slices; every function checks its arguments and returns a typed [`Error`].
//!
//! | step | function |
//! | --- | --- |
//! | `s` bins in `[near, far]`, one sample each | [`stratified`] ([`Mode::Jitter`] / [`Mode::Midpoint`]), [`midpoints`] |
//! | interval lengths (last = bin width) | [`Samples::deltas`], [`deltas_from_t`], [`deltas_from_t_to_end`] |
//! | points and view directions per sample | [`points`], [`points_into`], [`repeat_directions`], [`points_packed`] |
//! | fine samples from coarse weights | [`importance`], [`sample_pdf`], [`merge`] |
//! | near/far per ray from the scene box ([`camera::Aabb`]) | [`ray_aabb`], [`camera::Aabb::intersect`] |
//! | occupancy grid: decayed max density per cell, occupied bits, dilation | [`OccupancyGrid`] ([`update_k`](OccupancyGrid::update_k), [`stratified_positions`](OccupancyGrid::stratified_positions), [`dilate`](OccupancyGrid::dilate)) |
//! | fixed-step marching in occupied cells only (parallel), packed samples | [`march`], [`MarchConfig`], [`PackedSamples`] ([`points`](PackedSamples::points), [`directions`](PackedSamples::directions)) |
//! | the same march in pieces, each ray as far as asked (a renderer's early termination) | [`Marcher`] |
//!
//! The dense [`Samples`] layout has the same number of samples for every ray; the packed
//! layout [`PackedSamples`] of occupancy-grid marching has a variable number (CSR
//! `ray_offsets` plus `ray_indices`, whose points [`points_packed`] computes).
//!
//! ```
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//! use camera::Aabb;
//! use sampling::{importance, merge, points, ray_aabb, stratified, Bounds, Mode};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut rng = ChaCha8Rng::seed_from_u64(0);
//! // two rays from z = -4 along +z
//! let rays_o = [0.0, 0.0, -4.0, 0.5, 0.0, -4.0];
//! let rays_d = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
//!
//! // coarse pass: 64 jittered samples in [2, 6], bin width (6 - 2) / 64
//! let coarse = stratified(2, Bounds::global(2.0, 6.0), 64, Mode::Jitter, &mut rng)?;
//! assert_eq!(coarse.deltas[63], 4.0 / 64.0);
//! let x = points(&rays_o, &rays_d, &coarse.t, coarse.n_samples)?; // [2 * 64, 3]
//! assert_eq!(x.len(), 2 * 64 * 3);
//!
//! // fine pass: 128 samples where the coarse weights are high, merged with the coarse ones
//! let weights: Vec<f32> = coarse.t.iter().map(|t| (-(t - 4.0) * (t - 4.0)).exp()).collect();
//! let fine = importance(&coarse, &weights, 128, Mode::Jitter, &mut rng)?;
//! let all = merge(&coarse, &fine)?;
//! assert_eq!(all.n_samples, 192);
//! assert!(all.t.windows(2).take(191).all(|w| w[0] <= w[1]));
//!
//! // per-ray bounds from the scene box
//! let cube = Aabb::new([-1.0; 3], [1.0; 3])?;
//! let hits = ray_aabb(&rays_o, &rays_d, &cube)?;
//! let near: Vec<f32> = hits.iter().map(|h| h.unwrap().t_near.max(0.0)).collect();
//! let far: Vec<f32> = hits.iter().map(|h| h.unwrap().t_far).collect();
//! assert_eq!((near[0], far[0]), (3.0, 5.0));
//! let clipped = stratified(2, Bounds::PerRay { near: &near, far: &far }, 64, Mode::Midpoint, &mut rng)?;
//! assert_eq!(clipped.t[0], 3.0 + 0.5 * 2.0 / 64.0);
//! # Ok(())
//! # }
//! ```
#![deny(missing_docs)]

mod aabb;
mod error;
mod importance;
mod march;
mod occupancy;
mod packed;
mod packed_points;
mod points;
mod samples;
mod stratified;

pub use aabb::ray_aabb;
pub use error::Error;
pub use importance::{importance, merge, sample_pdf, WEIGHT_EPSILON};
pub use march::{march, MarchConfig, Marcher};
pub use occupancy::OccupancyGrid;
pub use packed::PackedSamples;
pub use points::{points, points_into, points_packed, repeat_directions};
pub use samples::{deltas_from_t, deltas_from_t_to_end, Samples};
pub use stratified::{midpoints, stratified, Bounds, Mode};
