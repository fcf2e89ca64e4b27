//! PLY (Stanford polygon format): ASCII, binary little-endian and binary big-endian bodies,
//! any scalar types, list properties, extra properties and elements skipped.

use super::Mesh;
use crate::{Error, Result};
use std::io::Write;

/// A PLY scalar type (the header's `char uchar short ushort int uint float double`, or the
/// sized names `int8 .. float64`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Decodes one value from exactly `self.size()` bytes.
    fn decode(self, b: &[u8], big: bool) -> f64 {
        fn arr<const N: usize>(b: &[u8], big: bool) -> [u8; N] {
            let mut a = [0u8; N];
            a.copy_from_slice(&b[..N]);
            if big {
                a.reverse();
            }
            a
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes(arr(b, big)) as f64,
            Scalar::U16 => u16::from_le_bytes(arr(b, big)) as f64,
            Scalar::I32 => i32::from_le_bytes(arr(b, big)) as f64,
            Scalar::U32 => u32::from_le_bytes(arr(b, big)) as f64,
            Scalar::F32 => f32::from_le_bytes(arr(b, big)) as f64,
            Scalar::F64 => f64::from_le_bytes(arr(b, big)),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Property {
    name: String,
    kind: Kind,
}

#[derive(Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLe,
    BinaryBe,
}

struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Byte offset of the body.
    body: usize,
    /// Line number (1-based) of the body's first line.
    body_line: usize,
}

fn parse_header(name: &str, bytes: &[u8]) -> Result<Header> {
    let bad = |line: usize, msg: String| Error::file(name, Some(line), msg);
    let mut pos = 0;
    let mut line_no = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(Error::file(
                name,
                None,
                format!("PLY header has no 'end_header' line (file ends at line {line_no})"),
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        line_no += 1;
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let text = std::str::from_utf8(raw)
            .map_err(|_| bad(line_no, "PLY header line is not text".into()))?;
        let text = text.trim_end_matches('\r');
        let words: Vec<&str> = text.split_whitespace().collect();
        if line_no == 1 {
            if text.trim() != "ply" {
                return Err(Error::file(
                    name,
                    None,
                    "not a PLY file (first line must be 'ply')",
                ));
            }
            continue;
        }
        match words.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                if words.len() != 3 {
                    return Err(bad(line_no, format!("malformed format line '{text}'")));
                }
                format = Some(match words[1] {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::BinaryLe,
                    "binary_big_endian" => Format::BinaryBe,
                    other => return Err(bad(line_no, format!("unknown PLY format '{other}'"))),
                });
                if words[2] != "1.0" {
                    return Err(Error::NotSupported(format!(
                        "{name}: line {line_no}: PLY version '{}'",
                        words[2]
                    )));
                }
            }
            Some("element") => {
                let count = match words.as_slice() {
                    [_, _, c] => c.parse::<u64>().ok(),
                    _ => None,
                }
                .ok_or_else(|| bad(line_no, format!("malformed element line '{text}'")))?;
                elements.push(Element {
                    name: words[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| bad(line_no, "property line before any element line".into()))?;
                let ty = |s: &str| {
                    Scalar::parse(s)
                        .ok_or_else(|| bad(line_no, format!("unknown property type '{s}'")))
                };
                let (kind, pname) = match words.as_slice() {
                    [_, "list", c, i, n] => {
                        let count = ty(c)?;
                        if count.is_float() {
                            return Err(bad(
                                line_no,
                                format!("list count type '{c}' is not an integer type"),
                            ));
                        }
                        (
                            Kind::List {
                                count,
                                item: ty(i)?,
                            },
                            *n,
                        )
                    }
                    [_, t, n] if *t != "list" => (Kind::Scalar(ty(t)?), *n),
                    _ => return Err(bad(line_no, format!("malformed property line '{text}'"))),
                };
                el.props.push(Property {
                    name: pname.to_string(),
                    kind,
                });
            }
            Some("end_header") => break,
            Some(other) => {
                return Err(bad(
                    line_no,
                    format!("unknown PLY header keyword '{other}'"),
                ));
            }
        }
    }
    let format =
        format.ok_or_else(|| Error::file(name, None, "PLY header has no 'format' line"))?;
    Ok(Header {
        format,
        elements,
        body: pos,
        body_line: line_no + 1,
    })
}

/// Where the values of the body come from.
enum Body<'a> {
    Ascii {
        text: &'a [u8],
        pos: usize,
        line: usize,
    },
    Binary {
        data: &'a [u8],
        pos: usize,
        big: bool,
    },
}

/// Why a value could not be read; the caller adds the element and property.
enum ReadFail {
    End { at: At },
    Bad { at: At, token: String },
}

/// A place in a PLY body: a line of an ASCII body or a byte offset in a binary one.
#[derive(Clone, Copy)]
enum At {
    Line(usize),
    Offset(usize),
}

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            At::Line(l) => write!(f, "line {l}"),
            At::Offset(p) => write!(f, "byte offset {p}"),
        }
    }
}

/// The error `what` in PLY file `name` at `at`: on its line in an ASCII body, at a byte
/// offset (said in `what`) in a binary one.
fn err_at(name: &str, at: At, what: impl std::fmt::Display) -> Error {
    match at {
        At::Line(l) => Error::file(name, Some(l), what.to_string()),
        At::Offset(p) => Error::file(name, None, format!("byte offset {p}: {what}")),
    }
}

impl Body<'_> {
    fn remaining(&self) -> usize {
        match self {
            Body::Ascii { text, pos, .. } => text.len() - pos,
            Body::Binary { data, pos, .. } => data.len() - pos,
        }
    }

    /// Where the next value starts, for error messages (formatted only when one is made).
    fn at(&self) -> At {
        match self {
            Body::Ascii { line, .. } => At::Line(*line),
            Body::Binary { pos, .. } => At::Offset(*pos),
        }
    }

    fn value(&mut self, t: Scalar) -> std::result::Result<f64, ReadFail> {
        match self {
            Body::Binary { data, pos, big } => {
                let n = t.size();
                if data.len() - *pos < n {
                    return Err(ReadFail::End {
                        at: At::Offset(*pos),
                    });
                }
                let v = t.decode(&data[*pos..*pos + n], *big);
                *pos += n;
                Ok(v)
            }
            Body::Ascii { text, pos, line } => {
                while *pos < text.len() && text[*pos].is_ascii_whitespace() {
                    if text[*pos] == b'\n' {
                        *line += 1;
                    }
                    *pos += 1;
                }
                if *pos >= text.len() {
                    return Err(ReadFail::End {
                        at: At::Line(*line),
                    });
                }
                let start = *pos;
                while *pos < text.len() && !text[*pos].is_ascii_whitespace() {
                    *pos += 1;
                }
                let tok = String::from_utf8_lossy(&text[start..*pos]);
                let parsed = if t.is_float() {
                    tok.parse::<f64>().ok()
                } else {
                    // Integers, also when written as "3.0" by lenient writers.
                    tok.parse::<i64>().ok().map(|v| v as f64).or_else(|| {
                        tok.parse::<f64>()
                            .ok()
                            .filter(|v| v.fract() == 0.0 && v.abs() < 1e18)
                    })
                };
                parsed.ok_or_else(|| ReadFail::Bad {
                    at: At::Line(*line),
                    token: tok.chars().take(40).collect(),
                })
            }
        }
    }

    /// Skips `n` values of type `t`; the caller has checked that `n` fits the remaining input
    /// for binary bodies.
    fn skip(&mut self, t: Scalar, n: usize) -> std::result::Result<(), ReadFail> {
        match self {
            Body::Binary { data, pos, .. } => {
                let bytes = n.saturating_mul(t.size());
                if data.len() - *pos < bytes {
                    return Err(ReadFail::End {
                        at: At::Offset(data.len()),
                    });
                }
                *pos += bytes;
                Ok(())
            }
            Body::Ascii { .. } => {
                for _ in 0..n {
                    self.value(t)?;
                }
                Ok(())
            }
        }
    }
}

/// Reads a PLY mesh: `vertex` x/y/z and `face` `vertex_indices` (or `vertex_index`);
/// polygons are fan-triangulated.
pub(super) fn read(name: &str, bytes: &[u8]) -> Result<Mesh> {
    let header = parse_header(name, bytes)?;
    let body_bytes = &bytes[header.body..];
    let mut body = match header.format {
        Format::Ascii => Body::Ascii {
            text: body_bytes,
            pos: 0,
            line: header.body_line,
        },
        f => Body::Binary {
            data: body_bytes,
            pos: 0,
            big: f == Format::BinaryBe,
        },
    };
    let is_ascii = header.format == Format::Ascii;
    let mut positions: Option<Vec<[f32; 3]>> = None;
    let mut triangles: Option<Vec<[u32; 3]>> = None;
    let mut poly: Vec<u32> = Vec::new();

    for el in &header.elements {
        let role_vertex = el.name == "vertex";
        let role_face = el.name == "face";
        if role_vertex && positions.is_some() || role_face && triangles.is_some() {
            return Err(Error::file(
                name,
                None,
                format!("PLY header declares element '{}' twice", el.name),
            ));
        }
        let mut xyz = [usize::MAX; 3];
        if role_vertex {
            for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                let i = el
                    .props
                    .iter()
                    .position(|p| p.name == *axis)
                    .ok_or_else(|| {
                        Error::file(
                            name,
                            None,
                            format!("PLY element 'vertex' has no property '{axis}'"),
                        )
                    })?;
                if !matches!(el.props[i].kind, Kind::Scalar(_)) {
                    return Err(Error::file(
                        name,
                        None,
                        format!("PLY vertex property '{axis}' is a list"),
                    ));
                }
                xyz[a] = i;
            }
        }
        let mut index_prop = usize::MAX;
        if role_face {
            index_prop = el
                .props
                .iter()
                .position(|p| {
                    (p.name == "vertex_indices" || p.name == "vertex_index")
                        && matches!(p.kind, Kind::List { .. })
                })
                .ok_or_else(|| {
                    Error::file(
                        name,
                        None,
                        "PLY element 'face' has no list property 'vertex_indices'",
                    )
                })?;
            if let Kind::List { item, .. } = el.props[index_prop].kind {
                if item.is_float() {
                    return Err(Error::file(
                        name,
                        None,
                        "PLY face indices have floating-point type",
                    ));
                }
            }
        }
        if el.props.is_empty() || el.count == 0 {
            if role_vertex {
                positions = Some(Vec::new());
            }
            if role_face {
                triangles = Some(Vec::new());
            }
            continue;
        }
        // Smallest number of bytes one element can occupy: caps reservations by the file size.
        let min_size: usize = el
            .props
            .iter()
            .map(|p| match p.kind {
                _ if is_ascii => 2,
                Kind::Scalar(t) => t.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum();
        let cap = (el.count).min((body.remaining() / min_size) as u64) as usize;
        let mut verts = Vec::new();
        let mut tris = Vec::new();
        if role_vertex {
            verts.reserve(cap);
        }
        if role_face {
            tris.reserve(cap);
        }
        for i in 0..el.count {
            let fail = |f: ReadFail, prop: &str| {
                match f {
                ReadFail::End { at } => err_at(name, at, format!(
                    "PLY data is truncated: element '{}' {i} of {} (property '{prop}') is short, the file ends here",
                    el.name, el.count
                )),
                ReadFail::Bad { at, token } => err_at(name, at, format!(
                    "bad value '{token}' for property '{prop}' of element '{}' {i}",
                    el.name
                )),
            }
            };
            let mut p = [0f32; 3];
            for (k, prop) in el.props.iter().enumerate() {
                match prop.kind {
                    Kind::Scalar(t) => {
                        let v = body.value(t).map_err(|f| fail(f, &prop.name))?;
                        if role_vertex {
                            if let Some(a) = xyz.iter().position(|&x| x == k) {
                                p[a] = v as f32;
                            }
                        }
                    }
                    Kind::List { count, item } => {
                        let at = body.at();
                        let n = body.value(count).map_err(|f| fail(f, &prop.name))?;
                        if n < 0.0 {
                            return Err(err_at(
                                name,
                                at,
                                format!("negative list length {n} in element '{}' {i}", el.name),
                            ));
                        }
                        let n = n as usize;
                        if !is_ascii && n.saturating_mul(item.size()) > body.remaining() {
                            return Err(err_at(name, at, format!(
                                "PLY data is truncated: element '{}' {i} of {} lists {n} values but the file ends first",
                                el.name, el.count
                            )));
                        }
                        if role_face && k == index_prop {
                            poly.clear();
                            for _ in 0..n {
                                let at = body.at();
                                let v = body.value(item).map_err(|f| fail(f, &prop.name))?;
                                if !(0.0..=u32::MAX as f64).contains(&v) {
                                    return Err(err_at(
                                        name,
                                        at,
                                        format!("face {i} has invalid vertex index {v}"),
                                    ));
                                }
                                poly.push(v as u32);
                            }
                            if n < 3 {
                                return Err(err_at(
                                    name,
                                    at,
                                    format!("face {i} has {n} vertices (a face needs at least 3)"),
                                ));
                            }
                            for j in 1..n - 1 {
                                tris.push([poly[0], poly[j], poly[j + 1]]);
                            }
                        } else {
                            body.skip(item, n).map_err(|f| fail(f, &prop.name))?;
                        }
                    }
                }
            }
            if role_vertex {
                verts.push(p);
            }
        }
        if role_vertex {
            positions = Some(verts);
        }
        if role_face {
            triangles = Some(tris);
        }
    }
    let positions =
        positions.ok_or_else(|| Error::file(name, None, "PLY file has no 'vertex' element"))?;
    let triangles =
        triangles.ok_or_else(|| Error::file(name, None, "PLY file has no 'face' element"))?;
    Ok(Mesh {
        positions,
        triangles,
    })
}

/// Writes binary little-endian PLY: float x/y/z, `list uchar int vertex_indices`.
pub(super) fn write(mesh: &Mesh, w: &mut dyn Write) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment written by libsdv\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    let mut buf = Vec::with_capacity(13 * 1024);
    for p in &mesh.positions {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if buf.len() >= 12 * 1024 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    for t in &mesh.triangles {
        buf.push(3);
        for &v in t {
            buf.extend_from_slice(&(v as i32).to_le_bytes());
        }
        if buf.len() >= 12 * 1024 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\ncomment test\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\nproperty uchar red\n\
        element edge 1\nproperty list uchar int ends\nproperty int weight\n\
        element face 2\nproperty uchar flags\nproperty list uchar uint vertex_index\nend_header\n\
        0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n\
        3 0 1 2 7\n\
        9 4 0 1 2 3\n1 3 0 2 3\n";

    /// The `Invalid::File` of `read` on `text`: its file, line and what.
    fn file_error(text: &str) -> (String, Option<usize>, String) {
        match read("bad.ply", text.as_bytes()) {
            Err(Error::Invalid(crate::error::Invalid::File { file, line, what })) => {
                (file, line, what)
            }
            other => panic!("expected Invalid::File, got {other:?}"),
        }
    }

    #[test]
    fn syntax_errors_give_the_file_and_line() {
        // A header line that is not a PLY keyword's form: line 4.
        let (file, line, what) = file_error(
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty floot x\nend_header\n0\n",
        );
        assert_eq!((file.as_str(), line), ("bad.ply", Some(4)));
        assert!(what.contains("floot"), "{what}");
        // A bad value in the body: the vertex on line 11 of ASCII.
        let text = ASCII.replace("1 1 0 3", "1 x 0 3");
        let (_, line, what) = file_error(&text);
        assert_eq!(line, Some(18), "{what}");
        assert!(
            what.contains("'x'") && what.contains("property 'y'"),
            "{what}"
        );
        // A binary body has no lines: the byte offset is in the message.
        let b = binary(false);
        let e = read("bad.ply", &b[..b.len() - 3]).unwrap_err();
        match &e {
            Error::Invalid(crate::error::Invalid::File { line, what, .. }) => {
                assert_eq!(*line, None);
                assert!(
                    what.contains("byte offset") && what.contains("truncated"),
                    "{what}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().starts_with("bad.ply: byte offset "), "{e}");
    }

    #[test]
    fn ascii_with_extra_properties_and_elements() {
        let m = read("t.ply", ASCII.as_bytes()).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    }

    fn binary(big: bool) -> Vec<u8> {
        let fmt = if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = format!(
            "ply\r\nformat {fmt} 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty short junk\r\n\
             property double y\r\nproperty float z\r\nelement face 1\r\nproperty list ushort short vertex_indices\r\n\
             property list int float texcoord\r\nend_header\r\n"
        )
        .into_bytes();
        let put = |b: &mut Vec<u8>, le: &[u8]| {
            let mut v = le.to_vec();
            if big {
                v.reverse();
            }
            b.extend_from_slice(&v);
        };
        for (x, y, z) in [(0.0f64, 0.0f64, 0.0f32), (2.0, 0.0, 0.5), (0.0, 3.0, -1.0)] {
            put(&mut b, &x.to_le_bytes());
            put(&mut b, &7i16.to_le_bytes());
            put(&mut b, &y.to_le_bytes());
            put(&mut b, &z.to_le_bytes());
        }
        put(&mut b, &3u16.to_le_bytes());
        for i in [2i16, 1, 0] {
            put(&mut b, &i.to_le_bytes());
        }
        put(&mut b, &2i32.to_le_bytes());
        put(&mut b, &0.5f32.to_le_bytes());
        put(&mut b, &0.25f32.to_le_bytes());
        b
    }

    #[test]
    fn binary_both_endians_with_lists_and_odd_types() {
        for big in [false, true] {
            let m = read("t.ply", &binary(big)).unwrap();
            assert_eq!(
                m.positions,
                vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.5], [0.0, 3.0, -1.0]]
            );
            assert_eq!(m.triangles, vec![[2, 1, 0]]);
        }
    }

    #[test]
    fn truncated_binary_names_the_element() {
        let b = binary(false);
        for cut in [b.len() - 1, b.len() - 9, b.len() - 20] {
            let e = read("t.ply", &b[..cut]).unwrap_err().to_string();
            assert!(e.contains("t.ply") && e.contains("truncated"), "{e}");
        }
        let e = read("t.ply", &b[..b.len() - 20]).unwrap_err().to_string();
        assert!(e.contains("element 'face' 0 of 1"), "{e}");
        let e = read("t.ply", &b[..b.len() - 30]).unwrap_err().to_string();
        assert!(e.contains("element 'vertex' 2 of 3"), "{e}");
    }

    #[test]
    fn huge_counts_do_not_allocate() {
        let h = "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\n\
                 property float x\nproperty float y\nproperty float z\nend_header\n";
        let e = read("h.ply", h.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("truncated") && e.contains("'vertex' 0"), "{e}");
        let mut b = "ply\nformat binary_little_endian 1.0\nelement face 1\n\
                 property list uint int vertex_indices\nend_header\n"
            .as_bytes()
            .to_vec();
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = read("h.ply", &b).unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
    }

    #[test]
    fn header_errors_name_line() {
        let e = read(
            "b.ply",
            b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("b.ply: line 3"), "{e}");
        let e = read("b.ply", b"ply\nformat ascii 1.0\nproperty float x\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3"), "{e}");
        let e = read("b.ply", b"ply\nformat ascii 1.0\nelement vertex 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("end_header"), "{e}");
        let e = read("b.ply", b"PLY?\n").unwrap_err().to_string();
        assert!(e.contains("not a PLY"), "{e}");
    }

    #[test]
    fn ascii_crlf_and_integers_written_as_floats() {
        let t = ASCII
            .replace('\n', "\r\n")
            .replace("1 3 0 2 3", "1.0 3.0 0 2 3");
        let m = read("t.ply", t.as_bytes()).unwrap();
        assert_eq!(m.triangles.len(), 3);
        let t = ASCII.replace("1 3 0 2 3", "1 3 0.5 2 3");
        let e = read("t.ply", t.as_bytes()).unwrap_err().to_string();
        assert!(
            e.contains("bad value '0.5'") && e.contains("'face' 1"),
            "{e}"
        );
    }

    #[test]
    fn ascii_bad_token_names_line() {
        let t = ASCII.replace("1 1 0 3", "1 oops 0 3");
        let e = read("a.ply", t.as_bytes()).unwrap_err().to_string();
        assert!(
            e.contains("line 18") && e.contains("oops") && e.contains("'y'"),
            "{e}"
        );
    }

    #[test]
    fn write_then_read_is_identity() {
        let m = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [1.5, -0.0, 2.0], [0.1, 0.2, 0.3]],
            triangles: vec![[0, 1, 2], [2, 1, 0]],
        };
        let mut out = Vec::new();
        write(&m, &mut out).unwrap();
        assert_eq!(read("w.ply", &out).unwrap(), m);
    }
}
