//! `sdv`: the command line of libsdv. Every subcommand is a thin layer over the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use libsdv::distance::{mesh_distance, DistanceOptions, DistanceStats, SignMethod};
use libsdv::metric::{compare, CompareOptions};
use libsdv::volume::Sizing;
use libsdv::{mesh, surface, Error, Grid, Mesh, Result, Volume};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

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
    /// Counts, bounds and topology facts of a mesh.
    Info {
        input: PathBuf,
        /// Merge exactly coincident vertices first and report how many.
        #[arg(long)]
        merge: bool,
    },
    /// The main job on the built-in bunny: remesh it and measure the error.
    Demo {
        #[arg(long, default_value_t = 96)]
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

fn run(command: Command) -> Result<()> {
    match command {
        Command::Sdf {
            input,
            output,
            grid,
        } => {
            let m = read_mesh(&input)?;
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
            let m = read_mesh(&input)?;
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
        Command::Info { input, merge } => {
            let mut m = read_mesh(&input)?;
            println!("vertices      {}", m.positions.len());
            println!("triangles     {}", m.triangles.len());
            if merge {
                let r = m.merge_coincident();
                println!("merged        {r:?}");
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
            let name = Path::new("bunny_npm.ply");
            let g = grid_for(&m, Sizing::Resolution(resolution), name)?;
            print_grid(&g);
            let opts = DistanceOptions::default();
            let (vol, stats) = distance(&m, &g, &opts).map_err(|e| named(name, e))?;
            print_distance(&stats, opts.sign);
            let t = Instant::now();
            let out = surface::extract_mesh(&vol);
            println!(
                "surface       {:.3} s, {} triangles",
                t.elapsed().as_secs_f64(),
                out.triangles.len()
            );
            let c = compare(&m, &out, &CompareOptions::default())?;
            println!(
                "error         {:.2} dB PSNR (symmetric RMS {:.3e} of the diagonal)",
                c.psnr, c.rms
            );
        }
    }
    Ok(())
}
