//! The coefficient tree (spec/SDV.md §12): bands, face neighbours, parents and children
//! of every coefficient of a [`Layout`], by flat index.

use crate::threshold;
use crate::wavelet::Layout;
use crate::{Error, Result};

#[derive(Clone, Copy, Debug)]
pub(super) struct Band {
    pub(super) start: [usize; 3],
    pub(super) size: [usize; 3],
}

/// Division of 32-bit numbers by a fixed divisor `d > 0`: `⌊n·⌈2^64/d⌉ / 2^64⌋ = ⌊n/d⌋`
/// for every 32-bit `n`.
#[derive(Clone, Copy)]
pub(super) struct Reciprocal(u128);

impl Reciprocal {
    pub(super) fn new(d: u32) -> Reciprocal {
        Reciprocal((1u128 << 64).div_ceil(d.max(1) as u128))
    }

    #[inline]
    pub(super) fn div(self, n: u32) -> u32 {
        ((self.0 * n as u128) >> 64) as u32
    }
}

/// The hierarchy of a layout: the band and in-band neighbours of every coefficient follow
/// from three small tables, one entry per position along each axis ([`Tree::first_high`]).
pub(crate) struct Tree {
    pub(super) dims: [usize; 3],
    /// Division by `dims[0]` and by `dims[1]`.
    pub(super) per_row: Reciprocal,
    pub(super) per_plane: Reciprocal,
    /// Subbands `0..nb`.
    pub(super) bands: Vec<Band>,
    /// The low-pass block.
    pub(super) low: Band,
    pub(super) nb: usize,
    /// Per axis `a` and position `p` along it: the first step on axis `a` whose high half
    /// holds `p` (`nb` if none does). Each step shrinks only its own axis, so the
    /// coefficient at `g` belongs to the band of the first step that puts it in a high half:
    /// the least of the three entries ([`Tree::band_at`]).
    pub(super) first_high: [Vec<u8>; 3],
    /// The layout (for the inverse transform of the distance prediction).
    pub(super) layout: Layout,
    /// Per subband: the steps before it on each axis (`Layout::steps_before`) and its axis.
    pub(super) shift: Vec<([usize; 3], usize)>,
    /// Per subband: the squared radius of its support's bounding sphere, in samples².
    pub(super) rad2: Vec<u64>,
    /// Extent of the block left after the first three steps: every coefficient with
    /// children lies in it ([`Tree::upper`]).
    pub(super) up: [usize; 3],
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
    pub(super) fn coords(&self, i: usize) -> [usize; 3] {
        let i = i as u32;
        let row = self.per_row.div(i);
        let z = self.per_plane.div(row);
        let x = i - row * self.dims[0] as u32;
        let y = row - z * self.dims[1] as u32;
        [x as usize, y as usize, z as usize]
    }

    /// Band of the coefficient at `g`: subband index, or `nb` for the low-pass block.
    #[inline]
    pub(super) fn band_at(&self, g: [usize; 3]) -> usize {
        let f = &self.first_high;
        f[0][g[0]].min(f[1][g[1]]).min(f[2][g[2]]) as usize
    }

    /// Band of coefficient `i` ([`Tree::band_at`]).
    #[inline]
    pub(super) fn band(&self, i: usize) -> usize {
        self.band_at(self.coords(i))
    }

    /// Bytes held by the tables.
    pub(super) fn memory(&self) -> usize {
        self.first_high.iter().map(Vec::capacity).sum::<usize>()
            + self.bands.capacity() * std::mem::size_of::<Band>()
            + self.shift.capacity() * 32
            + self.rad2.capacity() * 8
    }

    pub(crate) fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// Calls `f` with each face neighbour inside its band of the coefficient at `g` (index
    /// `i`), as an index `at ± offs[a]` (`at`, `offs`: `i` and the strides of the volume or
    /// of another array). A neighbour along axis `a` shares the band when the least of the
    /// three [`Tree::first_high`] entries is unchanged by the step along `a`.
    #[inline]
    pub(super) fn for_each_neighbour_in(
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
    pub(super) fn for_each_neighbour(&self, i: usize, g: [usize; 3], f: impl FnMut(usize)) {
        let offs = [1, self.dims[0], self.dims[0] * self.dims[1]];
        self.for_each_neighbour_in(g, i, offs, f);
    }

    /// The parent of the coefficient of band `j` at `g` (follows `Layout::parent`): for
    /// subbands `j < nb − 3` the coefficient at half its position in subband `j + 3`, clamped
    /// to that subband; its index and position.
    #[inline]
    pub(super) fn parent_at(&self, j: usize, g: [usize; 3]) -> Option<(usize, [usize; 3])> {
        let up = *self.bands.get(j + 3)?;
        let start = self.bands[j].start;
        let p = |a: usize| up.start[a] + ((g[a] - start[a]) / 2).min(up.size[a] - 1);
        let pg = [p(0), p(1), p(2)];
        Some((self.index([0; 3], pg), pg))
    }

    /// The parent of coefficient `i` ([`Tree::parent_at`]).
    #[cfg(test)]
    pub(super) fn parent(&self, i: usize) -> Option<usize> {
        self.parent_at(self.band(i), self.coords(i)).map(|(p, _)| p)
    }

    /// Index in the block of extent `up` of a coefficient there (one of subband 3 or coarser,
    /// or of the low-pass block), at `g`.
    #[inline]
    pub(super) fn upper(&self, g: [usize; 3]) -> usize {
        g[0] + self.up[0] * (g[1] + self.up[1] * g[2])
    }

    /// Strides of the block of extent `up`.
    #[inline]
    pub(super) fn up_strides(&self) -> [usize; 3] {
        [1, self.up[0], self.up[0] * self.up[1]]
    }

    #[inline]
    pub(super) fn index(&self, start: [usize; 3], p: [usize; 3]) -> usize {
        let (x, y, z) = (start[0] + p[0], start[1] + p[1], start[2] + p[2]);
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    pub(super) fn indices(&self, b: Band, out: &mut Vec<u32>) {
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
    pub(super) fn children(&self, i: usize, out: &mut [u32; 27]) -> usize {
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
    pub(super) fn roots(&self) -> (Vec<u32>, Vec<u32>) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wavelet::Layout;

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
