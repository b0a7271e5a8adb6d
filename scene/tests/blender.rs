//! The Blender loader: agreement with the npz on the real lego data, and small fixtures.

mod common;

use std::path::Path;

use common::*;
use scene::{load_blender, load_blender_split, load_npz, Background, BlenderOptions, Error};

#[test]
fn blender_at_half_size_gives_the_npz_rays_and_pixels() {
    let name = "blender_at_half_size_gives_the_npz_rays_and_pixels";
    let (Some(dir), Some(lego)) = (
        data_dir(name, "lego_200x200.npz"),
        lego_dir(name, "transforms_train.json"),
    ) else {
        return;
    };
    let npz = load_npz(dir.join("lego_200x200.npz")).unwrap();
    let opts = BlenderOptions {
        downscale: 2,
        max_frames: Some(2),
        background: Background::Black,
    };
    let bl = load_blender_split(lego, "train", &opts).unwrap();
    assert_eq!((bl.len(), bl.width(), bl.height()), (2, 200, 200));

    let (ka, kb) = (npz.train.intrinsics(), bl.intrinsics());
    for (a, b) in [
        (ka.fx(), kb.fx()),
        (ka.fy(), kb.fy()),
        (ka.cx(), kb.cx()),
        (ka.cy(), kb.cy()),
    ] {
        assert!((a - b).abs() < 1e-3, "intrinsics {a} vs {b}");
    }
    for v in 0..2 {
        let (ma, mb) = (npz.train.poses()[v].to_matrix(), bl.poses()[v].to_matrix());
        for i in 0..4 {
            for j in 0..4 {
                assert!(
                    (ma[i][j] - mb[i][j]).abs() < 1e-4,
                    "view {v} pose [{i}][{j}]"
                );
            }
        }
    }
    let ra = camera::image_rays(ka, &npz.train.poses()[0]);
    let rb = camera::image_rays(kb, &bl.poses()[0]);
    let mut ray_err = 0.0f32;
    for i in 0..ra.len() {
        let (oa, ob, da, db) = (ra.origin(i), rb.origin(i), ra.direction(i), rb.direction(i));
        for c in 0..3 {
            ray_err = ray_err
                .max((oa[c] - ob[c]).abs())
                .max((da[c] - db[c]).abs());
        }
    }
    println!("max |ray difference| = {ray_err:e}");
    assert!(ray_err < 1e-5, "rays differ by {ray_err}");

    let (ia, ib) = (npz.train.image(0), bl.image(0));
    let mean_abs = ia
        .iter()
        .zip(ib)
        .map(|(a, b)| (a - b).abs() as f64)
        .sum::<f64>()
        / ia.len() as f64;
    let max_abs = max_abs_diff(ia, ib);
    println!("view 0 pixels: mean |npz - blender| = {mean_abs:.5}, max = {max_abs:.4}");
    // Measured: mean 0.00024, max 0.0020 (= 0.5 / 255, the npz's u8 rounding).
    assert!(mean_abs < 0.002, "mean abs pixel difference {mean_abs}");
    assert!(max_abs <= 1.0 / 255.0, "max abs pixel difference {max_abs}");
}

#[test]
fn blender_dataset_has_val_and_background_option() {
    let name = "blender_dataset_has_val_and_background_option";
    let Some(lego) = lego_dir(name, "transforms_val.json") else {
        return;
    };
    let black = BlenderOptions {
        downscale: 4,
        max_frames: Some(1),
        background: Background::Black,
    };
    let white = BlenderOptions {
        background: Background::White,
        ..black
    };
    let d = load_blender(&lego, &black).unwrap();
    assert_eq!((d.train.len(), d.train.width()), (1, 100));
    assert_eq!(d.val.as_ref().map(|v| v.len()), Some(1));
    assert_eq!((d.near, d.far, d.background), (2.0, 6.0, Background::Black));
    let w = load_blender(&lego, &white).unwrap();
    // The same pixels, composited on white: never darker, and much brighter where transparent.
    let (b, w) = (d.train.image(0), w.train.image(0));
    assert!(b.iter().zip(w).all(|(b, w)| w + 1e-6 >= *b));
    let corner = 0; // the top-left pixel is background in every lego view
    assert_eq!((b[corner], w[corner]), (0.0, 1.0));
}

/// Writes a Blender-style folder with `transforms_train.json` of two frames of 4x2 RGBA images.
fn tiny_blender(dir: &Path) {
    std::fs::create_dir_all(dir.join("train")).unwrap();
    for i in 0..2u8 {
        // Left 2x2 block opaque red, right block transparent; pixel (0, 0) half transparent green.
        let mut img = image::RgbaImage::new(4, 2);
        for (x, _, p) in img.enumerate_pixels_mut() {
            *p = if x < 2 {
                image::Rgba([255, 0, 0, 255])
            } else {
                image::Rgba([0, 0, 255, 0])
            };
        }
        img.put_pixel(0, 0, image::Rgba([0, 255, 0, 102 + i]));
        img.save(dir.join(format!("train/r_{i}.png"))).unwrap();
    }
    // OpenGL pose: camera at (0, 0, 3) looking down -z (identity rotation).
    let json = r#"{"camera_angle_x": 1.5707963267948966, "frames": [
        {"file_path": "./train/r_0", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]},
        {"file_path": "./train/r_1.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]}
    ]}"#;
    std::fs::write(dir.join("transforms_train.json"), json).unwrap();
}

#[test]
fn tiny_blender_composites_downscales_and_converts_poses() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_blender(tmp.path());
    let opts = BlenderOptions {
        downscale: 2,
        ..Default::default()
    };
    let d = load_blender(tmp.path(), &opts).unwrap();
    assert!(d.val.is_none() && d.test_poses.is_empty());
    let s = &d.train;
    assert_eq!((s.len(), s.width(), s.height()), (2, 2, 1));
    // fov 90 degrees: focal = 0.5 * 2 / tan(45 deg) = 1 at the downscaled width 2.
    assert!((s.intrinsics().fx() - 1.0).abs() < 1e-6);
    // Left block: three red pixels and green at a = 0.4 on black -> red 3/4, green 0.4/4 = 0.1.
    let img = s.image(0);
    assert!((img[0] - 0.75).abs() < 1e-6 && (img[1] - 0.1).abs() < 1e-6 && img[2] == 0.0);
    // Right block is fully transparent: black.
    assert_eq!(img[3..6], [0.0, 0.0, 0.0]);
    // OpenCV pose: forward = -z of the OpenGL camera, down = -y.
    let p = s.poses()[0];
    assert_eq!(p.forward(), [0.0, 0.0, -1.0]);
    assert_eq!(p.down(), [0.0, -1.0, 0.0]);
    assert_eq!(p.origin(), [0.0, 0.0, 3.0]);
    // On white, the transparent block is white.
    let w = load_blender(
        tmp.path(),
        &BlenderOptions {
            background: Background::White,
            ..opts
        },
    )
    .unwrap();
    assert_eq!(w.train.image(0)[3..6], [1.0, 1.0, 1.0]);
}

#[test]
fn json_missing_field_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_blender(tmp.path());
    std::fs::write(
        tmp.path().join("transforms_train.json"),
        r#"{"frames": []}"#,
    )
    .unwrap();
    let err = load_blender(tmp.path(), &BlenderOptions::default()).unwrap_err();
    assert!(matches!(err, Error::Json { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("camera_angle_x") && msg.contains("transforms_train.json"),
        "{msg}"
    );
}

#[test]
fn frame_with_missing_image_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_blender(tmp.path());
    std::fs::remove_file(tmp.path().join("train/r_1.png")).unwrap();
    let err = load_blender(tmp.path(), &BlenderOptions::default()).unwrap_err();
    assert!(
        matches!(&err, Error::MissingImage { frame: 1, image, .. } if image.ends_with("train/r_1.png")),
        "{err:?}"
    );
}

#[test]
fn indivisible_size_and_zero_factor_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_blender(tmp.path());
    let err_at = |downscale| {
        let opts = BlenderOptions {
            downscale,
            ..Default::default()
        };
        load_blender(tmp.path(), &opts).unwrap_err()
    };
    let err = err_at(3);
    assert!(is_image_size(&err, 4, 2), "{err:?}");
    let err = err_at(0);
    assert!(matches!(err, Error::InvalidDownscale(0)), "{err:?}");
}

#[test]
fn missing_train_json_is_an_io_error() {
    let tmp = tempfile::tempdir().unwrap();
    let err = load_blender(tmp.path(), &BlenderOptions::default()).unwrap_err();
    assert!(
        matches!(&err, Error::Io { path, .. } if path.ends_with("transforms_train.json")),
        "{err:?}"
    );
}
