//! Marching cubes: the zero isosurface of a signed-distance volume as an indexed, watertight,
//! outward-oriented triangle mesh (the last stage of the decoder, DESIGN.md pipeline).
//!
//! Conventions: a sample below the iso value is inside, a sample equal to it (or NaN) outside.
//! Each cut grid edge gets exactly one vertex, placed on the edge where the cubic through the
//! edge's two samples and their neighbours along it crosses the iso value ([`crossing`]; linear
//! at the grid's border, or by [`Placement::Linear`]), and shared by every cube around the
//! edge; by default ([`Placement::Compensated`]) each vertex then moves off its edge by a
//! fraction of a cell so that flat triangles straddle the curved surface ([`compensate`]).
//! Vertices are numbered in grid order: by z, y, x of the edge's lower sample, then by the
//! edge's axis (x, y, z). Triangles follow in cube order (z, y, x), each cube's in its table
//! order. Triangles wind counter-clockwise seen from outside (the positive side).
//! The case tables are built by [`tables`] at first use; no triangle is dropped, so a vertex
//! placed exactly on a sample can give zero-area triangles, but the mesh stays watertight by index.

pub mod compensate;
pub mod dual;
mod tables;
pub mod topology;

pub use topology::{topology, Topology};

use crate::progress::{Progress, Stage};
use crate::volume::Volume;
use crate::{Error, Mesh, Result};
use rayon::prelude::*;

/// Mask bit: the x, y and z edges leaving a sample towards +axis are cut (bits 0, 1, 2).
const CUT_BITS: u8 = 0b0111;
/// Mask bit: the sample is inside.
const INSIDE: u8 = 0b1000;

/// The cut edges of a mask, `(m & CUT_BITS).count_ones()` (a table: x86-64's baseline has no
/// population count instruction).
#[inline]
fn cuts(m: u8) -> u32 {
    const CUTS: [u8; 8] = [0, 1, 1, 2, 1, 2, 2, 3];
    CUTS[(m & CUT_BITS) as usize] as u32
}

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
/// Vertices are placed on the cubic along their edge, then compensated for the triangles'
/// chords ([`Placement::Compensated`]).
pub fn try_extract_mesh_at(vol: &Volume<f32>, iso: f32) -> Result<Mesh> {
    try_extract_mesh_placed(vol, iso, Placement::Compensated)
}

/// [`try_extract_mesh_at`] reporting to `progress` ([`Stage::Surface`]) per slab of planes and
/// before the compensation, which can cancel it ([`Error::Cancelled`]).
pub fn try_extract_mesh_at_with(
    vol: &Volume<f32>,
    iso: f32,
    progress: Progress<'_>,
) -> Result<Mesh> {
    try_extract_mesh_placed_with(vol, iso, Placement::Compensated, progress)
}

/// Where on its cut edge a vertex goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Linear interpolation of the edge's two samples (the classic rule; fields' reference
    /// isosurfaces use it).
    Linear,
    /// The crossing of the cubic through the edge's samples and their neighbours along it
    /// (linear at the grid's border).
    Cubic,
    /// [`Placement::Cubic`], then each vertex moved along the normal so that the flat
    /// triangles straddle the curved surface instead of lying on one side of it
    /// ([`compensate::compensate`]): for smooth distances such as decoded volumes.
    Compensated,
}

/// Which extractor turns a decoded volume into a mesh (`sdv decode` and `sdv remesh`
/// `--extractor`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Extractor {
    /// Marching cubes with chord compensation ([`try_extract_mesh_at`]): the default.
    #[default]
    MarchingCubes,
    /// Dual contouring ([`dual`]: ENO normals, one vertex per sheet of a cell) followed by
    /// the chord compensation: keeps creases and corners (bench/results/sharp.md).
    Dual,
}

/// The `iso` isosurface of `vol` by the chosen extractor; errors as [`try_extract_mesh_at`].
pub fn try_extract(vol: &Volume<f32>, iso: f32, extractor: Extractor) -> Result<Mesh> {
    match extractor {
        Extractor::MarchingCubes => try_extract_mesh_at(vol, iso),
        Extractor::Dual => {
            let mut mesh = dual::try_extract_dual(vol, iso)?;
            compensate::compensate(&mut mesh, vol, iso);
            Ok(mesh)
        }
    }
}

/// Checks an extractor's input (`what` names the extractor in the errors): the samples fill the
/// grid, its origin and cell width are finite (the width positive), the iso value is a number.
/// `Ok(false)` when the grid has no cell (fewer than two samples along an axis): no surface.
fn checked_input(vol: &Volume<f32>, iso: f32, what: &str) -> Result<bool> {
    let grid = vol.grid;
    let n = grid.checked_len()?;
    let [nx, ny, nz] = grid.dims;
    if vol.data.len() != n {
        return Err(Error::invalid(format!(
            "{what}: volume has {} samples but its {nx}x{ny}x{nz} grid needs {n}",
            vol.data.len()
        )));
    }
    if !(grid.h.is_finite() && grid.h > 0.0) || grid.origin.iter().any(|o| !o.is_finite()) {
        return Err(Error::invalid(format!(
            "{what}: grid origin {:?} and cell width {} must be finite, the width positive",
            grid.origin, grid.h
        )));
    }
    if iso.is_nan() {
        return Err(Error::invalid(format!("{what}: iso value is NaN")));
    }
    Ok(nx >= 2 && ny >= 2 && nz >= 2)
}

/// [`try_extract_mesh_at`] with the vertex placement chosen.
pub fn try_extract_mesh_placed(vol: &Volume<f32>, iso: f32, place: Placement) -> Result<Mesh> {
    try_extract_mesh_placed_with(vol, iso, place, Progress::NONE)
}

/// [`try_extract_mesh_placed`] reporting as [`try_extract_mesh_at_with`] does.
pub fn try_extract_mesh_placed_with(
    vol: &Volume<f32>,
    iso: f32,
    place: Placement,
    progress: Progress<'_>,
) -> Result<Mesh> {
    let grid = vol.grid;
    if !checked_input(vol, iso, "marching cubes")? {
        return Ok(Mesh::default());
    }
    let nz = grid.dims[2];
    let chunk = nz.div_ceil(8 * rayon::current_num_threads()).max(8);
    // The cells, then the vertices' compensation (about a third of the time).
    let compensated = if place == Placement::Compensated {
        0.7
    } else {
        1.0
    };
    let done = (progress.part(0.0, compensated)).counter(Stage::Surface, nz.div_ceil(chunk) as u64);
    let chunks: Vec<Chunk> = (0..nz.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            progress.check()?;
            let out = extract_chunk(vol, iso, place, c * chunk, ((c + 1) * chunk).min(nz))?;
            done.add(1)?;
            Ok(out)
        })
        .collect::<Result<_>>()?;

    // Chunk-local vertex numbers become global: add the vertices of the chunks before.
    let mut bases = Vec::with_capacity(chunks.len());
    let mut total = 0u64;
    for c in &chunks {
        bases.push(total);
        total += c.positions.len() as u64;
    }
    if total > u32::MAX as u64 {
        return Err(too_many_vertices(total));
    }
    let mut positions = vec![[0f32; 3]; total as usize];
    let mut triangles = vec![[0u32; 3]; chunks.iter().map(|c| c.triangles.len()).sum()];
    let mut p_rest = positions.as_mut_slice();
    let mut t_rest = triangles.as_mut_slice();
    let mut parts = Vec::with_capacity(chunks.len());
    for (c, &base) in chunks.iter().zip(&bases) {
        let (p, pr) = p_rest.split_at_mut(c.positions.len());
        let (t, tr) = t_rest.split_at_mut(c.triangles.len());
        parts.push((c, base as u32, p, t));
        p_rest = pr;
        t_rest = tr;
    }
    parts.into_par_iter().for_each(|(c, base, p, t)| {
        p.copy_from_slice(&c.positions);
        for (o, tri) in t.iter_mut().zip(&c.triangles) {
            *o = tri.map(|v| v + base);
        }
    });
    let mut mesh = Mesh {
        positions,
        triangles,
    };
    if place == Placement::Compensated {
        progress.report(Stage::Surface, compensated)?;
        compensate::compensate(&mut mesh, vol, iso);
    }
    progress.report(Stage::Surface, 1.0)?;
    Ok(mesh)
}

fn too_many_vertices(n: u64) -> Error {
    Error::TooLarge(format!(
        "marching cubes: {n} vertices do not fit 32-bit indices"
    ))
}

/// Samples per row segment: the unit of the coarse test that decides where to look.
const SEG: usize = 32;

/// Coarse flag of a segment: one of its samples, or the sample after it, is inside.
const SOME_INSIDE: u8 = 1;
/// Coarse flag of a segment: one of its samples, or the sample after it, is outside.
const SOME_OUTSIDE: u8 = 2;
/// Both: the iso surface may cross the segment.
const STRADDLES: u8 = SOME_INSIDE | SOME_OUTSIDE;

/// `slot` of a segment whose masks were not computed (no cut edge starts in it).
const NO_SLOT: u32 = u32::MAX;

/// The vertices (in numbering order) of the sample layers `[k0, k1)` and the triangles of the
/// cubes between layers `k` and `k + 1` for `k` in `[k0, k1)`, `k < nz − 1`. Vertex numbers
/// count from the chunk's first vertex; those of layer `k1` (owned by the next chunk) follow
/// on from the chunk's own.
struct Chunk {
    positions: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
}

/// One layer of samples `k`, cut along x into row segments of [`SEG`] samples: segment `(b, j)`
/// holds the samples `i ∈ [SEG·b, SEG·b + SEG)` of row `j`, at index `b + nb·j`.
struct Layer {
    k: usize,
    /// [`SOME_INSIDE`] / [`SOME_OUTSIDE`] of each segment, counting the sample after it (so
    /// every cube and x edge whose lowest sample is in the segment is covered).
    flags: Vec<u8>,
    /// Where each segment's masks are in `masks`, or [`NO_SLOT`].
    slot: Vec<u32>,
    /// [`SEG`] masks ([`INSIDE`] and the cut bits of the +x, +y, +z edges) per segment whose
    /// samples, or their +y or +z neighbours, straddle the iso value: the only segments that
    /// can own a cut edge.
    masks: Vec<u8>,
    /// First vertex of each segment, counted within the layer; one more entry for the end.
    first: Vec<u32>,
    /// Number of the layer's first vertex within the chunk.
    base: u32,
}

/// The sample span along x of segment `b` in a row of `nx` samples.
#[inline]
fn span(b: usize, nx: usize) -> std::ops::Range<usize> {
    SEG * b..(SEG * b + SEG).min(nx)
}

/// Flags of layer `k` (the coarse test: one read of each sample).
fn layer_flags(vol: &Volume<f32>, iso: f32, k: usize, flags: &mut Vec<u8>) {
    let [nx, ny, _] = vol.grid.dims;
    let nb = nx.div_ceil(SEG);
    let layer = &vol.data[nx * ny * k..nx * ny * (k + 1)];
    flags.clear();
    flags.resize(nb * ny, 0);
    for (f, row) in flags.chunks_exact_mut(nb).zip(layer.chunks_exact(nx)) {
        for (b, f) in f.iter_mut().enumerate() {
            let s = span(b, nx);
            let v = &row[s.start..(s.end + 1).min(nx)];
            let inside: u32 = v.iter().map(|&v| (v < iso) as u32).sum();
            *f = ((inside > 0) as u8 * SOME_INSIDE)
                | ((inside < v.len() as u32) as u8 * SOME_OUTSIDE);
        }
    }
}

/// Masks and vertex numbering of layer `l` (its flags set), given the flags of layer `k + 1`
/// (empty for the last layer); with `positions`, also its vertices.
fn layer_masks(
    vol: &Volume<f32>,
    iso: f32,
    place: Placement,
    l: &mut Layer,
    up: &[u8],
    positions: Option<&mut Vec<[f32; 3]>>,
) {
    let [nx, ny, nz] = vol.grid.dims;
    let nb = nx.div_ceil(SEG);
    let k = l.k;
    let plane = nx * ny;
    let d = &vol.data;
    l.slot.clear();
    l.slot.resize(nb * ny, NO_SLOT);
    l.first.clear();
    l.masks.clear();
    let mut count = 0u32;
    for j in 0..ny {
        let o = nx * j + plane * k;
        let cur = &d[o..o + nx];
        let up_y = (j + 1 < ny).then(|| &d[o + nx..o + 2 * nx]);
        let up_z = (k + 1 < nz).then(|| &d[o + plane..o + plane + nx]);
        for b in 0..nb {
            let g = b + nb * j;
            l.first.push(count);
            let mut f = l.flags[g];
            if j + 1 < ny {
                f |= l.flags[g + nb];
            }
            if k + 1 < nz {
                f |= up[g];
            }
            if f != STRADDLES {
                continue;
            }
            let s = span(b, nx);
            let at = l.masks.len();
            l.masks.resize(at + SEG, 0);
            let m = &mut l.masks[at..at + s.len()];
            for (m, &v) in m.iter_mut().zip(&cur[s.clone()]) {
                *m = (v < iso) as u8 * INSIDE;
            }
            // Cut bits: the edge's far sample is on the other side.
            let last = s.end.min(nx - 1) - s.start;
            for (t, m) in m[..last].iter_mut().enumerate() {
                let far = (cur[s.start + t + 1] < iso) as u8 * INSIDE;
                *m |= ((*m ^ far) >> 3) & 1;
            }
            if let Some(y) = up_y {
                for (m, &v) in m.iter_mut().zip(&y[s.clone()]) {
                    let far = (v < iso) as u8 * INSIDE;
                    *m |= ((*m ^ far) >> 2) & 2;
                }
            }
            if let Some(z) = up_z {
                for (m, &v) in m.iter_mut().zip(&z[s.clone()]) {
                    let far = (v < iso) as u8 * INSIDE;
                    *m |= ((*m ^ far) >> 1) & 4;
                }
            }
            count += m.iter().map(|&m| cuts(m)).sum::<u32>();
            l.slot[g] = (at / SEG) as u32;
        }
    }
    l.first.push(count);
    let Some(out) = positions else {
        return;
    };
    let g = vol.grid;
    let stride = [1, nx, plane];
    for (g_idx, &s) in l.slot.iter().enumerate() {
        if s == NO_SLOT {
            continue;
        }
        let (b, j) = (g_idx % nb, g_idx / nb);
        let masks = &l.masks[s as usize * SEG..][..SEG];
        for (i, &m) in span(b, nx).zip(masks) {
            if m & CUT_BITS == 0 {
                continue;
            }
            let idx = i + nx * j + plane * k;
            let at = [i as f64, j as f64, k as f64];
            for (a, &step) in stride.iter().enumerate() {
                if m & (1 << a) == 0 {
                    continue;
                }
                let pa = [i, j, k][a];
                let (before, after) = if place != Placement::Linear && pa >= 1 && pa + 2 < g.dims[a]
                {
                    (Some(d[idx - step] as f64), Some(d[idx + 2 * step] as f64))
                } else {
                    (None, None)
                };
                let t = crossing(
                    before,
                    d[idx] as f64,
                    d[idx + step] as f64,
                    after,
                    iso as f64,
                );
                let mut pos = [0f32; 3];
                for c in 0..3 {
                    let x = if c == a { at[c] + t } else { at[c] };
                    pos[c] = (g.origin[c] + g.h * x) as f32;
                }
                out.push(pos);
            }
        }
    }
}

/// Where the `iso` crossing lies on the edge from a sample of value `va` (`t = 0`) to the next
/// of value `vb` (`t = 1`): the linear estimate, then, when the samples `before` the edge and
/// `after` it exist, one Newton step from it on the Catmull-Rom cubic through the four (more
/// steps changed no PSNR measured). The step is kept only if it stays strictly inside the edge
/// with the cubic rising (or falling) there as the edge does; else the linear crossing, so no
/// vertex lands on a sample that the linear placement keeps off it. The cubic reproduces
/// lines and parabolas exactly; on the horse's whole file at 256 the surface is 0.77 dB
/// closer.
fn crossing(before: Option<f64>, va: f64, vb: f64, after: Option<f64>, iso: f64) -> f64 {
    let t = (iso - va) / (vb - va);
    let linear = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let (Some(vm), Some(vp)) = (before, after) else {
        return linear;
    };
    // The cubic's coefficients: va + c1·t + c2·t² + c3·t³.
    let c1 = 0.5 * (vb - vm);
    let c2 = vm - 2.5 * va + 2.0 * vb - 0.5 * vp;
    let c3 = 0.5 * (vp - vm) + 1.5 * (va - vb);
    let t = linear;
    let f = va - iso + t * (c1 + t * (c2 + t * c3));
    let df = c1 + t * (2.0 * c2 + t * 3.0 * c3);
    let step = t - f / df;
    if df * (vb - va) > 0.0 && step > 0.0 && step < 1.0 {
        step
    } else {
        linear
    }
}

impl Layer {
    fn new(k: usize) -> Layer {
        Layer {
            k,
            flags: Vec::new(),
            slot: Vec::new(),
            masks: Vec::new(),
            first: Vec::new(),
            base: 0,
        }
    }

    /// Vertices owned by the layer.
    fn vertices(&self) -> u32 {
        self.first.last().copied().unwrap_or(0)
    }

    /// The masks of segment `g` into `out[..SEG]`, and the first of segment `g + 1` (if
    /// `next`) into `out[SEG]`: the stored ones, or for a segment without masks its uniform
    /// inside bit.
    fn row_masks(&self, g: usize, next: bool, out: &mut [u8; SEG + 1]) {
        let uniform = |g: usize| {
            if self.flags[g] == SOME_INSIDE {
                INSIDE
            } else {
                0
            }
        };
        match self.slot[g] {
            NO_SLOT => out[..SEG].fill(uniform(g)),
            s => out[..SEG].copy_from_slice(&self.masks[s as usize * SEG..][..SEG]),
        }
        if next {
            out[SEG] = match self.slot[g + 1] {
                NO_SLOT => uniform(g + 1),
                s => self.masks[s as usize * SEG],
            };
        }
    }
}

/// Marching cubes over layers `[k0, k1)`: each layer's flags, masks and vertices, then the
/// triangles of each slab once both its layers are done, so every sample is read from memory
/// about once and then from cache.
fn extract_chunk(
    vol: &Volume<f32>,
    iso: f32,
    place: Placement,
    k0: usize,
    k1: usize,
) -> Result<Chunk> {
    let [_, _, nz] = vol.grid.dims;
    let tables = tables::tables();
    let mut out = Chunk {
        positions: Vec::new(),
        triangles: Vec::new(),
    };
    let last = k1.min(nz - 1);
    let mut prev: Option<Layer> = None;
    let mut cur = Layer::new(k0);
    layer_flags(vol, iso, k0, &mut cur.flags);
    let mut up = Layer::new(k0 + 1);
    let mut base = 0u64;
    for k in k0..=last {
        if k + 1 < nz {
            up.k = k + 1;
            layer_flags(vol, iso, k + 1, &mut up.flags);
        } else {
            up.flags.clear();
        }
        let own = k < k1;
        layer_masks(
            vol,
            iso,
            place,
            &mut cur,
            &up.flags,
            own.then_some(&mut out.positions),
        );
        cur.base = base as u32;
        base += cur.vertices() as u64;
        if base > u32::MAX as u64 {
            return Err(too_many_vertices(base));
        }
        if let Some(p) = &prev {
            slab_triangles(tables, vol.grid.dims, p, &cur, &mut out.triangles);
        }
        // Recycle the buffers: the layer below becomes the next `up`.
        let spare = prev.replace(cur);
        cur = std::mem::replace(&mut up, spare.unwrap_or_else(|| Layer::new(0)));
    }
    Ok(out)
}

/// Triangles of the cubes between layers `lo` and `hi = lo + 1`, visiting only the row segments
/// whose corners straddle the iso value, and in them only the cubes that are cut.
fn slab_triangles(
    tables: &tables::Tables,
    dims: [usize; 3],
    lo: &Layer,
    hi: &Layer,
    out: &mut Vec<[u32; 3]>,
) {
    let [nx, ny, _] = dims;
    let nb = nx.div_ceil(SEG);
    // Row r = dy + 2·dz of the four sample rows (dy, dz) a row of cubes touches.
    let layers = [lo, lo, hi, hi];
    let mut masks = [[0u8; SEG + 1]; 4];
    // First vertex owned by each sample of the four rows (and the sample after).
    let mut first = [[0u32; SEG + 1]; 4];
    for j in 0..ny - 1 {
        for b in 0..nb {
            let g = b + nb * j;
            let f = lo.flags[g] | lo.flags[g + nb] | hi.flags[g] | hi.flags[g + nb];
            if f != STRADDLES {
                continue;
            }
            let s = span(b, nx);
            let cubes = s.end.min(nx - 1) - s.start;
            let (mut all_in, mut any_in) = (u64::MAX, 0u64);
            for r in 0..4 {
                let l = layers[r];
                let gr = g + nb * (r & 1);
                l.row_masks(gr, b + 1 < nb, &mut masks[r]);
                let mut next = l.base + l.first[gr];
                let mut inside = 0u64;
                for (x, (&m, f)) in masks[r].iter().zip(first[r].iter_mut()).enumerate() {
                    *f = next;
                    next += cuts(m);
                    inside |= (((m & INSIDE) != 0) as u64) << x;
                }
                all_in &= inside;
                any_in |= inside;
            }
            // Cube x is cut unless its eight corners are all inside or all outside.
            let uniform_in = all_in & (all_in >> 1);
            let uniform_out = !any_in & !(any_in >> 1);
            let mut cut = !(uniform_in | uniform_out) & ((1u64 << cubes) - 1);
            while cut != 0 {
                let x = cut.trailing_zeros() as usize;
                cut &= cut - 1;
                let m: [u8; 8] = std::array::from_fn(|c| masks[c >> 1][x + (c & 1)]);
                let config = (0..8).fold(0usize, |acc, c| {
                    acc | ((((m[c] & INSIDE) != 0) as usize) << c)
                });
                let corner_first: [u32; 8] = std::array::from_fn(|c| first[c >> 1][x + (c & 1)]);
                let vertex = |e: u8| -> u32 {
                    let a = e / 4;
                    let c = tables::EDGE_CORNERS[e as usize][0] as usize;
                    corner_first[c] + cuts(m[c] & ((1u8 << a) - 1))
                };
                out.extend(tables.case(config).iter().map(|t| t.map(vertex)));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    /// The extraction as first written, visiting every cell: the oracle the sparse passes
    /// must match triangle for triangle.
    mod dense {
        use super::super::*;

        pub fn extract(vol: &Volume<f32>, iso: f32) -> Mesh {
            let grid = vol.grid;
            let n = grid.len();
            let [nx, ny, nz] = grid.dims;
            if nx < 2 || ny < 2 || nz < 2 {
                return Mesh::default();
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
                panic!("too many vertices");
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
            Mesh {
                positions,
                triangles,
            }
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
        fn place_vertices(
            vol: &Volume<f32>,
            iso: f32,
            masks: &[u8],
            k: usize,
            out: &mut [[f32; 3]],
        ) {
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
                        let pa = [i, j, k][a];
                        let v = |o: usize| vol.data[o] as f64;
                        let (before, after) = if pa >= 1 && pa + 2 < g.dims[a] {
                            (Some(v(idx - step)), Some(v(idx + 2 * step)))
                        } else {
                            (None, None)
                        };
                        let t = crossing(before, v(idx), v(idx + step), after, iso as f64);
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
    }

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
    fn crossings_are_exact_for_lines_and_parabolas() {
        // 2x − 0.6 at x = −1, 0, 1, 2: the linear and the cubic crossing are both 0.3.
        let t = crossing(Some(-2.6), -0.6, 1.4, Some(3.4), 0.0);
        assert!((t - 0.3).abs() < 1e-12, "{t}");
        // x² + x − 0.75 (root 0.5): linear interpolation says 0.375; the cubic is the
        // parabola, and one Newton step on it lands at 0.5089.
        assert!((crossing(None, -0.75, 1.25, None, 0.0) - 0.375).abs() < 1e-12);
        let t = crossing(Some(-0.75), -0.75, 1.25, Some(5.25), 0.0);
        assert!((t - 0.5).abs() < 0.01, "{t}");
        // A cubic that turns against the edge keeps the linear crossing.
        assert_eq!(crossing(Some(-30.0), -1.0, 1.0, Some(30.0), 0.0), 0.5);
        let t = crossing(Some(10.0), -1.0, 3.0, Some(-10.0), 0.0);
        assert!(t > 0.0 && t < 1.0, "{t}");
    }

    #[test]
    fn linear_placement_is_the_classic_rule() {
        let vol = field(12, sphere([0.48, 0.52, 0.45], 0.3));
        let lin = try_extract_mesh_placed(&vol, 0.0, Placement::Linear).unwrap();
        let cub = try_extract_mesh_placed(&vol, 0.0, Placement::Cubic).unwrap();
        assert_eq!(lin.triangles, cub.triangles);
        for (p, q) in lin.positions.iter().zip(&cub.positions) {
            // The same edge, the cubic's point within a cell of the linear one.
            let d: f32 = (0..3).map(|a| (p[a] - q[a]).abs()).sum();
            assert!(d <= vol.grid.h as f32, "{p:?} {q:?}");
        }
        assert_ne!(lin.positions, cub.positions);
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

    /// The sparse passes give the dense oracle's mesh exactly (same vertices, same triangles,
    /// same order) on grids whose x extent is and is not a multiple of the segment length,
    /// with surfaces crossing segment boundaries, noise, NaN samples and other iso values.
    #[test]
    fn sparse_extraction_matches_the_dense_oracle() {
        let mut cases: Vec<(Volume<f32>, f32)> = Vec::new();
        for dims in [
            [70, 41, 37],
            [33, 2, 5],
            [64, 64, 64],
            [31, 45, 29],
            [97, 3, 40],
        ] {
            let grid = Grid {
                origin: [0.1, -0.2, 0.3],
                h: 1.0 / 40.0,
                dims,
            };
            let h = grid.h;
            let centre = grid.position(dims[0] * 3 / 5, dims[1] / 2, dims[2] / 2);
            let mut a = Volume::filled(grid, 0f32);
            let mut rng = Rng(dims.iter().product::<usize>() as u64 | 1);
            for k in 0..dims[2] {
                for j in 0..dims[1] {
                    for i in 0..dims[0] {
                        let p = grid.position(i, j, k);
                        let d =
                            sphere(centre, 0.4 * h * dims[0] as f64)(p).min(torus(0.3, 0.08)(p));
                        a.set(i, j, k, d as f32);
                    }
                }
            }
            cases.push((a.clone(), 0.0));
            cases.push((a.clone(), 0.05));
            let mut b = a.clone();
            for v in b.data.iter_mut() {
                *v = (2.0 * rng.uniform() - 1.0) as f32;
                if rng.next() % 50 == 0 {
                    *v = f32::NAN;
                }
            }
            cases.push((b, 0.0));
            // Sparse specks: single inside samples, some on segment boundaries.
            let mut c = Volume::filled(grid, 1f32);
            for t in 0..40 {
                let i = [0, 31, 32, 33, 63, 64, 65][t % 7].min(dims[0] - 1);
                let j = (t * 7) % dims[1];
                let k = (t * 13) % dims[2];
                c.set(i, j, k, -1.0);
            }
            cases.push((c, 0.0));
        }
        for (vol, iso) in &cases {
            let got = try_extract_mesh_placed(vol, *iso, Placement::Cubic).unwrap();
            let want = dense::extract(vol, *iso);
            assert!(!want.triangles.is_empty(), "{:?}", vol.grid.dims);
            assert_eq!(got.positions.len(), want.positions.len());
            assert!(
                got.positions == want.positions,
                "{:?} iso {iso}",
                vol.grid.dims
            );
            assert!(
                got.triangles == want.triangles,
                "{:?} iso {iso}",
                vol.grid.dims
            );
        }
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
