//! A sparsity loss on densities at points anywhere in the scene: the mean opacity that one
//! step of length `delta` would give each, and its analytic gradient.
//!
//! For `n` points of density `sigma_i`,
//!
//! ```text
//! L = 1/n sum_i alpha_i,    alpha_i = 1 - exp(-sigma_i delta),
//! dL/dsigma_i = delta exp(-sigma_i delta) / n
//! ```
//!
//! Why this form: a faint haze (`sigma delta` small) costs in proportion to its density, so
//! the pull towards empty space does not fade as the haze thins, the way a loss quadratic in
//! the compositing weights (the distortion loss) does; and an opaque point costs at most 1,
//! with a gradient that vanishes as it saturates, so a surface the images need is hardly
//! pulled at. Where the points come from is the caller's choice: drawn uniformly over the
//! scene's box, they reach the cells an occupancy grid has culled, which no ray trains. Every
//! sum is in `f64`, in order, so the loss does not depend on the thread count.

use crate::validate::{check_len, check_values, finite, non_neg, FINITE, NON_NEG};
use crate::Error;

/// The mean opacity `1/n sum_i (1 - exp(-sigma_i delta))` of densities `sigmas` over one
/// step of length `delta` (0 for no points).
///
/// Errors: a sigma or `delta` that is negative or not finite, as [`Error::Value`].
///
/// ```
/// use volume::opacity_sparsity;
/// // alpha = 1 - e^-1 and 1 - e^0 = 0: the mean is (1 - e^-1) / 2
/// let l = opacity_sparsity(&[2.0, 0.0], 0.5)?;
/// assert!((l - (1.0 - (-1.0f64).exp()) / 2.0).abs() < 1e-7);
/// # Ok::<(), volume::Error>(())
/// ```
pub fn opacity_sparsity(sigmas: &[f32], delta: f32) -> Result<f64, Error> {
    checked(sigmas, delta)?;
    Ok(mean_alpha(sigmas, delta, None))
}

/// The gradient of `weight * L` ([`opacity_sparsity`]'s `L`) with respect to the densities,
/// **added** to `grad_sigmas` `[n]`: `weight delta exp(-sigma_i delta) / n`. Returns `L`.
///
/// Errors: those of [`opacity_sparsity`]; a `weight` that is not finite; `grad_sigmas` of
/// another length than `sigmas`.
pub fn opacity_sparsity_backward_into(
    sigmas: &[f32],
    delta: f32,
    weight: f32,
    grad_sigmas: &mut [f32],
) -> Result<f64, Error> {
    checked(sigmas, delta)?;
    check_values("weight", &[weight], finite, FINITE)?;
    check_len("grad_sigmas", grad_sigmas.len(), sigmas.len(), "[n]")?;
    Ok(mean_alpha(sigmas, delta, Some((weight, grad_sigmas))))
}

fn checked(sigmas: &[f32], delta: f32) -> Result<(), Error> {
    check_values("sigmas", sigmas, non_neg, NON_NEG)?;
    check_values("delta", &[delta], non_neg, NON_NEG)
}

/// The mean opacity, and (given `weight` and a gradient to add to) its scaled gradient.
fn mean_alpha(sigmas: &[f32], delta: f32, grad: Option<(f32, &mut [f32])>) -> f64 {
    if sigmas.is_empty() {
        return 0.0;
    }
    let n = sigmas.len() as f64;
    let delta = delta as f64;
    let mut sum = 0.0f64;
    match grad {
        Some((weight, out)) => {
            let scale = weight as f64 * delta / n;
            for (&s, g) in sigmas.iter().zip(out) {
                let tau = s as f64 * delta;
                // 1 - e^-tau without cancellation for a faint haze
                sum -= (-tau).exp_m1();
                *g += (scale * (-tau).exp()) as f32;
            }
        }
        None => {
            for &s in sigmas {
                sum -= (-(s as f64 * delta)).exp_m1();
            }
        }
    }
    sum / n
}
