//! `nerf eval CHECKPOINT_DIR DATA`: score a trained run on a split of a dataset
//! ([`session::evaluation`]) and print PSNR and SSIM per view and their means.

use std::path::PathBuf;

use anyhow::Result;
use scene::SplitKind;

use crate::{data, progress};

/// `--split`: a [`SplitKind`] by name, one of val, test, train (with clap's help per value).
fn split_parser() -> impl clap::builder::TypedValueParser<Value = SplitKind> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new("val").help(
            "The validation views (a held-out part of the frames when the data has no val \
             split)",
        ),
        PossibleValue::new("test")
            .help("The test views (Blender layout: `transforms_test.json` with its images)"),
        PossibleValue::new("train").help("The training views"),
    ])
    .map(|name| {
        name.parse::<SplitKind>()
            .expect("the possible values are split names")
    })
}

/// Arguments of `nerf eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory of `nerf train` (holding checkpoint.safetensors and config.json).
    pub checkpoint_dir: PathBuf,
    /// The dataset: a course-layout .npz, a folder with transforms_train.json (Blender) or
    /// transforms.json (instant-ngp / nerfstudio).
    pub data: PathBuf,
    /// The split to evaluate.
    #[arg(long, default_value = "val", value_parser = split_parser())]
    pub split: SplitKind,
    /// Evaluate the first N views only [default: all].
    #[arg(long, value_name = "N")]
    pub views: Option<usize>,
}

/// Runs `nerf eval`.
pub fn run(args: &Args) -> Result<()> {
    let run = session::data::load_run(&args.checkpoint_dir)?;
    let mut notes = Vec::new();
    let prepared = session::evaluation::prepare(
        &run,
        &args.checkpoint_dir,
        &args.data,
        args.split,
        args.views,
        &mut notes,
    );
    data::print_notes(&notes);
    let prepared = prepared?;
    let bar = progress::StepBar(data::views_bar(prepared.views() as u64, "views"));
    let evaluated = prepared.evaluate(&bar);
    bar.0.finish_and_clear();
    let e = evaluated?;
    println!("view   PSNR (dB)   SSIM");
    for v in &e.views {
        println!("{:>4}   {:>9.3}   {:.4}", v.view, v.psnr, v.ssim);
    }
    let m = &e.means;
    println!(
        "mean   {:>9.3}   {:.4}   ({} views in {:.1} s; PSNR of the mean MSE {:.3} dB)",
        m.psnr, m.ssim, m.views, e.seconds, m.psnr_of_mean_mse
    );
    println!("wrote {} and {}", e.json.display(), e.csv.display());
    Ok(())
}
