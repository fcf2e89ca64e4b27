//! Headerless raw volumes: the layout (dims, type, byte order, spacing, origin, bytes to skip)
//! comes from the caller, say the command line. Samples x fastest; a `.gz` name is gunzipped.

use super::{checked_count, decode_samples, read_all, Encoding, ScalarField, ScalarType};
use crate::{Error, Result};
use std::path::Path;

/// How a raw file is laid out.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLayout {
    /// Samples along x, y and z (x fastest in the file).
    pub dims: [usize; 3],
    /// The type of each sample.
    pub scalar: ScalarType,
    /// Multi-byte samples are big endian.
    pub big_endian: bool,
    /// Sample spacing along x, y and z.
    pub spacing: [f64; 3],
    /// Position of sample (0, 0, 0).
    pub origin: [f64; 3],
    /// Bytes before the first sample (after decompression).
    pub skip: usize,
}

impl RawLayout {
    /// `dims` of `scalar`, little-endian, unit spacing, origin 0, nothing skipped.
    pub fn new(dims: [usize; 3], scalar: ScalarType) -> RawLayout {
        RawLayout {
            dims,
            scalar,
            big_endian: false,
            spacing: [1.0; 3],
            origin: [0.0; 3],
            skip: 0,
        }
    }
}

/// Reads `path` with `layout`. The file must hold at least `skip + n · size` bytes.
pub fn read(path: &Path, layout: &RawLayout) -> Result<ScalarField> {
    let file = path.display().to_string();
    let n = checked_count(layout.dims, &file)?;
    let bytes = read_all(path)?;
    let gz = file.to_ascii_lowercase().ends_with(".gz");
    let samples = if gz {
        let need = layout.skip + n * layout.scalar.size();
        let all = super::inflate(&bytes, need, true, &file)?;
        decode_samples(
            &all[layout.skip..],
            n,
            layout.scalar,
            layout.big_endian,
            Encoding::Raw,
            &file,
        )?
    } else {
        let body = bytes.get(layout.skip..).ok_or_else(|| {
            Error::file(
                &file,
                None,
                format!(
                    "skip of {} bytes is past the end ({} bytes)",
                    layout.skip,
                    bytes.len()
                ),
            )
        })?;
        decode_samples(
            body,
            n,
            layout.scalar,
            layout.big_endian,
            Encoding::Raw,
            &file,
        )?
    };
    let f = ScalarField {
        dims: layout.dims,
        spacing: layout.spacing,
        origin: layout.origin,
        scalar: layout.scalar,
        data: samples,
    };
    f.validate(&file)?;
    Ok(f)
}
