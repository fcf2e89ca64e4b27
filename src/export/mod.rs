//! Writing distance volumes, meshes and pictures for other tools: NRRD and EXR volumes and
//! slices, glTF meshes, PNG slices, shaded renders and contact sheets.

pub mod canvas;
pub mod exr;
pub mod font;
pub mod gltf;
pub mod lod;
pub mod nrrd;
pub mod render;
pub mod slice;

pub use canvas::{Canvas, Rgb};

use crate::Mesh;

/// Unit vertex normals: the sum of the (area-weighted) normals of the triangles around each
/// vertex. A vertex with no area around it gets `+z`, so every normal has unit length.
pub fn vertex_normals(mesh: &Mesh) -> Vec<[f32; 3]> {
    let mut acc = vec![[0f64; 3]; mesh.positions.len()];
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| {
            mesh.positions
                .get(v as usize)
                .map(|p| p.map(f64::from))
                .unwrap_or([0.0; 3])
        });
        let n = crate::geometry::cross(crate::geometry::sub(b, a), crate::geometry::sub(c, a));
        for &v in t {
            if let Some(s) = acc.get_mut(v as usize) {
                for k in 0..3 {
                    s[k] += n[k];
                }
            }
        }
    }
    acc.into_iter()
        .map(|n| {
            let len = crate::geometry::norm(n);
            if len > 0.0 && len.is_finite() {
                let u = n.map(|c| (c / len) as f32);
                // Renormalise in f32 so validators that check |n| = 1 in single precision agree.
                let l = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
                u.map(|c| c / l)
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect()
}
