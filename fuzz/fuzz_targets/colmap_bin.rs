//! Bytes as a binary COLMAP model (`cameras.bin`, `images.bin`, `points3D.bin`, framed as
//! `common::colmap_parts` says): each file through its parser, then the three as a capture
//! beside three 4x4 photos `images/1.png` ... `3.png` through `scene::load_colmap` (at full
//! size and downscaled by 2).
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((c, i, p)) = common::colmap_parts(data) else {
        return;
    };
    let name = std::path::Path::new("x.bin");
    let _ = scene::parse_cameras_bin(c, name);
    let _ = scene::parse_images_bin(i, name);
    let _ = scene::parse_points_bin(p, name);
    let dir = common::colmap_folder("colmap_bin");
    let sparse = dir.join("sparse/0");
    std::fs::write(sparse.join("cameras.bin"), c).unwrap();
    std::fs::write(sparse.join("images.bin"), i).unwrap();
    std::fs::write(sparse.join("points3D.bin"), p).unwrap();
    for downscale in [1, 2] {
        let options = scene::LoadOptions {
            downscale,
            holdout_every: 2,
            ..Default::default()
        };
        let _ = scene::load_colmap(dir, &options);
    }
});
