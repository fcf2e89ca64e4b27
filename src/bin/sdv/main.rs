//! `sdv`: the command line of libsdv. Every subcommand is a thin layer over the library, one
//! file per subcommand.

use clap::{Parser, Subcommand};
use libsdv::Result;
use std::process::ExitCode;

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

mod common;
mod compare;
mod decode;
mod demo;
mod encode;
mod field;
mod info;
mod isosurface;
mod progressive;
mod remesh;
mod render;
mod sdf;
mod slice;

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
    /// Encode a mesh, or the isosurface of a volume (--iso), as a progressive .sdv file.
    Encode(encode::EncodeArgs),
    /// Decode a .sdv file (or any prefix of one) to a mesh.
    Decode(decode::DecodeArgs),
    /// Signed-distance volume of a mesh, written as NRRD (float32) for inspection.
    Sdf(sdf::SdfArgs),
    /// Distance transform then marching cubes, no compression: the resolution floor.
    Remesh(remesh::RemeshArgs),
    /// Metro-style surface error between two meshes (relative to A's bounding-box diagonal).
    Compare(compare::CompareArgs),
    /// A .sdv file's header, subbands and pass index; or a mesh's counts, bounds and topology.
    Info(info::InfoArgs),
    /// Marching cubes of a scalar volume at --iso: the reference surface for `sdv compare`.
    Isosurface(isosurface::IsosurfaceArgs),
    /// A field's own samples (all, or those in a --box) as NRRD float32; the field may be
    /// procedural (procedural:mixing:WxHxD[:seed=N]).
    Field(field::FieldCmdArgs),
    /// The main job on the built-in bunny: encode it, decode prefixes, measure each.
    Demo(demo::DemoArgs),
    /// A slice of the distance volume as EXR (float32 channel Y) or PNG (colour map, contour).
    Slice(slice::SliceArgs),
    /// A shaded picture of the decoded surface (PNG).
    Render(render::RenderArgs),
    /// A contact sheet: the same view of the surface at several prefix sizes (PNG).
    Progressive(progressive::ProgressiveArgs),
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

fn run(command: Command) -> Result<()> {
    match command {
        Command::Encode(a) => encode::run(a),
        Command::Decode(a) => decode::run(a),
        Command::Sdf(a) => sdf::run(a),
        Command::Remesh(a) => remesh::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Info(a) => info::run(a),
        Command::Isosurface(a) => isosurface::run(a),
        Command::Field(a) => field::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Slice(a) => slice::run(a),
        Command::Render(a) => render::run(a),
        Command::Progressive(a) => progressive::run(a),
    }
}
