//! Neural radiance fields on the CPU, with hand-written gradients.
//!
//! - [`RadianceField`]: the course's model built from the `encoding` and `mlp` crates
//!   (positional encoding of points and view directions, a trunk with a skip, a density head
//!   and a colour branch), its training forward, hand-written backward and inference query.
//! - [`Trainer`]: one step draws rays uniformly over all training pixels, places jittered
//!   stratified samples (`sampling`), composites them (`volume`), and backpropagates the MSE
//!   through compositing and the networks into Adam. The batch runs in chunks of rays whose
//!   gradients accumulate, so memory is that of one chunk.
//! - [`render_image`] / [`render_rays`]: colour, expected depth and opacity in chunks.
//! - [`checkpoint`]: `checkpoint.safetensors` + `config.json`, atomically; resuming restores
//!   the optimisers and the step, and each step's random draws depend on the seed and step
//!   number only, so a resumed run is bit-identical to an uninterrupted one.
//!
//! # Example: a few steps on a tiny field
//! ```
//! use nerf::{ModelConfig, NerfConfig, Trainer};
//! # fn split() -> scene::Split {
//! #     let k = camera::Intrinsics::from_focal(8.0, 8, 8).unwrap();
//! #     let poses: Vec<camera::Pose> = (0..2)
//! #         .map(|i| camera::Pose::look_at([4.0 * (i as f32).cos(), 4.0 * (i as f32).sin(), 1.0], [0.0; 3], [0.0, 0.0, 1.0]).unwrap())
//! #         .collect();
//! #     scene::Split::new(k, poses, vec![0.5; 2 * 64 * 3]).unwrap()
//! # }
//! let mut config = NerfConfig::spec();
//! config.model = ModelConfig { width: 32, depth: 2, skip: None, feature: 16, colour_width: 16, ..ModelConfig::spec() };
//! config.train.batch_rays = 64;
//! config.render.samples = 16;
//! let mut trainer = Trainer::new(config, &split())?;
//! let first = trainer.step()?;
//! for _ in 0..20 { trainer.step()?; }
//! let last = trainer.step()?;
//! assert!(last.loss < first.loss);
//! # Ok::<(), nerf::Error>(())
//! ```
#![deny(missing_docs)]

pub mod checkpoint;
mod config;
mod error;
mod field;
mod render;
mod train;

pub use config::{DensityActivation, ModelConfig, NerfConfig, RenderConfig, TrainConfig};
pub use error::{Error, Result};
pub use field::{FieldGrads, RadianceField, Workspace};
pub use render::{
    render_image, render_image_rays, render_rays, render_rays_with_progress, RenderedImage,
    RenderedRays,
};
pub use train::{view_rays, StepStats, TrainRays, Trainer};
