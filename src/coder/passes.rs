//! The passes (spec/SDV.md §13.4, paper VI): set partitioning in hierarchical trees after
//! Said and Pearlman's SPIHT over the coefficient tree of §12 ([`Tree`]), written once for
//! both sides over [`Decide`].
//!
//! Lists hold flat coefficient indices: LIP (insignificant pixels), LIS (sets: type A =
//! all descendants, type B = all grand-descendants; type B flagged by [`TYPE_B`]), LSP
//! (significant pixels). Initially LIP = the low-pass block then the three coarsest subbands
//! (coarsest first, each x-fastest), LIS = the coefficients of those subbands that have
//! children, type A. Per plane `n` from the top:
//!
//! 1. Sorting pass: each LIP entry: significance bit (`|c| ≥ 2^n`), if 1 its sign (1 =
//!    negative), move to LSP. Then each LIS entry in order (entries appended in the pass are
//!    visited in the same pass): type A: bit "some descendant significant"; if 1, for each
//!    child (x-fastest) its significance bit and, if 1, sign (child to LSP, else to LIP); then
//!    the set goes to the end of LIS as type B if it has grandchildren, else leaves. Type B:
//!    bit "some grand-descendant significant"; if 1 each child goes to the end of LIS as type
//!    A and the set leaves.
//! 2. Refinement pass: bit `n` of each LSP entry that was significant before this plane.
//!
//! Weights: coefficient `c` of band `b` is coded as `|c| << w_b`; bits known to be zero
//! (planes `n < w_b` of an LIP entry, a child, or in refinement) are not coded.
//!
//! Every decision has a context chosen from the state both sides share ([`State`], §13.6,
//! in `contexts.rs`; the distance prediction of §13.6a in `prediction.rs`). The passes keep
//! a cursor ([`Spiht`]), so that the decoder can stop at an undetermined decision and resume
//! there ([`Resumable`](super::Resumable)).

use super::contexts::{bits, State};
use super::range::{Context, Decoder, Encoder};
use super::tree::Tree;
use super::{pass_at, pass_count, Encoded, Pass, PassKind};
use crate::progress::{Progress, Stage};
use crate::volume::filled;
use crate::{Error, Result};
use rayon::prelude::*;

/// The flag of a type-B set in an LIS entry (the root's index in the low 31 bits).
pub(super) const TYPE_B: u32 = 1 << 31;

/// Decisions go to a sink: the range coder or the raw-bit deflater (`Send`: a refinement
/// pass runs beside the prediction, [`State::predict_beside`]).
pub(crate) trait Sink: Send {
    fn put(&mut self, bit: bool, ctx: &mut Context);
    /// Terminate the current pass.
    fn end_pass(&mut self);
    /// Bytes written so far (after `end_pass`, the pass end).
    fn written(&self) -> usize;
    /// The payload; `complete` when every pass was coded.
    fn finish(self, complete: bool) -> Vec<u8>;
    /// Told where the context table is (for the test statistics).
    fn table(&mut self, _ctx: &[Context]) {}
    /// Told whether the next decision is about a coefficient (or set) that is zero (for the
    /// test statistics).
    #[inline]
    fn about(&mut self, _zero: bool) {}
}

/// Decisions come from a source; `None` when the data does not determine the bit.
pub(crate) trait Source: Send {
    fn get(&mut self, ctx: &mut Context) -> Option<bool>;
    fn end_pass(&mut self);
    fn bytes_used(&self) -> usize;
}

impl Sink for Encoder {
    #[inline]
    fn put(&mut self, bit: bool, ctx: &mut Context) {
        self.encode(bit, ctx)
    }
    fn end_pass(&mut self) {
        self.flush()
    }
    fn written(&self) -> usize {
        self.len()
    }
    fn finish(self, _complete: bool) -> Vec<u8> {
        self.into_bytes()
    }
}

impl Source for Decoder<'_> {
    #[inline]
    fn get(&mut self, ctx: &mut Context) -> Option<bool> {
        self.decode(ctx)
    }
    fn end_pass(&mut self) {
        self.end_segment()
    }
    fn bytes_used(&self) -> usize {
        Decoder::bytes_used(self)
    }
}
/// Bit lengths of the largest descendant and grand-descendant of every coefficient, parent
/// subbands from the finest up, the parents of one subband in parallel.
fn descendant_bits(t: &Tree, mag: &[i32], progress: Progress<'_>) -> Result<(Vec<u8>, Vec<u8>)> {
    let n = t.len();
    let mut desc = vec![0u8; n];
    let mut gdesc = vec![0u8; n];
    let mut members = Vec::new();
    for j in 3..t.nb {
        members.clear();
        t.indices(t.bands[j], &mut members);
        let found: Vec<(u8, u8)> = members
            .par_iter()
            .map(|&p| {
                let mut kids = [0u32; 27];
                let k = t.children(p as usize, &mut kids);
                kids[..k].iter().fold((0, 0), |(d, g), &c| {
                    let c = c as usize;
                    (d.max(bits(mag[c] as u32).max(desc[c])), g.max(desc[c]))
                })
            })
            .collect();
        for (&p, (d, g)) in members.iter().zip(found) {
            desc[p as usize] = d;
            gdesc[p as usize] = g;
        }
        // The finest parents are most of the work: about 1/8 as many per level up.
        progress.report(Stage::Coding, 1.0 - 0.125f64.powf((j - 2) as f64 / 3.0))?;
    }
    Ok((desc, gdesc))
}

/// List entries visited between two reports within a pass.
const STEP: usize = 1 << 14;

/// Where a coder reports: each pass's share of its progress, from an estimate of the pass's
/// work, and within a pass the share of its list entries visited.
pub(super) struct Report<'a> {
    progress: Progress<'a>,
    stage: Stage,
    /// Fraction of the whole done when pass `k` ends, at `k`.
    ends: Vec<f64>,
}

impl<'a> Report<'a> {
    /// Passes of work `work[k]` each (not all 0).
    pub(super) fn new(progress: Progress<'a>, stage: Stage, work: &[f64]) -> Report<'a> {
        let total: f64 = work.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let mut sum = 0.0;
        let ends = work
            .iter()
            .map(|w| {
                sum += w;
                sum / total
            })
            .collect();
        Report {
            progress,
            stage,
            ends,
        }
    }

    /// Reports that `done` of `len` entries of pass `k` are visited.
    pub(super) fn at(&self, k: usize, done: usize, len: usize) -> Result<()> {
        let hi = self.ends.get(k).copied().unwrap_or(1.0);
        let lo = if k == 0 {
            0.0
        } else {
            self.ends.get(k - 1).copied().unwrap_or(1.0)
        };
        let within = (done as f64 / len.max(1) as f64).min(1.0);
        self.progress.report(self.stage, lo + (hi - lo) * within)
    }
}

/// The encoder's estimate of each pass's work, from the top plane down: a sorting pass visits
/// about the entries around the coefficients significant by its end, a refinement pass those
/// significant before its plane (`bits[b]`: how many weighted magnitudes have `b` bits).
fn encoder_work(bits: &[u64; 33], top: u8, n: usize) -> Vec<f64> {
    let floor = n as f64 / 4096.0 + 1.0;
    let mut work = Vec::new();
    for plane in (0..=top as usize).rev() {
        // Significant after plane `p`: more than `p` bits.
        let after = |p: usize| bits[p + 1..].iter().sum::<u64>() as f64;
        work.push(3.0 * after(plane) + floor);
        work.push(
            if plane < top as usize {
                after(plane + 1)
            } else {
                0.0
            } + floor,
        );
    }
    work
}

/// The encoder (paper VI): every plane from the top, or up to the pass that reaches
/// `max_bytes`; the payload is then cut to `max_bytes`.
pub(crate) fn encode<S: Sink>(
    t: &Tree,
    coeffs: &[i32],
    weights: &[u8],
    scale: u32,
    mut sink: S,
    max_bytes: usize,
    progress: Progress<'_>,
) -> Result<Encoded> {
    let n = t.len();
    // The weighted magnitudes (a fifth of the coder's time), then the descendants' bits (a
    // tenth), then the passes.
    let wide = |i: usize| (coeffs[i].unsigned_abs() as u64) << weights[t.band(i)];
    const RUN: usize = 1 << 16;
    let runs = progress
        .part(0.0, 0.2)
        .counter(Stage::Coding, n.div_ceil(RUN) as u64);
    let mut mag = filled(n, 0i32);
    // Per run: the first index whose weighted magnitude does not fit, and the histogram of
    // the bit lengths of the others.
    let found: Vec<(Option<usize>, [u64; 33])> = mag
        .par_chunks_mut(RUN)
        .enumerate()
        .map(|(r, out)| {
            progress.check()?;
            let mut h = [0u64; 33];
            let mut first = None;
            for (o, m) in out.iter_mut().enumerate() {
                let w = wide(r * RUN + o);
                if w > u32::MAX as u64 {
                    first = first.or(Some(r * RUN + o));
                }
                *m = w as u32 as i32;
                h[bits(w as u32) as usize] += 1;
            }
            runs.add(1)?;
            Ok((first, h))
        })
        .collect::<Result<_>>()?;
    if let Some(i) = found.iter().find_map(|f| f.0) {
        return Err(Error::TooLarge(format!(
            "coder: coefficient {} at index {i} shifted by weight {} exceeds 32 bits",
            coeffs[i],
            weights[t.band(i)]
        )));
    }
    let mut histogram = [0u64; 33];
    for (_, h) in &found {
        histogram.iter_mut().zip(h).for_each(|(x, y)| *x += y);
    }
    let top_bits = (0..33).rev().find(|&b| histogram[b] > 0).unwrap_or(0) as u8;
    let (desc, gdesc) = descendant_bits(t, &mag, progress.part(0.2, 0.3))?;
    let top = top_bits.saturating_sub(1);
    let work = encoder_work(&histogram, top, n);
    let rep = Report::new(progress.part(0.3, 1.0), Stage::Coding, &work);
    let st = State::new(t, mag, weights, scale);
    sink.table(&st.ctx);
    let mut side = Writing {
        sink,
        coeffs,
        desc,
        gdesc,
        passes: Vec::new(),
        max_bytes,
    };
    let mut spiht = Spiht::new(t, st, top);
    spiht.run(t, &mut side, usize::MAX, &rep)?;
    let Writing {
        sink, mut passes, ..
    } = side;
    let complete = passes.len() == pass_count(top);
    let mut payload = sink.finish(complete);
    payload.truncate(max_bytes);
    passes.retain(|p| p.end <= payload.len());
    Ok(Encoded {
        payload,
        top_plane: top,
        passes,
    })
}

/// What a decision of spec/SDV.md §13.5 is about: its coefficient or set root.
#[derive(Clone, Copy, Debug)]
pub(super) enum Question {
    /// `S`: bit `n` of the magnitude of a LIP entry or of a child of a type-A set.
    Significance(usize),
    /// The sign of a coefficient just found significant (1 = negative).
    Sign(usize),
    /// `T` of the set rooted at the coefficient, type B when the flag is set.
    Set(usize, bool),
    /// `R`: bit `n` of the magnitude of a coefficient significant before plane `n`.
    Refinement(usize),
}

/// One side of the coder: what "decode X" (spec/SDV.md §13.4) does. The passes
/// ([`Spiht::run`]) are written once over this; the encoder ([`Writing`]) knows every answer
/// and codes it, the decoder ([`Reading`]) reads it. After a significance or refinement
/// decision 1 both sides set bit `n` of the magnitude (a no-op for the encoder's exact ones).
pub(super) trait Decide: Send {
    /// The answer to `q` at `plane`, coded with `ctx` (which adapts); `None` when the data does
    /// not determine it (then nothing changed, and asking again with more data continues).
    /// `mag` holds the magnitudes (the encoder's exact ones, the decoder's known bits).
    fn decide(&mut self, q: Question, plane: u8, mag: &[i32], ctx: &mut Context) -> Option<bool>;
    /// The pass of `plane` and `kind` is complete; false to stop after it.
    fn end_pass(&mut self, plane: u8, kind: PassKind) -> bool;
}

/// The encoder's side: the answers from the exact magnitudes, the signs and the bit lengths of
/// the descendants ([`descendant_bits`]), into a [`Sink`].
struct Writing<'a, S: Sink> {
    sink: S,
    coeffs: &'a [i32],
    desc: Vec<u8>,
    gdesc: Vec<u8>,
    passes: Vec<Pass>,
    /// Stop after the pass that ends past this many bytes.
    max_bytes: usize,
}

impl<S: Sink> Decide for Writing<'_, S> {
    // Always: each call site asks one kind of question, so the match folds away.
    #[inline(always)]
    fn decide(&mut self, q: Question, plane: u8, mag: &[i32], ctx: &mut Context) -> Option<bool> {
        let bit = match q {
            Question::Significance(i) => {
                let m = mag[i] as u32;
                self.sink.about(m == 0);
                (m >> plane) & 1 != 0
            }
            Question::Sign(i) => self.coeffs[i] < 0,
            Question::Set(i, type_b) => {
                let d = if type_b { self.gdesc[i] } else { self.desc[i] };
                self.sink.about(d == 0);
                d > plane
            }
            Question::Refinement(i) => (mag[i] as u32 >> plane) & 1 != 0,
        };
        self.sink.put(bit, ctx);
        Some(bit)
    }

    fn end_pass(&mut self, plane: u8, kind: PassKind) -> bool {
        self.sink.end_pass();
        let end = self.sink.written();
        self.passes.push(Pass { plane, kind, end });
        end <= self.max_bytes
    }
}

/// The decoder's side: every answer read from a [`Source`].
pub(super) struct Reading<'s, S: Source>(pub(super) &'s mut S);

impl<S: Source> Decide for Reading<'_, S> {
    #[inline(always)]
    fn decide(
        &mut self,
        _q: Question,
        _plane: u8,
        _mag: &[i32],
        ctx: &mut Context,
    ) -> Option<bool> {
        self.0.get(ctx)
    }

    fn end_pass(&mut self, _plane: u8, _kind: PassKind) -> bool {
        self.0.end_pass();
        true
    }
}

/// The lists of SPIHT (spec/SDV.md §13.3), flat: LIS entries carry [`TYPE_B`].
pub(super) struct Lists {
    pub(super) lip: Vec<u32>,
    pub(super) lis: Vec<u32>,
    /// LIS′ of the sorting pass.
    pub(super) next_lis: Vec<u32>,
    pub(super) lsp: Vec<u32>,
}

impl Lists {
    fn new(t: &Tree) -> Lists {
        let (lip, lis) = t.roots();
        Lists {
            lip,
            lis,
            next_lis: Vec::new(),
            lsp: Vec::new(),
        }
    }

    /// Bytes held.
    fn memory(&self) -> usize {
        4 * (self.lip.capacity()
            + self.lis.capacity()
            + self.next_lis.capacity()
            + self.lsp.capacity())
    }
}

/// The phase of the current pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Phase {
    /// Not begun.
    #[default]
    Start,
    /// Sorting pass, step 1 (LIP).
    Lip,
    /// Sorting pass, step 2 (LIS).
    Lis,
    /// Refinement pass.
    Refine,
}

/// How far the entry at the cursor is decided.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Step {
    /// Nothing yet.
    #[default]
    Entry,
    /// A LIP entry whose `S = 1` is decided, its sign not.
    Sign,
    /// A type-A set whose `T = 1` is decided (and applied), at child `ki` in box order with
    /// `sigs` children found significant; `sign`: the child's `S = 1` is decided, its sign
    /// not.
    Kids { ki: usize, sigs: usize, sign: bool },
}

/// Where the passes stand between two decisions: what [`Spiht::run`] stores when a decision
/// is undetermined and resumes from. The state changes of every determined decision are
/// applied, so asking the undetermined one again (its context recomputed from the unchanged
/// state) continues exactly where a decoder of a longer prefix would be.
#[derive(Clone, Copy, Debug, Default)]
struct Cursor {
    /// Passes complete (the index of the current one).
    pass: usize,
    phase: Phase,
    /// The list position of the current entry (LIP, LIS or LSP).
    r: usize,
    /// LIP entries kept so far (the LIP is compacted in place).
    keep: usize,
    /// `old` of spec/SDV.md §13.4: the LSP length at the start of the plane's sorting pass.
    old: usize,
    /// The LIP length at the start of the sorting pass (for progress).
    lip0: usize,
    step: Step,
    /// The refinement pass has built the next plane's prediction.
    predicted: bool,
}

/// The coder's whole state over the passes: [`State`], the lists and the [`Cursor`].
pub(super) struct Spiht {
    pub(super) st: State,
    pub(super) l: Lists,
    cur: Cursor,
    top: u8,
}

/// The outcome of [`Spiht::run`] and of one pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Flow {
    /// Done (every pass up to the limit, or the side asked to stop after a pass).
    Done,
    /// A decision was undetermined: the cursor waits on it.
    Waiting,
}

impl Spiht {
    /// The state before the first pass, magnitudes `st.mag` (the decoder's all 0).
    pub(super) fn new(t: &Tree, st: State, top: u8) -> Spiht {
        Spiht {
            st,
            l: Lists::new(t),
            cur: Cursor::default(),
            top,
        }
    }

    /// Passes complete.
    pub(super) fn passes_complete(&self) -> usize {
        self.cur.pass
    }

    /// True when every pass is complete.
    pub(super) fn complete(&self) -> bool {
        self.cur.pass == pass_count(self.top)
    }

    /// Bytes held by the lists (the state's are [`State::memory`]).
    pub(super) fn memory(&self) -> usize {
        self.l.memory() + self.st.memory()
    }

    /// The passes of spec/SDV.md §13.4 from the cursor on, up to pass `limit`, each once for
    /// both sides: until `d` asks to stop after a pass, a decision is undetermined
    /// ([`Flow::Waiting`], the cursor stays on it) or the limit or plane 0 is reached.
    /// Reports to `rep`; fails only with its [`Error::Cancelled`] (the cursor is kept).
    #[inline]
    pub(super) fn run<D: Decide>(
        &mut self,
        t: &Tree,
        d: &mut D,
        limit: usize,
        rep: &Report<'_>,
    ) -> Result<Flow> {
        while self.cur.pass < limit {
            let Some((plane, kind)) = pass_at(self.top, self.cur.pass) else {
                break;
            };
            let flow = match kind {
                PassKind::Sorting => self.sorting(t, d, plane, rep)?,
                // The next plane's prediction is needed if its sorting pass will run.
                PassKind::Refinement => {
                    let next = plane > 0 && self.cur.pass + 1 < limit;
                    self.refinement(t, d, plane, next, rep)?
                }
            };
            if flow == Flow::Waiting {
                return Ok(flow);
            }
            let go = d.end_pass(plane, kind);
            self.cur = Cursor {
                pass: self.cur.pass + 1,
                old: self.cur.old,
                ..Cursor::default()
            };
            if !go {
                break;
            }
        }
        Ok(Flow::Done)
    }

    /// The sorting pass of `plane` (spec/SDV.md §13.4), from the cursor.
    #[inline]
    fn sorting<D: Decide>(
        &mut self,
        t: &Tree,
        d: &mut D,
        plane: u8,
        rep: &Report<'_>,
    ) -> Result<Flow> {
        let Spiht { st, l, cur, .. } = self;
        let k = cur.pass;
        let bit = (1u32 << plane) as i32;
        if cur.phase == Phase::Start {
            cur.old = l.lsp.len();
            cur.lip0 = l.lip.len();
            rep.at(k, 0, l.lip.len() + l.lis.len())?;
            cur.phase = Phase::Lip;
            (cur.r, cur.keep, cur.step) = (0, 0, Step::Entry);
        }
        let lip0 = cur.lip0;
        if cur.phase == Phase::Lip {
            // Step 1: the LIP entries present at the start (none are appended before step 2).
            let len = lip0 + l.lis.len();
            let (mut r, mut keep) = (cur.r, cur.keep);
            let mut sign = cur.step == Step::Sign;
            while r < l.lip.len() {
                if r % STEP == STEP - 1 {
                    if let Err(e) = rep.at(k, r, len) {
                        (cur.r, cur.keep, cur.step) =
                            (r, keep, if sign { Step::Sign } else { Step::Entry });
                        return Err(e);
                    }
                }
                let i = l.lip[r] as usize;
                if plane >= st.weight(t, i) {
                    if !sign {
                        let c = st.lip_ctx(t, i, plane);
                        match d.decide(Question::Significance(i), plane, &st.mag, &mut st.ctx[c]) {
                            None => {
                                (cur.r, cur.keep, cur.step) = (r, keep, Step::Entry);
                                return Ok(Flow::Waiting);
                            }
                            Some(false) => {
                                l.lip[keep] = i as u32;
                                keep += 1;
                                r += 1;
                                continue;
                            }
                            Some(true) => {}
                        }
                    }
                    let c = st.sign_ctx(t, i);
                    let Some(neg) = d.decide(Question::Sign(i), plane, &st.mag, &mut st.ctx[c])
                    else {
                        (cur.r, cur.keep, cur.step) = (r, keep, Step::Sign);
                        return Ok(Flow::Waiting);
                    };
                    sign = false;
                    st.mag[i] |= bit;
                    st.mark(t, i, neg, plane);
                    l.lsp.push(i as u32);
                    r += 1;
                    continue;
                }
                l.lip[keep] = i as u32;
                keep += 1;
                r += 1;
            }
            l.lip.truncate(keep);
            cur.phase = Phase::Lis;
            (cur.r, cur.step) = (0, Step::Entry);
        }
        // Step 2: the LIS, entries appended during the pass included.
        let mut r = cur.r;
        let mut step = cur.step;
        let mut kids = [0u32; 27];
        while r < l.lis.len() {
            if step == Step::Entry && r % STEP == STEP - 1 {
                if let Err(e) = rep.at(k, lip0 + r, lip0 + l.lis.len()) {
                    (cur.r, cur.step) = (r, step);
                    return Err(e);
                }
            }
            let e = l.lis[r];
            let i = (e & !TYPE_B) as usize;
            let (mut ki, mut sigs, mut sign) = match step {
                Step::Kids { ki, sigs, sign } => (ki, sigs, sign),
                _ => {
                    let type_b = e & TYPE_B != 0;
                    let c = st.set_ctx(t, i, type_b, plane);
                    match d.decide(Question::Set(i, type_b), plane, &st.mag, &mut st.ctx[c]) {
                        None => {
                            (cur.r, cur.step) = (r, Step::Entry);
                            return Ok(Flow::Waiting);
                        }
                        Some(false) => {
                            l.next_lis.push(e);
                            r += 1;
                            continue;
                        }
                        Some(true) => {}
                    }
                    if type_b {
                        st.split(t, i, 2);
                        let nk = t.children(i, &mut kids);
                        l.lis.extend_from_slice(&kids[..nk]);
                        r += 1;
                        continue;
                    }
                    st.split(t, i, 1);
                    (0, 0, false)
                }
            };
            step = Step::Entry;
            let nk = t.children(i, &mut kids);
            // The root's age after its set decision (the children's marks leave it).
            let psig = st.age(i, plane);
            while ki < nk {
                let c = kids[ki] as usize;
                if plane >= st.weight(t, c) {
                    if !sign {
                        let g = if sigs == 0 && ki + 1 == nk {
                            3
                        } else {
                            sigs.min(2)
                        };
                        let x = st.offspring_ctx(t, c, psig, g, plane);
                        match d.decide(Question::Significance(c), plane, &st.mag, &mut st.ctx[x]) {
                            None => {
                                let at = Step::Kids {
                                    ki,
                                    sigs,
                                    sign: false,
                                };
                                (cur.r, cur.step) = (r, at);
                                return Ok(Flow::Waiting);
                            }
                            Some(false) => {
                                l.lip.push(c as u32);
                                ki += 1;
                                continue;
                            }
                            Some(true) => {}
                        }
                    }
                    let x = st.sign_ctx(t, c);
                    let Some(neg) = d.decide(Question::Sign(c), plane, &st.mag, &mut st.ctx[x])
                    else {
                        (cur.r, cur.step) = (
                            r,
                            Step::Kids {
                                ki,
                                sigs,
                                sign: true,
                            },
                        );
                        return Ok(Flow::Waiting);
                    };
                    sign = false;
                    st.mag[c] |= bit;
                    st.mark(t, c, neg, plane);
                    l.lsp.push(c as u32);
                    sigs += 1;
                    ki += 1;
                    continue;
                }
                l.lip.push(c as u32);
                ki += 1;
            }
            if t.band(i) >= 6 {
                l.lis.push(i as u32 | TYPE_B);
            }
            r += 1;
        }
        std::mem::swap(&mut l.lis, &mut l.next_lis);
        l.next_lis.clear();
        Ok(Flow::Done)
    }

    /// The refinement pass of `plane` over the first `old` LSP entries (spec/SDV.md §13.4),
    /// from the cursor; the first time beside the next plane's prediction when `next`
    /// ([`State::predict_beside`]: its values are those before the pass refines them, so
    /// building it once when the pass starts is building it at any later call).
    #[inline]
    fn refinement<D: Decide>(
        &mut self,
        t: &Tree,
        d: &mut D,
        plane: u8,
        next: bool,
        rep: &Report<'_>,
    ) -> Result<Flow> {
        let Spiht { st, l, cur, .. } = self;
        let (k, old) = (cur.pass, cur.old);
        if cur.phase == Phase::Start {
            rep.at(k, 0, old)?;
            (cur.phase, cur.r) = (Phase::Refine, 0);
        }
        let from = cur.r;
        let bit = (1u32 << plane) as i32;
        let lsp = &l.lsp[..old];
        let mut refine = |st: &mut State| -> (usize, Result<Flow>) {
            for (r, &i) in lsp.iter().enumerate().skip(from) {
                if r % STEP == STEP - 1 {
                    if let Err(e) = rep.at(k, r, old) {
                        return (r, Err(e));
                    }
                }
                let i = i as usize;
                if plane < st.weight(t, i) {
                    continue;
                }
                let c = st.refine_ctx(t, i, plane);
                match d.decide(Question::Refinement(i), plane, &st.mag, &mut st.ctx[c]) {
                    None => return (r, Ok(Flow::Waiting)),
                    Some(one) => {
                        if one {
                            st.mag[i] |= bit;
                        }
                        st.known[i] = (st.known[i] & 0x80) | (plane + 1);
                    }
                }
            }
            (old, Ok(Flow::Done))
        };
        let (r, flow) = if next && !cur.predicted {
            cur.predicted = true;
            st.predict_beside(t, refine)
        } else {
            refine(st)
        };
        cur.r = r;
        flow
    }
}
