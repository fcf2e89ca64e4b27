//! The distance prediction (spec/SDV.md §13.6a, decoder-side inference): the class `P(i)`
//! of the contexts from the distance volume both sides reconstruct after each sorting pass.

use super::contexts::State;
use super::tree::Tree;
use crate::volume::filled;
use crate::wavelet::lifting;

/// `V` of spec/SDV.md §13.6a for the current plane.
pub(super) struct Prediction {
    /// Quantisation steps per cell (0: no prediction, every class 0).
    pub(super) scale: u32,
    /// The reconstruction of the low-pass block after the first three steps (of the whole
    /// grid when there are fewer), x-fastest.
    pub(super) grid: Vec<i32>,
    /// That block's extent, and the steps before it over three (1, or 0 when there are
    /// fewer than three steps).
    pub(super) ext: [usize; 3],
    pub(super) level: usize,
    /// The significant coefficients inside it (the only ones that reach `grid`): index in
    /// `grid` and coefficient index, added by [`State::mark`].
    pub(super) inside: Vec<[u32; 2]>,
    /// Scratch: `inside`'s grid indices and values when `V` is rebuilt.
    pub(super) values: Vec<(u32, i32)>,
    /// Per subband: the largest `A = |8·V(centre)|` of class 0, of class ≤ 1 and of class ≤ 2
    /// (the integer square roots of a quarter of `64·r²·s²`, of it and of four times it).
    pub(super) cut: Vec<[u64; 3]>,
    /// Per subband and axis, per position in the subband: the two samples of `V` on either
    /// side of the basis function's centre (the same one twice where the centre is a sample),
    /// as offsets into `grid` (the coordinate times the axis' stride).
    pub(super) taps: Vec<[Vec<[u32; 2]>; 3]>,
}

impl Prediction {
    /// The prediction for `t` at `scale` quantisation steps per cell, before any plane: the
    /// class cuts and the tap tables, which depend only on the layout (empty when `scale` is
    /// 0: no prediction).
    pub(super) fn new(t: &Tree, scale: u32) -> Prediction {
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
/// `⌊√v⌋`.
pub(super) fn isqrt(v: u128) -> u128 {
    let mut x = (v as f64).sqrt() as u128;
    while x * x > v {
        x -= 1;
    }
    while (x + 1) * (x + 1) <= v {
        x += 1;
    }
    x
}

impl Prediction {
    /// Bytes held.
    pub(super) fn memory(&self) -> usize {
        4 * self.grid.capacity()
            + 8 * (self.inside.capacity() + self.values.capacity())
            + 24 * self.cut.capacity()
            + (self.taps.iter().flatten())
                .map(|v| 8 * v.capacity())
                .sum::<usize>()
    }
}

impl State {
    /// Decoder-side inference (spec/SDV.md §13.6a): the distance volume both sides can
    /// reconstruct predicts which coefficients the thresholding zeroed (paper V.B:
    /// `|d(centre)| > r·h`). `V` starts at 0; after the sorting pass of a plane, the values
    /// known then are scattered into the low-pass block after the first three steps, whose
    /// inverse runs on another thread beside `pass` (that plane's refinement pass, which does
    /// not read `V`); the next plane's sorting pass classes coefficients from it on demand
    /// ([`State::far`]).
    pub(super) fn predict_beside<R: Send>(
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
    pub(super) fn far(&self, t: &Tree, j: usize, g: [usize; 3]) -> usize {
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
}
