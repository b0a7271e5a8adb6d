//! PNG images from f32 arrays, grey (depth) maps, and side-by-side strips with captions.

use std::io::Cursor;
use std::path::Path;

use image::{GrayImage, ImageFormat, Rgb, RgbImage};

use crate::atomic::write_atomic;
use crate::error::{Error, Result};
use crate::font;

fn check_dims(len: usize, width: usize, height: usize, channels: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::input(format!(
            "image size must be at least 1x1, got {width}x{height}"
        )));
    }
    if width > u32::MAX as usize || height > u32::MAX as usize {
        return Err(Error::input(format!(
            "image size {width}x{height} is too large"
        )));
    }
    let expected = width * height * channels;
    if len != expected {
        return Err(Error::input(format!(
            "expected {height}x{width}x{channels} = {expected} values, got {len}"
        )));
    }
    Ok(())
}

/// `[0, 1]` -> `0..=255` with rounding and clamping (callers have checked finiteness).
#[inline]
fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Convert an f32 RGB image, `rgb: [height, width, 3]` row-major with values in `[0, 1]`, to
/// 8 bits: `round(clamp(v, 0, 1) * 255)`.
///
/// Values outside `[0, 1]` are clamped; a NaN or infinite value is refused with an error
/// naming the pixel, because it means something upstream went wrong.
///
/// ```
/// let img = artifacts::rgb_f32_to_image(&[0.0, 0.5, 1.0, 2.0, -1.0, 0.25], 2, 1).unwrap();
/// assert_eq!(img.get_pixel(0, 0).0, [0, 128, 255]);
/// assert_eq!(img.get_pixel(1, 0).0, [255, 0, 64]);
/// ```
pub fn rgb_f32_to_image(rgb: &[f32], width: usize, height: usize) -> Result<RgbImage> {
    check_dims(rgb.len(), width, height, 3)?;
    if let Some(i) = rgb.iter().position(|v| !v.is_finite()) {
        let pixel = i / 3;
        return Err(Error::input(format!(
            "pixel (x {}, y {}) channel {} is {} (not finite)",
            pixel % width,
            pixel / width,
            i % 3,
            rgb[i]
        )));
    }
    let bytes = rgb.iter().map(|&v| to_u8(v)).collect();
    Ok(RgbImage::from_raw(width as u32, height as u32, bytes).expect("size checked"))
}

/// Map a grey map (e.g. depth), `values: [height, width]`, to 8 bits with
/// `round(clamp((v - lo) / (hi - lo), 0, 1) * 255)`: `lo` is black and `hi` is white.
///
/// Use the same `(lo, hi)` for every frame of a video so that brightness means the same depth
/// throughout ([`finite_range`] over all frames gives it). Requires finite `lo < hi`; a NaN
/// or infinite value is refused.
pub fn grey_f32_to_image(
    values: &[f32],
    width: usize,
    height: usize,
    lo: f32,
    hi: f32,
) -> Result<GrayImage> {
    check_dims(values.len(), width, height, 1)?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(Error::input(format!(
            "grey range needs finite lo < hi, got ({lo}, {hi})"
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::input(format!(
            "pixel (x {}, y {}) is {} (not finite)",
            i % width,
            i / width,
            values[i]
        )));
    }
    let scale = 1.0 / (hi - lo);
    let bytes = values.iter().map(|&v| to_u8((v - lo) * scale)).collect();
    Ok(GrayImage::from_raw(width as u32, height as u32, bytes).expect("size checked"))
}

/// The smallest and largest finite values, or `None` when there are none.
///
/// ```
/// assert_eq!(artifacts::finite_range(&[3.0, f32::NAN, -1.0]), Some((-1.0, 3.0)));
/// assert_eq!(artifacts::finite_range(&[f32::INFINITY]), None);
/// ```
pub fn finite_range(values: &[f32]) -> Option<(f32, f32)> {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, &v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

fn encode_png(path: &Path, img: &image::DynamicImage) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .map_err(|e| Error::encode(path, e))?;
    Ok(bytes)
}

/// Write an 8-bit RGB image as PNG, atomically.
pub fn save_png(path: impl AsRef<Path>, img: &RgbImage) -> Result<()> {
    let path = path.as_ref();
    let bytes = encode_png(path, &image::DynamicImage::ImageRgb8(img.clone()))?;
    write_atomic(path, &bytes)
}

/// Write an 8-bit grey image as PNG, atomically.
pub fn save_grey_png(path: impl AsRef<Path>, img: &GrayImage) -> Result<()> {
    let path = path.as_ref();
    let bytes = encode_png(path, &image::DynamicImage::ImageLuma8(img.clone()))?;
    write_atomic(path, &bytes)
}

/// Write an f32 RGB image, `rgb: [height, width, 3]` in `[0, 1]`, as an 8-bit PNG, atomically
/// (see [`rgb_f32_to_image`] for the conversion; NaN/Inf are refused and nothing is written).
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("final.png");
/// artifacts::save_rgb_png(&path, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0], 2, 1).unwrap();
/// let back = image::open(&path).unwrap().to_rgb8();
/// assert_eq!(back.get_pixel(1, 0).0, [0, 255, 0]);
/// ```
pub fn save_rgb_png(
    path: impl AsRef<Path>,
    rgb: &[f32],
    width: usize,
    height: usize,
) -> Result<()> {
    let path = path.as_ref();
    let img = rgb_f32_to_image(rgb, width, height).map_err(|e| e.at(path))?;
    save_png(path, &img)
}

/// Write a grey map, `values: [height, width]`, normalised with `(lo, hi)` (see
/// [`grey_f32_to_image`]) as an 8-bit grey PNG, atomically.
pub fn save_grey_f32_png(
    path: impl AsRef<Path>,
    values: &[f32],
    width: usize,
    height: usize,
    lo: f32,
    hi: f32,
) -> Result<()> {
    let path = path.as_ref();
    let img = grey_f32_to_image(values, width, height, lo, hi).map_err(|e| e.at(path))?;
    save_grey_png(path, &img)
}

/// Gap between tiles and around the strip, in pixels.
const GAP: u32 = 4;
/// Caption font size in pixels per em.
const CAPTION_PX: f32 = 16.0;
const BACKGROUND: [u8; 3] = [255, 255, 255];
const TEXT: [u8; 3] = [0, 0, 0];

/// Lay images side by side, left to right, on a white background with a 4-pixel gap, with an
/// optional caption centred under each (e.g. `"step 100"`, set in the embedded DejaVu Sans;
/// a caption wider than its tile is shrunk to fit).
///
/// `captions` is either empty (no captions; write `&[] as &[&str]`) or has one entry per
/// image (`&str` or `String`). All images must have
/// the same height. Grey images can be stacked after `DynamicImage::from(grey).to_rgb8()`.
///
/// ```
/// let a = image::RgbImage::from_pixel(8, 6, image::Rgb([255, 0, 0]));
/// let b = image::RgbImage::from_pixel(10, 6, image::Rgb([0, 0, 255]));
/// let strip = artifacts::hstack(&[a.clone(), b.clone()], &[] as &[&str]).unwrap();
/// assert_eq!(strip.dimensions(), (4 + 8 + 4 + 10 + 4, 4 + 6 + 4));
/// let captioned = artifacts::hstack(&[a, b], &["step 1", "step 2"]).unwrap();
/// assert!(captioned.height() > strip.height());
/// ```
pub fn hstack<S: AsRef<str>>(images: &[RgbImage], captions: &[S]) -> Result<RgbImage> {
    grid(images, captions, images.len().max(1))
}

/// Lay images out in rows of `columns`, left to right then top to bottom, like [`hstack`]
/// (same gap, background and captions). All images must have the same height; rows are
/// left-aligned, so a short last row leaves background on its right.
pub fn grid<S: AsRef<str>>(
    images: &[RgbImage],
    captions: &[S],
    columns: usize,
) -> Result<RgbImage> {
    if images.is_empty() {
        return Err(Error::input("no images to lay out"));
    }
    if columns == 0 {
        return Err(Error::input("a grid needs at least one column"));
    }
    if !captions.is_empty() && captions.len() != images.len() {
        return Err(Error::input(format!(
            "got {} captions for {} images (give none or one per image)",
            captions.len(),
            images.len()
        )));
    }
    let tile_h = images[0].height();
    if let Some((i, img)) = images
        .iter()
        .enumerate()
        .find(|(_, im)| im.height() != tile_h)
    {
        return Err(Error::input(format!(
            "all images must have the same height: image 0 is {} px high, image {i} is {} px",
            tile_h,
            img.height()
        )));
    }
    let caption_h = if captions.is_empty() {
        0
    } else {
        font::line_height(CAPTION_PX).ceil() as u32 + GAP
    };
    let rows: Vec<&[RgbImage]> = images.chunks(columns).collect();
    let row_width = |row: &[RgbImage]| row.iter().map(|im| im.width() + GAP).sum::<u32>() + GAP;
    let width = rows.iter().map(|r| row_width(r)).max().unwrap_or(GAP);
    let row_h = tile_h + caption_h + GAP;
    let height = GAP + row_h * rows.len() as u32;
    let mut out = RgbImage::from_pixel(width, height, Rgb(BACKGROUND));
    for (r, row) in rows.iter().enumerate() {
        let y = GAP + r as u32 * row_h;
        let mut x = GAP;
        for (c, img) in row.iter().enumerate() {
            image::imageops::replace(&mut out, img, x as i64, y as i64);
            if let Some(text) = captions.get(r * columns + c) {
                let text = text.as_ref();
                let mut px = CAPTION_PX;
                let tw = font::text_width(text, px);
                if tw > img.width() as f32 && tw > 0.0 {
                    px = (px * img.width() as f32 / tw).max(6.0);
                }
                let tw = font::text_width(text, px);
                let tx = x as f32 + (img.width() as f32 - tw) / 2.0;
                let ty = (y + tile_h) as f32 + GAP as f32 / 2.0;
                font::draw_text(&mut out, tx.max(0.0), ty, text, px, TEXT);
            }
            x += img.width() + GAP;
        }
    }
    Ok(out)
}
