//! The resumable decoder (spec/SDV.md §13.11): the passes of §13.4 decoded over a payload
//! prefix that grows between calls, each decision decoded once.

use super::contexts::{midpoint, State};
use super::passes::{Flow, Reading, Report, Spiht};
use super::range::{Decoder, Registers};
use super::tree::Tree;
use super::{band_weights, pass_count, raw, Decoded, Entropy};
use crate::progress::{Progress, Stage};
use crate::volume::filled;
use crate::wavelet::Layout;
use crate::{Error, Result};
use rayon::prelude::*;

/// A decoder of the coefficients that keeps its state between calls, so that a payload
/// arriving in pieces decodes each decision once.
///
/// [`Resumable::advance`] decodes over the payload present, and stops exactly where a
/// one-shot [`decode`](super::decode) of those bytes stops: at the first undetermined
/// decision (spec/SDV.md §13.11). The next `advance`, given the same bytes with more
/// appended, resumes there; [`Resumable::decoded`] is at any time what `decode` of the
/// bytes seen last returns, in every field. `decode` itself is one `advance`.
///
/// How it resumes, without rollback or a copy of the state:
///
/// - The passes keep an explicit cursor (plane, pass, list position, the entry's partial
///   decisions: a significance decided but its sign not, a type-A set decided and the child
///   reached). An undetermined decision changes nothing, and its context is recomputed from
///   the unchanged state when it is asked again, so re-entering retries the same decision.
/// - The range decoder's registers are a plain value ([`Registers`]); resuming over the longer
///   payload replaces the bytes read as padding by their value ([`Decoder::resume`]).
/// - The refinement pass builds the next plane's distance prediction (§13.6a) once, when it
///   starts, from the values before it refines them, and keeps it across calls.
/// - With [`Entropy::RawDeflate`] the inflater restarts from the first byte at each call
///   (inflating is a small part of the work); the decisions resume from their bit position.
///
/// A payload shorter than at the last call, or other `ends`, restarts from the first
/// decision (so a caller that changes its bytes still gets the one-shot result, at the one-shot
/// cost). For a corrupted payload, whose decisions may change with more bytes (§13.11), the
/// result is meaningless (as a one-shot decode of it is), but never an error or a panic.
pub struct Resumable {
    tree: Tree,
    spiht: Spiht,
    top: u8,
    weights: Vec<u8>,
    scale: u32,
    entropy: Entropy,
    /// Decode at most this many passes.
    limit: usize,
    /// The range decoder's registers (arithmetic) between calls.
    regs: Registers,
    /// The next decision bit (raw bits).
    bit: usize,
    /// The payload length and `ends` of the last call, and its result's `bytes_used`.
    have: usize,
    ends: Vec<usize>,
    used: usize,
    /// [`Resumable::advance`] ran.
    called: bool,
}

impl Resumable {
    /// A decoder before the first decision of a payload of `top_plane`, band `weights` (empty:
    /// all 0) and `scale` ([`scale`](super::scale), 0: no distance prediction; it is ignored
    /// with [`Entropy::RawDeflate`]).
    ///
    /// Errors: `top_plane > 31`, bad weights, a layout that is too large.
    pub fn new(
        layout: &Layout,
        top_plane: u8,
        weights: &[u8],
        scale: u32,
        entropy: Entropy,
    ) -> Result<Resumable> {
        if top_plane > 31 {
            return Err(Error::invalid(format!(
                "coder: top bit plane {top_plane} exceeds 31"
            )));
        }
        let weights = band_weights(weights, layout)?;
        let tree = Tree::new(layout)?;
        let scale = if entropy == Entropy::RawDeflate {
            0
        } else {
            scale
        };
        let st = State::new(&tree, filled(tree.len(), 0), &weights, scale);
        let spiht = Spiht::new(&tree, st, top_plane);
        Ok(Resumable {
            tree,
            spiht,
            top: top_plane,
            weights,
            scale,
            entropy,
            limit: usize::MAX,
            regs: Registers::START,
            bit: 0,
            have: 0,
            ends: Vec::new(),
            used: 0,
            called: false,
        })
    }

    /// Decode at most `max_passes` passes (`None`: all), as [`decode`](super::decode)'s
    /// argument. A change after decoding began restarts from the first decision (the
    /// passes decoded so far may have left out the prediction of the next plane).
    pub fn set_max_passes(&mut self, max_passes: Option<usize>) {
        let limit = max_passes.unwrap_or(usize::MAX);
        if limit != self.limit {
            self.limit = limit;
            if self.called {
                self.restart();
            }
        }
    }

    /// Back to the first decision.
    fn restart(&mut self) {
        let st = State::new(
            &self.tree,
            filled(self.tree.len(), 0),
            &self.weights,
            self.scale,
        );
        self.spiht = Spiht::new(&self.tree, st, self.top);
        self.regs = Registers::START;
        self.bit = 0;
        self.used = 0;
        self.have = 0;
        self.called = false;
    }

    /// Decode over `payload` (the bytes of the last call with more appended) whose passes end
    /// at `ends` (the PASS index, spec/SDV.md §7), from where the last call stopped to the
    /// first decision these bytes do not determine, reporting to `progress`
    /// ([`Stage::Decoding`], each pass's share its bytes), which can cancel
    /// ([`Error::Cancelled`]; the decoder stays usable: the next call continues).
    pub fn advance(
        &mut self,
        payload: &[u8],
        ends: &[usize],
        progress: Progress<'_>,
    ) -> Result<()> {
        if ends != self.ends.as_slice() || payload.len() < self.have {
            if self.called {
                self.restart();
            }
            self.ends = ends.to_vec();
        }
        self.called = true;
        self.have = payload.len();
        progress.check()?;
        let limit = pass_count(self.top).min(self.limit);
        // Each pass's work: its bytes present (a pass past the listed ones or the data, little).
        let present = |k: usize| ends.get(k).map_or(payload.len(), |&e| e.min(payload.len()));
        let work: Vec<f64> = (0..limit)
            .map(|k| {
                let lo = if k == 0 { 0 } else { present(k - 1) };
                present(k).saturating_sub(lo) as f64 + 16.0
            })
            .collect();
        let rep = Report::new(progress, Stage::Decoding, &work);
        let t = &self.tree;
        let run = match self.entropy {
            Entropy::Arithmetic => {
                let mut src = Decoder::resume(payload, ends, self.regs);
                let run = self.spiht.run(t, &mut Reading(&mut src), limit, &rep);
                self.regs = src.registers();
                self.used = src.bytes_used();
                run
            }
            Entropy::RawDeflate => {
                // No plane codes more than 6 decisions per coefficient (LIP: significance and
                // sign; LIS: set bit, child significance and sign; refinement): inflate no more.
                let per_plane = t.len().saturating_mul(6).saturating_add(64) / 8 + 4;
                let cap = per_plane.saturating_mul(self.top as usize + 1);
                let mut src = raw::Source::new(payload, cap);
                src.seek(self.bit);
                let run = self.spiht.run(t, &mut Reading(&mut src), limit, &rep);
                self.bit = src.bit();
                self.used = super::passes::Source::bytes_used(&src);
                run
            }
        };
        let _: Flow = run?;
        progress.check()
    }

    /// What [`decode`](super::decode) of the bytes of the last [`Resumable::advance`]
    /// returns; the state is kept (the coefficients are reconstructed into a new vector).
    pub fn decoded(&self) -> Decoded {
        self.decoded_in(Vec::new())
    }

    /// [`Resumable::decoded`], reconstructing into `buf`'s memory when it holds enough (a
    /// vector a caller no longer needs, such as the last decode's volume: memory written
    /// before costs no page faults, a fresh vector of this size does). The contents of `buf`
    /// do not matter.
    pub fn decoded_in(&self, mut buf: Vec<i32>) -> Decoded {
        let st = &self.spiht.st;
        let n = st.mag.len();
        if buf.capacity() >= n {
            // Only what `buf` lacks is written here; `reconstruct` writes every entry.
            buf.resize(n, 0);
            buf.truncate(n);
        } else {
            buf = filled(n, 0);
        }
        reconstruct(&self.tree, st, &st.mag, &mut buf);
        self.result(buf)
    }

    /// [`Resumable::decoded`], reconstructing in the state's own buffer.
    pub(super) fn into_decoded(mut self) -> Decoded {
        let mut mag = std::mem::take(&mut self.spiht.st.mag);
        reconstruct_in_place(&self.tree, &self.spiht.st, &mut mag);
        self.result(mag)
    }

    fn result(&self, coeffs: Vec<i32>) -> Decoded {
        Decoded {
            coeffs,
            bytes_used: self.used,
            passes_complete: self.spiht.passes_complete(),
            complete: self.spiht.complete(),
        }
    }

    /// Bytes held: the state (about 7.5 bytes per coefficient with the distance prediction),
    /// the lists (4 bytes per entry) and the tree's tables; not the caller's payload. The
    /// horse at 256 (6.7 M coefficients) holds 59 MB once decoded in full.
    pub fn memory(&self) -> usize {
        self.spiht.memory() + self.tree.memory() + 8 * self.ends.capacity()
    }
}

/// Coefficients per task of the reconstruction.
const RUN: usize = 1 << 16;

/// The reconstruction of spec/SDV.md §13.8 of `st` (magnitudes `mag`) into `out`, every
/// entry written, row by row (a row's band is the least of its x table's and its row's,
/// [`Tree::band_at`]): only the significant coefficients are non-zero, runs of 32 with none
/// are filled with 0 at once.
fn reconstruct(t: &Tree, st: &State, mag: &[i32], out: &mut [i32]) {
    let (known, w) = (&st.known, &st.w);
    let [nx, ny, _] = t.dims;
    let f = &t.first_high;
    // Whole rows per task, about RUN coefficients each.
    let rows = (RUN / nx.max(1)).max(1);
    out.par_chunks_mut(rows * nx)
        .zip(mag.par_chunks(rows * nx).zip(known.par_chunks(rows * nx)))
        .enumerate()
        .for_each(|(r, (out, (mag, known)))| {
            for (q, (out, (mag, known))) in out
                .chunks_mut(nx)
                .zip(mag.chunks(nx).zip(known.chunks(nx)))
                .enumerate()
            {
                let row = r * rows + q;
                let (y, z) = (row % ny, row / ny);
                let yz = f[1][y].min(f[2][z]);
                for (c, (out, (mag, known))) in out
                    .chunks_mut(32)
                    .zip(mag.chunks(32).zip(known.chunks(32)))
                    .enumerate()
                {
                    if known.iter().fold(0, |a, &k| a | k) == 0 {
                        out.fill(0);
                        continue;
                    }
                    for (o, (&k, (&m, v))) in known.iter().zip(mag.iter().zip(out)).enumerate() {
                        *v = if k != 0 {
                            let band = f[0][c * 32 + o].min(yz) as usize;
                            midpoint(m as u32, k, w[band])
                        } else {
                            0
                        };
                    }
                }
            }
        });
}

/// [`reconstruct`] in the magnitudes' own buffer (zero wherever not significant).
fn reconstruct_in_place(t: &Tree, st: &State, mag: &mut [i32]) {
    let (known, w) = (&st.known, &st.w);
    mag.par_chunks_mut(RUN)
        .zip(known.par_chunks(RUN))
        .enumerate()
        .for_each(|(r, (mag, known))| {
            // Most coefficients are not significant: skip runs of 32 at a time.
            for (q, (mag, known)) in mag.chunks_mut(32).zip(known.chunks(32)).enumerate() {
                if known.iter().fold(0, |a, &k| a | k) == 0 {
                    continue;
                }
                for (o, (m, &k)) in mag.iter_mut().zip(known).enumerate() {
                    if k != 0 {
                        *m = midpoint(*m as u32, k, w[t.band(r * RUN + q * 32 + o)]);
                    }
                }
            }
        });
}
