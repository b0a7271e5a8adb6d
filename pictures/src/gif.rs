//! Animated GIFs (looping forever), written atomically.

use std::path::Path;
use std::time::Duration;

use image::RgbImage;

use formats::{rgb_f32_to_image, write_atomic, Error, Result};

/// NeuQuant sampling speed (1 = best quality, 30 = fastest); 10 is the gif crate's default.
const QUANT_SPEED: i32 = 10;

/// Write an animated GIF of `frames`, each shown for `delay` (rounded to the GIF's 10 ms
/// unit, at least 10 ms), looping forever, atomically.
///
/// Every frame gets its own 256-colour palette chosen by NeuQuant (the gif crate's
/// `Frame::from_rgb_speed`), so smooth renders keep their gradients. All frames must have the
/// same size, at most 65535 x 65535.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let frames: Vec<_> = (0..3u8)
///     .map(|i| image::RgbImage::from_pixel(4, 3, image::Rgb([i * 100, 0, 0])))
///     .collect();
/// let path = dir.path().join("rgb.gif");
/// pictures::write_gif(&path, &frames, std::time::Duration::from_millis(100)).unwrap();
/// assert!(std::fs::metadata(&path).unwrap().len() > 0);
/// ```
pub fn write_gif(path: impl AsRef<Path>, frames: &[RgbImage], delay: Duration) -> Result<()> {
    let path = path.as_ref();
    let first = frames
        .first()
        .ok_or_else(|| Error::invalid_data(path, "an animation needs at least one frame"))?;
    let (w, h) = first.dimensions();
    if w == 0 || h == 0 || w > u16::MAX as u32 || h > u16::MAX as u32 {
        return Err(Error::invalid_data(
            path,
            format!("GIF frames must be 1x1 to 65535x65535, got {w}x{h}"),
        ));
    }
    if let Some((i, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| f.dimensions() != (w, h))
    {
        return Err(Error::invalid_data(
            path,
            format!(
                "all frames must have the same size: frame 0 is {w}x{h}, frame {i} is {}x{}",
                f.width(),
                f.height()
            ),
        ));
    }
    let centis = (delay.as_millis() as f64 / 10.0)
        .round()
        .clamp(1.0, u16::MAX as f64) as u16;
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w as u16, h as u16, &[])
            .map_err(|e| Error::encode(path, e))?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| Error::encode(path, e))?;
        for f in frames {
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, f.as_raw(), QUANT_SPEED);
            frame.delay = centis;
            enc.write_frame(&frame)
                .map_err(|e| Error::encode(path, e))?;
        }
    }
    write_atomic(path, &bytes)
}

/// Like [`write_gif`], for f32 frames, each `[height, width, 3]` in `[0, 1]` (converted as
/// [`rgb_f32_to_image`] does: clamped, NaN/Inf refused with an error naming the frame).
pub fn write_gif_f32(
    path: impl AsRef<Path>,
    frames: &[&[f32]],
    width: usize,
    height: usize,
    delay: Duration,
) -> Result<()> {
    let path = path.as_ref();
    let images = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            rgb_f32_to_image(f, width, height).map_err(|e| match e {
                Error::InvalidInput { reason } => {
                    Error::invalid_data(path, format!("frame {i}: {reason}"))
                }
                other => other,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    write_gif(path, &images, delay)
}
