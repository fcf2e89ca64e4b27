//! Marching-cubes case tables, generated here at first use (not typed in).
//!
//! Conventions. Corner `c` of the unit cube sits at `(c & 1, (c >> 1) & 1, (c >> 2) & 1)`. Edge
//! `e` runs along axis `e / 4`; `e % 4 = p + 2 q` gives its coordinates `p`, `q` on the other two
//! axes in increasing order. A configuration has bit `c` set when corner `c` is inside (below the
//! iso value; a sample equal to it is outside).
//!
//! Construction. On each face, walking its corners counter-clockwise seen from outside the cube, a
//! cut edge where the walk goes from outside to inside starts a segment, and the segment ends at
//! the first cut edge found walking back clockwise where the walk goes from inside to outside.
//! On a face with two diagonal inside corners this always isolates the two outside corners, a rule
//! that depends only on the face's four signs, so the two cubes sharing a face draw the same
//! segments in opposite directions. Every cut edge starts one segment and ends another, so the
//! segments close into polygons; each is oriented with the inside on its right seen from outside
//! the cube, which makes triangle normals point towards the outside. Each polygon is split by the
//! minimum-length triangulation that never draws a diagonal between two cut edges of one face
//! (such a diagonal could also be drawn by the neighbour, breaking watertightness).

use std::sync::OnceLock;

/// The two corners of each edge, lower corner first.
pub(crate) const EDGE_CORNERS: [[u8; 2]; 12] = edge_corners();

/// The two axes other than `a`, in increasing order.
const fn other_axes(a: usize) -> (usize, usize) {
    match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

const fn edge_corners() -> [[u8; 2]; 12] {
    let mut out = [[0u8; 2]; 12];
    let mut e = 0;
    while e < 12 {
        let a = e / 4;
        let (b, c) = other_axes(a);
        let lo = ((e & 1) << b) | (((e >> 1) & 1) << c);
        out[e] = [lo as u8, (lo | (1 << a)) as u8];
        e += 1;
    }
    out
}

/// The edge joining two corners that differ in exactly one coordinate.
const fn edge_between(c0: usize, c1: usize) -> usize {
    let d = c0 ^ c1;
    let a = d.trailing_zeros() as usize;
    let lo = if c0 < c1 { c0 } else { c1 };
    let (b, c) = other_axes(a);
    4 * a + ((lo >> b) & 1) + 2 * ((lo >> c) & 1)
}

/// The four corners of each face, counter-clockwise seen from outside the cube. Face `2 a + s`
/// is the face `x_a = s`.
pub(crate) const FACE_CORNERS: [[u8; 4]; 6] = face_corners();

const fn face_corners() -> [[u8; 4]; 6] {
    let mut out = [[0u8; 4]; 6];
    let mut f = 0;
    while f < 6 {
        let a = f / 2;
        let s = f % 2;
        // (a, u, v) cyclic gives u x v = +a; on the low face swap u and v.
        let (u, v) = match a {
            0 => (1, 2),
            1 => (2, 0),
            _ => (0, 1),
        };
        let (u, v) = if s == 1 { (u, v) } else { (v, u) };
        let base = s << a;
        out[f] = [
            base as u8,
            (base | (1 << u)) as u8,
            (base | (1 << u) | (1 << v)) as u8,
            (base | (1 << v)) as u8,
        ];
        f += 1;
    }
    out
}

/// The four edges of each face, edge `i` joining corners `i` and `i + 1` of [`FACE_CORNERS`].
pub(crate) const FACE_EDGES: [[u8; 4]; 6] = face_edges();

const fn face_edges() -> [[u8; 4]; 6] {
    let mut out = [[0u8; 4]; 6];
    let mut f = 0;
    while f < 6 {
        let mut i = 0;
        while i < 4 {
            let c0 = FACE_CORNERS[f][i] as usize;
            let c1 = FACE_CORNERS[f][(i + 1) % 4] as usize;
            out[f][i] = edge_between(c0, c1) as u8;
            i += 1;
        }
        f += 1;
    }
    out
}

/// True when edges `e0` and `e1` (distinct) lie on a common face.
pub(crate) fn share_face(e0: usize, e1: usize) -> bool {
    FACE_EDGES
        .iter()
        .any(|f| f.contains(&(e0 as u8)) && f.contains(&(e1 as u8)))
}

/// True when `config` cuts edge `e`.
#[cfg(test)]
pub(crate) fn is_cut(config: usize, e: usize) -> bool {
    let [c0, c1] = EDGE_CORNERS[e];
    ((config >> c0) ^ (config >> c1)) & 1 == 1
}

/// For each cut edge, the cut edge its face segment leads to (see the module comment).
pub(crate) fn segments(config: usize) -> [Option<u8>; 12] {
    let inside = |c: u8| (config >> c) & 1 == 1;
    let mut next = [None; 12];
    for f in 0..6 {
        let q = FACE_CORNERS[f];
        let is_start = |i: usize| !inside(q[i]) && inside(q[(i + 1) % 4]);
        let is_end = |i: usize| inside(q[i]) && !inside(q[(i + 1) % 4]);
        for i in (0..4).filter(|&i| is_start(i)) {
            let j = (1..4).map(|d| (i + 4 - d) % 4).find(|&j| is_end(j));
            if let Some(j) = j {
                next[FACE_EDGES[f][i] as usize] = Some(FACE_EDGES[f][j]);
            }
        }
    }
    next
}

/// The closed polygons of `config`, each a cycle of cut edges in segment order.
pub(crate) fn polygons(config: usize) -> Vec<Vec<u8>> {
    let next = segments(config);
    let mut seen = [false; 12];
    let mut out = Vec::new();
    for start in 0..12 {
        if seen[start] || next[start].is_none() {
            continue;
        }
        let mut poly = Vec::new();
        let mut e = start;
        // At most 12 steps: `next` is a permutation of the cut edges.
        while !seen[e] {
            seen[e] = true;
            poly.push(e as u8);
            match next[e] {
                Some(n) => e = n as usize,
                None => break,
            }
        }
        out.push(poly);
    }
    out
}

/// Twice the midpoint of edge `e`, in integer cube units.
fn midpoint2(e: usize) -> [i32; 3] {
    let [c0, c1] = EDGE_CORNERS[e];
    let mut p = [0; 3];
    for (a, pa) in p.iter_mut().enumerate() {
        *pa = ((c0 as i32 >> a) & 1) + ((c1 as i32 >> a) & 1);
    }
    p
}

/// Triangles of one polygon: the triangulation with the least total diagonal length among those
/// with the fewest same-face diagonals (interval dynamic programming; ties to the smallest split).
#[allow(clippy::needless_range_loop)]
fn triangulate(poly: &[u8]) -> Vec<[u8; 3]> {
    let n = poly.len();
    if n < 3 {
        return Vec::new();
    }
    const FORBIDDEN: i64 = 1 << 20;
    let weight = |i: usize, j: usize| -> i64 {
        if j == i + 1 || (i == 0 && j == n - 1) {
            return 0;
        }
        let (a, b) = (poly[i] as usize, poly[j] as usize);
        let (pa, pb) = (midpoint2(a), midpoint2(b));
        let d2: i32 = (0..3).map(|k| (pa[k] - pb[k]).pow(2)).sum();
        d2 as i64 + if share_face(a, b) { FORBIDDEN } else { 0 }
    };
    let mut cost = vec![vec![0i64; n]; n];
    let mut split = vec![vec![0usize; n]; n];
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            let mut best = i64::MAX;
            for k in i + 1..j {
                let c = cost[i][k] + cost[k][j] + weight(i, k) + weight(k, j);
                if c < best {
                    best = c;
                    split[i][j] = k;
                }
            }
            cost[i][j] = best;
        }
    }
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j < i + 2 {
            continue;
        }
        let k = split[i][j];
        out.push([poly[i], poly[k], poly[j]]);
        stack.push((i, k));
        stack.push((k, j));
    }
    out
}

/// The triangles, as edge triples, of every configuration.
pub(crate) struct Tables {
    offsets: [u16; 257],
    triangles: Vec<[u8; 3]>,
}

impl Tables {
    fn build() -> Tables {
        let mut offsets = [0u16; 257];
        let mut triangles = Vec::new();
        for config in 0..256 {
            for poly in polygons(config) {
                triangles.extend(triangulate(&poly));
            }
            offsets[config + 1] = triangles.len() as u16;
        }
        Tables { offsets, triangles }
    }

    /// The triangles of `config` (bit `c` set when corner `c` is inside).
    #[inline]
    pub(crate) fn case(&self, config: usize) -> &[[u8; 3]] {
        &self.triangles[self.offsets[config] as usize..self.offsets[config + 1] as usize]
    }
}

/// The tables, built on first use.
pub(crate) fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(Tables::build)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_and_faces_are_consistent() {
        for (e, &[c0, c1]) in EDGE_CORNERS.iter().enumerate() {
            assert_eq!((c0 ^ c1).count_ones(), 1);
            assert_eq!(1 << (e / 4), c0 ^ c1);
            assert_eq!(edge_between(c0 as usize, c1 as usize), e);
        }
        // Every edge is on exactly two faces, traversed in opposite directions (closed,
        // consistently oriented cube).
        for e in 0..12 {
            let mut dirs = Vec::new();
            for f in 0..6 {
                for i in 0..4 {
                    if FACE_EDGES[f][i] as usize == e {
                        dirs.push(FACE_CORNERS[f][i]);
                    }
                }
            }
            assert_eq!(dirs.len(), 2, "edge {e}");
            assert_ne!(dirs[0], dirs[1], "edge {e}");
        }
        // Face corners are counter-clockwise seen from outside: (c1 - c0) x (c3 - c0) is the
        // outward normal.
        for f in 0..6 {
            let p = |c: u8| [(c & 1) as i32, ((c >> 1) & 1) as i32, ((c >> 2) & 1) as i32];
            let q = FACE_CORNERS[f].map(p);
            let u: Vec<i32> = (0..3).map(|k| q[1][k] - q[0][k]).collect();
            let v: Vec<i32> = (0..3).map(|k| q[3][k] - q[0][k]).collect();
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let mut want = [0; 3];
            want[f / 2] = if f % 2 == 1 { 1 } else { -1 };
            assert_eq!(n, want, "face {f}");
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn every_config_gives_closed_polygons_over_its_cut_edges() {
        for config in 0..256 {
            let next = segments(config);
            let mut incoming = [0; 12];
            for e in 0..12 {
                assert_eq!(
                    next[e].is_some(),
                    is_cut(config, e),
                    "config {config} edge {e}"
                );
                if let Some(n) = next[e] {
                    assert!(share_face(e, n as usize));
                    incoming[n as usize] += 1;
                }
            }
            for e in 0..12 {
                assert_eq!(
                    incoming[e],
                    is_cut(config, e) as i32,
                    "config {config} edge {e}"
                );
            }
            let polys = polygons(config);
            let total: usize = polys.iter().map(|p| p.len()).sum();
            assert_eq!(total, (0..12).filter(|&e| is_cut(config, e)).count());
            for p in &polys {
                assert!(p.len() >= 3, "config {config}: polygon {p:?}");
                for w in 0..p.len() {
                    let (a, b) = (p[w], p[(w + 1) % p.len()]);
                    assert_eq!(next[a as usize], Some(b), "config {config}: not a cycle");
                }
            }
        }
    }

    #[test]
    fn triangles_cover_polygons_and_never_draw_face_diagonals() {
        let t = tables();
        assert!(t.case(0).is_empty() && t.case(255).is_empty());
        for config in 0..256 {
            let next = segments(config);
            let tris = t.case(config);
            let polys = polygons(config);
            let want: usize = polys.iter().map(|p| p.len() - 2).sum();
            assert_eq!(tris.len(), want, "config {config}");
            // Directed edges: each segment once, each diagonal twice in opposite directions.
            let mut directed = Vec::new();
            for tri in tris {
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    assert!(is_cut(config, a as usize));
                    assert_ne!(a, b);
                    directed.push((a, b));
                }
            }
            directed.sort();
            let before = directed.len();
            directed.dedup();
            assert_eq!(
                before,
                directed.len(),
                "config {config}: repeated directed edge"
            );
            for &(a, b) in &directed {
                let reverse = directed.binary_search(&(b, a)).is_ok();
                let segment = next[a as usize] == Some(b);
                assert!(reverse ^ segment, "config {config}: edge {a}->{b}");
                if reverse {
                    assert!(
                        !share_face(a as usize, b as usize),
                        "config {config}: {a}-{b}"
                    );
                }
            }
        }
    }

    #[test]
    fn single_corner_cases_point_away_from_the_corner() {
        let t = tables();
        for c in 0..8usize {
            for config in [1usize << c, 255 ^ (1 << c)] {
                let tris = t.case(config);
                assert_eq!(tris.len(), 1);
                let [a, b, d] = tris[0].map(|e| midpoint2(e as usize));
                let u: Vec<i32> = (0..3).map(|k| b[k] - a[k]).collect();
                let v: Vec<i32> = (0..3).map(|k| d[k] - a[k]).collect();
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                // Direction from the inside corner(s) towards the outside.
                let corner = [(c & 1) as i32, ((c >> 1) & 1) as i32, ((c >> 2) & 1) as i32];
                let away: Vec<i32> = (0..3).map(|k| 1 - 2 * corner[k]).collect();
                let s = if config == 1 << c { 1 } else { -1 };
                let d: i32 = (0..3).map(|k| n[k] * away[k]).sum();
                assert!(s * d > 0, "config {config}");
            }
        }
    }
}
