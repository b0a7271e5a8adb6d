//! Shared helpers: locating the real data (the npz / PNG fixture writers are `test_support`'s).
#![allow(dead_code)]

use std::path::PathBuf;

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
