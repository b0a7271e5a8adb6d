//! Novel views of a trained model as a video (`nerf render`): every pose rendered with the
//! training data's intrinsics, written as PNG frames and an animated GIF, and the depth too
//! (near = dark, far = light, one range for the whole video so that brightness means the same
//! in every frame).

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use camera::Pose;
use nerf::Model;

use crate::engine::Progress;
use crate::views;

/// What [`render_video`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Video {
    /// Frames rendered.
    pub frames: usize,
    /// Seconds it took.
    pub seconds: f64,
    /// With depth: the depth range over the video (`None`: no pixel is opaque).
    pub depth_range: Option<Option<(f32, f32)>>,
    /// The files, in words (`frames/rgb_NNN.png rgb.gif ...`).
    pub written: String,
}

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoOptions {
    /// The depth video too.
    pub depth: bool,
    /// Each frame as a PNG in `frames/` too (false: the GIFs only).
    pub pngs: bool,
    /// Frames a second of the GIFs.
    pub fps: f64,
}

/// The file beside the frames that says how to read `depth16_NNN.png` ([`DepthScale`]).
pub const DEPTH_SCALE_FILE: &str = "depth_scale.json";

/// How the raw depth frames of a video are stored: `depth_NNN.npy` and `opacity_NNN.npy` are
/// float32 `[height, width]` (world units; the depth is the expected depth given termination,
/// `D / A`, 0 where the opacity is 0), and `depth16_NNN.png` holds
/// `v = 1 + round(65534 (d - near) / (far - near))`, or 0 where the opacity is below
/// `opacity_threshold`, with one `near`/`far` over the whole video.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthScale {
    /// The depth of 16-bit value 1: the nearest opaque pixel of the video (None: none is).
    pub near: Option<f32>,
    /// The depth of 16-bit value 65535: the farthest opaque pixel of the video.
    pub far: Option<f32>,
    /// Pixels of lower opacity are 0 in the 16-bit PNGs (and black in the depth pictures).
    pub opacity_threshold: f32,
    /// The formula, in words.
    pub decode: String,
}

impl DepthScale {
    /// The scale of a video whose opaque pixels span `range`.
    pub fn new(range: Option<(f32, f32)>) -> Self {
        DepthScale {
            near: range.map(|r| r.0),
            far: range.map(|r| r.1),
            opacity_threshold: views::OPACITY_THRESHOLD,
            decode: "depth16_NNN.png: 0 = opacity below opacity_threshold, else depth = near + \
                     (far - near) * (v - 1) / 65534; depth_NNN.npy and opacity_NNN.npy: float32 \
                     [height, width], depth in world units (0 where opacity is 0)"
                .into(),
        }
    }
}

/// Frame `i`'s depth and opacity as float32 `.npy` and the depth as a 16-bit PNG over `range`.
fn write_raw_depth(
    dir: &Path,
    i: usize,
    image: &nerf::RenderedImage,
    range: Option<(f32, f32)>,
) -> Result<()> {
    let (w, h) = (image.width as usize, image.height as usize);
    let depth = image.rays.normalized_depth();
    formats::write_npy_f32(dir.join(format!("depth_{i:03}.npy")), &[h, w], &depth)?;
    let opacity = &image.rays.opacity;
    formats::write_npy_f32(dir.join(format!("opacity_{i:03}.npy")), &[h, w], opacity)?;
    let v = views::depth16(image, range);
    formats::save_grey16_png(dir.join(format!("depth16_{i:03}.png")), v, w, h)?;
    Ok(())
}

/// Renders `model` at every pose in `poses` with the camera of `split` (intrinsics and lens
/// distortion), writing `out/rgb.gif` and `out/frames/rgb_NNN.png`, and with depth also
/// `out/depth.gif`, `out/frames/depth_NNN.png` (a picture), the raw `depth_NNN.npy`,
/// `opacity_NNN.npy` and `depth16_NNN.png`, and `out/depth_scale.json` ([`DepthScale`]; the
/// raw files only with `pngs`); `progress` hears each frame. `out` exists.
pub fn render_video(
    model: &Model,
    split: &scene::Split,
    poses: &[Pose],
    out: &Path,
    options: VideoOptions,
    progress: &dyn Progress,
) -> Result<Video> {
    let VideoOptions { depth, pngs, fps } = options;
    let (w, h) = (split.width(), split.height());
    let frames_dir = out.join("frames");
    if pngs {
        formats::ensure_dir(&frames_dir)?;
    }
    let t0 = Instant::now();
    let mut rgb_frames = Vec::with_capacity(poses.len());
    let mut renders = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let rays = split.pose_rays(pose)?;
        let image = model
            .render_image_rays(w, h, &rays)
            .with_context(|| format!("rendering frame {i}"))?;
        let rgb = formats::rgb_f32_to_image(&image.rays.rgb, w as usize, h as usize)?;
        if pngs {
            formats::save_png(frames_dir.join(format!("rgb_{i:03}.png")), &rgb)?;
        }
        rgb_frames.push(rgb);
        if depth {
            renders.push(image);
        }
        progress.stepped(i as u64 + 1, None);
    }
    let delay = Duration::from_secs_f64(1.0 / fps);
    pictures::write_gif(out.join("rgb.gif"), &rgb_frames, delay)?;
    let mut written = if pngs {
        "frames/rgb_NNN.png rgb.gif"
    } else {
        "rgb.gif"
    }
    .to_string();
    let mut depth_range = None;
    if depth {
        let range = views::depth_range(&renders);
        let mut depth_frames = Vec::with_capacity(renders.len());
        for (i, image) in renders.iter().enumerate() {
            let d = views::depth_image(image, range)?;
            if pngs {
                formats::save_png(frames_dir.join(format!("depth_{i:03}.png")), &d)?;
                write_raw_depth(&frames_dir, i, image, range)?;
            }
            depth_frames.push(d);
        }
        pictures::write_gif(out.join("depth.gif"), &depth_frames, delay)?;
        if pngs {
            formats::write_json_atomic(out.join(DEPTH_SCALE_FILE), &DepthScale::new(range))?;
        }
        written.push_str(if pngs {
            " frames/depth_NNN.png frames/depth_NNN.npy frames/opacity_NNN.npy \
             frames/depth16_NNN.png depth_scale.json depth.gif"
        } else {
            " depth.gif"
        });
        depth_range = Some(range);
    }
    Ok(Video {
        frames: poses.len(),
        seconds: t0.elapsed().as_secs_f64(),
        depth_range,
        written,
    })
}
