//! The crate's error type: every variant names the file and says what went wrong. Its
//! constructors are public so that crates writing files through this one (`pictures`) report
//! their errors the same way.

use std::io;
use std::path::{Path, PathBuf};

/// Everything that can go wrong while writing or reading a run's files.
///
/// The `Display` form is one readable line that names the file, e.g.
/// `cannot write runs/x/final.png: permission denied`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An operating-system error while touching `path`.
    #[error("cannot {action} {}: {}", path.display(), io_reason(source))]
    Io {
        /// What was being done: "write", "read", "create directory", "rename onto", ...
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The data handed in cannot be written to `path` (NaN pixels, mismatched sizes, ...).
    #[error("cannot write {}: {reason}", path.display())]
    InvalidData {
        /// The file that was to be written.
        path: PathBuf,
        /// What was wrong with the data.
        reason: String,
    },
    /// Bad arguments to a function that does not touch a file (image conversion, stacking).
    #[error("invalid input: {reason}")]
    InvalidInput {
        /// What was wrong.
        reason: String,
    },
    /// An encoder (PNG, GIF, JSON, safetensors, chart drawing) failed.
    #[error("cannot encode {}: {reason}", path.display())]
    Encode {
        /// The file that was to be written.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
    /// A metrics CSV file is not what the caller expects (header mismatch, bad row length).
    #[error("metrics file {}: {reason}", path.display())]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A checkpoint file is unreadable, malformed, or does not hold the expected tensors.
    #[error("checkpoint {}: {}{reason}", path.display(), tensor_prefix(tensor))]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// The tensor concerned, when the problem is about one tensor.
        tensor: Option<String>,
        /// What was wrong.
        reason: String,
    },
}

impl Error {
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Error::Io { path, .. }
            | Error::InvalidData { path, .. }
            | Error::Encode { path, .. }
            | Error::Csv { path, .. }
            | Error::Checkpoint { path, .. } => Some(path),
            Error::InvalidInput { .. } => None,
        }
    }

    /// An [`Error::Io`]: `action` ("write", "read", ...) on `path` failed with `source`.
    pub fn io(action: &'static str, path: &Path, source: io::Error) -> Self {
        Error::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }

    /// An [`Error::InvalidData`]: the data for `path` cannot be written, because of `reason`.
    pub fn invalid_data(path: &Path, reason: impl Into<String>) -> Self {
        Error::InvalidData {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }

    /// An [`Error::Encode`]: an encoder for `path` failed with the message `reason`.
    pub fn encode(path: &Path, reason: impl ToString) -> Self {
        Error::Encode {
            path: path.to_path_buf(),
            reason: reason.to_string(),
        }
    }

    /// An [`Error::InvalidInput`]: bad arguments to a function that touches no file.
    pub fn input(reason: impl Into<String>) -> Self {
        Error::InvalidInput {
            reason: reason.into(),
        }
    }

    /// Attach a path to a path-less `InvalidInput` error (other errors are returned unchanged).
    pub fn at(self, path: &Path) -> Self {
        match self {
            Error::InvalidInput { reason } => Error::invalid_data(path, reason),
            other => other,
        }
    }
}

/// A short lower-case reason ("permission denied", "not found") for the common kinds, the
/// full OS message otherwise.
fn io_reason(e: &io::Error) -> String {
    use io::ErrorKind::*;
    match e.kind() {
        NotFound => "no such file or directory".into(),
        PermissionDenied | AlreadyExists | WouldBlock | InvalidInput | InvalidData | TimedOut
        | WriteZero | Interrupted | Unsupported | UnexpectedEof | OutOfMemory | StorageFull
        | ReadOnlyFilesystem | NotADirectory | IsADirectory | DirectoryNotEmpty => {
            e.kind().to_string()
        }
        _ => e.to_string(),
    }
}

fn tensor_prefix(tensor: &Option<String>) -> String {
    match tensor {
        Some(name) => format!("tensor \"{name}\": "),
        None => String::new(),
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
