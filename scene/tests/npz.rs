//! The course npz loader, on the real file and on small broken fixtures.

mod common;

use common::*;
use scene::{load_npz, Error};
use test_support::npy::{npy, npy_f64};
use test_support::npz::{
    pose_at, tiny_npz_members, with_member, without_member, write_npz, Member,
};

/// The members of a tiny npz of `n` train views ([`tiny_npz_members`]) with member `key`
/// replaced by `bytes`.
fn tiny_with(n: usize, key: &str, bytes: Vec<u8>) -> Vec<Member> {
    with_member(tiny_npz_members(n), key, bytes)
}

/// The camera-to-worlds of `n` views, [`pose_at`]`(i)` for view `i`, concatenated.
fn poses(n: usize) -> Vec<f64> {
    (0..n).flat_map(|i| pose_at(i as f64)).collect()
}

/// Writes `members` as the npz `name` in a fresh folder and returns the error of loading it.
fn load_err(name: &str, members: &[Member]) -> Error {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join(name);
    write_npz(&p, members);
    load_npz(&p).unwrap_err()
}

#[test]
fn real_npz_has_the_course_shapes_and_values() {
    let Some(dir) = data_dir(
        "real_npz_has_the_course_shapes_and_values",
        "lego_200x200.npz",
    ) else {
        return;
    };
    let d = load_npz(dir.join("lego_200x200.npz")).unwrap();
    assert_eq!(
        (d.train.len(), d.train.width(), d.train.height()),
        (100, 200, 200)
    );
    assert_eq!(d.train.images().len(), 100 * 200 * 200 * 3);
    let val = d.val.as_ref().expect("the course npz has a val split");
    assert_eq!((val.len(), val.width(), val.height()), (10, 200, 200));
    assert_eq!(d.test_poses.len(), 60);
    assert_eq!((d.near, d.far), (2.0, 6.0));
    // focal = 0.5 * 400 / tan(0.5 * 0.6911112) / 2 = 277.78 at 200 px.
    let k = d.train.intrinsics();
    assert!((k.fx() - 277.78).abs() < 0.01, "focal {}", k.fx());
    assert_eq!((k.cx(), k.cy()), (100.0, 100.0));
    // First pose: rigid (R R^T = I) and at the orbit's distance (~4.03) from the origin.
    let r = d.train.poses()[0].rotation();
    for i in 0..3 {
        for j in 0..3 {
            let dot: f32 = (0..3).map(|c| r[i][c] * r[j][c]).sum();
            assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-5);
        }
    }
    let o = d.train.poses()[0].origin();
    let dist = o.iter().map(|x| x * x).sum::<f32>().sqrt();
    assert!((3.5..4.5).contains(&dist), "camera 0 at distance {dist}");
    // OpenCV: the camera looks at the object, so forward points roughly at the origin.
    let f = d.train.poses()[0].forward();
    let cos = -(0..3).map(|i| f[i] * o[i]).sum::<f32>() / dist;
    assert!(cos > 0.95, "forward . (-origin) = {cos}");
    let imgs = d.train.images();
    assert!(imgs.iter().all(|x| (0.0..=1.0).contains(x)));
    let mean = imgs.iter().map(|&x| x as f64).sum::<f64>() / imgs.len() as f64;
    assert!(mean > 0.01 && mean < 0.5, "mean pixel {mean}");
}

#[test]
fn tiny_npz_loads_with_values_divided_by_255() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("tiny.npz");
    write_npz(&p, &tiny_npz_members(3));
    let d = load_npz(&p).unwrap();
    assert_eq!(d.train.len(), 3);
    assert_eq!(d.val.as_ref().unwrap().len(), 1);
    assert_eq!(d.test_poses.len(), 2);
    // Pixel value 10 (second byte) / 255.
    assert!((d.train.images()[1] - 10.0 / 255.0).abs() < 1e-7);
    assert_eq!(d.train.poses()[2].origin(), [0.0, 0.0, 6.0]);
}

#[test]
fn f32_poses_and_focal_are_accepted() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("f32.npz");
    let poses: Vec<u8> = poses(3)
        .into_iter()
        .flat_map(|x| (x as f32).to_le_bytes())
        .collect();
    let m = tiny_with(3, "c2ws_train", npy("<f4", &[3, 4, 4], &poses));
    let m = with_member(m, "focal", npy("<f4", &[], &3.5f32.to_le_bytes()));
    write_npz(&p, &m);
    let d = load_npz(&p).unwrap();
    assert_eq!(d.train.intrinsics().fx(), 3.5);
    assert_eq!(d.train.poses()[1].origin(), [0.0, 0.0, 1.0]);
}

#[test]
fn truncated_npz_is_an_archive_error() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("whole.npz");
    write_npz(&p, &tiny_npz_members(3));
    let bytes = std::fs::read(&p).unwrap();
    let cut = tmp.path().join("cut.npz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = load_npz(&cut).unwrap_err();
    assert!(matches!(err, Error::Archive { .. }), "{err:?}");
    assert!(err.to_string().contains("cut.npz"), "{err}");
}

#[test]
fn missing_file_is_an_io_error() {
    let err = load_npz("/nonexistent/lego.npz").unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err:?}");
}

#[test]
fn missing_key_is_named() {
    let err = load_err("nofocal.npz", &without_member(tiny_npz_members(3), "focal"));
    assert!(
        matches!(&err, Error::MissingKey { key, .. } if key == "focal"),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("images_train"),
        "lists what is there: {err}"
    );
}

#[test]
fn wrong_dtype_is_refused_by_name() {
    let poses = npy("<i8", &[3, 4, 4], &[0u8; 3 * 16 * 8]);
    let err = load_err("int_poses.npz", &tiny_with(3, "c2ws_train", poses));
    assert!(
        matches!(&err, Error::Dtype { key, found, .. } if key == "c2ws_train" && found == "<i8"),
        "{err:?}"
    );
}

#[test]
fn wrong_image_shape_is_refused() {
    let images = npy("|u1", &[3, 2, 2, 4], &[0u8; 48]);
    let err = load_err("rgba.npz", &tiny_with(3, "images_train", images));
    assert!(
        matches!(&err, Error::Shape { key, found, .. } if key == "images_train" && found == &[3, 2, 2, 4]),
        "{err:?}"
    );
}

#[test]
fn image_and_pose_counts_must_agree() {
    let poses = npy_f64(&[4, 4, 4], &poses(4));
    let err = load_err("count.npz", &tiny_with(3, "c2ws_train", poses));
    assert!(
        matches!(&err, Error::CountMismatch { split, images: 3, poses: 4, .. } if split == "train"),
        "{err:?}"
    );
}

#[test]
fn nan_pose_is_refused_with_its_index() {
    let mut poses = poses(3);
    poses[16 + 5] = f64::NAN; // pose 1, R[1][1]
    let poses = npy_f64(&[3, 4, 4], &poses);
    let err = load_err("nan.npz", &tiny_with(3, "c2ws_train", poses));
    assert!(
        matches!(&err, Error::Pose { index: 1, what, .. } if what == "c2ws_train"),
        "{err:?}"
    );
}

#[test]
fn non_rigid_pose_is_refused_with_its_index() {
    let mut poses = poses(3);
    poses[32] = 2.0; // pose 2, R[0][0]: a scale, not a rotation
    let poses = npy_f64(&[3, 4, 4], &poses);
    let err = load_err("scaled.npz", &tiny_with(3, "c2ws_train", poses));
    assert!(matches!(&err, Error::Pose { index: 2, .. }), "{err:?}");
}

#[test]
fn non_positive_focal_is_refused() {
    let err = load_err("focal.npz", &tiny_with(3, "focal", npy_f64(&[], &[-1.0])));
    assert!(matches!(&err, Error::Intrinsics { .. }), "{err:?}");
    assert!(err.to_string().contains("-1"), "{err}");
}

#[test]
fn truncated_array_data_is_an_npy_error() {
    let mut bytes = npy_f64(&[3, 4, 4], &[0.0; 48]);
    bytes.truncate(bytes.len() - 8);
    let err = load_err("short.npz", &tiny_with(3, "c2ws_train", bytes));
    assert!(
        matches!(&err, Error::Npy { key, .. } if key == "c2ws_train"),
        "{err:?}"
    );
}

#[test]
fn absurd_shape_is_refused_from_the_header_before_allocating() {
    // A header claiming 10^6 x 10^6 x 3 bytes (3 TB) over 48 bytes of data.
    let images = npy("|u1", &[1, 1_000_000, 1_000_000, 3], &[0; 48]);
    let err = load_err("absurd.npz", &tiny_with(1, "images_train", images));
    assert!(matches!(err, Error::Npy { .. }), "{err}");
    assert!(
        err.to_string()
            .contains("truncated data: 48 bytes for 3000000000000 elements"),
        "{err}"
    );
}

#[test]
fn shape_whose_element_count_overflows_is_refused() {
    let big = 1usize << 32;
    let images = npy("|u1", &[big, big, big, 3], &[0; 48]);
    let err = load_err("overflow.npz", &tiny_with(1, "images_train", images)).to_string();
    assert!(err.contains("more elements than memory can hold"), "{err}");
}
