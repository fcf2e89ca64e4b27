//! OFF (Object File Format, as in Geomview and CGAL): `OFF` header (optionally with colour,
//! normal or texture prefixes), counts, one vertex per line, one polygon per line, `#` comments.

use super::Mesh;
use crate::{Error, Result};

/// The input as UTF-8 text, or an error naming the byte offset of the first invalid byte.
pub(super) fn as_text<'a>(name: &str, bytes: &'a [u8]) -> Result<&'a str> {
    std::str::from_utf8(bytes).map_err(|e| {
        Error::file(
            name,
            None,
            format!(
                "not a text file (invalid UTF-8 at byte offset {})",
                e.valid_up_to()
            ),
        )
    })
}

/// Reads an OFF mesh; extra values after a vertex's x y z or after a face's indices (colours)
/// are ignored, polygons are fan-triangulated.
pub(super) fn read(name: &str, bytes: &[u8]) -> Result<Mesh> {
    let text = as_text(name, bytes)?;
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("")))
        .filter(|(_, l)| !l.trim().is_empty());
    let (no, first) = lines
        .next()
        .ok_or_else(|| Error::file(name, None, "OFF file has no header"))?;
    let mut words = first.split_whitespace();
    let magic = words.next().unwrap_or("").trim_start_matches('\u{feff}');
    let prefix = magic.strip_suffix("OFF").ok_or_else(|| {
        Error::file(
            name,
            Some(no),
            format!("not an OFF file (header '{magic}')"),
        )
    })?;
    if prefix.contains('4') || prefix.contains('n') {
        return Err(Error::NotSupported(format!(
            "{name}: line {no}: '{magic}' (only 3-D OFF is supported)"
        )));
    }
    if !prefix.chars().all(|c| "STCN".contains(c)) {
        return Err(Error::file(
            name,
            Some(no),
            format!("not an OFF file (header '{magic}')"),
        ));
    }
    let mut counts: Vec<&str> = words.collect();
    let mut counts_line = no;
    if counts.is_empty() {
        let (n, l) = lines.next().ok_or_else(|| {
            Error::file(
                name,
                None,
                "OFF file ends before the vertex and face counts",
            )
        })?;
        counts = l.split_whitespace().collect();
        counts_line = n;
    }
    let count = |i: usize, what: &str| -> Result<usize> {
        counts
            .get(i)
            .and_then(|w| w.parse::<usize>().ok())
            .ok_or_else(|| {
                Error::file(
                    name,
                    Some(counts_line),
                    format!("bad or missing {what} count"),
                )
            })
    };
    let nv = count(0, "vertex")?;
    let nf = count(1, "face")?;
    // Each vertex and face needs at least a line of two bytes: cap reservations by the size.
    let mut positions = Vec::with_capacity(nv.min(bytes.len() / 2));
    let mut triangles = Vec::with_capacity(nf.min(bytes.len() / 2));
    let mut last_line = counts_line;
    for i in 0..nv {
        let (no, l) = lines.next().ok_or_else(|| {
            Error::file(
                name,
                None,
                format!("OFF file declares {nv} vertices but ends after {i} (line {last_line})"),
            )
        })?;
        last_line = no;
        let mut p = [0f32; 3];
        let mut w = l.split_whitespace();
        for c in &mut p {
            let s = w.next().ok_or_else(|| {
                Error::file(
                    name,
                    Some(no),
                    format!("vertex {i} has fewer than 3 coordinates"),
                )
            })?;
            *c = s.parse().map_err(|_| {
                Error::file(name, Some(no), format!("vertex {i}: bad coordinate '{s}'"))
            })?;
            if !c.is_finite() {
                return Err(Error::file(
                    name,
                    Some(no),
                    format!("vertex {i}: non-finite coordinate '{s}'"),
                ));
            }
        }
        positions.push(p);
    }
    let mut poly = Vec::new();
    for f in 0..nf {
        let (no, l) = lines.next().ok_or_else(|| {
            Error::file(
                name,
                None,
                format!("OFF file declares {nf} faces but ends after {f} (line {last_line})"),
            )
        })?;
        last_line = no;
        let mut w = l.split_whitespace();
        let n: usize = w
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| Error::file(name, Some(no), format!("face {f}: bad vertex count")))?;
        if n < 3 {
            return Err(Error::file(
                name,
                Some(no),
                format!("face {f} has {n} vertices (a face needs at least 3)"),
            ));
        }
        poly.clear();
        for _ in 0..n {
            let s = w.next().ok_or_else(|| {
                Error::file(
                    name,
                    Some(no),
                    format!("face {f} lists fewer than {n} vertices"),
                )
            })?;
            let v: usize = s.parse().map_err(|_| {
                Error::file(name, Some(no), format!("face {f}: bad vertex index '{s}'"))
            })?;
            if v >= nv {
                return Err(Error::file(
                    name,
                    Some(no),
                    format!("face {f} refers to vertex {v} but there are {nv} vertices"),
                ));
            }
            poly.push(v as u32);
        }
        for j in 1..n - 1 {
            triangles.push([poly[0], poly[j], poly[j + 1]]);
        }
    }
    Ok(Mesh {
        positions,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_counts_on_header_line_and_polygons() {
        let src =
            "OFF 4 2 0 # counts here\n# a comment\n\n0 0 0\n1 0 0 # x\n1 1 0\n0 1 0 255 0 0\n\
                   4 0 1 2 3 0.5 0.5 0.5\n3 0 2 3\n";
        let m = read("c.off", src.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
        let m2 = read(
            "c.off",
            b"COFF\n3 1 3\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n0 1 0 1 1 1 1\n3 0 1 2\n",
        )
        .unwrap();
        assert_eq!(m2.triangles, vec![[0, 1, 2]]);
        let crlf = src.replace('\n', "\r\n");
        assert_eq!(read("c.off", crlf.as_bytes()).unwrap(), m);
    }

    #[test]
    fn errors_name_line() {
        let e = read("s.off", b"OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.off") && e.contains("declares 4 vertices but ends after 3"),
            "{e}"
        );
        let e = read("s.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 6") && e.contains("vertex 3"), "{e}");
        let e = read("s.off", b"OFX\n").unwrap_err().to_string();
        assert!(e.contains("not an OFF"), "{e}");
        let e = read("s.off", b"4OFF\n").unwrap_err().to_string();
        assert!(e.contains("only 3-D"), "{e}");
    }
}
