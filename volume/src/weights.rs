//! Alphas, transmittance and weights from densities (nerfacc's `render_weight_from_density`).

use rayon::prelude::*;

use crate::kernel::{alpha, weights_ray, Scratch};
use crate::validate::{check_len, check_values, non_neg, rays_of, NON_NEG};
use crate::Error;

/// Rays per parallel task in this module.
const MIN_RAYS: usize = 64;

fn check_density(sigmas: &[f32], deltas: &[f32]) -> Result<(), Error> {
    check_len("deltas", deltas.len(), sigmas.len(), "same as sigmas")?;
    check_values("sigmas", sigmas, non_neg, NON_NEG)?;
    check_values("deltas", deltas, non_neg, NON_NEG)
}

/// Alphas `alpha_i = 1 - exp(-sigma_i delta_i)`, elementwise over any shape (computed as
/// `-expm1(-sigma_i delta_i)`, accurate when `sigma_i delta_i` is tiny).
///
/// `sigmas` and `deltas` must have the same length, be finite and `>= 0`.
///
/// ```
/// let a = volume::alphas(&[0.0, 1.0, 1e30], &[0.5, 0.5, 1e3]).unwrap();
/// assert_eq!(a[0], 0.0);
/// assert!((a[1] - (1.0 - (-0.5f32).exp())).abs() < 1e-7);
/// assert_eq!(a[2], 1.0);
/// ```
pub fn alphas(sigmas: &[f32], deltas: &[f32]) -> Result<Vec<f32>, Error> {
    check_density(sigmas, deltas)?;
    let mut out = vec![0.0; sigmas.len()];
    out.par_iter_mut()
        .zip(sigmas.par_iter().zip(deltas))
        .with_min_len(4096)
        .for_each(|(a, (&s, &d))| *a = alpha(s, d));
    Ok(out)
}

/// Exclusive transmittance `T_i = exp(-sum_{j<i} sigma_j delta_j)`, so `T_0 = 1`;
/// `sigmas`, `deltas` `[rays, samples]` -> `[rays, samples]`.
///
/// Computed from the running optical depth (not as a product of `1 - alpha_j`), which is
/// stable and never NaN: the optical depth saturates where `exp(-S)` is 0 in `f32` anyway.
/// `T` is non-increasing along each ray.
pub fn transmittance(sigmas: &[f32], deltas: &[f32], samples: usize) -> Result<Vec<f32>, Error> {
    Ok(render_weight_from_density(sigmas, deltas, samples)?.trans)
}

/// Weights `w_i = T_i alpha_i`, elementwise; `trans` and `alphas` of the same shape, with
/// values in `[0, 1]`.
pub fn weights(trans: &[f32], alphas: &[f32]) -> Result<Vec<f32>, Error> {
    check_len("alphas", alphas.len(), trans.len(), "same as trans")?;
    let unit = |x: f32| (0.0..=1.0).contains(&x);
    check_values("trans", trans, unit, "in [0, 1]")?;
    check_values("alphas", alphas, unit, "in [0, 1]")?;
    Ok(trans.iter().zip(alphas).map(|(t, a)| t * a).collect())
}

/// Alphas, transmittance and weights of a batch of rays.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderWeights {
    /// `alpha_i = 1 - exp(-sigma_i delta_i)`, `[rays, samples]`.
    pub alphas: Vec<f32>,
    /// Exclusive transmittance `T_i`, `[rays, samples]`.
    pub trans: Vec<f32>,
    /// `w_i = T_i alpha_i`, `[rays, samples]`.
    pub weights: Vec<f32>,
    /// Transmittance behind the last sample, `T_N`, `[rays]`; `sum_i w_i = 1 - T_N`.
    pub final_trans: Vec<f32>,
}

/// [`alphas`], [`transmittance`] and [`weights`] in one pass:
/// `sigmas`, `deltas` `[rays, samples]` -> alphas, trans, weights `[rays, samples]` and the final
/// transmittance `[rays]`.
///
/// ```
/// // sigma [1, 2, 3], delta 0.5: optical depths 0, 0.5, 1.5, so T = [1, e^-0.5, e^-1.5].
/// let w = volume::render_weight_from_density(&[1.0, 2.0, 3.0], &[0.5; 3], 3).unwrap();
/// assert!((w.trans[2] - (-1.5f32).exp()).abs() < 1e-7);
/// assert!((w.final_trans[0] - (-3.0f32).exp()).abs() < 1e-7);
/// ```
pub fn render_weight_from_density(
    sigmas: &[f32],
    deltas: &[f32],
    samples: usize,
) -> Result<RenderWeights, Error> {
    let rays = rays_of("sigmas", sigmas.len(), samples)?;
    check_len("deltas", deltas.len(), sigmas.len(), "[rays, samples]")?;
    let n = rays * samples;
    let (mut alphas, mut trans, mut weights) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut final_trans = vec![0.0; rays];
    let ok = alphas
        .par_chunks_mut(samples)
        .zip(trans.par_chunks_mut(samples))
        .zip(weights.par_chunks_mut(samples))
        .zip(final_trans.par_iter_mut())
        .zip(sigmas.par_chunks(samples).zip(deltas.par_chunks(samples)))
        .with_min_len(MIN_RAYS)
        .map_init(Scratch::new, |ch, ((((a, t), w), end), (s, d))| {
            let (t_end, ok) = weights_ray(s, d, a, t, w, ch);
            *end = t_end;
            ok
        })
        .reduce(|| true, |a, b| a & b);
    if !ok {
        check_density(sigmas, deltas)?;
    }
    Ok(RenderWeights {
        alphas,
        trans,
        weights,
        final_trans,
    })
}
