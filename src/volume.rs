//! `Grid` and `Volume<T>`: a dense, isotropic, x-fastest sampling of space.

use crate::{Error, Result};

/// How the grid's cell width is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sizing {
    /// This many samples along the longest axis, margin included.
    Resolution(usize),
    /// This cell width, in the mesh's units.
    Cell(f64),
}

/// Cells of margin kept on every side of the surface's bounding box.
pub const MARGIN: usize = 3;

/// Largest number of samples a grid may have (each axis and the product must fit in `u32`
/// arithmetic used by the coder and the format).
pub const MAX_SAMPLES: usize = 1 << 31;

/// `n` copies of `value`, written by all threads. A large fresh allocation costs a page
/// fault per 4 KiB page on first touch (several microseconds each on a virtual machine);
/// writing it in parallel takes those faults on every core at once, before the sequential
/// stages that would otherwise take them one by one, and on Linux the buffer asks for huge
/// pages (`huge_pages`), which need a 512th of the faults.
pub fn filled<T: Copy + Send + Sync>(n: usize, value: T) -> Vec<T> {
    use rayon::prelude::*;
    let mut v = Vec::with_capacity(n);
    huge_pages(v.spare_capacity_mut());
    rayon::iter::repeat_n(value, n).collect_into_vec(&mut v);
    v
}

/// Asks the kernel to back the 2 MiB-aligned part of `buf` with transparent huge pages when
/// `buf` spans at least two: one first-touch fault per 2 MiB instead of per 4 KiB. Advice
/// only: the contents and the outcome do not depend on it.
fn huge_pages<T>(buf: &mut [std::mem::MaybeUninit<T>]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        const MADV_HUGEPAGE: std::ffi::c_int = 14;
        extern "C" {
            fn madvise(
                addr: *mut std::ffi::c_void,
                len: usize,
                advice: std::ffi::c_int,
            ) -> std::ffi::c_int;
        }
        let start = buf.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(buf);
        let (a, b) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
        if b >= a + 2 * HUGE {
            // SAFETY: [a, b) lies inside `buf`, memory this process owns; madvise with
            // MADV_HUGEPAGE changes no contents, and its result is only advice.
            unsafe { madvise(a as *mut std::ffi::c_void, b - a, MADV_HUGEPAGE) };
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = buf;
}

/// A regular grid: sample `(i, j, k)` sits at `origin + h * (i, j, k)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Position of sample (0, 0, 0).
    pub origin: [f64; 3],
    /// Isotropic cell width.
    pub h: f64,
    /// Samples along x, y and z.
    pub dims: [usize; 3],
}

impl Grid {
    /// A grid around the box `[min, max]` with [`MARGIN`] cells on every side, sized by
    /// `sizing`; the box is centred in the grid.
    pub fn around(min: [f64; 3], max: [f64; 3], sizing: Sizing) -> Result<Grid> {
        let ext = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
        if ext.iter().any(|e| !e.is_finite() || *e < 0.0) {
            return Err(Error::invalid("bounding box is not finite"));
        }
        let longest = ext.iter().cloned().fold(0.0, f64::max);
        if longest <= 0.0 {
            return Err(Error::invalid(
                "degenerate bounding box: all vertices coincide",
            ));
        }
        let h = match sizing {
            Sizing::Resolution(n) => {
                if n < 2 * MARGIN + 2 {
                    return Err(Error::invalid(format!(
                        "resolution {n} is too small: at least {} samples are needed",
                        2 * MARGIN + 2
                    )));
                }
                longest / (n - 1 - 2 * MARGIN) as f64
            }
            Sizing::Cell(h) => {
                if !(h.is_finite() && h > 0.0) {
                    return Err(Error::invalid(format!("cell width {h} must be positive")));
                }
                h
            }
        };
        let mut dims = [0usize; 3];
        let mut origin = [0.0; 3];
        for a in 0..3 {
            let cells = (ext[a] / h - 1e-9).ceil().max(0.0);
            if cells > MAX_SAMPLES as f64 {
                return Err(Error::TooLarge(format!(
                    "cell width {h} gives more than {MAX_SAMPLES} samples along one axis"
                )));
            }
            let cells = cells as usize + 2 * MARGIN;
            dims[a] = cells + 1;
            let centre = 0.5 * (min[a] + max[a]);
            origin[a] = centre - 0.5 * cells as f64 * h;
        }
        let grid = Grid { origin, h, dims };
        grid.checked_len()?;
        Ok(grid)
    }

    /// Number of samples, or an error if it exceeds [`MAX_SAMPLES`].
    pub fn checked_len(&self) -> Result<usize> {
        let [nx, ny, nz] = self.dims;
        nx.checked_mul(ny)
            .and_then(|v| v.checked_mul(nz))
            .filter(|&n| n <= MAX_SAMPLES)
            .ok_or_else(|| {
                Error::TooLarge(format!(
                    "grid {nx}x{ny}x{nz} has more than {MAX_SAMPLES} samples"
                ))
            })
    }

    /// Number of samples (the grid was validated on construction).
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// True when the grid has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of sample `(i, j, k)`, x fastest.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// Position of sample `(i, j, k)`.
    #[inline]
    pub fn position(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            self.origin[0] + self.h * i as f64,
            self.origin[1] + self.h * j as f64,
            self.origin[2] + self.h * k as f64,
        ]
    }

    /// Fails before allocation when `bytes_per_sample` bytes for every sample would not fit in
    /// the memory this machine has available.
    pub fn check_memory(&self, bytes_per_sample: usize) -> Result<()> {
        let n = self.checked_len()?;
        let need = n as u128 * bytes_per_sample as u128;
        if let Some(avail) = available_memory() {
            if need > avail as u128 {
                let [nx, ny, nz] = self.dims;
                return Err(Error::TooLarge(format!(
                    "grid {nx}x{ny}x{nz} needs about {} MiB but only {} MiB are available",
                    need >> 20,
                    avail >> 20
                )));
            }
        }
        Ok(())
    }
}

/// Bytes of memory available to this process, where the system says (Linux `MemAvailable`).
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// A dense field of samples on a [`Grid`], x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume<T> {
    /// The grid.
    pub grid: Grid,
    /// The samples, x fastest.
    pub data: Vec<T>,
}

impl<T: Copy> Volume<T> {
    /// A volume with every sample set to `value`.
    pub fn filled(grid: Grid, value: T) -> Volume<T> {
        Volume {
            grid,
            data: vec![value; grid.len()],
        }
    }

    /// Sample `(i, j, k)`.
    #[inline]
    pub fn get(&self, i: usize, j: usize, k: usize) -> T {
        self.data[self.grid.index(i, j, k)]
    }

    /// Sets sample `(i, j, k)`.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, k: usize, v: T) {
        let idx = self.grid.index(i, j, k);
        self.data[idx] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolution_counts_samples_on_the_longest_axis() {
        let g = Grid::around([0.0; 3], [2.0, 1.0, 0.5], Sizing::Resolution(64)).unwrap();
        assert_eq!(g.dims[0], 64);
        assert!((g.h - 2.0 / 57.0).abs() < 1e-12);
        // The box is centred: margins on both sides are equal.
        let lo = -g.origin[1];
        let hi = g.origin[1] + g.h * (g.dims[1] - 1) as f64 - 1.0;
        assert!((lo - hi).abs() < 1e-9);
        assert!(lo >= MARGIN as f64 * g.h - 1e-9);
    }

    #[test]
    fn bad_sizes_are_errors() {
        assert!(Grid::around([0.0; 3], [1.0; 3], Sizing::Resolution(0)).is_err());
        assert!(Grid::around([0.0; 3], [0.0; 3], Sizing::Resolution(64)).is_err());
        assert!(Grid::around([0.0; 3], [1.0; 3], Sizing::Cell(0.0)).is_err());
        assert!(matches!(
            Grid::around([0.0; 3], [1.0; 3], Sizing::Cell(1e-4)),
            Err(Error::TooLarge(_))
        ));
    }
}
