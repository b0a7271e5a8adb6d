//! Side-by-side strips and grids of images with captions.

use image::{Rgb, RgbImage};

use formats::{Error, Result};

use crate::font;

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
/// let strip = pictures::hstack(&[a.clone(), b.clone()], &[] as &[&str]).unwrap();
/// assert_eq!(strip.dimensions(), (4 + 8 + 4 + 10 + 4, 4 + 6 + 4));
/// let captioned = pictures::hstack(&[a, b], &["step 1", "step 2"]).unwrap();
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
