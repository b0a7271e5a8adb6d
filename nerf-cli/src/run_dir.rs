//! The run directory: created (with its parents) and checked for writability before any
//! training starts; on failure nothing that this call created is left behind.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Create `dir` (and missing parents) and check that files can be written in it
/// ([`artifacts::ensure_dir`]). If that fails, the directories this call created are removed
/// again (only if still empty), so a refused `--out` leaves the file system as it was.
pub fn create(dir: &Path) -> anyhow::Result<()> {
    let created = missing_ancestors(dir);
    artifacts::ensure_dir(dir)
        .inspect_err(|_| {
            for d in &created {
                let _ = std::fs::remove_dir(d); // deepest first; fails harmlessly if not empty
            }
        })
        .with_context(|| format!("cannot use {} as the run directory", dir.display()))
}

/// [`create`] `dir`, then run `f`; if `f` fails, the directories this call created are
/// removed again (only if still empty), so that a run refused after its directory was checked
/// (say, its model) leaves nothing behind either.
pub fn create_then<T>(dir: &Path, f: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
    let created = missing_ancestors(dir);
    create(dir)?;
    f().inspect_err(|_| {
        for d in &created {
            let _ = std::fs::remove_dir(d);
        }
    })
}

/// `dir` and those of its ancestors that do not exist yet, deepest first.
fn missing_ancestors(dir: &Path) -> Vec<PathBuf> {
    dir.ancestors()
        .filter(|p| !p.as_os_str().is_empty())
        .take_while(|p| !p.exists())
        .map(Path::to_path_buf)
        .collect()
}

/// The default run directory for an image: `runs/{prefix}-{stem}` (`image` when the path has
/// no file stem).
pub fn default_for(image: &Path, prefix: &str, suffix: &str) -> PathBuf {
    let stem = image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "image".into());
    PathBuf::from("runs").join(format!("{prefix}-{stem}{suffix}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_dir_is_named_after_the_image_stem() {
        assert_eq!(
            default_for(Path::new("data/fox.jpg"), "fit-image", ""),
            Path::new("runs/fit-image-fox")
        );
        assert_eq!(
            default_for(Path::new("/"), "fit-image", "-sweep"),
            Path::new("runs/fit-image-image-sweep")
        );
    }

    #[test]
    fn a_refused_directory_leaves_nothing_behind() {
        let root = tempfile::tempdir().unwrap();
        let file = root.path().join("file");
        std::fs::write(&file, b"x").unwrap();
        assert!(create(&file.join("a/b")).is_err());
        assert!(create(&file).is_err());
        let entries: Vec<_> = std::fs::read_dir(root.path()).unwrap().collect();
        assert_eq!(entries.len(), 1);

        let ok = root.path().join("x/y/z");
        create(&ok).unwrap();
        assert!(ok.is_dir());
    }
}
