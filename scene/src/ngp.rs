//! The instant-ngp / nerfstudio layout: one `transforms.json` with pinhole intrinsics
//! (`fl_x, fl_y, cx, cy, w, h` or `camera_angle_x` / `camera_angle_y`), optional OpenCV
//! distortion `k1, k2, p1, p2`, optional `aabb_scale`, and frames with relative `file_path`s.

use std::path::{Path, PathBuf};

use camera::{Aabb, Distortion, Intrinsics, Pose};
use rayon::prelude::*;
use serde_json::{Map, Value};

use crate::dataset::{Dataset, Split};
use crate::decode::{conversion_notes, decode_image, image_dimensions};
use crate::error::{Error, Result};
use crate::image_ops::{rgb_and_transparency, split_transparency_of};
use crate::options::LoadOptions;

/// The near bound is at least this fraction of the far bound (when a camera sits inside the
/// scene box, its distance to the box is 0).
pub const NEAR_FLOOR_FRACTION: f32 = 0.01;

/// Extensions tried, in order, for a `file_path` without a recognised image extension.
const EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// Splits frame indices `0..n` into (train, val): frame `i` goes to val when
/// `every > 0 && i % every == 0`, so `every = 8` holds out frames 0, 8, 16, ...; `every = 0`
/// holds out none.
///
/// ```
/// let (train, val) = scene::holdout_split(10, 3);
/// assert_eq!(val, vec![0, 3, 6, 9]);
/// assert_eq!(train, vec![1, 2, 4, 5, 7, 8]);
/// assert_eq!(scene::holdout_split(3, 0).1, Vec::<usize>::new());
/// ```
pub fn holdout_split(n: usize, every: usize) -> (Vec<usize>, Vec<usize>) {
    (0..n).partition(|&i| every == 0 || i % every != 0)
}

/// instant-ngp's default `scale`: it maps a transforms.json world point `x` to
/// `0.33 x + 0.5`, so that its unit cube `[0, 1]^3` is `[-0.5 / 0.33, 0.5 / 0.33]^3`
/// (about `[-1.515, 1.515]^3`) in the file's units.
pub const NGP_SCALE: f32 = 0.33;

/// instant-ngp's scene box for `aabb_scale` in the file's world units: its unit cube scaled by
/// `aabb_scale` about its centre (the world origin), i.e. `[-h, h]^3` with
/// `h = 0.5 aabb_scale / 0.33` ([`NGP_SCALE`]).
///
/// Errors: [`Error::Camera`] for an `aabb_scale` that is negative or not finite.
///
/// ```
/// let b = scene::ngp_box(1.0)?;
/// assert!((b.max()[0] - 1.5151515).abs() < 1e-6 && b.min() == [-b.max()[0]; 3]);
/// # Ok::<(), scene::Error>(())
/// ```
pub fn ngp_box(aabb_scale: f32) -> Result<Aabb> {
    let h = 0.5 * aabb_scale / NGP_SCALE;
    Aabb::new([-h; 3], [h; 3]).map_err(Error::Camera)
}

/// Loads an instant-ngp / nerfstudio dataset: `path` is its `transforms.json` or the folder
/// holding it.
///
/// - Intrinsics: `fl_x`, `fl_y` (pixels), or when absent `camera_angle_x` / `camera_angle_y`
///   (`fl = 0.5 size / tan(0.5 angle)`); a missing one of the pair copies the other, as
///   instant-ngp does. `cx`, `cy` default to the image centre; `w`, `h` to the first image's
///   size. Each key may sit at the top level or in the frames (nerfstudio), but it must have one
///   value for all frames ([`Error::PerFrameIntrinsics`] otherwise). With `downscale = f`, the
///   images are area-averaged over `f x f` blocks and `fl, cx, cy, w, h` are divided by `f`.
/// - Distortion `k1, k2, p1, p2` (default 0) is stored with the splits ([`Split::distortion`]),
///   so that [`Split::rays`] undistorts; `k3`, `k4` and camera models other than `OPENCV`,
///   `PINHOLE`, `SIMPLE_PINHOLE` are refused.
/// - Poses: `transform_matrix` (4x4 or 3x4, OpenGL camera-to-world) converted to OpenCV with
///   [`Pose::opengl_to_opencv`]. Frames are kept in file order.
/// - `file_path` is relative to the json's folder (`\` separators of a file written on Windows
///   are read as `/`); without an image extension, `.png`, `.jpg`, `.jpeg` are tried. Images are
///   RGB or RGBA (composited on `options.background`) and all `w x h`.
/// - Pruned captures: frames that carry `sharpness` and whose image is missing are left out,
///   as instant-ngp's loader does (its capture script drops blurry photos after solving the
///   poses), with one note saying how many and naming the first; a missing image of a frame
///   without `sharpness` is [`Error::MissingImage`].
/// - Val: every `options.holdout_every`-th frame ([`holdout_split`]); `max_frames` then limits
///   each split to its first frames.
/// - Scene box: [`ngp_box`] of `aabb_scale` (default 1), stored in [`Dataset::aabb`] (and
///   the scale in [`Dataset::aabb_scale`]). Bounds from all cameras (train and val) and the box: `far` = the
///   largest distance from a camera centre to a box corner (every box point is within `far` of
///   every camera), `near` = the smallest distance from a camera centre to the box, but at least
///   [`NEAR_FLOOR_FRACTION`] `* far` (a camera inside the box is at distance 0). No test poses.
///
/// Errors name the file: [`Error::Io`], [`Error::Json`], [`Error::NonFiniteJson`] (a `NaN`
/// pose), [`Error::Field`] (missing or mistyped field, `w`, `h`, `fl <= 0`, ...),
/// [`Error::PerFrameIntrinsics`], [`Error::Pose`], [`Error::Distortion`], [`Error::Intrinsics`],
/// [`Error::MissingImage`], [`Error::Image`], [`Error::ImageSize`], [`Error::EmptySplit`],
/// [`Error::InvalidDownscale`].
pub fn load_ngp(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Dataset> {
    let path = path.as_ref();
    let json = if path.is_dir() {
        path.join("transforms.json")
    } else {
        path.to_path_buf()
    };
    let set = load_frames(&json, options)?;
    let aabb = ngp_box(set.aabb_scale)?;
    let mut far = 0.0f32;
    let mut near = f32::INFINITY;
    for c in &set.centers {
        far = far.max(aabb.farthest_distance(*c));
        near = near.min(aabb.distance_to(*c));
    }
    let near = near.max(NEAR_FLOOR_FRACTION * far);
    Ok(Dataset {
        train: set.train,
        val: set.val,
        test_poses: Vec::new(),
        near,
        far,
        background: options.background,
        aabb: Some(aabb),
        aabb_scale: Some(set.aabb_scale),
        notes: set.notes,
    })
}

/// What [`load_frames`] reads from a transforms file.
pub(crate) struct FrameSet {
    pub train: Split,
    pub val: Option<Split>,
    /// Camera centres of every loaded view (train then val).
    pub centers: Vec<[f32; 3]>,
    /// `aabb_scale` (default 1).
    pub aabb_scale: f32,
    /// What was converted on load ([`Dataset::notes`]).
    pub notes: Vec<String>,
}

/// Parses `json` (instant-ngp rules, which also read a Blender `transforms_*.json`), splits its
/// frames by `holdout_every`, and loads the images of the selected frames.
pub(crate) fn load_frames(json: &Path, options: &LoadOptions) -> Result<FrameSet> {
    let factor = options.downscale;
    if factor == 0 {
        return Err(Error::InvalidDownscale(factor));
    }
    let top = read_json(json)?;
    let field = |key: &str, reason: String| Error::Field {
        path: json.to_path_buf(),
        key: key.to_owned(),
        reason,
    };
    let top = top.as_object().ok_or_else(|| {
        field(
            "(top level)",
            format!("must be a JSON object, got {}", brief(&top)),
        )
    })?;
    let frames = match top.get("frames") {
        None => return Err(field("frames", "is missing".into())),
        Some(Value::Array(a)) if a.is_empty() => {
            return Err(Error::EmptySplit {
                path: json.to_path_buf(),
                split: "frames".into(),
            })
        }
        Some(Value::Array(a)) => a,
        Some(v) => {
            return Err(field(
                "frames",
                format!("must be an array, got {}", brief(v)),
            ))
        }
    };
    let frames: Vec<&Map<String, Value>> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            f.as_object().ok_or_else(|| {
                field(
                    &format!("frames[{i}]"),
                    format!("must be an object, got {}", brief(f)),
                )
            })
        })
        .collect::<Result<_>>()?;
    let dir = json.parent().unwrap_or(Path::new("."));
    let (frames, skipped) = drop_pruned_frames(dir, json, frames)?;
    let mut notes = Vec::new();
    if !skipped.is_empty() {
        let total = frames.len() + skipped.len();
        let first: Vec<&str> = skipped.iter().take(3).map(String::as_str).collect();
        let more = if skipped.len() > 3 { ", ..." } else { "" };
        notes.push(format!(
            "{}: skipped {} of {total} frames whose image is missing ({}{more}): they carry \
             `sharpness`, so they were pruned as blurry (instant-ngp skips them too)",
            json.display(),
            skipped.len(),
            first.join(", ")
        ));
    }

    let params = Params::resolve(json, top, &frames)?;
    let (train_idx, val_idx) = holdout_split(frames.len(), options.holdout_every);
    let take = options.max_frames.unwrap_or(usize::MAX);
    let train_idx: Vec<usize> = train_idx.into_iter().take(take).collect();
    let val_idx: Vec<usize> = val_idx.into_iter().take(take).collect();
    if train_idx.is_empty() {
        return Err(Error::EmptySplit {
            path: json.to_path_buf(),
            split: format!(
                "train (all {} frames held out for val by holdout_every = {}, or max_frames = 0)",
                frames.len(),
                options.holdout_every
            ),
        });
    }

    let mut poses = Vec::with_capacity(frames.len());
    let mut paths = Vec::with_capacity(frames.len());
    for &(i, f) in &frames {
        poses.push(frame_pose(json, i, f)?);
        let file_path = match f.get("file_path") {
            Some(Value::String(s)) => s,
            None => {
                return Err(field(
                    &format!("frames[{i}].file_path"),
                    "is missing".into(),
                ))
            }
            Some(v) => {
                return Err(field(
                    &format!("frames[{i}].file_path"),
                    format!("must be a string, got {}", brief(v)),
                ))
            }
        };
        paths.push((i, file_path.as_str()));
    }
    let resolve = |i: usize| resolve_image(dir, json, paths[i].0, paths[i].1);

    // The full-resolution size: `w`, `h` of the file, else the first image's.
    let (w, h, size_from) = match (params.w, params.h) {
        (Some(w), Some(h)) => (w, h, None),
        (w, h) => {
            let first = resolve(train_idx[0])?;
            let (iw, ih) = image_dimensions(&first)?;
            (w.unwrap_or(iw), h.unwrap_or(ih), Some(first))
        }
    };
    let size_from = size_from.as_deref();
    let k = params.intrinsics(json, w, h, factor)?;
    let distortion = params.distortion;

    let notes = std::sync::Mutex::new(notes);
    let load_split = |idx: &[usize]| -> Result<Split> {
        let files = idx
            .iter()
            .map(|&i| resolve(i))
            .collect::<Result<Vec<_>>>()?;
        let images = files
            .par_iter()
            .map(|p| load_image(p, json, size_from, (w, h), options.background, factor))
            .collect::<Vec<Result<_>>>()
            .into_iter()
            // The first bad frame in file order is the error, whichever thread met it first.
            .collect::<Result<Vec<_>>>()?;
        let (images, conversions): (Vec<_>, Vec<_>) = images.into_iter().unzip();
        let (images, transparency): (Vec<_>, Vec<_>) = images.into_iter().unzip();
        let frames: Vec<_> = files.into_iter().zip(conversions).collect();
        notes
            .lock()
            .expect("not poisoned")
            .extend(conversion_notes(json, &frames));
        let split = Split::new(k, idx.iter().map(|&i| poses[i]).collect(), images.concat())?;
        let split = match split_transparency_of(transparency, k.num_pixels()) {
            Some(t) => split.with_transparency(t)?,
            None => split,
        };
        split.with_distortion(distortion).map_err(|e| match e {
            Error::Camera(source) => Error::Distortion {
                path: json.to_path_buf(),
                source,
            },
            e => e,
        })
    };
    let train = load_split(&train_idx)?;
    let val = if val_idx.is_empty() {
        None
    } else {
        Some(load_split(&val_idx)?)
    };
    let centers = train_idx
        .iter()
        .chain(&val_idx)
        .map(|&i| poses[i].origin())
        .collect();
    Ok(FrameSet {
        train,
        val,
        centers,
        aabb_scale: params.aabb_scale,
        notes: notes.into_inner().expect("not poisoned"),
    })
}

/// The intrinsic keys that may sit at the top level or in the frames.
const KEYS: [&str; 12] = [
    "fl_x",
    "fl_y",
    "cx",
    "cy",
    "w",
    "h",
    "camera_angle_x",
    "camera_angle_y",
    "k1",
    "k2",
    "p1",
    "p2",
];

/// The camera parameters of a transforms file, checked.
struct Params {
    fl_x: Option<f64>,
    fl_y: Option<f64>,
    angle_x: Option<f64>,
    angle_y: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    w: Option<u32>,
    h: Option<u32>,
    distortion: Distortion,
    aabb_scale: f32,
}

impl Params {
    fn resolve(json: &Path, top: &Map<String, Value>, frames: &[Frame<'_>]) -> Result<Self> {
        let field = |key: &str, reason: String| Error::Field {
            path: json.to_path_buf(),
            key: key.to_owned(),
            reason,
        };
        // One value per key: the top level's, else the first frame's that has it; every frame
        // that states it must agree.
        let mut values = [None; KEYS.len()];
        for (slot, key) in values.iter_mut().zip(KEYS) {
            let mut global = number(json, top, key, key)?;
            for &(i, f) in frames {
                let Some(v) = number(json, f, key, &format!("frames[{i}].{key}"))? else {
                    continue;
                };
                match global {
                    None => global = Some(v),
                    Some(g) if g != v => {
                        return Err(Error::PerFrameIntrinsics {
                            path: json.to_path_buf(),
                            frame: i,
                            key,
                            value: v,
                            global: g,
                        })
                    }
                    Some(_) => {}
                }
            }
            *slot = global;
        }
        let [fl_x, fl_y, cx, cy, w, h, angle_x, angle_y, k1, k2, p1, p2] = values;
        for (key, v) in [("fl_x", fl_x), ("fl_y", fl_y)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(field(key, format!("must be finite and > 0, got {v}")));
                }
            }
        }
        for (key, v) in [("camera_angle_x", angle_x), ("camera_angle_y", angle_y)] {
            if let Some(v) = v {
                if !(v > 0.0 && v < std::f64::consts::PI) {
                    return Err(field(key, format!("must be in (0, pi) radians, got {v}")));
                }
            }
        }
        if fl_x.or(fl_y).or(angle_x).or(angle_y).is_none() {
            return Err(field(
                "fl_x",
                "is missing, and so are fl_y, camera_angle_x and camera_angle_y".into(),
            ));
        }
        let size = |key: &str, v: Option<f64>| -> Result<Option<u32>> {
            match v {
                None => Ok(None),
                Some(v) if v >= 1.0 && v <= u32::MAX as f64 && v.fract() == 0.0 => {
                    Ok(Some(v as u32))
                }
                Some(v) => Err(field(key, format!("must be a positive integer, got {v}"))),
            }
        };
        let (w, h) = (size("w", w)?, size("h", h)?);
        for (key, v) in [("cx", cx), ("cy", cy)] {
            if let Some(v) = v {
                if !v.is_finite() {
                    return Err(field(key, format!("must be finite, got {v}")));
                }
            }
        }
        for key in ["k3", "k4"] {
            if let Some(v) = number(json, top, key, key)? {
                if v != 0.0 {
                    return Err(field(
                        key,
                        format!("= {v}: only the k1, k2, p1, p2 distortion model is supported"),
                    ));
                }
            }
        }
        if let Some(m) = top.get("camera_model") {
            let ok = matches!(m.as_str(), Some("OPENCV" | "PINHOLE" | "SIMPLE_PINHOLE"));
            if !ok {
                return Err(field(
                    "camera_model",
                    format!(
                        "is {}; supported: OPENCV, PINHOLE, SIMPLE_PINHOLE",
                        brief(m)
                    ),
                ));
            }
        }
        let c = |v: Option<f64>| v.unwrap_or(0.0) as f32;
        let distortion =
            Distortion::new(c(k1), c(k2), c(p1), c(p2)).map_err(|source| Error::Distortion {
                path: json.to_path_buf(),
                source,
            })?;
        let aabb_scale = match number(json, top, "aabb_scale", "aabb_scale")? {
            None => 1.0,
            Some(s) if s.is_finite() && s > 0.0 && (s as f32).is_finite() => s as f32,
            Some(s) => {
                return Err(field(
                    "aabb_scale",
                    format!("must be finite and > 0, got {s}"),
                ))
            }
        };
        Ok(Self {
            fl_x,
            fl_y,
            angle_x,
            angle_y,
            cx,
            cy,
            w,
            h,
            distortion,
            aabb_scale,
        })
    }

    /// Intrinsics at full size `w x h`, then divided by `factor`.
    fn intrinsics(&self, json: &Path, w: u32, h: u32, factor: u32) -> Result<Intrinsics> {
        let from_angle = |a: Option<f64>, size: u32| a.map(|a| 0.5 * size as f64 / (0.5 * a).tan());
        let fx = self.fl_x.or_else(|| from_angle(self.angle_x, w));
        let fy = self.fl_y.or_else(|| from_angle(self.angle_y, h));
        // At least one exists (checked in `resolve`).
        let (fx, fy) = match (fx, fy) {
            (Some(x), Some(y)) => (x, y),
            (Some(x), None) => (x, x),
            (None, Some(y)) => (y, y),
            (None, None) => unreachable!("resolve checks that a focal length is given"),
        };
        let cx = self.cx.unwrap_or(0.5 * w as f64);
        let cy = self.cy.unwrap_or(0.5 * h as f64);
        if !w.is_multiple_of(factor) || !h.is_multiple_of(factor) {
            return Err(Error::ImageSize {
                path: json.to_path_buf(),
                width: w,
                height: h,
                reason: format!("not divisible by the downscale factor {factor}"),
            });
        }
        let f = factor as f64;
        Intrinsics::new(
            (fx / f) as f32,
            (fy / f) as f32,
            (cx / f) as f32,
            (cy / f) as f32,
            w / factor,
            h / factor,
        )
        .map_err(|source| Error::Intrinsics {
            path: json.to_path_buf(),
            source,
        })
    }
}

/// `obj[key]` as a number (`None` when absent or null); `name` is how errors call it.
fn number(json: &Path, obj: &Map<String, Value>, key: &str, name: &str) -> Result<Option<f64>> {
    match obj.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Number(n)) => Ok(n.as_f64()),
        Some(v) => Err(Error::Field {
            path: json.to_path_buf(),
            key: name.to_owned(),
            reason: format!("must be a number, got {}", brief(v)),
        }),
    }
}

/// Frame `i`'s `transform_matrix` (4x4 or 3x4, OpenGL) as an OpenCV pose.
fn frame_pose(json: &Path, i: usize, f: &Map<String, Value>) -> Result<Pose> {
    let key = format!("frames[{i}].transform_matrix");
    let bad = |v: &Value| Error::Field {
        path: json.to_path_buf(),
        key: key.clone(),
        reason: format!("must be a 4x4 (or 3x4) array of numbers, got {}", brief(v)),
    };
    let m = f.get("transform_matrix").ok_or_else(|| Error::Field {
        path: json.to_path_buf(),
        key: key.clone(),
        reason: "is missing".into(),
    })?;
    let rows = m.as_array().ok_or_else(|| bad(m))?;
    if rows.len() != 4 && rows.len() != 3 {
        return Err(bad(m));
    }
    let mut flat = Vec::with_capacity(16);
    for r in rows {
        let r = r
            .as_array()
            .filter(|r| r.len() == 4)
            .ok_or_else(|| bad(m))?;
        for x in r {
            flat.push(x.as_f64().ok_or_else(|| bad(m))?);
        }
    }
    Pose::from_slice_f64(&flat)
        .map(|p| p.opengl_to_opencv())
        .map_err(|source| Error::Pose {
            path: json.to_path_buf(),
            what: "frames".into(),
            index: i,
            source,
        })
}

/// A value for an error message, shortened to 60 characters.
fn brief(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(57).collect::<String>())
    } else {
        s
    }
}

/// Reads and parses a JSON file; `NaN` / `Infinity` tokens get their own error.
pub(crate) fn read_json(json: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(json).map_err(|source| Error::Io {
        path: json.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| match non_finite_token(&text) {
        Some((line, column)) => Error::NonFiniteJson {
            path: json.to_path_buf(),
            line,
            column,
        },
        None => Error::Json {
            path: json.to_path_buf(),
            source,
        },
    })
}

/// The (line, column), 1-based, of the first `NaN` or `Infinity` outside a string.
fn non_finite_token(text: &str) -> Option<(usize, usize)> {
    let (mut in_string, mut escaped) = (false, false);
    let (mut line, mut column) = (1, 0);
    for (i, ch) in text.char_indices() {
        column += 1;
        if ch == '\n' {
            line += 1;
            column = 0;
            continue;
        }
        if in_string {
            match (escaped, ch) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        if ch == '"' {
            in_string = true;
        } else if text[i..].starts_with("NaN") || text[i..].starts_with("Infinity") {
            return Some((line, column));
        }
    }
    None
}

/// A frame of a transforms file: its index in `frames` (for messages) and its object.
type Frame<'a> = (usize, &'a Map<String, Value>);

/// instant-ngp's rule for pruned captures: a frame that carries `sharpness` and whose image is
/// missing was dropped as blurry after the poses were solved (its loader skips it), so it is
/// left out; any other missing image is the error it is at load. Returns the frames kept and
/// the `file_path`s of those left out. When every frame would be left out, the first one's
/// missing image is the error.
fn drop_pruned_frames<'a>(
    dir: &Path,
    json: &Path,
    frames: Vec<&'a Map<String, Value>>,
) -> Result<(Vec<Frame<'a>>, Vec<String>)> {
    let mut kept = Vec::with_capacity(frames.len());
    let mut skipped = Vec::new();
    let mut first_missing = None;
    for (i, f) in frames.into_iter().enumerate() {
        if let (true, Some(Value::String(p))) = (f.contains_key("sharpness"), f.get("file_path")) {
            if let Err(e) = resolve_image(dir, json, i, p) {
                first_missing.get_or_insert(e);
                skipped.push(p.clone());
                continue;
            }
        }
        kept.push((i, f));
    }
    match first_missing {
        Some(e) if kept.is_empty() => Err(e),
        _ => Ok((kept, skipped)),
    }
}

/// The image of frame `frame`: `dir / file_path` as written, else with `\` read as `/` (a file
/// written on Windows), else, when the path has no image extension, the first of `.png`,
/// `.jpg`, `.jpeg` appended that is a file.
fn resolve_image(dir: &Path, json: &Path, frame: usize, file_path: &str) -> Result<PathBuf> {
    let given = dir.join(file_path);
    if given.is_file() {
        return Ok(given);
    }
    let slashed = file_path.replace('\\', "/");
    let slashed = slashed.as_str();
    if slashed != file_path && dir.join(slashed).is_file() {
        return Ok(dir.join(slashed));
    }
    let has_image_ext = Path::new(slashed)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| EXTENSIONS.iter().any(|x| e.eq_ignore_ascii_case(x)));
    if !has_image_ext {
        for ext in EXTENSIONS {
            let p = dir.join(format!("{slashed}.{ext}"));
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(Error::MissingImage {
        json: json.to_path_buf(),
        frame,
        image: given,
    })
}

/// One decoded image as the split holds it ([`rgb_and_transparency`]) and what the conversion
/// did if it was not 8-bit RGB.
type Loaded = ((Vec<f32>, Option<Vec<f32>>), Option<String>);

/// Decodes one image, checks that it is `w x h`, composites it on `bg` and downscales it:
/// `[h / f, w / f, 3]` and, if the file has alpha, each pixel's transparency `[h / f, w / f]`,
/// with what the conversion did if it was not 8-bit RGB.
fn load_image(
    path: &Path,
    json: &Path,
    size_from: Option<&Path>,
    (w, h): (u32, u32),
    bg: crate::Background,
    factor: u32,
) -> Result<Loaded> {
    let decoded = decode_image(path)?;
    let conversion = decoded.conversion(bg);
    let has_alpha = decoded.format.has_alpha();
    let img = decoded.rgba;
    let (iw, ih) = img.dimensions();
    if (iw, ih) != (w, h) {
        return Err(Error::ImageSize {
            path: path.to_path_buf(),
            width: iw,
            height: ih,
            reason: match size_from {
                Some(first) => format!(
                    "but the first train frame {} is {w}x{h} (all frames must have one size)",
                    first.display()
                ),
                None => format!("but {} gives the size w x h = {w}x{h}", json.display()),
            },
        });
    }
    Ok((
        rgb_and_transparency(&img, has_alpha, bg, factor),
        conversion,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_tokens_are_found_outside_strings() {
        assert_eq!(non_finite_token("{\"a\": [1,\n  NaN]}"), Some((2, 3)));
        assert_eq!(non_finite_token("{\"NaN\": -Infinity}"), Some((1, 10)));
        assert_eq!(non_finite_token("{\"x\\\"NaN\": 1}"), None);
    }
}
