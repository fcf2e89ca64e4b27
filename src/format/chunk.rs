//! Signature and chunk framing (spec/SDV.md §3, §4): `length | tag | data | crc32`.

use std::fmt;

/// The 8-byte file signature (spec §3): `8D 'S' 'D' 'V' CR LF 1A LF`.
pub const SIGNATURE: [u8; 8] = [0x8D, b'S', b'D', b'V', 0x0D, 0x0A, 0x1A, 0x0A];

/// Bytes of a chunk's framing: length (4), tag (4) and CRC (4).
pub const FRAMING: usize = 12;

/// Largest data length of any chunk other than DATA (spec §4.1); a larger length is malformed
/// rather than a sign of truncation.
pub const MAX_CHUNK_LEN: u32 = 1 << 24;

/// A chunk's four-letter tag (spec §4.2). An uppercase first letter marks a critical chunk.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChunkTag(pub [u8; 4]);

// Critical chunks, in their required order.
/// Header: version, grid, quantisation and coder parameters (spec §5).
pub const HEAD: ChunkTag = ChunkTag(*b"HEAD");
/// Subband table (spec §6).
pub const BAND: ChunkTag = ChunkTag(*b"BAND");
/// Pass index: where each coding pass ends in the payload (spec §7).
pub const PASS: ChunkTag = ChunkTag(*b"PASS");
/// The coded payload; always the last chunk, may be truncated (spec §8).
pub const DATA: ChunkTag = ChunkTag(*b"DATA");

// Ancillary chunks.
/// Encoder name, version and options as UTF-8 text (spec §9).
pub const META: ChunkTag = ChunkTag(*b"meta");

impl ChunkTag {
    /// True when every byte is an ASCII letter (spec §4.2).
    pub fn is_well_formed(self) -> bool {
        self.0.iter().all(u8::is_ascii_alphabetic)
    }

    /// Critical chunks (uppercase first letter) must be understood; ancillary ones may be
    /// skipped.
    pub fn is_critical(self) -> bool {
        self.0[0].is_ascii_uppercase()
    }
}

impl fmt::Display for ChunkTag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_well_formed() {
            // Letters only, so this is valid UTF-8.
            f.write_str(std::str::from_utf8(&self.0).unwrap_or("????"))
        } else {
            let [a, b, c, d] = self.0;
            write!(f, "{a:02X} {b:02X} {c:02X} {d:02X}")
        }
    }
}

impl fmt::Debug for ChunkTag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ChunkTag({self})")
    }
}

/// CRC-32 (ISO-HDLC, as in PNG and zlib) over the tag and the data (spec §4.1).
pub fn crc(tag: ChunkTag, data: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&tag.0);
    h.update(data);
    h.finalize()
}

/// Appends one framed chunk to `out`. `data` must be shorter than 4 GiB.
pub(crate) fn put(out: &mut Vec<u8>, tag: ChunkTag, data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(&tag.0);
    out.extend_from_slice(data);
    out.extend_from_slice(&crc(tag, data).to_le_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_tell_critical_from_ancillary() {
        for t in [HEAD, BAND, PASS, DATA] {
            assert!(t.is_critical() && t.is_well_formed(), "{t}");
        }
        assert!(!META.is_critical() && META.is_well_formed());
        assert!(!ChunkTag(*b"HE D").is_well_formed());
        assert_eq!(ChunkTag([0, 1, 0xAB, b'A']).to_string(), "00 01 AB 41");
    }

    #[test]
    fn crc_is_the_png_crc() {
        // The IEND chunk of every PNG file has CRC AE 42 60 82.
        assert_eq!(crc(ChunkTag(*b"IEND"), &[]), 0xAE42_6082);
        let mut out = Vec::new();
        put(&mut out, ChunkTag(*b"IEND"), &[]);
        assert_eq!(
            out,
            [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0x82, 0x60, 0x42, 0xAE]
        );
    }
}
