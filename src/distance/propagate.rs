//! Closest-point propagation over 26 neighbours (paper IV.A) by raster sweeps, and the sign
//! rules that follow it.

use super::Field;
use crate::progress::{Counter, Progress, Stage};
use crate::{Grid, Result};
use rayon::prelude::*;

/// Calls `f` with the linear index of every 26-neighbour of sample `s` inside the grid.
#[inline]
pub fn for_each_neighbour(grid: &Grid, s: usize, mut f: impl FnMut(usize)) {
    let [nx, ny, nz] = grid.dims;
    let i = s % nx;
    let j = (s / nx) % ny;
    let k = s / (nx * ny);
    let (i0, i1) = (i.saturating_sub(1), (i + 1).min(nx - 1));
    let (j0, j1) = (j.saturating_sub(1), (j + 1).min(ny - 1));
    let (k0, k1) = (k.saturating_sub(1), (k + 1).min(nz - 1));
    for kk in k0..=k1 {
        for jj in j0..=j1 {
            let row = nx * (jj + ny * kk);
            for ii in i0..=i1 {
                let t = ii + row;
                if t != s {
                    f(t);
                }
            }
        }
    }
}

/// Closest points (coordinates and squared distance), features and travelling signs of a run
/// of samples, one array per component so that whole rows are compared at once. The sign is
/// the one that travels with the closest point (0 for none; ambiguous samples carry 0). When
/// signs are not carried (the caller signs every sample afterwards) `sign` is empty, in every
/// run, and nothing reads or writes it.
struct Rows<'a> {
    x: &'a mut [f32],
    y: &'a mut [f32],
    z: &'a mut [f32],
    d2: &'a mut [f32],
    feature: &'a mut [u32],
    sign: &'a mut [i8],
}

/// The same, read-only: the row or plane a step takes from.
#[derive(Clone, Copy)]
struct RowsRef<'a> {
    x: &'a [f32],
    y: &'a [f32],
    z: &'a [f32],
    feature: &'a [u32],
    sign: &'a [i8],
}

impl<'a> Rows<'a> {
    fn len(&self) -> usize {
        self.d2.len()
    }

    /// The samples `r` of this run, mutably.
    fn sub(&mut self, r: std::ops::Range<usize>) -> Rows<'_> {
        Rows {
            x: &mut self.x[r.clone()],
            y: &mut self.y[r.clone()],
            z: &mut self.z[r.clone()],
            d2: &mut self.d2[r.clone()],
            feature: &mut self.feature[r.clone()],
            sign: if self.sign.is_empty() {
                &mut []
            } else {
                &mut self.sign[r]
            },
        }
    }

    /// The samples before `mid` and those from `mid` on, both mutably.
    fn split_mut(self, mid: usize) -> (Rows<'a>, Rows<'a>) {
        let (xa, xb) = self.x.split_at_mut(mid);
        let (ya, yb) = self.y.split_at_mut(mid);
        let (za, zb) = self.z.split_at_mut(mid);
        let (da, db) = self.d2.split_at_mut(mid);
        let (fa, fb) = self.feature.split_at_mut(mid);
        let (sa, sb) = if self.sign.is_empty() {
            (&mut [][..], &mut [][..])
        } else {
            self.sign.split_at_mut(mid)
        };
        let a = Rows {
            x: xa,
            y: ya,
            z: za,
            d2: da,
            feature: fa,
            sign: sa,
        };
        let b = Rows {
            x: xb,
            y: yb,
            z: zb,
            d2: db,
            feature: fb,
            sign: sb,
        };
        (a, b)
    }

    /// The samples before `mid` read-only and those from `mid` on mutably.
    fn split(self, mid: usize) -> (RowsRef<'a>, Rows<'a>) {
        let (a, b) = self.split_mut(mid);
        (a.into_ref(), b)
    }

    /// The samples from `mid` on read-only and those before `mid` mutably.
    fn split_high(self, mid: usize) -> (RowsRef<'a>, Rows<'a>) {
        let (a, b) = self.split_mut(mid);
        (b.into_ref(), a)
    }

    /// The same samples, read-only.
    fn into_ref(self) -> RowsRef<'a> {
        RowsRef {
            x: self.x,
            y: self.y,
            z: self.z,
            feature: self.feature,
            sign: self.sign,
        }
    }
}

impl<'a> RowsRef<'a> {
    fn sub(&self, r: std::ops::Range<usize>) -> RowsRef<'a> {
        RowsRef {
            x: &self.x[r.clone()],
            y: &self.y[r.clone()],
            z: &self.z[r.clone()],
            feature: &self.feature[r.clone()],
            sign: if self.sign.is_empty() {
                &[]
            } else {
                &self.sign[r]
            },
        }
    }
}

/// Every sample `i` of `dst` (at `(qx[i], qy, qz)`) tries the closest point of sample `i` of
/// `src`. Returns the updates.
fn offer_row(dst: &mut Rows, src: RowsRef, qx: &[f32], qy: f32, qz: f32) -> u64 {
    let n = dst.len();
    let signed = !dst.sign.is_empty();
    let (g, ss): (&mut [i8], &[i8]) = if signed {
        (&mut dst.sign[..n], &src.sign[..n])
    } else {
        (&mut [], &[])
    };
    let (x, y, z, d2, f) = (
        &mut dst.x[..n],
        &mut dst.y[..n],
        &mut dst.z[..n],
        &mut dst.d2[..n],
        &mut dst.feature[..n],
    );
    let s = [&src.x[..n], &src.y[..n], &src.z[..n]];
    let (sf, qx) = (&src.feature[..n], &qx[..n]);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the kernels only use instructions this CPU has (AVX2, detected just above);
        // they are the portable kernels compiled for it, with the same results (no fused
        // multiply-add: every product and sum rounds as in the portable code).
        return unsafe {
            if signed {
                offer_avx2::<true>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
            } else {
                offer_avx2::<false>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
            }
        } as u64;
    }
    (if signed {
        offer_portable::<true>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
    } else {
        offer_portable::<false>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
    }) as u64
}

/// [`offer_kernel`] for any x86-64 or other CPU.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn offer_portable<const SIGNS: bool>(
    x: &mut [f32],
    y: &mut [f32],
    z: &mut [f32],
    d2: &mut [f32],
    f: &mut [u32],
    g: &mut [i8],
    s: [&[f32]; 3],
    sf: &[u32],
    ss: &[i8],
    qx: &[f32],
    qy: f32,
    qz: f32,
) -> u32 {
    offer_kernel::<SIGNS>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
}

/// [`offer_kernel`] compiled for AVX2 (eight samples at once instead of four).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
unsafe fn offer_avx2<const SIGNS: bool>(
    x: &mut [f32],
    y: &mut [f32],
    z: &mut [f32],
    d2: &mut [f32],
    f: &mut [u32],
    g: &mut [i8],
    s: [&[f32]; 3],
    sf: &[u32],
    ss: &[i8],
    qx: &[f32],
    qy: f32,
    qz: f32,
) -> u32 {
    offer_kernel::<SIGNS>(x, y, z, d2, f, g, s, sf, ss, qx, qy, qz)
}

/// The body of [`offer_row`], branch-free and with every array a separate argument (so the
/// compiler knows they do not overlap and compares whole rows at once). `SIGNS`: carry the
/// signs `g` from `ss` too (otherwise both are empty).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn offer_kernel<const SIGNS: bool>(
    x: &mut [f32],
    y: &mut [f32],
    z: &mut [f32],
    d2: &mut [f32],
    f: &mut [u32],
    g: &mut [i8],
    [sx, sy, sz]: [&[f32]; 3],
    sf: &[u32],
    ss: &[i8],
    qx: &[f32],
    qy: f32,
    qz: f32,
) -> u32 {
    let n = d2.len();
    let (x, y, z, f) = (&mut x[..n], &mut y[..n], &mut z[..n], &mut f[..n]);
    let (sx, sy, sz, sf, qx) = (&sx[..n], &sy[..n], &sz[..n], &sf[..n], &qx[..n]);
    let blend = |m: u32, a: f32, b: f32| f32::from_bits((a.to_bits() & m) | (b.to_bits() & !m));
    let mut u = 0u32;
    if SIGNS {
        let (g, ss) = (&mut g[..n], &ss[..n]);
        for i in 0..n {
            let (dx, dy, dz) = (qx[i] - sx[i], qy - sy[i], qz - sz[i]);
            let e = dx * dx + dy * dy + dz * dz;
            let m = 0u32.wrapping_sub((e < d2[i]) as u32);
            x[i] = blend(m, sx[i], x[i]);
            y[i] = blend(m, sy[i], y[i]);
            z[i] = blend(m, sz[i], z[i]);
            d2[i] = blend(m, e, d2[i]);
            f[i] = (sf[i] & m) | (f[i] & !m);
            let ms = m as i8 & -((ss[i] != 0) as i8);
            g[i] = (ss[i] & ms) | (g[i] & !ms);
            u += m & 1;
        }
    } else {
        for i in 0..n {
            let (dx, dy, dz) = (qx[i] - sx[i], qy - sy[i], qz - sz[i]);
            let e = dx * dx + dy * dy + dz * dz;
            let m = 0u32.wrapping_sub((e < d2[i]) as u32);
            x[i] = blend(m, sx[i], x[i]);
            y[i] = blend(m, sy[i], y[i]);
            z[i] = blend(m, sz[i], z[i]);
            d2[i] = blend(m, e, d2[i]);
            f[i] = (sf[i] & m) | (f[i] & !m);
            u += m & 1;
        }
    }
    u
}

/// Row `dst` (samples at `qx`, `qy`, `qz`) tries the three samples of row `src` that are its
/// x-neighbours: `i − 1`, `i`, `i + 1`, in that order.
fn offer_three(dst: &mut Rows, src: RowsRef, qx: &[f32], qy: f32, qz: f32) -> u64 {
    let n = dst.len();
    if n < 2 {
        return offer_row(dst, src, qx, qy, qz);
    }
    offer_row(&mut dst.sub(1..n), src.sub(0..n - 1), &qx[1..], qy, qz)
        + offer_row(dst, src, qx, qy, qz)
        + offer_row(&mut dst.sub(0..n - 1), src.sub(1..n), &qx[..n - 1], qy, qz)
}

/// Samples per block of the x sweeps ([`along_x`]).
const BLOCK: usize = 8;

/// The x sweeps of one row (samples at `qx`, `qy`, `qz`): forward, each sample trying the
/// closest point of the one before it, then backward, each trying the one after it (paper
/// IV.A's x-neighbours). `SIGNS`: carry signs too (otherwise `p.sign` is empty).
///
/// The samples go in blocks of [`BLOCK`]: if no sample of a block would take its
/// neighbour's closest point as the row stands ([`any_takes`], all at once), none does in
/// the sweep either (nothing in the block changes), so the block is passed over; otherwise
/// its samples are visited one by one. Returns the updates, and whether the row is settled:
/// the backward sweep changed nothing, so sweeping the row again before anything else
/// changes it would change nothing either (every sample would meet the very closest points
/// it met in the forward sweep).
fn along_x<const SIGNS: bool>(p: &mut Rows, qx: &[f32], qy: f32, qz: f32) -> (u64, bool) {
    let n = p.len();
    let (x, y, z, d2, f) = (
        &mut p.x[..n],
        &mut p.y[..n],
        &mut p.z[..n],
        &mut p.d2[..n],
        &mut p.feature[..n],
    );
    let g: &mut [i8] = if SIGNS { &mut p.sign[..n] } else { &mut [] };
    let qx = &qx[..n];
    // Sample `t` tries the closest point of sample `s`.
    macro_rules! pull {
        ($t:expr, $s:expr) => {{
            let (t, s) = ($t, $s);
            let (cx, cy, cz) = (x[s], y[s], z[s]);
            let (dx, dy, dz) = (qx[t] - cx, qy - cy, qz - cz);
            let e = dx * dx + dy * dy + dz * dz;
            if e < d2[t] {
                (x[t], y[t], z[t]) = (cx, cy, cz);
                d2[t] = e;
                f[t] = f[s];
                if SIGNS && g[s] != 0 {
                    g[t] = g[s];
                }
                1
            } else {
                0
            }
        }};
    }
    let mut forward = 0;
    let mut i = 1;
    while i < n {
        let end = (i + BLOCK).min(n);
        if end - i < BLOCK || any_takes(qx, qy, qz, [x, y, z], d2, i, i - 1) {
            for t in i..end {
                forward += pull!(t, t - 1);
            }
        }
        i = end;
    }
    let mut backward = 0;
    let mut hi = n - 1;
    while hi > 0 {
        let lo = hi.saturating_sub(BLOCK);
        if hi - lo < BLOCK || any_takes(qx, qy, qz, [x, y, z], d2, lo, lo + 1) {
            for t in (lo..hi).rev() {
                backward += pull!(t, t + 1);
            }
        }
        hi = lo;
    }
    (forward + backward, backward == 0)
}

/// Whether any of the [`BLOCK`] samples from `t` (at `qx[t..]`, `qy`, `qz`) is nearer the
/// closest point of its counterpart from `s` than to its own.
#[inline(always)]
fn any_takes(
    qx: &[f32],
    qy: f32,
    qz: f32,
    [x, y, z]: [&[f32]; 3],
    d2: &[f32],
    t: usize,
    s: usize,
) -> bool {
    let at = |a: &[f32], i: usize| -> [f32; BLOCK] { a[i..i + BLOCK].try_into().unwrap() };
    let (q, d) = (at(qx, t), at(d2, t));
    let (cx, cy, cz) = (at(x, s), at(y, s), at(z, s));
    let mut any = false;
    for l in 0..BLOCK {
        let (dx, dy, dz) = (q[l] - cx[l], qy - cy[l], qz - cz[l]);
        any |= dx * dx + dy * dy + dz * dz < d[l];
    }
    any
}

/// Sample positions along each axis.
struct Axes {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
}

/// The in-plane sweeps of plane `k` (paper IV.A, reordered): rows in increasing y, each first
/// trying the three samples of the row before it, then forward and backward along x; then the
/// same in decreasing y. A row whose x sweeps settled it ([`along_x`]) and that took nothing
/// from the row after it is not swept along x again: that would change nothing. Returns the
/// updates.
fn sweep_plane(p: &mut Rows, ax: &Axes, nx: usize, ny: usize, k: usize) -> u64 {
    let z = ax.z[k];
    let mut u = 0;
    let along_x = |p: &mut Rows, j: usize| {
        if p.sign.is_empty() {
            along_x::<false>(p, &ax.x, ax.y[j], z)
        } else {
            along_x::<true>(p, &ax.x, ax.y[j], z)
        }
    };
    let mut settled = Vec::with_capacity(ny);
    for j in 0..ny {
        let mut two = p.sub(j.saturating_sub(1) * nx..(j + 1) * nx);
        let (n, done) = if j > 0 {
            let (src, mut dst) = two.split(nx);
            u += offer_three(&mut dst, src, &ax.x, ax.y[j], z);
            along_x(&mut dst, j)
        } else {
            along_x(&mut two, j)
        };
        u += n;
        settled.push(done);
    }
    for j in (0..ny).rev() {
        let mut two = p.sub(j * nx..(j + 2).min(ny) * nx);
        if j + 1 < ny {
            let (src, mut dst) = two.split_high(nx);
            let took = offer_three(&mut dst, src, &ax.x, ax.y[j], z);
            u += took;
            if took > 0 || !settled[j] {
                u += along_x(&mut dst, j).0;
            }
        } else if !settled[j] {
            u += along_x(&mut two, j).0;
        }
    }
    u
}

/// The z step into rows `j0..` of plane `k` (`cur`) from the adjacent plane `src`: each sample
/// tries the five neighbours there that share a face or an edge with its own neighbour (the
/// four corner ones reach it through the in-plane sweep that follows), row by row.
fn step_z(
    cur: &mut Rows,
    src: RowsRef,
    ax: &Axes,
    nx: usize,
    ny: usize,
    j0: usize,
    k: usize,
) -> u64 {
    let z = ax.z[k];
    let rows = cur.len() / nx;
    let mut u = 0;
    for r in 0..rows {
        let j = j0 + r;
        let mut dst = cur.sub(r * nx..(r + 1) * nx);
        for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
            let from = src.sub(jj * nx..(jj + 1) * nx);
            u += if jj == j {
                offer_three(&mut dst, from, &ax.x, ax.y[j], z)
            } else {
                offer_row(&mut dst, from, &ax.x, ax.y[j], z)
            };
        }
    }
    u
}

/// A copy of one plane, the source of a z step whose plane is being rewritten meanwhile.
struct PlaneCopy {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    feature: Vec<u32>,
    sign: Vec<i8>,
}

impl PlaneCopy {
    fn of(rows: &mut Rows, r: std::ops::Range<usize>) -> PlaneCopy {
        PlaneCopy {
            x: rows.x[r.clone()].to_vec(),
            y: rows.y[r.clone()].to_vec(),
            z: rows.z[r.clone()].to_vec(),
            feature: rows.feature[r.clone()].to_vec(),
            sign: if rows.sign.is_empty() {
                Vec::new()
            } else {
                rows.sign[r].to_vec()
            },
        }
    }

    fn as_ref(&self) -> RowsRef<'_> {
        RowsRef {
            x: &self.x,
            y: &self.y,
            z: &self.z,
            feature: &self.feature,
            sign: &self.sign,
        }
    }
}

/// The z step into plane `k` (`cur`) from an adjacent plane `src`, rows in parallel.
fn step_plane(cur: Rows, src: RowsRef, ax: &Axes, nx: usize, ny: usize, k: usize) -> u64 {
    let rows_per_task = ny.div_ceil(4).max(1);
    let chunk = nx * rows_per_task;
    let mut parts = Vec::with_capacity(4);
    let mut rest = cur;
    while rest.len() > chunk {
        let (a, b) = rest.split_mut(chunk);
        parts.push(a);
        rest = b;
    }
    parts.push(rest);
    parts
        .into_par_iter()
        .enumerate()
        .map(|(c, mut p)| step_z(&mut p, src, ax, nx, ny, c * rows_per_task, k))
        .sum()
}

/// One pass over the planes of `rows` (grid planes `k0..`) in increasing z (`up`) or in
/// decreasing z: each plane first takes from the plane before it (the first one from
/// `before`, when given), then is swept within itself; each plane done is counted in `done`.
/// Returns the updates.
#[allow(clippy::too_many_arguments)]
fn pass(
    rows: &mut Rows,
    k0: usize,
    up: bool,
    before: Option<RowsRef>,
    ax: &Axes,
    nx: usize,
    ny: usize,
    done: &Counter,
) -> Result<u64> {
    let plane = nx * ny;
    let count = rows.len() / plane;
    let mut u = 0;
    for n in 0..count {
        let l = if up { n } else { count - 1 - n };
        if n > 0 {
            let lo = if up { l - 1 } else { l };
            let two = rows.sub(lo * plane..(lo + 2) * plane);
            let (src, cur) = if up {
                two.split(plane)
            } else {
                two.split_high(plane)
            };
            u += step_plane(cur, src, ax, nx, ny, k0 + l);
        } else if let Some(b) = before {
            u += step_plane(rows.sub(l * plane..(l + 1) * plane), b, ax, nx, ny, k0 + l);
        }
        let mut p = rows.sub(l * plane..(l + 1) * plane);
        u += sweep_plane(&mut p, ax, nx, ny, k0 + l);
        done.add(1)?;
    }
    Ok(u)
}

/// Propagates closest points from the zero set already in `field` to every sample (paper
/// IV.A), by raster sweeps instead of the paper's FIFO queue: a sample takes a neighbour's
/// closest point when it is nearer, and with it the neighbour's sign when that has one
/// (ambiguous samples carry none). Every plane gets a pass in increasing z and one in
/// decreasing z ([`pass`]): the lower half of the planes is passed upward while the upper
/// half is passed downward, then each half the other way, starting from a copy of the
/// neighbouring half's boundary plane. The two halves run on two threads; the result does
/// not depend on the thread count. Returns the number of closest-point updates.
pub fn propagate(field: &mut Field) -> u64 {
    propagate_with(field, Progress::NONE).expect("no progress, no cancel")
}

/// [`propagate`] reporting each plane swept to `progress`, which can cancel it (the field is
/// then left part done).
pub fn propagate_with(field: &mut Field, progress: Progress<'_>) -> Result<u64> {
    sweep(field, true, progress)
}

/// [`propagate`] for closest points only: `field.sign` and `field.amb` are left as they are,
/// for callers that sign every sample afterwards. Closest points, distances, features and
/// the update count are exactly [`propagate`]'s.
pub fn propagate_closest(field: &mut Field) -> u64 {
    propagate_closest_with(field, Progress::NONE).expect("no progress, no cancel")
}

/// [`propagate_closest`] reporting to `progress` as [`propagate_with`] does.
pub fn propagate_closest_with(field: &mut Field, progress: Progress<'_>) -> Result<u64> {
    sweep(field, false, progress)
}

/// [`propagate`], carrying signs or not; every plane is swept twice, and each sweep of a
/// plane is reported.
fn sweep(field: &mut Field, signs: bool, progress: Progress<'_>) -> Result<u64> {
    let grid = field.grid;
    let [nx, ny, nz] = grid.dims;
    if grid.is_empty() {
        return Ok(0);
    }
    let done = &progress.counter(Stage::Distance, 2 * nz as u64);
    let (o, h) = (grid.origin, grid.h);
    let line = |n: usize, a: usize| {
        (0..n)
            .map(|i| (o[a] + h * i as f64) as f32)
            .collect::<Vec<_>>()
    };
    let ax = Axes {
        x: line(nx, 0),
        y: line(ny, 1),
        z: line(nz, 2),
    };
    // Samples not reached yet offer their closest point at infinity, which nothing takes.
    let [x, y, z] = &mut field.cp;
    let all = Rows {
        x,
        y,
        z,
        d2: &mut field.d2,
        feature: &mut field.feature,
        sign: if signs { &mut field.sign } else { &mut [] },
    };
    let plane = nx * ny;
    let m = nz / 2;
    let (mut lo, mut hi) = all.split_mut(m * plane);
    let updates = if m == 0 {
        // One plane: its two sweeps are one.
        let u = pass(&mut hi, 0, true, None, &ax, nx, ny, done)?;
        done.add(1)?;
        u
    } else {
        let (a, b) = rayon::join(
            || pass(&mut lo, 0, true, None, &ax, nx, ny, done),
            || pass(&mut hi, m, false, None, &ax, nx, ny, done),
        );
        let (a, b) = (a?, b?);
        let top_of_lo = PlaneCopy::of(&mut lo, (m - 1) * plane..m * plane);
        let bottom_of_hi = PlaneCopy::of(&mut hi, 0..plane);
        let (c, d) = rayon::join(
            || {
                let top = Some(top_of_lo.as_ref());
                pass(&mut hi, m, true, top, &ax, nx, ny, done)
            },
            || {
                let bottom = Some(bottom_of_hi.as_ref());
                pass(&mut lo, 0, false, bottom, &ax, nx, ny, done)
            },
        );
        a + b + c? + d?
    };
    // A sample never reached (no zero set) keeps its infinite closest point. An ambiguous
    // sample stays so only if no sign reached it.
    if signs {
        for (a, &s) in field.amb.iter_mut().zip(&field.sign) {
            *a = *a && s == 0;
        }
    }
    Ok(updates)
}

/// Gives every sample still without a sign (ambiguous zero-set samples, and samples whose
/// closest point came only from those) the majority sign of its signed 26-neighbours, in waves
/// until none is left (paper IV.C). Returns how many samples were resolved this way.
pub fn resolve_signs(field: &mut Field) -> usize {
    let grid = field.grid;
    let mut open: Vec<usize> = (0..grid.len())
        .filter(|&s| field.amb[s] || field.sign[s] == 0)
        .collect();
    for &s in &open {
        field.sign[s] = 0;
        field.amb[s] = false;
    }
    let total = open.len();
    while !open.is_empty() {
        let mut decided = Vec::new();
        let mut still = Vec::new();
        for &s in &open {
            let mut votes = 0i32;
            let mut any = false;
            for_each_neighbour(&grid, s, |t| {
                let v = field.sign[t];
                if v != 0 {
                    votes += v as i32;
                    any = true;
                }
            });
            if any {
                decided.push((s, if votes < 0 { -1 } else { 1 }));
            } else {
                still.push(s);
            }
        }
        if decided.is_empty() {
            // No signed sample anywhere: the whole grid is on one side.
            for &s in &still {
                field.sign[s] = 1;
            }
            break;
        }
        for (s, v) in decided {
            field.sign[s] = v;
        }
        open = still;
    }
    total
}

/// Signs every sample outside the zero set `band` by region: the samples outside the band fall
/// into 26-connected regions that never cross the surface (a 26-neighbour step that crosses it
/// has both ends in the band), so each region takes the majority sign of the band samples it
/// touches (each band sample counted once per region sample next to it). Far samples thus
/// never inherit a sign through a closest point from across the surface. Regions are found as
/// x-runs joined by union-find over the neighbouring rows. Returns the number of samples
/// signed this way.
pub fn sign_regions(field: &mut Field, band: &[u32]) -> usize {
    let grid = field.grid;
    let [nx, ny, nz] = grid.dims;
    let n = grid.len();
    let mut in_band = vec![false; n];
    for &s in band {
        in_band[s as usize] = true;
    }
    // Maximal runs of non-band samples along x, row by row: `runs[row_start[r]..row_start[r + 1]]`
    // as (first i, one past the last i).
    let rows = ny * nz;
    let mut row_start = Vec::with_capacity(rows + 1);
    let mut runs: Vec<(u32, u32)> = Vec::new();
    for r in 0..rows {
        row_start.push(runs.len() as u32);
        let row = &in_band[r * nx..(r + 1) * nx];
        let mut i = 0;
        while i < nx {
            if row[i] {
                i += 1;
                continue;
            }
            let a = i;
            while i < nx && !row[i] {
                i += 1;
            }
            runs.push((a as u32, i as u32));
        }
    }
    row_start.push(runs.len() as u32);
    let row_runs = |r: usize| row_start[r] as usize..row_start[r + 1] as usize;

    // Join runs of the earlier neighbouring rows whose samples are 26-adjacent.
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    for k in 0..nz {
        for j in 0..ny {
            let r = j + ny * k;
            let mut earlier = [usize::MAX; 4];
            if j > 0 {
                earlier[0] = r - 1;
            }
            if k > 0 {
                let below = r - ny;
                earlier[1] = below;
                if j > 0 {
                    earlier[2] = below - 1;
                }
                if j + 1 < ny {
                    earlier[3] = below + 1;
                }
            }
            for &q in earlier.iter().filter(|&&q| q != usize::MAX) {
                let (mut a, b) = (row_runs(q).start, row_runs(q).end);
                for u in row_runs(r) {
                    let (lo, hi) = runs[u];
                    // Runs of row q that end before `lo - 1` cannot touch this one or later ones.
                    while a < b && runs[a].1 < lo {
                        a += 1;
                    }
                    let mut v = a;
                    while v < b && runs[v].0 <= hi {
                        union(&mut parent, u as u32, v as u32);
                        v += 1;
                    }
                }
            }
        }
    }
    let root: Vec<u32> = (0..runs.len() as u32)
        .map(|u| find(&mut parent, u))
        .collect();

    // Votes: each band sample adds its sign once per non-band 26-neighbour.
    let run_of = |t: usize| -> usize {
        let (i, r) = (t % nx, t / nx);
        let rr = row_runs(r);
        let at = runs[rr.clone()].partition_point(|&(_, e)| e as usize <= i);
        rr.start + at
    };
    // Each thread counts the votes of its share of the band; the sums are exact in any order.
    let share = band.len().div_ceil(rayon::current_num_threads()).max(1);
    let sign = &field.sign;
    let votes = band
        .par_chunks(share)
        .map(|part| {
            let mut votes = vec![0i64; runs.len()];
            for &b in part {
                let b = b as usize;
                let v = sign[b] as i64;
                if v == 0 {
                    continue;
                }
                for_each_neighbour(&grid, b, |t| {
                    if !in_band[t] {
                        votes[root[run_of(t)] as usize] += v;
                    }
                });
            }
            votes
        })
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
            a
        })
        .unwrap_or_else(|| vec![0; runs.len()]);
    field
        .sign
        .par_chunks_mut(nx)
        .enumerate()
        .map(|(r, row)| {
            let mut signed = 0;
            for u in row_runs(r) {
                let (a, e) = runs[u];
                let v = if votes[root[u] as usize] < 0 { -1 } else { 1 };
                row[a as usize..e as usize].fill(v);
                signed += (e - a) as usize;
            }
            signed
        })
        .sum()
}

/// Union-find root of `u`, halving the path.
fn find(parent: &mut [u32], mut u: u32) -> u32 {
    while parent[u as usize] != u {
        let g = parent[parent[u as usize] as usize];
        parent[u as usize] = g;
        u = g;
    }
    u
}

/// Joins the sets of `u` and `v` under the smaller root (deterministic).
fn union(parent: &mut [u32], u: u32, v: u32) {
    let (a, b) = (find(parent, u), find(parent, v));
    if a != b {
        let (lo, hi) = (a.min(b), a.max(b));
        parent[hi as usize] = lo;
    }
}
