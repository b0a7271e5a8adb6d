//! `nerf`: the command line over the workspace's libraries.
//!
//! The command set is fixed by the design (DESIGN.md, "Command line"); the commands arrive with
//! the issues that build their libraries: `fit-image` (issue 3), `train`, `render`, `eval`,
//! `rays`, `demo` (issue 4). Until then each says so and exits with code 2.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Neural fields on the CPU: 2D image fields and NeRF.
#[derive(Parser)]
#[command(name = "nerf", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fit a 2D neural field to one image (issue 3).
    FitImage,
    /// Train a NeRF on posed images (issue 4).
    Train,
    /// Render novel views and depth from a checkpoint (issue 4).
    Render,
    /// Evaluate a checkpoint on a dataset split (issue 4).
    Eval,
    /// Write cameras, rays and samples for inspection (issue 4).
    Rays,
    /// Train and render the built-in scene (issue 4).
    Demo,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let (name, issue) = match cli.command {
        Command::FitImage => ("fit-image", 3),
        Command::Train => ("train", 4),
        Command::Render => ("render", 4),
        Command::Eval => ("eval", 4),
        Command::Rays => ("rays", 4),
        Command::Demo => ("demo", 4),
    };
    anyhow::bail!("`nerf {name}` is not built yet (it arrives with issue {issue})")
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
