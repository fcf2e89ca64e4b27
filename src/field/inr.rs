//! INRIMAGE-4 (`.inr`, optionally `.inr.gz`): a text header of 256-byte blocks from
//! `#INRIMAGE-4#{` to `##}`, then the samples. Keys `XDIM YDIM ZDIM VDIM TYPE PIXSIZE CPU VX VY
//! VZ` and the optional origin `TX TY TZ`.

use super::{
    bad, check_dims, check_origin, check_spacing, decode_samples, read_all, Encoding, ScalarField,
    ScalarType,
};
use crate::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Largest header accepted (the format pads it to 256-byte blocks; real ones have one).
const MAX_HEADER: usize = 64 * 256;

/// Reads an `.inr` or `.inr.gz` file.
pub fn read(path: &Path) -> Result<ScalarField> {
    let file = path.display().to_string();
    let raw = read_all(path)?;
    let gz = raw.starts_with(&[0x1f, 0x8b]);
    let head: Vec<u8> = if gz {
        let mut h = Vec::new();
        flate2::read::MultiGzDecoder::new(&raw[..])
            .take(MAX_HEADER as u64)
            .read_to_end(&mut h)
            .map_err(|e| bad(&file, "gzip", format!("corrupt: {e}")))?;
        h
    } else {
        raw.iter().take(MAX_HEADER).copied().collect()
    };
    if !head.starts_with(b"#INRIMAGE-4#{") {
        return Err(bad(
            &file,
            "magic",
            "not an INRIMAGE-4 file ('#INRIMAGE-4#{')",
        ));
    }
    let end = find(&head, b"##}")
        .ok_or_else(|| bad(&file, "header", "no '##}' in the first 16384 bytes"))?;
    // The data starts at the next multiple of 256 after the closing line.
    let header_len = (end + 3).div_ceil(256) * 256;
    let text = String::from_utf8_lossy(&head[..end]);
    let mut xyz = [None::<i64>; 3];
    let mut vdim = 1;
    let mut kind = None;
    let mut bits = None;
    let mut big = false;
    let mut spacing = [1.0; 3];
    let mut origin = [0.0; 3];
    for line in text.lines().skip(1) {
        let Some((key, value)) = line.split_once('=') else {
            continue;
        };
        let key = key.trim();
        let value = value.trim();
        let num = |what: &str| -> Result<f64> {
            value
                .parse::<f64>()
                .map_err(|_| bad(&file, what, format!("'{value}' is not a number")))
        };
        match key {
            "XDIM" | "YDIM" | "ZDIM" => {
                let a = (key.as_bytes()[0] - b'X') as usize;
                xyz[a] = Some(
                    value
                        .parse()
                        .map_err(|_| bad(&file, key, format!("'{value}' is not a number")))?,
                );
            }
            "VDIM" => vdim = num("VDIM")? as i64,
            "TYPE" => kind = Some(value.to_ascii_lowercase()),
            "PIXSIZE" => {
                bits = Some(
                    value
                        .split_whitespace()
                        .next()
                        .and_then(|b| b.parse::<usize>().ok())
                        .ok_or_else(|| bad(&file, "PIXSIZE", format!("'{value}'")))?,
                )
            }
            "CPU" => {
                big = match value.to_ascii_lowercase().as_str() {
                    "decm" | "alpha" | "pc" => false,
                    "sun" | "sgi" => true,
                    _ => return Err(bad(&file, "CPU", format!("'{value}' (decm, pc, sun, sgi)"))),
                }
            }
            "VX" => spacing[0] = num("VX")?,
            "VY" => spacing[1] = num("VY")?,
            "VZ" => spacing[2] = num("VZ")?,
            "TX" => origin[0] = num("TX")?,
            "TY" => origin[1] = num("TY")?,
            "TZ" => origin[2] = num("TZ")?,
            _ => {}
        }
    }
    let mut d = [0i64; 3];
    for a in 0..3 {
        let name = ["XDIM", "YDIM", "ZDIM"][a];
        d[a] = xyz[a].ok_or_else(|| bad(&file, name, "missing"))?;
    }
    let dims = check_dims(d, &file, "XDIM/YDIM/ZDIM")?;
    if vdim != 1 {
        return Err(Error::NotSupported(format!(
            "{file}: VDIM: {vdim} (only scalar images)"
        )));
    }
    let kind = kind.ok_or_else(|| bad(&file, "TYPE", "missing"))?;
    let bits = bits.ok_or_else(|| bad(&file, "PIXSIZE", "missing"))?;
    let scalar = match (kind.as_str(), bits) {
        ("float", 32) => ScalarType::F32,
        ("float", 64) => ScalarType::F64,
        ("unsigned fixed", 8) => ScalarType::U8,
        ("unsigned fixed", 16) => ScalarType::U16,
        ("unsigned fixed", 32) => ScalarType::U32,
        ("signed fixed", 8) => ScalarType::I8,
        ("signed fixed", 16) => ScalarType::I16,
        ("signed fixed", 32) => ScalarType::I32,
        _ => {
            return Err(Error::NotSupported(format!(
                "{file}: TYPE/PIXSIZE: '{kind}' of {bits} bits"
            )))
        }
    };
    let spacing = check_spacing(spacing, &file, "VX/VY/VZ")?;
    let origin = check_origin(origin, &file, "TX/TY/TZ")?;
    let n = dims[0] * dims[1] * dims[2];
    let data = if gz {
        let need = header_len + n * scalar.size();
        let out = super::inflate(&raw, need, true, &file)?;
        let body = out.get(header_len..).unwrap_or(&[]);
        decode_samples(body, n, scalar, big, Encoding::Raw, &file)?
    } else {
        let body = raw.get(header_len..).unwrap_or(&[]);
        decode_samples(body, n, scalar, big, Encoding::Raw, &file)?
    };
    Ok(ScalarField {
        dims,
        spacing,
        origin,
        scalar,
        data,
    })
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}
