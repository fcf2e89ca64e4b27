//! VTK legacy files (`# vtk DataFile Version x.y`), `DATASET STRUCTURED_POINTS` with one
//! `SCALARS` array of `POINT_DATA`; `BINARY` (big-endian, as the format defines) or `ASCII`.
//! `SPACING` or the version-1 `ASPECT_RATIO`, and `ORIGIN`.

use super::{
    bad, check_dims, check_origin, check_spacing, decode_samples, read_all, three, Encoding,
    ScalarField, ScalarType,
};
use crate::{Error, Result};
use std::path::Path;

/// Reads a legacy `.vtk` file.
pub fn read(path: &Path) -> Result<ScalarField> {
    let file = path.display().to_string();
    let bytes = read_all(path)?;
    let mut pos = 0;
    let mut line_no = 0;
    // Next line as text (no line ending), and its number.
    let mut next_line = |pos: &mut usize| -> Option<(usize, String)> {
        if *pos >= bytes.len() {
            return None;
        }
        let end = bytes[*pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|e| *pos + e)
            .unwrap_or(bytes.len());
        let raw = &bytes[*pos..end];
        *pos = (end + 1).min(bytes.len());
        line_no += 1;
        Some((line_no, String::from_utf8_lossy(raw).trim().to_string()))
    };
    let (_, magic) = next_line(&mut pos).unwrap_or_default();
    if !magic.starts_with("# vtk DataFile") {
        return Err(super::bad_line(
            &file,
            1,
            "not a legacy VTK file ('# vtk DataFile Version')",
        ));
    }
    next_line(&mut pos); // title
                         // Some writers leave blank lines after the title.
    let form = loop {
        match next_line(&mut pos) {
            Some((_, l)) if l.is_empty() => continue,
            Some((_, l)) => break l,
            None => break String::new(),
        }
    };
    let binary = match form.to_ascii_uppercase().as_str() {
        "BINARY" => true,
        "ASCII" => false,
        _ => {
            return Err(bad(
                &file,
                "file type",
                format!("'{form}' after the title (expected ASCII or BINARY)"),
            ))
        }
    };
    let mut dataset = None;
    let mut dims = None;
    let mut spacing = [1.0; 3];
    let mut origin = [0.0; 3];
    let mut points = None;
    let scalar = loop {
        let Some((no, line)) = next_line(&mut pos) else {
            return Err(bad(
                &file,
                "SCALARS",
                "missing (no point scalars in the file)",
            ));
        };
        if line.is_empty() {
            continue;
        }
        let (key, rest) = line.split_once(char::is_whitespace).unwrap_or((&line, ""));
        let rest = rest.trim();
        match key.to_ascii_uppercase().as_str() {
            "DATASET" => dataset = Some(rest.to_ascii_uppercase()),
            "DIMENSIONS" => dims = Some(three::<i64>(rest, &file, "DIMENSIONS")?),
            "SPACING" | "ASPECT_RATIO" => spacing = three::<f64>(rest, &file, key)?,
            "ORIGIN" => origin = three::<f64>(rest, &file, "ORIGIN")?,
            "POINT_DATA" => {
                points = Some(
                    rest.parse::<u64>()
                        .map_err(|_| bad(&file, "POINT_DATA", format!("'{rest}'")))?,
                )
            }
            "CELL_DATA" => {
                return Err(Error::NotSupported(format!(
                    "{file}: line {no}: CELL_DATA (only point scalars)"
                )))
            }
            "SCALARS" => {
                let toks: Vec<&str> = rest.split_whitespace().collect();
                if toks.len() < 2 {
                    return Err(super::bad_line(&file, no, "SCALARS: no type"));
                }
                if toks.len() > 2 && toks[2] != "1" {
                    return Err(Error::NotSupported(format!(
                        "{file}: SCALARS: {} components (only 1)",
                        toks[2]
                    )));
                }
                let t = parse_type(toks[1]).ok_or_else(|| {
                    Error::NotSupported(format!("{file}: SCALARS: type '{}'", toks[1]))
                })?;
                // LOOKUP_TABLE follows; some writers leave it out.
                let save = pos;
                match next_line(&mut pos) {
                    Some((_, l)) if l.to_ascii_uppercase().starts_with("LOOKUP_TABLE") => {}
                    _ => pos = save,
                }
                break t;
            }
            _ => {}
        }
    };
    match dataset.as_deref() {
        Some("STRUCTURED_POINTS") => {}
        Some(d) => {
            return Err(Error::NotSupported(format!(
                "{file}: DATASET: {d} (only STRUCTURED_POINTS)"
            )))
        }
        None => return Err(bad(&file, "DATASET", "missing")),
    }
    let dims = check_dims(
        dims.ok_or_else(|| bad(&file, "DIMENSIONS", "missing"))?,
        &file,
        "DIMENSIONS",
    )?;
    let n = dims[0] * dims[1] * dims[2];
    match points {
        Some(p) if p == n as u64 => {}
        Some(p) => {
            return Err(bad(
                &file,
                "POINT_DATA",
                format!("{p} points, but DIMENSIONS {dims:?} give {n}"),
            ))
        }
        None => return Err(bad(&file, "POINT_DATA", "missing")),
    }
    let spacing = check_spacing(spacing, &file, "SPACING")?;
    let origin = check_origin(origin, &file, "ORIGIN")?;
    let encoding = if binary {
        Encoding::Raw
    } else {
        Encoding::Ascii
    };
    let samples = decode_samples(&bytes[pos..], n, scalar, true, encoding, &file)?;
    Ok(ScalarField {
        dims,
        spacing,
        origin,
        scalar,
        data: samples,
    })
}

/// The legacy type names. `long`/`unsigned_long` are refused: their width depends on the writer.
fn parse_type(t: &str) -> Option<ScalarType> {
    Some(match t.to_ascii_lowercase().as_str() {
        "char" | "signed_char" | "vtktypeint8" => ScalarType::I8,
        "unsigned_char" | "vtktypeuint8" => ScalarType::U8,
        "short" | "vtktypeint16" => ScalarType::I16,
        "unsigned_short" | "vtktypeuint16" => ScalarType::U16,
        "int" | "vtktypeint32" => ScalarType::I32,
        "unsigned_int" | "vtktypeuint32" => ScalarType::U32,
        "vtktypeint64" => ScalarType::I64,
        "vtktypeuint64" => ScalarType::U64,
        "float" | "vtktypefloat32" => ScalarType::F32,
        "double" | "vtktypefloat64" => ScalarType::F64,
        _ => return None,
    })
}
