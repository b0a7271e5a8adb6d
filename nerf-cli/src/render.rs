//! `nerf render CHECKPOINT_DIR`: render novel views of a trained run as PNG frames and an
//! animated GIF, and with `--depth` its depth: a GIF and pictures (near = dark, far = light,
//! one range for the video), and each frame's raw depth and opacity (`session::video`).
//!
//! The cameras are those of `--camera-path camera_path.json` (nerfstudio's viewer export: each
//! frame's pose and field of view, one image size), or the poses of `--cameras FILE.npz` (array
//! `--key`, default `c2ws_test`), or else the training data's test orbit, or else (`--path`) a
//! smooth path through the training cameras or an orbit like them; `--range A..B` renders a slice of
//! them (frames named by their index in the whole path, the depth scaled from near to far, so
//! that slices rendered apart join). Except with a camera path, the intrinsics are those of the
//! training data, which is read again from the path in the run's `config.json` (or `--data`).
//! Everything is read and checked before the output directory is created.

use std::path::PathBuf;

use anyhow::{bail, Result};

use session::video::{FramePath, PathSource, VideoOptions};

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
    /// A generated path instead of the test poses: `cameras` (smooth, through the training
    /// cameras in order; the default where the data has no test poses) or `orbit`.
    #[arg(long, value_name = "KIND", conflicts_with_all = ["cameras", "camera_path"])]
    pub path: Option<session::video::PathKind>,
    /// Poses of the generated path (--path, or where the data has no test poses).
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
    let source = match (&args.camera_path, &args.cameras) {
        (Some(f), _) => PathSource::CameraPath(f),
        (None, Some(f)) => PathSource::Npz(f, &args.key),
        (None, None) => match args.path {
            Some(kind) => PathSource::Kind(kind, args.frames),
            None => PathSource::Default(args.frames),
        },
    };
    let data_path = args.data.as_ref().unwrap_or(&run.data.path);
    let path = FramePath::load(source, &dataset, data_path)?;
    let range = match &args.range {
        Some(r) => session::video::frame_range(r, path.poses.len())?,
        None => 0..path.poses.len(),
    };
    let fps = args.fps.or(path.fps).unwrap_or(20.0).min(100.0);
    let options = VideoOptions {
        depth: args.depth,
        pngs: !args.gif,
        fps,
        depth_scale: args.range.as_ref().map(|_| (dataset.near, dataset.far)),
    };
    let out = args.out.clone().unwrap_or_else(|| run.dir.join("render"));
    session::run_dir::create(&out)?;
    let model = &run.checkpoint.model;
    let (n, total) = (range.len(), path.poses.len());
    let bar = progress::StepBar(data::views_bar(n as u64, "frames"));
    let slice = if n == total {
        String::new()
    } else {
        format!(" {}..{} of {total}", range.start, range.end)
    };
    progress::log(
        &bar.0,
        &format!(
            "rendering frames{slice} ({n}) from {} (step {} of {}, {})",
            path.source,
            run.checkpoint.step,
            run.dir.display(),
            model.sampling_description()
        ),
    );
    let cameras = path.cameras(&dataset.train, range.clone());
    let poses = &path.poses[range.clone()];
    let video =
        session::video::render_video(model, cameras, poses, range.start, &out, options, &bar);
    bar.0.finish_and_clear();
    for line in video?.report(&out) {
        println!("{line}");
    }
    Ok(())
}
