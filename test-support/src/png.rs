//! PNG (and other image) bytes: through the `image` encoder for every pixel format it writes
//! (8- and 16-bit gray, gray + alpha, RGB, RGBA), and by hand for what it does not write: a
//! palette PNG, any IHDR over any pixel rows, a header that claims an absurd size.

use std::io::{Cursor, Write};
use std::path::Path;

use image::{DynamicImage, ImageFormat};

/// The bytes of `img` encoded as `format` by the `image` crate.
pub fn encode(img: &DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), format).unwrap();
    bytes
}

/// PNG bytes of a decoded image, in its own pixel format.
pub fn png_of(img: &DynamicImage) -> Vec<u8> {
    encode(img, ImageFormat::Png)
}

/// A `w x h` 8-bit RGB PNG: pixel (x, y) is `(30 x, 30 y, 100)` (wrapping).
pub fn rgb_png(w: u32, h: u32) -> Vec<u8> {
    png_of(&DynamicImage::ImageRgb8(image::RgbImage::from_fn(
        w,
        h,
        |x, y| image::Rgb([(30 * x) as u8, (30 * y) as u8, 100]),
    )))
}

/// Writes a `w x h` RGBA PNG at `path` (creating its folder): pixel (x, y) is
/// `(40 x, 40 y, 128)`, opaque in even columns and half transparent in odd ones. The fuzz
/// targets' frames (fuzz/fuzz_targets/common.rs) and their regression test's.
pub fn write_rgba_png(path: &Path, w: u32, h: u32) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    image::RgbaImage::from_fn(w, h, |x, y| {
        image::Rgba([
            (40 * x) as u8,
            (40 * y) as u8,
            128,
            if x % 2 == 0 { 255 } else { 128 },
        ])
    })
    .save(path)
    .unwrap();
}

/// A zlib stream of `data` (flate2, default level, as the `png` decoder reads it).
fn zlib(data: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(data).unwrap();
    z.finish().unwrap()
}

/// Appends a PNG chunk: length, kind, data, CRC-32 of kind and data.
fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// A PNG with an IHDR of `w x h`, bit depth 8 and colour type `colour` (0 gray, 2 RGB,
/// 3 palette, 4 gray + alpha, 6 RGBA), a `PLTE` chunk of `palette` when it is not empty, and
/// one IDAT of the pixel rows `raw` (filter bytes included; not checked against the header).
pub fn png_raw(w: u32, h: u32, colour: u8, palette: &[u8], raw: &[u8]) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, colour, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    if !palette.is_empty() {
        chunk(&mut out, b"PLTE", palette);
    }
    chunk(&mut out, b"IDAT", &zlib(raw));
    chunk(&mut out, b"IEND", &[]);
    out
}

/// A `w x h` PNG of colour type 3 (palette) with the colours `palette` and 8-bit indices
/// `index(x, y)` (the `image` crate writes no palette PNGs).
pub fn palette_png(w: u32, h: u32, palette: &[[u8; 3]], index: impl Fn(u32, u32) -> u8) -> Vec<u8> {
    let mut raw = Vec::new();
    for y in 0..h {
        raw.push(0u8); // filter: none
        for x in 0..w {
            raw.push(index(x, y));
        }
    }
    png_raw(w, h, 3, &palette.concat(), &raw)
}

/// A PNG whose IHDR claims `w x h` 8-bit RGB pixels over a tiny (wrong) IDAT: a header that
/// would make a careless decoder allocate `3 w h` bytes.
pub fn absurd_png(w: u32, h: u32) -> Vec<u8> {
    png_raw(w, h, 2, &[], &[0, 1, 2, 3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_written_pngs_decode() {
        let p = palette_png(3, 2, &[[255, 0, 0], [0, 0, 255]], |x, y| {
            ((x + y) % 2) as u8
        });
        let img = image::load_from_memory(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (3, 2));
        assert_eq!(img.get_pixel(1, 0).0, [0, 0, 255]);
        assert_eq!(img.get_pixel(1, 1).0, [255, 0, 0]);
        let rgb = image::load_from_memory(&rgb_png(4, 3)).unwrap().to_rgb8();
        assert_eq!(rgb.get_pixel(2, 1).0, [60, 30, 100]);
        let absurd = absurd_png(1_000_000, 1_000_000);
        assert_eq!(&absurd[16..24], &[0, 15, 66, 64, 0, 15, 66, 64]);
    }

    #[test]
    fn the_rgba_frame_is_half_transparent_in_odd_columns() {
        let dir = std::env::temp_dir().join(format!("test-support-{}", std::process::id()));
        let path = dir.join("f/r_0.png");
        write_rgba_png(&path, 4, 2);
        let img = image::open(&path).unwrap().to_rgba8();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(img.get_pixel(1, 1).0, [40, 40, 128, 128]);
        assert_eq!(img.get_pixel(2, 0).0, [80, 0, 128, 255]);
    }
}
