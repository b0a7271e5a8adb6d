//! Bytes as a text COLMAP model (`cameras.txt`, `images.txt`, `points3D.txt`, framed as
//! `common::colmap_parts` says): each file through its parser when it is UTF-8, then the three
//! as a capture beside three 4x4 photos `images/1.png` ... `3.png` through
//! `scene::load_colmap`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((c, i, p)) = common::colmap_parts(data) else {
        return;
    };
    let name = std::path::Path::new("x.txt");
    for (bytes, parse) in [
        (c, (|t, n| scene::parse_cameras_txt(t, n).map(drop)) as fn(&str, &std::path::Path) -> _),
        (i, |t, n| scene::parse_images_txt(t, n).map(drop)),
        (p, |t, n| scene::parse_points_txt(t, n).map(drop)),
    ] {
        if let Ok(text) = std::str::from_utf8(bytes) {
            let _: Result<(), scene::Error> = parse(text, name);
        }
    }
    let dir = common::colmap_folder("colmap_text");
    let sparse = dir.join("sparse/0");
    std::fs::write(sparse.join("cameras.txt"), c).unwrap();
    std::fs::write(sparse.join("images.txt"), i).unwrap();
    std::fs::write(sparse.join("points3D.txt"), p).unwrap();
    let _ = scene::load_colmap(dir, &scene::LoadOptions::default());
});
