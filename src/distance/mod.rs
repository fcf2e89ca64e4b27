//! The distance transform (paper IV): a zero set of exact closest points near the surface,
//! then closest-point propagation over the whole grid, carrying signs.
//!
//! - [`zero_set`]: zero-set initialisation for triangle meshes (IV.C) and the sign rules.
//! - [`isosurface`]: zero-set initialisation for isosurfaces of scalar fields (IV.B).
//! - [`propagate`]: closest-point propagation over 26 neighbours (IV.A) by raster sweeps.

pub mod exact;
pub mod isosurface;
pub mod propagate;
pub mod sign;
pub mod winding;
pub mod zero_set;

use crate::field::ScalarField;
use crate::mesh::repair::{self, RepairReport};
use crate::progress::{Progress, Stage};
use crate::volume::filled;
use crate::{Grid, Mesh, Result, Volume};
use std::time::{Duration, Instant};

pub use isosurface::{IsoOptions, ZeroSetRule};
pub use sign::SampleSign;
pub use winding::FastWinding;

/// Per-sample state shared by the zero set and the propagation.
///
/// `cp` is the closest point found so far, one array per axis so that the sweeps compare whole
/// rows at once (infinite before any), `d2` its squared distance (`f32::MAX` before any),
/// `sign` is +1 outside, −1 inside, 0 unknown; `amb` marks the paper's ambiguous vertex samples,
/// whose sign is not propagated.
#[derive(Clone, Debug)]
pub struct Field {
    /// The grid the field is sampled on.
    pub grid: Grid,
    /// Per sample, the x, y and z of its closest surface point.
    pub cp: [Vec<f32>; 3],
    /// Per sample, the squared distance to that point.
    pub d2: Vec<f32>,
    /// Per sample, +1 outside, −1 inside, 0 unknown.
    pub sign: Vec<i8>,
    /// Per sample, an ambiguous vertex sample (paper IV.C).
    pub amb: Vec<bool>,
    /// The triangle and feature of `cp`, as [`sign::feature_code`] (`u32::MAX` before any).
    pub feature: Vec<u32>,
}

/// Bytes of working memory per sample during the transform (for the memory check).
/// (The field, the volume.)
pub const BYTES_PER_SAMPLE: usize = 12 + 4 + 1 + 1 + 4 + 4;

impl Field {
    /// Every sample far (`d = max float`) and unsigned (paper IV.A, first line).
    pub fn new(grid: Grid) -> Result<Field> {
        Field::new_with(grid, Progress::NONE)
    }

    /// [`Field::new`] reporting each array filled to `progress` (at 256³ the six take a fifth
    /// of a second, most of it the first touch of their pages), which can cancel it.
    pub fn new_with(grid: Grid, progress: Progress<'_>) -> Result<Field> {
        grid.check_memory(BYTES_PER_SAMPLE)?;
        let n = grid.len();
        // Bytes per sample of each array, for the fractions.
        let done = progress.counter(Stage::Distance, BYTES_PER_SAMPLE as u64);
        let fill = |bytes: u64| done.add(bytes);
        let x = filled(n, f32::INFINITY);
        fill(4)?;
        let y = filled(n, f32::INFINITY);
        fill(4)?;
        let z = filled(n, f32::INFINITY);
        fill(4)?;
        let d2 = filled(n, f32::MAX);
        fill(4)?;
        let sign = filled(n, 0);
        let amb = filled(n, false);
        fill(2)?;
        let feature = filled(n, u32::MAX);
        fill(4)?;
        Ok(Field {
            grid,
            cp: [x, y, z],
            d2,
            sign,
            amb,
            feature,
        })
    }

    /// The closest point of sample `s`.
    pub fn closest(&self, s: usize) -> [f32; 3] {
        [self.cp[0][s], self.cp[1][s], self.cp[2][s]]
    }

    /// The signed distances: `sign * sqrt(d2)`.
    pub fn to_volume(&self) -> Volume<f32> {
        use rayon::prelude::*;
        let data = self
            .d2
            .par_iter()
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
    /// The sign rule of zero-set samples.
    pub sign: SampleSign,
}

impl Default for DistanceOptions {
    fn default() -> Self {
        DistanceOptions {
            sign: SampleSign::Pseudonormal,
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
    /// Time spent on the zero set (the samples next to the surface).
    pub time_zero_set: Duration,
    /// Propagation and signing.
    pub time_propagation: Duration,
    /// Of `time_propagation`, the closest-point sweeps alone.
    pub time_sweep: Duration,
    /// The rule that signed the volume (for [`Signing::Auto`], the one it chose).
    pub signing: Signing,
    /// Why [`Signing::Auto`] chose it.
    pub auto_reason: Option<String>,
    /// What repair changed, when the mesh was repaired first.
    pub repair: Option<RepairReport>,
    /// Winding-number evaluations: the zero set, plus every sample of a region whose zero-set
    /// samples disagree (a region that reaches through a hole).
    pub winding_evaluations: usize,
    /// Triangles left out of the distance because winding numbers put both their sides inside
    /// (or both outside): they do not bound the solid.
    pub internal_dropped: usize,
    /// Time spent on winding numbers and on repair.
    pub time_winding: Duration,
    /// Time spent repairing the mesh.
    pub time_repair: Duration,
}

/// Every sign rule of the distance transform. [`SampleSign`] names the two the format's codec
/// maps today; this adds winding numbers, unsigned distances and the automatic choice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Signing {
    /// Check the (repaired) mesh: pseudonormals when it is closed, edge-manifold, consistently
    /// oriented and its components' boxes do not overlap (where they are exact); winding
    /// numbers otherwise.
    Auto,
    /// [`SampleSign::Pseudonormal`].
    #[default]
    Pseudonormal,
    /// [`SampleSign::Paper`].
    Paper,
    /// Generalised winding numbers: inside where `|w| > ½` (robust to holes, soups, seams,
    /// overlapping and nested shells).
    Winding,
    /// No sign: every sample stores its distance to the surface, `≥ 0`. For single sheets
    /// that have no inside; the surface is then the `iso = ε > 0` level set, a thin shell of
    /// thickness `2ε` around the sheet (decode with `--iso`).
    Unsigned,
    /// Signs from a scalar field, positive where `f ≥ f0` (paper IV.B); not a rule for meshes.
    Scalar,
}

impl Signing {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Signing::Auto => "auto",
            Signing::Pseudonormal => "pseudonormal",
            Signing::Paper => "paper",
            Signing::Winding => "winding",
            Signing::Unsigned => "unsigned",
            Signing::Scalar => "scalar",
        }
    }

    /// The format-facing method, when it has one.
    pub fn method(self) -> Option<SampleSign> {
        match self {
            Signing::Pseudonormal => Some(SampleSign::Pseudonormal),
            Signing::Paper => Some(SampleSign::Paper),
            _ => None,
        }
    }
}

impl From<SampleSign> for Signing {
    fn from(m: SampleSign) -> Signing {
        match m {
            SampleSign::Pseudonormal => Signing::Pseudonormal,
            SampleSign::Paper => Signing::Paper,
        }
    }
}

/// Options of [`mesh_distance_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignOptions {
    /// The sign rule.
    pub signing: Signing,
    /// Repair a copy of the mesh first ([`repair::repair`]); distances are unchanged by it.
    pub repair: bool,
}

impl Default for SignOptions {
    /// Automatic choice, after repair.
    fn default() -> Self {
        SignOptions {
            signing: Signing::Auto,
            repair: true,
        }
    }
}

/// The rule [`Signing::Auto`] picks for `mesh` (taken as it is; repair it first), and why.
pub fn choose_signing(mesh: &Mesh) -> (Signing, String) {
    let t = crate::surface::topology(mesh);
    if !t.is_watertight() {
        return (
            Signing::Winding,
            format!(
                "not closed and consistently oriented: {} boundary, {} non-manifold, {} misoriented edges",
                t.boundary_edges, t.nonmanifold_edges, t.misoriented_edges
            ),
        );
    }
    if t.components > 1 && repair::any_boxes_overlap(&repair::component_boxes(mesh)) {
        return (
            Signing::Winding,
            format!(
                "closed, but {} components whose boxes overlap (nested or intersecting shells)",
                t.components
            ),
        );
    }
    (
        Signing::Pseudonormal,
        format!(
            "closed, edge-manifold, consistently oriented, {} separate component{}",
            t.components,
            if t.components == 1 { "" } else { "s" }
        ),
    )
}

/// The signed-distance volume of `mesh` on `grid` (paper IV.A and IV.C), signed by `opts.sign`,
/// without repair.
pub fn mesh_distance(
    mesh: &Mesh,
    grid: &Grid,
    opts: &DistanceOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    mesh_distance_with(
        mesh,
        grid,
        &SignOptions {
            signing: opts.sign.into(),
            repair: false,
        },
    )
}

/// The distance volume of `mesh` on `grid` with any sign rule, after repairing a copy of the
/// mesh when asked. Pseudonormal and paper signing are exactly [`mesh_distance`]'s. Winding
/// numbers sign the zero set (fast hierarchical evaluation), then regions as for pseudonormals;
/// a region whose zero-set samples disagree (it reaches through a hole) is signed sample by
/// sample instead.
pub fn mesh_distance_with(
    mesh: &Mesh,
    grid: &Grid,
    opts: &SignOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    mesh_distance_with_progress(mesh, grid, opts, Progress::NONE)
}

/// [`mesh_distance_with`] reporting to `progress` ([`Stage::Distance`]) as it goes: per slab
/// of the zero set, per plane of each closest-point sweep, per few hundred winding numbers;
/// the callback can cancel it ([`crate::Error::Cancelled`]) at any report.
pub fn mesh_distance_with_progress(
    mesh: &Mesh,
    grid: &Grid,
    opts: &SignOptions,
    progress: Progress<'_>,
) -> Result<(Volume<f32>, DistanceStats)> {
    mesh.validate("mesh")?;
    progress.report(Stage::Distance, 0.0)?;
    let t0 = Instant::now();
    let mut repaired = None;
    let mut repair_report = None;
    if opts.repair {
        let mut m = mesh.clone();
        repair_report = Some(repair::repair(&mut m));
        m.validate("mesh after repair (every triangle was degenerate)")?;
        repaired = Some(m);
    }
    let mesh = repaired.as_ref().unwrap_or(mesh);
    let time_repair = t0.elapsed();
    let (signing, auto_reason) = match opts.signing {
        Signing::Auto => {
            let (s, why) = choose_signing(mesh);
            (s, Some(why))
        }
        Signing::Scalar => {
            return Err(crate::Error::invalid(
                "the scalar sign rule is for fields (f >= f0), not meshes",
            ))
        }
        s => (s, None),
    };
    let (vol, mut stats) = transform(mesh, grid, signing, progress)?;
    stats.signing = signing;
    stats.auto_reason = auto_reason;
    stats.repair = repair_report;
    stats.time_repair = time_repair;
    Ok((vol, stats))
}

/// Where each step of the transform ends, as a fraction of it (about their shares of its time
/// at resolutions 128 to 256): the field's arrays, faces left out (winding numbers only),
/// zero set, closest-point sweeps; signing takes the rest. Winding numbers take most of the
/// time.
fn phase_ends(signing: Signing) -> [f64; 4] {
    match signing {
        Signing::Winding => [0.02, 0.04, 0.07, 0.3],
        _ => [0.06, 0.06, 0.12, 0.9],
    }
}

/// The transform proper, for a rule other than `Auto`.
fn transform(
    mesh: &Mesh,
    grid: &Grid,
    signing: Signing,
    progress: Progress<'_>,
) -> Result<(Volume<f32>, DistanceStats)> {
    if mesh.triangles.len() > sign::MAX_TRIANGLES {
        return Err(crate::Error::TooLarge(format!(
            "mesh has {} triangles; at most {} are supported",
            mesh.triangles.len(),
            sign::MAX_TRIANGLES
        )));
    }
    let [alloc_end, faces_end, zero_end, sweep_end] = phase_ends(signing);
    let mut field = Field::new_with(*grid, progress.part(0.0, alloc_end))?;

    // Winding numbers: the tree over the whole mesh signs; the distance is to the faces that
    // bound the solid {|w| > 1/2}, so surfaces inside it (overlaps, a shell in a shell) leave
    // no near-zero trough that the codec could break into spurious pieces.
    let mut stats = DistanceStats::default();
    let mut tree = None;
    let trimmed;
    let mut mesh = mesh;
    if signing == Signing::Winding {
        let t = Instant::now();
        let fast = FastWinding::new(mesh)?;
        progress.check()?;
        let (m, dropped) =
            winding::boundary_faces_with(&fast, mesh, progress.part(alloc_end, faces_end))?;
        stats.internal_dropped = dropped;
        if dropped > 0 && !m.triangles.is_empty() {
            trimmed = m;
            mesh = &trimmed;
        }
        tree = Some(fast);
        stats.time_winding = t.elapsed();
    }
    let t0 = Instant::now();
    let method = signing.method().unwrap_or(SampleSign::Pseudonormal);
    // The sign rule (mostly sequential) is built while the zero set is found.
    let (signs, band) = rayon::join(
        || sign::SignRule::new(mesh, method),
        || {
            let part = progress.part(faces_end, zero_end);
            zero_set::closest_points_with(mesh, &mut field, part)
        },
    );
    let band = band?;
    zero_set::sign(mesh, &signs, &mut field, &band);
    stats.zero_set = band.len();
    // Only zero-set samples can be ambiguous.
    stats.ambiguous = band.iter().filter(|&&s| field.amb[s as usize]).count();
    stats.time_zero_set = t0.elapsed();

    let t1 = Instant::now();
    // Only the paper's rule reads the signs that travel with closest points; the others sign
    // every sample afterwards.
    let sweeps = progress.part(zero_end, sweep_end);
    stats.updates = if signing == Signing::Paper {
        propagate::propagate_with(&mut field, sweeps)?
    } else {
        propagate::propagate_closest_with(&mut field, sweeps)?
    };
    stats.time_sweep = t1.elapsed();
    let signing_part = progress.part(sweep_end, 1.0);
    let mut winding_sign = false;
    match signing {
        Signing::Paper => stats.resolved_by_majority = propagate::resolve_signs(&mut field),
        Signing::Pseudonormal | Signing::Auto | Signing::Scalar => {
            signs.sign_from_features(mesh, &mut field, &band);
            signing_part.report(Stage::Distance, 0.3)?;
            stats.resolved_by_majority = propagate::sign_regions(&mut field, &band);
        }
        Signing::Winding => {
            let t2 = Instant::now();
            let tree = match tree.take() {
                Some(t) => t,
                None => FastWinding::new(mesh)?,
            };
            let tree = &tree;
            let (regions, evaluated) =
                winding::sign_field_with(tree, &mut field, &band, signing_part)?;
            stats.resolved_by_majority = regions;
            stats.winding_evaluations = evaluated;
            stats.time_winding += t2.elapsed();
            winding_sign = true;
        }
        Signing::Unsigned => field.sign.iter_mut().for_each(|s| *s = 1),
    }
    stats.time_propagation = t1.elapsed();
    let outside_zero_set = (grid.len() - stats.zero_set).max(1);
    stats.updates_per_sample = stats.updates as f64 / outside_zero_set as f64;

    // Winding numbers are orientation-free (inside where |w| > 1/2); unsigned has no sign.
    if signs.inward() && !winding_sign && signing != Signing::Unsigned {
        stats.flipped = true;
        for s in &mut field.sign {
            *s = -*s;
        }
    }
    signing_part.report(Stage::Distance, 1.0)?;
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
    let queue = match opts.rule {
        isosurface::ZeroSetRule::Linear => {
            isosurface::initialise(scalar, &values, opts, &mut field)
        }
        isosurface::ZeroSetRule::Surface => {
            isosurface::initialise_surface(scalar, &values, opts.iso, &mut field)?
        }
    };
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
    stats.updates = propagate::propagate_closest(&mut field);
    stats.time_propagation = t1.elapsed();
    let outside_zero_set = (grid.len() - stats.zero_set).max(1);
    stats.updates_per_sample = stats.updates as f64 / outside_zero_set as f64;
    Ok((field.to_volume(), stats))
}
