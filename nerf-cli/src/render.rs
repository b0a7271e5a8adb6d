//! `nerf render CHECKPOINT_DIR`: render novel views of a trained run as PNG frames and an
//! animated GIF, and with `--depth` its depth: a GIF and pictures (near = dark, far = light,
//! one range for the video), and each frame's raw depth and opacity (`session::video`).
//!
//! The cameras are the poses of `--cameras FILE.npz` (array `--key`, default `c2ws_test`), or
//! else the training data's test orbit, or else an orbit at the radius and elevation of the
//! mean training camera. The intrinsics are those of the training data, which is read again
//! from the path in the run's `config.json` (or `--data`). Everything is read and checked
//! before the output directory is created.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use camera::Pose;

use session::data::Run;
use session::video::VideoOptions;

use crate::data;
use crate::progress;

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
    /// Also write depth: depth.gif; per frame a picture, raw .npy depth and opacity, a 16-bit PNG.
    #[arg(long)]
    pub depth: bool,
    /// Write the GIFs only (rgb.gif, and depth.gif with --depth), none of the frames' files.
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
    let run = session::data::load_run(&args.checkpoint_dir)?;
    let dataset = data::load_for_run(&run, args.data.as_deref())?;
    let (poses, source) = match &args.cameras {
        Some(path) => (
            scene::load_poses_npz(path, &args.key)?,
            format!("{} `{}`", path.display(), args.key),
        ),
        None if !dataset.test_poses.is_empty() => (
            dataset.test_poses.clone(),
            format!(
                "the test poses of {}",
                args.data.as_ref().unwrap_or(&run.data.path).display()
            ),
        ),
        None => {
            if args.frames == 0 {
                bail!("--frames must be >= 1, got 0");
            }
            (
                Pose::orbit_like(dataset.train.poses(), args.frames)?,
                "an orbit at the training cameras' mean radius and elevation".to_string(),
            )
        }
    };
    let out = args.out.clone().unwrap_or_else(|| run.dir.join("render"));
    session::run_dir::create(&out)?;
    render_video(&run, &dataset.train, &poses, &source, &out, args)
}

/// Renders every pose and writes the frames and GIFs ([`session::video`]).
fn render_video(
    run: &Run,
    train: &scene::Split,
    poses: &[Pose],
    source: &str,
    out: &Path,
    args: &Args,
) -> Result<()> {
    let model = &run.checkpoint.model;
    let bar = progress::StepBar(data::views_bar(poses.len() as u64, "frames"));
    progress::log(
        &bar.0,
        &format!(
            "rendering {} frames of {}x{} from {source} (step {} of {}, {})",
            poses.len(),
            train.width(),
            train.height(),
            run.checkpoint.step,
            run.dir.display(),
            model.sampling_description()
        ),
    );
    let options = VideoOptions {
        depth: args.depth,
        pngs: !args.gif,
        fps: args.fps,
    };
    let video = session::video::render_video(model, train, poses, out, options, &bar);
    bar.0.finish_and_clear();
    let video = video?;
    match video.depth_range {
        Some(Some((lo, hi))) => println!("depth range over the video: {lo:.3} to {hi:.3}"),
        Some(None) => println!("note: no pixel of the video is opaque: the depth frames are black"),
        None => {}
    }
    println!("rendered {} frames in {:.1} s", video.frames, video.seconds);
    println!("wrote {}: {}", out.display(), video.written);
    Ok(())
}
