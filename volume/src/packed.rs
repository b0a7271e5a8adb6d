//! Compositing packed rays: a variable number of samples per ray, in CSR layout.
//!
//! The samples of all rays lie back to back; ray `r` owns the samples
//! `ray_offsets[r]..ray_offsets[r + 1]`. Each ray goes through the same per-ray kernels as the
//! dense [`composite`](crate::composite), so a packed batch whose rays all have `s` samples
//! gives the same bits as the dense one with `samples = s`.

use rayon::prelude::*;

use crate::backward::{backward_into, ray_blocks_mut, CompositeGrads, InputGrads};
use crate::composite::{batch_input, forward_into, RayBatch, Rendered, BLOCK};
use crate::kernel::{used_ray, weights_used_ray, Scratch};
use crate::validate::{check_len, check_values, non_neg, NON_NEG};
use crate::Error;

/// The samples of a batch of packed rays (any number of samples per ray, 0 included), and how
/// to composite them.
///
/// Shapes, with `rays = ray_offsets.len() - 1` and `total = ray_offsets[rays]`:
/// `ray_offsets` `[rays + 1]` (CSR: starts at 0, non-decreasing), `sigmas` `[total]`, `rgbs`
/// `[total, 3]`, `deltas` `[total]`, `t` `[total]`, a per-ray background `[rays, 3]`.
///
/// Domain as for [`CompositeInput`](crate::CompositeInput): `sigmas` and `deltas` finite and
/// `>= 0`, `rgbs`, `t` and the background finite, `early_stop` in `[0, 1]`.
#[derive(Clone, Copy, Debug)]
pub struct PackedInput<'a> {
    /// Ray `r` owns samples `ray_offsets[r]..ray_offsets[r + 1]`, `[rays + 1]`.
    pub ray_offsets: &'a [u32],
    /// Densities `sigma_i >= 0`, `[total]`.
    pub sigmas: &'a [f32],
    /// Colours `c_i`, `[total, 3]`.
    pub rgbs: &'a [f32],
    /// Interval lengths `delta_i >= 0`, `[total]`.
    pub deltas: &'a [f32],
    /// Sample distances `t_i`, `[total]`; needed for the expected depth only.
    pub t: Option<&'a [f32]>,
    /// The colour that shows through where a ray is not fully absorbed, RGB (black, the
    /// default, adds nothing).
    pub background: [f32; 3],
    /// One background colour per ray, `[rays, 3]`, in place of `background`.
    pub ray_backgrounds: Option<&'a [f32]>,
    /// Early ray termination: when `> 0`, each ray stops at the first sample whose exclusive
    /// transmittance `T_i` is below this (as in
    /// [`CompositeInput::early_stop`](crate::CompositeInput::early_stop)). In `[0, 1]`.
    pub early_stop: f32,
}

batch_input! {
    PackedInput,
    ray_offsets: &'a [u32],
    #[inline]
    fn span(&self, r: usize) -> (usize, usize) {
        (
            self.ray_offsets[r] as usize,
            self.ray_offsets[r + 1] as usize,
        )
    }
}

impl PackedInput<'_> {
    /// Checks `ray_offsets` (non-empty, starts at 0, non-decreasing, ends at `sigmas.len()`),
    /// every other shape, the background and `early_stop`; returns the number of rays.
    /// One pass over the offsets; does not scan the per-sample values (the kernels do that).
    pub fn rays(&self) -> Result<usize, Error> {
        let offsets = self.ray_offsets;
        let (&first, _) = offsets.split_first().ok_or(Error::NoOffsets)?;
        if first != 0 {
            return Err(Error::OffsetsStart(first));
        }
        if let Some(i) = offsets.windows(2).position(|w| w[1] < w[0]) {
            return Err(Error::OffsetsDecrease {
                index: i + 1,
                value: offsets[i + 1],
                previous: offsets[i],
            });
        }
        let rays = offsets.len() - 1;
        let total = offsets[rays] as usize;
        self.check_shapes(
            rays,
            total,
            ["[ray_offsets[rays]]", "[ray_offsets[rays], 3]"],
        )?;
        Ok(rays)
    }

    /// The total number of samples, `ray_offsets[rays]` (0 for empty offsets; not validated).
    pub fn total(&self) -> usize {
        self.ray_offsets.last().map_or(0, |&o| o as usize)
    }
}

/// Composites packed rays: per ray `r` with samples `ray_offsets[r]..ray_offsets[r + 1]`, the
/// colour `C = sum_i w_i c_i + T_N b`, expected depth `D = sum_i w_i t_i` (with `t`) and
/// opacity `A = 1 - T_N`, exactly as [`composite`](crate::composite) (same kernels, same
/// bits). A ray with no samples gives `C = b`, `D = 0`, `A = 0`.
///
/// Returns rgb `[rays, 3]`, depth `[rays]`, opacity `[rays]`. With early termination, the
/// number of samples each ray used comes from [`composite_packed_into`] or
/// [`packed_samples_used`].
///
/// ```
/// use volume::{composite_packed, PackedInput};
/// // Ray 0 has two samples, ray 1 none, ray 2 one.
/// let offsets = [0, 2, 2, 3];
/// let sigmas = [1.0, 2.0, 3.0];
/// let rgbs = [1.0; 9];
/// let deltas = [0.5; 3];
/// let out = composite_packed(&PackedInput::new(&offsets, &sigmas, &rgbs, &deltas))?;
/// // Ray 0: optical depth 0.5 + 1 = 1.5; ray 1 empty; ray 2: optical depth 1.5.
/// assert!((out.opacity[0] - (1.0 - (-1.5f32).exp())).abs() < 1e-6);
/// assert_eq!(out.opacity[1], 0.0);
/// assert_eq!(out.opacity[0], out.opacity[2]);
/// # Ok::<(), volume::Error>(())
/// ```
pub fn composite_packed(input: &PackedInput) -> Result<Rendered, Error> {
    let rays = input.rays()?;
    let mut out = Rendered::zeros(rays, input.t.is_some());
    let depth = out.depth.as_deref_mut();
    forward_into(input, rays, &mut out.rgb, depth, &mut out.opacity, None)?;
    Ok(out)
}

/// [`composite_packed`] into caller-provided buffers: `rgb` `[rays, 3]`, `depth` `[rays]`
/// (optional; only with `t`), `opacity` `[rays]`, and optionally `samples_used` `[rays]`: the
/// number of leading samples of each ray that were composited (its sample count without early
/// termination; with it, the index within the ray of the first sample whose `T_i` is below
/// `early_stop`). Samples past it have weight 0 and gradient 0, so a trainer can skip them.
/// The buffers are overwritten; after an error their contents are unspecified.
pub fn composite_packed_into(
    input: &PackedInput,
    rgb: &mut [f32],
    depth: Option<&mut [f32]>,
    opacity: &mut [f32],
    samples_used: Option<&mut [u32]>,
) -> Result<(), Error> {
    let rays = input.rays()?;
    forward_into(input, rays, rgb, depth, opacity, samples_used)
}

/// The number of samples of each packed ray that compositing uses, `[rays]`: a ray's sample
/// count without early termination; with it, the index within the ray of the first sample
/// whose exclusive transmittance is below `early_stop` (the same numbers as the
/// `samples_used` of [`composite_packed_into`], without compositing). Checks `sigmas` and
/// `deltas` but not the colours or `t`.
pub fn packed_samples_used(input: &PackedInput) -> Result<Vec<u32>, Error> {
    let rays = input.rays()?;
    let mut used = vec![0u32; rays];
    let ok = used
        .par_chunks_mut(BLOCK)
        .enumerate()
        .map(|(b, used)| {
            let mut ok = true;
            let mut ch = Scratch::new();
            for (j, u) in used.iter_mut().enumerate() {
                let (a, e) = input.span(b * BLOCK + j);
                let (n, good) = used_ray(
                    &input.sigmas[a..e],
                    &input.deltas[a..e],
                    input.early_stop,
                    &mut ch,
                );
                *u = n as u32;
                ok &= good;
            }
            ok
        })
        .reduce(|| true, |a, b| a & b);
    if !ok {
        check_values("sigmas", input.sigmas, non_neg, NON_NEG)?;
        check_values("deltas", input.deltas, non_neg, NON_NEG)?;
    }
    Ok(used)
}

/// The weight `w_i = T_i alpha_i` with which [`composite_packed_into`] composites each packed
/// sample, `[total]` (the same bits), and 0 for the samples it skips by early termination.
/// A renderer can leave out the colours of samples whose weight is negligible: a ray's colour
/// then changes by at most the sum of the left-out weights. Checks `sigmas` and `deltas` but
/// not the colours or `t`.
///
/// ```
/// use volume::{packed_weights, PackedInput};
/// // one ray, sigma 1 and 2 over deltas 0.5: w = [1 - e^-0.5, e^-0.5 (1 - e^-1)]
/// let w = packed_weights(&PackedInput::new(&[0, 2], &[1.0, 2.0], &[0.0; 6], &[0.5; 2]))?;
/// assert!((w[0] - (1.0 - (-0.5f32).exp())).abs() < 1e-6);
/// assert!((w[1] - (-0.5f32).exp() * (1.0 - (-1.0f32).exp())).abs() < 1e-6);
/// # Ok::<(), volume::Error>(())
/// ```
pub fn packed_weights(input: &PackedInput) -> Result<Vec<f32>, Error> {
    let rays = input.rays()?;
    let mut w = vec![0.0f32; input.total()];
    let ok = ray_blocks_mut(input, rays, BLOCK, &mut w, 1)
        .into_par_iter()
        .map(|(block, piece)| {
            let mut ok = true;
            let mut ch = Scratch::new();
            let first = input.span(block.start).0;
            for r in block {
                let (a, e) = input.span(r);
                ok &= weights_used_ray(
                    &input.sigmas[a..e],
                    &input.deltas[a..e],
                    input.early_stop,
                    &mut piece[a - first..e - first],
                    &mut ch,
                );
            }
            ok
        })
        .reduce(|| true, |a, b| a & b);
    if !ok {
        check_values("sigmas", input.sigmas, non_neg, NON_NEG)?;
        check_values("deltas", input.deltas, non_neg, NON_NEG)?;
    }
    Ok(w)
}

/// The backward of [`composite_packed`]: from `dL/dC` `[rays, 3]`, `dL/dD` `[rays]` and
/// `dL/dA` `[rays]` to `dL/dsigma` `[total]` and `dL/dc` `[total, 3]`, per ray by the formulas
/// of [`composite_backward`](crate::composite_backward) (same kernel, same bits). Samples
/// skipped by early termination, and rays with no samples, get gradient 0.
pub fn composite_packed_backward(
    input: &PackedInput,
    grads: &CompositeGrads,
) -> Result<InputGrads, Error> {
    let rays = input.rays()?;
    grads.check(rays, input.t.is_some())?;
    let total = input.total();
    let mut sigmas = vec![0.0; total];
    let mut rgbs = vec![0.0; 3 * total];
    backward_into(input, rays, grads, &mut sigmas, &mut rgbs)?;
    Ok(InputGrads { sigmas, rgbs })
}

/// [`composite_packed_backward`] into caller-provided buffers `grad_sigmas` `[total]` and
/// `grad_rgbs` `[total, 3]`, which are overwritten (not accumulated into); after an error
/// their contents are unspecified.
pub fn composite_packed_backward_into(
    input: &PackedInput,
    grads: &CompositeGrads,
    grad_sigmas: &mut [f32],
    grad_rgbs: &mut [f32],
) -> Result<(), Error> {
    let rays = input.rays()?;
    let total = input.total();
    grads.check(rays, input.t.is_some())?;
    check_len(
        "grad_sigmas",
        grad_sigmas.len(),
        total,
        "[ray_offsets[rays]]",
    )?;
    check_len(
        "grad_rgbs",
        grad_rgbs.len(),
        3 * total,
        "[ray_offsets[rays], 3]",
    )?;
    backward_into(input, rays, grads, grad_sigmas, grad_rgbs)
}
