//! Shared by the targets: a scratch folder in memory (`/dev/shm`) per process, and tiny
//! valid PNG frames for the JSON targets.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// `/dev/shm/nerf-fuzz-<pid>` (or the temp dir where `/dev/shm` is missing), created once.
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = Path::new("/dev/shm");
        let base = if base.is_dir() {
            base.to_path_buf()
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("nerf-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    })
}

/// Writes a `w x h` RGBA PNG (a gradient, half transparent) at `path`.
pub fn write_png(path: &Path, w: u32, h: u32) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let img = image::RgbaImage::from_fn(w, h, |x, y| {
        image::Rgba([
            (40 * x) as u8,
            (40 * y) as u8,
            128,
            if x % 2 == 0 { 255 } else { 128 },
        ])
    });
    img.save(path).unwrap();
}
