//! The inputs that once crashed a fuzz target (`fuzz/regressions/<target>/*`, see
//! fuzz/README.md), run through the same loaders as the targets: each must now load or be
//! refused with an error, never panic. (The `checkpoint` target's inputs are run by
//! nerf-cli's corpus test.)

use std::path::{Path, PathBuf};

use test_support::png::write_rgba_png;

fn inputs(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/regressions")
        .join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_none_or(|e| e != "md"))
        .collect();
    files.sort();
    files
}

#[test]
fn npz_regressions_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("data.npz");
    for input in inputs("npz") {
        std::fs::copy(&input, &path).unwrap();
        let _ = scene::load(&path, &scene::LoadOptions::default());
    }
}

#[test]
fn blender_json_regressions_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_rgba_png(&d.join("train/r_0.png"), 4, 4);
    write_rgba_png(&d.join("train/r_1.png"), 4, 4);
    write_rgba_png(&d.join("train/r_2.png"), 8, 4);
    for input in inputs("blender_json") {
        std::fs::copy(&input, d.join("transforms_train.json")).unwrap();
        let _ = scene::load_blender(d, &scene::BlenderOptions::default());
        let options = scene::LoadOptions {
            holdout_every: 2,
            ..Default::default()
        };
        let _ = scene::load(d, &options);
    }
}

#[test]
fn ngp_json_regressions_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for i in 0..3 {
        write_rgba_png(&d.join(format!("images/{i}.png")), 4, 4);
    }
    write_rgba_png(&d.join("images/odd.png"), 3, 5);
    let json = d.join("transforms.json");
    for input in inputs("ngp_json") {
        std::fs::copy(&input, &json).unwrap();
        let _ = scene::load_ngp(&json, &scene::LoadOptions::default());
        let half = scene::LoadOptions {
            downscale: 2,
            holdout_every: 0,
            ..Default::default()
        };
        let _ = scene::load_ngp(&json, &half);
    }
}

#[test]
fn image_regressions_do_not_panic() {
    for input in inputs("image") {
        let bytes = std::fs::read(&input).unwrap();
        if let Ok(d) = scene::decode_image_bytes(&bytes, &input) {
            let _ = d.conversion(scene::Background::White);
            assert!(d.rgba.iter().all(|v| (0.0..=1.0).contains(v)), "{input:?}");
        }
    }
}

/// The COLMAP targets' inputs: two `u16` lengths, then cameras, images and points3D (as
/// `fuzz/fuzz_targets/common.rs` frames them), written beside three 4x4 photos and loaded.
#[test]
fn colmap_regressions_do_not_panic() {
    for (target, ext) in [("colmap_bin", "bin"), ("colmap_text", "txt")] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for i in 1..=3 {
            write_rgba_png(&d.join(format!("images/{i}.png")), 4, 4);
        }
        let sparse = d.join("sparse/0");
        std::fs::create_dir_all(&sparse).unwrap();
        for input in inputs(target) {
            let data = std::fs::read(&input).unwrap();
            if data.len() < 4 {
                continue;
            }
            let a = u16::from_le_bytes([data[0], data[1]]) as usize;
            let b = u16::from_le_bytes([data[2], data[3]]) as usize;
            let rest = &data[4..];
            if rest.len() < a + b {
                continue;
            }
            for (name, bytes) in [
                ("cameras", &rest[..a]),
                ("images", &rest[a..a + b]),
                ("points3D", &rest[a + b..]),
            ] {
                std::fs::write(sparse.join(format!("{name}.{ext}")), bytes).unwrap();
            }
            let _ = scene::load_colmap(d, &scene::LoadOptions::default());
        }
    }
}
