//! `nerf train DATA`: train a radiance field and write its run directory: `config.json`,
//! `metrics.csv`, the PSNR charts (against steps and against seconds, SVG and PNG), validation
//! renders beside the ground truth, `checkpoint.safetensors` and, at the end, `summary.json`
//! (parameters, seconds a step, peak memory, the last validation PSNR and render time);
//! `--resume` continues a run. `--preset fast` trains the hash-grid model
//! ([`nerf::fast`]) with sizes chosen for the scene.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use artifacts::{Chart, MetricsWriter, Series};
use nerf::fast::{resume_fast, FastConfig, FastTrainer};
use nerf::{checkpoint, DensityActivation, Model, ModelConfig, NerfConfig, Trainer};
use serde::{Deserialize, Serialize};

use crate::data::{self, DataArgs, DataInfo};
use crate::trainer::AnyTrainer;
use crate::{faults, interrupt, progress, run_dir};
use mlp::GuardAction;

/// Columns of `metrics.csv`.
pub const METRICS_COLUMNS: [&str; 4] = ["step", "seconds", "train_psnr", "val_psnr"];
/// The summary file of a finished run.
pub const SUMMARY_FILE: &str = "summary.json";
/// A metrics row every this many steps (and at every evaluation).
const LOG_EVERY: u64 = 10;

/// The first step at which a checkpoint also renders the collapse probe (before it, an empty
/// scene is what a fresh field looks like).
const COLLAPSE_PROBE_AFTER: u64 = 100;

/// Below this fraction of live (non-zero) densities at initialisation, `train` warns.
const DEAD_DENSITY_FRACTION: f64 = 0.05;

/// The density activations of `--density`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DensityArg {
    /// `max(0, x)`.
    Relu,
    /// `ln(1 + e^x)`.
    Softplus,
    /// `ln(1 + e^(x - 1))` (mip-NeRF's: less fog at initialisation than softplus).
    ShiftedSoftplus,
}

/// Live (non-zero) initial densities on a probe of training rays (64 rays of each of up to 8
/// views, 16 bin midpoints each): `(live, samples)`.
pub fn initial_density_liveness(trainer: &Trainer, train: &scene::Split) -> Result<(usize, usize)> {
    let render = &trainer.config().render;
    let views = train.len().min(8);
    let (mut origins, mut directions) = (Vec::new(), Vec::new());
    for k in 0..views {
        let all = nerf::view_rays(train, k * train.len() / views)?;
        let step = (all.len() / 64).max(1);
        for r in (0..all.len()).step_by(step).take(64) {
            origins.extend_from_slice(&all.origins[3 * r..3 * r + 3]);
            directions.extend_from_slice(&all.directions[3 * r..3 * r + 3]);
        }
    }
    let s = 16;
    let bins = sampling::midpoints(
        origins.len() / 3,
        sampling::Bounds::global(render.near, render.far),
        s,
    )?;
    let pts = sampling::points(&origins, &directions, &bins.t, s)?;
    let sigma = trainer.field().density(&pts)?;
    Ok((sigma.iter().filter(|&&v| v > 0.0).count(), sigma.len()))
}

/// How many seeds a run without `--seed` tries past a dead start.
const RESEED_TRIES: u64 = 8;

/// A fresh spec trainer whose density head is alive.
///
/// A start with zero density at every probe sample (a dead ReLU head) can never learn: every
/// compositing weight is 0, so neither the density nor the colour gets any gradient and the
/// parameters never change (`docs/stability.md`, finding 3a: 6 of 20 seeds of the spec model;
/// seed 0 on lego is one). Without `--seed` (`seed_given` false) the next seeds are tried,
/// with a note; with it, such a start is an error. A start with under
/// [`DEAD_DENSITY_FRACTION`] live densities trains (the few live samples pass a gradient) with
/// a warning.
pub fn live_spec_trainer(
    mut config: NerfConfig,
    train: &scene::Split,
    seed_given: bool,
) -> Result<Trainer> {
    let first = config.train.seed;
    loop {
        let trainer = Trainer::new(config.clone(), train)?;
        let (live, n) = initial_density_liveness(&trainer, train)?;
        let seed = config.train.seed;
        if live == 0 {
            let dead = format!(
                "the initial density of seed {seed} is 0 at every one of {n} probe samples (a \
                 dead ReLU density head): the gradient is exactly 0, so the run could never \
                 leave the background colour"
            );
            if seed_given || seed - first + 1 >= RESEED_TRIES {
                bail!("{dead}; choose another --seed, or --density softplus");
            }
            eprintln!(
                "note: {dead}; trying seed {} (--seed chooses one)",
                seed + 1
            );
            config.train.seed = seed + 1;
            config.model.seed = seed + 1;
            continue;
        }
        let alive = live as f64 / n as f64;
        if alive < DEAD_DENSITY_FRACTION {
            eprintln!(
                "warning: the initial density is 0 at {:.1}% of {n} probe samples (a nearly \
                 dead ReLU density head): training may stay at the background colour for \
                 hundreds of steps; try another --seed or --density softplus",
                100.0 * (1.0 - alive)
            );
        }
        return Ok(trainer);
    }
}

/// The presets of `--preset`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The course's model and settings (DESIGN.md).
    Spec,
    /// Instant-NGP's model: hash grid, tiny MLPs, occupancy grid, early ray termination
    /// (sizes chosen for the scene: see `nerf::fast::FastConfig::for_scene`).
    Fast,
}

/// Arguments of `nerf train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// The dataset: a course-layout .npz, a folder with transforms_train.json (Blender) or
    /// transforms.json (instant-ngp / nerfstudio).
    pub data: PathBuf,
    /// Run directory [default: runs/train-STEM].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Model and settings preset [default: spec; with --resume, the run's].
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Training steps in total (a resumed run continues up to this count) [default: 1000].
    #[arg(long, value_name = "N", conflicts_with = "minutes")]
    pub iters: Option<u64>,
    /// Train for this many minutes of training time instead of a number of steps.
    #[arg(long, value_name = "M")]
    pub minutes: Option<f64>,
    /// Rays per step [default: 10000, the course's].
    #[arg(long, value_name = "N")]
    pub batch_rays: Option<usize>,
    /// Samples per ray [default: 64].
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// Adam's learning rate [default: 5e-4].
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub lr: Option<f32>,
    /// Rays per chunk of the gradient accumulation (bounds the memory) [default: 1024].
    #[arg(long, value_name = "N")]
    pub chunk_rays: Option<usize>,
    /// Evaluate on the validation views every N steps (0: only at the end).
    #[arg(long, value_name = "N", default_value_t = 500)]
    pub eval_every: u64,
    /// Also evaluate when the training time (evaluation excluded) first reaches each of these
    /// seconds, comma-separated and increasing (the budgets of `nerf sweep`).
    #[arg(
        long,
        value_name = "S1,S2,...",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub eval_seconds: Vec<f64>,
    /// Do not evaluate at all.
    #[arg(long)]
    pub no_eval: bool,
    /// Evaluate on the first N validation views only [default: all].
    #[arg(long, value_name = "N")]
    pub eval_views: Option<usize>,
    /// Write a checkpoint every N steps (0: at evaluations and at the end only).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub checkpoint_every: u64,
    /// Seed of the initialisation and of the ray and sample draws [default: 0].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Continue the run in --out from its checkpoint (optimiser state and random draws
    /// included: the result matches an uninterrupted run).
    #[arg(long)]
    pub resume: bool,
    /// Model: frequencies of the positional encoding of points [default: 10].
    #[arg(long, value_name = "L")]
    pub pos_freqs: Option<usize>,
    /// Model: frequencies of the encoding of view directions; "none" for a colour that does
    /// not depend on the view [default: 4].
    #[arg(long, value_name = "L|none")]
    pub dir_freqs: Option<String>,
    /// Model: width of the trunk's layers [default: 256].
    #[arg(long, value_name = "W")]
    pub width: Option<usize>,
    /// Model: number of trunk layers [default: 8].
    #[arg(long, value_name = "D")]
    pub depth: Option<usize>,
    /// Model: the trunk layer that takes the encoded point again, 0-based; "none" for no skip
    /// [default: 4].
    #[arg(long, value_name = "K|none")]
    pub skip: Option<String>,
    /// Model: width of the feature and of the colour branch's hidden layer [defaults: 256, 128].
    #[arg(long, value_name = "W")]
    pub feature: Option<usize>,
    /// Model: width of the colour branch's hidden layer [default: 128].
    #[arg(long, value_name = "W")]
    pub colour_width: Option<usize>,
    /// Model: the density activation, relu (the course's), softplus or shifted-softplus
    /// [default: relu].
    #[arg(long, value_enum)]
    pub density: Option<DensityArg>,
    /// Fast model: log2 of the hash-table entries per level [default: 17].
    #[arg(long, value_name = "K")]
    pub log2_table_size: Option<u32>,
    /// Fast model: hash-grid levels [default: 16].
    #[arg(long, value_name = "L")]
    pub levels: Option<usize>,
    /// Fast model: cells per axis of the finest level [default: chosen from the images].
    #[arg(long, value_name = "N")]
    pub finest: Option<u32>,
    /// How to read DATA.
    #[command(flatten)]
    pub data_args: DataArgs,
    /// Testing: take the loss of these steps as NaN (exercises the non-finite-step guard).
    #[arg(long, hide = true, value_name = "S1,S2,...", value_delimiter = ',')]
    pub inject_nan_steps: Vec<u64>,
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

impl TrainArgs {
    /// The preset asked for (spec unless `--preset` says otherwise).
    pub fn preset(&self) -> Preset {
        self.preset.unwrap_or(Preset::Spec)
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

fn parse_opt(flag: &str, v: &Option<String>) -> Result<Option<Option<usize>>> {
    match v.as_deref() {
        None => Ok(None),
        Some("none") => Ok(Some(None)),
        Some(s) => s
            .parse::<usize>()
            .map(|n| Some(Some(n)))
            .with_context(|| format!("--{flag} must be a number or `none`, got {s:?}")),
    }
}

/// The configuration that the flags describe (defaults from the preset).
pub fn config_from_args(args: &TrainArgs) -> Result<NerfConfig> {
    if args.preset() == Preset::Fast {
        bail!("the fast preset's settings come from fast_config_from_args");
    }
    for (given, flag) in [
        (args.log2_table_size.is_some(), "--log2-table-size"),
        (args.levels.is_some(), "--levels"),
        (args.finest.is_some(), "--finest"),
    ] {
        if given {
            bail!("{flag} applies to --preset fast only");
        }
    }
    let mut c = NerfConfig::spec();
    let m: &mut ModelConfig = &mut c.model;
    if let Some(v) = args.pos_freqs {
        m.pos_freqs = v;
    }
    if let Some(v) = parse_opt("dir-freqs", &args.dir_freqs)? {
        m.dir_freqs = v;
    }
    if let Some(v) = args.width {
        m.width = v;
    }
    if let Some(v) = args.depth {
        m.depth = v;
        if m.skip.is_some_and(|s| s >= v) && args.skip.is_none() {
            m.skip = None;
        }
    }
    if let Some(v) = parse_opt("skip", &args.skip)? {
        m.skip = v;
    }
    if let Some(v) = args.feature {
        m.feature = v;
    }
    if let Some(v) = args.colour_width {
        m.colour_width = v;
    }
    if let Some(d) = args.density {
        m.density = match d {
            DensityArg::Relu => DensityActivation::Relu,
            DensityArg::Softplus => DensityActivation::Softplus,
            DensityArg::ShiftedSoftplus => DensityActivation::ShiftedSoftplus,
        };
    }
    if let Some(s) = args.seed {
        m.seed = s;
        c.train.seed = s;
    }
    if let Some(v) = args.batch_rays {
        c.train.batch_rays = v;
    }
    if let Some(v) = args.chunk_rays {
        c.train.chunk_rays = v;
    }
    if let Some(v) = args.lr {
        c.train.lr = v;
    }
    if let Some(v) = args.samples {
        c.render.samples = v;
    }
    c.validate().map_err(flag_error)?;
    Ok(c)
}

/// The fast preset's settings for a dataset (its box, bounds, background and image sizes:
/// [`FastConfig::for_scene`]), with the flags applied.
pub fn fast_config_from_args(args: &TrainArgs, data: &scene::Dataset) -> Result<FastConfig> {
    for (given, flag) in [
        (args.pos_freqs.is_some(), "--pos-freqs"),
        (args.dir_freqs.is_some(), "--dir-freqs"),
        (args.depth.is_some(), "--depth"),
        (args.skip.is_some(), "--skip"),
        (args.feature.is_some(), "--feature"),
        (args.colour_width.is_some(), "--colour-width"),
        (args.density.is_some(), "--density"),
        (args.samples.is_some(), "--samples"),
        (args.chunk_rays.is_some(), "--chunk-rays"),
        (args.batch_rays.is_some(), "--batch-rays"),
    ] {
        if given {
            bail!("{flag} applies to --preset spec only");
        }
    }
    let mut c = FastConfig::for_dataset(data).map_err(flag_error)?;
    if let Some(v) = args.log2_table_size {
        c.log2_table_size = v;
    }
    if let Some(v) = args.levels {
        c.levels = v;
    }
    if let Some(v) = args.finest {
        c.finest_resolution = v;
    }
    if c.finest_resolution < c.base_resolution || c.levels == 1 {
        c.base_resolution = c.finest_resolution;
    }
    if let Some(v) = args.width {
        c.hidden = v;
    }
    if let Some(v) = args.lr {
        c.lr = v;
    }
    if let Some(s) = args.seed {
        c.seed = s;
    }
    c.validate().map_err(flag_error)?;
    Ok(c)
}

/// A configuration error in the words of the flags.
fn flag_error(e: nerf::Error) -> anyhow::Error {
    match e {
        nerf::Error::Config {
            what,
            requirement,
            value,
        } => anyhow::anyhow!(
            "--{} must be {requirement}, got {value}",
            what.replace('_', "-")
        ),
        other => other.into(),
    }
}

/// Runs `nerf train`.
pub fn run(args: &TrainArgs) -> Result<()> {
    if let Some(m) = args.minutes {
        if !(m.is_finite() && m > 0.0) {
            bail!("--minutes must be finite and > 0, got {m}");
        }
    }
    if args.iters == Some(0) {
        bail!("--iters must be >= 1, got 0");
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_for(&args.data, "train", ""));
    let mut prev = f64::NEG_INFINITY;
    for &s in &args.eval_seconds {
        if !(s.is_finite() && s > prev && s > 0.0) {
            bail!(
                "--eval-seconds must be finite, > 0 and increasing, got {}",
                args.eval_seconds
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            );
        }
        prev = s;
    }
    let dataset = data::load(&args.data, &args.data_args)?;
    let (trainer, run_config) = if args.resume {
        let ck = checkpoint::checkpoint_path(&out);
        if !ck.is_file() {
            bail!(
                "--resume: {} holds no checkpoint ({} does not exist)",
                out.display(),
                ck.display()
            );
        }
        let cfg_path = out.join(checkpoint::CONFIG_FILE);
        let mut rc: RunConfig = serde_json::from_str(
            &std::fs::read_to_string(&cfg_path)
                .with_context(|| format!("cannot read {}", cfg_path.display()))?,
        )
        .with_context(|| format!("{}: not a `nerf train` config", cfg_path.display()))?;
        if let Some(p) = args.preset.filter(|&p| p != rc.preset) {
            bail!(
                "--resume --preset {}: {} holds a run of --preset {}; resume it without \
                 --preset",
                p.name(),
                out.display(),
                rc.preset.name()
            );
        }
        let trainer = match rc.preset {
            Preset::Spec => AnyTrainer::Spec(checkpoint::resume(&out, &dataset.train)?),
            Preset::Fast => {
                let mut t = resume_fast(&out, &dataset.train)?;
                let options = &rc.data.options;
                if let Some(tr) = data::train_transparency(&args.data, options, &dataset)? {
                    t.set_transparency(tr)?;
                }
                AnyTrainer::Fast(t)
            }
        };
        rc.iters = args.iters.or(rc.iters);
        rc.minutes = args.minutes.or(if args.iters.is_some() {
            None
        } else {
            rc.minutes
        });
        rc.eval_seconds = args.eval_seconds.clone();
        (trainer, rc)
    } else {
        // The run directory is checked before the model is built (whose checks may print),
        // and removed again if the build fails.
        let (trainer, nerf_config, fast_config) =
            run_dir::create_then(&out, || match args.preset() {
                Preset::Spec => {
                    if args.data_args.background == data::BackgroundArg::Random {
                        bail!("--background random trains with --preset fast only");
                    }
                    let mut nerf_config = config_from_args(args)?;
                    nerf_config.render = data::render_for(&dataset, nerf_config.render);
                    let trainer =
                        live_spec_trainer(nerf_config, &dataset.train, args.seed.is_some())?;
                    let nerf_config = trainer.config().clone();
                    Ok((AnyTrainer::Spec(trainer), Some(nerf_config), None))
                }
                Preset::Fast => {
                    let mut fast = fast_config_from_args(args, &dataset)?;
                    let transparency =
                        data::train_transparency(&args.data, &args.data_args, &dataset)?;
                    fast.random_background = transparency.is_some();
                    let mut trainer = FastTrainer::new(fast.clone(), &dataset.train)?;
                    if let Some(t) = transparency {
                        trainer.set_transparency(t)?;
                    }
                    Ok((AnyTrainer::Fast(trainer), None, Some(fast)))
                }
            })?;
        let val_len = dataset.val.as_ref().map_or(0, |v| v.len());
        let rc = RunConfig {
            command: "train".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            data: DataInfo {
                path: args.data.clone(),
                options: args.data_args.clone(),
            },
            preset: args.preset(),
            iters: if args.minutes.is_some() {
                None
            } else {
                Some(args.iters.unwrap_or(1000))
            },
            minutes: args.minutes,
            eval_every: if args.no_eval {
                None
            } else {
                Some(args.eval_every)
            },
            eval_seconds: args.eval_seconds.clone(),
            eval_views: args.eval_views.unwrap_or(val_len).min(val_len),
            params: trainer.num_params(),
            nerf: nerf_config,
            fast: fast_config,
        };
        (trainer, rc)
    };
    let options = LoopOptions {
        resume: args.resume,
        checkpoint_every: args.checkpoint_every,
        inject_nan_steps: args.inject_nan_steps.clone(),
    };
    train(trainer, &dataset, &run_config, &options, &out)?;
    Ok(())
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

/// What a training loop ended with.
pub struct Outcome {
    /// The trained state.
    pub trainer: AnyTrainer,
    /// Training seconds (evaluation excluded).
    pub seconds: f64,
}

/// The training loop of a run directory, fresh or resumed: metrics rows, evaluations,
/// validation renders, checkpoints and charts.
pub fn train(
    mut trainer: AnyTrainer,
    data: &scene::Dataset,
    rc: &RunConfig,
    args: &LoopOptions,
    out: &Path,
) -> Result<Outcome> {
    let start_step = trainer.step_count();
    let metrics_path = out.join("metrics.csv");
    let (mut metrics, mut seconds, mut curves) = if args.resume {
        let old = artifacts::read_metrics(&metrics_path)?;
        let curves = Curves::from_metrics(&old, start_step);
        let seconds = curves.last_seconds();
        // Rows after the checkpoint's step belong to the interrupted run: rewrite without them.
        let mut w = MetricsWriter::create(&metrics_path, &METRICS_COLUMNS)?;
        for row in &curves.rows {
            w.write_row_opt(row)?;
        }
        (w, seconds, curves)
    } else {
        (
            MetricsWriter::create(&metrics_path, &METRICS_COLUMNS)?,
            0.0,
            Curves::default(),
        )
    };
    artifacts::write_json_atomic(out.join(checkpoint::CONFIG_FILE), rc)?;
    interrupt::install();
    let stale = faults::remove_stale_temp_files(out);
    if stale > 0 {
        eprintln!(
            "note: removed {stale} temporary file(s) of an interrupted write in {}",
            out.display()
        );
    }
    let mut guard = faults::guard_for(out, args.resume)?;
    trainer.set_lr_scale(guard.lr_scale())?;
    if !args.inject_nan_steps.is_empty() {
        trainer.inject_nan_loss_at(args.inject_nan_steps.clone());
    }
    // The last good state: the parameters of the last checkpoint (or of the start).
    let mut good = trainer.snapshot();
    let probe = faults::CollapseProbe::new(&data.train, trainer.background(), 64)?;
    let mut collapse: Option<String> = None;
    let val = data.val.as_ref().filter(|v| !v.is_empty());
    let eval_every = rc.eval_every.filter(|_| val.is_some() && rc.eval_views > 0);
    if rc.eval_every.is_some() && eval_every.is_none() {
        eprintln!(
            "note: {} has no validation views: no evaluation",
            rc.data.path.display()
        );
    }
    let budget_steps = rc.iters;
    let budget_seconds = rc.minutes.map(|m| m * 60.0);
    let bar = match budget_steps {
        Some(n) => progress::steps(n),
        None => progress::steps(0),
    };
    bar.set_position(start_step);
    let fields = trainer.num_params();
    progress::log(
        &bar,
        &format!(
            "training {} parameters on {} views of {}x{} ({})",
            crate::fit_image::grouped(fields),
            data.train.len(),
            data.train.width(),
            data.train.height(),
            trainer.batch_description()
        ),
    );
    let mut step = start_step;
    // The --eval-seconds marks not yet reached (a resumed run has passed some), last first.
    let mut marks: Vec<f64> = rc
        .eval_seconds
        .iter()
        .copied()
        .filter(|&s| s > seconds)
        .collect();
    marks.reverse();
    let mut last_render: Option<f64> = None;
    loop {
        let done = match (budget_steps, budget_seconds) {
            (Some(n), _) => step >= n,
            (None, Some(s)) => seconds >= s,
            (None, None) => true,
        };
        if done {
            break;
        }
        let t0 = Instant::now();
        let stepped = trainer.step();
        seconds += t0.elapsed().as_secs_f64();
        let stats = match stepped {
            Ok(stats) => {
                guard.succeeded();
                Some(stats)
            }
            Err(nerf::Error::NonFinite { what, step: bad }) => {
                let action = guard.failed();
                trainer.skip_step();
                trainer.set_lr_scale(guard.lr_scale())?;
                let scale = guard.lr_scale();
                match action {
                    GuardAction::Skip => progress::log(
                        &bar,
                        &format!(
                            "warning: step {bad}: the {what} is not finite: step skipped, \
                             learning rate now x{scale}"
                        ),
                    ),
                    GuardAction::Restore => {
                        trainer.restore(&good)?;
                        progress::log(
                            &bar,
                            &format!(
                                "warning: step {bad}: the {what} is not finite, {} steps in a \
                                 row: restored the parameters of step {} (the last good \
                                 state), learning rate now x{scale}",
                                guard.policy().restore_after,
                                good.step()
                            ),
                        );
                    }
                    GuardAction::GiveUp => {
                        bar.finish_and_clear();
                        bail!(
                            "step {bad}: the {what} is still not finite after {} restores of \
                             the last good state; {} holds the checkpoint of step {}; try a \
                             smaller --lr",
                            guard.restores(),
                            out.display(),
                            good.step()
                        );
                    }
                }
                None
            }
            Err(other) => return Err(other.into()),
        };
        step = trainer.step_count();
        bar.set_position(step);
        if let Some(stats) = &stats {
            bar.set_message(format!("{:.2} dB", stats.psnr));
        }
        let stop = interrupt::requested();
        let last = match (budget_steps, budget_seconds) {
            (Some(n), _) => step >= n,
            (None, Some(s)) => seconds >= s,
            _ => true,
        };
        let mut at_mark = false;
        while marks.last().is_some_and(|&m| seconds >= m) {
            marks.pop();
            at_mark = true;
        }
        let eval_now = eval_every.is_some_and(|e| (e > 0 && step.is_multiple_of(e)) || last)
            || (at_mark && eval_every.is_some());
        let mut ck_now = eval_now
            || last
            || stop
            || (stats.is_some()
                && args.checkpoint_every > 0
                && step.is_multiple_of(args.checkpoint_every));
        if ck_now && !trainer.params_finite() {
            // Finite gradients can still overflow a parameter: never let it reach the disk.
            trainer.restore(&good)?;
            progress::log(
                &bar,
                &format!(
                    "warning: step {step}: a parameter is not finite: restored the parameters \
                     of step {} (the last good state)",
                    good.step()
                ),
            );
            ck_now = false;
        }
        // The model as it renders (a fast run's render grid is built here, once a step).
        let model = if ck_now { Some(trainer.model()?) } else { None };
        let val_psnr = match (&model, eval_now) {
            (Some(m), true) => {
                let v = val.expect("eval only with val views");
                let (psnr, render) = evaluate(m, v, rc, step, out, &bar)?;
                last_render = Some(render);
                Some(psnr)
            }
            _ => None,
        };
        if step.is_multiple_of(LOG_EVERY) || eval_now || last || stop {
            let row = [
                Some(step as f64),
                Some(seconds),
                stats.as_ref().map(|s| s.psnr),
                val_psnr,
            ];
            metrics.write_row_opt(&row)?;
            curves.push(row);
        }
        if let Some(model) = &model {
            metrics.sync()?;
            trainer.save(out, model, rc)?;
            faults::GuardState::of(&guard, step).save(out)?;
            curves.chart(out, rc)?;
            good = trainer.snapshot();
            if collapse.is_none() && step >= COLLAPSE_PROBE_AFTER {
                collapse = probe.check(model, step)?;
                if let Some(c) = &collapse {
                    progress::log(&bar, &format!("warning: {c}"));
                }
            }
        }
        if stop {
            bar.finish_and_clear();
            return Err(interrupt::Interrupted(format!(
                "interrupted at step {step}: wrote the checkpoint to {}; continue with \
                 `nerf train {} --out {} --resume`",
                out.display(),
                rc.data.path.display(),
                out.display()
            ))
            .into());
        }
    }
    bar.finish_and_clear();
    metrics.sync()?;
    if step == start_step {
        println!(
            "nothing to do: the run in {} is at step {step} already",
            out.display()
        );
        return Ok(Outcome { trainer, seconds });
    }
    let last_val = curves.series(0, 3).last().map(|&(_, p)| p);
    let val_line = last_val
        .map(|p| format!(", validation PSNR {p:.2} dB"))
        .unwrap_or_default();
    let summary = Summary {
        preset: rc.preset,
        label: rc.model_title(),
        params: trainer.num_params(),
        steps: step,
        seconds,
        seconds_per_step: if step > 0 { seconds / step as f64 } else { 0.0 },
        peak_rss_bytes: peak_rss_bytes(),
        val_psnr: last_val,
        render_seconds_per_frame: last_render,
        skipped_steps: guard.skipped(),
        restores: guard.restores(),
        collapse,
        kernels: Some(simd::active().to_string()),
    };
    artifacts::write_json_atomic(out.join(SUMMARY_FILE), &summary)?;
    println!(
        "trained {} steps ({} to {step}) in {seconds:.1} s of training ({:.3} s/step, {} kernels){val_line}",
        step - start_step,
        start_step,
        if step > 0 { seconds / step as f64 } else { 0.0 },
        simd::active()
    );
    let val_dir = if out.join("val").is_dir() {
        " val/"
    } else {
        ""
    };
    println!(
        "wrote {}: config.json metrics.csv psnr_steps.{{svg,png}} psnr_seconds.{{svg,png}}{val_dir} checkpoint.safetensors summary.json",
        out.display()
    );
    Ok(Outcome { trainer, seconds })
}

/// Renders the first `rc.eval_views` validation views with `model`, writes
/// `val/step_NNNNNN.png` (ground truth, render and depth of the first views) and returns the
/// mean PSNR over the views and the mean seconds to render one.
fn evaluate(
    model: &Model,
    val: &scene::Split,
    rc: &RunConfig,
    step: u64,
    out: &Path,
    bar: &indicatif::ProgressBar,
) -> Result<(f64, f64)> {
    let n = rc.eval_views.min(val.len());
    let t0 = Instant::now();
    let mut sum = 0.0;
    let mut render_seconds = 0.0;
    let mut strips = Vec::new();
    for i in 0..n {
        bar.set_message(format!("evaluating view {}/{n}", i + 1));
        let t1 = Instant::now();
        let v = data::eval_view(model, val, i)?;
        render_seconds += t1.elapsed().as_secs_f64();
        sum += v.psnr;
        if i < 3 {
            strips.push(data::comparison(val.image(i), &v, &format!("step {step}"))?);
        }
    }
    let mean = sum / n as f64;
    let dir = out.join("val");
    artifacts::ensure_dir(&dir)?;
    let stacked = stack_vertically(&strips);
    artifacts::save_png(dir.join(format!("step_{step:06}.png")), &stacked)?;
    progress::log(
        bar,
        &format!(
            "step {step}: validation PSNR {mean:.2} dB over {n} views ({:.1} s to render)",
            t0.elapsed().as_secs_f64()
        ),
    );
    Ok((mean, render_seconds / n as f64))
}

/// Images of the same width one above the other.
fn stack_vertically(images: &[artifacts::RgbImage]) -> artifacts::RgbImage {
    let w = images.iter().map(|i| i.width()).max().unwrap_or(1);
    let h: u32 = images.iter().map(|i| i.height()).sum::<u32>().max(1);
    let mut out = artifacts::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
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
}

impl Curves {
    fn from_metrics(m: &artifacts::Metrics, up_to_step: u64) -> Self {
        let cols: Vec<Vec<Option<f64>>> = METRICS_COLUMNS
            .iter()
            .map(|name| m.column(name).unwrap_or_default())
            .collect();
        let rows = (0..cols[0].len())
            .map(|i| [cols[0][i], cols[1][i], cols[2][i], cols[3][i]])
            .filter(|row| row[0].is_some_and(|s| s <= up_to_step as f64))
            .collect();
        Curves { rows }
    }

    fn push(&mut self, row: [Option<f64>; 4]) {
        self.rows.push(row);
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
            crate::fit_image::grouped(rc.params)
        );
        for (x, x_label, stem) in [
            (0, "step", "psnr_steps"),
            (1, "training seconds", "psnr_seconds"),
        ] {
            let chart = Chart::new(title.clone(), x_label, "PSNR (dB)")
                .with_series(Series::line("train (batch)", self.series(x, 2)))
                .with_series(Series::line_and_points("validation", self.series(x, 3)));
            artifacts::save_chart(&chart, out.join(stem))?;
        }
        Ok(())
    }
}
