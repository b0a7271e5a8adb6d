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
//! - [`fast`]: the fast preset, Instant-NGP's model (hash grid, tiny networks, occupancy grid,
//!   early termination) with its trainer, renderer and checkpoints; [`Model`] and
//!   [`load_model`] render a checkpoint of either kind.
//!
//! # Speed, memory, accuracy
//! On the 2-core AMD EPYC Zen 3 machine (AVX2 + FMA kernels, 2026-12-17, idle): the spec step
//! at 10,000 rays x 64 samples takes 14.2 s (median of 5; PyTorch 2.15 in the same session:
//! 30.8 s, 9.3 GB), 0.77 of the AVX2 FMA probe, 1.32 GB peak; the fast preset 0.087 s a step,
//! 29.5 dB on lego's validation views after 60 s, 0.20 s a 200x200 frame (the README's
//! "Speed on every CPU" table, `benches/torch/compare.sh`).
//!
//! On the Intel Sapphire Rapids machine (AVX-512, 2026-12-13, quiet, before the AVX2 kernels):
//! - `cargo bench -p benches --bench nerf_step`: the spec step at 10,000 rays x 64 samples
//!   (chunks of 1,024 rays) takes 10.2 s (median of 5; PyTorch on this machine kind: 24.2 s)
//!   with 1.32 GB peak resident memory (PyTorch: 9.0 GB); at 1,024 rays 1.08 s (PyTorch: 3.0 s).
//!   That is about 219 GFLOP/s, 0.51 of the FMA probe of the same run.
//! - Rendering a 200x200 spec view (64 samples a ray) takes about 15.6 s (PyTorch: 40.5 s).
//! - Lego 200x200, batch 1,024, lr 5e-4, seed 1: validation PSNR over the 10 val views 16.55 /
//!   18.96 / 19.58 dB after 100 / 200 / 300 steps (PyTorch: 16.5 / 18.6 / 19.5).
//!
//! # A dead start
//! With ReLU density, the head's pre-activation at initialisation is nearly constant over the
//! scene (the trunk's output depends little on x at PyTorch's default initialisation), so for
//! some seeds it is negative everywhere: every density is 0, every compositing weight is 0, so
//! neither the density nor the colour gets any gradient and the parameters never change (6 of
//! 20 seeds of the spec model on the built-in scene: `docs/stability.md`, finding 3a). `nerf
//! train` never trains such a start (without `--seed` it moves on to the next seed) and warns
//! about a nearly dead one;
//! [`DensityActivation::Softplus`] and [`DensityActivation::ShiftedSoftplus`] cannot start
//! dead.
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
pub mod fast;
mod field;
mod memory;
mod model;
mod render;
mod train;

pub use config::{DensityActivation, ModelConfig, NerfConfig, RenderConfig, TrainConfig};
pub use error::{Error, Result};
pub use field::{FieldGrads, RadianceField, Workspace};
pub use memory::keep_freed_memory;
pub use model::{load_model, LoadedModel, Model};
pub use render::{
    render_image, render_image_rays, render_rays, render_rays_with_progress, RenderedImage,
    RenderedRays,
};
pub use train::{Snapshot, StepStats, TrainRays, Trainer};
