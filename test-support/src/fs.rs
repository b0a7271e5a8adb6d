//! Looking at what a test wrote.

use std::path::Path;

/// The names of the entries of a directory, sorted (panics when it cannot be read).
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// std::fs::write(dir.path().join("b.csv"), "").unwrap();
/// std::fs::write(dir.path().join("a.json"), "").unwrap();
/// assert_eq!(test_support::fs::entries(dir.path()), ["a.json", "b.csv"]);
/// ```
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("reading {}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
