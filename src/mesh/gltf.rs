//! glTF 2.0 and GLB (Khronos glTF 2.0 specification, sections 3.5 nodes/hierarchy and 3.7
//! meshes): every `TRIANGLES` primitive reachable from the default scene (or from every scene
//! when there is none), placed by its node's world matrix.

use super::Mesh;
use crate::{Error, Result};
use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::mesh::{Mode, Semantic};
use std::path::Path;

type Matrix = [[f64; 4]; 4];

/// Reads a `.gltf` (JSON, buffers as data URIs or files next to it when `base` is given) or a
/// `.glb`. Images are not loaded.
pub(super) fn read(name: &str, bytes: &[u8], base: Option<&Path>) -> Result<Mesh> {
    // The gltf crate can panic on some malformed documents; turn that into an error too.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        read_unguarded(name, bytes, base)
    }))
    .unwrap_or_else(|_| {
        Err(Error::file(
            name,
            None,
            "malformed glTF (rejected by the gltf library)",
        ))
    })
}

fn read_unguarded(name: &str, bytes: &[u8], base: Option<&Path>) -> Result<Mesh> {
    let invalid = |e: ::gltf::Error| Error::file(name, None, format!("invalid glTF: {e}"));
    let g = ::gltf::Gltf::from_slice_without_validation(bytes).map_err(invalid)?;
    let json = g.document.into_json();
    // gltf-json 1.4's validator indexes the POSITION accessor without a bounds check.
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(a) = prim
                .attributes
                .values()
                .find(|a| a.value() >= json.accessors.len())
            {
                return Err(Error::file(
                    name,
                    None,
                    format!(
                        "glTF mesh {m} primitive {p} uses accessor {} but there are {}",
                        a.value(),
                        json.accessors.len()
                    ),
                ));
            }
        }
    }
    let doc = ::gltf::Document::from_json(json).map_err(invalid)?;
    let buffers = load_buffers(name, &doc, base, g.blob)?;
    let data: Vec<&[u8]> = buffers.iter().map(|d| d.as_slice()).collect();

    let scenes: Vec<::gltf::Scene> = match doc.default_scene() {
        Some(s) => vec![s],
        None => doc.scenes().collect(),
    };
    let mut mesh = Mesh::default();
    let identity: Matrix = std::array::from_fn(|i| std::array::from_fn(|j| (i == j) as u8 as f64));
    for scene in scenes {
        // Nodes form a tree in each scene (glTF 2.0 section 3.5.3); a node met twice means a
        // cycle or a shared child, which is rejected rather than walked forever.
        let mut seen = vec![false; doc.nodes().len()];
        let mut stack: Vec<(::gltf::Node, Matrix)> = scene.nodes().map(|n| (n, identity)).collect();
        stack.reverse();
        while let Some((node, parent)) = stack.pop() {
            let seen_before = seen.get(node.index()).copied().unwrap_or(true);
            if seen_before {
                return Err(Error::file(
                    name,
                    None,
                    format!(
                        "glTF node {} occurs twice in scene {} (the hierarchy must be a tree)",
                        node.index(),
                        scene.index()
                    ),
                ));
            }
            seen[node.index()] = true;
            let local = node.transform().matrix().map(|c| c.map(f64::from));
            let world = mul(&parent, &local);
            if let Some(m) = node.mesh() {
                for prim in m.primitives() {
                    if prim.mode() == Mode::Triangles {
                        add_primitive(name, &data, &prim, &world, &mut mesh)?;
                    }
                }
            }
            let first_child = stack.len();
            stack.extend(node.children().map(|c| (c, world)));
            stack[first_child..].reverse();
        }
    }
    Ok(mesh)
}

/// Column-major product `a * b`.
fn mul(a: &Matrix, b: &Matrix) -> Matrix {
    std::array::from_fn(|col| {
        std::array::from_fn(|row| (0..4).map(|k| a[k][row] * b[col][k]).sum())
    })
}

/// The bytes of every buffer (glTF 2.0 section 3.6.1): GLB's binary chunk, a base64 `data:`
/// URI, or a file named by a relative URI beside the document (`base`); each at least as long
/// as it declares. (The gltf crate's own loader needs its `import` feature, which brings in an
/// image decoder that meshes never use.)
fn load_buffers(
    name: &str,
    doc: &::gltf::Document,
    base: Option<&Path>,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for b in doc.buffers() {
        let i = b.index();
        let bad = |what: String| Error::file(name, None, format!("glTF buffer {i}: {what}"));
        let data = match b.source() {
            ::gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| bad("refers to a GLB binary chunk the file does not have".into()))?,
            ::gltf::buffer::Source::Uri(uri) => match uri.strip_prefix("data:") {
                Some(rest) => {
                    let (_, text) = rest
                        .split_once(";base64,")
                        .ok_or_else(|| bad("a data URI that is not base64".into()))?;
                    base64(text).ok_or_else(|| bad("malformed base64 data".into()))?
                }
                None => {
                    let path = match base {
                        Some(dir) if !uri.contains(':') && !uri.starts_with('/') => {
                            dir.join(uri.replace("%20", " "))
                        }
                        Some(_) => return Err(bad(format!("URI '{uri}' is not a relative path"))),
                        None => {
                            return Err(bad(format!(
                                "refers to the file '{uri}', which is not available when \
                                 reading from memory"
                            )))
                        }
                    };
                    std::fs::read(&path).map_err(|e| Error::io(&path, e))?
                }
            },
        };
        if data.len() < b.length() {
            return Err(bad(format!(
                "has {} bytes but declares {}",
                data.len(),
                b.length()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// Standard base64 (RFC 4648 section 4), padding optional; `None` for any other byte.
fn base64(text: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let text = text.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    for group in text.chunks(4) {
        if group.len() == 1 {
            return None;
        }
        let mut n = 0u32;
        for (k, &c) in group.iter().enumerate() {
            n |= value(c)? << (18 - 6 * k);
        }
        let bytes = n.to_be_bytes();
        out.extend_from_slice(&bytes[1..group.len()]);
    }
    Some(out)
}

/// Checks that an accessor's elements lie inside its buffer view and buffer, so that reading
/// it cannot go out of bounds.
fn check_accessor(name: &str, what: &str, acc: &::gltf::Accessor, data: &[&[u8]]) -> Result<()> {
    let bad = |msg: String| {
        Error::file(
            name,
            None,
            format!("glTF accessor {} ({what}): {msg}", acc.index()),
        )
    };
    if acc.sparse().is_some() {
        return Err(Error::NotSupported(format!(
            "{name}: glTF accessor {} ({what}) is sparse",
            acc.index()
        )));
    }
    let view = acc.view().ok_or_else(|| bad("has no buffer view".into()))?;
    let buf_len = data.get(view.buffer().index()).map_or(0, |d| d.len());
    let view_end = view.offset().checked_add(view.length());
    if view_end.map_or(true, |e| e > buf_len) {
        return Err(bad(format!(
            "buffer view {} (bytes {}+{}) runs past its buffer of {buf_len} bytes",
            view.index(),
            view.offset(),
            view.length()
        )));
    }
    let size = acc.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(bad(format!(
            "stride {stride} is smaller than the element size {size}"
        )));
    }
    if acc.count() == 0 {
        return Ok(());
    }
    let end = (acc.count() - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(size))
        .and_then(|x| x.checked_add(acc.offset()));
    if end.map_or(true, |e| e > view.length()) {
        return Err(bad(format!(
            "{} elements at offset {} run past buffer view {} of {} bytes",
            acc.count(),
            acc.offset(),
            view.index(),
            view.length()
        )));
    }
    Ok(())
}

fn add_primitive(
    name: &str,
    data: &[&[u8]],
    prim: &::gltf::Primitive,
    world: &Matrix,
    mesh: &mut Mesh,
) -> Result<()> {
    let pos = prim.get(&Semantic::Positions).ok_or_else(|| {
        Error::file(
            name,
            None,
            format!("glTF primitive {} has no POSITION", prim.index()),
        )
    })?;
    if pos.data_type() != DataType::F32 || pos.dimensions() != Dimensions::Vec3 || pos.normalized()
    {
        return Err(Error::NotSupported(format!(
            "{name}: glTF POSITION accessor {} is not float VEC3",
            pos.index()
        )));
    }
    check_accessor(name, "POSITION", &pos, data)?;
    if let Some(ind) = prim.indices() {
        if !matches!(
            ind.data_type(),
            DataType::U8 | DataType::U16 | DataType::U32
        ) || ind.dimensions() != Dimensions::Scalar
        {
            return Err(Error::file(
                name,
                None,
                format!(
                    "glTF index accessor {} is not an unsigned integer scalar",
                    ind.index()
                ),
            ));
        }
        check_accessor(name, "indices", &ind, data)?;
    }
    if pos.count() == 0 {
        // Nothing to place; the gltf reader must not be asked for an empty accessor.
        return Ok(());
    }
    let reader = prim.reader(|b| data.get(b.index()).copied());
    let base = mesh.positions.len();
    let n = pos.count();
    if base + n > u32::MAX as usize {
        return Err(Error::TooLarge(format!(
            "{name}: more than 2^32 glTF vertices"
        )));
    }
    let positions = reader.read_positions().ok_or_else(|| {
        Error::file(
            name,
            None,
            format!("glTF POSITION accessor {} unreadable", pos.index()),
        )
    })?;
    mesh.positions.reserve(n);
    for p in positions {
        let p = p.map(f64::from);
        mesh.positions.push(std::array::from_fn(|r| {
            (world[0][r] * p[0] + world[1][r] * p[1] + world[2][r] * p[2] + world[3][r]) as f32
        }));
    }
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) if acc.count() == 0 => Vec::new(),
        Some(acc) => reader
            .read_indices()
            .ok_or_else(|| {
                Error::file(
                    name,
                    None,
                    format!("glTF index accessor {} unreadable", acc.index()),
                )
            })?
            .into_u32()
            .collect(),
        None => (0..n as u32).collect(),
    };
    if indices.len() % 3 != 0 {
        return Err(Error::file(
            name,
            None,
            format!(
                "glTF primitive {} has {} indices, not a multiple of 3",
                prim.index(),
                indices.len()
            ),
        ));
    }
    // A mirroring world matrix turns the winding over (glTF 2.0 section 3.7.4).
    let det = det3(world);
    for (t, c) in indices.chunks_exact(3).enumerate() {
        if let Some(&v) = c.iter().find(|&&v| v as usize >= n) {
            return Err(Error::file(
                name,
                None,
                format!(
                    "glTF primitive {} triangle {t} refers to vertex {v} but it has {n}",
                    prim.index()
                ),
            ));
        }
        let b = base as u32;
        mesh.triangles.push(if det < 0.0 {
            [c[0] + b, c[2] + b, c[1] + b]
        } else {
            [c[0] + b, c[1] + b, c[2] + b]
        });
    }
    Ok(())
}

/// Determinant of the upper-left 3x3 block.
fn det3(m: &Matrix) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2])
        - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_with_and_without_padding() {
        assert_eq!(base64("").unwrap(), b"");
        assert_eq!(base64("TWFu").unwrap(), b"Man");
        assert_eq!(base64("TWE=").unwrap(), b"Ma");
        assert_eq!(base64("TQ==").unwrap(), b"M");
        assert_eq!(base64("TQ").unwrap(), b"M");
        assert_eq!(base64("AP/+").unwrap(), [0, 255, 254]);
        assert!(base64("T").is_none());
        assert!(base64("TW!u").is_none());
    }

    /// A GLB whose buffer holds one triangle (3 float VEC3) and its indices (3 x u16).
    fn glb(nodes: serde_json::Value, scenes: serde_json::Value, scene: Option<u32>) -> Vec<u8> {
        let mut bin = Vec::new();
        for c in [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
        for i in [0u16, 1, 2, 0] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        let mut doc = serde_json::json!({
            "asset": {"version": "2.0"},
            "scenes": scenes,
            "nodes": nodes,
            "meshes": [{"primitives": [
                {"attributes": {"POSITION": 0}, "indices": 1},
                {"attributes": {"POSITION": 0}, "mode": 1}
            ]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
                {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}
            ],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 36},
                {"buffer": 0, "byteOffset": 36, "byteLength": 6}
            ],
            "buffers": [{"byteLength": 44}]
        });
        if let Some(s) = scene {
            doc["scene"] = s.into();
        }
        let mut js = doc.to_string().into_bytes();
        while js.len() % 4 != 0 {
            js.push(b' ');
        }
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&((12 + 8 + js.len() + 8 + bin.len()) as u32).to_le_bytes());
        out.extend_from_slice(&(js.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&js);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        out
    }

    #[test]
    fn scenes_transforms_and_mirroring() {
        use serde_json::json;
        // Default scene 1 holds node 1 only (mirrored in x); lines primitive skipped.
        let nodes = json!([{"mesh": 0}, {"mesh": 0, "scale": [-1.0, 1.0, 1.0]}]);
        let b = glb(
            nodes.clone(),
            json!([{"nodes": [0]}, {"nodes": [1]}]),
            Some(1),
        );
        let m = read("t.glb", &b, None).unwrap();
        assert_eq!(
            m.positions,
            vec![[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert_eq!(m.triangles, vec![[0, 2, 1]]);
        // No default scene: every scene's nodes.
        let b = glb(nodes, json!([{"nodes": [0]}, {"nodes": [1]}]), None);
        let m = read("t.glb", &b, None).unwrap();
        assert_eq!(m.positions.len(), 6);
        assert_eq!(m.triangles, vec![[0, 1, 2], [3, 5, 4]]);
        // Translation of a parent applies to its child.
        let nodes = json!([{"children": [1], "translation": [0.0, 0.0, 5.0]}, {"mesh": 0}]);
        let m = read("t.glb", &glb(nodes, json!([{"nodes": [0]}]), Some(0)), None).unwrap();
        assert!(m.positions.iter().all(|p| p[2] == 5.0));
    }

    #[test]
    fn cycles_and_bad_accessors_are_errors() {
        use serde_json::json;
        let nodes = json!([{"children": [1]}, {"children": [0], "mesh": 0}]);
        let e = read("c.glb", &glb(nodes, json!([{"nodes": [0]}]), Some(0)), None);
        let e = e.unwrap_err().to_string();
        assert!(e.contains("c.glb") && e.contains("occurs twice"), "{e}");

        let mut b = glb(json!([{"mesh": 0}]), json!([{"nodes": [0]}]), Some(0));
        // Make the index accessor claim 30 elements: past its 6-byte view.
        let pat = b"\"count\":3,\"type\":\"SCALAR\"";
        let at = b.windows(pat.len()).position(|w| w == pat).unwrap() + 8;
        b[at] = b'9';
        let e = read("a.glb", &b, None).unwrap_err().to_string();
        assert!(
            e.contains("a.glb") && e.contains("accessor 1") && e.contains("run past"),
            "{e}"
        );
    }
}
