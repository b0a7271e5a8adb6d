//! `nerf render CHECKPOINT_DIR`: render novel views of a trained run as PNG frames and an
//! animated GIF, and with `--depth` its depth: a GIF and pictures (near = dark, far = light,
//! one range for the video), and each frame's raw depth and opacity (`session::video`).
//!
//! The cameras are those of `--camera-path camera_path.json` (nerfstudio's viewer export: each
//! frame's pose and field of view, one image size), or the poses of `--cameras FILE.npz` (array
//! `--key`, default `c2ws_test`), or else the training data's test orbit, or else an orbit at
//! the radius and elevation of the mean training camera; `--range A..B` renders a slice of
//! them (frames named by their index in the whole path, the depth scaled from near to far, so
//! that slices rendered apart join). Except with a camera path, the intrinsics are those of the
//! training data, which is read again from the path in the run's `config.json` (or `--data`).
//! Everything is read and checked before the output directory is created.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use camera::Pose;

use session::data::Run;
use session::video::{Cameras, VideoOptions};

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
    #[arg(long, value_name = "FILE.npz", conflicts_with = "camera_path")]
    pub cameras: Option<PathBuf>,
    /// A camera path to render: nerfstudio's camera_path.json (poses, field of view and image
    /// size of every frame; its fps unless --fps is given).
    #[arg(long, value_name = "FILE.json")]
    pub camera_path: Option<PathBuf>,
    /// Render only frames A..B of the path (0-based, B excluded; A.. or ..B), named by their
    /// index in the whole path, with the depth scaled from the scene's near to far.
    #[arg(long, value_name = "A..B")]
    pub range: Option<String>,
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
    /// Frames per second of the GIFs [default: the camera path's, else 20].
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,
}

/// Runs `nerf render`.
pub fn run(args: &Args) -> Result<()> {
    if let Some(fps) = args
        .fps
        .filter(|f| !(f.is_finite() && *f > 0.0 && *f <= 100.0))
    {
        bail!("--fps must be in (0, 100], got {fps}");
    }
    let run = session::data::load_run(&args.checkpoint_dir)?;
    let dataset = data::load_for_run(&run, args.data.as_deref())?;
    let path = match &args.camera_path {
        Some(f) => Some((f, scene::load_camera_path(f)?)),
        None => None,
    };
    let (poses, source) = match (&path, &args.cameras) {
        (Some((f, p)), _) => (
            p.poses.clone(),
            format!("{} ({}x{})", f.display(), p.width, p.height),
        ),
        (None, Some(file)) => (
            scene::load_poses_npz(file, &args.key)?,
            format!("{} `{}`", file.display(), args.key),
        ),
        (None, None) if !dataset.test_poses.is_empty() => (
            dataset.test_poses.clone(),
            format!(
                "the test poses of {}",
                args.data.as_ref().unwrap_or(&run.data.path).display()
            ),
        ),
        (None, None) => {
            if args.frames == 0 {
                bail!("--frames must be >= 1, got 0");
            }
            (
                Pose::orbit_like(dataset.train.poses(), args.frames)?,
                "an orbit at the training cameras' mean radius and elevation".to_string(),
            )
        }
    };
    let range = match &args.range {
        Some(r) => session::video::frame_range(r, poses.len())?,
        None => 0..poses.len(),
    };
    let cameras = match &path {
        Some((_, p)) => Cameras::PerFrame(&p.intrinsics[range.clone()]),
        None => Cameras::Split(&dataset.train),
    };
    let options = VideoOptions {
        depth: args.depth,
        pngs: !args.gif,
        fps: args
            .fps
            .or(path.as_ref().and_then(|(_, p)| p.fps))
            .unwrap_or(20.0)
            .min(100.0),
        depth_scale: args.range.as_ref().map(|_| (dataset.near, dataset.far)),
    };
    let out = args.out.clone().unwrap_or_else(|| run.dir.join("render"));
    session::run_dir::create(&out)?;
    let shots = Shots {
        cameras,
        poses: &poses[range.clone()],
        first: range.start,
        total: poses.len(),
    };
    render_video(&run, shots, &source, &out, options)
}

/// The frames to render: `poses` through `cameras`, the first being frame `first` of `total`.
struct Shots<'a> {
    cameras: Cameras<'a>,
    poses: &'a [Pose],
    first: usize,
    total: usize,
}

/// Renders every pose and writes the frames and GIFs ([`session::video`]).
fn render_video(
    run: &Run,
    shots: Shots<'_>,
    source: &str,
    out: &Path,
    options: VideoOptions,
) -> Result<()> {
    let model = &run.checkpoint.model;
    let n = shots.poses.len();
    let bar = progress::StepBar(data::views_bar(n as u64, "frames"));
    let slice = if n == shots.total {
        String::new()
    } else {
        format!(" {}..{} of {}", shots.first, shots.first + n, shots.total)
    };
    progress::log(
        &bar.0,
        &format!(
            "rendering frames{slice} ({n}) from {source} (step {} of {}, {})",
            run.checkpoint.step,
            run.dir.display(),
            model.sampling_description()
        ),
    );
    let video = session::video::render_video(
        model,
        shots.cameras,
        shots.poses,
        shots.first,
        out,
        options,
        &bar,
    );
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
