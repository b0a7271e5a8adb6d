//! Shared helpers: locating the real data, comparing pixels, matching errors (the npz / PNG
//! fixture writers are `test_support`'s).
#![allow(dead_code)]

use std::path::PathBuf;

use scene::Error;

/// The shared data folder (`NERF_DATA_DIR`, default the workspace's `../shared/data`) if it
/// holds `needed`; otherwise prints "SKIPPED ..." and returns `None`, or panics when
/// `NERF_REQUIRE_DATA=1`.
pub fn data_dir(test: &str, needed: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("NERF_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data"))
        });
    if dir.join(needed).exists() {
        return Some(dir);
    }
    let msg = format!("{test}: {} not found", dir.join(needed).display());
    if std::env::var("NERF_REQUIRE_DATA").as_deref() == Ok("1") {
        panic!("{msg} and NERF_REQUIRE_DATA=1");
    }
    println!("SKIPPED {msg}");
    None
}

/// The real Blender lego scene, `nerf_synthetic/lego` of the [`data_dir`], if it holds
/// `file`; otherwise as [`data_dir`] (skipped or a panic).
pub fn lego_dir(test: &str, file: &str) -> Option<PathBuf> {
    data_dir(test, &format!("nerf_synthetic/lego/{file}")).map(|d| d.join("nerf_synthetic/lego"))
}

/// The largest `|a_i - b_i|` over the pairs of `a` and `b` (0 when empty).
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max)
}

/// Whether `err` is an [`Error::ImageSize`] refusing an image of `width` x `height` pixels.
pub fn is_image_size(err: &Error, width: u32, height: u32) -> bool {
    matches!(err, Error::ImageSize { width: w, height: h, .. } if (*w, *h) == (width, height))
}
