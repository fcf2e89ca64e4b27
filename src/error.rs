//! The library's one error type. Every bad input becomes one of these, naming what and where.
//!
//! An [`Error`] is of one of the spec's classes (spec/SDV.md §11, [`Class`]), and what it
//! carries says what is wrong as data, so that a caller (the C library's statuses, the Python
//! exceptions, a reader fed bytes as they arrive) decides by [`Error::class`] and the kinds,
//! never by the message:
//!
//! - [`Error::Invalid`] carries an [`Invalid`]: a `.sdv` rule broken ([`FormatError`], each
//!   citing its spec section), a malformed mesh, volume or image file (file, line, what), or
//!   an argument out of range;
//! - [`Error::Truncated`] is the file that ends before its payload (class Invalid, §8.1);
//! - [`Error::NotSupported`] and [`Error::TooLarge`] carry their message (the format's kinds of
//!   these classes are [`FormatError`]s too, turned into the message by `From`);
//! - [`Error::Io`] names the file; [`Error::Cancelled`] is a progress callback's stop.

use std::path::PathBuf;

pub use crate::format::error::{FormatError, Lengths, Order};

/// Everything that can go wrong in libsdv.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// Input that is malformed: the [`Invalid`] says what and where.
    #[error("{0}")]
    Invalid(Invalid),
    /// Input that is well formed but uses something this version does not support.
    #[error("not supported: {0}")]
    NotSupported(String),
    /// A request that would exceed a limit (memory, dimensions) before anything is allocated:
    /// the message names the quantity, its value and the limit.
    #[error("too large: {0}")]
    TooLarge(String),
    /// A file that ends before its payload starts (spec §8.1): of the spec's class Invalid, but
    /// its own kind, so that a reader fed bytes as they arrive can ask for more.
    #[error(
        "file is {have} bytes, shorter than its header (it ends inside {inside}): at least \
         {need} bytes are needed before the payload starts (spec §8.1)"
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
    /// ([`Progress`](crate::Progress)); it returns nothing.
    #[error("cancelled by the progress callback")]
    Cancelled,
}

/// What is malformed, for [`Error::Invalid`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Invalid {
    /// A `.sdv` file breaks a rule of the spec (§3–§10) of class Invalid.
    #[error(transparent)]
    Format(FormatError),
    /// A mesh, volume or image file (PLY, OBJ, OFF, STL, glTF, NRRD, MetaImage, VTK, NIfTI,
    /// INR, raw; a glTF or EXR being written) is malformed or cannot hold what is asked: `file`
    /// names it, `line` is the 1-based line of a text file where there is one, `what` says
    /// what is wrong.
    #[error("{file}: {}{what}", line.map_or(String::new(), |l| format!("line {l}: ")))]
    File {
        /// The file, by name.
        file: String,
        /// Its 1-based line, for a text file.
        line: Option<usize>,
        /// What is wrong.
        what: String,
    },
    /// An argument, option or in-memory input that breaks a precondition (a quantisation step
    /// that is not positive, a mesh with no triangles, a level the file does not have), in
    /// words.
    #[error("{0}")]
    Argument(String),
}

/// The spec's error classes (spec §11), and the two the library adds: what the C statuses and
/// the Python exceptions map from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Class {
    /// An I/O failure.
    Io,
    /// Malformed input (a file that ends before its payload is of this class).
    Invalid,
    /// Well formed, but not supported by this reader.
    NotSupported,
    /// Beyond a limit.
    TooLarge,
    /// Stopped by a progress callback.
    Cancelled,
}

impl Error {
    /// An [`Invalid::Argument`]: an argument or input out of range, said in words.
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(Invalid::Argument(msg.into()))
    }

    /// Same as [`Error::invalid`], by the name of what it is.
    pub fn argument(msg: impl Into<String>) -> Self {
        Error::invalid(msg)
    }

    /// An [`Invalid::File`]: `what` is wrong in `file`, at `line` if the file has lines.
    pub fn file(
        file: impl std::fmt::Display,
        line: Option<usize>,
        what: impl Into<String>,
    ) -> Self {
        Error::Invalid(Invalid::File {
            file: file.to_string(),
            line,
            what: what.into(),
        })
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// This error as one in `file`: an [`Invalid::Argument`] becomes an [`Invalid::File`] of
    /// `file`, a NotSupported or TooLarge message is prefixed with it; other errors (which
    /// name their file already, or are of a `.sdv` file read from memory) are unchanged.
    pub fn in_file(self, file: impl std::fmt::Display) -> Self {
        match self {
            Error::Invalid(Invalid::Argument(m)) => Error::file(&file, None, m),
            Error::NotSupported(m) => Error::NotSupported(format!("{file}: {m}")),
            Error::TooLarge(m) => Error::TooLarge(format!("{file}: {m}")),
            e => e,
        }
    }

    /// The error's class (spec §11).
    pub fn class(&self) -> Class {
        match self {
            Error::Io { .. } => Class::Io,
            Error::Invalid(_) | Error::Truncated { .. } => Class::Invalid,
            Error::NotSupported(_) => Class::NotSupported,
            Error::TooLarge(_) => Class::TooLarge,
            Error::Cancelled => Class::Cancelled,
        }
    }

    /// What is malformed, for an error of [`Error::Invalid`].
    pub fn kind(&self) -> Option<&Invalid> {
        match self {
            Error::Invalid(k) => Some(k),
            _ => None,
        }
    }

    /// The `.sdv` rule broken, for an [`Invalid::Format`] error.
    pub fn format_error(&self) -> Option<&FormatError> {
        match self.kind() {
            Some(Invalid::Format(f)) => Some(f),
            _ => None,
        }
    }
}

impl From<FormatError> for Error {
    /// The error of `e`'s class: [`Error::Invalid`] keeps the kind, [`Error::NotSupported`]
    /// and [`Error::TooLarge`] its message.
    fn from(e: FormatError) -> Error {
        match e.class() {
            Class::NotSupported => Error::NotSupported(e.to_string()),
            Class::TooLarge => Error::TooLarge(e.to_string()),
            _ => Error::Invalid(Invalid::Format(e)),
        }
    }
}

/// `Result` with the library's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_and_kinds() {
        let e = Error::invalid("quantisation step 0 must be positive");
        assert_eq!(e.class(), Class::Invalid);
        assert_eq!(
            e.kind(),
            Some(&Invalid::Argument(
                "quantisation step 0 must be positive".into()
            ))
        );
        assert!(e.format_error().is_none());
        let t = Error::Truncated {
            have: 3,
            need: 100,
            inside: "the signature".into(),
        };
        assert_eq!(t.class(), Class::Invalid);
        assert!(t.kind().is_none());
        assert_eq!(Error::TooLarge("x".into()).class(), Class::TooLarge);
        assert_eq!(Error::NotSupported("x".into()).class(), Class::NotSupported);
        assert_eq!(Error::Cancelled.class(), Class::Cancelled);
        let io = Error::io("a.ply", std::io::Error::other("gone"));
        assert_eq!(io.class(), Class::Io);
    }

    #[test]
    fn a_file_error_names_file_and_line() {
        let e = Error::file("a.obj", Some(7), "face index 9 is out of range");
        assert_eq!(e.to_string(), "a.obj: line 7: face index 9 is out of range");
        assert_eq!(
            Error::file("a.stl", None, "declares 2 triangles").to_string(),
            "a.stl: declares 2 triangles"
        );
        // An error in words becomes one of the file; one that names its file stays as it is.
        let e = Error::invalid("mesh has no triangles").in_file("m.ply");
        assert_eq!(
            e.kind(),
            Some(&Invalid::File {
                file: "m.ply".into(),
                line: None,
                what: "mesh has no triangles".into()
            })
        );
        assert_eq!(e.to_string(), "m.ply: mesh has no triangles");
        let e = Error::file("a.obj", Some(7), "bad").in_file("b.obj");
        assert_eq!(e.to_string(), "a.obj: line 7: bad");
        let e = Error::TooLarge("grid 9x9x9".into()).in_file("v.nrrd");
        assert_eq!(e.to_string(), "too large: v.nrrd: grid 9x9x9");
    }
}
