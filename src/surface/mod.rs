//! Marching cubes: the zero isosurface of a signed-distance volume as an indexed, watertight,
//! outward-oriented triangle mesh (the last stage of the decoder, DESIGN.md pipeline).
//!
//! Conventions: a sample below the iso value is inside, a sample equal to it (or NaN) outside.
//! Each cut grid edge gets exactly one vertex, placed by linear interpolation and shared by every
//! cube around the edge. Vertices are numbered in grid order: by z, y, x of the edge's lower
//! sample, then by the edge's axis (x, y, z). Triangles follow in cube order (z, y, x), each cube's
//! in its table order. Triangles wind counter-clockwise seen from outside (the positive side).
//! The case tables are built by [`tables`] at first use; no triangle is dropped, so a vertex
//! placed exactly on a sample can give zero-area triangles, but the mesh stays watertight by index.

mod tables;
pub mod topology;

pub use topology::{topology, Topology};

use crate::volume::Volume;
use crate::{Error, Mesh, Result};
use rayon::prelude::*;

/// Mask bit: the x, y and z edges leaving a sample towards +axis are cut (bits 0, 1, 2).
const CUT_BITS: u8 = 0b0111;
/// Mask bit: the sample is inside.
const INSIDE: u8 = 0b1000;

/// The zero isosurface of `vol` (negative inside). A volume whose data does not match its grid
/// gives an empty mesh; [`try_extract_mesh_at`] says why.
pub fn extract_mesh(vol: &Volume<f32>) -> Mesh {
    extract_mesh_at(vol, 0.0)
}

/// The `iso` isosurface of `vol` (below `iso` is inside); an empty mesh on bad input, see
/// [`try_extract_mesh_at`].
pub fn extract_mesh_at(vol: &Volume<f32>, iso: f32) -> Mesh {
    try_extract_mesh_at(vol, iso).unwrap_or_default()
}

/// The `iso` isosurface of `vol`, or an error when the volume's data does not match its grid, the
/// grid is not finite, `iso` is NaN, or the mesh would need more than `u32::MAX` vertices.
pub fn try_extract_mesh_at(vol: &Volume<f32>, iso: f32) -> Result<Mesh> {
    let grid = vol.grid;
    let n = grid.checked_len()?;
    let [nx, ny, nz] = grid.dims;
    if vol.data.len() != n {
        return Err(Error::invalid(format!(
            "marching cubes: volume has {} samples but its {nx}x{ny}x{nz} grid needs {n}",
            vol.data.len()
        )));
    }
    if !(grid.h.is_finite() && grid.h > 0.0) || grid.origin.iter().any(|o| !o.is_finite()) {
        return Err(Error::invalid(format!(
            "marching cubes: grid origin {:?} and cell width {} must be finite, the width positive",
            grid.origin, grid.h
        )));
    }
    if iso.is_nan() {
        return Err(Error::invalid("marching cubes: iso value is NaN"));
    }
    if nx < 2 || ny < 2 || nz < 2 {
        return Ok(Mesh::default());
    }
    let layer = nx * ny;

    // Pass 1: per sample, its inside bit and which of its three forward edges are cut.
    let mut masks = vec![0u8; n];
    masks
        .par_chunks_mut(layer)
        .enumerate()
        .for_each(|(k, m)| fill_masks(vol, iso, k, m));

    // Vertex numbering: the first vertex of every row of samples (y, z).
    let counts: Vec<u64> = masks
        .par_chunks(nx)
        .map(|row| {
            row.iter()
                .map(|&m| (m & CUT_BITS).count_ones() as u64)
                .sum()
        })
        .collect();
    let mut row_start = Vec::with_capacity(counts.len() + 1);
    let mut total = 0u64;
    for c in &counts {
        row_start.push(total);
        total += c;
    }
    row_start.push(total);
    if total > u32::MAX as u64 {
        return Err(Error::TooLarge(format!(
            "marching cubes: {total} vertices do not fit 32-bit indices"
        )));
    }
    let row_start: Vec<u32> = row_start.into_iter().map(|s| s as u32).collect();

    // Pass 2: vertex positions, one layer of samples per task.
    let mut positions = vec![[0f32; 3]; total as usize];
    let mut slices = Vec::with_capacity(nz);
    let mut rest = positions.as_mut_slice();
    for k in 0..nz {
        let len = (row_start[ny * (k + 1)] - row_start[ny * k]) as usize;
        let (head, tail) = rest.split_at_mut(len);
        slices.push(head);
        rest = tail;
    }
    slices
        .into_par_iter()
        .enumerate()
        .for_each(|(k, out)| place_vertices(vol, iso, &masks, k, out));

    // Pass 3: triangles, one slab of cubes per task, concatenated in slab order.
    let tables = tables::tables();
    let slabs: Vec<Vec<[u32; 3]>> = (0..nz - 1)
        .into_par_iter()
        .map(|k| slab_triangles(tables, grid.dims, &masks, &row_start, k))
        .collect();
    let mut triangles = Vec::with_capacity(slabs.iter().map(Vec::len).sum());
    for s in slabs {
        triangles.extend_from_slice(&s);
    }
    Ok(Mesh {
        positions,
        triangles,
    })
}

/// Masks of layer `k`: [`INSIDE`] and the cut bits of the +x, +y, +z edges.
fn fill_masks(vol: &Volume<f32>, iso: f32, k: usize, out: &mut [u8]) {
    let [nx, ny, nz] = vol.grid.dims;
    let layer = nx * ny;
    let d = &vol.data;
    for j in 0..ny {
        let o = nx * j + layer * k;
        let cur = &d[o..o + nx];
        let up_y = (j + 1 < ny).then(|| &d[o + nx..o + 2 * nx]);
        let up_z = (k + 1 < nz).then(|| &d[o + layer..o + layer + nx]);
        for (i, m) in out[nx * j..nx * (j + 1)].iter_mut().enumerate() {
            let s = cur[i] < iso;
            let mut bits = if s { INSIDE } else { 0 };
            if i + 1 < nx {
                bits |= ((cur[i + 1] < iso) != s) as u8;
            }
            if let Some(y) = up_y {
                bits |= (((y[i] < iso) != s) as u8) << 1;
            }
            if let Some(z) = up_z {
                bits |= (((z[i] < iso) != s) as u8) << 2;
            }
            *m = bits;
        }
    }
}

/// Positions of the vertices owned by layer `k`, in numbering order.
fn place_vertices(vol: &Volume<f32>, iso: f32, masks: &[u8], k: usize, out: &mut [[f32; 3]]) {
    let g = vol.grid;
    let [nx, ny, _] = g.dims;
    let layer = nx * ny;
    let stride = [1, nx, layer];
    let mut next = 0;
    for j in 0..ny {
        for i in 0..nx {
            let idx = i + nx * j + layer * k;
            let m = masks[idx];
            if m & CUT_BITS == 0 {
                continue;
            }
            let at = [i as f64, j as f64, k as f64];
            for (a, &step) in stride.iter().enumerate() {
                if m & (1 << a) == 0 {
                    continue;
                }
                let va = vol.data[idx] as f64;
                let vb = vol.data[idx + step] as f64;
                let mut t = (iso as f64 - va) / (vb - va);
                if !t.is_finite() {
                    t = 0.5;
                }
                let t = t.clamp(0.0, 1.0);
                let mut p = [0f32; 3];
                for b in 0..3 {
                    let c = if b == a { at[b] + t } else { at[b] };
                    p[b] = (g.origin[b] + g.h * c) as f32;
                }
                out[next] = p;
                next += 1;
            }
        }
    }
}

/// Triangles of the cubes between sample layers `k` and `k + 1`.
fn slab_triangles(
    tables: &tables::Tables,
    dims: [usize; 3],
    masks: &[u8],
    row_start: &[u32],
    k: usize,
) -> Vec<[u32; 3]> {
    let [nx, ny, _] = dims;
    let layer = nx * ny;
    // Offset of corner c = (dx, dy, dz) from the cube's lowest sample.
    let corner_offset: [usize; 8] =
        std::array::from_fn(|c| (c & 1) + nx * ((c >> 1) & 1) + layer * ((c >> 2) & 1));
    let mut out = Vec::new();
    for j in 0..ny - 1 {
        // Next vertex number in each of the four sample rows (dy, dz) this row of cubes touches,
        // at the sample of the current cube's lower x.
        let mut next: [u32; 4] = std::array::from_fn(|r| {
            let (dy, dz) = (r & 1, r >> 1);
            row_start[(j + dy) + ny * (k + dz)]
        });
        let rows = [
            j + ny * k,
            j + 1 + ny * k,
            j + ny * (k + 1),
            j + 1 + ny * (k + 1),
        ];
        if rows.iter().all(|&r| row_start[r] == row_start[r + 1]) {
            // No cut edge in any of the four sample rows: every cube in this row is empty.
            continue;
        }
        let row = nx * j + layer * k;
        for i in 0..nx - 1 {
            let base = row + i;
            let m: [u8; 8] = std::array::from_fn(|c| masks[base + corner_offset[c]]);
            let config = (0..8).fold(0usize, |acc, c| {
                acc | ((((m[c] & INSIDE) != 0) as usize) << c)
            });
            let case = tables.case(config);
            if !case.is_empty() {
                // First vertex number owned by the sample at each corner.
                let first: [u32; 8] = std::array::from_fn(|c| {
                    let r = ((c >> 1) & 1) | (((c >> 2) & 1) << 1);
                    if c & 1 == 0 {
                        next[r]
                    } else {
                        next[r] + (m[c & !1] & CUT_BITS).count_ones()
                    }
                });
                let vertex = |e: u8| -> u32 {
                    let a = e / 4;
                    let lo = tables::EDGE_CORNERS[e as usize][0] as usize;
                    first[lo] + (m[lo] & ((1u8 << a) - 1)).count_ones()
                };
                out.extend(case.iter().map(|t| t.map(vertex)));
            }
            for (r, n) in next.iter_mut().enumerate() {
                *n += (m[(r & 1) << 1 | (r >> 1) << 2] & CUT_BITS).count_ones();
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Grid;
    use std::f64::consts::PI;

    /// A cube `[0, 1]^3` sampled `n` times per axis with `f`.
    fn field(n: usize, f: impl Fn([f64; 3]) -> f64) -> Volume<f32> {
        let grid = Grid {
            origin: [0.0; 3],
            h: 1.0 / (n - 1) as f64,
            dims: [n; 3],
        };
        let mut vol = Volume::filled(grid, 0f32);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    vol.set(i, j, k, f(grid.position(i, j, k)) as f32);
                }
            }
        }
        vol
    }

    fn sphere(c: [f64; 3], r: f64) -> impl Fn([f64; 3]) -> f64 {
        move |p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
    }

    fn torus(big: f64, small: f64) -> impl Fn([f64; 3]) -> f64 {
        move |p| {
            let (x, y, z) = (p[0] - 0.5, p[1] - 0.5, p[2] - 0.5);
            let q = (x * x + y * y).sqrt() - big;
            (q * q + z * z).sqrt() - small
        }
    }

    /// Every directed edge is matched exactly once by its reverse, and no triangle repeats an
    /// index.
    fn assert_watertight(mesh: &Mesh) {
        let mut directed: Vec<(u32, u32)> = Vec::with_capacity(3 * mesh.triangles.len());
        for t in &mesh.triangles {
            assert!(t[0] != t[1] && t[1] != t[2] && t[2] != t[0], "{t:?}");
            for k in 0..3 {
                directed.push((t[k], t[(k + 1) % 3]));
            }
        }
        directed.sort_unstable();
        for w in directed.windows(2) {
            assert_ne!(w[0], w[1], "directed edge used twice");
        }
        for &(a, b) in &directed {
            assert!(
                directed.binary_search(&(b, a)).is_ok(),
                "edge {a}->{b} unmatched"
            );
        }
    }

    /// Cut grid edges counted directly from the samples.
    fn cut_edges(vol: &Volume<f32>, iso: f32) -> usize {
        let [nx, ny, nz] = vol.grid.dims;
        let mut n = 0;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let s = vol.get(i, j, k) < iso;
                    n += (i + 1 < nx && (vol.get(i + 1, j, k) < iso) != s) as usize;
                    n += (j + 1 < ny && (vol.get(i, j + 1, k) < iso) != s) as usize;
                    n += (k + 1 < nz && (vol.get(i, j, k + 1) < iso) != s) as usize;
                }
            }
        }
        n
    }

    fn rel(got: f64, want: f64) -> f64 {
        (got - want).abs() / want
    }

    #[test]
    fn sphere_area_volume_and_topology() {
        let r = 0.3;
        for n in [64, 96] {
            let vol = field(n, sphere([0.5; 3], r));
            let mesh = extract_mesh(&vol);
            assert_watertight(&mesh);
            assert_eq!(mesh.positions.len(), cut_edges(&vol, 0.0));
            let area = 4.0 * PI * r * r;
            let volume = 4.0 / 3.0 * PI * r * r * r;
            assert!(rel(mesh.area(), area) < 0.01, "n {n}: area {}", mesh.area());
            assert!(mesh.signed_volume() > 0.0);
            assert!(
                rel(mesh.signed_volume(), volume) < 0.01,
                "n {n}: volume {}",
                mesh.signed_volume()
            );
            let t = topology(&mesh);
            assert_eq!(t.vertices, mesh.positions.len());
            assert_eq!((t.components, t.euler, t.genus), (1, 2, Some(0)));
            assert_eq!((t.boundary_edges, t.nonmanifold_edges), (0, 0));
            // Every vertex lies on the sphere to well within a cell.
            for p in &mesh.positions {
                let d = sphere([0.5; 3], r)([p[0] as f64, p[1] as f64, p[2] as f64]);
                assert!(d.abs() < 0.1 * vol.grid.h, "vertex {p:?} off by {d}");
            }
        }
    }

    #[test]
    fn torus_area_volume_and_genus() {
        let (big, small) = (0.3, 0.1);
        let vol = field(96, torus(big, small));
        let mesh = extract_mesh(&vol);
        assert_watertight(&mesh);
        let area = 4.0 * PI * PI * big * small;
        let volume = 2.0 * PI * PI * big * small * small;
        assert!(rel(mesh.area(), area) < 0.01, "area {}", mesh.area());
        assert!(
            rel(mesh.signed_volume(), volume) < 0.01,
            "volume {}",
            mesh.signed_volume()
        );
        let t = topology(&mesh);
        assert_eq!((t.components, t.euler, t.genus), (1, 0, Some(1)));
    }

    #[test]
    fn two_spheres_are_two_components() {
        let a = sphere([0.27, 0.5, 0.5], 0.2);
        let b = sphere([0.73, 0.5, 0.5], 0.2);
        let mesh = extract_mesh(&field(48, |p| a(p).min(b(p))));
        assert_watertight(&mesh);
        let t = topology(&mesh);
        assert_eq!((t.components, t.euler, t.genus), (2, 4, Some(0)));
        assert!(mesh.signed_volume() > 0.0);
    }

    #[test]
    fn constant_fields_give_empty_meshes() {
        for v in [1.0, 0.0, -1.0] {
            let mesh = extract_mesh(&field(9, |_| v));
            assert!(
                mesh.positions.is_empty() && mesh.triangles.is_empty(),
                "{v}"
            );
        }
    }

    #[test]
    fn one_inside_sample_gives_an_outward_octahedron() {
        let mut vol = field(3, |_| 1.0);
        vol.set(1, 1, 1, -1.0);
        let mesh = extract_mesh(&vol);
        assert_eq!((mesh.positions.len(), mesh.triangles.len()), (6, 8));
        assert_watertight(&mesh);
        let h = vol.grid.h;
        // Each vertex is half way from the centre to a neighbour: the octahedron's volume is
        // (4/3) (h/2)^3.
        let want = 4.0 / 3.0 * (0.5 * h).powi(3);
        assert!(rel(mesh.signed_volume(), want) < 1e-5);
        assert_eq!(topology(&mesh).genus, Some(0));
    }

    #[test]
    fn zero_samples_count_as_outside() {
        let mut vol = field(3, |_| 0.0);
        vol.set(1, 1, 1, -1.0);
        let mesh = extract_mesh(&vol);
        assert_eq!(mesh.triangles.len(), 8);
        // The vertices sit on the zero samples themselves.
        for p in &mesh.positions {
            let d: f64 = (0..3).map(|a| (p[a] as f64 - 0.5).abs()).sum();
            assert!((d - 0.5).abs() < 1e-6, "{p:?}");
        }
        assert!(mesh.signed_volume() > 0.0);
    }

    /// xorshift64*: a tiny seeded generator for noise fields.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn uniform(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn noise(n: usize, seed: u64, levels: Option<i32>) -> Volume<f32> {
        let mut rng = Rng(seed);
        let mut vol = field(n, |_| 0.0);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let edge = [i, j, k].iter().any(|&c| c == 0 || c == n - 1);
                    let mut v = 2.0 * rng.uniform() - 1.0;
                    if let Some(l) = levels {
                        v = (v * l as f64).round();
                    }
                    vol.set(i, j, k, if edge { 1.0 } else { v as f32 });
                }
            }
        }
        vol
    }

    #[test]
    fn noise_fields_are_watertight() {
        for (seed, levels) in [(1, None), (2, None), (3, Some(1)), (4, Some(2))] {
            let vol = noise(24, seed, levels);
            let mesh = extract_mesh(&vol);
            assert!(!mesh.triangles.is_empty());
            assert_watertight(&mesh);
            assert_eq!(mesh.positions.len(), cut_edges(&vol, 0.0));
            let t = topology(&mesh);
            assert_eq!(
                t.vertices,
                mesh.positions.len(),
                "seed {seed}: unused vertex"
            );
            assert_eq!((t.boundary_edges, t.nonmanifold_edges), (0, 0));
            assert!(t.genus.is_some());
            assert!(mesh.signed_volume() > 0.0);
        }
    }

    #[test]
    fn iso_values_other_than_zero() {
        let vol = field(64, sphere([0.5; 3], 0.2));
        let mesh = extract_mesh_at(&vol, 0.1);
        assert_watertight(&mesh);
        assert!(rel(mesh.signed_volume(), 4.0 / 3.0 * PI * 0.027) < 0.01);
        // Above every sample: all inside, nothing to extract.
        assert!(extract_mesh_at(&vol, 10.0).triangles.is_empty());
    }

    #[test]
    fn output_is_deterministic() {
        let vol = noise(20, 9, None);
        assert_eq!(extract_mesh(&vol), extract_mesh(&vol));
    }

    #[test]
    fn bad_volumes_are_errors() {
        let mut vol = field(4, |_| 1.0);
        vol.data.pop();
        assert!(matches!(
            try_extract_mesh_at(&vol, 0.0),
            Err(Error::Invalid(_))
        ));
        assert_eq!(extract_mesh(&vol), Mesh::default());
        let vol = field(4, |_| 1.0);
        assert!(try_extract_mesh_at(&vol, f32::NAN).is_err());
        let mut vol = field(4, |p| p[0] - 0.5);
        vol.grid.h = f64::NAN;
        assert!(try_extract_mesh_at(&vol, 0.0).is_err());
        // NaN samples are outside and never give NaN vertices.
        let mut vol = field(5, sphere([0.5; 3], 0.3));
        vol.set(2, 2, 2, f32::NAN);
        let mesh = extract_mesh(&vol);
        assert!(mesh.validate("nan").is_ok());
        assert_watertight(&mesh);
    }
}
