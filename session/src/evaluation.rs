//! A trained run scored on a split of a dataset (`nerf eval`): every view rendered, PSNR and
//! SSIM per view and their means, written as `eval_{split}.json` and `eval_{split}.csv` in the
//! run directory (atomically).
//!
//! The dataset is read with the options the run was trained with (background, downscale,
//! hold-out), so that the ground truth is composited as the training images were.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use metrics::{Means, Summary, ViewMetrics};
use scene::SplitKind;
use serde::Serialize;

use crate::data::{self, DataOptions, Run};
use crate::engine::Progress;

/// `eval_{split}.json`.
#[derive(Serialize)]
struct Report<'a> {
    checkpoint: &'a Path,
    step: u64,
    data: &'a Path,
    split: SplitKind,
    width: u32,
    height: u32,
    views: &'a [ViewMetrics],
    means: Means,
}

/// What an evaluation measured and wrote.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Per view, in order.
    pub views: Vec<ViewMetrics>,
    /// Their means.
    pub means: Means,
    /// Seconds to render and score them.
    pub seconds: f64,
    /// `eval_{split}.json`.
    pub json: PathBuf,
    /// `eval_{split}.csv`.
    pub csv: PathBuf,
}

/// A split ready to score: loaded, its size checked, the outputs found writable.
pub struct Prepared<'a> {
    run: &'a Run,
    run_arg: &'a Path,
    data: &'a Path,
    which: SplitKind,
    split: scene::Split,
    n: usize,
    json: PathBuf,
    csv: PathBuf,
}

/// Prepares to score the checkpoint of `run` (`run_arg` as the user named it) on the first
/// `views` views (all with `None`) of split `which` of the dataset at `data`; the loader's
/// conversion notes are appended to `notes` (also when it fails). The outputs are checked to
/// be writable before any rendering.
pub fn prepare<'a>(
    run: &'a Run,
    run_arg: &'a Path,
    data: &'a Path,
    which: SplitKind,
    views: Option<usize>,
    notes: &mut Vec<String>,
) -> Result<Prepared<'a>> {
    if views == Some(0) {
        bail!("--views must be >= 1, got 0");
    }
    let split = load_split(data, which, &run.data.options, notes)?;
    let n = views.unwrap_or(split.len()).min(split.len());
    let (w, h) = (split.width() as usize, split.height() as usize);
    if w < metrics::SSIM_WINDOW || h < metrics::SSIM_WINDOW {
        bail!(
            "{}: the {} views are {w}x{h}, SSIM needs at least {}x{}",
            data.display(),
            which.name(),
            metrics::SSIM_WINDOW,
            metrics::SSIM_WINDOW
        );
    }
    let name = format!("eval_{}", which.name());
    let json = run.dir.join(format!("{name}.json"));
    let csv = run.dir.join(format!("{name}.csv"));
    formats::ensure_dir(&run.dir)
        .with_context(|| format!("cannot write into {}", run.dir.display()))?;
    for p in [&json, &csv] {
        if p.is_dir() {
            bail!("cannot write {}: it is a directory", p.display());
        }
    }
    Ok(Prepared {
        run,
        run_arg,
        data,
        which,
        split,
        n,
        json,
        csv,
    })
}

impl Prepared<'_> {
    /// Views to score.
    pub fn views(&self) -> usize {
        self.n
    }

    /// Renders and scores the views, and writes `eval_{split}.json` and `.csv`; `progress`
    /// hears each view's PSNR.
    pub fn evaluate(self, progress: &dyn Progress) -> Result<Evaluation> {
        let (run, split, n) = (self.run, &self.split, self.n);
        let (w, h) = (split.width() as usize, split.height() as usize);
        let model = &run.checkpoint.model;
        progress.log(&format!(
            "evaluating step {} of {} on {n} {} views of {} ({w}x{h})",
            run.checkpoint.step,
            run.dir.display(),
            self.which.name(),
            self.data.display()
        ));
        let t0 = Instant::now();
        let mut summary = Summary::new();
        for i in 0..n {
            let rays = split.image_rays(i)?;
            let image = model
                .render_image_rays(w as u32, h as u32, &rays)
                .with_context(|| format!("rendering view {i}"))?;
            let m = ViewMetrics::evaluate(i, &image.rays.rgb, split.image(i), w, h, 3)?;
            progress.stepped(i as u64 + 1, Some(m.psnr));
            summary.push(m);
        }
        let means = summary.means()?;
        let seconds = t0.elapsed().as_secs_f64();
        let report = Report {
            checkpoint: self.run_arg,
            step: run.checkpoint.step,
            data: self.data,
            split: self.which,
            width: w as u32,
            height: h as u32,
            views: &summary.views,
            means,
        };
        formats::write_json_atomic(&self.json, &report)?;
        formats::write_atomic(&self.csv, csv_text(&summary.views, &means).as_bytes())?;
        Ok(Evaluation {
            views: summary.views,
            means,
            seconds,
            json: self.json,
            csv: self.csv,
        })
    }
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

/// The split `which` of DATA read with the run's options ([`scene::load_split`], or the
/// built-in scene's own split), the loader's notes appended to `notes`; a split the data does not have is
/// an error naming DATA.
pub fn load_split(
    path: &Path,
    which: SplitKind,
    options: &DataOptions,
    notes: &mut Vec<String>,
) -> Result<scene::Split> {
    let split = match data::builtin(path)? {
        Some(b) => b.dataset.into_split(which).ok_or(scene::Error::NoSplit {
            path: path.to_path_buf(),
            split: which,
        }),
        None => scene::load_split(path, which, &options.load_options(), notes),
    };
    split.map_err(|e| match e {
        scene::Error::NoSplit {
            split: SplitKind::Val,
            ..
        } => anyhow::anyhow!(
            "{}: has no validation split (and no frames were held out: --holdout-every 0 at training)",
            path.display()
        ),
        scene::Error::NoSplit {
            split: SplitKind::Test,
            ..
        } => anyhow::anyhow!(
            "{}: has no test split with images (only a Blender folder's transforms_test.json has them; try --split val)",
            path.display()
        ),
        e => e.into(),
    })
}
