//! Exporters end to end: glTF round trip and the Khronos validator, EXR slices read back by the
//! `exr` crate, PNG slices, renders and contact sheets checked by their statistics.

use libsdv::export::{exr, gltf, slice};
use libsdv::internals::codec::{self};
use libsdv::Sizing;
use libsdv::{mesh, surface, Mesh};
use libsdv::{Budget, Decoder, EncodeOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn sdv(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_sdv"))
        .args(args)
        .output()
        .expect("run sdv");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "sdv {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sdv-export-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn bunny() -> Mesh {
    mesh::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bunny_npm.ply")).unwrap()
}

/// The bunny encoded at 40 samples, written once to a file shared by the tests.
fn bunny_sdv() -> &'static (PathBuf, Vec<u8>) {
    static FILE: OnceLock<(PathBuf, Vec<u8>)> = OnceLock::new();
    FILE.get_or_init(|| {
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(40),
            ..EncodeOptions::default()
        };
        let (bytes, _) = codec::encode_mesh(&bunny(), &opts).unwrap();
        let path = scratch("shared").join("bunny.sdv");
        std::fs::write(&path, &bytes).unwrap();
        (path, bytes)
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn gltf_round_trip_keeps_vertices_and_triangles_of_every_budget() {
    let (_, bytes) = bunny_sdv();
    let d = Decoder::open(bytes).unwrap();
    let meshes: Vec<Mesh> = [Budget::Bytes(1500), Budget::All]
        .iter()
        .map(|&b| surface::extract_mesh(&d.decode(b, 0).unwrap().volume))
        .collect();
    assert!(meshes.iter().all(|m| !m.triangles.is_empty()));
    let names = ["1500 bytes", "all"];
    let parts: Vec<gltf::Part> = names
        .iter()
        .zip(&meshes)
        .map(|(name, mesh)| gltf::Part { name, mesh })
        .collect();
    let dir = scratch("roundtrip");
    for file in ["b.glb", "b.gltf"] {
        let path = dir.join(file);
        gltf::write(&path, &parts).unwrap();
        // Through libsdv's reader (the default scene: the last part).
        let back = mesh::read(&path).unwrap();
        assert_eq!(back.positions, meshes[1].positions);
        assert_eq!(back.triangles, meshes[1].triangles);
        // Through the gltf crate: every scene's mesh, in order.
        let (doc, buffers, _) = ::gltf::import(&path).unwrap();
        let scenes: Vec<_> = doc.scenes().collect();
        assert_eq!(scenes.len(), 2);
        for (scene, (name, m)) in scenes.iter().zip(names.iter().zip(&meshes)) {
            assert_eq!(scene.name(), Some(*name));
            let node = scene.nodes().next().unwrap();
            let prim = node.mesh().unwrap().primitives().next().unwrap();
            let r = prim.reader(|b| Some(&buffers[b.index()]));
            let pos: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
            let idx: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
            assert_eq!(pos, m.positions);
            let tris: Vec<[u32; 3]> = idx.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            assert_eq!(tris, m.triangles);
            assert_eq!(r.read_normals().unwrap().count(), m.positions.len());
        }
        assert_eq!(
            doc.as_json().asset.generator.as_deref(),
            Some(gltf::generator().as_str())
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where `tests/run.sh` installs the validator (or `SDV_NODE_MODULES`).
fn node_modules() -> PathBuf {
    std::env::var_os("SDV_NODE_MODULES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/npm/node_modules"))
}

#[test]
fn gltf_output_passes_the_khronos_validator() {
    let node = Command::new("node").arg("--version").output();
    assert!(
        matches!(&node, Ok(o) if o.status.success()),
        "Node.js is needed to run the Khronos glTF validator but `node` did not run; \
         tests/run.sh installs it (apt-get install nodejs npm) and the validator"
    );
    let modules = node_modules();
    assert!(
        modules.join("gltf-validator").is_dir(),
        "the npm package gltf-validator is not installed in {}; run tests/run.sh (or \
         npm install --prefix target/npm gltf-validator) first",
        modules.display()
    );
    let (sdv_path, _) = bunny_sdv();
    let dir = scratch("validator");
    let glb = dir.join("bunny.glb");
    let flat = dir.join("bunny flat.glb");
    let text = dir.join("bunny two.gltf");
    let lods = dir.join("bunny lods.gltf");
    let up = dir.join("bunny up.glb");
    let budgets = ["--bytes", "1KB,3KB,all"];
    sdv(&[&["decode", s(sdv_path), "-o", s(&glb)], &budgets[..]].concat());
    sdv(&[
        &["decode", s(sdv_path), "-o", s(&flat), "--no-lod"],
        &budgets[..],
    ]
    .concat());
    sdv(&[&["decode", s(sdv_path), "-o", s(&lods)], &budgets[..]].concat());
    sdv(&["decode", s(sdv_path), "-o", s(&text), "--bytes", "2500"]);
    assert!(dir.join("bunny two.bin").is_file());
    let z_up = dir.join("z.sdv");
    sdv(&[
        "encode",
        s(&data("bunny_npm.ply")),
        "-o",
        s(&z_up),
        "--resolution",
        "24",
        "--up",
        "-x",
        // Every pass: at 24 samples the default file ends at its floor, 1.3 KB, before the
        // 2 KB budget below (issue 25).
        "--depth",
        "full",
    ]);
    sdv(&["decode", s(&z_up), "-o", s(&up), "--bytes", "1KB,2KB,all"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gltf_validate.js");
    let out = Command::new("node")
        .arg(&script)
        .arg(&modules)
        .args([&glb, &flat, &text, &lods, &up])
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "validator found problems:\n{report}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Files with levels of detail get one message, that the validator does not know MSFT_lod
    // (it checks the rest of the file); the others none.
    let clean = "errors=0 warnings=0 infos=0 hints=0";
    let one_info = "errors=0 warnings=0 infos=1 hints=0";
    let lines: Vec<&str> = report.lines().collect();
    let status = |f: &Path| {
        let f = f.to_str().unwrap();
        let l = lines.iter().find(|l| l.starts_with(f)).expect(f);
        l[f.len() + 1..].to_string()
    };
    assert_eq!(status(&flat), clean, "{report}");
    assert_eq!(status(&text), clean, "{report}");
    for f in [&glb, &lods, &up] {
        assert_eq!(status(f), one_info, "{report}");
    }
    let messages: Vec<&&str> = lines.iter().filter(|l| l.starts_with("  ")).collect();
    assert_eq!(messages.len(), 3, "{report}");
    assert!(
        messages
            .iter()
            .all(|m| m.contains("UNSUPPORTED_EXTENSION") && m.contains("MSFT_lod")),
        "{report}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The document and every scene's mesh, in scene order.
fn gltf_scenes(path: &Path) -> (::gltf::Document, Vec<Mesh>) {
    let (doc, _, _) = ::gltf::import(path).unwrap();
    let meshes = (0..doc.scenes().len()).map(|k| lod_mesh(path, k)).collect();
    (doc, meshes)
}

/// `sdv decode` to glTF is +Y up (glTF 2.0 §3.4): a file recorded +Z up (a Blender scene) gives
/// the positions of its PLY decoding turned by (x, y, z) → (x, z, −y), exactly; an unrecorded
/// file keeps them.
#[test]
fn gltf_of_a_z_up_file_is_y_up() {
    let dir = scratch("yup");
    let bunny = data("bunny_npm.ply");
    for (up, turn) in [
        (
            Some("z"),
            (|p: [f32; 3]| [p[0], p[2], -p[1]]) as fn([f32; 3]) -> [f32; 3],
        ),
        (Some("-x"), |p| [p[1], -p[0], p[2]]),
        (None, |p| p),
    ] {
        let file = dir.join("b.sdv");
        let mut args = vec!["encode", s(&bunny), "-o", s(&file), "--resolution", "32"];
        if let Some(u) = up {
            args.extend(["--up", u]);
        }
        sdv(&args);
        let ply = dir.join("b.ply");
        let glb = dir.join("b.glb");
        sdv(&["decode", s(&file), "-o", s(&ply)]);
        let out = sdv(&["decode", s(&file), "-o", s(&glb)]);
        assert_eq!(out.contains("turned to +Y up"), up.is_some(), "{out}");
        let want: Vec<[f32; 3]> = mesh::read(&ply)
            .unwrap()
            .positions
            .into_iter()
            .map(turn)
            .collect();
        let (_, scenes) = gltf_scenes(&glb);
        assert_eq!(scenes.len(), 1);
        assert_eq!(scenes[0].positions, want, "up {up:?}");
        // The bounding box: for +Z up the glTF's height (y) is the PLY's z extent.
        let extent = |v: &[[f32; 3]], a: usize| {
            let (lo, hi) = v.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
                (lo.min(p[a]), hi.max(p[a]))
            });
            hi - lo
        };
        if up == Some("z") {
            let ply = mesh::read(&ply).unwrap().positions;
            assert_eq!(extent(&scenes[0].positions, 1), extent(&ply, 2));
            assert_eq!(extent(&scenes[0].positions, 2), extent(&ply, 1));
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Several budgets are levels of detail: each mesh strictly lighter than the next, declared by
/// `MSFT_lod` on the finest node (next finest first) with the extension in `extensionsUsed`,
/// and one scene per budget whose default is the finest. Each level's error against the
/// complete file, measured here with the metric of `sdv compare`, is what `sdv decode` printed.
#[test]
fn gltf_budgets_are_levels_of_detail() {
    let (sdv_path, bytes) = bunny_sdv();
    let dir = scratch("lod");
    let glb = dir.join("lod.glb");
    let out = sdv(&[
        "decode",
        s(sdv_path),
        "-o",
        s(&glb),
        "--bytes",
        "1KB,2KB,4KB,all",
    ]);
    let (doc, scenes) = gltf_scenes(&glb);
    assert_eq!(scenes.len(), 4);
    let tris: Vec<usize> = scenes.iter().map(|m| m.triangles.len()).collect();
    assert!(
        tris.windows(2).all(|w| w[0] < w[1]),
        "{tris:?}
{out}"
    );
    let json = doc.as_json();
    assert_eq!(json.extensions_used, ["MSFT_lod"]);
    assert_eq!(doc.default_scene().unwrap().index(), 3);
    let text = std::fs::read(&glb).unwrap();
    let glb_json = ::gltf::Glb::from_slice(&text).unwrap().json;
    let v: serde_json::Value = serde_json::from_slice(&glb_json).unwrap();
    assert_eq!(
        v["nodes"][3]["extensions"]["MSFT_lod"]["ids"],
        serde_json::json!([2, 1, 0])
    );
    for n in 0..3 {
        assert!(v["nodes"][n].get("extensions").is_none());
    }
    // The complete budget is the file's full-resolution surface, as `sdv decode` to PLY gives.
    let full = surface::extract_mesh(
        &Decoder::open(bytes)
            .unwrap()
            .decode(Budget::All, 0)
            .unwrap()
            .volume,
    );
    assert_eq!(tris[3], full.triangles.len());
    // The coarser levels: their PSNR against the complete file as printed.
    let printed: Vec<f64> = out
        .lines()
        .filter(|l| l.starts_with("lod ") && l.contains(" dB against"))
        .map(|l| {
            let i = l.find(" dB against").unwrap();
            let start = l[..i].rfind(' ').unwrap() + 1;
            l[start..i].parse().unwrap_or(f64::INFINITY)
        })
        .collect();
    assert_eq!(printed.len(), 4, "{out}");
    let metric = libsdv::metric::CompareOptions {
        samples: 100_000,
        ..Default::default()
    };
    // libsdv's reader takes the default scene: the finest.
    assert_eq!(mesh::read(&glb).unwrap().triangles.len(), tris[3]);
    for (k, lod) in scenes.iter().enumerate().take(3) {
        let c = libsdv::metric::compare(&full, lod, &metric).unwrap();
        assert!(
            (c.psnr - printed[k]).abs() < 0.02,
            "{k}: {} vs {}",
            c.psnr,
            printed[k]
        );
    }
    // Out of order is an error naming the budgets.
    let bad = Command::new(env!("CARGO_BIN_EXE_sdv"))
        .args(["decode", s(sdv_path), "-o", s(&glb), "--bytes", "4KB,1KB"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("increasing order"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Scene `k` of a glTF file as a mesh.
fn lod_mesh(path: &Path, k: usize) -> Mesh {
    let (doc, buffers, _) = ::gltf::import(path).unwrap();
    let scene = doc.scenes().nth(k).unwrap();
    let prim = scene
        .nodes()
        .next()
        .unwrap()
        .mesh()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    let r = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
    let idx: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
    Mesh {
        positions,
        triangles: idx.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}

#[test]
fn exr_slices_read_back_with_identical_samples() {
    let (sdv_path, bytes) = bunny_sdv();
    let vol = Decoder::open(bytes)
        .unwrap()
        .decode(Budget::Bytes(3000), 0)
        .unwrap()
        .volume;
    let dir = scratch("exr");
    let one = dir.join("y7.exr");
    sdv(&[
        "slice",
        s(sdv_path),
        "--axis",
        "y",
        "--index",
        "7",
        "--bytes",
        "3000",
        "-o",
        s(&one),
    ]);
    let layers = exr::read_file(&one).unwrap();
    let want = slice::slice(&vol, slice::Axis::Y, 7).unwrap();
    assert_eq!(layers.len(), 1);
    assert_eq!(
        (layers[0].width, layers[0].height),
        (want.width, want.height)
    );
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&layers[0].y), bits(&want.data));

    let all = dir.join("all.exr");
    sdv(&[
        "slice",
        s(sdv_path),
        "--axis",
        "x",
        "--all",
        "--bytes",
        "3000",
        "-o",
        s(&all),
    ]);
    let layers = exr::read_file(&all).unwrap();
    assert_eq!(layers.len(), vol.grid.dims[0]);
    for (k, l) in layers.iter().enumerate() {
        let want = slice::slice(&vol, slice::Axis::X, k).unwrap();
        assert_eq!(l.name.as_deref(), Some(want.name().as_str()));
        assert_eq!(bits(&l.y), bits(&want.data));
    }

    sdv(&[
        "slice",
        s(sdv_path),
        "--axis",
        "z",
        "--all",
        "--series",
        "-o",
        s(&dir.join("z.exr")),
    ]);
    let series = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("z_z")
        })
        .count();
    assert_eq!(series, vol.grid.dims[2]);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn load_png(path: &Path) -> image::RgbImage {
    image::open(path).unwrap().to_rgb8()
}

#[test]
fn slice_png_of_a_mesh_shows_inside_outside_and_contour() {
    let dir = scratch("slicepng");
    let out = dir.join("mid.png");
    let mesh_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bunny_npm.ply");
    sdv(&[
        "slice",
        s(&mesh_path),
        "-r",
        "48",
        "--axis",
        "z",
        "-o",
        s(&out),
    ]);
    let img = load_png(&out);
    assert!(
        img.width() >= 600 && img.height() > 64,
        "{:?}",
        img.dimensions()
    );
    let px: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    let blue = px.iter().filter(|p| p[2] as i32 > p[0] as i32 + 40).count();
    let red = px.iter().filter(|p| p[0] as i32 > p[2] as i32 + 40).count();
    let black = px.iter().filter(|p| p.iter().all(|&c| c < 50)).count();
    assert!(blue > px.len() / 50, "inside shown blue ({blue})");
    assert!(red > px.len() / 5, "outside shown red ({red})");
    assert!(black > 500, "zero contour and labels drawn ({black})");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn render_and_contact_sheet_statistics() {
    let (sdv_path, _) = bunny_sdv();
    let dir = scratch("render");
    let view = dir.join("view.png");
    sdv(&[
        "render",
        s(sdv_path),
        "-o",
        s(&view),
        "--size",
        "160x120",
        "--bytes",
        "3KB",
    ]);
    let img = load_png(&view);
    assert_eq!(img.dimensions(), (160, 120));
    // The surface is warm (red above blue); the background is a cool grey.
    let px: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    let surface: Vec<&[u8; 3]> = px
        .iter()
        .filter(|p| p[0] as i32 > p[2] as i32 + 6)
        .collect();
    let coverage = surface.len() as f64 / px.len() as f64;
    assert!((0.2..0.6).contains(&coverage), "coverage {coverage}");
    let mean = surface
        .iter()
        .map(|p| (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0)
        .sum::<f64>()
        / surface.len() as f64;
    assert!(
        (90.0..235.0).contains(&mean),
        "mean surface brightness {mean}"
    );

    let sheet = dir.join("sheet.png");
    let orig = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bunny_npm.ply");
    let report = sdv(&[
        "progressive",
        s(sdv_path),
        "-o",
        s(&sheet),
        "--original",
        s(&orig),
        "--bytes",
        "1KB,3KB,all",
        "--size",
        "120x100",
        "--samples",
        "20000",
    ]);
    let img = load_png(&sheet);
    // Three tiles in a row with 8-pixel gaps; labels below each.
    assert_eq!(img.width(), 3 * 120 + 4 * 8);
    assert!(img.height() > 100 + 2 * 8);
    // PSNR rises with the budget.
    let psnr: Vec<f64> = report
        .lines()
        .filter_map(|l| l.split_whitespace().nth(3)?.parse().ok())
        .collect();
    assert_eq!(psnr.len(), 3, "{report}");
    assert!(psnr[0] < psnr[2], "{psnr:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
