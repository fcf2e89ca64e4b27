//! Decoder-side estimate of the details a prefix leaves unknown (spec/SDV.md §13.8a,
//! informative; DESIGN.md, "Wavelet").
//!
//! A prefix says of every coefficient still insignificant only that its magnitude is below a
//! bound; the reconstruction of §13.8 takes 0. A signed distance is smooth away from its
//! kinks, so while the inverse transform runs, each such detail coefficient of a step is
//! instead estimated from the low half of its line as it is at that moment: the difference
//! between a four-point (cubic) and the two-point (linear) interpolation of the odd sample,
//! with the two second differences limited to the smaller one of the same sign (zero where
//! they disagree, at a kink), and clamped to half the bound. A complete payload leaves no
//! bound, so it decodes exactly as §13.8. The estimates run inside the lifting's own passes
//! over the data ([`super::lifting::inverse_into_estimated`]).

/// The clamp of every subband `j < S` after `passes` complete passes of a payload whose
/// top plane is `top_plane`, with the BAND weights `weights`: an insignificant coefficient
/// of weight `w` is known to have `|c| < 2^(n − w)`, `n` the plane of the last complete
/// sorting pass (`top_plane + 1` before the first), and is estimated within
/// `±(2^(n − w − 1) − 1)`; 0 (no estimate) where that is 0.
pub fn bounds(top_plane: u8, passes: usize, weights: &[u8]) -> Vec<i32> {
    let n = top_plane as i64 + 1 - passes.div_ceil(2) as i64;
    weights
        .iter()
        .map(|&w| {
            let e = n - w as i64 - 1;
            if e > 0 {
                ((1i64 << e.min(31)) - 1) as i32
            } else {
                0
            }
        })
        .collect()
}

/// Low-half entry holding even sample `2k` of a line of `n` samples, by whole-sample
/// symmetric extension (period `2(n − 1)`).
#[inline]
fn even_at(k: i64, n: usize) -> usize {
    let period = 2 * (n as i64 - 1);
    let mut m = (2 * k).rem_euclid(period);
    if m > n as i64 - 1 {
        m = period - m;
    }
    m as usize / 2
}

/// The estimate of a detail entry from the four even samples around it (module docs),
/// kept where `old` is not 0. In 32-bit arithmetic, wrapping as the lifting does: exact for
/// samples within ±2^28, which bounds every valid file's (spec/SDV.md §13.1).
#[inline(always)]
fn estimate(old: i32, p: i32, q: i32, r: i32, s: i32, bound: i32) -> i32 {
    let left = p.wrapping_sub(q.wrapping_mul(2)).wrapping_add(r);
    let right = q.wrapping_sub(r.wrapping_mul(2)).wrapping_add(s);
    let small = if left.wrapping_abs() < right.wrapping_abs() {
        left
    } else {
        right
    };
    let curve = if (left ^ right) >= 0 { small } else { 0 };
    // Cubic minus linear at the odd sample is −(left + right)/16: −curve/8, rounded to
    // nearest with halves away from zero.
    let v = curve.wrapping_abs().wrapping_add(4) >> 3;
    let v = if curve > 0 { v.wrapping_neg() } else { v }.clamp(-bound, bound);
    if old == 0 {
        v
    } else {
        old
    }
}

/// One line along x: `lo` its low half, `hi` its high half.
pub(super) fn fill_line(lo: &[i32], hi: &mut [i32], bound: i32) {
    let n = lo.len() + hi.len();
    if n < 2 || bound <= 0 {
        return;
    }
    let e = |k: i64| lo[even_at(k, n)];
    let edge = |i: usize, d: &mut i32| {
        let k = i as i64;
        *d = estimate(*d, e(k - 1), e(k), e(k + 1), e(k + 2), bound);
    };
    // Inside, the four samples are lo[i − 1 ..= i + 2].
    let inner = lo.len().saturating_sub(2).min(hi.len());
    for (i, d) in hi.iter_mut().enumerate() {
        if i == 0 || i >= inner {
            edge(i, d);
        }
    }
    if inner > 1 {
        for (d, w) in hi[1..inner].iter_mut().zip(lo.windows(4)) {
            *d = estimate(*d, w[0], w[1], w[2], w[3], bound);
        }
    }
}

/// Lines across rows: `rows[k]` holds sample `k` of every line (one per column).
pub(super) fn fill_rows(rows: &mut [&mut [i32]], bound: i32) {
    let n = rows.len();
    if n < 2 || bound <= 0 {
        return;
    }
    let (lo, hi) = rows.split_at_mut(n.div_ceil(2));
    for (i, d) in hi.iter_mut().enumerate() {
        let k = i as i64;
        let [p, q, r, s] = [k - 1, k, k + 1, k + 2].map(|k| &*lo[even_at(k, n)]);
        for ((((v, &p), &q), &r), &s) in d.iter_mut().zip(p).zip(q).zip(r).zip(s) {
            *v = estimate(*v, p, q, r, s, bound);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wavelet::lifting::{self, forward, inverse};
    use crate::wavelet::Layout;

    fn layout(dims: [usize; 3]) -> Layout {
        Layout::new(dims, Layout::default_steps(dims, 2, 9)).unwrap()
    }

    /// A smooth field: 64 × the distance to a sphere of radius 9 cells.
    fn sphere(dims: [usize; 3]) -> Vec<i32> {
        let mut v = Vec::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let d = ((x as f64 - 12.3).powi(2)
                        + (y as f64 - 10.6).powi(2)
                        + (z as f64 - 11.2).powi(2))
                    .sqrt();
                    v.push((64.0 * (d - 9.0)).round() as i32);
                }
            }
        }
        v
    }

    #[test]
    fn bounds_follow_the_last_complete_sorting_pass() {
        // Top plane 9; after 3 passes the sorting passes of planes 9 and 8 are complete.
        assert_eq!(bounds(9, 3, &[0, 2, 7, 8]), vec![127, 31, 0, 0]);
        assert_eq!(bounds(9, 0, &[0]), vec![511]);
        assert!(bounds(9, 20, &[0, 1]).iter().all(|&b| b == 0));
    }

    #[test]
    fn no_bound_is_the_plain_inverse() {
        let dims = [17, 14, 12];
        let l = layout(dims);
        let mut c = sphere(dims);
        forward(&mut c, &l);
        for level in 0..=l.len() / 3 {
            let want = lifting::inverse_into(c.clone(), &l, level);
            let got = lifting::inverse_into_estimated(c.clone(), &l, level, &vec![0; l.len()]);
            assert_eq!(got, want, "level {level}");
        }
    }

    #[test]
    fn estimates_stay_within_the_bound_and_leave_known_values() {
        // A convex line: low half 10·k², high half unknown but for one known entry.
        for n in [2, 3, 4, 11, 12] {
            let ns = n / 2 + n % 2;
            let lo: Vec<i32> = (0..ns as i32).map(|k| 10 * k * k).collect();
            let mut hi = vec![0; n / 2];
            if hi.len() > 1 {
                hi[1] = 7;
            }
            let want_known = hi.clone();
            fill_line(&lo, &mut hi, 2);
            // The same lines side by side as rows: one column per line.
            let mut rows: Vec<Vec<i32>> =
                lo.iter().chain(&want_known).map(|&v| vec![v; 3]).collect();
            let mut refs: Vec<&mut [i32]> = rows.iter_mut().map(|r| r.as_mut_slice()).collect();
            fill_rows(&mut refs, 2);
            for (i, &v) in hi.iter().enumerate() {
                if want_known[i] != 0 {
                    assert_eq!(v, want_known[i], "n {n}: a known entry changed");
                } else if i >= 1 && i + 2 < ns {
                    // Second differences of 10·k² are 20: −20/8 rounds to −3, clamped to −2.
                    assert_eq!(v, -2, "n {n}, entry {i}");
                } else {
                    // At the ends the mirror may make a kink: no estimate, or a bounded one.
                    assert!(v.abs() <= 2, "n {n}, entry {i}: {v}");
                }
                assert!(
                    rows[ns + i].iter().all(|&r| r == v),
                    "n {n}: rows differ from lines"
                );
            }
        }
    }

    #[test]
    fn a_smooth_field_is_closer_with_estimates() {
        let dims = [24, 22, 23];
        let l = layout(dims);
        let want = sphere(dims);
        let mut c = want.clone();
        forward(&mut c, &l);
        // Keep only the low-pass block and the coarser subbands (as a prefix would).
        for j in 0..6 {
            let r = l.subband(j);
            for z in r.start[2]..r.start[2] + r.size[2] {
                for y in r.start[1]..r.start[1] + r.size[1] {
                    for x in r.start[0]..r.start[0] + r.size[0] {
                        c[x + dims[0] * (y + dims[1] * z)] = 0;
                    }
                }
            }
        }
        let err = |v: &[i32]| -> f64 {
            v.iter()
                .zip(&want)
                .map(|(&a, &b)| ((a - b) as f64).powi(2))
                .sum::<f64>()
        };
        let mut plain = c.clone();
        inverse(&mut plain, &l);
        let mut bound = vec![0; l.len()];
        bound[..6].fill(1 << 12);
        let (est, _) = lifting::inverse_into_estimated(c, &l, 0, &bound);
        let (e0, e1) = (err(&plain), err(&est));
        assert!(
            e1 < 0.7 * e0,
            "squared error {e1} with estimates, {e0} without"
        );
    }
}
