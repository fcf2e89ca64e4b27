//! Wavefront OBJ: `v` and `f` records (other records ignored), polygons fan-triangulated,
//! all objects and groups merged into one mesh.

use super::Mesh;
use crate::{Error, Result};
use std::io::Write;

/// Reads the `v` and `f` records of an OBJ file. Face corners may be `v`, `v/vt`, `v//vn` or
/// `v/vt/vn`; negative indices count back from the last vertex defined.
pub(super) fn read(name: &str, bytes: &[u8]) -> Result<Mesh> {
    let text = super::off::as_text(name, bytes)?;
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut poly: Vec<u32> = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let no = no + 1;
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let mut p = [0f32; 3];
                for c in &mut p {
                    let w = words.next().ok_or_else(|| {
                        Error::file(name, Some(no), "vertex has fewer than 3 coordinates")
                    })?;
                    *c = w.parse().map_err(|_| {
                        Error::file(name, Some(no), format!("bad vertex coordinate '{w}'"))
                    })?;
                    if !c.is_finite() {
                        return Err(Error::file(
                            name,
                            Some(no),
                            format!("non-finite vertex coordinate '{w}'"),
                        ));
                    }
                }
                positions.push(p);
            }
            Some("f") => {
                poly.clear();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| {
                        Error::file(name, Some(no), format!("bad face corner '{w}'"))
                    })?;
                    let n = positions.len() as i64;
                    let idx = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || idx < 0 || idx >= n {
                        return Err(Error::file(
                            name,
                            Some(no),
                            format!(
                                "face refers to vertex {i} but {n} vertices are defined so far"
                            ),
                        ));
                    }
                    poly.push(idx as u32);
                }
                if poly.len() < 3 {
                    return Err(Error::file(
                        name,
                        Some(no),
                        format!("face has {} vertices (a face needs at least 3)", poly.len()),
                    ));
                }
                for j in 1..poly.len() - 1 {
                    triangles.push([poly[0], poly[j], poly[j + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(Mesh {
        positions,
        triangles,
    })
}

/// Writes `v` and `f` records; coordinates are printed so that they read back exactly.
pub(super) fn write(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "# written by libsdv")?;
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for t in &mesh.triangles {
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_negative_indices_and_quads() {
        let src = "# c\no a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvn 0 0 1\ng b\nv 0 1 0\n\
                   f 1/1/1 2//1 3/1 4\nf -4 -3 -1\n";
        let m = read("q.obj", src.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 3]]);
    }

    #[test]
    fn errors_name_line() {
        let e = read("e.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("e.obj: line 4") && e.contains("vertex 4"), "{e}");
        let e = read("e.obj", b"v 0 0\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        let e = read("e.obj", b"v 0 nan 0\n").unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
    }

    #[test]
    fn write_then_read_is_identity() {
        let m = Mesh {
            positions: vec![[0.1, 1e-7, -3.25], [1.0 / 3.0, 0.0, 2.0], [7.0, 8.0, 9.0]],
            triangles: vec![[0, 1, 2]],
        };
        let mut out = Vec::new();
        write(&m, &mut out).unwrap();
        assert_eq!(read("w.obj", &out).unwrap(), m);
    }
}
