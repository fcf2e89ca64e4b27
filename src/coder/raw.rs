//! The paper's back end for comparison (paper VI/VIII: gzip): SPIHT decisions as raw bits,
//! MSB first, each pass padded with zero bits to a byte, raw deflate (no header) with a sync
//! flush at every pass end, so pass ends are byte-exact truncation points.

use std::io::Write;

use flate2::write::DeflateEncoder;
use flate2::{Compression, Decompress, FlushDecompress, Status};

use super::range::Context;

/// Collects decision bits and deflates them pass by pass.
pub(crate) struct Sink {
    z: DeflateEncoder<Vec<u8>>,
    buf: Vec<u8>,
    acc: u8,
    nbits: u8,
    pass_bits: bool,
}

impl Sink {
    pub(crate) fn new() -> Sink {
        Sink {
            z: DeflateEncoder::new(Vec::new(), Compression::default()),
            buf: Vec::new(),
            acc: 0,
            nbits: 0,
            pass_bits: false,
        }
    }

    fn drain(&mut self) {
        // Writing into a Vec cannot fail.
        let _ = self.z.write_all(&self.buf);
        self.buf.clear();
    }
}

impl super::passes::Sink for Sink {
    #[inline]
    fn put(&mut self, bit: bool, _ctx: &mut Context) {
        self.pass_bits = true;
        self.acc = (self.acc << 1) | bit as u8;
        self.nbits += 1;
        if self.nbits == 8 {
            self.buf.push(self.acc);
            self.acc = 0;
            self.nbits = 0;
            if self.buf.len() >= 1 << 16 {
                self.drain();
            }
        }
    }

    fn end_pass(&mut self) {
        if !self.pass_bits {
            return;
        }
        if self.nbits > 0 {
            self.buf.push(self.acc << (8 - self.nbits));
            self.acc = 0;
            self.nbits = 0;
        }
        self.drain();
        let _ = self.z.flush();
        self.pass_bits = false;
    }

    fn written(&self) -> usize {
        self.z.get_ref().len()
    }

    fn finish(self, complete: bool) -> Vec<u8> {
        if complete {
            self.z.finish().unwrap_or_default()
        } else {
            self.z.get_ref().clone()
        }
    }
}

/// Input chunk for inflating; `bytes_used` is then refined byte by byte.
const CHUNK: usize = 4096;

/// Feed `input` to `z`, appending output to `out` (or counting it only, when `!keep`);
/// false once the stream ended, is corrupt, or `out` reached `cap` bytes.
fn feed(z: &mut Decompress, mut input: &[u8], out: &mut Vec<u8>, keep: bool, cap: usize) -> bool {
    loop {
        if out.len() >= cap {
            return false;
        }
        if !keep {
            out.clear();
        }
        if out.capacity() - out.len() < 1 << 12 {
            out.reserve(out.capacity().max(1 << 16));
        }
        let (before_in, before_out) = (z.total_in(), z.total_out());
        let st = z.decompress_vec(input, out, FlushDecompress::None);
        let took = (z.total_in() - before_in) as usize;
        input = &input[took..];
        let progressed = took > 0 || z.total_out() > before_out;
        match st {
            Ok(Status::Ok) | Ok(Status::BufError) => {}
            _ => return false,
        }
        if !progressed || (input.is_empty() && out.len() < out.capacity()) {
            return true;
        }
    }
}

/// Inflates a payload prefix and hands out its bits.
pub(crate) struct Source<'a> {
    payload: &'a [u8],
    bits: Vec<u8>,
    /// `out[k]`: inflated bytes after feeding `min((k + 1) · CHUNK, len)` payload bytes.
    out: Vec<usize>,
    pos: usize,
}

impl<'a> Source<'a> {
    /// Inflate `payload`, at most `cap` bytes of decisions (what the decoder can use).
    pub(crate) fn new(payload: &'a [u8], cap: usize) -> Source<'a> {
        let mut z = Decompress::new(false);
        let mut bits = Vec::new();
        let mut out = Vec::new();
        let mut alive = true;
        for chunk in payload.chunks(CHUNK) {
            if alive {
                alive = feed(&mut z, chunk, &mut bits, true, cap);
            }
            out.push(bits.len());
        }
        Source {
            payload,
            bits,
            out,
            pos: 0,
        }
    }
}

impl Source<'_> {
    /// Continue at decision bit `bit` (of an earlier [`Source`] of a shorter prefix).
    pub(crate) fn seek(&mut self, bit: usize) {
        self.pos = bit;
    }

    /// The next decision bit.
    pub(crate) fn bit(&self) -> usize {
        self.pos
    }
}

impl super::passes::Source for Source<'_> {
    #[inline]
    fn get(&mut self, _ctx: &mut Context) -> Option<bool> {
        let byte = *self.bits.get(self.pos >> 3)?;
        let bit = (byte >> (7 - (self.pos & 7))) & 1 != 0;
        self.pos += 1;
        Some(bit)
    }

    fn end_pass(&mut self) {
        self.pos = self.pos.div_ceil(8) * 8;
    }

    /// The payload length at which the inflater had delivered every bit used.
    fn bytes_used(&self) -> usize {
        let need = self.pos.div_ceil(8);
        if need == 0 {
            return 0;
        }
        let k = self.out.partition_point(|&o| o < need);
        let lo = k * CHUNK;
        let hi = ((k + 1) * CHUNK).min(self.payload.len());
        let mut z = Decompress::new(false);
        let mut scratch = Vec::new();
        if !feed(
            &mut z,
            &self.payload[..lo.min(hi)],
            &mut scratch,
            false,
            usize::MAX,
        ) {
            return hi;
        }
        for q in lo..hi {
            if !feed(
                &mut z,
                &self.payload[q..q + 1],
                &mut scratch,
                false,
                usize::MAX,
            ) || z.total_out() as usize >= need
            {
                return q + 1;
            }
        }
        hi
    }
}
