//! Reversible integer LeGall 5/3 lifting (paper V.A, eq. 4–7; DESIGN.md, "Wavelet").
//!
//! One step on a line `x` of `n ≥ 2` samples:
//!
//! * predict `d[i] = x[2i+1] − ⌊(x[2i] + x[2i+2]) / 2⌋`, `i < ⌊n/2⌋`;
//! * update `s[i] = x[2i] + ⌊(d[i−1] + d[i] + 2) / 4⌋`, `i < ⌈n/2⌉`;
//!
//! with whole-sample symmetric extension (`x[−1] = x[1]`, `x[n] = x[n−2]`, hence `d[−1] = d[0]`
//! and, for odd `n`, `d[⌊n/2⌋] = d[⌊n/2⌋−1]`). `s` goes to the low half `[0, ⌈n/2⌉)` of the
//! line, `d` to the high half. Floors are exact (sums in `i64`, arithmetic shifts), so the
//! inverse undoes the step bit for bit on every platform. Within the bound of
//! [`super::quantize`] nothing overflows; outside it the arithmetic wraps (still exactly
//! invertible, never a panic).
//!
//! The low-pass filter has DC gain 1 (a constant line stays that constant) and reproduces
//! linear ramps: the low-pass block after `3·level` steps is, sample for sample, a smoothed
//! version of the input on the grid of cell `h·2^level` with the same origin — coarse sample
//! `i` sits at full-resolution sample `i·2^level` (the even samples are kept at every step) —
//! and its values are on the scale of the input (quantised distances, not distances per
//! coarse cell).

use rayon::prelude::*;

use super::layout::{Layout, Step};

/// `⌊(a + b) / 2⌋`, exact for all `i32`.
#[inline]
fn half(a: i32, b: i32) -> i32 {
    ((a as i64 + b as i64) >> 1) as i32
}

/// `⌊(a + b + 2) / 4⌋`, exact for all `i32`.
#[inline]
fn quarter(a: i32, b: i32) -> i32 {
    ((a as i64 + b as i64 + 2) >> 2) as i32
}

/// One forward step on the line `x` (`n = x.len() ≥ 2`), written deinterleaved to `out`
/// (low half then high half).
///
/// # Panics
/// If `x.len() < 2` or `out.len() != x.len()`.
pub fn forward_line(x: &[i32], out: &mut [i32]) {
    let n = x.len();
    assert!(n >= 2 && out.len() == n, "lifting line of {n} samples");
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let (s, d) = out.split_at_mut(ns);
    for i in 0..nd {
        let r = if 2 * i + 2 < n {
            x[2 * i + 2]
        } else {
            x[n - 2]
        };
        d[i] = x[2 * i + 1].wrapping_sub(half(x[2 * i], r));
    }
    for i in 0..ns {
        let dl = d[i.saturating_sub(1)];
        let dr = d[i.min(nd - 1)];
        s[i] = x[2 * i].wrapping_add(quarter(dl, dr));
    }
}

/// Undoes [`forward_line`]: `c` holds the low half then the high half; `out` gets the line.
///
/// # Panics
/// If `c.len() < 2` or `out.len() != c.len()`.
pub fn inverse_line(c: &[i32], out: &mut [i32]) {
    let n = c.len();
    assert!(n >= 2 && out.len() == n, "lifting line of {n} samples");
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let (s, d) = c.split_at(ns);
    for i in 0..ns {
        let dl = d[i.saturating_sub(1)];
        let dr = d[i.min(nd - 1)];
        out[2 * i] = s[i].wrapping_sub(quarter(dl, dr));
    }
    for i in 0..nd {
        let r = if 2 * i + 2 < n {
            out[2 * i + 2]
        } else {
            out[n - 2]
        };
        out[2 * i + 1] = d[i].wrapping_add(half(out[2 * i], r));
    }
}

/// A set of `w` parallel lines of `n` samples inside a buffer: sample `k` of lane `l` is at
/// `first + k·stride + l·lane`.
#[derive(Clone, Copy)]
struct Lines {
    first: usize,
    stride: usize,
    n: usize,
    lane: usize,
    w: usize,
}

impl Lines {
    #[inline]
    fn at(&self, k: usize, l: usize) -> usize {
        self.first + k * self.stride + l * self.lane
    }
}

/// Forward step on every lane of `v` in `data`; `scratch` (≥ `n·w`) holds the result row by
/// row (`[k][l]`) before it is written back.
fn forward_lines(data: &mut [i32], v: Lines, scratch: &mut [i32]) {
    let (n, w) = (v.n, v.w);
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let (s, d) = scratch[..n * w].split_at_mut(ns * w);
    for i in 0..nd {
        let r = if 2 * i + 2 < n { 2 * i + 2 } else { n - 2 };
        for l in 0..w {
            let p = half(data[v.at(2 * i, l)], data[v.at(r, l)]);
            d[i * w + l] = data[v.at(2 * i + 1, l)].wrapping_sub(p);
        }
    }
    for i in 0..ns {
        let il = i.saturating_sub(1);
        let ir = i.min(nd - 1);
        for l in 0..w {
            let u = quarter(d[il * w + l], d[ir * w + l]);
            s[i * w + l] = data[v.at(2 * i, l)].wrapping_add(u);
        }
    }
    for k in 0..n {
        for l in 0..w {
            data[v.at(k, l)] = scratch[k * w + l];
        }
    }
}

/// Undoes [`forward_lines`].
fn inverse_lines(data: &mut [i32], v: Lines, scratch: &mut [i32]) {
    let (n, w) = (v.n, v.w);
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let x = &mut scratch[..n * w];
    for i in 0..ns {
        let il = i.saturating_sub(1);
        let ir = i.min(nd - 1);
        for l in 0..w {
            let u = quarter(data[v.at(ns + il, l)], data[v.at(ns + ir, l)]);
            x[2 * i * w + l] = data[v.at(i, l)].wrapping_sub(u);
        }
    }
    for i in 0..nd {
        let r = if 2 * i + 2 < n { 2 * i + 2 } else { n - 2 };
        for l in 0..w {
            let p = half(x[2 * i * w + l], x[r * w + l]);
            x[(2 * i + 1) * w + l] = data[v.at(ns + i, l)].wrapping_add(p);
        }
    }
    for k in 0..n {
        for l in 0..w {
            data[v.at(k, l)] = x[k * w + l];
        }
    }
}

/// Applies one step (forward or inverse) to the block `step.extent` of a dense x-fastest
/// buffer of `dims` samples. x and y steps run in parallel over z-planes (one scratch per
/// task); z steps run over y-rows with one scratch.
fn apply_step(data: &mut [i32], dims: [usize; 3], step: Step, inverse: bool) {
    let [nx, ny, _] = dims;
    let [ex, ey, ez] = step.extent;
    let kernel = if inverse {
        inverse_lines
    } else {
        forward_lines
    };
    let plane = nx * ny;
    if ex == 0 || ey == 0 || ez == 0 {
        return;
    }
    match step.axis {
        0 | 1 => {
            let v = if step.axis == 0 {
                Lines {
                    first: 0,
                    stride: 1,
                    n: ex,
                    lane: nx,
                    w: ey,
                }
            } else {
                Lines {
                    first: 0,
                    stride: nx,
                    n: ey,
                    lane: 1,
                    w: ex,
                }
            };
            data[..plane * ez]
                .par_chunks_mut(plane)
                .for_each_init(|| vec![0i32; ex * ey], |scratch, p| kernel(p, v, scratch));
        }
        _ => {
            let mut scratch = vec![0i32; ex * ez];
            for y in 0..ey {
                let v = Lines {
                    first: y * nx,
                    stride: plane,
                    n: ez,
                    lane: 1,
                    w: ex,
                };
                kernel(data, v, &mut scratch);
            }
        }
    }
}

fn check_len(len: usize, dims: [usize; 3]) {
    assert_eq!(
        len,
        dims[0] * dims[1] * dims[2],
        "coefficient buffer does not match the layout's {dims:?} samples"
    );
}

/// The forward transform (paper V.A): every step of `layout` in order, in place on a dense
/// x-fastest buffer of `layout.dims` samples. Subband `j` ends where [`Layout::subband`] says.
///
/// # Panics
/// If `coeffs.len()` is not the number of samples of `layout.dims`.
pub fn forward(coeffs: &mut [i32], layout: &Layout) {
    check_len(coeffs.len(), layout.dims);
    for &step in &layout.steps {
        apply_step(coeffs, layout.dims, step, false);
    }
}

/// The full inverse transform, in place: undoes every step of `layout`, last first.
///
/// # Panics
/// If `coeffs.len()` is not the number of samples of `layout.dims`.
pub fn inverse(coeffs: &mut [i32], layout: &Layout) {
    check_len(coeffs.len(), layout.dims);
    for &step in layout.steps.iter().rev() {
        apply_step(coeffs, layout.dims, step, true);
    }
}

/// Inverse transform to resolution `level` (DESIGN.md: a decoder may stop after any multiple
/// of three steps): undoes the steps from the last down to step `3·level` and returns the
/// low-pass block after `3·level` steps as a dense x-fastest volume with its extent
/// `layout.extent_after(3·level)`. Level 0 is full resolution. The coarse volume samples a
/// grid of cell `h·2^level` with the full grid's origin (coarse sample `i` sits at full
/// sample `i·2^level`), on the scale of the input (DC gain 1). Only the coarse block is
/// copied and transformed.
///
/// # Panics
/// If `coeffs.len()` does not match `layout.dims` or `3·level > layout.len()`.
pub fn inverse_to(coeffs: &[i32], layout: &Layout, level: usize) -> (Vec<i32>, [usize; 3]) {
    check_len(coeffs.len(), layout.dims);
    let first = level
        .checked_mul(3)
        .filter(|&f| f <= layout.len())
        .unwrap_or_else(|| panic!("level {level} is beyond the {} steps", layout.len()));
    let e = layout.extent_after(first);
    let [nx, ny, _] = layout.dims;
    let mut out = Vec::with_capacity(e[0] * e[1] * e[2]);
    for z in 0..e[2] {
        for y in 0..e[1] {
            let at = nx * (y + ny * z);
            out.extend_from_slice(&coeffs[at..at + e[0]]);
        }
    }
    for &step in layout.steps[first..].iter().rev() {
        apply_step(&mut out, e, step, true);
    }
    (out, e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wavelet::quantize::{MAX_COEFF, MAX_QUANT};
    use proptest::prelude::*;

    fn layout_for(dims: [usize; 3]) -> Layout {
        Layout::new(dims, Layout::default_steps(dims, 2, 8)).unwrap()
    }

    proptest! {
        #[test]
        fn line_round_trip(x in (2usize..=40).prop_flat_map(|n| {
            proptest::collection::vec(-MAX_QUANT..=MAX_QUANT, n)
        })) {
            let mut c = vec![0; x.len()];
            forward_line(&x, &mut c);
            let mut back = vec![0; x.len()];
            inverse_line(&c, &mut back);
            prop_assert_eq!(back, x);
        }

        #[test]
        fn volume_round_trip(
            dims in [2usize..24, 2usize..24, 2usize..24],
            seed in any::<u64>(),
        ) {
            let layout = layout_for(dims);
            let n = dims[0] * dims[1] * dims[2];
            let mut rng = seed | 1;
            let x: Vec<i32> = (0..n)
                .map(|_| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    (rng % (2 * MAX_QUANT as u64 + 1)) as i32 - MAX_QUANT
                })
                .collect();
            let mut c = x.clone();
            forward(&mut c, &layout);
            prop_assert!(c.iter().all(|v| v.abs() < MAX_COEFF));
            let (back, e) = inverse_to(&c, &layout, 0);
            prop_assert_eq!(e, dims);
            prop_assert_eq!(&back, &x);
            inverse(&mut c, &layout);
            prop_assert_eq!(c, x);
        }
    }

    #[test]
    fn line_lengths_every_parity() {
        // A short known example: n = 5, x = [1, 4, 2, 8, 5].
        let mut c = [0; 5];
        forward_line(&[1, 4, 2, 8, 5], &mut c);
        // d0 = 4 - floor(3/2) = 3, d1 = 8 - floor(7/2) = 5;
        // s0 = 1 + floor((3+3+2)/4) = 3, s1 = 2 + floor((3+5+2)/4) = 4,
        // s2 = 5 + floor((5+5+2)/4) = 8.
        assert_eq!(c, [3, 4, 8, 3, 5]);
        // Floor, not truncation, for negatives: d0 = -4 - floor(-3/2) = -2.
        let mut c = [0; 2];
        forward_line(&[-1, -4], &mut c);
        // x[2] mirrors to x[0]: d0 = -4 - floor(-2/2) = -3; s0 = -1 + floor(-4/4) = -2.
        assert_eq!(c, [-2, -3]);
    }

    /// Each axis's step agrees with [`forward_line`] applied to every line of the block.
    #[test]
    fn steps_match_the_line_transform() {
        let dims = [7, 6, 5];
        let layout = Layout::new(dims, 6).unwrap();
        let n = dims[0] * dims[1] * dims[2];
        let x: Vec<i32> = (0..n as i32).map(|i| (i * 7919) % 1013 - 500).collect();
        let mut fast = x.clone();
        let mut slow = x.clone();
        for &step in &layout.steps {
            apply_step(&mut fast, dims, step, false);
            let e = step.extent;
            let a = step.axis;
            let stride = [1, dims[0], dims[0] * dims[1]][a];
            let mut others = e;
            others[a] = 1;
            for k in 0..others[2] {
                for j in 0..others[1] {
                    for i in 0..others[0] {
                        let base = i + dims[0] * (j + dims[1] * k);
                        let line: Vec<i32> = (0..e[a]).map(|t| slow[base + t * stride]).collect();
                        let mut out = vec![0; e[a]];
                        forward_line(&line, &mut out);
                        for t in 0..e[a] {
                            slow[base + t * stride] = out[t];
                        }
                    }
                }
            }
            assert_eq!(fast, slow, "{step:?}");
        }
    }

    /// 5/3 predicts linear functions exactly: away from the boundary every high-pass
    /// coefficient of an integer ramp is zero, at every level.
    #[test]
    fn ramp_has_zero_interior_details() {
        let dims = [40, 37, 44];
        let layout = layout_for(dims);
        let mut c = Vec::new();
        for z in 0..dims[2] as i32 {
            for y in 0..dims[1] as i32 {
                for x in 0..dims[0] as i32 {
                    c.push(3 * x - 5 * y + 2 * z + 7);
                }
            }
        }
        forward(&mut c, &layout);
        let mut interior = 0;
        for j in 0..layout.len() {
            let r = layout.subband(j);
            let before = layout.steps_before(j);
            for z in 0..r.size[2] {
                for y in 0..r.size[1] {
                    for x in 0..r.size[0] {
                        let p = [x, y, z];
                        // Analysis support half-widths: 3·2^n − 2 on the step axis, 2^{n+1} − 2
                        // on the others.
                        let inside = (0..3).all(|a| {
                            let n = before[a];
                            let (centre, w) = if a == layout.steps[j].axis {
                                ((2 * p[a] + 1) << n, 3 * (1 << n) - 2)
                            } else {
                                (p[a] << n, (2 << n) - 2)
                            };
                            centre >= w && centre + w < dims[a]
                        });
                        if inside {
                            interior += 1;
                            let i = r.start[0]
                                + x
                                + dims[0] * (r.start[1] + y + dims[1] * (r.start[2] + z));
                            assert_eq!(c[i], 0, "subband {j} at {p:?}");
                        }
                    }
                }
            }
        }
        assert!(interior > 10_000, "{interior}");
    }

    /// DC gain 1: a constant volume stays that constant at every level; a smooth field's
    /// coarse volume approximates the field subsampled by 2^level.
    #[test]
    fn coarse_levels_are_subsampled_fields() {
        let dims = [45, 52, 38];
        let layout = layout_for(dims);
        let mut c = vec![12345; dims[0] * dims[1] * dims[2]];
        forward(&mut c, &layout);
        for level in 0..=layout.len() / 3 {
            let (v, _) = inverse_to(&c, &layout, level);
            assert!(v.iter().all(|&s| s == 12345), "level {level}");
        }
        let f = |x: f64, y: f64, z: f64| {
            10000.0 * ((x / 14.0).sin() + (y / 17.0).cos() + (z / 11.0 + 0.3).sin())
        };
        let mut c = Vec::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    c.push(f(x as f64, y as f64, z as f64).round() as i32);
                }
            }
        }
        forward(&mut c, &layout);
        for level in 1..=2 {
            let (v, e) = inverse_to(&c, &layout, level);
            let s = (1 << level) as f64;
            let mut worst: f64 = 0.0;
            for z in 0..e[2] {
                for y in 0..e[1] {
                    for x in 0..e[0] {
                        let want = f(x as f64 * s, y as f64 * s, z as f64 * s);
                        let got = v[x + e[0] * (y + e[1] * z)] as f64;
                        worst = worst.max((got - want).abs());
                    }
                }
            }
            // The amplitude is 30000; the 5/3 low-pass smooths the curvature a little
            // (at level 2 the wavelength 2π·11 ≈ 69 is 17 coarse cells).
            assert!(
                worst < 0.02 * 30000.0 * level as f64,
                "level {level}: {worst}"
            );
        }
    }

    /// The bound of `quantize`: worst-case alternating inputs at ±MAX_QUANT stay below
    /// MAX_COEFF after a deep transform.
    #[test]
    fn extreme_inputs_stay_in_bound() {
        let dims = [64, 64, 64];
        let layout = layout_for(dims);
        for pattern in 0..4 {
            let mut c = Vec::new();
            for z in 0..64 {
                for y in 0..64 {
                    for x in 0..64usize {
                        let s = match pattern {
                            0 => (x + y + z) % 2 == 0,
                            1 => (x / 2 + y / 2 + z / 2) % 2 == 0,
                            2 => ((x * 7 + y * 3 + z * 5) >> 2) % 3 == 0,
                            _ => (x % 4 == 1) ^ (y % 4 == 2) ^ (z % 8 < 3),
                        };
                        c.push(if s { MAX_QUANT } else { -MAX_QUANT });
                    }
                }
            }
            let x = c.clone();
            forward(&mut c, &layout);
            let m = c.iter().map(|v| v.abs()).max().unwrap();
            assert!(m < MAX_COEFF, "pattern {pattern}: {m}");
            inverse(&mut c, &layout);
            assert_eq!(c, x);
        }
    }
}
