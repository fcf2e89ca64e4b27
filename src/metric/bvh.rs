//! A bounding-volume hierarchy over a mesh's triangles for exact closest-point queries
//! (the `d(x, Y)` of paper III.A, eq. (2); also usable for the zero set of IV.C).
//!
//! Built top-down with a binned surface-area heuristic into a flat node array; leaves hold a few
//! triangles. A query descends nearer child first and prunes every box farther than the best
//! triangle found so far, so the answer is the same as a scan over all triangles.

use crate::geometry::{closest_point_triangle, dist2, widen, Feature, V3};
use crate::{Error, Mesh, Result};

/// Leaves with at most this many triangles are never split further.
const LEAF_SIZE: usize = 4;
/// A node with more triangles than this is split even when the heuristic prefers a leaf.
const MAX_LEAF_SIZE: usize = 16;
/// Number of centroid bins the heuristic evaluates per split.
const BINS: usize = 16;

/// The closest point on a mesh to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Squared distance from the query point to `point`.
    pub dist2: f64,
    /// The closest point on the surface.
    pub point: V3,
    /// Index of the triangle it lies on, into `Mesh::triangles`.
    pub triangle: u32,
    /// The triangle's face, edge or vertex that holds `point`.
    pub feature: Feature,
}

impl Closest {
    /// Distance from the query point to [`Closest::point`].
    pub fn dist(&self) -> f64 {
        self.dist2.sqrt()
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: V3,
    hi: V3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };

    fn grow(&mut self, other: &Aabb) {
        for a in 0..3 {
            self.lo[a] = self.lo[a].min(other.lo[a]);
            self.hi[a] = self.hi[a].max(other.hi[a]);
        }
    }

    fn grow_point(&mut self, p: V3) {
        for (a, &x) in p.iter().enumerate() {
            self.lo[a] = self.lo[a].min(x);
            self.hi[a] = self.hi[a].max(x);
        }
    }

    /// Half the surface area (0 for an empty box).
    fn half_area(&self) -> f64 {
        let e = [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ];
        if e.iter().any(|&x| x.is_nan() || x < 0.0) {
            return 0.0;
        }
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }
}

/// One node of the flat tree: a leaf (`count > 0`) holds `corners[first..first + count]`, an
/// inner node (`count == 0`) has its children at `first` and `first + 1`. The box is stored in
/// `f32`, exactly, since it is made of `f32` vertex coordinates; two siblings fill 64 bytes.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    first: u32,
    count: u32,
}

impl Node {
    const EMPTY: Node = Node {
        lo: [f32::INFINITY; 3],
        hi: [f32::NEG_INFINITY; 3],
        first: 0,
        count: 0,
    };

    /// Squared distance from `p` to the node's box (0 inside).
    #[inline]
    fn dist2(&self, p: V3) -> f64 {
        let mut d = 0.0;
        for (a, &x) in p.iter().enumerate() {
            let t = (self.lo[a] as f64 - x).max(x - self.hi[a] as f64).max(0.0);
            d += t * t;
        }
        d
    }
}

/// A bounding-volume hierarchy over the triangles of one mesh; it owns a copy of their corners.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// Triangle corners in leaf order.
    corners: Vec<[[f32; 3]; 3]>,
    /// For each entry of `corners`, the triangle's index in the mesh.
    index: Vec<u32>,
    /// For each triangle of the mesh, its entry in `corners`.
    slot: Vec<u32>,
    /// Length of the longest root-to-leaf path (sizes the query stack).
    depth: usize,
}

impl Bvh {
    /// Builds the hierarchy over `mesh`'s triangles. Fails if the mesh has no triangles, a
    /// vertex index out of range, or a non-finite coordinate.
    pub fn new(mesh: &Mesh) -> Result<Bvh> {
        mesh.validate("mesh")?;
        if mesh.triangles.len() > (u32::MAX / 2) as usize {
            return Err(Error::TooLarge(format!(
                "mesh has {} triangles; a BVH holds at most {}",
                mesh.triangles.len(),
                u32::MAX / 2
            )));
        }
        let tris: Vec<[V3; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|v| widen(mesh.positions[v as usize])))
            .collect();
        let boxes: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let mut b = Aabb::EMPTY;
                t.iter().for_each(|&p| b.grow_point(p));
                b
            })
            .collect();
        let centroids: Vec<V3> = boxes
            .iter()
            .map(|b| [0, 1, 2].map(|a| 0.5 * (b.lo[a] + b.hi[a])))
            .collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = vec![Node::EMPTY];
        let mut depth = 1;
        // Work list of (node, start, end, depth) still to be filled in.
        let mut work = vec![(0usize, 0usize, order.len(), 1usize)];
        while let Some((node, start, end, d)) = work.pop() {
            depth = depth.max(d);
            let range = &mut order[start..end];
            let mut bounds = Aabb::EMPTY;
            let mut cbounds = Aabb::EMPTY;
            for &t in range.iter() {
                bounds.grow(&boxes[t as usize]);
                cbounds.grow_point(centroids[t as usize]);
            }
            // Exact: every coordinate is an f32 vertex coordinate.
            nodes[node].lo = bounds.lo.map(|x| x as f32);
            nodes[node].hi = bounds.hi.map(|x| x as f32);
            let split = if range.len() <= LEAF_SIZE {
                None
            } else {
                choose_split(range, &boxes, &centroids, &bounds, &cbounds)
            };
            match split {
                Some(mid) => {
                    let child = nodes.len();
                    nodes.push(Node::EMPTY);
                    nodes.push(Node::EMPTY);
                    nodes[node].first = child as u32;
                    nodes[node].count = 0;
                    work.push((child + 1, start + mid, end, d + 1));
                    work.push((child, start, start + mid, d + 1));
                }
                None => {
                    nodes[node].first = start as u32;
                    nodes[node].count = (end - start) as u32;
                }
            }
        }
        let corners = order
            .iter()
            .map(|&t| mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]))
            .collect();
        let mut slot = vec![0u32; order.len()];
        for (k, &t) in order.iter().enumerate() {
            slot[t as usize] = k as u32;
        }
        Ok(Bvh {
            nodes,
            corners,
            index: order,
            slot,
            depth,
        })
    }

    /// The box around all triangles, as `(lo, hi)` corners.
    pub fn bounds(&self) -> (V3, V3) {
        (widen(self.nodes[0].lo), widen(self.nodes[0].hi))
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether there are no triangles (never true for a built hierarchy).
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The closest point on the mesh to `p`: exact, equal to the minimum over all triangles
    /// of [`closest_point_triangle`]. A non-finite `p` gives a non-finite distance.
    pub fn closest(&self, p: V3) -> Closest {
        self.closest_from(p, self.index[0])
    }

    /// [`Bvh::closest`], faster when mesh triangle `hint` is at or near the answer (such as the
    /// answer for a nearby point). The result is exact whatever the hint.
    pub fn closest_from(&self, p: V3, hint: u32) -> Closest {
        let k = self.slot.get(hint as usize).copied().unwrap_or(0) as usize;
        let start = self.at(p, k);
        self.search(p, start.dist2, Some(start)).unwrap_or(start)
    }

    /// The closest point on the mesh to `p` if its squared distance is below `max_dist2`.
    pub fn closest_within(&self, p: V3, max_dist2: f64) -> Option<Closest> {
        self.search(p, max_dist2, None)
    }

    /// The closest point to `p` on the triangle at `corners[k]`.
    #[inline]
    fn at(&self, p: V3, k: usize) -> Closest {
        let [a, b, c] = self.corners[k].map(widen);
        let (q, feature) = closest_point_triangle(p, a, b, c);
        Closest {
            dist2: dist2(p, q),
            point: q,
            triangle: self.index[k],
            feature,
        }
    }

    /// Best triangle closer than `max_dist2` (which `best`, if any, attains).
    fn search(&self, p: V3, max_dist2: f64, mut best: Option<Closest>) -> Option<Closest> {
        let mut best_d2 = max_dist2;
        let mut stack: Vec<(u32, f64)> = Vec::with_capacity(self.depth + 1);
        let root_d2 = self.nodes[0].dist2(p);
        if root_d2 < best_d2 {
            stack.push((0, root_d2));
        }
        while let Some((n, box_d2)) = stack.pop() {
            if box_d2 >= best_d2 {
                continue;
            }
            let node = &self.nodes[n as usize];
            if node.count > 0 {
                let first = node.first as usize;
                for k in first..first + node.count as usize {
                    let c = self.at(p, k);
                    if c.dist2 < best_d2 {
                        best_d2 = c.dist2;
                        best = Some(c);
                    }
                }
            } else {
                let l = node.first;
                let r = l + 1;
                let dl = self.nodes[l as usize].dist2(p);
                let dr = self.nodes[r as usize].dist2(p);
                // Push the farther child first so the nearer one is searched first.
                let (near, far) = if dl <= dr {
                    ((l, dl), (r, dr))
                } else {
                    ((r, dr), (l, dl))
                };
                if far.1 < best_d2 {
                    stack.push(far);
                }
                if near.1 < best_d2 {
                    stack.push(near);
                }
            }
        }
        best
    }
}

/// Chooses where to split `range` by the binned surface-area heuristic along the widest
/// centroid axis, partitions `range` there and returns the size of the first part, or `None`
/// to make a leaf.
fn choose_split(
    range: &mut [u32],
    boxes: &[Aabb],
    centroids: &[V3],
    bounds: &Aabb,
    cbounds: &Aabb,
) -> Option<usize> {
    let ext = [0, 1, 2].map(|a| cbounds.hi[a] - cbounds.lo[a]);
    let axis = (0..3)
        .max_by(|&a, &b| ext[a].total_cmp(&ext[b]))
        .unwrap_or(0);
    if ext[axis].is_nan() || ext[axis] <= 0.0 {
        // All centroids coincide: no split separates them.
        return None;
    }
    let lo = cbounds.lo[axis];
    let inv = BINS as f64 / ext[axis];
    let bin_of = |t: u32| -> usize {
        let b = ((centroids[t as usize][axis] - lo) * inv) as usize;
        b.min(BINS - 1)
    };
    let mut bin_box = [Aabb::EMPTY; BINS];
    let mut bin_count = [0usize; BINS];
    for &t in range.iter() {
        let b = bin_of(t);
        bin_box[b].grow(&boxes[t as usize]);
        bin_count[b] += 1;
    }
    // right_cost[i]: area × count of bins i.. (for a split before bin i).
    let mut right_cost = [0.0f64; BINS];
    let mut acc = Aabb::EMPTY;
    let mut cnt = 0usize;
    for i in (1..BINS).rev() {
        acc.grow(&bin_box[i]);
        cnt += bin_count[i];
        right_cost[i] = acc.half_area() * cnt as f64;
    }
    let mut best = (f64::INFINITY, 0usize);
    let mut acc = Aabb::EMPTY;
    let mut cnt = 0usize;
    for i in 1..BINS {
        acc.grow(&bin_box[i - 1]);
        cnt += bin_count[i - 1];
        if cnt == 0 || cnt == range.len() {
            continue;
        }
        let cost = acc.half_area() * cnt as f64 + right_cost[i];
        if cost < best.0 {
            best = (cost, i);
        }
    }
    if best.1 == 0 {
        return None;
    }
    // A leaf costs one box test less per triangle than a split; prefer it for small nodes.
    let leaf_cost = bounds.half_area() * range.len() as f64;
    if range.len() <= MAX_LEAF_SIZE && best.0 >= leaf_cost {
        return None;
    }
    let split_bin = best.1;
    let mut mid = 0;
    for i in 0..range.len() {
        if bin_of(range[i]) < split_bin {
            range.swap(i, mid);
            mid += 1;
        }
    }
    Some(mid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::tests::{icosphere, long_thin, torus, Rng};

    fn brute(mesh: &Mesh, p: V3) -> (f64, u32) {
        let mut best = (f64::INFINITY, 0);
        for (i, t) in mesh.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|v| widen(mesh.positions[v as usize]));
            let (q, _) = closest_point_triangle(p, a, b, c);
            let d2 = dist2(p, q);
            if d2 < best.0 {
                best = (d2, i as u32);
            }
        }
        best
    }

    fn check_against_brute(mesh: &Mesh, count: usize, seed: u64) {
        let bvh = Bvh::new(mesh).unwrap();
        assert_eq!(bvh.len(), mesh.triangles.len());
        let (lo, hi) = mesh.bounds().unwrap();
        let size = crate::geometry::norm(crate::geometry::sub(hi, lo));
        let near = crate::metric::sample_surface(mesh, count / 2, seed);
        let mut rng = Rng(seed);
        for i in 0..count {
            let p = if i % 2 == 0 {
                // Points in the box grown by half its size on every side.
                [0, 1, 2].map(|a| {
                    let e = hi[a] - lo[a];
                    lo[a] - 0.5 * e + 2.0 * e * rng.f64()
                })
            } else {
                // Points within 1 % of the size of the surface.
                near[i / 2].map(|x| x + 0.01 * size * (rng.f64() - 0.5))
            };
            let c = bvh.closest(p);
            let (bd2, _) = brute(mesh, p);
            assert!(
                (c.dist2 - bd2).abs() <= 1e-12 * bd2.max(1e-12),
                "{p:?}: bvh {} brute {}",
                c.dist2,
                bd2
            );
            // The reported point lies on the reported triangle at the reported distance.
            let [a, b, cc] =
                mesh.triangles[c.triangle as usize].map(|v| widen(mesh.positions[v as usize]));
            let (q, f) = closest_point_triangle(p, a, b, cc);
            assert_eq!(q, c.point);
            assert_eq!(f, c.feature);
            assert_eq!(dist2(p, q), c.dist2);
            // Any hint gives the same distance.
            let hint = (rng.f64() * mesh.triangles.len() as f64) as u32;
            let h = bvh.closest_from(p, hint);
            assert!((h.dist2 - bd2).abs() <= 1e-12 * bd2.max(1e-12));
            assert_eq!(bvh.closest_from(p, c.triangle).dist2, c.dist2);
        }
        // An out-of-range hint is ignored.
        assert_eq!(
            bvh.closest_from([0.1, 0.2, 0.3], u32::MAX).dist2,
            bvh.closest([0.1, 0.2, 0.3]).dist2
        );
    }

    #[test]
    fn closest_matches_brute_force_on_icosphere() {
        check_against_brute(&icosphere(8, 1.0), 2000, 1);
    }

    #[test]
    fn closest_matches_brute_force_on_torus() {
        check_against_brute(&torus(48, 24, 1.0, 0.3), 2000, 2);
    }

    #[test]
    fn closest_matches_brute_force_on_long_thin_mesh() {
        check_against_brute(&long_thin(), 2000, 3);
    }

    #[test]
    fn closest_within_respects_the_bound() {
        let mesh = icosphere(4, 1.0);
        let bvh = Bvh::new(&mesh).unwrap();
        let p = [0.0, 0.0, 3.0];
        let d2 = bvh.closest(p).dist2;
        assert!(d2 > 3.9 && d2 < 4.1);
        assert!(bvh.closest_within(p, d2 * 0.99).is_none());
        assert_eq!(bvh.closest_within(p, d2 * 1.01).unwrap().dist2, d2);
    }

    #[test]
    fn coincident_triangles_build_and_query() {
        // Many identical triangles: no split separates their centroids.
        let mesh = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]; 100],
        };
        let bvh = Bvh::new(&mesh).unwrap();
        let c = bvh.closest([0.25, 0.25, 2.0]);
        assert_eq!(c.dist2, 4.0);
        assert_eq!(c.feature, Feature::Face);
    }

    #[test]
    fn bad_meshes_are_rejected() {
        assert!(Bvh::new(&Mesh::default()).is_err());
        let bad_index = Mesh {
            positions: vec![[0.0; 3]; 2],
            triangles: vec![[0, 1, 2]],
        };
        assert!(Bvh::new(&bad_index).is_err());
        let nan = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, f32::NAN, 0.0]],
            triangles: vec![[0, 1, 2]],
        };
        assert!(Bvh::new(&nan).is_err());
    }
}
