//! `nerf fit-image IMAGE --sweep`: the model-size study. Trains every config of a
//! [`SweepGrid`] (`field2d::sweep`), writes `sweep.csv` and the two speed-vs-accuracy charts
//! (PSNR against seconds and against parameters, log x), each marking the Pareto front and the
//! smallest model within 0.5 dB of the best, and prints that model.

use std::path::Path;

use anyhow::{Context, Result};
use artifacts::{pareto_front, smallest_within};
use artifacts::{Chart, MetricsWriter};
use field2d::{FieldConfig, SweepGrid, SweepPoint};

/// The cost axis of a sweep chart: training seconds or parameter count of a point.
type Cost = fn(&SweepPoint) -> f64;
use serde::Serialize;

use crate::fit_image::{grouped, ImageInfo, Input};
use crate::progress;

/// Columns of `sweep.csv`.
pub const SWEEP_COLUMNS: [&str; 6] = ["freqs", "width", "depth", "params", "seconds", "psnr"];
/// The smallest model is the one with the fewest parameters within this many dB of the best.
const TOLERANCE_DB: f64 = 0.5;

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

/// `L=10 w=256 d=4`.
fn label(p: &SweepPoint) -> String {
    format!("L={} w={} d={}", p.freqs, p.width, p.depth)
}

/// Runs the sweep of `grid` around `base` (its lr, batch and seed) for `iters` steps a config
/// and writes its files into `out` (which exists and is writable).
pub fn run(
    input: Input,
    grid: &SweepGrid,
    base: &FieldConfig,
    iters: u64,
    out: &Path,
) -> Result<()> {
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
    artifacts::write_json_atomic(out.join("config.json"), &config)?;

    let n = grid.len();
    let bar = progress::configs(n as u64);
    let points = field2d::sweep(&input.target, grid, base, iters, |i, p| {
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
    })
    .context("the sweep failed")?;
    bar.finish_and_clear();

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

    let best = points
        .iter()
        .filter(|p| !p.psnr.is_nan())
        .max_by(|a, b| a.psnr.total_cmp(&b.psnr))
        .context("every config of the sweep ended with a NaN PSNR")?;
    // (parameters, PSNR) for the model-size questions: the front and the smallest good model.
    let by_params: Vec<(f64, f64)> = points.iter().map(|p| (p.params as f64, p.psnr)).collect();
    let smallest = &points[smallest_within(&by_params, TOLERANCE_DB)
        .context("the sweep has no point within the tolerance")?];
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
        let mut chart = artifacts::pareto_chart(base, &xy, &names, TOLERANCE_DB, "dB");
        chart.markers.clear();
        let chart = chart.with_marker(x(smallest), smallest.psnr, marker.as_str());
        artifacts::save_chart(&chart, out.join(stem))?;
    }

    let front: Vec<String> = pareto_front(&by_params)
        .into_iter()
        .map(|i| format!("{} {:.2} dB", label(&points[i]), points[i].psnr))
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
    println!(
        "wrote {}: config.json sweep.csv sweep_seconds.svg sweep_seconds.png sweep_params.svg sweep_params.png",
        out.display()
    );
    Ok(())
}
