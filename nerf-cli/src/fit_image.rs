//! `nerf fit-image IMAGE`: fit a 2D neural field (`field2d`) to one image and write the run
//! directory; with `--sweep`, train a grid of model sizes instead (see [`crate::sweep`]).
//!
//! Everything is validated before anything is written: the flags, then the image, then the
//! run directory (created and checked for writability).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use artifacts::{Chart, MetricsWriter, Series, TensorRef, CONFIG_KEY};
use field2d::image::{imageops, RgbImage};
use field2d::{rgb8_from_colors, FieldConfig, SweepGrid, Target, Trainer};
use serde::Serialize;

use crate::{faults, interrupt, progress, run_dir, sweep};
use mlp::{GuardAction, GuardPolicy, StepGuard};

/// Training steps of a fit when `--iters` is not given.
pub const DEFAULT_ITERS: u64 = 2_000;
/// Training steps of each config of a sweep when `--iters` is not given.
pub const DEFAULT_SWEEP_ITERS: u64 = 300;
/// Columns of `metrics.csv`.
pub const METRICS_COLUMNS: [&str; 4] = ["step", "seconds", "batch_psnr", "full_psnr"];
/// A metrics row every this many steps (and at every snapshot step).
const LOG_EVERY: u64 = 10;
/// Widest frame of `progress.png`, in pixels (wider snapshots are scaled down).
const STRIP_FRAME_MAX_WIDTH: u32 = 256;
/// Widest frame of `progress.gif`, in pixels.
const GIF_FRAME_MAX_WIDTH: u32 = 512;
/// How long each frame of `progress.gif` shows; the last one is held 4 times as long.
const GIF_DELAY: Duration = Duration::from_millis(400);
/// The memory a fit may ask for (model, Adam and the batch's activations), in GiB.
const MAX_MEMORY_GIB: f64 = 16.0;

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

/// A decoded image ready to fit, with what was done to make it 8-bit RGB.
pub struct Input {
    /// The path as given.
    pub path: PathBuf,
    /// The colours.
    pub target: Target,
    /// The conversion, in words, when the file was not 8-bit RGB.
    pub conversion: Option<String>,
}

/// What `config.json` says about the image.
#[derive(Serialize)]
pub struct ImageInfo {
    /// The path as given on the command line.
    pub path: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The conversion to 8-bit RGB, if one was needed.
    pub conversion: Option<String>,
}

impl Input {
    /// The `config.json` description of the image.
    pub fn info(&self) -> ImageInfo {
        ImageInfo {
            path: self.path.display().to_string(),
            width: self.target.width(),
            height: self.target.height(),
            conversion: self.conversion.clone(),
        }
    }

    /// The file name, for messages.
    pub fn name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.path.display().to_string())
    }
}

/// `config.json` of a fit; the field config is flattened in, so the file (and the
/// checkpoint's metadata) deserialises as a [`FieldConfig`].
#[derive(Serialize)]
struct RunConfig<'a> {
    command: &'static str,
    version: &'static str,
    image: ImageInfo,
    iters: u64,
    #[serde(flatten)]
    field: FieldConfig,
    params: usize,
    snapshot_steps: &'a [u64],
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
    let suffix = if args.sweep { "-sweep" } else { "" };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_for(&args.image, "fit-image", suffix));
    run_dir::create(&out)?;
    if args.sweep {
        sweep::run(input, &grid, &config, iters, &out)
    } else {
        fit(input, config, iters, &out, &args.inject_nan_steps)
    }
}

/// The flags' domains (named as flags), and a bound on the memory they ask for.
pub fn check_config(c: &FieldConfig) -> Result<()> {
    c.validate().map_err(|e| match e {
        field2d::Error::InvalidConfig {
            what,
            requirement,
            value,
        } => anyhow!("--{what} must be {requirement}, got {value}"),
        other => other.into(),
    })?;
    let gib = memory_estimate_bytes(c) / (1u64 << 30) as f64;
    if gib > MAX_MEMORY_GIB {
        bail!(
            "--batch {} with --width {} and --depth {} needs about {gib:.0} GiB of memory; \
             at most {MAX_MEMORY_GIB} GiB is allowed",
            c.batch,
            c.width,
            c.depth
        );
    }
    Ok(())
}

/// Bytes a fit of `c` needs, roughly, computed in f64 so that absurd flags cannot overflow:
/// 4 copies of the parameters (values, gradients, Adam's two moments) and, per pixel of the
/// batch, the encoding, two buffers per hidden layer and the output.
fn memory_estimate_bytes(c: &FieldConfig) -> f64 {
    let enc = 2.0 * (1.0 + 2.0 * c.freqs as f64);
    let (w, d) = (c.width as f64, c.depth as f64);
    let params = if c.depth == 1 {
        (enc + 1.0) * 3.0
    } else {
        (enc + 1.0) * w + (d - 2.0) * (w + 1.0) * w + (w + 1.0) * 3.0
    };
    let per_pixel = enc + 2.0 * (d - 1.0) * w + 6.0;
    4.0 * (4.0 * params + c.batch as f64 * per_pixel)
}

/// Reads and decodes `path` (format guessed from the content), converting it to 8-bit RGB
/// and printing a note if it was not.
pub fn load_image(path: &Path) -> Result<Input> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if bytes.is_empty() {
        bail!("{} is empty (0 bytes), not an image", path.display());
    }
    // The header's size is checked before anything is decoded (a 483-byte JPEG can claim
    // 360 megapixels: the `image` fuzz target found one).
    let (target, conversion) = Target::decode(&bytes)
        .with_context(|| format!("cannot decode {} as a PNG or JPEG image", path.display()))?;
    let input = Input {
        path: path.to_path_buf(),
        target,
        conversion: conversion.map(|c| c.to_string()),
    };
    if let Some(c) = &input.conversion {
        eprintln!("note: {}: {c}", input.name());
    }
    Ok(input)
}

/// The snapshot steps: 1, 2, 5, 10, 20, 50, ... up to `iters`, and `iters` itself.
pub fn snapshot_steps(iters: u64) -> Vec<u64> {
    let mut steps = Vec::new();
    let mut decade = Some(1u64);
    'decades: while let Some(d) = decade {
        for m in [1, 2, 5] {
            match d.checked_mul(m) {
                Some(s) if s <= iters => steps.push(s),
                _ => break 'decades,
            }
        }
        decade = d.checked_mul(10);
    }
    if iters > 0 && steps.last() != Some(&iters) {
        steps.push(iters);
    }
    steps
}

/// `img` scaled down (never up) to at most `max_width` pixels wide, aspect kept.
fn fit_width(img: &RgbImage, max_width: u32) -> RgbImage {
    let (w, h) = img.dimensions();
    if w <= max_width {
        return img.clone();
    }
    let nh = ((h as f64 * max_width as f64 / w as f64).round() as u32).max(1);
    imageops::resize(img, max_width, nh, imageops::FilterType::Triangle)
}

/// `12345` as `12,345`.
pub fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, ch) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}

/// The fit: training with metrics rows and snapshots, then the images, the chart and the
/// checkpoint.
fn fit(
    input: Input,
    config: FieldConfig,
    iters: u64,
    out: &Path,
    inject_nan_steps: &[u64],
) -> Result<()> {
    let (w, h) = (input.target.width(), input.target.height());
    let name = input.name();
    let snapshots = snapshot_steps(iters);
    let run_config = RunConfig {
        command: "fit-image",
        version: env!("CARGO_PKG_VERSION"),
        image: input.info(),
        iters,
        field: config,
        params: config.num_params(),
        snapshot_steps: &snapshots,
    };
    artifacts::write_json_atomic(out.join("config.json"), &run_config)?;
    let config_json = serde_json::to_string(&run_config)?;
    let mut metrics = MetricsWriter::create(out.join("metrics.csv"), &METRICS_COLUMNS)?;

    let mut trainer = Trainer::from_target(input.target, config)?;
    if !inject_nan_steps.is_empty() {
        trainer.inject_nan_loss_at(inject_nan_steps.to_vec());
    }
    interrupt::install();
    let mut guard = StepGuard::new(GuardPolicy::default())?;
    // The last good state: the parameters and optimiser at the last snapshot.
    let mut good = (trainer.params().to_vec(), trainer.adam().clone());
    let bar = progress::steps(iters);
    let mut seconds = 0.0;
    let mut batch_curve = Vec::new();
    let mut full_curve = Vec::new();
    let mut frames = Vec::new();
    let mut last = None;
    let mut saturated = false;
    let mut stopped = None;
    while trainer.steps_done() < iters {
        let start = Instant::now();
        let stepped = trainer.step();
        seconds += start.elapsed().as_secs_f64();
        let stats = match stepped {
            Ok(stats) => {
                guard.succeeded();
                stats
            }
            Err(
                e @ (field2d::Error::Diverged { .. } | field2d::Error::NonFiniteGradient { .. }),
            ) => {
                let action = guard.failed();
                trainer.skip_step();
                bar.inc(1);
                let lr = (config.lr as f64 * guard.lr_scale()) as f32;
                trainer.adam_mut().config.lr = lr;
                match action {
                    GuardAction::Skip => progress::log(
                        &bar,
                        &format!("warning: {e}: step skipped, learning rate now {lr:e}"),
                    ),
                    GuardAction::Restore => {
                        trainer
                            .model_mut()
                            .mlp_mut()
                            .params_mut()
                            .copy_from_slice(&good.0);
                        let adam = trainer.adam_mut();
                        adam.m.copy_from_slice(&good.1.m);
                        adam.v.copy_from_slice(&good.1.v);
                        adam.t = good.1.t;
                        progress::log(
                            &bar,
                            &format!(
                                "warning: {e}, {} steps in a row: restored the parameters of \
                                 the last snapshot, learning rate now {lr:e}",
                                guard.policy().restore_after
                            ),
                        );
                    }
                    GuardAction::GiveUp => {
                        bar.finish_and_clear();
                        bail!(
                            "{e}, still after {} restores of the last good state; try a \
                             smaller --lr",
                            guard.restores()
                        );
                    }
                }
                continue;
            }
            Err(other) => return Err(other.into()),
        };
        bar.inc(1);
        bar.set_message(format!("{:.2} dB", stats.psnr));
        let step = stats.step;
        let stop = interrupt::requested();
        let is_snapshot = snapshots.binary_search(&step).is_ok() || stop;
        if step % LOG_EVERY != 0 && !is_snapshot {
            continue;
        }
        let full_psnr = if is_snapshot {
            let recon = trainer.reconstruct();
            let psnr = trainer.target().psnr(&recon)?;
            progress::log(
                &bar,
                &format!("step {step}: full-image PSNR {psnr:.2} dB ({seconds:.1} s)"),
            );
            if !saturated {
                if let Some(msg) = faults::saturation_verdict(&recon, trainer.target().data(), step)
                {
                    progress::log(&bar, &format!("warning: {msg}"));
                    saturated = true;
                }
            }
            frames.push(rgb8_from_colors(w, h, &recon)?);
            full_curve.push((step as f64, psnr));
            last = Some((recon, psnr));
            good = (trainer.params().to_vec(), trainer.adam().clone());
            Some(psnr)
        } else {
            None
        };
        metrics.write_row_opt(&[
            Some(step as f64),
            Some(seconds),
            Some(stats.psnr),
            full_psnr,
        ])?;
        batch_curve.push((step as f64, stats.psnr));
        if stop {
            stopped = Some(step);
            break;
        }
    }
    bar.finish_and_clear();
    metrics.sync()?;
    let (recon, final_psnr) = last.expect("the last step is a snapshot");
    // Skipped steps included; fewer than `iters` after an interruption.
    let steps = trainer.steps_done();

    artifacts::save_rgb_png(out.join("final.png"), &recon, w as usize, h as usize)?;
    let strip: Vec<RgbImage> = frames
        .iter()
        .map(|f| fit_width(f, STRIP_FRAME_MAX_WIDTH))
        .collect();
    let captions: Vec<String> = full_curve
        .iter()
        .map(|(s, _)| format!("step {s}"))
        .collect();
    artifacts::save_png(
        out.join("progress.png"),
        &artifacts::hstack(&strip, &captions)?,
    )?;
    let mut gif: Vec<RgbImage> = frames
        .iter()
        .map(|f| fit_width(f, GIF_FRAME_MAX_WIDTH))
        .collect();
    let hold = gif.last().cloned().expect("at least one snapshot");
    gif.extend(std::iter::repeat_n(hold, 3));
    artifacts::write_gif(out.join("progress.gif"), &gif, GIF_DELAY)?;

    let finite = |c: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        c.into_iter().filter(|(_, y)| y.is_finite()).collect()
    };
    let chart = Chart::new(
        format!(
            "{name}: L={}, {} layers of {}, {} parameters",
            config.freqs,
            config.depth,
            config.width,
            grouped(config.num_params())
        ),
        "step",
        "PSNR (dB)",
    )
    .with_x_log(true)
    .with_series(Series::line("batch", finite(batch_curve)))
    .with_series(Series::line_and_points("full image", finite(full_curve)));
    artifacts::save_chart(&chart, out.join("psnr"))?;

    let tensors = trainer.model().tensors();
    let refs: Vec<TensorRef<'_>> = tensors
        .iter()
        .map(|t| TensorRef {
            name: &t.name,
            shape: &t.shape,
            data: t.data,
        })
        .collect();
    artifacts::save_checkpoint(
        out.join("checkpoint.safetensors"),
        &refs,
        &[(CONFIG_KEY, &config_json)],
    )?;

    println!(
        "fitted {name} ({w}x{h}) with {} parameters: {steps} steps in {seconds:.1} s ({:.4} s/step)",
        grouped(config.num_params()),
        seconds / steps.max(1) as f64
    );
    println!("final full-image PSNR: {final_psnr:.2} dB");
    println!(
        "wrote {}: config.json metrics.csv final.png progress.png progress.gif psnr.svg psnr.png checkpoint.safetensors",
        out.display()
    );
    if guard.skipped() > 0 {
        println!(
            "skipped {} steps whose loss or gradients were not finite ({} restores)",
            guard.skipped(),
            guard.restores()
        );
    }
    if let Some(step) = stopped {
        return Err(interrupt::Interrupted(format!(
            "interrupted at step {step}: wrote the fit of step {step} to {}",
            out.display()
        ))
        .into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_are_1_2_5_per_decade_plus_the_last_step() {
        assert_eq!(snapshot_steps(1), vec![1]);
        assert_eq!(snapshot_steps(30), vec![1, 2, 5, 10, 20, 30]);
        assert_eq!(
            snapshot_steps(2000),
            vec![1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000]
        );
        assert_eq!(*snapshot_steps(u64::MAX).last().unwrap(), u64::MAX);
    }

    #[test]
    fn frames_are_scaled_down_only() {
        let wide = RgbImage::new(540, 960);
        assert_eq!(fit_width(&wide, 256).dimensions(), (256, 455)); // 960 * 256 / 540 = 455.1
        let small = RgbImage::new(48, 32);
        assert_eq!(fit_width(&small, 256).dimensions(), (48, 32));
    }

    #[test]
    fn grouped_inserts_thousands_separators() {
        assert_eq!(grouped(7), "7");
        assert_eq!(grouped(143_363), "143,363");
        assert_eq!(grouped(1_000_000), "1,000,000");
    }

    #[test]
    fn config_errors_name_the_flag() {
        let spec = FieldConfig::spec();
        let msg = |c: FieldConfig| check_config(&c).unwrap_err().to_string();
        assert_eq!(
            msg(spec.with_lr(-1.0)),
            "--lr must be finite and > 0, got -1"
        );
        assert_eq!(msg(spec.with_batch(0)), "--batch must be >= 1, got 0");
        assert_eq!(
            msg(spec.with_freqs(31)),
            "--freqs must be at most 30, got 31"
        );
        assert!(msg(spec.with_batch(usize::MAX)).contains("GiB"));
        assert!(msg(spec.with_depth(usize::MAX)).contains("GiB"));
        check_config(&spec).unwrap();
    }

    #[test]
    fn memory_estimate_of_the_spec_is_tens_of_megabytes() {
        // params 143,363 (x4 copies x4 bytes = 2.3 MB); per pixel 42 + 2*3*256 + 6 = 1,584
        // floats, x 10,000 x 4 bytes = 63.4 MB.
        let mb = memory_estimate_bytes(&FieldConfig::spec()) / 1e6;
        assert!((mb - 65.6).abs() < 0.1, "{mb}");
    }
}
