//! `nerf rays DATA`: the geometry of a dataset for a person to check ([`session::inspect`]):
//! `rays.ply` (the cameras as frustums, a seeded sample of training rays and their stratified
//! samples) and `top.png` (the same from above, world +z up), and a printed summary: camera
//! counts, the camera centres' distances to the origin, near and far, the focal length.

use std::path::PathBuf;

use anyhow::{bail, Result};
use session::inspect::inspect;

use crate::data::{self, DataArgs};

/// Arguments of `nerf rays`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The dataset: a course-layout .npz, a folder with transforms_train.json (Blender) or
    /// transforms.json (instant-ngp / nerfstudio).
    pub data: PathBuf,
    /// Output directory [default: runs/rays-STEM].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Training rays to draw (uniformly over all training pixels).
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub rays: usize,
    /// Stratified samples per ray, between near and far.
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub samples: usize,
    /// Seed of the ray and sample draws.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// How to read DATA.
    #[command(flatten)]
    pub data_args: DataArgs,
}

/// Runs `nerf rays`.
pub fn run(args: &Args) -> Result<()> {
    if args.samples == 0 {
        bail!("--samples must be >= 1, got 0");
    }
    let dataset = data::load(&args.data, &args.data_args.resolved(&args.data)?)?;
    let (near, far) = (dataset.near, dataset.far);
    if !(near.is_finite() && far.is_finite() && near < far) {
        bail!(
            "{}: the ray bounds must be finite with near < far, got {near}, {far}",
            args.data.display()
        );
    }
    let train = &dataset.train;
    let val = dataset.val.as_ref();
    let k = train.intrinsics();
    let (w, h) = (train.width() as usize, train.height() as usize);
    let drawn = inspect(&dataset, args.rays, args.samples, args.seed)?;
    let (d_min, d_max, d_mean) = drawn.camera_distances;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| session::run_dir::default_for(&args.data, "rays", ""));
    session::run_dir::create(&out)?;
    drawn.write(
        &out,
        format!(
            "{}: train (blue), val (red), {} rays, near {near} .. far {far}",
            args.data
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            args.rays
        ),
    )?;
    println!(
        "cameras: {} train, {} val, {w}x{h} pixels",
        train.len(),
        val.map_or(0, |v| v.len())
    );
    println!("camera centres: {d_min:.3} to {d_max:.3} from the origin (mean {d_mean:.3})");
    println!("near {near}, far {far}");
    println!(
        "focal: fx {:.2}, fy {:.2} px; principal point ({:.1}, {:.1}); horizontal field of view {:.1} deg",
        k.fx(),
        k.fy(),
        k.cx(),
        k.cy(),
        k.fov_x().to_degrees()
    );
    println!(
        "rays: {} with {} samples each (seed {})",
        args.rays, args.samples, args.seed
    );
    println!(
        "wrote {}: rays.ply ({} vertices, {} edges) top.png",
        out.display(),
        drawn.geometry.vertex_count(),
        drawn.geometry.segments.len()
    );
    Ok(())
}
