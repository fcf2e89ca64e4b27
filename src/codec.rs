//! The whole codec: a mesh or distance volume in, `.sdv` bytes out, and any prefix of those
//! bytes back to a distance volume at any resolution level. Each step calls one stage:
//! [`distance`](crate::distance) → [`quantize`] → [`lifting`] → [`threshold`] →
//! [`coder`] → [`format`], and back.

use crate::coder::{self, CoderOptions, Entropy, PassKind};
use crate::distance::{mesh_distance_with_progress, DistanceStats, SignOptions, Signing};
use crate::format::{self, header, Header, PassEntry, SdvFile, SubbandEntry, UpAxis};
use crate::progress::{Progress, Stage};
use crate::source::{read_range, ByteSource};
use crate::threshold::{threshold, ThresholdMode, ThresholdStats};
use crate::volume::Sizing;
use crate::wavelet::{estimate, lifting, quantize, Layout};
use crate::{Error, Grid, Mesh, Result, Volume};
use std::time::{Duration, Instant};

/// Everything an encoder can be told.
#[derive(Clone, Debug, PartialEq)]
pub struct EncodeOptions {
    /// Grid for a mesh (ignored when encoding a volume).
    pub sizing: Sizing,
    /// The sign rule for a mesh; after encoding, the rule actually used is in the header.
    pub sign: Signing,
    /// Repair a mesh before signing (merge seams, orient pieces, drop degenerate faces).
    pub repair: bool,
    /// Quantisation step `q` as a fraction of the cell width.
    pub quant: f64,
    /// Which coefficients the thresholding drops (paper V.B).
    pub threshold: ThresholdMode,
    /// The entropy coder of the payload (spec §13.9).
    pub entropy: Entropy,
    /// Largest file size in bytes; the payload is cut at the pass or byte that fits.
    pub max_bytes: Option<usize>,
    /// Lifting steps; `None` picks the most levels that leave a low-pass block of ≥ 2 samples.
    pub steps: Option<usize>,
    /// Bit order across subbands (paper VIII).
    pub weighting: Weighting,
    /// The up direction of the input's coordinates, recorded in HEAD (spec/SDV.md §5); a file
    /// that records one is version 1.1, one that does not 1.0.
    pub up: Option<UpAxis>,
    /// How deep the file goes: to the floor of its grid (the default) or every bit plane.
    pub depth: Depth,
}

/// Where a file ends (DESIGN.md "Depth"): every bit plane, or the first pass after which the
/// surface no longer improves measurably against its reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Depth {
    /// Every bit plane down to the quantisation step: the whole coding.
    Full,
    /// The shortest whole-pass prefix whose decoded surface is within `tolerance_db` of the
    /// full-depth file's PSNR, both measured by the encoder against the reference surface (the
    /// input mesh, a field's isosurface, or a volume's own zero set) with
    /// [`FLOOR_SAMPLES`] samples. The passes after it only move the surface about the grid's
    /// floor (marching cubes on cells of this width cannot show what they add).
    Floor {
        /// The PSNR the file may give up against full depth, in dB.
        tolerance_db: f64,
    },
}

/// The default [`Depth::Floor`] tolerance: 0.1 dB. Issue 25 allows 0.2 dB against full depth
/// as any other measurement sees it; the encoder's difference of two PSNRs with
/// [`FLOOR_SAMPLES`] samples spreads over sample seeds by 0.006-0.028 dB (standard deviation)
/// where the two surfaces measure close, as at a stop (bench/results/floor.md), so 0.1 dB
/// leaves more than three of those to the allowance.
pub const FLOOR_TOLERANCE_DB: f64 = 0.1;

/// Samples per surface of the encoder's own measurement for [`Depth::Floor`] (as `--psnr`).
pub const FLOOR_SAMPLES: usize = 200_000;

impl Default for Depth {
    fn default() -> Self {
        Depth::Floor {
            tolerance_db: FLOOR_TOLERANCE_DB,
        }
    }
}

/// The samples of `v` at either end of a grid edge that crosses `iso`, in a fixed order: the
/// samples that place the marching-cubes surface.
fn near_surface(v: &Volume<f32>, iso: f32) -> Vec<usize> {
    let [nx, ny, nz] = v.grid.dims;
    let stride = [1, nx, nx * ny];
    let mut near = vec![false; v.data.len()];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let a = i + nx * (j + ny * k);
                for (axis, &s) in stride.iter().enumerate() {
                    if [i, j, k][axis] + 1 < v.grid.dims[axis]
                        && (v.data[a] < iso) != (v.data[a + s] < iso)
                    {
                        near[a] = true;
                        near[a + s] = true;
                    }
                }
            }
        }
    }
    (0..near.len()).filter(|&i| near[i]).collect()
}

/// Where [`Depth::Floor`] ended a file, and what it measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorStop {
    /// Passes the file keeps.
    pub passes: usize,
    /// The bit plane of the last pass kept.
    pub plane: u8,
    /// PSNR (dB) of the file's surface against the reference.
    pub psnr: f64,
    /// PSNR (dB) of the full-depth file's surface against the reference.
    pub psnr_full: f64,
    /// Bytes of the full-depth file.
    pub bytes_full: usize,
    /// True when the reference was a surface given to the encoder (the input mesh or a
    /// field's isosurface); false when it was the volume's own zero set.
    pub given_reference: bool,
}

/// Per-subband bit shifts that decide which subband's bits are sent first (paper VIII).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Weighting {
    /// All shifts zero: plain SPIHT order, by coefficient magnitude alone.
    None,
    /// One bit per level: subband `j` is shifted by `j / 3` and the low-pass block by the
    /// number of levels. A level-`l` wavelet's support meets about `4^l` times more surface
    /// than a finest one, so its error weighs `2^l` more in the RMS surface error.
    Surface,
    /// Explicit shifts: one per subband, then one for the low-pass block.
    Shifts(Vec<u8>),
}

impl Weighting {
    /// The shifts for `layout`: one per subband, then the low-pass block.
    pub fn shifts(&self, layout: &Layout) -> Vec<u8> {
        let n = layout.len();
        match self {
            Weighting::None => vec![0; n + 1],
            Weighting::Surface => (0..=n).map(|j| (j / 3).min(31) as u8).collect(),
            Weighting::Shifts(w) => w.clone(),
        }
    }
}

impl Default for EncodeOptions {
    fn default() -> Self {
        EncodeOptions {
            sizing: Sizing::Resolution(128),
            sign: Signing::Auto,
            repair: true,
            quant: 1.0 / 64.0,
            threshold: ThresholdMode::Sphere,
            entropy: Entropy::Arithmetic,
            max_bytes: None,
            steps: None,
            weighting: Weighting::Surface,
            up: None,
            depth: Depth::default(),
        }
    }
}

/// Most levels `Layout::default_steps` is allowed to pick.
pub const MAX_LEVELS: usize = 8;

/// What the encoder did.
#[derive(Clone, Debug)]
pub struct EncodeReport {
    /// The grid of the volume.
    pub grid: Grid,
    /// What the distance transform did (meshes only).
    pub distance: Option<DistanceStats>,
    /// What the thresholding kept.
    pub threshold: ThresholdStats,
    /// Lifting steps.
    pub steps: usize,
    /// The most significant bit plane coded.
    pub top_plane: u8,
    /// Passes in the file, and how many a complete coding has.
    pub passes: usize,
    /// Passes a complete coding has.
    pub passes_total: usize,
    /// Bytes before the payload (signature, HEAD, BAND, PASS, meta, DATA framing).
    pub overhead: usize,
    /// Bytes of the file.
    pub bytes: usize,
    /// Time spent on quantisation, lifting and thresholding.
    pub time_transform: Duration,
    /// Time spent coding (with [`Depth::Floor`], the measurement that ends the file too).
    pub time_coding: Duration,
    /// Where [`Depth::Floor`] ended the file; `None` at full depth (asked for, or when no
    /// prefix surface is measurable: the full-depth file has no surface).
    pub floor: Option<FloorStop>,
}

/// The signed-distance volume of a mesh on a grid around it (paper IV), and the options with
/// the sign rule actually used in place of `auto`.
pub fn mesh_volume(
    mesh: &Mesh,
    opts: &EncodeOptions,
) -> Result<(Volume<f32>, DistanceStats, EncodeOptions)> {
    mesh_volume_with(mesh, opts, Progress::NONE)
}

/// [`mesh_volume`] reporting to `progress` as the distance transform goes, which can cancel it.
fn mesh_volume_with(
    mesh: &Mesh,
    opts: &EncodeOptions,
    progress: Progress<'_>,
) -> Result<(Volume<f32>, DistanceStats, EncodeOptions)> {
    mesh.validate("mesh")?;
    let (lo, hi) = mesh
        .bounds()
        .ok_or_else(|| Error::invalid("mesh has no triangles"))?;
    let grid = Grid::around(lo, hi, opts.sizing)?;
    let sign = SignOptions {
        signing: opts.sign,
        repair: opts.repair,
    };
    let (vol, stats) = mesh_distance_with_progress(mesh, &grid, &sign, progress)?;
    progress.report(Stage::Distance, 1.0)?;
    let used = EncodeOptions {
        sign: stats.signing,
        ..opts.clone()
    };
    Ok((vol, stats, used))
}

/// Encodes a mesh: distance transform on a grid around it, then [`encode_volume`].
pub fn encode_mesh(mesh: &Mesh, opts: &EncodeOptions) -> Result<(Vec<u8>, EncodeReport)> {
    encode_mesh_with(mesh, opts, Progress::NONE)
}

/// The share of a mesh encode's progress that the distance transform takes (about its share of
/// the time at resolutions 128 to 256): most of it with winding numbers, under half without;
/// `auto` chooses winding numbers for open meshes, which are the common case.
fn distance_share(sign: Signing) -> f64 {
    match sign {
        Signing::Winding => 0.8,
        Signing::Auto => 0.6,
        _ => 0.45,
    }
}

/// [`encode_mesh`] reporting to `progress` as it goes (per slab, plane, sweep, bit plane),
/// which can cancel it ([`Error::Cancelled`]) at any report.
pub fn encode_mesh_with(
    mesh: &Mesh,
    opts: &EncodeOptions,
    progress: Progress<'_>,
) -> Result<(Vec<u8>, EncodeReport)> {
    let share = distance_share(opts.sign);
    let (vol, stats, opts) = mesh_volume_with(mesh, opts, progress.part(0.0, share))?;
    let (bytes, mut report) =
        encode_volume_against_with(&vol, Some(mesh), &opts, progress.part(share, 1.0))?;
    report.distance = Some(stats);
    Ok((bytes, report))
}

/// Encodes a signed-distance volume (negative inside): quantise, lift, threshold, code, wrap.
pub fn encode_volume(vol: &Volume<f32>, opts: &EncodeOptions) -> Result<(Vec<u8>, EncodeReport)> {
    encode_volume_with(vol, opts, Progress::NONE)
}

/// The share of a volume encode's progress that the transform takes; coding takes the rest.
const TRANSFORM_SHARE: f64 = 0.15;

/// [`encode_volume`] reporting to `progress` (transform, then coding), which can cancel it.
/// [`Depth::Floor`] measures against the volume's own zero set.
pub fn encode_volume_with(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    progress: Progress<'_>,
) -> Result<(Vec<u8>, EncodeReport)> {
    encode_volume_against_with(vol, None, opts, progress)
}

/// [`encode_volume`] of a volume made from `reference` (a mesh, or a field's isosurface): with
/// [`Depth::Floor`] the file ends where its surface stops improving against `reference`.
pub fn encode_volume_against(
    vol: &Volume<f32>,
    reference: &Mesh,
    opts: &EncodeOptions,
) -> Result<(Vec<u8>, EncodeReport)> {
    encode_volume_against_with(vol, Some(reference), opts, Progress::NONE)
}

/// The share of a volume encode's progress that coding takes when [`Depth::Floor`] measures
/// after it (the measurement the rest, up to 0.98).
const FLOOR_CODING_END: f64 = 0.6;

/// [`encode_volume_against`] reporting to `progress`, which can cancel it; `None` for the
/// volume's own zero set as the reference.
pub fn encode_volume_against_with(
    vol: &Volume<f32>,
    reference: Option<&Mesh>,
    opts: &EncodeOptions,
    progress: Progress<'_>,
) -> Result<(Vec<u8>, EncodeReport)> {
    if let Depth::Floor { tolerance_db } = opts.depth {
        if !(tolerance_db.is_finite() && tolerance_db >= 0.0) {
            return Err(Error::invalid(format!(
                "depth tolerance {tolerance_db} dB must be a finite number of dB, 0 or more"
            )));
        }
    }
    let grid = vol.grid;
    if vol.data.len() != grid.checked_len()? {
        return Err(Error::invalid(
            "volume: sample count does not match its grid",
        ));
    }
    if !(opts.quant.is_finite() && opts.quant > 0.0) {
        return Err(Error::invalid(format!(
            "quantisation step {} must be a positive fraction of the cell",
            opts.quant
        )));
    }
    let q = opts.quant * grid.h;
    quantize::check_step(q)?;
    let steps = opts
        .steps
        .unwrap_or_else(|| Layout::default_steps(grid.dims, 2, MAX_LEVELS));
    if steps > u8::MAX as usize {
        return Err(Error::invalid(format!(
            "{steps} lifting steps is more than 255"
        )));
    }
    let layout = Layout::new(grid.dims, steps)?;

    progress.report(Stage::Transform, 0.0)?;
    let t0 = Instant::now();
    let (coeffs, tstats) = transform_with(
        vol,
        &layout,
        q,
        opts.threshold,
        progress.part(0.0, TRANSFORM_SHARE),
    )?;
    let time_transform = t0.elapsed();
    progress.report(Stage::Coding, TRANSFORM_SHARE)?;

    let t1 = Instant::now();
    let coding_end = match opts.depth {
        Depth::Full => 0.98,
        Depth::Floor { .. } => FLOOR_CODING_END,
    };
    let weights = opts.weighting.shifts(&layout);
    let full = coder::encode_with(
        &coeffs,
        &layout,
        &CoderOptions {
            entropy: opts.entropy,
            weights: weights.clone(),
            max_bytes: None,
            scale: coder::scale(grid.h, q),
        },
        progress.part(TRANSFORM_SHARE, coding_end),
    )?;
    let passes_total = full.passes.len();
    let mut file = SdvFile {
        header: Header {
            version_major: header::VERSION_MAJOR,
            version_minor: Header::minor_for(opts.up),
            dims: grid.dims.map(|n| n as u32),
            origin: grid.origin,
            cell: grid.h,
            quant_step: q,
            steps: steps as u8,
            entropy: match opts.entropy {
                Entropy::Arithmetic => header::ENTROPY_ARITHMETIC,
                Entropy::RawDeflate => header::ENTROPY_RAW_DEFLATE,
            },
            top_plane: full.top_plane,
            sign_method: match opts.sign {
                Signing::Paper => header::SIGN_PAPER,
                Signing::Pseudonormal => header::SIGN_PSEUDONORMAL,
                Signing::Winding => header::SIGN_WINDING,
                Signing::Unsigned => header::SIGN_UNSIGNED,
                // A volume given directly carries its own signs (`auto` only chooses for a
                // mesh, and `encode_mesh` names the rule it used).
                Signing::Scalar | Signing::Auto => header::SIGN_SCALAR,
            },
            threshold_mode: match opts.threshold {
                ThresholdMode::None => header::THRESHOLD_NONE,
                ThresholdMode::Sphere => header::THRESHOLD_DISTANCE,
                ThresholdMode::Support => header::THRESHOLD_SUPPORT,
            },
            flags: 0,
            up: opts.up,
        },
        subbands: SubbandEntry::table(&layout, &weights),
        passes: pass_entries(&full.passes),
        payload: full.payload,
        meta: Some(format!("libsdv {}", env!("CARGO_PKG_VERSION"))),
    };
    let floor = match opts.depth {
        Depth::Full => None,
        Depth::Floor { tolerance_db } => floor_stop(
            &mut file,
            vol,
            reference,
            tolerance_db,
            progress.part(coding_end, 0.98),
        )?,
    };
    if let Some(max) = opts.max_bytes {
        fit_to_size(&mut file, max)?;
    }
    file.validate()?;
    let bytes = format::write(&file);
    progress.report(Stage::Coding, 1.0)?;
    let report = EncodeReport {
        grid,
        distance: None,
        threshold: tstats,
        steps,
        top_plane: file.header.top_plane,
        passes: file.passes.len(),
        passes_total,
        overhead: bytes.len() - file.payload.len(),
        bytes: bytes.len(),
        time_transform,
        time_coding: t1.elapsed(),
        floor,
    };
    Ok((bytes, report))
}

/// [`Depth::Floor`]: ends the full-depth `file` after the fewest passes whose decoded surface
/// is within `tolerance_db` of the whole file's PSNR against `reference` (or `vol`'s own zero
/// set), both by the Metro-style metric with [`FLOOR_SAMPLES`] samples. Binary search over
/// pass boundaries, once the last pass is found to gain less than the tolerance: two decodes,
/// surfaces and comparisons when it gains more (the floor is not reached), else about
/// log2(passes) + 2 decodes and a surface and comparison for those near the floor. Leaves
/// `file` whole and returns `None` when the whole file decodes to no surface.
fn floor_stop(
    file: &mut SdvFile,
    vol: &Volume<f32>,
    reference: Option<&Mesh>,
    tolerance_db: f64,
    progress: Progress<'_>,
) -> Result<Option<FloorStop>> {
    use crate::metric::{compare, CompareOptions};
    let given_reference = reference.is_some();
    let bytes = format::write(file);
    let dec = Decoder::open(&bytes)?;
    let iso = dec.surface_iso(vol.grid.h);
    let own;
    let reference = match reference {
        Some(m) => m,
        None => {
            own = crate::surface::try_extract_mesh_at(vol, iso)?;
            &own
        }
    };
    if reference.triangles.is_empty() {
        return Ok(None);
    }
    let metric = CompareOptions {
        samples: FLOOR_SAMPLES,
        ..CompareOptions::default()
    };
    let n = file.passes.len();
    // Each measurement is a step: the whole file, then about log2(n) prefixes.
    let steps = (usize::BITS - n.leading_zeros()) as f64 + 1.0;
    let done = std::cell::Cell::new(0.0);
    let step = || -> Result<()> {
        progress.report(Stage::Coding, (done.get() / steps).min(1.0))?;
        done.set(done.get() + 1.0);
        Ok(())
    };
    let surface_psnr = |v: &Volume<f32>| -> Result<Option<crate::metric::Comparison>> {
        let m = crate::surface::try_extract_mesh_at(v, iso)?;
        if m.triangles.is_empty() {
            return Ok(None);
        }
        Ok(Some(compare(reference, &m, &metric)?))
    };
    step()?;
    let whole = dec.decode(Budget::All, 0)?.volume;
    let Some(full) = surface_psnr(&whole)? else {
        return Ok(None);
    };
    if n == 0 {
        return Ok(None);
    }
    let near = near_surface(&whole, iso);
    // A prefix whose samples next to the surface are off from the whole file's by more than
    // this (RMS, world units) is not at the floor: its surface moves about as much (the ratio
    // of the two measured 0.85-1.2, bench/results/floor.md), half again the whole file's RMS
    // error against the reference, which puts it about 3 dB or more below the whole file
    // (10 log10(1 + 1.5^2) less what the two errors share: past the floor prefixes wobble by
    // 0.2 dB, not 3). Such a prefix counts as short of the target without measuring its
    // surface, which saves the comparisons far from the floor.
    let far = 1.5 * full.rms * full.diagonal;
    let psnr_at = |k: usize| -> Result<f64> {
        step()?;
        let v = dec.decode(Budget::Passes(k), 0)?.volume;
        let off2 = near
            .iter()
            .map(|&i| (v.data[i] as f64 - whole.data[i] as f64).powi(2))
            .sum::<f64>();
        if off2 > far * far * near.len() as f64 {
            return Ok(f64::NEG_INFINITY);
        }
        Ok(surface_psnr(&v)?.map_or(f64::NEG_INFINITY, |c| c.psnr))
    };
    // The floor is reached when the last pass gains less than the tolerance; then the file
    // ends at the first pass boundary within it (quality grows with passes until the floor;
    // past it a prefix may measure either side of the whole file).
    let psnr_full = full.psnr;
    let target = psnr_full - tolerance_db;
    let (mut lo, mut hi, mut psnr) = (1usize, n, psnr_full);
    if n > 1 {
        let p = psnr_at(n - 1)?;
        if p >= target {
            (hi, psnr) = (n - 1, p);
        } else {
            lo = n;
        }
    }
    while lo < hi {
        let mid = (lo + hi) / 2;
        let p = psnr_at(mid)?;
        if p >= target {
            (hi, psnr) = (mid, p);
        } else {
            lo = mid + 1;
        }
    }
    progress.report(Stage::Coding, 1.0)?;
    let bytes_full = bytes.len();
    file.passes.truncate(hi);
    file.payload.truncate(file.passes[hi - 1].end as usize);
    Ok(Some(FloorStop {
        passes: hi,
        plane: file.passes[hi - 1].plane,
        psnr,
        psnr_full,
        bytes_full,
        given_reference,
    }))
}

/// Cuts `file` to at most `max` bytes: the longest payload prefix that fits beside the
/// headers it needs, the pass index listing only the passes that prefix completes (so a shorter
/// index leaves more room for payload).
fn fit_to_size(file: &mut SdvFile, max: usize) -> Result<()> {
    // Headers with the first `k` passes listed and no payload (held aside meanwhile).
    let mut payload = std::mem::take(&mut file.payload);
    let overhead = |k: usize| {
        format::write(&SdvFile {
            passes: file.passes[..k].to_vec(),
            ..file.clone()
        })
        .len()
    };
    let len = payload.len();
    let ends: Vec<usize> = file.passes.iter().map(|p| p.end as usize).collect();
    // The payload length L lists the passes with end ≤ L; file size L + overhead grows with L,
    // so the longest L that fits has the most passes that fit.
    for k in (0..=ends.len()).rev() {
        let lo = if k == 0 { 0 } else { ends[k - 1] };
        let hi = ends.get(k).map_or(len, |&e| e.saturating_sub(1).min(len));
        let Some(cap) = max.checked_sub(overhead(k)) else {
            continue;
        };
        let cut = hi.min(cap);
        if cut >= lo {
            payload.truncate(cut);
            file.payload = payload;
            file.passes.truncate(k);
            return Ok(());
        }
    }
    let need = overhead(0);
    file.payload = payload;
    Err(Error::invalid(format!(
        "size {max} bytes is smaller than the {need} bytes of headers this file needs"
    )))
}

/// The coefficients the coder receives: distances quantised by `q`, lifted by every step of
/// `layout`, then thresholded (paper V).
pub fn transform(
    vol: &Volume<f32>,
    layout: &Layout,
    q: f64,
    mode: ThresholdMode,
) -> (Vec<i32>, ThresholdStats) {
    transform_with(vol, layout, q, mode, Progress::NONE).expect("no progress, no cancel")
}

/// What the coefficients of [`transform`] over `steps` lifting steps at `opts.quant`,
/// thresholded by `mode`, reconstruct to exactly (every bit plane): the paper's verification
/// step (V.B) compares the surface of this volume for `opts.threshold` with the one for
/// [`ThresholdMode::None`].
///
/// Errors: a grid with fewer than 2 samples along an axis, or more `steps` than it allows.
pub fn lossless_volume(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    steps: usize,
    mode: ThresholdMode,
) -> Result<Volume<f32>> {
    let layout = Layout::new(vol.grid.dims, steps)?;
    let q = opts.quant * vol.grid.h;
    let (mut coeffs, _) = transform(vol, &layout, q, mode);
    lifting::inverse(&mut coeffs, &layout);
    Ok(Volume {
        grid: vol.grid,
        data: quantize::dequantize(&coeffs, q),
    })
}

/// [`transform`] reporting to `progress` after each lifting step, which can cancel it.
fn transform_with(
    vol: &Volume<f32>,
    layout: &Layout,
    q: f64,
    mode: ThresholdMode,
    progress: Progress<'_>,
) -> Result<(Vec<i32>, ThresholdStats)> {
    let mut coeffs = quantize::quantize(&vol.data, q);
    progress.report(Stage::Transform, 0.1)?;
    lifting::forward_with(&mut coeffs, layout, progress.part(0.1, 0.8))?;
    let stats = threshold(&mut coeffs, layout, vol, mode);
    progress.report(Stage::Transform, 1.0)?;
    Ok((coeffs, stats))
}

fn pass_entries(passes: &[coder::Pass]) -> Vec<PassEntry> {
    passes
        .iter()
        .map(|p| PassEntry {
            plane: p.plane,
            kind: match p.kind {
                PassKind::Sorting => header::PASS_SORTING,
                PassKind::Refinement => header::PASS_REFINEMENT,
            },
            end: p.end as u32,
        })
        .collect()
}

/// How much of a file to decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Budget {
    /// Everything present.
    All,
    /// The first this many bytes of the file.
    Bytes(usize),
    /// The first this many coding passes.
    Passes(usize),
}

/// How a decoder reconstructs the coefficients a prefix leaves unknown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reconstruction {
    /// The middle of each remaining interval, 0 for insignificant coefficients (spec/SDV.md
    /// §13.8): the volume the conformance hashes describe.
    Midpoint,
    /// As `Midpoint`, but insignificant detail coefficients take the smooth estimate of
    /// §13.8a within their bound (closer surfaces from prefixes).
    #[default]
    Estimated,
}

/// An opened `.sdv` file (or a prefix of one).
#[derive(Clone, Debug)]
pub struct Decoder {
    read: format::Read,
    layout: Layout,
}

/// A decoded distance volume and what it took.
#[derive(Clone, Debug)]
pub struct Decoded {
    /// The distance volume (world units).
    pub volume: Volume<f32>,
    /// File bytes that contributed (headers included).
    pub bytes_used: usize,
    /// Passes decoded completely.
    pub passes_complete: usize,
    /// True when every pass was decoded.
    pub complete: bool,
}

/// What a decoder may allocate: a file whose grid exceeds these is refused before anything is
/// allocated for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Most samples in the full-resolution grid.
    pub max_samples: usize,
    /// Most bytes of working memory (about [`DECODE_BYTES_PER_SAMPLE`] per sample).
    pub max_memory: u64,
}

/// Working memory of a decode, per sample of the full grid: the coefficients, the coder's
/// per-coefficient state and lists, the coarse copy and the distances.
pub const DECODE_BYTES_PER_SAMPLE: u64 = 32;

impl Default for Limits {
    /// 2^28 samples (a 645³ grid), and at most 8 GiB or the memory available, whichever is less.
    fn default() -> Self {
        let avail = crate::volume::available_memory().unwrap_or(u64::MAX);
        Limits {
            max_samples: 1 << 28,
            max_memory: avail.min(8 << 30),
        }
    }
}

/// `TooLarge` when a file with `h` exceeds `limits` (checked before anything is allocated).
pub(crate) fn check_limits(h: &Header, limits: &Limits) -> Result<()> {
    let [nx, ny, nz] = h.dims;
    let n = nx as u64 * ny as u64 * nz as u64;
    if n > limits.max_samples as u64 {
        return Err(Error::TooLarge(format!(
            "grid {nx}x{ny}x{nz} has {n} samples; this decoder's limit is {}",
            limits.max_samples
        )));
    }
    let need = n.saturating_mul(DECODE_BYTES_PER_SAMPLE);
    if need > limits.max_memory {
        return Err(Error::TooLarge(format!(
            "grid {nx}x{ny}x{nz} needs about {} MiB to decode; the limit is {} MiB",
            need >> 20,
            limits.max_memory >> 20
        )));
    }
    Ok(())
}

impl Decoder {
    /// Reads and checks the headers of `bytes`, which may be any prefix of a file that
    /// reaches the payload, within the default [`Limits`].
    pub fn open(bytes: &[u8]) -> Result<Decoder> {
        Decoder::open_with(bytes, &Limits::default())
    }

    /// [`Decoder::open`] within `limits`: [`Decoder::open_source`] over a slice.
    pub fn open_with(bytes: &[u8], limits: &Limits) -> Result<Decoder> {
        Decoder::open_source(&bytes, limits)
    }

    /// Opens the file `src` holds (or a prefix of one), within `limits`: reads the header
    /// chunks, checks the grid against `limits` before anything is allocated for it, then
    /// reads the payload, all through [`ByteSource::read_at`]. A source in memory is
    /// borrowed, not copied. The errors are [`Decoder::open`]'s for the same bytes (for a
    /// source of unknown length, trailing bytes are counted up to one).
    pub fn open_source(src: &dyn ByteSource, limits: &Limits) -> Result<Decoder> {
        if let Some(bytes) = src.as_bytes() {
            return Decoder::from_read(format::read(bytes)?, limits);
        }
        let len = src.len().map(|n| usize::try_from(n).unwrap_or(usize::MAX));
        let cap = |n: usize| len.map_or(n, |l| n.min(l));
        // The header: a growing prefix, until it reaches the payload or the source ends.
        let mut bytes = Vec::new();
        let mut want = cap(4096);
        let read = loop {
            let more = read_range(src, bytes.len() as u64, want - bytes.len())?;
            let ended = bytes.len() + more.len() < want || len == Some(want);
            bytes.extend_from_slice(&more);
            match format::read(&bytes) {
                Err(Error::Truncated { need, .. }) if !ended => {
                    want = cap(need.max(2 * bytes.len()));
                }
                r => break r?,
            }
        };
        let end = read.payload_offset + read.payload_total + 4;
        // The header alone first: a grid beyond the limits reads no payload.
        Decoder::from_read(read, limits)?;
        // The rest of the file, and a byte past its end (or all that is there) to tell
        // trailing bytes.
        let to = len.unwrap_or(end + 1).max(end);
        if bytes.len() < to {
            let more = read_range(src, bytes.len() as u64, to - bytes.len())?;
            bytes.extend_from_slice(&more);
        }
        Decoder::from_read(format::read(&bytes)?, limits)
    }

    /// The decoder of what [`format::read`] found, within `limits`.
    pub(crate) fn from_read(read: format::Read, limits: &Limits) -> Result<Decoder> {
        let layout = read.file.header.validate()?;
        quantize::check_step(read.file.header.quant_step)?;
        check_limits(&read.file.header, limits)?;
        Ok(Decoder { read, layout })
    }

    /// The HEAD chunk (spec §5).
    pub fn header(&self) -> &Header {
        &self.read.file.header
    }
    /// The up axis the file records (HEAD `up`, spec/SDV.md §5), `None` when it records none.
    pub fn up(&self) -> Option<UpAxis> {
        self.read.file.header.up
    }
    /// The level set that is the file's surface, on a decoded grid of cell `h`: 0 for signed
    /// files, half a cell for unsigned ones (spec §5 `sign_method` 3: a sheet has no inside,
    /// so its surface is a shell around it).
    pub fn surface_iso(&self, h: f64) -> f32 {
        if self.header().sign_method == header::SIGN_UNSIGNED {
            (0.5 * h) as f32
        } else {
            0.0
        }
    }
    /// The subband layout of the grid (spec §12).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// The PASS index (spec §7).
    pub fn passes(&self) -> &[PassEntry] {
        &self.read.file.passes
    }
    /// The BAND entries (spec §6).
    pub fn subbands(&self) -> &[SubbandEntry] {
        &self.read.file.subbands
    }
    /// The META text, if the file has one (spec §9).
    pub fn meta(&self) -> Option<&str> {
        self.read.file.meta.as_deref()
    }
    /// File offset of the first payload byte.
    pub fn payload_offset(&self) -> usize {
        self.read.payload_offset
    }
    /// Payload bytes present, and the length the file declares.
    pub fn payload_present(&self) -> usize {
        self.read.file.payload.len()
    }
    /// The payload length DATA declares.
    pub fn payload_total(&self) -> usize {
        self.read.payload_total
    }
    /// True when the file ends inside its payload.
    pub fn truncated(&self) -> bool {
        self.read.truncated
    }
    /// Levels a decoder may ask for: 0 (full resolution) to `steps / 3`.
    pub fn levels(&self) -> usize {
        self.layout.len() / 3
    }
    /// The grid of the full-resolution volume.
    pub fn grid(&self) -> Grid {
        self.read.file.header.grid()
    }

    /// Decodes `budget` of the file into the distance volume at resolution `level`
    /// (0 = full; level `l` has cell `h · 2^l`).
    pub fn decode(&self, budget: Budget, level: usize) -> Result<Decoded> {
        self.decode_with(budget, level, Reconstruction::Estimated)
    }

    /// [`Decoder::decode`] with the reconstruction of the coefficients a prefix leaves
    /// unknown chosen: the spec's midpoints (§13.8, the conformance volume) or, as `decode`
    /// does, with the smooth estimate of §13.8a (the same volume when the payload is whole).
    pub fn decode_with(
        &self,
        budget: Budget,
        level: usize,
        rec: Reconstruction,
    ) -> Result<Decoded> {
        self.decode_reporting(budget, level, rec, Progress::NONE)
    }

    /// [`Decoder::decode`] reporting to `progress` (the coefficients, then the inverse
    /// transform), which can cancel it ([`Error::Cancelled`]) between the two.
    pub fn decode_with_progress(
        &self,
        budget: Budget,
        level: usize,
        progress: Progress<'_>,
    ) -> Result<Decoded> {
        self.decode_reporting(budget, level, Reconstruction::Estimated, progress)
    }

    fn decode_reporting(
        &self,
        budget: Budget,
        level: usize,
        rec: Reconstruction,
        progress: Progress<'_>,
    ) -> Result<Decoded> {
        self.check_level(level)?;
        progress.report(Stage::Decoding, 0.0)?;
        // The coefficients take about two thirds of a decode's time, the inverse the rest.
        let d = self.decode_coefficients_with(budget, progress.part(0.0, COEFFICIENT_SHARE))?;
        self.reconstruct(d, !self.read.truncated, level, rec, progress)
    }

    /// `Invalid` for a level beyond [`Decoder::levels`].
    pub(crate) fn check_level(&self, level: usize) -> Result<()> {
        if level > self.levels() {
            return Err(Error::invalid(format!(
                "level {level} asked for, but this file has levels 0 to {}",
                self.levels()
            )));
        }
        Ok(())
    }

    /// The rest of a decode once the coefficients `d` are known, the one path of
    /// [`Decoder`] and [`StreamDecoder`](crate::stream::StreamDecoder): the estimate of what
    /// the prefix leaves unknown (§13.8a), the inverse transform to `level` and the
    /// dequantisation; `whole` when every byte of the file is present and checked. Reports
    /// to `progress` from [`COEFFICIENT_SHARE`] to 1.
    pub(crate) fn reconstruct(
        &self,
        d: coder::Decoded,
        whole: bool,
        level: usize,
        rec: Reconstruction,
        progress: Progress<'_>,
    ) -> Result<Decoded> {
        let h = &self.read.file.header;
        progress.report(Stage::Decoding, COEFFICIENT_SHARE)?;
        let bound = self.estimate_bounds(&d, rec);
        let (coarse, extent) = lifting::inverse_into_estimated_with(
            d.coeffs,
            &self.layout,
            level,
            &bound,
            progress.part(COEFFICIENT_SHARE, 0.98),
        )?;
        let full = self.grid();
        let grid = Grid {
            origin: full.origin,
            h: full.h * (1u64 << level) as f64,
            dims: extent,
        };
        progress.report(Stage::Decoding, 1.0)?;
        Ok(Decoded {
            volume: Volume {
                grid,
                data: quantize::dequantize_into(coarse, h.quant_step),
            },
            bytes_used: self.read.payload_offset + d.bytes_used,
            passes_complete: d.passes_complete,
            complete: d.complete && whole,
        })
    }

    /// Per subband, the bound within which `rec` estimates the coefficients of `d` that are
    /// still insignificant (spec/SDV.md §13.8a); all 0 for midpoints or a complete payload.
    pub fn estimate_bounds(&self, d: &coder::Decoded, rec: Reconstruction) -> Vec<i32> {
        match rec {
            Reconstruction::Estimated if !d.complete => {
                let weights: Vec<u8> = self.read.file.subbands.iter().map(|s| s.weight).collect();
                estimate::bounds(self.read.file.header.top_plane, d.passes_complete, &weights)
            }
            _ => vec![0; self.layout.len()],
        }
    }

    /// Decodes `budget` of the payload to wavelet coefficients (paper VI), before the inverse
    /// transform; `bytes_used` counts payload bytes only.
    pub fn decode_coefficients(&self, budget: Budget) -> Result<coder::Decoded> {
        self.decode_coefficients_with(budget, Progress::NONE)
    }

    /// [`Decoder::decode_coefficients`] reporting to `progress` per pass and within passes,
    /// which can cancel it.
    pub fn decode_coefficients_with(
        &self,
        budget: Budget,
        progress: Progress<'_>,
    ) -> Result<coder::Decoded> {
        let payload = &self.read.file.payload;
        let (prefix, max_passes) = self.budget_prefix(budget, payload.len())?;
        self.coefficients_of(&payload[..prefix], max_passes, progress)
    }

    /// The payload bytes (of `present`) and the passes `budget` lets a decode use.
    pub(crate) fn budget_prefix(
        &self,
        budget: Budget,
        present: usize,
    ) -> Result<(usize, Option<usize>)> {
        Ok(match budget {
            Budget::All => (present, None),
            Budget::Passes(k) => (present, Some(k)),
            Budget::Bytes(n) => {
                let off = self.read.payload_offset;
                if n < off {
                    return Err(Error::invalid(format!(
                        "budget of {n} bytes ends inside the headers, which take {off} bytes"
                    )));
                }
                ((n - off).min(present), None)
            }
        })
    }

    /// What the coder needs from the header: the subband weights, the pass ends (§7), the
    /// prediction scale and the entropy coder.
    pub(crate) fn coder_params(&self) -> Result<(Vec<u8>, Vec<usize>, u32, Entropy)> {
        let h = &self.read.file.header;
        let entropy = Entropy::from_u8(h.entropy)?;
        let weights: Vec<u8> = self.read.file.subbands.iter().map(|s| s.weight).collect();
        let ends: Vec<usize> = self
            .read
            .file
            .passes
            .iter()
            .map(|p| p.end as usize)
            .collect();
        Ok((weights, ends, coder::scale(h.cell, h.quant_step), entropy))
    }

    /// One-shot coder decode of `payload` (a prefix of this file's), at most `max_passes`.
    pub(crate) fn coefficients_of(
        &self,
        payload: &[u8],
        max_passes: Option<usize>,
        progress: Progress<'_>,
    ) -> Result<coder::Decoded> {
        let (weights, ends, scale, entropy) = self.coder_params()?;
        coder::decode_with(
            payload,
            &ends,
            &self.layout,
            self.read.file.header.top_plane,
            &weights,
            scale,
            entropy,
            max_passes,
            progress,
        )
    }

    /// This decoder with its payload taken out (the header alone), and the payload.
    pub(crate) fn into_parts(mut self) -> (Decoder, Vec<u8>) {
        let payload = std::mem::take(&mut self.read.file.payload);
        (self, payload)
    }
}

/// The share of a decode's progress that the coefficients take (the inverse the rest).
pub(crate) const COEFFICIENT_SHARE: f64 = 0.65;

/// [`encode_volume_to_psnr`] of the mesh's distance volume, measured against the mesh.
pub fn encode_mesh_to_psnr(
    mesh: &Mesh,
    opts: &EncodeOptions,
    target_psnr: f64,
    samples: usize,
) -> Result<(Vec<u8>, EncodeReport, f64)> {
    encode_mesh_to_psnr_with(mesh, opts, target_psnr, samples, Progress::NONE)
}

/// [`encode_mesh_to_psnr`] reporting to `progress`, which can cancel it between steps.
pub fn encode_mesh_to_psnr_with(
    mesh: &Mesh,
    opts: &EncodeOptions,
    target_psnr: f64,
    samples: usize,
    progress: Progress<'_>,
) -> Result<(Vec<u8>, EncodeReport, f64)> {
    // The search decodes and measures a dozen prefixes: the distance is a smaller share.
    let d = distance_share(opts.sign) / 2.0;
    let (vol, stats, opts) = mesh_volume_with(mesh, opts, progress.part(0.0, d))?;
    let (bytes, mut report, psnr) = encode_volume_to_psnr_with(
        &vol,
        mesh,
        &opts,
        target_psnr,
        samples,
        progress.part(d, 1.0),
    )?;
    report.distance = Some(stats);
    Ok((bytes, report, psnr))
}

/// The shortest prefix of an encoding of `vol` whose decoded surface reaches `target_psnr`
/// against `reference` (dB, by the Metro-style metric with `samples` samples), cut into a file
/// of that size.
///
/// The encoder's own estimate: it decodes prefixes of the full file, extracts their surfaces
/// and measures them against `mesh`, first at pass boundaries, then bisecting bytes inside the
/// pass that crosses the target. Returns the file, its report and the PSNR it reaches; when
/// even the whole file falls short, the whole file and its PSNR.
pub fn encode_volume_to_psnr(
    vol: &Volume<f32>,
    reference: &Mesh,
    opts: &EncodeOptions,
    target_psnr: f64,
    samples: usize,
) -> Result<(Vec<u8>, EncodeReport, f64)> {
    encode_volume_to_psnr_with(vol, reference, opts, target_psnr, samples, Progress::NONE)
}

/// [`encode_volume_to_psnr`] reporting to `progress` (the full encode, each measured prefix,
/// the final cut), which can cancel it between steps.
pub fn encode_volume_to_psnr_with(
    vol: &Volume<f32>,
    reference: &Mesh,
    opts: &EncodeOptions,
    target_psnr: f64,
    samples: usize,
    progress: Progress<'_>,
) -> Result<(Vec<u8>, EncodeReport, f64)> {
    use crate::metric::{compare, CompareOptions};
    if !target_psnr.is_finite() {
        return Err(Error::invalid(format!(
            "target PSNR {target_psnr} is not finite"
        )));
    }
    let full_opts = EncodeOptions {
        max_bytes: None,
        ..opts.clone()
    };
    // With `Depth::Floor` the search runs over the file that ends at the floor.
    let (full, report) =
        encode_volume_against_with(vol, Some(reference), &full_opts, progress.part(0.0, 0.3))?;
    let dec = Decoder::open(&full)?;
    let metric = CompareOptions {
        samples,
        ..CompareOptions::default()
    };
    // Each measurement is a step of the search: about log2(passes) + 8 of them.
    let search = progress.part(0.3, 0.95);
    let steps = (usize::BITS - dec.passes().len().leading_zeros()) as f64 + 8.0;
    let done = std::cell::Cell::new(0.0);
    let psnr_at = |n: usize| -> Result<f64> {
        search.report(Stage::Coding, done.get() / steps)?;
        // The decode reports within the step (the surface and the measure do not).
        let step = search.part(done.get() / steps, (done.get() + 0.5) / steps);
        done.set(done.get() + 1.0);
        let d = dec.decode_with_progress(Budget::Bytes(n), 0, step)?;
        let m = crate::surface::extract_mesh(&d.volume);
        if m.triangles.is_empty() {
            return Ok(f64::NEG_INFINITY);
        }
        Ok(compare(reference, &m, &metric)?.psnr)
    };
    let off = dec.payload_offset();
    let mut ends: Vec<usize> = dec.passes().iter().map(|p| off + p.end as usize).collect();
    ends.dedup();
    // First pass boundary that reaches the target (binary search; quality grows with passes).
    let (mut lo, mut hi) = (0usize, ends.len());
    while lo < hi {
        let mid = (lo + hi) / 2;
        if psnr_at(ends[mid])? >= target_psnr {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    if lo == ends.len() {
        let p = psnr_at(full.len())?;
        progress.report(Stage::Coding, 1.0)?;
        return Ok((full, report, p));
    }
    // Bisect bytes inside that pass.
    let (mut a, mut b) = (if lo == 0 { off } else { ends[lo - 1] }, ends[lo]);
    while b - a > (b / 200).max(16) {
        let mid = (a + b) / 2;
        if psnr_at(mid)? >= target_psnr {
            b = mid;
        } else {
            a = mid;
        }
    }
    // A file of `b + 4` bytes holds the payload prefix that `Bytes(b)` of the full file decodes
    // (the cut file's DATA chunk ends with its 4-byte CRC).
    // (A cut of the full-depth coding: the floor's file is a prefix of it, so measuring the
    // floor again would change nothing.)
    let cut_opts = EncodeOptions {
        max_bytes: Some(b + 4),
        depth: Depth::Full,
        ..opts.clone()
    };
    let (bytes, report) = encode_volume_with(vol, &cut_opts, progress.part(0.95, 1.0))?;
    let reached = {
        let d = Decoder::open(&bytes)?.decode(Budget::All, 0)?;
        let m = crate::surface::extract_mesh(&d.volume);
        compare(reference, &m, &metric)?.psnr
    };
    Ok((bytes, report, reached))
}
