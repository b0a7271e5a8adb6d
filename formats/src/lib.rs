//! The file formats of a training run, each file written atomically (temp file, fsync,
//! rename) so a run killed at any moment never leaves a half-written file, and the one image
//! decoder of the workspace:
//!
//! | file | functions |
//! | --- | --- |
//! | `config.json` | [`write_json_atomic`] |
//! | `metrics.csv` | [`MetricsWriter`] (header once, one unbuffered row per call, append on resume), [`read_metrics`] |
//! | `final.png`, depth maps | [`save_rgb_png`] (f32 `[h, w, 3]` in `[0, 1]`, NaN refused), [`save_grey_f32_png`], [`save_png`] |
//! | raw depth and opacity | [`write_npy_f32`] (float32 `.npy`, NaN refused), [`save_grey16_png`] (16-bit grey PNG) |
//! | `checkpoint.safetensors` | [`save_checkpoint`], [`load_checkpoint`] (validates names, shapes, dtype, finiteness) |
//! | `rays.ply`, `points.ply` | [`Geometry`], [`write_ply`] (camera frustums, rays, sample points, point clouds) |
//! | `mesh.ply`, `mesh.obj` | [`ColouredMesh`], [`write_mesh`] (binary PLY with a face list, or OBJ with vertex colours) |
//! | input PNG / JPEG | [`decode_image_bytes`] (size checked from the header against [`MAX_IMAGE_PIXELS`] first; the stored [`PixelFormat`] reported) |
//!
//! Pictures drawn with fonts (charts, captioned strips, GIFs, top views) are in the
//! `pictures` crate, which writes through this one.
//!
//! Every error is an [`Error`] whose message names the file and what went wrong, e.g.
//! `cannot write runs/x/final.png: permission denied` (the decoder's [`DecodeError`] leaves
//! naming the file to its caller, who may hold only bytes).
//!
//! ```
//! use formats::*;
//! let dir = tempfile::tempdir().unwrap();
//! let run = dir.path().join("runs/fox");
//! ensure_dir(&run).unwrap();
//! write_json_atomic(run.join("config.json"), &serde_json::json!({"iters": 2})).unwrap();
//!
//! let mut metrics = MetricsWriter::create(run.join("metrics.csv"), &["step", "psnr"]).unwrap();
//! let mut frames = Vec::new();
//! for step in 1..=2 {
//!     let psnr = 20.0 + step as f64;
//!     metrics.write_row(&[step as f64, psnr]).unwrap();
//!     let rgb = vec![0.25 * step as f32; 4 * 3 * 3]; // a 4 x 3 render, [h, w, 3]
//!     frames.push(rgb_f32_to_image(&rgb, 3, 4).unwrap());
//! }
//! save_png(run.join("final.png"), frames.last().unwrap()).unwrap();
//! assert_eq!(read_metrics(run.join("metrics.csv")).unwrap().rows.len(), 2);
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
mod checkpoint;
mod csv;
mod decode;
mod error;
mod mesh;
mod npy;
mod ply;
mod png;

pub use crate::atomic::{ensure_dir, write_atomic, write_json_atomic};
pub use crate::checkpoint::{
    load_checkpoint, load_checkpoint_any, load_checkpoint_metadata, save_checkpoint, Checkpoint,
    Tensor, TensorRef, CONFIG_KEY,
};
pub use crate::csv::{read_metrics, Metrics, MetricsWriter};
pub use crate::decode::{
    decode_image_bytes, image_size, DecodeError, DecodedImage, PixelFormat, MAX_IMAGE_PIXELS,
};
pub use crate::error::{Error, Result};
pub use crate::mesh::{mesh_obj_text, mesh_ply_bytes, write_mesh, ColouredMesh};
pub use crate::npy::{npy_f32_bytes, write_npy_f32};
pub use crate::ply::{ply_bytes, write_ply, Frustum, Geometry, PlyFormat, Point, Segment};
pub use crate::png::{
    finite_range, grey_f32_to_image, rgb_f32_to_image, save_grey16_png, save_grey_f32_png,
    save_grey_png, save_png, save_rgb_png,
};
pub use ::image::{GrayImage, RgbImage};
