//! Decoding the image files of a dataset: the size is checked from the file's header before
//! any pixel buffer is allocated, and every format other than 8-bit RGB is converted to RGBA
//! in `[0, 1]` with a note of what was done.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{ColorType, DynamicImage, ImageDecoder};

use crate::dataset::Background;
use crate::error::{Error, Result};

/// The most pixels (`width * height`) an image file may have: 2^25 (e.g. 8192 x 4096). A
/// larger size in a header is refused before decoding (the decoded RGBA `f32` copy of such an
/// image would take 512 MiB).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 25;

/// A decoded image: straight-alpha RGBA in `[0, 1]` and the pixel format it was stored in.
#[derive(Debug, Clone)]
pub struct DecodedImage {
    /// The pixels: 8-bit samples `/ 255`, 16-bit samples `/ 65535`, palette indices expanded
    /// to their colours, gray copied to R, G and B, alpha 1 where the file has none.
    pub rgba: image::Rgba32FImage,
    /// The stored pixel format (after palette expansion: a palette PNG is `Rgb8` or `Rgba8`).
    pub source: ColorType,
    /// Whether the file stored palette indices (a PNG of colour type 3).
    pub palette: bool,
}

impl DecodedImage {
    /// What loading this image as RGB composited on `background` did, in words, or `None` for
    /// an 8-bit RGB file (taken as it is), e.g.
    /// `converted 16-bit grayscale+alpha to RGB (samples / 65535, gray copied to R, G and B,
    /// alpha composited on black)`.
    pub fn conversion(&self, background: Background) -> Option<String> {
        if self.source == ColorType::Rgb8 && !self.palette {
            return None;
        }
        let bits = self.source.bits_per_pixel() / self.source.channel_count() as u16;
        let layout = match (self.source.has_color(), self.source.has_alpha()) {
            (true, true) => "RGBA",
            (true, false) => "RGB",
            (false, true) => "grayscale+alpha",
            (false, false) => "grayscale",
        };
        let mut what = Vec::new();
        if self.palette {
            what.push("palette expanded".to_string());
        }
        if bits == 16 {
            what.push("samples / 65535".to_string());
        }
        if !self.source.has_color() {
            what.push("gray copied to R, G and B".to_string());
        }
        if self.source.has_alpha() {
            let bg = match background {
                Background::Black => "black",
                Background::White => "white",
            };
            what.push(format!("alpha composited on {bg}"));
        }
        let stored = if self.palette {
            format!("8-bit palette {layout}")
        } else {
            format!("{bits}-bit {layout}")
        };
        Some(format!("converted {stored} to RGB ({})", what.join(", ")))
    }
}

/// Reads and decodes the PNG or JPEG at `path` ([`decode_image_bytes`]).
///
/// Errors: [`Error::Io`] and those of [`decode_image_bytes`].
pub fn decode_image(path: impl AsRef<Path>) -> Result<DecodedImage> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode_image_bytes(&bytes, path)
}

/// Decodes the bytes of a PNG or JPEG file (the format is told by the content, not the name;
/// `path` only names the file in errors). The size is read from the header first: more than
/// [`MAX_IMAGE_PIXELS`] pixels, or a zero side, is refused before any pixel is allocated.
///
/// ```
/// let err = scene::decode_image_bytes(b"not a picture", "x.png".as_ref()).unwrap_err();
/// assert!(err.to_string().starts_with("x.png: not a PNG or JPEG image"));
/// ```
///
/// Errors: [`Error::ImageFormat`] (empty, or neither PNG nor JPEG), [`Error::ImageTooLarge`],
/// [`Error::Image`] (the decoder's error: truncated or corrupt data, an unsupported bit depth).
pub fn decode_image_bytes(bytes: &[u8], path: &Path) -> Result<DecodedImage> {
    let (decoder, _, _) = open_decoder(bytes, path)?;
    let source = decoder.color_type();
    let img = DynamicImage::from_decoder(decoder).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(DecodedImage {
        rgba: img.into_rgba32f(),
        source,
        palette: png_ihdr(bytes).is_some_and(|h| h.color_type == 3),
    })
}

/// The decoder of PNG or JPEG bytes with the size checked from the header, and that size.
fn open_decoder<'a>(bytes: &'a [u8], path: &Path) -> Result<(impl ImageDecoder + 'a, u32, u32)> {
    let format_err = |reason: String| Error::ImageFormat {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.is_empty() {
        return Err(format_err("the file is empty (0 bytes)".into()));
    }
    let too_large = |width: u64, height: u64| Error::ImageTooLarge {
        path: path.to_path_buf(),
        width,
        height,
        limit: MAX_IMAGE_PIXELS,
    };
    if let Some(h) = png_ihdr(bytes) {
        if h.width as u64 * h.height as u64 > MAX_IMAGE_PIXELS {
            return Err(too_large(h.width as u64, h.height as u64));
        }
    }
    let mut reader = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
    match reader.format() {
        Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg) => {}
        Some(f) => return Err(format_err(format!("{f:?} images are not supported"))),
        None => {
            return Err(format_err(format!(
                "its first bytes {:?} are neither the PNG nor the JPEG signature",
                String::from_utf8_lossy(&bytes[..bytes.len().min(8)])
            )))
        }
    }
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_IMAGE_PIXELS * 8);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })?;
    let (w, h) = decoder.dimensions();
    if w as u64 * h as u64 > MAX_IMAGE_PIXELS {
        return Err(too_large(w as u64, h as u64));
    }
    if w == 0 || h == 0 {
        return Err(format_err(format!("its header says {w}x{h} pixels")));
    }
    Ok((decoder, w, h))
}

/// The size of the PNG or JPEG at `path` from its header (the file is read, not decoded),
/// with the checks of [`decode_image_bytes`] that need no pixels.
pub(crate) fn image_dimensions(path: &Path) -> Result<(u32, u32)> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let (_, w, h) = open_decoder(&bytes, path)?;
    Ok((w, h))
}

/// The fields of a PNG's IHDR chunk that matter here.
#[derive(Debug, Clone, Copy)]
struct Ihdr {
    width: u32,
    height: u32,
    color_type: u8,
}

/// The IHDR of PNG bytes: the 8-byte signature, then the chunk (length, `IHDR`, width,
/// height, bit depth, colour type, ...). `None` if `bytes` does not start so.
fn png_ihdr(bytes: &[u8]) -> Option<Ihdr> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    if bytes.len() < 26 || &bytes[..8] != SIGNATURE || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    Some(Ihdr {
        width: be(16),
        height: be(20),
        color_type: bytes[25],
    })
}

/// One `note:` line per kind of conversion among the frames of `json`: the first frame's file,
/// how many more, and what was done (`.../r_0.png and 99 more frames of transforms_train.json:
/// converted 8-bit RGBA to RGB (alpha composited on black)`).
pub(crate) fn conversion_notes(json: &Path, frames: &[(PathBuf, Option<String>)]) -> Vec<String> {
    let mut kinds: Vec<(&PathBuf, &str, usize)> = Vec::new();
    for (path, conv) in frames {
        let Some(conv) = conv else { continue };
        match kinds.iter_mut().find(|k| k.1 == conv) {
            Some(k) => k.2 += 1,
            None => kinds.push((path, conv, 1)),
        }
    }
    let json_name = json
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    kinds
        .into_iter()
        .map(|(path, conv, n)| match n {
            1 => format!("{}: {conv}", path.display()),
            n => format!(
                "{} and {} more frame{} of {json_name}: {conv}",
                path.display(),
                n - 1,
                if n == 2 { "" } else { "s" }
            ),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ihdr_is_read_from_a_png_header() {
        let mut png = Vec::new();
        image::RgbImage::new(3, 2)
            .write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let h = png_ihdr(&png).unwrap();
        assert_eq!((h.width, h.height, h.color_type), (3, 2, 2));
        assert!(png_ihdr(&png[..20]).is_none());
    }

    #[test]
    fn notes_group_frames_by_conversion() {
        let conv = Some("converted 8-bit RGBA to RGB (alpha composited on black)".to_string());
        let frames = vec![
            (PathBuf::from("a.png"), conv.clone()),
            (PathBuf::from("b.png"), None),
            (PathBuf::from("c.png"), conv.clone()),
            (PathBuf::from("d.png"), conv),
        ];
        let notes = conversion_notes(Path::new("/x/transforms_train.json"), &frames);
        assert_eq!(
            notes,
            vec!["a.png and 2 more frames of transforms_train.json: converted 8-bit RGBA to RGB (alpha composited on black)"]
        );
    }
}
