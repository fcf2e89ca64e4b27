//! Set partitioning in hierarchical trees (paper VI, after Said and Pearlman's SPIHT) over the
//! subband hierarchy of [`Layout`].
//!
//! Lists hold flat coefficient indices: LIP (insignificant pixels), LIS (sets: type A =
//! all descendants, type B = all grand-descendants; type B flagged by bit 31), LSP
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
//! Reconstruction: a coefficient not yet significant is 0; one whose weighted magnitude is
//! known down to plane `k` (bits `≥ k`, value `m`) is `±((m >> w) + 2^(k − w − 1))` if
//! `k > w`, else exactly `±(m >> w)` (clamped to `i32`).
//!
//! Contexts (78, all starting at [`Context::INIT`], `p = 1/2`, carried over between passes).
//! "Finest" = subbands 0..3; "parent significant" = parent known significant when coded;
//! `nb` = significant face neighbours in the same band (x, y, z, both sides; at a row end the
//! index neighbour stands in), capped at 2; `ns` = majority sign of those: 0 none or tied,
//! 1 positive, 2 negative.
//!
//! | index | decision | context |
//! |---|---|---|
//! | 0..18 | LIP significance | 3·class + nb; class 0 low-pass, 1 coarsest subbands, 2 + 2·(not finest) + parent significant |
//! | 18..54 | child of a significant type-A set | 3·(6·(child not finest) + 3·(parent significant) + min(siblings significant so far, 2)) + nb |
//! | 54..58 | type-A set | 2·(set root in subband ≥ 6) + root significant |
//! | 58..62 | type-B set | 2·(set root in subband ≥ 9) + root significant |
//! | 62..74 | sign (1 = negative) | 3·class + ns; class 0 low-pass, 1 parent not significant, 2 parent positive, 3 parent negative |
//! | 74..78 | refinement | 2·(not low-pass) + (first refinement: significant at the plane above) |

use super::range::{Context, Decoder, Encoder};
use super::{pass_count, Encoded, Pass, PassKind};
use crate::coder::Decoded;
use crate::wavelet::Layout;
use crate::{Error, Result};

const NONE: u32 = u32::MAX;
const TYPE_B: u32 = 1 << 31;

// Context indices (every context starts at `Context::INIT`).
/// LIP significance: 3·class + neighbours; class 0 low-pass, 1 coarsest subbands (no
/// parent), 2 + 2·(level > finest) + (parent significant).
const LIP: usize = 0;
/// Children of a significant type-A set: 3·(6·(child not in the finest level) +
/// 3·(parent significant) + min(siblings already significant, 2)) + neighbours.
const OFFSPRING: usize = LIP + 6 * 3;
/// Type-A set: 2·(set's children are not in the finest level) + (root significant).
const SET_A: usize = OFFSPRING + 12 * 3;
/// Type-B set: 2·(set's grandchildren are not in the finest level) + (root significant).
const SET_B: usize = SET_A + 4;
/// Sign: 3·class + neighbour sign; class 0 low-pass, 1 no significant parent, 2 parent
/// positive, 3 parent negative.
const SIGN: usize = SET_B + 4;
/// Refinement: 2·(subband, not low-pass) + (first refinement of this coefficient).
const REFINE: usize = SIGN + 4 * 3;
/// Number of contexts.
pub const CONTEXTS: usize = REFINE + 4;

/// Decisions go to a sink: the range coder or the raw-bit deflater.
pub(crate) trait Sink {
    fn put(&mut self, bit: bool, ctx: &mut Context);
    /// Terminate the current pass.
    fn end_pass(&mut self);
    /// Bytes written so far (after `end_pass`, the pass end).
    fn written(&self) -> usize;
    /// The payload; `complete` when every pass was coded.
    fn finish(self, complete: bool) -> Vec<u8>;
}

/// Decisions come from a source; `None` when the data does not determine the bit.
pub(crate) trait Source {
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

#[derive(Clone, Copy, Debug)]
struct Band {
    start: [usize; 3],
    size: [usize; 3],
}

/// The hierarchy of a layout, flattened: band and parent of every coefficient.
pub(crate) struct Tree {
    dims: [usize; 3],
    /// Subbands `0..nb`.
    bands: Vec<Band>,
    /// The low-pass block.
    low: Band,
    nb: usize,
    /// Band of each coefficient: subband index, or `nb` for the low-pass block.
    band: Vec<u8>,
    /// Parent index of each coefficient, or `NONE`.
    parent: Vec<u32>,
}

impl Tree {
    pub(crate) fn new(layout: &Layout) -> Result<Tree> {
        let dims = layout.dims;
        let n = dims[0]
            .checked_mul(dims[1])
            .and_then(|v| v.checked_mul(dims[2]))
            .filter(|&v| v < (1 << 31))
            .ok_or_else(|| {
                Error::TooLarge(format!(
                    "coder: {}x{}x{} coefficients (at most 2^31 − 1)",
                    dims[0], dims[1], dims[2]
                ))
            })?;
        let nb = layout.len();
        if nb >= 255 {
            return Err(Error::TooLarge(format!(
                "coder: {nb} subbands (at most 254)"
            )));
        }
        let bands: Vec<Band> = (0..nb)
            .map(|j| {
                let r = layout.subband(j);
                Band {
                    start: r.start,
                    size: r.size,
                }
            })
            .collect();
        let lp = layout.lowpass();
        let mut tree = Tree {
            dims,
            bands,
            low: Band {
                start: lp.start,
                size: lp.size,
            },
            nb,
            band: vec![nb as u8; n],
            parent: vec![NONE; n],
        };
        for j in 0..nb {
            let b = tree.bands[j];
            let up = if j + 3 < nb {
                Some(tree.bands[j + 3])
            } else {
                None
            };
            tree.for_each(b, |t, i, p| {
                t.band[i] = j as u8;
                if let Some(u) = up {
                    let q = [0, 1, 2].map(|a| (p[a] / 2).min(u.size[a] - 1));
                    t.parent[i] = t.index(u.start, q) as u32;
                }
            });
        }
        Ok(tree)
    }

    pub(crate) fn len(&self) -> usize {
        self.band.len()
    }

    #[inline]
    fn index(&self, start: [usize; 3], p: [usize; 3]) -> usize {
        let (x, y, z) = (start[0] + p[0], start[1] + p[1], start[2] + p[2]);
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// Visit every coefficient of `b`, x-fastest, with its global index and local position.
    fn for_each(&mut self, b: Band, mut f: impl FnMut(&mut Tree, usize, [usize; 3])) {
        for z in 0..b.size[2] {
            for y in 0..b.size[1] {
                for x in 0..b.size[0] {
                    let i = self.index(b.start, [x, y, z]);
                    f(self, i, [x, y, z]);
                }
            }
        }
    }

    fn indices(&self, b: Band, out: &mut Vec<u32>) {
        for z in 0..b.size[2] {
            for y in 0..b.size[1] {
                for x in 0..b.size[0] {
                    out.push(self.index(b.start, [x, y, z]) as u32);
                }
            }
        }
    }

    /// The children of coefficient `i` (in a subband `j ≥ 3`) into `out`, x-fastest; their
    /// count. Follows `Layout::children`.
    #[inline]
    fn children(&self, i: usize, out: &mut [u32; 27]) -> usize {
        let j = self.band[i] as usize;
        let me = self.bands[j];
        let kid = self.bands[j - 3];
        let g = [
            i % self.dims[0],
            (i / self.dims[0]) % self.dims[1],
            i / (self.dims[0] * self.dims[1]),
        ];
        let mut lo = [0; 3];
        let mut hi = [0; 3];
        for a in 0..3 {
            let p = g[a] - me.start[a];
            lo[a] = 2 * p;
            hi[a] = if p + 1 == me.size[a] {
                kid.size[a]
            } else {
                (2 * p + 2).min(kid.size[a])
            };
        }
        let mut k = 0;
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                for x in lo[0]..hi[0] {
                    out[k] = self.index(kid.start, [x, y, z]) as u32;
                    k += 1;
                }
            }
        }
        k
    }

    /// Initial LIP and LIS.
    fn roots(&self) -> (Vec<u32>, Vec<u32>) {
        let mut lip = Vec::new();
        self.indices(self.low, &mut lip);
        let mut lis = Vec::new();
        for j in (self.nb.saturating_sub(3)..self.nb).rev() {
            self.indices(self.bands[j], &mut lip);
            if j >= 3 {
                self.indices(self.bands[j], &mut lis);
            }
        }
        (lip, lis)
    }

    #[inline]
    fn level_above_finest(&self, i: usize) -> bool {
        let b = self.band[i] as usize;
        b >= 3 && b < self.nb
    }
}

/// Per-coefficient coding state shared by encoder and decoder: 0 = not significant, else
/// bit 7 = negative and bits 0..6 = (lowest known plane) + 1.
struct State {
    known: Vec<u8>,
    ctx: [Context; CONTEXTS],
    w: Vec<u8>,
}

impl State {
    fn new(n: usize, weights: &[u8]) -> State {
        State {
            known: vec![0; n],
            ctx: [Context::INIT; CONTEXTS],
            w: weights.to_vec(),
        }
    }

    #[inline]
    fn weight(&self, t: &Tree, i: usize) -> u8 {
        self.w[t.band[i] as usize]
    }

    #[inline]
    fn parent_sig(&self, t: &Tree, i: usize) -> bool {
        let p = t.parent[i];
        p != NONE && self.known[p as usize] != 0
    }

    #[inline]
    fn lip_ctx(&self, t: &Tree, i: usize) -> usize {
        let class = if t.band[i] as usize == t.nb {
            0
        } else if t.parent[i] == NONE {
            1
        } else {
            2 + 2 * t.level_above_finest(i) as usize + self.parent_sig(t, i) as usize
        };
        LIP + 3 * class + self.neighbours(t, i)
    }

    #[inline]
    fn offspring_ctx(&self, t: &Tree, c: usize, parent_sig: bool, sigs: usize) -> usize {
        let class = 6 * t.level_above_finest(c) as usize + 3 * parent_sig as usize + sigs.min(2);
        OFFSPRING + 3 * class + self.neighbours(t, c)
    }

    /// Significant face neighbours of `i` in its band (along x, y, z, either side; at a row
    /// end the index neighbour stands in), 0, 1 or 2 for two or more.
    #[inline]
    fn neighbours(&self, t: &Tree, i: usize) -> usize {
        let b = t.band[i];
        let n = t.len();
        let mut count = 0;
        for off in [1, t.dims[0], t.dims[0] * t.dims[1]] {
            if i >= off && t.band[i - off] == b && self.known[i - off] != 0 {
                count += 1;
            }
            if i + off < n && t.band[i + off] == b && self.known[i + off] != 0 {
                count += 1;
            }
        }
        count.min(2)
    }

    #[inline]
    fn set_ctx(&self, t: &Tree, i: usize, type_b: bool) -> usize {
        let j = t.band[i] as usize;
        let (base, coarse) = if type_b {
            (SET_B, j >= 9)
        } else {
            (SET_A, j >= 6)
        };
        base + 2 * coarse as usize + (self.known[i] != 0) as usize
    }

    #[inline]
    fn sign_ctx(&self, t: &Tree, i: usize) -> usize {
        let p = t.parent[i];
        let class = if t.band[i] as usize == t.nb {
            0
        } else if p == NONE || self.known[p as usize] == 0 {
            1
        } else {
            2 + (self.known[p as usize] >> 7) as usize
        };
        SIGN + 3 * class + self.neighbour_sign(t, i)
    }

    /// Majority sign of the significant face neighbours in the band: 0 none or tied, 1
    /// positive, 2 negative.
    #[inline]
    fn neighbour_sign(&self, t: &Tree, i: usize) -> usize {
        let b = t.band[i];
        let n = t.len();
        let mut sum = 0i32;
        let mut vote = |k: usize| {
            let s = self.known[k];
            if t.band[k] == b && s != 0 {
                sum += if s & 0x80 != 0 { -1 } else { 1 };
            }
        };
        for off in [1, t.dims[0], t.dims[0] * t.dims[1]] {
            if i >= off {
                vote(i - off);
            }
            if i + off < n {
                vote(i + off);
            }
        }
        match sum {
            0 => 0,
            s if s > 0 => 1,
            _ => 2,
        }
    }

    #[inline]
    fn refine_ctx(&self, t: &Tree, i: usize, n: u8) -> usize {
        let sub = (t.band[i] as usize != t.nb) as usize;
        let first = (self.known[i] & 0x7F) == n + 2;
        REFINE + 2 * sub + first as usize
    }
}

/// Bit length of `v` (0 for 0).
#[inline]
fn bits(v: u32) -> u8 {
    (32 - v.leading_zeros()) as u8
}

/// The lists of SPIHT, flat.
struct Lists {
    lip: Vec<u32>,
    lis: Vec<u32>,
    next_lis: Vec<u32>,
    lsp: Vec<u32>,
    kids: [u32; 27],
}

impl Lists {
    fn new(t: &Tree) -> Lists {
        let (lip, lis) = t.roots();
        Lists {
            lip,
            lis,
            next_lis: Vec::new(),
            lsp: Vec::new(),
            kids: [0; 27],
        }
    }
}

/// The encoder (paper VI): every plane from the top, or up to the pass that reaches
/// `max_bytes`; the payload is then cut to `max_bytes`.
pub(crate) fn encode<S: Sink>(
    t: &Tree,
    coeffs: &[i32],
    weights: &[u8],
    mut sink: S,
    max_bytes: usize,
) -> Result<Encoded> {
    let n = t.len();
    let mut mag = vec![0u32; n];
    let mut top_bits = 0u8;
    for i in 0..n {
        let w = weights[t.band[i] as usize] as u32;
        let m = (coeffs[i].unsigned_abs() as u64) << w;
        if m > u32::MAX as u64 {
            return Err(Error::TooLarge(format!(
                "coder: coefficient {} at index {i} shifted by weight {w} exceeds 32 bits",
                coeffs[i]
            )));
        }
        mag[i] = m as u32;
        top_bits = top_bits.max(bits(mag[i]));
    }
    // Bit lengths of the largest descendant and grand-descendant, bottom-up (finest first).
    let mut desc = vec![0u8; n];
    let mut gdesc = vec![0u8; n];
    for j in 0..t.nb.saturating_sub(3) {
        let b = t.bands[j];
        for z in 0..b.size[2] {
            for y in 0..b.size[1] {
                for x in 0..b.size[0] {
                    let c = t.index(b.start, [x, y, z]);
                    let p = t.parent[c] as usize;
                    desc[p] = desc[p].max(bits(mag[c]).max(desc[c]));
                    gdesc[p] = gdesc[p].max(desc[c]);
                }
            }
        }
    }
    let top = top_bits.saturating_sub(1);
    let mut st = State::new(n, weights);
    let mut l = Lists::new(t);
    let mut passes = Vec::new();
    let sign_of = |i: usize| coeffs[i] < 0;
    for plane in (0..=top).rev() {
        let nn = plane as u32;
        let old = l.lsp.len();
        // Sorting pass: LIP.
        let mut keep = 0;
        for r in 0..l.lip.len() {
            let i = l.lip[r] as usize;
            if plane >= st.weight(t, i) {
                let sig = (mag[i] >> nn) & 1 != 0;
                let c = st.lip_ctx(t, i);
                sink.put(sig, &mut st.ctx[c]);
                if sig {
                    let neg = sign_of(i);
                    let c = st.sign_ctx(t, i);
                    sink.put(neg, &mut st.ctx[c]);
                    st.known[i] = ((neg as u8) << 7) | (plane + 1);
                    l.lsp.push(i as u32);
                    continue;
                }
            }
            l.lip[keep] = i as u32;
            keep += 1;
        }
        l.lip.truncate(keep);
        // Sorting pass: LIS.
        let mut r = 0;
        while r < l.lis.len() {
            let e = l.lis[r];
            r += 1;
            let i = (e & !TYPE_B) as usize;
            let type_b = e & TYPE_B != 0;
            let sig = if type_b { gdesc[i] } else { desc[i] } > plane;
            let c = st.set_ctx(t, i, type_b);
            sink.put(sig, &mut st.ctx[c]);
            if !sig {
                l.next_lis.push(e);
                continue;
            }
            let nk = t.children(i, &mut l.kids);
            if type_b {
                l.lis.extend_from_slice(&l.kids[..nk]);
                continue;
            }
            let psig = st.known[i] != 0;
            let mut sigs = 0;
            for &cc in &l.kids[..nk] {
                let c = cc as usize;
                if plane >= st.weight(t, c) {
                    let s = (mag[c] >> nn) & 1 != 0;
                    let x = st.offspring_ctx(t, c, psig, sigs);
                    sink.put(s, &mut st.ctx[x]);
                    if s {
                        sigs += 1;
                        let neg = sign_of(c);
                        let x = st.sign_ctx(t, c);
                        sink.put(neg, &mut st.ctx[x]);
                        st.known[c] = ((neg as u8) << 7) | (plane + 1);
                        l.lsp.push(cc);
                        continue;
                    }
                }
                l.lip.push(cc);
            }
            if t.band[i] >= 6 {
                l.lis.push(i as u32 | TYPE_B);
            }
        }
        std::mem::swap(&mut l.lis, &mut l.next_lis);
        l.next_lis.clear();
        sink.end_pass();
        passes.push(Pass {
            plane,
            kind: PassKind::Sorting,
            end: sink.written(),
        });
        if sink.written() > max_bytes {
            break;
        }
        // Refinement pass.
        for &e in &l.lsp[..old] {
            let i = e as usize;
            if plane < st.weight(t, i) {
                continue;
            }
            let bit = (mag[i] >> nn) & 1 != 0;
            let c = st.refine_ctx(t, i, plane);
            sink.put(bit, &mut st.ctx[c]);
            st.known[i] = (st.known[i] & 0x80) | (plane + 1);
        }
        sink.end_pass();
        passes.push(Pass {
            plane,
            kind: PassKind::Refinement,
            end: sink.written(),
        });
        if sink.written() > max_bytes {
            break;
        }
    }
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

/// The decoder's state beyond [`State`]: the known magnitude bits.
struct Dec<'a, S: Source> {
    t: &'a Tree,
    st: State,
    l: Lists,
    mag: Vec<u32>,
    src: &'a mut S,
}

impl<S: Source> Dec<'_, S> {
    /// Significance (and sign) of a not yet significant coefficient; `None` to stop.
    #[inline]
    fn significance(&mut self, i: usize, ctx: usize, plane: u8) -> Option<bool> {
        let sig = self.src.get(&mut self.st.ctx[ctx])?;
        if sig {
            let c = self.st.sign_ctx(self.t, i);
            let neg = self.src.get(&mut self.st.ctx[c])?;
            self.st.known[i] = ((neg as u8) << 7) | (plane + 1);
            self.mag[i] = 1 << plane;
            self.l.lsp.push(i as u32);
        }
        Some(sig)
    }

    fn sorting(&mut self, plane: u8) -> Option<()> {
        let t = self.t;
        let mut keep = 0;
        for r in 0..self.l.lip.len() {
            let i = self.l.lip[r] as usize;
            if plane >= self.st.weight(t, i) {
                let c = self.st.lip_ctx(t, i);
                if self.significance(i, c, plane)? {
                    continue;
                }
            }
            self.l.lip[keep] = i as u32;
            keep += 1;
        }
        self.l.lip.truncate(keep);
        let mut r = 0;
        while r < self.l.lis.len() {
            let e = self.l.lis[r];
            r += 1;
            let i = (e & !TYPE_B) as usize;
            let type_b = e & TYPE_B != 0;
            let c = self.st.set_ctx(t, i, type_b);
            if !self.src.get(&mut self.st.ctx[c])? {
                self.l.next_lis.push(e);
                continue;
            }
            let mut kids = [0u32; 27];
            let nk = t.children(i, &mut kids);
            if type_b {
                self.l.lis.extend_from_slice(&kids[..nk]);
                continue;
            }
            let psig = self.st.known[i] != 0;
            let mut sigs = 0;
            for &cc in &kids[..nk] {
                let c = cc as usize;
                if plane >= self.st.weight(t, c) {
                    let x = self.st.offspring_ctx(t, c, psig, sigs);
                    if self.significance(c, x, plane)? {
                        sigs += 1;
                        continue;
                    }
                }
                self.l.lip.push(cc);
            }
            if t.band[i] >= 6 {
                self.l.lis.push(i as u32 | TYPE_B);
            }
        }
        std::mem::swap(&mut self.l.lis, &mut self.l.next_lis);
        self.l.next_lis.clear();
        Some(())
    }

    fn refinement(&mut self, plane: u8, old: usize) -> Option<()> {
        let t = self.t;
        for k in 0..old {
            let i = self.l.lsp[k] as usize;
            if plane < self.st.weight(t, i) {
                continue;
            }
            let c = self.st.refine_ctx(t, i, plane);
            if self.src.get(&mut self.st.ctx[c])? {
                self.mag[i] |= 1 << plane;
            }
            self.st.known[i] = (self.st.known[i] & 0x80) | (plane + 1);
        }
        Some(())
    }

    /// Midpoint reconstruction of what is known (exact when every plane is known).
    fn reconstruct(&self) -> Vec<i32> {
        let t = self.t;
        (0..t.len())
            .map(|i| {
                let k = self.st.known[i];
                if k == 0 {
                    return 0;
                }
                let plane = (k & 0x7F) as u32 - 1;
                let w = self.st.weight(t, i) as u32;
                let base = (self.mag[i] >> w) as i64;
                let m = if plane > w {
                    base + (1i64 << (plane - w - 1))
                } else {
                    base
                };
                let v = if k & 0x80 != 0 { -m } else { m };
                v.clamp(i32::MIN as i64, i32::MAX as i64) as i32
            })
            .collect()
    }
}

/// The decoder (paper VI): passes in order until the data, `max_passes` or plane 0 ends.
pub(crate) fn decode<S: Source>(
    t: &Tree,
    top: u8,
    weights: &[u8],
    src: &mut S,
    max_passes: usize,
) -> Decoded {
    let n = t.len();
    let mut d = Dec {
        t,
        st: State::new(n, weights),
        l: Lists::new(t),
        mag: vec![0; n],
        src,
    };
    let total = pass_count(top);
    let mut done = 0;
    'planes: for plane in (0..=top).rev() {
        let old = d.l.lsp.len();
        for kind in [PassKind::Sorting, PassKind::Refinement] {
            if done >= max_passes {
                break 'planes;
            }
            let ok = match kind {
                PassKind::Sorting => d.sorting(plane),
                PassKind::Refinement => d.refinement(plane, old),
            };
            if ok.is_none() {
                break 'planes;
            }
            d.src.end_pass();
            done += 1;
        }
    }
    Decoded {
        coeffs: d.reconstruct(),
        bytes_used: d.src.bytes_used(),
        passes_complete: done,
        complete: done == total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_matches_layout_children_and_parents() {
        for (dims, steps) in [([37, 20, 29], 9), ([9, 7, 5], 3), ([16, 16, 16], 12)] {
            let l = Layout::new(dims, steps).unwrap();
            let t = Tree::new(&l).unwrap();
            let mut kids = [0u32; 27];
            let mut seen = vec![0u8; t.len()];
            for j in 0..l.len() {
                let b = l.subband(j);
                for z in 0..b.size[2] {
                    for y in 0..b.size[1] {
                        for x in 0..b.size[0] {
                            let i = t.index(b.start, [x, y, z]);
                            assert_eq!(t.band[i] as usize, j);
                            match l.parent(j, [x, y, z]) {
                                None => assert_eq!(t.parent[i], NONE),
                                Some(p) => assert_eq!(
                                    t.parent[i] as usize,
                                    t.index(l.subband(j + 3).start, p)
                                ),
                            }
                            let Some(r) = l.children(j, [x, y, z]) else {
                                continue;
                            };
                            let nk = t.children(i, &mut kids);
                            assert_eq!(nk, r.len());
                            let kb = l.subband(j - 3).start;
                            let mut k = 0;
                            for cz in 0..r.size[2] {
                                for cy in 0..r.size[1] {
                                    for cx in 0..r.size[0] {
                                        let p = [r.start[0] + cx, r.start[1] + cy, r.start[2] + cz];
                                        let c = t.index(kb, p);
                                        assert_eq!(kids[k] as usize, c);
                                        assert_eq!(t.parent[c] as usize, i);
                                        seen[c] += 1;
                                        k += 1;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            // Every coefficient is a root (in the initial LIP) or exactly one node's child.
            let (lip, lis) = t.roots();
            for &i in &lip {
                seen[i as usize] += 1;
            }
            assert!(seen.iter().all(|&s| s == 1), "{dims:?}");
            assert!(lis.iter().all(|&i| t.band[i as usize] >= 3));
        }
    }
}
