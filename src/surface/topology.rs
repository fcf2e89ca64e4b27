//! Mesh topology: counts, components, boundary and non-manifold edges, Euler characteristic and
//! genus. Works on vertex indices, not positions: two vertices at the same place are distinct
//! (marching cubes shares vertices by index, so its meshes need no welding).

use crate::Mesh;

/// Topological summary of a triangle mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topology {
    /// Distinct vertex indices used by triangles (unreferenced positions are not counted).
    pub vertices: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Triangles.
    pub faces: usize,
    /// Connected components (triangles joined through shared vertices).
    pub components: usize,
    /// Edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges used by two triangles in the same direction (inconsistent orientation).
    pub misoriented_edges: usize,
    /// `vertices - edges + faces`.
    pub euler: i64,
    /// Sum over components of `(2 - euler_c) / 2`, when the mesh is closed, edge-manifold and
    /// consistently oriented (and every component's characteristic is even).
    pub genus: Option<i64>,
}

impl Topology {
    /// Closed, edge-manifold and consistently oriented: every edge is used by exactly two
    /// triangles in opposite directions.
    pub fn is_watertight(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.misoriented_edges == 0
    }
}

/// Union-find over `0..n` with path halving; the smaller index becomes the root.
struct Sets(Vec<u32>);

impl Sets {
    fn find(&mut self, mut a: u32) -> u32 {
        while self.0[a as usize] != a {
            let up = self.0[self.0[a as usize] as usize];
            self.0[a as usize] = up;
            a = up;
        }
        a
    }

    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.0[hi as usize] = lo;
    }
}

/// The topology of `mesh`, by vertex index. Indices need not be in range of `positions`.
pub fn topology(mesh: &Mesh) -> Topology {
    // Compact the used indices to 0..V.
    let mut used: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let local = |v: u32| used.binary_search(&v).unwrap_or(0) as u32;
    let tris: Vec<[u32; 3]> = mesh.triangles.iter().map(|t| t.map(local)).collect();
    let nv = used.len();

    let mut sets = Sets((0..nv as u32).collect());
    for t in &tris {
        sets.union(t[0], t[1]);
        sets.union(t[1], t[2]);
    }
    // Component numbers in order of their smallest vertex.
    let mut comp = vec![u32::MAX; nv];
    let mut components = 0usize;
    for v in 0..nv as u32 {
        let r = sets.find(v) as usize;
        if comp[r] == u32::MAX {
            comp[r] = components as u32;
            components += 1;
        }
        comp[v as usize] = comp[r];
    }

    // Undirected edges with the direction each triangle uses them in.
    let mut edges: Vec<(u32, u32, bool)> = Vec::with_capacity(3 * tris.len());
    for t in &tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), a < b));
        }
    }
    edges.sort_unstable();

    let mut chi = vec![0i64; components];
    for v in 0..nv {
        chi[comp[v] as usize] += 1;
    }
    for t in &tris {
        chi[comp[t[0] as usize] as usize] += 1;
    }
    let (mut n_edges, mut boundary, mut nonmanifold, mut misoriented) = (0, 0, 0, 0);
    let mut i = 0;
    while i < edges.len() {
        let (a, b, _) = edges[i];
        let mut j = i;
        while j < edges.len() && edges[j].0 == a && edges[j].1 == b {
            j += 1;
        }
        n_edges += 1;
        chi[comp[a as usize] as usize] -= 1;
        match j - i {
            1 => boundary += 1,
            2 if edges[i].2 == edges[i + 1].2 => misoriented += 1,
            2 => {}
            _ => nonmanifold += 1,
        }
        i = j;
    }

    let euler = chi.iter().sum();
    let closed = boundary == 0 && nonmanifold == 0 && misoriented == 0;
    let genus = if closed && chi.iter().all(|c| c % 2 == 0) {
        Some(chi.iter().map(|c| (2 - c) / 2).sum())
    } else {
        None
    };
    Topology {
        vertices: nv,
        edges: n_edges,
        faces: tris.len(),
        components,
        boundary_edges: boundary,
        nonmanifold_edges: nonmanifold,
        misoriented_edges: misoriented,
        euler,
        genus,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh(triangles: Vec<[u32; 3]>) -> Mesh {
        Mesh {
            positions: Vec::new(),
            triangles,
        }
    }

    fn tetrahedron(o: u32) -> Vec<[u32; 3]> {
        vec![
            [o, o + 2, o + 1],
            [o, o + 1, o + 3],
            [o + 1, o + 2, o + 3],
            [o, o + 3, o + 2],
        ]
    }

    #[test]
    fn tetrahedra() {
        let t = topology(&mesh(tetrahedron(0)));
        assert_eq!((t.vertices, t.edges, t.faces), (4, 6, 4));
        assert_eq!((t.components, t.euler, t.genus), (1, 2, Some(0)));
        assert!(t.is_watertight());
        // Two of them, with sparse indices.
        let mut tris = tetrahedron(10);
        tris.extend(tetrahedron(1000));
        let t = topology(&mesh(tris));
        assert_eq!((t.components, t.euler, t.genus), (2, 4, Some(0)));
    }

    #[test]
    fn open_and_bad_meshes_have_no_genus() {
        let t = topology(&mesh(vec![[0, 1, 2]]));
        assert_eq!((t.boundary_edges, t.euler, t.genus), (3, 1, None));
        // One face flipped: three misoriented edges.
        let mut tris = tetrahedron(0);
        tris[0] = [0, 1, 2];
        let t = topology(&mesh(tris));
        assert_eq!((t.misoriented_edges, t.genus), (3, None));
        // Three triangles on one edge.
        let t = topology(&mesh(vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]]));
        assert_eq!((t.nonmanifold_edges, t.boundary_edges), (1, 6));
        assert!(!t.is_watertight());
    }

    #[test]
    fn torus_grid_has_genus_one() {
        // A 4 x 4 quad grid with both directions wrapped.
        let n = 4u32;
        let id = |i: u32, j: u32| (i % n) + n * (j % n);
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            }
        }
        let t = topology(&mesh(tris));
        assert_eq!((t.vertices, t.edges, t.faces), (16, 48, 32));
        assert_eq!((t.euler, t.genus), (0, Some(1)));
    }

    #[test]
    fn empty_mesh() {
        let t = topology(&Mesh::default());
        assert_eq!(
            (t.vertices, t.components, t.euler, t.genus),
            (0, 0, 0, Some(0))
        );
    }
}
