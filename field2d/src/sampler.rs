//! The seeded pixel sampler: each step a batch of pixels drawn uniformly with replacement,
//! their normalised coordinates and their colours.
//!
//! # Coordinates
//! Pixel (column `u`, row `v`) of a `w x h` image has its centre at `(u + 0.5, v + 0.5)`
//! (the workspace convention), normalised to the unit square:
//!
//! ```text
//! x = (u + 0.5) / w,   y = (v + 0.5) / h,   both in (0, 1)
//! ```
//!
//! so `x` runs along a row (left to right) and `y` down the image; a coordinate row is
//! `[x, y]`. The inverse is `u = floor(x w)`, `v = floor(y h)` ([`pixel_at`]).

use rand::distributions::{Distribution, Uniform};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::Error;
use crate::target::Target;

/// The normalised centre `[x, y] = [(u + 0.5) / w, (v + 0.5) / h]` of pixel (column `u`,
/// row `v`) of a `width x height` image (see the [module docs](self)).
pub fn pixel_center(u: u32, v: u32, width: u32, height: u32) -> [f32; 2] {
    [
        (u as f32 + 0.5) / width as f32,
        (v as f32 + 0.5) / height as f32,
    ]
}

/// The pixel (column, row) that contains the normalised coordinate `(x, y)`:
/// `(floor(x w), floor(y h))`, with `x = 1` or `y = 1` (the far edges) in the last column or
/// row. The inverse of [`pixel_center`].
///
/// ```
/// use field2d::{pixel_at, pixel_center};
/// let [x, y] = pixel_center(3, 1, 8, 4); // (3.5 / 8, 1.5 / 4) = (0.4375, 0.375)
/// assert_eq!((x, y), (0.4375, 0.375));
/// assert_eq!(pixel_at(x, y, 8, 4)?, (3, 1));
/// # Ok::<(), field2d::Error>(())
/// ```
///
/// Errors: a coordinate outside [0, 1] or not finite, or an empty image.
pub fn pixel_at(x: f32, y: f32, width: u32, height: u32) -> Result<(u32, u32), Error> {
    if width == 0 || height == 0 {
        return Err(Error::EmptyImage { width, height });
    }
    if !((0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y)) {
        return Err(Error::CoordinateOutOfRange { x, y });
    }
    let u = ((x as f64 * width as f64).floor() as u32).min(width - 1);
    let v = ((y as f64 * height as f64).floor() as u32).min(height - 1);
    Ok((u, v))
}

/// Draws batches of `batch` pixels, each uniformly over all `w * h` pixels and independently
/// (with replacement), from a [`ChaCha8Rng`]; writes their flat indices `v * w + u`, their
/// coordinates `[batch, 2]` and their colours `[batch, 3]` into buffers allocated once.
///
/// ```
/// use field2d::{PixelSampler, Target};
/// let target = Target::from_data(2, 1, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0])?;
/// let mut s = PixelSampler::new(2, 1, 4, 7)?;
/// let batch = s.sample(&target)?;
/// assert_eq!((batch.coords.len(), batch.colors.len()), (8, 12));
/// // The left pixel's centre is at x = 0.25 and it is black; the right one's at 0.75, white.
/// for (xy, rgb) in batch.coords.chunks(2).zip(batch.colors.chunks(3)) {
///     assert_eq!(rgb[0], if xy[0] < 0.5 { 0.0 } else { 1.0 });
/// }
/// # Ok::<(), field2d::Error>(())
/// ```
#[derive(Clone, Debug)]
pub struct PixelSampler {
    width: u32,
    height: u32,
    rng: ChaCha8Rng,
    pixels: Uniform<usize>,
    indices: Vec<usize>,
    coords: Vec<f32>,
    colors: Vec<f32>,
}

/// One batch drawn by [`PixelSampler::sample`] (views into the sampler's buffers).
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    /// Flat pixel indices `v * w + u`: \[batch\].
    pub indices: &'a [usize],
    /// Normalised coordinates `[x, y]`: [batch, 2].
    pub coords: &'a [f32],
    /// Colours in [0, 1]: [batch, 3].
    pub colors: &'a [f32],
}

impl PixelSampler {
    /// A sampler of `batch` pixels a step over a `width x height` image, seeded with
    /// `ChaCha8Rng::seed_from_u64(seed)`.
    ///
    /// Errors: an empty image, `batch == 0`.
    pub fn new(width: u32, height: u32, batch: usize, seed: u64) -> Result<PixelSampler, Error> {
        PixelSampler::from_rng(width, height, batch, ChaCha8Rng::seed_from_u64(seed))
    }

    /// A sampler drawing from the given generator.
    ///
    /// Errors: an empty image, `batch == 0`.
    pub fn from_rng(
        width: u32,
        height: u32,
        batch: usize,
        rng: ChaCha8Rng,
    ) -> Result<PixelSampler, Error> {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        if batch == 0 {
            return Err(Error::config("batch", ">= 1", 0));
        }
        let n = width as usize * height as usize;
        Ok(PixelSampler {
            width,
            height,
            rng,
            pixels: Uniform::new(0, n),
            indices: vec![0; batch],
            coords: vec![0.0; 2 * batch],
            colors: vec![0.0; 3 * batch],
        })
    }

    /// Pixels per batch.
    pub fn batch(&self) -> usize {
        self.indices.len()
    }

    /// Draws the next batch from `target` (which must have the sampler's size), overwriting
    /// the previous one. No allocation.
    ///
    /// Errors: a target of another size.
    pub fn sample(&mut self, target: &Target) -> Result<Batch<'_>, Error> {
        if (target.width(), target.height()) != (self.width, self.height) {
            return Err(Error::config(
                "the sampled target's size",
                format!("{}x{} (the sampler's)", self.width, self.height),
                format!("{}x{}", target.width(), target.height()),
            ));
        }
        let w = self.width as usize;
        let (wf, hf) = (self.width as f32, self.height as f32);
        let data = target.data();
        for ((i, xy), rgb) in self
            .indices
            .iter_mut()
            .zip(self.coords.chunks_exact_mut(2))
            .zip(self.colors.chunks_exact_mut(3))
        {
            let p = self.pixels.sample(&mut self.rng);
            *i = p;
            let (u, v) = (p % w, p / w);
            xy[0] = (u as f32 + 0.5) / wf;
            xy[1] = (v as f32 + 0.5) / hf;
            rgb.copy_from_slice(&data[3 * p..3 * p + 3]);
        }
        Ok(self.batch_view())
    }

    /// The last batch drawn (zeros before the first [`PixelSampler::sample`]).
    pub fn batch_view(&self) -> Batch<'_> {
        Batch {
            indices: &self.indices,
            coords: &self.coords,
            colors: &self.colors,
        }
    }
}
