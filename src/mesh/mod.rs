//! `Mesh`: indexed triangles, with readers and writers for the common formats.

use crate::geometry::V3;
use crate::{Error, Result};
use rayon::prelude::*;

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles as indices into `positions`, counter-clockwise seen from outside.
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
            return Err(Error::file(name, None, "mesh has no triangles"));
        }
        self.validate_contents(name)
    }

    /// The checks of [`Mesh::validate`] but the first: an empty mesh passes.
    pub fn validate_contents(&self, name: &str) -> Result<()> {
        let n = self.positions.len();
        for (i, t) in self.triangles.iter().enumerate() {
            if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
                return Err(Error::file(
                    name,
                    None,
                    format!("triangle {i} refers to vertex {v} but there are {n} vertices"),
                ));
            }
        }
        for (i, p) in self.positions.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(Error::file(
                    name,
                    None,
                    format!("vertex {i} has a non-finite coordinate {p:?}"),
                ));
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

#[cfg(feature = "gltf")]
mod gltf;
mod obj;
mod off;
mod ply;
pub mod repair;
mod stl;

use std::io::{Read, Write};
use std::path::Path;

/// Largest decompressed size accepted from a `.gz` file (4 GiB).
const MAX_GUNZIPPED: u64 = 1 << 32;

/// What [`Mesh::merge_coincident`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeReport {
    /// Vertices folded into an earlier vertex at the same position.
    pub vertices_merged: usize,
    /// Triangles removed because two of their corners became the same vertex.
    pub triangles_dropped: usize,
    /// Distinct vertices removed because no remaining triangle uses them.
    pub unreferenced_removed: usize,
}

/// Bit pattern of a position with -0.0 turned into +0.0, so that equal coordinates compare equal.
fn position_key(p: [f32; 3]) -> [u32; 3] {
    p.map(|c| if c == 0.0 { 0 } else { c.to_bits() })
}

/// For each vertex, the smallest index of a vertex with an exactly equal position
/// (sort-based, so the result does not depend on hashing).
fn coincident_representatives(positions: &[[f32; 3]]) -> Vec<u32> {
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    order.par_sort_unstable_by_key(|&i| (position_key(positions[i as usize]), i));
    let mut rep = vec![0u32; positions.len()];
    let mut start = 0;
    while start < order.len() {
        let key = position_key(positions[order[start] as usize]);
        let mut end = start + 1;
        while end < order.len() && position_key(positions[order[end] as usize]) == key {
            end += 1;
        }
        for &i in &order[start..end] {
            rep[i as usize] = order[start];
        }
        start = end;
    }
    rep
}

/// Builds an indexed mesh from a triangle soup (three corners per triangle), sharing vertices
/// whose positions are exactly equal; vertices keep the order of their first appearance.
pub(crate) fn index_soup(corners: &[[f32; 3]]) -> Mesh {
    let rep = coincident_representatives(corners);
    let mut new_index = vec![u32::MAX; corners.len()];
    let mut positions = Vec::new();
    for (i, &r) in rep.iter().enumerate() {
        if r as usize == i {
            new_index[i] = positions.len() as u32;
            positions.push(corners[i]);
        }
    }
    let triangles = corners
        .chunks_exact(3)
        .enumerate()
        .map(|(t, _)| [0, 1, 2].map(|k| new_index[rep[3 * t + k] as usize]))
        .collect();
    Mesh {
        positions,
        triangles,
    }
}

impl Mesh {
    /// Merges vertices at bitwise-equal positions (-0.0 counts as 0.0), drops triangles that
    /// become degenerate and vertices no triangle uses. Vertex order is kept otherwise.
    /// Indices must be in range (see [`Mesh::validate`]); out-of-range triangles are dropped.
    pub fn merge_coincident(&mut self) -> MergeReport {
        let n = self.positions.len();
        let rep = coincident_representatives(&self.positions);
        let distinct = rep
            .iter()
            .enumerate()
            .filter(|&(i, &r)| r as usize == i)
            .count();
        let before = self.triangles.len();
        self.triangles
            .retain(|t| t.iter().all(|&v| (v as usize) < n));
        let out_of_range = before - self.triangles.len();
        for t in &mut self.triangles {
            *t = t.map(|v| rep[v as usize]);
        }
        self.triangles
            .retain(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
        let dropped = before - out_of_range - self.triangles.len();
        let mut used = vec![false; n];
        for t in &self.triangles {
            for &v in t {
                used[v as usize] = true;
            }
        }
        let mut new_index = vec![u32::MAX; n];
        let mut positions = Vec::new();
        for i in 0..n {
            if used[i] {
                new_index[i] = positions.len() as u32;
                positions.push(self.positions[i]);
            }
        }
        for t in &mut self.triangles {
            *t = t.map(|v| new_index[v as usize]);
        }
        let kept = positions.len();
        self.positions = positions;
        MergeReport {
            vertices_merged: n - distinct,
            triangles_dropped: dropped + out_of_range,
            unreferenced_removed: distinct - kept,
        }
    }
}

/// Lower-case extension of `name` after removing a `.gz` suffix, and whether it was gzipped.
fn format_of(name: &str) -> (String, bool) {
    let lower = name.to_ascii_lowercase();
    let (inner, gz) = match lower.strip_suffix(".gz") {
        Some(s) => (s.to_string(), true),
        None => (lower, false),
    };
    let ext = Path::new(&inner)
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    (ext, gz)
}

/// Reads a mesh, choosing the format by extension (case-insensitive): `.obj`, `.ply`, `.off`,
/// `.stl`, `.gltf`, `.glb`, each optionally gzipped (`.ply.gz`). The result is validated.
pub fn read(path: &Path) -> Result<Mesh> {
    let name = path.display().to_string();
    let (ext, _) = format_of(&name);
    if !matches!(ext.as_str(), "obj" | "ply" | "off" | "stl" | "gltf" | "glb") {
        return Err(unknown_extension(&name, &ext));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_impl(&name, &bytes, path.parent())
}

/// Reads a mesh from memory; `name` supplies the extension (as for [`read`]) and goes into errors.
/// A `.gltf` that refers to external buffer files cannot be read this way.
pub fn read_bytes(name: &str, bytes: &[u8]) -> Result<Mesh> {
    read_impl(name, bytes, None)
}

fn unknown_extension(name: &str, ext: &str) -> Error {
    let shown = if ext.is_empty() { "(none)" } else { ext };
    Error::NotSupported(format!(
        "{name}: unknown mesh file extension '{shown}' (expected obj, ply, off, stl, gltf or glb, optionally .gz)"
    ))
}

fn read_impl(name: &str, bytes: &[u8], base: Option<&Path>) -> Result<Mesh> {
    let (ext, gz) = format_of(name);
    let unzipped;
    let bytes = if gz {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(bytes)
            .take(MAX_GUNZIPPED + 1)
            .read_to_end(&mut out)
            .map_err(|e| Error::file(name, None, format!("gzip data is corrupt: {e}")))?;
        if out.len() as u64 > MAX_GUNZIPPED {
            return Err(Error::TooLarge(format!(
                "{name}: decompresses to more than {MAX_GUNZIPPED} bytes"
            )));
        }
        unzipped = out;
        &unzipped[..]
    } else {
        bytes
    };
    if bytes.is_empty() {
        return Err(Error::file(name, None, "file is empty"));
    }
    let mesh = match ext.as_str() {
        "obj" => obj::read(name, bytes)?,
        "ply" => ply::read(name, bytes)?,
        "off" => off::read(name, bytes)?,
        "stl" => stl::read(name, bytes)?,
        #[cfg(feature = "gltf")]
        "gltf" | "glb" => gltf::read(name, bytes, base)?,
        #[cfg(not(feature = "gltf"))]
        "gltf" | "glb" => {
            let _ = base;
            return Err(Error::NotSupported(format!(
                "{name}: this build of libsdv reads no glTF (its `gltf` feature is off)"
            )));
        }
        _ => return Err(unknown_extension(name, &ext)),
    };
    mesh.validate(name)?;
    Ok(mesh)
}

/// Writes a mesh as binary little-endian PLY (`.ply`) or OBJ (`.obj`), chosen by extension.
/// The data goes to a temporary file in the same directory that is then renamed over `path`,
/// so a failure leaves no partial file.
pub fn write(path: &Path, mesh: &Mesh) -> Result<()> {
    let name = path.display().to_string();
    let (ext, gz) = format_of(&name);
    if gz {
        return Err(Error::NotSupported(format!(
            "{name}: writing gzipped meshes is not supported"
        )));
    }
    let encode: fn(&Mesh, &mut dyn Write) -> std::io::Result<()> = match ext.as_str() {
        "ply" => ply::write,
        "obj" => obj::write,
        _ => {
            let shown = if ext.is_empty() {
                "(none)"
            } else {
                ext.as_str()
            };
            return Err(Error::NotSupported(format!(
                "{name}: cannot write mesh file extension '{shown}' (expected ply or obj)"
            )));
        }
    };
    // An empty mesh is written as an empty file of its format (a decoded prefix may have no
    // surface yet); otherwise the indices and coordinates must be sound.
    mesh.validate_contents(&name)?;
    if mesh.positions.len() > i32::MAX as usize {
        return Err(Error::TooLarge(format!(
            "{name}: {} vertices do not fit 32-bit signed indices",
            mesh.positions.len()
        )));
    }
    crate::io::write_atomic(path, |w| encode(mesh, w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_coincident_merges_drops_and_compacts() {
        let mut m = Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [-0.0, 0.0, 0.0], // same as 0
                [1.0, 0.0, 0.0],  // same as 1
                [5.0, 5.0, 5.0],  // unreferenced
                [0.0, 0.0, 1.0],
            ],
            triangles: vec![[0, 1, 2], [3, 4, 6], [0, 3, 2]],
        };
        let r = m.merge_coincident();
        assert_eq!(
            r,
            MergeReport {
                vertices_merged: 2,
                triangles_dropped: 1,
                unreferenced_removed: 1
            }
        );
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 1, 3]]);
        assert_eq!(m.positions[3], [0.0, 0.0, 1.0]);
    }

    #[test]
    fn index_soup_shares_equal_corners_in_first_seen_order() {
        let a = [0.0, 0.0, 0.0];
        let b = [1.0, 0.0, 0.0];
        let c = [0.0, 1.0, 0.0];
        let d = [1.0, 1.0, 0.0];
        let m = index_soup(&[a, b, c, b, d, c]);
        assert_eq!(m.positions, vec![a, b, c, d]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
    }

    #[test]
    fn format_of_handles_case_and_gz() {
        assert_eq!(format_of("a/B.PLY.GZ"), ("ply".to_string(), true));
        assert_eq!(format_of("x.Obj"), ("obj".to_string(), false));
        assert_eq!(format_of("noext"), (String::new(), false));
    }
}
