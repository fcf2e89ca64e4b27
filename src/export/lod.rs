//! Levels of detail from byte budgets: each budget's surface on the coarsest grid that keeps the
//! error of its prefix, so that a list such as `8KB,30KB,all` gives meshes that grow with the
//! bytes (glTF `MSFT_lod`, [`super::gltf`]).
//!
//! A prefix of a `.sdv` file decoded at full resolution has as many triangles as the whole file:
//! marching cubes makes triangles per cell of the grid, whatever the bytes. The error a prefix
//! leaves is measured against the surface of the complete file by the metric of `sdv compare`
//! (paper III.A); the prefix's volume is then sampled on coarser grids, `cell · s` for the
//! scales of [`SCALES`] (the decoder's own level `l` where `s = 2^l`, trilinear resampling of the
//! finest level at or below `s` between), and the coarsest scale whose error stays within
//! `tolerance_db` of the prefix's is kept. Each level is then forced lighter than the next finer
//! one (a coarser scale, whatever its error) so the list is a true chain of levels of detail.

use crate::codec::{Budget, Decoder, Reconstruction};
use crate::metric::{compare, CompareOptions};
use crate::{surface, Error, Grid, Mesh, Result, Volume};

/// Grid scales tried, in cells of the chosen level: powers of two are the decoder's levels.
pub const SCALES: [f64; 17] = [
    1.0, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0, 12.0, 16.0,
];

/// How [`levels_of_detail`] decodes and measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LodOptions {
    /// The finest resolution level (0 = full).
    pub level: usize,
    /// Iso value in cells of `level`'s grid; `None`: 0, or ½ for an unsigned file.
    pub iso_cells: Option<f64>,
    /// How a prefix's unknown coefficients are reconstructed.
    pub reconstruction: Reconstruction,
    /// How much worse than its prefix at `level`, in dB of PSNR against the complete file, a
    /// coarser grid may make a budget's surface (0.5 dB: 6 % more RMS error).
    pub tolerance_db: f64,
    /// Surface samples per comparison.
    pub samples: usize,
}

impl Default for LodOptions {
    fn default() -> Self {
        LodOptions {
            level: 0,
            iso_cells: None,
            reconstruction: Reconstruction::Estimated,
            tolerance_db: 0.5,
            samples: 100_000,
        }
    }
}

/// One level of detail.
#[derive(Clone, Debug)]
pub struct Lod {
    /// The budget the level decodes.
    pub budget: Budget,
    /// Its surface.
    pub mesh: Mesh,
    /// File bytes the budget decoded.
    pub bytes_used: usize,
    /// True when the budget reaches the end of the file.
    pub complete: bool,
    /// Cell width of the mesh's grid, in cells of the finest level.
    pub scale: f64,
    /// PSNR (dB) of the prefix at the finest level against the complete file (∞ for it).
    pub psnr_prefix: f64,
    /// PSNR of this mesh against the complete file.
    pub psnr: f64,
    /// True when the mesh was made coarser than the tolerance allows to be lighter than the
    /// next finer level.
    pub forced: bool,
}

/// The levels of detail of `budgets`, which must decode strictly increasing byte counts: one
/// mesh per budget, each with fewer triangles than the next.
pub fn levels_of_detail(d: &Decoder, budgets: &[Budget], opts: &LodOptions) -> Result<Vec<Lod>> {
    if budgets.is_empty() {
        return Err(Error::invalid("levels of detail: no budgets"));
    }
    let unsigned = d.header().sign() == crate::format::SignMethod::Unsigned;
    let fine_h = d.grid().h * (1u64 << opts.level.min(63)) as f64;
    let iso = (opts.iso_cells.unwrap_or(if unsigned { 0.5 } else { 0.0 }) * fine_h) as f32;
    let metric = CompareOptions {
        samples: opts.samples,
        ..CompareOptions::default()
    };
    let reference = {
        let v = d.decode_with(Budget::All, opts.level, opts.reconstruction)?;
        surface::try_extract_mesh_at(&v.volume, iso)?
    };
    let psnr_of = |m: &Mesh| -> Result<f64> {
        if m.triangles.is_empty() {
            return Ok(f64::NEG_INFINITY);
        }
        if reference.triangles.is_empty() {
            return Ok(f64::INFINITY);
        }
        Ok(compare(&reference, m, &metric)?.psnr)
    };
    // Per budget: the prefix at every level from `opts.level` on, decoded once.
    let mut out: Vec<Lod> = Vec::with_capacity(budgets.len());
    let mut ladders: Vec<Ladder> = Vec::with_capacity(budgets.len());
    let mut prev_bytes = None;
    for &b in budgets {
        let fine = d.decode_with(b, opts.level, opts.reconstruction)?;
        if let Some((pb, pbytes)) = prev_bytes {
            if fine.bytes_used <= pbytes {
                return Err(Error::invalid(format!(
                    "levels of detail: budget {} decodes {} bytes, no more than the {pbytes} of \
                     the budget before it ({}); give budgets in increasing order, within the \
                     file's {} bytes",
                    describe(b),
                    fine.bytes_used,
                    describe(pb),
                    d.payload_offset() + d.payload_present()
                )));
            }
        }
        prev_bytes = Some((b, fine.bytes_used));
        let ladder = Ladder::new(d, b, opts, fine.volume.clone(), iso)?;
        let mesh = ladder.mesh(1.0)?;
        let psnr = psnr_of(&mesh)?;
        out.push(Lod {
            budget: b,
            mesh,
            bytes_used: fine.bytes_used,
            complete: fine.complete,
            scale: 1.0,
            psnr_prefix: psnr,
            psnr,
            forced: false,
        });
        ladders.push(ladder);
    }
    // From the finest budget down: a grid coarser than the next finer level's (forced when that
    // already loses more than the tolerance), then the coarsest within the tolerance, then
    // coarser still while the mesh is not lighter than the next finer level's.
    let mut finer: Option<(f64, usize)> = None;
    for i in (0..out.len()).rev() {
        let lod = &mut out[i];
        let floor = lod.psnr_prefix - opts.tolerance_db;
        let coarser = |than: f64| SCALES.iter().copied().find(|&s| s > than);
        if let Some((scale, _)) = finer {
            let s = coarser(scale).ok_or_else(|| too_many(lod.budget))?;
            let m = ladders[i].mesh(s)?;
            let p = psnr_of(&m)?;
            (lod.mesh, lod.scale, lod.psnr, lod.forced) = (m, s, p, p < floor);
        }
        while let (false, Some(s)) = (lod.forced, coarser(lod.scale)) {
            let m = ladders[i].mesh(s)?;
            let p = psnr_of(&m)?;
            if m.triangles.is_empty() || p < floor {
                break;
            }
            (lod.mesh, lod.scale, lod.psnr) = (m, s, p);
        }
        if let Some((_, next)) = finer {
            while lod.mesh.triangles.len() >= next {
                let s = coarser(lod.scale).ok_or_else(|| too_many(lod.budget))?;
                let m = ladders[i].mesh(s)?;
                let p = psnr_of(&m)?;
                (lod.mesh, lod.scale, lod.psnr, lod.forced) = (m, s, p, true);
            }
        }
        finer = Some((lod.scale, lod.mesh.triangles.len()));
    }
    Ok(out)
}

/// A budget as the command line writes it.
fn describe(b: Budget) -> String {
    match b {
        Budget::All => "all".into(),
        Budget::Bytes(n) => format!("{n} bytes"),
        Budget::Passes(k) => format!("{k} passes"),
    }
}

/// The error for a budget that no grid of [`SCALES`] makes lighter than the next.
fn too_many(b: Budget) -> Error {
    Error::invalid(format!(
        "levels of detail: budget {} has no grid coarse enough to be lighter than the next \
         budget's (at most {} budgets, or fewer passes apart)",
        describe(b),
        SCALES.len()
    ))
}

/// A prefix's volume at the levels it is decoded at, to sample at any scale.
struct Ladder {
    /// `(scale, volume)`: level `opts.level + l` at scale `2^l`.
    levels: Vec<(f64, Volume<f32>)>,
    iso: f32,
}

impl Ladder {
    fn new(d: &Decoder, b: Budget, opts: &LodOptions, fine: Volume<f32>, iso: f32) -> Result<Self> {
        let mut levels = vec![(1.0, fine)];
        for l in opts.level + 1..=d.levels() {
            let v = d.decode_with(b, l, opts.reconstruction)?;
            if v.volume.grid.dims.iter().any(|&n| n < 2) {
                break;
            }
            levels.push(((1u64 << (l - opts.level)) as f64, v.volume));
        }
        Ok(Ladder { levels, iso })
    }

    /// The surface sampled at `scale` cells of the finest level: a decoded level where the scale
    /// is one, else the finest decoded level below it resampled trilinearly.
    fn mesh(&self, scale: f64) -> Result<Mesh> {
        let (s0, v) = self
            .levels
            .iter()
            .rev()
            .find(|(s, _)| *s <= scale)
            .unwrap_or(&self.levels[0]);
        if *s0 == scale {
            return surface::try_extract_mesh_at(v, self.iso);
        }
        surface::try_extract_mesh_at(&resample(v, v.grid.h * scale / s0), self.iso)
    }
}

/// `v` sampled trilinearly on the grid of cell `h` with the same origin that fits inside it.
pub fn resample(v: &Volume<f32>, h: f64) -> Volume<f32> {
    let g = v.grid;
    let ratio = h / g.h;
    let dims = g
        .dims
        .map(|n| (((n - 1) as f64 / ratio).floor() as usize + 1).max(1));
    let grid = Grid {
        origin: g.origin,
        h,
        dims,
    };
    // Per axis: the lower source index and the weight of the upper one, for each new index.
    let weights = |a: usize| -> Vec<(usize, f32)> {
        (0..dims[a])
            .map(|i| {
                let x = i as f64 * ratio;
                let i0 = (x.floor() as usize).min(g.dims[a].saturating_sub(2));
                (i0, (x - i0 as f64).clamp(0.0, 1.0) as f32)
            })
            .collect()
    };
    let (wx, wy, wz) = (weights(0), weights(1), weights(2));
    let at = |i: usize, j: usize, k: usize| {
        let c = |n: usize, a: usize| n.min(g.dims[a] - 1);
        v.data[g.index(c(i, 0), c(j, 1), c(k, 2))]
    };
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let mut data = Vec::with_capacity(grid.len());
    for &(k, tz) in &wz {
        for &(j, ty) in &wy {
            for &(i, tx) in &wx {
                let plane = |k: usize| {
                    lerp(
                        lerp(at(i, j, k), at(i + 1, j, k), tx),
                        lerp(at(i, j + 1, k), at(i + 1, j + 1, k), tx),
                        ty,
                    )
                };
                data.push(lerp(plane(k), plane(k + 1), tz));
            }
        }
    }
    Volume { grid, data }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_keeps_linear_fields_and_the_origin() {
        let grid = Grid {
            origin: [1.0, -2.0, 0.5],
            h: 0.5,
            dims: [9, 7, 5],
        };
        let f = |p: [f64; 3]| (0.3 * p[0] - 0.7 * p[1] + 0.2 * p[2]) as f32;
        let mut data = Vec::new();
        for k in 0..5 {
            for j in 0..7 {
                for i in 0..9 {
                    data.push(f(grid.position(i, j, k)));
                }
            }
        }
        let r = resample(&Volume { grid, data }, 0.75);
        assert_eq!(r.grid.dims, [6, 5, 3]);
        assert_eq!(r.grid.origin, grid.origin);
        for k in 0..3 {
            for j in 0..5 {
                for i in 0..6 {
                    let want = f(r.grid.position(i, j, k));
                    assert!((r.get(i, j, k) - want).abs() < 1e-5);
                }
            }
        }
    }
}
