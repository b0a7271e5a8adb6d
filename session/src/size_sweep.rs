//! The model-size study of a 2D field (`nerf fit-image IMAGE --sweep`): trains every config of
//! a [`SweepGrid`] (`field2d::sweep`), writes `config.json`, `sweep.csv` and the two
//! speed-vs-accuracy charts (PSNR against seconds and against parameters, log x), each marking
//! the Pareto front and the smallest model within 0.5 dB of the best.

use std::path::Path;

use anyhow::{Context, Result};
use field2d::{FieldConfig, SweepGrid, SweepPoint};
use formats::MetricsWriter;
use pictures::{pareto_front, smallest_within, Chart};

/// The cost axis of a sweep chart: training seconds or parameter count of a point.
type Cost = fn(&SweepPoint) -> f64;
use serde::Serialize;

use crate::fit::{ImageInfo, Input};

/// Columns of `sweep.csv`.
pub const SWEEP_COLUMNS: [&str; 6] = ["freqs", "width", "depth", "params", "seconds", "psnr"];
/// The smallest model is the one with the fewest parameters within this many dB of the best.
pub const TOLERANCE_DB: f64 = 0.5;

/// `config.json` of a sweep.
#[derive(Serialize)]
struct SweepConfig<'a> {
    command: &'static str,
    version: &'static str,
    image: ImageInfo,
    iters: u64,
    lr: f32,
    batch: usize,
    seed: u64,
    grid: &'a SweepGrid,
    tolerance_db: f64,
}

/// The files [`run`] writes.
pub const SWEEP_FILES: &str =
    "config.json sweep.csv sweep_seconds.svg sweep_seconds.png sweep_params.svg sweep_params.png";

/// What a sweep found.
#[derive(Debug, Clone)]
pub struct SizeSweep {
    /// Every config's result, in grid order.
    pub points: Vec<SweepPoint>,
    /// The index of the best PSNR.
    pub best: usize,
    /// The index of the smallest model (fewest parameters) within [`TOLERANCE_DB`] of it.
    pub smallest: usize,
    /// The indices of the Pareto front by parameters.
    pub front: Vec<usize>,
}

impl SizeSweep {
    /// What `nerf fit-image --sweep` prints when the sweep of `image` (its name and size, in
    /// words), `iters` steps a config, has written `out`.
    pub fn report(&self, iters: u64, image: &str, out: &Path) -> Vec<String> {
        use crate::nerf_run::grouped;
        let (best, smallest) = (&self.points[self.best], &self.points[self.smallest]);
        let front: Vec<String> = self
            .front
            .iter()
            .map(|&i| format!("{} {:.2} dB", label(&self.points[i]), self.points[i].psnr))
            .collect();
        vec![
            format!(
                "swept {} configs x {iters} steps on {image}; best {:.2} dB ({}, {} parameters)",
                self.points.len(),
                best.psnr,
                label(best),
                grouped(best.params)
            ),
            format!("Pareto front by parameters: {}", front.join(", ")),
            format!(
                "smallest model within {TOLERANCE_DB} dB of the best: {} ({} parameters, {:.2} \
                 dB, {:.2} s)",
                label(smallest),
                grouped(smallest.params),
                smallest.psnr,
                smallest.seconds
            ),
            format!("wrote {}: {SWEEP_FILES}", out.display()),
        ]
    }
}

/// `L=10 w=256 d=4`.
pub fn label(p: &SweepPoint) -> String {
    format!("L={} w={} d={}", p.freqs, p.width, p.depth)
}

/// Runs the sweep of `grid` around `base` (its lr, batch and seed) for `iters` steps a config
/// and writes its files into `out` (which exists and is writable); `done(i, point)` is called
/// after each config.
pub fn run(
    input: Input,
    grid: &SweepGrid,
    base: &FieldConfig,
    iters: u64,
    out: &Path,
    mut done: impl FnMut(usize, &SweepPoint),
) -> Result<SizeSweep> {
    let name = input.name();
    let (w, h) = (input.target.width(), input.target.height());
    let config = SweepConfig {
        command: "fit-image --sweep",
        version: env!("CARGO_PKG_VERSION"),
        image: input.info(),
        iters,
        lr: base.lr,
        batch: base.batch,
        seed: base.seed,
        grid,
        tolerance_db: TOLERANCE_DB,
    };
    formats::write_json_atomic(out.join(crate::run_dir::CONFIG_FILE), &config)?;

    let points = field2d::sweep(&input.target, grid, base, iters, |i, p| done(i, p))
        .context("the sweep failed")?;

    let mut csv = MetricsWriter::create(out.join("sweep.csv"), &SWEEP_COLUMNS)?;
    for p in &points {
        csv.write_row(&[
            p.freqs as f64,
            p.width as f64,
            p.depth as f64,
            p.params as f64,
            p.seconds,
            p.psnr,
        ])?;
    }
    csv.sync()?;

    let best = (0..points.len())
        .filter(|&i| !points[i].psnr.is_nan())
        .max_by(|&a, &b| points[a].psnr.total_cmp(&points[b].psnr))
        .context("every config of the sweep ended with a NaN PSNR")?;
    // (parameters, PSNR) for the model-size questions: the front and the smallest good model.
    let by_params: Vec<(f64, f64)> = points.iter().map(|p| (p.params as f64, p.psnr)).collect();
    let smallest_index = smallest_within(&by_params, TOLERANCE_DB)
        .context("the sweep has no point within the tolerance")?;
    let smallest = &points[smallest_index];
    let names: Vec<String> = points.iter().map(label).collect();
    let marker = format!("smallest within {TOLERANCE_DB} dB: {}", label(smallest));
    let axes: [(&str, Cost, &str); 2] = [
        ("sweep_seconds", |p| p.seconds, "training seconds (log)"),
        ("sweep_params", |p| p.params as f64, "parameters (log)"),
    ];
    for (stem, x, x_label) in axes {
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (x(p), p.psnr)).collect();
        let base = Chart::new(
            format!("{name} ({w}x{h}): full-image PSNR after {iters} steps"),
            x_label,
            "PSNR (dB)",
        )
        .with_x_log(true);
        // The chart's own marker is the cheapest model on its x axis; both charts name the
        // same model instead: the smallest (fewest parameters) within the tolerance.
        let mut chart = pictures::pareto_chart(base, &xy, &names, TOLERANCE_DB, "dB");
        chart.markers.clear();
        let chart = chart.with_marker(x(smallest), smallest.psnr, marker.as_str());
        pictures::save_chart(&chart, out.join(stem))?;
    }

    let front = pareto_front(&by_params);
    Ok(SizeSweep {
        points,
        best,
        smallest: smallest_index,
        front,
    })
}
