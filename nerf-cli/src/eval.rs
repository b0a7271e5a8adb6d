//! `nerf eval CHECKPOINT_DIR DATA`: render every view of a split of a dataset with a trained
//! run, and print and write PSNR and SSIM per view and their means
//! (`CHECKPOINT_DIR/eval_{split}.json` and `eval_{split}.csv`, written atomically).
//!
//! DATA is read with the options the run was trained with (background, downscale, hold-out),
//! so that the ground truth is composited as the training images were.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use metrics::{Means, Summary, ViewMetrics};
use serde::Serialize;

use crate::data;
use crate::progress;

/// The splits of `--split`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitArg {
    /// The validation views (a held-out part of the frames when the data has no val split).
    Val,
    /// The test views (Blender layout: `transforms_test.json` with its images).
    Test,
    /// The training views.
    Train,
}

impl SplitArg {
    fn name(self) -> &'static str {
        match self {
            SplitArg::Val => "val",
            SplitArg::Test => "test",
            SplitArg::Train => "train",
        }
    }
}

/// Arguments of `nerf eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory of `nerf train` (holding checkpoint.safetensors and config.json).
    pub checkpoint_dir: PathBuf,
    /// The dataset: a course-layout .npz, a folder with transforms_train.json (Blender) or
    /// transforms.json (instant-ngp / nerfstudio).
    pub data: PathBuf,
    /// The split to evaluate.
    #[arg(long, value_enum, default_value = "val")]
    pub split: SplitArg,
    /// Evaluate the first N views only [default: all].
    #[arg(long, value_name = "N")]
    pub views: Option<usize>,
}

/// `eval_{split}.json`.
#[derive(Serialize)]
struct Report<'a> {
    checkpoint: &'a Path,
    step: u64,
    data: &'a Path,
    split: SplitArg,
    width: u32,
    height: u32,
    views: &'a [ViewMetrics],
    means: Means,
}

/// Runs `nerf eval`.
pub fn run(args: &Args) -> Result<()> {
    if args.views == Some(0) {
        bail!("--views must be >= 1, got 0");
    }
    let run = data::load_run(&args.checkpoint_dir)?;
    let split = load_split(&args.data, args.split, &run.data.options)?;
    let n = args.views.unwrap_or(split.len()).min(split.len());
    let (w, h) = (split.width() as usize, split.height() as usize);
    if w < metrics::SSIM_WINDOW || h < metrics::SSIM_WINDOW {
        bail!(
            "{}: the {} views are {w}x{h}, SSIM needs at least {}x{}",
            args.data.display(),
            args.split.name(),
            metrics::SSIM_WINDOW,
            metrics::SSIM_WINDOW
        );
    }
    // The outputs must be writable before minutes of rendering.
    let name = format!("eval_{}", args.split.name());
    let json = run.dir.join(format!("{name}.json"));
    let csv = run.dir.join(format!("{name}.csv"));
    artifacts::ensure_dir(&run.dir)
        .with_context(|| format!("cannot write into {}", run.dir.display()))?;
    for p in [&json, &csv] {
        if p.is_dir() {
            bail!("cannot write {}: it is a directory", p.display());
        }
    }
    let model = &run.checkpoint.model;
    let bar = data::views_bar(n as u64, "views");
    progress::log(
        &bar,
        &format!(
            "evaluating step {} of {} on {n} {} views of {} ({w}x{h})",
            run.checkpoint.step,
            run.dir.display(),
            args.split.name(),
            args.data.display()
        ),
    );
    let t0 = Instant::now();
    let mut summary = Summary::new();
    for i in 0..n {
        let rays = nerf::view_rays(&split, i)?;
        let image = model
            .render_image_rays(w as u32, h as u32, &rays)
            .with_context(|| format!("rendering view {i}"))?;
        let m = ViewMetrics::evaluate(i, &image.rays.rgb, split.image(i), w, h, 3)?;
        bar.set_message(format!("view {i}: {:.2} dB", m.psnr));
        bar.inc(1);
        summary.push(m);
    }
    bar.finish_and_clear();
    let means = summary.means()?;

    println!("view   PSNR (dB)   SSIM");
    for v in &summary.views {
        println!("{:>4}   {:>9.3}   {:.4}", v.view, v.psnr, v.ssim);
    }
    println!(
        "mean   {:>9.3}   {:.4}   ({} views in {:.1} s; PSNR of the mean MSE {:.3} dB)",
        means.psnr,
        means.ssim,
        means.views,
        t0.elapsed().as_secs_f64(),
        means.psnr_of_mean_mse
    );

    let report = Report {
        checkpoint: &args.checkpoint_dir,
        step: run.checkpoint.step,
        data: &args.data,
        split: args.split,
        width: w as u32,
        height: h as u32,
        views: &summary.views,
        means,
    };
    artifacts::write_json_atomic(&json, &report)?;
    artifacts::write_atomic(&csv, csv_text(&summary.views, &means).as_bytes())?;
    println!("wrote {} and {}", json.display(), csv.display());
    Ok(())
}

/// `view,mse,psnr,ssim`: one row per view, then a `mean` row (mean PSNR over views, as NeRF
/// papers report it).
fn csv_text(views: &[ViewMetrics], means: &Means) -> String {
    let mut s = String::from("view,mse,psnr,ssim\n");
    for v in views {
        let _ = writeln!(s, "{},{},{},{}", v.view, v.mse, v.psnr, v.ssim);
    }
    let _ = writeln!(s, "mean,{},{},{}", means.mse, means.psnr, means.ssim);
    s
}

/// The split `which` of DATA read with the run's options; a split the data does not have is
/// an error naming DATA.
fn load_split(path: &Path, which: SplitArg, options: &data::DataArgs) -> Result<scene::Split> {
    if which == SplitArg::Test {
        return load_test_split(path, options);
    }
    let dataset = data::load(path, options)?;
    match which {
        SplitArg::Train => Ok(dataset.train),
        _ => dataset.val.filter(|v| !v.is_empty()).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: has no validation split (and no frames were held out: --holdout-every 0 at training)",
                path.display()
            )
        }),
    }
}

/// The test split with its images: only the Blender layout stores them
/// (`transforms_test.json`); the course npz and instant-ngp data hold test poses at most.
fn load_test_split(path: &Path, options: &data::DataArgs) -> Result<scene::Split> {
    let dir = if path.is_file()
        && path
            .file_name()
            .is_some_and(|n| n == "transforms_train.json")
    {
        path.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        path.to_path_buf()
    };
    let json = dir.join("transforms_test.json");
    if !(dir.is_dir() && json.is_file()) {
        // Let a missing or malformed DATA be reported as such first.
        data::load(path, options)?;
        bail!(
            "{}: has no test split with images (only a Blender folder's transforms_test.json has them; try --split val)",
            path.display()
        );
    }
    let opts = scene::BlenderOptions {
        background: options.background.composite_on(),
        downscale: options.downscale,
        max_frames: None,
    };
    Ok(scene::load_blender_split(&dir, "test", &opts)?)
}
