//! Decoding PNG and JPEG files: the size is checked from the file's header before any pixel
//! buffer is allocated, and the pixel format the file stored is reported, so that a caller
//! can say what converting it to RGB did (16-bit samples, palette, gray, alpha).

use std::io::Cursor;

use image::{ColorType, DynamicImage, ImageDecoder};

/// The most pixels (`width * height`) an image file may have: 2^25 (e.g. 8192 x 4096). A
/// larger size in a header is refused before decoding (a 500-byte JPEG can claim 360
/// megapixels; the RGBA `f32` copy of an image at the limit already takes 512 MiB).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 25;

/// Why the bytes of an image file could not be decoded. The messages do not name the file
/// (the bytes may come from anywhere): the caller does.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The bytes are empty, neither PNG nor JPEG, or the header says a side of 0 pixels.
    #[error("not a PNG or JPEG image: {reason}")]
    Format {
        /// What was found instead, e.g. `the file is empty (0 bytes)`.
        reason: String,
    },
    /// The header claims more than [`MAX_IMAGE_PIXELS`] pixels; nothing was decoded.
    #[error(
        "the header claims {width}x{height} pixels, more than the limit of {limit} pixels; refused before decoding"
    )]
    TooLarge {
        /// The width in the header.
        width: u64,
        /// The height in the header.
        height: u64,
        /// [`MAX_IMAGE_PIXELS`].
        limit: u64,
    },
    /// The decoder's error: truncated or corrupt data, an unsupported bit depth.
    #[error(transparent)]
    Image(#[from] image::ImageError),
}

/// The pixel format an image file stored, which loading it as RGB converts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelFormat {
    /// The colour type of the decoded pixels (after palette expansion: a palette PNG is
    /// `Rgb8` or `Rgba8`).
    pub color: ColorType,
    /// Whether the file stored palette indices (a PNG of colour type 3), which the decoder
    /// expanded to their colours.
    pub palette: bool,
}

impl PixelFormat {
    /// Whether the file is 8-bit RGB (no palette), which needs no conversion to 8-bit RGB.
    pub fn is_rgb8(&self) -> bool {
        self.color == ColorType::Rgb8 && !self.palette
    }

    /// Bits per sample: 8, 16, or 32 (floats).
    pub fn bits_per_channel(&self) -> u16 {
        self.color.bits_per_pixel() / self.color.channel_count() as u16
    }

    /// Whether the samples are 32-bit floats.
    pub fn is_float(&self) -> bool {
        matches!(self.color, ColorType::Rgb32F | ColorType::Rgba32F)
    }

    /// Whether the pixels are gray (one value copied to R, G and B by a conversion to RGB).
    pub fn is_gray(&self) -> bool {
        !self.color.has_color()
    }

    /// Whether the pixels have an alpha channel.
    pub fn has_alpha(&self) -> bool {
        self.color.has_alpha()
    }

    /// The channels in words: `RGBA`, `RGB`, `grayscale+alpha` or `grayscale`.
    pub fn layout(&self) -> &'static str {
        match (self.color.has_color(), self.color.has_alpha()) {
            (true, true) => "RGBA",
            (true, false) => "RGB",
            (false, true) => "grayscale+alpha",
            (false, false) => "grayscale",
        }
    }
}

/// A decoded image file: its pixels as stored and the pixel format they were stored in.
#[derive(Debug, Clone)]
pub struct DecodedImage {
    /// The pixels in the file's own sample type and channels (palette indices expanded to
    /// their colours).
    pub image: DynamicImage,
    /// The pixel format the file stored.
    pub format: PixelFormat,
    /// The EXIF orientation tag (2 to 8) when the file has one other than 1 ("as stored").
    /// The pixels are NOT turned by it: see [`decode_image_bytes`].
    pub exif_orientation: Option<u8>,
}

/// Decodes the bytes of a PNG or JPEG file (the format is told by the content, not a name).
/// The size is read from the header first: more than [`MAX_IMAGE_PIXELS`] pixels, or a zero
/// side, is refused before any pixel is allocated.
///
/// ```
/// use formats::{decode_image_bytes, DecodeError};
/// let mut png = Vec::new();
/// image::GrayImage::new(3, 2)
///     .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
///     .unwrap();
/// let decoded = decode_image_bytes(&png).unwrap();
/// assert_eq!((decoded.image.width(), decoded.image.height()), (3, 2));
/// assert_eq!(decoded.format.layout(), "grayscale");
/// assert!(decoded.format.is_gray() && !decoded.format.is_rgb8());
///
/// let err = decode_image_bytes(b"not a picture").unwrap_err();
/// assert!(matches!(err, DecodeError::Format { .. }));
/// assert!(err.to_string().starts_with("not a PNG or JPEG image: its first bytes"));
/// ```
///
/// Errors: [`DecodeError::Format`] (empty, neither PNG nor JPEG, a zero side),
/// [`DecodeError::TooLarge`], [`DecodeError::Image`] (truncated or corrupt data, an
/// unsupported bit depth).
///
/// An EXIF orientation tag is reported ([`DecodedImage::exif_orientation`]) but not applied:
/// the poses of a capture (COLMAP, instant-ngp's `colmap2nerf.py`) were solved on the pixels
/// as stored, so turning them would no longer match their cameras.
pub fn decode_image_bytes(bytes: &[u8]) -> Result<DecodedImage, DecodeError> {
    let (mut decoder, _, _) = open_decoder(bytes)?;
    let color = decoder.color_type();
    // A broken EXIF block is no reason to refuse pixels that decode: it counts as no tag.
    let exif_orientation = decoder
        .orientation()
        .ok()
        .map(|o| o.to_exif())
        .filter(|&o| o != 1);
    let image = DynamicImage::from_decoder(decoder)?;
    Ok(DecodedImage {
        image,
        format: PixelFormat {
            color,
            palette: png_ihdr(bytes).is_some_and(|h| h.color_type == 3),
        },
        exif_orientation,
    })
}

/// The size `(width, height)` of a PNG or JPEG from its header (nothing is decoded), with the
/// checks of [`decode_image_bytes`] that need no pixels.
///
/// ```
/// let mut jpeg = Vec::new();
/// image::RgbImage::new(5, 4)
///     .write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg)
///     .unwrap();
/// assert_eq!(formats::image_size(&jpeg).unwrap(), (5, 4));
/// ```
pub fn image_size(bytes: &[u8]) -> Result<(u32, u32), DecodeError> {
    let (_, w, h) = open_decoder(bytes)?;
    Ok((w, h))
}

/// The decoder of PNG or JPEG bytes with the size checked from the header, and that size.
fn open_decoder(bytes: &[u8]) -> Result<(impl ImageDecoder + '_, u32, u32), DecodeError> {
    let format_err = |reason: String| DecodeError::Format { reason };
    if bytes.is_empty() {
        return Err(format_err("the file is empty (0 bytes)".into()));
    }
    let too_large = |width: u64, height: u64| DecodeError::TooLarge {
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
        .map_err(image::ImageError::IoError)?;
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
    let decoder = reader.into_decoder()?;
    let (w, h) = decoder.dimensions();
    if w as u64 * h as u64 > MAX_IMAGE_PIXELS {
        return Err(too_large(w as u64, h as u64));
    }
    if w == 0 || h == 0 {
        return Err(format_err(format!("its header says {w}x{h} pixels")));
    }
    Ok((decoder, w, h))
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
}
