//! A NeRF training run (the spec or the fast preset) in its run directory: `config.json`,
//! `metrics.csv`, the PSNR charts (against steps and against seconds, SVG and PNG), validation
//! renders beside the ground truth (`val/step_NNNNNN.png`), `checkpoint.safetensors`,
//! `guard.json` and, at the end, `summary.json`; fresh or resumed (bitwise: a resumed run
//! matches an uninterrupted one).

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use formats::MetricsWriter;
use nerf::fast::{self, FastConfig, FastTrainer, TrainingBudget};
use nerf::{checkpoint, Model, NerfConfig, Trainer};
use pictures::{Chart, Series};
use serde::{Deserialize, Serialize};

use crate::data::{self, DataInfo, DataOptions};
use crate::engine::{self, Budget, Evaluations, Outcome, Point, Progress, Run, Schedule, Train};
use crate::probe::live_spec_trainer;
use crate::probe::CollapseProbe;
use crate::run_dir::{self, SUMMARY_FILE, VAL_DIR};
use crate::settings::Overrides;
use crate::{guard, views};

/// Columns of `metrics.csv`.
pub const METRICS_COLUMNS: [&str; 5] = ["step", "seconds", "train_psnr", "val_psnr", "val_pixels"];

/// The most validation pixels one evaluation during training renders (the course's 10 lego
/// views at 200 x 200). Larger validation sets (real captures: 7 views of 270 x 480 for the
/// fox) are scored on every `k`-th pixel of each view, `k` the smallest stride that fits, the
/// same pixels at every evaluation, so the curve stays comparable and an evaluation stays
/// affordable on 2 cores; `metrics.csv`'s `val_pixels` says how many were scored, and
/// `nerf eval` scores every pixel.
pub const EVAL_PIXEL_BUDGET: usize = 400_000;
/// A metrics row every this many steps (and at every evaluation).
const LOG_EVERY: u64 = 10;

/// The first step at which a checkpoint also renders the collapse probe (before it, an empty
/// scene is what a fresh field looks like).
const COLLAPSE_PROBE_AFTER: u64 = 100;

/// The presets of `--preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The course's model and settings (DESIGN.md).
    Spec,
    /// Instant-NGP's model: hash grid, tiny MLPs, occupancy grid, early ray termination
    /// (sizes chosen for the scene: see `nerf::fast::FastConfig::for_scene`).
    Fast,
}

impl std::str::FromStr for Preset {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "spec" => Ok(Preset::Spec),
            "fast" => Ok(Preset::Fast),
            other => Err(format!("unknown preset {other:?}; known: spec, fast")),
        }
    }
}

impl Preset {
    /// The name `--preset` takes.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Spec => "spec",
            Preset::Fast => "fast",
        }
    }
}

/// `config.json` of a training run: the configuration that rebuilds the model (`model`,
/// `render`, `train`, as [`NerfConfig`]) and how the run was set up.
#[derive(Serialize, Deserialize, Debug, Clone)]
pub struct RunConfig {
    /// The command.
    pub command: String,
    /// The crate version that wrote it.
    pub version: String,
    /// The dataset.
    pub data: DataInfo,
    /// The preset.
    pub preset: Preset,
    /// Step budget (None with --minutes).
    pub iters: Option<u64>,
    /// Minutes budget.
    pub minutes: Option<f64>,
    /// Evaluation period (0: at the end; None: never).
    pub eval_every: Option<u64>,
    /// Further evaluations at these training seconds.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_seconds: Vec<f64>,
    /// Validation views evaluated.
    pub eval_views: usize,
    /// Parameters of the model.
    pub params: usize,
    /// Model, rendering and training settings of the spec preset.
    #[serde(flatten)]
    pub nerf: Option<NerfConfig>,
    /// Settings of the fast preset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fast: Option<FastConfig>,
}

impl RunConfig {
    /// A one-line description of the model, for chart titles.
    pub fn model_title(&self) -> String {
        if let Some(f) = &self.fast {
            return format!(
                "hash grid {} x 2^{} x {}, finest {}, MLPs {} wide",
                f.levels, f.log2_table_size, f.features_per_level, f.finest_resolution, f.hidden
            );
        }
        match &self.nerf {
            Some(n) => {
                let m = &n.model;
                format!(
                    "PE {}/{}, {} x {}",
                    m.pos_freqs,
                    m.dir_freqs.map_or("-".into(), |l| l.to_string()),
                    m.depth,
                    m.width
                )
            }
            None => String::new(),
        }
    }
}

/// `summary.json` of a finished run: what `nerf sweep` tabulates.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Summary {
    /// The preset.
    pub preset: Preset,
    /// The model in words.
    pub label: String,
    /// Parameters.
    pub params: usize,
    /// Steps taken.
    pub steps: u64,
    /// Training seconds (evaluation excluded).
    pub seconds: f64,
    /// `seconds / steps`.
    pub seconds_per_step: f64,
    /// Peak resident memory of the process (`VmHWM`), bytes; `None` where `/proc` is absent.
    pub peak_rss_bytes: Option<u64>,
    /// Mean validation PSNR of the last evaluation.
    pub val_psnr: Option<f64>,
    /// Mean seconds to render one validation view at the last evaluation.
    pub render_seconds_per_frame: Option<f64>,
    /// Steps skipped because their loss or gradients were not finite.
    #[serde(default)]
    pub skipped_steps: u64,
    /// Restores of the last good state after failed steps in a row.
    #[serde(default)]
    pub restores: u32,
    /// What the collapse probe said, if the densities collapsed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collapse: Option<String>,
    /// The kernel path that ran (`avx512`, `avx2`, `neon`, `scalar`: `simd::active()`), so a
    /// speed figure says which instruction set it came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernels: Option<String>,
}

/// The process's peak resident memory (`VmHWM` of `/proc/self/status`), bytes.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl RunConfig {
    /// The `config.json` of the run directory `dir` (to resume it).
    pub fn read(dir: &Path) -> Result<RunConfig> {
        let path = dir.join(run_dir::CONFIG_FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a `nerf train` config", path.display()))
    }
}

impl RunConfig {
    /// The `config.json` of the run in `out` to resume, with the budgets of this call: `iters`
    /// or `minutes` replace the run's (a step budget given drops a minutes one), and the
    /// `eval_seconds` marks are this call's. `preset`, when given, must be the run's.
    pub fn resumed(
        out: &Path,
        preset: Option<Preset>,
        iters: Option<u64>,
        minutes: Option<f64>,
        eval_seconds: &[f64],
    ) -> Result<RunConfig> {
        let ck = checkpoint::checkpoint_path(out);
        if !ck.is_file() {
            bail!(
                "--resume: {} holds no checkpoint ({} does not exist)",
                out.display(),
                ck.display()
            );
        }
        let mut rc = RunConfig::read(out)?;
        if let Some(p) = preset.filter(|&p| p != rc.preset) {
            bail!(
                "--resume --preset {}: {} holds a run of --preset {}; resume it without \
                 --preset",
                p.name(),
                out.display(),
                rc.preset.name()
            );
        }
        rc.iters = iters.or(rc.iters);
        rc.minutes = minutes.or(if iters.is_some() { None } else { rc.minutes });
        rc.eval_seconds = eval_seconds.to_vec();
        Ok(rc)
    }

    /// The data options a resumed run in `out` reads its data with: the run's own. `given`
    /// (the command line's) must be the defaults or the same, since other training targets
    /// (another background, downscale or holdout) would change the task halfway.
    pub fn resume_data_options(&self, given: &DataOptions, out: &Path) -> Result<DataOptions> {
        let run = &self.data.options;
        if *given != DataOptions::default() && given != run {
            bail!(
                "--resume: {} was trained with --background {} --downscale {} \
                 --holdout-every {}; resume it with those data options or none",
                out.display(),
                run.background,
                run.downscale,
                run.holdout_every
            );
        }
        Ok(run.clone())
    }
}

/// Checks `--eval-seconds`: each finite, > 0, and increasing.
pub fn check_eval_seconds(marks: &[f64]) -> Result<()> {
    let mut prev = f64::NEG_INFINITY;
    for &s in marks {
        if !(s.is_finite() && s > prev && s > 0.0) {
            bail!(
                "--eval-seconds must be finite, > 0 and increasing, got {}",
                marks
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            );
        }
        prev = s;
    }
    Ok(())
}

/// A fresh spec trainer for `dataset` (its bounds and background) with `overrides`, its
/// density head alive ([`live_spec_trainer`], with `overrides.course_exact`).
pub fn new_spec_trainer(
    overrides: &Overrides,
    dataset: &scene::Dataset,
    options: &DataOptions,
) -> Result<Trainer> {
    if options.background.is_random() {
        bail!("--background random trains with --preset fast only");
    }
    let mut config = overrides.spec_config()?;
    config.render = data::render_for(dataset, config.render);
    live_spec_trainer(config, &dataset.train, overrides.course_exact)
}

/// The budget of a run's `config.json`, as the fast preset's sizes see it
/// ([`FastConfig::for_scene`]): its steps, else its minutes.
pub fn training_budget(rc: &RunConfig) -> TrainingBudget {
    TrainingBudget::of_run(rc.iters, rc.minutes)
}

/// A fresh fast trainer for `dataset` (at `path`, read with `options`) with `overrides`, sized
/// for a run of `budget`, and its configuration; with a random background, the training
/// pixels' transparency set.
pub fn new_fast_trainer(
    overrides: &Overrides,
    dataset: &scene::Dataset,
    path: &Path,
    options: &DataOptions,
    budget: TrainingBudget,
) -> Result<(FastTrainer, FastConfig)> {
    let mut config = overrides.fast_config(dataset, budget)?;
    let transparency = data::train_transparency(path, options, dataset)?;
    if transparency.is_some() {
        config.background = scene::Background::Random;
    }
    // The data options say whether to learn what lies outside the box (a capture given no
    // --background: `data::default_fast_background`).
    let learned = options.learned_background && !config.background.is_random();
    config = config.with_learned_background(learned);
    let mut trainer = FastTrainer::new(config.clone(), &dataset.train)?;
    if let Some(t) = transparency {
        trainer.set_transparency(t)?;
    }
    Ok((trainer, config))
}

/// The fast trainer of the run in `out` as its checkpoint left it, for `dataset` (at `path`);
/// with the run's random background, the training pixels' transparency set again.
pub fn resume_fast_trainer(
    out: &Path,
    rc: &RunConfig,
    dataset: &scene::Dataset,
    path: &Path,
) -> Result<FastTrainer> {
    let mut trainer = fast::checkpoint::resume(out, &dataset.train)?;
    if let Some(t) = data::train_transparency(path, &rc.data.options, dataset)? {
        trainer.set_transparency(t)?;
    }
    Ok(trainer)
}

/// How the training loop runs besides its [`RunConfig`].
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    /// Continue the metrics of an existing run directory.
    pub resume: bool,
    /// A checkpoint every this many steps (0: at evaluations and at the end).
    pub checkpoint_every: u64,
    /// Testing: steps whose loss is taken as NaN.
    pub inject_nan_steps: Vec<u64>,
}

/// A NeRF trainer of either preset, as a run drives it: the loop's [`Train`], and the model
/// to evaluate and save.
pub trait NerfTrainer: Train<Snapshot = nerf::Snapshot> {
    /// The model as it renders now (for the fast preset with its render grid, built afresh
    /// from the field: [`nerf::fast::render_occupancy`]).
    fn model(&self) -> nerf::Result<Model>;
    /// Writes the checkpoint and `config.json` (`config_file`) into `dir`; `model` is
    /// [`NerfTrainer::model`] of this step (its render grid is saved with a fast run).
    fn save(&self, dir: &Path, model: &Model, config_file: &RunConfig) -> nerf::Result<()>;
    /// The colour behind the scene.
    fn background(&self) -> [f32; 3];
    /// How a step samples, in words.
    fn batch_description(&self) -> String;
}

impl NerfTrainer for Trainer {
    fn model(&self) -> nerf::Result<Model> {
        Ok(Model::Spec {
            field: self.field().clone(),
            render: self.config().render.clone(),
        })
    }

    fn save(&self, dir: &Path, _model: &Model, config_file: &RunConfig) -> nerf::Result<()> {
        checkpoint::save_with_config_json(dir, self, config_file)
    }

    fn background(&self) -> [f32; 3] {
        self.config().render.background.rgb()
    }

    fn batch_description(&self) -> String {
        format!(
            "{} rays a step, {} samples a ray",
            self.config().train.batch_rays,
            self.config().render.samples
        )
    }
}

impl NerfTrainer for FastTrainer {
    fn model(&self) -> nerf::Result<Model> {
        Ok(Model::Fast {
            field: self.field().clone(),
            grid: self.render_grid()?,
            config: Box::new(self.config().clone()),
        })
    }

    fn save(&self, dir: &Path, model: &Model, config_file: &RunConfig) -> nerf::Result<()> {
        match model {
            Model::Fast { grid, .. } => fast::checkpoint::save(dir, self, grid, config_file),
            Model::Spec { .. } => {
                fast::checkpoint::save(dir, self, &self.render_grid()?, config_file)
            }
        }
    }

    fn background(&self) -> [f32; 3] {
        self.config().background.rgb()
    }

    fn batch_description(&self) -> String {
        format!(
            "about {} samples a step through a {}^3 occupancy grid, step {:.4}",
            self.config().target_samples,
            self.config().grid_resolution,
            self.config().step_size
        )
    }
}

/// What a finished (or interrupted) training run reports.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The loop's counts.
    pub outcome: Outcome,
    /// `summary.json` as written (`None` when the run had nothing to do, or was interrupted).
    pub summary: Option<Summary>,
    /// Whether `val/` holds validation renders.
    pub wrote_val: bool,
}

impl Trained {
    /// What `nerf train` prints when the run of `rc` in `out` has finished (what it trained and
    /// the files it wrote), and its training seconds; an interrupted run is the
    /// [`crate::interrupt::Interrupted`] error that says how to resume.
    pub fn report(&self, rc: &RunConfig, out: &Path) -> anyhow::Result<(Vec<String>, f64)> {
        let o = &self.outcome;
        if o.interrupted {
            return Err(crate::interrupt::Interrupted(format!(
                "interrupted at step {}: wrote the checkpoint to {}; continue with `nerf train {} \
                 --out {} --resume`",
                o.step,
                out.display(),
                rc.data.path.display(),
                out.display()
            ))
            .into());
        }
        let Some(summary) = &self.summary else {
            let line = format!(
                "nothing to do: the run in {} is at step {} already",
                out.display(),
                o.step
            );
            return Ok((vec![line], o.seconds));
        };
        let val_line = summary
            .val_psnr
            .map(|p| format!(", validation PSNR {p:.2} dB"))
            .unwrap_or_default();
        let trained = format!(
            "trained {} steps ({} to {}) in {:.1} s of training ({:.3} s/step, {} kernels){val_line}",
            o.step - o.start_step,
            o.start_step,
            o.step,
            o.seconds,
            summary.seconds_per_step,
            simd::active()
        );
        let val_dir = if self.wrote_val { " val/" } else { "" };
        let wrote = format!(
            "wrote {}: config.json metrics.csv psnr_steps.{{svg,png}} psnr_seconds.{{svg,png}}{val_dir} checkpoint.safetensors summary.json",
            out.display()
        );
        Ok((vec![trained, wrote], o.seconds))
    }
}

/// What a NeRF run does at the loop's points: evaluate on the validation views, write the
/// checkpoint, the guard state and the charts, probe for a collapse.
struct NerfRun<'a> {
    rc: &'a RunConfig,
    out: &'a Path,
    val: Option<&'a scene::Split>,
    metrics: MetricsWriter,
    curves: Curves,
    probe: CollapseProbe,
    collapse: Option<String>,
    last_render: Option<f64>,
}

impl NerfRun<'_> {
    fn write_row(&mut self, row: [Option<f64>; 4], val_pixels: Option<usize>) -> Result<()> {
        let [a, b, c, d] = row;
        self.metrics
            .write_row_opt(&[a, b, c, d, val_pixels.map(|p| p as f64)])?;
        self.curves.push(row, val_pixels);
        Ok(())
    }
}

impl<T: NerfTrainer> Run<T> for NerfRun<'_> {
    fn at_point(&mut self, trainer: &T, point: &Point, log: &dyn Progress) -> Result<()> {
        // The model as it renders (a fast run's render grid is built here, once a point).
        let model = trainer.model()?;
        let scored = match (point.evaluate, self.val) {
            (true, Some(v)) => {
                let e = evaluate(&model, v, self.rc, point.step, self.out, log)?;
                if let Some(e) = &e {
                    self.last_render = Some(e.render_seconds_per_frame);
                }
                e
            }
            _ => None,
        };
        // The row of this point goes in before the charts are drawn.
        if point.log_row {
            let row = point.row(scored.as_ref().map(|e| e.psnr));
            self.write_row(row, scored.as_ref().map(|e| e.pixels))?;
        }
        self.metrics.sync()?;
        trainer.save(self.out, &model, self.rc)?;
        point.guard.save(self.out)?;
        self.curves.chart(self.out, self.rc)?;
        if self.collapse.is_none() && point.step >= COLLAPSE_PROBE_AFTER {
            self.collapse = self.probe.check(&model, point.step)?;
            if let Some(c) = &self.collapse {
                log.log(&format!("warning: {c}"));
            }
        }
        Ok(())
    }

    fn log_row(&mut self, row: [Option<f64>; 4]) -> Result<()> {
        self.write_row(row, None)
    }

    fn last_good_hint(&self, good_step: u64) -> String {
        format!(
            "; {} holds the checkpoint of step {good_step}",
            self.out.display()
        )
    }
}

/// The training loop of a run directory, fresh or resumed (`options.resume`): metrics rows,
/// evaluations, validation renders, checkpoints, charts, and `summary.json` at the end.
/// Stopped by Ctrl-C or SIGTERM, it writes the checkpoint of that step and returns with
/// `outcome.interrupted` set.
pub fn train<T: NerfTrainer>(
    trainer: &mut T,
    data: &scene::Dataset,
    rc: &RunConfig,
    options: &LoopOptions,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Trained> {
    let start_step = trainer.step_count();
    let metrics_path = out.join(run_dir::METRICS_FILE);
    let (metrics, seconds, curves) = if options.resume {
        let old = formats::read_metrics(&metrics_path)?;
        let curves = Curves::from_metrics(&old, start_step);
        let seconds = curves.last_seconds();
        // Rows after the checkpoint's step belong to the interrupted run: rewrite without them.
        let mut w = MetricsWriter::create(&metrics_path, &METRICS_COLUMNS)?;
        for (row, pixels) in curves.rows.iter().zip(&curves.pixels) {
            let [a, b, c, d] = *row;
            w.write_row_opt(&[a, b, c, d, *pixels])?;
        }
        (w, seconds, curves)
    } else {
        (
            MetricsWriter::create(&metrics_path, &METRICS_COLUMNS)?,
            0.0,
            Curves::default(),
        )
    };
    formats::write_json_atomic(out.join(checkpoint::CONFIG_FILE), rc)?;
    let stale = run_dir::remove_stale_temp_files(out);
    if stale > 0 {
        progress.log(&format!(
            "note: removed {stale} temporary file(s) of an interrupted write in {}",
            out.display()
        ));
    }
    let guard = guard::guard_for(out, options.resume)?;
    if !options.inject_nan_steps.is_empty() {
        trainer.inject_nan_loss_at(options.inject_nan_steps.clone());
    }
    let probe = CollapseProbe::new(&data.train, trainer.background(), 64)?;
    let val = data.val.as_ref().filter(|v| !v.is_empty());
    let every = rc.eval_every.filter(|_| val.is_some() && rc.eval_views > 0);
    if rc.eval_every.is_some() && every.is_none() {
        progress.log(&format!(
            "note: {} has no validation views: no evaluation",
            rc.data.path.display()
        ));
    }
    let schedule = Schedule {
        budget: match (rc.iters, rc.minutes) {
            (Some(n), _) => Budget::Steps(n),
            (None, Some(m)) => Budget::Seconds(m * 60.0),
            (None, None) => Budget::Steps(0),
        },
        evaluations: Evaluations {
            every,
            at_steps: Vec::new(),
            at_seconds: rc.eval_seconds.clone(),
            on_stop: false,
        },
        log_every: LOG_EVERY,
        checkpoints: true,
        checkpoint_every: options.checkpoint_every,
    };
    progress.log(&format!(
        "training {} parameters on {} views of {}x{} ({})",
        grouped(trainer.num_params()),
        data.train.len(),
        data.train.width(),
        data.train.height(),
        trainer.batch_description()
    ));
    let mut run = NerfRun {
        rc,
        out,
        val,
        metrics,
        curves,
        probe,
        collapse: None,
        last_render: None,
    };
    let outcome = engine::drive(trainer, &mut run, &schedule, guard, seconds, progress)?;
    run.metrics.sync()?;
    let wrote_val = out.join(VAL_DIR).is_dir();
    if outcome.interrupted || outcome.step == start_step {
        return Ok(Trained {
            outcome,
            summary: None,
            wrote_val,
        });
    }
    let step = outcome.step;
    let summary = Summary {
        preset: rc.preset,
        label: rc.model_title(),
        params: trainer.num_params(),
        steps: step,
        seconds: outcome.seconds,
        seconds_per_step: if step > 0 {
            outcome.seconds / step as f64
        } else {
            0.0
        },
        peak_rss_bytes: peak_rss_bytes(),
        val_psnr: run.curves.series(0, 3).last().map(|&(_, p)| p),
        render_seconds_per_frame: run.last_render,
        skipped_steps: outcome.skipped_steps,
        restores: outcome.restores,
        collapse: run.collapse,
        kernels: Some(simd::active().to_string()),
    };
    formats::write_json_atomic(out.join(SUMMARY_FILE), &summary)?;
    Ok(Trained {
        outcome,
        summary: Some(summary),
        wrote_val,
    })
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

/// What one evaluation during training measured.
struct Scored {
    /// Mean PSNR over the views (each over its scored pixels).
    psnr: f64,
    /// Pixels scored, over all views.
    pixels: usize,
    /// Seconds of rendering per view's worth of pixels (per pixel rendered times a view's).
    render_seconds_per_frame: f64,
}

/// Renders the first `rc.eval_views` validation views with `model` (at most
/// [`EVAL_PIXEL_BUDGET`] pixels: every `k`-th of each view beyond it, the first view whole for
/// the picture), writes `val/step_NNNNNN.png` (ground truth, render and depth of the first
/// views) and returns the mean PSNR over the views. `None` when an interruption (Ctrl-C,
/// SIGTERM) came during it: the rest of the views is skipped so the run stops at once.
fn evaluate(
    model: &Model,
    val: &scene::Split,
    rc: &RunConfig,
    step: u64,
    out: &Path,
    progress: &dyn Progress,
) -> Result<Option<Scored>> {
    let n = rc.eval_views.min(val.len());
    let per_view = val.pixels_per_image();
    let stride = (n * per_view).div_ceil(EVAL_PIXEL_BUDGET).max(1);
    let t0 = Instant::now();
    let (mut sum, mut pixels, mut rendered) = (0.0, 0usize, 0usize);
    let mut render_seconds = 0.0;
    let mut strips = Vec::new();
    for i in 0..n {
        if crate::interrupt::requested() {
            progress.log(&format!(
                "step {step}: evaluation stopped after {i} of {n} views (interrupted)"
            ));
            return Ok(None);
        }
        progress.doing(&format!("evaluating view {}/{n}", i + 1));
        let t1 = Instant::now();
        let picked = strided(per_view, stride, i);
        pixels += picked.len();
        let truth = || gather(val.image(i), &picked);
        // The first view whole, for the picture; the others only where they are scored.
        let psnr = if stride == 1 || i == 0 {
            let v = views::eval_view(model, val, i)?;
            rendered += per_view;
            if i < 3 {
                strips.push(views::comparison(
                    val.image(i),
                    &v,
                    &format!("step {step}"),
                )?);
            }
            if stride == 1 {
                v.psnr
            } else {
                metrics::psnr(&gather(&v.image.rays.rgb, &picked), &truth())?
            }
        } else {
            let rays = val.rays(i, &picked)?;
            let r = model
                .render_rays(&rays, &mut |_, _| {})
                .with_context(|| format!("rendering view {i}"))?;
            rendered += picked.len();
            metrics::psnr(&r.rgb, &truth())?
        };
        render_seconds += t1.elapsed().as_secs_f64();
        sum += psnr;
    }
    let mean = sum / n as f64;
    let dir = out.join(VAL_DIR);
    formats::ensure_dir(&dir)?;
    let stacked = stack_vertically(&strips);
    formats::save_png(dir.join(format!("step_{step:06}.png")), &stacked)?;
    let of = if stride > 1 {
        format!(", 1 pixel in {stride}: {pixels} of {}", n * per_view)
    } else {
        String::new()
    };
    progress.log(&format!(
        "step {step}: validation PSNR {mean:.2} dB over {n} views{of} ({:.1} s to render)",
        t0.elapsed().as_secs_f64()
    ));
    Ok(Some(Scored {
        psnr: mean,
        pixels,
        render_seconds_per_frame: render_seconds / rendered.max(1) as f64 * per_view as f64,
    }))
}

/// Every `stride`-th pixel index of a view of `pixels`, starting at `view % stride` (so the
/// views together cover every row and column phase).
fn strided(pixels: usize, stride: usize, view: usize) -> Vec<u32> {
    (view % stride..pixels)
        .step_by(stride)
        .map(|p| p as u32)
        .collect()
}

/// The RGB of the pixels `picked` of an `[pixels, 3]` image.
fn gather(rgb: &[f32], picked: &[u32]) -> Vec<f32> {
    picked
        .iter()
        .flat_map(|&p| rgb[3 * p as usize..3 * p as usize + 3].iter().copied())
        .collect()
}

/// Images of the same width one above the other.
fn stack_vertically(images: &[formats::RgbImage]) -> formats::RgbImage {
    let w = images.iter().map(|i| i.width()).max().unwrap_or(1);
    let h: u32 = images.iter().map(|i| i.height()).sum::<u32>().max(1);
    let mut out = formats::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    let mut y = 0;
    for img in images {
        image::imageops::replace(&mut out, img, 0, y as i64);
        y += img.height();
    }
    out
}

/// The logged rows of `metrics.csv` (step, seconds, train PSNR, val PSNR), from which the
/// charts' series are drawn.
#[derive(Default)]
struct Curves {
    rows: Vec<[Option<f64>; 4]>,
    /// Each row's `val_pixels`.
    pixels: Vec<Option<f64>>,
}

impl Curves {
    fn from_metrics(m: &formats::Metrics, up_to_step: u64) -> Self {
        let cols: Vec<Vec<Option<f64>>> = METRICS_COLUMNS
            .iter()
            .map(|name| m.column(name).unwrap_or_default())
            .collect();
        // A run written before `val_pixels` existed has no such column: `None` for each row.
        let (rows, pixels) = (0..cols[0].len())
            .filter(|&i| cols[0][i].is_some_and(|s| s <= up_to_step as f64))
            .map(|i| {
                let row = [cols[0][i], cols[1][i], cols[2][i], cols[3][i]];
                (row, cols[4].get(i).copied().flatten())
            })
            .unzip();
        Curves { rows, pixels }
    }

    fn push(&mut self, row: [Option<f64>; 4], pixels: Option<usize>) {
        self.rows.push(row);
        self.pixels.push(pixels.map(|p| p as f64));
    }

    /// Training seconds of the last logged row (0 before any).
    fn last_seconds(&self) -> f64 {
        self.rows.iter().rev().find_map(|r| r[1]).unwrap_or(0.0)
    }

    /// `(x, PSNR)` of every row with a finite value in `column` (2 train, 3 val) and its x
    /// (0 step, 1 seconds).
    fn series(&self, x: usize, column: usize) -> Vec<(f64, f64)> {
        self.rows
            .iter()
            .filter_map(|r| Some((r[x]?, r[column].filter(|p| p.is_finite())?)))
            .collect()
    }

    fn chart(&self, out: &Path, rc: &RunConfig) -> Result<()> {
        let title = format!(
            "{}: {}, {} parameters",
            rc.data
                .path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            rc.model_title(),
            grouped(rc.params)
        );
        for (x, x_label, stem) in [
            (0, "step", "psnr_steps"),
            (1, "training seconds", "psnr_seconds"),
        ] {
            let chart = Chart::new(title.clone(), x_label, "PSNR (dB)")
                .with_series(Series::line("train (batch)", self.series(x, 2)))
                .with_series(Series::line_and_points("validation", self.series(x, 3)));
            pictures::save_chart(&chart, out.join(stem))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strided_pixels_stay_within_the_budget_and_cover_every_phase() {
        // The fox at its working size: 7 views of 270 x 480.
        let (n, per_view) = (7usize, 270 * 480);
        let stride = (n * per_view).div_ceil(EVAL_PIXEL_BUDGET).max(1);
        assert_eq!(stride, 3);
        let picked: Vec<Vec<u32>> = (0..n).map(|v| strided(per_view, stride, v)).collect();
        let total: usize = picked.iter().map(Vec::len).sum();
        assert!(total <= EVAL_PIXEL_BUDGET + n, "{total}");
        // Views start at phases 0, 1, 2, 0, ...: together they see every pixel position.
        let mut seen = vec![false; per_view];
        for p in picked.iter().take(stride).flatten() {
            seen[*p as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        // Within the budget, every pixel of every view.
        assert_eq!(strided(100, 1, 5).len(), 100);
        let rgb: Vec<f32> = (0..12).map(|v| v as f32).collect();
        assert_eq!(gather(&rgb, &[1, 3]), [3.0, 4.0, 5.0, 9.0, 10.0, 11.0]);
    }
}
