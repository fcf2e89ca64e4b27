//! Scalar fields from scientific volume files, the input of the isosurface case (paper IV.B).
//!
//! Readers: NRRD ([`nrrd`], attached or detached header; raw, gzip or ASCII data), MetaImage
//! ([`metaimage`], `.mhd`/`.mha`, raw or zlib data), VTK legacy `STRUCTURED_POINTS`
//! ([`vtk`], binary big-endian or ASCII), NIfTI-1 ([`nifti`], `.nii`, `.nii.gz`), INRIMAGE-4
//! ([`inr`]) and headerless raw ([`raw`], layout given by the caller); and a procedural test
//! field of any size, [`procedural::Mixing`], named `procedural:mixing:WxHxD[:seed=N]` where a
//! file name is accepted. Every reader gives a
//! [`ScalarField`]: samples x fastest, converted to `f32` (exact for 8- and 16-bit integers and
//! `float`; 32/64-bit integers and `double` are rounded to the nearest `f32`), with per-axis
//! spacing and origin. Orientation (NRRD space directions, NIfTI qform/sform rotations,
//! MetaImage `TransformMatrix`) is not applied: axes are taken as aligned with x, y, z, and a
//! header that rotates them is refused rather than silently misplaced.
//!
//! Spacing may be anisotropic; the distance grid is isotropic (`volume::Grid`), so
//! [`ScalarField::distance_grid`] chooses a cell and the field is evaluated there by trilinear
//! interpolation. The default cell is [`ScalarField::default_cell`]: the spacing of an isotropic
//! field (its own grid), else the largest cell that divides the largest spacing `s_max` into
//! whole cells and is at most `s_min · sqrt(s_min / s_max)`, so the coarse axes' samples stay
//! on the grid. The smallest spacing alone (the earlier rule) cannot hold the sub-cell pieces
//! and thin sheets of an anisotropic field's marching-cubes surface: on the CT head
//! (3.2×3.2×1.5) it keeps 16 of 29 components and saturates at 62.4 dB, never reaching Draco-8
//! (65.13 dB at 32,207 B); the rule's cell 0.8 keeps all 29, saturates at 74.5 dB and reaches
//! Draco-8's PSNR at 18,500 B (bench/isosurface_results.md).

pub mod inr;
pub mod metaimage;
pub mod nifti;
pub mod nrrd;
pub mod procedural;
pub mod raw;
pub mod vtk;

use crate::volume::{Sizing, MAX_SAMPLES};
use crate::{Error, Grid, Mesh, Result, Volume};
use std::io::Read;
use std::path::Path;

/// The scalar types the readers understand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarType {
    /// Signed 8-bit integers.
    I8,
    /// Unsigned 8-bit integers.
    U8,
    /// Signed 16-bit integers.
    I16,
    /// Unsigned 16-bit integers.
    U16,
    /// Signed 32-bit integers.
    I32,
    /// Unsigned 32-bit integers.
    U32,
    /// Signed 64-bit integers.
    I64,
    /// Unsigned 64-bit integers.
    U64,
    /// IEEE 754 single precision.
    F32,
    /// IEEE 754 double precision.
    F64,
}

impl ScalarType {
    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::I64 | ScalarType::U64 | ScalarType::F64 => 8,
        }
    }

    /// Short name: `int8`, `uint8`, …, `float32`, `float64`.
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::I8 => "int8",
            ScalarType::U8 => "uint8",
            ScalarType::I16 => "int16",
            ScalarType::U16 => "uint16",
            ScalarType::I32 => "int32",
            ScalarType::U32 => "uint32",
            ScalarType::I64 => "int64",
            ScalarType::U64 => "uint64",
            ScalarType::F32 => "float32",
            ScalarType::F64 => "float64",
        }
    }

    /// Parses a short name as [`ScalarType::name`] gives it (also `float`, `double`, `u8`, `i16`…).
    pub fn parse(text: &str) -> Option<ScalarType> {
        Some(match text.trim().to_ascii_lowercase().as_str() {
            "int8" | "i8" | "char" => ScalarType::I8,
            "uint8" | "u8" | "uchar" => ScalarType::U8,
            "int16" | "i16" | "short" => ScalarType::I16,
            "uint16" | "u16" | "ushort" => ScalarType::U16,
            "int32" | "i32" | "int" => ScalarType::I32,
            "uint32" | "u32" | "uint" => ScalarType::U32,
            "int64" | "i64" => ScalarType::I64,
            "uint64" | "u64" => ScalarType::U64,
            "float32" | "f32" | "float" => ScalarType::F32,
            "float64" | "f64" | "double" => ScalarType::F64,
            _ => return None,
        })
    }
}

/// A scalar field on a regular, axis-aligned, possibly anisotropic grid: sample `(i, j, k)` sits
/// at `origin + (i·sx, j·sy, k·sz)`; `data` is x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarField {
    /// Samples along x, y and z.
    pub dims: [usize; 3],
    /// Sample spacing along x, y and z, in the file's units.
    pub spacing: [f64; 3],
    /// Position of sample (0, 0, 0).
    pub origin: [f64; 3],
    /// The type the file stored (the samples themselves are converted to `f32`).
    pub scalar: ScalarType,
    /// The samples, x fastest.
    pub data: Vec<f32>,
}

impl ScalarField {
    /// Checks dims, spacing, origin and the sample count.
    pub fn validate(&self, name: &str) -> Result<()> {
        let n = checked_count(self.dims, name)?;
        if self.data.len() != n {
            return Err(Error::file(
                name,
                None,
                format!(
                    "{} samples, but dims {:?} need {n}",
                    self.data.len(),
                    self.dims
                ),
            ));
        }
        if self.spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(Error::file(
                name,
                None,
                format!("spacing {:?} must be finite and positive", self.spacing),
            ));
        }
        if self.origin.iter().any(|o| !o.is_finite()) {
            return Err(Error::file(
                name,
                None,
                format!("origin {:?} is not finite", self.origin),
            ));
        }
        Ok(())
    }

    /// Linear index of sample `(i, j, k)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Sample `(i, j, k)`.
    #[inline]
    pub fn get(&self, i: usize, j: usize, k: usize) -> f32 {
        self.data[self.index(i, j, k)]
    }

    /// Smallest and largest finite sample, if any.
    pub fn range(&self) -> Option<(f32, f32)> {
        let mut it = self.data.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }

    /// World-space box of the samples: `origin` to `origin + (dims − 1)·spacing`.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let hi = [0, 1, 2].map(|a| self.origin[a] + self.spacing[a] * (self.dims[a] - 1) as f64);
        (self.origin, hi)
    }

    /// True when the three spacings agree to a relative 1e-6.
    pub fn is_isotropic(&self) -> bool {
        let [a, b, c] = self.spacing;
        let m = a.max(b).max(c);
        (m - a.min(b).min(c)) <= 1e-6 * m
    }

    /// The default cell of the distance grid: the spacing of an isotropic field (its own grid);
    /// for an anisotropic one, `s_max / ceil(s_max / h0)` with `h0 = s_min · sqrt(s_min /
    /// s_max)` (`s_min`, `s_max`: the smallest and largest spacings). That is the largest cell
    /// at most `h0` that divides the largest spacing into whole cells, so the field's samples
    /// along its coarsest axes lie on grid planes, as an isotropic field's all do on its own
    /// grid: the one-sample pieces and thin sheets of its marching-cubes surface sit on those
    /// samples. `h0`, the geometric mean of `s_min` and `s_min² / s_max`, bounds the cell from
    /// above. CT head (3.2×3.2×1.5): 0.8; skull (3.94×3.94×3.65): 1.97. Measured in
    /// bench/isosurface_results.md.
    pub fn default_cell(&self) -> f64 {
        let lo = self.spacing.iter().cloned().fold(f64::INFINITY, f64::min);
        if self.is_isotropic() {
            return lo;
        }
        let hi = self.spacing.iter().cloned().fold(0.0, f64::max);
        let h0 = lo * (lo / hi).sqrt();
        hi / (hi / h0 - 1e-9).ceil()
    }

    /// The isotropic distance grid for this field, on the field's box from its origin (paper
    /// II: the distance volume's boundary coincides with the field's). `None`: the cell is
    /// [`ScalarField::default_cell`], so an isotropic field keeps its own grid;
    /// `Resolution(n)`: `n` samples along the longest side; `Cell(h)`: that cell. Along each
    /// axis the grid holds every sample `origin + i·h` inside the box.
    pub fn distance_grid(&self, sizing: Option<Sizing>) -> Result<Grid> {
        let (lo, hi) = self.bounds();
        let ext = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let longest = ext.iter().cloned().fold(0.0, f64::max);
        let h = match sizing {
            None => self.default_cell(),
            Some(Sizing::Resolution(n)) => {
                if n < 2 {
                    return Err(Error::invalid(format!(
                        "resolution {n} is too small: at least 2 samples are needed"
                    )));
                }
                longest / (n - 1) as f64
            }
            Some(Sizing::Cell(h)) => h,
        };
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::invalid(format!("cell width {h} must be positive")));
        }
        let mut dims = [0usize; 3];
        for a in 0..3 {
            let cells = (ext[a] / h + 1e-6).floor();
            if cells >= MAX_SAMPLES as f64 {
                return Err(Error::TooLarge(format!(
                    "cell width {h} gives more than {MAX_SAMPLES} samples along one axis"
                )));
            }
            dims[a] = cells as usize + 1;
        }
        let grid = Grid {
            origin: self.origin,
            h,
            dims,
        };
        grid.checked_len()?;
        Ok(grid)
    }

    /// Trilinear interpolation of the field at world point `p`, clamped to the box.
    pub fn value_at(&self, p: [f64; 3]) -> f64 {
        let (base, w) = self.cell_of(p);
        let mut v = 0.0;
        for (c, weight) in corners(w) {
            let [i, j, k] = [0, 1, 2].map(|a| base[a] + c[a]);
            v += weight * self.get(i, j, k) as f64;
        }
        v
    }

    /// Central-difference gradient at sample `(i, j, k)` (one-sided on the boundary), in world
    /// units (paper IV.B).
    pub fn gradient_at_sample(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        let idx = [i, j, k];
        let mut g = [0.0; 3];
        for a in 0..3 {
            let n = self.dims[a];
            let lo = idx[a].saturating_sub(1);
            let hi = (idx[a] + 1).min(n - 1);
            if hi == lo {
                continue;
            }
            let mut l = idx;
            l[a] = lo;
            let mut h = idx;
            h[a] = hi;
            let d = self.get(h[0], h[1], h[2]) as f64 - self.get(l[0], l[1], l[2]) as f64;
            g[a] = d / ((hi - lo) as f64 * self.spacing[a]);
        }
        g
    }

    /// The central-difference gradients of the 8 samples around `p`, trilinearly interpolated:
    /// a gradient defined everywhere, equal to [`Self::gradient_at_sample`] at samples.
    pub fn gradient_at(&self, p: [f64; 3]) -> [f64; 3] {
        let (base, w) = self.cell_of(p);
        let mut g = [0.0; 3];
        for (c, weight) in corners(w) {
            if weight == 0.0 {
                continue;
            }
            let [i, j, k] = [0, 1, 2].map(|a| base[a] + c[a]);
            let gs = self.gradient_at_sample(i, j, k);
            for a in 0..3 {
                g[a] += weight * gs[a];
            }
        }
        g
    }

    /// Lower corner of the cell holding `p` (clamped to the box) and the fractions within it.
    fn cell_of(&self, p: [f64; 3]) -> ([usize; 3], [f64; 3]) {
        let mut base = [0usize; 3];
        let mut w = [0.0; 3];
        for a in 0..3 {
            let n = self.dims[a];
            let u = ((p[a] - self.origin[a]) / self.spacing[a]).clamp(0.0, (n - 1) as f64);
            let u = if u.is_nan() { 0.0 } else { u };
            if n == 1 {
                continue;
            }
            let b = (u.floor() as usize).min(n - 2);
            base[a] = b;
            w[a] = u - b as f64;
        }
        (base, w)
    }

    /// The samples as a [`Volume`] on a unit grid at the origin (index space).
    fn index_volume(&self) -> Volume<f32> {
        Volume {
            grid: Grid {
                origin: [0.0; 3],
                h: 1.0,
                dims: self.dims,
            },
            data: self.data.clone(),
        }
    }

    /// The reference isosurface at `iso`: marching cubes of the field itself (below `iso` is
    /// inside), on its own grid, with vertices placed by linear interpolation (the classic
    /// rule; a field need not be smooth) and then in world coordinates by the spacing and
    /// origin (interpolation along an axis commutes with scaling that axis).
    pub fn isosurface(&self, iso: f32) -> Result<Mesh> {
        use crate::surface::{try_extract_mesh_placed, Placement};
        self.validate("field")?;
        let mut m = try_extract_mesh_placed(&self.index_volume(), iso, Placement::Linear)?;
        for p in &mut m.positions {
            for (a, c) in p.iter_mut().enumerate() {
                *c = (self.origin[a] + self.spacing[a] * *c as f64) as f32;
            }
        }
        Ok(m)
    }
}

/// The 8 corners of a cell with their trilinear weights.
fn corners(w: [f64; 3]) -> impl Iterator<Item = ([usize; 3], f64)> {
    (0..8).map(move |c| {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let mut weight = 1.0;
        for a in 0..3 {
            weight *= if o[a] == 1 { w[a] } else { 1.0 - w[a] };
        }
        (o, weight)
    })
}

/// `nx·ny·nz`, or an error naming `name` when an axis is 0 or the count exceeds [`MAX_SAMPLES`].
pub fn checked_count(dims: [usize; 3], name: &str) -> Result<usize> {
    if dims.contains(&0) {
        return Err(Error::file(
            name,
            None,
            format!("dimensions {dims:?} include zero"),
        ));
    }
    dims[0]
        .checked_mul(dims[1])
        .and_then(|v| v.checked_mul(dims[2]))
        .filter(|&n| n <= MAX_SAMPLES)
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "{name}: dimensions {dims:?} give more than {MAX_SAMPLES} samples"
            ))
        })
}

/// Reads a volume file, choosing the reader by extension (case-insensitive): `.nrrd`, `.nhdr`,
/// `.mhd`, `.mha`, `.vtk`, `.nii`, `.nii.gz`, `.inr`, `.inr.gz`. Headerless `.raw` needs
/// [`raw::read`] with its layout. A name `procedural:…` is not a file but the procedural field
/// it names ([`procedural::parse`]), made whole.
pub fn read(path: &Path) -> Result<ScalarField> {
    let name = path.display().to_string();
    if procedural::is_procedural(&name) {
        return procedural::parse(&name)?.field();
    }
    let lower = name.to_ascii_lowercase();
    let f = if lower.ends_with(".nrrd") || lower.ends_with(".nhdr") {
        nrrd::read(path)?
    } else if lower.ends_with(".mhd") || lower.ends_with(".mha") {
        metaimage::read(path)?
    } else if lower.ends_with(".vtk") {
        vtk::read(path)?
    } else if lower.ends_with(".nii") || lower.ends_with(".nii.gz") {
        nifti::read(path)?
    } else if lower.ends_with(".inr") || lower.ends_with(".inr.gz") {
        inr::read(path)?
    } else if lower.ends_with(".raw") {
        return Err(Error::file(
            &name,
            None,
            "a headerless .raw file needs its dimensions and type (--dims, --type)",
        ));
    } else {
        return Err(Error::file(&name, None, "unknown volume file extension (expected nrrd, nhdr, mhd, mha, vtk, nii, nii.gz, inr or raw)"));
    };
    f.validate(&name)?;
    Ok(f)
}

/// True when `path` names a volume file [`read`] (or [`raw::read`]) handles, by extension, or
/// a procedural field (`procedural:…`).
pub fn is_volume_path(path: &Path) -> bool {
    let name = path.display().to_string();
    let lower = name.to_ascii_lowercase();
    procedural::is_procedural(&name)
        || [
            ".nrrd", ".nhdr", ".mhd", ".mha", ".vtk", ".nii", ".nii.gz", ".inr", ".inr.gz", ".raw",
        ]
        .iter()
        .any(|e| lower.ends_with(e))
}

/// Error `"{file}: {field}: {msg}"` for a malformed header field.
pub(crate) fn bad(file: &str, field: &str, msg: impl std::fmt::Display) -> Error {
    Error::file(file, None, format!("{field}: {msg}"))
}

/// Error `"{file}: line {line}: {what}"` for a malformed header line.
pub(crate) fn bad_line(file: &str, line: usize, what: impl std::fmt::Display) -> Error {
    Error::file(file, Some(line), what.to_string())
}

/// Reads the whole file.
pub(crate) fn read_all(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Reads the data file `name` that header `file` names in `field`, relative to the header.
pub(crate) fn read_data_file(
    header: &Path,
    name: &str,
    file: &str,
    field: &str,
) -> Result<(String, Vec<u8>)> {
    let dpath = header.parent().unwrap_or(Path::new("")).join(name);
    let shown = dpath.display().to_string();
    let bytes =
        std::fs::read(&dpath).map_err(|e| bad(file, field, format!("cannot read {shown}: {e}")))?;
    Ok((shown, bytes))
}

/// Refuses `bytes` of decoded data when the machine does not have them available.
pub(crate) fn check_memory(bytes: usize, file: &str) -> Result<()> {
    if let Some(avail) = crate::volume::available_memory() {
        // The raw bytes and the f32 samples are both alive for a moment.
        if bytes as u128 * 3 > avail as u128 {
            return Err(Error::TooLarge(format!(
                "{file}: the data needs about {} MiB but only {} MiB are available",
                (bytes * 3) >> 20,
                avail >> 20
            )));
        }
    }
    Ok(())
}

/// How the data bytes are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// The bytes as they are.
    Raw,
    /// gzip-compressed.
    Gzip,
    /// zlib-compressed.
    Zlib,
    /// Numbers as text, separated by white space.
    Ascii,
}

/// Decodes `n` samples of `scalar` from `data` (the bytes where the samples begin; longer data
/// is accepted for raw, the rest ignored) stored with `encoding`.
pub(crate) fn decode_samples(
    data: &[u8],
    n: usize,
    scalar: ScalarType,
    big_endian: bool,
    encoding: Encoding,
    file: &str,
) -> Result<Vec<f32>> {
    let need = n
        .checked_mul(scalar.size())
        .ok_or_else(|| Error::TooLarge(format!("{file}: data size overflows")))?;
    match encoding {
        Encoding::Ascii => parse_ascii(data, n, file),
        Encoding::Raw => {
            if data.len() < need {
                return Err(Error::file(
                    file,
                    None,
                    format!(
                        "data has {} bytes, but {n} {} samples need {need}",
                        data.len(),
                        scalar.name()
                    ),
                ));
            }
            Ok(convert(&data[..need], scalar, big_endian))
        }
        Encoding::Gzip | Encoding::Zlib => {
            let out = inflate(data, need, encoding == Encoding::Gzip, file)?;
            Ok(convert(&out, scalar, big_endian))
        }
    }
}

/// Decompresses the first `need` bytes of a gzip (or zlib) stream, refusing before any large
/// allocation when the memory is not there, and with an error when the stream is shorter.
pub(crate) fn inflate(data: &[u8], need: usize, gzip: bool, file: &str) -> Result<Vec<u8>> {
    check_memory(need, file)?;
    let mut out = Vec::with_capacity(need.min(data.len().saturating_mul(64)));
    let r = if gzip {
        flate2::read::MultiGzDecoder::new(data)
            .take(need as u64)
            .read_to_end(&mut out)
    } else {
        flate2::read::ZlibDecoder::new(data)
            .take(need as u64)
            .read_to_end(&mut out)
    };
    r.map_err(|e| {
        Error::file(
            file,
            None,
            format!("compressed data is corrupt or cut short: {e}"),
        )
    })?;
    if out.len() < need {
        return Err(Error::file(
            file,
            None,
            format!(
                "compressed data holds {} bytes, but {need} are needed",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// Whitespace-separated numbers (commas allowed as separators).
fn parse_ascii(data: &[u8], n: usize, file: &str) -> Result<Vec<f32>> {
    let text = std::str::from_utf8(data)
        .map_err(|_| Error::file(file, None, "ASCII data is not valid text"))?;
    let mut out = Vec::with_capacity(n.min(data.len() / 2 + 1));
    for (k, tok) in text
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .enumerate()
    {
        if out.len() == n {
            break;
        }
        let v: f64 = tok.parse().map_err(|_| {
            Error::file(
                file,
                None,
                format!(
                    "ASCII sample {k}: '{}' is not a number",
                    tok.chars().take(32).collect::<String>()
                ),
            )
        })?;
        out.push(v as f32);
    }
    if out.len() < n {
        return Err(Error::file(
            file,
            None,
            format!("ASCII data has {} samples, but {n} are needed", out.len()),
        ));
    }
    Ok(out)
}

/// Converts packed samples to `f32`.
fn convert(bytes: &[u8], scalar: ScalarType, big: bool) -> Vec<f32> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            bytes
                .chunks_exact($n)
                .map(|c| {
                    let mut a = [0u8; $n];
                    a.copy_from_slice(c);
                    (if big {
                        <$t>::from_be_bytes(a)
                    } else {
                        <$t>::from_le_bytes(a)
                    }) as f32
                })
                .collect()
        };
    }
    match scalar {
        ScalarType::I8 => bytes.iter().map(|&b| b as i8 as f32).collect(),
        ScalarType::U8 => bytes.iter().map(|&b| b as f32).collect(),
        ScalarType::I16 => conv!(i16, 2),
        ScalarType::U16 => conv!(u16, 2),
        ScalarType::I32 => conv!(i32, 4),
        ScalarType::U32 => conv!(u32, 4),
        ScalarType::I64 => conv!(i64, 8),
        ScalarType::U64 => conv!(u64, 8),
        ScalarType::F32 => conv!(f32, 4),
        ScalarType::F64 => conv!(f64, 8),
    }
}

/// Parses exactly three numbers separated by whitespace or commas (optional parentheses).
pub(crate) fn three<T: std::str::FromStr>(text: &str, file: &str, field: &str) -> Result<[T; 3]> {
    let toks: Vec<&str> = text
        .split(|c: char| c.is_whitespace() || c == ',' || c == '(' || c == ')')
        .filter(|t| !t.is_empty())
        .collect();
    if toks.len() != 3 {
        return Err(bad(
            file,
            field,
            format!(
                "expected 3 values, found {} in '{}'",
                toks.len(),
                text.trim()
            ),
        ));
    }
    let mut out = Vec::with_capacity(3);
    for t in toks {
        out.push(
            t.parse::<T>()
                .map_err(|_| bad(file, field, format!("'{t}' is not a valid number")))?,
        );
    }
    let mut it = out.into_iter();
    Ok([it.next().unwrap(), it.next().unwrap(), it.next().unwrap()])
}

/// Checks that three spacings are finite and positive (negative ones, a flipped axis, are
/// refused: orientation is not applied).
pub(crate) fn check_spacing(s: [f64; 3], file: &str, field: &str) -> Result<[f64; 3]> {
    if s.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(bad(
            file,
            field,
            format!("spacing {s:?} must be finite and positive"),
        ));
    }
    Ok(s)
}

/// Checks that three origin coordinates are finite.
pub(crate) fn check_origin(o: [f64; 3], file: &str, field: &str) -> Result<[f64; 3]> {
    if o.iter().any(|v| !v.is_finite()) {
        return Err(bad(file, field, format!("origin {o:?} is not finite")));
    }
    Ok(o)
}

/// Checks that three dimensions are positive and their product is allowed.
pub(crate) fn check_dims(d: [i64; 3], file: &str, field: &str) -> Result<[usize; 3]> {
    if d.iter().any(|&v| v < 1) {
        return Err(bad(
            file,
            field,
            format!("dimensions {d:?} must be at least 1"),
        ));
    }
    let dims = d.map(|v| v as usize);
    checked_count(dims, file).map_err(|e| match e {
        Error::TooLarge(m) => Error::TooLarge(format!("{m} ({field})")),
        e => e,
    })?;
    Ok(dims)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> ScalarField {
        let dims = [4, 3, 2];
        let mut data = Vec::new();
        for k in 0..2 {
            for j in 0..3 {
                for i in 0..4 {
                    data.push((i + 10 * j + 100 * k) as f32);
                }
            }
        }
        ScalarField {
            dims,
            spacing: [1.0, 2.0, 4.0],
            origin: [1.0, 0.0, 0.0],
            scalar: ScalarType::F32,
            data,
        }
    }

    #[test]
    fn trilinear_value_and_gradient_of_a_linear_field_are_exact() {
        let f = ramp();
        // f = (x - 1) + 10 y / 2 + 100 z / 4.
        let p = [2.5, 3.0, 2.0];
        assert!((f.value_at(p) - (1.5 + 15.0 + 50.0)).abs() < 1e-9);
        let g = f.gradient_at(p);
        assert!((g[0] - 1.0).abs() < 1e-9 && (g[1] - 5.0).abs() < 1e-9);
        assert!((g[2] - 25.0).abs() < 1e-9);
    }

    #[test]
    fn distance_grid_keeps_an_isotropic_grid_and_refines_an_anisotropic_one() {
        let mut f = ramp();
        // Spacing 1 × 2 × 4: 1 · sqrt(1 / 4) = 0.5 divides 4.
        let g = f.distance_grid(None).unwrap();
        assert_eq!(g.h, 0.5);
        assert_eq!(g.dims, [7, 9, 9]);
        let g = f.distance_grid(Some(Sizing::Cell(1.0))).unwrap();
        assert_eq!(g.dims, [4, 5, 5]);
        f.spacing = [2.0; 3];
        let g = f.distance_grid(None).unwrap();
        assert_eq!((g.h, g.dims, g.origin), (2.0, [4, 3, 2], [1.0, 0.0, 0.0]));
        assert!(f.distance_grid(Some(Sizing::Cell(0.0))).is_err());
        // Anisotropic: s_max / ceil(s_max / (s_min · sqrt(s_min / s_max))).
        f.spacing = [4.0, 4.0, 1.0];
        let g = f.distance_grid(None).unwrap();
        assert_eq!((g.h, g.dims), (0.5, [25, 17, 3]));
        f.spacing = [3.2, 3.2, 1.5];
        assert!((f.default_cell() - 0.8).abs() < 1e-12);
        f.spacing = [3.94305, 3.94305, 3.65079];
        assert!((f.default_cell() - 3.94305 / 2.0).abs() < 1e-12);
    }

    #[test]
    fn reference_isosurface_is_placed_by_spacing() {
        let f = ramp();
        let m = f.isosurface(50.0).unwrap();
        assert!(!m.triangles.is_empty());
        // f = 50 where 25 z + 5 y + (x - 1) = 50; at y = 0, x = 1 that is z = 2.
        let (lo, hi) = m.bounds().unwrap();
        assert!(lo[2] >= 0.0 && hi[2] <= 4.0);
        for p in &m.positions {
            let v = f.value_at(p.map(|c| c as f64));
            assert!((v - 50.0).abs() < 1e-3, "{v}");
        }
    }

    #[test]
    fn decode_rejects_short_and_corrupt_data() {
        let e = decode_samples(&[1, 2, 3], 2, ScalarType::I16, false, Encoding::Raw, "f")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f: data has 3 bytes"), "{e}");
        let e = decode_samples(b"xyz", 1, ScalarType::U8, false, Encoding::Gzip, "g")
            .unwrap_err()
            .to_string();
        assert!(e.contains("g: compressed"), "{e}");
        let v = decode_samples(
            &[0, 1, 255, 255],
            2,
            ScalarType::I16,
            true,
            Encoding::Raw,
            "h",
        )
        .unwrap();
        assert_eq!(v, vec![1.0, -1.0]);
        let e = decode_samples(b"1 2 x", 3, ScalarType::U8, false, Encoding::Ascii, "a")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sample 2"), "{e}");
    }
}
