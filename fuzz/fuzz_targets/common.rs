//! Shared by the targets: a scratch folder in memory (`/dev/shm`) per process. (The JSON
//! targets' tiny valid PNG frames are `test_support::png::write_rgba_png`'s.)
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

/// The three files of a COLMAP model framed in one input: two little-endian `u16` lengths,
/// then `cameras`, `images` and (the rest) `points3D`. `None` when the input is too short for
/// the lengths it states.
pub fn colmap_parts(data: &[u8]) -> Option<(&[u8], &[u8], &[u8])> {
    let a = u16::from_le_bytes([*data.first()?, *data.get(1)?]) as usize;
    let b = u16::from_le_bytes([*data.get(2)?, *data.get(3)?]) as usize;
    let rest = data.get(4..)?;
    let cameras = rest.get(..a)?;
    let images = rest.get(a..a + b)?;
    Some((cameras, images, &rest[a + b..]))
}

/// A capture folder `NAME/` in the scratch folder with `images/1.png` ... `images/3.png`
/// (4x4 RGBA) and `sparse/0/`, created once per process.
pub fn colmap_folder(name: &str) -> &'static Path {
    static DIRS: OnceLock<std::sync::Mutex<Vec<(String, &'static Path)>>> = OnceLock::new();
    let dirs = DIRS.get_or_init(Default::default);
    let mut dirs = dirs.lock().unwrap();
    if let Some((_, d)) = dirs.iter().find(|(n, _)| n == name) {
        return d;
    }
    let dir: &'static Path = Box::leak(scratch().join(name).into_boxed_path());
    for i in 1..=3 {
        test_support::png::write_rgba_png(&dir.join(format!("images/{i}.png")), 4, 4);
    }
    std::fs::create_dir_all(dir.join("sparse/0")).unwrap();
    dirs.push((name.to_owned(), dir));
    dir
}
