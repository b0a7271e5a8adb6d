//! Bytes as a course `.npz` file, through `scene::load` (which calls `scene::load_npz`).
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch().join("data.npz");
    std::fs::write(&path, data).unwrap();
    // Any error is fine; a panic, an abort or an oversized allocation is a bug.
    let _ = scene::load(&path, &scene::LoadOptions::default());
});
