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
    /// A file that ends before its payload starts (spec §8.1): of the spec's class Invalid, but
    /// its own kind, so that a reader fed bytes as they arrive can ask for more.
    #[error(
        "file is {have} bytes, shorter than its header (it ends inside {inside}): at least \
         {need} bytes are needed before the payload starts"
    )]
    Truncated {
        /// Bytes present.
        have: usize,
        /// A lower bound on the bytes before the payload (spec §8.1).
        need: usize,
        /// Where the bytes end: the signature or a chunk, named.
        inside: String,
    },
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
