//! The demo on the built-in procedural scene (`nerf demo`): the fast preset trained at
//! [`SIZE`] x [`SIZE`] pixels for [`ITERS`] steps (about 40 s on 2 cores), scored on the
//! held-out views (PSNR, and the rendered depth against the scene's exact depth maps), the test
//! orbit rendered as `rgb.gif` and `depth.gif`, and the mesh of its density as `mesh.ply`.
//!
//! Why this model: on this scene the fast preset at 128 pixels (then 2^17 entries a level and
//! 64-wide networks) reached 35.4 dB on the held-out views in 400 steps (40.7 s of training on
//! an AMD EPYC, AVX2), its depth within 3.5 % of the exact depth range. The preset now sizes
//! itself for the scene (2^15 entries, 32 wide: `nerf::fast::FastConfig::for_scene`), whose
//! steps cost about 0.7 of those, so the demo takes 550 steps for about the same seconds
//! (400 steps of the smaller model reached 32.4 dB). The spec preset's smaller
//! model (`nerf::NerfConfig::builtin_scene`, the demo before) reached 30.7 dB at 64 pixels in
//! 200 s; the fast preset's cost a step hardly grows with the image size (it samples a fixed
//! number of points a step), so the larger picture is nearly free.

use std::path::Path;

use anyhow::{Context, Result};
use nerf::Model;
use serde::Serialize;

use crate::engine::Progress;
use crate::video::{self, Video, VideoOptions};
use crate::views;

/// Frames a second of the orbit GIFs (80 ms a frame).
const ORBIT_FPS: f64 = 12.5;

/// The demo's image size (square), pixels.
pub const SIZE: u32 = 128;

/// The demo's training steps.
pub const ITERS: u64 = 550;

/// Nodes per axis of the demo's mesh.
pub const MESH_RESOLUTION: usize = 192;

/// The built-in scene at `size` x `size` pixels and its DATA name (`builtin:procedural`, or
/// `builtin:procedural:N` at a size other than the default). Errors: a size outside 16..=512.
pub fn scene(size: u32) -> Result<(String, scene::ProceduralScene)> {
    anyhow::ensure!(
        (16..=512).contains(&size),
        "--size must be in 16..=512, got {size}"
    );
    let options = scene::ProceduralOptions::default();
    let name = if size == options.width {
        crate::data::BUILTIN.to_string()
    } else {
        format!("{}:{size}", crate::data::BUILTIN)
    };
    let options = scene::ProceduralOptions {
        width: size,
        height: size,
        ..options
    };
    Ok((name, scene::procedural_scene(&options)?))
}

/// The demo's step budget: `iters` (default [`ITERS`]), none when it trains for `minutes`.
fn steps(iters: Option<u64>, minutes: Option<f64>) -> Option<u64> {
    minutes.is_none().then(|| iters.unwrap_or(ITERS))
}

/// The demo run's `config.json`: the fast preset on the built-in scene `name` (with `val`
/// validation views), `iters` steps (default [`ITERS`]) unless `minutes` is given.
pub fn run_config(
    name: &str,
    iters: Option<u64>,
    minutes: Option<f64>,
    eval_every: u64,
    val: usize,
    params: usize,
    fast: nerf::fast::FastConfig,
) -> crate::nerf_run::RunConfig {
    crate::nerf_run::RunConfig {
        command: "demo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        data: crate::data::DataInfo {
            path: name.into(),
            options: crate::data::DataOptions::default(),
        },
        preset: crate::nerf_run::Preset::Fast,
        iters: steps(iters, minutes),
        minutes,
        eval_every: Some(eval_every),
        eval_views: val,
        eval_seconds: Vec::new(),
        params,
        nerf: None,
        fast: Some(fast),
    }
}

/// What the demo prints at the end: its scores, the mesh (or why there is none) and the files
/// written to `out`.
pub fn report(
    s: &DemoSummary,
    mesh: &std::result::Result<crate::export::MeshReport, crate::export::NoSurface>,
    out: &Path,
) -> Vec<String> {
    let mut lines = vec![format!(
        "demo: validation PSNR {:.2} dB over {} held-out views; depth MAE {:.4} ({:.2}% of the \
         exact depth range {:.2}) on {} pixels with opacity > 0.9",
        s.val_psnr,
        s.val_views,
        s.depth_mae,
        100.0 * s.depth_mae_fraction,
        s.depth_range,
        s.depth_pixels
    )];
    let file = match mesh {
        Ok(m) => {
            lines.push(format!(
                "mesh: {} triangles at density {} on {}^3 nodes",
                m.mesh.len(),
                m.options.threshold,
                m.options.resolution
            ));
            " mesh.ply"
        }
        Err(none) => {
            lines.push(format!("note: no mesh.ply: {none}"));
            ""
        }
    };
    lines.push(format!(
        "wrote {}: rgb.gif depth.gif{file} demo.json and the training run's files",
        out.display()
    ));
    lines
}

/// The demo's trainer on `built` (the built-in scene at some size, named `name`): the fast
/// preset's defaults for the scene and for a run of `iters` steps (default [`ITERS`]) or
/// `minutes`, with `seed` (default 0).
pub fn trainer(
    built: &scene::ProceduralScene,
    name: &Path,
    seed: Option<u64>,
    iters: Option<u64>,
    minutes: Option<f64>,
) -> Result<(nerf::fast::FastTrainer, nerf::fast::FastConfig)> {
    let budget = nerf::fast::TrainingBudget::of_run(steps(iters, minutes), minutes);
    let overrides = crate::settings::Overrides {
        seed,
        ..Default::default()
    };
    crate::nerf_run::new_fast_trainer(
        &overrides,
        &built.dataset,
        name,
        &crate::data::DataOptions::default(),
        budget,
    )
}

/// Writes the mesh of `model`'s density to `out/mesh.ply` ([`crate::export::export_mesh`] at
/// [`MESH_RESOLUTION`] nodes a side and the default threshold); `Ok(Err(..))` when the model
/// has no surface yet (a short run), which is not a failure of the demo.
pub fn write_mesh(
    model: &Model,
    out: &Path,
) -> Result<std::result::Result<crate::export::MeshReport, crate::export::NoSurface>> {
    let aabb = crate::export::mesh_box(model, None)?;
    let options = crate::export::MeshOptions {
        resolution: MESH_RESOLUTION,
        threshold: crate::export::MeshOptions::DEFAULT_THRESHOLD,
    };
    match crate::export::export_mesh(model, aabb, options, &out.join("mesh.ply"), &mut |_, _| {}) {
        Ok(m) => Ok(Ok(m)),
        Err(e) => match e.downcast_ref::<crate::export::NoSurface>() {
            Some(n) => Ok(Err(*n)),
            None => Err(e),
        },
    }
}

/// What `demo.json` records.
#[derive(Serialize, Debug, Clone)]
pub struct DemoSummary {
    /// Mean validation PSNR over the held-out views, dB.
    pub val_psnr: f64,
    /// Held-out views.
    pub val_views: usize,
    /// Mean absolute error of the rendered depth against the exact depth, over pixels of opacity > 0.9.
    pub depth_mae: f64,
    /// The range of the exact depth over those pixels.
    pub depth_range: f64,
    /// `depth_mae / depth_range`.
    pub depth_mae_fraction: f64,
    /// Pixels the depth error is taken over.
    pub depth_pixels: usize,
    /// Training seconds.
    pub training_seconds: f64,
    /// Steps trained.
    pub steps: u64,
    /// Parameters of the model.
    pub params: usize,
}

/// Scores `model` on the held-out views of the built-in scene `built`: PSNR, and depth against
/// the exact depth maps; with the training's `training_seconds` and `steps`, `demo.json`'s
/// record.
pub fn evaluate(
    model: &Model,
    built: &scene::ProceduralScene,
    training_seconds: f64,
    steps: u64,
) -> Result<DemoSummary> {
    // Depth of the held-out views against the exact depth maps.
    let val = built
        .dataset
        .val
        .as_ref()
        .context("the built-in scene has val views")?;
    let (mut abs_sum, mut count, mut lo, mut hi) = (0.0f64, 0usize, f32::INFINITY, 0.0f32);
    let mut psnr_sum = 0.0;
    let pixels = val.pixels_per_image();
    for i in 0..val.len() {
        let v = views::eval_view(model, val, i)?;
        psnr_sum += v.psnr;
        let exact = &built.val_depth[i * pixels..(i + 1) * pixels];
        let depth = v.image.rays.normalized_depth();
        for ((&d, &e), &a) in depth.iter().zip(exact).zip(&v.image.rays.opacity) {
            if a > 0.9 && e.is_finite() {
                abs_sum += (d as f64 - e as f64).abs();
                count += 1;
                lo = lo.min(e);
                hi = hi.max(e);
            }
        }
    }
    let mae = if count > 0 {
        abs_sum / count as f64
    } else {
        f64::NAN
    };
    let range = (hi - lo) as f64;
    let summary = DemoSummary {
        val_psnr: psnr_sum / val.len() as f64,
        val_views: val.len(),
        depth_mae: mae,
        depth_range: range,
        depth_mae_fraction: mae / range,
        depth_pixels: count,
        training_seconds,
        steps,
        params: model.num_params(),
    };
    Ok(summary)
}

/// Renders the test orbit of the built-in scene into `out` as `rgb.gif` and `depth.gif` (one
/// depth range over the whole video: [`video::render_video`] without the frames' files);
/// `progress` hears each frame.
pub fn write_orbit(
    model: &Model,
    built: &scene::ProceduralScene,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Video> {
    let val = built
        .dataset
        .val
        .as_ref()
        .context("the built-in scene has val views")?;
    let options = VideoOptions {
        depth: true,
        pngs: false,
        fps: ORBIT_FPS,
        depth_scale: None,
    };
    video::render_video(
        model,
        video::Cameras::Split(val),
        &built.dataset.test_poses,
        0,
        out,
        options,
        progress,
    )
}
