//! The distortion loss of mip-NeRF 360 (Barron et al. 2022, eq. 15) on packed rays, and its
//! analytic gradient with respect to the densities.
//!
//! Each sample `i` of a ray stands for the interval `[t_i - delta_i / 2, t_i + delta_i / 2]`
//! (its midpoint `t_i`, its length `delta_i`) and carries the compositing weight
//! `w_i = T_i alpha_i`. The loss of a ray is
//!
//! ```text
//! L = sum_{i,j} w_i w_j |t_i - t_j|  +  1/3 sum_i w_i^2 delta_i
//! ```
//!
//! The first term is small when the weight sits in one place along the ray, the second when
//! that place is a short interval: a ray through fog (weight spread over a long stretch) costs
//! much more than a ray that stops at a surface with the same opacity. It is in the units of
//! `t`; divide by a scene length to make it scale-free.
//!
//! **Computation.** With `t` non-decreasing along each ray, the double sum is linear in the
//! samples: `sum_j w_j |t_k - t_j| = t_k W_k - P_k + (P_N - P_{k+1}) - t_k (W_N - W_{k+1})`
//! with the prefix sums `W_k = sum_{j<k} w_j` and `P_k = sum_{j<k} w_j t_j`. Every sum is in
//! `f64`, one ray at a time (rays in parallel), so the results do not depend on the thread
//! count.
//!
//! **Gradient.** With `u_k = dL/dw_k = 2 sum_j w_j |t_k - t_j| + 2/3 w_k delta_k` and
//! `dw_k/dsigma_k = delta_k T_{k+1}`, `dw_i/dsigma_k = -delta_k w_i` (`i > k`), as in
//! [`composite_backward`](crate::composite_backward):
//!
//! ```text
//! dL/dsigma_k = delta_k (T_{k+1} u_k - sum_{i>k} w_i u_i)
//! ```
//!
//! the suffix sum accumulated from the back of the ray. Every sample of a ray is used: to
//! match a render with early termination, pass only the samples it used.

use rayon::prelude::*;

use crate::backward::ray_blocks_mut;
use crate::composite::RayBatch;
use crate::packed::PackedInput;
use crate::validate::{check_len, check_values, finite, non_neg, FINITE, NON_NEG};
use crate::Error;

/// Rays per parallel task.
const TASK: usize = 256;

/// The distortion loss of mip-NeRF 360 of each packed ray, `[rays]`: with the compositing
/// weights `w_i`, the sample distances (interval midpoints) `t_i` and lengths `delta_i`,
/// `L = sum_{i,j} w_i w_j |t_i - t_j| + 1/3 sum_i w_i^2 delta_i`. It is small when a ray's
/// weight sits in one short stretch (a surface) and large when it is spread (fog), in the
/// units of `t`. Computed in O(n) per ray from prefix sums, in `f64`. A ray with no samples,
/// or with no weight, has loss 0. Reads `ray_offsets`, `sigmas`, `deltas` and `t`
/// of `input` (its colours, background and early stop play no part).
///
/// Errors: the shape errors of [`composite_packed`](crate::composite_packed);
/// [`Error::DistortionWithoutT`] without `t`; a sigma or delta that is negative or not
/// finite, a `t` that is not finite or that decreases along its ray, as [`Error::Value`].
///
/// ```
/// use volume::{distortion_packed, PackedInput};
/// // One ray, one opaque sample of length 0.5: L = w^2 delta / 3 with w = 1 - e^-20.
/// let input = PackedInput::new(&[0, 1], &[40.0], &[0.0; 3], &[0.5]).with_t(&[2.0]);
/// let l = distortion_packed(&input)?;
/// assert!((l[0] - 0.5 / 3.0).abs() < 1e-6);
/// # Ok::<(), volume::Error>(())
/// ```
pub fn distortion_packed(input: &PackedInput) -> Result<Vec<f32>, Error> {
    let rays = checked(input)?;
    let mut loss = vec![0.0f32; rays];
    loss.par_chunks_mut(TASK)
        .enumerate()
        .for_each_init(Vec::new, |w, (c, out)| {
            for (k, l) in out.iter_mut().enumerate() {
                *l = ray_pass(input, c * TASK + k, None, w) as f32;
            }
        });
    Ok(loss)
}

/// The gradient of `sum_r g_r L_r` (`g = grad_loss`, `[rays]`; `L_r` the losses of
/// [`distortion_packed`]) with respect to the densities, **added** to `grad_sigmas`
/// `[total]` (so that it joins the compositing's gradient in place):
/// `dL/dsigma_k = delta_k (T_{k+1} u_k - sum_{i>k} w_i u_i)` with
/// `u_k = dL/dw_k = 2 sum_j w_j |t_k - t_j| + 2/3 w_k delta_k`, from the derivatives of the
/// weights that [`composite_backward`](crate::composite_backward) derives.
///
/// Returns the losses `L_r`, `[rays]`, the same as [`distortion_packed`] gives (the backward
/// forms them on the way, so a training step needs no separate forward pass).
///
/// Errors: those of [`distortion_packed`]; `grad_loss` of another length than the rays or not
/// finite; `grad_sigmas` of another length than the samples.
pub fn distortion_packed_backward_into(
    input: &PackedInput,
    grad_loss: &[f32],
    grad_sigmas: &mut [f32],
) -> Result<Vec<f32>, Error> {
    let rays = checked(input)?;
    check_len("grad_loss", grad_loss.len(), rays, "[rays]")?;
    check_values("grad_loss", grad_loss, finite, FINITE)?;
    check_len(
        "grad_sigmas",
        grad_sigmas.len(),
        input.total(),
        "[ray_offsets[rays]]",
    )?;
    let mut loss = vec![0.0f32; rays];
    ray_blocks_mut(input, rays, TASK, grad_sigmas, 1)
        .into_par_iter()
        .zip(loss.par_chunks_mut(TASK))
        .for_each_init(Vec::new, |w, ((block, out), losses)| {
            let base = input.span(block.start).0;
            for (r, l) in block.zip(losses) {
                let (a, b) = input.span(r);
                let g = (grad_loss[r] as f64, &mut out[a - base..b - base]);
                *l = ray_pass(input, r, Some(g), w) as f32;
            }
        });
    Ok(loss)
}

/// Checks `input` for the distortion loss (it needs `t`, non-decreasing along each ray);
/// returns the number of rays.
fn checked(input: &PackedInput) -> Result<usize, Error> {
    let rays = input.rays()?;
    let t = input.t.ok_or(Error::DistortionWithoutT)?;
    check_values("sigmas", input.sigmas, non_neg, NON_NEG)?;
    check_values("deltas", input.deltas, non_neg, NON_NEG)?;
    check_values("t", t, finite, FINITE)?;
    for r in 0..rays {
        let (a, b) = input.span(r);
        if let Some(i) = t[a..b].windows(2).position(|p| p[1] < p[0]) {
            return Err(Error::Value {
                name: "t",
                index: a + i + 1,
                value: t[a + i + 1],
                requirement: "non-decreasing along its ray",
            });
        }
    }
    Ok(rays)
}

/// Ray `r`'s loss, in `f64`; with `grad = Some((g, out))`, also adds `g dL/dsigma` of its
/// samples to `out`. `scratch` holds, per sample, the weights `w`, the transmittance behind
/// each sample `T_{i+1}` and the spreads `sum_j w_j |t_k - t_j|` (prefix sums from the front,
/// suffix sums from the back).
fn ray_pass(
    input: &PackedInput,
    r: usize,
    grad: Option<(f64, &mut [f32])>,
    scratch: &mut Vec<f64>,
) -> f64 {
    let (a, b) = input.span(r);
    let (sigmas, deltas) = (&input.sigmas[a..b], &input.deltas[a..b]);
    let t = &input.t.expect("checked")[a..b];
    let n = sigmas.len();
    scratch.clear();
    scratch.resize(3 * n, 0.0);
    let (w, rest) = scratch.split_at_mut(n);
    let (trans_after, u) = rest.split_at_mut(n);
    let mut depth = 0.0f64;
    for i in 0..n {
        let tau = sigmas[i] as f64 * deltas[i] as f64;
        // w_i = T_i (1 - e^-tau_i), with -expm1 for small tau; T_{i+1} = exp(-S_{i+1}).
        w[i] = (-depth).exp() * -(-tau).exp_m1();
        depth += tau;
        trans_after[i] = (-depth).exp();
    }
    let (total_w, total_p) = w.iter().zip(t).fold((0.0, 0.0), |(a, b), (&wi, &ti)| {
        (a + wi, b + wi * ti as f64)
    });
    let (mut wb, mut pb) = (0.0f64, 0.0f64);
    for k in 0..n {
        let tk = t[k] as f64;
        let (wa, pa) = (total_w - wb - w[k], total_p - pb - w[k] * tk);
        u[k] = (tk * wb - pb) + (pa - tk * wa);
        wb += w[k];
        pb += w[k] * tk;
    }
    let loss = (0..n)
        .map(|k| w[k] * u[k] + w[k] * w[k] * deltas[k] as f64 / 3.0)
        .sum();
    if let Some((g, out)) = grad {
        let mut behind = 0.0f64; // sum_{i>k} w_i u_i, with u_i = dL/dw_i
        for k in (0..n).rev() {
            let uk = 2.0 * u[k] + 2.0 / 3.0 * w[k] * deltas[k] as f64;
            let d = deltas[k] as f64 * (trans_after[k] * uk - behind);
            out[k] += (g * d) as f32;
            behind += w[k] * uk;
        }
    }
    loss
}
