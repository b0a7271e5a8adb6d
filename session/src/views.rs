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

/// Normalised depth where opacity >= 0.5, infinity elsewhere.
pub fn masked_depth(image: &RenderedImage) -> Vec<f32> {
    image
        .rays
        .normalized_depth()
        .iter()
        .zip(&image.rays.opacity)
        .map(|(&d, &a)| if a >= 0.5 { d } else { f32::INFINITY })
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
}
