//! `nerf`: the command line over the workspace's libraries.
//!
//! The commands (DESIGN.md, "Command line"): `fit-image`, `train`, `render`, `eval`, `rays`,
//! `export`, `view`, `demo` and `sweep`.
//!
//! The binary is wiring: it parses and validates arguments, calls the libraries (the training
//! loop and run directories of `session`, the models of `field2d` and `nerf`, the datasets of
//! `scene`), draws progress bars on stderr and prints what was done. Every user error (bad
//! flag, bad input file, unwritable output) is one line `error: ...` on stderr and exit code 2.
//! A run stopped by Ctrl-C or SIGTERM writes its checkpoint and exits with code 130.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod data;
mod demo;
mod eval;
mod export;
mod fit_image;
mod progress;
mod rays;
mod render;
mod sweep;
mod train;
mod view;

/// Neural fields on the CPU: 2D image fields and NeRF.
#[derive(Parser)]
#[command(name = "nerf", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// One command a process: the size of the larger variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Fit a 2D neural field to one image, or sweep model sizes with --sweep.
    FitImage(fit_image::FitImageArgs),
    /// Train a NeRF on posed images (a course npz, a Blender or an instant-ngp folder).
    Train(train::TrainArgs),
    /// Render novel views (and depth) from a checkpoint as PNG frames and GIFs.
    Render(render::Args),
    /// Evaluate a checkpoint on a dataset split: PSNR and SSIM per view and their means.
    Eval(eval::Args),
    /// Write cameras, rays and samples as a PLY file and a picture from above.
    Rays(rays::Args),
    /// Export a trained run as a coloured mesh (isosurface of the density) or point cloud (PLY).
    #[command(subcommand)]
    Export(export::What),
    /// Serve a page on localhost that renders the run as its camera is dragged.
    View(view::Args),
    /// Train on the built-in scene and render its orbit and depth GIFs (no download).
    Demo(demo::Args),
    /// Train NeRF configurations for the same seconds and chart PSNR against training time.
    ///
    /// Each configuration (spec, default, fast, fast-small, fast-large) trains once for the
    /// largest budget, in a `nerf train` child of its own, writing sweep.csv, sweep.md and
    /// psnr_seconds.{svg,png} with the Pareto front and the smallest model within 0.5 dB.
    Sweep(sweep::Args),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::FitImage(args) => fit_image::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Rays(args) => rays::run(&args),
        Command::Export(what) => export::run(&what),
        Command::View(args) => view::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Sweep(args) => sweep::run(&args),
    }
}

/// A clap usage error as one line: the message and its tips, without the usage block
/// (`error: invalid value 'x' for '--iters <N>': invalid digit found in string`).
fn one_line_clap_error(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut line = String::new();
    for part in text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
    {
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(part);
    }
    if line.starts_with("error:") {
        line
    } else {
        format!("error: {line}")
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version: print and exit 0
        Err(e) => {
            eprintln!("{}", one_line_clap_error(&e));
            return ExitCode::from(2);
        }
    };
    // Freed buffers are kept for reuse (see nerf::keep_freed_memory: up to 20-30 % of a
    // fast step or frame went to page faults without it).
    nerf::keep_freed_memory();
    // A forced kernel path the CPU lacks is refused before any work (one line, exit 2).
    if let Err(e) = simd::from_env() {
        eprintln!("error: {}", session::errors::one_line(&e.to_string()));
        return ExitCode::from(2);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if e.downcast_ref::<session::interrupt::Interrupted>()
                .is_some() =>
        {
            eprintln!("{}", session::errors::one_line(&e.to_string()));
            ExitCode::from(session::interrupt::EXIT_CODE)
        }
        Err(e) => {
            eprintln!("error: {}", session::errors::error_line(&e));
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_error(args: &[&str]) -> String {
        match Cli::try_parse_from(args) {
            Ok(_) => panic!("{args:?} parsed"),
            Err(e) => one_line_clap_error(&e),
        }
    }

    #[test]
    fn clap_errors_become_one_line_starting_with_error() {
        for args in [
            &["nerf", "fit-image", "a.png", "--iters", "x"][..],
            &["nerf", "fit-image"],
            &["nerf", "fit-image", "a.png", "--bogus"],
            &["nerf", "fit-image", "a.png", "--sweep", "--width", "32"],
        ] {
            let line = parse_error(args);
            assert!(line.starts_with("error: "), "{line}");
            assert!(!line.contains('\n'), "{line}");
            assert!(!line.contains("Usage"), "{line}");
        }
        assert!(parse_error(&["nerf", "fit-image"]).contains("<IMAGE>"));
    }

    #[test]
    fn negative_and_nan_learning_rates_parse_so_validation_can_name_them() {
        let lr = |v: &str| match Cli::try_parse_from(["nerf", "fit-image", "a.png", "--lr", v]) {
            Ok(Cli {
                command: Command::FitImage(a),
            }) => a.lr,
            _ => panic!("--lr {v} did not parse"),
        };
        assert_eq!(lr("-1"), -1.0);
        assert!(lr("nan").is_nan());
    }
}
