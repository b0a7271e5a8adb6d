//! The run directory: created (with its parents) and checked for writability before any
//! training starts; on failure nothing that this call created is left behind.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// The files of a run directory: `config.json` (how the run was set up; its model rebuilds from
/// it), `metrics.csv` (one row per logged step), `checkpoint.safetensors` (the model and
/// optimiser state, loadable from Python), `guard.json` (the non-finite-step guard at the
/// checkpoint), `summary.json` (a finished NeRF run's figures) and `val/` (validation renders).
pub const CONFIG_FILE: &str = nerf::checkpoint::CONFIG_FILE;
/// See [`CONFIG_FILE`].
pub const METRICS_FILE: &str = "metrics.csv";
/// See [`CONFIG_FILE`].
pub const CHECKPOINT_FILE: &str = nerf::checkpoint::CHECKPOINT_FILE;
/// See [`CONFIG_FILE`].
pub const GUARD_FILE: &str = "guard.json";
/// See [`CONFIG_FILE`].
pub const SUMMARY_FILE: &str = "summary.json";
/// See [`CONFIG_FILE`].
pub const VAL_DIR: &str = "val";

/// Create `dir` (and missing parents) and check that files can be written in it
/// ([`formats::ensure_dir`]). If that fails, the directories this call created are removed
/// again (only if still empty), so a refused `--out` leaves the file system as it was.
pub fn create(dir: &Path) -> anyhow::Result<()> {
    let created = missing_ancestors(dir);
    formats::ensure_dir(dir)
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

/// Removes the temporary files (`.NAME.XXXXXX.tmp`) that a run killed in the middle of an
/// atomic write leaves in `dir` and `dir/val`; returns how many it removed.
pub fn remove_stale_temp_files(dir: &Path) -> usize {
    let mut removed = 0;
    for d in [dir.to_path_buf(), dir.join(VAL_DIR)] {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            let ours = name.starts_with('.') && name.ends_with(".tmp");
            if ours && e.path().is_file() && std::fs::remove_file(e.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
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

    #[test]
    fn stale_temp_files_are_removed_and_others_kept() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path();
        std::fs::create_dir(p.join("val")).unwrap();
        for f in [
            ".checkpoint.safetensors.a1b2c3.tmp",
            "val/.step_000010.png.x.tmp",
            "metrics.csv",
            ".hidden",
            "notes.tmp",
        ] {
            std::fs::write(p.join(f), b"x").unwrap();
        }
        assert_eq!(remove_stale_temp_files(p), 2);
        assert!(p.join("metrics.csv").is_file() && p.join(".hidden").is_file());
        assert!(p.join("notes.tmp").is_file());
        assert!(!p.join(".checkpoint.safetensors.a1b2c3.tmp").exists());
    }
}
