//! Fast generalised winding numbers (Jacobson et al. 2013; hierarchical evaluation after
//! Barill et al. 2018, "Fast winding numbers for soups and clouds").
//!
//! A binary tree over the triangles stores, per node, the area-weighted centroid `p̃`, the sum of
//! area-weighted normals `N` (the dipole moment) and the radius `r` of a ball around `p̃` that
//! holds every corner. A query point `q` farther than `β·r` from `p̃` takes the node's
//! first-order (dipole) term `N·(p̃ − q) / |p̃ − q|³`; nearer nodes are opened, and leaves sum
//! exact solid angles. The result is the sum over 4π: 1 inside a closed outward-wound surface,
//! 0 outside, and a smooth value in between near holes; robust to soups, seams and overlaps.

use crate::geometry::{cross, dot, norm, sub, widen, V3};
use crate::progress::{Progress, Stage};
use crate::{Error, Mesh, Result};

/// Leaves hold at most this many triangles.
const LEAF: usize = 8;

/// Default accuracy parameter: a node is approximated when the query is farther than `β·r`.
pub const DEFAULT_BETA: f64 = 2.0;

#[derive(Clone, Copy, Debug)]
struct Node {
    /// Area-weighted centroid of the node's triangles.
    centre: V3,
    /// Sum of the triangles' area vectors, `½ (b − a) × (c − a)`.
    dipole: V3,
    /// Radius of a ball around `centre` holding every corner.
    radius: f64,
    /// Inner node: children at `first` and `first + 1` (`count == 0`); leaf: triangles
    /// `first..first + count` of the ordered corner list.
    first: u32,
    count: u32,
}

/// The hierarchy for fast winding-number queries over one mesh.
#[derive(Clone, Debug)]
pub struct FastWinding {
    nodes: Vec<Node>,
    corners: Vec<[V3; 3]>,
    beta: f64,
}

/// Signed solid angle of triangle `(a, b, c)` seen from `p` (Van Oosterom and Strackee).
#[inline]
pub fn solid_angle(a: V3, b: V3, c: V3, p: V3) -> f64 {
    let (a, b, c) = (sub(a, p), sub(b, p), sub(c, p));
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let det = dot(a, cross(b, c));
    let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    2.0 * det.atan2(den)
}

impl FastWinding {
    /// Builds the tree over `mesh`'s triangles with the default `β`.
    pub fn new(mesh: &Mesh) -> Result<FastWinding> {
        FastWinding::with_beta(mesh, DEFAULT_BETA)
    }

    /// Builds the tree; `beta` (at least 1) trades accuracy for speed.
    pub fn with_beta(mesh: &Mesh, beta: f64) -> Result<FastWinding> {
        mesh.validate("mesh")?;
        if !(beta.is_finite() && beta >= 1.0) {
            return Err(Error::invalid(format!(
                "winding-number accuracy β = {beta} must be at least 1"
            )));
        }
        if mesh.triangles.len() >= u32::MAX as usize / 2 {
            return Err(Error::TooLarge(format!(
                "mesh has {} triangles; fast winding numbers take at most {}",
                mesh.triangles.len(),
                u32::MAX / 2 - 1
            )));
        }
        let tris: Vec<[V3; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|v| widen(mesh.positions[v as usize])))
            .collect();
        let centroid: Vec<V3> = tris
            .iter()
            .map(|[a, b, c]| [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0))
            .collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = vec![empty_node()];
        let mut work = vec![(0usize, 0usize, order.len())];
        while let Some((node, start, end)) = work.pop() {
            let range = &mut order[start..end];
            // Moments of the node.
            let mut area = 0.0;
            let mut weighted = [0.0; 3];
            let mut dipole = [0.0; 3];
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for &t in range.iter() {
                let [a, b, c] = tris[t as usize];
                let n = cross(sub(b, a), sub(c, a));
                let w = 0.5 * norm(n);
                area += w;
                for k in 0..3 {
                    weighted[k] += w * centroid[t as usize][k];
                    dipole[k] += 0.5 * n[k];
                    lo[k] = lo[k].min(centroid[t as usize][k]);
                    hi[k] = hi[k].max(centroid[t as usize][k]);
                }
            }
            let centre = if area > 0.0 {
                weighted.map(|x| x / area)
            } else {
                [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]))
            };
            let radius = range
                .iter()
                .flat_map(|&t| tris[t as usize])
                .map(|p| norm(sub(p, centre)))
                .fold(0.0, f64::max);
            nodes[node].centre = centre;
            nodes[node].dipole = dipole;
            nodes[node].radius = radius;
            let axis = (0..3)
                .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
                .unwrap_or(0);
            if range.len() <= LEAF || hi[axis] - lo[axis] <= 0.0 {
                nodes[node].first = start as u32;
                nodes[node].count = range.len() as u32;
                continue;
            }
            let mid = range.len() / 2;
            range.select_nth_unstable_by(mid, |&a, &b| {
                centroid[a as usize][axis]
                    .total_cmp(&centroid[b as usize][axis])
                    .then(a.cmp(&b))
            });
            let child = nodes.len();
            nodes.push(empty_node());
            nodes.push(empty_node());
            nodes[node].first = child as u32;
            nodes[node].count = 0;
            work.push((child, start, start + mid));
            work.push((child + 1, start + mid, end));
        }
        let corners = order.iter().map(|&t| tris[t as usize]).collect();
        Ok(FastWinding {
            nodes,
            corners,
            beta,
        })
    }

    /// The generalised winding number at `p`: within 0.1 of the exact sum (0.07 the worst seen, on a torus)
    /// ([`super::exact::winding_number`]) for `β = 2`, exact where every node is opened.
    pub fn winding_number(&self, p: V3) -> f64 {
        let mut total = 0.0;
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            let d = sub(node.centre, p);
            let dist = norm(d);
            if dist > self.beta * node.radius {
                total += dot(node.dipole, d) / (dist * dist * dist);
            } else if node.count > 0 {
                let first = node.first as usize;
                for [a, b, c] in &self.corners[first..first + node.count as usize] {
                    total += solid_angle(*a, *b, *c, p);
                }
            } else {
                stack.push(node.first);
                stack.push(node.first + 1);
            }
        }
        total / (4.0 * std::f64::consts::PI)
    }
}

/// The faces of `mesh` that bound the solid `{|w| > ½}`: a face whose two sides (its centroid
/// moved by a thousandth of its size along ± its normal) are both inside, or both outside, is
/// left out. Returns the kept mesh (same positions) and how many faces were left out.
pub fn boundary_faces(tree: &FastWinding, mesh: &Mesh) -> (Mesh, usize) {
    boundary_faces_with(tree, mesh, Progress::NONE).expect("no progress, no cancel")
}

/// Winding numbers evaluated between two reports of a parallel loop.
const CHUNK: usize = 256;

/// [`boundary_faces`] reporting each [`CHUNK`] of faces done to `progress`, which can
/// cancel it.
pub fn boundary_faces_with(
    tree: &FastWinding,
    mesh: &Mesh,
    progress: Progress<'_>,
) -> Result<(Mesh, usize)> {
    use rayon::prelude::*;
    let done = progress.counter(Stage::Distance, mesh.triangles.len() as u64);
    let keep = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|v| widen(mesh.positions[v as usize]));
        let n = cross(sub(b, a), sub(c, a));
        let len = norm(n);
        if len == 0.0 {
            return true;
        }
        let eps = 1e-3 * len.sqrt() / len;
        let g = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
        let front = [0, 1, 2].map(|k| g[k] + eps * n[k]);
        let back = [0, 1, 2].map(|k| g[k] - eps * n[k]);
        (tree.winding_number(front).abs() > 0.5) != (tree.winding_number(back).abs() > 0.5)
    };
    let keep: Vec<Vec<bool>> = mesh
        .triangles
        .par_chunks(CHUNK)
        .map(|part| {
            progress.check()?;
            let k: Vec<bool> = part.iter().map(keep).collect();
            done.add(part.len() as u64)?;
            Ok(k)
        })
        .collect::<Result<_>>()?;
    let keep = keep.concat();
    let triangles: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(t, _)| *t)
        .collect();
    let dropped = mesh.triangles.len() - triangles.len();
    Ok((
        Mesh {
            positions: mesh.positions.clone(),
            triangles,
        },
        dropped,
    ))
}

/// A zero-set sample whose `| |w| − ½ |` is below this is not trusted to vote for its region.
const CONFIDENT: f64 = 0.25;

/// Signs `field` by winding numbers: every zero-set sample in `band` from its own winding
/// number (inside where `|w| > ½`), then every other sample by region as in
/// [`super::propagate::sign_regions`]; a region whose confident zero-set neighbours disagree
/// (it reaches through a hole, so it has no single side) is signed sample by sample. Returns
/// the samples signed by region and the winding numbers evaluated.
pub fn sign_field(tree: &FastWinding, field: &mut super::Field, band: &[u32]) -> (usize, usize) {
    sign_field_with(tree, field, band, Progress::NONE).expect("no progress, no cancel")
}

/// Samples a region search visits between two reports.
const VISITS: usize = 1 << 16;

/// [`sign_field`] reporting to `progress`, which can cancel it (the field is then left part
/// signed): the first half is the band's winding numbers, reported per [`CHUNK`] of them;
/// the second the samples outside the band, reported per region signed by majority and per
/// [`CHUNK`] of a region signed sample by sample. (Which regions need winding numbers is
/// only known once the band has them: a region search is fast, a winding number slow, so
/// the second half moves in jumps or slowly.)
pub fn sign_field_with(
    tree: &FastWinding,
    field: &mut super::Field,
    band: &[u32],
    progress: Progress<'_>,
) -> Result<(usize, usize)> {
    use super::propagate::for_each_neighbour;
    use rayon::prelude::*;
    let grid = field.grid;
    let [nx, ny, _] = grid.dims;
    let at = |s: usize| grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
    let n = grid.len();
    let band_done = progress
        .part(0.0, 0.5)
        .counter(Stage::Distance, band.len() as u64);
    let done = progress
        .part(0.5, 1.0)
        .counter(Stage::Distance, (n - band.len().min(n)) as u64);
    let evaluate = |part: &[u32], done: &crate::progress::Counter| -> Result<Vec<f64>> {
        progress.check()?;
        let w = part
            .iter()
            .map(|&s| tree.winding_number(at(s as usize)))
            .collect();
        done.add(part.len() as u64)?;
        Ok(w)
    };
    let band_w: Vec<Vec<f64>> = band
        .par_chunks(CHUNK)
        .map(|part| evaluate(part, &band_done))
        .collect::<Result<_>>()?;
    let band_w = band_w.concat();
    // 0: not in band; 1: band, outside; 2: band, inside; 3: band, not confident.
    let mut class = vec![0u8; n];
    for (&s, &w) in band.iter().zip(&band_w) {
        let s = s as usize;
        let inside = w.abs() > 0.5;
        field.sign[s] = if inside { -1 } else { 1 };
        field.amb[s] = false;
        class[s] = if (w.abs() - 0.5).abs() < CONFIDENT {
            3
        } else if inside {
            2
        } else {
            1
        };
    }
    let mut evaluated = band.len();
    let mut by_region = 0;
    let mut visited = vec![false; n];
    let mut stack = Vec::new();
    let mut members: Vec<u32> = Vec::new();
    for start in 0..n {
        if class[start] != 0 || visited[start] {
            continue;
        }
        visited[start] = true;
        stack.push(start);
        members.clear();
        let (mut outside, mut inside) = (0u64, 0u64);
        while let Some(s) = stack.pop() {
            if members.len() % VISITS == VISITS - 1 {
                done.add(0)?;
            }
            members.push(s as u32);
            for_each_neighbour(&grid, s, |t| match class[t] {
                0 if !visited[t] => {
                    visited[t] = true;
                    stack.push(t);
                }
                0 => {}
                1 => outside += 1,
                2 => inside += 1,
                _ => {}
            });
        }
        if (outside > 0) != (inside > 0) {
            let v = if inside > 0 { -1 } else { 1 };
            for &s in &members {
                field.sign[s as usize] = v;
            }
            by_region += members.len();
            done.add(members.len() as u64)?;
        } else {
            let w: Vec<Vec<f64>> = members
                .par_chunks(CHUNK)
                .map(|part| evaluate(part, &done))
                .collect::<Result<_>>()?;
            for (&s, w) in members.iter().zip(w.iter().flatten()) {
                field.sign[s as usize] = if w.abs() > 0.5 { -1 } else { 1 };
            }
            evaluated += members.len();
        }
    }
    Ok((by_region, evaluated))
}

fn empty_node() -> Node {
    Node {
        centre: [0.0; 3],
        dipole: [0.0; 3],
        radius: 0.0,
        first: 0,
        count: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::exact::winding_number;
    use crate::metric::tests::{icosphere, torus, Rng};

    fn check(mesh: &Mesh, seed: u64, tol: f64) {
        let fast = FastWinding::new(mesh).unwrap();
        let exact_tree = FastWinding::with_beta(mesh, 1e12).unwrap();
        let (lo, hi) = mesh.bounds().unwrap();
        let mut rng = Rng(seed);
        let mut worst = 0.0f64;
        for _ in 0..500 {
            let p = [0, 1, 2].map(|a| {
                let e = hi[a] - lo[a];
                lo[a] - 0.3 * e + 1.6 * e * rng.f64()
            });
            let want = winding_number(mesh, p);
            worst = worst.max((fast.winding_number(p) - want).abs());
            assert!((exact_tree.winding_number(p) - want).abs() < 1e-9);
        }
        assert!(worst < tol, "worst error {worst}");
    }

    #[test]
    fn fast_matches_brute_force_on_closed_meshes() {
        check(&icosphere(4, 1.0), 1, 0.1);
        check(&torus(48, 24, 1.0, 0.3), 2, 0.1);
    }

    #[test]
    fn open_mesh_gives_fractional_values() {
        // A hemisphere: the upper half of an icosphere.
        let mut m = icosphere(4, 1.0);
        m.triangles
            .retain(|t| t.iter().map(|&v| m.positions[v as usize][2]).sum::<f32>() > 0.0);
        check(&m, 3, 0.1);
        let fast = FastWinding::new(&m).unwrap();
        let w = fast.winding_number([0.0, 0.0, 0.3]);
        assert!(w > 0.5 && w < 0.95, "{w}");
        assert!(fast.winding_number([0.0, 0.0, -5.0]).abs() < 0.01);
    }

    #[test]
    fn bad_beta_is_rejected() {
        assert!(FastWinding::with_beta(&icosphere(1, 1.0), 0.5).is_err());
        assert!(FastWinding::with_beta(&icosphere(1, 1.0), f64::NAN).is_err());
    }
}
