//! The distance transform against brute-force exact distances (paper IV).

mod common;

use libsdv::distance::{exact, mesh_distance, DistanceOptions, SignMethod};
use libsdv::volume::Sizing;
use libsdv::{Grid, Mesh};

struct Errors {
    mean_abs_cells: f64,
    max_abs_cells: f64,
    wrong_signs: usize,
    samples: usize,
}

fn errors(mesh: &Mesh, resolution: usize, sign: SignMethod) -> Errors {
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
    for sign in [SignMethod::Pseudonormal, SignMethod::Paper] {
        let e = errors(&mesh, 24, sign);
        assert!(
            e.mean_abs_cells < 0.05,
            "{sign:?}: mean {}",
            e.mean_abs_cells
        );
        assert!(e.max_abs_cells < 1.0, "{sign:?}: max {}", e.max_abs_cells);
        if sign == SignMethod::Pseudonormal {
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
    let e = errors(&mesh, 28, SignMethod::Pseudonormal);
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
