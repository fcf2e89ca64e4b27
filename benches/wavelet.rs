//! Forward and inverse 5/3 lifting (paper V.A) of a quantised sphere distance volume at 256^3
//! and 512^3, every default step.

// criterion_main! defines an undocumented `pub fn main`.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use libsdv::internals::wavelet::{forward, inverse, Layout};
use std::time::{Duration, Instant};

/// Quantised signed distance to a sphere of radius 0.3 n centred in a cube of `n` samples.
fn sphere(n: usize) -> Vec<i32> {
    let c = 0.5 * (n - 1) as f64;
    let mut v = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let d = ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2))
                    .sqrt()
                    - 0.3 * n as f64;
                v.push((d * 64.0).round() as i32);
            }
        }
    }
    v
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("wavelet");
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(4));
    for n in [256, 512] {
        let dims = [n; 3];
        let layout = Layout::new(dims, Layout::default_steps(dims, 2, 8)).unwrap();
        let mut data = sphere(n);
        // Each iteration times one direction and undoes it untimed, so every run sees the
        // same input.
        group.bench_function(format!("forward_{n}"), |b| {
            b.iter_custom(|iters| {
                let mut t = Duration::ZERO;
                for _ in 0..iters {
                    let s = Instant::now();
                    forward(&mut data, &layout);
                    t += s.elapsed();
                    inverse(&mut data, &layout);
                }
                t
            })
        });
        forward(&mut data, &layout);
        group.bench_function(format!("inverse_{n}"), |b| {
            b.iter_custom(|iters| {
                let mut t = Duration::ZERO;
                for _ in 0..iters {
                    let s = Instant::now();
                    inverse(&mut data, &layout);
                    t += s.elapsed();
                    forward(&mut data, &layout);
                }
                t
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
