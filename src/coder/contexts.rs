//! The contexts of the decisions (spec/SDV.md §13.5–13.6) and the per-coefficient state
//! (§13.3) they are computed from, shared by the encoder and the decoder.

use super::prediction::Prediction;
use super::range::Context;
use super::tree::Tree;
use crate::volume::filled;

// Context indices (every context starts at `Context::INIT`). Significance and set decisions
// are split four ways by the distance prediction ([`State::far`]).
pub(super) const LIP: usize = 0;
pub(super) const OFFSPRING: usize = LIP + 4 * 4 * 3 * 6 * 4;
pub(super) const SET_A: usize = OFFSPRING + 2 * 4 * 4 * 6 * 4;
pub(super) const SET_B: usize = SET_A + 2 * 3 * 4 * 2 * 5 * 4;
pub(super) const SIGN: usize = SET_B + 2 * 3 * 3 * 3 * 5 * 4;
pub(super) const REFINE: usize = SIGN + 3 * 3 * 9 * 3;
/// Number of contexts (spec/SDV.md §13.6).
pub const CONTEXTS: usize = REFINE + 3 * 3 * 3 * 3;
/// Per-coefficient coding state shared by encoder and decoder.
pub(super) struct State {
    /// Weighted magnitudes, each `u32` held as the `i32` of the same bits (so that the
    /// decoder reconstructs in place, `resume::reconstruct_in_place`): the encoder's exact
    /// ones, the decoder's known bits. The top bit of a significant coefficient's is the
    /// plane at which it became significant, in both.
    pub(super) mag: Vec<i32>,
    /// 0 = not significant, else bit 7 = negative and bits 0..6 = (lowest known plane) + 1.
    pub(super) known: Vec<u8>,
    /// Per coefficient of the block of [`Tree::upper`] (the only ones with children):
    /// significant children, saturating at 255;
    pub(super) kids: Vec<u8>,
    /// the sum of their signs (+1 positive, −1 negative), saturating;
    pub(super) kid_sign: Vec<i8>,
    /// bit 1 once the coefficient's type-A set was found significant, bit 2 its type-B set.
    pub(super) split: Vec<u8>,
    /// The significant in-band face neighbours, counted by [`State::mark`] as they become
    /// significant: bits 0..3 their count, 3..6 how many of them at plane `tag − 1`, 6..12
    /// `tag`, 12..16 the sum of their signs (+1 positive, −1 negative) in two's complement.
    pub(super) around: Vec<u16>,
    /// The distance prediction of the current plane ([`State::predict_beside`]).
    pub(super) pred: Prediction,
    pub(super) ctx: Vec<Context>,
    pub(super) w: Vec<u8>,
}
/// What the face neighbours of a coefficient say.
#[derive(Clone, Copy)]
pub(super) struct Near {
    /// Significant neighbours.
    pub(super) count: usize,
    /// Σ over significant neighbours of 1 (significant at the current plane) or 2 (earlier).
    pub(super) score: usize,
    /// Σ of their signs, +1 positive, −1 negative.
    pub(super) sign: i32,
}
impl State {
    pub(super) fn new(t: &Tree, mag: Vec<i32>, weights: &[u8], scale: u32) -> State {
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

    /// Bytes held (the distance prediction's included).
    pub(super) fn memory(&self) -> usize {
        4 * self.mag.capacity()
            + self.known.capacity()
            + self.kids.capacity()
            + self.kid_sign.capacity()
            + self.split.capacity()
            + 2 * self.around.capacity()
            + self.ctx.capacity() * std::mem::size_of::<Context>()
            + self.w.capacity()
            + self.pred.memory()
    }

    /// Weighted magnitude of coefficient `i` ([`State::mag`]).
    #[inline]
    pub(super) fn mag(&self, i: usize) -> u32 {
        self.mag[i] as u32
    }

    /// The reconstruction of coefficient `i` (spec/SDV.md §13.8, [`midpoint`]).
    #[inline]
    pub(super) fn value(&self, t: &Tree, i: usize) -> i32 {
        midpoint(self.mag(i), self.known[i], self.weight(t, i))
    }

    #[inline]
    pub(super) fn weight(&self, t: &Tree, i: usize) -> u8 {
        self.w[t.band(i)]
    }

    /// Coefficient `i` became significant at `plane` with sign `neg` (its magnitude's top
    /// bit is `plane`).
    #[inline]
    pub(super) fn mark(&mut self, t: &Tree, i: usize, neg: bool, plane: u8) {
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
    pub(super) fn age(&self, i: usize, plane: u8) -> usize {
        let s = self.sig(i);
        if s == 0 { 0 } else { (s - plane) as usize }.min(3)
    }

    /// (Plane at which coefficient `i` became significant) + 1; 0 = not significant.
    #[inline]
    pub(super) fn sig(&self, i: usize) -> u8 {
        if self.known[i] == 0 {
            0
        } else {
            bits(self.mag(i))
        }
    }

    /// Significant children of coefficient `i` of band `j` at `g` (saturating at 255).
    #[inline]
    pub(super) fn kids(&self, t: &Tree, j: usize, g: [usize; 3]) -> u8 {
        if j < 3 {
            0
        } else {
            self.kids[t.upper(g)]
        }
    }

    /// Band class: 0 low-pass, 1 finest level (subbands 0..3), 2 coarser.
    #[inline]
    pub(super) fn class3(t: &Tree, b: usize) -> usize {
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
    pub(super) fn near(&self, i: usize, plane: u8) -> Near {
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
    pub(super) fn score6(score: usize) -> usize {
        [0, 1, 2, 3, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5, 5, 5, 5][score]
    }

    #[inline]
    pub(super) fn lip_ctx(&self, t: &Tree, i: usize, plane: u8) -> usize {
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
    pub(super) fn offspring_ctx(
        &self,
        t: &Tree,
        c: usize,
        root_age: usize,
        sigs: usize,
        plane: u8,
    ) -> usize {
        let g = t.coords(c);
        let b = t.band_at(g);
        let fine = (b >= 3) as usize;
        let q = Self::score6(self.near(c, plane).score);
        OFFSPRING + (((fine * 4 + root_age) * 4 + sigs) * 6 + q) * 4 + self.far(t, b, g)
    }

    /// Face neighbours of the coefficient at `g` (in a subband `j ≥ 3`) in its band whose set
    /// of kind `bit` (1 type A, 2 type B) was found significant.
    #[inline]
    pub(super) fn near_split(&self, t: &Tree, g: [usize; 3], bit: u8) -> usize {
        let mut ns = 0;
        t.for_each_neighbour_in(g, t.upper(g), t.up_strides(), |k| {
            ns += (self.split[k] & bit != 0) as usize
        });
        ns
    }

    #[inline]
    pub(super) fn set_ctx(&self, t: &Tree, i: usize, type_b: bool, plane: u8) -> usize {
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
    pub(super) fn split(&mut self, t: &Tree, i: usize, bit: u8) {
        self.split[t.upper(t.coords(i))] |= bit;
    }

    #[inline]
    pub(super) fn sign_ctx(&self, t: &Tree, i: usize) -> usize {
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
    pub(super) fn refine_ctx(&self, t: &Tree, i: usize, plane: u8) -> usize {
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
pub(super) fn midpoint(m: u32, k: u8, w: u8) -> i32 {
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
pub(super) fn bits(v: u32) -> u8 {
    (32 - v.leading_zeros()) as u8
}

#[cfg(test)]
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
}
