//! `nerf train DATA`: train a radiance field into a run directory ([`session::nerf_run`]:
//! `config.json`, `metrics.csv`, the PSNR charts, validation renders, the checkpoint and at the
//! end `summary.json`); `--resume` continues a run. `--preset fast` trains the hash-grid model
//! ([`nerf::fast`]) with sizes chosen for the scene.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use nerf::fast::FastConfig;
use nerf::{checkpoint, DensityActivation, NerfConfig};
use session::data::DataInfo;
use session::nerf_run::{self, LoopOptions, NerfTrainer, Preset, RunConfig};
use session::run_dir;
use session::settings::Overrides;

use crate::data::{self, DataArgs};
use crate::progress;

/// `--preset`'s values.
fn preset_parser() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new([
        PossibleValue::new("spec").help("The course's model and settings (DESIGN.md)"),
        PossibleValue::new("fast").help(
            "Instant-NGP's model: hash grid, tiny MLPs, occupancy grid, early ray termination \
             (sizes chosen for the scene: see `nerf::fast::FastConfig::for_scene`)",
        ),
    ])
    .map(|s| s.parse::<Preset>().expect("one of the listed values"))
}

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
    #[arg(long, value_parser = preset_parser())]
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
    /// Adam's learning rate [default: 5e-4 with --preset spec, 1e-2 with --preset fast].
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
    /// Spec preset: never change the seed, and refuse one whose ReLU density starts dead
    /// [default: move on to the first live seed after it, with a note].
    #[arg(long)]
    pub course_exact: bool,
    /// Continue the run in --out from its checkpoint, exactly as if it had not stopped.
    #[arg(long)]
    pub resume: bool,
    /// Model: frequencies of the positional encoding of points [default: 10].
    #[arg(long, value_name = "L")]
    pub pos_freqs: Option<usize>,
    /// Model: frequencies of the view-direction encoding; "none": no view effects [default: 4]
    #[arg(long, value_name = "L|none")]
    pub dir_freqs: Option<String>,
    /// Model: width of the trunk's layers [default: 256].
    #[arg(long, value_name = "W")]
    pub width: Option<usize>,
    /// Fast model: hidden width of the density and colour networks [default: from the table].
    #[arg(long, value_name = "W")]
    pub hidden: Option<usize>,
    /// Model: number of trunk layers [default: 8].
    #[arg(long, value_name = "D")]
    pub depth: Option<usize>,
    /// Model: the 0-based trunk layer that takes the encoded point again, or "none" [default: 4]
    #[arg(long, value_name = "K|none")]
    pub skip: Option<String>,
    /// Model: width of the feature the colour branch takes [default: 256].
    #[arg(long, value_name = "W")]
    pub feature: Option<usize>,
    /// Model: width of the colour branch's hidden layer [default: 128].
    #[arg(long, value_name = "W")]
    pub colour_width: Option<usize>,
    /// Model: the density activation [default: relu, the course's]
    #[arg(long, value_enum)]
    pub density: Option<DensityArg>,
    /// Fast model: log2 of the hash-table entries per level [default: from pixels and budget].
    #[arg(long, value_name = "K")]
    pub log2_table_size: Option<u32>,
    /// Fast model: hash-grid levels [default: from the finest level].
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

impl TrainArgs {
    /// The preset asked for (spec unless `--preset` says otherwise).
    pub fn preset(&self) -> Preset {
        self.preset.unwrap_or(Preset::Spec)
    }

    /// The model and training flags over the preset's defaults.
    fn overrides(&self) -> Result<Overrides> {
        Ok(Overrides {
            pos_freqs: self.pos_freqs,
            dir_freqs: parse_opt("dir-freqs", &self.dir_freqs)?,
            width: self.width,
            hidden: self.hidden,
            depth: self.depth,
            skip: parse_opt("skip", &self.skip)?,
            feature: self.feature,
            colour_width: self.colour_width,
            density: self.density.map(|d| match d {
                DensityArg::Relu => DensityActivation::Relu,
                DensityArg::Softplus => DensityActivation::Softplus,
                DensityArg::ShiftedSoftplus => DensityActivation::ShiftedSoftplus,
            }),
            log2_table_size: self.log2_table_size,
            levels: self.levels,
            finest: self.finest,
            seed: self.seed,
            batch_rays: self.batch_rays,
            chunk_rays: self.chunk_rays,
            lr: self.lr,
            samples: self.samples,
            course_exact: self.course_exact,
        })
    }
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
    nerf_run::check_eval_seconds(&args.eval_seconds)?;
    let options = LoopOptions {
        resume: args.resume,
        checkpoint_every: args.checkpoint_every,
        inject_nan_steps: args.inject_nan_steps.clone(),
    };
    if args.resume {
        let rc = RunConfig::resumed(
            &out,
            args.preset,
            args.iters,
            args.minutes,
            &args.eval_seconds,
        )?;
        let dataset = data::load(
            &args.data,
            &rc.resume_data_options(&args.data_args.options(), &out)?,
        )?;
        return match rc.preset {
            Preset::Spec => {
                let mut t = checkpoint::resume(&out, &dataset.train)?;
                train(&mut t, &dataset, &rc, &options, &out).map(drop)
            }
            Preset::Fast => {
                let mut t = nerf_run::resume_fast_trainer(&out, &rc, &dataset, &args.data)?;
                train(&mut t, &dataset, &rc, &options, &out).map(drop)
            }
        };
    }
    let mut opts = args.data_args.resolved(&args.data)?;
    let dataset = data::load(&args.data, &opts)?;
    if args.data_args.background.is_none() && matches!(args.preset(), Preset::Fast) {
        let note = session::data::default_fast_background(&args.data, &dataset, &mut opts);
        data::print_notes(note.as_slice());
    }
    // The run directory is checked before the model is built, removed if the build fails.
    let val_len = dataset.val.as_ref().map_or(0, |v| v.len());
    let run_config =
        |params: usize, nerf: Option<NerfConfig>, fast: Option<FastConfig>| RunConfig {
            command: "train".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            data: DataInfo {
                path: args.data.clone(),
                options: opts.clone(),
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
            params,
            nerf,
            fast,
        };
    match args.preset() {
        Preset::Spec => {
            let data = opts.clone();
            let mut trainer = run_dir::create_then(&out, || {
                let overrides = args.overrides()?;
                nerf_run::new_spec_trainer(&overrides, &dataset, &data)
            })?;
            let nerf = trainer.config().clone();
            let rc = run_config(trainer.field().num_params(), Some(nerf), None);
            train(&mut trainer, &dataset, &rc, &options, &out).map(drop)
        }
        Preset::Fast => {
            let data = opts.clone();
            let budget = nerf_run::training_budget(&run_config(0, None, None));
            let (mut trainer, fast) = run_dir::create_then(&out, || {
                nerf_run::new_fast_trainer(&args.overrides()?, &dataset, &args.data, &data, budget)
            })?;
            let rc = run_config(trainer.field().num_params(), None, Some(fast));
            train(&mut trainer, &dataset, &rc, &options, &out).map(drop)
        }
    }
}

/// Trains `trainer` in `out` ([`nerf_run::train`]) with a progress bar, prints what it did, and
/// returns the training seconds.
pub fn train<T: NerfTrainer>(
    trainer: &mut T,
    dataset: &scene::Dataset,
    rc: &RunConfig,
    options: &LoopOptions,
    out: &Path,
) -> Result<f64> {
    let bar = progress::StepBar(progress::steps(rc.iters.unwrap_or(0)));
    bar.0.set_position(trainer.step_count());
    let trained = nerf_run::train(trainer, dataset, rc, options, out, &bar);
    bar.0.finish_and_clear();
    let (lines, seconds) = trained?.report(rc, out)?;
    for line in lines {
        println!("{line}");
    }
    Ok(seconds)
}
