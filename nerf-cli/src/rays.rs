//! `nerf rays DATA`: the geometry of a dataset for a person to check. Writes `rays.ply` (the
//! training and validation cameras as frustums, a seeded random sample of training rays from
//! `near` to `far` and their stratified sample points) and `top.png` (the same seen from above,
//! world +z up), and prints a summary: camera counts, the range of the camera centres'
//! distances to the origin, near and far, the focal length.

use std::path::PathBuf;

use anyhow::{bail, Result};
use artifacts::{Geometry, PlyFormat, TopView};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::data::{self, DataArgs};
use crate::run_dir;

/// Frustum colour of the training cameras (blue).
const TRAIN_COLOUR: [u8; 3] = [40, 90, 220];
/// Frustum colour of the validation cameras (red).
const VAL_COLOUR: [u8; 3] = [220, 50, 40];
/// Colour of the ray segments (grey).
const RAY_COLOUR: [u8; 3] = [150, 150, 150];
/// Colour of the sample points nearest the camera (orange); the farthest are purple.
const NEAR_POINT: [u8; 3] = [250, 160, 20];
/// Colour of the sample points farthest from the camera.
const FAR_POINT: [u8; 3] = [130, 30, 180];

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

fn lerp(a: [u8; 3], b: [u8; 3], x: f32) -> [u8; 3] {
    [0, 1, 2].map(|i| (a[i] as f32 + (b[i] as f32 - a[i] as f32) * x).round() as u8)
}

/// Runs `nerf rays`.
pub fn run(args: &Args) -> Result<()> {
    if args.samples == 0 {
        bail!("--samples must be >= 1, got 0");
    }
    let dataset = data::load(&args.data, &args.data_args)?;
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
    let distances: Vec<f32> = train
        .poses()
        .iter()
        .chain(val.map_or(&[][..], |v| v.poses()))
        .map(|p| {
            let [x, y, z] = p.origin();
            (x * x + y * y + z * z).sqrt()
        })
        .collect();
    let d_min = distances.iter().copied().fold(f32::INFINITY, f32::min);
    let d_max = distances.iter().copied().fold(0.0f32, f32::max);
    let d_mean = distances.iter().sum::<f32>() / distances.len() as f32;
    // Frustums a tenth of the cameras' distance deep: visible, without hiding each other.
    let scale = if d_mean > 0.0 {
        0.1 * d_mean
    } else {
        0.1 * (far - near)
    };

    let mut g = Geometry::new();
    let (w, h) = (train.width() as usize, train.height() as usize);
    for (split, colour) in [(Some(train), TRAIN_COLOUR), (val, VAL_COLOUR)] {
        let Some(split) = split else { continue };
        for p in split.poses() {
            let m = p.to_matrix();
            let sk = split.intrinsics();
            g.add_frustum(
                &m,
                sk.fx(),
                sk.fy(),
                sk.cx(),
                sk.cy(),
                split.width() as usize,
                split.height() as usize,
                scale,
                colour,
            )?;
        }
    }
    g.add_axes([0.0; 3], 0.25 * d_mean.max(far - near))?;

    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let pixels = train.pixels_per_image() as u32;
    for _ in 0..args.rays {
        let view = rng.gen_range(0..train.len());
        let pixel = rng.gen_range(0..pixels);
        let ray = train.rays(view, &[pixel])?;
        let (o, d) = (ray.origin(0), ray.direction(0));
        g.add_ray(o, d, near, far, RAY_COLOUR)?;
        let samples = sampling::stratified(
            1,
            sampling::Bounds::global(near, far),
            args.samples,
            sampling::Mode::Jitter,
            &mut rng,
        )?;
        for &t in &samples.t {
            let x = (t - near) / (far - near);
            g.add_point(ray.point_at(0, t), lerp(NEAR_POINT, FAR_POINT, x));
        }
    }

    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_for(&args.data, "rays", ""));
    run_dir::create(&out)?;
    artifacts::write_ply(out.join("rays.ply"), &g, PlyFormat::BinaryLittleEndian)?;
    let view = TopView {
        title: Some(format!(
            "{}: train (blue), val (red), {} rays, near {near} .. far {far}",
            args.data
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            args.rays
        )),
        ..TopView::default()
    };
    artifacts::save_png(out.join("top.png"), &view.render(&g)?)?;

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
        g.vertex_count(),
        g.segments.len()
    );
    Ok(())
}
