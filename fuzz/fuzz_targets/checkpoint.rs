//! Bytes as `checkpoint.safetensors` of a run directory (with a valid `config.json` beside
//! it), read as the CLI's `render` / `eval` do (`nerf::load_model`, which reads either format
//! by its `format` metadata), and by each format's own loader (`nerf::checkpoint::load`,
//! `nerf::fast::checkpoint::load`, which `train --resume` uses). The seeds are real checkpoints of both
//! presets (fuzz/gen_seeds.sh).
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fn folder() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::scratch().join("run");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("config.json"),
            br#"{"data": {"path": "builtin:procedural", "options": {"background": "black", "downscale": 1, "holdout_every": 8}}}"#,
        )
        .unwrap();
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let dir = folder();
    std::fs::write(dir.join("checkpoint.safetensors"), data).unwrap();
    let _ = nerf::load_model(dir);
    let _ = nerf::checkpoint::load(dir);
    let _ = nerf::fast::checkpoint::load(dir);
});
