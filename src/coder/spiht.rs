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
//! Contexts: every decision has one, chosen from the state both sides share (significance
//! planes and signs of face neighbours, parent and children; which neighbouring sets were
//! found significant); the exact rules are spec/SDV.md §13.5.

use super::range::{Context, Decoder, Encoder};
use super::{pass_count, Encoded, Pass, PassKind};
use crate::coder::Decoded;
use crate::progress::{Progress, Stage};
use crate::threshold;
use crate::volume::filled;
use crate::wavelet::{lifting, Layout};
use crate::{Error, Result};
use rayon::prelude::*;

const TYPE_B: u32 = 1 << 31;

// Context indices (every context starts at `Context::INIT`). Significance and set decisions
// are split four ways by the distance prediction ([`State::far`]).
const LIP: usize = 0;
const OFFSPRING: usize = LIP + 4 * 4 * 3 * 6 * 4;
const SET_A: usize = OFFSPRING + 2 * 4 * 4 * 6 * 4;
const SET_B: usize = SET_A + 2 * 3 * 4 * 2 * 5 * 4;
const SIGN: usize = SET_B + 2 * 3 * 3 * 3 * 5 * 4;
const REFINE: usize = SIGN + 3 * 3 * 9 * 3;
/// Number of contexts (spec/SDV.md §13.6).
pub const CONTEXTS: usize = REFINE + 3 * 3 * 3 * 3;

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

#[derive(Clone, Copy, Debug)]
struct Band {
    start: [usize; 3],
    size: [usize; 3],
}

/// Division of 32-bit numbers by a fixed divisor `d > 0`: `⌊n·⌈2^64/d⌉ / 2^64⌋ = ⌊n/d⌋`
/// for every 32-bit `n`.
#[derive(Clone, Copy)]
struct Reciprocal(u128);

impl Reciprocal {
    fn new(d: u32) -> Reciprocal {
        Reciprocal((1u128 << 64).div_ceil(d.max(1) as u128))
    }

    #[inline]
    fn div(self, n: u32) -> u32 {
        ((self.0 * n as u128) >> 64) as u32
    }
}

/// The hierarchy of a layout: the band and in-band neighbours of every coefficient follow
/// from three small tables, one entry per position along each axis ([`Tree::first_high`]).
pub(crate) struct Tree {
    dims: [usize; 3],
    /// Division by `dims[0]` and by `dims[1]`.
    per_row: Reciprocal,
    per_plane: Reciprocal,
    /// Subbands `0..nb`.
    bands: Vec<Band>,
    /// The low-pass block.
    low: Band,
    nb: usize,
    /// Per axis `a` and position `p` along it: the first step on axis `a` whose high half
    /// holds `p` (`nb` if none does). Each step shrinks only its own axis, so the
    /// coefficient at `g` belongs to the band of the first step that puts it in a high half:
    /// the least of the three entries ([`Tree::band_at`]).
    first_high: [Vec<u8>; 3],
    /// The layout (for the inverse transform of the distance prediction).
    layout: Layout,
    /// Per subband: the steps before it on each axis (`Layout::steps_before`) and its axis.
    shift: Vec<([usize; 3], usize)>,
    /// Per subband: the squared radius of its support's bounding sphere, in samples².
    rad2: Vec<u64>,
    /// Extent of the block left after the first three steps: every coefficient with
    /// children lies in it ([`Tree::upper`]).
    up: [usize; 3],
}

impl Tree {
    pub(crate) fn new(layout: &Layout) -> Result<Tree> {
        let dims = layout.dims;
        dims[0]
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
        let mut first_high = dims.map(|d| vec![nb as u8; d]);
        for (j, b) in bands.iter().enumerate() {
            let a = layout.steps[j].axis;
            first_high[a][b.start[a]..b.start[a] + b.size[a]].fill(j as u8);
        }
        let lp = layout.lowpass();
        Ok(Tree {
            dims,
            per_row: Reciprocal::new(dims[0] as u32),
            per_plane: Reciprocal::new(dims[1] as u32),
            bands,
            low: Band {
                start: lp.start,
                size: lp.size,
            },
            nb,
            first_high,
            layout: layout.clone(),
            shift: (0..nb)
                .map(|j| (layout.steps_before(j), layout.steps[j].axis))
                .collect(),
            rad2: (0..nb)
                .map(|j| {
                    threshold::support_half_widths(layout, j)
                        .iter()
                        .map(|&w| (w * w) as u64)
                        .sum()
                })
                .collect(),
            up: layout.extent_after(3.min(nb)),
        })
    }

    /// Position of coefficient `i` (indices are below 2^31; the divisions by the row and
    /// plane extents are multiplications by their reciprocals, [`Reciprocal`]).
    #[inline]
    fn coords(&self, i: usize) -> [usize; 3] {
        let i = i as u32;
        let row = self.per_row.div(i);
        let z = self.per_plane.div(row);
        let x = i - row * self.dims[0] as u32;
        let y = row - z * self.dims[1] as u32;
        [x as usize, y as usize, z as usize]
    }

    /// Band of the coefficient at `g`: subband index, or `nb` for the low-pass block.
    #[inline]
    fn band_at(&self, g: [usize; 3]) -> usize {
        let f = &self.first_high;
        f[0][g[0]].min(f[1][g[1]]).min(f[2][g[2]]) as usize
    }

    /// Band of coefficient `i` ([`Tree::band_at`]).
    #[inline]
    fn band(&self, i: usize) -> usize {
        self.band_at(self.coords(i))
    }

    pub(crate) fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Calls `f` with each face neighbour inside its band of the coefficient at `g` (index
    /// `i`), as an index `at ± offs[a]` (`at`, `offs`: `i` and the strides of the volume or
    /// of another array). A neighbour along axis `a` shares the band when the least of the
    /// three [`Tree::first_high`] entries is unchanged by the step along `a`.
    #[inline]
    fn for_each_neighbour_in(
        &self,
        g: [usize; 3],
        at: usize,
        offs: [usize; 3],
        mut f: impl FnMut(usize),
    ) {
        let h = &self.first_high;
        let s = [h[0][g[0]], h[1][g[1]], h[2][g[2]]];
        let band = s[0].min(s[1]).min(s[2]);
        for (a, &off) in offs.iter().enumerate() {
            let rest = s[(a + 1) % 3].min(s[(a + 2) % 3]);
            if g[a] > 0 && h[a][g[a] - 1].min(rest) == band {
                f(at - off);
            }
            if g[a] + 1 < self.dims[a] && h[a][g[a] + 1].min(rest) == band {
                f(at + off);
            }
        }
    }

    /// Calls `f` with each face neighbour in its band of coefficient `i` at `g`.
    #[inline]
    fn for_each_neighbour(&self, i: usize, g: [usize; 3], f: impl FnMut(usize)) {
        let offs = [1, self.dims[0], self.dims[0] * self.dims[1]];
        self.for_each_neighbour_in(g, i, offs, f);
    }

    /// The parent of the coefficient of band `j` at `g` (follows `Layout::parent`): for
    /// subbands `j < nb − 3` the coefficient at half its position in subband `j + 3`, clamped
    /// to that subband; its index and position.
    #[inline]
    fn parent_at(&self, j: usize, g: [usize; 3]) -> Option<(usize, [usize; 3])> {
        let up = *self.bands.get(j + 3)?;
        let start = self.bands[j].start;
        let p = |a: usize| up.start[a] + ((g[a] - start[a]) / 2).min(up.size[a] - 1);
        let pg = [p(0), p(1), p(2)];
        Some((self.index([0; 3], pg), pg))
    }

    /// The parent of coefficient `i` ([`Tree::parent_at`]).
    #[cfg(test)]
    fn parent(&self, i: usize) -> Option<usize> {
        self.parent_at(self.band(i), self.coords(i)).map(|(p, _)| p)
    }

    /// Index in the block of extent `up` of a coefficient there (one of subband 3 or coarser,
    /// or of the low-pass block), at `g`.
    #[inline]
    fn upper(&self, g: [usize; 3]) -> usize {
        g[0] + self.up[0] * (g[1] + self.up[1] * g[2])
    }

    /// Strides of the block of extent `up`.
    #[inline]
    fn up_strides(&self) -> [usize; 3] {
        [1, self.up[0], self.up[0] * self.up[1]]
    }

    #[inline]
    fn index(&self, start: [usize; 3], p: [usize; 3]) -> usize {
        let (x, y, z) = (start[0] + p[0], start[1] + p[1], start[2] + p[2]);
        x + self.dims[0] * (y + self.dims[1] * z)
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
        let g = self.coords(i);
        let j = self.band_at(g);
        let me = self.bands[j];
        let kid = self.bands[j - 3];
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
}

/// Per-coefficient coding state shared by encoder and decoder.
struct State {
    /// Weighted magnitudes, each `u32` held as the `i32` of the same bits (so that the
    /// decoder reconstructs in place, [`Dec::reconstruct`]): the encoder's exact ones, the
    /// decoder's known bits. The top bit of a significant coefficient's is the plane at which
    /// it became significant, in both.
    mag: Vec<i32>,
    /// 0 = not significant, else bit 7 = negative and bits 0..6 = (lowest known plane) + 1.
    known: Vec<u8>,
    /// Per coefficient of the block of [`Tree::upper`] (the only ones with children):
    /// significant children, saturating at 255;
    kids: Vec<u8>,
    /// the sum of their signs (+1 positive, −1 negative), saturating;
    kid_sign: Vec<i8>,
    /// bit 1 once the coefficient's type-A set was found significant, bit 2 its type-B set.
    split: Vec<u8>,
    /// The significant in-band face neighbours, counted by [`State::mark`] as they become
    /// significant: bits 0..3 their count, 3..6 how many of them at plane `tag − 1`, 6..12
    /// `tag`, 12..16 the sum of their signs (+1 positive, −1 negative) in two's complement.
    around: Vec<u16>,
    /// The distance prediction of the current plane ([`State::predict`]).
    pred: Prediction,
    ctx: Vec<Context>,
    w: Vec<u8>,
}

/// `V` of spec/SDV.md §13.6a for the current plane.
struct Prediction {
    /// Quantisation steps per cell (0: no prediction, every class 0).
    scale: u32,
    /// The reconstruction of the low-pass block after the first three steps (of the whole
    /// grid when there are fewer), x-fastest.
    grid: Vec<i32>,
    /// That block's extent, and the steps before it over three (1, or 0 when there are
    /// fewer than three steps).
    ext: [usize; 3],
    level: usize,
    /// The significant coefficients inside it (the only ones that reach `grid`): index in
    /// `grid` and coefficient index, added by [`State::mark`].
    inside: Vec<[u32; 2]>,
    /// Scratch: `inside`'s grid indices and values when `V` is rebuilt.
    values: Vec<(u32, i32)>,
    /// Per subband: the largest `A = |8·V(centre)|` of class 0, of class ≤ 1 and of class ≤ 2
    /// (the integer square roots of a quarter of `64·r²·s²`, of it and of four times it).
    cut: Vec<[u64; 3]>,
    /// Per subband and axis, per position in the subband: the two samples of `V` on either
    /// side of the basis function's centre (the same one twice where the centre is a sample),
    /// as offsets into `grid` (the coordinate times the axis' stride).
    taps: Vec<[Vec<[u32; 2]>; 3]>,
}

impl Prediction {
    /// The prediction for `t` at `scale` quantisation steps per cell, before any plane: the
    /// class cuts and the tap tables, which depend only on the layout (empty when `scale` is
    /// 0: no prediction).
    fn new(t: &Tree, scale: u32) -> Prediction {
        let level = (t.nb >= 3) as usize;
        let e = t.layout.extent_after(3 * level);
        let stride = [1, e[0], e[0] * e[1]];
        let bands = if scale == 0 { 0 } else { t.nb };
        let s2 = (scale as u128).pow(2);
        Prediction {
            scale,
            grid: if scale == 0 {
                Vec::new()
            } else {
                filled(e[0] * e[1] * e[2], 0)
            },
            ext: e,
            level,
            inside: Vec::new(),
            values: Vec::new(),
            cut: t.rad2[..bands]
                .iter()
                .map(|&r2| {
                    let r = 64 * r2 as u128 * s2;
                    [isqrt(r / 4), isqrt(r), isqrt(4 * r)].map(|a| a.min(u64::MAX as u128) as u64)
                })
                .collect(),
            taps: (0..bands)
                .map(|j| {
                    let (n, a) = t.shift[j];
                    std::array::from_fn(|b| {
                        (0..t.bands[j].size[b])
                            .map(|q| {
                                let c = if b == a { 2 * q + 1 } else { q } << n[b];
                                let tap = [c >> level, ((c + level) >> level).min(e[b] - 1)];
                                tap.map(|v| (v * stride[b]) as u32)
                            })
                            .collect()
                    })
                })
                .collect(),
        }
    }
}

/// What the face neighbours of a coefficient say.
#[derive(Clone, Copy)]
struct Near {
    /// Significant neighbours.
    count: usize,
    /// Σ over significant neighbours of 1 (significant at the current plane) or 2 (earlier).
    score: usize,
    /// Σ of their signs, +1 positive, −1 negative.
    sign: i32,
}

impl State {
    fn new(t: &Tree, mag: Vec<i32>, weights: &[u8], scale: u32) -> State {
        let n = t.len();
        let up = t.up[0] * t.up[1] * t.up[2];
        State {
            pred: Prediction::new(t, scale),
            mag,
            known: filled(n, 0),
            kids: filled(up, 0),
            kid_sign: filled(up, 0),
            split: filled(up, 0),
            around: filled(n, 0),
            ctx: vec![Context::INIT; CONTEXTS],
            w: weights.to_vec(),
        }
    }

    /// Weighted magnitude of coefficient `i` ([`State::mag`]).
    #[inline]
    fn mag(&self, i: usize) -> u32 {
        self.mag[i] as u32
    }

    /// The reconstruction of coefficient `i` (spec/SDV.md §13.8, [`midpoint`]).
    #[inline]
    fn value(&self, t: &Tree, i: usize) -> i32 {
        midpoint(self.mag(i), self.known[i], self.weight(t, i))
    }

    /// Decoder-side inference (spec/SDV.md §13.6a): the distance volume both sides can
    /// reconstruct predicts which coefficients the thresholding zeroed (paper V.B:
    /// `|d(centre)| > r·h`). `V` starts at 0; after the sorting pass of a plane, the values
    /// known then are scattered into the low-pass block after the first three steps, whose
    /// inverse runs on another thread beside `pass` (that plane's refinement pass, which does
    /// not read `V`); the next plane's sorting pass classes coefficients from it on demand
    /// ([`State::far`]).
    fn predict_beside<R: Send>(
        &mut self,
        t: &Tree,
        pass: impl FnOnce(&mut State) -> R + Send,
    ) -> R {
        if self.pred.scale == 0 {
            return pass(self);
        }
        // Only significant coefficients reconstruct to non-zero values: their values now,
        // before `pass` refines them.
        let mut values = std::mem::take(&mut self.pred.values);
        values.clear();
        values.extend((self.pred.inside.iter()).map(|&[at, i]| (at, self.value(t, i as usize))));
        let mut grid = std::mem::take(&mut self.pred.grid);
        let level = self.pred.level;
        // The pass runs on this thread, the inverse on the pool's.
        let r = rayon::in_place_scope(|s| {
            s.spawn(|_| {
                grid.fill(0);
                for &(at, v) in &values {
                    grid[at as usize] = v;
                }
                lifting::inverse_block(&mut grid, &t.layout, level);
            });
            pass(self)
        });
        self.pred.grid = grid;
        self.pred.values = values;
        r
    }

    /// The prediction class `P(i)` of spec/SDV.md §13.6a, from the predicted distance at the
    /// centre of `i`'s basis function against its support radius: 0 within half the radius, 1
    /// within the radius (the threshold would keep it in either), 2 within twice the radius,
    /// 3 beyond; 0 in the low-pass block.
    #[inline]
    fn far(&self, t: &Tree, j: usize, g: [usize; 3]) -> usize {
        let p = &self.pred;
        if p.scale == 0 || j == t.nb {
            return 0;
        }
        let start = t.bands[j].start;
        let tap = |b: usize| p.taps[j][b][g[b] - start[b]];
        let ([x0, x1], [y0, y1], [z0, z1]) = (tap(0), tap(1), tap(2));
        let v = |k: u32| p.grid[k as usize] as i64;
        let (r00, r01, r10, r11) = (y0 + z0, y1 + z0, y0 + z1, y1 + z1);
        let sum = v(x0 + r00)
            + v(x1 + r00)
            + v(x0 + r01)
            + v(x1 + r01)
            + v(x0 + r10)
            + v(x1 + r10)
            + v(x0 + r11)
            + v(x1 + r11);
        // |V(centre)| ≤ k·r·s  ⇔  sum² ≤ 64·k²·r²·s²  ⇔  |sum| ≤ isqrt(64·k²·r²·s²), sum
        // being 8·V(centre); the cuts are k = 1/2, 1 and 2.
        let a = sum.unsigned_abs();
        let [c0, c1, c2] = p.cut[j];
        (a > c0) as usize + (a > c1) as usize + (a > c2) as usize
    }

    #[inline]
    fn weight(&self, t: &Tree, i: usize) -> u8 {
        self.w[t.band(i)]
    }

    /// Coefficient `i` became significant at `plane` with sign `neg` (its magnitude's top
    /// bit is `plane`).
    #[inline]
    fn mark(&mut self, t: &Tree, i: usize, neg: bool, plane: u8) {
        self.known[i] = ((neg as u8) << 7) | (plane + 1);
        let sign = if neg { -1 } else { 1 };
        let g = t.coords(i);
        let e = self.pred.ext;
        if self.pred.scale != 0 && g[0] < e[0] && g[1] < e[1] && g[2] < e[2] {
            let at = g[0] + e[0] * (g[1] + e[1] * g[2]);
            self.pred.inside.push([at as u32, i as u32]);
        }
        if let Some((_, pg)) = t.parent_at(t.band_at(g), g) {
            let u = t.upper(pg);
            self.kids[u] = self.kids[u].saturating_add(1);
            self.kid_sign[u] = self.kid_sign[u].saturating_add(sign);
        }
        let around = &mut self.around;
        let tag = (plane as u16 + 1) << 6;
        let sign = if neg { 0xF000 } else { 0x1000 };
        t.for_each_neighbour(i, g, |k| {
            let mut w = around[k];
            if w & 0x0FC0 != tag {
                w = (w & !0x0FF8) | tag;
            }
            // count + 1 and recent + 1 (each at most 6), the sign sum ± 1 in its top nibble.
            around[k] = (w + 9).wrapping_add(sign);
        });
    }

    /// Significance age of `i` at `plane`: 0 not significant, 1 significant at this plane,
    /// 2 at the plane above, 3 earlier.
    #[inline]
    fn age(&self, i: usize, plane: u8) -> usize {
        let s = self.sig(i);
        if s == 0 { 0 } else { (s - plane) as usize }.min(3)
    }

    /// (Plane at which coefficient `i` became significant) + 1; 0 = not significant.
    #[inline]
    fn sig(&self, i: usize) -> u8 {
        if self.known[i] == 0 {
            0
        } else {
            bits(self.mag(i))
        }
    }

    /// Significant children of coefficient `i` of band `j` at `g` (saturating at 255).
    #[inline]
    fn kids(&self, t: &Tree, j: usize, g: [usize; 3]) -> u8 {
        if j < 3 {
            0
        } else {
            self.kids[t.upper(g)]
        }
    }

    /// Band class: 0 low-pass, 1 finest level (subbands 0..3), 2 coarser.
    #[inline]
    fn class3(t: &Tree, b: usize) -> usize {
        if b == t.nb {
            0
        } else if b < 3 {
            1
        } else {
            2
        }
    }

    /// The significant ones of the six face neighbours of `i` within its band.
    #[inline]
    fn near(&self, i: usize, plane: u8) -> Near {
        let w = self.around[i];
        let count = (w & 7) as usize;
        let recent = if w & 0x0FC0 == (plane as u16 + 1) << 6 {
            (w >> 3 & 7) as usize
        } else {
            0
        };
        Near {
            count,
            score: 2 * count - recent,
            sign: (w as i16 >> 12) as i32,
        }
    }

    #[inline]
    fn score6(score: usize) -> usize {
        [0, 1, 2, 3, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5, 5, 5, 5][score]
    }

    #[inline]
    fn lip_ctx(&self, t: &Tree, i: usize, plane: u8) -> usize {
        let g = t.coords(i);
        let b = t.band_at(g);
        let p = t.parent_at(b, g);
        let class = if b == t.nb {
            0
        } else if p.is_none() {
            1
        } else if b < 3 {
            2
        } else {
            3
        };
        let ps = p.map_or(0, |(p, _)| self.age(p, plane));
        let k = (self.kids(t, b, g) as usize).min(2);
        let q = Self::score6(self.near(i, plane).score);
        LIP + (((class * 4 + ps) * 3 + k) * 6 + q) * 4 + self.far(t, b, g)
    }

    #[inline]
    fn offspring_ctx(&self, t: &Tree, c: usize, root_age: usize, sigs: usize, plane: u8) -> usize {
        let g = t.coords(c);
        let b = t.band_at(g);
        let fine = (b >= 3) as usize;
        let q = Self::score6(self.near(c, plane).score);
        OFFSPRING + (((fine * 4 + root_age) * 4 + sigs) * 6 + q) * 4 + self.far(t, b, g)
    }

    /// Face neighbours of the coefficient at `g` (in a subband `j ≥ 3`) in its band whose set
    /// of kind `bit` (1 type A, 2 type B) was found significant.
    #[inline]
    fn near_split(&self, t: &Tree, g: [usize; 3], bit: u8) -> usize {
        let mut ns = 0;
        t.for_each_neighbour_in(g, t.upper(g), t.up_strides(), |k| {
            ns += (self.split[k] & bit != 0) as usize
        });
        ns
    }

    #[inline]
    fn set_ctx(&self, t: &Tree, i: usize, type_b: bool, plane: u8) -> usize {
        let g = t.coords(i);
        let b = t.band_at(g);
        let coarse = (b >= if type_b { 9 } else { 6 }) as usize;
        let age = self.age(i, plane).min(2);
        let nc = self.near(i, plane).count;
        if type_b {
            let k = match self.kids(t, b, g) {
                0 => 0,
                1 | 2 => 1,
                _ => 2,
            };
            let ns = self.near_split(t, g, 2);
            SET_B
                + ((((coarse * 3 + age) * 3 + nc.min(2)) * 3 + k) * 5 + ns.min(4)) * 4
                + self.far(t, b, g)
        } else {
            let pp = t.parent_at(b, g).is_some_and(|(p, _)| self.known[p] != 0) as usize;
            let ns = self.near_split(t, g, 1);
            SET_A
                + ((((coarse * 3 + age) * 4 + nc.min(3)) * 2 + pp) * 5 + ns.min(4)) * 4
                + self.far(t, b, g)
        }
    }

    /// Marks the type-A (`bit` 1) or type-B (`bit` 2) set of coefficient `i` significant.
    #[inline]
    fn split(&mut self, t: &Tree, i: usize, bit: u8) {
        self.split[t.upper(t.coords(i))] |= bit;
    }

    #[inline]
    fn sign_ctx(&self, t: &Tree, i: usize) -> usize {
        let g = t.coords(i);
        let b = t.band_at(g);
        let ps = match t.parent_at(b, g).map(|(p, _)| self.known[p]) {
            None | Some(0) => 0,
            Some(k) => 1 + (k >> 7) as usize,
        };
        let nr = self.near(i, 0);
        let neg = (nr.count as i32 - nr.sign) / 2;
        let pos = nr.count as i32 - neg;
        let ns = (pos.min(2) * 3 + neg.min(2)) as usize;
        let kid_sign = if b < 3 { 0 } else { self.kid_sign[t.upper(g)] };
        let ks = match kid_sign {
            0 => 0,
            s if s > 0 => 1,
            _ => 2,
        };
        SIGN + ((Self::class3(t, b) * 3 + ps) * 9 + ns) * 3 + ks
    }

    #[inline]
    fn refine_ctx(&self, t: &Tree, i: usize, plane: u8) -> usize {
        let age = (self.sig(i) - plane - 1).min(3) as usize - 1;
        // The bit decides |c| ≥ cut; compare the known lower bounds of the neighbours.
        let low = |k: usize| {
            let lp = (self.known[k] & 0x7F) as u32 - 1;
            self.mag(k) >> lp << lp
        };
        let cut = low(i) | (1 << plane);
        let (mut above, mut below) = (0, 0);
        let g = t.coords(i);
        t.for_each_neighbour(i, g, |k| {
            if self.known[k] != 0 {
                if low(k) >= cut {
                    above += 1;
                } else {
                    below += 1;
                }
            }
        });
        REFINE + ((Self::class3(t, t.band_at(g)) * 3 + age) * 3 + above.min(2)) * 3 + below.min(2)
    }
}

/// The reconstruction of spec/SDV.md §13.8 of a coefficient of weighted magnitude `m` (bits
/// below the lowest known plane ignored), known state `k` ([`State::known`]) and weight `w`:
/// the midpoint of the interval its known bits leave.
#[inline]
fn midpoint(m: u32, k: u8, w: u8) -> i32 {
    if k == 0 {
        return 0;
    }
    let plane = (k & 0x7F) as u32 - 1;
    let w = w as u32;
    let base = ((m >> plane << plane) >> w) as i64;
    let m = if plane > w {
        base + (1i64 << (plane - w - 1))
    } else {
        base
    };
    let v = if k & 0x80 != 0 { -m } else { m };
    v.clamp(i32::MIN as i64, i32::MAX as i64) as i32
}

/// Bit length of `v` (0 for 0).
#[inline]
fn bits(v: u32) -> u8 {
    (32 - v.leading_zeros()) as u8
}

/// `⌊√v⌋`.
fn isqrt(v: u128) -> u128 {
    let mut x = (v as f64).sqrt() as u128;
    while x * x > v {
        x -= 1;
    }
    while (x + 1) * (x + 1) <= v {
        x += 1;
    }
    x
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
struct Passes<'a> {
    progress: Progress<'a>,
    stage: Stage,
    /// Fraction of the whole done when pass `k` ends, at `k`.
    ends: Vec<f64>,
}

impl<'a> Passes<'a> {
    /// Passes of work `work[k]` each (not all 0).
    fn new(progress: Progress<'a>, stage: Stage, work: &[f64]) -> Passes<'a> {
        let total: f64 = work.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let mut sum = 0.0;
        let ends = work
            .iter()
            .map(|w| {
                sum += w;
                sum / total
            })
            .collect();
        Passes {
            progress,
            stage,
            ends,
        }
    }

    /// Reports that `done` of `len` entries of pass `k` are visited.
    fn at(&self, k: usize, done: usize, len: usize) -> Result<()> {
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
    let rep = Passes::new(progress.part(0.3, 1.0), Stage::Coding, &work);
    let mut st = State::new(t, mag, weights, scale);
    sink.table(&st.ctx);
    let mut l = Lists::new(t);
    let mut passes = Vec::new();
    let sign_of = |i: usize| coeffs[i] < 0;
    for plane in (0..=top).rev() {
        let nn = plane as u32;
        let old = l.lsp.len();
        let k = passes.len();
        let len = l.lip.len() + l.lis.len();
        rep.at(k, 0, len)?;
        // Sorting pass: LIP.
        let mut keep = 0;
        for r in 0..l.lip.len() {
            if r % STEP == STEP - 1 {
                rep.at(k, r, len)?;
            }
            let i = l.lip[r] as usize;
            if plane >= st.weight(t, i) {
                let sig = (st.mag(i) >> nn) & 1 != 0;
                let c = st.lip_ctx(t, i, plane);
                sink.about(st.mag(i) == 0);
                sink.put(sig, &mut st.ctx[c]);
                if sig {
                    let neg = sign_of(i);
                    let c = st.sign_ctx(t, i);
                    sink.put(neg, &mut st.ctx[c]);
                    st.mark(t, i, neg, plane);
                    l.lsp.push(i as u32);
                    continue;
                }
            }
            l.lip[keep] = i as u32;
            keep += 1;
        }
        l.lip.truncate(keep);
        // Sorting pass: LIS.
        let lip_len = len - l.lis.len();
        let mut r = 0;
        while r < l.lis.len() {
            if r % STEP == STEP - 1 {
                rep.at(k, lip_len + r, lip_len + l.lis.len())?;
            }
            let e = l.lis[r];
            r += 1;
            let i = (e & !TYPE_B) as usize;
            let type_b = e & TYPE_B != 0;
            let sig = if type_b { gdesc[i] } else { desc[i] } > plane;
            let c = st.set_ctx(t, i, type_b, plane);
            sink.about(if type_b { gdesc[i] } else { desc[i] } == 0);
            sink.put(sig, &mut st.ctx[c]);
            if !sig {
                l.next_lis.push(e);
                continue;
            }
            let nk = t.children(i, &mut l.kids);
            if type_b {
                st.split(t, i, 2);
                l.lis.extend_from_slice(&l.kids[..nk]);
                continue;
            }
            st.split(t, i, 1);
            let psig = st.age(i, plane);
            let mut sigs = 0;
            for (ki, &cc) in l.kids[..nk].iter().enumerate() {
                let c = cc as usize;
                if plane >= st.weight(t, c) {
                    let s = (st.mag(c) >> nn) & 1 != 0;
                    let x = st.offspring_ctx(
                        t,
                        c,
                        psig,
                        if sigs == 0 && ki + 1 == nk {
                            3
                        } else {
                            sigs.min(2)
                        },
                        plane,
                    );
                    sink.about(st.mag(c) == 0);
                    sink.put(s, &mut st.ctx[x]);
                    if s {
                        sigs += 1;
                        let neg = sign_of(c);
                        let x = st.sign_ctx(t, c);
                        sink.put(neg, &mut st.ctx[x]);
                        st.mark(t, c, neg, plane);
                        l.lsp.push(cc);
                        continue;
                    }
                }
                l.lip.push(cc);
            }
            if t.band(i) >= 6 {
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
        // Refinement pass, beside the next plane's prediction.
        let k = passes.len();
        rep.at(k, 0, old)?;
        let mut refine = |st: &mut State| -> Result<()> {
            for (r, &e) in l.lsp[..old].iter().enumerate() {
                if r % STEP == STEP - 1 {
                    rep.at(k, r, old)?;
                }
                let i = e as usize;
                if plane < st.weight(t, i) {
                    continue;
                }
                let bit = (st.mag(i) >> nn) & 1 != 0;
                let c = st.refine_ctx(t, i, plane);
                sink.put(bit, &mut st.ctx[c]);
                st.known[i] = (st.known[i] & 0x80) | (plane + 1);
            }
            Ok(())
        };
        if plane > 0 {
            st.predict_beside(t, refine)?;
        } else {
            refine(&mut st)?;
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

/// The decoder: [`State`] (holding the known magnitude bits), lists and source.
struct Dec<'a, S: Source> {
    t: &'a Tree,
    st: State,
    l: Lists,
    src: &'a mut S,
    rep: Passes<'a>,
    /// The pass being decoded.
    pass: usize,
    /// The progress callback asked to stop (the passes then stop as at the end of the data).
    cancelled: bool,
}

impl<S: Source> Dec<'_, S> {
    /// Reports `done` of `len` entries of the current pass visited; `None` (and `cancelled`)
    /// when the callback asked to stop.
    fn at(&mut self, done: usize, len: usize) -> Option<()> {
        if self.rep.at(self.pass, done, len).is_err() {
            self.cancelled = true;
            return None;
        }
        Some(())
    }

    /// Significance (and sign) of a not yet significant coefficient; `None` to stop.
    #[inline]
    fn significance(&mut self, i: usize, ctx: usize, plane: u8) -> Option<bool> {
        let sig = self.src.get(&mut self.st.ctx[ctx])?;
        if sig {
            let c = self.st.sign_ctx(self.t, i);
            let neg = self.src.get(&mut self.st.ctx[c])?;
            self.st.mag[i] = (1u32 << plane) as i32;
            self.st.mark(self.t, i, neg, plane);
            self.l.lsp.push(i as u32);
        }
        Some(sig)
    }

    fn sorting(&mut self, plane: u8) -> Option<()> {
        let t = self.t;
        let len = self.l.lip.len() + self.l.lis.len();
        self.at(0, len)?;
        let mut keep = 0;
        for r in 0..self.l.lip.len() {
            if r % STEP == STEP - 1 {
                self.at(r, len)?;
            }
            let i = self.l.lip[r] as usize;
            if plane >= self.st.weight(t, i) {
                let c = self.st.lip_ctx(t, i, plane);
                if self.significance(i, c, plane)? {
                    continue;
                }
            }
            self.l.lip[keep] = i as u32;
            keep += 1;
        }
        self.l.lip.truncate(keep);
        let lip_len = len - self.l.lis.len();
        let mut r = 0;
        while r < self.l.lis.len() {
            if r % STEP == STEP - 1 {
                self.at(lip_len + r, lip_len + self.l.lis.len())?;
            }
            let e = self.l.lis[r];
            r += 1;
            let i = (e & !TYPE_B) as usize;
            let type_b = e & TYPE_B != 0;
            let c = self.st.set_ctx(t, i, type_b, plane);
            if !self.src.get(&mut self.st.ctx[c])? {
                self.l.next_lis.push(e);
                continue;
            }
            let mut kids = [0u32; 27];
            let nk = t.children(i, &mut kids);
            if type_b {
                self.st.split(t, i, 2);
                self.l.lis.extend_from_slice(&kids[..nk]);
                continue;
            }
            self.st.split(t, i, 1);
            let psig = self.st.age(i, plane);
            let mut sigs = 0;
            for (ki, &cc) in kids[..nk].iter().enumerate() {
                let c = cc as usize;
                if plane >= self.st.weight(t, c) {
                    let x = self.st.offspring_ctx(
                        t,
                        c,
                        psig,
                        if sigs == 0 && ki + 1 == nk {
                            3
                        } else {
                            sigs.min(2)
                        },
                        plane,
                    );
                    if self.significance(c, x, plane)? {
                        sigs += 1;
                        continue;
                    }
                }
                self.l.lip.push(cc);
            }
            if t.band(i) >= 6 {
                self.l.lis.push(i as u32 | TYPE_B);
            }
        }
        std::mem::swap(&mut self.l.lis, &mut self.l.next_lis);
        self.l.next_lis.clear();
        Some(())
    }

    /// The refinement pass of `plane` over the first `old` coefficients of the LSP; beside
    /// the next plane's prediction when `next` ([`State::predict_beside`]).
    fn refinement(&mut self, plane: u8, old: usize, next: bool) -> Option<()> {
        self.at(0, old)?;
        let Dec {
            t,
            st,
            l,
            src,
            rep,
            pass,
            cancelled,
        } = self;
        let (t, rep, pass) = (*t, &*rep, *pass);
        let mut refine = |st: &mut State| {
            for (r, &i) in l.lsp[..old].iter().enumerate() {
                if r % STEP == STEP - 1 && rep.at(pass, r, old).is_err() {
                    *cancelled = true;
                    return None;
                }
                let i = i as usize;
                if plane < st.weight(t, i) {
                    continue;
                }
                let c = st.refine_ctx(t, i, plane);
                if src.get(&mut st.ctx[c])? {
                    st.mag[i] |= (1u32 << plane) as i32;
                }
                st.known[i] = (st.known[i] & 0x80) | (plane + 1);
            }
            Some(())
        };
        if next {
            st.predict_beside(t, refine)
        } else {
            refine(st)
        }
    }

    /// Midpoint reconstruction of what is known (exact when every plane is known), in the
    /// magnitudes' own buffer: only the significant coefficients (the LSP) are non-zero.
    /// The arrays are read in order, a run of coefficients per task.
    fn reconstruct(self) -> Vec<i32> {
        const RUN: usize = 1 << 16;
        let Dec { t, mut st, .. } = self;
        let (known, w) = (&st.known, &st.w);
        st.mag
            .par_chunks_mut(RUN)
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
        st.mag
    }
}

/// The decoder (paper VI): passes in order until the data, `max_passes` or plane 0 ends,
/// reporting to `progress` by `work`, each pass's share of the work (its bytes, say); fails
/// only with [`Error::Cancelled`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn decode<S: Source>(
    t: &Tree,
    top: u8,
    weights: &[u8],
    scale: u32,
    src: &mut S,
    max_passes: usize,
    progress: Progress<'_>,
    work: &[f64],
) -> Result<Decoded> {
    progress.check()?;
    let mut d = Dec {
        t,
        st: State::new(t, filled(t.len(), 0), weights, scale),
        l: Lists::new(t),
        src,
        rep: Passes::new(progress, Stage::Decoding, work),
        pass: 0,
        cancelled: false,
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
                // The next plane's prediction is needed if its sorting pass will run.
                PassKind::Refinement => {
                    d.refinement(plane, old, plane > 0 && done + 1 < max_passes)
                }
            };
            if d.cancelled {
                return Err(Error::Cancelled);
            }
            if ok.is_none() {
                break 'planes;
            }
            d.src.end_pass();
            done += 1;
            d.pass = done;
        }
    }
    let bytes_used = d.src.bytes_used();
    progress.check()?;
    Ok(Decoded {
        coeffs: d.reconstruct(),
        bytes_used,
        passes_complete: done,
        complete: done == total,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn context_table_matches_the_spec() {
        // spec/SDV.md §13.6: the first index of each family, and the total.
        assert_eq!(
            [
                super::OFFSPRING,
                super::SET_A,
                super::SET_B,
                super::SIGN,
                super::REFINE
            ],
            [1152, 1920, 2880, 3960, 4203]
        );
        assert_eq!(super::CONTEXTS, 4284);
    }

    use super::*;

    #[test]
    fn reciprocal_divides_exactly() {
        let mut n = 0x9E37_79B9u32;
        for d in (1..3000u32).chain([65_535, 65_536, 1 << 20, (1 << 31) - 1, u32::MAX]) {
            let r = Reciprocal::new(d);
            for m in [0, 1, d - 1, d, d.wrapping_add(1), u32::MAX, u32::MAX - 1] {
                assert_eq!(r.div(m), m / d, "{m} / {d}");
            }
            for _ in 0..50 {
                n ^= n << 13;
                n ^= n >> 17;
                n ^= n << 5;
                assert_eq!(r.div(n), n / d, "{n} / {d}");
            }
        }
    }

    #[test]
    fn band_and_neighbours_follow_the_layout_regions() {
        for (dims, steps) in [
            ([37, 20, 29], 9),
            ([9, 7, 5], 3),
            ([16, 16, 16], 12),
            ([5, 3, 11], 4),
        ] {
            let l = Layout::new(dims, steps).unwrap();
            let t = Tree::new(&l).unwrap();
            let mut regions: Vec<_> = (0..l.len()).map(|j| l.subband(j)).collect();
            regions.push(l.lowpass());
            let region = |g: [usize; 3]| {
                let inside = |r: &crate::wavelet::layout::Region, g: [usize; 3]| {
                    (0..3).all(|a| g[a] >= r.start[a] && g[a] < r.start[a] + r.size[a])
                };
                let found: Vec<usize> = (0..regions.len())
                    .filter(|&j| inside(&regions[j], g))
                    .collect();
                assert_eq!(found.len(), 1, "{g:?} lies in regions {found:?}");
                found[0]
            };
            let strides = [1, dims[0], dims[0] * dims[1]];
            for i in 0..t.len() {
                let g = t.coords(i);
                let b = region(g);
                assert_eq!(t.band(i), b, "{dims:?} {g:?}");
                let mut want = Vec::new();
                for a in 0..3 {
                    for d in [-1isize, 1] {
                        let mut h = g;
                        let p = g[a] as isize + d;
                        if p < 0 || p as usize >= dims[a] {
                            continue;
                        }
                        h[a] = p as usize;
                        if region(h) == b {
                            want.push((i as isize + d * strides[a] as isize) as usize);
                        }
                    }
                }
                let mut got = Vec::new();
                t.for_each_neighbour(i, g, |k| got.push(k));
                assert_eq!(got, want, "{dims:?} {g:?}");
            }
        }
    }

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
                            assert_eq!(t.band(i), j);
                            match l.parent(j, [x, y, z]) {
                                None => assert_eq!(t.parent(i), None),
                                Some(p) => assert_eq!(
                                    t.parent(i),
                                    Some(t.index(l.subband(j + 3).start, p))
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
                                        assert_eq!(t.parent(c), Some(i));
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
            assert!(lis.iter().all(|&i| t.band(i as usize) >= 3));
        }
    }
}

/// Ideal cost per context on the real fixtures (run with `--ignored --nocapture`).
#[cfg(test)]
mod stats {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(Default)]
    struct Stats {
        by_addr: BTreeMap<usize, (u64, u64, f64)>,
        len: usize,
    }

    impl Sink for &mut Stats {
        fn put(&mut self, bit: bool, ctx: &mut Context) {
            let p0 = ctx.p0() as f64 / 32768.0;
            let cost = -(if bit { 1.0 - p0 } else { p0 }).log2();
            let e = self
                .by_addr
                .entry(ctx as *mut Context as usize)
                .or_default();
            e.0 += 1;
            e.1 += bit as u64;
            e.2 += cost;
            ctx.update(bit);
        }
        fn end_pass(&mut self) {}
        fn written(&self) -> usize {
            self.len
        }
        fn finish(self, _complete: bool) -> Vec<u8> {
            Vec::new()
        }
    }

    #[test]
    #[ignore]
    fn context_costs() {
        for (path, dims, steps) in [
            ("/work/fixtures/horse_208.i32", [100, 208, 175], 18),
            ("/work/fixtures/footbones_128.i32", [128, 47, 53], 15),
        ] {
            let Ok(bytes) = std::fs::read(path) else {
                continue;
            };
            let c: Vec<i32> = bytes
                .chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            let l = Layout::new(dims, steps).unwrap();
            let t = Tree::new(&l).unwrap();
            let w = vec![0u8; l.len() + 1];
            let mut s = Stats::default();
            encode(&t, &c, &w, 0, &mut s, usize::MAX, Progress::NONE).unwrap();
            let base = *s.by_addr.keys().next().unwrap();
            let sz = std::mem::size_of::<Context>();
            let total: f64 = s.by_addr.values().map(|v| v.2).sum();
            let real = encode(&t, &c, &w, 0, Encoder::new(), usize::MAX, Progress::NONE).unwrap();
            println!(
                "{path}: ideal {:.0} bytes, range coder {} bytes",
                total / 8.0,
                real.payload.len()
            );
            // The range coder comes within 0.5 % (plus segment flushes) of the ideal cost.
            let bound = total / 8.0 * 1.005 + 4.0 * real.passes.len() as f64;
            assert!((real.payload.len() as f64) < bound);
            let names = [
                (LIP, "lip"),
                (OFFSPRING, "offspring"),
                (SET_A, "set A"),
                (SET_B, "set B"),
                (SIGN, "sign"),
                (REFINE, "refine"),
                (CONTEXTS, ""),
            ];
            for k in 0..6 {
                let (mut n, mut cost) = (0u64, 0.0);
                for (a, v) in &s.by_addr {
                    let x = (a - base) / sz;
                    if x >= names[k].0 && x < names[k + 1].0 {
                        n += v.0;
                        cost += v.2;
                    }
                }
                println!(
                    "{:10} {n:8} decisions {:8.0} bytes {:.3} bits each",
                    names[k].1,
                    cost / 8.0,
                    cost / n as f64
                );
            }
            for (a, (n, ones, cost)) in &s.by_addr {
                if *n < 5000 {
                    continue;
                }
                println!(
                    "ctx {:3}: {n:8} decisions, {:.3} ones, {:9.0} bytes ({:.3} bits each)",
                    (a - base) / sz,
                    *ones as f64 / *n as f64,
                    cost / 8.0,
                    cost / *n as f64
                );
            }
        }
    }
}

/// Per pass, arithmetic against raw+deflate bytes and where the arithmetic bits go, for the
/// coefficients of real `.sdv` files named in `SDV_FILES` (comma separated), with the files'
/// own weights (run with `--ignored --nocapture`).
#[cfg(test)]
mod report {
    use super::*;

    /// Ideal cost per family and pass.
    struct Fam {
        ctx0: usize,
        cur: [f64; 6],
        per_pass: Vec<[f64; 6]>,
        zero: bool,
        zero_cost: f64,
        count: [u64; 6],
        cost: [f64; 6],
    }

    impl Sink for &mut Fam {
        fn put(&mut self, bit: bool, ctx: &mut Context) {
            let p0 = ctx.p0() as f64 / 32768.0;
            let cost = -(if bit { 1.0 - p0 } else { p0 }).log2();
            let x = (ctx as *mut Context as usize - self.ctx0) / std::mem::size_of::<Context>();
            let f = [OFFSPRING, SET_A, SET_B, SIGN, REFINE, CONTEXTS]
                .iter()
                .position(|&s| x < s)
                .unwrap();
            self.cur[f] += cost;
            self.count[f] += 1;
            self.cost[f] += cost;
            if self.zero {
                self.zero_cost += cost;
            }
            self.zero = false;
            ctx.update(bit);
        }
        fn about(&mut self, zero: bool) {
            self.zero = zero;
        }
        fn end_pass(&mut self) {
            self.per_pass.push(self.cur);
            self.cur = [0.0; 6];
        }
        fn written(&self) -> usize {
            0
        }
        fn finish(self, _complete: bool) -> Vec<u8> {
            Vec::new()
        }
        fn table(&mut self, ctx: &[Context]) {
            self.ctx0 = ctx.as_ptr() as usize;
        }
    }

    /// The coefficients, weights and scale `sdv encode MESH --resolution N` codes.
    fn mesh_coefficients(path: &str, res: usize) -> (Vec<i32>, Layout, Vec<u8>, u32) {
        use crate::codec::{mesh_volume, transform, EncodeOptions, MAX_LEVELS};
        let mesh = crate::mesh::read(std::path::Path::new(path)).unwrap();
        let opts = EncodeOptions {
            sizing: crate::volume::Sizing::Resolution(res),
            ..EncodeOptions::default()
        };
        let (vol, _, o) = mesh_volume(&mesh, &opts).unwrap();
        let dims = vol.grid.dims;
        let l = Layout::new(dims, Layout::default_steps(dims, 2, MAX_LEVELS)).unwrap();
        let (c, _) = transform(&vol, &l, o.quant * vol.grid.h, o.threshold);
        let w = o.weighting.shifts(&l);
        (c, l, w, (1.0 / o.quant).round() as u32)
    }

    /// `SDV_MESHES=path:resolution,...`: per pass, arithmetic against raw+deflate bytes.
    #[test]
    #[ignore]
    fn sdv_files() {
        let Ok(list) = std::env::var("SDV_MESHES") else {
            return;
        };
        let brief = std::env::var("SDV_BRIEF").is_ok();
        for item in list.split(',') {
            let (path, res) = item.split_once(':').unwrap();
            let (c, l, w, scale) = mesh_coefficients(path, res.parse().unwrap());
            let td = 0.0;
            let opts = |entropy| crate::coder::CoderOptions {
                entropy,
                weights: w.clone(),
                max_bytes: None,
                scale,
            };
            let a = crate::coder::encode(&c, &l, &opts(crate::coder::Entropy::Arithmetic)).unwrap();
            let z = crate::coder::encode(&c, &l, &opts(crate::coder::Entropy::RawDeflate)).unwrap();
            let t = Tree::new(&l).unwrap();
            // Family costs: a context table whose address the sink can see.
            let mut fam = Fam {
                ctx0: 0,
                cur: [0.0; 6],
                per_pass: Vec::new(),
                zero: false,
                zero_cost: 0.0,
                count: [0; 6],
                cost: [0.0; 6],
            };
            encode(&t, &c, &w, scale, &mut fam, usize::MAX, Progress::NONE).unwrap();
            let t1 = std::time::Instant::now();
            let dd = crate::coder::decode(
                &a.payload,
                &a.ends(),
                &l,
                a.top_plane,
                &w,
                scale,
                crate::coder::Entropy::Arithmetic,
                None,
            )
            .unwrap();
            let td2 = t1.elapsed().as_secs_f64();
            assert_eq!(dd.coeffs, c);
            println!(
                "{path}: file decode {td:.3} s, re-encoded decode {td2:.3} s; {} vs {} bytes ({:.1} %)",
                a.payload.len(),
                z.payload.len(),
                100.0 * (1.0 - a.payload.len() as f64 / z.payload.len() as f64)
            );
            println!("pass pl k   arith     raw  saved | lip  off  setA setB sign refine (bytes in pass)");
            let mut worst = f64::MAX;
            let mut prev = 0;
            for (k, (pa, pz)) in a.passes.iter().zip(&z.passes).enumerate() {
                let r = 100.0 * (1.0 - pa.end as f64 / pz.end.max(1) as f64);
                if pz.end > 0 {
                    worst = worst.min(r);
                }
                let f = fam.per_pass.get(k).copied().unwrap_or_default();
                if brief && k + 6 < a.passes.len() {
                    prev = pa.end;
                    continue;
                }
                println!(
                    "{k:3} {:3} {} {:7} {:7} {r:5.1} | {:5.0} {:5.0} {:5.0} {:5.0} {:5.0} {:5.0} ({})",
                    pa.plane,
                    if pa.kind == PassKind::Sorting { "S" } else { "R" },
                    pa.end,
                    pz.end,
                    f[0] / 8.0,
                    f[1] / 8.0,
                    f[2] / 8.0,
                    f[3] / 8.0,
                    f[4] / 8.0,
                    f[5] / 8.0,
                    pa.end - prev
                );
                prev = pa.end;
            }
            println!("worst saving {worst:.1} %");
            println!(
                "decisions about zero coefficients and all-zero sets cost {:.0} bytes",
                fam.zero_cost / 8.0
            );
            for (k, name) in ["lip", "offspring", "set A", "set B", "sign", "refine"]
                .iter()
                .enumerate()
            {
                println!(
                    "{name:10} {:9} decisions {:8.0} bytes {:.3} bits each",
                    fam.count[k],
                    fam.cost[k] / 8.0,
                    fam.cost[k] / fam.count[k].max(1) as f64
                );
            }
        }
    }
}
