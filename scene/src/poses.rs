//! Camera poses alone from an npz archive (e.g. the course's `c2ws_test` orbit), for rendering
//! novel views.

use std::path::Path;

use camera::Pose;

use crate::error::Result;
use crate::npy::Npz;
use crate::npz::read_poses;

/// Reads the camera-to-world poses stored as array `key` of the npz at `path`: shape
/// `(n, 4, 4)` or `(n, 3, 4)` with `n >= 1`, dtype f8 or f4, in the OpenCV convention (as the
/// course npz stores `c2ws_train`, `c2ws_val` and `c2ws_test`).
///
/// Errors name the file and the array (variants of [`Error`](crate::Error)): `Io` / `Archive`
/// (unreadable or corrupt), `MissingKey` (listing the arrays it does hold), `Npy`, `Dtype`,
/// `Shape` (also for `n = 0`), `Pose` (a non-finite or non-rigid matrix, with its index).
///
/// ```
/// let err = scene::load_poses_npz("/no/such/cameras.npz", "c2ws_test").unwrap_err();
/// assert!(err.to_string().starts_with("/no/such/cameras.npz: cannot read"));
/// ```
pub fn load_poses_npz(path: impl AsRef<Path>, key: &str) -> Result<Vec<Pose>> {
    let npz = Npz::open(path.as_ref())?;
    read_poses(&npz, key, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// A `.npy` file image of an f4 array of `shape` holding `values`.
    fn npy_f4(shape: &[usize], values: &[f32]) -> Vec<u8> {
        let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
        let shape = if dims.len() == 1 {
            format!("({},)", dims[0])
        } else {
            format!("({})", dims.join(", "))
        };
        let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    fn npz(path: &Path, members: &[(&str, Vec<u8>)]) {
        let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
        for (name, bytes) in members {
            zip.start_file(
                format!("{name}.npy"),
                zip::write::SimpleFileOptions::default(),
            )
            .unwrap();
            zip.write_all(bytes).unwrap();
        }
        zip.finish().unwrap();
    }

    #[test]
    fn poses_round_trip_through_an_npz() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cams.npz");
        let poses = Pose::orbit(4.0, 0.5, 3, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        let flat: Vec<f32> = poses
            .iter()
            .flat_map(|p| p.to_matrix().into_iter().flatten())
            .collect();
        npz(&path, &[("c2ws_test", npy_f4(&[3, 4, 4], &flat))]);
        let back = load_poses_npz(&path, "c2ws_test").unwrap();
        assert_eq!(back.len(), 3);
        // f32 values read back exactly; the pose constructor may re-orthonormalise by an ulp.
        for (a, b) in poses.iter().zip(&back) {
            for (x, y) in a
                .to_matrix()
                .iter()
                .flatten()
                .zip(b.to_matrix().iter().flatten())
            {
                approx::assert_abs_diff_eq!(x, y, epsilon = 1e-6);
            }
        }
    }

    #[test]
    fn a_missing_key_a_bad_shape_and_a_nan_pose_name_the_file_and_array() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cams.npz");
        let mut nan = Pose::identity()
            .to_matrix()
            .into_iter()
            .flatten()
            .collect::<Vec<_>>();
        nan[3] = f32::NAN;
        npz(
            &path,
            &[
                ("flat", npy_f4(&[16], &[0.0; 16])),
                ("nan", npy_f4(&[1, 4, 4], &nan)),
            ],
        );
        let shown = path.display().to_string();
        let e = load_poses_npz(&path, "c2ws_test").unwrap_err().to_string();
        assert!(
            e.contains(&shown) && e.contains("c2ws_test") && e.contains("flat"),
            "{e}"
        );
        let e = load_poses_npz(&path, "flat").unwrap_err().to_string();
        assert!(e.contains(&shown) && e.contains("shape [16]"), "{e}");
        let e = load_poses_npz(&path, "nan").unwrap_err().to_string();
        assert!(e.contains(&shown) && e.contains("pose 0 of `nan`"), "{e}");
    }
}
