//! Adaptive binary range coder (paper VI, improved as the paper's VIII suggests: an arithmetic
//! coder instead of gzip).
//!
//! # Arithmetic (normative)
//!
//! * Probabilities: a [`Context`] holds `p`, the probability of a 0 bit scaled by
//!   2^[`PROB_BITS`] (= 32768), always in `[1, 32767]`, and a counter `n` (saturating at 255).
//!   Every context starts at `p = 16384` (one half), `n = 0`. After coding bit `b` with shift
//!   `s = min(1 + floor(log2(n + 1)), MAX_SHIFT)` (so 1, 2, 2, 3, 3, 3, 3, 4, …, 7):
//!   `b = 0`: `p += (32768 − p) >> s`; `b = 1`: `p −= p >> s`; then `n += 1` (saturating).
//! * Encoder state: `low` (33 bits, carry in bit 32), `range` (32 bits), initially `low = 0`,
//!   `range = 0xFFFF_FFFF`. Coding `b`: `bound = (range >> 15) · p`; `b = 0`: `range = bound`;
//!   `b = 1`: `low += bound`, `range −= bound`. While `range < 2^24`: `range <<= 8` and shift
//!   the top byte of `low` out (bits 24..31, carries propagated into bytes already pending).
//!   The byte before the first one shifted out (a placeholder, always 0) is not written.
//! * Decoder state: `code`, `range`; init `range = 0xFFFF_FFFF`, `code` = the next 4 bytes big
//!   endian. Decoding: `bound` as above; `code < bound` → 0, `range = bound`; else 1,
//!   `code −= bound`, `range −= bound`; while `range < 2^24`: `range <<= 8`,
//!   `code = (code << 8) | next byte`.
//! * Segments: [`Encoder::flush`] picks the value in `[low, low + range)` with the most trailing
//!   zero bits, writes it out and drops the segment's trailing zero bytes (at least three: the
//!   range is at least 2^24), so a segment holds at most `4 + (number of renormalisation
//!   shifts)` bytes, and its decoder reads 0 past the segment's end. A segment with no bits is
//!   empty (zero bytes) and its decoder reads nothing. Contexts carry over between segments;
//!   the coder state restarts. The decoder is told where each segment ends (the PASS `end`s
//!   of spec/SDV.md §7); past the listed ends one segment runs on to the end of the data.
//! * Prefixes: past the end of the data the decoder reads 0. Unless the data holds the whole
//!   segment, it counts how many of the 4 bytes in `code` are such padding (`missing`, the low
//!   bytes), so the true code lies in `[code, code + 256^missing − 1]`; a decision is certain
//!   when both ends give the same bit, otherwise [`Decoder::decode`] returns `None`.

/// Bits of probability precision.
pub const PROB_BITS: u32 = 15;
/// Probability one, `2^PROB_BITS`.
pub const PROB_ONE: u32 = 1 << PROB_BITS;
/// Largest adaptation shift (slowest, finest adaptation).
pub const MAX_SHIFT: u32 = 7;
const TOP: u32 = 1 << 24;

/// One adaptive binary context: probability of a 0 and an observation counter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Context {
    p: u16,
    n: u8,
}

impl Context {
    /// The initial state of every context: `p = 1/2`, no observations.
    pub const INIT: Context = Context {
        p: (PROB_ONE / 2) as u16,
        n: 0,
    };

    /// Probability of a 0 bit, scaled by [`PROB_ONE`].
    #[inline]
    pub fn p0(&self) -> u32 {
        self.p as u32
    }

    #[inline]
    pub(crate) fn update(&mut self, bit: bool) {
        let s = (1 + (self.n as u32 + 1).ilog2()).min(MAX_SHIFT);
        let p = self.p as u32;
        self.p = if bit {
            p - (p >> s)
        } else {
            p + ((PROB_ONE - p) >> s)
        } as u16;
        self.n = self.n.saturating_add(1);
    }
}

/// Range encoder writing terminated segments into one byte vector.
#[derive(Debug)]
pub struct Encoder {
    low: u64,
    range: u32,
    cache: u8,
    pending: u64,
    first: bool,
    started: bool,
    out: Vec<u8>,
    /// Where the current segment's bytes start in `out`.
    segment: usize,
}

impl Default for Encoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Encoder {
    /// An encoder with an empty output.
    pub fn new() -> Encoder {
        Encoder {
            low: 0,
            range: u32::MAX,
            cache: 0,
            pending: 0,
            first: true,
            started: false,
            out: Vec::new(),
            segment: 0,
        }
    }

    /// Code `bit` with `ctx` and adapt `ctx`.
    #[inline]
    pub fn encode(&mut self, bit: bool, ctx: &mut Context) {
        self.started = true;
        let bound = (self.range >> PROB_BITS) * ctx.p0();
        if bit {
            self.low += bound as u64;
            self.range -= bound;
        } else {
            self.range = bound;
        }
        ctx.update(bit);
        while self.range < TOP {
            self.range <<= 8;
            self.shift_low();
        }
    }

    fn shift_low(&mut self) {
        if self.low < 0xFF00_0000 || self.low >= 1 << 32 {
            let carry = (self.low >> 32) as u8;
            if self.first {
                // The placeholder byte before the first real one is always 0: not written.
                self.first = false;
            } else {
                self.out.push(self.cache.wrapping_add(carry));
            }
            for _ in 0..self.pending {
                self.out.push(0xFFu8.wrapping_add(carry));
            }
            self.pending = 0;
            self.cache = (self.low >> 24) as u8;
        } else {
            self.pending += 1;
        }
        self.low = (self.low & 0x00FF_FFFF) << 8;
    }

    /// Terminate the current segment: its decoder needs no later byte, and reads 0 past the
    /// segment's last byte, so trailing zero bytes are not written. No-op if the segment coded
    /// nothing.
    pub fn flush(&mut self) {
        if !self.started {
            return;
        }
        let hi = self.low + self.range as u64 - 1;
        let mut v = hi;
        for k in (1..=32).rev() {
            let c = hi & !((1u64 << k) - 1);
            if c >= self.low {
                v = c;
                break;
            }
        }
        self.low = v;
        for _ in 0..5 {
            self.shift_low();
        }
        while self.out.len() > self.segment && self.out.last() == Some(&0) {
            self.out.pop();
        }
        self.segment = self.out.len();
        self.low = 0;
        self.range = u32::MAX;
        self.cache = 0;
        self.pending = 0;
        self.first = true;
        self.started = false;
    }

    /// Bytes written so far (complete after [`Encoder::flush`]).
    pub fn len(&self) -> usize {
        self.out.len()
    }

    /// True when nothing has been written.
    pub fn is_empty(&self) -> bool {
        self.out.is_empty()
    }

    /// The bytes written so far; call [`Encoder::flush`] first.
    pub fn bytes(&self) -> &[u8] {
        &self.out
    }

    /// The output; call [`Encoder::flush`] first.
    pub fn into_bytes(self) -> Vec<u8> {
        self.out
    }
}

/// The registers of a [`Decoder`], detached from the data (spec/SDV.md §13.9: `code`,
/// `range`, `pos`, `missing`), so that a decoder can stop at an undetermined decision and
/// resume over a longer prefix of the same data ([`Decoder::resume`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Registers {
    pos: usize,
    code: u32,
    range: u32,
    missing: u32,
    /// The last four bytes read (padding included), the latest lowest.
    window: u32,
    started: bool,
    used: usize,
    /// The index of the current segment.
    segment: usize,
}

impl Registers {
    /// The registers at the start of the data.
    pub const START: Registers = Registers {
        pos: 0,
        code: 0,
        range: u32::MAX,
        missing: 0,
        window: 0,
        started: false,
        used: 0,
        segment: 0,
    };
}

/// Range decoder over a (possibly truncated) sequence of segments.
#[derive(Debug)]
pub struct Decoder<'a> {
    data: &'a [u8],
    /// The registers ([`Registers`]): all the state that carries over to a longer prefix.
    r: Registers,
    /// The end of each listed segment (PASS `end`), and the current one's end (`usize::MAX`
    /// past the listed ones).
    ends: &'a [usize],
    end: usize,
}

impl<'a> Decoder<'a> {
    /// A decoder at the start of `data`, whose segments end at `ends` (then run on to the
    /// end of the data).
    pub fn new(data: &'a [u8], ends: &'a [usize]) -> Decoder<'a> {
        Decoder::resume(data, ends, Registers::START)
    }

    /// The decoder whose registers are `regs`, taken from a decoder of a shorter prefix of
    /// `data` with the same `ends` ([`Decoder::registers`]); it continues as a decoder of
    /// `data` from the start would at that decision.
    ///
    /// The bytes that the shorter prefix read as padding are the last `missing` read, at
    /// `pos − missing .. pos`, the low bytes of `code` and of `window`, read as 0. With
    /// `data` they are the data's bytes (or known zeros past the segment's end): adding their
    /// value to `code` and `window` gives the registers of the longer prefix, since every
    /// step since they were read (subtracting `bound`, shifting by a byte modulo 2^32) is
    /// the same on both and commutes with the addition modulo 2^32; `missing` becomes the
    /// count of those still past the data (0 once the data holds the whole segment). `used`
    /// is unchanged: the need of a determined decision does not depend on the prefix
    /// (spec/SDV.md §13.11 and [`Decoder::bytes_used`]). For a corrupted payload (where a
    /// longer prefix may decide a decision otherwise) the result is meaningless but safe.
    pub fn resume(data: &'a [u8], ends: &'a [usize], regs: Registers) -> Decoder<'a> {
        let end = ends.get(regs.segment).copied().unwrap_or(usize::MAX);
        let mut d = Decoder {
            data,
            r: regs,
            ends,
            end,
        };
        if d.r.started && d.r.missing > 0 {
            let m = d.r.missing as usize;
            let mut patch = 0u32;
            for p in d.r.pos.saturating_sub(m)..d.r.pos {
                let b = match data.get(p) {
                    Some(&b) if p < end => b as u32,
                    _ => 0,
                };
                patch = (patch << 8) | b;
            }
            d.r.code = d.r.code.wrapping_add(patch);
            d.r.window = d.r.window.wrapping_add(patch);
            d.r.missing = if data.len() >= end {
                0
            } else {
                (m.min(d.r.pos.saturating_sub(data.len()))) as u32
            };
        }
        d
    }

    /// The registers, to resume with later ([`Decoder::resume`]).
    pub fn registers(&self) -> Registers {
        self.r
    }

    /// The next byte of the segment: past its end 0, known when the data holds the whole
    /// segment, else counted as missing.
    #[inline]
    fn next_byte(&mut self) -> u32 {
        let b = match self.data.get(self.r.pos) {
            Some(&b) if self.r.pos < self.end => b as u32,
            _ => {
                if self.data.len() < self.end {
                    self.r.missing = (self.r.missing + 1).min(4);
                }
                0
            }
        };
        self.r.pos += 1;
        self.r.window = (self.r.window << 8) | b;
        b
    }

    /// Decode one bit with `ctx`; `None` when the bit depends on bytes past the end of the
    /// data (then nothing changes and no later call is meaningful).
    #[inline]
    pub fn decode(&mut self, ctx: &mut Context) -> Option<bool> {
        if !self.r.started {
            self.r.started = true;
            self.r.range = u32::MAX;
            self.r.missing = 0;
            self.r.code = 0;
            for _ in 0..4 {
                self.r.code = (self.r.code << 8) | self.next_byte();
            }
        }
        let bound = (self.r.range >> PROB_BITS) * ctx.p0();
        let unknown = (1u64 << (8 * self.r.missing)) - 1;
        let bit = if self.r.code as u64 + unknown < bound as u64 {
            false
        } else if self.r.code >= bound {
            true
        } else {
            return None;
        };
        if self.r.pos - self.r.missing as usize > self.r.used {
            self.r.used = self.need(bit, bound).min(self.end);
        }
        if bit {
            self.r.code -= bound;
            self.r.range -= bound;
        } else {
            self.r.range = bound;
        }
        ctx.update(bit);
        while self.r.range < TOP {
            self.r.range <<= 8;
            self.r.code = (self.r.code << 8) | self.next_byte();
        }
        Some(bit)
    }

    /// True when the current decision would be certain with the last `t` register bytes
    /// unknown.
    #[inline]
    fn certain_without(&self, t: usize, bit: bool, bound: u32) -> bool {
        // The value of the last `t` bytes read (t ≤ 4: they are all in the window).
        let val = self.r.window as u64 & ((1u64 << (8 * t)) - 1);
        let code_t = self.r.code as i64 - val as i64;
        if bit {
            code_t >= bound as i64
        } else {
            code_t + ((1i64 << (8 * t)) - 1) < bound as i64
        }
    }

    /// The shortest data length with which the current (certain) decision is still certain,
    /// if longer than `used`; else `used`.
    fn need(&self, bit: bool, bound: u32) -> usize {
        let known = self.r.missing as usize;
        let t0 = self.r.pos - self.r.used;
        if t0 <= 3 && self.certain_without(t0, bit, bound) {
            return self.r.used;
        }
        for t in (known + 1..t0.min(4)).rev() {
            if self.certain_without(t, bit, bound) {
                return self.r.pos - t;
            }
        }
        self.r.pos - known
    }

    /// End of a segment: the next decision starts the next segment, at this one's listed
    /// end (where reading stopped, past the listed ones).
    pub fn end_segment(&mut self) {
        self.r.started = false;
        if let Some(&end) = self.ends.get(self.r.segment) {
            self.r.pos = end;
        }
        self.r.segment += 1;
        self.end = self.ends.get(self.r.segment).copied().unwrap_or(usize::MAX);
    }

    /// Shortest prefix of the data on which every decision so far is certain.
    pub fn bytes_used(&self) -> usize {
        self.r.used
    }

    /// Position of the next byte to read (the end of the segment after its last decision).
    pub fn position(&self) -> usize {
        self.r.pos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tiny deterministic PRNG (xorshift64*).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
    }

    fn sample(seed: u64, n: usize) -> Vec<Vec<(bool, usize)>> {
        let mut r = Rng(seed);
        (0..5)
            .map(|s| {
                (0..n * s)
                    .map(|_| {
                        let c = (r.next() % 4) as usize;
                        let p = [2, 30, 200, 1000][c];
                        ((r.next() % 1000) < p, c)
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn segments_round_trip_and_match_lengths() {
        for seed in 1..20 {
            let segs = sample(seed, 300 * seed as usize);
            let mut enc = Encoder::new();
            let mut ctx = [Context::INIT; 4];
            let mut ends = vec![];
            for s in &segs {
                for &(b, c) in s {
                    enc.encode(b, &mut ctx[c]);
                }
                enc.flush();
                ends.push(enc.len());
            }
            let data = enc.into_bytes();
            let mut dec = Decoder::new(&data, &ends);
            let mut ctx = [Context::INIT; 4];
            let mut start = 0;
            for (s, &end) in segs.iter().zip(&ends) {
                for &(b, c) in s {
                    assert_eq!(dec.decode(&mut ctx[c]), Some(b));
                }
                // A segment ends with a non-zero byte: its trailing zeros are implied.
                assert!(end == start || data[end - 1] != 0);
                assert!(dec.bytes_used() <= end);
                dec.end_segment();
                assert_eq!(dec.position(), end);
                start = end;
            }
            assert!(dec.bytes_used() <= data.len());
        }
    }

    /// Codes `segs` (bits with their context of four), one terminated segment each: the
    /// payload and the segment ends.
    fn encode_segments(segs: &[Vec<(bool, usize)>]) -> (Vec<u8>, Vec<usize>) {
        let mut enc = Encoder::new();
        let mut ctx = [Context::INIT; 4];
        let mut ends = vec![];
        for s in segs {
            for &(b, c) in s {
                enc.encode(b, &mut ctx[c]);
            }
            enc.flush();
            ends.push(enc.len());
        }
        (enc.into_bytes(), ends)
    }

    #[test]
    fn every_prefix_gives_correct_certain_bits_and_exact_need() {
        let segs = sample(7, 200);
        let (data, ends) = encode_segments(&segs);
        let all: Vec<&Vec<(bool, usize)>> = segs.iter().collect();
        let run = |prefix: &[u8], ends: &[usize]| -> (usize, usize) {
            let mut dec = Decoder::new(prefix, ends);
            let mut ctx = [Context::INIT; 4];
            let mut count = 0;
            for s in &all {
                for &(b, c) in s.iter() {
                    match dec.decode(&mut ctx[c]) {
                        Some(got) => assert_eq!(got, b, "wrong certain bit"),
                        None => return (count, dec.bytes_used()),
                    }
                    count += 1;
                }
                dec.end_segment();
            }
            (count, dec.bytes_used())
        };
        let mut last = 0;
        for len in 0..=data.len() {
            let (count, used) = run(&data[..len], &ends);
            assert!(count >= last, "a longer prefix decoded fewer bits");
            assert!(used <= len);
            // The reported need is exact: that many bytes decode the same number of bits.
            assert_eq!(run(&data[..used], &ends).0, count);
            if used > 0 {
                assert!(run(&data[..used - 1], &ends).0 < count);
            }
            // Listing only the segments the prefix holds (an encoder cut at a byte budget):
            // the bits still certain are right (`run` checks) and include those segments'.
            let whole = ends.iter().take_while(|&&e| e <= len).count();
            let (listed, _) = run(&data[..len], &ends[..whole]);
            assert!(listed >= segs[..whole].iter().map(|s| s.len()).sum::<usize>());
            last = count;
        }
        assert_eq!(last, segs.iter().map(|s| s.len()).sum::<usize>());
    }

    #[test]
    fn resumed_registers_continue_as_a_decoder_of_the_longer_prefix() {
        let segs = sample(11, 150);
        let (data, ends) = encode_segments(&segs);
        // The decisions, `None` at each segment end.
        let all: Vec<Option<(bool, usize)>> = segs
            .iter()
            .flat_map(|s| s.iter().map(|&d| Some(d)).chain([None]))
            .collect();
        // Events from `from` over `prefix`, resuming `regs`; the count and registers.
        let run = |prefix: &[u8],
                   ends: &[usize],
                   regs: Registers,
                   ctx: &mut [Context; 4],
                   from: usize| {
            let mut dec = Decoder::resume(prefix, ends, regs);
            let mut k = from;
            while k < all.len() {
                match all[k] {
                    Some((b, c)) => match dec.decode(&mut ctx[c]) {
                        Some(got) => assert_eq!(got, b),
                        None => break,
                    },
                    None => dec.end_segment(),
                }
                k += 1;
            }
            (k, dec.registers())
        };
        let mut r = Rng(5);
        // The whole payload, and payloads cut at a budget, listing the segments they hold.
        for cut in [data.len(), data.len() / 2, data.len() / 5] {
            let data = &data[..cut];
            let listed: Vec<usize> = ends.iter().copied().filter(|&e| e <= cut).collect();
            let (mut regs, mut ctx, mut done, mut have) =
                (Registers::START, [Context::INIT; 4], 0, 0);
            while have < data.len() {
                have = (have + 1 + (r.next() % 5) as usize).min(data.len());
                let (k, next) = run(&data[..have], &listed, regs, &mut ctx, done);
                let mut fresh = [Context::INIT; 4];
                let (k1, once) = run(&data[..have], &listed, Registers::START, &mut fresh, 0);
                assert_eq!((k, next), (k1, once), "at {have} bytes");
                assert_eq!(ctx, fresh);
                (regs, done) = (next, k);
            }
        }
    }

    #[test]
    fn skewed_bits_cost_little() {
        let mut enc = Encoder::new();
        let mut ctx = Context::INIT;
        for _ in 0..100_000 {
            enc.encode(false, &mut ctx);
        }
        enc.flush();
        assert!(enc.len() < 100, "{} bytes", enc.len());
        assert!(ctx.p0() < PROB_ONE);
    }
}
