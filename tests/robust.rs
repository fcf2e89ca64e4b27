//! Robust inside/outside on defective meshes (issue 11): winding-number signing against a
//! brute-force winding-number sign, repair, the automatic choice, unsigned mode.

mod common;

use libsdv::internals::distance::exact;
use libsdv::mesh::repair::repair;
use libsdv::surface::{extract_mesh, topology};
use libsdv::Sizing;
use libsdv::{
    mesh_distance, mesh_distance_with, DistanceOptions, SampleSign, SignOptions, Signing,
};
use libsdv::{Grid, Mesh};

fn data(name: &str) -> Mesh {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    libsdv::mesh::read(&path).unwrap()
}

struct Agreement {
    /// Samples whose sign differs from the brute-force winding-number sign.
    wrong: usize,
    /// Of those, samples where the brute-force |w| is farther than 0.1 from ½ (clear cases).
    wrong_clear: usize,
    samples: usize,
}

/// Compares the sign of `opts`' transform with `|w| > ½` by brute force, sample by sample.
fn agreement(mesh: &Mesh, resolution: usize, opts: &SignOptions) -> Agreement {
    agreement_with(mesh, mesh, resolution, opts)
}

/// As [`agreement`], with the brute-force sign taken from `reference` (the defect-free mesh).
fn agreement_with(
    mesh: &Mesh,
    reference: &Mesh,
    resolution: usize,
    opts: &SignOptions,
) -> Agreement {
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(resolution)).unwrap();
    let (got, _) = mesh_distance_with(mesh, &grid, opts).unwrap();
    let [nx, ny, _] = grid.dims;
    let (mut wrong, mut wrong_clear) = (0, 0);
    for (s, &g) in got.data.iter().enumerate() {
        let p = grid.position(s % nx, (s / nx) % ny, s / (nx * ny));
        let w = exact::winding_number(reference, p).abs();
        if (g < 0.0) != (w > 0.5) {
            wrong += 1;
            if (w - 0.5).abs() > 0.1 {
                wrong_clear += 1;
            }
        }
    }
    Agreement {
        wrong,
        wrong_clear,
        samples: got.data.len(),
    }
}

fn winding() -> SignOptions {
    SignOptions {
        signing: Signing::Winding,
        repair: true,
    }
}

#[test]
fn footbones_overlaps_are_fixed_by_winding_numbers() {
    let mesh = data("footbones.ply");
    let pn = agreement(
        &mesh,
        30,
        &SignOptions {
            signing: Signing::Pseudonormal,
            repair: false,
        },
    );
    let wn = agreement(&mesh, 30, &winding());
    eprintln!(
        "footbones: pseudonormal {} wrong ({} clear), winding {} wrong ({} clear), of {}",
        pn.wrong, pn.wrong_clear, wn.wrong, wn.wrong_clear, wn.samples
    );
    assert!(
        pn.wrong_clear > 0,
        "pseudonormals should fail in the overlaps"
    );
    assert_eq!(wn.wrong_clear, 0);
    assert!(
        wn.wrong * 2000 < wn.samples,
        "{} of {}",
        wn.wrong,
        wn.samples
    );
    // Auto sees the overlapping boxes and picks winding numbers.
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(30)).unwrap();
    let (_, stats) = mesh_distance_with(&mesh, &grid, &SignOptions::default()).unwrap();
    assert_eq!(stats.signing, Signing::Winding, "{:?}", stats.auto_reason);
}

fn volume(mesh: &Mesh, resolution: usize, opts: &SignOptions) -> libsdv::Volume<f32> {
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(resolution)).unwrap();
    mesh_distance_with(mesh, &grid, opts).unwrap().0
}

/// Components of the surface after encoding and decoding the whole file.
fn decoded_components(vol: &libsdv::Volume<f32>) -> usize {
    use libsdv::{encode_volume, Budget, Decoder, EncodeOptions};
    let (bytes, _) = encode_volume(vol, &EncodeOptions::default()).unwrap();
    let d = Decoder::open(&bytes)
        .unwrap()
        .decode(Budget::All, 0)
        .unwrap();
    topology(&extract_mesh(&d.volume)).components
}

#[test]
fn open_teapot_agrees_with_brute_force_winding() {
    let mesh = data("teapot_npm.ply");
    let a = agreement(&mesh, 28, &winding());
    eprintln!(
        "teapot: {} wrong ({} clear) of {}",
        a.wrong, a.wrong_clear, a.samples
    );
    assert_eq!(a.wrong_clear, 0);
    assert!(a.wrong * 200 < a.samples, "{} of {}", a.wrong, a.samples);
    // Auto repairs the seams, sees the holes and picks winding numbers.
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(20)).unwrap();
    let (_, stats) = mesh_distance_with(&mesh, &grid, &SignOptions::default()).unwrap();
    assert_eq!(stats.signing, Signing::Winding, "{:?}", stats.auto_reason);
    assert!(stats.repair.unwrap().vertices_merged > 0);
}

#[test]
fn non_manifold_dragon_agrees_with_brute_force_winding() {
    let mesh = data("dragon_vrip_res4.ply.gz");
    let a = agreement(&mesh, 30, &winding());
    eprintln!(
        "dragon: {} wrong ({} clear) of {}",
        a.wrong, a.wrong_clear, a.samples
    );
    assert_eq!(a.wrong_clear, 0);
    assert!(a.wrong * 200 < a.samples, "{} of {}", a.wrong, a.samples);
}

#[test]
fn nested_spheres_keep_the_cavity() {
    let outer = common::icosphere([0.0; 3], 1.0, 3);
    let inner = common::flipped(&common::icosphere([0.05, 0.0, 0.0], 0.5, 3));
    let hollow = common::join(&outer, &inner);
    let a = agreement(&hollow, 26, &winding());
    assert_eq!((a.wrong_clear, a.wrong), (0, 0), "of {}", a.samples);
    let vol = volume(&hollow, 26, &SignOptions::default());
    assert_eq!(topology(&extract_mesh(&vol)).components, 2);
    assert_eq!(decoded_components(&vol), 2);
    // Both outward: a solid ball with a surface inside it (|w| = 2 there), one component.
    let solid = common::join(&outer, &common::flipped(&inner));
    let a = agreement(&solid, 26, &winding());
    assert_eq!(a.wrong, 0);
    let vol = volume(&solid, 26, &SignOptions::default());
    assert_eq!(decoded_components(&vol), 1);
}

#[test]
fn soup_with_duplicated_seams_and_flipped_faces_is_repaired() {
    let clean = common::torus(1.0, 0.35, 40, 20);
    let mut bad = common::soup(&clean);
    for t in bad.triangles.iter_mut().step_by(4) {
        *t = [t[0], t[2], t[1]];
    }
    let mut repaired = bad.clone();
    let r = repair(&mut repaired);
    assert_eq!(
        r.vertices_merged,
        3 * clean.triangles.len() - clean.positions.len()
    );
    assert_eq!(r.faces_reoriented, clean.triangles.len().div_ceil(4));
    let t = topology(&repaired);
    assert!(t.is_watertight());
    assert_eq!(t.genus, Some(1));
    // Auto then finds a clean mesh: pseudonormals, and the same signs as winding numbers.
    let a = agreement_with(&bad, &clean, 26, &SignOptions::default());
    assert_eq!(a.wrong, 0, "of {}", a.samples);
    let a = agreement_with(&bad, &clean, 26, &winding());
    assert_eq!(a.wrong, 0, "of {}", a.samples);
    let vol = volume(&bad, 26, &SignOptions::default());
    assert_eq!(decoded_components(&vol), 1);
    // Without repair, pseudonormals on the flipped soup go wrong.
    let raw = agreement_with(
        &bad,
        &clean,
        26,
        &SignOptions {
            signing: Signing::Pseudonormal,
            repair: false,
        },
    );
    assert!(raw.wrong > 0);
}

#[test]
fn pseudonormal_and_paper_are_unchanged() {
    let mesh = data("bunny_npm.ply");
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(24)).unwrap();
    for m in [SampleSign::Pseudonormal, SampleSign::Paper] {
        let (a, _) = mesh_distance(&mesh, &grid, &DistanceOptions { sign: m }).unwrap();
        let (b, s) = mesh_distance_with(
            &mesh,
            &grid,
            &SignOptions {
                signing: m.into(),
                repair: false,
            },
        )
        .unwrap();
        assert_eq!(a.data, b.data);
        assert_eq!(s.signing, m.into());
    }
    // The clean bunny: auto picks pseudonormals.
    let (_, s) = mesh_distance_with(&mesh, &grid, &SignOptions::default()).unwrap();
    assert_eq!(s.signing, Signing::Pseudonormal, "{:?}", s.auto_reason);
}

#[test]
fn unsigned_sheet_is_a_thin_shell() {
    // A single square sheet, 8 x 8 quads, slightly bent.
    let n = 8u32;
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            positions.push([x, y, 0.1 * (x * 3.0).sin()]);
        }
    }
    let id = |i: u32, j: u32| i + (n + 1) * j;
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let sheet = Mesh {
        positions,
        triangles,
    };
    let opts = SignOptions {
        signing: Signing::Unsigned,
        repair: true,
    };
    let vol = volume(&sheet, 24, &opts);
    assert!(vol.data.iter().all(|&d| d >= 0.0));
    assert!(extract_mesh(&vol).triangles.is_empty());
    let shell = libsdv::surface::extract_mesh_at(&vol, (0.5 * vol.grid.h) as f32);
    let t = topology(&shell);
    assert_eq!((t.components, t.genus), (1, Some(0)), "{t:?}");
}

fn sdv(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sdv"))
        .args(args)
        .output()
        .expect("run sdv");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{args:?}: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

#[test]
fn cli_auto_says_what_it_chose_and_topology_is_reported_per_prefix() {
    let dir = std::env::temp_dir().join(format!("sdv-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let teapot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/teapot_npm.ply");
    let teapot = teapot.to_str().unwrap();
    let file = dir.join("teapot.sdv");
    let file = file.to_str().unwrap();
    let out = sdv(&[
        "encode",
        teapot,
        "-o",
        file,
        "--resolution",
        "24",
        "--verify",
    ]);
    assert!(out.contains("verify        unthresholded: "), "{out}");
    assert!(out.contains("              thresholded:   "), "{out}");
    assert!(
        out.contains("sign          winding (auto: not closed"),
        "{out}"
    );
    assert!(out.contains("repair "), "{out}");
    let info = sdv(&["info", file]);
    assert!(info.contains("sign          winding"), "{info}");
    let topo = sdv(&["info", file, "--topology"]);
    let rows: Vec<&str> = topo.lines().skip(1).collect();
    assert!(rows.len() > 3, "{topo}");
    // The complete file decodes to a closed surface.
    assert!(rows.last().unwrap().contains("0 boundary edges"), "{topo}");
    let mesh_info = sdv(&["info", teapot, "--topology"]);
    assert!(mesh_info.contains("sign auto     winding"), "{mesh_info}");
    let decoded = dir.join("teapot.ply");
    sdv(&["decode", file, "-o", decoded.to_str().unwrap()]);
    let cmp = sdv(&[
        "compare",
        teapot,
        decoded.to_str().unwrap(),
        "--samples",
        "20000",
    ]);
    assert!(
        cmp.contains("topology A") && cmp.contains("topology B"),
        "{cmp}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
