//! Mean squared error and peak signal-to-noise ratio for images in `[0, 1]`.

use crate::error::{all_finite, same_len, Error, Result};

/// Mean squared error `MSE = (1/n) sum_i (pred_i - target_i)^2`, computed and accumulated in
/// f64. `pred`, `target`: `[n]` (any layout, e.g. `[h, w, 3]` flattened), the same length.
///
/// Errors: different lengths, empty input, a NaN or infinite value.
///
/// ```
/// // differences 0.1, -0.3: MSE = (0.01 + 0.09) / 2 = 0.05
/// let mse = metrics::mse(&[0.5, 0.2], &[0.4, 0.5]).unwrap();
/// assert!((mse - 0.05).abs() < 1e-7);
/// ```
pub fn mse(pred: &[f32], target: &[f32]) -> Result<f64> {
    same_len("pred", pred.len(), "target", target.len())?;
    if pred.is_empty() {
        return Err(Error::Empty { what: "pred" });
    }
    all_finite("pred", pred)?;
    all_finite("target", target)?;
    let sum: f64 = pred
        .iter()
        .zip(target)
        .map(|(&p, &t)| {
            let d = p as f64 - t as f64;
            d * d
        })
        .sum();
    Ok(sum / pred.len() as f64)
}

/// PSNR in dB for a data range of 1: `PSNR = 10 log10(1 / MSE) = -10 log10(MSE)`.
///
/// Identical images (MSE = 0) give `f64::INFINITY`, not an error: a perfect reconstruction is
/// a valid result, and callers that average PSNRs should expect it (a mean over views that
/// includes one is infinite too). Values are not clamped to `[0, 1]`: the caller renders and
/// loads images in that range; values outside it are used as they are.
///
/// Errors: as [`mse`].
///
/// ```
/// // every value off by 0.1: MSE = 0.01, PSNR = -10 log10(0.01) = 20 dB
/// let p = metrics::psnr(&[0.6; 12], &[0.5; 12]).unwrap();
/// assert!((p - 20.0).abs() < 1e-4);
/// assert_eq!(metrics::psnr(&[0.3; 4], &[0.3; 4]).unwrap(), f64::INFINITY);
/// ```
pub fn psnr(pred: &[f32], target: &[f32]) -> Result<f64> {
    psnr_from_mse(mse(pred, target)?)
}

/// PSNR in dB of a known mean squared error (data range 1): `-10 log10(mse)`, `+inf` for 0.
///
/// Use it for the train PSNR of a batch loss (the 2D field's and the NeRFs'). Errors: a
/// negative, NaN or infinite `mse`.
///
/// ```
/// assert!((metrics::psnr_from_mse(1e-3).unwrap() - 30.0).abs() < 1e-9);
/// assert!((metrics::psnr_from_mse(0.01).unwrap() - 20.0).abs() < 1e-12);
/// assert!(metrics::psnr_from_mse(-1.0).is_err());
/// ```
pub fn psnr_from_mse(mse: f64) -> Result<f64> {
    if !(mse.is_finite() && mse >= 0.0) {
        return Err(Error::InvalidMse { value: mse });
    }
    Ok(-10.0 * mse.log10())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psnr_of_zero_mse_is_infinite() {
        assert_eq!(psnr_from_mse(0.0).unwrap(), f64::INFINITY);
    }

    #[test]
    fn mse_refuses_bad_input() {
        assert!(matches!(
            mse(&[0.0; 3], &[0.0; 2]),
            Err(Error::LengthMismatch {
                left_len: 3,
                right_len: 2,
                ..
            })
        ));
        assert!(matches!(mse(&[], &[]), Err(Error::Empty { .. })));
        assert!(matches!(
            mse(&[0.0, f32::NAN], &[0.0, 0.0]),
            Err(Error::NonFinite {
                what: "pred",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            mse(&[0.0, 0.0], &[f32::INFINITY, 0.0]),
            Err(Error::NonFinite {
                what: "target",
                index: 0,
                ..
            })
        ));
        assert!(psnr_from_mse(f64::NAN).is_err());
        assert!(psnr_from_mse(f64::INFINITY).is_err());
    }
}
