//! One entry point for every layout: [`load`] detects what a path holds.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::background::Background;
use crate::blender::{
    blender_test_poses, load_blender, load_blender_split, BlenderOptions, BLENDER_FAR, BLENDER_NEAR,
};
use crate::colmap::{colmap_model_dir, load_colmap};
use crate::dataset::{Dataset, Split};
use crate::error::{Error, Result};
use crate::ngp::{load_frames, load_ngp};
use crate::npz::load_npz;
use crate::options::LoadOptions;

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
/// | a folder with `sparse/0/` or `sparse/` holding `cameras.bin` or `cameras.txt` | COLMAP | [`crate::load_colmap`] |
/// | any other `*.json` file | instant-ngp / nerfstudio | [`crate::load_ngp`] |
///
/// A folder holding both `transforms_train.json` and `transforms.json` is read as Blender.
///
/// Errors: [`Error::UnknownLayout`] (a missing path, another kind of file, a folder with neither
/// json), [`Error::Field`] for options the npz cannot honour (`downscale != 1`, a background
/// other than black or random), and the errors of each loader.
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
        if colmap_model_dir(path).is_some() {
            return load_colmap(path, options);
        }
        return Err(unknown(
            "the folder holds neither transforms_train.json, transforms.json nor a COLMAP \
             model (sparse/0/cameras.bin)",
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
    if options.background.rgb() != Background::Black.rgb() {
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
        aabb_scale: None,
        notes: set.notes,
    })
}

/// The size of the photos of a real capture at `path` before any downscale: an instant-ngp /
/// nerfstudio folder or `transforms.json` (its `w`, `h`, at the top level or in the first
/// frame) or a COLMAP capture (its first photo's header). `None` for the other layouts (the
/// course npz, Blender scenes), whose sizes are what they are meant to be trained at, and for a
/// `transforms.json` without `w`, `h`.
///
/// Errors: a COLMAP model or photo that cannot be read; an unreadable json.
pub fn capture_photo_size(path: &Path) -> Result<Option<(u32, u32)>> {
    let json = if path.is_dir() {
        if path.join("transforms_train.json").is_file() {
            return Ok(None);
        }
        if !path.join("transforms.json").is_file() {
            if colmap_model_dir(path).is_some() {
                let s = crate::colmap::colmap_photo_size(path, 1)?;
                return Ok(Some((s.width, s.height)));
            }
            return Ok(None);
        }
        path.join("transforms.json")
    } else if path.extension().is_some_and(|e| e == "json")
        && path
            .file_name()
            .is_some_and(|n| n != "transforms_train.json")
    {
        path.to_path_buf()
    } else {
        return Ok(None);
    };
    let top = crate::ngp::read_json(&json)?;
    let size = |o: &serde_json::Value| -> Option<(u32, u32)> {
        let w = o.get("w")?.as_f64()?;
        let h = o.get("h")?.as_f64()?;
        (w >= 1.0 && h >= 1.0 && w < 1e6 && h < 1e6).then_some((w as u32, h as u32))
    };
    Ok(size(&top).or_else(|| size(top.get("frames")?.get(0)?)))
}

/// Which split of a dataset: `train`, `val` or `test` (as [`FromStr`], [`fmt::Display`] and
/// serde spell them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitKind {
    /// The training views.
    Train,
    /// The validation views (a held-out part of the frames when the data has no val split).
    Val,
    /// The test views with their images (Blender layout: `transforms_test.json`).
    Test,
}

impl SplitKind {
    /// `"train"`, `"val"` or `"test"`.
    pub fn name(self) -> &'static str {
        match self {
            SplitKind::Train => "train",
            SplitKind::Val => "val",
            SplitKind::Test => "test",
        }
    }
}

impl fmt::Display for SplitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SplitKind {
    type Err = String;

    /// `train`, `val` or `test`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "train" => Ok(SplitKind::Train),
            "val" => Ok(SplitKind::Val),
            "test" => Ok(SplitKind::Test),
            _ => Err(format!("unknown split {s:?}: expected train, val or test")),
        }
    }
}

/// The split `which` of the dataset at `path`, read with `options`: train and val as [`load`]
/// reads them (val: the data's own, else the frames held out by `holdout_every`), test with its
/// images ([`load_test_split`]). What the loader converted is added to `notes`
/// ([`Dataset::notes`]), also when it then finds the split missing.
///
/// Errors: [`Error::NoSplit`] for a val split that is missing or empty (`holdout_every = 0`
/// and no val in the files) or test images where the layout has none; before that, the errors
/// of [`load`] (a missing or malformed dataset is reported as such).
///
/// ```
/// let opts = scene::LoadOptions::default();
/// let err = scene::load_split("/no/such", scene::SplitKind::Val, &opts, &mut Vec::new());
/// assert!(err.unwrap_err().to_string().starts_with("/no/such: does not exist"));
/// ```
pub fn load_split(
    path: impl AsRef<Path>,
    which: SplitKind,
    options: &LoadOptions,
    notes: &mut Vec<String>,
) -> Result<Split> {
    let path = path.as_ref();
    if which == SplitKind::Test {
        return test_split_noting(path, options, notes);
    }
    let mut data = load(path, options)?;
    notes.append(&mut data.notes);
    data.into_split(which).ok_or_else(|| Error::NoSplit {
        path: path.to_path_buf(),
        split: which,
    })
}

/// The test split with its images: only the Blender layout stores them
/// (`transforms_test.json` beside `transforms_train.json`, read as [`load_blender_split`]
/// with `options`); the course npz and instant-ngp data hold test poses at most.
///
/// Errors: [`Error::NoSplit`] for data without `transforms_test.json`, after [`load`] has
/// found no fault with the data itself (a missing or malformed dataset is reported as such
/// first); the errors of [`load_blender_split`].
pub fn load_test_split(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Split> {
    test_split_noting(path.as_ref(), options, &mut Vec::new())
}

/// [`load_test_split`], adding to `notes` what [`load`] converted when it checks data without
/// test images.
fn test_split_noting(path: &Path, options: &LoadOptions, notes: &mut Vec<String>) -> Result<Split> {
    let dir = if path.is_file()
        && path
            .file_name()
            .is_some_and(|n| n == "transforms_train.json")
    {
        path.parent().unwrap_or(Path::new("."))
    } else {
        path
    };
    if !(dir.is_dir() && dir.join("transforms_test.json").is_file()) {
        notes.append(&mut load(path, options)?.notes);
        return Err(Error::NoSplit {
            path: path.to_path_buf(),
            split: SplitKind::Test,
        });
    }
    load_blender_split(dir, "test", &options.blender())
}
