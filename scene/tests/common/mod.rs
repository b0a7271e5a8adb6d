//! Shared helpers: locating the real data, and writing small npz / Blender fixtures.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};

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

/// The bytes of a version-1 `.npy` file of `descr` (e.g. `<f8`) and `shape` holding `body`.
pub fn npy(descr: &str, shape: &[usize], body: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut h = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {tuple}, }}");
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(body);
    out
}

/// `.npy` bytes of f64 values.
pub fn npy_f64(shape: &[usize], v: &[f64]) -> Vec<u8> {
    let body: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    npy("<f8", shape, &body)
}

/// Writes an npz (stored, uncompressed, like `np.savez`) of `(name, npy bytes)` members.
pub fn write_npz(path: &Path, members: &[(&str, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in members {
        zip.start_file(format!("{name}.npy"), opts).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// Camera-to-world 4x4 (row-major) of a camera at `(0, 0, z)` with identity rotation.
pub fn pose_at(z: f64) -> [f64; 16] {
    [
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., z, 0., 0., 0., 1.,
    ]
}

/// The members of a valid tiny course npz: `n` train images of 2x2 pixels, one val view,
/// two test poses, focal 2.
pub fn tiny_npz_members(n: usize) -> Vec<(&'static str, Vec<u8>)> {
    let poses = |k: usize| -> Vec<f64> { (0..k).flat_map(|i| pose_at(4.0 + i as f64)).collect() };
    let images =
        |k: usize| -> Vec<u8> { (0..k * 2 * 2 * 3).map(|i| (i * 10 % 256) as u8).collect() };
    vec![
        ("images_train", npy("|u1", &[n, 2, 2, 3], &images(n))),
        ("c2ws_train", npy_f64(&[n, 4, 4], &poses(n))),
        ("images_val", npy("|u1", &[1, 2, 2, 3], &images(1))),
        ("c2ws_val", npy_f64(&[1, 4, 4], &poses(1))),
        ("c2ws_test", npy_f64(&[2, 4, 4], &poses(2))),
        ("focal", npy_f64(&[], &[2.0])),
    ]
}

/// Replaces (or adds) member `name`.
pub fn with_member(
    mut members: Vec<(&'static str, Vec<u8>)>,
    name: &'static str,
    bytes: Vec<u8>,
) -> Vec<(&'static str, Vec<u8>)> {
    members.retain(|(n, _)| *n != name);
    members.push((name, bytes));
    members
}
