//! glTF 2.0 output (Khronos glTF 2.0 specification: 3.4 coordinate system, 3.6 buffers, 3.6.2
//! accessors, 3.7 meshes, 4.4 GLB): one mesh per part, each with positions, unit normals and
//! `u32` indices, one node and one scene per part named after it, so several decoded budgets fit
//! one file. Coordinates are turned to +Y up (3.4) from the up axis a `.sdv` file records.
//! Several parts can also be declared levels of detail of one object with the `MSFT_lod`
//! extension (github.com/KhronosGroup/glTF/tree/main/extensions/2.0/Vendor/MSFT_lod): the last
//! part's node, the finest, lists the others, next finest first.

use super::vertex_normals;
use crate::format::UpAxis;
use crate::io::write_atomic;
use crate::{Error, Mesh, Result};
use gltf_json as json;
use json::validation::{Checked, USize64};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// One named mesh of a glTF file (a scene, node and mesh all get `name`).
#[derive(Clone, Copy, Debug)]
pub struct Part<'a> {
    /// The scene's name.
    pub name: &'a str,
    /// Its mesh.
    pub mesh: &'a Mesh,
}

/// How the parts are written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// The up axis of the parts' coordinates (spec/SDV.md §5): positions and normals are turned
    /// by [`UpAxis::rotation_to_y_up`] so that the file is +Y up as glTF requires; `None` (not
    /// recorded) and `+Y` write them as they are.
    pub up: Option<UpAxis>,
    /// Declare the parts levels of detail of one object (`MSFT_lod` in `extensionsUsed`, on the
    /// last part's node), as well as one scene each.
    pub lod: bool,
}

/// The generator string written in `asset.generator`.
pub fn generator() -> String {
    format!("libsdv {}", env!("CARGO_PKG_VERSION"))
}

/// The glTF document for `parts` and its one binary buffer. The buffer has no `uri`: set one
/// for a `.gltf` beside a `.bin`, or put the buffer in a GLB's BIN chunk. The default scene is
/// the last part's. A part with no triangles becomes a scene whose node has no mesh.
pub fn document(parts: &[Part]) -> Result<(json::Root, Vec<u8>)> {
    document_with(parts, &Options::default())
}

/// [`document`] with `opts`: coordinates turned to +Y up, and the parts as levels of detail.
pub fn document_with(parts: &[Part], opts: &Options) -> Result<(json::Root, Vec<u8>)> {
    if parts.is_empty() {
        return Err(Error::invalid("glTF: nothing to write (no meshes)"));
    }
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(generator()),
            ..Default::default()
        },
        ..Default::default()
    };
    let material = root.push(json::Material {
        name: Some("libsdv surface".into()),
        double_sided: true,
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor([0.8, 0.8, 0.8, 1.0]),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.5),
            ..Default::default()
        },
        ..Default::default()
    });
    let mut bin: Vec<u8> = Vec::new();
    let buffer = json::Index::<json::Buffer>::new(0);
    let mut nodes = Vec::with_capacity(parts.len());
    for (p, part) in parts.iter().enumerate() {
        let turned = opts.up.map(|u| rotated(part.mesh, u));
        let mesh = turned.as_ref().unwrap_or(part.mesh);
        let mut node = json::Node {
            name: Some(part.name.to_string()),
            ..Default::default()
        };
        if !mesh.triangles.is_empty() {
            mesh.validate(&format!("glTF part {p} ({})", part.name))?;
            let count = mesh.positions.len();
            if count > u32::MAX as usize {
                return Err(Error::TooLarge(format!(
                    "glTF part {p} ({}): {count} vertices do not fit 32-bit indices",
                    part.name
                )));
            }
            let normals = vertex_normals(mesh);
            let (lo, hi) = f32_bounds(&mesh.positions);
            let pos = push_view(
                &mut root,
                &mut bin,
                buffer,
                json::buffer::Target::ArrayBuffer,
                {
                    mesh.positions
                        .iter()
                        .flatten()
                        .flat_map(|c| c.to_le_bytes())
                },
            )?;
            let nrm = push_view(
                &mut root,
                &mut bin,
                buffer,
                json::buffer::Target::ArrayBuffer,
                normals.iter().flatten().flat_map(|c| c.to_le_bytes()),
            )?;
            let idx = push_view(
                &mut root,
                &mut bin,
                buffer,
                json::buffer::Target::ElementArrayBuffer,
                mesh.triangles
                    .iter()
                    .flatten()
                    .flat_map(|i| i.to_le_bytes()),
            )?;
            let vec3 = |view, min, max, name: &str| json::Accessor {
                buffer_view: Some(view),
                byte_offset: None,
                count: USize64::from(count),
                component_type: Checked::Valid(json::accessor::GenericComponentType(
                    json::accessor::ComponentType::F32,
                )),
                extensions: None,
                extras: Default::default(),
                type_: Checked::Valid(json::accessor::Type::Vec3),
                min,
                max,
                name: Some(name.to_string()),
                normalized: false,
                sparse: None,
            };
            let positions = root.push(vec3(
                pos,
                Some(json::Value::from(lo.to_vec())),
                Some(json::Value::from(hi.to_vec())),
                "positions",
            ));
            let normals = root.push(vec3(nrm, None, None, "normals"));
            let indices = root.push(json::Accessor {
                buffer_view: Some(idx),
                byte_offset: None,
                count: USize64::from(3 * mesh.triangles.len()),
                component_type: Checked::Valid(json::accessor::GenericComponentType(
                    json::accessor::ComponentType::U32,
                )),
                extensions: None,
                extras: Default::default(),
                type_: Checked::Valid(json::accessor::Type::Scalar),
                min: None,
                max: None,
                name: Some("indices".into()),
                normalized: false,
                sparse: None,
            });
            let mut attributes = BTreeMap::new();
            attributes.insert(Checked::Valid(json::mesh::Semantic::Positions), positions);
            attributes.insert(Checked::Valid(json::mesh::Semantic::Normals), normals);
            let m = root.push(json::Mesh {
                extensions: None,
                extras: Default::default(),
                name: Some(part.name.to_string()),
                primitives: vec![json::mesh::Primitive {
                    attributes,
                    extensions: None,
                    extras: Default::default(),
                    indices: Some(indices),
                    material: Some(material),
                    mode: Checked::Valid(json::mesh::Mode::Triangles),
                    targets: None,
                }],
                weights: None,
            });
            node.mesh = Some(m);
        }
        let n = root.push(node);
        nodes.push(n);
        let s = root.push(json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some(part.name.to_string()),
            nodes: vec![n],
        });
        root.scene = Some(s);
    }
    if opts.lod && nodes.len() > 1 {
        // The node's `MSFT_lod` object itself is added by `to_json` (gltf-json has no field
        // for it); nodes are one per part, in order.
        root.extensions_used.push(MSFT_LOD.to_string());
    }
    if bin.len() > u32::MAX as usize - 1024 {
        return Err(Error::TooLarge(format!(
            "glTF: {} bytes of geometry do not fit one GLB buffer",
            bin.len()
        )));
    }
    if bin.is_empty() {
        // Every part is empty: a buffer must hold at least one byte, so leave it out.
        root.materials.clear();
    } else {
        root.push(json::Buffer {
            byte_length: USize64::from(bin.len()),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
    }
    Ok((root, bin))
}

/// The extension that declares levels of detail.
pub const MSFT_LOD: &str = "MSFT_lod";

/// `mesh` with its positions turned from `up` to +Y up (exact: the rotation only permutes and
/// negates coordinates).
fn rotated(mesh: &Mesh, up: UpAxis) -> Mesh {
    let r = up.rotation_to_y_up();
    let positions = mesh
        .positions
        .iter()
        .map(|p| {
            let p = p.map(f64::from);
            [0, 1, 2].map(|i| (r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2]) as f32)
        })
        .collect();
    Mesh {
        positions,
        triangles: mesh.triangles.clone(),
    }
}

/// Appends one buffer view of `bytes` (whole `f32`/`u32` items, so 4-byte aligned).
fn push_view(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    buffer: json::Index<json::Buffer>,
    target: json::buffer::Target,
    bytes: impl Iterator<Item = u8>,
) -> Result<json::Index<json::buffer::View>> {
    let offset = bin.len();
    bin.extend(bytes);
    let len = bin.len() - offset;
    Ok(root.push(json::buffer::View {
        buffer,
        byte_length: USize64::from(len),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        name: None,
        target: Some(Checked::Valid(target)),
        extensions: None,
        extras: Default::default(),
    }))
}

/// Per-axis minimum and maximum of `positions`, as the accessor's `min` and `max` (spec 3.6.2.5:
/// they must equal the data's exactly, so they are taken in `f32`).
fn f32_bounds(positions: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

fn json_error(e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("glTF: cannot serialise the document: {e}"))
}

/// The document as JSON; with `MSFT_lod` in `extensionsUsed`, the last node (the finest part)
/// gets `extensions.MSFT_lod.ids`: the other nodes, next finest first.
fn to_json(root: &json::Root, pretty: bool) -> Result<Vec<u8>> {
    if !root.extensions_used.iter().any(|e| e == MSFT_LOD) {
        return if pretty {
            json::serialize::to_vec_pretty(root).map_err(json_error)
        } else {
            json::serialize::to_vec(root).map_err(json_error)
        };
    }
    let mut v = serde_json::to_value(root).map_err(json_error)?;
    let n = root.nodes.len();
    let ids: Vec<usize> = (0..n - 1).rev().collect();
    v["nodes"][n - 1]["extensions"] = serde_json::json!({ MSFT_LOD: { "ids": ids } });
    if pretty {
        serde_json::to_vec_pretty(&v).map_err(json_error)
    } else {
        serde_json::to_vec(&v).map_err(json_error)
    }
}

/// The parts as one binary glTF (GLB) file.
pub fn glb_bytes(parts: &[Part]) -> Result<Vec<u8>> {
    glb_bytes_with(parts, &Options::default())
}

/// [`glb_bytes`] with `opts`.
pub fn glb_bytes_with(parts: &[Part], opts: &Options) -> Result<Vec<u8>> {
    let (root, bin) = document_with(parts, opts)?;
    let text = to_json(&root, false)?;
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // to_vec computes the real length.
            length: 0,
        },
        json: Cow::Owned(text),
        bin: (!bin.is_empty()).then_some(Cow::Owned(bin)),
    };
    glb.to_vec().map_err(json_error)
}

/// The parts as a `.gltf` JSON text whose buffer is the file `bin_uri` (relative to it), and
/// that buffer's bytes.
pub fn gltf_text(parts: &[Part], bin_uri: &str) -> Result<(String, Vec<u8>)> {
    gltf_text_with(parts, bin_uri, &Options::default())
}

/// [`gltf_text`] with `opts`.
pub fn gltf_text_with(parts: &[Part], bin_uri: &str, opts: &Options) -> Result<(String, Vec<u8>)> {
    let (mut root, bin) = document_with(parts, opts)?;
    if let Some(b) = root.buffers.first_mut() {
        b.uri = Some(uri_escape(bin_uri));
    }
    let text = String::from_utf8(to_json(&root, true)?).map_err(json_error)?;
    Ok((text, bin))
}

/// Percent-encodes everything but RFC 3986 unreserved characters.
fn uri_escape(name: &str) -> String {
    let mut out = String::new();
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Writes `parts` to `path`: `.glb` as one binary file, `.gltf` as JSON with its buffer in a
/// `.bin` file of the same stem beside it.
pub fn write(path: &Path, parts: &[Part]) -> Result<()> {
    write_with(path, parts, &Options::default())
}

/// [`write`] with `opts`.
pub fn write_with(path: &Path, parts: &[Part], opts: &Options) -> Result<()> {
    let name = path.display().to_string();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let named = |e: Error| e.in_file(&name);
    match ext.as_str() {
        "glb" => {
            let bytes = glb_bytes_with(parts, opts).map_err(named)?;
            write_atomic(path, |w: &mut dyn Write| w.write_all(&bytes))
        }
        "gltf" => {
            let bin_path = path.with_extension("bin");
            let bin_name = bin_path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .ok_or_else(|| Error::file(&name, None, "not a file name"))?;
            let (text, bin) = gltf_text_with(parts, &bin_name, opts).map_err(named)?;
            if !bin.is_empty() {
                write_atomic(&bin_path, |w: &mut dyn Write| w.write_all(&bin))?;
            }
            write_atomic(path, |w: &mut dyn Write| w.write_all(text.as_bytes()))
        }
        _ => Err(Error::NotSupported(format!(
            "{name}: glTF files end in .glb or .gltf"
        ))),
    }
}

/// True when `path` names a glTF file by its extension.
pub fn is_gltf_path(path: &Path) -> bool {
    path.extension()
        .map(|e| {
            let e = e.to_string_lossy().to_ascii_lowercase();
            e == "glb" || e == "gltf"
        })
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.5],
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        }
    }

    #[test]
    fn glb_round_trip_through_gltf_reader() {
        let m = tetra();
        let bytes = glb_bytes(&[Part {
            name: "all",
            mesh: &m,
        }])
        .unwrap();
        let back = crate::mesh::read_bytes("t.glb", &bytes).unwrap();
        assert_eq!(back.positions, m.positions);
        assert_eq!(back.triangles, m.triangles);
        let (doc, buffers, _) = ::gltf::import_slice(&bytes).unwrap();
        assert_eq!(
            doc.as_json().asset.generator.as_deref(),
            Some(generator().as_str())
        );
        let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
        let reader = prim.reader(|b| Some(&buffers[b.index()]));
        let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
        assert_eq!(normals.len(), 4);
        for n in normals {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-6);
        }
        let b = prim.bounding_box();
        assert_eq!(b.min, [0.0, 0.0, 0.0]);
        assert_eq!(b.max, [1.0, 1.0, 1.5]);
    }

    #[test]
    fn several_parts_are_scenes_named_by_size() {
        let a = tetra();
        let mut b = tetra();
        b.positions.iter_mut().for_each(|p| p[0] += 2.0);
        let empty = Mesh::default();
        let parts = [
            Part {
                name: "100 bytes",
                mesh: &empty,
            },
            Part {
                name: "8KB",
                mesh: &a,
            },
            Part {
                name: "all",
                mesh: &b,
            },
        ];
        let bytes = glb_bytes(&parts).unwrap();
        let g = ::gltf::Gltf::from_slice(&bytes).unwrap();
        let names: Vec<_> = g.scenes().map(|s| s.name().unwrap().to_string()).collect();
        assert_eq!(names, ["100 bytes", "8KB", "all"]);
        assert_eq!(g.meshes().count(), 2);
        assert_eq!(g.default_scene().unwrap().name(), Some("all"));
        let first = g.scenes().next().unwrap().nodes().next().unwrap();
        assert!(first.mesh().is_none());
        // The reader takes the default scene: the last part.
        let back = crate::mesh::read_bytes("t.glb", &bytes).unwrap();
        assert_eq!(back.positions, b.positions);
    }

    #[test]
    fn every_up_axis_becomes_plus_y() {
        for up in UpAxis::ALL {
            let v = up.vector().map(|c| c as f32);
            let m = Mesh {
                positions: vec![[0.0; 3], v, [v[1], v[2], v[0]]],
                triangles: vec![[0, 1, 2]],
            };
            let part = [Part {
                name: "a",
                mesh: &m,
            }];
            let opts = Options {
                up: Some(up),
                lod: false,
            };
            let back =
                crate::mesh::read_bytes("t.glb", &glb_bytes_with(&part, &opts).unwrap()).unwrap();
            assert_eq!(back.positions[1], [0.0, 1.0, 0.0], "{up}");
            assert_eq!(back.triangles, m.triangles, "winding kept: no mirror");
        }
    }

    #[test]
    fn lods_are_declared_on_the_finest_node() {
        let a = tetra();
        let parts = [
            Part {
                name: "coarse",
                mesh: &a,
            },
            Part {
                name: "fine",
                mesh: &a,
            },
        ];
        let opts = Options {
            up: None,
            lod: true,
        };
        let (text, _) = gltf_text_with(&parts, "x.bin", &opts).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["extensionsUsed"], serde_json::json!([MSFT_LOD]));
        assert_eq!(
            v["nodes"][1]["extensions"][MSFT_LOD]["ids"],
            serde_json::json!([0])
        );
        assert!(v.get("extensionsRequired").is_none());
        // One part: nothing to declare.
        let (text, _) = gltf_text_with(&parts[..1], "x.bin", &opts).unwrap();
        assert!(!text.contains(MSFT_LOD));
    }

    #[test]
    fn gltf_text_names_its_buffer() {
        let m = tetra();
        let (text, bin) = gltf_text(
            &[Part {
                name: "a",
                mesh: &m,
            }],
            "my mesh.bin",
        )
        .unwrap();
        assert!(text.contains("\"uri\": \"my%20mesh.bin\""));
        assert_eq!(bin.len(), 4 * 12 + 4 * 12 + 4 * 12);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(glb_bytes(&[]).is_err());
        let mut m = tetra();
        m.triangles.push([0, 1, 9]);
        let e = glb_bytes(&[Part {
            name: "x",
            mesh: &m,
        }])
        .unwrap_err();
        assert!(e.to_string().contains("vertex 9"), "{e}");
        let e = write(
            Path::new("/tmp/x.obj"),
            &[Part {
                name: "x",
                mesh: &tetra(),
            }],
        );
        assert!(e.is_err());
    }
}
