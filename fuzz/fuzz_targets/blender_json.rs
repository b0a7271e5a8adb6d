//! Bytes as `transforms_train.json` of a Blender folder holding two 4x4 RGBA frames,
//! `train/r_0.png` and `train/r_1.png` (the seeds name them as `./train/r_0`), read by
//! `scene::load_blender` and by `scene::load` (which, without `transforms_val.json`, holds
//! out frames through the instant-ngp reader).
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fn folder() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::scratch().join("blender");
        test_support::png::write_rgba_png(&dir.join("train/r_0.png"), 4, 4);
        test_support::png::write_rgba_png(&dir.join("train/r_1.png"), 4, 4);
        test_support::png::write_rgba_png(&dir.join("train/r_2.png"), 8, 4);
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let dir = folder();
    std::fs::write(dir.join("transforms_train.json"), data).unwrap();
    let _ = scene::load_blender(dir, &scene::BlenderOptions::default());
    let options = scene::LoadOptions {
        holdout_every: 2,
        ..Default::default()
    };
    let _ = scene::load(dir, &options);
});
