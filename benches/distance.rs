//! Distance-transform speed (paper IV) on a built-in bunny at several resolutions.

// criterion_main! defines an undocumented `pub fn main`.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use libsdv::Grid;
use libsdv::Sizing;
use libsdv::{mesh_distance, DistanceOptions};

fn bench(c: &mut Criterion) {
    let bytes = include_bytes!("../tests/data/bunny_npm.ply");
    let mesh = libsdv::mesh::read_bytes("bunny_npm.ply", bytes).unwrap();
    let (lo, hi) = mesh.bounds().unwrap();
    let mut group = c.benchmark_group("distance");
    group.sample_size(10);
    for n in [64, 128] {
        let grid = Grid::around(lo, hi, Sizing::Resolution(n)).unwrap();
        group.bench_function(format!("bunny_{n}"), |b| {
            b.iter(|| mesh_distance(&mesh, &grid, &DistanceOptions::default()).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
