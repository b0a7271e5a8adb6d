//! Camera paths as nerfstudio's viewer exports them (`camera_path.json`), for rendering a
//! video along a path made elsewhere.
//!
//! What is read: `render_width`, `render_height` (pixels, every frame), `camera_type` (only
//! `perspective`; absent counts as perspective), `fps` (optional), and `camera_path`: one
//! entry per frame with `camera_to_world` (16 numbers, a 4x4 matrix row by row, or its 12-number
//! top 3x4; OpenGL axes, camera looking down -z with +y up, as nerfstudio writes it) and `fov`
//! (the vertical field of view in degrees: `f = (render_height / 2) / tan(fov / 2)`, the same
//! focal length along both axes, the principal point at the image centre). `aspect`, the
//! keyframes and the viewer's other fields are not needed. The poses are taken to be in the
//! run's world frame (the dataset's; a path exported by nerfstudio for its own processed copy
//! of a dataset is in that copy's frame, see its `dataparser_transforms.json`).

use std::path::Path;

use camera::{Intrinsics, Pose};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::ngp::read_json;

/// The largest frame a camera path may ask for (pixels a side).
pub const MAX_PATH_SIDE: u32 = 8192;

/// A camera path: every frame's pose (OpenCV axes, like every pose in the project) and
/// intrinsics, one image size for all.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPath {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frames a second, if the file says.
    pub fps: Option<f64>,
    /// Camera-to-world of every frame (OpenCV axes).
    pub poses: Vec<Pose>,
    /// Intrinsics of every frame.
    pub intrinsics: Vec<Intrinsics>,
}

fn field(path: &Path, key: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Field {
        path: path.to_path_buf(),
        key: key.into(),
        reason: reason.into(),
    }
}

/// `render_width` or `render_height`: an integer in `1..=MAX_PATH_SIDE`.
fn side(path: &Path, v: &Value, key: &str) -> Result<u32> {
    let x = v.get(key).ok_or_else(|| field(path, key, "is missing"))?;
    x.as_u64()
        .filter(|&n| (1..=MAX_PATH_SIDE as u64).contains(&n))
        .map(|n| n as u32)
        .ok_or_else(|| {
            field(
                path,
                key,
                format!("must be an integer in 1..={MAX_PATH_SIDE}, got {x}"),
            )
        })
}

/// Reads a nerfstudio `camera_path.json` (see the module docs). Errors name the file and the
/// field (with its frame: `camera_path[3].fov`): unreadable or malformed JSON, NaN in it, a
/// missing or out-of-range size, a camera type other than perspective, no frames, a
/// `camera_to_world` that is not 12 or 16 finite numbers of a rigid transform, a `fov` outside
/// (0, 180) degrees, an `fps` that is not a positive number.
///
/// ```
/// let err = scene::load_camera_path("/no/such/camera_path.json").unwrap_err();
/// assert!(err.to_string().starts_with("/no/such/camera_path.json: cannot read"));
/// ```
pub fn load_camera_path(path: impl AsRef<Path>) -> Result<CameraPath> {
    let path = path.as_ref();
    let v = read_json(path)?;
    if !v.is_object() {
        return Err(field(path, "(top level)", "must be an object"));
    }
    let (width, height) = (
        side(path, &v, "render_width")?,
        side(path, &v, "render_height")?,
    );
    match v.get("camera_type") {
        None => {}
        Some(Value::String(t)) if t == "perspective" => {}
        Some(t) => {
            return Err(field(
                path,
                "camera_type",
                format!("is {t}: only \"perspective\" is supported"),
            ))
        }
    }
    let fps = match v.get("fps") {
        None | Some(Value::Null) => None,
        Some(x) => Some(
            x.as_f64()
                .filter(|f| f.is_finite() && *f > 0.0)
                .ok_or_else(|| field(path, "fps", format!("must be a number > 0, got {x}")))?,
        ),
    };
    let frames = v
        .get("camera_path")
        .ok_or_else(|| field(path, "camera_path", "is missing"))?
        .as_array()
        .ok_or_else(|| field(path, "camera_path", "must be a list of frames"))?;
    if frames.is_empty() {
        return Err(field(path, "camera_path", "holds no frames"));
    }
    let mut poses = Vec::with_capacity(frames.len());
    let mut intrinsics = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let key = |k: &str| format!("camera_path[{i}].{k}");
        let m = f
            .get("camera_to_world")
            .ok_or_else(|| field(path, key("camera_to_world"), "is missing"))?;
        let values: Option<Vec<f64>> = m
            .as_array()
            .map(|a| a.iter().map(Value::as_f64).collect())
            .and_then(|v: Vec<Option<f64>>| v.into_iter().collect());
        let values = values
            .filter(|v| v.len() == 12 || v.len() == 16)
            .ok_or_else(|| {
                field(
                    path,
                    key("camera_to_world"),
                    "must be 16 numbers (a 4x4 matrix row by row) or 12 (its top 3 rows)",
                )
            })?;
        let mut rows = [
            [0.0f64, 0.0, 0.0, 0.0],
            [0.0; 4],
            [0.0; 4],
            [0.0, 0.0, 0.0, 1.0],
        ];
        for (r, row) in rows.iter_mut().take(3).enumerate() {
            row.copy_from_slice(&values[4 * r..4 * r + 4]);
        }
        let gl = Pose::from_matrix_f64(rows).map_err(|e| {
            field(
                path,
                key("camera_to_world"),
                format!("is not a rigid transform: {e}"),
            )
        })?;
        let fov = f
            .get("fov")
            .ok_or_else(|| field(path, key("fov"), "is missing"))?;
        let deg = fov
            .as_f64()
            .filter(|d| *d > 0.0 && *d < 180.0)
            .ok_or_else(|| {
                field(
                    path,
                    key("fov"),
                    format!("must be a vertical field of view in (0, 180) degrees, got {fov}"),
                )
            })?;
        let focal = 0.5 * height as f64 / (0.5 * deg.to_radians()).tan();
        let k = Intrinsics::new(
            focal as f32,
            focal as f32,
            0.5 * width as f32,
            0.5 * height as f32,
            width,
            height,
        )
        .map_err(|e| field(path, key("fov"), format!("gives unusable intrinsics: {e}")))?;
        poses.push(gl.opengl_to_opencv());
        intrinsics.push(k);
    }
    Ok(CameraPath {
        width,
        height,
        fps,
        poses,
        intrinsics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> std::path::PathBuf {
        let p = dir.join("camera_path.json");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn a_viewer_export_reads_as_opencv_poses_with_the_vertical_fov() {
        let dir = tempfile::tempdir().unwrap();
        // A camera at (0, 0, 4) looking at the origin, OpenGL axes: identity rotation (it looks
        // down its -z, which is world -z) -> OpenCV: +z forward = world -z, +y down = world -y.
        let p = write(
            dir.path(),
            r#"{"render_width": 64, "render_height": 32, "fps": 24, "seconds": 1,
                "camera_type": "perspective", "keyframes": [],
                "camera_path": [
                  {"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,4, 0,0,0,1], "fov": 90, "aspect": 2},
                  {"camera_to_world": [1,0,0,1, 0,1,0,0, 0,0,1,4], "fov": 60}
                ]}"#,
        );
        let c = load_camera_path(&p).unwrap();
        assert_eq!((c.width, c.height, c.fps), (64, 32, Some(24.0)));
        assert_eq!(c.poses.len(), 2);
        assert_eq!(c.poses[0].origin(), [0.0, 0.0, 4.0]);
        assert_eq!(c.poses[0].forward(), [0.0, 0.0, -1.0]);
        assert_eq!(c.poses[0].down(), [0.0, -1.0, 0.0]);
        assert_eq!(c.poses[1].origin(), [1.0, 0.0, 4.0]);
        // fov 90: f = 16 / tan(45) = 16; fov 60: 16 / tan(30) = 27.71.
        assert!((c.intrinsics[0].fy() - 16.0).abs() < 1e-4);
        assert!((c.intrinsics[1].fx() - 27.712_812).abs() < 1e-3);
        assert_eq!((c.intrinsics[0].cx(), c.intrinsics[0].cy()), (32.0, 16.0));
    }

    #[test]
    fn broken_paths_are_refused_naming_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let ok = r#"{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,4, 0,0,0,1], "fov": 50}"#;
        let cases = [
            (format!(r#"{{"render_height": 8, "camera_path": [{ok}]}}"#), "`render_width` is missing"),
            (format!(r#"{{"render_width": 0, "render_height": 8, "camera_path": [{ok}]}}"#), "`render_width` must be an integer"),
            (format!(r#"{{"render_width": 8, "render_height": 99999, "camera_path": [{ok}]}}"#), "`render_height`"),
            (r#"{"render_width": 8, "render_height": 8, "camera_path": []}"#.to_string(), "holds no frames"),
            (format!(r#"{{"render_width": 8, "render_height": 8, "camera_type": "fisheye", "camera_path": [{ok}]}}"#), "only \"perspective\""),
            (format!(r#"{{"render_width": 8, "render_height": 8, "fps": -1, "camera_path": [{ok}]}}"#), "`fps`"),
            (r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [1,2,3], "fov": 50}]}"#.to_string(), "camera_path[0].camera_to_world"),
            (r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [2,0,0,0, 0,1,0,0, 0,0,1,4], "fov": 50}]}"#.to_string(), "not a rigid transform"),
            (format!(r#"{{"render_width": 8, "render_height": 8, "camera_path": [{ok}, {{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,4], "fov": 180}}]}}"#), "camera_path[1].fov"),
            (r#"{"render_width": 8, "render_height": 8, "camera_path": [{"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,NaN], "fov": 50}]}"#.to_string(), "NaN"),
            ("[1, 2]".to_string(), "must be an object"),
            ("{".to_string(), "camera_path.json"),
        ];
        for (text, needle) in cases {
            let p = write(dir.path(), &text);
            let e = load_camera_path(&p).unwrap_err().to_string();
            assert!(
                e.contains("camera_path.json") && e.contains(needle),
                "{text}\n -> {e}"
            );
        }
    }
}
