//! A slow, obviously correct `f64` reference of everything in this crate, for tests.
//!
//! Every quantity is computed from its textbook definition, with no running state shared
//! between samples: `T_i` is `exp` of a freshly summed optical depth, the backward sums the
//! suffix `sum_{i>k}` anew for every `k` (`O(samples^2)` per ray). The inputs are the same
//! `f32` arrays as the fast path (validated the same way); results are `f64`.

use crate::composite::{ray_background, CompositeInput, RayBatch};
use crate::validate::{check_len, check_values, finite, FINITE};
use crate::{CompositeGrads, Error};

/// `f64` alphas, transmittance and weights of one ray.
fn ray_weights(sigmas: &[f32], deltas: &[f32]) -> (Vec<f64>, Vec<f64>, Vec<f64>, f64) {
    let n = sigmas.len();
    let tau: Vec<f64> = (0..n)
        .map(|i| sigmas[i] as f64 * deltas[i] as f64)
        .collect();
    let trans_at = |i: usize| (-tau[..i].iter().sum::<f64>()).exp();
    let alphas: Vec<f64> = tau.iter().map(|&x| -(-x).exp_m1()).collect();
    let trans: Vec<f64> = (0..n).map(trans_at).collect();
    let weights: Vec<f64> = (0..n).map(|i| trans[i] * alphas[i]).collect();
    (alphas, trans, weights, trans_at(n))
}

/// Reference alphas, transmittance and weights, `[rays, samples]` each, and the final
/// transmittance `[rays]`, as `(alphas, trans, weights, final_trans)`.
#[allow(clippy::type_complexity)]
pub fn render_weight_from_density(
    sigmas: &[f32],
    deltas: &[f32],
    samples: usize,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>), Error> {
    let rays = crate::validate::rays_of("sigmas", sigmas.len(), samples)?;
    check_len("deltas", deltas.len(), sigmas.len(), "[rays, samples]")?;
    check_values(
        "sigmas",
        sigmas,
        crate::validate::non_neg,
        crate::validate::NON_NEG,
    )?;
    check_values(
        "deltas",
        deltas,
        crate::validate::non_neg,
        crate::validate::NON_NEG,
    )?;
    let (mut a, mut t, mut w, mut end) = (vec![], vec![], vec![], vec![]);
    for r in 0..rays {
        let span = r * samples..(r + 1) * samples;
        let (ra, rt, rw, re) = ray_weights(&sigmas[span.clone()], &deltas[span]);
        a.extend(ra);
        t.extend(rt);
        w.extend(rw);
        end.push(re);
    }
    Ok((a, t, w, end))
}

/// Reference rendered values (see [`composite`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered64 {
    /// Colour, `[rays, 3]`.
    pub rgb: Vec<f64>,
    /// Expected depth (not normalised), `[rays]`; `None` without `t`.
    pub depth: Option<Vec<f64>>,
    /// Opacity, `[rays]`.
    pub opacity: Vec<f64>,
}

/// Reference gradients (see [`composite_backward`]).
#[derive(Clone, Debug, PartialEq)]
pub struct InputGrads64 {
    /// `dL/dsigma`, `[rays, samples]`.
    pub sigmas: Vec<f64>,
    /// `dL/dc`, `[rays, samples, 3]`.
    pub rgbs: Vec<f64>,
}

fn validated(input: &CompositeInput) -> Result<usize, Error> {
    let rays = input.rays()?;
    input.check_sample_values()?;
    Ok(rays)
}

fn background(input: &CompositeInput, r: usize) -> [f64; 3] {
    ray_background(input.background, input.ray_backgrounds, r).map(f64::from)
}

/// The samples of ray `r` that are rendered: all, or those before the first `T_i < early_stop`.
fn rendered_len(trans: &[f64], early_stop: f32) -> usize {
    trans
        .iter()
        .position(|&t| t < early_stop as f64)
        .unwrap_or(trans.len())
}

/// Reference of [`crate::composite`]: `C = sum_i w_i c_i + (1 - A) b`, `D = sum_i w_i t_i`,
/// `A = sum_i w_i`.
pub fn composite(input: &CompositeInput) -> Result<Rendered64, Error> {
    let rays = validated(input)?;
    let s = input.samples;
    let mut out = Rendered64 {
        rgb: vec![],
        depth: input.t.map(|_| vec![]),
        opacity: vec![],
    };
    for r in 0..rays {
        let span = r * s..(r + 1) * s;
        let (_, trans, w, _) = ray_weights(&input.sigmas[span.clone()], &input.deltas[span]);
        let m = rendered_len(&trans, input.early_stop);
        let c = |i: usize, ch: usize| input.rgbs[3 * (r * s + i) + ch] as f64;
        let a: f64 = w[..m].iter().sum();
        let b = background(input, r);
        for ch in 0..3 {
            let sum: f64 = (0..m).map(|i| w[i] * c(i, ch)).sum();
            out.rgb.push(sum + (1.0 - a) * b[ch]);
        }
        if let (Some(t), Some(d)) = (input.t, out.depth.as_mut()) {
            d.push((0..m).map(|i| w[i] * t[r * s + i] as f64).sum());
        }
        out.opacity.push(a);
    }
    Ok(out)
}

/// Reference of [`crate::composite_backward`], term by term from the derivative of each
/// weight: `dw_k/dsigma_k = delta_k T_{k+1}`, `dw_i/dsigma_k = -delta_k w_i` for `i > k`, and
/// `d(1 - A)/dsigma_k = -sum_i dw_i/dsigma_k`.
pub fn composite_backward(
    input: &CompositeInput,
    grads: &CompositeGrads,
) -> Result<InputGrads64, Error> {
    let rays = validated(input)?;
    check_len("grad_rgb", grads.rgb.len(), rays * 3, "[rays, 3]")?;
    check_values("grad_rgb", grads.rgb, finite, FINITE)?;
    if grads.depth.is_some() && input.t.is_none() {
        return Err(Error::DepthWithoutT);
    }
    if let Some(d) = grads.depth {
        check_len("grad_depth", d.len(), rays, "[rays]")?;
    }
    if let Some(a) = grads.opacity {
        check_len("grad_opacity", a.len(), rays, "[rays]")?;
    }
    let s = input.samples;
    let mut out = InputGrads64 {
        sigmas: vec![0.0; rays * s],
        rgbs: vec![0.0; rays * s * 3],
    };
    for r in 0..rays {
        let span = r * s..(r + 1) * s;
        let (_, trans, w, _) = ray_weights(&input.sigmas[span.clone()], &input.deltas[span]);
        let m = rendered_len(&trans, input.early_stop);
        let g = [0, 1, 2].map(|ch| grads.rgb[3 * r + ch] as f64);
        let gd = grads.depth.map_or(0.0, |d| d[r] as f64);
        let ga = grads.opacity.map_or(0.0, |a| a[r] as f64);
        let b = background(input, r);
        // The scalar each weight multiplies in g.C + gd D + ga A, and what (1 - A) multiplies.
        let value = |i: usize| {
            let c = |ch: usize| input.rgbs[3 * (r * s + i) + ch] as f64;
            let t = input.t.map_or(0.0, |t| t[r * s + i] as f64);
            g[0] * c(0) + g[1] * c(1) + g[2] * c(2) + gd * t + ga
        };
        let value_bg = g[0] * b[0] + g[1] * b[1] + g[2] * b[2];
        for k in 0..m {
            let delta = input.deltas[r * s + k] as f64;
            let t_next = (-(0..=k)
                .map(|j| input.sigmas[r * s + j] as f64 * input.deltas[r * s + j] as f64)
                .sum::<f64>())
            .exp();
            // dw_i/dsigma_k for i = k..m
            let dw = |i: usize| {
                if i == k {
                    delta * t_next
                } else {
                    -delta * w[i]
                }
            };
            let d_sum_w: f64 = (k..m).map(dw).sum();
            let grad: f64 = (k..m).map(|i| dw(i) * value(i)).sum::<f64>() - d_sum_w * value_bg;
            out.sigmas[r * s + k] = grad;
            for ch in 0..3 {
                out.rgbs[3 * (r * s + k) + ch] = w[k] * g[ch];
            }
        }
    }
    Ok(out)
}
