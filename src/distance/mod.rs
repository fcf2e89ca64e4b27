//! The distance transform (paper IV): a zero set of exact closest points near the surface,
//! then closest-point propagation over the whole grid, carrying signs.
//!
//! - [`zero_set`]: zero-set initialisation for triangle meshes (IV.C) and the sign rules.
//! - [`isosurface`]: zero-set initialisation for isosurfaces of scalar fields (IV.B).
//! - [`propagate`]: the FIFO closest-point propagation over 26 neighbours (IV.A).

pub mod exact;
pub mod isosurface;
pub mod propagate;
pub mod sign;
pub mod zero_set;

use crate::field::ScalarField;
use crate::{Grid, Mesh, Result, Volume};
use std::time::{Duration, Instant};

pub use isosurface::IsoOptions;
pub use sign::SignMethod;

/// Per-sample state shared by the zero set and the propagation.
///
/// `cp` is the closest point found so far, `d2` its squared distance (`f32::MAX` before any),
/// `sign` is +1 outside, −1 inside, 0 unknown; `amb` marks the paper's ambiguous vertex samples,
/// whose sign is not propagated.
#[derive(Clone, Debug)]
pub struct Field {
    pub grid: Grid,
    pub cp: Vec<[f32; 3]>,
    pub d2: Vec<f32>,
    pub sign: Vec<i8>,
    pub amb: Vec<bool>,
    /// The triangle and feature of `cp`, as [`sign::feature_code`] (`u32::MAX` before any).
    pub feature: Vec<u32>,
}

/// Bytes of working memory per sample during the transform (for the memory check).
pub const BYTES_PER_SAMPLE: usize = 12 + 4 + 1 + 1 + 4 + 4 + 4;

impl Field {
    /// Every sample far (`d = max float`) and unsigned (paper IV.A, first line).
    pub fn new(grid: Grid) -> Result<Field> {
        grid.check_memory(BYTES_PER_SAMPLE)?;
        let n = grid.len();
        Ok(Field {
            grid,
            cp: vec![[0.0; 3]; n],
            d2: vec![f32::MAX; n],
            sign: vec![0; n],
            amb: vec![false; n],
            feature: vec![u32::MAX; n],
        })
    }

    /// The signed distances: `sign * sqrt(d2)`.
    pub fn to_volume(&self) -> Volume<f32> {
        let data = self
            .d2
            .iter()
            .zip(&self.sign)
            .map(|(&d2, &s)| {
                let d = if d2 == f32::MAX { f32::MAX } else { d2.sqrt() };
                if s < 0 {
                    -d
                } else {
                    d
                }
            })
            .collect();
        Volume {
            grid: self.grid,
            data,
        }
    }
}

/// Options of the distance transform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DistanceOptions {
    pub sign: SignMethod,
}

impl Default for DistanceOptions {
    fn default() -> Self {
        DistanceOptions {
            sign: SignMethod::Pseudonormal,
        }
    }
}

/// What the transform did, for reports.
#[derive(Clone, Debug, Default)]
pub struct DistanceStats {
    /// Samples initialised in the zero set.
    pub zero_set: usize,
    /// Closest-point assignments during propagation.
    pub updates: u64,
    /// `updates` divided by the samples outside the zero set (the paper saw 1.2).
    pub updates_per_sample: f64,
    /// Zero-set samples marked ambiguous (paper's vertex rule), resolved by majority afterwards.
    pub ambiguous: usize,
    /// Samples that had no sign after propagation and took their neighbours' majority.
    pub resolved_by_majority: usize,
    /// The mesh was wound inward (negative signed volume), so all signs were flipped.
    pub flipped: bool,
    pub time_zero_set: Duration,
    pub time_propagation: Duration,
}

/// The signed-distance volume of `mesh` on `grid` (paper IV.A and IV.C).
pub fn mesh_distance(
    mesh: &Mesh,
    grid: &Grid,
    opts: &DistanceOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    mesh.validate("mesh")?;
    if mesh.triangles.len() > sign::MAX_TRIANGLES {
        return Err(crate::Error::TooLarge(format!(
            "mesh has {} triangles; at most {} are supported",
            mesh.triangles.len(),
            sign::MAX_TRIANGLES
        )));
    }
    let mut field = Field::new(*grid)?;
    let mut stats = DistanceStats::default();

    let t0 = Instant::now();
    let signs = sign::SignRule::new(mesh, opts.sign);
    let queue = zero_set::initialise(mesh, &signs, &mut field);
    stats.zero_set = queue.len();
    let band = queue.clone();
    stats.ambiguous = field.amb.iter().filter(|&&a| a).count();
    stats.time_zero_set = t0.elapsed();

    let t1 = Instant::now();
    stats.updates = propagate::propagate(&mut field, queue);
    match opts.sign {
        SignMethod::Paper => stats.resolved_by_majority = propagate::resolve_signs(&mut field),
        SignMethod::Pseudonormal => {
            signs.sign_from_features(mesh, &mut field, &band);
            stats.resolved_by_majority = propagate::sign_regions(&mut field, &band);
        }
    }
    stats.time_propagation = t1.elapsed();
    let outside_zero_set = (grid.len() - stats.zero_set).max(1);
    stats.updates_per_sample = stats.updates as f64 / outside_zero_set as f64;

    if signs.inward() {
        stats.flipped = true;
        for s in &mut field.sign {
            *s = -*s;
        }
    }
    Ok((field.to_volume(), stats))
}

/// The signed-distance volume of the `opts.iso` isosurface of `scalar` on `grid` (paper IV.B
/// then IV.A): positive where `f ≥ f0`. The grid should lie inside the field's box (see
/// [`ScalarField::distance_grid`]); the field is trilinearly interpolated at its samples.
pub fn field_distance(
    scalar: &ScalarField,
    grid: &Grid,
    opts: &IsoOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    scalar.validate("field")?;
    if !opts.iso.is_finite() {
        return Err(crate::Error::invalid(format!(
            "iso value {} is not finite",
            opts.iso
        )));
    }
    grid.check_memory(BYTES_PER_SAMPLE + 4)?;
    let mut field = Field::new(*grid)?;
    let mut stats = DistanceStats::default();

    let t0 = Instant::now();
    let values = isosurface::resample(scalar, grid);
    let queue = isosurface::initialise(scalar, &values, opts, &mut field);
    drop(values);
    if queue.is_empty() {
        let range = scalar
            .range()
            .map(|(lo, hi)| format!("values {lo} to {hi}"))
            .unwrap_or_else(|| "no finite values".into());
        return Err(crate::Error::invalid(format!(
            "iso value {}: the field has no isosurface on this grid ({range})",
            opts.iso
        )));
    }
    stats.zero_set = queue.len();
    stats.time_zero_set = t0.elapsed();

    let t1 = Instant::now();
    // Signs are known everywhere from the field; propagation only carries closest points.
    let signs = field.sign.clone();
    stats.updates = propagate::propagate(&mut field, queue);
    field.sign = signs;
    stats.time_propagation = t1.elapsed();
    let outside_zero_set = (grid.len() - stats.zero_set).max(1);
    stats.updates_per_sample = stats.updates as f64 / outside_zero_set as f64;
    Ok((field.to_volume(), stats))
}
