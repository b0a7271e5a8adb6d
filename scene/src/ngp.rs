//! The instant-ngp / nerfstudio layout: one `transforms.json` with pinhole intrinsics
//! (`fl_x, fl_y, cx, cy, w, h` or `camera_angle_x` / `camera_angle_y`) and OpenCV distortion
//! `k1, k2, p1, p2` at the top level and/or per frame, the scene box (`aabb_scale`, `scale`,
//! `offset` or `aabb`), `n_frames`, and frames with relative `file_path`s.

use std::path::{Path, PathBuf};

use camera::{Aabb, Distortion, Intrinsics, Pose};
use rayon::prelude::*;
use serde_json::{Map, Value};

use crate::dataset::{capture_split, Dataset, Split, ViewCamera};
use crate::decode::{conversion_notes, decode_image, image_dimensions};
use crate::error::{Error, Result};
use crate::image_ops::rgb_and_transparency;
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

/// The (train, val) indices of `n` frames: every `options.holdout_every`-th held out
/// ([`holdout_split`]), then at most `options.max_frames` of each. An empty train split is
/// [`Error::EmptySplit`] naming `path`.
pub(crate) fn split_indices(
    n: usize,
    options: &LoadOptions,
    path: &Path,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let (train, val) = holdout_split(n, options.holdout_every);
    let take = options.max_frames.unwrap_or(usize::MAX);
    let train: Vec<usize> = train.into_iter().take(take).collect();
    let val: Vec<usize> = val.into_iter().take(take).collect();
    if train.is_empty() {
        return Err(Error::EmptySplit {
            path: path.to_path_buf(),
            split: format!(
                "train (all {n} frames held out for val by holdout_every = {}, or max_frames = 0)",
                options.holdout_every
            ),
        });
    }
    Ok((train, val))
}

/// `(near, far)` for cameras at `centres` around the scene box `aabb`: `far` the largest
/// distance from a centre to a box corner, `near` the smallest distance from a centre to the
/// box but at least [`NEAR_FLOOR_FRACTION`] `* far` (a camera inside the box is at 0).
pub(crate) fn box_bounds(aabb: &Aabb, centres: impl Iterator<Item = [f32; 3]>) -> (f32, f32) {
    let (mut near, mut far) = (f32::INFINITY, 0.0f32);
    for c in centres {
        far = far.max(aabb.farthest_distance(c));
        near = near.min(aabb.distance_to(c));
    }
    (near.max(NEAR_FLOOR_FRACTION * far), far)
}

/// instant-ngp's default `scale`: it maps a transforms.json world point `x` to
/// `0.33 x + 0.5`, so that its unit cube `[0, 1]^3` is `[-0.5 / 0.33, 0.5 / 0.33]^3`
/// (about `[-1.515, 1.515]^3`) in the file's units.
pub const NGP_SCALE: f32 = 0.33;

/// instant-ngp's default `offset` (on every axis).
const NGP_OFFSET: f32 = 0.5;

/// instant-ngp's scene box for `aabb_scale` in the file's world units with the default `scale`
/// ([`NGP_SCALE`]) and `offset` (0.5): its unit cube scaled by `aabb_scale` about its centre
/// (the world origin), i.e. `[-h, h]^3` with `h = 0.5 aabb_scale / 0.33`; [`ngp_box_from`] of
/// those.
///
/// Errors: [`Error::Camera`] for an `aabb_scale` that is negative or not finite.
///
/// ```
/// let b = scene::ngp_box(1.0)?;
/// assert!((b.max()[0] - 1.5151515).abs() < 1e-6 && b.min() == [-b.max()[0]; 3]);
/// # Ok::<(), scene::Error>(())
/// ```
pub fn ngp_box(aabb_scale: f32) -> Result<Aabb> {
    ngp_box_from(aabb_scale, NGP_SCALE, [NGP_OFFSET; 3])
}

/// instant-ngp's scene box in the file's world units for a transforms file's `aabb_scale`,
/// `scale` and `offset`: instant-ngp maps a file point `x` to `x * scale + offset` (per axis,
/// in the file's axes, before it cycles them) and bounds the scene by its unit cube `[0, 1]^3`
/// grown by `aabb_scale` about `(0.5, 0.5, 0.5)`. In the file's units that is the cube centred
/// at `(0.5 - offset) / scale` with half side `0.5 aabb_scale / scale`.
///
/// Errors: [`Error::Camera`] for a `scale` that is not finite and > 0, an `offset` that is not
/// finite, an `aabb_scale` that is negative or not finite, or a box that overflows `f32`.
///
/// ```
/// // scale 0.5, offset (0.5, 0, 1): centre ((0.5 - 0.5) / 0.5, (0.5 - 0) / 0.5, (0.5 - 1) / 0.5)
/// // = (0, 1, -1), half side 0.5 * 2 / 0.5 = 2.
/// let b = scene::ngp_box_from(2.0, 0.5, [0.5, 0.0, 1.0])?;
/// assert_eq!((b.min(), b.max()), ([-2.0, -1.0, -3.0], [2.0, 3.0, 1.0]));
/// assert_eq!(scene::ngp_box_from(1.0, scene::NGP_SCALE, [0.5; 3])?, scene::ngp_box(1.0)?);
/// assert!(scene::ngp_box_from(1.0, 0.0, [0.5; 3]).is_err());
/// # Ok::<(), scene::Error>(())
/// ```
pub fn ngp_box_from(aabb_scale: f32, scale: f32, offset: [f32; 3]) -> Result<Aabb> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::Camera(camera::Error::InvalidScale(scale)));
    }
    if let Some(index) = offset.iter().position(|o| !o.is_finite()) {
        return Err(Error::Camera(camera::Error::NonFinite {
            name: "offset",
            index,
            value: offset[index],
        }));
    }
    let s = f64::from(scale);
    let h = 0.5 * f64::from(aabb_scale) / s;
    let c = offset.map(|o| (0.5 - f64::from(o)) / s);
    Aabb::new(c.map(|c| (c - h) as f32), c.map(|c| (c + h) as f32)).map_err(Error::Camera)
}

/// Loads an instant-ngp / nerfstudio dataset: `path` is its `transforms.json` or the folder
/// holding it.
///
/// What is read (any other key is ignored):
/// - `frames`: the views, in file order (instant-ngp sorts them by `file_path` first; this
///   loader does not). Of each frame: `file_path`, `transform_matrix`, whether it carries
///   `sharpness`, and its own camera keys (below).
/// - `n_frames` (a non-negative integer): only the first `n_frames` frames are kept, before
///   the pruned frames are left out, as instant-ngp does.
/// - Camera keys, at the top level and/or in each frame, a frame's own value overriding the
///   top level's for that frame (instant-ngp's per-frame override; nerfstudio writes them per
///   frame):
///   - Focal length: `fl_x`, `fl_y` (pixels), or `camera_angle_x` / `camera_angle_y`
///     (`fl = 0.5 size / tan(0.5 angle)`). On each axis `fl_*` wins over the angle of the same
///     object, and a frame's own (either) over the default: the top level's, or when the top
///     level states no focal length, the first frame's that states one. A view missing one of
///     the pair copies the other, as instant-ngp does.
///   - `cx`, `cy` (default: the image centre) and distortion `k1, k2, p1, p2` (default 0,
///     undistorted per ray: [`Split::rays`]): the frame's own, else the top level's, else the
///     default. Non-zero `k3`, `k4` and a `camera_model` other than `OPENCV`, `PINHOLE`,
///     `SIMPLE_PINHOLE` are refused wherever they sit.
///   - `w`, `h`: the top level's, else the first frame's that states them, else the first
///     image's size; one size for all frames ([`Error::PerFrameIntrinsics`] for a frame that
///     states another).
///
///   When the views' cameras differ, each keeps its own ([`Split::with_view_cameras`],
///   [`Split::view_camera`]); [`Split::intrinsics`] is then the first view's. With
///   `downscale = f`, the images are area-averaged over `f x f` blocks and `fl, cx, cy, w, h`
///   are divided by `f`.
/// - Poses: `transform_matrix` (4x4 or 3x4, OpenGL camera-to-world) converted to OpenCV with
///   [`Pose::opengl_to_opencv`].
/// - `file_path` is relative to the json's folder (`\` separators of a file written on Windows
///   are read as `/`); without an image extension, `.png`, `.jpg`, `.jpeg` are tried. Images are
///   RGB or RGBA (composited on `options.background`) and all `w x h`.
/// - Pruned captures: frames that carry `sharpness` and whose image is missing are left out,
///   as instant-ngp's loader does (its capture script drops blurry photos after solving the
///   poses), with one note saying how many and naming the first; a missing image of a frame
///   without `sharpness` is [`Error::MissingImage`].
/// - Val: every `options.holdout_every`-th frame ([`holdout_split`]); `max_frames` then limits
///   each split to its first frames.
/// - Scene box: `aabb_scale` (default 1), `scale` (default [`NGP_SCALE`]) and `offset` (a
///   number or a 3-array, default 0.5), or `aabb` = `[[min x, min y, min z], [max x, max y,
///   max z]]`, which sets `scale = 1 / (its longest side)` and `offset = 0.5 - centre * scale`
///   (overriding `scale` and `offset`, as instant-ngp does): the box is [`ngp_box_from`] of
///   them, stored in [`Dataset::aabb`] (and `aabb_scale` in [`Dataset::aabb_scale`]). Bounds
///   from all cameras (train and val) and the box: `far` = the largest distance from a camera
///   centre to a box corner (every box point is within `far` of every camera), `near` = the
///   smallest distance from a camera centre to the box, but at least [`NEAR_FLOOR_FRACTION`]
///   `* far` (a camera inside the box is at distance 0). No test poses.
///
/// Errors name the file: [`Error::Io`], [`Error::Json`], [`Error::NonFiniteJson`] (a `NaN`
/// pose), [`Error::Field`] (a missing or mistyped field, named as it sits: `fl_x` or
/// `frames[3].fl_x`; `w`, `h` not positive integers, `fl <= 0`, an angle outside `(0, pi)`,
/// `n_frames` not a non-negative integer, `scale <= 0`, an `aabb` with `min >= max`, ...),
/// [`Error::PerFrameIntrinsics`] (frames of different sizes), [`Error::Pose`],
/// [`Error::Distortion`], [`Error::Intrinsics`], [`Error::MissingImage`], [`Error::Image`],
/// [`Error::ImageSize`], [`Error::EmptySplit`], [`Error::InvalidDownscale`].
pub fn load_ngp(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Dataset> {
    let path = path.as_ref();
    let json = if path.is_dir() {
        path.join("transforms.json")
    } else {
        path.to_path_buf()
    };
    let set = load_frames(&json, options)?;
    let aabb = set.aabb;
    let (near, far) = box_bounds(&aabb, set.centers.iter().copied());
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
    /// The scene box ([`ngp_box_from`] of `aabb_scale`, `scale`, `offset` / `aabb`).
    pub aabb: Aabb,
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
    let mut frames: Vec<&Map<String, Value>> = frames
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
    // instant-ngp: `frames.resize(min(frames.size(), n_frames))`, before the pruning.
    if let Some(n) = n_frames(json, top)? {
        if n == 0 {
            return Err(Error::EmptySplit {
                path: json.to_path_buf(),
                split: "frames (n_frames = 0 keeps none)".into(),
            });
        }
        frames.truncate(n);
    }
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
    let (train_idx, val_idx) = split_indices(frames.len(), options, json)?;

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
    if !w.is_multiple_of(factor) || !h.is_multiple_of(factor) {
        return Err(Error::ImageSize {
            path: json.to_path_buf(),
            width: w,
            height: h,
            reason: format!("not divisible by the downscale factor {factor}"),
        });
    }
    // Every kept frame's camera (a bad one is an error even when max_frames leaves it out, as
    // its pose is).
    let cameras = (0..frames.len())
        .map(|view| params.camera(json, view, w, h, factor))
        .collect::<Result<Vec<_>>>()?;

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
        let frames: Vec<_> = files.into_iter().zip(conversions).collect();
        notes
            .lock()
            .expect("not poisoned")
            .extend(conversion_notes(json, &frames));
        capture_split(idx, &poses, &cameras, images, json)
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
        aabb: params.aabb,
        notes: notes.into_inner().expect("not poisoned"),
    })
}

/// The top level's `n_frames`: `None` when absent or null, else a non-negative integer.
fn n_frames(json: &Path, top: &Map<String, Value>) -> Result<Option<usize>> {
    let bad = |v: &Value| Error::Field {
        path: json.to_path_buf(),
        key: "n_frames".into(),
        reason: format!("must be a non-negative integer, got {}", brief(v)),
    };
    match top.get("n_frames") {
        None | Some(Value::Null) => Ok(None),
        Some(v @ Value::Number(n)) => match (n.as_u64(), n.as_f64()) {
            (Some(u), _) => Ok(Some(usize::try_from(u).unwrap_or(usize::MAX))),
            // 3.0: an integer written as a float (instant-ngp casts it to size_t).
            (None, Some(f)) if f >= 0.0 && f.fract() == 0.0 => Ok(Some(f as usize)),
            _ => Err(bad(v)),
        },
        Some(v) => Err(bad(v)),
    }
}

/// A focal length as an object states it: in pixels (`fl_x`) or as a field of view in radians
/// (`camera_angle_x`).
#[derive(Debug, Clone, Copy)]
enum Focal {
    Pixels(f64),
    Angle(f64),
}

impl Focal {
    /// In pixels, for an image `size` pixels along its axis.
    fn pixels(self, size: u32) -> f64 {
        match self {
            Focal::Pixels(f) => f,
            Focal::Angle(a) => 0.5 * size as f64 / (0.5 * a).tan(),
        }
    }
}

/// The camera keys of one JSON object (the top level or a frame), each checked where it sits.
#[derive(Debug, Clone, Copy, Default)]
struct CameraKeys {
    fl_x: Option<f64>,
    fl_y: Option<f64>,
    angle_x: Option<f64>,
    angle_y: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    w: Option<u32>,
    h: Option<u32>,
    k: [Option<f64>; 4],
}

impl CameraKeys {
    /// Reads and checks the camera keys of `obj`; `prefix` is how errors locate it (`""` for
    /// the top level, `"frames[3]."` for a frame).
    fn read(json: &Path, obj: &Map<String, Value>, prefix: &str) -> Result<Self> {
        let name = |key: &str| format!("{prefix}{key}");
        let field = |key: &str, reason: String| Error::Field {
            path: json.to_path_buf(),
            key: name(key),
            reason,
        };
        let get = |key: &str| number(json, obj, key, &name(key));
        let mut keys = CameraKeys::default();
        for (key, slot) in [("fl_x", &mut keys.fl_x), ("fl_y", &mut keys.fl_y)] {
            *slot = get(key)?;
            if let Some(v) = *slot {
                if !(v.is_finite() && v > 0.0) {
                    return Err(field(key, format!("must be finite and > 0, got {v}")));
                }
            }
        }
        for (key, slot) in [
            ("camera_angle_x", &mut keys.angle_x),
            ("camera_angle_y", &mut keys.angle_y),
        ] {
            *slot = get(key)?;
            if let Some(v) = *slot {
                if !(v > 0.0 && v < std::f64::consts::PI) {
                    return Err(field(key, format!("must be in (0, pi) radians, got {v}")));
                }
            }
        }
        for (key, slot) in [("cx", &mut keys.cx), ("cy", &mut keys.cy)] {
            *slot = get(key)?;
            if let Some(v) = *slot {
                if !v.is_finite() {
                    return Err(field(key, format!("must be finite, got {v}")));
                }
            }
        }
        for (key, slot) in [("w", &mut keys.w), ("h", &mut keys.h)] {
            *slot = match get(key)? {
                None => None,
                Some(v) if v >= 1.0 && v <= u32::MAX as f64 && v.fract() == 0.0 => Some(v as u32),
                Some(v) => {
                    return Err(field(key, format!("must be a positive integer, got {v}")));
                }
            };
        }
        for (slot, key) in keys.k.iter_mut().zip(["k1", "k2", "p1", "p2"]) {
            *slot = get(key)?;
        }
        for key in ["k3", "k4"] {
            if let Some(v) = get(key)? {
                if v != 0.0 {
                    return Err(field(
                        key,
                        format!("= {v}: only the k1, k2, p1, p2 distortion model is supported"),
                    ));
                }
            }
        }
        if let Some(m) = obj.get("camera_model") {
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
        Ok(keys)
    }

    /// The focal length along x as this object states it: `fl_x`, else `camera_angle_x`.
    fn focal_x(&self) -> Option<Focal> {
        self.fl_x
            .map(Focal::Pixels)
            .or(self.angle_x.map(Focal::Angle))
    }

    /// The focal length along y: `fl_y`, else `camera_angle_y`.
    fn focal_y(&self) -> Option<Focal> {
        self.fl_y
            .map(Focal::Pixels)
            .or(self.angle_y.map(Focal::Angle))
    }
}

/// One frame's camera as resolved (its own keys over the defaults), at full resolution.
#[derive(Debug, Clone, Copy)]
struct FrameCamera {
    x: Option<Focal>,
    y: Option<Focal>,
    cx: Option<f64>,
    cy: Option<f64>,
    distortion: Distortion,
}

/// The camera parameters of a transforms file, checked: one camera per kept frame, one size,
/// and the scene box.
struct Params {
    w: Option<u32>,
    h: Option<u32>,
    /// One per kept frame, in their order.
    frames: Vec<FrameCamera>,
    aabb_scale: f32,
    aabb: Aabb,
}

impl Params {
    fn resolve(json: &Path, top: &Map<String, Value>, frames: &[Frame<'_>]) -> Result<Self> {
        let field = |key: &str, reason: String| Error::Field {
            path: json.to_path_buf(),
            key: key.to_owned(),
            reason,
        };
        let global = CameraKeys::read(json, top, "")?;
        let own = frames
            .iter()
            .map(|&(i, f)| CameraKeys::read(json, f, &format!("frames[{i}].")))
            .collect::<Result<Vec<_>>>()?;
        // The focal length a frame without its own takes: the top level's (both axes), else
        // the first frame's that states one (nerfstudio writes them per frame).
        let has_focal = |k: &&CameraKeys| k.focal_x().or(k.focal_y()).is_some();
        let Some(focal) = std::iter::once(&global).chain(&own).find(has_focal) else {
            return Err(field(
                "fl_x",
                "is missing, and so are fl_y, camera_angle_x and camera_angle_y".into(),
            ));
        };
        let (x, y) = (focal.focal_x(), focal.focal_y());
        // One size for all frames: the top level's, else the first frame's that states it.
        let mut size = [None; 2];
        for (slot, key) in size.iter_mut().zip(["w", "h"]) {
            let get = |k: &CameraKeys| if key == "w" { k.w } else { k.h };
            let g = get(&global).or_else(|| own.iter().find_map(get));
            for (&(i, _), k) in frames.iter().zip(&own) {
                if let (Some(v), Some(g)) = (get(k), g) {
                    if v != g {
                        return Err(Error::PerFrameIntrinsics {
                            path: json.to_path_buf(),
                            frame: i,
                            key,
                            value: v.into(),
                            global: g.into(),
                        });
                    }
                }
            }
            *slot = g;
        }
        let [w, h] = size;
        // cx, cy, k1, k2, p1, p2: the frame's own, else the top level's, else their defaults
        // (the image centre, 0), as instant-ngp reads them.
        let frames = own
            .iter()
            .map(|k| {
                let c = |j: usize| k.k[j].or(global.k[j]).unwrap_or(0.0) as f32;
                let distortion = Distortion::new(c(0), c(1), c(2), c(3)).map_err(|source| {
                    Error::Distortion {
                        path: json.to_path_buf(),
                        source,
                    }
                })?;
                Ok(FrameCamera {
                    x: k.focal_x().or(x),
                    y: k.focal_y().or(y),
                    cx: k.cx.or(global.cx),
                    cy: k.cy.or(global.cy),
                    distortion,
                })
            })
            .collect::<Result<Vec<_>>>()?;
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
        let (scale, offset, from) = scale_and_offset(json, top)?;
        let aabb = ngp_box_from(aabb_scale, scale, offset).map_err(|e| {
            field(
                from,
                format!(
                    "gives no usable scene box (aabb_scale {aabb_scale}, scale {scale}, \
                     offset {offset:?}): {e}"
                ),
            )
        })?;
        Ok(Self {
            w,
            h,
            frames,
            aabb_scale,
            aabb,
        })
    }

    /// View `view`'s camera at full size `w x h`, then divided by `factor` (which divides
    /// both).
    fn camera(&self, json: &Path, view: usize, w: u32, h: u32, factor: u32) -> Result<ViewCamera> {
        let c = &self.frames[view];
        let fx = c.x.map(|f| f.pixels(w));
        let fy = c.y.map(|f| f.pixels(h));
        // At least one exists (checked in `resolve`).
        let (fx, fy) = match (fx, fy) {
            (Some(x), Some(y)) => (x, y),
            (Some(x), None) => (x, x),
            (None, Some(y)) => (y, y),
            (None, None) => unreachable!("resolve checks that a focal length is given"),
        };
        let cx = c.cx.unwrap_or(0.5 * w as f64);
        let cy = c.cy.unwrap_or(0.5 * h as f64);
        let f = factor as f64;
        let intrinsics = Intrinsics::new(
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
        })?;
        Ok(ViewCamera {
            intrinsics,
            distortion: Some(c.distortion),
        })
    }
}

/// instant-ngp's `scale` and `offset` of the top level (defaults [`NGP_SCALE`] and 0.5), or
/// those its `aabb` sets (`scale = 1 / longest side`, `offset = 0.5 - centre * scale`), with
/// the key they came from (for errors about the box they make).
fn scale_and_offset(
    json: &Path,
    top: &Map<String, Value>,
) -> Result<(f32, [f32; 3], &'static str)> {
    let field = |key: &str, reason: String| Error::Field {
        path: json.to_path_buf(),
        key: key.to_owned(),
        reason,
    };
    let mut from = "aabb_scale";
    let mut scale = NGP_SCALE;
    if let Some(s) = number(json, top, "scale", "scale")? {
        if !(s.is_finite() && s > 0.0 && (s as f32).is_finite() && s as f32 > 0.0) {
            return Err(field("scale", format!("must be finite and > 0, got {s}")));
        }
        scale = s as f32;
        from = "scale";
    }
    let mut offset = [NGP_OFFSET; 3];
    match top.get("offset") {
        None | Some(Value::Null) => {}
        Some(v) => {
            let bad = || {
                field(
                    "offset",
                    format!(
                        "must be a finite number or an array of 3 finite numbers, got {}",
                        brief(v)
                    ),
                )
            };
            let finite = |x: &Value| {
                x.as_f64()
                    .map(|x| x as f32)
                    .filter(|x| x.is_finite())
                    .ok_or_else(bad)
            };
            offset = match v {
                Value::Number(_) => [finite(v)?; 3],
                Value::Array(a) if a.len() == 3 => [finite(&a[0])?, finite(&a[1])?, finite(&a[2])?],
                _ => return Err(bad()),
            };
            from = "offset";
        }
    }
    if let Some(v) = top.get("aabb").filter(|v| !v.is_null()) {
        let bad = |why: &str| {
            field(
                "aabb",
                format!(
                    "must be [[min x, min y, min z], [max x, max y, max z]] of finite numbers \
                     with min < max on every axis{why}, got {}",
                    brief(v)
                ),
            )
        };
        let corner = |c: &Value| -> Result<[f64; 3]> {
            let c = c
                .as_array()
                .filter(|c| c.len() == 3)
                .ok_or_else(|| bad(""))?;
            let mut out = [0.0; 3];
            for (o, x) in out.iter_mut().zip(c) {
                *o = x
                    .as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| bad(""))?;
            }
            Ok(out)
        };
        let corners = v
            .as_array()
            .filter(|a| a.len() == 2)
            .ok_or_else(|| bad(""))?;
        let (min, max) = (corner(&corners[0])?, corner(&corners[1])?);
        if let Some(axis) = (0..3).find(|&a| min[a] >= max[a]) {
            return Err(bad(&format!(" (not so on axis {axis})")));
        }
        let length = (0..3).map(|a| max[a] - min[a]).fold(0.0, f64::max);
        let s = 1.0 / length;
        let o: [f64; 3] = std::array::from_fn(|a| 0.5 - 0.5 * (min[a] + max[a]) * s);
        if !((s as f32).is_finite() && s as f32 > 0.0 && o.iter().all(|o| (*o as f32).is_finite()))
        {
            return Err(bad(" (and a side between 1e-38 and 1e38)"));
        }
        scale = s as f32;
        offset = o.map(|o| o as f32);
        from = "aabb";
    }
    Ok((scale, offset, from))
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
