//! Dual contouring (Ju, Losasso, Schaefer and Warren, *Dual Contouring of Hermite Data*, 2002):
//! the `iso` surface of a volume with one vertex per cell whose corners straddle it and one
//! quad (two triangles) per cut grid edge, joining the vertices of the four cells around the
//! edge. Measured against marching cubes in `bench/results/sharp.md` (issue 25, part 2).
//!
//! Hermite data come from the volume itself: each cut edge's crossing is where marching cubes
//! puts its vertex (the cubic along the edge, `super::crossing`), its normal the gradient of the
//! Catmull-Rom tricubic interpolant there (central differences at the grid's border). A cell's
//! vertex minimises the quadric error function `Σ (n·(x − p))²` of its crossings `p`, normals
//! `n`, by the pseudo-inverse truncated at [`SINGULAR_CUT`] and measured from the crossings'
//! mass point, so that a flat patch keeps its vertex near the mass point, a crease puts it on
//! the crease line and a corner on the corner; then it is clamped to its cell.
//!
//! Conventions as [`super::try_extract_mesh_placed`]: below `iso` is inside (NaN outside), the
//! triangles wind counter-clockwise seen from outside. Vertices are numbered in cell order
//! (z, y, x of the cell's lowest sample), triangles in edge order (z, y, x of the edge's lower
//! sample, then its axis). Edges on the grid's border have fewer than four cells and give no
//! quad, so a surface reaching the border is open there. Each quad is cut along the diagonal
//! whose midpoint the interpolant puts closer to the iso value (along a crease, not across it).
//! A cell that holds several sheets of the surface (an ambiguous marching cubes case) gets one
//! vertex per sheet, each sheet its marching cubes polygon (`super::tables::polygons`, whose
//! face rule the neighbouring cell shares), so that sheets passing through one cell stay apart;
//! classic dual contouring's one vertex per cell, which makes them touch at non-manifold
//! edges, is kept as an option for the measurements.

use super::compensate::{tricubic, value};
use crate::progress::Progress;
use crate::volume::Volume;
use crate::{Error, Mesh, Result};
use rayon::prelude::*;

/// Singular values of the quadric below this fraction of the largest are dropped (Ju et al.
/// use 0.1 with unit normals).
pub const SINGULAR_CUT: f64 = 0.1;

/// Cells per slab of work (planes of cells along z).
const SLAB: usize = 8;

/// The `iso` surface of `vol` by dual contouring (see the module documentation), or an error
/// when the volume's data does not match its grid, the grid is not finite, `iso` is NaN, or the
/// mesh would need more than `u32::MAX` vertices.
pub fn try_extract_dual(vol: &Volume<f32>, iso: f32) -> Result<Mesh> {
    try_extract_dual_with(vol, iso, Normals::Eno, true, Progress::NONE)
}

/// Where the crossings' normals come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Normals {
    /// The gradient of the Catmull-Rom tricubic interpolant (smooth, but it blends the faces of
    /// a crease over two cells).
    Tricubic,
    /// Per end of the edge, each component the one-sided difference on the side where the
    /// samples are straighter (essentially non-oscillatory, first order), interpolated along
    /// the edge: one face's normal up to the crease.
    Eno,
    /// [`Normals::Eno`] in cells whose ENO normals open a cone wider than [`FEATURE_COS`]
    /// (Kobbelt et al.'s feature test), [`Normals::Tricubic`] elsewhere.
    Hybrid,
}

/// Two normals of a cell whose cosine is below this make it a feature cell (about 30°).
pub const FEATURE_COS: f64 = 0.87;

/// [`try_extract_dual`] with the normals chosen and, with `per_sheet`, one vertex per sheet of
/// a cell (its marching cubes polygons, `super::tables::polygons`), so that two sheets passing
/// through one cell do not share a vertex (else one vertex per cell, classic dual contouring);
/// `progress` can cancel it between slabs ([`Error::Cancelled`]).
pub fn try_extract_dual_with(
    vol: &Volume<f32>,
    iso: f32,
    normals: Normals,
    per_sheet: bool,
    progress: Progress<'_>,
) -> Result<Mesh> {
    let grid = vol.grid;
    if !super::checked_input(vol, iso, "dual contouring")? {
        return Ok(Mesh::default());
    }
    let [nx, ny, nz] = grid.dims;
    let cells_z = nz - 1;
    // Pass 1: the vertex of every straddling cell, in cell order.
    let sheets = sheet_table(per_sheet);
    // Per slab: (cell id, configuration, vertex count) of each straddling cell, and vertices.
    type Slab = (Vec<(usize, u8, u8)>, Vec<[f32; 3]>);
    let slabs: Vec<Slab> = (0..cells_z.div_ceil(SLAB))
        .into_par_iter()
        .map(|s| {
            progress.check()?;
            let (mut cells, mut out) = (Vec::new(), Vec::new());
            let mut local = Vec::new();
            for k in s * SLAB..((s + 1) * SLAB).min(cells_z) {
                for j in 0..ny - 1 {
                    for i in 0..nx - 1 {
                        local.clear();
                        let c = [i, j, k];
                        if let Some(config) =
                            cell_vertices(vol, iso, normals, sheets, c, &mut local)
                        {
                            let id = i + (nx - 1) * (j + (ny - 1) * k);
                            cells.push((id, config, local.len() as u8));
                            for p in &local {
                                out.push(
                                    [0, 1, 2].map(|a| (grid.origin[a] + grid.h * p[a]) as f32),
                                );
                            }
                        }
                    }
                }
            }
            Ok((cells, out))
        })
        .collect::<Result<_>>()?;
    let total: usize = slabs.iter().map(|s| s.1.len()).sum();
    if total as u64 > u32::MAX as u64 {
        return Err(Error::TooLarge(format!(
            "dual contouring: {total} vertices do not fit 32-bit indices"
        )));
    }
    let mut cells = Vec::new();
    let mut configs = Vec::new();
    let mut first = Vec::new();
    let mut positions = Vec::with_capacity(total);
    for (c, p) in slabs {
        let mut next = positions.len() as u32;
        for (id, config, count) in c {
            cells.push(id);
            configs.push(config);
            first.push(next);
            next += count as u32;
        }
        positions.extend(p);
    }
    // Pass 2: a quad over every cut edge with four cells around it; in each cell the vertex of
    // the sheet that edge `e` (tables' numbering) belongs to.
    let vertex = |c: [usize; 3], e: usize| -> u32 {
        let id = c[0] + (nx - 1) * (c[1] + (ny - 1) * c[2]);
        let at = cells
            .binary_search(&id)
            .expect("a cut edge's cells straddle");
        first[at] + sheets[configs[at] as usize][e] as u32
    };
    let parts: Vec<Vec<[u32; 3]>> = (0..nz.div_ceil(SLAB))
        .into_par_iter()
        .map(|s| {
            progress.check()?;
            let mut tris = Vec::new();
            for k in s * SLAB..((s + 1) * SLAB).min(nz) {
                for j in 0..ny {
                    for i in 0..nx {
                        edge_quads(vol, iso, [i, j, k], &vertex, &positions, &mut tris);
                    }
                }
            }
            Ok(tris)
        })
        .collect::<Result<_>>()?;
    let triangles = parts.into_iter().flatten().collect();
    Ok(Mesh {
        positions,
        triangles,
    })
}

/// True when a sample is inside (below `iso`; NaN is outside).
#[inline]
fn inside(v: f32, iso: f32) -> bool {
    v < iso
}

/// The quads of the cut edges leaving sample `s` towards +x, +y, +z that have four cells.
fn edge_quads(
    vol: &Volume<f32>,
    iso: f32,
    s: [usize; 3],
    vertex: &impl Fn([usize; 3], usize) -> u32,
    positions: &[[f32; 3]],
    out: &mut Vec<[u32; 3]>,
) {
    let dims = vol.grid.dims;
    let at = |p: [usize; 3]| vol.data[p[0] + dims[0] * (p[1] + dims[1] * p[2])];
    let here = inside(at(s), iso);
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        if s[a] + 1 >= dims[a] || s[b] == 0 || s[c] == 0 || s[b] + 1 >= dims[b] {
            continue;
        }
        if s[c] + 1 >= dims[c] {
            continue;
        }
        let mut far = s;
        far[a] += 1;
        if inside(at(far), iso) == here {
            continue;
        }
        // The four cells around the edge, counter-clockwise in the (b, c) plane seen from +a.
        let (lo_axis, hi_axis) = (b.min(c), b.max(c));
        let cell = |db: usize, dc: usize| {
            let mut q = s;
            q[b] -= db;
            q[c] -= dc;
            // The edge in the cell's numbering (super::tables): axis, then its place on the
            // other two axes, the lower one first.
            let rel = |x: usize| s[x] - q[x];
            vertex(q, 4 * a + rel(lo_axis) + 2 * rel(hi_axis))
        };
        let mut quad = [cell(0, 0), cell(1, 0), cell(1, 1), cell(0, 1)];
        // Inside at the lower end: the surface faces +a.
        if !here {
            quad.reverse();
        }
        let [v0, v1, v2, v3] = quad;
        if split_02(vol, iso, positions, quad) {
            out.push([v0, v1, v2]);
            out.push([v0, v2, v3]);
        } else {
            out.push([v0, v1, v3]);
            out.push([v1, v2, v3]);
        }
    }
}

/// Whether quad `q` is better cut along `q[0]`–`q[2]` than along `q[1]`–`q[3]`: the diagonal
/// whose midpoint is nearer the iso surface (by the interpolant's value), else the shorter.
fn split_02(vol: &Volume<f32>, iso: f32, positions: &[[f32; 3]], q: [u32; 4]) -> bool {
    let g = vol.grid;
    let p = q.map(|v| positions[v as usize].map(f64::from));
    let mid = |a: [f64; 3], b: [f64; 3]| -> [f64; 3] {
        [0, 1, 2].map(|c| (0.5 * (a[c] + b[c]) - g.origin[c]) / g.h)
    };
    let d02 = value(vol, mid(p[0], p[2])).map(|f| (f - iso as f64).abs());
    let d13 = value(vol, mid(p[1], p[3])).map(|f| (f - iso as f64).abs());
    match (d02, d13) {
        (Some(x), Some(y)) if x != y => x < y,
        _ => dist2(p[0], p[2]) <= dist2(p[1], p[3]),
    }
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|c| (a[c] - b[c]).powi(2)).sum()
}

/// The eight corner offsets of a cell, bit `a` of the index the offset along axis `a`.
const CORNERS: [[usize; 3]; 8] = [
    [0, 0, 0],
    [1, 0, 0],
    [0, 1, 0],
    [1, 1, 0],
    [0, 0, 1],
    [1, 0, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// The sheet of each edge per configuration (`u8::MAX` for an edge not cut): the marching
/// cubes polygon it is in with `per_sheet`, else sheet 0 for every cut edge.
fn sheet_table(per_sheet: bool) -> &'static [[u8; 12]; 256] {
    use std::sync::OnceLock;
    static TABLES: [OnceLock<[[u8; 12]; 256]>; 2] = [OnceLock::new(), OnceLock::new()];
    TABLES[per_sheet as usize].get_or_init(|| {
        let mut t = [[u8::MAX; 12]; 256];
        for (config, row) in t.iter_mut().enumerate() {
            for (sheet, poly) in super::tables::polygons(config).iter().enumerate() {
                for &e in poly {
                    row[e as usize] = if per_sheet { sheet as u8 } else { 0 };
                }
            }
        }
        t
    })
}

/// The vertices of cell `c` (its lowest sample) in grid coordinates, one per sheet of
/// `sheets` in sheet order, appended to `out`; returns the cell's configuration (bit `n` set
/// when corner `n` is inside), `None` when its corners do not straddle `iso`.
fn cell_vertices(
    vol: &Volume<f32>,
    iso: f32,
    normals: Normals,
    sheets: &[[u8; 12]; 256],
    c: [usize; 3],
    out: &mut Vec<[f64; 3]>,
) -> Option<u8> {
    let dims = vol.grid.dims;
    let idx = |p: [usize; 3]| p[0] + dims[0] * (p[1] + dims[1] * p[2]);
    let corner = |n: usize| [0, 1, 2].map(|a| c[a] + CORNERS[n][a]);
    let v: [f32; 8] = std::array::from_fn(|n| vol.data[idx(corner(n))]);
    let mask: usize = (0..8).map(|n| (inside(v[n], iso) as usize) << n).sum();
    if mask == 0 || mask == 0xff {
        return None;
    }
    let row = &sheets[mask];
    let count = row
        .iter()
        .filter(|&&x| x != u8::MAX)
        .map(|&x| x as usize + 1)
        .max()?;
    for sheet in 0..count as u8 {
        let edges = (0..12).filter(|&e| row[e] == sheet);
        out.push(sheet_vertex(vol, iso, normals, c, &v, edges));
    }
    Some(mask as u8)
}

/// The vertex of the sheet of cell `c` (corner values `v`) through the cut `edges`
/// (`super::tables` numbering): the minimiser of their quadric error function.
fn sheet_vertex(
    vol: &Volume<f32>,
    iso: f32,
    normals: Normals,
    c: [usize; 3],
    v: &[f32; 8],
    edges: impl Iterator<Item = usize>,
) -> [f64; 3] {
    let dims = vol.grid.dims;
    let idx = |p: [usize; 3]| p[0] + dims[0] * (p[1] + dims[1] * p[2]);
    let corner = |n: usize| [0, 1, 2].map(|a| c[a] + CORNERS[n][a]);
    let mut mass = [0.0f64; 3];
    let mut count = 0usize;
    // The crossings: grid coordinates, relative to the cell, lower sample, axis, position.
    let mut found = [([0.0f64; 3], [0.0f64; 3], [0usize; 3], 0usize, 0.0f64); 12];
    for e in edges {
        let [e0, e1] = super::tables::EDGE_CORNERS[e].map(usize::from);
        let a = (0..3).find(|&a| CORNERS[e0][a] != CORNERS[e1][a]).unwrap();
        let lo = corner(e0);
        let step = idx([
            usize::from(a == 0),
            usize::from(a == 1),
            usize::from(a == 2),
        ]);
        let i0 = idx(lo);
        let (before, after) = if lo[a] >= 1 && lo[a] + 2 < dims[a] {
            (
                Some(vol.data[i0 - step] as f64),
                Some(vol.data[i0 + 2 * step] as f64),
            )
        } else {
            (None, None)
        };
        let t = super::crossing(before, v[e0] as f64, v[e1] as f64, after, iso as f64);
        let mut p = lo.map(|x| x as f64);
        p[a] += t;
        let local = [0, 1, 2].map(|x| p[x] - c[x] as f64);
        for x in 0..3 {
            mass[x] += local[x];
        }
        found[count] = (p, local, lo, a, t);
        count += 1;
    }
    let found = &found[..count];
    // Hybrid: the ENO normals where they open a cone wider than FEATURE_COS (a crease or
    // corner), else the tricubic ones.
    let normals = match normals {
        Normals::Hybrid => {
            let eno: Vec<Option<[f64; 3]>> = found
                .iter()
                .map(|&(p, _, lo, a, t)| normal(vol, Normals::Eno, p, lo, a, t))
                .collect();
            let mut feature = false;
            for (x, nx) in eno.iter().enumerate() {
                for ny in &eno[x + 1..] {
                    if let (Some(p), Some(q)) = (nx, ny) {
                        feature |= p[0] * q[0] + p[1] * q[1] + p[2] * q[2] < FEATURE_COS;
                    }
                }
            }
            if feature {
                Normals::Eno
            } else {
                Normals::Tricubic
            }
        }
        n => n,
    };
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    for &(p, local, lo, a, t) in found {
        let Some(n) = normal(vol, normals, p, lo, a, t) else {
            continue;
        };
        let d = n[0] * local[0] + n[1] * local[1] + n[2] * local[2];
        for r in 0..3 {
            for s in 0..3 {
                ata[r][s] += n[r] * n[s];
            }
            atb[r] += n[r] * d;
        }
    }
    let count = count as f64;
    let m = mass.map(|x| x / count);
    // x = m + A⁺ (Aᵀb − AᵀA m), with the truncated pseudo-inverse of AᵀA.
    let mut r = atb;
    for (row, rv) in ata.iter().zip(r.iter_mut()) {
        *rv -= row[0] * m[0] + row[1] * m[1] + row[2] * m[2];
    }
    let (vals, vecs) = eigen_symmetric(ata);
    let largest = vals.iter().cloned().fold(0.0, f64::max);
    let mut x = m;
    if largest > 0.0 {
        // Singular values of A are the square roots of the eigenvalues of AᵀA.
        let cut = SINGULAR_CUT * SINGULAR_CUT * largest;
        for (e, &lambda) in vals.iter().enumerate() {
            if lambda <= cut {
                continue;
            }
            let u = [vecs[0][e], vecs[1][e], vecs[2][e]];
            let proj = (u[0] * r[0] + u[1] * r[1] + u[2] * r[2]) / lambda;
            for a in 0..3 {
                x[a] += proj * u[a];
            }
        }
    }
    [0, 1, 2].map(|a| c[a] as f64 + x[a].clamp(0.0, 1.0))
}

/// The unit normal at crossing `p` (grid coordinates) on the edge from sample `lo` along axis
/// `a` at `t`: the tricubic interpolant's gradient, or at the border the central (one-sided at
/// the grid's faces) differences at the edge's ends, interpolated along it.
fn normal(
    vol: &Volume<f32>,
    normals: Normals,
    p: [f64; 3],
    lo: [usize; 3],
    a: usize,
    t: f64,
) -> Option<[f64; 3]> {
    let smooth = match normals {
        Normals::Tricubic => tricubic(vol, p),
        Normals::Eno | Normals::Hybrid => None,
    };
    let g = match smooth {
        Some((_, g)) => g,
        None if normals != Normals::Tricubic => {
            let mut hi = lo;
            hi[a] += 1;
            let (g0, g1) = (eno(vol, lo), eno(vol, hi));
            [0, 1, 2].map(|x| (1.0 - t) * g0[x] + t * g1[x])
        }
        None => {
            let mut hi = lo;
            hi[a] += 1;
            let (g0, g1) = (differences(vol, lo), differences(vol, hi));
            [0, 1, 2].map(|x| (1.0 - t) * g0[x] + t * g1[x])
        }
    };
    let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    (len.is_finite() && len > 0.0).then(|| g.map(|x| x / len))
}

/// The essentially non-oscillatory differences of `vol` at sample `s`: per axis the one-sided
/// difference whose side has the smaller second difference (central where the stencil leaves
/// the grid).
fn eno(vol: &Volume<f32>, s: [usize; 3]) -> [f64; 3] {
    let dims = vol.grid.dims;
    let central = differences(vol, s);
    let at = |p: [usize; 3]| vol.data[p[0] + dims[0] * (p[1] + dims[1] * p[2])] as f64;
    [0, 1, 2].map(|a| {
        if s[a] < 2 || s[a] + 2 >= dims[a] {
            return central[a];
        }
        let off = |d: isize| {
            let mut q = s;
            q[a] = (s[a] as isize + d) as usize;
            at(q)
        };
        let (m2, m1, c, p1, p2) = (off(-2), off(-1), off(0), off(1), off(2));
        let back = (c - 2.0 * m1 + m2).abs();
        let fwd = (p2 - 2.0 * p1 + c).abs();
        if back < fwd {
            c - m1
        } else if fwd < back {
            p1 - c
        } else {
            0.5 * (p1 - m1)
        }
    })
}

/// Central differences of `vol` at sample `s` (one-sided at the grid's faces).
fn differences(vol: &Volume<f32>, s: [usize; 3]) -> [f64; 3] {
    let dims = vol.grid.dims;
    let at = |p: [usize; 3]| vol.data[p[0] + dims[0] * (p[1] + dims[1] * p[2])] as f64;
    [0, 1, 2].map(|a| {
        let (mut lo, mut hi) = (s, s);
        lo[a] = s[a].saturating_sub(1);
        hi[a] = (s[a] + 1).min(dims[a] - 1);
        (at(hi) - at(lo)) / (hi[a] - lo[a]).max(1) as f64
    })
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 3×3 matrix by cyclic Jacobi rotations.
fn eigen_symmetric(mut m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        let scale = m[0][0].abs() + m[1][1].abs() + m[2][2].abs();
        if off <= 1e-15 * scale || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q] == 0.0 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // m ← Jᵀ m J with J the rotation in the (p, q) plane.
            for row in m.iter_mut() {
                let (mkp, mkq) = (row[p], row[q]);
                row[p] = c * mkp - s * mkq;
                row[q] = s * mkp + c * mkq;
            }
            let (rp, rq) = (m[p], m[q]);
            m[p] = [0, 1, 2].map(|k| c * rp[k] - s * rq[k]);
            m[q] = [0, 1, 2].map(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    ([m[0][0], m[1][1], m[2][2]], v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Grid;

    /// A signed-distance volume of `f` on an `n`³ grid over [−1, 1]³.
    fn volume(n: usize, f: impl Fn([f64; 3]) -> f64) -> Volume<f32> {
        let h = 2.0 / (n - 1) as f64;
        let grid = Grid {
            origin: [-1.0; 3],
            h,
            dims: [n; 3],
        };
        let mut vol = Volume::filled(grid, 0f32);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = grid.position(i, j, k);
                    vol.data[grid.index(i, j, k)] = f(p) as f32;
                }
            }
        }
        vol
    }

    /// The signed distance to the cube [−s, s]³.
    fn cube(s: f64) -> impl Fn([f64; 3]) -> f64 {
        move |p| {
            let q = p.map(|x| x.abs() - s);
            let out = q.map(|x| x.max(0.0));
            let o = (out[0] * out[0] + out[1] * out[1] + out[2] * out[2]).sqrt();
            o + q[0].max(q[1]).max(q[2]).min(0.0)
        }
    }

    fn signed_volume(m: &Mesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| m.positions[v as usize].map(f64::from));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    #[test]
    fn eigen_of_a_rotated_diagonal() {
        let m = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let (mut vals, _) = eigen_symmetric(m);
        vals.sort_by(f64::total_cmp);
        for (v, e) in vals.iter().zip([1.0, 3.0, 5.0]) {
            assert!((v - e).abs() < 1e-12, "{vals:?}");
        }
    }

    #[test]
    fn a_cube_keeps_its_corners_and_volume() {
        // A cube whose faces fall between samples: marching cubes cuts its edges and corners.
        let s = 0.53;
        let vol = volume(24, cube(s));
        let m = try_extract_dual(&vol, 0.0).unwrap();
        let t = super::super::topology(&m);
        assert!(t.is_watertight(), "{t:?}");
        assert_eq!((t.components, t.genus), (1, Some(0)));
        let exact = (2.0 * s).powi(3);
        let v = signed_volume(&m);
        assert!((v - exact).abs() < 0.01 * exact, "volume {v} vs {exact}");
        // Every vertex is within a tenth of a cell of the cube's surface.
        let h = vol.grid.h;
        for p in &m.positions {
            let d = cube(s)(p.map(f64::from));
            assert!(d.abs() < 0.1 * h, "vertex {p:?} at distance {d}");
        }
        // Each of the cube's corners has a vertex near it; marching cubes cuts them off.
        let nearest = |m: &Mesh, corner: [f64; 3]| {
            m.positions
                .iter()
                .map(|p| dist2(p.map(f64::from), corner).sqrt())
                .fold(f64::INFINITY, f64::min)
        };
        let mc = super::super::extract_mesh(&vol);
        for c in 0..8 {
            let corner = [0, 1, 2].map(|a| if c >> a & 1 == 1 { s } else { -s });
            let (dc, mc) = (nearest(&m, corner), nearest(&mc, corner));
            eprintln!("corner {c}: dual {dc}, marching cubes {mc}");
            assert!(
                dc < 0.15 * h && mc > 0.3 * h,
                "corner {corner:?}: {dc} vs {mc}"
            );
        }
    }

    #[test]
    fn a_sphere_is_closed_and_outward() {
        let vol = volume(20, |p| {
            (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.7
        });
        let m = try_extract_dual(&vol, 0.0).unwrap();
        let t = super::super::topology(&m);
        assert!(t.is_watertight(), "{t:?}");
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.7f64.powi(3);
        let v = signed_volume(&m);
        assert!((v - exact).abs() < 0.02 * exact, "volume {v} vs {exact}");
        for p in &m.positions {
            let r = p.map(f64::from);
            let r = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            assert!((r - 0.7).abs() < 0.15 * vol.grid.h, "vertex at radius {r}");
        }
    }

    #[test]
    fn two_sheets_in_a_cell_get_two_vertices() {
        // Two balls around the samples (3, 3, 3) and (4, 4, 4): the cell between them has
        // these two opposite corners inside, one sheet of each ball.
        let n = 9;
        let h = 2.0 / (n - 1) as f64;
        let (a, b) = ([-1.0 + 3.0 * h; 3], [-1.0 + 4.0 * h; 3]);
        let vol = volume(n, |p| {
            let r = |c: [f64; 3]| dist2(p, c).sqrt() - 0.6 * h;
            r(a).min(r(b))
        });
        let m = try_extract_dual_with(&vol, 0.0, Normals::Eno, true, Progress::NONE).unwrap();
        let t = super::super::topology(&m);
        assert!(t.is_watertight(), "{t:?}");
        assert_eq!(t.components, 2, "{t:?}");
        // One vertex per cell (classic dual contouring) joins them at a non-manifold vertex.
        let one = try_extract_dual_with(&vol, 0.0, Normals::Eno, false, Progress::NONE).unwrap();
        let t = super::super::topology(&one);
        assert!(t.nonmanifold_edges > 0 || t.components == 1, "{t:?}");
        assert_eq!(one.positions.len() + 1, m.positions.len());
    }

    #[test]
    fn bad_input_is_an_error() {
        let mut vol = volume(4, |p| p[0]);
        assert!(try_extract_dual(&vol, f32::NAN).is_err());
        vol.data.pop();
        assert!(try_extract_dual(&vol, 0.0).is_err());
    }
}
