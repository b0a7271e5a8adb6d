//! Line charts and scatter plots, drawn once and written as both SVG and PNG.
//!
//! Drawing uses plotters with its SVG and bitmap backends; text is set in the embedded DejaVu
//! Sans (no system fonts), so the PNG looks the same on every machine.

use std::path::{Path, PathBuf};

use image::RgbImage;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;

use formats::{save_png, write_atomic, Error, Result};

use crate::font;
use crate::pareto::{pareto_front, smallest_within};

/// The colours series get in order (Tableau 10), as RGB.
pub const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A polyline through the points in the order given.
    Line,
    /// A dot at each point (a scatter plot).
    Points,
    /// A polyline with a dot at each point.
    LineAndPoints,
}

/// Where the legend box goes inside the plot area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top left corner.
    UpperLeft,
    /// Top right corner.
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner (the default: rising curves such as PSNR leave it empty).
    LowerRight,
}

/// One named set of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points in drawing order; points with a non-finite coordinate are skipped.
    pub points: Vec<(f64, f64)>,
    /// Line, dots, or both.
    pub style: Style,
    /// Colour as RGB; `None` takes the next colour of [`PALETTE`] (by series index).
    pub colour: Option<[u8; 3]>,
}

impl Series {
    /// A series drawn as a line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, Style::Line)
    }

    /// A series drawn as dots.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, Style::Points)
    }

    /// A series drawn as a line with dots.
    pub fn line_and_points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(name, points, Style::LineAndPoints)
    }

    /// A series with the given style and a palette colour.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            name: name.into(),
            points,
            style,
            colour: None,
        }
    }

    /// The same series in colour `rgb`.
    pub fn with_colour(mut self, rgb: [u8; 3]) -> Self {
        self.colour = Some(rgb);
        self
    }
}

/// A highlighted point: a black ring around (x, y) with a label beside it (e.g.
/// "smallest within 0.5 dB").
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Data x.
    pub x: f64,
    /// Data y.
    pub y: f64,
    /// Text beside the ring (may be empty).
    pub label: String,
}

/// The description of one chart; [`save_chart`] writes it as SVG and PNG.
///
/// ```
/// use pictures::{Chart, Series};
/// let dir = tempfile::tempdir().unwrap();
/// let chart = Chart::new("PSNR during training", "step", "PSNR (dB)")
///     .with_series(Series::line("train", vec![(1.0, 12.0), (10.0, 20.0), (100.0, 25.0)]))
///     .with_x_log(true);
/// let (svg, png) = pictures::save_chart(&chart, dir.path().join("psnr")).unwrap();
/// assert!(std::fs::read_to_string(svg).unwrap().contains("PSNR during training"));
/// assert_eq!(image::open(png).unwrap().width(), chart.width);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// X axis description.
    pub x_label: String,
    /// Y axis description.
    pub y_label: String,
    /// Logarithmic x axis (ticks at powers of ten); every x must then be > 0.
    pub x_log: bool,
    /// The data.
    pub series: Vec<Series>,
    /// Highlighted points with labels.
    pub markers: Vec<Marker>,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Size in pixels (SVG user units and PNG pixels), default 900 x 560.
    pub width: u32,
    /// See `width`.
    pub height: u32,
}

impl Chart {
    /// An empty chart with a linear x axis, the legend at the lower right, 900 x 560 pixels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_log: false,
            series: Vec::new(),
            markers: Vec::new(),
            legend: LegendPosition::LowerRight,
            width: 900,
            height: 560,
        }
    }

    /// Add a series.
    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Add a highlighted point.
    pub fn with_marker(mut self, x: f64, y: f64, label: impl Into<String>) -> Self {
        self.markers.push(Marker {
            x,
            y,
            label: label.into(),
        });
        self
    }

    /// Choose a logarithmic (`true`) or linear x axis.
    pub fn with_x_log(mut self, x_log: bool) -> Self {
        self.x_log = x_log;
        self
    }
}

/// The chart of a model-size sweep, added to `base` (which gives title, axis labels and the
/// x scale): every model as a grey dot, the Pareto front of `points: [(cost, value)]` (low
/// cost, high value; see [`pareto_front`]) as a red line with dots, and a ring on the
/// cheapest model within `tolerance` of the best value ([`smallest_within`]), labelled
/// `"smallest within {tolerance} {unit}: {name}"` (`names` gives one name per point, or is
/// empty).
///
/// ```
/// use pictures::{pareto_chart, Chart};
/// let pts = [(1.0e3, 20.0), (5.0e4, 27.0), (2.0e5, 29.8), (8.0e5, 30.0), (9.0e5, 25.0)];
/// let base = Chart::new("PSNR vs size", "parameters", "PSNR (dB)").with_x_log(true);
/// let chart = pareto_chart(base, &pts, &["a", "b", "c", "d", "e"], 0.5, "dB");
/// assert_eq!(chart.series[1].points.len(), 4); // "e" is dominated by "d"
/// assert_eq!(chart.markers[0].label, "smallest within 0.5 dB: c");
/// ```
pub fn pareto_chart<S: AsRef<str>>(
    base: Chart,
    points: &[(f64, f64)],
    names: &[S],
    tolerance: f64,
    unit: &str,
) -> Chart {
    let front: Vec<(f64, f64)> = pareto_front(points)
        .into_iter()
        .map(|i| points[i])
        .collect();
    let mut chart = base
        .with_series(Series::points("models", points.to_vec()).with_colour([127, 127, 127]))
        .with_series(Series::line_and_points("Pareto front", front).with_colour([214, 39, 40]));
    if let Some(i) = smallest_within(points, tolerance) {
        let mut label = format!("smallest within {tolerance} {unit}");
        let label_len = label.trim_end().len();
        label.truncate(label_len);
        if let Some(name) = names.get(i) {
            label.push_str(": ");
            label.push_str(name.as_ref());
        }
        chart = chart.with_marker(points[i].0, points[i].1, label);
    }
    chart
}

/// Shortest readable tick label: plain decimals between 1e-3 and 1e5, `1e6` style outside.
fn fmt_tick(v: f64, decimals: Option<usize>) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{:e}", (v * 1e6).round() / 1e6);
        // Clean float noise in the mantissa: 2.0000000001e5 -> 2e5.
        if let Some((m, e)) = s.split_once('e') {
            let m: f64 = m.parse().unwrap_or(0.0);
            let m = (m * 1e3).round() / 1e3;
            return format!("{m}e{e}");
        }
        return s;
    }
    match decimals {
        Some(d) => format!("{v:.d$}"),
        None => {
            let s = format!("{v:.6}");
            let s = s.trim_end_matches('0').trim_end_matches('.');
            s.to_string()
        }
    }
}

/// The nice number nearest `x`: 1, 2, 5 or 10 times a power of ten (Heckbert).
fn nice(x: f64) -> f64 {
    let e = x.log10().floor();
    let f = x / 10f64.powf(e);
    let n = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    n * 10f64.powf(e)
}

/// Nice linear ticks inside [lo, hi] (about `target` of them) and the decimals they need.
fn linear_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, usize) {
    let step = nice((hi - lo) / (target.max(2) - 1) as f64);
    let start = (lo / step).ceil() * step;
    let mut ticks = Vec::new();
    let mut k = 0;
    loop {
        let t = start + k as f64 * step;
        if t > hi + step * 1e-9 {
            break;
        }
        // Snap values like 0.30000000000000004 to the grid.
        ticks.push((t / step).round() * step);
        k += 1;
        if k > 1000 {
            break;
        }
    }
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    (ticks, decimals)
}

/// Ticks on a log axis, in log10 space [lo, hi]: powers of ten (every k-th when there are
/// many), or for less than about a decade nice linear ticks mapped to log space. Also the
/// light grid at 2..9 times each power, and whether labels need fixed decimals.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>, Option<usize>) {
    let first = lo.ceil() as i64;
    let last = hi.floor() as i64;
    let count = (last - first + 1).max(0);
    let mut light = Vec::new();
    if hi - lo <= 8.0 {
        for k in (lo.floor() as i64)..=(hi.ceil() as i64) {
            for m in 2..=9 {
                let v = (m as f64 * 10f64.powi(k as i32)).log10();
                if v >= lo && v <= hi {
                    light.push(v);
                }
            }
        }
    }
    if count >= 2 {
        let stride = ((count as f64) / 8.0).ceil().max(1.0) as i64;
        let bold = (first..=last)
            .filter(|k| (k - first) % stride == 0)
            .map(|k| k as f64)
            .collect();
        (bold, light, None)
    } else {
        let (lin, decimals) = linear_ticks(10f64.powf(lo), 10f64.powf(hi), 5);
        let bold = lin
            .into_iter()
            .filter(|&v| v > 0.0)
            .map(f64::log10)
            .collect();
        (bold, Vec::new(), Some(decimals))
    }
}

/// The data range of one axis, padded by 5% (or widened when all values are equal).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let pad = (lo.abs() * 0.1).max(0.5);
        return (lo - pad, hi + pad);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

/// A chart's points after validation and the log transform of x.
struct Prepared {
    series: Vec<Vec<(f64, f64)>>,
    markers: Vec<(f64, f64)>,
    x: (f64, f64),
    y: (f64, f64),
}

fn prepare(chart: &Chart) -> Result<Prepared> {
    if chart.width < 200 || chart.height < 150 || chart.width > 10_000 || chart.height > 10_000 {
        return Err(Error::input(format!(
            "chart size must be between 200x150 and 10000x10000, got {}x{}",
            chart.width, chart.height
        )));
    }
    let tx = |x: f64| if chart.x_log { x.log10() } else { x };
    let mut series = Vec::with_capacity(chart.series.len());
    for s in &chart.series {
        let mut pts = Vec::with_capacity(s.points.len());
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            if chart.x_log && x <= 0.0 {
                return Err(Error::input(format!(
                    "series \"{}\": x = {x} cannot be drawn on a log axis (x must be > 0)",
                    s.name
                )));
            }
            pts.push((tx(x), y));
        }
        series.push(pts);
    }
    let mut markers = Vec::new();
    for m in &chart.markers {
        if !(m.x.is_finite() && m.y.is_finite()) || (chart.x_log && m.x <= 0.0) {
            return Err(Error::input(format!(
                "marker \"{}\" at ({}, {}) cannot be drawn",
                m.label, m.x, m.y
            )));
        }
        markers.push((tx(m.x), m.y));
    }
    let all = series.iter().flatten().chain(markers.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    Ok(Prepared {
        series,
        markers,
        x: padded(x0, x1),
        y: padded(y0, y1),
    })
}

/// A linear f64 axis with tick positions chosen by us (plotters' own numeric ranges pick
/// their ticks themselves; `WithKeyPoints` over them cannot take a label formatter).
#[derive(Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value - self.lo) / (self.hi - self.lo);
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    p: &Prepared,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (x_bold, x_light, x_dec) = if chart.x_log {
        log_ticks(p.x.0, p.x.1)
    } else {
        let (t, d) = linear_ticks(p.x.0, p.x.1, 8);
        (t, Vec::new(), Some(d))
    };
    let (y_bold, y_dec) = linear_ticks(p.y.0, p.y.1, 7);
    let x_log = chart.x_log;
    // Powers of ten all as `1e4` when any of them needs it, so the axis reads consistently.
    let x_sci = x_log && x_dec.is_none() && x_bold.iter().any(|&k| !(-3.0..5.0).contains(&k));
    let x_fmt = move |v: &f64| {
        if x_sci {
            format!("1e{}", v.round() as i64)
        } else if x_log {
            fmt_tick(10f64.powf(*v), x_dec)
        } else {
            fmt_tick(*v, x_dec)
        }
    };
    let y_fmt = move |v: &f64| fmt_tick(*v, Some(y_dec));

    let mut cc = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 22).into_font())
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(
            Axis {
                lo: p.x.0,
                hi: p.x.1,
                bold: x_bold,
                light: x_light,
            },
            Axis {
                lo: p.y.0,
                hi: p.y.1,
                bold: y_bold,
                light: Vec::new(),
            },
        )
        .map_err(e)?;
    cc.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 14).into_font())
        .axis_desc_style(("sans-serif", 16).into_font())
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(e)?;

    for (i, (s, pts)) in chart.series.iter().zip(&p.series).enumerate() {
        let colour = rgb(s.colour.unwrap_or(PALETTE[i % PALETTE.len()]));
        let line = colour.stroke_width(2);
        let dot = colour.filled();
        match s.style {
            Style::Line => {
                cc.draw_series(LineSeries::new(pts.iter().copied(), line))
                    .map_err(e)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line));
            }
            Style::Points => {
                cc.draw_series(pts.iter().map(|&q| Circle::new(q, 4, dot)))
                    .map_err(e)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, dot));
            }
            Style::LineAndPoints => {
                cc.draw_series(LineSeries::new(pts.iter().copied(), line))
                    .map_err(e)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, 0), (20, 0)], line)
                            + Circle::new((10, 0), 4, dot)
                    });
                cc.draw_series(pts.iter().map(|&q| Circle::new(q, 4, dot)))
                    .map_err(e)?;
            }
        }
    }

    let label_font = ("sans-serif", 14).into_font().color(&BLACK);
    let mid_x = (p.x.0 + p.x.1) / 2.0;
    for (m, &(x, y)) in chart.markers.iter().zip(&p.markers) {
        // Put the label on the side of the ring with more room.
        let w = font::text_width(&m.label, 14.0) as i32;
        let dx = if x > mid_x { -w - 12 } else { 12 };
        cc.draw_series(std::iter::once(
            EmptyElement::at((x, y))
                + Circle::new((0, 0), 9, BLACK.stroke_width(2))
                + Text::new(m.label.clone(), (dx, -22), label_font.clone()),
        ))
        .map_err(e)?;
    }

    if !chart.series.is_empty() {
        let pos = match chart.legend {
            LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
            LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
            LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
            LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
        };
        cc.configure_series_labels()
            .position(pos)
            .label_font(("sans-serif", 14).into_font())
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draw `chart` as an SVG document.
pub fn render_svg(chart: &Chart) -> Result<String> {
    font::register_plotters_fonts();
    let p = prepare(chart)?;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (chart.width, chart.height)).into_drawing_area();
        draw(&root, chart, &p).map_err(|m| Error::input(format!("drawing the SVG failed: {m}")))?;
    }
    Ok(svg)
}

/// Draw `chart` as an RGB bitmap of `chart.width` x `chart.height` pixels.
pub fn render_png(chart: &Chart) -> Result<RgbImage> {
    font::register_plotters_fonts();
    let p = prepare(chart)?;
    let mut buf = vec![0u8; chart.width as usize * chart.height as usize * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (chart.width, chart.height)).into_drawing_area();
        draw(&root, chart, &p).map_err(|m| Error::input(format!("drawing the PNG failed: {m}")))?;
    }
    Ok(RgbImage::from_raw(chart.width, chart.height, buf).expect("buffer sized for the chart"))
}

/// Write `chart` as `STEM.svg` and `STEM.png` (atomically each) and return the two paths.
/// `stem` is a path without extension, e.g. `runs/fox/psnr`.
pub fn save_chart(chart: &Chart, stem: impl AsRef<Path>) -> Result<(PathBuf, PathBuf)> {
    let stem = stem.as_ref();
    let with_ext = |ext: &str| {
        let mut s = stem.as_os_str().to_owned();
        s.push(".");
        s.push(ext);
        PathBuf::from(s)
    };
    let (svg_path, png_path) = (with_ext("svg"), with_ext("png"));
    let svg = render_svg(chart).map_err(|e| e.at(&svg_path))?;
    let png = render_png(chart).map_err(|e| e.at(&png_path))?;
    write_atomic(&svg_path, svg.as_bytes())?;
    save_png(&png_path, &png)?;
    Ok((svg_path, png_path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ticks_are_nice() {
        // 0..10 with ~8 ticks: step nice(10/7 = 1.43) = 1 -> 0, 1, ..., 10
        let (t, d) = linear_ticks(0.0, 10.0, 8);
        assert_eq!(t.len(), 11);
        assert_eq!(d, 0);
        // 10.6..31.3 with ~7 ticks: step nice(20.7/6 = 3.45) = 5 -> 15, 20, 25, 30
        let (t, _) = linear_ticks(10.6, 31.3, 7);
        assert_eq!(t, vec![15.0, 20.0, 25.0, 30.0]);
        // 0.1..0.45 with ~5 ticks: step nice(0.0875) = 0.1 -> 0.1, 0.2, 0.3, 0.4 (1 decimal)
        let (t, d) = linear_ticks(0.1, 0.45, 5);
        assert_eq!(t.len(), 4);
        assert!((t[2] - 0.3).abs() < 1e-12);
        assert_eq!(d, 1);
    }

    #[test]
    fn log_ticks_are_powers_of_ten() {
        let (bold, light, dec) = log_ticks(0.0, 4.0);
        assert_eq!(bold, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
        assert!(light.contains(&2f64.log10()));
        assert_eq!(dec, None);
        // Less than a decade (20 .. 80): linear ticks mapped to log space.
        let (bold, _, _) = log_ticks(20f64.log10(), 80f64.log10());
        assert!(bold.len() >= 2);
        assert!(bold
            .iter()
            .all(|v| (20f64.log10()..=80f64.log10()).contains(v)));
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(fmt_tick(1000.0, None), "1000");
        assert_eq!(fmt_tick(1e6, None), "1e6");
        assert_eq!(fmt_tick(0.01, None), "0.01");
        assert_eq!(fmt_tick(2.5, Some(1)), "2.5");
        assert_eq!(fmt_tick(2.5e-5, None), "2.5e-5");
    }
}
