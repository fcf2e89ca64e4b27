//! Repair before signing: merge duplicated seam vertices, drop degenerate faces, orient faces
//! consistently within each connected piece, and turn pieces outward by signed volume.
//! Winding numbers and pseudonormals both need consistent orientation; CAD exports and scans
//! often lack it.

use super::Mesh;
use crate::distance::winding::FastWinding;
use crate::geometry::{cross, dot, norm, sub, widen, V3};
use rayon::prelude::*;

/// What [`repair`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RepairReport {
    /// Vertices folded into an earlier vertex at exactly the same position (duplicated seams).
    pub vertices_merged: usize,
    /// Triangles removed because two corners became one vertex, or with exactly zero area.
    pub degenerate_dropped: usize,
    /// Vertices removed because no remaining triangle uses them.
    pub unreferenced_removed: usize,
    /// Pieces: sets of triangles joined through edges that exactly two triangles share.
    pub pieces: usize,
    /// Triangles flipped to agree with their piece (the piece keeps the orientation of the
    /// larger part of its area).
    pub faces_reoriented: usize,
    /// Pieces flipped as a whole to face outward (or, for a nested piece, to keep its
    /// orientation relative to the piece around it). Only a piece that is a whole connected
    /// component is turned; one joined to others through non-manifold edges is kept.
    pub pieces_flipped: usize,
    /// Triangles in the flipped pieces.
    pub faces_in_flipped_pieces: usize,
    /// Edges whose two triangles still disagree after orienting (a non-orientable piece).
    pub orientation_conflicts: usize,
    /// Edges with more than two triangles (left as they are; orientation does not cross them).
    pub nonmanifold_edges: usize,
}

impl RepairReport {
    /// True when nothing was changed.
    pub fn is_clean(&self) -> bool {
        self.vertices_merged == 0
            && self.degenerate_dropped == 0
            && self.unreferenced_removed == 0
            && self.faces_reoriented == 0
            && self.pieces_flipped == 0
    }
}

impl std::fmt::Display for RepairReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} seam vertices merged, {} degenerate triangles dropped, {} unreferenced vertices \
             removed; {} pieces, {} triangles re-oriented, {} pieces ({} triangles) turned outward",
            self.vertices_merged,
            self.degenerate_dropped,
            self.unreferenced_removed,
            self.pieces,
            self.faces_reoriented,
            self.pieces_flipped,
            self.faces_in_flipped_pieces
        )?;
        if self.orientation_conflicts > 0 {
            write!(f, "; {} edges non-orientable", self.orientation_conflicts)?;
        }
        if self.nonmanifold_edges > 0 {
            write!(f, "; {} non-manifold edges kept", self.nonmanifold_edges)?;
        }
        Ok(())
    }
}

/// Repairs `mesh` in place (see the module comment) and says what changed. Deterministic: the
/// result depends only on the input's order. Indices must be in range ([`Mesh::validate`]).
pub fn repair(mesh: &mut Mesh) -> RepairReport {
    let merged = mesh.merge_coincident();
    let mut report = RepairReport {
        vertices_merged: merged.vertices_merged,
        degenerate_dropped: merged.triangles_dropped,
        unreferenced_removed: merged.unreferenced_removed,
        ..RepairReport::default()
    };
    let corner = |m: &Mesh, t: [u32; 3]| t.map(|v| widen(m.positions[v as usize]));
    let before = mesh.triangles.len();
    let positions = &mesh.positions;
    mesh.triangles.retain(|&t| {
        let [a, b, c] = t.map(|v| widen(positions[v as usize]));
        cross(sub(b, a), sub(c, a)) != [0.0; 3]
    });
    report.degenerate_dropped += before - mesh.triangles.len();
    if mesh.triangles.len() < before {
        // Vertices only the dropped triangles used.
        let again = mesh.merge_coincident();
        report.unreferenced_removed += again.unreferenced_removed;
    }
    let nt = mesh.triangles.len();
    if nt == 0 {
        return report;
    }

    // Directed edges sorted by undirected key: (lo, hi, triangle, forward).
    let mut edges: Vec<(u32, u32, u32, bool)> = Vec::with_capacity(3 * nt);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), t as u32, a < b));
        }
    }
    edges.par_sort_unstable();
    // Links between triangles across manifold edges: (t, u, same direction).
    let mut adj_start = vec![0u32; nt + 1];
    let mut links: Vec<(u32, u32, bool)> = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && (edges[j].0, edges[j].1) == (edges[i].0, edges[i].1) {
            j += 1;
        }
        match j - i {
            2 => {
                let (t, u) = (edges[i].2, edges[i + 1].2);
                if t != u {
                    let same = edges[i].3 == edges[i + 1].3;
                    links.push((t, u, same));
                    links.push((u, t, same));
                }
            }
            1 => {}
            _ => report.nonmanifold_edges += 1,
        }
        i = j;
    }
    links.par_sort_unstable();
    for &(t, _, _) in &links {
        adj_start[t as usize + 1] += 1;
    }
    for t in 0..nt {
        adj_start[t + 1] += adj_start[t];
    }

    // Breadth-first orientation of each piece; flip[t] relative to the piece's seed.
    let area: Vec<f64> = mesh
        .triangles
        .iter()
        .map(|&t| {
            let [a, b, c] = corner(mesh, t);
            0.5 * norm(cross(sub(b, a), sub(c, a)))
        })
        .collect();
    let mut piece = vec![u32::MAX; nt];
    let mut flip = vec![false; nt];
    let mut pieces: Vec<Vec<u32>> = Vec::new();
    let mut queue = std::collections::VecDeque::new();
    for seed in 0..nt {
        if piece[seed] != u32::MAX {
            continue;
        }
        let id = pieces.len() as u32;
        let mut members = vec![seed as u32];
        piece[seed] = id;
        queue.push_back(seed as u32);
        while let Some(t) = queue.pop_front() {
            let t = t as usize;
            for &(_, u, same) in &links[adj_start[t] as usize..adj_start[t + 1] as usize] {
                let want = flip[t] ^ same;
                let u = u as usize;
                if piece[u] == u32::MAX {
                    piece[u] = id;
                    flip[u] = want;
                    members.push(u as u32);
                    queue.push_back(u as u32);
                } else if flip[u] != want && t < u {
                    report.orientation_conflicts += 1;
                }
            }
        }
        // Keep the orientation of the larger part of the area.
        let flipped_area: f64 = members
            .iter()
            .filter(|&&t| flip[t as usize])
            .map(|&t| area[t as usize])
            .sum();
        let total: f64 = members.iter().map(|&t| area[t as usize]).sum();
        if 2.0 * flipped_area > total {
            for &t in &members {
                flip[t as usize] = !flip[t as usize];
            }
        }
        pieces.push(members);
    }
    report.pieces = pieces.len();
    for (tri, &f) in mesh.triangles.iter_mut().zip(&flip) {
        if f {
            *tri = [tri[0], tri[2], tri[1]];
            report.faces_reoriented += 1;
        }
    }

    // Outward by signed volume, largest piece first; a piece inside another keeps its
    // orientation relative to that one (a cavity stays a cavity).
    let info: Vec<PieceInfo> = pieces.iter().map(|p| piece_info(mesh, p)).collect();
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|&a, &b| {
        info[b]
            .volume
            .abs()
            .total_cmp(&info[a].volume.abs())
            .then(a.cmp(&b))
    });
    // Only a piece that is a whole vertex-connected component is turned by its volume: pieces
    // joined to others through non-manifold edges keep the orientation they were given.
    let whole = whole_components(mesh, &pieces);
    let mut trees: Vec<Option<FastWinding>> = vec![None; pieces.len()];
    let mut flip_piece = vec![false; pieces.len()];
    let mut done: Vec<usize> = Vec::new();
    for &p in &order {
        let probe = info[p].probe;
        // The innermost earlier (larger) piece whose winding number at the probe is ±1.
        let mut container: Option<usize> = None;
        for &q in &done {
            if !inside_box(probe, &info[q]) {
                continue;
            }
            if trees[q].is_none() {
                // The piece alone, as a soup of its own corners.
                let sub_mesh = Mesh {
                    positions: pieces[q]
                        .iter()
                        .flat_map(|&t| {
                            mesh.triangles[t as usize].map(|v| mesh.positions[v as usize])
                        })
                        .collect(),
                    triangles: (0..pieces[q].len() as u32)
                        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                        .collect(),
                };
                trees[q] = FastWinding::new(&sub_mesh).ok();
            }
            let Some(tree) = &trees[q] else {
                continue;
            };
            if tree.winding_number(probe).abs() > 0.5
                && container.map_or(true, |c| info[q].volume.abs() < info[c].volume.abs())
            {
                container = Some(q);
            }
        }
        flip_piece[p] = match container {
            Some(c) => flip_piece[c],
            None => whole[p] && info[p].volume < 0.0,
        };
        done.push(p);
    }
    for (p, members) in pieces.iter().enumerate() {
        if flip_piece[p] {
            report.pieces_flipped += 1;
            report.faces_in_flipped_pieces += members.len();
            for &t in members {
                let [a, b, c] = mesh.triangles[t as usize];
                mesh.triangles[t as usize] = [a, c, b];
            }
        }
    }
    report
}

/// For each piece, whether it is all of its vertex-connected component.
fn whole_components(mesh: &Mesh, pieces: &[Vec<u32>]) -> Vec<bool> {
    let n = mesh.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for t in &mesh.triangles {
        for k in 0..2 {
            let (a, b) = (find(&mut parent, t[k]), find(&mut parent, t[k + 1]));
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let mut count = vec![0usize; n];
    for t in &mesh.triangles {
        count[find(&mut parent, t[0]) as usize] += 1;
    }
    pieces
        .iter()
        .map(|p| {
            let root = find(&mut parent, mesh.triangles[p[0] as usize][0]);
            count[root as usize] == p.len()
        })
        .collect()
}

/// Union-find root with path halving.
fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let up = parent[parent[a as usize] as usize];
        parent[a as usize] = up;
        a = up;
    }
    a
}

struct PieceInfo {
    /// Signed volume relative to the centre of the piece's box (origin-independent when closed).
    volume: f64,
    /// A point on the piece: the centroid of its largest triangle.
    probe: V3,
    lo: V3,
    hi: V3,
}

fn piece_info(mesh: &Mesh, members: &[u32]) -> PieceInfo {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &t in members {
        for v in mesh.triangles[t as usize] {
            let p = widen(mesh.positions[v as usize]);
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let mut volume = 0.0;
    let mut best = (-1.0, centre);
    for &t in members {
        let [a, b, c] =
            mesh.triangles[t as usize].map(|v| sub(widen(mesh.positions[v as usize]), centre));
        volume += dot(a, cross(b, c)) / 6.0;
        let area = norm(cross(sub(b, a), sub(c, a)));
        if area > best.0 {
            let g = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0 + centre[k]);
            best = (area, g);
        }
    }
    PieceInfo {
        volume,
        probe: best.1,
        lo,
        hi,
    }
}

fn inside_box(p: V3, info: &PieceInfo) -> bool {
    (0..3).all(|k| p[k] >= info.lo[k] && p[k] <= info.hi[k])
}

/// Bounding boxes of the mesh's vertex-connected components (triangles sharing a vertex index),
/// in order of each component's smallest vertex index.
pub fn component_boxes(mesh: &Mesh) -> Vec<(V3, V3)> {
    let n = mesh.positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for t in &mesh.triangles {
        for k in 0..2 {
            let (a, b) = (find(&mut parent, t[k]), find(&mut parent, t[k + 1]));
            let (lo, hi) = (a.min(b), a.max(b));
            parent[hi as usize] = lo;
        }
    }
    let mut used = vec![false; n];
    for t in &mesh.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let mut slot = vec![u32::MAX; n];
    let mut boxes: Vec<(V3, V3)> = Vec::new();
    for (v, &u) in used.iter().enumerate() {
        if !u {
            continue;
        }
        let r = find(&mut parent, v as u32) as usize;
        if slot[r] == u32::MAX {
            slot[r] = boxes.len() as u32;
            boxes.push(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]));
        }
        let b = &mut boxes[slot[r] as usize];
        let p = widen(mesh.positions[v]);
        for (k, &x) in p.iter().enumerate() {
            b.0[k] = b.0[k].min(x);
            b.1[k] = b.1[k].max(x);
        }
    }
    boxes
}

/// Whether any two of `boxes` overlap (touching counts): a sweep along x.
pub fn any_boxes_overlap(boxes: &[(V3, V3)]) -> bool {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&a, &b| boxes[a].0[0].total_cmp(&boxes[b].0[0]).then(a.cmp(&b)));
    let mut active: Vec<usize> = Vec::new();
    for &i in &order {
        let (lo, hi) = boxes[i];
        active.retain(|&j| boxes[j].1[0] >= lo[0]);
        for &j in &active {
            let (l2, h2) = boxes[j];
            if (1..3).all(|k| l2[k] <= hi[k] && lo[k] <= h2[k]) {
                return true;
            }
        }
        active.push(i);
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An indexed, watertight, outward sphere.
    fn icosphere(freq: u32, r: f64) -> Mesh {
        let mut m = crate::metric::tests::icosphere(freq, r);
        m.merge_coincident();
        assert!(crate::surface::topology(&m).is_watertight());
        assert!(m.signed_volume() > 0.0);
        m
    }

    fn shifted(m: &Mesh, d: [f32; 3], s: f32) -> Mesh {
        Mesh {
            positions: m
                .positions
                .iter()
                .map(|p| [0, 1, 2].map(|k| p[k] * s + d[k]))
                .collect(),
            triangles: m.triangles.clone(),
        }
    }

    fn join(a: &Mesh, b: &Mesh) -> Mesh {
        let o = a.positions.len() as u32;
        let mut m = a.clone();
        m.positions.extend(&b.positions);
        m.triangles
            .extend(b.triangles.iter().map(|t| t.map(|v| v + o)));
        m
    }

    fn soup(m: &Mesh) -> Mesh {
        Mesh {
            positions: m
                .triangles
                .iter()
                .flat_map(|t| t.map(|v| m.positions[v as usize]))
                .collect(),
            triangles: (0..m.triangles.len() as u32)
                .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                .collect(),
        }
    }

    #[test]
    fn soup_with_flipped_faces_becomes_watertight_and_outward() {
        let sphere = icosphere(3, 1.0);
        let mut m = soup(&sphere);
        for t in m.triangles.iter_mut().step_by(3) {
            *t = [t[0], t[2], t[1]];
        }
        m.triangles.push([0, 0, 1]); // degenerate
        let r = repair(&mut m);
        assert_eq!(
            r.vertices_merged,
            3 * sphere.triangles.len() - sphere.positions.len()
        );
        assert_eq!(r.degenerate_dropped, 1);
        assert_eq!(r.pieces, 1);
        assert_eq!(r.faces_reoriented, sphere.triangles.len().div_ceil(3));
        assert_eq!(r.pieces_flipped, 0);
        let t = crate::surface::topology(&m);
        assert!(t.is_watertight(), "{t:?}");
        assert!(m.signed_volume() > 0.0);
    }

    #[test]
    fn inverted_piece_is_turned_outward_and_cavity_is_kept() {
        let outer = icosphere(2, 1.0);
        let inner_cavity = {
            let s = shifted(&outer, [0.0; 3], 0.5);
            Mesh {
                triangles: s.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect(),
                ..s
            }
        };
        // A hollow ball: the cavity is inward and must stay so.
        let mut hollow = join(&outer, &inner_cavity);
        let r = repair(&mut hollow);
        assert_eq!((r.pieces, r.pieces_flipped, r.faces_reoriented), (2, 0, 0));
        // The whole hollow ball inverted: both pieces flip back.
        let mut inverted = Mesh {
            triangles: hollow
                .triangles
                .iter()
                .map(|t| [t[0], t[2], t[1]])
                .collect(),
            ..hollow.clone()
        };
        let r = repair(&mut inverted);
        assert_eq!(r.pieces_flipped, 2);
        assert_eq!(inverted.triangles, hollow.triangles);
        // A separate inverted sphere is turned outward.
        let far = shifted(&inner_cavity, [5.0, 0.0, 0.0], 1.0);
        let mut two = join(&outer, &far);
        let r = repair(&mut two);
        assert_eq!(r.pieces_flipped, 1);
        assert!(two.signed_volume() > 0.0);
    }

    #[test]
    fn boxes_overlap_detects_nesting_and_separation() {
        let s = icosphere(1, 1.0);
        let apart = join(&s, &shifted(&s, [3.0, 0.0, 0.0], 1.0));
        assert_eq!(component_boxes(&apart).len(), 2);
        assert!(!any_boxes_overlap(&component_boxes(&apart)));
        let nested = join(&s, &shifted(&s, [0.0; 3], 0.5));
        assert!(any_boxes_overlap(&component_boxes(&nested)));
    }
}
