//! STL (stereolithography), ASCII and binary; corners with exactly equal positions are shared
//! so that the result is an indexed mesh.

use super::Mesh;
use crate::{Error, Result};

/// Bytes of the binary header (80) and triangle count (4), and of one binary triangle record.
const BINARY_HEADER: usize = 84;
const BINARY_TRIANGLE: usize = 50;

/// Reads ASCII or binary STL. A file is binary when its size is exactly that implied by the
/// triangle count at byte 80; otherwise it must begin with `solid`.
pub(super) fn read(name: &str, bytes: &[u8]) -> Result<Mesh> {
    let binary_count = (bytes.len() >= BINARY_HEADER)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let binary_fits = binary_count
        .is_some_and(|n| BINARY_HEADER as u64 + n * BINARY_TRIANGLE as u64 == bytes.len() as u64);
    let starts_solid = {
        let t = bytes
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(0);
        bytes[t..].starts_with(b"solid")
    };
    if binary_fits {
        return read_binary(bytes);
    }
    if starts_solid && (binary_count.is_none() || std::str::from_utf8(bytes).is_ok()) {
        return read_ascii(name, bytes);
    }
    match binary_count {
        Some(n) => Err(Error::file(
            name,
            None,
            format!(
                "binary STL header declares {n} triangles ({} bytes) but the file has {} bytes",
                BINARY_HEADER as u64 + n * BINARY_TRIANGLE as u64,
                bytes.len()
            ),
        )),
        None => Err(Error::file(
            name,
            None,
            "not an STL file (too short for binary and does not start with 'solid')",
        )),
    }
}

fn read_binary(bytes: &[u8]) -> Result<Mesh> {
    let corners: Vec<[f32; 3]> = bytes[BINARY_HEADER..]
        .chunks_exact(BINARY_TRIANGLE)
        .flat_map(|rec| {
            (0..3).map(move |k| {
                let at = 12 + 12 * k;
                [0, 1, 2].map(|a| {
                    let o = at + 4 * a;
                    f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]])
                })
            })
        })
        .collect();
    Ok(super::index_soup(&corners))
}

fn read_ascii(name: &str, bytes: &[u8]) -> Result<Mesh> {
    let text = super::off::as_text(name, bytes)?;
    let mut corners: Vec<[f32; 3]> = Vec::new();
    let mut in_loop = 0usize; // corners seen in the current `outer loop`, or 0 outside
    let mut loop_open = false;
    for (no, line) in text.lines().enumerate() {
        let no = no + 1;
        let mut w = line.split_whitespace();
        let bad = |msg: String| Error::file(name, Some(no), msg);
        match w.next() {
            None | Some("solid") | Some("endsolid") | Some("facet") | Some("endfacet") => {}
            Some("outer") => {
                if loop_open {
                    return Err(bad("'outer loop' inside another loop".into()));
                }
                loop_open = true;
                in_loop = 0;
            }
            Some("vertex") => {
                if !loop_open {
                    return Err(bad("'vertex' outside 'outer loop'".into()));
                }
                let mut p = [0f32; 3];
                for c in &mut p {
                    let s = w
                        .next()
                        .ok_or_else(|| bad("vertex has fewer than 3 coordinates".into()))?;
                    *c = s
                        .parse()
                        .map_err(|_| bad(format!("bad vertex coordinate '{s}'")))?;
                    if !c.is_finite() {
                        return Err(bad(format!("non-finite vertex coordinate '{s}'")));
                    }
                }
                in_loop += 1;
                if in_loop > 3 {
                    return Err(bad("facet has more than 3 vertices".into()));
                }
                corners.push(p);
            }
            Some("endloop") => {
                if !loop_open || in_loop != 3 {
                    return Err(bad(format!("facet has {in_loop} vertices, expected 3")));
                }
                loop_open = false;
            }
            Some(other) => {
                let shown: String = other.chars().take(40).collect();
                return Err(bad(format!("unexpected '{shown}' in ASCII STL")));
            }
        }
    }
    if loop_open {
        return Err(Error::file(name, None, "ASCII STL ends inside a facet"));
    }
    Ok(super::index_soup(&corners))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "solid t\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n\
        facet normal 0 0 1\n outer loop\n  vertex 1 0 0\n  vertex 1 1 0\n  vertex 0 1 0\n endloop\nendfacet\nendsolid t\n";

    #[test]
    fn ascii_and_binary_agree() {
        let a = read("a.stl", ASCII.as_bytes()).unwrap();
        assert_eq!(a.positions.len(), 4);
        assert_eq!(a.triangles, vec![[0, 1, 2], [1, 3, 2]]);
        let mut b = vec![0u8; 80];
        b[..5].copy_from_slice(b"solid"); // binary files may start with "solid" too
        b.extend_from_slice(&2u32.to_le_bytes());
        for t in &a.triangles {
            b.extend_from_slice(&[0u8; 12]);
            for &v in t {
                for c in a.positions[v as usize] {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0u8; 2]);
        }
        assert_eq!(read("b.stl", &b).unwrap(), a);
        let e = read("b.stl", &b[..b.len() - 1]).unwrap_err().to_string();
        assert!(
            e.contains("b.stl") && e.contains("declares 2 triangles"),
            "{e}"
        );
        let e = read("c.stl", &b[5..b.len() - 1]).unwrap_err().to_string();
        assert!(e.contains("declares"), "{e}");
    }

    #[test]
    fn ascii_errors_name_line() {
        let t = ASCII.replace("vertex 1 1 0", "vertex 1 x 0");
        let e = read("a.stl", t.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("a.stl: line 12"), "{e}");
        let t = ASCII.replace(
            "  vertex 0 1 0\n endloop\nendfacet\nendsolid",
            " endloop\nendfacet\nendsolid",
        );
        let e = read("a.stl", t.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("2 vertices"), "{e}");
    }
}
