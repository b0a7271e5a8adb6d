//! Renders of validation views beside their ground truth, and depth as pictures.

use anyhow::{Context, Result};
use nerf::RenderedImage;

/// One evaluated view.
pub struct ViewEval {
    /// The render.
    pub image: RenderedImage,
    /// PSNR against the ground truth, dB.
    pub psnr: f64,
}

/// Renders view `i` of `split` with `model` and compares it with its image.
pub fn eval_view(model: &nerf::Model, split: &scene::Split, i: usize) -> Result<ViewEval> {
    let rays = split.image_rays(i)?;
    let image = model
        .render_image_rays(split.width(), split.height(), &rays)
        .with_context(|| format!("rendering view {i}"))?;
    let psnr = metrics::psnr(&image.rays.rgb, split.image(i))?;
    Ok(ViewEval { image, psnr })
}

/// Ground truth | render | depth (normalised over this image), as one captioned strip.
pub fn comparison(truth: &[f32], view: &ViewEval, caption: &str) -> Result<formats::RgbImage> {
    let (w, h) = (view.image.width as usize, view.image.height as usize);
    let gt = formats::rgb_f32_to_image(truth, w, h)?;
    let render = formats::rgb_f32_to_image(&view.image.rays.rgb, w, h)?;
    let depth = depth_image(&view.image, None)?;
    Ok(pictures::hstack(
        &[gt, render, depth],
        &[
            "ground truth".to_string(),
            format!("{caption}: {:.2} dB", view.psnr),
            "depth".to_string(),
        ],
    )?)
}

/// The depth of a render as an RGB image (near = dark, far = light) over `range`, or over the
/// image's own range of opaque pixels when `None`. Pixels of opacity < 0.5 show as black.
pub fn depth_image(image: &RenderedImage, range: Option<(f32, f32)>) -> Result<formats::RgbImage> {
    let d = masked_depth(image);
    let (lo, hi) = range
        .or_else(|| formats::finite_range(&d))
        .unwrap_or((0.0, 1.0));
    let hi = if hi > lo { hi } else { lo + 1.0 };
    // Opaque pixels map to [40, 255] so that the nearest is still distinguishable from empty.
    let grey: Vec<f32> = d
        .iter()
        .map(|&v| {
            if v.is_finite() {
                (40.0 + 215.0 * ((v - lo) / (hi - lo)).clamp(0.0, 1.0)) / 255.0
            } else {
                0.0
            }
        })
        .collect();
    let rgb: Vec<f32> = grey.iter().flat_map(|&g| [g, g, g]).collect();
    Ok(formats::rgb_f32_to_image(
        &rgb,
        image.width as usize,
        image.height as usize,
    )?)
}

/// The opacity from which a pixel's depth is shown (below it the pixel is mostly background,
/// and its depth, an average over a few faint samples, is noise).
pub const OPACITY_THRESHOLD: f32 = 0.5;

/// Normalised depth where opacity >= [`OPACITY_THRESHOLD`], infinity elsewhere.
pub fn masked_depth(image: &RenderedImage) -> Vec<f32> {
    image
        .rays
        .normalized_depth()
        .iter()
        .zip(&image.rays.opacity)
        .map(|(&d, &a)| {
            if a >= OPACITY_THRESHOLD {
                d
            } else {
                f32::INFINITY
            }
        })
        .collect()
}

/// The depth of a render as 16-bit values over `range` (`(near, far)`, world units): 0 where
/// the opacity is below [`OPACITY_THRESHOLD`] (or there is no range), else
/// `1 + round(65534 (d - near) / (far - near))` clamped to `[1, 65535]`, so that
/// `d = near + (far - near) (v - 1) / 65534`.
pub fn depth16(image: &RenderedImage, range: Option<(f32, f32)>) -> Vec<u16> {
    let Some((lo, hi)) = range else {
        return vec![0; image.rays.opacity.len()];
    };
    let span = if hi > lo { hi - lo } else { 1.0 };
    masked_depth(image)
        .iter()
        .map(|&d| {
            if d.is_finite() {
                (1.0 + (65534.0 * (d - lo) / span).round()).clamp(1.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect()
}

/// The world range `(lo, hi)` of the opaque pixels' depth ([`masked_depth`]) over all
/// `images`, for depth pictures normalised over a whole video; `None` when no pixel is opaque.
pub fn depth_range<'a>(images: impl IntoIterator<Item = &'a RenderedImage>) -> Option<(f32, f32)> {
    images
        .into_iter()
        .filter_map(|im| formats::finite_range(&masked_depth(im)))
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(depth: &[f32], opacity: &[f32]) -> nerf::RenderedImage {
        nerf::RenderedImage {
            width: depth.len() as u32,
            height: 1,
            rays: nerf::RenderedRays {
                rgb: vec![0.5; 3 * depth.len()],
                // the renderer's depth is sum w_i t_i, i.e. the normalised depth times opacity
                depth: depth.iter().zip(opacity).map(|(d, a)| d * a).collect(),
                opacity: opacity.to_vec(),
            },
        }
    }

    #[test]
    fn depth_is_normalised_over_the_whole_video_not_per_frame() {
        // Frame a: depths 2 and 3; frame b: depth 4 and an empty pixel. Range over both: [2, 4].
        let a = image(&[2.0, 3.0], &[1.0, 1.0]);
        let b = image(&[4.0, 5.0], &[1.0, 0.2]);
        let range = depth_range([&a, &b]);
        assert_eq!(range, Some((2.0, 4.0)));
        let grey = |im: &nerf::RenderedImage| -> Vec<u8> {
            depth_image(im, range)
                .unwrap()
                .pixels()
                .map(|p| p.0[0])
                .collect()
        };
        // grey = 40 + 215 (d - 2) / (4 - 2): d = 2 -> 40, d = 3 -> 147.5, d = 4 -> 255; empty -> 0.
        let ga = grey(&a);
        assert_eq!(ga[0], 40);
        assert!((ga[1] as f32 - 147.5).abs() <= 1.0, "{ga:?}");
        assert_eq!(grey(&b), [255, 0]);
        // Per frame, a's far pixel would be 255 instead.
        assert_eq!(depth_image(&a, None).unwrap().get_pixel(1, 0).0[0], 255);
        assert_eq!(depth_range([&image(&[1.0], &[0.1])]), None);
    }

    #[test]
    fn depth16_spans_the_range_and_marks_the_background_zero() {
        let a = image(&[2.0, 3.0, 4.0, 5.0, 1.0], &[1.0, 0.6, 1.0, 0.2, 1.0]);
        let v = depth16(&a, Some((2.0, 4.0)));
        // 2 -> 1, 3 -> 1 + 32767, 4 -> 65535; opacity 0.2 -> 0; below the range clamps to 1.
        assert_eq!(v, [1, 32768, 65535, 0, 1]);
        // Decoding gives the depth back within half a step of the range.
        let back = 2.0 + 2.0 * (v[1] as f32 - 1.0) / 65534.0;
        assert!((back - 3.0).abs() <= 1.0 / 65534.0, "{back}");
        assert_eq!(depth16(&a, None), [0; 5]);
    }
}
