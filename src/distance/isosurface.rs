//! Zero-set initialisation for isosurfaces of scalar fields (paper IV.B).
//!
//! The field is evaluated on the (isotropic) distance grid by trilinear interpolation; on the
//! field's own grid that is the field itself. Every corner of a grid cell that contains the
//! isosurface (corners on both sides) is in the zero set, initialised once. Its closest point is
//! the root of the field linearised about the sample, `cp = s + (f0 − f(s)) ∇f / |∇f|²` (the
//! paper's eq. 3 prints `|∇f|`; the root of the linearisation needs its square), with `∇f` by
//! central differences. Optional Newton iterations repeat that step from `cp`, with `f` and
//! `∇f` interpolated there. A step that fails (flat gradient, or a point farther than the cell
//! diagonal, which the true surface cannot be) falls back to the nearest linear crossing on
//! the grid edges from the sample to its 26 neighbours on the other side.
//!
//! [`ZeroSetRule::Surface`] (the default) instead takes the exact closest points on the field's
//! own marching-cubes surface (the reference surface, [`ScalarField::isosurface`]), so that on
//! the field's grid the decoded surface's edge crossings are the reference's wherever it is
//! locally flat: the linearised rule puts the crossing of edge `a–b` at
//! `d_a / (d_a − d_b)` with `d = (f − f0) / |∇f|`, off the field's linear crossing whenever the
//! two gradient norms differ, and misses the one-voxel pieces of an anisotropic field.
//!
//! Sides: `f ≥ f0` is positive (the paper's `f > f0`, with equality on the positive side as
//! marching cubes puts it), `f < f0` negative, so the decoded zero set and marching cubes of
//! the field at `f0` agree on inside and outside. Every sample's sign is known from the field,
//! so signs are not propagated.

use super::sign::{SampleSign, SignRule};
use super::Field;
use crate::field::ScalarField;
use crate::geometry::dist2;
use crate::Result;
use rayon::prelude::*;

/// Where the zero set's closest points come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ZeroSetRule {
    /// Exact closest points on the field's marching-cubes surface (the reference surface).
    #[default]
    Surface,
    /// The paper's gradient-linearised closest points (IV.B), refined by `newton` steps.
    Linear,
}

/// Options of the isosurface zero set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsoOptions {
    /// The iso value `f0`.
    pub iso: f64,
    /// Newton iterations after the linearised step (0: the paper's single step); only for
    /// [`ZeroSetRule::Linear`].
    pub newton: usize,
    /// How the zero set's samples are placed on the isosurface.
    pub rule: ZeroSetRule,
}

impl IsoOptions {
    /// The default rule at `iso`.
    pub fn new(iso: f64) -> IsoOptions {
        IsoOptions {
            iso,
            newton: 0,
            rule: ZeroSetRule::default(),
        }
    }
}

/// The field sampled on the distance grid, and each sample's side (`true`: `f ≥ f0`).
pub fn resample(field: &ScalarField, grid: &crate::Grid) -> Vec<f32> {
    let [nx, ny, _] = grid.dims;
    let same = grid.dims == field.dims
        && grid.origin == field.origin
        && field.spacing.iter().all(|&s| s == grid.h);
    if same {
        return field.data.clone();
    }
    (0..grid.len())
        .into_par_iter()
        .map(|s| {
            let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
            field.value_at(p) as f32
        })
        .collect()
}

/// Positive side of the iso value: `f ≥ f0`, NaN included, compared in `f32` exactly as
/// marching cubes of the field does.
#[inline]
pub fn positive(v: f32, iso: f64) -> bool {
    v.partial_cmp(&(iso as f32)) != Some(std::cmp::Ordering::Less)
}

/// Initialises the zero set of the `opts.iso` isosurface in `field` from the resampled values
/// `values` (see [`resample`]) and sets every sample's sign. Returns the zero-set samples in
/// increasing index order.
pub fn initialise(
    scalar: &ScalarField,
    values: &[f32],
    opts: &IsoOptions,
    field: &mut Field,
) -> Vec<u32> {
    let grid = field.grid;
    let [nx, ny, nz] = grid.dims;
    let side: Vec<bool> = values.iter().map(|&v| positive(v, opts.iso)).collect();
    for (s, &p) in field.sign.iter_mut().zip(&side) {
        *s = if p { 1 } else { -1 };
    }
    // Mark the corners of every mixed cell.
    let mut in_set = vec![false; grid.len()];
    if nx >= 2 && ny >= 2 && nz >= 2 {
        for k in 0..nz - 1 {
            for j in 0..ny - 1 {
                for i in 0..nx - 1 {
                    let base = grid.index(i, j, k);
                    let corners = [
                        base,
                        base + 1,
                        base + nx,
                        base + nx + 1,
                        base + nx * ny,
                        base + nx * ny + 1,
                        base + nx * ny + nx,
                        base + nx * ny + nx + 1,
                    ];
                    let first = side[base];
                    if corners.iter().any(|&c| side[c] != first) {
                        for c in corners {
                            in_set[c] = true;
                        }
                    }
                }
            }
        }
    }
    let zero: Vec<u32> = in_set
        .iter()
        .enumerate()
        .filter(|(_, &q)| q)
        .map(|(i, _)| i as u32)
        .collect();
    let cps: Vec<[f64; 3]> = zero
        .par_iter()
        .map(|&s| closest_point(scalar, values, &side, &grid, s as usize, opts))
        .collect();
    for (&s, cp) in zero.iter().zip(cps) {
        let s = s as usize;
        let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
        for (a, c) in cp.into_iter().enumerate() {
            field.cp[a][s] = c as f32;
        }
        field.d2[s] = dist2(p, cp) as f32;
        field.feature[s] = 0;
    }
    zero
}

/// [`ZeroSetRule::Surface`]: the zero set is every sample within `√3·h` of the field's
/// marching-cubes surface (as for meshes, paper IV.C), with its exact closest point there.
/// Signs come from the field (`values`), except at a sample off the field's own grid with an
/// unambiguous pseudonormal sign: there it is the surface's side, so that sign and distance
/// agree where trilinear interpolation and marching cubes of an anisotropic field disagree,
/// and samples inside a one-voxel marching-cubes piece that interpolation misses keep it. Returns the zero set in increasing index order.
pub fn initialise_surface(
    scalar: &ScalarField,
    values: &[f32],
    iso: f64,
    field: &mut Field,
) -> Result<Vec<u32>> {
    let grid = field.grid;
    let [nx, ny, _] = grid.dims;
    for (s, &v) in field.sign.iter_mut().zip(values) {
        *s = if positive(v, iso) { 1 } else { -1 };
    }
    let mesh = scalar.isosurface(iso as f32)?;
    if mesh.triangles.is_empty() {
        return Ok(Vec::new());
    }
    let side = field.sign.clone();
    let rule = SignRule::new(&mesh, SampleSign::Pseudonormal);
    let zero = super::zero_set::initialise(&mesh, &rule, field);
    // On the field's own samples the side is exact: it orients the surface's normals.
    let on_field = |s: usize| {
        let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
        (0..3).all(|a| {
            let u = (p[a] - scalar.origin[a]) / scalar.spacing[a];
            (u - u.round()).abs() <= 1e-6
        })
    };
    let mut agree = 0i64;
    for &s in &zero {
        let s = s as usize;
        if field.d2[s] > 0.0 && on_field(s) {
            agree += if field.sign[s] == side[s] { 1 } else { -1 };
        }
    }
    let flip: i8 = if agree < 0 { -1 } else { 1 };
    let tiny = (1e-6 * grid.h * grid.h) as f32;
    for &s in &zero {
        let s = s as usize;
        let mesh_side = flip * field.sign[s];
        field.sign[s] = if field.d2[s] > 0.0 && !field.amb[s] && !on_field(s) {
            mesh_side
        } else {
            side[s]
        };
        field.amb[s] = false;
        // A negative sample exactly on the surface stays strictly inside.
        if field.sign[s] < 0 && field.d2[s] == 0.0 {
            field.d2[s] = tiny;
        }
    }
    Ok(zero)
}

/// The closest point of zero-set sample `s` (see the module documentation).
fn closest_point(
    scalar: &ScalarField,
    values: &[f32],
    side: &[bool],
    grid: &crate::Grid,
    s: usize,
    opts: &IsoOptions,
) -> [f64; 3] {
    let [nx, ny, _] = grid.dims;
    let (i, j, k) = (s % nx, (s / nx) % ny, s / (nx * ny));
    let x = grid.position(i, j, k);
    let limit2 = 3.0 * grid.h * grid.h * (1.0 + 1e-9);
    let (lo, hi) = scalar.bounds();
    let mut p = x;
    let mut v = values[s] as f64;
    let mut ok = false;
    for _ in 0..=opts.newton {
        let g = scalar.gradient_at(p);
        let g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        if !(g2.is_finite() && g2 > 0.0 && v.is_finite()) {
            break;
        }
        let t = (opts.iso - v) / g2;
        let q = [0, 1, 2].map(|a| (p[a] + t * g[a]).clamp(lo[a], hi[a]));
        let d2 = dist2(q, x);
        if d2.is_nan() || d2 > limit2 {
            break;
        }
        p = q;
        ok = true;
        v = scalar.value_at(p);
        if (v - opts.iso).abs() <= 1e-9 * opts.iso.abs().max(1.0) {
            break;
        }
    }
    if ok {
        return p;
    }
    edge_crossing(values, side, grid, s, opts.iso).unwrap_or(x)
}

/// The nearest linear crossing of the iso value on the grid edges from sample `s` to its
/// 26-neighbours on the other side.
fn edge_crossing(
    values: &[f32],
    side: &[bool],
    grid: &crate::Grid,
    s: usize,
    iso: f64,
) -> Option<[f64; 3]> {
    let [nx, ny, _] = grid.dims;
    let pos = |t: usize| grid.position(t % nx, (t / nx) % ny, t / (nx * ny));
    let x = pos(s);
    let a = values[s] as f64;
    let mut best: Option<([f64; 3], f64)> = None;
    super::propagate::for_each_neighbour(grid, s, |t| {
        if side[t] == side[s] {
            return;
        }
        let b = values[t] as f64;
        let den = b - a;
        let u = if den != 0.0 && den.is_finite() {
            ((iso - a) / den).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let y = pos(t);
        let c = [0, 1, 2].map(|k| x[k] + u * (y[k] - x[k]));
        let d = dist2(c, x);
        if best.map_or(true, |(_, bd)| d < bd) {
            best = Some((c, d));
        }
    });
    best.map(|(c, _)| c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::ScalarType;

    /// `f = |p − c|` on an `n³` grid of spacing `s`.
    fn sphere(n: usize, s: [f64; 3]) -> ScalarField {
        let c = [0, 1, 2].map(|a| 0.5 * s[a] * (n - 1) as f64);
        let mut data = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let p = [i as f64 * s[0], j as f64 * s[1], k as f64 * s[2]];
                    data.push(dist2(p, c).sqrt() as f32);
                }
            }
        }
        ScalarField {
            dims: [n; 3],
            spacing: s,
            origin: [0.0; 3],
            scalar: ScalarType::F32,
            data,
        }
    }

    #[test]
    fn linearised_closest_points_of_a_distance_field_are_on_the_sphere() {
        let f = sphere(24, [1.0; 3]);
        let grid = f.distance_grid(None).unwrap();
        let values = resample(&f, &grid);
        assert_eq!(values, f.data);
        for newton in [0, 3] {
            let mut fld = Field::new(grid).unwrap();
            let opts = IsoOptions {
                iso: 7.0,
                newton,
                rule: ZeroSetRule::Linear,
            };
            let zero = initialise(&f, &values, &opts, &mut fld);
            assert!(zero.len() > 500);
            let c = 11.5;
            let mut worst: f64 = 0.0;
            for &s in &zero {
                let cp = fld.closest(s as usize).map(|v| v as f64);
                let r = dist2(cp, [c; 3]).sqrt();
                worst = worst.max((r - 7.0).abs());
            }
            // |p - c| is nearly linear away from the centre; the error is the interpolation's.
            assert!(worst < 0.05, "newton {newton}: worst radius error {worst}");
            // Signs: inside the sphere (f < 7) negative.
            assert_eq!(fld.sign[grid.index(12, 12, 12)], -1);
            assert_eq!(fld.sign[grid.index(0, 0, 0)], 1);
        }
    }

    #[test]
    fn surface_closest_points_lie_on_the_marching_cubes_surface_with_the_fields_signs() {
        let f = sphere(20, [1.0; 3]);
        let grid = f.distance_grid(None).unwrap();
        let values = resample(&f, &grid);
        let mut fld = Field::new(grid).unwrap();
        let zero = initialise_surface(&f, &values, 6.0, &mut fld).unwrap();
        assert!(zero.len() > 300);
        let mesh = f.isosurface(6.0).unwrap();
        let bvh = crate::metric::Bvh::new(&mesh).unwrap();
        for &s in &zero {
            let s = s as usize;
            let cp = fld.closest(s).map(|v| v as f64);
            // The closest point is on the mesh and, within one cell of it (where every nearby
            // triangle's cells reach the sample, IV.C), as near as the mesh's own nearest point.
            let c = bvh.closest(cp);
            assert!(c.dist2 < 1e-8, "{}", c.dist2);
            let p = grid.position(s % 20, (s / 20) % 20, s / 400);
            let near = bvh.closest(p);
            assert!(fld.d2[s] as f64 >= near.dist2 - 1e-4);
            if near.dist2 <= 1.0 {
                assert!((fld.d2[s] as f64 - near.dist2).abs() < 1e-4);
            }
            // On the field's own grid every sign is the field's.
            assert_eq!(fld.sign[s] > 0, f.data[s] >= 6.0);
        }
    }

    #[test]
    fn an_iso_value_outside_the_range_gives_no_zero_set() {
        let f = sphere(8, [1.0; 3]);
        let grid = f.distance_grid(None).unwrap();
        let values = resample(&f, &grid);
        let mut fld = Field::new(grid).unwrap();
        let zero = initialise(
            &f,
            &values,
            &IsoOptions {
                iso: 100.0,
                newton: 0,
                rule: ZeroSetRule::Linear,
            },
            &mut fld,
        );
        assert!(zero.is_empty());
        assert!(fld.sign.iter().all(|&s| s == -1));
    }
}
