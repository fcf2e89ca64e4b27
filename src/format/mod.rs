//! The `.sdv` container, version 1 (spec/SDV.md): signature, then HEAD, BAND, PASS, and the
//! payload in DATA last, each chunk framed with a length and a CRC-32. Any prefix that reaches
//! into DATA reads as a truncated file.

pub mod chunk;
pub mod error;
pub mod header;

pub use chunk::{ChunkTag, BAND, DATA, HEAD, META, PASS, SIGNATURE};
pub use error::{FormatError, Lengths, Order};
pub use header::{
    Header, PassEntry, SignMethod, SubbandEntry, ThresholdMethod, UpAxis, VERSION_MAJOR,
    VERSION_MINOR,
};

use crate::wavelet::Layout;
use crate::{Error, Result};
use chunk::{FRAMING, MAX_CHUNK_LEN};
use header::{BAND_ENTRY_LEN, HEAD_LEN, PASS_ENTRY_LEN};

/// Everything a `.sdv` file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct SdvFile {
    /// HEAD.
    pub header: Header,
    /// One entry per lifting step, then the low-pass block (spec §6).
    pub subbands: Vec<SubbandEntry>,
    /// The pass index (spec §7).
    pub passes: Vec<PassEntry>,
    /// The coded coefficients, opaque to the container (spec §8).
    pub payload: Vec<u8>,
    /// Encoder name, version and options, stored in the ancillary `meta` chunk (spec §9).
    pub meta: Option<String>,
}

/// What [`read`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Read {
    /// The file; `payload` holds the payload bytes present.
    pub file: SdvFile,
    /// The DATA length the file declares.
    pub payload_total: usize,
    /// True when the file ends inside DATA or inside DATA's CRC (spec §8.1).
    pub truncated: bool,
    /// Number of passes whose end lies within the payload present.
    pub passes_complete: usize,
    /// File offset of the first payload byte.
    pub payload_offset: usize,
}

impl SdvFile {
    /// Checks header, subband table and pass index as [`read`] would, that every pass ends
    /// within the payload, and that payload and `meta` fit their chunks; returns the layout.
    pub fn validate(&self) -> Result<Layout> {
        if u32::try_from(self.payload.len()).is_err() {
            return Err(FormatError::ChunkTooLong {
                what: "payload",
                len: self.payload.len(),
                limit: u32::MAX as u64,
            }
            .into());
        }
        if let Some(m) = &self.meta {
            if m.len() > MAX_CHUNK_LEN as usize {
                return Err(FormatError::ChunkTooLong {
                    what: "meta text",
                    len: m.len(),
                    limit: MAX_CHUNK_LEN as u64,
                }
                .into());
            }
        }
        let layout = self.header.validate()?;
        header::check_subbands(&self.subbands, &layout)?;
        header::check_passes(&self.passes, self.header.top_plane)?;
        check_ends(&self.passes, self.payload.len())?;
        Ok(layout)
    }
}

/// Serialises `file` (spec §3–§9): signature, HEAD, BAND, PASS, `meta` if any, DATA.
/// Deterministic; it does not validate (see [`SdvFile::validate`]).
pub fn write(file: &SdvFile) -> Vec<u8> {
    let band = header::encode_band(&file.subbands);
    let pass = header::encode_pass(&file.passes);
    let meta = file.meta.as_deref().unwrap_or("").as_bytes();
    let mut out = Vec::with_capacity(
        SIGNATURE.len()
            + 5 * FRAMING
            + HEAD_LEN
            + band.len()
            + pass.len()
            + meta.len()
            + file.payload.len(),
    );
    out.extend_from_slice(&SIGNATURE);
    chunk::put(&mut out, HEAD, &file.header.encode());
    chunk::put(&mut out, BAND, &band);
    chunk::put(&mut out, PASS, &pass);
    if file.meta.is_some() {
        chunk::put(&mut out, META, meta);
    }
    chunk::put(&mut out, DATA, &file.payload);
    out
}

fn check_ends(passes: &[PassEntry], data_len: usize) -> Result<()> {
    for (i, p) in passes.iter().enumerate() {
        if p.end as usize > data_len {
            return Err(FormatError::field(
                PASS,
                format!("entry {i} end"),
                p.end,
                format!("must not be beyond the DATA length {data_len}"),
                "7",
            )
            .into());
        }
    }
    Ok(())
}

/// What has been read so far, for ordering checks and the short-prefix message.
#[derive(Default)]
struct State {
    header: Option<(Header, Layout)>,
    subbands: Option<Vec<SubbandEntry>>,
    passes: Option<Vec<PassEntry>>,
    meta: Option<String>,
}

impl State {
    /// Fewest bytes the required chunks not yet read need, up to DATA's first payload byte.
    fn min_rest(&self, reading: ChunkTag) -> usize {
        let steps = self.header.as_ref().map_or(0, |(h, _)| h.steps as usize);
        let mut n = FRAMING - 4; // DATA's length and tag
        if self.header.is_none() && reading != HEAD {
            n += FRAMING + HEAD_LEN;
        }
        if self.subbands.is_none() && reading != BAND {
            n += FRAMING + BAND_ENTRY_LEN * (steps + 1);
        }
        if self.passes.is_none() && reading != PASS {
            n += FRAMING;
        }
        n
    }
}

/// The error for a file that ends before its payload starts (spec §8.1).
fn short(have: usize, need: usize, inside: &str) -> Error {
    Error::Truncated {
        have,
        need,
        inside: inside.to_string(),
    }
}

/// Reads a whole or truncated `.sdv` file (spec §8.1): a file cut anywhere inside DATA reads
/// with `truncated` set; a file cut earlier is an error saying how many bytes are needed.
pub fn read(bytes: &[u8]) -> Result<Read> {
    let sig = bytes.len().min(SIGNATURE.len());
    if bytes[..sig] != SIGNATURE[..sig] {
        return Err(FormatError::Signature {
            found: bytes[..sig].to_vec(),
        }
        .into());
    }
    let mut st = State::default();
    if sig < SIGNATURE.len() {
        let need = SIGNATURE.len() + st.min_rest(DATA);
        return Err(short(bytes.len(), need, "the signature"));
    }
    let mut pos = SIGNATURE.len();
    loop {
        if bytes.len() - pos < FRAMING - 4 {
            let need = pos + st.min_rest(DATA);
            return Err(short(
                bytes.len(),
                need,
                &format!("a chunk's length and tag at byte {pos}"),
            ));
        }
        let len = u32::from_le_bytes([bytes[pos], bytes[pos + 1], bytes[pos + 2], bytes[pos + 3]]);
        let tag = ChunkTag([
            bytes[pos + 4],
            bytes[pos + 5],
            bytes[pos + 6],
            bytes[pos + 7],
        ]);
        let data_start = pos + FRAMING - 4;
        let present = &bytes[data_start..];
        if !tag.is_well_formed() {
            return Err(FormatError::Tag { tag, at: pos }.into());
        }
        if st.header.is_none() && tag != HEAD {
            return Err(order(tag, pos, Order::NotFirst));
        }
        if tag == DATA {
            return read_data(st, bytes, pos, len);
        }
        let expect_len = admit(&st, tag, len, present, pos)?;
        let end = data_start.saturating_add(len as usize);
        if bytes.len() < end.saturating_add(4) {
            let need = data_start + expect_len + 4 + st.min_rest(tag);
            return Err(short(
                bytes.len(),
                need,
                &format!("the {tag} chunk at byte {pos}"),
            ));
        }
        let data = &bytes[data_start..end];
        let stored =
            u32::from_le_bytes([bytes[end], bytes[end + 1], bytes[end + 2], bytes[end + 3]]);
        let computed = chunk::crc(tag, data);
        if stored != computed {
            return Err(FormatError::Crc {
                tag,
                at: pos,
                stored,
                computed,
            }
            .into());
        }
        accept(&mut st, tag, data, pos)?;
        pos = end + 4;
    }
}

/// The error for chunk `tag` at byte `at` out of the order of spec §4.3.
fn order(tag: ChunkTag, at: usize, problem: Order) -> Error {
    FormatError::ChunkOrder { tag, at, problem }.into()
}

/// Checks that chunk `tag` at byte `at` may come next (spec §4.3) and that its declared `len`
/// is one its type allows (§4.1, §5–§7), before any of its data is read; returns the data
/// length to assume when the file ends inside the chunk.
fn admit(st: &State, tag: ChunkTag, len: u32, present: &[u8], at: usize) -> Result<usize> {
    let mut expect_len = len as usize;
    let steps = st.header.as_ref().map_or(0, |(h, _)| h.steps);
    let top_plane = st.header.as_ref().map_or(0, |(h, _)| h.top_plane);
    let mut minor = 0;
    let allowed = match tag {
        HEAD => {
            if st.header.is_some() {
                return Err(order(tag, at, Order::Duplicate));
            }
            // Only bytes inside the chunk's data are HEAD fields: with a length below 2 the
            // bytes after the tag belong to the CRC, and are no version (spec §11.1, step 5).
            let major = present.first().copied().filter(|_| len >= 1);
            let minor_byte = present.get(1).copied().filter(|_| len >= 2);
            if let Some(major) = major {
                header::check_version(major, minor_byte)?;
            }
            match minor_byte {
                None if !(HEAD_LEN..=header::HEAD_MAX_LEN).contains(&(len as usize)) => {
                    // Too short or too long for every minor version (§5): malformed, whatever
                    // the minor byte the file may not hold.
                    Some(Lengths::Range {
                        min: HEAD_LEN,
                        max: header::HEAD_MAX_LEN,
                    })
                }
                Some(m) if !header::head_len_ok(m, len as usize) => {
                    minor = m;
                    Some(if header::newer_minor(m) {
                        Lengths::Range {
                            min: HEAD_LEN,
                            max: header::HEAD_MAX_LEN,
                        }
                    } else {
                        Lengths::Exact(HEAD_LEN)
                    })
                }
                Some(_) => None,
                None => {
                    expect_len = HEAD_LEN;
                    None
                }
            }
        }
        BAND => {
            if st.subbands.is_some() {
                return Err(order(tag, at, Order::Duplicate));
            }
            let want = BAND_ENTRY_LEN * (steps as usize + 1);
            (len as usize != want).then_some(Lengths::Exact(want))
        }
        PASS => {
            if st.passes.is_some() {
                return Err(order(tag, at, Order::Duplicate));
            }
            if st.subbands.is_none() {
                return Err(order(tag, at, Order::TooEarly));
            }
            let max = PASS_ENTRY_LEN * header::max_passes(top_plane);
            (len as usize % PASS_ENTRY_LEN != 0 || len as usize > max).then_some(
                Lengths::Multiple {
                    of: PASS_ENTRY_LEN,
                    max,
                },
            )
        }
        META if st.meta.is_some() => {
            return Err(order(tag, at, Order::Duplicate));
        }
        t if t.is_critical() => {
            return Err(FormatError::UnknownChunk { tag, at }.into());
        }
        _ => (len > MAX_CHUNK_LEN).then_some(Lengths::Range {
            min: 0,
            max: MAX_CHUNK_LEN as usize,
        }),
    };
    match allowed {
        Some(allowed) => Err(FormatError::ChunkLength {
            tag,
            at,
            len,
            allowed,
            minor,
            steps,
            top_plane,
        }
        .into()),
        None => Ok(expect_len),
    }
}

/// Parses and checks the data of a chunk whose CRC matched, adding it to `st`.
fn accept(st: &mut State, tag: ChunkTag, data: &[u8], at: usize) -> Result<()> {
    match tag {
        HEAD => {
            let h = Header::decode(data)?;
            let layout = h.validate()?;
            st.header = Some((h, layout));
        }
        BAND => {
            let Some((_, layout)) = &st.header else {
                return Err(order(tag, at, Order::TooEarly));
            };
            st.subbands = Some(header::decode_band(data, layout)?);
        }
        PASS => {
            let Some((h, _)) = &st.header else {
                return Err(order(tag, at, Order::TooEarly));
            };
            let p = header::decode_pass(data, h.top_plane);
            header::check_passes(&p, h.top_plane)?;
            st.passes = Some(p);
        }
        META => {
            let s = std::str::from_utf8(data).map_err(|e| FormatError::Utf8 {
                at,
                valid_up_to: e.valid_up_to(),
            })?;
            st.meta = Some(s.to_string());
        }
        _ => {} // ancillary, skipped
    }
    Ok(())
}

/// Reads the DATA chunk at `pos` with declared length `len` (spec §8).
fn read_data(st: State, bytes: &[u8], pos: usize, len: u32) -> Result<Read> {
    let (Some((header, _)), Some(subbands), Some(passes)) = (st.header, st.subbands, st.passes)
    else {
        return Err(order(DATA, pos, Order::TooEarly));
    };
    let total = len as usize;
    check_ends(&passes, total)?;
    let start = pos + FRAMING - 4;
    let have = (bytes.len() - start).min(total);
    let payload = bytes[start..start + have].to_vec();
    let crc_at = start.saturating_add(total);
    let truncated = bytes.len() < crc_at.saturating_add(4);
    if !truncated {
        let c = &bytes[crc_at..crc_at + 4];
        let stored = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let computed = chunk::crc(DATA, &payload);
        if stored != computed {
            return Err(FormatError::Crc {
                tag: DATA,
                at: pos,
                stored,
                computed,
            }
            .into());
        }
        let extra = bytes.len() - (crc_at + 4);
        if extra > 0 {
            return Err(FormatError::TrailingBytes { at: pos, extra }.into());
        }
    }
    let passes_complete = passes.iter().take_while(|p| p.end as usize <= have).count();
    Ok(Read {
        file: SdvFile {
            header,
            subbands,
            passes,
            payload,
            meta: st.meta,
        },
        payload_total: total,
        truncated,
        passes_complete,
        payload_offset: start,
    })
}

#[cfg(test)]
mod tests;
