//! What is wrong with a `.sdv` file, as data (spec/SDV.md §3–§11): one variant per rule of the
//! spec a file can break, each message naming the chunk, the byte offset where there is one,
//! and the spec section.
//!
//! A `FormatError` has the spec's class ([`FormatError::class`], §11); it becomes an
//! [`Error`](crate::Error) of that class through `From`, so `?` works in the reader.

use super::chunk::ChunkTag;
use crate::error::Class;
use std::fmt;

/// The order rule of spec §4.3 a chunk broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// The first chunk is not HEAD (judged before the tag: even an unknown critical chunk in
    /// first place is this).
    NotFirst,
    /// A second HEAD, BAND, PASS or `meta`.
    Duplicate,
    /// A critical chunk before one it must follow (BAND before HEAD, PASS before BAND, DATA
    /// before PASS).
    TooEarly,
}

/// The lengths a chunk's type allows (spec §4.1, §5–§7), for [`FormatError::ChunkLength`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lengths {
    /// Exactly this many bytes (HEAD of a known minor, BAND).
    Exact(usize),
    /// From `min` to `max` bytes (HEAD of a newer minor, an ancillary chunk).
    Range {
        /// The least length.
        min: usize,
        /// The greatest length.
        max: usize,
    },
    /// A multiple of `of`, at most `max` bytes (PASS).
    Multiple {
        /// The entry length.
        of: usize,
        /// The greatest length.
        max: usize,
    },
}

impl fmt::Display for Lengths {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Lengths::Exact(n) => write!(f, "exactly {n}"),
            Lengths::Range { min: 0, max } => write!(f, "at most {max}"),
            Lengths::Range { min, max } => write!(f, "{min} to {max}"),
            Lengths::Multiple { of, max } => write!(f, "a multiple of {of}, at most {max}"),
        }
    }
}

/// A `.sdv` file that breaks a rule of the spec, with what was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FormatError {
    /// The first bytes are not the signature (spec §3); `found` holds them (at most 8).
    #[error("bad signature {found:02X?}: not an .sdv file (expected {expected:02X?}, spec §3)", expected = super::SIGNATURE)]
    Signature {
        /// The first bytes of the file (at most 8).
        found: Vec<u8>,
    },
    /// A chunk's tag is not four ASCII letters (spec §4.2).
    #[error("chunk at byte {at}: tag {tag} is not four ASCII letters (spec §4.2)")]
    Tag {
        /// The tag as read.
        tag: ChunkTag,
        /// File offset of the chunk.
        at: usize,
    },
    /// A chunk out of the order of spec §4.3.
    #[error("{tag} chunk at byte {at}: {} (spec §4.3)", order_text(*tag, *problem))]
    ChunkOrder {
        /// The chunk's tag.
        tag: ChunkTag,
        /// File offset of the chunk.
        at: usize,
        /// What is out of order.
        problem: Order,
    },
    /// A chunk whose declared data length its type does not allow (spec §4.1, §5–§7), found
    /// before its data is read. `minor` is the file's minor version (HEAD; 0 elsewhere), `steps`
    /// and `top_plane` HEAD's (BAND and PASS; 0 before HEAD is read).
    #[error("{tag} chunk at byte {at}: data length {len}, but the chunk allows {allowed} bytes ({}spec §{})",
        length_context(*tag, *allowed, *minor, *steps, *top_plane), length_section(*tag))]
    ChunkLength {
        /// The chunk's tag.
        tag: ChunkTag,
        /// File offset of the chunk.
        at: usize,
        /// Its declared data length.
        len: u32,
        /// The lengths its type allows.
        allowed: Lengths,
        /// The file's minor version (0 before HEAD is read).
        minor: u8,
        /// HEAD `steps` (0 before HEAD is read).
        steps: u8,
        /// HEAD `top_plane` (0 before HEAD is read).
        top_plane: u8,
    },
    /// A chunk whose stored CRC differs from the one computed over its tag and data (§4.1).
    #[error("{tag} chunk at byte {at}: CRC mismatch (stored {stored:08X}, computed {computed:08X}; spec §4.1)")]
    Crc {
        /// The chunk's tag.
        tag: ChunkTag,
        /// File offset of the chunk.
        at: usize,
        /// The CRC the file holds.
        stored: u32,
        /// The CRC of its tag and data.
        computed: u32,
    },
    /// Bytes after DATA's CRC (spec §4.3: DATA is the last chunk).
    #[error(
        "{extra} bytes after the DATA chunk at byte {at}, which must be the last chunk (spec §4.3)"
    )]
    TrailingBytes {
        /// File offset of the DATA chunk.
        at: usize,
        /// Bytes after its CRC.
        extra: usize,
    },
    /// An unknown critical chunk (spec §4.2); class NotSupported.
    #[error("{tag} chunk at byte {at}: unknown critical chunk (spec §4.2)")]
    UnknownChunk {
        /// The chunk's tag.
        tag: ChunkTag,
        /// File offset of the chunk.
        at: usize,
    },
    /// A `version_major` this reader does not know (spec §10); class NotSupported. `minor` is
    /// `None` when the file ends after the major byte.
    #[error(
        "HEAD version_major {major} (this reader knows {}; spec §10)",
        super::VERSION_MAJOR
    )]
    Version {
        /// HEAD `version_major`.
        major: u8,
        /// HEAD `version_minor`, if the file holds it.
        minor: Option<u8>,
    },
    /// Critical `flags` bits this reader does not know (spec §5); class NotSupported.
    #[error(
        "HEAD flags: critical bits {bits:#06x} are not defined in version {}.{} (spec §5)",
        super::VERSION_MAJOR,
        super::VERSION_MINOR
    )]
    Flags {
        /// The unknown critical bits.
        bits: u16,
    },
    /// An `entropy` coder this reader does not know (spec §5); class NotSupported.
    #[error("HEAD entropy coder {value} (known: 0 arithmetic, 1 raw+deflate; spec §5)")]
    Entropy {
        /// HEAD `entropy`.
        value: u8,
    },
    /// `dims` whose product exceeds the sample limit (spec §5); class TooLarge.
    #[error("HEAD dims {}x{}x{} give more than {limit} samples (spec §5)", dims[0], dims[1], dims[2])]
    Samples {
        /// HEAD `dims`.
        dims: [u32; 3],
        /// The most samples a file may have.
        limit: u64,
    },
    /// An in-memory file whose payload or `meta` does not fit its chunk (`what` is "payload" or
    /// "meta text"; spec §4.1, §8); class TooLarge. Only [`SdvFile::validate`] reports it.
    ///
    /// [`SdvFile::validate`]: super::SdvFile::validate
    #[error("{what} of {len} bytes does not fit its chunk (at most {limit} bytes; spec §4.1)")]
    ChunkTooLong {
        /// "payload" or "meta text".
        what: &'static str,
        /// Its length.
        len: usize,
        /// The most a chunk holds.
        limit: u64,
    },
    /// A field of HEAD, BAND or PASS out of range: `field` names it ("dims[1]", "entry 3
    /// end"), `value` is what the file holds, `rule` what the spec asks (its section in
    /// `section`, e.g. "5").
    #[error("{chunk} {field} is {value}: {rule} (spec §{section})")]
    Field {
        /// HEAD, BAND or PASS.
        chunk: ChunkTag,
        /// The field, as "dims[1]" or "entry 3 end".
        field: String,
        /// What the file holds.
        value: String,
        /// What the spec asks.
        rule: String,
        /// The spec section, as "5".
        section: &'static str,
    },
    /// `meta` text that is not UTF-8 (spec §9); `valid_up_to` bytes of it are.
    #[error(
        "meta chunk at byte {at}: text is not UTF-8 (invalid after byte {valid_up_to}; spec §9)"
    )]
    Utf8 {
        /// File offset of the META chunk.
        at: usize,
        /// Bytes of the text that are valid UTF-8.
        valid_up_to: usize,
    },
}

fn order_text(tag: ChunkTag, problem: Order) -> String {
    match problem {
        Order::NotFirst => "the first chunk must be HEAD".into(),
        Order::Duplicate => format!("duplicate {tag}"),
        Order::TooEarly => match &tag.0 {
            b"BAND" => "BAND must come after HEAD".into(),
            b"PASS" => "PASS must come after BAND".into(),
            b"DATA" => "DATA must come after HEAD, BAND and PASS".into(),
            _ => format!("{tag} is out of order"),
        },
    }
}

fn length_context(tag: ChunkTag, allowed: Lengths, minor: u8, steps: u8, top_plane: u8) -> String {
    match &tag.0 {
        // A range for a minor this reader knows: the file ends before the minor byte, or the
        // length is one no version allows (spec §5).
        b"HEAD" if matches!(allowed, Lengths::Range { .. }) && minor <= super::VERSION_MINOR => {
            "any version; ".into()
        }
        b"HEAD" => format!("version 1.{minor}; "),
        b"BAND" => format!(
            "steps = {steps} needs {} weights, one per step and the low-pass block; ",
            steps as usize + 1
        ),
        b"PASS" => format!("top_plane {top_plane}; "),
        _ => String::new(),
    }
}

fn length_section(tag: ChunkTag) -> &'static str {
    match &tag.0 {
        b"HEAD" => "5",
        b"BAND" => "6",
        b"PASS" => "7",
        _ => "4.1",
    }
}

impl FormatError {
    /// The spec's class of this error (§11).
    pub fn class(&self) -> Class {
        match self {
            FormatError::UnknownChunk { .. }
            | FormatError::Version { .. }
            | FormatError::Flags { .. }
            | FormatError::Entropy { .. } => Class::NotSupported,
            FormatError::Samples { .. } | FormatError::ChunkTooLong { .. } => Class::TooLarge,
            _ => Class::Invalid,
        }
    }

    /// A [`FormatError::Field`].
    pub(crate) fn field(
        chunk: ChunkTag,
        field: impl Into<String>,
        value: impl fmt::Display,
        rule: impl Into<String>,
        section: &'static str,
    ) -> FormatError {
        FormatError::Field {
            chunk,
            field: field.into(),
            value: value.to_string(),
            rule: rule.into(),
            section,
        }
    }
}
