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

use super::estimate;
use super::layout::{Layout, Step};
use crate::progress::{Progress, Stage};
use crate::Result;

/// `⌊(a + b) / 2⌋`, exact for all `i32` (no widening: `a = 2a' + r`, `b = 2b' + s` give
/// `a' + b' + (r & s)`), so the compiler can keep eight or sixteen lanes per vector.
#[inline]
fn half(a: i32, b: i32) -> i32 {
    (a >> 1) + (b >> 1) + (a & b & 1)
}

/// `⌊(a + b + 2) / 4⌋`, exact for all `i32` (by the remainders modulo 4, as [`half`]).
#[inline]
fn quarter(a: i32, b: i32) -> i32 {
    (a >> 2) + (b >> 2) + (((a & 3) + (b & 3) + 2) >> 2)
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
    // Predictions with both neighbours inside the line: 2i + 2 < n.
    let m = (n - 1) / 2;
    let (s, d) = out.split_at_mut(ns);
    for (i, di) in d[..m].iter_mut().enumerate() {
        *di = x[2 * i + 1].wrapping_sub(half(x[2 * i], x[2 * i + 2]));
    }
    if nd > m {
        // Even n: the last odd sample mirrors x[n] to x[n − 2].
        d[nd - 1] = x[n - 1].wrapping_sub(x[n - 2]);
    }
    s[0] = x[0].wrapping_add(quarter(d[0], d[0]));
    for i in 1..nd {
        s[i] = x[2 * i].wrapping_add(quarter(d[i - 1], d[i]));
    }
    if ns > nd {
        // Odd n: d[nd] mirrors to d[nd − 1].
        s[nd] = x[2 * nd].wrapping_add(quarter(d[nd - 1], d[nd - 1]));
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
    let m = (n - 1) / 2;
    let (s, d) = c.split_at(ns);
    out[0] = s[0].wrapping_sub(quarter(d[0], d[0]));
    for i in 1..nd {
        out[2 * i] = s[i].wrapping_sub(quarter(d[i - 1], d[i]));
    }
    if ns > nd {
        out[2 * nd] = s[nd].wrapping_sub(quarter(d[nd - 1], d[nd - 1]));
    }
    for i in 0..m {
        out[2 * i + 1] = d[i].wrapping_add(half(out[2 * i], out[2 * i + 2]));
    }
    if nd > m {
        out[n - 1] = d[nd - 1].wrapping_add(out[n - 2]);
    }
}

/// [`forward_line`] in place on a contiguous line: the even and odd samples are first split
/// into `ev` and `od` (scratch), so every loop after that runs on contiguous lanes.
fn forward_in_place(row: &mut [i32], ev: &mut Vec<i32>, od: &mut Vec<i32>) {
    let n = row.len();
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let m = (n - 1) / 2;
    ev.resize(ns, 0);
    od.resize(nd, 0);
    for ((e, o), p) in ev.iter_mut().zip(od.iter_mut()).zip(row.chunks_exact(2)) {
        *e = p[0];
        *o = p[1];
    }
    if ns > nd {
        ev[nd] = row[n - 1];
    }
    let (s, d) = row.split_at_mut(ns);
    for (((d, &o), &a), &b) in d[..m].iter_mut().zip(&od[..m]).zip(&ev[..m]).zip(&ev[1..]) {
        *d = o.wrapping_sub(half(a, b));
    }
    if nd > m {
        d[nd - 1] = od[nd - 1].wrapping_sub(ev[nd - 1]);
    }
    s[0] = ev[0].wrapping_add(quarter(d[0], d[0]));
    for (((s, &e), &l), &r) in s[1..nd]
        .iter_mut()
        .zip(&ev[1..nd])
        .zip(&d[..nd - 1])
        .zip(&d[1..])
    {
        *s = e.wrapping_add(quarter(l, r));
    }
    if ns > nd {
        s[nd] = ev[nd].wrapping_add(quarter(d[nd - 1], d[nd - 1]));
    }
}

/// [`inverse_line`] in place on a contiguous line, through the scratch `ev` and `od`.
fn inverse_in_place(row: &mut [i32], ev: &mut Vec<i32>, od: &mut Vec<i32>) {
    let n = row.len();
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let m = (n - 1) / 2;
    ev.resize(ns, 0);
    od.resize(nd, 0);
    let (s, d) = row.split_at(ns);
    ev[0] = s[0].wrapping_sub(quarter(d[0], d[0]));
    for (((e, &s), &l), &r) in ev[1..nd]
        .iter_mut()
        .zip(&s[1..nd])
        .zip(&d[..nd - 1])
        .zip(&d[1..])
    {
        *e = s.wrapping_sub(quarter(l, r));
    }
    if ns > nd {
        ev[nd] = s[nd].wrapping_sub(quarter(d[nd - 1], d[nd - 1]));
    }
    for (((o, &d), &a), &b) in od[..m].iter_mut().zip(&d[..m]).zip(&ev[..m]).zip(&ev[1..]) {
        *o = d.wrapping_add(half(a, b));
    }
    if nd > m {
        od[nd - 1] = d[nd - 1].wrapping_add(ev[nd - 1]);
    }
    for ((p, &e), &o) in row.chunks_exact_mut(2).zip(ev.iter()).zip(od.iter()) {
        p[0] = e;
        p[1] = o;
    }
    if ns > nd {
        row[n - 1] = ev[nd];
    }
}

/// Forward step along the rows' axis: `rows` are the `n` samples of each of `w` parallel
/// lines (row `k` holds sample `k` of every line), transformed in place. `d` is scratch for
/// the high half (`⌊n/2⌋·w`): the predictions go there, the updates overwrite the low rows in
/// increasing order (row `i` is read for the last time before it is written), then the
/// high half is copied behind them. Each row is read and written once.
fn forward_rows(rows: &mut [&mut [i32]], d: &mut Vec<i32>) {
    let n = rows.len();
    let w = rows[0].len();
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let m = (n - 1) / 2;
    d.clear();
    d.resize(nd * w, 0);
    for (i, di) in d.chunks_exact_mut(w).enumerate() {
        let (a, b) = (&*rows[2 * i], &*rows[2 * i + 1]);
        let c = if i < m {
            &*rows[2 * i + 2]
        } else {
            &*rows[n - 2]
        };
        for (((o, &a), &b), &c) in di.iter_mut().zip(a).zip(b).zip(c) {
            *o = b.wrapping_sub(half(a, c));
        }
    }
    for i in 0..ns {
        let dl = &d[i.saturating_sub(1) * w..][..w];
        let dr = &d[i.min(nd - 1) * w..][..w];
        if i == 0 {
            for ((o, &l), &r) in rows[0].iter_mut().zip(dl).zip(dr) {
                *o = o.wrapping_add(quarter(l, r));
            }
        } else {
            let (lo, hi) = rows.split_at_mut(2 * i);
            for (((o, &x), &l), &r) in lo[i].iter_mut().zip(&*hi[0]).zip(dl).zip(dr) {
                *o = x.wrapping_add(quarter(l, r));
            }
        }
    }
    for (row, di) in rows[ns..].iter_mut().zip(d.chunks_exact(w)) {
        row.copy_from_slice(di);
    }
}

/// Undoes [`forward_rows`]: the high half is saved to `d`, the even samples are rebuilt in
/// decreasing order (row `2i` is written only after row `2i` of the low half was read), then
/// the odd ones.
fn inverse_rows(rows: &mut [&mut [i32]], d: &mut Vec<i32>) {
    let n = rows.len();
    let w = rows[0].len();
    let ns = n.div_ceil(2);
    let nd = n / 2;
    let m = (n - 1) / 2;
    d.clear();
    for row in &rows[ns..] {
        d.extend_from_slice(row);
    }
    for i in (0..ns).rev() {
        let dl = &d[i.saturating_sub(1) * w..][..w];
        let dr = &d[i.min(nd - 1) * w..][..w];
        if i == 0 {
            for ((o, &l), &r) in rows[0].iter_mut().zip(dl).zip(dr) {
                *o = o.wrapping_sub(quarter(l, r));
            }
        } else {
            let (lo, hi) = rows.split_at_mut(2 * i);
            for (((o, &s), &l), &r) in hi[0].iter_mut().zip(&*lo[i]).zip(dl).zip(dr) {
                *o = s.wrapping_sub(quarter(l, r));
            }
        }
    }
    for (i, di) in d.chunks_exact(w).enumerate() {
        let (lo, hi) = rows.split_at_mut(2 * i + 1);
        let (odd, rest) = hi.split_first_mut().expect("odd row inside the line");
        let a = &*lo[2 * i];
        let c = if i < m { &*rest[0] } else { &*lo[n - 2] };
        for (((o, &dv), &a), &c) in odd.iter_mut().zip(di).zip(a).zip(c) {
            *o = dv.wrapping_add(half(a, c));
        }
    }
}

/// The rows `[0, ey)` of a z-plane of row length `nx`, cut to `[0, ex)`.
fn plane_rows(plane: &mut [i32], nx: usize, ex: usize, ey: usize) -> Vec<&mut [i32]> {
    plane
        .chunks_mut(nx)
        .take(ey)
        .map(|r| &mut r[..ex])
        .collect()
}

/// An x step and/or the y step after it (forward: x then y; inverse: y then x), fused: one
/// parallel task per z-plane of the block, so each plane is read from memory and written back
/// once for both steps. `line` (even and odd halves) and `d` are each task's scratch.
///
/// An inverse first estimates the zero high-half entries of the y step (`est[1] > 0`) and of
/// the x step (`est[0] > 0`) within those bounds ([`super::estimate`]), each just before
/// undoing it.
fn plane_steps(
    data: &mut [i32],
    dims: [usize; 3],
    x: Option<Step>,
    y: Option<Step>,
    inv: bool,
    est: [i32; 2],
) {
    let [nx, ny, _] = dims;
    let plane = nx * ny;
    let ez = x.or(y).map_or(0, |s| s.extent[2]);
    let x_rows = |p: &mut [i32], (ev, od): &mut (Vec<i32>, Vec<i32>), e: [usize; 3]| {
        for row in p.chunks_mut(nx).take(e[1]) {
            let row = &mut row[..e[0]];
            if inv {
                if est[0] > 0 {
                    let (lo, hi) = row.split_at_mut(e[0].div_ceil(2));
                    estimate::fill_line(lo, hi, est[0]);
                }
                inverse_in_place(row, ev, od);
            } else {
                forward_in_place(row, ev, od);
            }
        }
    };
    let y_rows = |p: &mut [i32], d: &mut Vec<i32>, e: [usize; 3]| {
        let mut rows = plane_rows(p, nx, e[0], e[1]);
        if inv {
            if est[1] > 0 {
                estimate::fill_rows(&mut rows, est[1]);
            }
            inverse_rows(&mut rows, d);
        } else {
            forward_rows(&mut rows, d);
        }
    };
    let small = x
        .or(y)
        .is_some_and(|s| s.extent.iter().product::<usize>() < SMALL);
    let task = |(line, d): &mut ((Vec<i32>, Vec<i32>), Vec<i32>), p: &mut [i32]| {
        if inv {
            if let Some(s) = y {
                y_rows(p, d, s.extent);
            }
            if let Some(s) = x {
                x_rows(p, line, s.extent);
            }
        } else {
            if let Some(s) = x {
                x_rows(p, line, s.extent);
            }
            if let Some(s) = y {
                y_rows(p, d, s.extent);
            }
        }
    };
    if small {
        let mut scratch = ((Vec::new(), Vec::new()), Vec::new());
        for p in data[..plane * ez].chunks_mut(plane) {
            task(&mut scratch, p);
        }
    } else {
        data[..plane * ez]
            .par_chunks_mut(plane)
            .for_each_init(|| ((Vec::new(), Vec::new()), Vec::new()), task);
    }
}

/// A step on a block of fewer samples runs on one thread: waking the others costs more than
/// they save (the distance prediction inverts a block of about this size every bit plane).
const SMALL: usize = 1 << 17;

/// A z step: the block's rows are gathered by y (each group is `ez` rows of `ex` samples, one
/// per z-plane) and the groups run in parallel.
fn z_step(data: &mut [i32], dims: [usize; 3], step: Step, inv: bool, est: i32) {
    let [nx, ny, _] = dims;
    let plane = nx * ny;
    let [ex, ey, ez] = step.extent;
    let mut groups: Vec<Vec<&mut [i32]>> = (0..ey).map(|_| Vec::with_capacity(ez)).collect();
    for p in data[..plane * ez].chunks_mut(plane) {
        for (g, row) in groups.iter_mut().zip(plane_rows(p, nx, ex, ey)) {
            g.push(row);
        }
    }
    let task = |d: &mut Vec<i32>, rows: &mut Vec<&mut [i32]>| {
        if inv {
            if est > 0 {
                estimate::fill_rows(rows, est);
            }
            inverse_rows(rows, d);
        } else {
            forward_rows(rows, d);
        }
    };
    if ex * ey * ez < SMALL {
        let mut d = Vec::new();
        groups.iter_mut().for_each(|rows| task(&mut d, rows));
    } else {
        groups.par_iter_mut().for_each_init(Vec::new, task);
    }
}

/// Applies one step (forward or inverse) to the block `step.extent` of a dense x-fastest
/// buffer of `dims` samples; an inverse estimates first within `est` (0: none).
fn apply_step(data: &mut [i32], dims: [usize; 3], step: Step, inverse: bool, est: i32) {
    if step.extent.contains(&0) {
        return;
    }
    match step.axis {
        0 => plane_steps(data, dims, Some(step), None, inverse, [est, 0]),
        1 => plane_steps(data, dims, None, Some(step), inverse, [0, est]),
        _ => z_step(data, dims, step, inverse, est),
    }
}

/// Runs `steps` forward in order, or inverse in reverse order; an x step next to its y step
/// runs fused with it ([`plane_steps`]). The result is that of the steps one by one. An
/// inverse estimates before step `j` within `est[j]` when `est` is not empty.
fn run_steps(data: &mut [i32], dims: [usize; 3], steps: &[Step], inverse: bool, est: &[i32]) {
    run_steps_with(
        data,
        dims,
        steps,
        inverse,
        est,
        Progress::NONE,
        Stage::Transform,
    )
    .expect("no progress, no cancel")
}

/// [`run_steps`] reporting to `progress` after each step (or fused pair), each step's share
/// of the work the samples of its extent; the callback can cancel it (the data is then left
/// part transformed).
fn run_steps_with(
    data: &mut [i32],
    dims: [usize; 3],
    steps: &[Step],
    inverse: bool,
    est: &[i32],
    progress: Progress<'_>,
    stage: Stage,
) -> Result<()> {
    let fusable = |x: Step, y: Step| x.axis == 0 && y.axis == 1 && !x.extent.contains(&0);
    let est = |j: usize| est.get(j).copied().unwrap_or(0);
    let work = |s: &[Step]| {
        s.iter()
            .map(|s| s.extent.iter().product::<usize>() as f64)
            .sum()
    };
    let total: f64 = work(steps);
    let mut done = 0.0;
    let mut report = |s: &[Step]| {
        done += work(s);
        progress.report(stage, done / total.max(1.0))
    };
    if inverse {
        let mut j = steps.len();
        while j > 0 {
            if j >= 2 && fusable(steps[j - 2], steps[j - 1]) {
                let e = [est(j - 2), est(j - 1)];
                plane_steps(data, dims, Some(steps[j - 2]), Some(steps[j - 1]), true, e);
                report(&steps[j - 2..j])?;
                j -= 2;
            } else {
                apply_step(data, dims, steps[j - 1], true, est(j - 1));
                report(&steps[j - 1..j])?;
                j -= 1;
            }
        }
    } else {
        let mut j = 0;
        while j < steps.len() {
            if j + 1 < steps.len() && fusable(steps[j], steps[j + 1]) {
                plane_steps(
                    data,
                    dims,
                    Some(steps[j]),
                    Some(steps[j + 1]),
                    false,
                    [0, 0],
                );
                report(&steps[j..j + 2])?;
                j += 2;
            } else {
                apply_step(data, dims, steps[j], false, 0);
                report(&steps[j..j + 1])?;
                j += 1;
            }
        }
    }
    Ok(())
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
    run_steps(coeffs, layout.dims, &layout.steps, false, &[]);
}

/// [`forward`] reporting to `progress` ([`Stage::Transform`]) after each step, which can
/// cancel it ([`crate::Error::Cancelled`]; `coeffs` is then left part transformed).
///
/// # Panics
/// As [`forward`].
pub fn forward_with(coeffs: &mut [i32], layout: &Layout, progress: Progress<'_>) -> Result<()> {
    check_len(coeffs.len(), layout.dims);
    let steps = &layout.steps;
    run_steps_with(
        coeffs,
        layout.dims,
        steps,
        false,
        &[],
        progress,
        Stage::Transform,
    )
}

/// The full inverse transform, in place: undoes every step of `layout`, last first.
///
/// # Panics
/// If `coeffs.len()` is not the number of samples of `layout.dims`.
pub fn inverse(coeffs: &mut [i32], layout: &Layout) {
    check_len(coeffs.len(), layout.dims);
    run_steps(coeffs, layout.dims, &layout.steps, true, &[]);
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
    let mut out = block_at(coeffs, layout, level);
    let e = inverse_block(&mut out, layout, level);
    (out, e)
}

/// The low-pass block after `3·level` steps of a dense x-fastest buffer of `layout.dims`
/// samples, copied out as a dense x-fastest block of extent `layout.extent_after(3·level)`.
///
/// # Panics
/// As [`inverse_to`].
pub fn block_at(coeffs: &[i32], layout: &Layout, level: usize) -> Vec<i32> {
    check_len(coeffs.len(), layout.dims);
    let e = layout.extent_after(first_step(layout, level));
    let [nx, ny, _] = layout.dims;
    let mut out = Vec::with_capacity(e[0] * e[1] * e[2]);
    for z in 0..e[2] {
        for y in 0..e[1] {
            let at = nx * (y + ny * z);
            out.extend_from_slice(&coeffs[at..at + e[0]]);
        }
    }
    out
}

/// Undoes the steps from the last down to step `3·level` on `block`, the low-pass block after
/// `3·level` steps as a dense x-fastest volume of extent `layout.extent_after(3·level)`
/// (what [`inverse_to`] copies out); returns that extent.
///
/// # Panics
/// If `block.len()` does not match that extent or `3·level > layout.len()`.
pub fn inverse_block(block: &mut [i32], layout: &Layout, level: usize) -> [usize; 3] {
    let first = first_step(layout, level);
    let e = layout.extent_after(first);
    check_len(block.len(), e);
    run_steps(block, e, &layout.steps[first..], true, &[]);
    e
}

/// [`inverse_to`] on a buffer the caller gives up: at level 0 the transform runs in place
/// (no copy of the volume), at coarser levels only the coarse block is copied out.
///
/// # Panics
/// As [`inverse_to`].
pub fn inverse_into(coeffs: Vec<i32>, layout: &Layout, level: usize) -> (Vec<i32>, [usize; 3]) {
    inverse_into_with(coeffs, layout, level, &[], Progress::NONE).expect("no progress, no cancel")
}

/// [`inverse_into`], estimating before each step `j` the zero entries of subband `j` within
/// `±bound[j]` (0: none; [`super::estimate`], spec/SDV.md §13.8a).
///
/// # Panics
/// As [`inverse_into`], or if `bound` is shorter than the steps.
pub fn inverse_into_estimated(
    coeffs: Vec<i32>,
    layout: &Layout,
    level: usize,
    bound: &[i32],
) -> (Vec<i32>, [usize; 3]) {
    inverse_into_estimated_with(coeffs, layout, level, bound, Progress::NONE)
        .expect("no progress, no cancel")
}

/// [`inverse_into_estimated`] reporting to `progress` ([`Stage::Decoding`]) after each step,
/// which can cancel it ([`crate::Error::Cancelled`]).
///
/// # Panics
/// As [`inverse_into_estimated`].
pub fn inverse_into_estimated_with(
    coeffs: Vec<i32>,
    layout: &Layout,
    level: usize,
    bound: &[i32],
    progress: Progress<'_>,
) -> Result<(Vec<i32>, [usize; 3])> {
    let first = first_step(layout, level);
    inverse_into_with(coeffs, layout, level, &bound[first..layout.len()], progress)
}

/// [`inverse_into`] with the estimate bounds `est` of the steps from `3·level` on (empty:
/// none), reporting after each step.
fn inverse_into_with(
    mut coeffs: Vec<i32>,
    layout: &Layout,
    level: usize,
    est: &[i32],
    progress: Progress<'_>,
) -> Result<(Vec<i32>, [usize; 3])> {
    check_len(coeffs.len(), layout.dims);
    let first = first_step(layout, level);
    let stage = Stage::Decoding;
    if first == 0 {
        run_steps_with(
            &mut coeffs,
            layout.dims,
            &layout.steps,
            true,
            est,
            progress,
            stage,
        )?;
        return Ok((coeffs, layout.dims));
    }
    let mut out = block_at(&coeffs, layout, level);
    let e = layout.extent_after(first);
    run_steps_with(
        &mut out,
        e,
        &layout.steps[first..],
        true,
        est,
        progress,
        stage,
    )?;
    Ok((out, e))
}

/// The first step a decode to `level` undoes down to: `3·level`.
fn first_step(layout: &Layout, level: usize) -> usize {
    level
        .checked_mul(3)
        .filter(|&f| f <= layout.len())
        .unwrap_or_else(|| panic!("level {level} is beyond the {} steps", layout.len()))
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
            for level in 0..=layout.len() / 3 {
                prop_assert_eq!(
                    inverse_into(c.clone(), &layout, level),
                    inverse_to(&c, &layout, level)
                );
            }
            inverse(&mut c, &layout);
            prop_assert_eq!(c, x);
        }
        /// The widening-free floors agree with the `i64` definitions on all of `i32`.
        #[test]
        fn floors_are_exact(a in any::<i32>(), b in any::<i32>()) {
            prop_assert_eq!(half(a, b) as i64, (a as i64 + b as i64) >> 1);
            prop_assert_eq!(quarter(a, b) as i64, (a as i64 + b as i64 + 2) >> 2);
        }

        /// Fused x–y plane passes give what the steps give one at a time, both ways.
        #[test]
        fn fused_steps_match_single_steps(
            dims in [2usize..20, 2usize..20, 2usize..20],
            steps in 1usize..10,
            seed in any::<u64>(),
        ) {
            prop_assume!(Layout::new(dims, steps).is_ok());
            let layout = Layout::new(dims, steps).unwrap();
            let n = dims[0] * dims[1] * dims[2];
            let mut rng = seed | 1;
            let x: Vec<i32> = (0..n)
                .map(|_| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    rng as i32
                })
                .collect();
            let mut fused = x.clone();
            forward(&mut fused, &layout);
            let mut single = x.clone();
            for &step in &layout.steps {
                apply_step(&mut single, dims, step, false, 0);
            }
            prop_assert_eq!(&fused, &single);
            inverse(&mut fused, &layout);
            for &step in layout.steps.iter().rev() {
                apply_step(&mut single, dims, step, true, 0);
            }
            prop_assert_eq!(&fused, &single);
            prop_assert_eq!(&fused, &x);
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
            apply_step(&mut fast, dims, step, false, 0);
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

    /// Each axis's inverse step agrees with [`inverse_line`] applied to every line of the block.
    #[test]
    fn inverse_steps_match_the_line_transform() {
        let dims = [9, 7, 6];
        let layout = Layout::new(dims, 7).unwrap();
        let n = dims[0] * dims[1] * dims[2];
        let x: Vec<i32> = (0..n as i32).map(|i| (i * 7919) % 1013 - 500).collect();
        let mut fast = x.clone();
        let mut slow = x.clone();
        for &step in layout.steps.iter().rev() {
            apply_step(&mut fast, dims, step, true, 0);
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
                        inverse_line(&line, &mut out);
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
