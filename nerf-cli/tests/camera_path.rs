//! `nerf render --camera-path` (nerfstudio's camera_path.json) and `--range A..B`: a path
//! written from known poses renders what `--cameras` renders at those poses, and slices of a
//! path rendered apart give the frames of the whole, byte for byte, named by their index.

use std::path::Path;
use std::process::Output;

mod common;
use common::{argv, builtin_train, nerf, stderr};

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

/// The built-in scene's validation poses and intrinsics.
fn val_cameras() -> (Vec<camera::Pose>, camera::Intrinsics) {
    let p = scene::procedural_scene(&scene::ProceduralOptions::default()).unwrap();
    let val = p.dataset.val.unwrap();
    (val.poses().to_vec(), *val.intrinsics())
}

/// A camera_path.json of `poses` (OpenCV) with the vertical field of view of `k`.
fn camera_path_json(poses: &[camera::Pose], k: &camera::Intrinsics) -> String {
    let fov = 2.0
        * (0.5 * k.height() as f64 / k.fy() as f64)
            .atan()
            .to_degrees();
    let frames: Vec<serde_json::Value> = poses
        .iter()
        .map(|p| {
            let m = p.opengl_to_opencv().to_matrix(); // the same flip takes OpenCV to OpenGL
            let flat: Vec<f32> = m.iter().flatten().copied().collect();
            serde_json::json!({"camera_to_world": flat, "fov": fov, "aspect": 1.0})
        })
        .collect();
    serde_json::json!({
        "render_width": k.width(), "render_height": k.height(), "fps": 12,
        "camera_type": "perspective", "seconds": 1, "keyframes": [], "camera_path": frames,
    })
    .to_string()
}

fn png(path: &Path) -> Vec<f32> {
    let img = image::open(path).unwrap().to_rgb8();
    img.as_raw().iter().map(|&v| v as f32 / 255.0).collect()
}

#[test]
fn camera_paths_render_their_poses_and_slices_join_into_the_whole() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(nerf(d, &builtin_train("--preset fast", "60", 1, "run")));
    let (poses, k) = val_cameras();
    let poses = &poses[..6];
    std::fs::write(d.join("camera_path.json"), camera_path_json(poses, &k)).unwrap();
    // The same poses as an npz of OpenCV camera-to-world matrices.
    let flat: Vec<f64> = poses
        .iter()
        .flat_map(|p| p.to_matrix().concat())
        .map(f64::from)
        .collect();
    std::fs::write(
        d.join("cams.npz"),
        test_support::npz::npz(&[(
            "c2ws_test".to_string(),
            test_support::npy::npy_f64(&[6, 4, 4], &flat),
        )]),
    )
    .unwrap();
    ok(nerf(
        d,
        &argv("render run --camera-path camera_path.json --out path"),
    ));
    ok(nerf(d, &argv("render run --cameras cams.npz --out npz")));
    for i in 0..6 {
        let (a, b) = (
            png(&d.join(format!("path/frames/rgb_{i:03}.png"))),
            png(&d.join(format!("npz/frames/rgb_{i:03}.png"))),
        );
        let mse = a
            .iter()
            .zip(&b)
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum::<f64>()
            / a.len() as f64;
        // The focal length goes through the field of view and back: the same up to rounding.
        assert!(
            mse < 1e-5,
            "frame {i}: MSE {mse} between the camera path and the npz poses"
        );
    }
    assert!(d.join("path/rgb.gif").is_file());
    // Slices: 0..2, 2..5 and 5.. together are 0..6 (with --range the depth is scaled from
    // near to far, the same in every slice).
    let whole = "render run --camera-path camera_path.json --depth --range 0..6 --out whole";
    ok(nerf(d, &argv(whole)));
    for (r, out) in [("0..2", "a"), ("2..5", "b"), ("5..", "c")] {
        let o = ok(nerf(
            d,
            &argv(&format!(
                "render run --camera-path camera_path.json --depth --range {r} --out {out}"
            )),
        ));
        assert!(
            stderr(&o).contains(&format!("rendering frames {}", r.replace("5..", "5..6"))),
            "{}",
            stderr(&o)
        );
    }
    for i in 0..6 {
        let part = ["a", "a", "b", "b", "b", "c"][i];
        for name in [
            format!("rgb_{i:03}.png"),
            format!("depth_{i:03}.png"),
            format!("depth16_{i:03}.png"),
            format!("depth_{i:03}.npy"),
        ] {
            let (w, p) = (
                d.join("whole/frames").join(&name),
                d.join(part).join("frames").join(&name),
            );
            assert_eq!(
                std::fs::read(&w).unwrap(),
                std::fs::read(&p).unwrap(),
                "{name} of slice {part}"
            );
        }
    }
    let listing = |dir: &str| test_support::fs::entries(&d.join(dir).join("frames"));
    assert_eq!(
        listing("b")
            .iter()
            .filter(|f| f.starts_with("rgb_"))
            .count(),
        3
    );
}
