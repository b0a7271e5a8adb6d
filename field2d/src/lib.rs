//! The 2D neural field: positional encoding + MLP fitted to one photograph.
//!
//! The course's warm-up as a library. A [`Target`] holds the image's colours in [0, 1]; a
//! [`PixelSampler`] draws a seeded batch of pixels a step (coordinates normalised to
//! [0, 1]: pixel (u, v) at `((u + 0.5) / w, (v + 0.5) / h)`, see [`sampler`]); the model
//! [`Field2d`] is `sigmoid(MLP(gamma_L(x, y)))` ([`FieldConfig::spec`]: `L = 10`, Linear 42-256,
//! 256-256, 256-256, 256-3, ReLU between); a [`Trainer`] runs MSE + Adam steps and
//! reconstructs the full image in chunks; [`sweep`] trains a grid of model sizes for the
//! speed-vs-accuracy study (its points go to `pictures::pareto_front` and
//! `pictures::smallest_within` for the charts).
//!
//! # Example
//! A few lines fit any `image::RgbImage` (here a small synthetic one and a small model, so the
//! example runs in a moment):
//!
//! ```
//! use field2d::{FieldConfig, Trainer};
//!
//! let image = image::RgbImage::from_fn(24, 16, |u, v| image::Rgb([(10 * u) as u8, (15 * v) as u8, 128]));
//! let config = FieldConfig::spec().with_width(32).with_batch(256);
//! let mut t = Trainer::new(&image, config)?;
//! let before = t.psnr_full();
//! for _ in 0..100 {
//!     t.step()?;
//! }
//! let out = t.reconstruct(); // [h, w, 3] in (0, 1)
//! assert_eq!(out.len(), 16 * 24 * 3);
//! assert!(t.psnr_full() > before + 5.0);
//! # Ok::<(), field2d::Error>(())
//! ```
//!
//! The course's spec on a photograph (about 0.05 s a step on 2 cores):
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use field2d::{FieldConfig, Target, Trainer};
//!
//! let (target, conversion) = Target::from_dynamic(&image::open("fox.jpg")?)?;
//! if let Some(c) = conversion {
//!     eprintln!("{c}"); // e.g. "converted 16-bit RGBA to 8-bit RGB (alpha dropped)"
//! }
//! let mut t = Trainer::from_target(target, FieldConfig::spec())?;
//! for _ in 0..1000 {
//!     t.step()?;
//! }
//! println!("full-image PSNR {:.2} dB", t.psnr_full());
//! let out = t.reconstruct();
//! # let _ = out; Ok(()) }
//! ```
//!
//! # Speed and memory
//! A step allocates nothing: the sampler, the encoded batch, the MLP's cache, the gradients
//! and `dL/dpred` are buffers sized once. Almost all of a spec step is the MLP's GEMMs
//! (about 8.3 GFLOP forward and backward for 10,000 pixels); sampling, encoding, the loss and
//! Adam take about a millisecond together. The training cache of the spec model is
//! `4 * (42 + 3 * 256 + 3)` bytes = 3.3 kB a pixel, 33 MB at 10,000 pixels; reconstruction
//! works in chunks of about 32,768 pixels (a few MB of scratch besides the result).
//!
//! The benches `field2d_spec_step_10000` and `field2d_reconstruct_540x960`
//! (`cargo bench -p benches --bench field2d`) measure them.
#![deny(missing_docs)]

mod config;
mod error;
mod model;
pub mod sampler;
mod sweep;
mod target;
mod trainer;

pub use config::FieldConfig;
pub use error::Error;
pub use model::{Field2d, Tensor};
pub use sampler::{pixel_at, pixel_center, Batch, PixelSampler};
pub use sweep::{sweep, SweepGrid, SweepPoint};
pub use target::{rgb8_from_colors, Conversion, Target};
pub use trainer::{Snapshot, StepStats, Trainer};

pub use encoding;
pub use image;
pub use mlp;
