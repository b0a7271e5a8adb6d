//! Bytes as an instant-ngp / nerfstudio `transforms.json` in a folder holding three 4x4
//! RGBA frames, `images/0.png` ... `images/2.png` (the seeds name them), read by
//! `scene::load_ngp` at full size and downscaled by 2.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fn folder() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::scratch().join("ngp");
        for i in 0..3 {
            test_support::png::write_rgba_png(&dir.join(format!("images/{i}.png")), 4, 4);
        }
        test_support::png::write_rgba_png(&dir.join("images/odd.png"), 3, 5);
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let dir = folder();
    let json = dir.join("transforms.json");
    std::fs::write(&json, data).unwrap();
    let _ = scene::load_ngp(&json, &scene::LoadOptions::default());
    let half = scene::LoadOptions {
        downscale: 2,
        holdout_every: 0,
        ..Default::default()
    };
    let _ = scene::load_ngp(&json, &half);
});
