//! Closest-point propagation with a plain FIFO queue over 26 neighbours (paper IV.A).

use super::Field;
use crate::Grid;
use std::collections::VecDeque;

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

/// Propagates closest points from the queued zero set to every sample: a neighbour `t` of `s`
/// takes `cp(s)` when it is nearer than `d(t)`, and then also the sign of `s` when `s` has an
/// unambiguous one (the paper's pseudo-code prints the sign copy outside this `if`; it belongs
/// inside). Returns the number of closest-point updates.
pub fn propagate(field: &mut Field, zero_set: Vec<u32>) -> u64 {
    let grid = field.grid;
    let mut queued = vec![false; grid.len()];
    for &s in &zero_set {
        queued[s as usize] = true;
    }
    let mut queue: VecDeque<u32> = zero_set.into();
    let mut updates = 0u64;
    let [nx, ny, nz] = grid.dims;
    let (o, h) = (grid.origin, grid.h);
    while let Some(s) = queue.pop_front() {
        let s = s as usize;
        queued[s] = false;
        let cp = field.cp[s].map(|c| c as f64);
        let sign = if field.amb[s] { 0 } else { field.sign[s] };
        let (i, j, k) = (s % nx, (s / nx) % ny, s / (nx * ny));
        for kk in k.saturating_sub(1)..=(k + 1).min(nz - 1) {
            let dz = o[2] + h * kk as f64 - cp[2];
            for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                let dy = o[1] + h * jj as f64 - cp[1];
                let dyz = dy * dy + dz * dz;
                let row = nx * (jj + ny * kk);
                for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                    let t = ii + row;
                    let dx = o[0] + h * ii as f64 - cp[0];
                    let d2 = (dx * dx + dyz) as f32;
                    if d2 < field.d2[t] {
                        field.d2[t] = d2;
                        field.cp[t] = field.cp[s];
                        field.feature[t] = field.feature[s];
                        if sign != 0 {
                            field.sign[t] = sign;
                            field.amb[t] = false;
                        }
                        updates += 1;
                        if !queued[t] {
                            queued[t] = true;
                            queue.push_back(t as u32);
                        }
                    }
                }
            }
        }
    }
    updates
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
/// touches. Far samples thus never inherit a sign through a closest point from across the
/// surface. Returns the number of samples signed this way.
pub fn sign_regions(field: &mut Field, band: &[u32]) -> usize {
    let grid = field.grid;
    let n = grid.len();
    let mut in_band = vec![false; n];
    for &s in band {
        in_band[s as usize] = true;
    }
    let mut visited = vec![false; n];
    let mut stack = Vec::new();
    let mut members = Vec::new();
    let mut signed = 0;
    for start in 0..n {
        if in_band[start] || visited[start] {
            continue;
        }
        visited[start] = true;
        stack.push(start);
        members.clear();
        let mut votes = 0i64;
        while let Some(s) = stack.pop() {
            members.push(s);
            for_each_neighbour(&grid, s, |t| {
                if in_band[t] {
                    votes += field.sign[t] as i64;
                } else if !visited[t] {
                    visited[t] = true;
                    stack.push(t);
                }
            });
        }
        let v = if votes < 0 { -1 } else { 1 };
        for &s in &members {
            field.sign[s] = v;
        }
        signed += members.len();
    }
    signed
}
