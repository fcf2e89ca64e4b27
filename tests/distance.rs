//! The distance transform against brute-force exact distances (paper IV).

mod common;

use libsdv::internals::distance::exact;
use libsdv::Sizing;
use libsdv::{mesh_distance, DistanceOptions, SampleSign};
use libsdv::{Grid, Mesh};

struct Errors {
    mean_abs_cells: f64,
    max_abs_cells: f64,
    wrong_signs: usize,
    samples: usize,
}

fn errors(mesh: &Mesh, resolution: usize, sign: SampleSign) -> Errors {
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(resolution)).unwrap();
    let (got, _) = mesh_distance(mesh, &grid, &DistanceOptions { sign }).unwrap();
    let want = exact::brute_force(mesh, &grid);
    let mut sum = 0.0;
    let mut max = 0.0f64;
    let mut wrong = 0;
    for (&g, &w) in got.data.iter().zip(&want.data) {
        let e = (g.abs() - w.abs()).abs() as f64 / grid.h;
        sum += e;
        max = max.max(e);
        // A sign is only meaningful away from the surface itself.
        if (g < 0.0) != (w < 0.0) && w.abs() as f64 > 1e-6 * grid.h {
            wrong += 1;
        }
    }
    Errors {
        mean_abs_cells: sum / got.data.len() as f64,
        max_abs_cells: max,
        wrong_signs: wrong,
        samples: got.data.len(),
    }
}

#[test]
fn sphere_distances_match_brute_force() {
    let mesh = common::icosphere([0.1, -0.2, 0.05], 1.0, 3);
    for sign in [SampleSign::Pseudonormal, SampleSign::Paper] {
        let e = errors(&mesh, 24, sign);
        assert!(
            e.mean_abs_cells < 0.05,
            "{sign:?}: mean {}",
            e.mean_abs_cells
        );
        assert!(e.max_abs_cells < 1.0, "{sign:?}: max {}", e.max_abs_cells);
        if sign == SampleSign::Pseudonormal {
            assert_eq!(e.wrong_signs, 0, "of {}", e.samples);
        } else {
            // The paper copies signs along with closest points, so a sample that took a closest
            // point from across the surface keeps the wrong sign; it stays rare.
            assert!(
                e.wrong_signs * 200 < e.samples,
                "{} of {}",
                e.wrong_signs,
                e.samples
            );
        }
    }
}

#[test]
fn torus_distances_match_brute_force() {
    let mesh = common::torus(1.0, 0.35, 48, 24);
    let e = errors(&mesh, 28, SampleSign::Pseudonormal);
    assert!(e.mean_abs_cells < 0.05, "mean {}", e.mean_abs_cells);
    assert_eq!(e.wrong_signs, 0);
}

#[test]
fn inward_wound_mesh_is_flipped_to_negative_inside() {
    let mesh = common::flipped(&common::icosphere([0.0; 3], 1.0, 2));
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, Sizing::Resolution(20)).unwrap();
    let (vol, stats) = mesh_distance(&mesh, &grid, &DistanceOptions::default()).unwrap();
    assert!(stats.flipped);
    let c = grid.dims.map(|n| n / 2);
    assert!(vol.get(c[0], c[1], c[2]) < -0.5);
    assert!(vol.get(0, 0, 0) > 0.0);
}

fn data(name: &str) -> Mesh {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    libsdv::mesh::read(&path).unwrap()
}

/// Closed manifold real meshes: the bunny, the genus-2 "eight", the cow.
#[test]
fn real_closed_meshes_match_brute_force() {
    for (name, res) in [
        ("bunny_npm.ply", 26),
        ("eight_cgal.off", 26),
        ("spot_triangulated.obj", 20),
    ] {
        let mesh = data(name);
        let e = errors(&mesh, res, SampleSign::Pseudonormal);
        eprintln!(
            "{name}: mean {:.4} cells, max {:.3} cells, {} wrong signs of {}",
            e.mean_abs_cells, e.max_abs_cells, e.wrong_signs, e.samples
        );
        assert!(e.mean_abs_cells < 0.05, "{name}: mean {}", e.mean_abs_cells);
        assert_eq!(e.wrong_signs, 0, "{name}");
        let p = errors(&mesh, res, SampleSign::Paper);
        eprintln!(
            "{name} (paper signs): {} wrong of {}",
            p.wrong_signs, p.samples
        );
        assert!(p.mean_abs_cells < 0.05);
        assert!(p.wrong_signs * 100 < p.samples, "{name}: {}", p.wrong_signs);
    }
}

/// The 26 foot bones: every component is closed and outward, but where two bones overlap a
/// sample inside one can lie nearest to the other's outside, so the nearest-feature sign (of
/// any kind) is wrong there; winding numbers fix it (`tests/robust.rs`). It stays rare.
#[test]
fn overlapping_components_are_rarely_wrong() {
    let mesh = data("footbones.ply");
    let e = errors(&mesh, 30, SampleSign::Pseudonormal);
    eprintln!(
        "footbones: mean {:.4} cells, {} wrong of {}",
        e.mean_abs_cells, e.wrong_signs, e.samples
    );
    assert!(e.mean_abs_cells < 0.05);
    assert!(
        e.wrong_signs * 500 < e.samples,
        "{} of {}",
        e.wrong_signs,
        e.samples
    );
}

/// The sweeps split the planes into two halves run on two threads (IV.A reordered): the
/// volume must be the same bits on one thread, and on grids of one, two and three planes.
#[test]
fn transform_does_not_depend_on_the_thread_count() {
    let mesh = data("bunny_npm.ply");
    let (lo, hi) = mesh.bounds().unwrap();
    let run = |threads: usize, grid: &Grid| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| mesh_distance(&mesh, grid, &DistanceOptions::default()).unwrap())
            .0
    };
    let grid = Grid::around(lo, hi, Sizing::Resolution(40)).unwrap();
    let one = run(1, &grid);
    let three = run(3, &grid);
    assert!(one
        .data
        .iter()
        .zip(&three.data)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    for nz in 1..=3 {
        let mut thin = grid;
        thin.dims[2] = nz;
        thin.origin[2] = 0.5 * (lo[2] + hi[2]);
        let a = run(1, &thin);
        let b = run(2, &thin);
        assert!(a
            .data
            .iter()
            .zip(&b.data)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        // The plane through the middle of the bunny has samples inside it.
        assert!(a.data.iter().any(|&d| d < 0.0), "{nz} planes");
    }
}
