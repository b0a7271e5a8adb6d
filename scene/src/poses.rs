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
    use test_support::npy::npy_f32;
    use test_support::npz::write_npz_deflated;

    #[test]
    fn poses_round_trip_through_an_npz() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cams.npz");
        let poses = Pose::orbit(4.0, 0.5, 3, [0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        let flat: Vec<f32> = poses
            .iter()
            .flat_map(|p| p.to_matrix().into_iter().flatten())
            .collect();
        write_npz_deflated(&path, &[("c2ws_test", npy_f32(&[3, 4, 4], &flat))]);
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
        write_npz_deflated(
            &path,
            &[
                ("flat", npy_f32(&[16], &[0.0; 16])),
                ("nan", npy_f32(&[1, 4, 4], &nan)),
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
