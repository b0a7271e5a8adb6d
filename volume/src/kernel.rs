//! Per-ray kernels: one ray's samples in, one ray's outputs (or gradients) out.
//!
//! They take plain slices of one ray, of any length, and allocate nothing, so the dense
//! `[rays, samples]` entry points and a later packed-rays layout (a variable number of samples
//! per ray) call the same code. Values are checked on the fly: each kernel returns `false` when
//! any input it read is outside its domain (the caller then finds the first offending element
//! for the error message).
//!
//! The optical depth `S_i = sum_{j<i} sigma_j delta_j` is accumulated in `f32` and saturated at
//! [`MAX_OPTICAL_DEPTH`]; transmittance is `T_i = exp(-S_i)` (never a product of `1 - alpha`),
//! alphas are `-expm1(-sigma_i delta_i)`.

use crate::validate::{finite, non_neg};

/// Optical depth at which accumulation stops. `exp(-S)` is already exactly 0 in `f32` for
/// `S > 103.97`, so saturating at 200 changes no result; it keeps `S` finite even when
/// `sigma * delta` overflows.
pub(crate) const MAX_OPTICAL_DEPTH: f32 = 200.0;

/// One sample's step: returns `(alpha_i, S_{i+1})` from `S_i`, `sigma_i`, `delta_i`.
///
/// `sigma * delta` may be `+inf` (both finite but huge): `-expm1(-inf) = 1` and the depth
/// saturates, so nothing becomes NaN.
#[inline(always)]
pub(crate) fn advance(depth: f32, sigma: f32, delta: f32) -> (f32, f32) {
    let tau = sigma * delta;
    let alpha = -(-tau).exp_m1();
    let depth = (depth + tau).min(MAX_OPTICAL_DEPTH);
    (alpha, depth)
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
    /// Every input read was in its domain.
    pub ok: bool,
}

/// Checks samples `from..` of a ray that early termination skipped.
#[inline]
fn check_rest<const DEPTH: bool>(r: &RayIn, from: usize) -> bool {
    let mut ok = true;
    for i in from..r.sigmas.len() {
        ok &= non_neg(r.sigmas[i]) & non_neg(r.deltas[i]);
        ok &= finite(r.rgbs[3 * i]) & finite(r.rgbs[3 * i + 1]) & finite(r.rgbs[3 * i + 2]);
        if DEPTH {
            ok &= finite(r.t[i]);
        }
    }
    ok
}

/// Forward of one ray: `C = sum_i w_i c_i + T_N b`, `D = sum_i w_i t_i`, `A = 1 - T_N`
/// (computed as `-expm1(-S_N)`, so it lies in `[0, 1]` and is accurate for thin media).
#[inline]
pub(crate) fn forward_ray<const DEPTH: bool>(r: &RayIn) -> RayOut {
    let n = r.sigmas.len();
    let (deltas, rgbs) = (&r.deltas[..n], &r.rgbs[..3 * n]);
    let t = if DEPTH { &r.t[..n] } else { &r.t[..0] };
    let mut ok = true;
    let mut depth_od = 0.0f32; // S_i
    let mut trans = 1.0f32; // T_i
    let mut rgb = [0.0f32; 3];
    let mut depth = 0.0f32;
    let mut i = 0;
    while i < n {
        if trans < r.stop {
            break;
        }
        let (s, d) = (r.sigmas[i], deltas[i]);
        let c = [rgbs[3 * i], rgbs[3 * i + 1], rgbs[3 * i + 2]];
        ok &= non_neg(s) & non_neg(d) & finite(c[0]) & finite(c[1]) & finite(c[2]);
        let (alpha, next) = advance(depth_od, s, d);
        let w = trans * alpha;
        rgb[0] += w * c[0];
        rgb[1] += w * c[1];
        rgb[2] += w * c[2];
        if DEPTH {
            ok &= finite(t[i]);
            depth += w * t[i];
        }
        depth_od = next;
        trans = (-depth_od).exp();
        i += 1;
    }
    if i < n {
        ok &= check_rest::<DEPTH>(r, i);
    }
    for ch in 0..3 {
        rgb[ch] += trans * r.background[ch];
    }
    RayOut {
        rgb,
        depth,
        opacity: -(-depth_od).exp_m1(),
        ok,
    }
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
) -> bool {
    let n = r.sigmas.len();
    let (deltas, rgbs) = (&r.deltas[..n], &r.rgbs[..3 * n]);
    let (gs, gr) = (&mut gs[..n], &mut gr[..3 * n]);
    let t = if DEPTH { &r.t[..n] } else { &r.t[..0] };
    let mut ok = true;
    // Sweep 1 (forward): T_{k+1} -> gs[k], w_k -> gr[3k].
    let mut depth_od = 0.0f32;
    let mut trans = 1.0f32;
    let mut m = 0;
    while m < n {
        if trans < r.stop {
            break;
        }
        let (s, d) = (r.sigmas[m], deltas[m]);
        ok &= non_neg(s) & non_neg(d);
        let (alpha, next) = advance(depth_od, s, d);
        let w = trans * alpha;
        depth_od = next;
        trans = (-depth_od).exp();
        gs[m] = trans;
        gr[3 * m] = w;
        m += 1;
    }
    if m < n {
        ok &= check_rest::<DEPTH>(r, m);
        gs[m..].fill(0.0);
        gr[3 * m..].fill(0.0);
    }
    // Sweep 2 (reverse). rest = R_k = sum_{i>k} w_i v_i + T_N (g . b), v_i = g . c_i + g_D t_i.
    let t_end = trans;
    let opacity_term = g_opacity * t_end;
    let mut rest =
        t_end * (g[0] * r.background[0] + g[1] * r.background[1] + g[2] * r.background[2]);
    for k in (0..m).rev() {
        let c = [rgbs[3 * k], rgbs[3 * k + 1], rgbs[3 * k + 2]];
        ok &= finite(c[0]) & finite(c[1]) & finite(c[2]);
        let mut v = g[0] * c[0] + g[1] * c[1] + g[2] * c[2];
        if DEPTH {
            ok &= finite(t[k]);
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
) -> (f32, bool) {
    let n = sigmas.len();
    let (deltas, alphas, trans, weights) = (
        &deltas[..n],
        &mut alphas[..n],
        &mut trans[..n],
        &mut weights[..n],
    );
    let mut ok = true;
    let mut depth_od = 0.0f32;
    let mut t = 1.0f32;
    for i in 0..n {
        ok &= non_neg(sigmas[i]) & non_neg(deltas[i]);
        let (alpha, next) = advance(depth_od, sigmas[i], deltas[i]);
        alphas[i] = alpha;
        trans[i] = t;
        weights[i] = t * alpha;
        depth_od = next;
        t = (-depth_od).exp();
    }
    (t, ok)
}
