//! The course's npz layout (`lego_200x200.npz`).

use std::path::Path;

use camera::{Intrinsics, Pose};

use crate::background::Background;
use crate::dataset::{Dataset, Split};
use crate::error::{Error, Result};
use crate::npy::{Array, Data, Npz};

/// Ray bounds of the course's lego scene.
pub const COURSE_NEAR: f32 = 2.0;
/// Ray bounds of the course's lego scene.
pub const COURSE_FAR: f32 = 6.0;

/// Loads the course npz: `images_train` `(n, h, w, 3)` u8 (or f32 in `[0, 1]`), `c2ws_train`
/// `(n, 4, 4)` f64 or f32 (OpenCV camera-to-world), `focal` scalar f64 or f32 (pixels,
/// principal point at the image centre), optional `images_val` with `c2ws_val`, optional
/// `c2ws_test`. Images are composited on black; bounds are [`COURSE_NEAR`], [`COURSE_FAR`].
///
/// Errors name the file and the array: [`Error::Archive`] (truncated or corrupt),
/// [`Error::MissingKey`], [`Error::Dtype`], [`Error::Shape`], [`Error::CountMismatch`],
/// [`Error::Pose`] (with the pose's index), [`Error::Intrinsics`] (focal `<= 0` or not finite).
pub fn load_npz(path: impl AsRef<Path>) -> Result<Dataset> {
    let npz = Npz::open(path.as_ref())?;
    let focal = read_focal(&npz)?;
    let train = read_split(&npz, "train", focal)?;
    let val = if npz.contains("images_val") || npz.contains("c2ws_val") {
        let val = read_split(&npz, "val", focal)?;
        if (val.width(), val.height()) != (train.width(), train.height()) {
            return Err(Error::Shape {
                path: npz.path().to_path_buf(),
                key: "images_val".into(),
                found: vec![val.len(), val.height() as usize, val.width() as usize, 3],
                expected: format!(
                    "(n, {}, {}, 3) like images_train",
                    train.height(),
                    train.width()
                ),
            });
        }
        Some(val)
    } else {
        None
    };
    let test_poses = if npz.contains("c2ws_test") {
        read_poses(&npz, "c2ws_test", 0)?
    } else {
        Vec::new()
    };
    Ok(Dataset {
        train,
        val,
        test_poses,
        near: COURSE_NEAR,
        far: COURSE_FAR,
        background: Background::Black,
        aabb: None,
        aabb_scale: None,
        notes: Vec::new(),
    })
}

fn shape_err(npz: &Npz, key: &str, a: &Array, expected: &str) -> Error {
    Error::Shape {
        path: npz.path().to_path_buf(),
        key: key.to_owned(),
        found: a.shape.clone(),
        expected: expected.to_owned(),
    }
}

fn dtype_err(npz: &Npz, key: &str, a: &Array, expected: &'static str) -> Error {
    Error::Dtype {
        path: npz.path().to_path_buf(),
        key: key.to_owned(),
        found: a.descr.clone(),
        expected,
    }
}

fn read_focal(npz: &Npz) -> Result<f32> {
    let a = npz.array("focal")?;
    if a.shape.iter().product::<usize>() != 1 {
        return Err(shape_err(npz, "focal", &a, "a scalar"));
    }
    match &a.data {
        Data::F64(v) => Ok(v[0] as f32),
        Data::F32(v) => Ok(v[0]),
        Data::U8(_) | Data::Other => Err(dtype_err(npz, "focal", &a, "f8 or f4")),
    }
}

/// The camera-to-world poses of array `key`: shape `(n, 4, 4)` or `(n, 3, 4)` with
/// `n >= at_least`, dtype f8 or f4; each pose checked rigid (errors name the file, the array
/// and the pose's index).
pub(crate) fn read_poses(npz: &Npz, key: &str, at_least: usize) -> Result<Vec<Pose>> {
    let a = npz.array(key)?;
    if a.shape.len() != 3
        || a.shape[0] < at_least
        || a.shape[1..] != [4, 4] && a.shape[1..] != [3, 4]
    {
        let expected = if at_least > 0 {
            format!("(n, 4, 4) or (n, 3, 4) with n >= {at_least}")
        } else {
            "(n, 4, 4) or (n, 3, 4)".to_string()
        };
        return Err(shape_err(npz, key, &a, &expected));
    }
    let m = a.shape[1] * a.shape[2];
    let checked = |index: usize, r: camera::Result<Pose>| {
        r.map_err(|source| Error::Pose {
            path: npz.path().to_path_buf(),
            what: key.to_owned(),
            index,
            source,
        })
    };
    match &a.data {
        Data::F64(v) => v
            .chunks_exact(m)
            .enumerate()
            .map(|(i, c)| checked(i, Pose::from_slice_f64(c)))
            .collect(),
        Data::F32(v) => v
            .chunks_exact(m)
            .enumerate()
            .map(|(i, c)| checked(i, Pose::from_slice(c)))
            .collect(),
        Data::U8(_) | Data::Other => Err(dtype_err(npz, key, &a, "f8 or f4")),
    }
}

fn read_split(npz: &Npz, split: &str, focal: f32) -> Result<Split> {
    let key = format!("images_{split}");
    let a = npz.array(&key)?;
    if a.shape.len() != 4 || a.shape[3] != 3 || a.shape[1] == 0 || a.shape[2] == 0 {
        return Err(shape_err(npz, &key, &a, "(n, h, w, 3)"));
    }
    let (n, h, w) = (a.shape[0], a.shape[1], a.shape[2]);
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(shape_err(npz, &key, &a, "(n, h, w, 3) with h, w < 2^32"));
    };
    let images = match a.data {
        Data::U8(v) => v.into_iter().map(|x| x as f32 / 255.0).collect(),
        Data::F32(v) => {
            if let Some(bad) = v.iter().find(|x| !(0.0..=1.0).contains(*x)) {
                return Err(Error::Npy {
                    path: npz.path().to_path_buf(),
                    key,
                    reason: format!("f4 image values must lie in [0, 1], found {bad}"),
                });
            }
            v
        }
        _ => return Err(dtype_err(npz, &key, &a, "u1 (or f4 in [0, 1])")),
    };
    let poses = read_poses(npz, &format!("c2ws_{split}"), 0)?;
    if poses.len() != n {
        return Err(Error::CountMismatch {
            path: npz.path().to_path_buf(),
            split: split.to_owned(),
            images: n,
            poses: poses.len(),
        });
    }
    let k = Intrinsics::from_focal(focal, w32, h32).map_err(|source| Error::Intrinsics {
        path: npz.path().to_path_buf(),
        source,
    })?;
    Split::new(k, poses, images)
}
