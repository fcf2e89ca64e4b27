//! Chord compensation: marching cubes' vertices move so that each flat triangle straddles the
//! curved iso surface instead of lying on one side of it (DESIGN.md, "Marching cubes").
//!
//! A triangle whose corners lie on a curved surface is a chord of it: its inside lies on the
//! surface's concave side, by up to the sagitta. Where the signed distance across a triangle is
//! quadratic and zero at the corners, its mean over the triangle is the mean of its values at the
//! three edge midpoints (the quadratic Lagrange basis of the corners integrates to zero). So
//! every vertex moves along the normal by minus the mean signed distance at the midpoints of
//! the edges that end at it. Values, gradients and normals come from the Catmull-Rom tricubic
//! interpolant of the volume, whose restriction to a grid edge is the cubic the vertex was
//! placed on; a midpoint's distance is its value over the mean gradient length at the edge's
//! two ends (to first order). The triangles are unchanged, and no vertex moves more than
//! [`MAX_MOVE`]. Where the interpolant would need samples beyond the grid, or its gradient
//! vanishes, nothing is measured or moved.

use crate::volume::Volume;
use crate::Mesh;
use rayon::prelude::*;

/// The longest move of a vertex, in cells.
pub const MAX_MOVE: f64 = 0.25;

/// The Catmull-Rom weights of the samples at `−1, 0, 1, 2` for a point at `t ∈ [0, 1)`.
#[inline]
fn catmull_rom(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The derivatives in `t` of [`catmull_rom`]'s weights.
#[inline]
fn catmull_rom_slope(t: f64) -> [f64; 4] {
    let t2 = t * t;
    [
        0.5 * (-3.0 * t2 + 4.0 * t - 1.0),
        0.5 * (9.0 * t2 - 10.0 * t),
        0.5 * (-9.0 * t2 + 8.0 * t + 1.0),
        0.5 * (3.0 * t2 - 2.0 * t),
    ]
}

/// `x.floor()` for the `x` a stencil can use (`None` outside `[1, dims − 2)`, NaN included),
/// by integer conversion: the same value, without the library call `floor` is on x86-64's
/// baseline.
#[inline]
fn floor_within(x: f64, n: usize) -> Option<usize> {
    // Truncation is the floor for x >= 0; below 1 nothing is in range anyway.
    let f = x as i64;
    (x >= 1.0 && f >= 1 && (f as usize) + 2 < n).then_some(f as usize)
}

/// The interpolant's samples around `p` (grid coordinates, in samples): the index of the
/// first of the 4×4×4 samples, and per axis the position within the cell; `None` where the
/// samples are not all inside the grid.
struct Stencil {
    first: usize,
    t: [f64; 3],
}

impl Stencil {
    #[inline]
    fn at(vol: &Volume<f32>, p: [f64; 3]) -> Option<Stencil> {
        let [nx, ny, _] = vol.grid.dims;
        let mut corner = [0usize; 3];
        let mut t = [0.0; 3];
        for a in 0..3 {
            let f = floor_within(p[a], vol.grid.dims[a])?;
            corner[a] = f - 1;
            t[a] = p[a] - f as f64;
        }
        let first = corner[0] + nx * (corner[1] + ny * corner[2]);
        Some(Stencil { first, t })
    }

    /// The Catmull-Rom weights along each axis.
    #[inline]
    fn weights(&self) -> [[f64; 4]; 3] {
        self.t.map(catmull_rom)
    }

    /// The four samples of row `j` in plane `k` of the stencil.
    #[inline]
    fn row<'a>(&self, vol: &'a Volume<f32>, j: usize, k: usize) -> &'a [f32; 4] {
        let [nx, ny, _] = vol.grid.dims;
        let at = self.first + nx * (j + ny * k);
        vol.data[at..at + 4].try_into().expect("four samples")
    }
}

/// The tricubic interpolant of `vol` and its gradient at `p` (grid coordinates, in samples);
/// `None` where its 4×4×4 samples are not all inside the grid, or it is not finite.
pub(super) fn tricubic(vol: &Volume<f32>, p: [f64; 3]) -> Option<(f64, [f64; 3])> {
    let st = Stencil::at(vol, p)?;
    let (w, dw) = (st.weights(), st.t.map(catmull_rom_slope));
    // Separably: along x for each of the 16 rows, then y, then z. Per z-plane: the value,
    // d/dx and d/dy after the x and y passes.
    // The largest |sample|, per row position (the maximum of a set, in any order: a chain
    // of maxima through all 64 would be the interpolant's slowest part).
    let mut largest = [0f32; 4];
    let mut planes = [[0.0f64; 3]; 4];
    for (k, plane) in planes.iter_mut().enumerate() {
        for j in 0..4 {
            let (mut v, mut dv) = (0.0, 0.0);
            let row = st.row(vol, j, k);
            for (i, &s) in row.iter().enumerate() {
                largest[i] = largest[i].max(s.abs());
                let s = s as f64;
                v += w[0][i] * s;
                dv += dw[0][i] * s;
            }
            plane[0] += w[1][j] * v;
            plane[1] += w[1][j] * dv;
            plane[2] += dw[1][j] * v;
        }
    }
    let (mut f, mut g) = (0.0, [0.0; 3]);
    for (k, plane) in planes.iter().enumerate() {
        f += w[2][k] * plane[0];
        g[0] += w[2][k] * plane[1];
        g[1] += w[2][k] * plane[2];
        g[2] += dw[2][k] * plane[0];
    }
    let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let largest = largest[0].max(largest[1]).max(largest[2].max(largest[3])) as f64;
    // A gradient that is rounding noise of the samples gives no normal.
    (f.is_finite() && n.is_finite() && n > 1e-6 * largest).then_some((f, g))
}

/// The tricubic interpolant's value alone at `p` (as [`tricubic`], without the gradient).
pub(super) fn value(vol: &Volume<f32>, p: [f64; 3]) -> Option<f64> {
    let st = Stencil::at(vol, p)?;
    let w = st.weights();
    let mut f = 0.0;
    for k in 0..4 {
        let mut plane = 0.0;
        for j in 0..4 {
            let r = st.row(vol, j, k).map(f64::from);
            // The row's sum left to right, as `Iterator::sum` (from −0.0, which adds nothing).
            let v = w[0][0] * r[0] + w[0][1] * r[1] + w[0][2] * r[2] + w[0][3] * r[3];
            plane += w[1][j] * v;
        }
        f += w[2][k] * plane;
    }
    f.is_finite().then_some(f)
}

/// Moves the vertices of `mesh`, marching cubes' surface at `iso` of `vol`, to compensate
/// the triangles' chords (see the module documentation).
pub fn compensate(mesh: &mut Mesh, vol: &Volume<f32>, iso: f32) {
    let g = vol.grid;
    let iso = iso as f64;
    let to_grid = |v: [f32; 3]| [0, 1, 2].map(|a| (v[a] as f64 - g.origin[a]) / g.h);
    // Per vertex, its grid coordinates, the unit normal and the gradient's length there
    // (NaN: none).
    let at: Vec<([f64; 3], [f32; 4])> = mesh
        .positions
        .par_iter()
        .map(|&v| {
            let p = to_grid(v);
            let normal = match tricubic(vol, p) {
                Some((_, g)) => {
                    let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                    [g[0] / n, g[1] / n, g[2] / n, n].map(|c| c as f32)
                }
                None => [f32::NAN; 4],
            };
            (p, normal)
        })
        .collect();
    // Per triangle, the distance at each edge's midpoint, in cells: the interpolant's value
    // there over the mean gradient length of the edge's ends. Only for the edges that run
    // from a lower vertex number to a higher one (NaN otherwise, or where there is none): in a
    // watertight mesh every edge is in two triangles, once each way, so each is measured once
    // and each vertex averages over its edges. f32 keeps this at the size of the triangles.
    let midpoints: Vec<[f32; 3]> = mesh
        .triangles
        .par_iter()
        .map(|t| {
            [0, 1, 2].map(|e| {
                let (a, b) = (t[e] as usize, t[(e + 1) % 3] as usize);
                let ((pa, na), (pb, nb)) = (&at[a], &at[b]);
                let slope = 0.5 * (na[3] as f64 + nb[3] as f64);
                if a >= b || slope.is_nan() {
                    return f32::NAN;
                }
                let m = [0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k]));
                // Beyond a cell the first-order distance means little; it is capped there.
                value(vol, m).map_or(f32::NAN, |f| ((f - iso) / slope).clamp(-1.0, 1.0) as f32)
            })
        })
        .collect();
    let mut sum = vec![0.0f64; at.len()];
    let mut count = vec![0u32; at.len()];
    for (t, d) in mesh.triangles.iter().zip(&midpoints) {
        for (e, &d) in d.iter().enumerate().filter(|(_, d)| !d.is_nan()) {
            for v in [t[e], t[(e + 1) % 3]] {
                sum[v as usize] += d as f64;
                count[v as usize] += 1;
            }
        }
    }
    mesh.positions
        .par_iter_mut()
        .zip(at.par_iter())
        .zip(sum.par_iter().zip(&count))
        .for_each(|((v, (p, n)), (&s, &c))| {
            if c == 0 || n[3].is_nan() {
                return;
            }
            let step = (-s / c as f64).clamp(-MAX_MOVE, MAX_MOVE);
            for a in 0..3 {
                v[a] = (g.origin[a] + (p[a] + step * n[a] as f64) * g.h) as f32;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{try_extract_mesh_placed, Placement};
    use crate::volume::Grid;

    fn field(dims: [usize; 3], f: impl Fn([f64; 3]) -> f64) -> Volume<f32> {
        let grid = Grid {
            origin: [-1.0, 2.0, 0.5],
            h: 0.25,
            dims,
        };
        let mut v = Volume::filled(grid, 0f32);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    v.set(i, j, k, f(grid.position(i, j, k)) as f32);
                }
            }
        }
        v
    }

    /// Mean and RMS of `d` at the points `(i, j, k) / 6` in barycentric coordinates of every
    /// triangle: the surface sampled evenly.
    fn surface_stats(m: &Mesh, d: impl Fn([f64; 3]) -> f64) -> (f64, f64) {
        let (mut s, mut s2, mut n) = (0.0, 0.0, 0.0);
        for t in &m.triangles {
            let p = t.map(|v| m.positions[v as usize].map(|c| c as f64));
            for i in 0..=6 {
                for j in 0..=6 - i {
                    let w = [i as f64 / 6.0, j as f64 / 6.0, (6 - i - j) as f64 / 6.0];
                    let q = [0, 1, 2].map(|a| w[0] * p[0][a] + w[1] * p[1][a] + w[2] * p[2][a]);
                    let e = d(q);
                    s += e;
                    s2 += e * e;
                    n += 1.0;
                }
            }
        }
        (s / n, (s2 / n).sqrt())
    }

    /// The signed distance to the sphere of centre `c` and radius `r`.
    fn sphere(c: [f64; 3], r: f64) -> impl Fn([f64; 3]) -> f64 + Copy {
        move |p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt() - r
    }

    #[test]
    fn sphere_triangles_straddle_the_surface() {
        let dist = sphere([2.1, 5.0, 3.9], 1.7);
        let vol = field([28, 26, 27], dist);
        let on = try_extract_mesh_placed(&vol, 0.0, Placement::Cubic).unwrap();
        let moved = try_extract_mesh_placed(&vol, 0.0, Placement::Compensated).unwrap();
        assert_eq!(on.triangles, moved.triangles);
        let (mean_on, rms_on) = surface_stats(&on, dist);
        let (mean_moved, rms_moved) = surface_stats(&moved, dist);
        // Chords of a sphere lie inside it; the moved triangles straddle it.
        assert!(mean_on < -0.5 * rms_on, "{mean_on} {rms_on}");
        assert!(
            mean_moved.abs() < 0.3 * mean_on.abs(),
            "{mean_moved} {mean_on}"
        );
        assert!(rms_moved < 0.7 * rms_on, "{rms_moved} {rms_on}");
    }

    #[test]
    fn planes_stay_where_they_are() {
        let dist = |p: [f64; 3]| 0.48 * p[0] - 0.6 * p[1] + 0.64 * p[2] - 0.3;
        let vol = field([12, 11, 13], dist);
        let on = try_extract_mesh_placed(&vol, 0.05, Placement::Cubic).unwrap();
        let moved = try_extract_mesh_placed(&vol, 0.05, Placement::Compensated).unwrap();
        assert!(!on.triangles.is_empty());
        assert_eq!(on.triangles, moved.triangles);
        for (a, b) in on.positions.iter().zip(&moved.positions) {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-5, "{a:?} {b:?}");
            }
        }
    }

    #[test]
    fn long_chords_move_by_at_most_max_move() {
        // One triangle inscribed in a sphere's equator: its edge midpoints are half the radius
        // (1.1 cells) inside, so each corner moves outward by MAX_MOVE cells and no more.
        let (c, r) = ([1.4, 3.6, 2.3], 0.55);
        let dist = sphere(c, r);
        let vol = field([20, 20, 20], dist);
        let corner = |a: f64| [c[0] + r * a.cos(), c[1] + r * a.sin(), c[2]].map(|v| v as f32);
        let tau = std::f64::consts::TAU;
        let before = Mesh {
            positions: vec![corner(0.0), corner(tau / 3.0), corner(2.0 * tau / 3.0)],
            triangles: vec![[0, 1, 2]],
        };
        let mut after = before.clone();
        compensate(&mut after, &vol, 0.0);
        let h = vol.grid.h;
        for (a, b) in before.positions.iter().zip(&after.positions) {
            let moved = (0..3)
                .map(|k| ((a[k] - b[k]) as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!((moved - MAX_MOVE * h).abs() < 1e-5, "{a:?} {b:?}");
            let out = dist(b.map(|v| v as f64));
            assert!((out - MAX_MOVE * h).abs() < 0.02 * h, "{out}");
        }
    }

    #[test]
    fn nan_and_huge_samples_leave_finite_vertices() {
        let mut vol = field([16, 15, 14], sphere([1.0, 3.8, 2.2], 0.9));
        for (n, v) in vol.data.iter_mut().enumerate() {
            match n % 37 {
                0 => *v = f32::NAN,
                1 => *v = 1e30,
                2 => *v = -f32::MAX,
                _ => {}
            }
        }
        let on = try_extract_mesh_placed(&vol, 0.0, Placement::Cubic).unwrap();
        let moved = try_extract_mesh_placed(&vol, 0.0, Placement::Compensated).unwrap();
        assert!(!on.triangles.is_empty());
        assert_eq!(on.triangles, moved.triangles);
        let h = vol.grid.h;
        for (a, b) in on.positions.iter().zip(&moved.positions) {
            assert!(b.iter().all(|c| c.is_finite()), "{b:?}");
            let d = (0..3)
                .map(|k| ((a[k] - b[k]) as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d <= MAX_MOVE * h * (1.0 + 1e-5), "{a:?} {b:?}");
        }
    }

    #[test]
    fn flat_fields_move_nothing() {
        let dist = |p: [f64; 3]| ((p[0] - 0.4).powi(2) + (p[1] - 3.3).powi(2)).sqrt() - 0.5;
        let vol = field([12, 14, 10], dist);
        let on = try_extract_mesh_placed(&vol, 0.0, Placement::Cubic).unwrap();
        assert!(!on.triangles.is_empty());
        // A constant field has no gradient: nothing moves, and nothing becomes NaN.
        let flat = Volume::filled(vol.grid, 1f32);
        let mut m = on.clone();
        compensate(&mut m, &flat, 0.0);
        assert_eq!(m, on);
    }
}
