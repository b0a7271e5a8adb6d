//! Losses, each returning its value and its gradient together.

use crate::error::{check_len, Error};

/// Mean squared error `L = (1/N) sum_i (pred_i - target_i)^2` over all N values, accumulated
/// in f64, with its gradient `dL/dpred_i = 2 (pred_i - target_i) / N`.
///
/// ```
/// // (1 - 0)^2 and (0 - 0)^2: L = 1/2, grad = [2 * 1 / 2, 0] = [1, 0].
/// let (l, g) = mlp::mse(&[1.0, 0.0], &[0.0, 0.0])?;
/// assert_eq!((l, g), (0.5, vec![1.0, 0.0]));
/// # Ok::<(), mlp::Error>(())
/// ```
pub fn mse(pred: &[f32], target: &[f32]) -> Result<(f64, Vec<f32>), Error> {
    let mut grad = vec![0.0; pred.len()];
    let l = mse_chunk(pred, target, pred.len(), &mut grad)?;
    Ok((l, grad))
}

/// One chunk's part of the MSE of a larger batch of `total` values: returns
/// `(1/total) sum_i (pred_i - target_i)^2` over the chunk and writes
/// `grad_i = 2 (pred_i - target_i) / total`. The parts of all chunks add up to the batch's MSE
/// and gradient (for [`crate::Mlp::accumulate_gradients`]). `total` must be >= 1.
pub fn mse_chunk(
    pred: &[f32],
    target: &[f32],
    total: usize,
    grad: &mut [f32],
) -> Result<f64, Error> {
    check_len("MSE target", target.len(), pred.len())?;
    check_len("MSE grad", grad.len(), pred.len())?;
    if total == 0 {
        return Err(Error::InvalidParameter {
            what: "MSE element count",
            requirement: ">= 1",
            value: 0.0,
        });
    }
    let scale = 2.0 / total as f64;
    let mut sum = 0.0f64;
    for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(target) {
        let d = p as f64 - t as f64;
        sum += d * d;
        *g = (scale * d) as f32;
    }
    Ok(sum / total as f64)
}
