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

impl Video {
    /// What `nerf render` prints about the video written to `out`.
    pub fn report(&self, out: &Path) -> Vec<String> {
        let mut lines = Vec::new();
        match self.depth_range {
            Some(Some((lo, hi))) => {
                lines.push(format!("depth range over the video: {lo:.3} to {hi:.3}"))
            }
            Some(None) => lines
                .push("note: no pixel of the video is opaque: the depth frames are black".into()),
            None => {}
        }
        lines.push(format!(
            "rendered {} frames in {:.1} s",
            self.frames, self.seconds
        ));
        lines.push(format!("wrote {}: {}", out.display(), self.written));
        lines
    }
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
    /// The depth range the depth pictures and 16-bit PNGs span (`None`: the opaque pixels' range
    /// over the frames rendered; a slice of a longer path needs a fixed one, e.g. the scene's
    /// near and far, so that slices rendered apart agree).
    pub depth_scale: Option<(f32, f32)>,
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

/// The frames `A..B` of a path of `frames` (0-based, `B` excluded; `A..` runs to the end and
/// `..B` from the start), as `--range` spells them. Errors (in the flag's words): not of that
/// form, an empty slice, a slice past the path's end.
///
/// ```
/// use session::video::frame_range;
/// assert_eq!(frame_range("10..20", 40).unwrap(), 10..20);
/// assert_eq!(frame_range("30..", 40).unwrap(), 30..40);
/// assert_eq!(frame_range("..5", 40).unwrap(), 0..5);
/// assert!(frame_range("20..10", 40).is_err() && frame_range("0..41", 40).is_err());
/// ```
pub fn frame_range(text: &str, frames: usize) -> Result<std::ops::Range<usize>> {
    let parse = |s: &str, default: usize| -> Option<usize> {
        if s.is_empty() {
            Some(default)
        } else {
            s.parse().ok()
        }
    };
    let (a, b) = text
        .split_once("..")
        .and_then(|(a, b)| Some((parse(a, 0)?, parse(b, frames)?)))
        .with_context(|| {
            format!("--range {text}: expected A..B, A.. or ..B with frame numbers (0-based, B excluded)")
        })?;
    anyhow::ensure!(a < b, "--range {text} is empty");
    anyhow::ensure!(
        b <= frames,
        "--range {text} runs past the path's end: it has {frames} frames (0..{frames})"
    );
    Ok(a..b)
}

/// Where the poses of a video come from (`nerf render`'s choice of flags).
#[derive(Debug, Clone, Copy)]
pub enum PathSource<'a> {
    /// A nerfstudio `camera_path.json` ([`scene::load_camera_path`]): poses and intrinsics.
    CameraPath(&'a Path),
    /// Array `key` of an npz of camera-to-world matrices ([`scene::load_poses_npz`]).
    Npz(&'a Path, &'a str),
    /// The dataset's test poses, or else a path of this many frames through its training
    /// cameras ([`PathKind::Cameras`]).
    Default(usize),
    /// A path of this many frames of the kind named (`--path`), test poses or not.
    Kind(PathKind, usize),
}

/// The kinds of generated camera paths (`nerf render --path`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathKind {
    /// A smooth path through the training cameras in order ([`camera::smooth_path`] through at
    /// most [`PATH_KEYS`] of them, evenly picked): what suits a real capture, which has no test
    /// orbit and whose far side no camera saw.
    Cameras,
    /// An orbit about the origin at the training cameras' mean radius and elevation
    /// ([`Pose::orbit_like`]): what suits an object seen from all around.
    Orbit,
}

impl std::str::FromStr for PathKind {
    type Err = String;

    /// `cameras` or `orbit`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cameras" => Ok(PathKind::Cameras),
            "orbit" => Ok(PathKind::Orbit),
            _ => Err(format!("unknown path {s:?}: expected cameras or orbit")),
        }
    }
}

/// The most training cameras a [`PathKind::Cameras`] path passes through: a hand-held capture's
/// every camera would make the path shake; a dozen keys keep its course and smooth the rest.
pub const PATH_KEYS: usize = 12;

impl PathKind {
    /// `frames` poses of this kind for the training cameras `train` (in their order), and the
    /// path in words.
    pub fn poses(self, train: &[Pose], frames: usize) -> Result<(Vec<Pose>, String)> {
        anyhow::ensure!(frames > 0, "--frames must be >= 1, got 0");
        Ok(match self {
            PathKind::Orbit => (
                Pose::orbit_like(train, frames)?,
                "an orbit at the training cameras' mean radius and elevation".into(),
            ),
            PathKind::Cameras => {
                let n = train.len();
                let keys: Vec<Pose> = if n <= PATH_KEYS {
                    train.to_vec()
                } else {
                    (0..PATH_KEYS)
                        .map(|k| train[k * (n - 1) / (PATH_KEYS - 1)])
                        .collect()
                };
                let words = format!(
                    "a smooth path through {} of the {n} training cameras, in order",
                    keys.len()
                );
                (camera::smooth_path(&keys, frames)?, words)
            }
        })
    }
}

/// The poses of a video, with a camera path's own intrinsics and fps, and where they came
/// from in words.
#[derive(Debug, Clone)]
pub struct FramePath {
    /// Every frame's pose.
    pub poses: Vec<Pose>,
    /// Every frame's intrinsics (a camera path), else `None`: the training split's.
    pub intrinsics: Option<Vec<camera::Intrinsics>>,
    /// Frames a second the path asks for.
    pub fps: Option<f64>,
    /// Where the poses came from (`the test poses of DATA`, ...).
    pub source: String,
}

impl FramePath {
    /// Reads the poses of `source` for `dataset` (read from `data`).
    pub fn load(source: PathSource<'_>, dataset: &scene::Dataset, data: &Path) -> Result<Self> {
        let (poses, intrinsics, fps, source) = match source {
            PathSource::CameraPath(f) => {
                let p = scene::load_camera_path(f)?;
                let source = format!("{} ({}x{})", f.display(), p.width, p.height);
                (p.poses, Some(p.intrinsics), p.fps, source)
            }
            PathSource::Npz(f, key) => {
                let source = format!("{} `{key}`", f.display());
                (scene::load_poses_npz(f, key)?, None, None, source)
            }
            PathSource::Default(_) if !dataset.test_poses.is_empty() => {
                let source = format!("the test poses of {}", data.display());
                (dataset.test_poses.clone(), None, None, source)
            }
            PathSource::Default(frames) | PathSource::Kind(_, frames) => {
                let kind = match source {
                    PathSource::Kind(kind, _) => kind,
                    _ => PathKind::Cameras,
                };
                let (poses, words) = kind.poses(dataset.train.poses(), frames)?;
                (poses, None, None, words)
            }
        };
        Ok(FramePath {
            poses,
            intrinsics,
            fps,
            source,
        })
    }

    /// The cameras of frames `range`: the path's own, else those of `train`.
    pub fn cameras<'a>(
        &'a self,
        train: &'a scene::Split,
        range: std::ops::Range<usize>,
    ) -> Cameras<'a> {
        match &self.intrinsics {
            Some(k) => Cameras::PerFrame(&k[range]),
            None => Cameras::Split(train),
        }
    }
}

/// The cameras of a video's frames.
#[derive(Debug, Clone, Copy)]
pub enum Cameras<'a> {
    /// Every pose seen through the camera of a split (its intrinsics and lens distortion).
    Split(&'a scene::Split),
    /// Pose `i` seen through intrinsics `i` (all of one image size): a camera path.
    PerFrame(&'a [camera::Intrinsics]),
}

impl Cameras<'_> {
    /// The image size of every frame, checked against `frames` poses.
    fn size(&self, frames: usize) -> Result<(u32, u32)> {
        match self {
            Cameras::Split(s) => Ok((s.width(), s.height())),
            Cameras::PerFrame(k) => {
                anyhow::ensure!(
                    k.len() == frames,
                    "{} intrinsics for {frames} poses",
                    k.len()
                );
                let first = k.first().context("a video needs a frame")?;
                let size = (first.width(), first.height());
                anyhow::ensure!(
                    k.iter().all(|k| (k.width(), k.height()) == size),
                    "the frames of a video must all be {}x{}",
                    size.0,
                    size.1
                );
                Ok(size)
            }
        }
    }

    /// The rays of frame `i` at `pose`.
    fn rays(&self, i: usize, pose: &Pose) -> Result<camera::Rays> {
        Ok(match self {
            Cameras::Split(s) => s.pose_rays(pose)?,
            Cameras::PerFrame(k) => camera::image_rays(&k[i], pose),
        })
    }
}

/// Renders `model` at every pose in `poses` through `cameras`, writing `out/rgb.gif` and
/// `out/frames/rgb_NNN.png`, and with depth also `out/depth.gif`, `out/frames/depth_NNN.png`
/// (a picture), the raw `depth_NNN.npy`, `opacity_NNN.npy` and `depth16_NNN.png`, and
/// `out/depth_scale.json` ([`DepthScale`]; the raw files only with `pngs`); `progress` hears
/// each frame. The frames are numbered from `first` (the index of `poses[0]` in a longer
/// path, so that the frames of slices rendered apart join by name). `out` exists.
pub fn render_video(
    model: &Model,
    cameras: Cameras<'_>,
    poses: &[Pose],
    first: usize,
    out: &Path,
    options: VideoOptions,
    progress: &dyn Progress,
) -> Result<Video> {
    let VideoOptions {
        depth,
        pngs,
        fps,
        depth_scale,
    } = options;
    let (w, h) = cameras.size(poses.len())?;
    let frames_dir = out.join("frames");
    if pngs {
        formats::ensure_dir(&frames_dir)?;
    }
    let t0 = Instant::now();
    let mut rgb_frames = Vec::with_capacity(poses.len());
    let mut renders = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let rays = cameras.rays(i, pose)?;
        let n = first + i;
        let image = model
            .render_image_rays(w, h, &rays)
            .with_context(|| format!("rendering frame {n}"))?;
        let rgb = formats::rgb_f32_to_image(&image.rays.rgb, w as usize, h as usize)?;
        if pngs {
            formats::save_png(frames_dir.join(format!("rgb_{n:03}.png")), &rgb)?;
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
        let range = depth_scale.or_else(|| views::depth_range(&renders));
        let mut depth_frames = Vec::with_capacity(renders.len());
        for (i, image) in renders.iter().enumerate() {
            let d = views::depth_image(image, range)?;
            if pngs {
                let n = first + i;
                formats::save_png(frames_dir.join(format!("depth_{n:03}.png")), &d)?;
                write_raw_depth(&frames_dir, n, image, range)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_path_runs_from_the_first_training_camera_to_the_last() {
        let train: Vec<Pose> = (0..30)
            .map(|i| {
                let a = i as f32 * 0.1;
                Pose::look_at(
                    [3.0 * a.cos(), 3.0 * a.sin(), 1.0],
                    [0.0; 3],
                    [0.0, 0.0, 1.0],
                )
                .unwrap()
            })
            .collect();
        let (poses, words) = PathKind::Cameras.poses(&train, 45).unwrap();
        assert_eq!(poses.len(), 45);
        assert!(words.contains("12 of the 30"), "{words}");
        for (got, want) in [(poses[0], train[0]), (poses[44], train[29])] {
            for a in 0..3 {
                assert!((got.origin()[a] - want.origin()[a]).abs() < 1e-5);
            }
        }
        // Near the training cameras' circle all the way: keys 2 or 3 cameras apart, so a
        // straight chord would cut 0.022 or 0.034 inside it.
        for p in &poses {
            let [x, y, _] = p.origin();
            let r = (x * x + y * y).sqrt();
            assert!((r - 3.0).abs() < 0.02, "radius {r}");
        }
        let (orbit, words) = PathKind::Orbit.poses(&train, 8).unwrap();
        assert!(orbit.len() == 8 && words.contains("orbit"));
        assert!(PathKind::Cameras.poses(&train, 0).is_err());
        assert_eq!("orbit".parse::<PathKind>(), Ok(PathKind::Orbit));
        assert!("spiral".parse::<PathKind>().is_err());
    }
}
