//! Sign rules for mesh zero sets (paper IV.C, Fig. 2), and angle-weighted pseudonormals.

use crate::geometry::{dot, normalize, sub, triangle_normal, widen, Feature, V3};
use crate::Mesh;
use rayon::prelude::*;

/// How the inside/outside sign of a zero-set sample is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleSign {
    /// The paper's rules: face normal; on an edge the larger of the two dot products; on a
    /// vertex the common sign of all incident faces, or *ambiguous* (resolved afterwards by the
    /// majority of the 26 neighbours).
    Paper,
    /// Angle-weighted pseudonormals of faces, edges and vertices (Bærentzen and Aanæs):
    /// exact for closed, manifold, consistently oriented meshes.
    Pseudonormal,
}

impl SampleSign {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            SampleSign::Paper => "paper",
            SampleSign::Pseudonormal => "pseudonormal",
        }
    }
}

/// A sign for a sample: +1 outside, −1 inside, or ambiguous.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sign {
    /// +1 outside, −1 inside.
    Known(i8),
    /// The paper's ambiguous vertex case, resolved later by the neighbours.
    Ambiguous,
}

/// Adjacency and normals of a mesh, prepared once for the sign rule.
pub struct SignRule {
    method: SampleSign,
    /// Unit normal per triangle (zero for a degenerate one).
    face_normal: Vec<V3>,
    /// Edge id of edge `k` (opposite corner `k`) of triangle `t`, at `3 t + k`.
    edge_of: Vec<u32>,
    /// Faces of each edge, CSR: `edge_faces[edge_start[e]..edge_start[e + 1]]`.
    edge_start: Vec<u32>,
    edge_faces: Vec<u32>,
    /// Welded vertex id per mesh vertex (exactly coincident positions share one).
    weld: Vec<u32>,
    /// Faces of each welded vertex, CSR.
    vert_start: Vec<u32>,
    vert_faces: Vec<u32>,
    /// Pseudonormals of edges and welded vertices (unnormalised).
    edge_pn: Vec<V3>,
    vert_pn: Vec<V3>,
    signed_volume: f64,
}

impl SignRule {
    /// Builds adjacency (welding exactly coincident vertices) and pseudonormals.
    pub fn new(mesh: &Mesh, method: SampleSign) -> SignRule {
        let weld = weld_vertices(&mesh.positions);
        let nw = weld.iter().map(|&w| w as usize + 1).max().unwrap_or(0);
        let tris = &mesh.triangles;
        let corner = |t: usize, k: usize| widen(mesh.positions[tris[t][k] as usize]);

        let face_normal: Vec<V3> = (0..tris.len())
            .into_par_iter()
            .map(|t| normalize(triangle_normal(corner(t, 0), corner(t, 1), corner(t, 2))))
            .collect();

        // Edges: sort (welded endpoints, slot) and number the distinct keys.
        let mut keys: Vec<(u32, u32, u32)> = Vec::with_capacity(3 * tris.len());
        for (t, tri) in tris.iter().enumerate() {
            for k in 0..3 {
                let a = weld[tri[(k + 1) % 3] as usize];
                let b = weld[tri[(k + 2) % 3] as usize];
                keys.push((a.min(b), a.max(b), (3 * t + k) as u32));
            }
        }
        // The keys are distinct, so any sort gives this one order.
        keys.par_sort_unstable();
        let mut edge_of = vec![0u32; 3 * tris.len()];
        let mut edge_start = vec![0u32];
        let mut edge_faces = Vec::with_capacity(keys.len());
        for (i, &(a, b, slot)) in keys.iter().enumerate() {
            if i > 0 && (keys[i - 1].0, keys[i - 1].1) != (a, b) {
                edge_start.push(edge_faces.len() as u32);
            }
            edge_of[slot as usize] = (edge_start.len() - 1) as u32;
            edge_faces.push(slot / 3);
        }
        edge_start.push(edge_faces.len() as u32);

        // Vertex → faces, CSR.
        let mut count = vec![0u32; nw + 1];
        for tri in tris {
            for &v in tri {
                count[weld[v as usize] as usize + 1] += 1;
            }
        }
        for i in 0..nw {
            count[i + 1] += count[i];
        }
        let vert_start = count.clone();
        let mut fill = count;
        let mut vert_faces = vec![0u32; 3 * tris.len()];
        for (t, tri) in tris.iter().enumerate() {
            for &v in tri {
                let w = weld[v as usize] as usize;
                vert_faces[fill[w] as usize] = t as u32;
                fill[w] += 1;
            }
        }

        let edge_pn = (0..edge_start.len() - 1)
            .into_par_iter()
            .map(|e| {
                let fs = &edge_faces[edge_start[e] as usize..edge_start[e + 1] as usize];
                fs.iter()
                    .fold([0.0; 3], |acc, &f| add3(acc, face_normal[f as usize]))
            })
            .collect();
        // Each corner's angle-weighted normal in parallel, then the sums in corner order.
        let weighted: Vec<V3> = (0..3 * tris.len())
            .into_par_iter()
            .map(|c| {
                let (t, k) = (c / 3, c % 3);
                let p = corner(t, k);
                let u = normalize(sub(corner(t, (k + 1) % 3), p));
                let v = normalize(sub(corner(t, (k + 2) % 3), p));
                let angle = dot(u, v).clamp(-1.0, 1.0).acos();
                scale3(face_normal[t], angle)
            })
            .collect();
        let mut vert_pn = vec![[0.0; 3]; nw];
        for (c, n) in weighted.into_iter().enumerate() {
            let w = weld[tris[c / 3][c % 3] as usize] as usize;
            vert_pn[w] = add3(vert_pn[w], n);
        }
        SignRule {
            method,
            face_normal,
            edge_of,
            edge_start,
            edge_faces,
            weld,
            vert_start,
            vert_faces,
            edge_pn,
            vert_pn,
            signed_volume: mesh.signed_volume(),
        }
    }

    /// True when the mesh encloses negative volume: its faces wind inward.
    pub fn inward(&self) -> bool {
        self.signed_volume < 0.0
    }

    /// The sign of sample `s` whose closest point `cp` lies on `feature` of triangle `tri`,
    /// with the mesh's own orientation (before any inward flip).
    pub fn sign(&self, mesh: &Mesh, s: V3, cp: V3, tri: usize, feature: Feature) -> Sign {
        let p = sub(s, cp);
        let of = |n: V3| -> Sign { Sign::Known(if dot(n, p) < 0.0 { -1 } else { 1 }) };
        match (self.method, feature) {
            (_, Feature::Face) => of(self.face_normal[tri]),
            (SampleSign::Pseudonormal, Feature::Edge(k)) => {
                of(self.edge_pn[self.edge_of[3 * tri + k as usize] as usize])
            }
            (SampleSign::Pseudonormal, Feature::Vertex(k)) => {
                let v = mesh.triangles[tri][k as usize] as usize;
                of(self.vert_pn[self.weld[v] as usize])
            }
            (SampleSign::Paper, Feature::Edge(k)) => {
                let e = self.edge_of[3 * tri + k as usize] as usize;
                let fs =
                    &self.edge_faces[self.edge_start[e] as usize..self.edge_start[e + 1] as usize];
                let best = fs
                    .iter()
                    .map(|&f| dot(self.face_normal[f as usize], p))
                    .fold(0.0f64, |b, d| if d.abs() > b.abs() { d } else { b });
                Sign::Known(if best < 0.0 { -1 } else { 1 })
            }
            (SampleSign::Paper, Feature::Vertex(k)) => {
                let w = self.weld[mesh.triangles[tri][k as usize] as usize] as usize;
                let fs =
                    &self.vert_faces[self.vert_start[w] as usize..self.vert_start[w + 1] as usize];
                let (mut pos, mut neg) = (false, false);
                for &f in fs {
                    let d = dot(self.face_normal[f as usize], p);
                    pos |= d > 0.0;
                    neg |= d < 0.0;
                }
                match (pos, neg) {
                    (true, true) | (false, false) => Sign::Ambiguous,
                    (true, false) => Sign::Known(1),
                    (false, true) => Sign::Known(-1),
                }
            }
        }
    }
}

/// Most triangles a mesh may have: [`feature_code`] must fit in a `u32`.
pub const MAX_TRIANGLES: usize = (u32::MAX / 7) as usize;

/// Packs a triangle and a feature of it into one `u32`: `7 t + f`, with `f` 0 for the face,
/// 1 + k for edge k and 4 + k for vertex k.
#[inline]
pub fn feature_code(tri: usize, feature: Feature) -> u32 {
    let f = match feature {
        Feature::Face => 0,
        Feature::Edge(k) => 1 + k as u32,
        Feature::Vertex(k) => 4 + k as u32,
    };
    7 * tri as u32 + f
}

/// Unpacks a [`feature_code`].
#[inline]
pub fn decode_feature(code: u32) -> (usize, Feature) {
    let f = code % 7;
    let feature = match f {
        0 => Feature::Face,
        1..=3 => Feature::Edge((f - 1) as u8),
        _ => Feature::Vertex((f - 4) as u8),
    };
    ((code / 7) as usize, feature)
}

impl SignRule {
    /// Signs the zero-set samples `band` from the pseudonormal of the feature their final
    /// closest point lies on: exact wherever that closest point is the true one.
    pub fn sign_from_features(&self, mesh: &Mesh, field: &mut super::Field, band: &[u32]) {
        let grid = field.grid;
        let [nx, ny, _] = grid.dims;
        let fld = &*field;
        let signs: Vec<i8> = band
            .par_iter()
            .map(|&s| {
                let s = s as usize;
                let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
                let (tri, f) = decode_feature(fld.feature[s]);
                let c = fld.closest(s).map(|x| x as f64);
                match self.sign(mesh, p, c, tri, f) {
                    Sign::Known(v) => v,
                    Sign::Ambiguous => 1,
                }
            })
            .collect();
        for (&s, v) in band.iter().zip(signs) {
            field.sign[s as usize] = v;
        }
    }
}

fn add3(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale3(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// A welded id per vertex: vertices with bitwise-equal positions (−0.0 taken as 0.0) share
/// one id, numbered in order of first appearance after sorting (deterministic).
pub fn weld_vertices(positions: &[[f32; 3]]) -> Vec<u32> {
    let key = |p: &[f32; 3]| p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    // The keys are distinct (they end in the index), so any sort gives this one order.
    order.par_sort_unstable_by_key(|&i| (key(&positions[i as usize]), i));
    let mut weld = vec![0u32; positions.len()];
    let mut next = 0u32;
    for (n, &i) in order.iter().enumerate() {
        if n > 0 && key(&positions[order[n - 1] as usize]) != key(&positions[i as usize]) {
            next += 1;
        }
        weld[i as usize] = next;
    }
    weld
}
