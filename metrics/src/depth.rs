//! Depth error against an exact depth map, on the pixels a mask selects.

use crate::error::{same_len, Error, Result};

/// Mean absolute depth error over the selected pixels:
/// `MAE = sum_i mask_i |pred_i - exact_i| / sum_i mask_i`, accumulated in f64.
/// `pred`, `exact`, `mask`: `[n]` (e.g. `[h, w]` flattened), the same length.
///
/// Only selected pixels are read for finiteness: an exact depth map may hold `inf` where a ray
/// misses the scene, and such pixels are simply left out of the mask.
///
/// Errors: different lengths, a mask that selects no pixel, a NaN or infinite value on a
/// selected pixel.
///
/// ```
/// // selected errors |2.5 - 2| = 0.5 and |4 - 5| = 1: MAE = 1.5 / 2 = 0.75
/// let mae = metrics::depth_mae(&[2.5, 9.0, 4.0], &[2.0, f32::INFINITY, 5.0], &[true, false, true]).unwrap();
/// assert!((mae - 0.75).abs() < 1e-12);
/// ```
pub fn depth_mae(pred: &[f32], exact: &[f32], mask: &[bool]) -> Result<f64> {
    same_len("pred", pred.len(), "exact", exact.len())?;
    same_len("pred", pred.len(), "mask", mask.len())?;
    let mut sum = 0.0f64;
    let mut count = 0usize;
    for (i, ((&p, &e), &m)) in pred.iter().zip(exact).zip(mask).enumerate() {
        if !m {
            continue;
        }
        for (what, value) in [("pred", p), ("exact", e)] {
            if !value.is_finite() {
                return Err(Error::NonFinite {
                    what,
                    index: i,
                    value,
                });
            }
        }
        sum += (p as f64 - e as f64).abs();
        count += 1;
    }
    if count == 0 {
        return Err(Error::Empty {
            what: "mask selection",
        });
    }
    Ok(sum / count as f64)
}

/// The mask `opacity_i > threshold` (e.g. 0.9: pixels the rendering is confident about).
/// `opacity`: `[n]`. Errors: a non-finite threshold or opacity.
///
/// ```
/// assert_eq!(metrics::opacity_mask(&[0.95, 0.5, 0.91], 0.9).unwrap(), vec![true, false, true]);
/// ```
pub fn opacity_mask(opacity: &[f32], threshold: f32) -> Result<Vec<bool>> {
    if !threshold.is_finite() {
        return Err(Error::InvalidThreshold { value: threshold });
    }
    crate::error::all_finite("opacity", opacity)?;
    Ok(opacity.iter().map(|&a| a > threshold).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_selection_is_an_error() {
        assert!(matches!(
            depth_mae(&[1.0], &[1.0], &[false]),
            Err(Error::Empty { .. })
        ));
        assert!(matches!(depth_mae(&[], &[], &[]), Err(Error::Empty { .. })));
    }

    #[test]
    fn non_finite_selected_pixel_is_an_error() {
        assert!(matches!(
            depth_mae(&[1.0, 2.0], &[1.0, f32::NAN], &[true, true]),
            Err(Error::NonFinite {
                what: "exact",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            depth_mae(&[1.0], &[1.0], &[true, true]),
            Err(Error::LengthMismatch { right: "mask", .. })
        ));
        assert!(opacity_mask(&[0.5], f32::NAN).is_err());
        assert!(opacity_mask(&[f32::NAN], 0.5).is_err());
    }
}
