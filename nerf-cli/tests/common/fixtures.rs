//! Small input files crafted in code for the corpus test: Blender and instant-ngp transforms
//! files, and safetensors header surgery (the `.npy` / `.npz` and PNG writers are
//! `test_support`'s).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// A transforms file: `top` (JSON object members, each followed by a comma, or empty) and one
/// frame per `file_path`, each an identity rotation at `z = 3 + i`.
pub fn transforms(top: &str, paths: &[&str]) -> String {
    let frames: Vec<String> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| {
            format!(
                r#"{{"file_path": "{p}", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, {}], [0, 0, 0, 1]]}}"#,
                3 + i
            )
        })
        .collect();
    format!("{{{top}\"frames\": [{}]}}", frames.join(", "))
}

/// Writes `bytes` at `dir/rel`, creating folders.
pub fn put(dir: &Path, rel: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A safetensors file split into its JSON header and its data.
pub fn split_safetensors(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    (header, bytes[8 + n..].to_vec())
}

/// A safetensors file from a JSON header and data (the header padded with spaces to 8 bytes).
pub fn join_safetensors(header: &serde_json::Value, data: &[u8]) -> Vec<u8> {
    let mut h = serde_json::to_vec(header).unwrap();
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(data);
    out
}

/// Every file under `dir` with its length, sorted: what a refused command must leave as it
/// found it.
pub fn listing(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let len = e.metadata().unwrap().len();
            if p.is_dir() {
                stack.push(p.clone());
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), 0));
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), len));
            }
        }
    }
    out.sort();
    out
}
