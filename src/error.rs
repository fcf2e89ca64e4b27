//! The library's one error type. Every bad input becomes one of these, naming what and where.

use std::path::PathBuf;

/// Everything that can go wrong in libsdv.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Input that is malformed: `what` says where (file, line, field) and what is wrong.
    #[error("{0}")]
    Invalid(String),
    /// Input that is well formed but uses something this version does not support.
    #[error("not supported: {0}")]
    NotSupported(String),
    /// A request that would exceed a limit (memory, dimensions) before anything is allocated.
    #[error("too large: {0}")]
    TooLarge(String),
    /// A long call stopped because its progress callback asked it to
    /// ([`crate::progress`]); it returns nothing.
    #[error("cancelled by the progress callback")]
    Cancelled,
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// `Result` with the library's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
