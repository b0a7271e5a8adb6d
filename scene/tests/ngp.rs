//! The instant-ngp / nerfstudio loader on small fixtures, and `scene::load`'s layout dispatch.

mod common;

use std::path::Path;

use approx::assert_abs_diff_eq;
use camera::Distortion;
use common::*;
use scene::{load, load_ngp, Background, Error, LoadOptions};
use serde_json::{json, Value};
use test_support::npz::{tiny_npz_members, write_npz};

/// Writes a `w x h` PNG whose pixel (x, y) is `(10 x + seed, 20 y, 30 + seed)` with alpha
/// `alpha(x, y)` (RGBA) or no alpha (RGB).
fn png(path: &Path, w: u32, h: u32, seed: u8, rgba: bool) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let px = |x: u32, y: u32| [(10 * x) as u8 + seed, (20 * y) as u8, 30 + seed];
    if rgba {
        image::RgbaImage::from_fn(w, h, |x, y| {
            let [r, g, b] = px(x, y);
            image::Rgba([r, g, b, if x == 0 { 0 } else { 255 }])
        })
        .save(path)
        .unwrap();
    } else {
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb(px(x, y)))
            .save(path)
            .unwrap();
    }
}

/// An OpenGL camera-to-world of a camera at `(0, 0, z)` looking down -z (identity rotation).
fn gl_at(z: f64) -> Value {
    json!([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, z], [0, 0, 0, 1]])
}

/// A 4x3 dataset: intrinsics at the top, frames `images/f{i}` (no extension) at z = 5 + i,
/// every frame's image a PNG (frame 1's RGBA).
fn fixture(dir: &Path, n: usize) -> Value {
    let frames: Vec<Value> = (0..n)
        .map(|i| {
            png(&dir.join(format!("images/f{i}.png")), 4, 3, i as u8, i == 1);
            json!({"file_path": format!("images/f{i}"), "transform_matrix": gl_at(5.0 + i as f64)})
        })
        .collect();
    json!({
        "fl_x": 4.0, "fl_y": 5.0, "cx": 2.0, "cy": 1.5, "w": 4, "h": 3,
        "aabb_scale": 2, "frames": frames
    })
}

fn write(dir: &Path, t: &Value) -> std::path::PathBuf {
    let p = dir.join("transforms.json");
    std::fs::write(&p, serde_json::to_string_pretty(t).unwrap()).unwrap();
    p
}

fn no_holdout() -> LoadOptions {
    LoadOptions {
        holdout_every: 0,
        ..Default::default()
    }
}

/// Loads `t` written into a fresh folder, expecting an error; checks that the message is one
/// line naming transforms.json.
fn load_err(t: &Value, options: &LoadOptions) -> Error {
    let tmp = tempfile::tempdir().unwrap();
    let _ = fixture(tmp.path(), 3);
    let p = write(tmp.path(), t);
    let err = load_ngp(&p, options).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("transforms.json"), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
    err
}

#[test]
fn valid_dataset_loads_with_and_without_extensions() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 3);
    // Frame 2 with its extension; frame 0 points at "images/j", found as images/j.jpg.
    t["frames"][2]["file_path"] = json!("./images/f2.png");
    png(&tmp.path().join("images/j.jpg"), 4, 3, 0, false);
    t["frames"][0]["file_path"] = json!("images/j");
    let p = write(tmp.path(), &t);
    let opts = LoadOptions {
        background: Background::White,
        ..no_holdout()
    };
    let d = load_ngp(tmp.path(), &opts).unwrap();
    assert!(d.val.is_none() && d.test_poses.is_empty());
    let s = &d.train;
    assert_eq!((s.len(), s.width(), s.height()), (3, 4, 3));
    let k = s.intrinsics();
    assert_eq!((k.fx(), k.fy(), k.cx(), k.cy()), (4.0, 5.0, 2.0, 1.5));
    assert!(s.distortion().is_none());
    // Frame 1 (RGB values (10 x + 1, 20 y, 31), alpha 0 in column 0) on white:
    // pixel (0, 0) is white, pixel (1, 2) is (11, 40, 31) / 255.
    let img = s.image(1);
    assert_eq!(img[..3], [1.0, 1.0, 1.0]);
    let o = (2 * 4 + 1) * 3;
    assert_abs_diff_eq!(img[o], 11.0 / 255.0, epsilon = 1e-6);
    assert_abs_diff_eq!(img[o + 1], 40.0 / 255.0, epsilon = 1e-6);
    assert_abs_diff_eq!(img[o + 2], 31.0 / 255.0, epsilon = 1e-6);
    // Frame 2 (RGB, through its explicit extension): pixel (3, 0) = (32, 0, 32).
    assert_abs_diff_eq!(s.image(2)[9], 32.0 / 255.0, epsilon = 1e-6);
    // The JPEG frame decodes to roughly its colours (lossy).
    assert!((s.image(0)[9] - 30.0 / 255.0).abs() < 0.1);
    // OpenGL -> OpenCV: forward -z, down -y, the centre kept.
    let pose = s.poses()[1];
    assert_eq!(pose.forward(), [0.0, 0.0, -1.0]);
    assert_eq!(pose.down(), [0.0, -1.0, 0.0]);
    assert_eq!(pose.origin(), [0.0, 0.0, 6.0]);
    // aabb_scale 2: h = 0.5 * 2 / 0.33 = 3.030303. Cameras at z = 5, 6, 7.
    // near = min distance to the box = 5 - 3.030303 = 1.969697;
    // far = farthest corner of the camera at z = 7: sqrt(2 * 3.030303^2 + 10.030303^2)
    //     = sqrt(18.365473 + 100.607 ) = sqrt(118.972475) = 10.907450.
    let aabb = d.aabb.unwrap();
    assert_eq!(d.aabb_scale, Some(2.0));
    assert_abs_diff_eq!(aabb.max()[0], 3.030_303, epsilon = 1e-5);
    assert_abs_diff_eq!(d.near, 1.969_697, epsilon = 1e-5);
    assert_abs_diff_eq!(d.far, 10.907_45, epsilon = 1e-4);
    assert_eq!(d.background, Background::White);
    // The same file by its path, and through `scene::load` (folder and file).
    assert_eq!(load_ngp(&p, &opts).unwrap(), d);
    assert_eq!(load(tmp.path(), &opts).unwrap(), d);
    assert_eq!(load(&p, &opts).unwrap(), d);
}

#[test]
fn holdout_sends_every_nth_frame_to_val() {
    let tmp = tempfile::tempdir().unwrap();
    let t = fixture(tmp.path(), 17);
    write(tmp.path(), &t);
    let z =
        |s: &scene::Split| -> Vec<f32> { s.poses().iter().map(|p| p.origin()[2] - 5.0).collect() };
    // Default N = 8: frames 0, 8, 16 to val, the other 14 to train.
    let d = load_ngp(tmp.path(), &LoadOptions::default()).unwrap();
    let val = d.val.as_ref().unwrap();
    assert_eq!((d.train.len(), val.len()), (14, 3));
    assert_eq!(z(val), vec![0.0, 8.0, 16.0]);
    assert_eq!(z(&d.train)[..8], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0]);
    // The val images are those of their frames: frame 8's pixel (0, 0) red = 8 / 255.
    assert_abs_diff_eq!(val.image(1)[0], 8.0 / 255.0, epsilon = 1e-6);
    // N = 3: frames 0, 3, 6, 9, 12, 15 to val (6), 11 to train.
    let opts = LoadOptions {
        holdout_every: 3,
        ..Default::default()
    };
    let d = load_ngp(tmp.path(), &opts).unwrap();
    let val = d.val.unwrap();
    assert_eq!((d.train.len(), val.len()), (11, 6));
    assert_eq!(z(&val), vec![0.0, 3.0, 6.0, 9.0, 12.0, 15.0]);
    // max_frames limits each split after the hold-out.
    let d = load_ngp(
        tmp.path(),
        &LoadOptions {
            max_frames: Some(2),
            ..opts
        },
    )
    .unwrap();
    assert_eq!(z(&d.train), vec![1.0, 2.0]);
    assert_eq!(z(d.val.as_ref().unwrap()), vec![0.0, 3.0]);
}

#[test]
fn distortion_is_applied_to_split_rays() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 2);
    for (k, v) in [("k1", -0.1), ("k2", 0.01), ("p1", 0.002), ("p2", -0.001)] {
        t[k] = json!(v);
    }
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let s = &d.train;
    let dist = *s.distortion().unwrap();
    assert_eq!(dist.coefficients(), [-0.1, 0.01, 0.002, -0.001]);
    // Pixel (3, 0) of view 1, flat index 3: centre (3.5, 0.5), distorted normalised point
    // ((3.5 - 2) / 4, (0.5 - 1.5) / 5) = (0.375, -0.2).
    let rays = s.rays(1, &[3, 7]).unwrap();
    assert_eq!(rays.origin(0), [0.0, 0.0, 6.0]);
    // By hand: back to the camera frame (R^T d), divide by z, distort: the pixel's point again.
    let pose = s.poses()[1];
    let dc = pose.inverse().rotate_vector(rays.direction(0));
    let pd = dist.distort([dc[0] / dc[2], dc[1] / dc[2]]);
    assert_abs_diff_eq!(pd[0], 0.375, epsilon = 1e-6);
    assert_abs_diff_eq!(pd[1], -0.2, epsilon = 1e-6);
    // And it differs from the pinhole ray of the same pixel.
    let plain = camera::pixel_to_ray(s.intrinsics(), &pose, &[3.5, 0.5]).unwrap();
    assert!((plain.direction(0)[0] - rays.direction(0)[0]).abs() > 1e-3);
    // The undistorted point by Newton, then the direction, agree with the split's ray.
    let [x, y] = dist.undistort([0.375, -0.2]).unwrap();
    let n = (x * x + y * y + 1.0).sqrt();
    let want = pose.rotate_vector([x / n, y / n, 1.0 / n]);
    for i in 0..3 {
        assert_abs_diff_eq!(rays.direction(0)[i], want[i], epsilon = 1e-6);
    }
    // image_rays is rays of every pixel index.
    let all = s.image_rays(1).unwrap();
    let idx: Vec<u32> = (0..12).collect();
    assert_eq!(all, s.rays(1, &idx).unwrap());
    assert!(matches!(
        s.rays(2, &[0]),
        Err(Error::ViewIndex { view: 2, len: 2 })
    ));
    assert!(matches!(
        s.rays(0, &[12]),
        Err(Error::PixelIndex {
            index: 12,
            pixels: 12
        })
    ));
    assert!(s.image_rays(5).is_err());
}

#[test]
fn split_without_distortion_uses_the_pinhole_rays() {
    let tmp = tempfile::tempdir().unwrap();
    write(tmp.path(), &fixture(tmp.path(), 1));
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let s = &d.train;
    assert_eq!(
        s.image_rays(0).unwrap(),
        camera::image_rays(s.intrinsics(), &s.poses()[0])
    );
    // An explicit identity is stored as none; a real one is kept.
    let s2 = s.clone().with_distortion(Distortion::NONE).unwrap();
    assert!(s2.distortion().is_none());
    let s3 = s
        .clone()
        .with_distortion(Distortion::new(0.05, 0.0, 0.0, 0.0).unwrap())
        .unwrap();
    assert!(s3.distortion().is_some());
    assert_ne!(s3.image_rays(0).unwrap(), s.image_rays(0).unwrap());
}

#[test]
fn camera_angles_and_frame_intrinsics_are_accepted() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 2);
    let obj = t.as_object_mut().unwrap();
    for k in ["fl_x", "fl_y", "cx", "cy", "w", "h"] {
        obj.remove(k);
    }
    // camera_angle_x = 90 degrees: fl = 0.5 * 4 / tan(45 deg) = 2; fl_y copies fl_x;
    // cx, cy, w, h from the image (4x3): (2, 1.5).
    obj.insert("camera_angle_x".into(), json!(std::f64::consts::FRAC_PI_2));
    // The same per-frame value as the global one is fine (nerfstudio writes them per frame).
    t["frames"][0]["camera_angle_x"] = json!(std::f64::consts::FRAC_PI_2);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let k = d.train.intrinsics();
    assert_abs_diff_eq!(k.fx(), 2.0, epsilon = 1e-6);
    assert_abs_diff_eq!(k.fy(), 2.0, epsilon = 1e-6);
    assert_eq!((k.cx(), k.cy(), k.width(), k.height()), (2.0, 1.5, 4, 3));
    // Intrinsics only in the frames (all equal), and a downscale: 4x3 is not divisible by 2.
    let mut t = fixture(tmp.path(), 2);
    for f in t["frames"].as_array_mut().unwrap() {
        f["fl_x"] = json!(4.0);
    }
    t.as_object_mut().unwrap().remove("fl_x");
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    assert_eq!(d.train.intrinsics().fx(), 4.0);
    // fl_y from the top level (the frames do not state it); one camera for both views.
    assert_eq!(d.train.intrinsics().fy(), 5.0);
    assert!(!d.train.has_view_cameras());
    let err = load_ngp(
        tmp.path(),
        &LoadOptions {
            downscale: 2,
            ..no_holdout()
        },
    )
    .unwrap_err();
    assert!(is_image_size(&err, 4, 3), "{err:?}");
}

#[test]
fn downscale_averages_pixels_and_divides_intrinsics() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("im")).unwrap();
    png(&tmp.path().join("im/a.png"), 4, 2, 0, false);
    let t = json!({"fl_x": 8, "fl_y": 6, "cx": 2.5, "cy": 1, "w": 4, "h": 2, "k1": 0.01,
        "frames": [{"file_path": "im/a.png", "transform_matrix": gl_at(3.0)}]});
    write(tmp.path(), &t);
    let opts = LoadOptions {
        downscale: 2,
        ..no_holdout()
    };
    let d = load_ngp(tmp.path(), &opts).unwrap();
    let k = d.train.intrinsics();
    assert_eq!(
        (k.fx(), k.fy(), k.cx(), k.cy(), k.width(), k.height()),
        (4.0, 3.0, 1.25, 0.5, 2, 1)
    );
    // Block of x in {0, 1}, y in {0, 1}: red (0 + 10 + 0 + 10) / 4 = 5, green (0 + 0 + 20 + 20) / 4 = 10.
    let img = d.train.image(0);
    assert_abs_diff_eq!(img[0], 5.0 / 255.0, epsilon = 1e-6);
    assert_abs_diff_eq!(img[1], 10.0 / 255.0, epsilon = 1e-6);
    // Distortion acts on normalised coordinates: unchanged by the downscale.
    assert_eq!(d.train.distortion().unwrap().k1(), 0.01);
}

#[test]
fn bad_fields_are_errors_naming_the_file_and_key() {
    let tmp = tempfile::tempdir().unwrap();
    let good = fixture(tmp.path(), 3);
    let opts = no_holdout();
    let field_of = |mutate: &dyn Fn(&mut Value)| -> (String, String) {
        let mut t = good.clone();
        mutate(&mut t);
        match load_err(&t, &opts) {
            Error::Field { key, reason, .. } => (key, reason),
            e => panic!("expected Error::Field, got {e:?}"),
        }
    };
    let (key, reason) = field_of(&|t| t["fl_x"] = json!("abc"));
    assert_eq!(
        (key.as_str(), reason.as_str()),
        ("fl_x", "must be a number, got \"abc\"")
    );
    let (key, reason) = field_of(&|t| t["fl_x"] = json!(-1));
    assert_eq!(
        (key.as_str(), reason.as_str()),
        ("fl_x", "must be finite and > 0, got -1")
    );
    let (key, _) = field_of(&|t| t["fl_y"] = json!(0));
    assert_eq!(key, "fl_y");
    let (key, reason) = field_of(&|t| t["w"] = json!(0));
    assert_eq!(
        (key.as_str(), reason.as_str()),
        ("w", "must be a positive integer, got 0")
    );
    let (key, _) = field_of(&|t| t["h"] = json!(2.5));
    assert_eq!(key, "h");
    let (key, _) = field_of(&|t| {
        let o = t.as_object_mut().unwrap();
        o.remove("fl_x");
        o.remove("fl_y");
    });
    assert_eq!(key, "fl_x");
    let (key, _) = field_of(&|t| {
        t.as_object_mut().unwrap().remove("frames");
    });
    assert_eq!(key, "frames");
    let (key, _) = field_of(&|t| t["frames"][1]["transform_matrix"] = json!([[1, 0], [0, 1]]));
    assert_eq!(key, "frames[1].transform_matrix");
    let (key, _) = field_of(&|t| {
        t["frames"][2]
            .as_object_mut()
            .unwrap()
            .remove("transform_matrix");
    });
    assert_eq!(key, "frames[2].transform_matrix");
    let (key, _) = field_of(&|t| t["frames"][0]["file_path"] = json!(3));
    assert_eq!(key, "frames[0].file_path");
    let (key, _) = field_of(&|t| t["aabb_scale"] = json!(0));
    assert_eq!(key, "aabb_scale");
    let (key, _) = field_of(&|t| t["camera_model"] = json!("OPENCV_FISHEYE"));
    assert_eq!(key, "camera_model");
    let (key, _) = field_of(&|t| t["k3"] = json!(0.1));
    assert_eq!(key, "k3");
    let (key, _) = field_of(&|t| t["camera_angle_x"] = json!(4.0));
    assert_eq!(key, "camera_angle_x");
    // A frame's own camera keys are checked as the top level's, named where they sit.
    let (key, reason) = field_of(&|t| t["frames"][1]["fl_x"] = json!(-1));
    assert_eq!(
        (key.as_str(), reason.as_str()),
        ("frames[1].fl_x", "must be finite and > 0, got -1")
    );
    let (key, _) = field_of(&|t| t["frames"][2]["fl_y"] = json!(0));
    assert_eq!(key, "frames[2].fl_y");
    let (key, _) = field_of(&|t| t["frames"][2]["camera_angle_y"] = json!(0.0));
    assert_eq!(key, "frames[2].camera_angle_y");
    let (key, _) = field_of(&|t| t["frames"][0]["cx"] = json!("a"));
    assert_eq!(key, "frames[0].cx");
    let (key, _) = field_of(&|t| t["frames"][1]["w"] = json!(2.5));
    assert_eq!(key, "frames[1].w");
    let (key, _) = field_of(&|t| t["frames"][1]["k1"] = json!([0.1]));
    assert_eq!(key, "frames[1].k1");
    let (key, _) = field_of(&|t| t["frames"][0]["k4"] = json!(0.2));
    assert_eq!(key, "frames[0].k4");
    let (key, _) = field_of(&|t| t["frames"][2]["camera_model"] = json!("OPENCV_FISHEYE"));
    assert_eq!(key, "frames[2].camera_model");
    // n_frames, scale, offset and aabb.
    for bad in [json!(-1), json!(1.5), json!("2"), json!([2])] {
        let (key, reason) = field_of(&|t| t["n_frames"] = bad.clone());
        assert_eq!(key, "n_frames", "{bad}");
        assert!(
            reason.starts_with("must be a non-negative integer"),
            "{reason}"
        );
    }
    for bad in [json!(0), json!(-0.5), json!("big"), json!(1e-60)] {
        let (key, _) = field_of(&|t| t["scale"] = bad.clone());
        assert_eq!(key, "scale", "{bad}");
    }
    for bad in [
        json!([1, 2]),
        json!("x"),
        json!([1, "a", 2]),
        json!({"x": 1}),
        json!(1e300),
    ] {
        let (key, _) = field_of(&|t| t["offset"] = bad.clone());
        assert_eq!(key, "offset", "{bad}");
    }
    for bad in [
        json!([[0, 0, 0], [1, 0, 1]]),
        json!([[0, 0, 0], [1, -1, 1]]),
        json!([[0, 0, 0]]),
        json!([[0, 0], [1, 1]]),
        json!([[0, 0, 0], [1, 1, "2"]]),
        json!(1.0),
    ] {
        let (key, reason) = field_of(&|t| t["aabb"] = bad.clone());
        assert_eq!(key, "aabb", "{bad}");
        assert!(reason.contains("min < max"), "{reason}");
    }
    // A box too large for f32 names where it came from.
    let (key, _) = field_of(&|t| {
        t["aabb_scale"] = json!(1e30);
        t["scale"] = json!(1e-10);
    });
    assert_eq!(key, "scale");
}

#[test]
fn bad_poses_counts_and_images_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let good = fixture(tmp.path(), 3);
    let opts = no_holdout();
    // A scaled (non-rigid) pose: its index is named.
    let mut t = good.clone();
    t["frames"][2]["transform_matrix"] =
        json!([[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 5], [0, 0, 0, 1]]);
    let err = load_err(&t, &opts);
    assert!(matches!(err, Error::Pose { index: 2, .. }), "{err:?}");
    // A frame whose image size differs from the dataset's (other intrinsics may differ).
    let mut t = good.clone();
    t["frames"][1]["w"] = json!(5);
    let err = load_err(&t, &opts);
    assert!(
        matches!(err, Error::PerFrameIntrinsics { frame: 1, key: "w", value, global, .. } if value == 5.0 && global == 4.0),
        "{err:?}"
    );
    // No frames.
    let mut t = good.clone();
    t["frames"] = json!([]);
    assert!(matches!(load_err(&t, &opts), Error::EmptySplit { .. }));
    // A size that the images do not have: the image and the json are both named.
    let mut t = good.clone();
    t["w"] = json!(5);
    let err = load_err(&t, &opts);
    assert!(is_image_size(&err, 4, 3), "{err:?}");
    assert!(err.to_string().contains("f0.png"), "{err}");
    // A missing image (no file with any of the tried extensions).
    let mut t = good.clone();
    t["frames"][1]["file_path"] = json!("images/nothing");
    let err = load_err(&t, &opts);
    assert!(
        matches!(&err, Error::MissingImage { frame: 1, image, .. } if image.ends_with("images/nothing")),
        "{err:?}"
    );
    // Distortion that cannot be inverted over the image.
    let mut t = good.clone();
    t["k1"] = json!(-50.0);
    assert!(matches!(load_err(&t, &opts), Error::Distortion { .. }));
    // Every frame held out: no training views.
    let err = load_err(
        &good,
        &LoadOptions {
            holdout_every: 1,
            ..opts
        },
    );
    assert!(matches!(err, Error::EmptySplit { .. }), "{err:?}");
    assert!(err.to_string().contains("holdout_every = 1"), "{err}");
    // Downscale 0 (an option, not a file, is wrong).
    let p = write(tmp.path(), &good);
    let err = load_ngp(
        &p,
        &LoadOptions {
            downscale: 0,
            ..opts
        },
    )
    .unwrap_err();
    assert!(matches!(err, Error::InvalidDownscale(0)), "{err:?}");
}

#[test]
fn nan_pose_and_malformed_json_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let good = fixture(tmp.path(), 1);
    let p = write(tmp.path(), &good);
    // Python's json.dump writes NaN for a NaN pose entry.
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replacen("5.0", "NaN", 1);
    std::fs::write(&p, text).unwrap();
    let err = load_ngp(&p, &no_holdout()).unwrap_err();
    assert!(matches!(err, Error::NonFiniteJson { .. }), "{err:?}");
    assert!(
        err.to_string().contains("transforms.json") && err.to_string().contains("NaN"),
        "{err}"
    );
    std::fs::write(&p, "{\"frames\": [").unwrap();
    let err = load_ngp(&p, &no_holdout()).unwrap_err();
    assert!(matches!(err, Error::Json { .. }), "{err:?}");
    std::fs::write(&p, "[1, 2]").unwrap();
    assert!(matches!(
        load_ngp(&p, &no_holdout()).unwrap_err(),
        Error::Field { .. }
    ));
    std::fs::remove_file(&p).unwrap();
    assert!(matches!(
        load_ngp(&p, &no_holdout()).unwrap_err(),
        Error::Io { .. }
    ));
}

/// A Blender folder of `n` frames of 4x2 RGBA images, `transforms_train.json` only, plus
/// `transforms_val.json` (one frame) when `with_val`.
fn tiny_blender(dir: &Path, n: usize, with_val: bool) {
    let frames: Vec<Value> = (0..n)
        .map(|i| {
            png(&dir.join(format!("train/r_{i}.png")), 4, 2, i as u8, true);
            json!({"file_path": format!("./train/r_{i}"), "transform_matrix": gl_at(3.0 + i as f64)})
        })
        .collect();
    let t = json!({"camera_angle_x": std::f64::consts::FRAC_PI_2, "frames": frames});
    std::fs::write(dir.join("transforms_train.json"), t.to_string()).unwrap();
    if with_val {
        let v = json!({"camera_angle_x": std::f64::consts::FRAC_PI_2, "frames": [t["frames"][0].clone()]});
        std::fs::write(dir.join("transforms_val.json"), v.to_string()).unwrap();
    }
}

#[test]
fn load_dispatches_blender_folders() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_blender(tmp.path(), 5, false);
    let opts = LoadOptions {
        holdout_every: 2,
        ..Default::default()
    };
    // No transforms_val.json: frames 0, 2, 4 held out.
    let d = load(tmp.path(), &opts).unwrap();
    assert_eq!((d.train.len(), d.val.as_ref().unwrap().len()), (2, 3));
    assert_eq!(d.train.poses()[0].origin(), [0.0, 0.0, 4.0]);
    assert_eq!((d.near, d.far, d.aabb), (2.0, 6.0, None));
    // fov 90 degrees at width 4: focal 2, like load_blender.
    assert_abs_diff_eq!(d.train.intrinsics().fx(), 2.0, epsilon = 1e-6);
    let bl = scene::load_blender(tmp.path(), &scene::BlenderOptions::default()).unwrap();
    assert_eq!(bl.train.image(1), d.train.image(0));
    // Via the json file itself, and holdout 0: all 5 in train.
    let d = load(
        tmp.path().join("transforms_train.json"),
        &LoadOptions {
            holdout_every: 0,
            ..opts
        },
    )
    .unwrap();
    assert_eq!((d.train.len(), d.val.is_none()), (5, true));
    // With transforms_val.json: its own val, holdout ignored.
    tiny_blender(tmp.path(), 5, true);
    let d = load(tmp.path(), &opts).unwrap();
    assert_eq!((d.train.len(), d.val.unwrap().len()), (5, 1));
}

#[test]
fn load_dispatches_npz_and_refuses_unknown_layouts() {
    let tmp = tempfile::tempdir().unwrap();
    let npz = tmp.path().join("tiny.npz");
    write_npz(&npz, &tiny_npz_members(3));
    let d = load(&npz, &LoadOptions::default()).unwrap();
    assert_eq!(
        (
            d.train.len(),
            d.val.as_ref().unwrap().len(),
            d.test_poses.len()
        ),
        (3, 1, 2)
    );
    assert_eq!(d, scene::load_npz(&npz).unwrap());
    let d = load(
        &npz,
        &LoadOptions {
            max_frames: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(d.train.len(), 2);
    // Options the npz cannot honour.
    let err = load(
        &npz,
        &LoadOptions {
            downscale: 2,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(&err, Error::Field { key, .. } if key == "downscale"),
        "{err:?}"
    );
    assert!(err.to_string().contains("tiny.npz"));
    // Unknown layouts: an empty folder, a text file, a missing path.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let txt = tmp.path().join("notes.txt");
    std::fs::write(&txt, "hello").unwrap();
    for p in [empty, txt, tmp.path().join("missing")] {
        let err = load(&p, &LoadOptions::default()).unwrap_err();
        assert!(matches!(err, Error::UnknownLayout { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(msg.starts_with(&p.display().to_string()), "{msg}");
        assert!(
            msg.contains("transforms.json") && msg.contains(".npz"),
            "{msg}"
        );
    }
}

#[test]
fn load_dispatches_the_real_data() {
    let name = "load_dispatches_the_real_data";
    let Some(dir) = data_dir(name, "lego_200x200.npz") else {
        return;
    };
    let d = load(dir.join("lego_200x200.npz"), &LoadOptions::default()).unwrap();
    assert_eq!((d.train.len(), d.train.width()), (100, 200));
    let Some(lego) = lego_dir(name, "transforms_train.json") else {
        return;
    };
    let opts = LoadOptions {
        downscale: 8,
        max_frames: Some(2),
        ..Default::default()
    };
    let d = load(&lego, &opts).unwrap();
    assert_eq!((d.train.len(), d.near, d.far), (2, 2.0, 6.0));
    assert_eq!(
        d.train.width() * 8,
        image::image_dimensions(lego.join("train/r_0.png"))
            .unwrap()
            .0
    );
    if !lego.join("transforms_val.json").exists() {
        // Held out: frames 0 and 8 in val, 1 and 2 in train.
        let all = scene::load_blender_split(
            &lego,
            "train",
            &scene::BlenderOptions {
                downscale: 8,
                max_frames: Some(9),
                background: Background::Black,
            },
        )
        .unwrap();
        let val = d.val.as_ref().unwrap();
        assert_eq!(val.poses()[1], all.poses()[8]);
        assert_eq!(d.train.poses()[0], all.poses()[1]);
        let diff = max_abs_diff(val.image(1), all.image(8));
        assert!(diff < 1e-6, "{diff}");
    }
}

#[test]
fn size_from_the_first_frame_names_both_files_and_a_text_first_frame_is_not_an_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // No `w`, `h`: the size comes from the first train frame's header.
    let mut t = fixture(d, 3);
    t.as_object_mut().unwrap().remove("w");
    t.as_object_mut().unwrap().remove("h");
    png(&d.join("images/f0.png"), 8, 3, 0, false);
    let json = write(d, &t);
    let err = load_ngp(&json, &no_holdout()).unwrap_err();
    assert!(is_image_size(&err, 4, 3), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("f1.png: image is 4x3, but the first train frame"),
        "{msg}"
    );
    assert!(msg.contains("f0.png is 8x3"), "{msg}");
    // A text file as that first frame: refused by the header probe, not as a PNG error.
    std::fs::write(d.join("images/f0.png"), "not a picture").unwrap();
    let err = load_ngp(&json, &no_holdout()).unwrap_err();
    assert!(matches!(err, Error::ImageFormat { .. }), "{err}");
    assert!(
        err.to_string().contains("f0.png: not a PNG or JPEG image"),
        "{err}"
    );
}

#[test]
fn frames_with_sharpness_whose_image_is_missing_are_skipped_with_a_note() {
    // instant-ngp's pruned captures (its fox: 67 frames, 50 photos): frames 1 and 3 carry
    // `sharpness` and have no image; the others load, in order, with one note.
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 5);
    for i in 0..5 {
        t["frames"][i]["sharpness"] = json!(100.0 + i as f64);
    }
    for i in [1, 3] {
        std::fs::remove_file(tmp.path().join(format!("images/f{i}.png"))).unwrap();
    }
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let z: Vec<f32> = d.train.poses().iter().map(|p| p.origin()[2]).collect();
    assert_eq!(z, [5.0, 7.0, 9.0]);
    let note = d
        .notes
        .iter()
        .find(|n| n.contains("skipped"))
        .unwrap_or_else(|| panic!("no note of the skipped frames in {:?}", d.notes));
    assert!(note.contains("transforms.json"), "{note}");
    assert!(note.contains("skipped 2 of 5 frames") && note.contains("images/f1, images/f3"));
    assert!(!note.contains('\n'), "{note}");
    // Holdout counts the frames kept: of the 3, positions 0 and 2 go to val (z = 5 and 9) and
    // the middle one (z = 7, file frame 2) trains.
    let held = LoadOptions {
        holdout_every: 2,
        ..Default::default()
    };
    let d = load_ngp(tmp.path(), &held).unwrap();
    let val = d.val.unwrap();
    assert_eq!((d.train.len(), val.len()), (1, 2));
    assert_eq!(d.train.poses()[0].origin()[2], 7.0);

    // An error in a frame after the skipped ones names that frame's own index.
    t["frames"][4]["transform_matrix"] = json!([[1, 0], [0, 1]]);
    write(tmp.path(), &t);
    let msg = load_ngp(tmp.path(), &no_holdout()).unwrap_err().to_string();
    assert!(msg.contains("frames[4]"), "{msg}");

    // Without `sharpness` a missing image stays an error, naming the frame.
    let mut t = fixture(tmp.path(), 5);
    std::fs::remove_file(tmp.path().join("images/f3.png")).unwrap();
    t["frames"][1]["sharpness"] = json!(50.0);
    write(tmp.path(), &t);
    let err = load_ngp(tmp.path(), &no_holdout()).unwrap_err();
    assert!(
        matches!(&err, Error::MissingImage { frame: 3, .. }),
        "{err}"
    );

    // Every frame pruned: the first missing image is the error, not an empty dataset.
    let mut t = fixture(tmp.path(), 2);
    for i in 0..2 {
        t["frames"][i]["sharpness"] = json!(1.0);
        std::fs::remove_file(tmp.path().join(format!("images/f{i}.png"))).unwrap();
    }
    write(tmp.path(), &t);
    let err = load_ngp(tmp.path(), &no_holdout()).unwrap_err();
    assert!(
        matches!(&err, Error::MissingImage { frame: 0, .. }),
        "{err}"
    );
}

#[test]
fn windows_path_separators_are_read_as_slashes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 3);
    t["frames"][0]["file_path"] = json!("images\\f0");
    t["frames"][2]["file_path"] = json!(".\\images\\f2.png");
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    assert_eq!(d.train.len(), 3);
    // The images are the ones of the forward-slash paths: frame 2's pixel (3, 0) is (32, 0, 32).
    assert_abs_diff_eq!(d.train.image(2)[9], 32.0 / 255.0, epsilon = 1e-6);
    // A backslash path that names nothing is the usual error, naming the frame.
    t["frames"][1]["file_path"] = json!("images\\nothing");
    write(tmp.path(), &t);
    let err = load_ngp(tmp.path(), &no_holdout()).unwrap_err();
    assert!(
        matches!(&err, Error::MissingImage { frame: 1, .. }),
        "{err}"
    );
}

/// The z of each view's camera centre.
fn zs(s: &scene::Split) -> Vec<f32> {
    s.poses().iter().map(|p| p.origin()[2]).collect()
}

#[test]
fn n_frames_keeps_the_first_frames_before_the_pruning() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 5);
    t["n_frames"] = json!(3);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    assert_eq!(zs(&d.train), [5.0, 6.0, 7.0]);
    // An integer written as a float, and more than there are: all of them.
    t["n_frames"] = json!(3.0);
    write(tmp.path(), &t);
    assert_eq!(
        zs(&load_ngp(tmp.path(), &no_holdout()).unwrap().train).len(),
        3
    );
    t["n_frames"] = json!(50);
    write(tmp.path(), &t);
    assert_eq!(
        zs(&load_ngp(tmp.path(), &no_holdout()).unwrap().train).len(),
        5
    );
    // The frames past n_frames are not read: a missing image (no sharpness) or a bad pose there
    // is no error.
    t["n_frames"] = json!(3);
    t["frames"][3]["file_path"] = json!("images/nothing");
    t["frames"][4]["transform_matrix"] = json!("not a matrix");
    write(tmp.path(), &t);
    assert_eq!(
        zs(&load_ngp(tmp.path(), &no_holdout()).unwrap().train),
        [5.0, 6.0, 7.0]
    );
    // The hold-out counts the frames kept: of 3, frame 0 goes to val.
    let held = LoadOptions {
        holdout_every: 2,
        ..Default::default()
    };
    let d = load_ngp(tmp.path(), &held).unwrap();
    assert_eq!(
        (zs(&d.train), zs(d.val.as_ref().unwrap())),
        (vec![6.0], vec![5.0, 7.0])
    );

    // With sharpness: the first 3 frames are taken, then frame 1 (missing image) is pruned,
    // leaving file frames 0 and 2 (pruning first would have kept 0, 2, 3).
    let mut t = fixture(tmp.path(), 5);
    for i in 0..5 {
        t["frames"][i]["sharpness"] = json!(10.0);
    }
    std::fs::remove_file(tmp.path().join("images/f1.png")).unwrap();
    t["n_frames"] = json!(3);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    assert_eq!(zs(&d.train), [5.0, 7.0]);
    let note = d.notes.iter().find(|n| n.contains("skipped")).unwrap();
    assert!(note.contains("skipped 1 of 3 frames"), "{note}");
    // n_frames = 1 keeps only frame 0, which is there: nothing to prune, no note.
    t["n_frames"] = json!(1);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    assert_eq!(zs(&d.train), [5.0]);
    assert!(
        d.notes.iter().all(|n| !n.contains("skipped")),
        "{:?}",
        d.notes
    );
    // n_frames = 0 keeps none.
    t["n_frames"] = json!(0);
    let err = load_err(&t, &no_holdout());
    assert!(matches!(err, Error::EmptySplit { .. }), "{err:?}");
    assert!(err.to_string().contains("n_frames = 0"), "{err}");
}

/// The camera-frame direction of `view`'s ray through pixel `pixel` (flat index), divided by
/// its z: the normalised image point `((u - cx) / fx, (v - cy) / fy)` of a pinhole view.
fn normalised_point(s: &scene::Split, view: usize, pixel: usize) -> [f32; 2] {
    let rays = s.image_rays(view).unwrap();
    let d = s.poses()[view]
        .inverse()
        .rotate_vector(rays.direction(pixel));
    [d[0] / d[2], d[1] / d[2]]
}

#[test]
fn per_frame_focal_lengths_give_each_view_its_own_camera() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 3);
    // Three views at one pose; frame 1 with its own fl_x (fl_y from the top level), frame 2
    // with its own camera_angle_x (90 degrees: fl = 0.5 * 4 / tan(45 deg) = 2, over the top
    // level's fl_x) and cx.
    for i in 0..3 {
        t["frames"][i]["transform_matrix"] = gl_at(5.0);
    }
    t["frames"][1]["fl_x"] = json!(8.0);
    t["frames"][2]["camera_angle_x"] = json!(std::f64::consts::FRAC_PI_2);
    t["frames"][2]["cx"] = json!(1.0);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let s = &d.train;
    assert!(s.has_view_cameras());
    let k: Vec<_> = (0..3).map(|i| s.view_camera(i).intrinsics).collect();
    assert_eq!(
        (k[0].fx(), k[0].fy(), k[0].cx(), k[0].cy()),
        (4.0, 5.0, 2.0, 1.5)
    );
    assert_eq!(
        (k[1].fx(), k[1].fy(), k[1].cx(), k[1].cy()),
        (8.0, 5.0, 2.0, 1.5)
    );
    assert_abs_diff_eq!(k[2].fx(), 2.0, epsilon = 1e-6);
    assert_eq!((k[2].fy(), k[2].cx(), k[2].cy()), (5.0, 1.0, 1.5));
    // The split's own intrinsics are the first view's.
    assert_eq!(*s.intrinsics(), k[0]);
    // The rays follow each view's camera: the corner pixel (0, 0), centre (0.5, 0.5), has
    // x / z = (0.5 - cx) / fx and y / z = (0.5 - 1.5) / 5 = -0.2.
    let want_x = [-1.5 / 4.0, -1.5 / 8.0, -0.5 / 2.0];
    for (view, want) in want_x.into_iter().enumerate() {
        let [x, y] = normalised_point(s, view, 0);
        assert_abs_diff_eq!(x, want, epsilon = 1e-6);
        assert_abs_diff_eq!(y, -0.2, epsilon = 1e-6);
        assert_eq!(
            s.image_rays(view).unwrap(),
            camera::image_rays(&k[view], &s.poses()[view])
        );
    }
    assert_ne!(s.image_rays(0).unwrap(), s.image_rays(1).unwrap());
    // rays() of one pixel is the same ray as image_rays'.
    let last = s.rays(1, &[11]).unwrap();
    assert_eq!(last.direction(0), s.image_rays(1).unwrap().direction(11));

    // Val views keep their own frames' cameras: holdout 2 sends frames 0 and 2 to val.
    let held = LoadOptions {
        holdout_every: 2,
        ..Default::default()
    };
    let d = load_ngp(tmp.path(), &held).unwrap();
    let val = d.val.unwrap();
    assert_eq!(d.train.intrinsics().fx(), 8.0);
    assert!(!d.train.has_view_cameras());
    assert_eq!(val.view_camera(0).intrinsics.fx(), 4.0);
    assert_abs_diff_eq!(val.view_camera(1).intrinsics.fx(), 2.0, epsilon = 1e-6);
    assert_eq!(val.view_camera(1).intrinsics.cx(), 1.0);

    // After a pruned frame the cameras stay with their frames: frame 0 pruned, so view 0 is
    // file frame 1 (fl_x 8) and view 1 file frame 2.
    for i in 0..3 {
        t["frames"][i]["sharpness"] = json!(1.0);
    }
    std::fs::remove_file(tmp.path().join("images/f0.png")).unwrap();
    write(tmp.path(), &t);
    let s = load_ngp(tmp.path(), &no_holdout()).unwrap().train;
    assert_eq!(s.len(), 2);
    assert_eq!(s.view_camera(0).intrinsics.fx(), 8.0);
    assert_eq!(s.view_camera(1).intrinsics.cx(), 1.0);

    // Frames that all state the same values share one camera.
    let mut t = fixture(tmp.path(), 2);
    for i in 0..2 {
        t["frames"][i]["fl_x"] = json!(4.0);
        t["frames"][i]["k1"] = json!(0.0);
    }
    write(tmp.path(), &t);
    assert!(!load_ngp(tmp.path(), &no_holdout())
        .unwrap()
        .train
        .has_view_cameras());

    // A downscale divides each view's own focal length.
    let tmp = tempfile::tempdir().unwrap();
    png(&tmp.path().join("im/a.png"), 4, 2, 0, false);
    png(&tmp.path().join("im/b.png"), 4, 2, 1, false);
    let t = json!({"fl_x": 8, "cx": 2, "cy": 1, "w": 4, "h": 2, "frames": [
        {"file_path": "im/a.png", "transform_matrix": gl_at(3.0)},
        {"file_path": "im/b.png", "transform_matrix": gl_at(3.0), "fl_x": 6, "fl_y": 2},
    ]});
    write(tmp.path(), &t);
    let opts = LoadOptions {
        downscale: 2,
        ..no_holdout()
    };
    let s = load_ngp(tmp.path(), &opts).unwrap().train;
    let k = |i: usize| {
        let k = s.view_camera(i).intrinsics;
        (k.fx(), k.fy(), k.cx(), k.cy(), k.width(), k.height())
    };
    assert_eq!(k(0), (4.0, 4.0, 1.0, 0.5, 2, 1));
    assert_eq!(k(1), (3.0, 1.0, 1.0, 0.5, 2, 1));
}

#[test]
fn a_focal_length_only_in_some_frames_defaults_to_the_first_frames() {
    // No top-level focal length: frames without one take the first frame's that states one
    // (both axes); a frame with its own keeps it on its axis. cx only in frame 2 is its own:
    // the others keep the image centre (2), as instant-ngp reads it.
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 4);
    t.as_object_mut().unwrap().remove("fl_x");
    t.as_object_mut().unwrap().remove("fl_y");
    t.as_object_mut().unwrap().remove("cx");
    t["frames"][1]["fl_x"] = json!(6.0);
    t["frames"][1]["fl_y"] = json!(7.0);
    t["frames"][3]["fl_x"] = json!(9.0);
    t["frames"][2]["cx"] = json!(1.25);
    write(tmp.path(), &t);
    let s = load_ngp(tmp.path(), &no_holdout()).unwrap().train;
    let k = |i: usize| {
        let k = s.view_camera(i).intrinsics;
        (k.fx(), k.fy(), k.cx())
    };
    assert_eq!(
        [k(0), k(1), k(2), k(3)],
        [
            (6.0, 7.0, 2.0),
            (6.0, 7.0, 2.0),
            (6.0, 7.0, 1.25),
            (9.0, 7.0, 2.0)
        ]
    );
    // A top-level focal length is every frame's default, the copy rule included: fl_x = 8
    // alone gives fy = 8 to the frames without their own.
    t["fl_x"] = json!(8.0);
    write(tmp.path(), &t);
    let s = load_ngp(tmp.path(), &no_holdout()).unwrap().train;
    let k = |i: usize| {
        let k = s.view_camera(i).intrinsics;
        (k.fx(), k.fy())
    };
    assert_eq!(
        [k(0), k(1), k(2), k(3)],
        [(8.0, 8.0), (6.0, 7.0), (8.0, 8.0), (9.0, 9.0)]
    );
}

#[test]
fn per_frame_distortion_applies_only_to_its_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = fixture(tmp.path(), 2);
    for i in 0..2 {
        t["frames"][i]["transform_matrix"] = gl_at(5.0);
    }
    t["frames"][1]["k1"] = json!(-0.1);
    t["frames"][1]["p2"] = json!(0.002);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let s = &d.train;
    let (c0, c1) = (s.view_camera(0), s.view_camera(1));
    assert_eq!(c0.distortion, None);
    assert_eq!(s.distortion(), None);
    let dist = c1.distortion.unwrap();
    assert_eq!(dist.coefficients(), [-0.1, 0.0, 0.0, 0.002]);
    assert_eq!(c0.intrinsics, c1.intrinsics);
    let pose = s.poses()[0];
    assert_eq!(
        s.image_rays(0).unwrap(),
        camera::image_rays(&c0.intrinsics, &pose)
    );
    assert_eq!(
        s.image_rays(1).unwrap(),
        camera::image_rays_distorted(&c1.intrinsics, &dist, &pose).unwrap()
    );
    // View 1's corner ray, distorted, lands on the pixel's normalised point
    // ((0.5 - 2) / 4, (0.5 - 1.5) / 5) = (-0.375, -0.2); view 0's is that point undistorted.
    let p1 = normalised_point(s, 1, 0);
    let pd = dist.distort(p1);
    assert_abs_diff_eq!(pd[0], -0.375, epsilon = 1e-6);
    assert_abs_diff_eq!(pd[1], -0.2, epsilon = 1e-6);
    let p0 = normalised_point(s, 0, 0);
    assert_abs_diff_eq!(p0[0], -0.375, epsilon = 1e-6);
    assert_abs_diff_eq!(p0[1], -0.2, epsilon = 1e-6);
    assert!((p1[0] + 0.375).abs() > 1e-3);

    // A top-level distortion that one frame turns off.
    let mut t = fixture(tmp.path(), 2);
    t["k1"] = json!(-0.1);
    t["frames"][0]["k1"] = json!(0);
    write(tmp.path(), &t);
    let s = load_ngp(tmp.path(), &no_holdout()).unwrap().train;
    assert_eq!(s.view_camera(0).distortion, None);
    assert_eq!(s.view_camera(1).distortion.unwrap().k1(), -0.1);

    // One frame's distortion that cannot be undistorted over the image: Error::Distortion.
    let mut t = fixture(tmp.path(), 3);
    t["frames"][2]["k1"] = json!(-50.0);
    let err = load_err(&t, &no_holdout());
    assert!(matches!(err, Error::Distortion { .. }), "{err:?}");
    // ... also when that frame is a val view.
    let err = load_err(
        &t,
        &LoadOptions {
            holdout_every: 2,
            ..Default::default()
        },
    );
    assert!(matches!(err, Error::Distortion { .. }), "{err:?}");
}

#[test]
fn frames_of_another_size_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    // No top-level size: frame 0 states h = 3, frame 2 h = 4.
    let mut t = fixture(tmp.path(), 3);
    t.as_object_mut().unwrap().remove("h");
    t["frames"][0]["h"] = json!(3);
    t["frames"][2]["h"] = json!(4);
    let err = load_err(&t, &no_holdout());
    assert!(
        matches!(err, Error::PerFrameIntrinsics { frame: 2, key: "h", value, global, .. } if value == 4.0 && global == 3.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("one image size"), "{err}");
    // The same size in every frame is fine.
    let mut t = fixture(tmp.path(), 3);
    for i in 0..3 {
        t["frames"][i]["w"] = json!(4);
        t["frames"][i]["h"] = json!(3);
    }
    write(tmp.path(), &t);
    assert_eq!(load_ngp(tmp.path(), &no_holdout()).unwrap().train.len(), 3);
}

#[test]
fn scale_offset_and_aabb_move_and_size_the_box() {
    let tmp = tempfile::tempdir().unwrap();
    // Cameras at (0, 0, 5), (0, 0, 6), (0, 0, 7); aabb_scale 2.
    let mut t = fixture(tmp.path(), 3);
    // scale 0.25, offset (0.5, 0, 1): centre ((0.5 - offset) / scale) = (0, 2, -2), half side
    // 0.5 * 2 / 0.25 = 4: [-4, 4] x [-2, 6] x [-6, 2].
    t["scale"] = json!(0.25);
    t["offset"] = json!([0.5, 0.0, 1.0]);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let b = d.aabb.unwrap();
    assert_eq!((b.min(), b.max()), ([-4.0, -2.0, -6.0], [4.0, 6.0, 2.0]));
    assert_eq!(d.aabb_scale, Some(2.0));
    assert_eq!(b, scene::ngp_box_from(2.0, 0.25, [0.5, 0.0, 1.0]).unwrap());
    // near: the camera at z = 5 is 5 - 2 = 3 above the box (x = y = 0 inside it); far: the
    // camera at z = 7 to the corner (4, 6, -6): sqrt(16 + 36 + 169) = sqrt(221).
    assert_abs_diff_eq!(d.near, 3.0, epsilon = 1e-5);
    assert_abs_diff_eq!(d.far, 221f32.sqrt(), epsilon = 1e-5);

    // A number as offset, on every axis: scale 0.5, offset 0, aabb_scale 1: centre 1, half 1.
    t["scale"] = json!(0.5);
    t["offset"] = json!(0.0);
    t["aabb_scale"] = json!(1);
    write(tmp.path(), &t);
    let b = load_ngp(tmp.path(), &no_holdout()).unwrap().aabb.unwrap();
    assert_eq!((b.min(), b.max()), ([0.0; 3], [2.0; 3]));
    // Only scale: centred at the origin, half side 0.5 / 0.5 = 1.
    t.as_object_mut().unwrap().remove("offset");
    write(tmp.path(), &t);
    let b = load_ngp(tmp.path(), &no_holdout()).unwrap().aabb.unwrap();
    assert_eq!((b.min(), b.max()), ([-1.0; 3], [1.0; 3]));

    // The aabb key, over scale and offset: sides 4, 1, 2, so scale = 1 / 4 and the centre is
    // (1, 0.5, 3); with aabb_scale 2 the half side is 0.5 * 2 * 4 = 4.
    t["aabb"] = json!([[-1, 0, 2], [3, 1, 4]]);
    t["scale"] = json!(0.1);
    t["offset"] = json!(3);
    t["aabb_scale"] = json!(2);
    write(tmp.path(), &t);
    let d = load_ngp(tmp.path(), &no_holdout()).unwrap();
    let b = d.aabb.unwrap();
    assert_eq!((b.min(), b.max()), ([-3.0, -3.5, -1.0], [5.0, 4.5, 7.0]));
    // The cameras at z = 5, 6 are inside the box: near is the floor.
    assert_abs_diff_eq!(d.near, scene::NEAR_FLOOR_FRACTION * d.far, epsilon = 1e-6);
    // With aabb_scale 1 the box is the aabb's cube: its longest side, about its centre.
    t["aabb_scale"] = json!(1);
    write(tmp.path(), &t);
    let b = load_ngp(tmp.path(), &no_holdout()).unwrap().aabb.unwrap();
    assert_eq!((b.min(), b.max()), ([-1.0, -1.5, 1.0], [3.0, 2.5, 5.0]));
}
