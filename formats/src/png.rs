//! PNG images from f32 arrays and grey (depth) maps.

use std::io::Cursor;
use std::path::Path;

use image::{GrayImage, ImageFormat, RgbImage};

use crate::atomic::write_atomic;
use crate::error::{Error, Result};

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
/// let img = formats::rgb_f32_to_image(&[0.0, 0.5, 1.0, 2.0, -1.0, 0.25], 2, 1).unwrap();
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
/// assert_eq!(formats::finite_range(&[3.0, f32::NAN, -1.0]), Some((-1.0, 3.0)));
/// assert_eq!(formats::finite_range(&[f32::INFINITY]), None);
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

/// Write 16-bit grey values, `values: [height, width]`, as a 16-bit grey PNG, atomically (raw
/// data such as depth, whose scale the caller records beside it).
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("depth16.png");
/// formats::save_grey16_png(&path, vec![0, 1, 65535], 3, 1).unwrap();
/// let back = image::open(&path).unwrap().to_luma16();
/// assert_eq!(back.into_raw(), [0, 1, 65535]);
/// ```
pub fn save_grey16_png(
    path: impl AsRef<Path>,
    values: Vec<u16>,
    width: usize,
    height: usize,
) -> Result<()> {
    let path = path.as_ref();
    check_dims(values.len(), width, height, 1).map_err(|e| e.at(path))?;
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(
        width as u32,
        height as u32,
        values,
    )
    .expect("size checked");
    let bytes = encode_png(path, &image::DynamicImage::ImageLuma16(img))?;
    write_atomic(path, &bytes)
}

/// Write an f32 RGB image, `rgb: [height, width, 3]` in `[0, 1]`, as an 8-bit PNG, atomically
/// (see [`rgb_f32_to_image`] for the conversion; NaN/Inf are refused and nothing is written).
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("final.png");
/// formats::save_rgb_png(&path, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0], 2, 1).unwrap();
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
