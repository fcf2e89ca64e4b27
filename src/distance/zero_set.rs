//! Zero-set initialisation for triangle meshes (paper IV.C).

use super::sign::{Sign, SignRule};
use super::Field;
use crate::geometry::{closest_point_triangle, dist2, widen};
use crate::Mesh;

/// For every triangle, every sample of every cell its bounding box touches gets the exact
/// closest point on that triangle when it lies within `sqrt(3)·h` and is nearer than what the
/// sample has; the sign follows the rule. Returns the zero-set samples (the initial queue) in
/// increasing index order.
pub fn initialise(mesh: &Mesh, rule: &SignRule, field: &mut Field) -> Vec<u32> {
    let grid = field.grid;
    let band2 = 3.0 * grid.h * grid.h;
    let mut in_set = vec![false; grid.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|v| widen(mesh.positions[v as usize]));
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for ax in 0..3 {
            let min = a[ax].min(b[ax]).min(c[ax]);
            let max = a[ax].max(b[ax]).max(c[ax]);
            let top = (grid.dims[ax] - 1) as f64;
            let l = ((min - grid.origin[ax]) / grid.h).floor().clamp(0.0, top);
            let h = ((max - grid.origin[ax]) / grid.h).floor() + 1.0;
            lo[ax] = l as usize;
            hi[ax] = h.clamp(0.0, top) as usize;
        }
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let s = grid.position(i, j, k);
                    let (cp, feature) = closest_point_triangle(s, a, b, c);
                    let d2 = dist2(s, cp);
                    let idx = grid.index(i, j, k);
                    if d2 <= band2 && d2 < field.d2[idx] as f64 {
                        field.cp[idx] = cp.map(|x| x as f32);
                        field.d2[idx] = d2 as f32;
                        field.feature[idx] = super::sign::feature_code(t, feature);
                        match rule.sign(mesh, s, cp, t, feature) {
                            Sign::Known(v) => {
                                field.sign[idx] = v;
                                field.amb[idx] = false;
                            }
                            Sign::Ambiguous => {
                                field.sign[idx] = 0;
                                field.amb[idx] = true;
                            }
                        }
                        in_set[idx] = true;
                    }
                }
            }
        }
    }
    in_set
        .iter()
        .enumerate()
        .filter(|(_, &q)| q)
        .map(|(i, _)| i as u32)
        .collect()
}
