//! `nerf sweep DATA`: the speed-vs-accuracy study of NeRF models. Trains each configuration of
//! [`CANDIDATES`](session::budget_sweep::CANDIDATES) (`spec`, `default`, `fast`, ...)
//! once, for the largest of the `--budgets` (training seconds, evaluation excluded), evaluating
//! on the validation views when the training time first reaches each budget, so that every
//! budget's PSNR comes from the same run. Each configuration runs as a child process of this
//! binary (`nerf train ... --eval-seconds B1,B2,...`), so that its peak memory is its own.
//!
//! Files written into `--out DIR` (each one atomically; see [`session::budget_sweep`]):
//!
//! | file | what |
//! | --- | --- |
//! | `config.json` | what was swept: data, budgets, seed, the configurations and their `nerf train` arguments |
//! | `runs/NAME/` | the run directory of each configuration (`metrics.csv`, `summary.json`, ...) |
//! | `sweep.csv` | one row per (config, budget): [`SWEEP_COLUMNS`](session::budget_sweep::SWEEP_COLUMNS) |
//! | `sweep.md` | the tables: per config, PSNR per budget, and per budget the smallest model within 0.5 dB of the best and the Pareto front |
//! | `psnr_seconds.{svg,png}` | validation PSNR against training seconds (log x), one line per config, the Pareto front marked |
//!
//! A configuration whose child fails is reported at once (`error: fast-large failed: LAST
//! STDERR LINE`); the sweep goes on with the others, writes its files from those that
//! finished, and then exits with code 2 naming the failed ones. When none finished, only
//! `config.json` is written.
//!
//! `--reuse-runs` keeps the configurations whose run directory already holds a
//! `summary.json` whose evaluations cover the budgets (from an earlier, interrupted sweep)
//! and trains only the others: a sweep can be continued, or its charts redrawn, without
//! training again. Without it every configuration is trained afresh.

use std::ffi::OsString;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use anyhow::{bail, Result};
use session::budget_sweep::{self, write_results, DEFAULT_BUDGETS};

use crate::data::DataArgs;
use crate::progress;
/// Arguments of `nerf sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The dataset, as for `nerf train`; it needs validation views.
    pub data: PathBuf,
    /// Sweep directory [default: runs/sweep-STEM].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Training-seconds budgets, increasing; each configuration trains for the largest and
    /// is evaluated when its training time first reaches each one.
    #[arg(long, value_name = "S1,S2,...", value_delimiter = ',', default_value = DEFAULT_BUDGETS,
          allow_negative_numbers = true)]
    pub budgets: Vec<f64>,
    /// The configurations to train, a subset of: spec, default, fast, fast-small, fast-large
    /// [default: all].
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    pub configs: Option<Vec<String>>,
    /// Seed of every run.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Keep the runs in DIR/runs that finished (they hold a summary.json whose evaluations
    /// cover the budgets) and train only the others.
    #[arg(long)]
    pub reuse_runs: bool,
    /// How to read DATA (passed on to every run).
    #[command(flatten)]
    pub data_args: DataArgs,
}

/// Runs `nerf train` with `args` as a child process; its output lines go to stderr (above
/// `bar`, prefixed by `name`). Err(the last line of its stderr) when it fails.
fn run_child(name: &str, args: &[OsString], bar: &indicatif::ProgressBar) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    let mut child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start `nerf train`: {e}"))?;
    let forward = |pipe: Box<dyn Read + Send>| {
        let (bar, name) = (bar.clone(), name.to_string());
        std::thread::spawn(move || {
            let mut last = String::new();
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let line = line.trim_end().to_string();
                if line.is_empty() {
                    continue;
                }
                progress::log(&bar, &format!("  {name} | {line}"));
                bar.set_message(format!("{name}: {line}"));
                last = line;
            }
            last
        })
    };
    let out = forward(Box::new(child.stdout.take().expect("piped")));
    let err = forward(Box::new(child.stderr.take().expect("piped")));
    let status = child
        .wait()
        .map_err(|e| format!("waiting for `nerf train`: {e}"));
    let _ = out.join();
    let last = err.join().unwrap_or_default();
    let status = status?;
    if status.success() {
        return Ok(());
    }
    let last = last.strip_prefix("error: ").unwrap_or(&last).to_string();
    Err(if last.is_empty() {
        format!("`nerf train` ended with {status}")
    } else {
        last
    })
}

/// Runs `nerf sweep`.
pub fn run(args: &Args) -> Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| session::run_dir::default_for(&args.data, "sweep", ""));
    let sweep = budget_sweep::plan(
        &args.data,
        &args.data_args.resolved(&args.data)?,
        args.data_args.background.is_some(),
        &args.budgets,
        args.configs.as_deref(),
        args.seed,
        &out,
    )?;
    let n = sweep.candidates.len();
    let bar = progress::StepBar(progress::configs(n as u64));
    progress::log(&bar.0, &sweep.intro);
    let ran = sweep.run(
        args.reuse_runs,
        |c, command| run_child(c.name, command, &bar.0),
        &bar,
    );
    bar.0.finish_and_clear();
    let (runs, failed) = ran?;
    if runs.is_empty() {
        bail!(
            "every configuration failed ({}); nothing to chart",
            failed.join(", ")
        );
    }
    let report = write_results(&out, &sweep.title, &runs, &sweep.budgets)?;
    println!("{}", report.tables.trim_end());
    println!();
    println!(
        "wrote {}: config.json sweep.csv sweep.md psnr_seconds.svg psnr_seconds.png runs/",
        out.display()
    );
    if let Some(line) = &report.conclusion {
        println!("{line}");
    }
    if !failed.is_empty() {
        bail!(
            "{} of {n} configurations failed ({}); the files hold the others",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}
