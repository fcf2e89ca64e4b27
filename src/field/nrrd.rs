//! NRRD (teem's "nearly raw raster data", format versions 1 to 5): attached (`.nrrd`) or
//! detached (`.nhdr` + `data file`) header; `raw`, `gzip` and `ascii` encodings; the standard
//! scalar types; `spacings` or axis-aligned `space directions`; `space origin`; `byte skip`
//! (−1 for raw: data at the end) and `line skip`.

use super::{
    bad, check_dims, check_origin, check_spacing, decode_samples, read_all, three, Encoding,
    ScalarField, ScalarType,
};
use crate::{Error, Result};
use std::path::Path;

/// Reads a `.nrrd` or `.nhdr` file.
pub fn read(path: &Path) -> Result<ScalarField> {
    let file = path.display().to_string();
    let bytes = read_all(path)?;
    if !bytes.starts_with(b"NRRD000") {
        return Err(bad(&file, "magic", "not an NRRD file (no NRRD000x line)"));
    }
    // The header ends at the first empty line (or at the end of a detached header).
    let mut pos = 0;
    let mut lines = Vec::new();
    let mut data_start = None;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| pos + e)
            .unwrap_or(bytes.len());
        let raw = &bytes[pos..end];
        let line = raw.strip_suffix(b"\r").unwrap_or(raw);
        pos = (end + 1).min(bytes.len());
        if line.is_empty() {
            data_start = Some(pos);
            break;
        }
        let text = std::str::from_utf8(line)
            .map_err(|_| super::bad_line(&file, lines.len() + 1, "header line is not text"))?;
        lines.push(text.to_string());
        if lines.len() > 10_000 {
            return Err(bad(
                &file,
                "header",
                "more than 10000 lines without an empty line",
            ));
        }
    }

    let mut dimension = None;
    let mut scalar = None;
    let mut sizes = None;
    let mut spacing = None;
    let mut origin = [0.0; 3];
    let mut big_endian = None;
    let mut encoding = None;
    let mut data_file = None;
    let mut byte_skip: i64 = 0;
    let mut line_skip: usize = 0;
    for line in lines.iter().skip(1) {
        if line.starts_with('#') {
            continue;
        }
        if line.contains(":=") {
            continue; // key/value pair, not a field
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(bad(&file, "header", format!("line '{line}' has no ':'")));
        };
        let key = key.trim().to_ascii_lowercase();
        let value = value.trim();
        match key.as_str() {
            "dimension" => {
                dimension =
                    Some(value.parse::<usize>().map_err(|_| {
                        bad(&file, "dimension", format!("'{value}' is not a number"))
                    })?)
            }
            "type" => {
                scalar = Some(
                    parse_type(value)
                        .ok_or_else(|| Error::NotSupported(format!("{file}: type: '{value}'")))?,
                )
            }
            "sizes" => sizes = Some(three::<i64>(value, &file, "sizes")?),
            "spacings" => spacing = Some(three::<f64>(value, &file, "spacings")?),
            "space directions" => spacing = Some(directions(value, &file)?),
            "space origin" => origin = three::<f64>(value, &file, "space origin")?,
            "endian" => {
                big_endian = Some(match value.to_ascii_lowercase().as_str() {
                    "little" => false,
                    "big" => true,
                    _ => return Err(bad(&file, "endian", format!("'{value}' (little or big)"))),
                })
            }
            "encoding" => {
                encoding = Some(match value.to_ascii_lowercase().as_str() {
                    "raw" => Encoding::Raw,
                    "gzip" | "gz" => Encoding::Gzip,
                    "ascii" | "text" | "txt" => Encoding::Ascii,
                    other => {
                        return Err(Error::NotSupported(format!(
                            "{file}: encoding: '{other}' (raw, gzip and ascii are supported)"
                        )))
                    }
                })
            }
            "data file" | "datafile" => data_file = Some(value.to_string()),
            "byte skip" | "byteskip" => {
                byte_skip = value
                    .parse()
                    .ok()
                    .filter(|&v: &i64| v >= -1)
                    .ok_or_else(|| bad(&file, "byte skip", format!("'{value}'")))?
            }
            "line skip" | "lineskip" => {
                line_skip = value
                    .parse()
                    .map_err(|_| bad(&file, "line skip", format!("'{value}'")))?
            }
            _ => {} // kinds, units, centers, space, … do not change the samples
        }
    }
    match dimension {
        Some(3) => {}
        Some(d) => {
            return Err(Error::NotSupported(format!(
                "{file}: dimension: {d} (only 3-D scalar volumes)"
            )))
        }
        None => return Err(bad(&file, "dimension", "missing")),
    }
    let scalar = scalar.ok_or_else(|| bad(&file, "type", "missing"))?;
    let dims = check_dims(
        sizes.ok_or_else(|| bad(&file, "sizes", "missing"))?,
        &file,
        "sizes",
    )?;
    let spacing = check_spacing(spacing.unwrap_or([1.0; 3]), &file, "spacings")?;
    let origin = check_origin(origin, &file, "space origin")?;
    let encoding = encoding.ok_or_else(|| bad(&file, "encoding", "missing"))?;
    if scalar.size() > 1 && encoding != Encoding::Ascii && big_endian.is_none() {
        return Err(bad(
            &file,
            "endian",
            "missing (needed for multi-byte types)",
        ));
    }
    if byte_skip == -1 && encoding != Encoding::Raw {
        return Err(bad(
            &file,
            "byte skip",
            "-1 is only allowed with raw encoding",
        ));
    }

    let n = dims[0] * dims[1] * dims[2];
    let (data_name, data_bytes) = match data_file {
        Some(name) => {
            if name.starts_with("LIST") || name.contains('%') || name.split_whitespace().count() > 1
            {
                return Err(Error::NotSupported(format!(
                    "{file}: data file: '{name}' (multiple data files)"
                )));
            }
            super::read_data_file(path, &name, &file, "data file")?
        }
        None => {
            let start = data_start
                .ok_or_else(|| bad(&file, "header", "no empty line before attached data"))?;
            (file.clone(), bytes[start..].to_vec())
        }
    };
    let mut data: &[u8] = &data_bytes;
    for _ in 0..line_skip {
        let e = data
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| bad(&data_name, "line skip", "fewer lines than skipped"))?;
        data = &data[e + 1..];
    }
    let need = n * scalar.size();
    if byte_skip == -1 {
        if data.len() < need {
            return Err(bad(
                &data_name,
                "data",
                format!("{} bytes, but {n} samples need {need}", data.len()),
            ));
        }
        data = &data[data.len() - need..];
    } else {
        let skip = byte_skip as usize;
        if skip > data.len() {
            return Err(bad(
                &data_name,
                "byte skip",
                format!("{skip} is past the end"),
            ));
        }
        data = &data[skip..];
    }
    let samples = decode_samples(
        data,
        n,
        scalar,
        big_endian.unwrap_or(false),
        encoding,
        &data_name,
    )?;
    Ok(ScalarField {
        dims,
        spacing,
        origin,
        scalar,
        data: samples,
    })
}

/// The NRRD type names (section "type").
fn parse_type(t: &str) -> Option<ScalarType> {
    let t = t.trim().to_ascii_lowercase();
    Some(match t.as_str() {
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            ScalarType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            ScalarType::U16
        }
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t" => ScalarType::I64,
        "ulonglong" | "unsigned long long" | "unsigned long long int" | "uint64" | "uint64_t" => {
            ScalarType::U64
        }
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        _ => return None,
    })
}

/// `space directions: (a,0,0) (0,b,0) (0,0,c)`: the spacings, when the axes are aligned.
fn directions(value: &str, file: &str) -> Result<[f64; 3]> {
    let vecs: Vec<&str> = value
        .split(')')
        .map(|s| s.trim().trim_start_matches('('))
        .filter(|s| !s.is_empty())
        .collect();
    if vecs.len() != 3 {
        return Err(bad(
            file,
            "space directions",
            format!("expected 3 vectors, found {}", vecs.len()),
        ));
    }
    let mut s = [0.0; 3];
    for (a, v) in vecs.iter().enumerate() {
        let d = three::<f64>(v, file, "space directions")?;
        for (b, &c) in d.iter().enumerate() {
            if b != a && c != 0.0 {
                return Err(Error::NotSupported(format!(
                    "{file}: space directions: axis {a} is not aligned with a world axis ({v})"
                )));
            }
        }
        if d[a] < 0.0 {
            return Err(Error::NotSupported(format!(
                "{file}: space directions: axis {a} points backwards ({v}); flipped axes are not applied"
            )));
        }
        s[a] = d[a];
    }
    Ok(s)
}
