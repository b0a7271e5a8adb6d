//! Per-ray kernels: one ray's samples in, one ray's outputs (or gradients) out.
//!
//! They take plain slices of one ray, of any length, and allocate nothing (a [`Scratch`] of
//! fixed size is passed in and reused across rays), so the dense `[rays, samples]` entry points
//! and a later packed-rays layout (a variable number of samples per ray) call the same code.
//! Values are checked on the fly: each kernel returns `false` when any input it read is
//! outside its domain (the caller then finds the first offending element for the error
//! message).
//!
//! The optical depth `S_i = sum_{j<i} sigma_j delta_j` is accumulated in `f32` and saturated at
//! [`MAX_OPTICAL_DEPTH`]; transmittance is `T_i = exp(-S_i)` (never a product of `1 - alpha`),
//! alphas are `-expm1(-sigma_i delta_i)`.
//!
//! A ray is processed in chunks of [`CHUNK`] samples, each in three passes: a scalar pass
//! forms `tau_i = sigma_i delta_i` and the running sum `S_i` (a dependency chain of one add per
//! sample), a vectorised pass evaluates `T_i = exp(-S_i)` and `alpha_i = 1 - exp(-tau_i)` with
//! the branch-free polynomials of [`crate::math`] (no libm call), and a scalar pass consumes
//! them. Every value depends only on its own sample's inputs and on `S_i`, so the results do
//! not depend on the chunking, on where a ray stops early, or on the thread count.

use crate::math::{exp_neg, one_minus_exp_neg};
use crate::validate::{finite, non_neg};

/// Optical depth at which accumulation stops. `exp(-S)` is already exactly 0 for `S > 87`
/// ([`exp_neg`]), so saturating at 200 changes no result; it keeps `S` finite even when
/// `sigma * delta` overflows.
pub(crate) const MAX_OPTICAL_DEPTH: f32 = 200.0;

/// Samples per chunk of [`Scratch`]; longer rays take several chunks.
pub(crate) const CHUNK: usize = 64;

/// `alpha_i = 1 - exp(-sigma_i delta_i) = -expm1(-sigma_i delta_i)`, in `[0, 1]`.
///
/// `sigma * delta` may be `+inf` (both finite but huge): the result is then 1, never NaN.
#[inline(always)]
pub(crate) fn alpha(sigma: f32, delta: f32) -> f32 {
    one_minus_exp_neg(sigma * delta)
}

/// Per-chunk work space: optical depths, transmittances and alphas of up to [`CHUNK`] samples.
/// About 1 KiB; one per parallel task, reused for every ray of the task.
pub(crate) struct Scratch {
    /// Exclusive optical depth `S_j` for `j` in `0..=len`.
    depth: [f32; CHUNK + 1],
    /// `T_j = exp(-S_j)` for `j` in `0..=len` (`trans[len]` is the next chunk's `trans[0]`).
    trans: [f32; CHUNK + 1],
    /// `tau_j`, then `alpha_j`, for `j` in `0..len`.
    alpha: [f32; CHUNK],
    /// Weights `w_j = T_j alpha_j` for `j` in `0..len`.
    weight: [f32; CHUNK],
}

impl Scratch {
    pub(crate) fn new() -> Self {
        Scratch {
            depth: [0.0; CHUNK + 1],
            trans: [0.0; CHUNK + 1],
            alpha: [0.0; CHUNK],
            weight: [0.0; CHUNK],
        }
    }

    /// Fills the chunk of samples `sigmas`, `deltas` (`len <= CHUNK`, the same length) that
    /// starts at optical depth `s0`. Assumes validated input (anything goes otherwise, but
    /// nothing panics).
    #[inline(always)]
    fn fill(&mut self, sigmas: &[f32], deltas: &[f32], s0: f32) {
        let len = sigmas.len();
        debug_assert!(len <= CHUNK);
        let deltas = &deltas[..len];
        let (depth, trans, alpha, weight) = (
            &mut self.depth[..=len],
            &mut self.trans[..=len],
            &mut self.alpha[..len],
            &mut self.weight[..len],
        );
        for ((a, &s), &d) in alpha.iter_mut().zip(sigmas).zip(deltas) {
            *a = s * d;
        }
        // The only dependency chain. The sum runs unsaturated and is saturated on store: with
        // tau >= 0 both the sum and `min` are monotone, so this gives the same bits as
        // saturating every step, with one add (not add + min) per sample on the chain.
        let mut s = s0;
        for (dj, &tau) in depth.iter_mut().zip(alpha.iter()) {
            *dj = s.min(MAX_OPTICAL_DEPTH);
            s += tau;
        }
        depth[len] = s.min(MAX_OPTICAL_DEPTH);
        // Elementwise and vectorised from here on.
        for a in alpha.iter_mut() {
            *a = one_minus_exp_neg(*a);
        }
        for (t, &s) in trans.iter_mut().zip(depth.iter()) {
            *t = exp_neg(s);
        }
        for ((w, &t), &a) in weight.iter_mut().zip(trans.iter()).zip(alpha.iter()) {
            *w = t * a;
        }
    }
}

/// `true` when every element is finite and `>= 0`. Branch-free, so it vectorises.
#[inline(always)]
fn all_non_neg(xs: &[f32]) -> bool {
    xs.iter().fold(0u32, |bad, &x| bad | !non_neg(x) as u32) == 0
}

/// `true` when every element is finite. Branch-free, so it vectorises.
#[inline(always)]
fn all_finite(xs: &[f32]) -> bool {
    xs.iter().fold(0u32, |bad, &x| bad | !finite(x) as u32) == 0
}

/// One ray's inputs. `sigmas`, `deltas` (and `t` when depth is wanted) have one value per
/// sample, `rgbs` three. `background` is black (zeros) when there is none: adding `T_N * 0` is
/// exact, so no special case is needed.
#[derive(Clone, Copy)]
pub(crate) struct RayIn<'a> {
    pub sigmas: &'a [f32],
    pub deltas: &'a [f32],
    pub rgbs: &'a [f32],
    /// Sample distances; only read when the kernel is instantiated with `DEPTH = true`.
    pub t: &'a [f32],
    pub background: [f32; 3],
    /// Early termination: samples from the first one whose exclusive transmittance is below
    /// this are skipped (0 disables it, since `T >= 0`).
    pub stop: f32,
}

/// One ray's rendered values.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RayOut {
    pub rgb: [f32; 3],
    pub depth: f32,
    pub opacity: f32,
    /// Samples composited: `samples` without early termination, else the index of the first
    /// sample with `T_i < stop`.
    pub used: usize,
    /// Every input read was in its domain.
    pub ok: bool,
}

/// Whether every input of the ray (`t` only with `DEPTH`) is in its domain. One vectorised
/// pass over the ray's slices before the kernels read them (they stay in L1); samples that
/// early termination skips are checked too.
#[inline(always)]
fn valid<const DEPTH: bool>(r: &RayIn) -> bool {
    let n = r.sigmas.len();
    all_non_neg(r.sigmas)
        & all_non_neg(&r.deltas[..n])
        & all_finite(&r.rgbs[..3 * n])
        & (!DEPTH || all_finite(&r.t[..n]))
}

/// Walks one ray's samples in chunks of [`CHUNK`] (vectorised transmittance and weights per
/// chunk, see [`Scratch::fill`]) and calls `visit(i, T_{i+1}, w_i)` for every sample `i` in
/// order, stopping early at the first sample with `T_i < stop`. Returns the optical depth and
/// transmittance where the walk ended (`S_m`, `T_m`) and `m`, the number of samples visited.
/// The forward and the backward share it, so both see exactly the same `T` and `w`.
#[inline]
fn march(
    sigmas: &[f32],
    deltas: &[f32],
    stop: f32,
    ch: &mut Scratch,
    mut visit: impl FnMut(usize, f32, f32),
) -> (f32, f32, usize) {
    let n = sigmas.len();
    let mut depth_od = 0.0f32; // S_i
    let mut trans = 1.0f32; // T_i
    let mut start = 0;
    while start < n {
        let len = (n - start).min(CHUNK);
        ch.fill(
            &sigmas[start..start + len],
            &deltas[start..start + len],
            depth_od,
        );
        let (ts, ws) = (&ch.trans[..=len], &ch.weight[..len]);
        for j in 0..len {
            if ts[j] < stop {
                return (ch.depth[j], ts[j], start + j);
            }
            visit(start + j, ts[j + 1], ws[j]);
        }
        (depth_od, trans) = (ch.depth[len], ch.trans[len]);
        start += len;
    }
    (depth_od, trans, n)
}

/// Forward of one ray: `C = sum_i w_i c_i + T_N b`, `D = sum_i w_i t_i`, `A = 1 - T_N`
/// (computed as `-expm1(-S_N)`, so it lies in `[0, 1]` and is accurate for thin media).
#[inline]
pub(crate) fn forward_ray<const DEPTH: bool>(r: &RayIn, ch: &mut Scratch) -> RayOut {
    let n = r.sigmas.len();
    let (deltas, rgbs) = (&r.deltas[..n], &r.rgbs[..3 * n]);
    let t = if DEPTH { &r.t[..n] } else { &r.t[..0] };
    let ok = valid::<DEPTH>(r);
    let mut rgb = [0.0f32; 3];
    let mut depth = 0.0f32;
    let (depth_od, trans, used) = march(r.sigmas, deltas, r.stop, ch, |i, _, w| {
        rgb[0] += w * rgbs[3 * i];
        rgb[1] += w * rgbs[3 * i + 1];
        rgb[2] += w * rgbs[3 * i + 2];
        if DEPTH {
            depth += w * t[i];
        }
    });
    for ch in 0..3 {
        rgb[ch] += trans * r.background[ch];
    }
    RayOut {
        rgb,
        depth,
        opacity: one_minus_exp_neg(depth_od),
        used,
        ok,
    }
}

/// The number of samples of one ray that early termination at `stop` keeps (the `used` of
/// [`forward_ray`], without compositing), and whether `sigmas` and `deltas` are in their
/// domain.
#[inline]
pub(crate) fn used_ray(
    sigmas: &[f32],
    deltas: &[f32],
    stop: f32,
    ch: &mut Scratch,
) -> (usize, bool) {
    let deltas = &deltas[..sigmas.len()];
    let ok = all_non_neg(sigmas) & all_non_neg(deltas);
    if stop <= 0.0 {
        // `T_i >= 0` is never below 0: every sample is used.
        return (sigmas.len(), ok);
    }
    let (_, _, used) = march(sigmas, deltas, stop, ch, |_, _, _| {});
    (used, ok)
}

/// The weights `w_i = T_i alpha_i` of one ray into `w` `[samples]`, 0 from the first sample
/// whose exclusive transmittance is below `stop` (if `stop > 0`): the weights the forward
/// composites with, the same bits. Returns whether every `sigma` and `delta` was in its domain.
pub(crate) fn weights_used_ray(
    sigmas: &[f32],
    deltas: &[f32],
    stop: f32,
    w: &mut [f32],
    ch: &mut Scratch,
) -> bool {
    let n = sigmas.len();
    let (deltas, w) = (&deltas[..n], &mut w[..n]);
    let ok = all_non_neg(sigmas) & all_non_neg(deltas);
    w.fill(0.0);
    march(sigmas, deltas, stop, ch, |i, _, wi| w[i] = wi);
    ok
}

/// Backward of one ray (see the crate docs for the formulas). Writes (overwrites) the ray's
/// `grad_sigmas` `gs` `[samples]` and `grad_rgbs` `gr` `[samples, 3]`.
///
/// Nothing is kept from the forward: a first sweep recomputes `T_{k+1}` and `w_k` and stashes
/// them in the output slices themselves (`gs[k]` and `gr[3k]`), a second, reverse sweep
/// accumulates the suffix sum `R_k` from the back (small terms first, no `total - prefix`
/// cancellation) and overwrites the stash with the gradients. No allocation, no `exp(+x)`, no
/// division, so no `0 * inf` can arise.
#[inline]
pub(crate) fn backward_ray<const DEPTH: bool>(
    r: &RayIn,
    g: [f32; 3],
    g_depth: f32,
    g_opacity: f32,
    gs: &mut [f32],
    gr: &mut [f32],
    ch: &mut Scratch,
) -> bool {
    let n = r.sigmas.len();
    let (deltas, rgbs) = (&r.deltas[..n], &r.rgbs[..3 * n]);
    let (gs, gr) = (&mut gs[..n], &mut gr[..3 * n]);
    let t = if DEPTH { &r.t[..n] } else { &r.t[..0] };
    let ok = valid::<DEPTH>(r);
    // Sweep 1 (forward): T_{k+1} -> gs[k], w_k -> gr[3k].
    let (_, trans, m) = march(r.sigmas, deltas, r.stop, ch, |k, t_next, w| {
        gs[k] = t_next;
        gr[3 * k] = w;
    });
    gs[m..].fill(0.0);
    gr[3 * m..].fill(0.0);
    // Sweep 2 (reverse). rest = R_k = sum_{i>k} w_i v_i + T_N (g . b), v_i = g . c_i + g_D t_i.
    let t_end = trans;
    let opacity_term = g_opacity * t_end;
    let mut rest =
        t_end * (g[0] * r.background[0] + g[1] * r.background[1] + g[2] * r.background[2]);
    for k in (0..m).rev() {
        let c = [rgbs[3 * k], rgbs[3 * k + 1], rgbs[3 * k + 2]];
        let mut v = g[0] * c[0] + g[1] * c[1] + g[2] * c[2];
        if DEPTH {
            v += g_depth * t[k];
        }
        let t_next = gs[k];
        let w = gr[3 * k];
        gs[k] = deltas[k] * (t_next * v - rest + opacity_term);
        rest += w * v;
        gr[3 * k] = w * g[0];
        gr[3 * k + 1] = w * g[1];
        gr[3 * k + 2] = w * g[2];
    }
    ok
}

/// Alphas, exclusive transmittance and weights of one ray; returns `(T_N, ok)`.
#[inline]
pub(crate) fn weights_ray(
    sigmas: &[f32],
    deltas: &[f32],
    alphas: &mut [f32],
    trans: &mut [f32],
    weights: &mut [f32],
    ch: &mut Scratch,
) -> (f32, bool) {
    let n = sigmas.len();
    let (deltas, alphas, trans, weights) = (
        &deltas[..n],
        &mut alphas[..n],
        &mut trans[..n],
        &mut weights[..n],
    );
    let ok = all_non_neg(sigmas) & all_non_neg(deltas);
    let mut depth_od = 0.0f32;
    let mut t_end = 1.0f32;
    let mut start = 0;
    while start < n {
        let len = (n - start).min(CHUNK);
        let span = start..start + len;
        ch.fill(&sigmas[span.clone()], &deltas[span.clone()], depth_od);
        alphas[span.clone()].copy_from_slice(&ch.alpha[..len]);
        trans[span.clone()].copy_from_slice(&ch.trans[..len]);
        weights[span].copy_from_slice(&ch.weight[..len]);
        (depth_od, t_end) = (ch.depth[len], ch.trans[len]);
        start += len;
    }
    (t_end, ok)
}
