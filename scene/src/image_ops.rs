//! Pixel operations of the loaders: decoding, alpha compositing and area downscaling.

use std::path::Path;

use crate::background::Background;
use crate::error::Result;

/// Composites straight-alpha RGBA on `bg`: `c = a rgb + (1 - a) bg`.
/// `rgba: [n, 4]` in `[0, 1]` -> `[n, 3]`.
pub(crate) fn composite(rgba: &[f32], bg: Background) -> Vec<f32> {
    let bg = bg.rgb();
    let mut out = Vec::with_capacity(rgba.len() / 4 * 3);
    for p in rgba.chunks_exact(4) {
        let a = p[3];
        for c in 0..3 {
            out.push(a * p[c] + (1.0 - a) * bg[c]);
        }
    }
    out
}

/// Area downscale by an integer `factor`: each output pixel is the mean of a
/// `factor x factor` block. `rgb: [h, w, 3]` with `h`, `w` divisible by `factor` ->
/// `[h / factor, w / factor, 3]`.
pub(crate) fn downscale_area(rgb: &[f32], w: usize, h: usize, factor: usize) -> Vec<f32> {
    if factor == 1 {
        return rgb.to_vec();
    }
    let (ow, oh) = (w / factor, h / factor);
    let mut out = vec![0.0f32; ow * oh * 3];
    let inv = 1.0 / (factor * factor) as f32;
    for oy in 0..oh {
        for ox in 0..ow {
            let mut acc = [0.0f32; 3];
            for y in oy * factor..(oy + 1) * factor {
                let row = &rgb[(y * w + ox * factor) * 3..(y * w + (ox + 1) * factor) * 3];
                for p in row.chunks_exact(3) {
                    acc[0] += p[0];
                    acc[1] += p[1];
                    acc[2] += p[2];
                }
            }
            let o = (oy * ow + ox) * 3;
            for c in 0..3 {
                out[o + c] = acc[c] * inv;
            }
        }
    }
    out
}

/// Decodes an image file as straight-alpha RGBA in `[0, 1]` (any of the `image` crate's
/// formats and bit depths; RGB gets alpha 1).
/// The size is checked from the header first ([`crate::decode_image`]).
#[allow(dead_code)]
pub(crate) fn decode_rgba(path: &Path) -> Result<image::Rgba32FImage> {
    Ok(crate::decode::decode_image(path)?.rgba)
}

/// Composites a decoded image on `bg` and downscales it by `factor` (its size divisible by
/// it): `[h / f, w / f, 3]`.
pub(crate) fn rgb_on(img: &image::Rgba32FImage, bg: Background, factor: u32) -> Vec<f32> {
    let (w, h) = img.dimensions();
    let rgb = composite(img.as_raw(), bg);
    downscale_area(&rgb, w as usize, h as usize, factor as usize)
}

/// A decoded image as a split holds it: RGB composited on `bg` and downscaled by `factor`
/// ([`rgb_on`]), and, when the file has alpha (`has_alpha`), the transparency `1 - alpha` of
/// each output pixel as [`transparency_between`] gives it from the composites on black and on
/// white (the one on `bg` reused when `bg` is black or white), whatever `bg` is.
pub(crate) fn rgb_and_transparency(
    img: &image::Rgba32FImage,
    has_alpha: bool,
    bg: Background,
    factor: u32,
) -> (Vec<f32>, Option<Vec<f32>>) {
    let rgb = rgb_on(img, bg, factor);
    if !has_alpha {
        return (rgb, None);
    }
    let on = |c: [f32; 3]| -> std::borrow::Cow<'_, [f32]> {
        if bg.rgb() == c {
            std::borrow::Cow::Borrowed(&rgb[..])
        } else {
            std::borrow::Cow::Owned(rgb_on(img, Background::from_rgb(c), factor))
        }
    };
    let t = transparency_between(&on([0.0; 3]), &on([1.0; 3]));
    (rgb, Some(t))
}

/// The transparency `1 - a` of each pixel from its composites on black and on white, `[n, 3]`
/// each: `((w_r - b_r) + (w_g - b_g) + (w_b - b_b)) / 3`, clamped to `[0, 1]` (see
/// [`crate::split_transparency`]).
pub(crate) fn transparency_between(on_black: &[f32], on_white: &[f32]) -> Vec<f32> {
    on_black
        .chunks_exact(3)
        .zip(on_white.chunks_exact(3))
        .map(|(b, w)| {
            let t = ((w[0] - b[0]) + (w[1] - b[1]) + (w[2] - b[2])) / 3.0;
            t.clamp(0.0, 1.0)
        })
        .collect()
}

/// The transparency of a split from its frames' (`[h, w]` each, `None` for a frame without
/// alpha, whose pixels are opaque): `None` when no frame has alpha.
pub(crate) fn split_transparency_of(
    frames: Vec<Option<Vec<f32>>>,
    pixels: usize,
) -> Option<Vec<f32>> {
    if frames.iter().all(Option::is_none) {
        return None;
    }
    let mut out = Vec::with_capacity(frames.len() * pixels);
    for t in frames {
        match t {
            Some(t) => out.extend_from_slice(&t),
            None => out.resize(out.len() + pixels, 0.0),
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composite_mixes_with_background() {
        // a = 0.25: black gives 0.25 * 0.8 = 0.2; white gives 0.2 + 0.75 = 0.95.
        let px = [0.8, 0.8, 0.8, 0.25];
        assert!((composite(&px, Background::Black)[0] - 0.2).abs() < 1e-6);
        assert!((composite(&px, Background::White)[0] - 0.95).abs() < 1e-6);
    }

    #[test]
    fn downscale_averages_blocks() {
        // 2x2 image, one channel varying: red = [0, 1; 2, 3] -> mean 1.5.
        let rgb = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 3.0, 0.0, 1.0];
        let out = downscale_area(&rgb, 2, 2, 2);
        assert_eq!(out, vec![1.5, 0.0, 0.25]);
    }
}
