//! Marching-cubes extraction time on a sphere distance field at 128^3 and 256^3.

// criterion_main! defines an undocumented `pub fn main`.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use libsdv::surface::extract_mesh;
use libsdv::{Grid, Volume};

/// Signed distance to a sphere of radius 0.3 centred in the unit cube, `n` samples per axis.
fn sphere(n: usize) -> Volume<f32> {
    let grid = Grid {
        origin: [0.0; 3],
        h: 1.0 / (n - 1) as f64,
        dims: [n; 3],
    };
    let mut vol = Volume::filled(grid, 0f32);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = grid.position(i, j, k);
                let d = ((p[0] - 0.5).powi(2) + (p[1] - 0.5).powi(2) + (p[2] - 0.5).powi(2)).sqrt()
                    - 0.3;
                vol.set(i, j, k, d as f32);
            }
        }
    }
    vol
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("marching_cubes");
    group.sample_size(10);
    for n in [128, 256] {
        let vol = sphere(n);
        group.bench_function(format!("sphere_{n}"), |b| b.iter(|| extract_mesh(&vol)));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
