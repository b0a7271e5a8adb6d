//! The pictures a training run draws, with text set in the embedded DejaVu Sans (no system
//! fonts, so a picture looks the same on every machine), each written atomically through the
//! `formats` crate:
//!
//! | file | functions |
//! | --- | --- |
//! | `progress.png` | [`hstack`] / [`grid`] with captions |
//! | `progress.gif`, `rgb.gif` | [`write_gif`], [`write_gif_f32`] (NeuQuant colours, loops forever) |
//! | `psnr.svg` + `psnr.png` | [`Chart`], [`save_chart`]; sweeps: [`pareto_chart`], [`pareto_front`], [`smallest_within`] |
//! | `top.png` | [`TopView`] of a [`formats::Geometry`] (camera placement seen from above) |
//!
//! Errors are [`formats::Error`]s: each message names the file and what went wrong.
//!
//! ```
//! use formats::{rgb_f32_to_image, save_png};
//! use pictures::*;
//! let dir = tempfile::tempdir().unwrap();
//! let run = dir.path();
//!
//! let mut curve = Vec::new();
//! let mut frames = Vec::new();
//! for step in 1..=2 {
//!     curve.push((step as f64, 20.0 + step as f64));
//!     let rgb = vec![0.25 * step as f32; 4 * 3 * 3]; // a 4 x 3 render, [h, w, 3]
//!     frames.push(rgb_f32_to_image(&rgb, 3, 4).unwrap());
//! }
//! save_png(run.join("progress.png"), &hstack(&frames, &["step 1", "step 2"]).unwrap()).unwrap();
//! write_gif(run.join("progress.gif"), &frames, std::time::Duration::from_millis(200)).unwrap();
//! let chart = Chart::new("fox", "step", "PSNR (dB)").with_series(Series::line("train", curve));
//! save_chart(&chart, run.join("psnr")).unwrap();
//! ```
#![deny(missing_docs)]

mod chart;
mod font;
mod gif;
mod pareto;
mod strip;
mod topview;

pub use crate::chart::{
    pareto_chart, render_png, render_svg, save_chart, Chart, LegendPosition, Marker, Series, Style,
    PALETTE,
};
pub use crate::gif::{write_gif, write_gif_f32};
pub use crate::pareto::{dominates, pareto_front, smallest_within};
pub use crate::strip::{grid, hstack};
pub use crate::topview::{Canvas, TopProjection, TopView};
