//! `nerf fit-image IMAGE`: fit a 2D neural field (`field2d`) to one image and write the run
//! directory ([`session::fit`]); with `--sweep`, train a grid of model sizes instead
//! ([`session::size_sweep`]).
//!
//! Everything is validated before anything is written: the flags, then the image, then the
//! run directory (created and checked for writability).

use std::path::PathBuf;

use anyhow::{bail, Result};
use field2d::{FieldConfig, SweepGrid};
use session::fit::{check_config, load_image, Input, DEFAULT_ITERS, DEFAULT_SWEEP_ITERS};
use session::nerf_run::grouped;
use session::run_dir;
use session::size_sweep::{self, label};

use crate::progress;

/// Arguments of `nerf fit-image`.
#[derive(clap::Args, Debug)]
pub struct FitImageArgs {
    /// The image to fit (PNG or JPEG; grayscale, alpha and 16-bit images are converted to
    /// 8-bit RGB, with a note).
    pub image: PathBuf,
    /// Run directory [default: runs/fit-image-STEM for an IMAGE named STEM.png or
    /// STEM.jpg; with --sweep runs/fit-image-STEM-sweep].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Training steps [default: 2000; with --sweep 300 for each config].
    #[arg(long, value_name = "N")]
    pub iters: Option<u64>,
    /// Pixels per training step.
    #[arg(long, value_name = "N", default_value_t = FieldConfig::spec().batch)]
    pub batch: usize,
    /// Adam's learning rate.
    #[arg(long, value_name = "X", default_value_t = FieldConfig::spec().lr,
          allow_negative_numbers = true)]
    pub lr: f32,
    /// Positional-encoding frequencies L (0: the raw coordinate only).
    #[arg(long, value_name = "L", default_value_t = FieldConfig::spec().freqs,
          conflicts_with = "sweep")]
    pub freqs: usize,
    /// Units of each hidden layer.
    #[arg(long, value_name = "W", default_value_t = FieldConfig::spec().width,
          conflicts_with = "sweep")]
    pub width: usize,
    /// Number of linear layers.
    #[arg(long, value_name = "D", default_value_t = FieldConfig::spec().depth,
          conflicts_with = "sweep")]
    pub depth: usize,
    /// Seed of the initialisation and of the pixel sampler.
    #[arg(long, value_name = "S", default_value_t = FieldConfig::spec().seed)]
    pub seed: u64,
    /// Train a grid of model sizes (frequencies 0, 4, 10; widths 32 to 256; depths 2 to 4)
    /// for --iters steps each and chart PSNR against seconds and against parameters.
    #[arg(long)]
    pub sweep: bool,
    /// Testing: take the loss of these steps as NaN (exercises the non-finite-step guard).
    #[arg(long, hide = true, value_name = "S1,S2,...", value_delimiter = ',')]
    pub inject_nan_steps: Vec<u64>,
}

/// Runs `nerf fit-image`.
pub fn run(args: &FitImageArgs) -> Result<()> {
    let default_iters = if args.sweep {
        DEFAULT_SWEEP_ITERS
    } else {
        DEFAULT_ITERS
    };
    let iters = args.iters.unwrap_or(default_iters);
    if iters == 0 {
        bail!("--iters must be >= 1, got 0");
    }
    let config = FieldConfig::spec()
        .with_freqs(args.freqs)
        .with_width(args.width)
        .with_depth(args.depth)
        .with_lr(args.lr)
        .with_batch(args.batch)
        .with_seed(args.seed);
    let grid = SweepGrid::standard();
    if args.sweep {
        for c in grid.configs(&config) {
            check_config(&c)?;
        }
    } else {
        check_config(&config)?;
    }
    let input = load_image(&args.image)?;
    if let Some(c) = &input.conversion {
        eprintln!("note: {}: {c}", input.name());
    }
    let suffix = if args.sweep { "-sweep" } else { "" };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_for(&args.image, "fit-image", suffix));
    run_dir::create(&out)?;
    if args.sweep {
        sweep(input, &grid, &config, iters, &out)
    } else {
        fit(input, config, iters, &out, &args.inject_nan_steps)
    }
}

/// The fit, with a progress bar, and what it did.
fn fit(
    input: Input,
    config: FieldConfig,
    iters: u64,
    out: &std::path::Path,
    inject_nan_steps: &[u64],
) -> Result<()> {
    let (name, w, h) = (input.name(), input.target.width(), input.target.height());
    let bar = progress::StepBar(progress::steps(iters));
    let fitted = session::fit::fit(input, config, iters, out, inject_nan_steps, &bar);
    bar.0.finish_and_clear();
    let fitted = fitted?;
    for line in fitted.report(&format!("{name} ({w}x{h})"), out) {
        println!("{line}");
    }
    fitted.interrupted(out).map_or(Ok(()), |e| Err(e.into()))
}

/// The sweep, with a progress bar over the configs, and what it found.
fn sweep(
    input: Input,
    grid: &SweepGrid,
    base: &FieldConfig,
    iters: u64,
    out: &std::path::Path,
) -> Result<()> {
    let (name, w, h) = (input.name(), input.target.width(), input.target.height());
    let n = grid.len();
    let bar = progress::configs(n as u64);
    let found = size_sweep::run(input, grid, base, iters, out, |i, p| {
        bar.inc(1);
        bar.set_message(format!("{} {:.2} dB", label(p), p.psnr));
        progress::log(
            &bar,
            &format!(
                "[{:>2}/{n}] {:<16} {:>9} params {:>8.2} s {:>6.2} dB",
                i + 1,
                label(p),
                grouped(p.params),
                p.seconds,
                p.psnr
            ),
        );
    });
    bar.finish_and_clear();
    for line in found?.report(iters, &format!("{name} ({w}x{h})"), out) {
        println!("{line}");
    }
    Ok(())
}
