//! `nerf view RUN`: serve a page on localhost that renders the run from where the camera is
//! dragged, beside its charts, metrics and configuration ([`session::view`]), until Ctrl-C.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Result;

use crate::data;

/// Arguments of `nerf view`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory of `nerf train`.
    pub run: PathBuf,
    /// Port to listen on (0: a free one, printed).
    #[arg(long, default_value_t = 8000)]
    pub port: u16,
    /// Address to listen on (the default serves this machine only; 0.0.0.0 serves the network,
    /// without any authentication).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// The training data, if it has moved (its cameras give the view's intrinsics).
    #[arg(long, value_name = "DATA")]
    pub data: Option<PathBuf>,
}

/// Runs `nerf view`.
pub fn run(args: &Args) -> Result<()> {
    let run = session::data::load_run(&args.run)?;
    let dataset = data::load_for_run(&run, args.data.as_deref())?;
    let viewer = session::view::Viewer::new(&run, &dataset.train, dataset.near, dataset.far)?;
    session::interrupt::install();
    let addr = format!("{}:{}", args.host, args.port);
    session::view::serve(&viewer, &addr, &session::interrupt::requested, |a| {
        println!(
            "serving {} at http://{a}/ (Ctrl-C to stop)",
            run.dir.display()
        );
        let _ = std::io::stdout().flush();
    })
}
