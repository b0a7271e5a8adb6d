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

/// Renders `model` at every pose in `poses` with the camera of `split` (intrinsics and lens
/// distortion), writing `out/rgb.gif` and `out/frames/rgb_NNN.png`, and with depth also
/// `out/depth.gif` and `out/frames/depth_NNN.png`; `progress` hears each frame. `out` exists.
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
            }
            depth_frames.push(d);
        }
        pictures::write_gif(out.join("depth.gif"), &depth_frames, delay)?;
        written.push_str(if pngs {
            " frames/depth_NNN.png depth.gif"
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
