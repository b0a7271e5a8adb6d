//! Decoding the image files of a dataset with the workspace's one decoder
//! ([`formats::decode_image_bytes`]: the size checked from the header against
//! [`formats::MAX_IMAGE_PIXELS`] before any pixel buffer is allocated), as RGBA in `[0, 1]`,
//! with a note of what was converted for a format other than 8-bit RGB.

use std::path::{Path, PathBuf};

use formats::{DecodeError, PixelFormat};

use crate::background::Background;
use crate::error::{Error, Result};

/// A decoded image: straight-alpha RGBA in `[0, 1]` and the pixel format it was stored in.
#[derive(Debug, Clone)]
pub struct DecodedImage {
    /// The pixels: 8-bit samples `/ 255`, 16-bit samples `/ 65535`, palette indices expanded
    /// to their colours, gray copied to R, G and B, alpha 1 where the file has none.
    pub rgba: image::Rgba32FImage,
    /// The stored pixel format (after palette expansion: a palette PNG is `Rgb8` or `Rgba8`,
    /// with `palette` set).
    pub format: PixelFormat,
    /// The file's EXIF orientation tag when it is not 1, left unapplied (the poses were solved
    /// on the stored pixels: [`formats::decode_image_bytes`]).
    pub exif_orientation: Option<u8>,
}

impl DecodedImage {
    /// What loading this image as RGB composited on `background` did, in words, or `None` for
    /// an 8-bit RGB file (taken as it is), e.g.
    /// `converted 16-bit grayscale+alpha to RGB (samples / 65535, gray copied to R, G and B,
    /// alpha composited on black)`.
    ///
    /// An EXIF orientation tag other than 1 is said too: `EXIF orientation 6 not applied (the
    /// poses refer to the pixels as stored)`.
    pub fn conversion(&self, background: Background) -> Option<String> {
        let exif = self.exif_orientation.map(|o| {
            format!("EXIF orientation {o} not applied (the poses refer to the pixels as stored)")
        });
        let f = &self.format;
        if f.is_rgb8() {
            return exif;
        }
        let bits = f.bits_per_channel();
        let layout = f.layout();
        let mut what = Vec::new();
        if f.palette {
            what.push("palette expanded".to_string());
        }
        if bits == 16 {
            what.push("samples / 65535".to_string());
        }
        if f.is_gray() {
            what.push("gray copied to R, G and B".to_string());
        }
        if f.has_alpha() {
            let bg = background.colour_name();
            what.push(format!("alpha composited on {bg}"));
        }
        let stored = if f.palette {
            format!("8-bit palette {layout}")
        } else {
            format!("{bits}-bit {layout}")
        };
        let converted = format!("converted {stored} to RGB ({})", what.join(", "));
        Some(match exif {
            Some(e) => format!("{converted}; {e}"),
            None => converted,
        })
    }
}

/// Reads and decodes the PNG or JPEG at `path` ([`decode_image_bytes`]).
///
/// Errors: [`Error::Io`] and those of [`decode_image_bytes`].
pub fn decode_image(path: impl AsRef<Path>) -> Result<DecodedImage> {
    let path = path.as_ref();
    decode_image_bytes(&read(path)?, path)
}

/// Decodes the bytes of a PNG or JPEG file (the format is told by the content, not the name;
/// `path` only names the file in errors) with [`formats::decode_image_bytes`]. The size is
/// read from the header first: more than [`formats::MAX_IMAGE_PIXELS`] pixels, or a zero side,
/// is refused before any pixel is allocated.
///
/// ```
/// let err = scene::decode_image_bytes(b"not a picture", "x.png".as_ref()).unwrap_err();
/// assert!(err.to_string().starts_with("x.png: not a PNG or JPEG image"));
/// ```
///
/// Errors: [`Error::ImageFormat`] (empty, or neither PNG nor JPEG), [`Error::ImageTooLarge`],
/// [`Error::Image`] (the decoder's error: truncated or corrupt data, an unsupported bit depth).
pub fn decode_image_bytes(bytes: &[u8], path: &Path) -> Result<DecodedImage> {
    let decoded = formats::decode_image_bytes(bytes).map_err(|e| decode_error(path, e))?;
    Ok(DecodedImage {
        rgba: decoded.image.into_rgba32f(),
        format: decoded.format,
        exif_orientation: decoded.exif_orientation,
    })
}

/// The size of the PNG or JPEG at `path` from its header (the file is read, not decoded),
/// with the checks of [`decode_image_bytes`] that need no pixels.
pub(crate) fn image_dimensions(path: &Path) -> Result<(u32, u32)> {
    formats::image_size(&read(path)?).map_err(|e| decode_error(path, e))
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The decoder's error as this crate's, naming the file.
fn decode_error(path: &Path, e: DecodeError) -> Error {
    let path = path.to_path_buf();
    match e {
        DecodeError::Format { reason } => Error::ImageFormat { path, reason },
        DecodeError::TooLarge {
            width,
            height,
            limit,
        } => Error::ImageTooLarge {
            path,
            width,
            height,
            limit,
        },
        DecodeError::Image(source) => Error::Image { path, source },
    }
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
