//! The stability study of `docs/stability.md`: where each method of the workspace breaks.
//!
//! ```text
//! cargo run --release -p stability -- [--out DIR] [--quick] [--part NAME]...
//! ```
//!
//! Parts (`--part`, repeatable; all by default): `pe` (positional encoding in f32 vs f64 and
//! the 2D field's PSNR), `lr` (learning-rate sweeps of the 2D field and the fast NeRF),
//! `density` (density activation and initialisation vs collapse), `volume` (extreme densities,
//! zero spacing, sigmoid saturation), `background` (black / white on lego). Each writes CSV
//! files and SVG charts into `--out` (default `docs/stability`) and prints a table. Real data
//! come from `NERF_DATA_DIR` (default `../shared/data`); the parts that need it say so and are
//! skipped when it is absent. `--quick` runs every part at smoke-test sizes (seconds).

mod bg;
mod common;
mod density;
mod lr;
mod pe;
mod vol;

use std::path::PathBuf;
use std::time::Instant;

use common::{Ctx, Res};

const PARTS: [&str; 5] = ["pe", "lr", "density", "volume", "background"];

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(2);
    }
}

fn run() -> Res {
    let mut out = PathBuf::from("docs/stability");
    let mut quick = false;
    let mut parts: Vec<String> = vec![];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = PathBuf::from(args.next().ok_or("--out needs a folder")?),
            "--quick" => quick = true,
            "--part" => {
                let p = args.next().ok_or("--part needs a name")?;
                if !PARTS.contains(&p.as_str()) {
                    return Err(format!("unknown part {p:?}; parts: {}", PARTS.join(", ")).into());
                }
                parts.push(p);
            }
            "-h" | "--help" => {
                println!(
                    "stability [--out DIR] [--quick] [--part {}]...",
                    PARTS.join("|")
                );
                return Ok(());
            }
            _ => return Err(format!("unknown argument {a:?} (see --help)").into()),
        }
    }
    if parts.is_empty() {
        parts = PARTS.iter().map(|p| p.to_string()).collect();
    }
    formats::ensure_dir(&out)?;
    let data = common::data_dir();
    match &data {
        Some(d) => println!("data folder: {}", d.display()),
        None => println!(
            "data folder absent (NERF_DATA_DIR unset and no ../shared/data): the parts on real \
             images (2D field, lego) are skipped"
        ),
    }
    let ctx = Ctx {
        out,
        data,
        quick,
        start: Instant::now(),
    };
    println!(
        "threads: {}{}",
        rayon::current_num_threads(),
        if quick { ", quick sizes" } else { "" }
    );
    for p in &parts {
        let t0 = Instant::now();
        println!("== part {p}");
        match p.as_str() {
            "pe" => pe::run(&ctx)?,
            "lr" => lr::run(&ctx)?,
            "density" => density::run(&ctx)?,
            "volume" => vol::run(&ctx)?,
            "background" => bg::run(&ctx)?,
            _ => unreachable!("checked above"),
        }
        println!("== part {p}: {:.1} s", t0.elapsed().as_secs_f64());
    }
    println!("total {:.1} s", ctx.elapsed());
    Ok(())
}
