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
