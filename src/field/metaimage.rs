//! MetaImage (ITK): `.mhd` header with a separate `.raw` or zlib-compressed `.zraw` data file,
//! or `.mha` with the data after the header (`ElementDataFile = LOCAL`).

use super::{
    bad, check_dims, check_origin, check_spacing, decode_samples, read_all, three, Encoding,
    ScalarField, ScalarType,
};
use crate::{Error, Result};
use std::path::Path;

/// Reads a `.mhd` or `.mha` file.
pub fn read(path: &Path) -> Result<ScalarField> {
    let file = path.display().to_string();
    let bytes = read_all(path)?;
    let mut pos = 0;
    let mut ndims = None;
    let mut dims = None;
    let mut spacing = None;
    let mut size = None;
    let mut origin = [0.0; 3];
    let mut scalar = None;
    let mut big_endian = false;
    let mut compressed = false;
    let mut header_size: i64 = 0;
    let mut channels = 1;
    let mut data_file = None;
    let mut line_no = 0;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| pos + e)
            .unwrap_or(bytes.len());
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| super::bad_line(&file, line_no, "header line is not text"))?
            .trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(super::bad_line(&file, line_no, "header line has no '='"));
        };
        let key = key.trim();
        let value = value.trim();
        let yes = |v: &str| v.eq_ignore_ascii_case("true");
        match key.to_ascii_lowercase().as_str() {
            "ndims" => {
                ndims = Some(
                    value
                        .parse::<usize>()
                        .map_err(|_| bad(&file, "NDims", format!("'{value}'")))?,
                )
            }
            "dimsize" => dims = Some(three::<i64>(value, &file, "DimSize")?),
            "elementspacing" => spacing = Some(three::<f64>(value, &file, "ElementSpacing")?),
            "elementsize" => size = Some(three::<f64>(value, &file, "ElementSize")?),
            "offset" | "origin" | "position" => origin = three::<f64>(value, &file, key)?,
            "elementtype" => {
                scalar = Some(parse_type(value).ok_or_else(|| {
                    Error::NotSupported(format!("{file}: ElementType: '{value}'"))
                })?)
            }
            "elementbyteordermsb" | "binarydatabyteordermsb" => big_endian = yes(value),
            "compresseddata" => compressed = yes(value),
            "binarydata" if !yes(value) => {
                return Err(Error::NotSupported(format!(
                    "{file}: BinaryData: False (ASCII MetaImage data)"
                )));
            }
            "headersize" => {
                header_size = value
                    .parse()
                    .ok()
                    .filter(|&v: &i64| v >= -1)
                    .ok_or_else(|| bad(&file, "HeaderSize", format!("'{value}'")))?
            }
            "elementnumberofchannels" => {
                channels = value
                    .parse::<usize>()
                    .map_err(|_| bad(&file, "ElementNumberOfChannels", format!("'{value}'")))?
            }
            "transformmatrix" | "rotation" | "orientation" => {
                let m: Vec<f64> = value
                    .split_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| bad(&file, key, format!("'{value}'")))?;
                let identity = m.len() == 9
                    && m.iter()
                        .enumerate()
                        .all(|(k, &v)| v == if k % 4 == 0 { 1.0 } else { 0.0 });
                if !identity {
                    return Err(Error::NotSupported(format!(
                        "{file}: {key}: '{value}' (only the identity; rotated volumes are not applied)"
                    )));
                }
            }
            "elementdatafile" => {
                data_file = Some(value.to_string());
                break; // the last header line; LOCAL data follows
            }
            _ => {}
        }
    }
    match ndims {
        Some(3) => {}
        Some(d) => {
            return Err(Error::NotSupported(format!(
                "{file}: NDims: {d} (only 3-D volumes)"
            )))
        }
        None => return Err(bad(&file, "NDims", "missing")),
    }
    if channels != 1 {
        return Err(Error::NotSupported(format!(
            "{file}: ElementNumberOfChannels: {channels} (only scalar fields)"
        )));
    }
    let dims = check_dims(
        dims.ok_or_else(|| bad(&file, "DimSize", "missing"))?,
        &file,
        "DimSize",
    )?;
    let spacing = check_spacing(
        spacing.or(size).unwrap_or([1.0; 3]),
        &file,
        "ElementSpacing",
    )?;
    let origin = check_origin(origin, &file, "Offset")?;
    let scalar = scalar.ok_or_else(|| bad(&file, "ElementType", "missing"))?;
    let data_file = data_file.ok_or_else(|| bad(&file, "ElementDataFile", "missing"))?;
    let (data_name, data_bytes) = if data_file.eq_ignore_ascii_case("LOCAL") {
        (file.clone(), bytes[pos..].to_vec())
    } else if data_file.starts_with("LIST") || data_file.contains('%') {
        return Err(Error::NotSupported(format!(
            "{file}: ElementDataFile: '{data_file}' (multiple data files)"
        )));
    } else {
        super::read_data_file(path, &data_file, &file, "ElementDataFile")?
    };
    let n = dims[0] * dims[1] * dims[2];
    let need = n * scalar.size();
    let data = match header_size {
        -1 if !compressed => {
            if data_bytes.len() < need {
                return Err(bad(
                    &data_name,
                    "data",
                    format!("{} bytes, but {n} samples need {need}", data_bytes.len()),
                ));
            }
            &data_bytes[data_bytes.len() - need..]
        }
        -1 => return Err(bad(&file, "HeaderSize", "-1 with compressed data")),
        s => data_bytes
            .get(s as usize..)
            .ok_or_else(|| bad(&data_name, "HeaderSize", format!("{s} is past the end")))?,
    };
    let encoding = if compressed {
        Encoding::Zlib
    } else {
        Encoding::Raw
    };
    let samples = decode_samples(data, n, scalar, big_endian, encoding, &data_name)?;
    Ok(ScalarField {
        dims,
        spacing,
        origin,
        scalar,
        data: samples,
    })
}

fn parse_type(t: &str) -> Option<ScalarType> {
    Some(match t.trim().to_ascii_uppercase().as_str() {
        "MET_CHAR" => ScalarType::I8,
        "MET_UCHAR" => ScalarType::U8,
        "MET_SHORT" => ScalarType::I16,
        "MET_USHORT" => ScalarType::U16,
        "MET_INT" | "MET_LONG" => ScalarType::I32,
        "MET_UINT" | "MET_ULONG" => ScalarType::U32,
        "MET_LONG_LONG" => ScalarType::I64,
        "MET_ULONG_LONG" => ScalarType::U64,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        _ => return None,
    })
}
