//! Reference signed distances by brute force: the exact closest point over every triangle and
//! the sign from the generalised winding number. Slow (samples × triangles); for tests and for
//! measuring the transform's error on small grids.

use crate::geometry::{closest_point_triangle, cross, dist2, dot, norm, sub, widen, V3};
use crate::{Grid, Mesh, Volume};
use rayon::prelude::*;

/// Generalised winding number of `mesh` at `p`: the sum of the triangles' signed solid angles
/// over 4π (1 inside a closed outward-wound mesh, 0 outside, −1 inside an inward-wound one).
pub fn winding_number(mesh: &Mesh, p: V3) -> f64 {
    let mut total = 0.0;
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|v| sub(widen(mesh.positions[v as usize]), p));
        let (la, lb, lc) = (norm(a), norm(b), norm(c));
        let det = dot(a, cross(b, c));
        let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
        total += 2.0 * det.atan2(den);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// Exact signed distance on every sample of `grid`: negative where the winding number's
/// magnitude exceeds ½.
pub fn brute_force(mesh: &Mesh, grid: &Grid) -> Volume<f32> {
    let tris: Vec<[V3; 3]> = mesh
        .triangles
        .iter()
        .map(|t| t.map(|v| widen(mesh.positions[v as usize])))
        .collect();
    let data = (0..grid.len())
        .into_par_iter()
        .map(|s| {
            let [nx, ny, _] = grid.dims;
            let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
            let d2 = tris
                .iter()
                .map(|[a, b, c]| dist2(p, closest_point_triangle(p, *a, *b, *c).0))
                .fold(f64::MAX, f64::min);
            let d = d2.sqrt() as f32;
            if winding_number(mesh, p).abs() > 0.5 {
                -d
            } else {
                d
            }
        })
        .collect();
    Volume { grid: *grid, data }
}
