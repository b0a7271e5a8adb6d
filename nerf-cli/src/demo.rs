//! `nerf demo`: everything on the built-in procedural scene, with no download: train the fast
//! preset on it, evaluate it on the held-out views (PSNR, and depth against the exact depth
//! maps), render the test orbit as `rgb.gif` and `depth.gif`, and mesh it (`mesh.ply`). Why
//! this model and size: [`session::demo`].

use std::path::PathBuf;

use anyhow::Result;
use session::data::{DataInfo, DataOptions};
use session::demo::{ITERS, SIZE};
use session::nerf_run::{LoopOptions, NerfTrainer, Preset, RunConfig};

use crate::{progress, train};

/// Arguments of `nerf demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run directory.
    #[arg(long, value_name = "DIR", default_value = "runs/demo")]
    pub out: PathBuf,
    /// Training steps [default: 400].
    #[arg(long, value_name = "N", conflicts_with = "minutes")]
    pub iters: Option<u64>,
    /// Train for this many minutes instead.
    #[arg(long, value_name = "M")]
    pub minutes: Option<f64>,
    /// Evaluate every N steps (0: only at the end).
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub eval_every: u64,
    /// Seed of the initialisation and of the ray draws [default: 0].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Image size of the built-in scene (square), in pixels.
    #[arg(long, value_name = "N", default_value_t = SIZE)]
    pub size: u32,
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
        session::data::BUILTIN.to_string()
    } else {
        format!("{}:{}", session::data::BUILTIN, args.size)
    };
    let options = scene::ProceduralOptions {
        width: args.size,
        height: args.size,
        ..options
    };
    let built = scene::procedural_scene(&options)?;
    let val_len = built.dataset.val.as_ref().map_or(0, |v| v.len());
    let rc = |params: usize, fast: nerf::fast::FastConfig| RunConfig {
        command: "demo".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        data: DataInfo {
            path: PathBuf::from(&name),
            options: DataOptions::default(),
        },
        preset: Preset::Fast,
        iters: if args.minutes.is_some() {
            None
        } else {
            Some(args.iters.unwrap_or(ITERS))
        },
        minutes: args.minutes,
        eval_every: Some(args.eval_every),
        eval_views: val_len,
        eval_seconds: Vec::new(),
        params,
        nerf: None,
        fast: Some(fast),
    };
    let (mut trainer, fast) = session::run_dir::create_then(&args.out, || {
        session::demo::trainer(&built, std::path::Path::new(&name), args.seed)
    })?;
    let rc = rc(trainer.field().num_params(), fast);
    let seconds = train::train(
        &mut trainer,
        &built.dataset,
        &rc,
        &LoopOptions::default(),
        &args.out,
    )?;
    let model = trainer.model()?;

    let summary = session::demo::evaluate(&model, &built, seconds, trainer.step_count())?;
    formats::write_json_atomic(args.out.join("demo.json"), &summary)?;
    let poses = built.dataset.test_poses.len();
    let bar = progress::StepBar(progress::frames(poses as u64));
    let orbit = session::demo::write_orbit(&model, &built, &args.out, &bar);
    bar.0.finish_and_clear();
    orbit?;
    let mesh = session::demo::write_mesh(&model, &args.out)?;
    println!(
        "demo: validation PSNR {:.2} dB over {} held-out views; depth MAE {:.4} ({:.2}% of the exact depth range {:.2}) on {} pixels with opacity > 0.9",
        summary.val_psnr,
        summary.val_views,
        summary.depth_mae,
        100.0 * summary.depth_mae_fraction,
        summary.depth_range,
        summary.depth_pixels
    );
    let mesh = match mesh {
        Ok(m) => {
            println!(
                "mesh: {} triangles at density {} on {}^3 nodes",
                m.mesh.len(),
                m.options.threshold,
                m.options.resolution
            );
            " mesh.ply"
        }
        Err(none) => {
            println!("note: no mesh.ply: {none}");
            ""
        }
    };
    println!(
        "wrote {}: rgb.gif depth.gif{mesh} demo.json and the training run's files",
        args.out.display()
    );
    Ok(())
}
