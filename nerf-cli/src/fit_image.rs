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
use session::size_sweep::{self, label, TOLERANCE_DB};
use session::{interrupt, run_dir};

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
    let o = &fitted.outcome;
    println!(
        "fitted {name} ({w}x{h}) with {} parameters: {} steps in {:.1} s ({:.4} s/step)",
        grouped(fitted.params),
        o.step,
        o.seconds,
        o.seconds / o.step.max(1) as f64
    );
    println!("final full-image PSNR: {:.2} dB", fitted.final_psnr);
    println!("wrote {}: {}", out.display(), session::fit::FIT_FILES);
    if o.skipped_steps > 0 {
        println!(
            "skipped {} steps whose loss or gradients were not finite ({} restores)",
            o.skipped_steps, o.restores
        );
    }
    if o.interrupted {
        return Err(interrupt::Interrupted(format!(
            "interrupted at step {}: wrote the fit of step {} to {}",
            o.step,
            o.step,
            out.display()
        ))
        .into());
    }
    Ok(())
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
    let found = found?;
    let (best, smallest) = (&found.points[found.best], &found.points[found.smallest]);
    let front: Vec<String> = found
        .front
        .iter()
        .map(|&i| format!("{} {:.2} dB", label(&found.points[i]), found.points[i].psnr))
        .collect();
    println!(
        "swept {n} configs x {iters} steps on {name} ({w}x{h}); best {:.2} dB ({}, {} parameters)",
        best.psnr,
        label(best),
        grouped(best.params)
    );
    println!("Pareto front by parameters: {}", front.join(", "));
    println!(
        "smallest model within {TOLERANCE_DB} dB of the best: {} ({} parameters, {:.2} dB, {:.2} s)",
        label(smallest),
        grouped(smallest.params),
        smallest.psnr,
        smallest.seconds
    );
    println!("wrote {}: {}", out.display(), size_sweep::SWEEP_FILES);
    Ok(())
}
