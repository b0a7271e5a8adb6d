//! Structural similarity (SSIM) of Wang, Bovik, Sheikh and Simoncelli, "Image quality
//! assessment: from error visibility to structural similarity", IEEE TIP 13(4), 2004.
//!
//! The convention followed is spelled out on [`ssim`].

use crate::error::{all_finite, Error, Result};

/// Side of the square SSIM window in pixels.
pub const SSIM_WINDOW: usize = 11;
/// Standard deviation of the Gaussian window in pixels.
pub const SSIM_SIGMA: f64 = 1.5;
/// `K1`: `C1 = (K1 L)^2` stabilises the luminance term.
pub const SSIM_K1: f64 = 0.01;
/// `K2`: `C2 = (K2 L)^2` stabilises the contrast-structure term.
pub const SSIM_K2: f64 = 0.03;

const HALF: usize = SSIM_WINDOW / 2;
const C1: f64 = (SSIM_K1 * 1.0) * (SSIM_K1 * 1.0);
const C2: f64 = (SSIM_K2 * 1.0) * (SSIM_K2 * 1.0);

/// The 11 normalised 1-D Gaussian weights; the 2-D window is their outer product.
///
/// ```
/// let g = metrics::ssim_gaussian_window();
/// assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-12);
/// assert!((g[5] - 0.266012).abs() < 1e-6); // 1 / (1 + 2 (e^-1/4.5 + e^-4/4.5 + ... + e^-25/4.5))
/// ```
pub fn ssim_gaussian_window() -> [f64; SSIM_WINDOW] {
    let mut g = [0.0; SSIM_WINDOW];
    for (i, w) in g.iter_mut().enumerate() {
        let d = (i as f64 - HALF as f64) / SSIM_SIGMA;
        *w = (-0.5 * d * d).exp();
    }
    let sum: f64 = g.iter().sum();
    g.iter_mut().for_each(|w| *w /= sum);
    g
}

/// Check sizes and values shared by [`ssim`] and [`ssim_map`].
fn validate(
    pred: &[f32],
    target: &[f32],
    width: usize,
    height: usize,
    channels: usize,
) -> Result<()> {
    if channels == 0 {
        return Err(Error::NoChannels { channels });
    }
    let expected = width.saturating_mul(height).saturating_mul(channels);
    for (what, v) in [("pred", pred), ("target", target)] {
        if v.len() != expected {
            return Err(Error::ShapeMismatch {
                what,
                len: v.len(),
                width,
                height,
                channels,
                expected,
            });
        }
    }
    if width < SSIM_WINDOW || height < SSIM_WINDOW {
        return Err(Error::TooSmall {
            width,
            height,
            window: SSIM_WINDOW,
        });
    }
    all_finite("pred", pred)?;
    all_finite("target", target)?;
    Ok(())
}

/// Mean SSIM of two images, `pred`, `target`: `[height, width, channels]` row-major, values in
/// `[0, 1]` (data range 1). Symmetric in its arguments; 1 for identical images; in `[-1, 1]`.
///
/// The convention is that of mip-NeRF's `compute_ssim` (JAX), which also gives the same number
/// as scikit-image's `structural_similarity(pred, target, gaussian_weights=True, sigma=1.5,
/// use_sample_covariance=False, data_range=1, channel_axis=-1)` up to rounding:
///
/// - window: 11 x 11 separable Gaussian, `g[i] = exp(-(i - 5)^2 / (2 * 1.5^2))` for
///   `i = 0..11`, normalised to sum 1 (scikit-image's `truncate=3.5` gives the same 11 taps);
/// - local statistics per window and channel: `mu_x = sum w x`, `sigma_x^2 = sum w x^2 - mu_x^2`,
///   `sigma_xy = sum w x y - mu_x mu_y` (population, not sample, covariance);
/// - `SSIM = (2 mu_x mu_y + C1)(2 sigma_xy + C2) / ((mu_x^2 + mu_y^2 + C1)(sigma_x^2 + sigma_y^2 + C2))`
///   with `C1 = (0.01 L)^2`, `C2 = (0.03 L)^2`, data range `L = 1`;
/// - only 'valid' windows (wholly inside the image): the map is `[h - 10, w - 10, c]`, no
///   padding (scikit-image pads by reflection but then crops the 5-pixel border, which leaves
///   exactly these windows);
/// - the result is the mean of the map, i.e. the mean over channels of each channel's mean;
/// - as in mip-NeRF, rounding is kept from producing impossible statistics: variances are
///   clamped to `>= 0` and `|sigma_xy|` to `<= sigma_x sigma_y`.
///
/// No colour conversion (SSIM on RGB directly, not on luma) and no automatic downsampling
/// (unlike the 2009 `ssim.m`, which downsamples images larger than 256 pixels).
/// Everything is computed in f64.
///
/// Errors: a length that is not `height * width * channels`, zero channels, an image smaller
/// than 11 x 11, a NaN or infinite value.
///
/// ```
/// // Two constant 11 x 11 grey images, 0.5 and 0.25: the variances and the covariance are 0,
/// // so the contrast-structure term is C2 / C2 = 1 and SSIM is the luminance term
/// // (2 * 0.5 * 0.25 + 1e-4) / (0.25 + 0.0625 + 1e-4) = 0.2501 / 0.3126 = 0.800064...
/// let s = metrics::ssim(&[0.5; 121], &[0.25; 121], 11, 11, 1).unwrap();
/// assert!((s - 0.2501 / 0.3126).abs() < 1e-12);
/// ```
pub fn ssim(
    pred: &[f32],
    target: &[f32],
    width: usize,
    height: usize,
    channels: usize,
) -> Result<f64> {
    let map = ssim_map(pred, target, width, height, channels)?;
    Ok(map.iter().sum::<f64>() / map.len() as f64)
}

/// The SSIM map: one value per valid window and channel, `[height - 10, width - 10, channels]`
/// row-major; entry `(r, c, k)` is the SSIM of the window whose top-left pixel is `(r, c)`
/// (centre `(r + 5, c + 5)`) in channel `k`. [`ssim`] is its mean. Errors as [`ssim`].
pub fn ssim_map(
    pred: &[f32],
    target: &[f32],
    width: usize,
    height: usize,
    channels: usize,
) -> Result<Vec<f64>> {
    validate(pred, target, width, height, channels)?;
    Ok(ssim_map_unchecked(pred, target, width, height, channels))
}

/// Number of filtered quantities: x, y, x^2, y^2, x y.
const Q: usize = 5;

/// The separable valid filter over all channels at once, then the SSIM formula.
fn ssim_map_unchecked(
    pred: &[f32],
    target: &[f32],
    width: usize,
    height: usize,
    channels: usize,
) -> Vec<f64> {
    let g = ssim_gaussian_window();
    let ow = width - (SSIM_WINDOW - 1);
    let oh = height - (SSIM_WINDOW - 1);
    let c = channels;
    // Horizontal pass: h[(row, col, k), q] for row in 0..height, col in 0..ow.
    let row_len = ow * c * Q;
    let mut horiz = vec![0.0f64; height * row_len];
    // The five quantities of one input row, [width, c, Q].
    let mut quantities = vec![0.0f64; width * c * Q];
    for r in 0..height {
        let base = r * width * c;
        for i in 0..width * c {
            let x = pred[base + i] as f64;
            let y = target[base + i] as f64;
            let q = &mut quantities[i * Q..(i + 1) * Q];
            q[0] = x;
            q[1] = y;
            q[2] = x * x;
            q[3] = y * y;
            q[4] = x * y;
        }
        let out = &mut horiz[r * row_len..(r + 1) * row_len];
        for (j, &w) in g.iter().enumerate() {
            // Output (col, k, q) reads input (col + j, k, q): a contiguous shifted slice.
            let src = &quantities[j * c * Q..j * c * Q + row_len];
            for (o, &s) in out.iter_mut().zip(src) {
                *o += w * s;
            }
        }
    }
    // Vertical pass, then the formula: rows r..r + 11 of `horiz` make output row r.
    let mut map = Vec::with_capacity(oh * ow * c);
    let mut acc = vec![0.0f64; row_len];
    for r in 0..oh {
        acc.iter_mut().for_each(|a| *a = 0.0);
        for (i, &w) in g.iter().enumerate() {
            let src = &horiz[(r + i) * row_len..(r + i + 1) * row_len];
            for (a, &s) in acc.iter_mut().zip(src) {
                *a += w * s;
            }
        }
        for q in acc.chunks_exact(Q) {
            map.push(ssim_from_moments(q[0], q[1], q[2], q[3], q[4]));
        }
    }
    map
}

/// SSIM of one window from its weighted moments `E[x]`, `E[y]`, `E[x^2]`, `E[y^2]`, `E[x y]`,
/// with mip-NeRF's clamping of the (co)variances.
#[inline]
pub(crate) fn ssim_from_moments(mx: f64, my: f64, mxx: f64, myy: f64, mxy: f64) -> f64 {
    let sxx = (mxx - mx * mx).max(0.0);
    let syy = (myy - my * my).max(0.0);
    let sxy_raw = mxy - mx * my;
    let sxy = sxy_raw.signum() * (sxx * syy).sqrt().min(sxy_raw.abs());
    let num = (2.0 * mx * my + C1) * (2.0 * sxy + C2);
    let den = (mx * mx + my * my + C1) * (sxx + syy + C2);
    num / den
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_symmetric_and_peaks_in_the_middle() {
        let g = ssim_gaussian_window();
        for i in 0..SSIM_WINDOW {
            assert_eq!(g[i], g[SSIM_WINDOW - 1 - i]);
        }
        assert!(g.iter().all(|&w| w <= g[HALF]));
    }

    #[test]
    fn constants_are_those_of_data_range_one() {
        assert!((C1 - 1e-4).abs() < 1e-18);
        assert!((C2 - 9e-4).abs() < 1e-18);
    }

    #[test]
    fn bad_shapes_are_refused() {
        let a = vec![0.5f32; 11 * 11 * 3];
        assert!(matches!(
            ssim(&a, &a, 11, 11, 1),
            Err(Error::ShapeMismatch {
                expected: 121,
                len: 363,
                ..
            })
        ));
        assert!(matches!(
            ssim(&a[..120], &a[..120], 12, 10, 1),
            Err(Error::TooSmall {
                width: 12,
                height: 10,
                window: 11
            })
        ));
        assert!(matches!(
            ssim(&[], &[], 11, 11, 0),
            Err(Error::NoChannels { .. })
        ));
        let mut b = a.clone();
        b[7] = f32::NAN;
        assert!(matches!(
            ssim(&a, &b, 11, 11, 3),
            Err(Error::NonFinite {
                what: "target",
                index: 7,
                ..
            })
        ));
        assert!(matches!(
            ssim(&a, &a[..300], 11, 11, 3),
            Err(Error::ShapeMismatch { what: "target", .. })
        ));
    }
}
