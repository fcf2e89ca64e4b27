//! Mesh readers and writers on real files (tests/data, /work/shared/data/meshes) and on
//! malformed inputs made here.

use libsdv::mesh::{self, MergeReport};
use libsdv::Mesh;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn load(name: &str) -> Mesh {
    mesh::read(&data(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A fresh, empty scratch folder for one test.
fn scratch(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("mesh_io_{test}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn counts(m: &Mesh) -> (usize, usize) {
    (m.positions.len(), m.triangles.len())
}

#[test]
fn each_format_reads_a_real_file() {
    // V / F from /work/shared/data/MANIFEST.md.
    assert_eq!(counts(&load("bunny_npm.ply")), (1839, 3674)); // binary LE PLY
    assert_eq!(counts(&load("footbones.ply")), (2154, 4204)); // ASCII PLY
    assert_eq!(counts(&load("teapot_npm.ply")), (792, 992));
    assert_eq!(counts(&load("dragon_vrip_res4.ply.gz")), (5205, 11102)); // gzipped ASCII PLY
    assert_eq!(counts(&load("eight_cgal.off")), (315, 634));
    assert_eq!(counts(&load("spot_triangulated.obj")), (2930, 5856));
    // stl_io's bunny_99: 99 facets, 54 distinct corner positions (counted independently).
    let stl_bin = load("bunny_99.stl");
    let stl_ascii = load("bunny_99_ascii.stl");
    assert_eq!(counts(&stl_bin), (54, 99));
    assert_eq!(stl_ascii, stl_bin);
}

#[test]
fn gltf_and_glb_match_the_off_they_were_made_from() {
    let off = load("eight_cgal.off");
    let gltf = load("eight_cgal.gltf");
    assert_eq!(gltf, off);

    // Root translation (1,2,3), child scale 2; a second, non-indexed primitive holds the
    // first 10 triangles unrolled.
    let glb = load("eight_cgal_nodes.glb");
    assert_eq!(counts(&glb), (315 + 30, 634 + 10));
    let place = |p: [f32; 3]| [2.0 * p[0] + 1.0, 2.0 * p[1] + 2.0, 2.0 * p[2] + 3.0];
    for (a, b) in off.positions.iter().zip(&glb.positions) {
        let want = place(*a);
        assert!(
            (0..3).all(|k| (want[k] - b[k]).abs() < 1e-6),
            "{want:?} vs {b:?}"
        );
    }
    assert_eq!(glb.triangles[..634], off.triangles[..]);
    for t in 0..10 {
        let tri = glb.triangles[634 + t];
        assert_eq!(tri, [0, 1, 2].map(|k| (315 + 3 * t + k) as u32));
        for (&v, &w) in tri.iter().zip(&off.triangles[t]) {
            assert_eq!(glb.positions[v as usize], glb.positions[w as usize]);
        }
    }
}

#[test]
fn ply_ascii_little_and_big_endian_agree() {
    let le = load("teapot_npm.ply");
    assert_eq!(load("teapot_npm_be.ply"), le);
    assert_eq!(load("teapot_npm_ascii.ply"), le);
}

#[test]
fn read_bytes_matches_read() {
    let bytes = std::fs::read(data("dragon_vrip_res4.ply.gz")).unwrap();
    let m = mesh::read_bytes("DRAGON.PLY.GZ", &bytes).unwrap();
    assert_eq!(m, load("dragon_vrip_res4.ply.gz"));
}

#[test]
fn write_then_read_gives_the_same_mesh() {
    let dir = scratch("write");
    let bunny = load("bunny_npm.ply");
    for name in ["out.ply", "out.obj", "OUT2.PLY"] {
        let p = dir.join(name);
        mesh::write(&p, &bunny).unwrap();
        assert_eq!(mesh::read(&p).unwrap(), bunny, "{name}");
        // Overwriting works too.
        mesh::write(&p, &bunny).unwrap();
    }
    let mut left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(
        left,
        ["OUT2.PLY", "out.obj", "out.ply"],
        "no temporary files left"
    );

    let e = mesh::write(&dir.join("no_such_dir/x.ply"), &bunny).unwrap_err();
    assert!(e.to_string().contains("x.ply"), "{e}");
    let e = mesh::write(&dir.join("x.stl"), &bunny)
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.stl") && e.contains("stl"), "{e}");
    let bad = Mesh {
        positions: vec![[0.0; 3]],
        triangles: vec![[0, 0, 1]],
    };
    let e = mesh::write(&dir.join("bad.ply"), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.ply") && e.contains("vertex 1"), "{e}");
    assert!(!dir.join("bad.ply").exists());
}

#[test]
fn merge_coincident_on_teapot_gives_529_positions() {
    let mut m = load("teapot_npm.ply");
    let area = m.area();
    let r = m.merge_coincident();
    assert_eq!(m.positions.len(), 529);
    assert_eq!(r.vertices_merged, 792 - 529);
    assert_eq!(r.unreferenced_removed, 0);
    m.validate("teapot").unwrap();
    // Dropped triangles are degenerate, so the area is unchanged up to rounding.
    assert!(
        (m.area() - area).abs() <= 1e-9 * area,
        "{} vs {area}",
        m.area()
    );
    assert_eq!(m.triangles.len(), 992 - r.triangles_dropped);
    let again = m.clone().merge_coincident();
    assert_eq!(again, MergeReport::default());
    // Deterministic.
    let mut m2 = load("teapot_npm.ply");
    assert_eq!(m2.merge_coincident(), r);
    assert_eq!(m2, m);
}

/// Writes `bytes` to `dir/name`, reads it, and checks the error names the file and contains
/// every one of `needles`.
fn expect_err(dir: &Path, name: &str, bytes: &[u8], needles: &[&str]) {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    let e = mesh::read(&p).expect_err(name).to_string();
    eprintln!("{e}");
    assert!(e.contains(name), "error does not name the file: {e}");
    for n in needles {
        assert!(e.contains(n), "{name}: error lacks '{n}': {e}");
    }
}

#[test]
fn malformed_inputs_give_errors_naming_file_and_problem() {
    let dir = scratch("malformed");
    let bunny = std::fs::read(data("bunny_npm.ply")).unwrap();
    expect_err(
        &dir,
        "truncated.ply",
        &bunny[..bunny.len() - 100],
        &["truncated", "element 'face' 3666 of 3674"],
    );
    expect_err(
        &dir,
        "truncated_vertex.ply",
        &bunny[..400],
        &["truncated", "element 'vertex'"],
    );
    expect_err(
        &dir,
        "badheader.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty flaot x\nend_header\n",
        &["line 4", "unknown property type 'flaot'"],
    );
    expect_err(
        &dir,
        "noformat.ply",
        b"ply\nelement vertex 0\nend_header\n",
        &["no 'format' line"],
    );
    expect_err(
        &dir,
        "badindex.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n",
        &["line 5", "vertex 9"],
    );
    expect_err(
        &dir,
        "fewverts.off",
        b"OFF\n8 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        &["declares 8 vertices"],
    );
    expect_err(
        &dir,
        "nan.off",
        b"OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n",
        &["line 4", "non-finite"],
    );
    let mut inf_ply =
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
          property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
            .to_vec();
    for c in [0.0f32, 0.0, 0.0, 1.0, f32::INFINITY, 0.0, 0.0, 1.0, 0.0] {
        inf_ply.extend_from_slice(&c.to_le_bytes());
    }
    inf_ply.push(3);
    for i in [0i32, 1, 2] {
        inf_ply.extend_from_slice(&i.to_le_bytes());
    }
    expect_err(&dir, "inf.ply", &inf_ply, &["vertex 1", "non-finite"]);
    let mut bad_index_ply = inf_ply[..inf_ply.len() - 4].to_vec();
    bad_index_ply.extend_from_slice(&9i32.to_le_bytes());
    expect_err(&dir, "badindex.ply", &bad_index_ply, &["vertex 9"]);
    expect_err(&dir, "empty.ply", b"", &["empty"]);
    expect_err(&dir, "empty.obj", b"# nothing\n", &["no triangles"]);
    expect_err(
        &dir,
        "mesh.xyz",
        b"1 2 3\n",
        &["unknown mesh file extension 'xyz'"],
    );
    expect_err(&dir, "noext", b"1 2 3\n", &["unknown mesh file extension"]);
    expect_err(&dir, "bad.ply.gz", b"\x1f\x8b\x08\x00garbage", &["gzip"]);
    expect_err(&dir, "bad.gltf", b"{\"asset\": 3}", &["glTF"]);
    expect_err(
        &dir,
        "bad.glb",
        b"glTF\x02\x00\x00\x00\xff\x00\x00\x00",
        &["glTF"],
    );
    let stl = std::fs::read(data("bunny_99.stl")).unwrap();
    expect_err(
        &dir,
        "short.stl",
        &stl[..stl.len() - 7],
        &["declares 99 triangles"],
    );

    let missing = dir.join("missing.ply");
    let e = mesh::read(&missing).unwrap_err().to_string();
    assert!(e.contains("missing.ply"), "{e}");
}

/// Every prefix and a set of single-byte corruptions of each test file must give `Ok` or
/// `Err`, never a panic.
#[test]
fn corrupted_real_files_never_panic() {
    let names = [
        "bunny_npm.ply",
        "teapot_npm_be.ply",
        "teapot_npm_ascii.ply",
        "eight_cgal.off",
        "bunny_99.stl",
        "bunny_99_ascii.stl",
        "eight_cgal.gltf",
        "eight_cgal_nodes.glb",
        "dragon_vrip_res4.ply.gz",
    ];
    let mut errors = 0;
    for name in names {
        let bytes = std::fs::read(data(name)).unwrap();
        let n = bytes.len();
        for k in 0..40 {
            let cut = n * k / 40 + k % 3;
            if mesh::read_bytes(name, &bytes[..cut.min(n)]).is_err() {
                errors += 1;
            }
            let mut b = bytes.clone();
            let at = (n * k / 40 + 7 * k) % n;
            b[at] ^= [0xff, 0x80, 0x01, 0x20][k % 4];
            let _ = mesh::read_bytes(name, &b);
            b[(k * 40503 + 11) % n] = (k * 37 % 251) as u8;
            let _ = mesh::read_bytes(name, &b);
        }
    }
    assert!(
        errors > 9 * 30,
        "most truncations must be errors ({errors})"
    );
}

/// V / F of every mesh in the shared corpus, from its MANIFEST.md.
const MANIFEST: &[(&str, usize, usize)] = &[
    ("horse.ply", 48485, 96966),
    ("bunny_zipper.ply", 35947, 69451),
    ("bunny_npm.ply", 1839, 3674),
    ("dragon_vrip_res4.ply.gz", 5205, 11102),
    ("fertility_libigl.off", 4494, 9000),
    ("kitten.obj", 9275, 18550),
    ("elephant_cgal.off", 2775, 5558),
    ("teapot_npm.ply", 792, 992),
    ("spot_triangulated.obj", 2930, 5856),
    ("rocker-arm.off", 10044, 20088),
    ("3holes_libigl.off", 3596, 7200),
    ("eight_cgal.off", 315, 634),
    ("footbones.ply", 2154, 4204),
];

#[test]
fn shared_corpus_matches_manifest() {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/meshes"
    ));
    if !dir.is_dir() {
        println!(
            "{} not found; skipping the shared-corpus test",
            dir.display()
        );
        return;
    }
    for &(name, v, f) in MANIFEST {
        let t = std::time::Instant::now();
        let m = mesh::read(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{name}: {} vertices, {} triangles, read in {:.1?}",
            v,
            f,
            t.elapsed()
        );
        assert_eq!(counts(&m), (v, f), "{name}");
    }
}
