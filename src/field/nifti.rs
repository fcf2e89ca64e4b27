//! NIfTI-1 single files (`.nii`, magic `n+1`), optionally gzipped (`.nii.gz`): the 348-byte
//! header in either byte order, 3-D data (trailing dimensions of size 1 allowed), the common
//! datatypes, `scl_slope`/`scl_inter` scaling, spacing from `pixdim` and origin from the sform
//! (`srow_*[3]`) or qform (`qoffset_*`). Rotations are not applied (see the module above).

use super::{bad, check_dims, check_origin, check_spacing, decode_samples, read_all, Encoding};
use super::{ScalarField, ScalarType};
use crate::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Bytes in a NIfTI-1 header.
const HEADER: usize = 348;

/// Reads a `.nii` or `.nii.gz` file.
pub fn read(path: &Path) -> Result<ScalarField> {
    let file = path.display().to_string();
    let raw = read_all(path)?;
    let gz = raw.starts_with(&[0x1f, 0x8b]);
    // Header first (decompressing only that much), then the data after vox_offset.
    let head: Vec<u8> = if gz {
        let mut h = Vec::with_capacity(HEADER);
        flate2::read::MultiGzDecoder::new(&raw[..])
            .take(HEADER as u64)
            .read_to_end(&mut h)
            .map_err(|e| bad(&file, "gzip", format!("corrupt: {e}")))?;
        h
    } else {
        raw.iter().take(HEADER).copied().collect()
    };
    if head.len() < HEADER {
        return Err(bad(
            &file,
            "header",
            format!("{} bytes, a NIfTI-1 header has {HEADER}", head.len()),
        ));
    }
    let le = i32::from_le_bytes(head[0..4].try_into().unwrap());
    let be = i32::from_be_bytes(head[0..4].try_into().unwrap());
    let big = match (le, be) {
        (348, _) => false,
        (_, 348) => true,
        _ if le == 540 || be == 540 => {
            return Err(Error::NotSupported(format!(
                "{file}: sizeof_hdr: 540 (NIfTI-2)"
            )))
        }
        _ => return Err(bad(&file, "sizeof_hdr", format!("{le}, expected 348"))),
    };
    let i16_at = |o: usize| {
        let b = [head[o], head[o + 1]];
        if big {
            i16::from_be_bytes(b)
        } else {
            i16::from_le_bytes(b)
        }
    };
    let f32_at = |o: usize| {
        let b = [head[o], head[o + 1], head[o + 2], head[o + 3]];
        if big {
            f32::from_be_bytes(b)
        } else {
            f32::from_le_bytes(b)
        }
    };
    let magic = &head[344..348];
    if magic == b"ni1\0" {
        return Err(Error::NotSupported(format!(
            "{file}: magic: 'ni1' (a .hdr/.img pair; only single .nii files)"
        )));
    }
    if magic != b"n+1\0" {
        return Err(bad(&file, "magic", "not 'n+1' (not a NIfTI-1 file)"));
    }
    let dim: Vec<i16> = (0..8).map(|k| i16_at(40 + 2 * k)).collect();
    let nd = dim[0];
    if !(1..=7).contains(&nd) {
        return Err(bad(&file, "dim[0]", format!("{nd}, must be 1 to 7")));
    }
    if nd < 3 || (4..=nd as usize).any(|k| dim[k] != 1) {
        return Err(Error::NotSupported(format!(
            "{file}: dim: {:?} (only 3-D volumes)",
            &dim[1..=nd as usize]
        )));
    }
    let dims = check_dims([dim[1], dim[2], dim[3]].map(|d| d as i64), &file, "dim")?;
    let datatype = i16_at(70);
    let scalar = match datatype {
        2 => ScalarType::U8,
        4 => ScalarType::I16,
        8 => ScalarType::I32,
        16 => ScalarType::F32,
        64 => ScalarType::F64,
        256 => ScalarType::I8,
        512 => ScalarType::U16,
        768 => ScalarType::U32,
        1024 => ScalarType::I64,
        1280 => ScalarType::U64,
        other => {
            return Err(Error::NotSupported(format!(
                "{file}: datatype: {other} (complex, RGB and 128-bit types are not scalar fields)"
            )))
        }
    };
    let spacing = check_spacing(
        [f32_at(80), f32_at(84), f32_at(88)].map(|v| (v as f64).abs()),
        &file,
        "pixdim",
    )?;
    let qform = i16_at(252);
    let sform = i16_at(254);
    let origin = if sform > 0 {
        [f32_at(292), f32_at(308), f32_at(324)]
    } else if qform > 0 {
        [f32_at(268), f32_at(272), f32_at(276)]
    } else {
        [0.0; 3]
    };
    let origin = check_origin(origin.map(|v| v as f64), &file, "qoffset/srow")?;
    let vox = f32_at(108);
    if !(vox.is_finite() && vox >= HEADER as f32 && vox < 1e12) {
        return Err(bad(
            &file,
            "vox_offset",
            format!("{vox}, must be at least {HEADER}"),
        ));
    }
    let vox = vox as usize;
    let n = dims[0] * dims[1] * dims[2];
    let mut data = if gz {
        // Header and data are one stream; decompress just what the header says it needs.
        let need = vox + n * scalar.size();
        let out = super::inflate(&raw, need, true, &file)?;
        decode_samples(&out[vox..], n, scalar, big, Encoding::Raw, &file)?
    } else {
        let body = raw
            .get(vox..)
            .ok_or_else(|| bad(&file, "vox_offset", format!("{vox} is past the end")))?;
        decode_samples(body, n, scalar, big, Encoding::Raw, &file)?
    };
    let slope = f32_at(112);
    let inter = f32_at(116);
    if slope.is_finite() && slope != 0.0 && inter.is_finite() && !(slope == 1.0 && inter == 0.0) {
        for v in &mut data {
            *v = *v * slope + inter;
        }
    }
    Ok(ScalarField {
        dims,
        spacing,
        origin,
        scalar,
        data,
    })
}
