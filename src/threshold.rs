//! Distance-based thresholding (paper V.B; DESIGN.md, "Thresholding").
//!
//! Each coefficient of subband `j` is the weight of one synthesis basis function. Its support
//! in the full-resolution volume is a box: on the step axis the 5-tap synthesis high-pass `g`
//! (half-width 2 at the scale of step `j`), on every axis then widened by the 3-tap synthesis
//! low-pass `h` (half-width 1) once per earlier — finer, later undone — step on that axis.
//! Each such step doubles the scale, so a half-width `w` becomes `2w + 1`: with `n_a` earlier
//! steps on axis `a`, the half-width is `3·2^{n_a} − 1` on the step axis and `2^{n_a} − 1` on
//! the others (in full-resolution samples). Outside that box the coefficient changes no
//! reconstructed sample, bit for bit, even with the integer lifting's floors; at the volume's
//! faces the symmetric extension folds the box inwards, so clipping it is exact.
//!
//! The basis function's centre is the sample the coefficient replaced: for local position `p`
//! the odd sample `2p + 1` of the block on the step axis and `p` on the others, each block
//! coordinate scaled by `2^{n_a}`.

use crate::volume::Volume;
use crate::wavelet::layout::{Layout, Region};

/// Which coefficients [`threshold`] zeroes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThresholdMode {
    /// The paper's test: zero a coefficient when `|d(centre)| > r·h`, `r` the radius of the
    /// sphere bounding its support ([`support_radius`]).
    Sphere,
    /// The sphere test, then the paper's optional exact test on the survivors: also zero a
    /// coefficient when no sample of its support box is in the zero set, a sample `s` being in
    /// the zero set when `|d(s)| ≤ √3·h` (the band of paper IV.C) or one of its six
    /// neighbours has the other sign (`d < 0` against `d ≥ 0`). Keeps a subset of
    /// [`ThresholdMode::Sphere`]'s coefficients (the box test alone is not nested: a box may
    /// reach a zero-set sample while `|d(centre)|` is up to `(r + √3)·h`), and reconstructs
    /// every zero-set sample exactly as Sphere mode does, since the extra coefficients it
    /// drops touch none.
    Support,
    /// Keep everything.
    None,
}

/// What [`threshold`] kept.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ThresholdStats {
    /// Per subband: nonzero coefficients after thresholding, and all its coefficients.
    pub per_subband: Vec<(usize, usize)>,
    /// Nonzero subband coefficients plus every low-pass coefficient (always kept).
    pub kept: usize,
    /// Every coefficient.
    pub total: usize,
}

/// Half-widths per axis, in full-resolution samples, of the support of subband `j`'s basis
/// functions (see the module documentation).
pub fn support_half_widths(layout: &Layout, j: usize) -> [usize; 3] {
    let n = layout.steps_before(j);
    let a = layout.steps[j].axis;
    [0, 1, 2].map(|b| {
        if b == a {
            3 * (1usize << n[b]) - 1
        } else {
            (1usize << n[b]) - 1
        }
    })
}

/// Radius, in full-resolution samples, of the sphere around the centre that bounds the
/// support of subband `j`'s basis functions (half the box's diagonal). Times `h` for world
/// units.
pub fn support_radius(layout: &Layout, j: usize) -> f64 {
    let w = support_half_widths(layout, j);
    w.iter().map(|&v| (v * v) as f64).sum::<f64>().sqrt()
}

/// The full-resolution sample at the centre of the basis function of the coefficient at local
/// position `p` of subband `j`.
pub fn centre(layout: &Layout, j: usize, p: [usize; 3]) -> [usize; 3] {
    let n = layout.steps_before(j);
    let a = layout.steps[j].axis;
    [0, 1, 2].map(|b| {
        let block = if b == a { 2 * p[b] + 1 } else { p[b] };
        block << n[b]
    })
}

/// The support box of the coefficient at local position `p` of subband `j`, clipped to the
/// volume, in full-resolution samples.
pub fn support_box(layout: &Layout, j: usize, p: [usize; 3]) -> Region {
    let c = centre(layout, j, p);
    let w = support_half_widths(layout, j);
    let mut start = [0; 3];
    let mut size = [0; 3];
    for a in 0..3 {
        start[a] = c[a].saturating_sub(w[a]);
        let end = (c[a] + w[a] + 1).min(layout.dims[a]);
        size[a] = end - start[a];
    }
    Region { start, size }
}

/// Counts of zero-set samples over boxes in O(1): a 3-D summed-area table.
struct ZeroSetCounts {
    dims: [usize; 3],
    sum: Vec<u32>,
}

impl ZeroSetCounts {
    fn new(dist: &Volume<f32>) -> ZeroSetCounts {
        let [nx, ny, nz] = dist.grid.dims;
        let band = 3f64.sqrt() * dist.grid.h;
        let d = |i: usize, j: usize, k: usize| dist.data[i + nx * (j + ny * k)];
        let (sx, sy) = (nx + 1, (nx + 1) * (ny + 1));
        let mut sum = vec![0u32; sy * (nz + 1)];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let v = d(i, j, k);
                    let neg = v < 0.0;
                    let mut z = (v as f64).abs() <= band;
                    let mut other = |a: usize, b: usize, c: usize| z |= (d(a, b, c) < 0.0) != neg;
                    if i > 0 {
                        other(i - 1, j, k);
                    }
                    if i + 1 < nx {
                        other(i + 1, j, k);
                    }
                    if j > 0 {
                        other(i, j - 1, k);
                    }
                    if j + 1 < ny {
                        other(i, j + 1, k);
                    }
                    if k > 0 {
                        other(i, j, k - 1);
                    }
                    if k + 1 < nz {
                        other(i, j, k + 1);
                    }
                    sum[(i + 1) + sx * (j + 1) + sy * (k + 1)] = z as u32;
                }
            }
        }
        // Prefix sums along x, then y, then z.
        for k in 1..=nz {
            for j in 1..=ny {
                for i in 1..=nx {
                    let at = i + sx * j + sy * k;
                    sum[at] += sum[at - 1];
                }
            }
        }
        for k in 1..=nz {
            for j in 1..=ny {
                for i in 1..=nx {
                    let at = i + sx * j + sy * k;
                    sum[at] += sum[at - sx];
                }
            }
        }
        for k in 1..=nz {
            for j in 1..=ny {
                for i in 1..=nx {
                    let at = i + sx * j + sy * k;
                    sum[at] += sum[at - sy];
                }
            }
        }
        ZeroSetCounts {
            dims: dist.grid.dims,
            sum,
        }
    }

    /// Zero-set samples in `r` (inside the volume).
    fn count(&self, r: Region) -> u32 {
        let (sx, sy) = (self.dims[0] + 1, (self.dims[0] + 1) * (self.dims[1] + 1));
        let lo = r.start;
        let hi = [0, 1, 2].map(|a| r.start[a] + r.size[a]);
        let s = |x: usize, y: usize, z: usize| self.sum[x + sx * y + sy * z];
        // Inclusion–exclusion; the true count is non-negative, so wrapping sums are exact.
        s(hi[0], hi[1], hi[2])
            .wrapping_sub(s(lo[0], hi[1], hi[2]))
            .wrapping_sub(s(hi[0], lo[1], hi[2]))
            .wrapping_sub(s(hi[0], hi[1], lo[2]))
            .wrapping_add(s(lo[0], lo[1], hi[2]))
            .wrapping_add(s(lo[0], hi[1], lo[2]))
            .wrapping_add(s(hi[0], lo[1], lo[2]))
            .wrapping_sub(s(lo[0], lo[1], lo[2]))
    }
}

/// Zeroes, in place, the subband coefficients whose basis functions do not reach the surface
/// of the distance volume `dist` (paper V.B), by `mode`. The low-pass block is always kept.
///
/// # Panics
/// If `coeffs` or `dist` does not have `layout.dims` samples.
pub fn threshold(
    coeffs: &mut [i32],
    layout: &Layout,
    dist: &Volume<f32>,
    mode: ThresholdMode,
) -> ThresholdStats {
    let dims = layout.dims;
    let [nx, ny, _] = dims;
    let total = dims[0] * dims[1] * dims[2];
    assert!(
        coeffs.len() == total && dist.grid.dims == dims && dist.data.len() == total,
        "threshold: coefficients and distances must both have the layout's {dims:?} samples"
    );
    let counts = (mode == ThresholdMode::Support).then(|| ZeroSetCounts::new(dist));
    let h = dist.grid.h;
    let mut per_subband = Vec::with_capacity(layout.len());
    let mut kept = layout.lowpass().len();
    for j in 0..layout.len() {
        let band = layout.subband(j);
        let radius = support_radius(layout, j) * h;
        let mut nonzero = 0;
        for z in 0..band.size[2] {
            for y in 0..band.size[1] {
                for x in 0..band.size[0] {
                    let at =
                        band.start[0] + x + nx * (band.start[1] + y + ny * (band.start[2] + z));
                    if coeffs[at] == 0 {
                        continue;
                    }
                    let p = [x, y, z];
                    let keep = match mode {
                        ThresholdMode::None => true,
                        ThresholdMode::Sphere | ThresholdMode::Support => {
                            let c = centre(layout, j, p);
                            let d = dist.data[c[0] + nx * (c[1] + ny * c[2])] as f64;
                            d.abs() <= radius
                                && match &counts {
                                    Some(t) => t.count(support_box(layout, j, p)) > 0,
                                    None => true,
                                }
                        }
                    };
                    if keep {
                        nonzero += 1;
                    } else {
                        coeffs[at] = 0;
                    }
                }
            }
        }
        per_subband.push((nonzero, band.len()));
        kept += nonzero;
    }
    ThresholdStats {
        per_subband,
        kept,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Grid;
    use crate::wavelet::{dequantize, forward, inverse, inverse_to, quantize};

    fn layout_for(dims: [usize; 3]) -> Layout {
        Layout::new(dims, Layout::default_steps(dims, 2, 8)).unwrap()
    }

    /// The exact signed distance to a sphere of radius `r` (world units) centred at `c`
    /// (in samples), cell width `h`.
    fn sphere(dims: [usize; 3], h: f64, c: [f64; 3], r: f64) -> Volume<f32> {
        let grid = Grid {
            origin: [0.0; 3],
            h,
            dims,
        };
        let mut v = Volume::filled(grid, 0.0f32);
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let p = [i as f64 - c[0], j as f64 - c[1], k as f64 - c[2]];
                    let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() * h - r;
                    v.set(i, j, k, d as f32);
                }
            }
        }
        v
    }

    /// An impulse in one coefficient reconstructs to exactly its support box, around its
    /// centre.
    #[test]
    fn impulse_support_is_the_box() {
        let dims = [61, 70, 66];
        let layout = layout_for(dims);
        assert!(layout.len() >= 12);
        for j in 0..layout.len() {
            let band = layout.subband(j);
            let p = band.size.map(|s| s / 2);
            let mut c = vec![0i32; dims[0] * dims[1] * dims[2]];
            let at = band.start[0]
                + p[0]
                + dims[0] * (band.start[1] + p[1] + dims[1] * (band.start[2] + p[2]));
            c[at] = 1 << 24;
            inverse(&mut c, &layout);
            let mut lo = dims;
            let mut hi = [0; 3];
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        if c[x + dims[0] * (y + dims[1] * z)] != 0 {
                            for (a, v) in [x, y, z].into_iter().enumerate() {
                                lo[a] = lo[a].min(v);
                                hi[a] = hi[a].max(v);
                            }
                        }
                    }
                }
            }
            let b = support_box(&layout, j, p);
            let ctr = centre(&layout, j, p);
            let w = support_half_widths(&layout, j);
            for a in 0..3 {
                assert_eq!(lo[a], b.start[a], "subband {j} axis {a}");
                assert_eq!(hi[a] + 1, b.start[a] + b.size[a], "subband {j} axis {a}");
                if ctr[a] >= w[a] && ctr[a] + w[a] < dims[a] {
                    // Unclipped: symmetric about the centre.
                    assert_eq!(ctr[a] - lo[a], hi[a] - ctr[a], "subband {j} axis {a}");
                }
            }
            // The largest response sits at the centre.
            let (mut best, mut arg) = (0, [0; 3]);
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let v = c[x + dims[0] * (y + dims[1] * z)].abs();
                        if v > best {
                            best = v;
                            arg = [x, y, z];
                        }
                    }
                }
            }
            assert_eq!(arg, ctr, "subband {j}");
        }
    }

    #[test]
    fn radii_grow_with_the_level() {
        let layout = Layout::new([64, 64, 64], 9).unwrap();
        assert_eq!(support_half_widths(&layout, 0), [2, 0, 0]);
        assert_eq!(support_half_widths(&layout, 1), [1, 2, 0]);
        assert_eq!(support_half_widths(&layout, 3), [5, 1, 1]);
        assert_eq!(support_half_widths(&layout, 8), [7, 7, 11]);
        assert!((support_radius(&layout, 0) - 2.0).abs() < 1e-12);
        assert!((support_radius(&layout, 3) - 27f64.sqrt()).abs() < 1e-12);
        assert_eq!(centre(&layout, 0, [3, 4, 5]), [7, 4, 5]);
        assert_eq!(centre(&layout, 4, [3, 4, 5]), [12, 18, 10]);
    }

    struct Run {
        stats: ThresholdStats,
        coeffs: Vec<i32>,
    }

    fn run(dist: &Volume<f32>, q: f64, mode: ThresholdMode) -> (Layout, Vec<i32>, Run) {
        let layout = layout_for(dist.grid.dims);
        let mut c = quantize(&dist.data, q);
        forward(&mut c, &layout);
        let full = c.clone();
        let stats = threshold(&mut c, &layout, dist, mode);
        (layout, full, Run { stats, coeffs: c })
    }

    #[test]
    fn sphere_keeps_the_surface_and_drops_the_far_field() {
        let dims = [48, 56, 52];
        let h = 0.25;
        let dist = sphere(dims, h, [23.2, 27.9, 25.6], 16.3 * h);
        let q = h / 256.0;
        let (layout, full, sph) = run(&dist, q, ThresholdMode::Sphere);
        let (_, _, sup) = run(&dist, q, ThresholdMode::Support);
        let (_, _, none) = run(&dist, q, ThresholdMode::None);
        assert_eq!(none.coeffs, full);
        let lowpass = layout.lowpass();
        let nonzero = full.iter().filter(|&&v| v != 0).count();
        let low_nonzero = (0..lowpass.size[2])
            .flat_map(|z| (0..lowpass.size[1]).map(move |y| (y, z)))
            .flat_map(|(y, z)| (0..lowpass.size[0]).map(move |x| x + dims[0] * (y + dims[1] * z)))
            .filter(|&i| full[i] != 0)
            .count();
        assert_eq!(none.stats.kept, nonzero - low_nonzero + lowpass.len());
        assert_eq!(none.stats.total, full.len());

        let mut far_nonzero = 0;
        for j in 0..layout.len() {
            let band = layout.subband(j);
            let r = support_radius(&layout, j) * h;
            for z in 0..band.size[2] {
                for y in 0..band.size[1] {
                    for x in 0..band.size[0] {
                        let at = band.start[0]
                            + x
                            + dims[0] * (band.start[1] + y + dims[1] * (band.start[2] + z));
                        let c = centre(&layout, j, [x, y, z]);
                        let d = dist.get(c[0], c[1], c[2]).abs() as f64;
                        if d <= r {
                            assert_eq!(sph.coeffs[at], full[at], "near coefficient changed");
                        } else {
                            assert_eq!(sph.coeffs[at], 0);
                            far_nonzero += (full[at] != 0) as usize;
                        }
                        // Support keeps a subset of what Sphere keeps, unchanged.
                        assert!(sup.coeffs[at] == 0 || sup.coeffs[at] == sph.coeffs[at]);
                    }
                }
            }
        }
        assert!(far_nonzero > 1000, "{far_nonzero}");
        assert!(sup.stats.kept < sph.stats.kept && sph.stats.kept < none.stats.kept);
        let kept: usize = sph.stats.per_subband.iter().map(|s| s.0).sum();
        assert_eq!(kept + lowpass.len(), sph.stats.kept);

        // Reconstruction error near the surface.
        for (name, r) in [("sphere", &sph), ("support", &sup)] {
            let (v, _) = inverse_to(&r.coeffs, &layout, 0);
            let back = dequantize(&v, q);
            let mut worst: f64 = 0.0;
            for (a, b) in dist.data.iter().zip(&back) {
                if (a.abs() as f64) < h {
                    worst = worst.max((a - b).abs() as f64);
                }
            }
            eprintln!("{name}: worst change near the surface {:.4} h", worst / h);
            // Measured: 0.013 h for both modes.
            assert!(worst < 0.05 * h, "{name}: worst change {:.4} h", worst / h);
        }
    }

    /// Under Support mode, what the sphere test keeps and the box test drops never touches
    /// the zero set, so zero-set samples reconstruct exactly as under Sphere mode.
    #[test]
    fn support_mode_leaves_zero_set_samples_as_sphere_mode() {
        let dims = [40, 33, 37];
        let h = 1.0;
        let dist = sphere(dims, h, [19.5, 16.2, 17.9], 11.4);
        let q = 1.0 / 128.0;
        let (layout, _, sph) = run(&dist, q, ThresholdMode::Sphere);
        let (_, _, sup) = run(&dist, q, ThresholdMode::Support);
        let (a, _) = inverse_to(&sph.coeffs, &layout, 0);
        let (b, _) = inverse_to(&sup.coeffs, &layout, 0);
        let band = 3f64.sqrt() * h;
        let mut checked = 0;
        let mut differ = 0;
        for i in 0..a.len() {
            if (dist.data[i].abs() as f64) <= band {
                assert_eq!(a[i], b[i], "zero-set sample {i}");
                checked += 1;
            } else {
                differ += (a[i] != b[i]) as usize;
            }
        }
        assert!(checked > 1000 && differ > 0, "{checked} {differ}");
    }

    /// Figures for the report: `cargo test --release --lib report_figures -- --ignored
    /// --nocapture`.
    #[test]
    #[ignore]
    fn report_figures() {
        use std::time::Instant;
        let dims = [100, 210, 175];
        let h = 0.01;
        let q = h / 256.0;
        let mut fields = vec![(
            "sphere r=45h",
            sphere(dims, h, [49.5, 104.5, 87.0], 45.0 * h),
        )];
        // A torus around the x axis, radii 60h and 22h.
        let mut torus = fields[0].1.clone();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let (x, y, z) = (i as f64 - 49.5, j as f64 - 104.5, k as f64 - 87.0);
                    let ring = (y * y + z * z).sqrt() - 60.0;
                    torus.set(i, j, k, (((ring * ring + x * x).sqrt() - 22.0) * h) as f32);
                }
            }
        }
        fields.push(("torus 60h/22h", torus));
        let layout = layout_for(dims);
        eprintln!("dims {dims:?}, {} steps", layout.len());
        for (name, dist) in &fields {
            let c0 = quantize(&dist.data, q);
            let mut c = c0.clone();
            let t = Instant::now();
            forward(&mut c, &layout);
            let t_fwd = t.elapsed();
            let full = c.clone();
            let nz = full.iter().filter(|&&v| v != 0).count();
            eprintln!(
                "{name}: nonzero before threshold {:.4}",
                nz as f64 / c.len() as f64
            );
            for mode in [ThresholdMode::Sphere, ThresholdMode::Support] {
                let mut c = full.clone();
                let t = Instant::now();
                let st = threshold(&mut c, &layout, dist, mode);
                let t_thr = t.elapsed();
                let t = Instant::now();
                let (v, _) = inverse_to(&c, &layout, 0);
                let t_inv = t.elapsed();
                let back = dequantize(&v, q);
                let mut worst: f64 = 0.0;
                for (a, b) in dist.data.iter().zip(&back) {
                    if (a.abs() as f64) < h {
                        worst = worst.max((a - b).abs() as f64);
                    }
                }
                eprintln!(
                    "  {mode:?}: kept {} of {} = {:.4}; threshold {:.0} ms; worst |dd| at |d|<h \
                     {:.4} h",
                    st.kept,
                    st.total,
                    st.kept as f64 / st.total as f64,
                    t_thr.as_secs_f64() * 1e3,
                    worst / h
                );
                eprintln!("  inverse_to(0) {:.0} ms", t_inv.as_secs_f64() * 1e3);
                assert!(st.kept * 10 < st.total && worst < 0.25 * h);
            }
            let t = Instant::now();
            let (_, e) = inverse_to(&full, &layout, 2);
            eprintln!(
                "  forward {:.0} ms; inverse_to(2) {:?} {:.0} ms",
                t_fwd.as_secs_f64() * 1e3,
                e,
                t.elapsed().as_secs_f64() * 1e3
            );
        }
    }
}
