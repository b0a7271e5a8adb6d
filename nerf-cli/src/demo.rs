//! `nerf demo`: everything on the built-in procedural scene, with no download: train a NeRF
//! sized for the scene, evaluate it on the held-out views (PSNR, and depth against the exact
//! depth maps), and render the test orbit as `rgb.gif` and `depth.gif`.
//!
//! The model is [`NerfConfig::builtin_scene`]: its docs say how it is sized for the scene
//! and why.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use nerf::{NerfConfig, RenderedImage};
use serde::Serialize;

use crate::data::{self, DataArgs, DataInfo};
use crate::train::{self, LoopOptions, Preset, RunConfig};
use crate::trainer::AnyTrainer;
use crate::{progress, run_dir};

/// Training steps of the demo when neither `--iters` nor `--minutes` is given.
pub const DEFAULT_ITERS: u64 = 800;
/// How long each GIF frame shows.
const GIF_DELAY: Duration = Duration::from_millis(80);

/// Arguments of `nerf demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run directory.
    #[arg(long, value_name = "DIR", default_value = "runs/demo")]
    pub out: PathBuf,
    /// Training steps [default: 800].
    #[arg(long, value_name = "N", conflicts_with = "minutes")]
    pub iters: Option<u64>,
    /// Train for this many minutes instead.
    #[arg(long, value_name = "M")]
    pub minutes: Option<f64>,
    /// Evaluate every N steps (0: only at the end).
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub eval_every: u64,
    /// Seed of the initialisation and of the ray draws [default: 0, or the next seed whose
    /// density head is alive].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Image size of the built-in scene (square), in pixels.
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub size: u32,
}

/// What `demo.json` records.
#[derive(Serialize)]
struct DemoSummary {
    val_psnr: f64,
    val_views: usize,
    depth_mae: f64,
    depth_range: f64,
    depth_mae_fraction: f64,
    depth_pixels: usize,
    training_seconds: f64,
    steps: u64,
    params: usize,
}

/// Runs `nerf demo`.
pub fn run(args: &Args) -> Result<()> {
    if let Some(m) = args.minutes {
        if !(m.is_finite() && m > 0.0) {
            anyhow::bail!("--minutes must be finite and > 0, got {m}");
        }
    }
    if args.iters == Some(0) {
        anyhow::bail!("--iters must be >= 1, got 0");
    }
    if !(16..=512).contains(&args.size) {
        anyhow::bail!("--size must be in 16..=512, got {}", args.size);
    }
    let options = scene::ProceduralOptions::default();
    let name = if args.size == options.width {
        data::BUILTIN.to_string()
    } else {
        format!("{}:{}", data::BUILTIN, args.size)
    };
    let options = scene::ProceduralOptions {
        width: args.size,
        height: args.size,
        ..options
    };
    let built = scene::procedural_scene(&options)?;
    let config = NerfConfig::builtin_scene(args.seed.unwrap_or(0));
    let trainer = train::live_spec_trainer(config, &built.dataset.train, args.seed.is_some())?;
    let config = trainer.config().clone();
    let trainer = AnyTrainer::Spec(trainer);
    let val_len = built.dataset.val.as_ref().map_or(0, |v| v.len());
    let rc = RunConfig {
        command: "demo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        data: DataInfo {
            path: PathBuf::from(name),
            options: DataArgs::default(),
        },
        preset: Preset::Spec,
        iters: if args.minutes.is_some() {
            None
        } else {
            Some(args.iters.unwrap_or(DEFAULT_ITERS))
        },
        minutes: args.minutes,
        eval_every: Some(args.eval_every),
        eval_views: val_len,
        eval_seconds: Vec::new(),
        params: trainer.num_params(),
        nerf: Some(config),
        fast: None,
    };
    run_dir::create(&args.out)?;
    let outcome = train::train(
        trainer,
        &built.dataset,
        &rc,
        &LoopOptions::default(),
        &args.out,
    )?;
    let model = outcome.trainer.model()?;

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
        let v = data::eval_view(&model, val, i)?;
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
        training_seconds: outcome.seconds,
        steps: outcome.trainer.step_count(),
        params: model.num_params(),
    };
    artifacts::write_json_atomic(args.out.join("demo.json"), &summary)?;

    // The test orbit.
    let k = *val.intrinsics();
    let poses = &built.dataset.test_poses;
    let bar = progress::frames(poses.len() as u64);
    let mut frames: Vec<RenderedImage> = Vec::with_capacity(poses.len());
    for pose in poses {
        let rays = data::pose_rays(val, pose)?;
        frames.push(model.render_image_rays(k.width(), k.height(), &rays)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    write_orbit(&args.out, &frames)?;
    println!(
        "demo: validation PSNR {:.2} dB over {} held-out views; depth MAE {:.4} ({:.2}% of the exact depth range {:.2}) on {} pixels with opacity > 0.9",
        summary.val_psnr,
        summary.val_views,
        summary.depth_mae,
        100.0 * summary.depth_mae_fraction,
        summary.depth_range,
        summary.depth_pixels
    );
    println!(
        "wrote {}: rgb.gif depth.gif demo.json and the training run's files",
        args.out.display()
    );
    Ok(())
}

/// `rgb.gif` and `depth.gif` (one depth range over the whole video: near = dark, far = light).
fn write_orbit(out: &Path, frames: &[RenderedImage]) -> Result<()> {
    let rgb: Vec<artifacts::RgbImage> = frames
        .iter()
        .map(|f| artifacts::rgb_f32_to_image(&f.rays.rgb, f.width as usize, f.height as usize))
        .collect::<std::result::Result<_, _>>()?;
    artifacts::write_gif(out.join("rgb.gif"), &rgb, GIF_DELAY)?;
    let range = data::depth_range(frames);
    let depth: Vec<artifacts::RgbImage> = frames
        .iter()
        .map(|f| data::depth_image(f, range))
        .collect::<Result<_>>()?;
    artifacts::write_gif(out.join("depth.gif"), &depth, GIF_DELAY)?;
    Ok(())
}
