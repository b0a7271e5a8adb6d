//! A 2D neural field fitted to one image in its run directory: `config.json`, `metrics.csv`
//! (a row every 10 steps: batch PSNR, and the full-image PSNR at the snapshot steps 1, 2, 5,
//! 10, 20, ...), `final.png`, `progress.png` (the snapshots side by side), `progress.gif`,
//! `psnr.{svg,png}` and `checkpoint.safetensors`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{anyhow, bail, Context, Result};
use field2d::image::{imageops, RgbImage};
use field2d::{rgb8_from_colors, FieldConfig, Target, Trainer};
use formats::{MetricsWriter, TensorRef, CONFIG_KEY};
use mlp::{GuardPolicy, StepGuard};
use pictures::{Chart, Series};
use serde::Serialize;

use crate::engine::{self, Budget, Evaluations, Point, Progress, Run, Schedule};
use crate::nerf_run::grouped;
use crate::probe::saturation_verdict;
use crate::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE};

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
pub struct FitConfig<'a> {
    command: &'static str,
    version: &'static str,
    image: ImageInfo,
    iters: u64,
    #[serde(flatten)]
    field: FieldConfig,
    params: usize,
    snapshot_steps: &'a [u64],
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
/// (what was converted, in words, is [`Input::conversion`]).
pub fn load_image(path: &Path) -> Result<Input> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if bytes.is_empty() {
        bail!("{} is empty (0 bytes), not an image", path.display());
    }
    // The header's size is checked before anything is decoded (a 483-byte JPEG can claim
    // 360 megapixels: the `image` fuzz target found one).
    let (target, conversion) =
        Target::decode(&bytes).with_context(|| format!("cannot decode {}", path.display()))?;
    let input = Input {
        path: path.to_path_buf(),
        target,
        conversion: conversion.map(|c| c.to_string()),
    };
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

/// What a fit ended with.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The loop's counts (`outcome.step`: steps taken, skipped ones included).
    pub outcome: engine::Outcome,
    /// The full-image PSNR of the last snapshot, dB.
    pub final_psnr: f64,
    /// Parameters of the model.
    pub params: usize,
}

impl Fitted {
    /// What `nerf fit-image` prints when the fit of `image` (its name and size, in words) in
    /// `out` has finished.
    pub fn report(&self, image: &str, out: &std::path::Path) -> Vec<String> {
        let o = &self.outcome;
        let mut lines = vec![
            format!(
                "fitted {image} with {} parameters: {} steps in {:.1} s ({:.4} s/step)",
                crate::nerf_run::grouped(self.params),
                o.step,
                o.seconds,
                o.seconds / o.step.max(1) as f64
            ),
            format!("final full-image PSNR: {:.2} dB", self.final_psnr),
            format!("wrote {}: {FIT_FILES}", out.display()),
        ];
        if o.skipped_steps > 0 {
            lines.push(format!(
                "skipped {} steps whose loss or gradients were not finite ({} restores)",
                o.skipped_steps, o.restores
            ));
        }
        lines
    }

    /// The error of a fit in `out` that a signal stopped, if it was stopped.
    pub fn interrupted(&self, out: &std::path::Path) -> Option<crate::interrupt::Interrupted> {
        let step = self.outcome.step;
        self.outcome.interrupted.then(|| {
            crate::interrupt::Interrupted(format!(
                "interrupted at step {step}: wrote the fit of step {step} to {}",
                out.display()
            ))
        })
    }
}

/// The files `fit` writes, in the order it writes them.
pub const FIT_FILES: &str =
    "config.json metrics.csv final.png progress.png progress.gif psnr.svg psnr.png checkpoint.safetensors";

/// What a fit does at its snapshot steps: reconstruct the whole image, log its PSNR, keep it
/// as a frame of `progress.png` and `progress.gif`.
struct FitRun {
    metrics: MetricsWriter,
    batch_curve: Vec<(f64, f64)>,
    full_curve: Vec<(f64, f64)>,
    frames: Vec<RgbImage>,
    last: Option<(Vec<f32>, f64)>,
    saturated: bool,
}

impl Run<Trainer> for FitRun {
    fn at_point(&mut self, trainer: &Trainer, point: &Point, log: &dyn Progress) -> Result<()> {
        let (step, seconds) = (point.step, point.seconds);
        let target = trainer.target();
        let recon = trainer.reconstruct();
        let psnr = target.psnr(&recon)?;
        log.log(&format!(
            "step {step}: full-image PSNR {psnr:.2} dB ({seconds:.1} s)"
        ));
        if !self.saturated {
            if let Some(msg) = saturation_verdict(&recon, target.data(), step) {
                log.log(&format!("warning: {msg}"));
                self.saturated = true;
            }
        }
        self.frames
            .push(rgb8_from_colors(target.width(), target.height(), &recon)?);
        self.full_curve.push((step as f64, psnr));
        self.last = Some((recon, psnr));
        if point.log_row {
            self.metrics.write_row_opt(&point.row(Some(psnr)))?;
            if let Some(b) = point.batch_psnr {
                self.batch_curve.push((step as f64, b));
            }
        }
        Ok(())
    }

    fn log_row(&mut self, row: [Option<f64>; 4]) -> Result<()> {
        self.metrics.write_row_opt(&row)?;
        if let (Some(step), Some(b)) = (row[0], row[2]) {
            self.batch_curve.push((step, b));
        }
        Ok(())
    }
}

/// Fits `config` to `input` for `iters` steps and writes the run directory `out` (which
/// exists and is writable): training with metrics rows and snapshots, then the images, the
/// chart and the checkpoint. Interrupted (Ctrl-C, SIGTERM), it writes the fit of that step and
/// returns with `outcome.interrupted` set.
pub fn fit(
    input: Input,
    config: FieldConfig,
    iters: u64,
    out: &Path,
    inject_nan_steps: &[u64],
    progress: &dyn Progress,
) -> Result<Fitted> {
    let (w, h) = (input.target.width(), input.target.height());
    let name = input.name();
    let snapshots = snapshot_steps(iters);
    let run_config = FitConfig {
        command: "fit-image",
        version: env!("CARGO_PKG_VERSION"),
        image: input.info(),
        iters,
        field: config,
        params: config.num_params(),
        snapshot_steps: &snapshots,
    };
    formats::write_json_atomic(out.join(CONFIG_FILE), &run_config)?;
    let config_json = serde_json::to_string(&run_config)?;
    let mut run = FitRun {
        metrics: MetricsWriter::create(out.join(METRICS_FILE), &METRICS_COLUMNS)?,
        batch_curve: Vec::new(),
        full_curve: Vec::new(),
        frames: Vec::new(),
        last: None,
        saturated: false,
    };
    let mut trainer = Trainer::from_target(input.target, config)?;
    if !inject_nan_steps.is_empty() {
        trainer.inject_nan_loss_at(inject_nan_steps.to_vec());
    }
    let schedule = Schedule {
        budget: Budget::Steps(iters),
        evaluations: Evaluations {
            every: None,
            at_steps: snapshots.clone(),
            at_seconds: Vec::new(),
            on_stop: true,
        },
        log_every: LOG_EVERY,
        checkpoints: false,
        checkpoint_every: 0,
    };
    let guard = StepGuard::new(GuardPolicy::default())?;
    let outcome = engine::drive(&mut trainer, &mut run, &schedule, guard, 0.0, progress)?;
    run.metrics.sync()?;
    let (recon, final_psnr) = run.last.take().context("the last step is a snapshot")?;

    formats::save_rgb_png(out.join("final.png"), &recon, w as usize, h as usize)?;
    let strip: Vec<RgbImage> = run
        .frames
        .iter()
        .map(|f| fit_width(f, STRIP_FRAME_MAX_WIDTH))
        .collect();
    let captions: Vec<String> = run
        .full_curve
        .iter()
        .map(|(s, _)| format!("step {s}"))
        .collect();
    formats::save_png(
        out.join("progress.png"),
        &pictures::hstack(&strip, &captions)?,
    )?;
    let mut gif: Vec<RgbImage> = run
        .frames
        .iter()
        .map(|f| fit_width(f, GIF_FRAME_MAX_WIDTH))
        .collect();
    let hold = gif.last().cloned().context("at least one snapshot")?;
    gif.extend(std::iter::repeat_n(hold, 3));
    pictures::write_gif(out.join("progress.gif"), &gif, GIF_DELAY)?;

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
    .with_series(Series::line("batch", finite(run.batch_curve)))
    .with_series(Series::line_and_points(
        "full image",
        finite(run.full_curve),
    ));
    pictures::save_chart(&chart, out.join("psnr"))?;

    let tensors = trainer.model().tensors();
    let refs: Vec<TensorRef<'_>> = tensors
        .iter()
        .map(|t| TensorRef {
            name: &t.name,
            shape: &t.shape,
            data: t.data,
        })
        .collect();
    formats::save_checkpoint(
        out.join(CHECKPOINT_FILE),
        &refs,
        &[(CONFIG_KEY, &config_json)],
    )?;
    Ok(Fitted {
        outcome,
        final_psnr,
        params: config.num_params(),
    })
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
