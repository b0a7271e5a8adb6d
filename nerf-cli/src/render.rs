//! `nerf render CHECKPOINT_DIR`: render novel views of a trained run as PNG frames and an
//! animated GIF, and with `--depth` its depth as frames and a GIF too (near = dark, far =
//! light, one range for the whole video so that brightness means the same in every frame).
//!
//! The cameras are the poses of `--cameras FILE.npz` (array `--key`, default `c2ws_test`), or
//! else the training data's test orbit, or else an orbit at the radius and elevation of the
//! mean training camera. The intrinsics are those of the training data, which is read again
//! from the path in the run's `config.json` (or `--data`). Everything is read and checked
//! before the output directory is created.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use camera::Pose;

use crate::data::{self, Run};
use crate::{progress, run_dir};

/// Poses of the orbit rendered when the data has no test poses and `--cameras` is not given.
pub const DEFAULT_ORBIT_FRAMES: usize = 40;

/// Arguments of `nerf render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run directory of `nerf train` (holding checkpoint.safetensors and config.json).
    pub checkpoint_dir: PathBuf,
    /// Camera poses to render: an npz holding camera-to-world matrices (n, 4, 4) in the
    /// OpenCV convention [default: the training data's test orbit].
    #[arg(long, value_name = "FILE.npz")]
    pub cameras: Option<PathBuf>,
    /// The array of --cameras that holds the poses.
    #[arg(
        long,
        value_name = "NAME",
        default_value = "c2ws_test",
        requires = "cameras"
    )]
    pub key: String,
    /// Output directory [default: CHECKPOINT_DIR/render].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write depth frames and depth.gif.
    #[arg(long)]
    pub depth: bool,
    /// Write the GIFs (rgb.gif, and depth.gif with --depth); they are always written, the
    /// flag is accepted for the design's command line.
    #[arg(long)]
    pub gif: bool,
    /// The training data, if it is no longer at the path named in config.json (its intrinsics
    /// are used for the novel views).
    #[arg(long, value_name = "DATA")]
    pub data: Option<PathBuf>,
    /// Poses of the orbit rendered when the data has no test poses.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_ORBIT_FRAMES)]
    pub frames: usize,
    /// Frames per second of the GIFs.
    #[arg(long, value_name = "FPS", default_value_t = 20.0)]
    pub fps: f64,
}

/// Runs `nerf render`.
pub fn run(args: &Args) -> Result<()> {
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 100.0) {
        bail!("--fps must be in (0, 100], got {}", args.fps);
    }
    let run = data::load_run(&args.checkpoint_dir)?;
    let data_path = args.data.clone().unwrap_or(run.data.path.clone());
    let dataset = data::load(&data_path, &run.data.options).with_context(|| {
        if args.data.is_none() {
            format!(
                "reading the training data named in {} (give --data if it has moved)",
                run.dir.join(nerf::checkpoint::CONFIG_FILE).display()
            )
        } else {
            "reading --data".to_string()
        }
    })?;
    let (poses, source) = match &args.cameras {
        Some(path) => (
            scene::load_poses_npz(path, &args.key)?,
            format!("{} `{}`", path.display(), args.key),
        ),
        None if !dataset.test_poses.is_empty() => (
            dataset.test_poses.clone(),
            format!("the test poses of {}", data_path.display()),
        ),
        None => {
            if args.frames == 0 {
                bail!("--frames must be >= 1, got 0");
            }
            (
                orbit_like(dataset.train.poses(), args.frames)?,
                "an orbit at the training cameras' mean radius and elevation".to_string(),
            )
        }
    };
    let out = args.out.clone().unwrap_or_else(|| run.dir.join("render"));
    run_dir::create(&out)?;
    let frames_dir = out.join("frames");
    artifacts::ensure_dir(&frames_dir)?;
    render_video(&run, &dataset.train, &poses, &source, &out, args)
}

/// Renders every pose and writes the frames and GIFs.
fn render_video(
    run: &Run,
    train: &scene::Split,
    poses: &[Pose],
    source: &str,
    out: &Path,
    args: &Args,
) -> Result<()> {
    let model = &run.checkpoint.model;
    let (w, h) = (train.width(), train.height());
    let bar = data::views_bar(poses.len() as u64, "frames");
    progress::log(
        &bar,
        &format!(
            "rendering {} frames of {w}x{h} from {source} (step {} of {}, {})",
            poses.len(),
            run.checkpoint.step,
            run.dir.display(),
            model.sampling_description()
        ),
    );
    let t0 = Instant::now();
    let mut rgb_frames = Vec::with_capacity(poses.len());
    let mut renders = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let rays = data::pose_rays(train, pose)?;
        let image = model
            .render_image_rays(w, h, &rays)
            .with_context(|| format!("rendering frame {i}"))?;
        let rgb = artifacts::rgb_f32_to_image(&image.rays.rgb, w as usize, h as usize)?;
        artifacts::save_png(out.join("frames").join(format!("rgb_{i:03}.png")), &rgb)?;
        rgb_frames.push(rgb);
        if args.depth {
            renders.push(image);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let delay = Duration::from_secs_f64(1.0 / args.fps);
    artifacts::write_gif(out.join("rgb.gif"), &rgb_frames, delay)?;
    let mut written = "frames/rgb_NNN.png rgb.gif".to_string();
    if args.depth {
        let range = data::depth_range(&renders);
        let mut depth_frames = Vec::with_capacity(renders.len());
        for (i, image) in renders.iter().enumerate() {
            let d = data::depth_image(image, range)?;
            artifacts::save_png(out.join("frames").join(format!("depth_{i:03}.png")), &d)?;
            depth_frames.push(d);
        }
        artifacts::write_gif(out.join("depth.gif"), &depth_frames, delay)?;
        written.push_str(" frames/depth_NNN.png depth.gif");
        match range {
            Some((lo, hi)) => println!("depth range over the video: {lo:.3} to {hi:.3}"),
            None => println!("note: no pixel of the video is opaque: the depth frames are black"),
        }
    }
    println!(
        "rendered {} frames in {:.1} s",
        poses.len(),
        t0.elapsed().as_secs_f64()
    );
    println!("wrote {}: {written}", out.display());
    Ok(())
}

/// `n` poses on an orbit around the origin (world +z up) at the mean distance and mean
/// elevation of the `cameras` (elevation clamped to +-80 degrees so the orbit is defined).
pub fn orbit_like(cameras: &[Pose], n: usize) -> Result<Vec<Pose>> {
    if cameras.is_empty() {
        bail!("no training cameras to place an orbit by");
    }
    let (mut radius, mut elevation) = (0.0f64, 0.0f64);
    for p in cameras {
        let [x, y, z] = p.origin().map(f64::from);
        let r = (x * x + y * y + z * z).sqrt();
        radius += r;
        if r > 0.0 {
            elevation += (z / r).clamp(-1.0, 1.0).asin();
        }
    }
    let m = cameras.len() as f64;
    let (radius, elevation) = (radius / m, elevation / m);
    let limit = 80f64.to_radians();
    let elevation = elevation.clamp(-limit, limit);
    Pose::orbit(
        radius as f32,
        elevation as f32,
        n,
        [0.0; 3],
        [0.0, 0.0, 1.0],
    )
    .with_context(|| format!("an orbit of radius {radius} and elevation {elevation} rad"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_like_matches_the_radius_and_elevation_of_an_orbit() {
        let cams = Pose::orbit(3.0, 0.4, 7, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        let orbit = orbit_like(&cams, 5).unwrap();
        assert_eq!(orbit.len(), 5);
        for p in &orbit {
            let [x, y, z] = p.origin();
            let r = (x * x + y * y + z * z).sqrt();
            assert!((r - 3.0).abs() < 1e-4, "radius {r}");
            assert!(((z / r).asin() - 0.4).abs() < 1e-4, "elevation");
        }
        assert!(orbit_like(&[], 3).is_err());
    }

    fn image(depth: &[f32], opacity: &[f32]) -> nerf::RenderedImage {
        nerf::RenderedImage {
            width: depth.len() as u32,
            height: 1,
            rays: nerf::RenderedRays {
                rgb: vec![0.5; 3 * depth.len()],
                // the renderer's depth is sum w_i t_i, i.e. the normalised depth times opacity
                depth: depth.iter().zip(opacity).map(|(d, a)| d * a).collect(),
                opacity: opacity.to_vec(),
            },
        }
    }

    #[test]
    fn depth_is_normalised_over_the_whole_video_not_per_frame() {
        // Frame a: depths 2 and 3; frame b: depth 4 and an empty pixel. Range over both: [2, 4].
        let a = image(&[2.0, 3.0], &[1.0, 1.0]);
        let b = image(&[4.0, 5.0], &[1.0, 0.2]);
        let range = data::depth_range([&a, &b]);
        assert_eq!(range, Some((2.0, 4.0)));
        let grey = |im: &nerf::RenderedImage| -> Vec<u8> {
            data::depth_image(im, range)
                .unwrap()
                .pixels()
                .map(|p| p.0[0])
                .collect()
        };
        // grey = 40 + 215 (d - 2) / (4 - 2): d = 2 -> 40, d = 3 -> 147.5, d = 4 -> 255; empty -> 0.
        let ga = grey(&a);
        assert_eq!(ga[0], 40);
        assert!((ga[1] as f32 - 147.5).abs() <= 1.0, "{ga:?}");
        assert_eq!(grey(&b), [255, 0]);
        // Per frame, a's far pixel would be 255 instead.
        assert_eq!(
            data::depth_image(&a, None).unwrap().get_pixel(1, 0).0[0],
            255
        );
        assert_eq!(data::depth_range([&image(&[1.0], &[0.1])]), None);
    }
}
