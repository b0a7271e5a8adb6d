//! One entry point for every layout: [`load`] detects what a path holds.

use std::path::Path;

use crate::blender::{blender_test_poses, load_blender, BlenderOptions, BLENDER_FAR, BLENDER_NEAR};
use crate::dataset::{Background, Dataset};
use crate::error::{Error, Result};
use crate::ngp::{load_frames, load_ngp, DEFAULT_HOLDOUT_EVERY};
use crate::npz::load_npz;

/// How [`load`] reads a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadOptions {
    /// What RGBA images are composited on (the course npz is stored on black and accepts only
    /// [`Background::Black`]).
    pub background: Background,
    /// Integer downscale factor (1 = full size) with area averaging; image sizes must be
    /// divisible by it. The course npz accepts only 1.
    pub downscale: u32,
    /// Load at most this many frames per split (the first ones), e.g. for quick tests.
    pub max_frames: Option<usize>,
    /// For datasets without a val split (a single `transforms.json`, a Blender folder without
    /// `transforms_val.json`): frames 0, N, 2N, ... go to val ([`crate::holdout_split`]);
    /// 0 = no val split. Ignored where the data has its own val split.
    pub holdout_every: usize,
}

impl Default for LoadOptions {
    /// Black background, full size, every frame, every 8th frame held out.
    fn default() -> Self {
        Self {
            background: Background::Black,
            downscale: 1,
            max_frames: None,
            holdout_every: DEFAULT_HOLDOUT_EVERY,
        }
    }
}

impl LoadOptions {
    fn blender(&self) -> BlenderOptions {
        BlenderOptions {
            background: self.background,
            downscale: self.downscale,
            max_frames: self.max_frames,
        }
    }
}

/// Loads the dataset at `path`, whichever layout it has:
///
/// | `path` | layout | loader |
/// | --- | --- | --- |
/// | a `*.npz` file | the course npz | [`crate::load_npz`] (then `max_frames` per split) |
/// | a folder with `transforms_train.json` | Blender | [`crate::load_blender`]; without `transforms_val.json`, val holds out every `holdout_every`-th train frame |
/// | `transforms_train.json` itself | Blender | as its folder |
/// | a folder with `transforms.json` | instant-ngp / nerfstudio | [`crate::load_ngp`] |
/// | any other `*.json` file | instant-ngp / nerfstudio | [`crate::load_ngp`] |
///
/// A folder holding both `transforms_train.json` and `transforms.json` is read as Blender.
///
/// Errors: [`Error::UnknownLayout`] (a missing path, another kind of file, a folder with neither
/// json), [`Error::Field`] for options the npz cannot honour (`downscale != 1`, a white
/// background), and the errors of each loader.
///
/// ```
/// let err = scene::load("/no/such/dataset", &scene::LoadOptions::default()).unwrap_err();
/// assert!(err.to_string().starts_with("/no/such/dataset: does not exist; expected"));
/// ```
pub fn load(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Dataset> {
    let path = path.as_ref();
    let unknown = |reason: &str| Error::UnknownLayout {
        path: path.to_path_buf(),
        reason: reason.to_owned(),
    };
    if path.is_dir() {
        if path.join("transforms_train.json").is_file() {
            return load_blender_folder(path, options);
        }
        if path.join("transforms.json").is_file() {
            return load_ngp(path, options);
        }
        return Err(unknown(
            "the folder holds neither transforms_train.json nor transforms.json",
        ));
    }
    if !path.exists() {
        return Err(unknown("does not exist"));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("npz") => load_course_npz(path, options),
        Some("json")
            if path
                .file_name()
                .is_some_and(|n| n == "transforms_train.json") =>
        {
            load_blender_folder(path.parent().unwrap_or(Path::new(".")), options)
        }
        Some("json") => load_ngp(path, options),
        _ => Err(unknown("is neither a .npz nor a .json file")),
    }
}

fn load_course_npz(path: &Path, options: &LoadOptions) -> Result<Dataset> {
    let refuse = |key: &str, reason: String| Error::Field {
        path: path.to_path_buf(),
        key: key.to_owned(),
        reason,
    };
    if options.downscale != 1 {
        return Err(refuse(
            "downscale",
            format!(
                "= {}: the course npz is loaded at its stored size only (use 1)",
                options.downscale
            ),
        ));
    }
    if options.background != Background::Black {
        return Err(refuse(
            "background",
            format!(
                "= {:?}: the course npz images are stored composited on black",
                options.background
            ),
        ));
    }
    let mut d = load_npz(path)?;
    if let Some(m) = options.max_frames {
        let keep = |n: usize| (0..n.min(m)).collect::<Vec<_>>();
        d.train = d.train.select(&keep(d.train.len()));
        d.val = d.val.map(|v| v.select(&keep(v.len())));
    }
    Ok(d)
}

/// A Blender folder: with `transforms_val.json` as [`load_blender`]; without it, the train
/// frames are split by `holdout_every` (the Blender bounds and test poses are kept).
fn load_blender_folder(dir: &Path, options: &LoadOptions) -> Result<Dataset> {
    if dir.join("transforms_val.json").is_file() || options.holdout_every == 0 {
        return load_blender(dir, &options.blender());
    }
    let set = load_frames(&dir.join("transforms_train.json"), options)?;
    Ok(Dataset {
        train: set.train,
        val: set.val,
        test_poses: blender_test_poses(dir, options.max_frames)?,
        near: BLENDER_NEAR,
        far: BLENDER_FAR,
        background: options.background,
        aabb: None,
        notes: set.notes,
    })
}
