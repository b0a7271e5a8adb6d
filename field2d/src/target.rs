//! The image being fitted: RGB colours as `f32` in [0, 1], shape [h, w, 3], and the conversion
//! of other pixel formats to it.

use std::fmt;

use image::{ColorType, DynamicImage, RgbImage};

use crate::error::Error;

/// The target image: `height` rows of `width` pixels, colours `data: [h, w, 3]` (row-major,
/// row `v` then column `u` then channel), each `byte / 255` in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct Target {
    width: u32,
    height: u32,
    data: Vec<f32>,
}

/// What [`Target::from_dynamic`] did to an image that was not 8-bit RGB: the source pixel
/// format. Its `Display` is one line for a user, e.g.
/// `converted 16-bit RGBA to 8-bit RGB (alpha dropped)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conversion {
    source: ColorType,
    palette: bool,
}

impl Conversion {
    /// The pixel format of the source image.
    pub fn source(&self) -> ColorType {
        self.source
    }

    /// Whether the file stored palette indices (a PNG of colour type 3), expanded to their
    /// colours.
    pub fn palette_expanded(&self) -> bool {
        self.palette
    }

    /// Whether an alpha channel was dropped (the colour is kept as stored, not composited
    /// over a background).
    pub fn alpha_dropped(&self) -> bool {
        self.source.has_alpha()
    }

    /// Whether a grayscale value was copied into all three channels.
    pub fn gray_expanded(&self) -> bool {
        !self.source.has_color()
    }

    /// Whether the samples had more than 8 bits (16-bit integers or 32-bit floats) and were
    /// rounded to 8 bits.
    pub fn depth_reduced(&self) -> bool {
        self.bits_per_channel() > 8
    }

    fn bits_per_channel(&self) -> u16 {
        self.source.bits_per_pixel() / self.source.channel_count() as u16
    }
}

impl fmt::Display for Conversion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let float = matches!(self.source, ColorType::Rgb32F | ColorType::Rgba32F);
        let bits = self.bits_per_channel();
        let layout = match (self.source.has_color(), self.source.has_alpha()) {
            (true, true) => "RGBA",
            (true, false) => "RGB",
            (false, true) => "grayscale+alpha",
            (false, false) => "grayscale",
        };
        let kind = match (float, self.palette) {
            (true, _) => " float",
            (false, true) => " palette",
            (false, false) => "",
        };
        write!(f, "converted {bits}-bit{kind} {layout} to 8-bit RGB")?;
        let mut notes = Vec::new();
        if self.palette {
            notes.push("palette expanded");
        }
        if self.gray_expanded() {
            notes.push("gray copied to R, G and B");
        }
        if self.alpha_dropped() {
            notes.push("alpha dropped");
        }
        if !notes.is_empty() {
            write!(f, " ({})", notes.join(", "))?;
        }
        Ok(())
    }
}

impl Target {
    /// The colours of an 8-bit RGB image, each `byte / 255`.
    ///
    /// Errors: an image with no pixels.
    pub fn from_rgb(image: &RgbImage) -> Result<Target, Error> {
        let (width, height) = image.dimensions();
        check_size(width, height)?;
        let data = image.as_raw().iter().map(|&b| b as f32 / 255.0).collect();
        Ok(Target {
            width,
            height,
            data,
        })
    }

    /// Any decoded image: 8-bit RGB is taken as it is (`None`); grayscale, alpha, 16-bit and
    /// float formats are converted to 8-bit RGB first (`image`'s `to_rgb8`: gray copied to
    /// the three channels, alpha dropped, samples rounded to 8 bits) and the conversion is
    /// returned so a caller can say what happened.
    ///
    /// ```
    /// use image::{DynamicImage, ImageBuffer, Rgba};
    /// let img = ImageBuffer::from_pixel(4, 2, Rgba([65535u16, 0, 32768, 65535]));
    /// let (t, conv) = field2d::Target::from_dynamic(&DynamicImage::ImageRgba16(img))?;
    /// assert_eq!((t.width(), t.height()), (4, 2));
    /// assert_eq!(
    ///     conv.unwrap().to_string(),
    ///     "converted 16-bit RGBA to 8-bit RGB (alpha dropped)"
    /// );
    /// # Ok::<(), field2d::Error>(())
    /// ```
    ///
    /// Errors: an image with no pixels.
    pub fn from_dynamic(image: &DynamicImage) -> Result<(Target, Option<Conversion>), Error> {
        check_size(image.width(), image.height())?;
        match image {
            DynamicImage::ImageRgb8(rgb) => Ok((Target::from_rgb(rgb)?, None)),
            other => {
                let conversion = Conversion {
                    source: other.color(),
                    palette: false,
                };
                Ok((Target::from_rgb(&other.to_rgb8())?, Some(conversion)))
            }
        }
    }

    /// [`Target::from_dynamic`] of an image decoded from the file bytes `encoded`, which also
    /// tells a palette PNG (colour type 3), whose colours the decoder has already expanded to
    /// 8-bit RGB(A): its conversion says `palette expanded`.
    ///
    /// ```
    /// use image::{DynamicImage, RgbImage};
    /// let img = DynamicImage::ImageRgb8(RgbImage::new(2, 2));
    /// // Not a palette PNG (here not a PNG at all): as from_dynamic.
    /// let (_, conv) = field2d::Target::from_decoded(&img, b"...")?;
    /// assert!(conv.is_none());
    /// # Ok::<(), field2d::Error>(())
    /// ```
    ///
    /// Errors: an image with no pixels.
    pub fn from_decoded(
        image: &DynamicImage,
        encoded: &[u8],
    ) -> Result<(Target, Option<Conversion>), Error> {
        let (target, conversion) = Target::from_dynamic(image)?;
        if !is_palette_png(encoded) {
            return Ok((target, conversion));
        }
        let conversion = Conversion {
            source: image.color(),
            palette: true,
        };
        Ok((target, Some(conversion)))
    }

    /// The most pixels (`width * height`) [`Target::decode`] accepts: 2^25 (e.g. 8192 x 4096);
    /// the target's colours then take at most 384 MiB.
    pub const MAX_PIXELS: u64 = 1 << 25;

    /// Decodes the bytes of a PNG or JPEG file (the format told by the content) into a target,
    /// converting other pixel formats as [`Target::from_decoded`] does. The size is read from
    /// the header first: more than [`Target::MAX_PIXELS`] pixels is refused before any pixel
    /// is decoded or allocated (a 500-byte JPEG can claim 360 megapixels).
    ///
    /// ```
    /// let mut png = Vec::new();
    /// image::RgbImage::new(3, 2)
    ///     .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
    ///     .unwrap();
    /// let (t, conv) = field2d::Target::decode(&png).unwrap();
    /// assert_eq!((t.width(), t.height(), conv), (3, 2, None));
    /// assert!(field2d::Target::decode(b"not an image").is_err());
    /// ```
    ///
    /// Errors: the `image` crate's (unknown format, truncated or corrupt data), a decoding
    /// error naming the size for a header over the limit or with no pixels.
    pub fn decode(bytes: &[u8]) -> image::ImageResult<(Target, Option<Conversion>)> {
        use image::error::{DecodingError, ImageFormatHint};
        use image::ImageDecoder;
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format()?;
        let hint = match reader.format() {
            Some(f) => ImageFormatHint::Exact(f),
            None => ImageFormatHint::Unknown,
        };
        let decoder = reader.into_decoder()?;
        let (w, h) = decoder.dimensions();
        let refuse =
            |reason: String| image::ImageError::Decoding(DecodingError::new(hint.clone(), reason));
        if w as u64 * h as u64 > Self::MAX_PIXELS {
            return Err(refuse(format!(
                "the header claims {w}x{h} pixels, more than the limit of {} pixels; refused before decoding",
                Self::MAX_PIXELS
            )));
        }
        let image = DynamicImage::from_decoder(decoder)?;
        Target::from_decoded(&image, bytes)
            .map_err(|e| refuse(format!("the header claims {w}x{h} pixels: {e}")))
    }

    /// A target from colours `data: [height, width, 3]`, each finite and in [0, 1].
    ///
    /// Errors: no pixels, a length other than `width * height * 3`, a value outside [0, 1].
    pub fn from_data(width: u32, height: u32, data: Vec<f32>) -> Result<Target, Error> {
        check_size(width, height)?;
        let expected = width as usize * height as usize * 3;
        if data.len() != expected {
            return Err(Error::Length {
                what: "target colours",
                expected,
                got: data.len(),
            });
        }
        if let Some(v) = data.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(Error::config("a target colour", "in [0, 1]", v));
        }
        Ok(Target {
            width,
            height,
            data,
        })
    }

    /// Width in pixels (columns, `u`).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels (rows, `v`).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of pixels, `width * height`.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The colours, [h, w, 3] row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The colour of pixel (column `u`, row `v`), or `None` outside the image.
    pub fn color(&self, u: u32, v: u32) -> Option<[f32; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = 3 * (v as usize * self.width as usize + u as usize);
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// The mean colour over all pixels (accumulated in f64).
    pub fn mean_color(&self) -> [f64; 3] {
        let mut s = [0.0f64; 3];
        for px in self.data.chunks_exact(3) {
            for c in 0..3 {
                s[c] += px[c] as f64;
            }
        }
        s.map(|v| v / self.pixels() as f64)
    }

    /// Mean squared error of a full-size prediction `pred: [h, w, 3]` against the target, over
    /// all `h * w * 3` values, accumulated in f64.
    ///
    /// Errors: `pred.len() != h * w * 3`.
    pub fn mse(&self, pred: &[f32]) -> Result<f64, Error> {
        if pred.len() != self.data.len() {
            return Err(Error::Length {
                what: "prediction",
                expected: self.data.len(),
                got: pred.len(),
            });
        }
        Ok(sum_sq_diff(pred, &self.data) / self.data.len() as f64)
    }

    /// PSNR in dB of a full-size prediction: `-10 log10(mse)` ([`Target::mse`]).
    pub fn psnr(&self, pred: &[f32]) -> Result<f64, Error> {
        Ok(mlp::psnr_from_mse(self.mse(pred)?))
    }

    /// The target as an 8-bit RGB image (`round(255 c)`).
    pub fn to_rgb8(&self) -> RgbImage {
        to_rgb8_unchecked(self.width, self.height, &self.data)
    }
}

/// An 8-bit RGB image from colours `data: [height, width, 3]` (a reconstruction): each value
/// clamped to [0, 1] (NaN to 0) and rounded, `round(255 c)`.
///
/// Errors: no pixels, or a length other than `width * height * 3`.
pub fn rgb8_from_colors(width: u32, height: u32, data: &[f32]) -> Result<RgbImage, Error> {
    check_size(width, height)?;
    let expected = width as usize * height as usize * 3;
    if data.len() != expected {
        return Err(Error::Length {
            what: "colours",
            expected,
            got: data.len(),
        });
    }
    Ok(to_rgb8_unchecked(width, height, data))
}

fn to_rgb8_unchecked(width: u32, height: u32, data: &[f32]) -> RgbImage {
    let bytes = data
        .iter()
        .map(|&c| (c.clamp(0.0, 1.0) * 255.0).round() as u8) // NaN.clamp = NaN -> 0 as u8
        .collect();
    RgbImage::from_raw(width, height, bytes).expect("length checked")
}

/// `sum_i (a_i - b_i)^2` in f64.
pub(crate) fn sum_sq_diff(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&p, &t)| {
            let d = p as f64 - t as f64;
            d * d
        })
        .sum()
}

/// Whether `bytes` start as a PNG whose IHDR says colour type 3 (palette indices): the
/// 8-byte signature, the IHDR chunk's length and name, width, height, bit depth, colour type.
fn is_palette_png(bytes: &[u8]) -> bool {
    bytes.len() >= 26
        && bytes.starts_with(b"\x89PNG\r\n\x1a\n")
        && &bytes[12..16] == b"IHDR"
        && bytes[25] == 3
}

fn check_size(width: u32, height: u32) -> Result<(), Error> {
    if width == 0 || height == 0 {
        Err(Error::EmptyImage { width, height })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first 26 bytes of a PNG: signature, IHDR length and name, 2x2, depth 8, `colour`.
    fn png_head(colour: u8) -> Vec<u8> {
        let mut b = b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR".to_vec();
        b.extend_from_slice(&[0, 0, 0, 2, 0, 0, 0, 2, 8, colour]);
        b
    }

    #[test]
    fn decode_refuses_an_absurd_header_before_decoding() {
        // A small grayscale JPEG whose frame header (SOF0) is patched to claim 31237 x 11523
        // pixels (360 M), as the fuzzer's input that made the old path decode it and allocate
        // 4.3 GB of colours.
        let mut jpeg = Vec::new();
        DynamicImage::ImageLuma8(image::GrayImage::new(8, 8))
            .write_to(
                &mut std::io::Cursor::new(&mut jpeg),
                image::ImageFormat::Jpeg,
            )
            .unwrap();
        let sof = jpeg.windows(2).position(|w| w == [0xff, 0xc0]).unwrap();
        jpeg[sof + 5..sof + 9].copy_from_slice(&[0x2d, 0x03, 0x7a, 0x05]);
        let err = Target::decode(&jpeg).unwrap_err().to_string();
        assert!(
            err.contains("the header claims 31237x11523 pixels, more than the limit"),
            "{err}"
        );
    }

    #[test]
    fn palette_pngs_are_noted_as_expanded() {
        let img = DynamicImage::ImageRgb8(RgbImage::new(2, 2));
        let (_, conv) = Target::from_decoded(&img, &png_head(3)).unwrap();
        let conv = conv.unwrap();
        assert!(conv.palette_expanded());
        assert_eq!(
            conv.to_string(),
            "converted 8-bit palette RGB to 8-bit RGB (palette expanded)"
        );
        // Colour type 2 (truecolour RGB): taken as it is.
        assert!(Target::from_decoded(&img, &png_head(2))
            .unwrap()
            .1
            .is_none());
    }
}
