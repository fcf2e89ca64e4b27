//! Zero-set initialisation for triangle meshes (paper IV.C), parallel over z-slabs.

use super::sign::{decode_feature, feature_code, Sign, SignRule};
use super::Field;
use crate::geometry::{closest_point_triangle, cross, dist2, dot, sub, widen};
use crate::progress::{Progress, Stage};
use crate::{Mesh, Result};
use rayon::prelude::*;

/// Planes of samples per slab task.
const SLAB: usize = 4;

/// For every triangle, every sample of every cell its bounding box touches gets the exact
/// closest point on that triangle when it lies within `sqrt(3)·h` and is nearer than what the
/// sample has (ties keep the lower-numbered triangle); the sign follows the rule for the final
/// closest feature. Returns the zero-set samples in increasing index order.
///
/// The triangles are binned into slabs of [`SLAB`] z-planes; each slab is one task that owns
/// its part of the field and visits its triangles in increasing order, so the result is the
/// sequential one whatever the thread count.
pub fn initialise(mesh: &Mesh, rule: &SignRule, field: &mut Field) -> Vec<u32> {
    let zero = closest_points(mesh, field);
    sign(mesh, rule, field, &zero);
    zero
}

/// The first half of [`initialise`] (paper IV.C): closest points, distances and features of
/// the zero set, without signs (so that the sign rule can be built meanwhile). Returns the
/// zero-set samples in increasing index order.
pub fn closest_points(mesh: &Mesh, field: &mut Field) -> Vec<u32> {
    closest_points_with(mesh, field, Progress::NONE).expect("no progress, no cancel")
}

/// [`closest_points`] reporting each slab done to `progress`, which can cancel it (the field
/// is then left part done).
pub fn closest_points_with(
    mesh: &Mesh,
    field: &mut Field,
    progress: Progress<'_>,
) -> Result<Vec<u32>> {
    let grid = field.grid;
    let band2 = 3.0 * grid.h * grid.h;
    let [nx, ny, nz] = grid.dims;
    if grid.is_empty() {
        return Ok(Vec::new());
    }
    let corners = |t: usize| mesh.triangles[t].map(|v| widen(mesh.positions[v as usize]));
    // Sample box of each triangle: lo[ax]..=hi[ax].
    let boxes: Vec<[[u32; 3]; 2]> = (0..mesh.triangles.len())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = corners(t);
            let mut lo = [0u32; 3];
            let mut hi = [0u32; 3];
            for ax in 0..3 {
                let min = a[ax].min(b[ax]).min(c[ax]);
                let max = a[ax].max(b[ax]).max(c[ax]);
                let top = (grid.dims[ax] - 1) as f64;
                let l = ((min - grid.origin[ax]) / grid.h).floor().clamp(0.0, top);
                let h = ((max - grid.origin[ax]) / grid.h).floor() + 1.0;
                lo[ax] = l as u32;
                hi[ax] = h.clamp(0.0, top) as u32;
            }
            [lo, hi]
        })
        .collect();

    // Triangles of each slab, in increasing order (CSR).
    let slabs = nz.div_ceil(SLAB);
    let mut start = vec![0u32; slabs + 1];
    for [lo, hi] in &boxes {
        for s in lo[2] as usize / SLAB..=hi[2] as usize / SLAB {
            start[s + 1] += 1;
        }
    }
    for s in 0..slabs {
        start[s + 1] += start[s];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; start[slabs] as usize];
    for (t, [lo, hi]) in boxes.iter().enumerate() {
        for s in lo[2] as usize / SLAB..=hi[2] as usize / SLAB {
            members[fill[s] as usize] = t as u32;
            fill[s] += 1;
        }
    }

    let plane = nx * ny;
    let chunk = plane * SLAB;
    let [cx, cy, cz] = &mut field.cp;
    let done = progress.counter(Stage::Distance, slabs as u64);
    let parts: Vec<Vec<u32>> = (
        field.d2.par_chunks_mut(chunk),
        cx.par_chunks_mut(chunk),
        cy.par_chunks_mut(chunk),
        cz.par_chunks_mut(chunk),
        field.feature.par_chunks_mut(chunk),
    )
        .into_par_iter()
        .enumerate()
        .map(|(slab, (d2s, cxs, cys, czs, features))| {
            progress.check()?;
            let k0 = slab * SLAB;
            let k1 = k0 + d2s.len() / plane; // exclusive
            let base = k0 * plane;
            let mut in_set = vec![false; d2s.len()];
            for &t in &members[start[slab] as usize..start[slab + 1] as usize] {
                let t = t as usize;
                let [a, b, c] = corners(t);
                let [lo, hi] = boxes[t];
                // A sample farther from the triangle's plane than the band is farther from
                // the triangle too: skip it before the exact closest point (a small margin
                // keeps rounding from skipping a sample the exact test would take).
                let nrm = cross(sub(b, a), sub(c, a));
                let len2 = dot(nrm, nrm);
                let cut = band2 * len2 * (1.0 + 1e-6);
                let (ka, kb) = ((lo[2] as usize).max(k0), (hi[2] as usize).min(k1 - 1));
                for k in ka..=kb {
                    for j in lo[1] as usize..=hi[1] as usize {
                        for i in lo[0] as usize..=hi[0] as usize {
                            let s = grid.position(i, j, k);
                            let off = dot(nrm, sub(s, a));
                            if off * off > cut {
                                continue;
                            }
                            let (cp, feature) = closest_point_triangle(s, a, b, c);
                            let d2 = dist2(s, cp);
                            let idx = grid.index(i, j, k) - base;
                            if d2 <= band2 && d2 < d2s[idx] as f64 {
                                (cxs[idx], cys[idx], czs[idx]) =
                                    (cp[0] as f32, cp[1] as f32, cp[2] as f32);
                                d2s[idx] = d2 as f32;
                                features[idx] = feature_code(t, feature);
                                in_set[idx] = true;
                            }
                        }
                    }
                }
            }
            done.add(1)?;
            let zero = in_set.iter().enumerate().filter(|(_, &q)| q);
            Ok(zero.map(|(idx, _)| (base + idx) as u32).collect())
        })
        .collect::<Result<_>>()?;
    Ok(parts.concat())
}

/// The second half of [`initialise`]: signs the zero-set samples `zero` by `rule` from the
/// final closest feature (recomputed exactly in f64).
pub fn sign(mesh: &Mesh, rule: &SignRule, field: &mut Field, zero: &[u32]) {
    let grid = field.grid;
    let [nx, ny, _] = grid.dims;
    let plane = nx * ny;
    let corners = |t: usize| mesh.triangles[t].map(|v| widen(mesh.positions[v as usize]));
    let feature = &field.feature;
    let signs: Vec<Sign> = zero
        .par_iter()
        .map(|&g| {
            let g = g as usize;
            let s = grid.position(g % nx, (g / nx) % ny, g / plane);
            let (t, _) = decode_feature(feature[g]);
            let [a, b, c] = corners(t);
            let (cp, feature) = closest_point_triangle(s, a, b, c);
            rule.sign(mesh, s, cp, t, feature)
        })
        .collect();
    for (&g, v) in zero.iter().zip(signs) {
        let g = g as usize;
        (field.sign[g], field.amb[g]) = match v {
            Sign::Known(v) => (v, false),
            Sign::Ambiguous => (0, true),
        };
    }
}
