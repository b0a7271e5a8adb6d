//! Atomic file writes: temp file in the same directory, fsync, rename over the target.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// The directory a path lives in (`.` for a bare file name).
pub(crate) fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Write `bytes` to `path` atomically.
///
/// The bytes go to a uniquely named temporary file (`.NAME.XXXXXX.tmp`) in the same directory,
/// which is flushed to disk (`fsync`) and then renamed over `path`; finally the directory
/// itself is synced so that the rename survives a power cut. A process killed at any moment
/// (even `kill -9`) leaves either the old file or the new one, never a half-written one; on
/// every error path the temporary file is removed.
///
/// The parent directory must exist (see [`ensure_dir`]). The new file gets mode `0644` on Unix.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("hello.txt");
/// formats::write_atomic(&path, b"hello").unwrap();
/// formats::write_atomic(&path, b"world").unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"world");
/// ```
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let dir = parent_dir(path);
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid_data(path, "the path has no file name"))?;
    if path.is_dir() {
        return Err(Error::invalid_data(path, "it is a directory"));
    }
    let prefix = format!(".{}.", name.to_string_lossy());
    let mut tmp = tempfile::Builder::new()
        .prefix(&prefix)
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(|e| Error::io("write", path, e))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .map_err(|e| Error::io("write", path, e))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(fs::Permissions::from_mode(0o644))
            .map_err(|e| Error::io("write", path, e))?;
    }
    // `persist` renames; on failure the returned error still owns the temp file and
    // dropping it deletes the file.
    tmp.persist(path)
        .map_err(|e| Error::io("rename onto", path, e.error))?;
    sync_dir(&dir);
    Ok(())
}

/// Sync a directory so that a rename inside it is durable. Best effort: some file systems
/// refuse to open or sync directories, which does not make the write itself fail.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Serialise `value` as pretty-printed JSON (with a final newline) and write it atomically.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("config.json");
/// formats::write_json_atomic(&path, &serde_json::json!({"lr": 0.01})).unwrap();
/// assert!(std::fs::read_to_string(&path).unwrap().contains("\"lr\": 0.01"));
/// ```
pub fn write_json_atomic(path: impl AsRef<Path>, value: &impl Serialize) -> Result<()> {
    let path = path.as_ref();
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|e| Error::encode(path, e))?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

/// Make sure `dir` exists (creating it and its parents) and that files can be created in it.
///
/// Writability is checked by creating and removing a temporary file, so a read-only
/// directory or file system is reported here, before a long run starts, rather than at the
/// first checkpoint.
///
/// ```
/// let root = tempfile::tempdir().unwrap();
/// let run = root.path().join("runs/fox");
/// formats::ensure_dir(&run).unwrap();
/// assert!(run.is_dir());
/// ```
pub fn ensure_dir(dir: impl AsRef<Path>) -> Result<()> {
    let dir = dir.as_ref();
    if dir.exists() && !dir.is_dir() {
        return Err(Error::invalid_data(dir, "it exists and is not a directory"));
    }
    fs::create_dir_all(dir).map_err(|e| Error::io("create directory", dir, e))?;
    tempfile::Builder::new()
        .prefix(".writable-check.")
        .tempfile_in(dir)
        .map_err(|e| Error::io("create files in directory", dir, e))?;
    Ok(())
}
