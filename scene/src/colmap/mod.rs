//! COLMAP reconstructions: a folder with `images/` and a sparse model in `sparse/0/` (or
//! `sparse/`), binary or text, as nerfstudio, 3DGS and most tutorials take them.
//!
//! # From COLMAP's frame to the scene's
//! COLMAP stores each image's world-to-camera pose `x_cam = R(q) x + t` with OpenCV camera
//! axes (+x right, +y down, +z forward), the project's own, so the camera-to-world pose is
//! `[R^T | -R^T t]`. Its world frame is arbitrary (the first image's camera, in an arbitrary
//! unit), so the scene is then moved into a canonical frame:
//! 1. **up**: the mean of the cameras' up vectors (`-y` of each camera) is rotated onto +z,
//!    as instant-ngp's `colmap2nerf.py` does; people hold cameras roughly upright, so this
//!    puts the ground below and makes orbits and the viewer (+z up) sensible;
//! 2. **centre and scale from the sparse points**: per axis, the 1st and 99th percentiles of
//!    the points (outliers, a few points on a far wall or in the sky, are dropped) bound the
//!    scene; its centre moves to the origin and its largest half-side is scaled to 1. The points
//!    are what the photos agree on, so they, not the cameras, say where the content is; the
//!    cameras can sit anywhere around it.
//! 3. **box**: that percentile box grown by [`BOX_MARGIN`] on each side becomes
//!    [`Dataset::aabb`]; `near`/`far` come from the cameras and the box as for instant-ngp data.

mod model;

use std::path::{Path, PathBuf};

use camera::{Aabb, Distortion, Intrinsics, Pose};
use rayon::prelude::*;

pub use model::{
    parse_cameras_bin, parse_cameras_txt, parse_images_bin, parse_images_txt, parse_points_bin,
    parse_points_txt, CameraModel, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint, ModelFiles,
};

use crate::dataset::{capture_split, Dataset, Split, ViewCamera};
use crate::decode::{conversion_notes, decode_image, image_dimensions};
use crate::error::{Error, Result};
use crate::image_ops::rgb_and_transparency;
use crate::ngp::{box_bounds, split_indices};
use crate::options::LoadOptions;

/// The fraction of the points' box added on each side for the scene box.
pub const BOX_MARGIN: f64 = 0.1;

/// The folder of the sparse model under a capture folder `dir`: `sparse/0/` or `sparse/` with
/// `cameras.bin` or `cameras.txt`, or `dir` itself when it holds them. `None` when there is
/// none.
pub fn colmap_model_dir(dir: &Path) -> Option<PathBuf> {
    [dir.join("sparse").join("0"), dir.join("sparse")]
        .into_iter()
        .find(|d| ModelFiles::find(d).is_some())
}

/// The sizes of a capture's cameras and photos, before anything is decoded: what the automatic
/// working resolution is chosen from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhotoSize {
    /// Width of the photos on disk (the first image's).
    pub width: u32,
    /// Height.
    pub height: u32,
}

/// Loads a COLMAP capture: `dir` holds `images/` and `sparse/0/` or `sparse/`
/// ([`colmap_model_dir`]).
///
/// - Images are taken in natural name order (`2.jpg` before `10.jpg`), the order a capture
///   was taken in; every `options.holdout_every`-th goes to val ([`crate::holdout_split`]).
/// - With `options.downscale = N > 1`, photos come from `images_N/` when that folder exists
///   (already downscaled by COLMAP's or nerfstudio's tools), else from `images/` averaged over
///   `N x N` blocks.
/// - When the photos are smaller (or larger) than their cameras by one factor per axis that
///   agrees to within a pixel (`images_N/`, or a resized copy), the intrinsics are scaled with a
///   note; another size is refused naming the image. All photos must have one size.
/// - Camera models: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV (distortion `k1, k2,
///   p1, p2` undistorted per ray, [`camera::Distortion`]); each image keeps its own camera
///   ([`Split::with_view_cameras`]).
/// - The frame: see the module's docs.
///
/// Errors: [`Error::UnknownLayout`] (no model), [`Error::Io`], [`Error::Colmap`] (a malformed
/// file, an image whose camera is missing, a photo that is missing), [`Error::ImageSize`],
/// [`Error::Image`], [`Error::EmptySplit`], [`Error::InvalidDownscale`].
pub fn load_colmap(dir: impl AsRef<Path>, options: &LoadOptions) -> Result<Dataset> {
    let dir = dir.as_ref();
    let factor = options.downscale;
    if factor == 0 {
        return Err(Error::InvalidDownscale(factor));
    }
    let (files, model) = read_model(dir)?;
    let (folder, area) = image_folder(dir, factor);
    let mut images = model.images.clone();
    if images.is_empty() {
        return Err(Error::EmptySplit {
            path: files.images.clone(),
            split: "images".into(),
        });
    }
    images.sort_by(|a, b| natural_cmp(&a.name, &b.name));
    let mut photos = Vec::with_capacity(images.len());
    for im in &images {
        if !model.cameras.contains_key(&im.camera_id) {
            return Err(Error::Colmap {
                path: files.images.clone(),
                reason: format!(
                    "image {} ({}) uses camera {}, which {} does not hold",
                    im.id,
                    im.name,
                    im.camera_id,
                    files.cameras.display()
                ),
            });
        }
        let photo = folder.join(&im.name);
        if !photo.is_file() {
            return Err(Error::Colmap {
                path: files.images.clone(),
                reason: format!(
                    "image {} is {}, but {} does not exist",
                    im.id,
                    im.name,
                    photo.display()
                ),
            });
        }
        photos.push(photo);
    }
    let sizes = photos
        .par_iter()
        .map(|p| image_dimensions(p))
        .collect::<Vec<_>>()
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    let (pw, ph) = sizes[0];
    if let Some(i) = sizes.iter().position(|&s| s != (pw, ph)) {
        return Err(Error::ImageSize {
            path: photos[i].clone(),
            width: sizes[i].0,
            height: sizes[i].1,
            reason: format!(
                "but {} is {pw}x{ph} (all photos must have one size)",
                photos[0].display()
            ),
        });
    }
    if !pw.is_multiple_of(area) || !ph.is_multiple_of(area) {
        return Err(Error::ImageSize {
            path: photos[0].clone(),
            width: pw,
            height: ph,
            reason: format!("not divisible by the downscale factor {area}"),
        });
    }
    let mut notes = Vec::new();
    let mut cameras = Vec::with_capacity(images.len());
    let mut scaled = None;
    for (im, photo) in images.iter().zip(&photos) {
        let cam = &model.cameras[&im.camera_id];
        let (sx, sy) = photo_scale(cam, (pw, ph)).ok_or_else(|| Error::ImageSize {
            path: photo.clone(),
            width: pw,
            height: ph,
            reason: format!(
                "but its camera {} in {} is {}x{}, and that is not one scale of it",
                im.camera_id,
                files.cameras.display(),
                cam.width,
                cam.height
            ),
        })?;
        if (sx, sy) != (1.0, 1.0) && scaled.is_none() {
            scaled = Some((sx, cam.width, cam.height));
        }
        cameras.push(view_camera(
            &files.cameras,
            im.camera_id,
            cam,
            sx,
            sy,
            area,
            (pw, ph),
        )?);
    }
    if let Some((s, cw, ch)) = scaled {
        notes.push(format!(
            "{}: the photos in {} are {pw}x{ph}, {s:.4} of the {cw}x{ch} the cameras describe; \
             the intrinsics are scaled to match",
            files.cameras.display(),
            folder.display()
        ));
    }
    let poses = images
        .iter()
        .map(|im| world_pose(&files.images, im))
        .collect::<Result<Vec<_>>>()?;
    let frame = Frame::fit(&poses, &model.points).ok_or_else(|| Error::Colmap {
        path: files.points.clone(),
        reason: "holds no points: the scene's box is made from them".into(),
    })?;
    let poses = poses
        .iter()
        .zip(&images)
        .map(|(p, im)| {
            frame.pose(p).map_err(|source| Error::Pose {
                path: files.images.clone(),
                what: format!("image {}", im.name),
                index: im.id as usize,
                source,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let aabb = frame.aabb;
    let (train_idx, val_idx) = split_indices(images.len(), options, &files.images)?;
    let notes = std::sync::Mutex::new(notes);
    let load_split = |idx: &[usize]| -> Result<Split> {
        let loaded = idx
            .par_iter()
            .map(|&i| {
                let d = decode_image(&photos[i])?;
                let conv = d.conversion(options.background);
                let alpha = d.format.has_alpha();
                Ok((
                    rgb_and_transparency(&d.rgba, alpha, options.background, area),
                    conv,
                ))
            })
            .collect::<Vec<Result<_>>>()
            .into_iter()
            .collect::<Result<Vec<_>>>()?;
        let (pixels, conv): (Vec<_>, Vec<_>) = loaded.into_iter().unzip();
        let frames: Vec<_> = idx.iter().map(|&i| photos[i].clone()).zip(conv).collect();
        notes
            .lock()
            .expect("not poisoned")
            .extend(conversion_notes(&files.images, &frames));
        capture_split(idx, &poses, &cameras, pixels, &files.cameras)
    };
    let train = load_split(&train_idx)?;
    let val = if val_idx.is_empty() {
        None
    } else {
        Some(load_split(&val_idx)?)
    };
    let centres = train_idx.iter().chain(&val_idx).map(|&i| poses[i].origin());
    let (near, far) = box_bounds(&aabb, centres);
    Ok(Dataset {
        train,
        val,
        test_poses: Vec::new(),
        near,
        far,
        background: options.background,
        aabb: Some(aabb),
        aabb_scale: None,
        notes: notes.into_inner().expect("not poisoned"),
    })
}

/// The size of the photos of the COLMAP capture at `dir` (the first image's, from its header),
/// and the folder they would be read from with `downscale`.
///
/// Errors: as [`load_colmap`] for the model and the first photo.
pub fn colmap_photo_size(dir: &Path, downscale: u32) -> Result<PhotoSize> {
    let (files, model) = read_model(dir)?;
    let first = model
        .images
        .iter()
        .min_by(|a, b| natural_cmp(&a.name, &b.name))
        .ok_or_else(|| Error::EmptySplit {
            path: files.images.clone(),
            split: "images".into(),
        })?;
    let (folder, _) = image_folder(dir, downscale.max(1));
    let (width, height) = image_dimensions(&folder.join(&first.name))?;
    Ok(PhotoSize { width, height })
}

/// The model files of the capture at `dir` and the model they hold.
fn read_model(dir: &Path) -> Result<(ModelFiles, ColmapModel)> {
    let model_dir = colmap_model_dir(dir).ok_or_else(|| Error::UnknownLayout {
        path: dir.to_path_buf(),
        reason: "holds no COLMAP model (sparse/0/cameras.bin or .txt)".into(),
    })?;
    let files = ModelFiles::find(&model_dir).expect("colmap_model_dir found it");
    let model = ColmapModel::read(&files)?;
    Ok((files, model))
}

/// The photo folder for `factor` and the area downscale still to apply: `images_N/` as it is
/// when it exists, else `images/` averaged by `N`.
fn image_folder(dir: &Path, factor: u32) -> (PathBuf, u32) {
    let pre = dir.join(format!("images_{factor}"));
    if factor > 1 && pre.is_dir() {
        (pre, 1)
    } else {
        (dir.join("images"), factor)
    }
}

/// The factors `(sx, sy)` from a camera's size to the photo's, when one factor per axis fits
/// both within a pixel of rounding (`1.0` exactly when the sizes are equal).
fn photo_scale(cam: &ColmapCamera, (pw, ph): (u32, u32)) -> Option<(f64, f64)> {
    let (cw, ch) = (cam.width as f64, cam.height as f64);
    if (cam.width, cam.height) == (pw as u64, ph as u64) {
        return Some((1.0, 1.0));
    }
    let (sx, sy) = (pw as f64 / cw, ph as f64 / ch);
    // The other axis at the first axis's scale lands within a pixel of the photo's size.
    let uniform = (sx * ch - ph as f64).abs() <= 1.0 && (sy * cw - pw as f64).abs() <= 1.0;
    uniform.then_some((sx, sy))
}

/// A camera at the photo's scale `(sx, sy)` and then averaged by `area`, with its distortion.
fn view_camera(
    cameras: &Path,
    id: u32,
    cam: &ColmapCamera,
    sx: f64,
    sy: f64,
    area: u32,
    (pw, ph): (u32, u32),
) -> Result<ViewCamera> {
    let p = &cam.params;
    let (fx, fy, cx, cy, k) = match cam.model {
        CameraModel::SimplePinhole => (p[0], p[0], p[1], p[2], [0.0; 4]),
        CameraModel::Pinhole => (p[0], p[1], p[2], p[3], [0.0; 4]),
        CameraModel::SimpleRadial => (p[0], p[0], p[1], p[2], [p[3], 0.0, 0.0, 0.0]),
        CameraModel::Radial => (p[0], p[0], p[1], p[2], [p[3], p[4], 0.0, 0.0]),
        CameraModel::Opencv => (p[0], p[1], p[2], p[3], [p[4], p[5], p[6], p[7]]),
    };
    let a = area as f64;
    let intrinsics = Intrinsics::new(
        (fx * sx / a) as f32,
        (fy * sy / a) as f32,
        (cx * sx / a) as f32,
        (cy * sy / a) as f32,
        pw / area,
        ph / area,
    )
    .map_err(|source| Error::Intrinsics {
        path: cameras.to_path_buf(),
        source,
    })?;
    let k = k.map(|v| v as f32);
    let distortion = Distortion::new(k[0], k[1], k[2], k[3]).map_err(|source| Error::Colmap {
        path: cameras.to_path_buf(),
        reason: format!("camera {id}: distortion {k:?} unusable: {source}"),
    })?;
    Ok(ViewCamera {
        intrinsics,
        distortion: (!distortion.is_identity()).then_some(distortion),
    })
}

/// An image's camera-to-world pose in COLMAP's world frame: `[R^T | -R^T t]`.
fn world_pose(images: &Path, im: &ColmapImage) -> Result<[[f64; 4]; 4]> {
    let r = camera::rotation_from_quaternion(im.qvec).map_err(|source| Error::Pose {
        path: images.to_path_buf(),
        what: format!("image {} ({})", im.id, im.name),
        index: im.id as usize,
        source,
    })?;
    let mut m = [[0.0f64; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[j][i];
        }
        m[i][3] = -(0..3).map(|j| r[j][i] * im.tvec[j]).sum::<f64>();
    }
    m[3][3] = 1.0;
    Ok(m)
}

/// The canonical frame of a capture (module docs): `x' = s (U x - c)`.
struct Frame {
    up: [[f64; 3]; 3],
    centre: [f64; 3],
    scale: f64,
    aabb: Aabb,
}

impl Frame {
    /// The frame of camera-to-world poses `poses` and the sparse points; `None` without points.
    fn fit(poses: &[[[f64; 4]; 4]], points: &[ColmapPoint]) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        let mut up = [0.0f64; 3];
        for m in poses {
            for (a, u) in up.iter_mut().enumerate() {
                *u -= m[a][1];
            }
        }
        let up = rotation_onto_z(up);
        let rotated: Vec<[f64; 3]> = points.iter().map(|p| apply(&up, p.xyz)).collect();
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for a in 0..3 {
            let mut v: Vec<f64> = rotated.iter().map(|p| p[a]).collect();
            v.sort_by(f64::total_cmp);
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
            (lo[a], hi[a]) = (at(0.01), at(0.99));
        }
        let centre: [f64; 3] = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let half = (0..3).map(|a| 0.5 * (hi[a] - lo[a])).fold(0.0, f64::max);
        let scale = if half > 0.0 { 1.0 / half } else { 1.0 };
        let grow = |a: usize| (0.5 * (hi[a] - lo[a]) * (1.0 + 2.0 * BOX_MARGIN)).max(1e-3 / scale);
        let min: [f32; 3] = std::array::from_fn(|a| (-grow(a) * scale) as f32);
        let max: [f32; 3] = std::array::from_fn(|a| (grow(a) * scale) as f32);
        Some(Self {
            up,
            centre,
            scale,
            aabb: Aabb::new(min, max).ok()?,
        })
    }

    fn point(&self, x: [f64; 3]) -> [f64; 3] {
        let y = apply(&self.up, x);
        std::array::from_fn(|a| self.scale * (y[a] - self.centre[a]))
    }

    fn pose(&self, m: &[[f64; 4]; 4]) -> camera::Result<Pose> {
        let c = self.point([m[0][3], m[1][3], m[2][3]]);
        let mut out = [[0.0f64; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = (0..3).map(|k| self.up[i][k] * m[k][j]).sum();
            }
            out[i][3] = c[i];
        }
        out[3][3] = 1.0;
        Pose::from_matrix_f64(out)
    }
}

fn apply(r: &[[f64; 3]; 3], x: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|k| r[i][k] * x[k]).sum())
}

/// The rotation taking the direction `v` onto +z (Rodrigues about `v x z`); the identity for a
/// zero `v`, half a turn about x for `v` along -z.
fn rotation_onto_z(v: [f64; 3]) -> [[f64; 3]; 3] {
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n == 0.0 || !n.is_finite() {
        return id;
    }
    let v = v.map(|x| x / n);
    let c = v[2];
    if c < -1.0 + 1e-12 {
        return [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    }
    // k = v x z = (v1, -v0, 0); R = I + [k]x + [k]x^2 / (1 + c).
    let (kx, ky) = (v[1], -v[0]);
    let k = [[0.0, 0.0, ky], [0.0, 0.0, -kx], [-ky, kx, 0.0]];
    let mut r = id;
    for i in 0..3 {
        for j in 0..3 {
            let k2: f64 = (0..3).map(|m| k[i][m] * k[m][j]).sum();
            r[i][j] += k[i][j] + k2 / (1.0 + c);
        }
    }
    r
}

/// Natural order of file names: runs of digits compare as numbers (`2.jpg < 10.jpg`).
pub(crate) fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return std::cmp::Ordering::Equal,
            (None, _) => return std::cmp::Ordering::Less,
            (_, None) => return std::cmp::Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let da = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let db = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (na, nb) = (&a[..da], &b[..db]);
                let strip = |s: &[u8]| {
                    let z = s.iter().take_while(|&&c| c == b'0').count();
                    s[z..].to_vec()
                };
                let (sa, sb) = (strip(na), strip(nb));
                let ord = sa.len().cmp(&sb.len()).then(sa.cmp(&sb)).then(da.cmp(&db));
                if ord != std::cmp::Ordering::Equal {
                    return ord;
                }
                (a, b) = (&a[da..], &b[db..]);
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                (a, b) = (&a[1..], &b[1..]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_sort_naturally() {
        let mut v = vec![
            "10.jpg",
            "2.jpg",
            "1.jpg",
            "img_010.png",
            "img_9.png",
            "a.jpg",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "1.jpg",
                "2.jpg",
                "10.jpg",
                "a.jpg",
                "img_9.png",
                "img_010.png"
            ]
        );
    }

    #[test]
    fn up_goes_onto_z() {
        for v in [
            [0.0, 0.0, 1.0],
            [1.0, 2.0, -0.5],
            [0.0, 0.0, -3.0],
            [0.0, 1.0, 0.0],
        ] {
            let r = rotation_onto_z(v);
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let z = apply(&r, v.map(|x| x / n));
            assert!(
                (z[2] - 1.0).abs() < 1e-12 && z[0].abs() < 1e-12,
                "{v:?} -> {z:?}"
            );
            // Orthonormal with det +1.
            let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
            assert!((det - 1.0).abs() < 1e-12);
        }
    }
}
