//! `sdv decode`.

use super::common::*;
use super::render::{decode_mesh, parse_size_or_all, SizeSpec};
use libsdv::export::gltf;

/// Decode a .sdv file (or any prefix of one) to a mesh: PLY, OBJ, or glTF (.glb / .gltf),
/// which can hold several budgets as scenes named by their size.
#[derive(clap::Args)]
pub(crate) struct DecodeArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Decode only the first N bytes of the file (units as for --size), or `all`. A glTF
    /// output takes a list, such as 8KB,30KB,all: one mesh and scene per size.
    #[arg(long, value_parser = parse_size_or_all, value_delimiter = ',', conflicts_with = "passes")]
    pub(crate) bytes: Vec<SizeSpec>,
    /// Decode only the first K coding passes.
    #[arg(long)]
    pub(crate) passes: Option<usize>,
    /// Resolution level: 0 is full, each level halves the grid.
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
    /// Iso value in cells of the decoded grid (default: 0 for signed files, 0.5 for unsigned
    /// ones, a shell of that half-thickness around the sheet).
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) iso: Option<f64>,
    /// Reconstruct the coefficients a prefix leaves unknown as the spec's interval midpoints
    /// (spec §13.8, the conformance volume) instead of the smooth estimate (§13.8a).
    #[arg(long)]
    pub(crate) midpoint: bool,
}

pub(crate) fn run(args: DecodeArgs) -> Result<()> {
    let DecodeArgs {
        input,
        output,
        bytes,
        passes,
        level,
        iso,
        midpoint,
    } = args;
    let rec = if midpoint {
        codec::Reconstruction::Midpoint
    } else {
        codec::Reconstruction::Estimated
    };
    let specs: Vec<SizeSpec> = match (bytes.is_empty(), passes) {
        (false, _) => bytes,
        (true, Some(k)) => vec![SizeSpec {
            text: format!("{k} passes"),
            budget: Budget::Passes(k),
        }],
        (true, None) => vec![SizeSpec {
            text: "all".into(),
            budget: Budget::All,
        }],
    };
    let to_gltf = gltf::is_gltf_path(&output);
    if specs.len() > 1 && !to_gltf {
        return Err(Error::invalid(format!(
            "{}: several --bytes need a glTF output (.glb or .gltf)",
            output.display()
        )));
    }
    let d = open_sdv(&input)?;
    let mut meshes = Vec::new();
    for spec in &specs {
        let t = Instant::now();
        let (out, dec) = decode_mesh(&d, &input, spec.budget, level, iso, rec)?;
        let [nx, ny, nz] = dec.volume.grid.dims;
        println!(
            "decoded       {} bytes, {} passes{}, level {level} ({nx} x {ny} x {nz}), {} vertices, {} triangles, {:.3} s",
            dec.bytes_used,
            dec.passes_complete,
            if dec.complete { " (complete)" } else { "" },
            out.positions.len(),
            out.triangles.len(),
            t.elapsed().as_secs_f64()
        );
        let name =
            if spec.text.eq_ignore_ascii_case("all") || matches!(spec.budget, Budget::Passes(_)) {
                format!("{} ({} bytes)", spec.text, dec.bytes_used)
            } else if spec.text.chars().all(|c| c.is_ascii_digit()) {
                format!("{} bytes", dec.bytes_used)
            } else {
                format!("{} ({} bytes)", spec.text, dec.bytes_used)
            };
        meshes.push((name, out));
    }
    if to_gltf {
        let parts: Vec<gltf::Part> = meshes
            .iter()
            .map(|(name, mesh)| gltf::Part { name, mesh })
            .collect();
        gltf::write(&output, &parts)?;
    } else {
        mesh::write(&output, &meshes[0].1)?;
    }
    println!("wrote         {}", output.display());
    Ok(())
}
