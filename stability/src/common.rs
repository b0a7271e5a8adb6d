//! What every part shares: the output folder (CSV, SVG), the printed table, the data folder,
//! and small numeric helpers.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use pictures::{Chart, LegendPosition, Series};

/// Boxed errors: the study is a program, not a library.
pub type Res<T = ()> = Result<T, Box<dyn std::error::Error>>;

/// Where a part writes and how big it runs.
pub struct Ctx {
    /// Output folder (created).
    pub out: PathBuf,
    /// The data folder, when it exists (`NERF_DATA_DIR`, default `../shared/data`).
    pub data: Option<PathBuf>,
    /// Smoke-test sizes (a few steps) instead of the documented ones.
    pub quick: bool,
    /// When the run started.
    pub start: Instant,
}

impl Ctx {
    /// `full` normally, `quick` under `--quick`.
    pub fn size<T>(&self, full: T, quick: T) -> T {
        if self.quick {
            quick
        } else {
            full
        }
    }

    /// Seconds since the run started (for the log lines).
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Writes `NAME.csv` with a header line and one line per row (values already formatted).
    pub fn csv(&self, name: &str, header: &[&str], rows: &[Vec<String>]) -> Res {
        let mut s = header.join(",");
        s.push('\n');
        for r in rows {
            s.push_str(&r.join(","));
            s.push('\n');
        }
        let path = self.out.join(format!("{name}.csv"));
        formats::write_atomic(&path, s.as_bytes())?;
        println!("  wrote {}", path.display());
        Ok(())
    }

    /// Writes `NAME.svg` (the SVG only: the study's charts are committed as text).
    pub fn chart(&self, name: &str, chart: &Chart) -> Res {
        let svg = pictures::render_svg(chart)?;
        let path = self.out.join(format!("{name}.svg"));
        formats::write_atomic(&path, svg.as_bytes())?;
        println!("  wrote {}", path.display());
        Ok(())
    }

    /// A data file or folder under the data folder, if the folder and it exist.
    pub fn data_path(&self, rel: &str) -> Option<PathBuf> {
        let p = self.data.as_ref()?.join(rel);
        p.exists().then_some(p)
    }
}

/// The data folder: `NERF_DATA_DIR`, else `../shared/data` from the working directory.
pub fn data_dir() -> Option<PathBuf> {
    let p = std::env::var_os("NERF_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new("..").join("shared").join("data"));
    p.is_dir().then_some(p)
}

/// A chart with the legend where the study's curves leave room.
pub fn chart(title: &str, x: &str, y: &str, legend: LegendPosition) -> Chart {
    let mut c = Chart::new(title, x, y);
    c.legend = legend;
    c
}

/// A line-and-points series.
pub fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series::line_and_points(name, points)
}

/// Prints a table with aligned columns (and returns it, for the log).
pub fn table(header: &[&str], rows: &[Vec<String>]) {
    let n = header.len();
    let mut w: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate().take(n) {
            w[i] = w[i].max(c.len());
        }
    }
    let mut s = String::new();
    let line = |s: &mut String, cells: Vec<&str>| {
        for (i, c) in cells.iter().enumerate() {
            let _ = write!(s, "{:>width$}  ", c, width = w[i]);
        }
        s.push('\n');
    };
    line(&mut s, header.to_vec());
    for r in rows {
        line(&mut s, r.iter().map(|c| c.as_str()).collect());
    }
    print!("{s}");
}

/// `-10 log10(mse)`.
pub fn psnr(mse: f64) -> f64 {
    -10.0 * mse.log10()
}

/// Mean squared error of two equal-length slices, in `f64`.
pub fn mse(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum::<f64>()
        / a.len().max(1) as f64
}

/// A number in a CSV cell or the table: `{:.3e}` for small or large values, else `{:.3}`.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if v.abs() < 1e-2 || v.abs() >= 1e5 {
        format!("{v:.3e}")
    } else {
        format!("{v:.3}")
    }
}

/// `log10(max(v, floor))`, for charts of errors that may be exactly 0.
pub fn log10_floor(v: f64, floor: f64) -> f64 {
    v.max(floor).log10()
}
