//! The files a training run writes, each written atomically (temp file, fsync, rename) so a
//! run killed at any moment never leaves a half-written file:
//!
//! | file | functions |
//! | --- | --- |
//! | `config.json` | [`write_json_atomic`] |
//! | `metrics.csv` | [`MetricsWriter`] (header once, one unbuffered row per call, append on resume), [`read_metrics`] |
//! | `final.png`, depth maps | [`save_rgb_png`] (f32 `[h, w, 3]` in `[0, 1]`, NaN refused), [`save_grey_f32_png`] |
//! | `progress.png` | [`hstack`] / [`grid`] with captions in the embedded DejaVu Sans |
//! | `progress.gif`, `rgb.gif` | [`write_gif`], [`write_gif_f32`] (NeuQuant colours, loops forever) |
//! | `psnr.svg` + `psnr.png` | [`Chart`], [`save_chart`]; sweeps: [`pareto_chart`], [`pareto_front`], [`smallest_within`] |
//! | `checkpoint.safetensors` | [`save_checkpoint`], [`load_checkpoint`] (validates names, shapes, dtype, finiteness) |
//!
//! Every error is an [`Error`] whose message names the file and what went wrong, e.g.
//! `cannot write runs/x/final.png: permission denied`.
//!
//! ```
//! use artifacts::*;
//! let dir = tempfile::tempdir().unwrap();
//! let run = dir.path().join("runs/fox");
//! ensure_dir(&run).unwrap();
//! write_json_atomic(run.join("config.json"), &serde_json::json!({"iters": 2})).unwrap();
//!
//! let mut metrics = MetricsWriter::create(run.join("metrics.csv"), &["step", "psnr"]).unwrap();
//! let mut curve = Vec::new();
//! let mut frames = Vec::new();
//! for step in 1..=2 {
//!     let psnr = 20.0 + step as f64;
//!     metrics.write_row(&[step as f64, psnr]).unwrap();
//!     curve.push((step as f64, psnr));
//!     let rgb = vec![0.25 * step as f32; 4 * 3 * 3]; // a 4 x 3 render, [h, w, 3]
//!     frames.push(rgb_f32_to_image(&rgb, 3, 4).unwrap());
//! }
//! save_png(run.join("final.png"), frames.last().unwrap()).unwrap();
//! save_png(run.join("progress.png"), &hstack(&frames, &["step 1", "step 2"]).unwrap()).unwrap();
//! write_gif(run.join("progress.gif"), &frames, std::time::Duration::from_millis(200)).unwrap();
//! let chart = Chart::new("fox", "step", "PSNR (dB)").with_series(Series::line("train", curve));
//! save_chart(&chart, run.join("psnr")).unwrap();
//!
//! let w = [0.5f32; 6];
//! save_checkpoint(run.join("checkpoint.safetensors"),
//!                 &[TensorRef { name: "w", shape: &[2, 3], data: &w }],
//!                 &[(CONFIG_KEY, "{}")]).unwrap();
//! let back = load_checkpoint(run.join("checkpoint.safetensors"), &[("w", &[2, 3])]).unwrap();
//! assert_eq!(back.tensors[0].data, w);
//! ```
#![deny(missing_docs)]

mod atomic;
mod chart;
mod checkpoint;
mod csv;
mod error;
mod font;
mod gif;
mod image;
mod pareto;
mod ply;
mod topview;

pub use crate::atomic::{ensure_dir, write_atomic, write_json_atomic};
pub use crate::chart::{
    pareto_chart, render_png, render_svg, save_chart, Chart, LegendPosition, Marker, Series, Style,
    PALETTE,
};
pub use crate::checkpoint::{
    load_checkpoint, load_checkpoint_any, load_checkpoint_metadata, save_checkpoint, Checkpoint,
    Tensor, TensorRef, CONFIG_KEY,
};
pub use crate::csv::{read_metrics, Metrics, MetricsWriter};
pub use crate::error::{Error, Result};
pub use crate::gif::{write_gif, write_gif_f32};
pub use crate::image::{
    finite_range, grey_f32_to_image, grid, hstack, rgb_f32_to_image, save_grey_f32_png,
    save_grey_png, save_png, save_rgb_png,
};
pub use crate::pareto::{dominates, pareto_front, smallest_within};
pub use crate::ply::{ply_bytes, write_ply, Frustum, Geometry, PlyFormat, Point, Segment};
pub use crate::topview::{Background, TopProjection, TopView};
pub use ::image::{GrayImage, RgbImage};
