//! The analytic backward of [`composite`](crate::composite), one pass per ray.

use std::ops::Range;

use rayon::prelude::*;

use crate::composite::{CompositeInput, RayBatch, BLOCK};
use crate::kernel::{backward_ray, Scratch};
use crate::validate::{check_len, check_values, finite, FINITE};
use crate::Error;

/// Gradients of a loss with respect to the outputs of [`composite`](crate::composite).
#[derive(Clone, Copy, Debug)]
pub struct CompositeGrads<'a> {
    /// `dL/dC`, `[rays, 3]`.
    pub rgb: &'a [f32],
    /// `dL/dD`, `[rays]` (needs `t` in the input); `None` means 0.
    pub depth: Option<&'a [f32]>,
    /// `dL/dA`, `[rays]`; `None` means 0.
    pub opacity: Option<&'a [f32]>,
}

impl<'a> CompositeGrads<'a> {
    /// Gradients of the colour only.
    pub fn rgb(rgb: &'a [f32]) -> Self {
        CompositeGrads {
            rgb,
            depth: None,
            opacity: None,
        }
    }
}

/// Gradients of a loss with respect to the inputs of [`composite`](crate::composite).
#[derive(Clone, Debug, PartialEq)]
pub struct InputGrads {
    /// `dL/dsigma`, `[rays, samples]`.
    pub sigmas: Vec<f32>,
    /// `dL/dc`, `[rays, samples, 3]`.
    pub rgbs: Vec<f32>,
}

impl CompositeGrads<'_> {
    /// Checks the incoming gradients for `rays` rays (shapes, finiteness; a depth gradient
    /// needs `t`): shared by the dense and the packed backward.
    pub(crate) fn check(&self, rays: usize, has_t: bool) -> Result<(), Error> {
        check_len("grad_rgb", self.rgb.len(), rays * 3, "[rays, 3]")?;
        check_values("grad_rgb", self.rgb, finite, FINITE)?;
        if let Some(gd) = self.depth {
            if !has_t {
                return Err(Error::DepthWithoutT);
            }
            check_len("grad_depth", gd.len(), rays, "[rays]")?;
            check_values("grad_depth", gd, finite, FINITE)?;
        }
        if let Some(ga) = self.opacity {
            check_len("grad_opacity", ga.len(), rays, "[rays]")?;
            check_values("grad_opacity", ga, finite, FINITE)?;
        }
        Ok(())
    }
}

/// The backward of [`composite`](crate::composite): from `dL/dC` (`g`, `[rays, 3]`), `dL/dD`
/// (`g_D`, `[rays]`) and `dL/dA` (`g_A`, `[rays]`) to `dL/dsigma` `[rays, samples]` and `dL/dc`
/// `[rays, samples, 3]`.
///
/// With the notation of [`composite`](crate::composite) (`T_N` the transmittance behind the
/// last sample, `b` the background) and `v_i = g . c_i + g_D t_i`, per ray:
///
/// ```text
/// dL/dc_k     = w_k g
/// dL/dsigma_k = delta_k (T_{k+1} v_k - R_k + g_A T_N),   R_k = sum_{i>k} w_i v_i + T_N (g . b)
/// ```
///
/// Derivation: `w_i = T_i - T_{i+1}`; `dT_i/dsigma_k = -delta_k T_i` for `i > k` (0 otherwise),
/// so `dw_k/dsigma_k = delta_k T_{k+1}` and `dw_i/dsigma_k = -delta_k w_i` for `i > k`. Hence
/// `dC/dsigma_k = delta_k (T_{k+1} c_k - sum_{i>k} w_i c_i - T_N b)` (the background term is
/// `d(T_N b)/dsigma_k = -delta_k T_N b`), the same with `t` for `D`, and
/// `dA/dsigma_k = d(1 - T_N)/dsigma_k = delta_k T_N`.
///
/// Computation: nothing is kept from the forward; each ray is recomputed (two branch-free
/// exponentials per sample, vectorised) in a forward sweep, then `R_k` is accumulated in a reverse sweep from the back, so
/// the suffix sums carry no `total - prefix` cancellation. Memory is the outputs only. Every
/// term is a product of finite factors with `T <= 1`; there is no division and no `exp(+x)`,
/// so saturated rays (`T = 0`) give exact zeros, never `0 * inf`.
///
/// With early termination the gradients of the skipped samples are 0 (they do not enter the
/// forward either).
pub fn composite_backward(
    input: &CompositeInput,
    grads: &CompositeGrads,
) -> Result<InputGrads, Error> {
    let rays = input.rays()?;
    grads.check(rays, input.t.is_some())?;
    let mut sigmas = vec![0.0; rays * input.samples];
    let mut rgbs = vec![0.0; rays * input.samples * 3];
    backward_into(input, rays, grads, &mut sigmas, &mut rgbs)?;
    Ok(InputGrads { sigmas, rgbs })
}

/// [`composite_backward`] into caller-provided buffers `grad_sigmas` `[rays, samples]` and
/// `grad_rgbs` `[rays, samples, 3]`, which are overwritten (not accumulated into); after an
/// error their contents are unspecified.
pub fn composite_backward_into(
    input: &CompositeInput,
    grads: &CompositeGrads,
    grad_sigmas: &mut [f32],
    grad_rgbs: &mut [f32],
) -> Result<(), Error> {
    let rays = input.rays()?;
    let s = input.samples;
    grads.check(rays, input.t.is_some())?;
    check_len(
        "grad_sigmas",
        grad_sigmas.len(),
        rays * s,
        "[rays, samples]",
    )?;
    check_len(
        "grad_rgbs",
        grad_rgbs.len(),
        rays * s * 3,
        "[rays, samples, 3]",
    )?;
    backward_into(input, rays, grads, grad_sigmas, grad_rgbs)
}

/// The backward of `rays` checked rays (incoming gradients and buffers checked too) into
/// `grad_sigmas` `[total]` and `grad_rgbs` `[total, 3]`: splits them at the boundaries of
/// blocks of [`BLOCK`] rays, runs the blocks in parallel, then finds the first bad value if a
/// kernel saw one. Shared by the dense and the packed backward.
pub(crate) fn backward_into<'a>(
    input: &impl RayBatch<'a>,
    rays: usize,
    grads: &CompositeGrads,
    grad_sigmas: &mut [f32],
    grad_rgbs: &mut [f32],
) -> Result<(), Error> {
    let sigmas = ray_blocks_mut(input, rays, BLOCK, grad_sigmas, 1);
    let rgbs = ray_blocks_mut(input, rays, BLOCK, grad_rgbs, 3);
    let ok = sigmas
        .into_par_iter()
        .zip(rgbs)
        .map(|((rays, gs), (_, gr))| backward_block(input, grads, rays, gs, gr))
        .reduce(|| true, |a, b| a & b);
    if !ok {
        input.check_sample_values()?;
    }
    Ok(())
}

/// `buf` (`width` values a sample of `input`'s `rays` rays, back to back) cut at the sample
/// boundaries of blocks of `block` rays: each block's rays and its part of `buf`, in order, for
/// the blocks to be written in parallel.
pub(crate) fn ray_blocks_mut<'a, 'b, T>(
    input: &impl RayBatch<'a>,
    rays: usize,
    block: usize,
    buf: &'b mut [T],
    width: usize,
) -> Vec<(Range<usize>, &'b mut [T])> {
    let mut parts = Vec::with_capacity(rays.div_ceil(block));
    let mut rest = buf;
    for r0 in (0..rays).step_by(block) {
        let r1 = (r0 + block).min(rays);
        let n = input.span(r1 - 1).1 - input.span(r0).0;
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(width * n);
        parts.push((r0..r1, head));
        rest = tail;
    }
    parts
}

/// The backward of the rays `rays`, whose samples' gradients are `gs` and `gr`; `false` when
/// a kernel saw a value out of its domain.
fn backward_block<'a>(
    input: &impl RayBatch<'a>,
    grads: &CompositeGrads,
    rays: Range<usize>,
    gs: &mut [f32],
    gr: &mut [f32],
) -> bool {
    let base = input.span(rays.start).0;
    let with_depth = grads.depth.is_some();
    let mut ok = true;
    let mut ch = Scratch::new();
    for r in rays {
        let (a, e) = input.span(r);
        let ray = input.ray(r);
        let g = [grads.rgb[3 * r], grads.rgb[3 * r + 1], grads.rgb[3 * r + 2]];
        let ga = grads.opacity.map_or(0.0, |o| o[r]);
        let (gs, gr) = (
            &mut gs[a - base..e - base],
            &mut gr[3 * (a - base)..3 * (e - base)],
        );
        ok &= if with_depth {
            let gd = grads.depth.map_or(0.0, |d| d[r]);
            backward_ray::<true>(&ray, g, gd, ga, gs, gr, &mut ch)
        } else {
            backward_ray::<false>(&ray, g, 0.0, ga, gs, gr, &mut ch)
        };
    }
    ok
}
