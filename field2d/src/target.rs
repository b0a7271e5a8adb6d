//! The image being fitted: RGB colours as `f32` in [0, 1], shape [h, w, 3], and the conversion
//! of other pixel formats to it. Files are decoded by [`formats::decode_image_bytes`].

use std::fmt;

use formats::{DecodeError, DecodedImage, PixelFormat};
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
    format: PixelFormat,
}

impl Conversion {
    /// The pixel format of the source image.
    pub fn source(&self) -> ColorType {
        self.format.color
    }

    /// Whether the file stored palette indices (a PNG of colour type 3), expanded to their
    /// colours.
    pub fn palette_expanded(&self) -> bool {
        self.format.palette
    }

    /// Whether an alpha channel was dropped (the colour is kept as stored, not composited
    /// over a background).
    pub fn alpha_dropped(&self) -> bool {
        self.format.has_alpha()
    }

    /// Whether a grayscale value was copied into all three channels.
    pub fn gray_expanded(&self) -> bool {
        self.format.is_gray()
    }

    /// Whether the samples had more than 8 bits (16-bit integers or 32-bit floats) and were
    /// rounded to 8 bits.
    pub fn depth_reduced(&self) -> bool {
        self.format.bits_per_channel() > 8
    }
}

impl fmt::Display for Conversion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let bits = self.format.bits_per_channel();
        let layout = self.format.layout();
        let kind = match (self.format.is_float(), self.format.palette) {
            (true, _) => " float",
            (false, true) => " palette",
            (false, false) => "",
        };
        write!(f, "converted {bits}-bit{kind} {layout} to 8-bit RGB")?;
        let mut notes = Vec::new();
        if self.format.palette {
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
                    format: PixelFormat {
                        color: other.color(),
                        palette: false,
                    },
                };
                Ok((Target::from_rgb(&other.to_rgb8())?, Some(conversion)))
            }
        }
    }

    /// [`Target::from_dynamic`] of an image decoded by [`formats::decode_image_bytes`],
    /// which also tells a palette PNG (colour type 3), whose colours the decoder has already
    /// expanded to 8-bit RGB(A): its conversion says `palette expanded`.
    ///
    /// ```
    /// use formats::{DecodedImage, PixelFormat};
    /// use image::{ColorType, DynamicImage, RgbImage};
    /// let decoded = DecodedImage {
    ///     image: DynamicImage::ImageRgb8(RgbImage::new(2, 2)),
    ///     format: PixelFormat { color: ColorType::Rgb8, palette: false },
    ///     exif_orientation: None,
    /// };
    /// // Not a palette PNG: as from_dynamic.
    /// let (_, conv) = field2d::Target::from_decoded(&decoded)?;
    /// assert!(conv.is_none());
    /// # Ok::<(), field2d::Error>(())
    /// ```
    ///
    /// Errors: an image with no pixels.
    pub fn from_decoded(decoded: &DecodedImage) -> Result<(Target, Option<Conversion>), Error> {
        let (target, conversion) = Target::from_dynamic(&decoded.image)?;
        if !decoded.format.palette {
            return Ok((target, conversion));
        }
        let conversion = Conversion {
            format: PixelFormat {
                color: decoded.image.color(),
                palette: true,
            },
        };
        Ok((target, Some(conversion)))
    }

    /// Decodes the bytes of a PNG or JPEG file (the format told by the content) with
    /// [`formats::decode_image_bytes`] into a target, converting other pixel formats as
    /// [`Target::from_decoded`] does. The size is read from the header first: more than
    /// [`formats::MAX_IMAGE_PIXELS`] pixels is refused before any pixel is decoded or
    /// allocated (a 500-byte JPEG can claim 360 megapixels).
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
    /// Errors: the decoder's (empty, neither PNG nor JPEG, truncated or corrupt data, a header
    /// over the limit or with no pixels).
    pub fn decode(bytes: &[u8]) -> Result<(Target, Option<Conversion>), DecodeError> {
        let decoded = formats::decode_image_bytes(bytes)?;
        // The decoder refuses an image with no pixels, the only error of from_decoded.
        Ok(Target::from_decoded(&decoded).expect("a decoded image has at least one pixel"))
    }

    /// A target from colours `data: [height, width, 3]`, each finite and in [0, 1].
    ///
    /// Errors: no pixels, a length other than `width * height * 3`, a value outside [0, 1].
    pub fn from_data(width: u32, height: u32, data: Vec<f32>) -> Result<Target, Error> {
        check_colors("target colours", width, height, &data)?;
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
        Ok(metrics::psnr_from_mse(self.mse(pred)?).unwrap_or(f64::NAN))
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
    check_colors("colours", width, height, data)?;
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

/// Checks that `data` (named `what` in the error) holds the colours of a `width` x `height`
/// image, `[height, width, 3]`: at least one pixel ([`check_size`]) and
/// `width * height * 3` values.
fn check_colors(what: &'static str, width: u32, height: u32, data: &[f32]) -> Result<(), Error> {
    check_size(width, height)?;
    let expected = width as usize * height as usize * 3;
    if data.len() != expected {
        return Err(Error::Length {
            what,
            expected,
            got: data.len(),
        });
    }
    Ok(())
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
        // What the decoder reports for a palette PNG (colour type 3) and for a truecolour one.
        let decoded = |palette| DecodedImage {
            image: DynamicImage::ImageRgb8(RgbImage::new(2, 2)),
            format: PixelFormat {
                color: ColorType::Rgb8,
                palette,
            },
            exif_orientation: None,
        };
        let (_, conv) = Target::from_decoded(&decoded(true)).unwrap();
        let conv = conv.unwrap();
        assert!(conv.palette_expanded());
        assert_eq!(
            conv.to_string(),
            "converted 8-bit palette RGB to 8-bit RGB (palette expanded)"
        );
        // Colour type 2 (truecolour RGB): taken as it is.
        assert!(Target::from_decoded(&decoded(false)).unwrap().1.is_none());
    }
}
