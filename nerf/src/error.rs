//! The crate's error type.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// What went wrong in building, training, rendering or checkpointing a radiance field.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of its domain.
    #[error("invalid configuration: {what} must be {requirement}, got {value}")]
    Config {
        /// The setting.
        what: &'static str,
        /// Its domain in words.
        requirement: &'static str,
        /// The value given.
        value: String,
    },
    /// The MLP crate refused an operation.
    #[error("mlp: {0}")]
    Mlp(#[from] mlp::Error),
    /// The encoding crate refused an operation.
    #[error("encoding: {0}")]
    Encoding(#[from] encoding::Error),
    /// The sampling crate refused an operation.
    #[error("sampling: {0}")]
    Sampling(#[from] sampling::Error),
    /// Volume compositing refused its input (e.g. a non-finite density).
    #[error("volume: {0}")]
    Volume(#[from] volume::Error),
    /// The camera crate refused an operation.
    #[error("camera: {0}")]
    Camera(#[from] camera::Error),
    /// A dataset refused a request (e.g. the rays of a view).
    #[error("{0}")]
    Scene(#[from] scene::Error),
    /// Writing or reading a file failed.
    #[error("{0}")]
    Formats(#[from] formats::Error),
    /// A checkpoint does not fit the configuration it is loaded with.
    #[error("{}: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// A `config.json` is malformed.
    #[error("{}: {source}", path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        #[source]
        source: serde_json::Error,
    },
    /// The loss or a gradient became non-finite.
    #[error("non-finite {what} at step {step}")]
    NonFinite {
        /// What became non-finite.
        what: &'static str,
        /// The training step.
        step: u64,
    },
}

impl Error {
    pub(crate) fn config(
        what: &'static str,
        requirement: &'static str,
        value: impl ToString,
    ) -> Self {
        Error::Config {
            what,
            requirement,
            value: value.to_string(),
        }
    }
}
