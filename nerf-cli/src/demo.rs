//! `nerf demo`: everything on the built-in procedural scene, with no download: train the fast
//! preset on it, evaluate it on the held-out views (PSNR, and depth against the exact depth
//! maps), render the test orbit as `rgb.gif` and `depth.gif`, and mesh it (`mesh.ply`). Why
//! this model and size: [`session::demo`].

use std::path::PathBuf;

use anyhow::Result;
use session::demo::SIZE;
use session::nerf_run::{LoopOptions, NerfTrainer};

use crate::{progress, train};

/// Arguments of `nerf demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run directory.
    #[arg(long, value_name = "DIR", default_value = "runs/demo")]
    pub out: PathBuf,
    /// Training steps [default: session::demo::ITERS, 550].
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
    if let Some(m) = args.minutes.filter(|m| !(m.is_finite() && *m > 0.0)) {
        anyhow::bail!("--minutes must be finite and > 0, got {m}");
    }
    if args.iters == Some(0) {
        anyhow::bail!("--iters must be >= 1, got 0");
    }
    let (name, built) = session::demo::scene(args.size)?;
    let val_len = built.dataset.val.as_ref().map_or(0, |v| v.len());
    let (mut trainer, fast) = session::run_dir::create_then(&args.out, || {
        session::demo::trainer(&built, name.as_ref(), args.seed, args.iters, args.minutes)
    })?;
    let params = trainer.field().num_params();
    let rc = session::demo::run_config(
        &name,
        args.iters,
        args.minutes,
        args.eval_every,
        val_len,
        params,
        fast,
    );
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
    let bar = progress::StepBar(crate::data::views_bar(poses as u64, "frames"));
    let orbit = session::demo::write_orbit(&model, &built, &args.out, &bar);
    bar.0.finish_and_clear();
    orbit?;
    let mesh = session::demo::write_mesh(&model, &args.out)?;
    for line in session::demo::report(&summary, &mesh, &args.out) {
        println!("{line}");
    }
    Ok(())
}
