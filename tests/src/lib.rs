//! Helpers for the end-to-end tests: where the shared data lives.
#![deny(missing_docs)]

use std::path::PathBuf;

/// The folder of the project's real data: `$NERF_DATA_DIR`, or `../shared/data` from the
/// workspace root.
pub fn data_dir() -> PathBuf {
    match std::env::var_os("NERF_DATA_DIR") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
    }
}

/// Returns the path of `rel` inside the data folder, or `None` after printing that the test is
/// skipped. With `NERF_REQUIRE_DATA=1` (set by CI) a missing file is a failure instead.
pub fn data_file(test: &str, rel: &str) -> Option<PathBuf> {
    let p = data_dir().join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var_os("NERF_REQUIRE_DATA").is_some_and(|v| v == "1") {
        panic!(
            "{test}: required data file {} is missing (NERF_REQUIRE_DATA=1)",
            p.display()
        );
    }
    eprintln!(
        "SKIPPED {test}: {} not found (set NERF_DATA_DIR)",
        p.display()
    );
    None
}
