//! The Blender layout of the NeRF synthetic scenes (`nerf_synthetic/lego/`).

use std::path::{Path, PathBuf};

use camera::{Intrinsics, Pose};
use rayon::prelude::*;
use serde::Deserialize;

use crate::background::Background;
use crate::dataset::{Dataset, Split};
use crate::decode::{conversion_notes, decode_image};
use crate::error::{Error, Result};
use crate::image_ops::{rgb_and_transparency, split_transparency_of};

/// Ray bounds of the Blender synthetic scenes.
pub const BLENDER_NEAR: f32 = 2.0;
/// Ray bounds of the Blender synthetic scenes.
pub const BLENDER_FAR: f32 = 6.0;

/// How to load a Blender folder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlenderOptions {
    /// The scene's background: RGBA images are composited on [`Background::rgb`] (and each
    /// pixel's alpha is kept, [`Split::transparency`]).
    pub background: Background,
    /// Integer downscale factor (1 = full size); sizes must be divisible by it. Pixels are
    /// area-averaged over `factor x factor` blocks, the focal length is divided by it.
    pub downscale: u32,
    /// Load at most this many frames per split (the first ones), e.g. for quick tests.
    pub max_frames: Option<usize>,
}

impl Default for BlenderOptions {
    /// Black background, full size, every frame.
    fn default() -> Self {
        Self {
            background: Background::Black,
            downscale: 1,
            max_frames: None,
        }
    }
}

#[derive(Deserialize)]
struct Transforms {
    camera_angle_x: f64,
    frames: Vec<Frame>,
}

#[derive(Deserialize)]
struct Frame {
    file_path: String,
    transform_matrix: [[f64; 4]; 4],
}

/// Loads `dir/transforms_{train,val,test}.json`: train is required, val is loaded when present,
/// test contributes poses only. Poses are converted from OpenGL to OpenCV with
/// [`Pose::opengl_to_opencv`]; `focal = 0.5 W / tan(0.5 camera_angle_x)` at the loaded size.
/// Bounds are [`BLENDER_NEAR`], [`BLENDER_FAR`].
pub fn load_blender(dir: impl AsRef<Path>, options: &BlenderOptions) -> Result<Dataset> {
    let dir = dir.as_ref();
    let mut notes = Vec::new();
    let train = load_split_noting(dir, "train", options, &mut notes)?;
    let val_json = dir.join("transforms_val.json");
    let val = if val_json.exists() {
        Some(load_split_noting(dir, "val", options, &mut notes)?)
    } else {
        None
    };
    let test_poses = blender_test_poses(dir, options.max_frames)?;
    Ok(Dataset {
        train,
        val,
        test_poses,
        near: BLENDER_NEAR,
        far: BLENDER_FAR,
        background: options.background,
        aabb: None,
        aabb_scale: None,
        notes,
    })
}

/// Loads one split, `dir/transforms_{split}.json` and its images, as described on
/// [`load_blender`].
///
/// Errors: [`Error::Io`] / [`Error::Json`] (unreadable file, missing field), [`Error::EmptySplit`],
/// [`Error::MissingImage`], [`Error::Image`], [`Error::ImageSize`] (sizes differ or are not
/// divisible by the factor), [`Error::Pose`], [`Error::Intrinsics`], [`Error::InvalidDownscale`].
pub fn load_blender_split(
    dir: impl AsRef<Path>,
    split: &str,
    options: &BlenderOptions,
) -> Result<Split> {
    load_split_noting(dir.as_ref(), split, options, &mut Vec::new())
}

/// [`load_blender_split`], adding to `notes` what was converted ([`Dataset::notes`]).
fn load_split_noting(
    dir: &Path,
    split: &str,
    options: &BlenderOptions,
    notes: &mut Vec<String>,
) -> Result<Split> {
    let factor = options.downscale;
    if factor == 0 {
        return Err(Error::InvalidDownscale(factor));
    }
    let json = dir.join(format!("transforms_{split}.json"));
    let t = read_transforms(&json)?;
    let frames = &t.frames[..options.max_frames.unwrap_or(usize::MAX).min(t.frames.len())];
    if frames.is_empty() {
        return Err(Error::EmptySplit {
            path: json,
            split: split.to_owned(),
        });
    }
    let poses = frame_poses(&json, split, frames, None)?;
    let paths = frames
        .iter()
        .enumerate()
        .map(|(i, f)| resolve_image(dir, &json, i, &f.file_path))
        .collect::<Result<Vec<_>>>()?;
    let images = paths
        .par_iter()
        .map(|p| load_image(p, options.background, factor))
        .collect::<Vec<Result<_>>>()
        .into_iter()
        // The first bad frame in file order is the error, whichever thread met it first.
        .collect::<Result<Vec<_>>>()?;
    let (w, h) = (images[0].1, images[0].2);
    let mut pixels = Vec::with_capacity(images.len() * w as usize * h as usize * 3);
    let conversions: Vec<_> = paths
        .iter()
        .cloned()
        .zip(images.iter().map(|i| i.3.clone()))
        .collect();
    notes.extend(conversion_notes(&json, &conversions));
    let mut transparency = Vec::with_capacity(images.len());
    for (p, (img, iw, ih, _, t)) in paths.iter().zip(images) {
        if (iw, ih) != (w, h) {
            return Err(Error::ImageSize {
                path: p.clone(),
                width: iw * factor,
                height: ih * factor,
                reason: format!(
                    "but the split's first image is {}x{}",
                    w * factor,
                    h * factor
                ),
            });
        }
        pixels.extend_from_slice(&img);
        transparency.push(t);
    }
    let k = Intrinsics::from_fov_x(t.camera_angle_x as f32, w, h)
        .map_err(|source| Error::Intrinsics { path: json, source })?;
    let split = Split::new(k, poses, pixels)?;
    match split_transparency_of(transparency, (w * h) as usize) {
        Some(t) => split.with_transparency(t),
        None => Ok(split),
    }
}

/// The poses of `dir/transforms_test.json` (OpenCV), empty when the file does not exist.
pub(crate) fn blender_test_poses(dir: &Path, max_frames: Option<usize>) -> Result<Vec<Pose>> {
    let test_json = dir.join("transforms_test.json");
    if !test_json.exists() {
        return Ok(Vec::new());
    }
    let t = read_transforms(&test_json)?;
    frame_poses(&test_json, "test", &t.frames, max_frames)
}

fn read_transforms(json: &Path) -> Result<Transforms> {
    let text = std::fs::read_to_string(json).map_err(|source| Error::Io {
        path: json.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| Error::Json {
        path: json.to_path_buf(),
        source,
    })
}

fn frame_poses(
    json: &Path,
    split: &str,
    frames: &[Frame],
    max: Option<usize>,
) -> Result<Vec<Pose>> {
    frames
        .iter()
        .take(max.unwrap_or(usize::MAX))
        .enumerate()
        .map(|(index, f)| {
            Pose::from_matrix_f64(f.transform_matrix)
                .map(|p| p.opengl_to_opencv())
                .map_err(|source| Error::Pose {
                    path: json.to_path_buf(),
                    what: split.to_owned(),
                    index,
                    source,
                })
        })
        .collect()
}

/// `dir / file_path`, with `.png` appended when the path has no extension.
fn resolve_image(dir: &Path, json: &Path, frame: usize, file_path: &str) -> Result<PathBuf> {
    let rel = Path::new(file_path);
    let candidates = if rel.extension().is_some() {
        vec![dir.join(rel)]
    } else {
        vec![dir.join(format!("{file_path}.png")), dir.join(rel)]
    };
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| Error::MissingImage {
            json: json.to_path_buf(),
            frame,
            image: candidates[0].clone(),
        })
}

/// Decodes, composites and downscales one image: `([h / f, w / f, 3], w / f, h / f)`, what
/// the conversion did if it was not 8-bit RGB, and the transparency of each pixel if the file
/// has alpha.
type Loaded = (Vec<f32>, u32, u32, Option<String>, Option<Vec<f32>>);
fn load_image(path: &Path, bg: Background, factor: u32) -> Result<Loaded> {
    let decoded = decode_image(path)?;
    let conversion = decoded.conversion(bg);
    let has_alpha = decoded.format.has_alpha();
    let img = decoded.rgba;
    let (w, h) = img.dimensions();
    if w % factor != 0 || h % factor != 0 {
        return Err(Error::ImageSize {
            path: path.to_path_buf(),
            width: w,
            height: h,
            reason: format!("not divisible by the downscale factor {factor}"),
        });
    }
    let (rgb, transparency) = rgb_and_transparency(&img, has_alpha, bg, factor);
    Ok((rgb, w / factor, h / factor, conversion, transparency))
}
