//! The subband layout (paper V.A, Fig. 4): one subband per lifting step, axes cycling
//! x, y, z, packed in place (Mallat order) in the coefficient volume.
//!
//! Before step `j` (0 = the first, finest step) the current low-pass block occupies
//! `[0, e_j[0]) × [0, e_j[1]) × [0, e_j[2])`. Step `j` splits axis `a = j % 3` of that block:
//! the low half `[0, ceil(e_j[a]/2))` stays in front, the high half — subband `j` — goes to
//! `[ceil(e_j[a]/2), e_j[a])`. The block after the last step is the low-pass block.
//!
//! Zerotree hierarchy (paper Fig. 6 in 3D): a coefficient of subband `j ≥ 3` at local position
//! `p` has its children in subband `j − 3` (same axis), at local positions `2p` and `2p + 1`
//! along each axis; where a subband has an odd leftover, its last coefficient along that axis
//! also adopts the leftover child. Formally, child `c` has parent `min(c / 2, size_j − 1)` per
//! axis. The three coarsest subbands and the low-pass block are the roots.

use crate::{Error, Result};

/// An axis-aligned box of coefficients: `start` and `size` per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// First coefficient, per axis.
    pub start: [usize; 3],
    /// Extent, per axis.
    pub size: [usize; 3],
}

impl Region {
    /// Number of coefficients in the region.
    pub fn len(&self) -> usize {
        self.size[0] * self.size[1] * self.size[2]
    }
    /// True when the region holds nothing.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One lifting step: the axis it filters and the extent of the low-pass block it splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    /// The axis it filters (0 x, 1 y, 2 z).
    pub axis: usize,
    /// The low-pass block it splits.
    pub extent: [usize; 3],
}

/// Every step of a transform of a volume of `dims` samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Samples of the volume along x, y and z.
    pub dims: [usize; 3],
    /// The steps, finest first.
    pub steps: Vec<Step>,
}

/// Smallest extent an axis may have when a step splits it.
pub const MIN_SPLIT: usize = 2;

impl Layout {
    /// The layout of `steps` steps on a volume of `dims`; an error if a step would split an
    /// axis shorter than [`MIN_SPLIT`].
    pub fn new(dims: [usize; 3], steps: usize) -> Result<Layout> {
        let mut e = dims;
        let mut out = Vec::with_capacity(steps);
        for j in 0..steps {
            let axis = j % 3;
            if e[axis] < MIN_SPLIT {
                return Err(Error::invalid(format!(
                    "{steps} lifting steps do not fit a {}x{}x{} grid: step {j} would split an \
                     axis of {} samples",
                    dims[0], dims[1], dims[2], e[axis]
                )));
            }
            out.push(Step { axis, extent: e });
            e[axis] = e[axis].div_ceil(2);
        }
        Ok(Layout { dims, steps: out })
    }

    /// The largest multiple of three steps (at most `max_levels` levels) after which every
    /// axis of the low-pass block still has at least `min_low` samples.
    pub fn default_steps(dims: [usize; 3], min_low: usize, max_levels: usize) -> usize {
        let mut e = dims;
        let mut levels = 0;
        while levels < max_levels {
            let next = e.map(|n| n.div_ceil(2));
            if e.iter().any(|&n| n < MIN_SPLIT) || next.iter().any(|&n| n < min_low) {
                break;
            }
            e = next;
            levels += 1;
        }
        3 * levels
    }

    /// Number of steps (and of subbands).
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// True when there are no steps: the whole volume is the low-pass block.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Extent of the low-pass block after the first `j` steps.
    pub fn extent_after(&self, j: usize) -> [usize; 3] {
        if j == 0 {
            return self.dims;
        }
        let s = self.steps[j - 1];
        let mut e = s.extent;
        e[s.axis] = e[s.axis].div_ceil(2);
        e
    }

    /// How many of the first `j` steps filtered each axis: the block before step `j` samples
    /// axis `a` every `2^steps_before(j)[a]` full-resolution samples.
    pub fn steps_before(&self, j: usize) -> [usize; 3] {
        let mut n = [0; 3];
        for s in &self.steps[..j] {
            n[s.axis] += 1;
        }
        n
    }

    /// Subband `j`: where step `j` puts its high-pass coefficients.
    pub fn subband(&self, j: usize) -> Region {
        let s = self.steps[j];
        let a = s.axis;
        let mut start = [0; 3];
        let mut size = s.extent;
        start[a] = s.extent[a].div_ceil(2);
        size[a] = s.extent[a] / 2;
        Region { start, size }
    }

    /// The low-pass block left after every step.
    pub fn lowpass(&self) -> Region {
        Region {
            start: [0; 3],
            size: self.extent_after(self.len()),
        }
    }

    /// The children of the coefficient at local position `p` of subband `j`: a region of
    /// subband `j − 3` in local coordinates, or `None` when `j < 3`.
    pub fn children(&self, j: usize, p: [usize; 3]) -> Option<Region> {
        if j < 3 {
            return None;
        }
        let me = self.subband(j).size;
        let kid = self.subband(j - 3).size;
        let mut start = [0; 3];
        let mut size = [0; 3];
        for a in 0..3 {
            start[a] = 2 * p[a];
            let end = if p[a] + 1 == me[a] {
                kid[a]
            } else {
                (2 * p[a] + 2).min(kid[a])
            };
            size[a] = end - start[a];
        }
        Some(Region { start, size })
    }

    /// The parent of the coefficient at local position `c` of subband `j`: its local position
    /// in subband `j + 3`, or `None` for the three coarsest subbands.
    pub fn parent(&self, j: usize, c: [usize; 3]) -> Option<[usize; 3]> {
        if j + 3 >= self.len() {
            return None;
        }
        let up = self.subband(j + 3).size;
        Some([0, 1, 2].map(|a| (c[a] / 2).min(up[a] - 1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subbands_and_lowpass_tile_the_volume() {
        for dims in [
            [7, 5, 9],
            [96, 208, 173],
            [2, 2, 2],
            [16, 16, 16],
            [3, 17, 4],
        ] {
            let steps = Layout::default_steps(dims, 2, 8);
            let l = Layout::new(dims, steps).unwrap();
            let mut owner = vec![0u8; dims[0] * dims[1] * dims[2]];
            let mut mark = |r: Region| {
                for z in 0..r.size[2] {
                    for y in 0..r.size[1] {
                        for x in 0..r.size[0] {
                            let (i, j, k) = (r.start[0] + x, r.start[1] + y, r.start[2] + z);
                            owner[i + dims[0] * (j + dims[1] * k)] += 1;
                        }
                    }
                }
            };
            for j in 0..l.len() {
                mark(l.subband(j));
            }
            mark(l.lowpass());
            assert!(owner.iter().all(|&c| c == 1), "{dims:?}");
        }
    }

    #[test]
    fn parents_and_children_agree() {
        let l = Layout::new([37, 20, 29], 9).unwrap();
        for j in 3..l.len() {
            let me = l.subband(j).size;
            let kid = l.subband(j - 3).size;
            let mut count = vec![0u8; kid[0] * kid[1] * kid[2]];
            for z in 0..me[2] {
                for y in 0..me[1] {
                    for x in 0..me[0] {
                        let r = l.children(j, [x, y, z]).unwrap();
                        assert!(!r.is_empty());
                        for cz in r.start[2]..r.start[2] + r.size[2] {
                            for cy in r.start[1]..r.start[1] + r.size[1] {
                                for cx in r.start[0]..r.start[0] + r.size[0] {
                                    assert_eq!(l.parent(j - 3, [cx, cy, cz]), Some([x, y, z]));
                                    count[cx + kid[0] * (cy + kid[1] * cz)] += 1;
                                }
                            }
                        }
                    }
                }
            }
            assert!(count.iter().all(|&c| c == 1));
        }
    }

    #[test]
    fn too_many_steps_is_an_error() {
        assert!(Layout::new([4, 4, 4], 9).is_err());
        assert!(Layout::new([4, 4, 4], 6).is_ok());
    }
}
