//! `sdv`: the command line of libsdv. Every subcommand is a thin layer over the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use libsdv::codec::{self, Budget, Decoder, EncodeOptions, Weighting};
use libsdv::coder::Entropy;
use libsdv::distance::{mesh_distance, DistanceOptions, DistanceStats, SignMethod};
use libsdv::metric::{compare, CompareOptions};
use libsdv::threshold::ThresholdMode;
use libsdv::volume::Sizing;
use libsdv::{mesh, surface, Error, Grid, Mesh, Result, Volume};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// `println!` that ends the program quietly when stdout is closed (say, piped into `head`)
/// instead of panicking.
macro_rules! println {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

/// The small mesh built into the binary for `sdv demo`: the low-resolution Stanford bunny
/// (public domain per its npm package; see tests/data/README.md).
const DEMO_MESH: &[u8] = include_bytes!("../../tests/data/bunny_npm.ply");

#[derive(Parser)]
#[command(
    name = "sdv",
    version,
    about = "Progressive wavelet-compressed signed-distance volumes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Encode a mesh as a progressive .sdv file.
    Encode {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        grid: GridArgs,
        #[command(flatten)]
        codec: CodecArgs,
    },
    /// Decode a .sdv file (or any prefix of one) to a mesh.
    Decode {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        budget: BudgetArgs,
        /// Resolution level: 0 is full, each level halves the grid.
        #[arg(long, default_value_t = 0)]
        level: usize,
    },
    /// Signed-distance volume of a mesh, written as NRRD (float32) for inspection.
    Sdf {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        grid: GridArgs,
    },
    /// Distance transform then marching cubes, no compression: the resolution floor.
    Remesh {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        grid: GridArgs,
    },
    /// Metro-style surface error between two meshes (relative to A's bounding-box diagonal).
    Compare {
        a: PathBuf,
        b: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Surface samples per mesh.
        #[arg(long)]
        samples: Option<usize>,
    },
    /// A .sdv file's header, subbands and pass index; or a mesh's counts, bounds and topology.
    Info {
        input: PathBuf,
        /// Merge exactly coincident vertices of a mesh first and report how many.
        #[arg(long)]
        merge: bool,
        /// Print JSON (for .sdv files).
        #[arg(long)]
        json: bool,
    },
    /// The main job on the built-in bunny: encode it, decode prefixes, measure each.
    Demo {
        #[arg(long, default_value_t = 64)]
        resolution: usize,
    },
}

#[derive(Args)]
struct GridArgs {
    /// Samples along the longest axis, margin included.
    #[arg(short, long, conflicts_with = "cell")]
    resolution: Option<usize>,
    /// Cell width in the mesh's units.
    #[arg(long)]
    cell: Option<f64>,
    /// How inside and outside are told apart.
    #[arg(long, value_enum, default_value_t = SignArg::Pseudonormal)]
    sign: SignArg,
    /// Merge exactly coincident vertices before anything else, and report the counts.
    #[arg(long)]
    merge: bool,
}

#[derive(Args)]
struct CodecArgs {
    /// Largest file size: bytes, or with a unit (30KB, 1.5MB; KB = 1000 bytes, KiB = 1024).
    #[arg(long, value_parser = parse_size)]
    size: Option<usize>,
    /// Entropy coder: arithmetic, or raw bits then deflate (the paper's gzip back end).
    #[arg(long, value_enum, default_value_t = EntropyArg::Arithmetic)]
    entropy: EntropyArg,
    /// Quantisation step as a fraction of the cell width.
    #[arg(long, default_value_t = 1.0 / 64.0)]
    quant: f64,
    /// Thresholding of wavelet coefficients (paper V.B).
    #[arg(long, value_enum, default_value_t = ThresholdArg::Sphere)]
    threshold: ThresholdArg,
    /// Lifting steps (default: as many whole levels as leave a low-pass block of 2 or more).
    #[arg(long)]
    steps: Option<usize>,
    /// Bit order across subbands: surface (one bit per level, paper VIII) or none (plain SPIHT).
    #[arg(long, value_enum, default_value_t = WeightingArg::Surface)]
    weighting: WeightingArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum WeightingArg {
    Surface,
    None,
}

#[derive(Args)]
struct BudgetArgs {
    /// Decode only the first N bytes of the file (units as for --size).
    #[arg(long, value_parser = parse_size, conflicts_with = "passes")]
    bytes: Option<usize>,
    /// Decode only the first K coding passes.
    #[arg(long)]
    passes: Option<usize>,
}

impl BudgetArgs {
    fn budget(&self) -> Budget {
        match (self.bytes, self.passes) {
            (Some(n), _) => Budget::Bytes(n),
            (None, Some(k)) => Budget::Passes(k),
            (None, None) => Budget::All,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum EntropyArg {
    Arithmetic,
    Raw,
}

#[derive(Clone, Copy, ValueEnum)]
enum ThresholdArg {
    /// Zero a coefficient whose centre is farther from the surface than its support radius.
    Sphere,
    /// The sphere test, then zero also when no zero-set sample lies in the support box.
    Support,
    /// Keep every coefficient.
    None,
}

/// Parses `30000`, `30KB`, `30kB`, `1.5MB`, `64KiB`, `2MiB`.
fn parse_size(text: &str) -> std::result::Result<usize, String> {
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

#[derive(Clone, Copy, ValueEnum)]
enum SignArg {
    /// Angle-weighted pseudonormals (exact for closed manifold meshes).
    Pseudonormal,
    /// The paper's face / edge / ambiguous-vertex rules.
    Paper,
}

impl GridArgs {
    fn sizing(&self) -> Sizing {
        match (self.resolution, self.cell) {
            (_, Some(h)) => Sizing::Cell(h),
            (Some(n), None) => Sizing::Resolution(n),
            (None, None) => Sizing::Resolution(128),
        }
    }
    fn options(&self) -> DistanceOptions {
        DistanceOptions {
            sign: match self.sign {
                SignArg::Pseudonormal => SignMethod::Pseudonormal,
                SignArg::Paper => SignMethod::Paper,
            },
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sdv: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs `f` under a spinner named `msg` when stdout is a terminal.
fn stage<T>(msg: &str, f: impl FnOnce() -> T) -> T {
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

fn read_mesh(path: &Path) -> Result<Mesh> {
    stage(&format!("reading {}", path.display()), || mesh::read(path))
}

/// Reads a mesh and merges coincident vertices when asked.
fn read_mesh_for(path: &Path, grid: &GridArgs) -> Result<Mesh> {
    let mut m = read_mesh(path)?;
    if grid.merge {
        print_merge(&m.merge_coincident());
    }
    Ok(m)
}

fn print_merge(r: &mesh::MergeReport) {
    println!(
        "merged        {} coincident vertices, {} degenerate triangles dropped, {} unreferenced vertices removed",
        r.vertices_merged, r.triangles_dropped, r.unreferenced_removed
    );
}

fn grid_for(mesh: &Mesh, sizing: Sizing, name: &Path) -> Result<Grid> {
    let (lo, hi) = mesh
        .bounds()
        .ok_or_else(|| Error::invalid(format!("{}: mesh has no triangles", name.display())))?;
    Grid::around(lo, hi, sizing).map_err(|e| named(name, e))
}

/// Puts the input's name in front of an error that does not name it yet.
fn named(path: &Path, e: Error) -> Error {
    let p = path.display().to_string();
    match e {
        Error::Invalid(m) if !m.contains(&p) => Error::Invalid(format!("{p}: {m}")),
        Error::TooLarge(m) if !m.contains(&p) => Error::TooLarge(format!("{p}: {m}")),
        Error::NotSupported(m) if !m.contains(&p) => Error::NotSupported(format!("{p}: {m}")),
        other => other,
    }
}

fn distance(
    mesh: &Mesh,
    grid: &Grid,
    opts: &DistanceOptions,
) -> Result<(Volume<f32>, DistanceStats)> {
    stage("distance transform", || mesh_distance(mesh, grid, opts))
}

fn print_grid(grid: &Grid) {
    let [nx, ny, nz] = grid.dims;
    println!(
        "grid          {nx} x {ny} x {nz} samples, cell {:.6}",
        grid.h
    );
}

fn print_distance(stats: &DistanceStats, sign: SignMethod) {
    println!(
        "distance      {:.3} s (zero set {:.3} s, {} samples; propagation {:.3} s, {:.2} updates per sample)",
        (stats.time_zero_set + stats.time_propagation).as_secs_f64(),
        stats.time_zero_set.as_secs_f64(),
        stats.zero_set,
        stats.time_propagation.as_secs_f64(),
        stats.updates_per_sample
    );
    let mut sign_note = format!("sign          {}", sign.name());
    if sign == SignMethod::Paper {
        sign_note += &format!(
            ", {} ambiguous, {} resolved by neighbour majority",
            stats.ambiguous, stats.resolved_by_majority
        );
    }
    if stats.flipped {
        sign_note += "; the mesh is wound inward (negative volume), so signs were flipped";
    }
    println!("{sign_note}");
}

fn encode_options(grid: &GridArgs, c: &CodecArgs) -> EncodeOptions {
    EncodeOptions {
        sizing: grid.sizing(),
        sign: grid.options().sign,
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
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

fn open_sdv(path: &Path) -> Result<Decoder> {
    let bytes = read_file(path)?;
    Decoder::open(&bytes).map_err(|e| named(path, e))
}

fn print_report(r: &codec::EncodeReport) {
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

fn print_sdv_info(d: &Decoder, json: bool) {
    let h = d.header();
    let passes: Vec<_> = d
        .passes()
        .iter()
        .map(|p| (p.plane, p.kind, p.end))
        .collect();
    if json {
        let v = serde_json::json!({
            "version": format!("{}.{}", h.version_major, h.version_minor),
            "dims": h.dims,
            "origin": h.origin,
            "cell": h.cell,
            "quant_step": h.quant_step,
            "steps": h.steps,
            "levels": d.levels(),
            "entropy": h.entropy,
            "top_plane": h.top_plane,
            "sign_method": h.sign_method,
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
    println!("wavelet       {} steps, levels 0..={}", h.steps, d.levels());
    println!(
        "coder         {}, top plane {}",
        if h.entropy == 0 {
            "arithmetic"
        } else {
            "raw + deflate"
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

fn run(command: Command) -> Result<()> {
    match command {
        Command::Encode {
            input,
            output,
            grid,
            codec: c,
        } => {
            let m = read_mesh_for(&input, &grid)?;
            let g = grid_for(&m, grid.sizing(), &input)?;
            print_grid(&g);
            let opts = encode_options(&grid, &c);
            let (vol, stats) = distance(&m, &g, &grid.options()).map_err(|e| named(&input, e))?;
            print_distance(&stats, opts.sign);
            let (bytes, report) = stage("wavelet and coding", || codec::encode_volume(&vol, &opts))
                .map_err(|e| named(&input, e))?;
            print_report(&report);
            libsdv::io::write_atomic(&output, |w| w.write_all(&bytes))?;
            println!("wrote         {}", output.display());
        }
        Command::Decode {
            input,
            output,
            budget,
            level,
        } => {
            let d = open_sdv(&input)?;
            let t = Instant::now();
            let dec = stage("decoding", || d.decode(budget.budget(), level))
                .map_err(|e| named(&input, e))?;
            let td = t.elapsed();
            let t = Instant::now();
            let out = stage("marching cubes", || surface::extract_mesh(&dec.volume));
            let [nx, ny, nz] = dec.volume.grid.dims;
            println!(
                "decoded       {} bytes, {} passes{}, level {level} ({nx} x {ny} x {nz}), {:.3} s",
                dec.bytes_used,
                dec.passes_complete,
                if dec.complete { " (complete)" } else { "" },
                td.as_secs_f64()
            );
            println!(
                "surface       {:.3} s, {} vertices, {} triangles",
                t.elapsed().as_secs_f64(),
                out.positions.len(),
                out.triangles.len()
            );
            mesh::write(&output, &out)?;
            println!("wrote         {}", output.display());
        }
        Command::Sdf {
            input,
            output,
            grid,
        } => {
            let m = read_mesh_for(&input, &grid)?;
            let g = grid_for(&m, grid.sizing(), &input)?;
            print_grid(&g);
            let opts = grid.options();
            let (vol, stats) = distance(&m, &g, &opts).map_err(|e| named(&input, e))?;
            print_distance(&stats, opts.sign);
            libsdv::export::nrrd::write(&output, &vol)?;
            println!("wrote         {}", output.display());
        }
        Command::Remesh {
            input,
            output,
            grid,
        } => {
            let m = read_mesh_for(&input, &grid)?;
            let g = grid_for(&m, grid.sizing(), &input)?;
            print_grid(&g);
            let opts = grid.options();
            let (vol, stats) = distance(&m, &g, &opts).map_err(|e| named(&input, e))?;
            print_distance(&stats, opts.sign);
            let t = Instant::now();
            let out = stage("marching cubes", || surface::extract_mesh(&vol));
            println!(
                "surface       {:.3} s, {} vertices, {} triangles",
                t.elapsed().as_secs_f64(),
                out.positions.len(),
                out.triangles.len()
            );
            mesh::write(&output, &out)?;
            println!("wrote         {}", output.display());
        }
        Command::Compare {
            a,
            b,
            json,
            samples,
        } => {
            let ma = read_mesh(&a)?;
            let mb = read_mesh(&b)?;
            let mut opts = CompareOptions::default();
            if let Some(n) = samples {
                opts.samples = n;
            }
            let c = stage("comparing", || compare(&ma, &mb, &opts))?;
            if json {
                println!("{}", c.to_json());
            } else {
                println!("{c}");
            }
        }
        Command::Info { input, merge, json } => {
            let is_sdv = input
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("sdv"));
            if is_sdv {
                print_sdv_info(&open_sdv(&input)?, json);
                return Ok(());
            }
            let mut m = read_mesh(&input)?;
            println!("vertices      {}", m.positions.len());
            println!("triangles     {}", m.triangles.len());
            if merge {
                print_merge(&m.merge_coincident());
            }
            if let Some((lo, hi)) = m.bounds() {
                println!("bounds        {lo:?} .. {hi:?}");
            }
            println!("area          {:.6}", m.area());
            println!("volume        {:.6}", m.signed_volume());
            let t = surface::topology::topology(&m);
            println!(
                "topology      {} components, {} boundary edges, {} non-manifold edges, Euler {}{}",
                t.components,
                t.boundary_edges,
                t.nonmanifold_edges,
                t.euler,
                t.genus.map(|g| format!(", genus {g}")).unwrap_or_default()
            );
        }
        Command::Demo { resolution } => {
            let m = mesh::read_bytes("bunny_npm.ply", DEMO_MESH)?;
            println!(
                "mesh          built-in bunny, {} vertices, {} triangles",
                m.positions.len(),
                m.triangles.len()
            );
            let opts = EncodeOptions {
                sizing: Sizing::Resolution(resolution),
                ..EncodeOptions::default()
            };
            let (bytes, report) = stage("encoding", || codec::encode_mesh(&m, &opts))?;
            print_grid(&report.grid);
            if let Some(stats) = &report.distance {
                print_distance(stats, opts.sign);
            }
            print_report(&report);
            let dec = Decoder::open(&bytes)?;
            println!("prefix bytes  passes  triangles  PSNR (dB)");
            let mut budgets: Vec<usize> = [1000, 2000, 4000, 8000, 16000, 32000]
                .into_iter()
                .filter(|&b| b < bytes.len() && b > dec.payload_offset())
                .collect();
            budgets.push(bytes.len());
            for b in budgets {
                let d = dec.decode(Budget::Bytes(b), 0)?;
                let out = surface::extract_mesh(&d.volume);
                let psnr = if out.triangles.is_empty() {
                    "-".to_string()
                } else {
                    let metric = CompareOptions {
                        samples: 100_000,
                        ..CompareOptions::default()
                    };
                    format!("{:.2}", compare(&m, &out, &metric)?.psnr)
                };
                println!(
                    "{b:>12}  {:>6}  {:>9}  {psnr}",
                    d.passes_complete,
                    out.triangles.len()
                );
            }
        }
    }
    Ok(())
}
