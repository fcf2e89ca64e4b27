//! `Mesh`: indexed triangles, with readers and writers for the common formats.

use crate::geometry::V3;
use crate::{Error, Result};

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Axis-aligned bounding box of the vertices used by triangles, or `None` if there are none.
    pub fn bounds(&self) -> Option<(V3, V3)> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut any = false;
        for t in &self.triangles {
            for &v in t {
                let p = self.positions[v as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a] as f64);
                    hi[a] = hi[a].max(p[a] as f64);
                }
                any = true;
            }
        }
        any.then_some((lo, hi))
    }

    /// Length of the bounding-box diagonal (0 for an empty mesh).
    pub fn diagonal(&self) -> f64 {
        match self.bounds() {
            Some((lo, hi)) => crate::geometry::norm(crate::geometry::sub(hi, lo)),
            None => 0.0,
        }
    }

    /// Checks that the mesh has triangles, every index is in range and every coordinate is
    /// finite; `name` (usually the file) goes into the error.
    pub fn validate(&self, name: &str) -> Result<()> {
        if self.triangles.is_empty() {
            return Err(Error::invalid(format!("{name}: mesh has no triangles")));
        }
        let n = self.positions.len();
        for (i, t) in self.triangles.iter().enumerate() {
            if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
                return Err(Error::invalid(format!(
                    "{name}: triangle {i} refers to vertex {v} but there are {n} vertices"
                )));
            }
        }
        for (i, p) in self.positions.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(Error::invalid(format!(
                    "{name}: vertex {i} has a non-finite coordinate {p:?}"
                )));
            }
        }
        Ok(())
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        use crate::geometry::{norm, triangle_normal, widen};
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| widen(self.positions[v as usize]));
                0.5 * norm(triangle_normal(a, b, c))
            })
            .sum()
    }

    /// Signed enclosed volume (positive when the faces wind counter-clockwise seen from outside).
    pub fn signed_volume(&self) -> f64 {
        use crate::geometry::{cross, dot, widen};
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| widen(self.positions[v as usize]));
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }
}
