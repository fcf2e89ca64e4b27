//! What the subcommands share: argument groups, reading inputs, progress, reports.

pub(crate) use clap::{Args, ValueEnum};
pub(crate) use indicatif::{ProgressBar, ProgressStyle};
pub(crate) use libsdv::metric::{compare, CompareOptions};
pub(crate) use libsdv::Entropy;
pub(crate) use libsdv::Sizing;
pub(crate) use libsdv::ThresholdMode;
pub(crate) use libsdv::{mesh, surface, Error, Grid, Mesh, Result, Volume};
pub(crate) use libsdv::{mesh_distance_with, DistanceStats, SignOptions, Signing};
pub(crate) use libsdv::{Budget, Decoder, EncodeOptions, Weighting};
pub(crate) use libsdv::{SignMethod, UpAxis};
pub(crate) use std::io::IsTerminal;
pub(crate) use std::path::{Path, PathBuf};
pub(crate) use std::time::{Duration, Instant};

#[derive(Args)]
pub(crate) struct GridArgs {
    /// Samples along the longest axis, margin included.
    #[arg(short, long, conflicts_with = "cell")]
    pub(crate) resolution: Option<usize>,
    /// Cell width in the mesh's units.
    #[arg(long)]
    pub(crate) cell: Option<f64>,
    /// How inside and outside are told apart (auto: pseudonormals for a clean closed mesh,
    /// winding numbers otherwise; the choice is printed).
    #[arg(long, value_enum, default_value_t = SignArg::Auto)]
    pub(crate) sign: SignArg,
    /// Do not repair the mesh before auto, winding or unsigned signing (repair merges seam
    /// vertices, drops degenerate faces and orients faces consistently and outward).
    #[arg(long)]
    pub(crate) no_repair: bool,
    /// Merge exactly coincident vertices before anything else, and report the counts.
    #[arg(long)]
    pub(crate) merge: bool,
}

#[derive(Args)]
pub(crate) struct CodecArgs {
    /// Largest file size: bytes, or with a unit (30KB, 1.5MB; KB = 1000 bytes, KiB = 1024).
    #[arg(long, value_parser = parse_size, conflicts_with_all = ["psnr", "error"])]
    pub(crate) size: Option<usize>,
    /// Stop at the shortest prefix whose surface reaches this PSNR (dB), by the encoder's own
    /// measurement against the input mesh.
    #[arg(long, conflicts_with = "error")]
    pub(crate) psnr: Option<f64>,
    /// Like --psnr, as a relative RMS surface error (PSNR = 20·log10(1/error)).
    #[arg(long)]
    pub(crate) error: Option<f64>,
    /// Entropy coder: arithmetic, or raw bits then deflate (the paper's gzip back end).
    #[arg(long, value_enum, default_value_t = EntropyArg::Arithmetic)]
    pub(crate) entropy: EntropyArg,
    /// Quantisation step as a fraction of the cell width.
    #[arg(long, default_value_t = 1.0 / 64.0)]
    pub(crate) quant: f64,
    /// Thresholding of wavelet coefficients (paper V.B).
    #[arg(long, value_enum, default_value_t = ThresholdArg::Sphere)]
    pub(crate) threshold: ThresholdArg,
    /// Lifting steps (default: as many whole levels as leave a low-pass block of 2 or more).
    #[arg(long)]
    pub(crate) steps: Option<usize>,
    /// Bit order across subbands: surface (one bit per level, paper VIII) or none (plain SPIHT).
    #[arg(long, value_enum, default_value_t = WeightingArg::Surface)]
    pub(crate) weighting: WeightingArg,
    /// The axis that points up in the input's coordinates, x, y, z, -x, -y or -z (z for a
    /// Blender scene, y for glTF), recorded in the file (version 1.1) so that `render`,
    /// `progressive` and glTF output stand the surface upright. Default: not recorded.
    #[arg(long, value_parser = parse_up, allow_hyphen_values = true)]
    pub(crate) up: Option<UpAxis>,
}

/// Parses `--up`: `x`, `+x`, `-x`, … (spec/SDV.md §5).
pub(crate) fn parse_up(text: &str) -> std::result::Result<UpAxis, String> {
    UpAxis::parse(text).map_err(|e| e.to_string())
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum WeightingArg {
    Surface,
    None,
}

#[derive(Args)]
pub(crate) struct BudgetArgs {
    /// Decode only the first N bytes of the file (units as for --size).
    #[arg(long, value_parser = parse_size, conflicts_with = "passes")]
    pub(crate) bytes: Option<usize>,
    /// Decode only the first K coding passes.
    #[arg(long)]
    pub(crate) passes: Option<usize>,
}

impl BudgetArgs {
    pub(crate) fn budget(&self) -> Budget {
        match (self.bytes, self.passes) {
            (Some(n), _) => Budget::Bytes(n),
            (None, Some(k)) => Budget::Passes(k),
            (None, None) => Budget::All,
        }
    }
}

/// `--extractor`: how a volume becomes a mesh.
#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ExtractorArg {
    /// Marching cubes with chord compensation (rounds creases off).
    Mc,
    /// Dual contouring, then the chord compensation: keeps creases and corners of CAD parts.
    Dual,
}

impl ExtractorArg {
    /// The library's extractor.
    pub(crate) fn extractor(self) -> surface::Extractor {
        match self {
            ExtractorArg::Mc => surface::Extractor::MarchingCubes,
            ExtractorArg::Dual => surface::Extractor::Dual,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum EntropyArg {
    Arithmetic,
    Raw,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ThresholdArg {
    /// Zero a coefficient whose centre is farther from the surface than its support radius.
    Sphere,
    /// The sphere test, then zero also when no zero-set sample lies in the support box.
    Support,
    /// Keep every coefficient.
    None,
}

/// Parses `30000`, `30KB`, `30kB`, `1.5MB`, `64KiB`, `2MiB`.
pub(crate) fn parse_size(text: &str) -> std::result::Result<usize, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num
        .parse()
        .map_err(|_| format!("'{text}' is not a size (try 30000, 30KB or 1.5MB)"))?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "kib" => 1024.0,
        "mib" => 1024.0 * 1024.0,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        other => return Err(format!("unknown size unit '{other}' in '{text}'")),
    };
    let bytes = (value * scale).round();
    if !bytes.is_finite() || bytes < 1.0 || bytes > usize::MAX as f64 {
        return Err(format!("size '{text}' is out of range"));
    }
    Ok(bytes as usize)
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum SignArg {
    /// Check the repaired mesh; pseudonormals when exact, winding numbers otherwise.
    Auto,
    /// Angle-weighted pseudonormals (exact for closed manifold meshes); no repair.
    Pseudonormal,
    /// The paper's face / edge / ambiguous-vertex rules; no repair.
    Paper,
    /// Generalised winding numbers (open meshes, soups, overlapping or nested shells).
    Winding,
    /// No sign: the distance to the surface, for single sheets (decode with --iso 0.5).
    Unsigned,
}

impl GridArgs {
    pub(crate) fn sizing(&self) -> Sizing {
        match (self.resolution, self.cell) {
            (_, Some(h)) => Sizing::Cell(h),
            (Some(n), None) => Sizing::Resolution(n),
            (None, None) => Sizing::Resolution(128),
        }
    }
    pub(crate) fn options(&self) -> SignOptions {
        let signing = match self.sign {
            SignArg::Auto => Signing::Auto,
            SignArg::Pseudonormal => Signing::Pseudonormal,
            SignArg::Paper => Signing::Paper,
            SignArg::Winding => Signing::Winding,
            SignArg::Unsigned => Signing::Unsigned,
        };
        // Pseudonormal and paper signing keep their behaviour: no repair.
        let repair = !self.no_repair && signing.method().is_none();
        SignOptions { signing, repair }
    }
}

/// Runs `f` under a spinner named `msg` when stdout is a terminal.
pub(crate) fn stage<T>(msg: &str, f: impl FnOnce() -> T) -> T {
    if !std::io::stdout().is_terminal() {
        return f();
    }
    let bar = ProgressBar::new_spinner();
    bar.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").unwrap());
    bar.set_message(msg.to_string());
    bar.enable_steady_tick(Duration::from_millis(100));
    let out = f();
    bar.finish_and_clear();
    out
}

pub(crate) fn read_mesh(path: &Path) -> Result<Mesh> {
    stage(&format!("reading {}", path.display()), || mesh::read(path))
}

/// Reads a mesh and merges coincident vertices when asked.
pub(crate) fn read_mesh_for(path: &Path, grid: &GridArgs) -> Result<Mesh> {
    let mut m = read_mesh(path)?;
    if grid.merge {
        print_merge(&m.merge_coincident());
    }
    Ok(m)
}

/// A mesh file's signed-distance volume as the grid arguments say (paper IV), printing the grid
/// and what the transform did; returns the mesh too.
pub(crate) fn mesh_volume(
    path: &Path,
    grid: &GridArgs,
) -> Result<(Mesh, Volume<f32>, DistanceStats)> {
    let m = read_mesh_for(path, grid)?;
    let g = grid_for(&m, grid.sizing(), path)?;
    print_grid(&g);
    let (vol, stats) = distance(&m, &g, &grid.options()).map_err(|e| named(path, e))?;
    print_distance(&stats);
    Ok((m, vol, stats))
}

pub(crate) fn print_merge(r: &mesh::MergeReport) {
    println!(
        "merged        {} coincident vertices, {} degenerate triangles dropped, {} unreferenced vertices removed",
        r.vertices_merged, r.triangles_dropped, r.unreferenced_removed
    );
}

pub(crate) fn grid_for(mesh: &Mesh, sizing: Sizing, name: &Path) -> Result<Grid> {
    let (lo, hi) = mesh
        .bounds()
        .ok_or_else(|| Error::invalid(format!("{}: mesh has no triangles", name.display())))?;
    Grid::around(lo, hi, sizing).map_err(|e| named(name, e))
}

/// Puts the input's name in front of an error of a step after reading it (the readers name
/// their files already): an error in words becomes one in `path` ([`Error::in_file`]); a
/// `.sdv` format error, which the library reports without a file, is about to be printed, so
/// it becomes its message in `path`.
pub(crate) fn named(path: &Path, e: Error) -> Error {
    let p = path.display();
    match e {
        e if e.format_error().is_some() || matches!(e, Error::Truncated { .. }) => {
            Error::file(p, None, e.to_string())
        }
        e => e.in_file(p),
    }
}

pub(crate) fn distance(
    mesh: &Mesh,
    grid: &Grid,
    opts: &SignOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    stage("distance transform", || {
        mesh_distance_with(mesh, grid, opts)
    })
}

pub(crate) fn print_grid(grid: &Grid) {
    let [nx, ny, nz] = grid.dims;
    println!(
        "grid          {nx} x {ny} x {nz} samples, cell {:.6}",
        grid.h
    );
}

pub(crate) fn print_distance(stats: &DistanceStats) {
    if let Some(r) = &stats.repair {
        println!(
            "repair        {:.3} s: {}",
            stats.time_repair.as_secs_f64(),
            if r.is_clean() {
                "nothing to repair".to_string()
            } else {
                r.to_string()
            }
        );
    }
    println!(
        "distance      {:.3} s (zero set {:.3} s, {} samples; propagation {:.3} s, {:.2} updates per sample)",
        (stats.time_zero_set + stats.time_propagation).as_secs_f64(),
        stats.time_zero_set.as_secs_f64(),
        stats.zero_set,
        stats.time_propagation.as_secs_f64(),
        stats.updates_per_sample
    );
    let sign = stats.signing;
    let mut sign_note = format!("sign          {}", sign.name());
    if let Some(why) = &stats.auto_reason {
        sign_note += &format!(" (auto: {why})");
    }
    match sign {
        Signing::Paper => {
            sign_note += &format!(
                ", {} ambiguous, {} resolved by neighbour majority",
                stats.ambiguous, stats.resolved_by_majority
            )
        }
        Signing::Winding => {
            sign_note += &format!(
                ", {:.3} s, {} winding numbers evaluated, {} samples signed by region, {} interior triangles left out",
                stats.time_winding.as_secs_f64(),
                stats.winding_evaluations,
                stats.resolved_by_majority,
                stats.internal_dropped
            )
        }
        Signing::Unsigned => sign_note += ": every sample holds its distance, >= 0",
        _ => {}
    }
    if stats.flipped {
        sign_note += "; the mesh is wound inward (negative volume), so signs were flipped";
    }
    println!("{sign_note}");
}

pub(crate) fn encode_options(grid: &GridArgs, c: &CodecArgs) -> EncodeOptions {
    EncodeOptions {
        sizing: grid.sizing(),
        sign: grid.options().signing,
        repair: grid.options().repair,
        quant: c.quant,
        threshold: match c.threshold {
            ThresholdArg::Sphere => ThresholdMode::Sphere,
            ThresholdArg::Support => ThresholdMode::Support,
            ThresholdArg::None => ThresholdMode::None,
        },
        entropy: match c.entropy {
            EntropyArg::Arithmetic => Entropy::Arithmetic,
            EntropyArg::Raw => Entropy::RawDeflate,
        },
        max_bytes: c.size,
        steps: c.steps,
        weighting: match c.weighting {
            WeightingArg::Surface => Weighting::Surface,
            WeightingArg::None => Weighting::None,
        },
        up: c.up,
        ..EncodeOptions::default()
    }
}

pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

pub(crate) fn open_sdv(path: &Path) -> Result<Decoder> {
    let bytes = read_file(path)?;
    Decoder::open(&bytes).map_err(|e| named(path, e))
}

pub(crate) fn print_report(r: &libsdv::EncodeReport) {
    let t = &r.threshold;
    println!(
        "wavelet       {} steps, {:.3} s; kept {} of {} coefficients ({:.2} %)",
        r.steps,
        r.time_transform.as_secs_f64(),
        t.kept,
        t.total,
        100.0 * t.kept as f64 / t.total.max(1) as f64
    );
    println!(
        "coder         {:.3} s, top plane {}, {} of {} passes",
        r.time_coding.as_secs_f64(),
        r.top_plane,
        r.passes,
        r.passes_total
    );
    println!(
        "size          {} bytes ({} of headers)",
        r.bytes, r.overhead
    );
}

pub(crate) fn print_sdv_info(d: &Decoder, json: bool) {
    let h = d.header();
    let passes: Vec<_> = d
        .passes()
        .iter()
        .map(|p| (p.plane, p.kind, p.end))
        .collect();
    if json {
        let v = serde_json::json!({
            "version": format!("{}.{}", h.version_major, h.version_minor),
            "up": h.up.map(|u| u.name()),
            "dims": h.dims,
            "origin": h.origin,
            "cell": h.cell,
            "quant_step": h.quant_step,
            "steps": h.steps,
            "levels": d.levels(),
            "entropy": h.entropy,
            "top_plane": h.top_plane,
            "sign_method": h.sign_method,
            "sign": sign_name(h.sign()),
            "threshold_mode": h.threshold_mode,
            "payload_offset": d.payload_offset(),
            "payload_present": d.payload_present(),
            "payload_total": d.payload_total(),
            "truncated": d.truncated(),
            "meta": d.meta(),
            "subbands": d.subbands().iter().map(|s| serde_json::json!({
                "axis": s.axis, "weight": s.weight, "start": s.start, "size": s.size
            })).collect::<Vec<_>>(),
            "passes": passes.iter().map(|(plane, kind, end)| serde_json::json!({
                "plane": plane,
                "kind": if *kind == 0 { "sorting" } else { "refinement" },
                "end": d.payload_offset() + *end as usize,
            })).collect::<Vec<_>>(),
        });
        println!("{v}");
        return;
    }
    let [nx, ny, nz] = h.dims;
    println!(
        "format        .sdv {}.{}{}",
        h.version_major,
        h.version_minor,
        d.meta().map(|m| format!(" ({m})")).unwrap_or_default()
    );
    println!(
        "grid          {nx} x {ny} x {nz}, cell {}, origin {:?}",
        h.cell, h.origin
    );
    println!(
        "quantisation  q = {} ({:.4} cells)",
        h.quant_step,
        h.quant_step / h.cell
    );
    match h.up {
        Some(u) => println!("up axis       {u}"),
        None => println!("up axis       not recorded (shown +Y up)"),
    }
    println!("sign          {}", sign_name(h.sign()));
    println!("wavelet       {} steps, levels 0..={}", h.steps, d.levels());
    println!(
        "coder         {}, top plane {}",
        // An opened file's coder is known (Decoder::open refuses others, spec §5).
        match Entropy::from_u8(h.entropy) {
            Ok(Entropy::Arithmetic) => "arithmetic".to_string(),
            Ok(Entropy::RawDeflate) => "raw + deflate".to_string(),
            Err(_) => format!("unknown ({})", h.entropy),
        },
        h.top_plane
    );
    println!(
        "payload       {} of {} bytes from offset {}{}",
        d.payload_present(),
        d.payload_total(),
        d.payload_offset(),
        if d.truncated() { " (truncated)" } else { "" }
    );
    println!("subbands      axis  weight  start            size");
    for (j, s) in d.subbands().iter().enumerate() {
        let axis = match s.axis {
            0 => "x",
            1 => "y",
            2 => "z",
            _ => "low",
        };
        println!(
            "  {j:>3}       {axis:<5} {:<7} {:<16} {:?}",
            s.weight,
            format!("{:?}", s.start),
            s.size
        );
    }
    println!("passes        plane  kind        ends at byte  bytes");
    let mut prev = 0;
    for (k, (plane, kind, end)) in passes.iter().enumerate() {
        println!(
            "  {k:>3}       {plane:<6} {:<11} {:<13} {}",
            if *kind == 0 { "sorting" } else { "refinement" },
            d.payload_offset() + *end as usize,
            *end - prev
        );
        prev = *end;
    }
}

/// The name of a header `sign_method` (spec §5).
pub(crate) fn sign_name(method: SignMethod) -> String {
    match method {
        SignMethod::Paper => "paper".into(),
        SignMethod::Pseudonormal => "pseudonormal".into(),
        SignMethod::Winding => "winding".into(),
        SignMethod::Unsigned => "unsigned (distances >= 0; decode with --iso)".into(),
        SignMethod::Scalar => "scalar field".into(),
        SignMethod::Other(b) => format!("unknown ({b})"),
    }
}

/// One line of topology: components, genus, boundary, non-manifold and misoriented edges.
pub(crate) fn topology_line(t: &surface::Topology) -> String {
    format!(
        "{} components, genus {}, {} boundary edges, {} non-manifold edges, {} misoriented edges, Euler {}",
        t.components,
        t.genus.map(|g| g.to_string()).unwrap_or_else(|| "-".into()),
        t.boundary_edges,
        t.nonmanifold_edges,
        t.misoriented_edges,
        t.euler
    )
}

/// The topology of a mesh as read, with exactly coincident vertices welded first (a file's
/// duplicated seams are not holes).
pub(crate) fn welded_topology(m: &Mesh) -> surface::Topology {
    let mut w = m.clone();
    w.merge_coincident();
    surface::topology(&w)
}
