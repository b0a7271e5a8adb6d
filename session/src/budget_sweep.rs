//! The speed-against-accuracy study of NeRF models (`nerf sweep DATA`): the built-in
//! candidates ([`CANDIDATES`]: `spec`, `default`, `fast`, `fast-small`, `fast-large`), the `nerf train`
//! command that trains each for the largest budget (evaluating when its training time first
//! reaches each budget, so every budget's PSNR comes from the same run), and the analysis and
//! report of the finished runs:
//!
//! | file | what |
//! | --- | --- |
//! | `config.json` | what was swept: data, budgets, seed, the candidates and their `nerf train` arguments ([`SweepConfig`]) |
//! | `runs/NAME/` | the run directory of each candidate (`metrics.csv`, `summary.json`, ...) |
//! | `sweep.csv` | one row per (candidate, budget): [`SWEEP_COLUMNS`] |
//! | `sweep.md` | the tables: per candidate, PSNR per budget, and per budget the smallest model within 0.5 dB of the best and the Pareto front |
//! | `psnr_seconds.{svg,png}` | validation PSNR against training seconds (log x), one line per candidate, the Pareto front marked |

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use pictures::{pareto_front, smallest_within, Chart, Series};
use serde::{Deserialize, Serialize};

use crate::data::{DataInfo, DataOptions};
use crate::engine::Progress;
use crate::nerf_run::grouped;
use crate::run_dir::{CONFIG_FILE, METRICS_FILE, SUMMARY_FILE};

/// Columns of `sweep.csv`. `seconds` is the training time at the evaluation of the budget
/// (the first step at or past `budget_seconds`), the x of the chart and of the Pareto front;
/// `steps` and `seconds_per_step` are those at that evaluation; `pareto` is `true` for a
/// point on the Pareto front of all (seconds, PSNR) points of the sweep.
pub const SWEEP_COLUMNS: [&str; 10] = [
    "config",
    "params",
    "budget_seconds",
    "seconds",
    "steps",
    "seconds_per_step",
    "val_psnr",
    "render_seconds_per_frame",
    "peak_rss_bytes",
    "pareto",
];

/// The smallest model is the one with the fewest parameters within this many dB of the best.
pub const TOLERANCE_DB: f64 = 0.5;

/// The budgets when `--budgets` is not given (training seconds). Short enough for a default
/// run (5 configurations x 2 minutes of training plus their evaluations: about 13 minutes on
/// lego at 200x200); the headline study of the README passes longer ones.
pub const DEFAULT_BUDGETS: &str = "30,60,120";

/// One configuration of the sweep: a preset and the model flags that change its size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Candidate {
    /// The name in `--configs`, the tables and the chart.
    pub name: &'static str,
    /// `--preset` of `nerf train`.
    pub preset: &'static str,
    /// `--log2-table-size` (hash table entries per level, log 2), when not the preset's.
    pub log2_table_size: Option<u32>,
    /// `--hidden` (the fast preset's tiny networks' hidden width), when not the preset's.
    pub hidden: Option<usize>,
    /// `--levels` (the fast preset's hash-grid levels), when not the preset's.
    pub levels: Option<usize>,
    /// The model in words.
    pub about: &'static str,
}

/// The built-in configurations, in the order they are trained and listed.
pub const CANDIDATES: [Candidate; 5] = [
    Candidate {
        name: "spec",
        preset: "spec",
        log2_table_size: None,
        hidden: None,
        levels: None,
        about: "the course's model: positional encoding, 8 x 256 MLP",
    },
    Candidate {
        name: "default",
        preset: "fast",
        log2_table_size: None,
        hidden: None,
        levels: None,
        about: "the fast preset as `nerf train` sizes it for the data and the budget",
    },
    Candidate {
        name: "fast",
        preset: "fast",
        log2_table_size: Some(17),
        hidden: Some(64),
        levels: Some(16),
        about: "hash grid (16 levels of 2^17 entries), tiny MLPs of width 64",
    },
    Candidate {
        name: "fast-small",
        preset: "fast",
        log2_table_size: Some(15),
        hidden: Some(32),
        levels: Some(16),
        about: "hash grid (16 levels of 2^15 entries), tiny MLPs of width 32",
    },
    Candidate {
        name: "fast-large",
        preset: "fast",
        log2_table_size: Some(19),
        hidden: Some(128),
        levels: Some(16),
        about: "hash grid (16 levels of 2^19 entries), tiny MLPs of width 128",
    },
];

/// Checks `--budgets`: at least one, each finite and > 0, strictly increasing.
pub fn check_budgets(budgets: &[f64]) -> Result<()> {
    if budgets.is_empty() {
        bail!("--budgets needs at least one number of seconds");
    }
    for &b in budgets {
        if !(b.is_finite() && b > 0.0) {
            bail!("--budgets must be finite and > 0 seconds each, got {b}");
        }
    }
    for w in budgets.windows(2) {
        if w[1] <= w[0] {
            bail!("--budgets must be increasing, got {} after {}", w[1], w[0]);
        }
    }
    Ok(())
}

/// The models that `--configs` names (all of [`CANDIDATES`] for `None`), in the order given;
/// unknown and repeated names are errors.
pub fn select_candidates(names: Option<&[String]>) -> Result<Vec<Candidate>> {
    let Some(names) = names else {
        return Ok(CANDIDATES.to_vec());
    };
    let known = || CANDIDATES.map(|m| m.name).join(", ");
    if names.is_empty() || names.iter().all(|n| n.trim().is_empty()) {
        bail!("--configs needs at least one name of: {}", known());
    }
    let mut picked: Vec<Candidate> = Vec::new();
    for name in names {
        let name = name.trim();
        let Some(m) = CANDIDATES.iter().find(|m| m.name == name) else {
            bail!(
                "--configs: unknown configuration {name:?}; known: {}",
                known()
            );
        };
        if picked.iter().any(|p| p.name == name) {
            bail!("--configs names {name:?} twice");
        }
        picked.push(*m);
    }
    Ok(picked)
}

/// The data flags of `nerf train` that reproduce `args`; `--background` only when the sweep
/// was given one (`background_given`), so that without it each child trains on its preset's
/// default background, as `nerf train` would (random for the fast preset on RGBA images).
fn data_flags(args: &DataOptions, background_given: bool) -> Vec<OsString> {
    let background = background_given.then(|| ("--background", args.background.to_string()));
    background
        .into_iter()
        .chain([
            ("--downscale", args.downscale.to_string()),
            ("--holdout-every", args.holdout_every.to_string()),
        ])
        .flat_map(|(flag, v)| [OsString::from(flag), OsString::from(v)])
        .collect()
}

/// The arguments of the `nerf train` child that trains `model` (after the program name):
/// `train DATA --preset P --minutes M --eval-seconds B1,... --eval-every 0 --out RUN --seed S
/// [model flags] [data flags]` (evaluations at the budgets and at the end only; `--background`
/// only when `background_given`).
pub fn train_args(
    model: &Candidate,
    data: &Path,
    data_args: &DataOptions,
    background_given: bool,
    budgets: &[f64],
    seed: u64,
    run: &Path,
) -> Vec<OsString> {
    let largest = budgets.last().copied().unwrap_or(0.0);
    let evals: Vec<String> = budgets.iter().map(|b| b.to_string()).collect();
    let mut a: Vec<OsString> = vec!["train".into(), data.into()];
    let text = |v: String| Some(OsString::from(v));
    let size = |v: Option<usize>| v.map(|v| OsString::from(v.to_string()));
    let flags = [
        ("--preset", text(model.preset.to_string())),
        ("--minutes", text((largest / 60.0).to_string())),
        ("--eval-seconds", text(evals.join(","))),
        ("--eval-every", text("0".to_string())),
        ("--out", Some(run.into())),
        ("--seed", text(seed.to_string())),
        (
            "--log2-table-size",
            size(model.log2_table_size.map(|k| k as usize)),
        ),
        ("--hidden", size(model.hidden)),
        ("--levels", size(model.levels)),
    ];
    // the flags the candidate sets, in this order (a size not set is the preset's own)
    for (flag, value) in flags {
        if let Some(v) = value {
            a.push(flag.into());
            a.push(v);
        }
    }
    a.extend(data_flags(data_args, background_given));
    a
}

/// A configuration in `config.json`: the model and its exact `nerf train` command.
#[derive(Serialize)]
struct ConfigEntry {
    #[serde(flatten)]
    model: Candidate,
    train_args: Vec<String>,
}

/// `config.json` of a sweep.
#[derive(Serialize)]
pub struct SweepConfig {
    command: &'static str,
    version: &'static str,
    data: DataInfo,
    budgets_seconds: Vec<f64>,
    seed: u64,
    tolerance_db: f64,
    configs: Vec<ConfigEntry>,
}

impl SweepConfig {
    /// The record of a sweep of `candidates` on `data`, each trained by the `nerf train`
    /// arguments of the same index in `commands` ([`train_args`]).
    pub fn new(
        data: DataInfo,
        budgets: &[f64],
        seed: u64,
        candidates: &[Candidate],
        commands: &[Vec<OsString>],
    ) -> Self {
        SweepConfig {
            command: "sweep",
            version: env!("CARGO_PKG_VERSION"),
            data,
            budgets_seconds: budgets.to_vec(),
            seed,
            tolerance_db: TOLERANCE_DB,
            configs: candidates
                .iter()
                .zip(commands)
                .map(|(m, c)| ConfigEntry {
                    model: *m,
                    train_args: c.iter().map(|a| a.to_string_lossy().into_owned()).collect(),
                })
                .collect(),
        }
    }
}

/// `summary.json` of a `nerf train` run (fields this sweep does not use are ignored).
#[derive(Deserialize, Debug, Clone, PartialEq)]
pub struct Summary {
    /// The preset.
    pub preset: String,
    /// Parameters of the model.
    pub params: u64,
    /// Steps trained.
    pub steps: u64,
    /// Training seconds (evaluation excluded).
    pub seconds: f64,
    /// `seconds / steps`.
    pub seconds_per_step: f64,
    /// Peak resident memory of the run's process.
    #[serde(default)]
    pub peak_rss_bytes: Option<u64>,
    /// The last evaluation's mean validation PSNR.
    #[serde(default)]
    pub val_psnr: Option<f64>,
    /// Mean seconds to render one validation view at the last evaluation.
    #[serde(default)]
    pub render_seconds_per_frame: Option<f64>,
}

/// One (config, budget) point of the sweep: a row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The configuration's name.
    pub config: String,
    /// Its parameter count.
    pub params: u64,
    /// The budget, training seconds.
    pub budget: f64,
    /// Training seconds at the evaluation of the budget.
    pub seconds: f64,
    /// Steps at that evaluation.
    pub steps: u64,
    /// Mean validation PSNR there, dB.
    pub val_psnr: f64,
    /// From the run's summary.
    pub render_seconds_per_frame: Option<f64>,
    /// From the run's summary.
    pub peak_rss_bytes: Option<u64>,
    /// On the Pareto front of all (seconds, PSNR) points ([`mark_pareto`]).
    pub pareto: bool,
}

impl Point {
    /// Training seconds per step up to this evaluation.
    pub fn seconds_per_step(&self) -> f64 {
        self.seconds / self.steps.max(1) as f64
    }
}

/// A finished configuration: its summary and one point per budget that its evaluations
/// reached.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The configuration's name.
    pub name: String,
    /// `summary.json`.
    pub summary: Summary,
    /// Points in budget order.
    pub points: Vec<Point>,
}

/// The budget's evaluation among `evals: [(step, seconds, PSNR)]` (in file order): the first
/// at or past the budget, to a relative 1e-6 (the largest budget reaches `nerf train` as
/// `--minutes B/60`, which may come back as a hair less than B); `None` when the run never
/// reached it.
pub fn evaluation_for(evals: &[(u64, f64, f64)], budget: f64) -> Option<(u64, f64, f64)> {
    evals.iter().find(|e| e.1 >= budget * (1.0 - 1e-6)).copied()
}

/// Reads the run directory `dir` of configuration `name` (`metrics.csv`, `summary.json`)
/// and picks the evaluation of each budget ([`evaluation_for`]); budgets that no evaluation
/// reached are left out of `points`.
pub fn read_run(dir: &Path, name: &str, budgets: &[f64]) -> Result<RunResult> {
    let path = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let summary: Summary = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a `nerf train` summary", path.display()))?;
    let metrics_path = dir.join(METRICS_FILE);
    let metrics = formats::read_metrics(&metrics_path)?;
    let column = |c: &str| {
        metrics
            .column(c)
            .with_context(|| format!("{}: no column {c}", metrics_path.display()))
    };
    let (steps, seconds, val) = (column("step")?, column("seconds")?, column("val_psnr")?);
    let evals: Vec<(u64, f64, f64)> = (0..steps.len())
        .filter_map(|i| Some((steps[i]? as u64, seconds[i]?, val[i]?)))
        .collect();
    let points = budgets
        .iter()
        .filter_map(|&budget| {
            let (steps, seconds, psnr) = evaluation_for(&evals, budget)?;
            Some(Point {
                config: name.to_string(),
                params: summary.params,
                budget,
                seconds,
                steps,
                val_psnr: psnr,
                render_seconds_per_frame: summary.render_seconds_per_frame,
                peak_rss_bytes: summary.peak_rss_bytes,
                pareto: false,
            })
        })
        .collect();
    Ok(RunResult {
        name: name.to_string(),
        summary,
        points,
    })
}

/// Sets `pareto` on the points of the Pareto front of all `(seconds, val_psnr)` points
/// (fewer seconds and more dB are better; see [`pictures::pareto_front`]).
pub fn mark_pareto(points: &mut [Point]) {
    let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.seconds, p.val_psnr)).collect();
    for p in points.iter_mut() {
        p.pareto = false;
    }
    for i in pareto_front(&xy) {
        points[i].pareto = true;
    }
}

/// The points of `budget`, in the order of `points`.
fn at_budget(points: &[Point], budget: f64) -> Vec<&Point> {
    points.iter().filter(|p| p.budget == budget).collect()
}

/// The smallest model (fewest parameters) within [`TOLERANCE_DB`] of the best PSNR at
/// `budget`, and the best: `(smallest, best)`; `None` when no point of the budget has a
/// finite PSNR.
pub fn smallest_at(points: &[Point], budget: f64) -> Option<(&Point, &Point)> {
    let here = at_budget(points, budget);
    let xy: Vec<(f64, f64)> = here.iter().map(|p| (p.params as f64, p.val_psnr)).collect();
    let small = here[smallest_within(&xy, TOLERANCE_DB)?];
    let best = here
        .iter()
        .filter(|p| p.val_psnr.is_finite())
        .max_by(|a, b| a.val_psnr.total_cmp(&b.val_psnr))?;
    Some((small, best))
}

/// `sweep.csv`: the header [`SWEEP_COLUMNS`] and one row per point (numbers in Rust's
/// shortest round-trip form, missing values empty, `pareto` as `true`/`false`).
pub fn csv_text(points: &[Point]) -> String {
    let num = |v: f64| {
        if v.is_nan() {
            "NaN".to_string()
        } else {
            v.to_string()
        }
    };
    let mut s = SWEEP_COLUMNS.join(",") + "\n";
    for p in points {
        let cells = [
            p.config.clone(),
            p.params.to_string(),
            num(p.budget),
            num(p.seconds),
            p.steps.to_string(),
            num(p.seconds_per_step()),
            num(p.val_psnr),
            p.render_seconds_per_frame.map(num).unwrap_or_default(),
            p.peak_rss_bytes.map(|b| b.to_string()).unwrap_or_default(),
            p.pareto.to_string(),
        ];
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// `30 s`, `2.5 s`.
pub fn secs(b: f64) -> String {
    format!("{b} s")
}

/// `27.31 dB`.
pub fn db(v: f64) -> String {
    format!("{v:.2} dB")
}

fn opt(v: Option<String>) -> String {
    v.unwrap_or_else(|| "-".into())
}

/// The smallest-within-tolerance sentence for the largest budget (the last line on stdout).
pub fn conclusion(points: &[Point], budgets: &[f64]) -> Option<String> {
    let last = *budgets.last()?;
    let (small, best) = smallest_at(points, last)?;
    let beside = if small.config == best.config {
        "the best".to_string()
    } else {
        format!("best: {} {}", best.config, db(best.val_psnr))
    };
    Some(format!(
        "smallest model within {TOLERANCE_DB} dB of the best at {}: {} ({} parameters, {}; {beside})",
        secs(last),
        small.config,
        grouped(small.params as usize),
        db(small.val_psnr)
    ))
}

/// `sweep.md`: a table of the configurations (parameters, s/step, render time per frame,
/// peak memory, final PSNR), their PSNR at each budget, and for each budget the best, the
/// smallest model within [`TOLERANCE_DB`] of it, and the configurations on the Pareto front.
pub fn markdown(title: &str, runs: &[RunResult], points: &[Point], budgets: &[f64]) -> String {
    let mut s = format!("# {title}\n\n{}", tables(runs, points, budgets));
    if let Some(line) = conclusion(points, budgets) {
        s.push_str(&format!("\n{}\n", capitalise(&line)));
    }
    s
}

/// The three tables of [`markdown`] (also printed on stdout).
pub fn tables(runs: &[RunResult], points: &[Point], budgets: &[f64]) -> String {
    let mut s = String::new();
    let last = budgets.last().copied().unwrap_or(0.0);
    s.push_str(&format!(
        "| config | parameters | s/step | render s/frame | peak MiB | PSNR at {} |\n",
        secs(last)
    ));
    s.push_str("| --- | ---: | ---: | ---: | ---: | ---: |\n");
    for r in runs {
        let sm = &r.summary;
        let final_psnr = r
            .points
            .iter()
            .find(|p| p.budget == last)
            .map(|p| db(p.val_psnr));
        s.push_str(&format!(
            "| {} | {} | {:.3} | {} | {} | {} |\n",
            r.name,
            grouped(sm.params as usize),
            sm.seconds_per_step,
            opt(sm.render_seconds_per_frame.map(|v| format!("{v:.3}"))),
            opt(sm
                .peak_rss_bytes
                .map(|b| format!("{:.0}", b as f64 / (1u64 << 20) as f64))),
            opt(final_psnr)
        ));
    }

    s.push_str("\nValidation PSNR at each training-seconds budget:\n\n| config |");
    for &b in budgets {
        s.push_str(&format!(" {} |", secs(b)));
    }
    s.push_str("\n| --- |");
    s.push_str(&" ---: |".repeat(budgets.len()));
    s.push('\n');
    for r in runs {
        s.push_str(&format!("| {} |", r.name));
        for &b in budgets {
            let cell = r.points.iter().find(|p| p.budget == b).map(|p| {
                let star = if p.pareto { " *" } else { "" };
                format!("{}{star}", db(p.val_psnr))
            });
            s.push_str(&format!(" {} |", opt(cell)));
        }
        s.push('\n');
    }
    s.push_str("\n(* on the Pareto front of all (training seconds, PSNR) points)\n\n");

    s.push_str(&format!(
        "| budget | best | smallest within {TOLERANCE_DB} dB of the best | on the Pareto front |\n"
    ));
    s.push_str("| ---: | --- | --- | --- |\n");
    for &b in budgets {
        let here = at_budget(points, b);
        let front: Vec<&str> = here
            .iter()
            .filter(|p| p.pareto)
            .map(|p| p.config.as_str())
            .collect();
        let (small, best) = match smallest_at(points, b) {
            Some((small, best)) => (
                format!(
                    "{} ({} parameters, {})",
                    small.config,
                    grouped(small.params as usize),
                    db(small.val_psnr)
                ),
                format!("{} ({})", best.config, db(best.val_psnr)),
            ),
            None => ("-".into(), "-".into()),
        };
        let front = if front.is_empty() {
            "-".to_string()
        } else {
            front.join(", ")
        };
        s.push_str(&format!("| {} | {best} | {small} | {front} |\n", secs(b)));
    }
    s
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

/// The colour of the Pareto front (the red of `pictures::pareto_chart`); the configurations
/// take the other colours of the palette.
const FRONT_COLOUR: [u8; 3] = [214, 39, 40];

/// `psnr_seconds`: validation PSNR against training seconds (log x), one line with dots per
/// configuration, the Pareto front over all points as a red line, and a ring on the smallest
/// model within [`TOLERANCE_DB`] at the largest budget.
pub fn chart(title: &str, runs: &[RunResult], points: &[Point], budgets: &[f64]) -> Chart {
    let mut chart =
        Chart::new(title, "training seconds (log)", "validation PSNR (dB)").with_x_log(true);
    let colours = pictures::PALETTE.into_iter().filter(|c| *c != FRONT_COLOUR);
    for (r, colour) in runs.iter().zip(colours.cycle()) {
        let xy = r.points.iter().map(|p| (p.seconds, p.val_psnr)).collect();
        chart = chart.with_series(Series::line_and_points(r.name.clone(), xy).with_colour(colour));
    }
    let mut front: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.pareto)
        .map(|p| (p.seconds, p.val_psnr))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart = chart.with_series(Series::line("Pareto front", front).with_colour(FRONT_COLOUR));
    if let (Some(&last), Some((small, _))) = (
        budgets.last(),
        budgets.last().and_then(|&b| smallest_at(points, b)),
    ) {
        let label = format!(
            "smallest within {TOLERANCE_DB} dB at {}: {}",
            secs(last),
            small.config
        );
        chart = chart.with_marker(small.seconds, small.val_psnr, label);
    }
    chart
}

/// What [`write_results`] made of the runs.
pub struct Report {
    /// The tables of `sweep.md` ([`tables`]), for stdout.
    pub tables: String,
    /// The conclusion line ([`conclusion`]), when some point has a finite PSNR.
    pub conclusion: Option<String>,
}

/// Writes `sweep.csv`, `sweep.md` and `psnr_seconds.{svg,png}` into `out` from the finished
/// `runs`.
pub fn write_results(
    out: &Path,
    title: &str,
    runs: &[RunResult],
    budgets: &[f64],
) -> Result<Report> {
    let mut points: Vec<Point> = runs.iter().flat_map(|r| r.points.clone()).collect();
    mark_pareto(&mut points);
    // The runs' own points carry the flags too (for the tables).
    let mut runs = runs.to_vec();
    for (mine, flagged) in runs.iter_mut().flat_map(|r| &mut r.points).zip(&points) {
        mine.pareto = flagged.pareto;
    }
    formats::write_atomic(out.join("sweep.csv"), csv_text(&points).as_bytes())?;
    let markdown = markdown(title, &runs, &points, budgets);
    formats::write_atomic(out.join("sweep.md"), markdown.as_bytes())?;
    pictures::save_chart(
        &chart(title, &runs, &points, budgets),
        out.join("psnr_seconds"),
    )?;
    let conclusion = conclusion(&points, budgets);
    let tables = tables(&runs, &points, budgets);
    Ok(Report { tables, conclusion })
}

/// A finished run in `dir` that covers every budget, for `--reuse-runs`.
pub fn reusable(dir: &Path, model: &Candidate, budgets: &[f64]) -> Option<RunResult> {
    let r = read_run(dir, model.name, budgets).ok()?;
    (r.summary.preset == model.preset && r.points.len() == budgets.len()).then_some(r)
}

/// The data's name for titles: its file name (`lego`, `lego.npz`) or the DATA argument.
pub fn data_name(data: &Path) -> String {
    data.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| data.display().to_string())
}

/// A sweep ready to run: the candidates and their `nerf train` commands, its directory
/// (created, `config.json` written) and the words of its title.
pub struct Sweep {
    /// The candidates, in order.
    pub candidates: Vec<Candidate>,
    /// The `nerf train` arguments of each ([`train_args`]).
    pub commands: Vec<Vec<OsString>>,
    /// The sweep directory.
    pub out: PathBuf,
    /// `out/runs`, a run directory per candidate.
    pub runs_dir: PathBuf,
    /// The budgets, increasing.
    pub budgets: Vec<f64>,
    /// The chart's title.
    pub title: String,
    /// What the sweep does, in one line.
    pub intro: String,
}

/// Plans the sweep of the candidates `configs` names (all of [`CANDIDATES`] for `None`) on the
/// dataset at `data` (read with `options`, whose background the user gave when
/// `background_given`; it needs validation views) for `budgets`, every run with `seed`: checks
/// the arguments, creates `out` and `out/runs`, writes `out/config.json`.
pub fn plan(
    data: &Path,
    options: &DataOptions,
    background_given: bool,
    budgets: &[f64],
    configs: Option<&[String]>,
    seed: u64,
    out: &Path,
) -> Result<Sweep> {
    check_budgets(budgets)?;
    let candidates = select_candidates(configs)?;
    let dataset = crate::data::load(data, options)?;
    let val_views = dataset.val.as_ref().map_or(0, |v| v.len());
    if val_views == 0 {
        bail!(
            "{} has no validation views, and the sweep compares models by validation PSNR; \
             use a dataset with a val split, or --holdout-every N > 0",
            data.display()
        );
    }
    let (w, h) = (dataset.train.width(), dataset.train.height());
    drop(dataset);
    crate::run_dir::create(out)?;
    let runs_dir = out.join("runs");
    formats::ensure_dir(&runs_dir)?;
    let commands: Vec<Vec<OsString>> = candidates
        .iter()
        .map(|m| {
            let run = runs_dir.join(m.name);
            train_args(m, data, options, background_given, budgets, seed, &run)
        })
        .collect();
    let info = DataInfo {
        path: data.to_path_buf(),
        options: options.clone(),
    };
    let config = SweepConfig::new(info, budgets, seed, &candidates, &commands);
    formats::write_json_atomic(out.join(CONFIG_FILE), &config)?;
    let name = data_name(data);
    let largest = *budgets.last().expect("checked non-empty");
    let intro = format!(
        "sweep of {} configurations on {name} ({w}x{h}, {val_views} validation views): {} of \
         training each, evaluated at {}",
        candidates.len(),
        secs(largest),
        budgets
            .iter()
            .map(|&b| secs(b))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(Sweep {
        candidates,
        commands,
        out: out.to_path_buf(),
        runs_dir,
        budgets: budgets.to_vec(),
        title: format!("{name} ({w}x{h}): validation PSNR against training seconds"),
        intro,
    })
}

impl Sweep {
    /// Trains every candidate with `train(candidate, its nerf train arguments)` (Err: the
    /// failure in words), or with `reuse` keeps a finished run that covers every budget;
    /// returns the finished runs and the names of the failed candidates. Stopped by Ctrl-C or
    /// SIGTERM (which reaches the child too), it returns [`crate::interrupt::Interrupted`].
    pub fn run(
        &self,
        reuse: bool,
        mut train: impl FnMut(&Candidate, &[OsString]) -> std::result::Result<(), String>,
        progress: &dyn Progress,
    ) -> Result<(Vec<RunResult>, Vec<&'static str>)> {
        let budgets = &self.budgets;
        let n = self.candidates.len();
        let mut runs: Vec<RunResult> = Vec::new();
        let mut failed: Vec<&'static str> = Vec::new();
        crate::interrupt::install();
        for (i, (model, command)) in self.candidates.iter().zip(&self.commands).enumerate() {
            let dir = self.runs_dir.join(model.name);
            let reused = if reuse {
                reusable(&dir, model, budgets)
            } else {
                None
            };
            let result = match reused {
                Some(r) => Ok((r, " (reused)")),
                None => {
                    // A summary left by an earlier sweep must not pass for this run's.
                    let _ = std::fs::remove_file(dir.join(SUMMARY_FILE));
                    progress.doing(&format!("training {}", model.name));
                    train(model, command)
                        .and_then(|()| {
                            read_run(&dir, model.name, budgets).map_err(|e| format!("{e:#}"))
                        })
                        .map(|r| (r, ""))
                }
            };
            progress.stepped(i as u64 + 1, None);
            if crate::interrupt::requested() {
                return Err(crate::interrupt::Interrupted(format!(
                    "interrupted while training {}: {} holds the runs so far; run the sweep \
                     again with --reuse-runs to keep the finished ones",
                    model.name,
                    self.runs_dir.display()
                ))
                .into());
            }
            match result {
                Ok((r, note)) => {
                    let psnr = r
                        .points
                        .last()
                        .map(|p| format!("{} at {}", db(p.val_psnr), secs(p.budget)))
                        .unwrap_or_else(|| "no evaluation".into());
                    progress.log(&format!(
                        "[{}/{n}] {:<10} {:>11} params {:>7.3} s/step {psnr}{note}",
                        i + 1,
                        model.name,
                        grouped(r.summary.params as usize),
                        r.summary.seconds_per_step,
                    ));
                    if r.points.len() < budgets.len() {
                        progress.log(&format!(
                            "warning: {}: the evaluations of {} reached {} of the {} budgets",
                            model.name,
                            dir.display(),
                            r.points.len(),
                            budgets.len()
                        ));
                    }
                    runs.push(r);
                }
                Err(line) => {
                    progress.log(&format!("error: {} failed: {line}", model.name));
                    failed.push(model.name);
                }
            }
        }
        Ok((runs, failed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use formats::MetricsWriter;

    /// Writes a fake run directory `root/name` as `nerf train` leaves it: `metrics.csv` with
    /// the given `(step, seconds, val_psnr)` rows (a row without PSNR between each) and
    /// `summary.json`.
    fn fake_run(root: &Path, name: &str, preset: &str, params: u64, evals: &[(u64, f64, f64)]) {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let mut m = MetricsWriter::create(
            dir.join("metrics.csv"),
            &["step", "seconds", "train_psnr", "val_psnr"],
        )
        .unwrap();
        for &(step, seconds, psnr) in evals {
            m.write_row_opt(&[
                Some(step as f64 - 1.0),
                Some(seconds - 0.01),
                Some(10.0),
                None,
            ])
            .unwrap();
            m.write_row_opt(&[Some(step as f64), Some(seconds), Some(11.0), Some(psnr)])
                .unwrap();
        }
        let &(steps, seconds, psnr) = evals.last().unwrap();
        let summary = serde_json::json!({
            "preset": preset, "params": params, "steps": steps, "seconds": seconds,
            "seconds_per_step": seconds / steps as f64, "peak_rss_bytes": 3u64 << 20,
            "val_psnr": psnr, "render_seconds_per_frame": 0.5, "label": "x"
        });
        formats::write_json_atomic(dir.join(SUMMARY_FILE), &summary).unwrap();
    }

    /// Budgets 10 and 20 s, three runs (seconds, PSNR at each evaluation):
    /// fast-small (100 params): (10.1, 21.8) (20.1, 23.4)
    /// fast (1,000 params):     (5.0, 12.0: before any budget, ignored) (10.5, 20.0) (20.2, 24.0)
    /// spec (5,000 params):     (12.0, 15.0) (21.0, 18.0)
    fn three_runs(root: &Path) -> Vec<RunResult> {
        fake_run(
            root,
            "fast-small",
            "fast",
            100,
            &[(10, 10.1, 21.8), (20, 20.1, 23.4)],
        );
        fake_run(
            root,
            "fast",
            "fast",
            1000,
            &[(5, 5.0, 12.0), (10, 10.5, 20.0), (20, 20.2, 24.0)],
        );
        fake_run(
            root,
            "spec",
            "spec",
            5000,
            &[(2, 12.0, 15.0), (4, 21.0, 18.0)],
        );
        ["fast-small", "fast", "spec"]
            .iter()
            .map(|n| read_run(&root.join(n), n, &BUDGETS).unwrap())
            .collect()
    }

    const BUDGETS: [f64; 2] = [10.0, 20.0];

    #[test]
    fn each_budget_takes_the_first_evaluation_at_or_past_it() {
        let root = tempfile::tempdir().unwrap();
        let runs = three_runs(root.path());
        let fast = &runs[1];
        assert_eq!(fast.points.len(), 2);
        assert_eq!(
            (
                fast.points[0].steps,
                fast.points[0].seconds,
                fast.points[0].val_psnr
            ),
            (10, 10.5, 20.0)
        );
        assert_eq!((fast.points[1].steps, fast.points[1].seconds), (20, 20.2));
        assert_eq!(fast.points[1].budget, 20.0);
        assert!((fast.points[1].seconds_per_step() - 1.01).abs() < 1e-12);
        // A run that stopped a hair short of a budget (the rounding of --minutes) evaluated
        // there; one that stopped a second short never reached it.
        let evals = [(3, 9.9999999, 20.0)];
        assert_eq!(evaluation_for(&evals, 10.0), Some((3, 9.9999999, 20.0)));
        assert_eq!(evaluation_for(&[(3, 9.0, 20.0)], 10.0), None);
    }

    #[test]
    fn pareto_front_and_smallest_within_half_a_db_on_hand_made_points() {
        let root = tempfile::tempdir().unwrap();
        let runs = three_runs(root.path());
        let mut points: Vec<Point> = runs.iter().flat_map(|r| r.points.clone()).collect();
        mark_pareto(&mut points);
        let front: Vec<(&str, f64)> = points
            .iter()
            .filter(|p| p.pareto)
            .map(|p| (p.config.as_str(), p.budget))
            .collect();
        // fast@10 (10.5 s, 20.0) is dominated by fast-small@10 (10.1 s, 21.8); spec's points
        // by fast-small@10 and fast@20; fast-small@20 (20.1 s, 23.4) is cheaper than fast@20.
        assert_eq!(
            front,
            [("fast-small", 10.0), ("fast-small", 20.0), ("fast", 20.0)]
        );
        // 10 s: best 21.8 (fast-small), the only one within 0.5 dB.
        let (small, best) = smallest_at(&points, 10.0).unwrap();
        assert_eq!(
            (small.config.as_str(), best.config.as_str()),
            ("fast-small", "fast-small")
        );
        // 20 s: best 24.0 (fast); fast-small's 23.4 < 24.0 - 0.5 = 23.5, so fast.
        let (small, best) = smallest_at(&points, 20.0).unwrap();
        assert_eq!(
            (small.config.as_str(), best.config.as_str()),
            ("fast", "fast")
        );
        // With fast-small at 23.6 (within 0.5 dB) it is the smaller model.
        points[1].val_psnr = 23.6;
        let (small, best) = smallest_at(&points, 20.0).unwrap();
        assert_eq!(
            (small.config.as_str(), best.config.as_str()),
            ("fast-small", "fast")
        );
        assert_eq!(
            conclusion(&points, &BUDGETS).unwrap(),
            "smallest model within 0.5 dB of the best at 20 s: fast-small (100 parameters, 23.60 dB; best: fast 24.00 dB)"
        );
    }

    #[test]
    fn the_written_files_hold_the_rows_tables_and_chart() {
        let root = tempfile::tempdir().unwrap();
        let runs = three_runs(&root.path().join("runs"));
        let report = write_results(root.path(), "demo", &runs, &BUDGETS).unwrap();
        let csv = std::fs::read_to_string(root.path().join("sweep.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], SWEEP_COLUMNS.join(","));
        assert_eq!(lines.len(), 1 + 6);
        assert_eq!(
            lines[1],
            "fast-small,100,10,10.1,10,1.01,21.8,0.5,3145728,true"
        );
        assert_eq!(lines[3], "fast,1000,10,10.5,10,1.05,20,0.5,3145728,false");
        assert!(lines[4].ends_with(",24,0.5,3145728,true"), "{}", lines[4]);
        let md = std::fs::read_to_string(root.path().join("sweep.md")).unwrap();
        assert!(
            md.contains("| fast | 1,000 | 1.010 | 0.500 | 3 | 24.00 dB |"),
            "{md}"
        );
        assert!(
            md.contains("| fast-small | 21.80 dB * | 23.40 dB * |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| 20 s | fast (24.00 dB) | fast (1,000 parameters, 24.00 dB) | fast-small, fast |"
            ),
            "{md}"
        );
        assert!(md.trim_end().ends_with("Smallest model within 0.5 dB of the best at 20 s: fast (1,000 parameters, 24.00 dB; the best)"), "{md}");
        assert!(md.contains(report.tables.trim_end()));
        let svg = std::fs::read_to_string(root.path().join("psnr_seconds.svg")).unwrap();
        for text in [
            "Pareto front",
            "fast-small",
            "spec",
            "smallest within 0.5 dB at 20 s: fast",
        ] {
            assert!(svg.contains(text), "{text} missing from the chart");
        }
        assert!(root.path().join("psnr_seconds.png").is_file());
        let c = chart("demo", &runs, &report_points(&runs), &BUDGETS);
        assert_eq!(c.series.len(), 4);
        assert_eq!(
            c.series[3].points,
            [(10.1, 21.8), (20.1, 23.4), (20.2, 24.0)]
        );
        assert!(c.x_log);
        assert!(c.series[..3].iter().all(|s| s.colour != Some(FRONT_COLOUR)));
    }

    fn report_points(runs: &[RunResult]) -> Vec<Point> {
        let mut points: Vec<Point> = runs.iter().flat_map(|r| r.points.clone()).collect();
        mark_pareto(&mut points);
        points
    }

    #[test]
    fn train_args_follow_the_contract() {
        let args = train_args(
            &CANDIDATES[3],
            Path::new("data/lego"),
            &DataOptions {
                downscale: 2,
                ..DataOptions::default()
            },
            true,
            &[30.0, 60.0, 90.0],
            7,
            Path::new("out/runs/fast-small"),
        );
        let args: Vec<String> = args
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            args.join(" "),
            "train data/lego --preset fast --minutes 1.5 --eval-seconds 30,60,90 --eval-every 0 \
             --out out/runs/fast-small --seed 7 --log2-table-size 15 --hidden 32 --levels 16 \
             --background black --downscale 2 --holdout-every 8"
        );
    }

    #[test]
    fn the_default_entry_passes_no_size_and_the_fixed_entries_pass_all_three() {
        let args = |c: &Candidate| {
            train_args(
                c,
                Path::new("d"),
                &DataOptions::default(),
                false,
                &[60.0],
                0,
                Path::new("r"),
            )
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect::<Vec<_>>()
        };
        let default = CANDIDATES.iter().find(|c| c.name == "default").unwrap();
        let a = args(default);
        assert!(a.windows(2).any(|w| w == ["--preset", "fast"]), "{a:?}");
        // ... nor a background not given: the child picks the preset's (random on RGBA)
        for flag in ["--log2-table-size", "--hidden", "--levels", "--background"] {
            assert!(!a.iter().any(|x| x == flag), "{a:?}");
        }
        for c in CANDIDATES.iter().filter(|c| c.name.starts_with("fast")) {
            let a = args(c);
            for flag in ["--log2-table-size", "--hidden", "--levels"] {
                assert!(a.iter().any(|x| x == flag), "{}: {a:?}", c.name);
            }
        }
    }

    #[test]
    fn bad_budgets_and_configs_are_refused_with_the_value() {
        assert!(check_budgets(&[30.0, 60.0]).is_ok());
        for (b, says) in [
            (&[][..], "at least one"),
            (&[0.0], "got 0"),
            (&[f64::NAN], "got NaN"),
            (&[30.0, 30.0], "increasing, got 30 after 30"),
            (&[30.0, -1.0], "got -1"),
        ] {
            let e = check_budgets(b).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(select_candidates(None).unwrap().len(), 5);
        let picked = select_candidates(Some(&names(&["fast-large", "spec"]))).unwrap();
        assert_eq!(
            picked.iter().map(|m| m.name).collect::<Vec<_>>(),
            ["fast-large", "spec"]
        );
        let e = select_candidates(Some(&names(&["fast", "huge"])))
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"huge\"") && e.contains("fast-small"), "{e}");
        assert!(select_candidates(Some(&names(&["fast", "fast"]))).is_err());
    }

    #[test]
    fn reuse_needs_a_summary_of_the_same_preset_covering_every_budget() {
        let root = tempfile::tempdir().unwrap();
        three_runs(root.path());
        let fast = &CANDIDATES[2];
        assert!(reusable(&root.path().join("fast"), fast, &BUDGETS).is_some());
        // spec's run is not a fast run; a budget beyond the run's evaluations is not covered.
        assert!(reusable(&root.path().join("spec"), fast, &BUDGETS).is_none());
        assert!(reusable(&root.path().join("fast"), fast, &[10.0, 20.0, 40.0]).is_none());
        assert!(reusable(&root.path().join("fast"), fast, &[10.0, 40.0, 80.0]).is_none());
        assert!(reusable(&root.path().join("missing"), fast, &BUDGETS).is_none());
    }
}
