//! The coder (paper VI, spec/SDV.md §13): SPIHT with the arithmetic back end and the
//! distance prediction, on the thresholded coefficients of a sphere distance volume at 128^3
//! and 192^3 (quantisation 1/64 cell, surface weights, every default step): encoding the whole
//! payload, decoding all of it, and decoding its first quarter.

// criterion_main! defines an undocumented `pub fn main`.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use libsdv::internals::codec::transform;
use libsdv::internals::coder::{decode, encode, scale, CoderOptions};
use libsdv::internals::wavelet::Layout;
use libsdv::Entropy;
use libsdv::ThresholdMode;
use libsdv::Weighting;
use libsdv::{Grid, Volume};
use std::time::Duration;

/// Signed distance to a sphere of radius 0.3 n centred in a cube of `n` samples of cell 1/n.
fn sphere(n: usize) -> Volume<f32> {
    let h = 1.0 / n as f64;
    let c = 0.5 * (n - 1) as f64;
    let mut data = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let r = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2))
                    .sqrt();
                data.push(((r - 0.3 * n as f64) * h) as f32);
            }
        }
    }
    Volume {
        grid: Grid {
            origin: [0.0; 3],
            h,
            dims: [n; 3],
        },
        data,
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("coder");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(4));
    for n in [128, 192] {
        let vol = sphere(n);
        let dims = vol.grid.dims;
        let layout = Layout::new(dims, Layout::default_steps(dims, 2, 8)).unwrap();
        let q = vol.grid.h / 64.0;
        let (coeffs, _) = transform(&vol, &layout, q, ThresholdMode::Sphere);
        let opts = CoderOptions {
            entropy: Entropy::Arithmetic,
            weights: Weighting::Surface.shifts(&layout),
            max_bytes: None,
            scale: scale(vol.grid.h, q),
        };
        group.bench_function(format!("encode_{n}"), |b| {
            b.iter(|| encode(&coeffs, &layout, &opts).unwrap())
        });
        let full = encode(&coeffs, &layout, &opts).unwrap();
        let ends = full.ends();
        let run = |bytes: usize| {
            decode(
                &full.payload[..bytes],
                &ends,
                &layout,
                full.top_plane,
                &opts.weights,
                opts.scale,
                Entropy::Arithmetic,
                None,
            )
            .unwrap()
        };
        group.bench_function(format!("decode_{n}"), |b| {
            b.iter(|| run(full.payload.len()))
        });
        group.bench_function(format!("decode_quarter_{n}"), |b| {
            b.iter(|| run(full.payload.len() / 4))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
