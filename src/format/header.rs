//! The HEAD, BAND and PASS chunks (spec/SDV.md §5–§7): their fields, byte layout and checks.

use super::chunk::{BAND, HEAD, PASS};
use super::error::FormatError;
use crate::volume::{Grid, MAX_SAMPLES};
use crate::wavelet::Layout;
use crate::{Error, Result};

/// Major version this library writes and reads (spec §10).
pub const VERSION_MAJOR: u8 = 1;
/// Newest minor version this library knows (spec §10): 1.1 gives HEAD byte 61 its meaning, the
/// up axis. Newer minors of the same major are read, their unknown fields ignored.
pub const VERSION_MINOR: u8 = 1;
/// Minor version of a file that records no up axis: such a file is written as 1.0, byte for
/// byte what earlier versions of libsdv wrote (spec §10).
pub const VERSION_MINOR_BASE: u8 = 0;
/// First minor version with the `up` field, HEAD byte 61 (spec §5).
pub const VERSION_MINOR_UP: u8 = 1;

/// Bytes of HEAD data in version 1.0 (spec §5).
pub const HEAD_LEN: usize = 64;
/// Largest HEAD data length a newer minor version may use (spec §5).
pub const HEAD_MAX_LEN: usize = 4096;
/// Bytes of one BAND entry, the subband's weight (spec §6).
pub const BAND_ENTRY_LEN: usize = 1;
/// Bytes of one PASS entry, the pass's end (spec §7).
pub const PASS_ENTRY_LEN: usize = 4;

/// `entropy`: adaptive binary arithmetic coder (spec §5).
pub const ENTROPY_ARITHMETIC: u8 = 0;
/// `entropy`: raw pass bits, deflate-compressed (spec §5).
pub const ENTROPY_RAW_DEFLATE: u8 = 1;

/// `sign_method`: the paper's face/edge/vertex rules (IV.C). Informational.
pub const SIGN_PAPER: u8 = SignMethod::Paper.to_u8();
/// `sign_method`: angle-weighted pseudonormals. Informational.
pub const SIGN_PSEUDONORMAL: u8 = SignMethod::Pseudonormal.to_u8();
/// `sign_method`: generalised winding numbers. Informational.
pub const SIGN_WINDING: u8 = SignMethod::Winding.to_u8();
/// `sign_method`: the input was a scalar field, not a mesh. Informational.
pub const SIGN_SCALAR: u8 = SignMethod::Scalar.to_u8();
/// `sign_method`: no sign; every sample is the unsigned distance (informational).
pub const SIGN_UNSIGNED: u8 = SignMethod::Unsigned.to_u8();

/// `threshold_mode`: no thresholding. Informational.
pub const THRESHOLD_NONE: u8 = ThresholdMethod::None.to_u8();
/// `threshold_mode`: distance-based thresholding by support radius (V.B). Informational.
pub const THRESHOLD_DISTANCE: u8 = ThresholdMethod::Distance.to_u8();
/// `threshold_mode`: the sphere test, then the stricter support-box test (V.B). Informational.
pub const THRESHOLD_SUPPORT: u8 = ThresholdMethod::Support.to_u8();

/// HEAD `sign_method` (spec §5): how the encoder decided the signs. Informational: a reader
/// MUST accept any value, so a value this version does not name is [`SignMethod::Other`], kept
/// as it is (a later minor may name it, §10), never mapped to a named method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SignMethod {
    /// 0: the paper's face/edge/vertex rules (IV.C).
    Paper,
    /// 1: angle-weighted pseudonormals.
    Pseudonormal,
    /// 2: generalised winding numbers.
    Winding,
    /// 3: no sign; every sample is the unsigned distance (a single sheet, the surface a level
    /// set above 0).
    Unsigned,
    /// 255: the input was a volume with its own signs (a scalar field, or distances given
    /// directly).
    Scalar,
    /// Any other byte (4–254): not defined in version 1.1. Only values no other variant names.
    Other(u8),
}

impl SignMethod {
    /// The method of a HEAD `sign_method` byte; every byte is accepted (spec §5).
    pub const fn from_u8(v: u8) -> SignMethod {
        match v {
            0 => SignMethod::Paper,
            1 => SignMethod::Pseudonormal,
            2 => SignMethod::Winding,
            3 => SignMethod::Unsigned,
            255 => SignMethod::Scalar,
            v => SignMethod::Other(v),
        }
    }

    /// The HEAD `sign_method` byte.
    pub const fn to_u8(self) -> u8 {
        match self {
            SignMethod::Paper => 0,
            SignMethod::Pseudonormal => 1,
            SignMethod::Winding => 2,
            SignMethod::Unsigned => 3,
            SignMethod::Scalar => 255,
            SignMethod::Other(v) => v,
        }
    }
}

/// HEAD `threshold_mode` (spec §5): how the encoder thresholded coefficients. Informational:
/// a reader MUST accept any value, so one this version does not name is
/// [`ThresholdMethod::Other`], kept as it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ThresholdMethod {
    /// 0: no thresholding.
    None,
    /// 1: distance-based thresholding by support sphere (paper V.B).
    Distance,
    /// 2: the sphere test, then the stricter support-box test.
    Support,
    /// Any other byte (3–255): not defined in version 1.1. Only values no other variant names.
    Other(u8),
}

impl ThresholdMethod {
    /// The mode of a HEAD `threshold_mode` byte; every byte is accepted (spec §5).
    pub const fn from_u8(v: u8) -> ThresholdMethod {
        match v {
            0 => ThresholdMethod::None,
            1 => ThresholdMethod::Distance,
            2 => ThresholdMethod::Support,
            v => ThresholdMethod::Other(v),
        }
    }

    /// The HEAD `threshold_mode` byte.
    pub const fn to_u8(self) -> u8 {
        match self {
            ThresholdMethod::None => 0,
            ThresholdMethod::Distance => 1,
            ThresholdMethod::Support => 2,
            ThresholdMethod::Other(v) => v,
        }
    }
}

/// `flags` bits a reader must understand (bits 0–7; none defined in 1.0).
pub const FLAGS_CRITICAL_MASK: u16 = 0x00FF;

/// `SubbandEntry::axis` of the final entry, the low-pass block (spec §6).
pub const LOWPASS_AXIS: u8 = 255;
/// Largest subband weight (a bit shift, spec §6).
pub const MAX_WEIGHT: u8 = 31;
/// Largest bit plane (spec §5).
pub const MAX_PLANE: u8 = 31;

/// `PassEntry::kind` of a sorting (significance) pass.
pub const PASS_SORTING: u8 = 0;
/// `PassEntry::kind` of a refinement pass.
pub const PASS_REFINEMENT: u8 = 1;

/// HEAD byte offset of the `up` field (spec §5, version 1.1).
pub const UP_OFFSET: usize = 61;

/// The direction that is "up" in the coordinates a file holds (HEAD `up`, spec §5): a signed
/// world axis. The byte value is the discriminant; 0 means not recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum UpAxis {
    /// Up is +x (byte 1).
    PosX = 1,
    /// Up is +y (byte 2).
    PosY = 2,
    /// Up is +z (byte 3).
    PosZ = 3,
    /// Up is −x (byte 4).
    NegX = 4,
    /// Up is −y (byte 5).
    NegY = 5,
    /// Up is −z (byte 6).
    NegZ = 6,
}

impl UpAxis {
    /// All six, in byte order.
    pub const ALL: [UpAxis; 6] = [
        UpAxis::PosX,
        UpAxis::PosY,
        UpAxis::PosZ,
        UpAxis::NegX,
        UpAxis::NegY,
        UpAxis::NegZ,
    ];

    /// The HEAD `up` byte (spec §5): 0 for `None` (not recorded), 1–6 for an axis.
    pub fn to_u8(up: Option<UpAxis>) -> u8 {
        up.map_or(0, |u| u as u8)
    }

    /// The axis a HEAD `up` byte names: `Ok(None)` for 0 (not recorded), an axis for 1–6, and
    /// an Invalid error for any other value (spec §5: values 7–255 are not defined).
    pub fn from_u8(v: u8) -> Result<Option<UpAxis>> {
        match v {
            0 => Ok(None),
            1..=6 => Ok(Some(UpAxis::ALL[v as usize - 1])),
            _ => Err(FormatError::field(
                HEAD,
                format!("up (byte {UP_OFFSET})"),
                v,
                "must be 0 (not recorded) or 1-6 (+X, +Y, +Z, -X, -Y, -Z) in a version 1.1 file",
                "5",
            )
            .into()),
        }
    }

    /// The world axis (0 x, 1 y, 2 z) and its sign (+1.0 or −1.0).
    pub fn axis(self) -> (usize, f64) {
        let v = self as usize - 1;
        (v % 3, if v < 3 { 1.0 } else { -1.0 })
    }

    /// The unit vector pointing up.
    pub fn vector(self) -> [f64; 3] {
        let (a, s) = self.axis();
        let mut v = [0.0; 3];
        v[a] = s;
        v
    }

    /// The short name `sdv encode --up` takes and `sdv info` prints: `+x` … `-z`.
    pub fn name(self) -> &'static str {
        ["+x", "+y", "+z", "-x", "-y", "-z"][self as usize - 1]
    }

    /// Parses `x`, `+x`, `-x` (any case) for each of x, y and z.
    pub fn parse(s: &str) -> Result<UpAxis> {
        let t = s.trim().to_ascii_lowercase();
        let (neg, a) = match t.strip_prefix('-') {
            Some(a) => (true, a),
            None => (false, t.strip_prefix('+').unwrap_or(&t)),
        };
        let i = match a {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => {
                return Err(Error::invalid(format!(
                    "up axis '{s}': expected x, y, z, -x, -y or -z"
                )))
            }
        };
        Ok(UpAxis::ALL[i + if neg { 3 } else { 0 }])
    }

    /// The rotation (row-major, determinant +1) that turns these coordinates into ones with
    /// +Y up, as glTF requires: about the X axis for ±Z (+Z up: `(x, y, z) → (x, z, −y)`, what
    /// Blender's glTF exporter does), about the Z axis for ±X, a half turn about X for −Y.
    pub fn rotation_to_y_up(self) -> [[f64; 3]; 3] {
        match self {
            UpAxis::PosY => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            UpAxis::PosZ => [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
            UpAxis::NegZ => [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            UpAxis::PosX => [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            UpAxis::NegX => [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            UpAxis::NegY => [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        }
    }
}

impl std::fmt::Display for UpAxis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name().to_ascii_uppercase())
    }
}

impl std::str::FromStr for UpAxis {
    type Err = Error;
    fn from_str(s: &str) -> Result<UpAxis> {
        UpAxis::parse(s)
    }
}

/// The HEAD chunk (spec §5).
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Format major version (spec §10).
    pub version_major: u8,
    /// Format minor version: 1.0 without an up axis, 1.1 with one (spec §10).
    pub version_minor: u8,
    /// Samples along x, y and z.
    pub dims: [u32; 3],
    /// World position of sample (0, 0, 0).
    pub origin: [f64; 3],
    /// Isotropic cell width in world units.
    pub cell: f64,
    /// Quantisation step `q` of distances, in world units.
    pub quant_step: f64,
    /// Number of lifting steps (= number of subbands).
    pub steps: u8,
    /// Entropy coder: [`ENTROPY_ARITHMETIC`] or [`ENTROPY_RAW_DEFLATE`].
    pub entropy: u8,
    /// Most significant bit plane coded; the first pass codes this plane.
    pub top_plane: u8,
    /// How signs were decided, the byte as stored ([`Header::sign`] reads it); informational.
    pub sign_method: u8,
    /// How coefficients were thresholded, the byte as stored ([`Header::threshold`] reads it);
    /// informational.
    pub threshold_mode: u8,
    /// Bits 0–7 critical (a reader rejects unknown ones), bits 8–15 ignorable; all zero in 1.1.
    pub flags: u16,
    /// The up direction of the coordinates (HEAD byte 61, version 1.1); `None` when not
    /// recorded, and always `None` in a 1.0 file.
    pub up: Option<UpAxis>,
}

/// A subband of the layout, or the low-pass block when `axis == LOWPASS_AXIS`, with its
/// weight: BAND (spec §6) stores the weight; the region is the layout's (section 12).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SubbandEntry {
    /// Axis the subband's lifting step filtered (0 x, 1 y, 2 z), or [`LOWPASS_AXIS`].
    pub axis: u8,
    /// Bit shift applied to this subband's coefficients before coding (≤ [`MAX_WEIGHT`]).
    pub weight: u8,
    /// First coefficient of the region, per axis.
    pub start: [u32; 3],
    /// Extent of the region, per axis.
    pub size: [u32; 3],
}

/// A coding pass and the payload offset where it ends: PASS (spec §7) stores the end; entry
/// `i` is pass `i` of the canonical sequence ([`check_passes`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PassEntry {
    /// Bit plane the pass codes.
    pub plane: u8,
    /// [`PASS_SORTING`] or [`PASS_REFINEMENT`].
    pub kind: u8,
    /// Payload offset one past the pass's last byte.
    pub end: u32,
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    let mut a = [0; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_le_bytes(a)
}

impl Header {
    /// The minor version a writer gives a file recording `up` (spec §10): 1.0 without an up
    /// axis, 1.1 with one, so the same options always give the same bytes.
    pub fn minor_for(up: Option<UpAxis>) -> u8 {
        if up.is_some() {
            VERSION_MINOR_UP
        } else {
            VERSION_MINOR_BASE
        }
    }

    /// The `sign_method` field (spec §5).
    pub fn sign(&self) -> SignMethod {
        SignMethod::from_u8(self.sign_method)
    }

    /// The `threshold_mode` field (spec §5).
    pub fn threshold(&self) -> ThresholdMethod {
        ThresholdMethod::from_u8(self.threshold_mode)
    }

    /// The HEAD data, [`HEAD_LEN`] bytes (spec §5, Table 2).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(HEAD_LEN);
        out.push(self.version_major);
        out.push(self.version_minor);
        out.extend_from_slice(&self.flags.to_le_bytes());
        for d in self.dims {
            out.extend_from_slice(&d.to_le_bytes());
        }
        for o in self.origin {
            out.extend_from_slice(&o.to_le_bytes());
        }
        out.extend_from_slice(&self.cell.to_le_bytes());
        out.extend_from_slice(&self.quant_step.to_le_bytes());
        out.extend_from_slice(&[
            self.steps,
            self.entropy,
            self.top_plane,
            self.sign_method,
            self.threshold_mode,
            UpAxis::to_u8(self.up),
            0,
            0,
        ]);
        debug_assert_eq!(out.len(), HEAD_LEN);
        out
    }

    /// Parses HEAD data whose length the caller checked with [`head_len_ok`]; fields are
    /// checked by [`Header::validate`].
    pub(crate) fn decode(b: &[u8]) -> Result<Header> {
        let h = Header {
            version_major: b[0],
            version_minor: b[1],
            flags: u16_at(b, 2),
            dims: [u32_at(b, 4), u32_at(b, 8), u32_at(b, 12)],
            origin: [f64_at(b, 16), f64_at(b, 24), f64_at(b, 32)],
            cell: f64_at(b, 40),
            quant_step: f64_at(b, 48),
            steps: b[56],
            entropy: b[57],
            top_plane: b[58],
            sign_method: b[59],
            threshold_mode: b[60],
            up: None,
        };
        let minor = h.version_minor;
        if newer_minor(minor) {
            // Spec §10: a newer minor's reserved bytes are ignored; its `up` byte is read
            // when it is a value 1.1 defines, and a value above 6 (which a later minor may
            // define) reads as 0, not recorded (§5) — the spec's rule, not a fallback.
            let up = match b[UP_OFFSET] {
                v @ 0..=6 => UpAxis::from_u8(v)?,
                _ => None,
            };
            return Ok(Header { up, ..h });
        }
        let reserved = if minor >= VERSION_MINOR_UP {
            UP_OFFSET + 1
        } else {
            UP_OFFSET
        };
        if b[reserved..HEAD_LEN].iter().any(|&r| r != 0) {
            return Err(FormatError::field(
                HEAD,
                format!("reserved bytes {reserved}..{HEAD_LEN}"),
                format!("{:02X?}", &b[reserved..HEAD_LEN]),
                format!("must be zero in a version {VERSION_MAJOR}.{minor} file"),
                "10",
            )
            .into());
        }
        if minor < VERSION_MINOR_UP {
            return Ok(h);
        }
        let up = UpAxis::from_u8(b[UP_OFFSET])?;
        Ok(Header { up, ..h })
    }

    /// Checks every field (spec §5) and returns the subband layout the header implies.
    pub fn validate(&self) -> Result<Layout> {
        check_version(self.version_major, Some(self.version_minor))?;
        let unknown = self.flags & FLAGS_CRITICAL_MASK;
        if unknown != 0 {
            return Err(FormatError::Flags { bits: unknown }.into());
        }
        let field = |name: String, value: &dyn std::fmt::Display, rule: &str| -> Error {
            FormatError::field(HEAD, name, value, rule, "5").into()
        };
        for (a, &d) in self.dims.iter().enumerate() {
            if d == 0 {
                return Err(field(format!("dims[{a}]"), &d, "must be at least 1"));
            }
        }
        let [nx, ny, nz] = self.dims.map(|d| d as u64);
        if nx * ny * nz > MAX_SAMPLES as u64 {
            return Err(FormatError::Samples {
                dims: self.dims,
                limit: MAX_SAMPLES as u64,
            }
            .into());
        }
        for (a, o) in self.origin.iter().enumerate() {
            if !o.is_finite() {
                return Err(field(format!("origin[{a}]"), o, "must be finite"));
            }
        }
        for (name, v) in [("cell", self.cell), ("quant_step", self.quant_step)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(field(name.into(), &v, "must be finite and > 0"));
            }
        }
        if self.entropy > ENTROPY_RAW_DEFLATE {
            return Err(FormatError::Entropy {
                value: self.entropy,
            }
            .into());
        }
        if self.top_plane > MAX_PLANE {
            return Err(field(
                "top_plane".into(),
                &self.top_plane,
                &format!("must be at most {MAX_PLANE}"),
            ));
        }
        if self.up.is_some() && self.version_minor < VERSION_MINOR_UP {
            return Err(field(
                "up".into(),
                &UpAxis::to_u8(self.up),
                &format!(
                    "an up axis needs version 1.{VERSION_MINOR_UP}, but HEAD says version {}.{}",
                    self.version_major, self.version_minor
                ),
            ));
        }
        let dims = self.dims.map(|d| d as usize);
        Layout::new(dims, self.steps as usize)
            .map_err(|e| field("steps".into(), &self.steps, &e.to_string()))
    }

    /// The sampling grid the header describes (call [`Header::validate`] first).
    pub fn grid(&self) -> Grid {
        Grid {
            origin: self.origin,
            h: self.cell,
            dims: self.dims.map(|d| d as usize),
        }
    }
}

/// An error unless `major` is one this reader knows (spec §10).
pub(crate) fn check_version(major: u8, minor: Option<u8>) -> Result<()> {
    if major != VERSION_MAJOR {
        return Err(FormatError::Version { major, minor }.into());
    }
    Ok(())
}

/// True for a minor version later than this library's: its reserved bytes are ignored.
pub(crate) fn newer_minor(minor: u8) -> bool {
    minor > VERSION_MINOR
}

/// Whether `len` is an acceptable HEAD data length for a file of `minor` (spec §5).
pub(crate) fn head_len_ok(minor: u8, len: usize) -> bool {
    if !newer_minor(minor) {
        len == HEAD_LEN
    } else {
        (HEAD_LEN..=HEAD_MAX_LEN).contains(&len)
    }
}

impl SubbandEntry {
    /// The BAND table for `layout`: one entry per step, then the low-pass block;
    /// `weights[j]` for subband `j` and `weights[layout.len()]` for the low-pass block
    /// (missing weights are 0).
    pub fn table(layout: &Layout, weights: &[u8]) -> Vec<SubbandEntry> {
        let w = |j: usize| weights.get(j).copied().unwrap_or(0);
        let conv = |v: [usize; 3]| v.map(|x| x as u32);
        let mut out: Vec<SubbandEntry> = (0..layout.len())
            .map(|j| {
                let r = layout.subband(j);
                SubbandEntry {
                    axis: layout.steps[j].axis as u8,
                    weight: w(j),
                    start: conv(r.start),
                    size: conv(r.size),
                }
            })
            .collect();
        let low = layout.lowpass();
        out.push(SubbandEntry {
            axis: LOWPASS_AXIS,
            weight: w(layout.len()),
            start: conv(low.start),
            size: conv(low.size),
        });
        out
    }
}

/// The BAND data (spec §6): the weights, one byte per entry.
pub(crate) fn encode_band(entries: &[SubbandEntry]) -> Vec<u8> {
    entries.iter().map(|e| e.weight).collect()
}

/// Parses BAND data of one weight per entry of `layout`'s table (its length checked when the
/// chunk was admitted), each at most [`MAX_WEIGHT`]; the regions are the layout's.
pub(crate) fn decode_band(b: &[u8], layout: &Layout) -> Result<Vec<SubbandEntry>> {
    if let Some(i) = b.iter().position(|&w| w > MAX_WEIGHT) {
        return Err(FormatError::field(
            BAND,
            format!("entry {i} weight"),
            b[i],
            format!("must be at most {MAX_WEIGHT}"),
            "6",
        )
        .into());
    }
    Ok(SubbandEntry::table(layout, b))
}

/// Checks that the table is exactly [`SubbandEntry::table`] of `layout` up to weights, and
/// that weights are at most [`MAX_WEIGHT`] (spec §6).
pub fn check_subbands(entries: &[SubbandEntry], layout: &Layout) -> Result<()> {
    let want = SubbandEntry::table(layout, &[]);
    if entries.len() != want.len() {
        return Err(FormatError::field(
            BAND,
            "entries",
            entries.len(),
            format!(
                "steps = {} needs {} (one per step and the low-pass block)",
                layout.len(),
                want.len()
            ),
            "6",
        )
        .into());
    }
    for (i, (e, w)) in entries.iter().zip(&want).enumerate() {
        let what = if i == layout.len() {
            "the low-pass block".to_string()
        } else {
            format!("subband {i}")
        };
        if e.axis != w.axis {
            return Err(FormatError::field(
                BAND,
                format!("entry {i} ({what}) axis"),
                e.axis,
                format!("the layout needs {}", w.axis),
                "12",
            )
            .into());
        }
        if e.start != w.start || e.size != w.size {
            return Err(FormatError::field(
                BAND,
                format!("entry {i} ({what}) region"),
                format!("start {:?} size {:?}", e.start, e.size),
                format!(
                    "must be the layout's start {:?} size {:?}, so the table does not tile the \
                     volume",
                    w.start, w.size
                ),
                "12",
            )
            .into());
        }
        if e.weight > MAX_WEIGHT {
            return Err(FormatError::field(
                BAND,
                format!("entry {i} ({what}) weight"),
                e.weight,
                format!("must be at most {MAX_WEIGHT}"),
                "6",
            )
            .into());
        }
    }
    Ok(())
}

/// The PASS data (spec §7): each pass's end, `u32`.
pub(crate) fn encode_pass(entries: &[PassEntry]) -> Vec<u8> {
    entries.iter().flat_map(|e| e.end.to_le_bytes()).collect()
}

/// Parses PASS data whose length is a multiple of [`PASS_ENTRY_LEN`]: entry `i` is pass `i`
/// of the sequence for `top_plane` ([`check_passes`] then checks the ends).
pub(crate) fn decode_pass(b: &[u8], top_plane: u8) -> Vec<PassEntry> {
    b.chunks_exact(PASS_ENTRY_LEN)
        .enumerate()
        .map(|(i, e)| PassEntry {
            plane: top_plane.saturating_sub((i / 2) as u8),
            kind: (i % 2) as u8,
            end: u32_at(e, 0),
        })
        .collect()
}

/// Most passes a file with `top_plane` can have: sorting and refinement per plane.
pub fn max_passes(top_plane: u8) -> usize {
    2 * (top_plane as usize + 1)
}

/// Checks that the pass index is a prefix of the canonical sequence sorting(t),
/// refinement(t), sorting(t−1), …, refinement(0) for `t = top_plane`, with non-decreasing
/// ends (spec §7).
pub fn check_passes(passes: &[PassEntry], top_plane: u8) -> Result<()> {
    if passes.len() > max_passes(top_plane) {
        return Err(FormatError::field(
            PASS,
            "entries",
            passes.len(),
            format!(
                "top_plane {top_plane} allows at most {}",
                max_passes(top_plane)
            ),
            "7",
        )
        .into());
    }
    let mut prev_end = 0;
    for (i, p) in passes.iter().enumerate() {
        let plane = top_plane as usize - i / 2;
        let kind = (i % 2) as u8;
        if p.plane as usize != plane || p.kind != kind {
            return Err(FormatError::field(
                PASS,
                format!("entry {i}"),
                format!("plane {} kind {}", p.plane, p.kind),
                format!(
                    "expected plane {plane} kind {kind} (passes go sorting then refinement, \
                     one plane at a time down from top_plane {top_plane})"
                ),
                "7",
            )
            .into());
        }
        if p.end < prev_end {
            return Err(FormatError::field(
                PASS,
                format!("entry {i} end"),
                p.end,
                format!("must not be before the previous pass's end {prev_end}"),
                "7",
            )
            .into());
        }
        prev_end = p.end;
    }
    Ok(())
}
