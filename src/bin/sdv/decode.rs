//! `sdv decode`.

use super::common::*;
use super::render::{decode_mesh, parse_size_or_all, SizeSpec};
use libsdv::export::gltf;
use libsdv::export::lod::{self, LodOptions};

/// Decode a .sdv file (or any prefix of one) to a mesh: PLY, OBJ, or glTF (.glb / .gltf),
/// which can hold several budgets as levels of detail. glTF output is +Y up, turned from the
/// up axis the file records.
#[derive(clap::Args)]
pub(crate) struct DecodeArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Decode only the first N bytes of the file (units as for --size), or `all`. A glTF
    /// output takes a list in increasing order, such as 8KB,30KB,all: levels of detail, each
    /// lighter than the next (the budget on the coarsest grid that keeps its error within
    /// --lod-tolerance), as one scene per size and as MSFT_lod levels of the last one.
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
    /// With several budgets: how much (dB of PSNR against the complete file) a coarser grid
    /// may lose against the budget's own surface at --level.
    #[arg(long, default_value_t = 0.5)]
    pub(crate) lod_tolerance: f64,
    /// With several budgets: decode every one on the --level grid (as heavy as each other),
    /// as separate scenes, without MSFT_lod.
    #[arg(long)]
    pub(crate) no_lod: bool,
    /// How the decoded volume becomes a mesh: mc (marching cubes) or dual (dual contouring,
    /// which keeps sharp creases and corners; not with levels of detail).
    #[arg(long, value_enum, default_value_t = ExtractorArg::Mc)]
    pub(crate) extractor: ExtractorArg,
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
        lod_tolerance,
        no_lod,
        extractor,
    } = args;
    let rec = if midpoint {
        libsdv::Reconstruction::Midpoint
    } else {
        libsdv::Reconstruction::Estimated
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
    let lods = specs.len() > 1 && !no_lod;
    if lods && matches!(extractor, ExtractorArg::Dual) {
        return Err(Error::invalid(
            "--extractor dual does not make levels of detail yet: give one budget, or --no-lod",
        ));
    }
    if lods {
        if !(lod_tolerance.is_finite() && lod_tolerance >= 0.0) {
            return Err(Error::invalid(format!(
                "--lod-tolerance {lod_tolerance} must be a finite number of dB, 0 or more"
            )));
        }
        let budgets: Vec<Budget> = specs.iter().map(|s| s.budget).collect();
        let opts = LodOptions {
            level,
            iso_cells: iso,
            reconstruction: rec,
            tolerance_db: lod_tolerance,
            ..LodOptions::default()
        };
        let t = Instant::now();
        let levels = stage("levels of detail", || {
            lod::levels_of_detail(&d, &budgets, &opts)
        })
        .map_err(|e| named(&input, e))?;
        let mut meshes = Vec::new();
        for (spec, l) in specs.iter().zip(levels) {
            println!(
                "lod           {}: {} bytes{}, grid {} cells, {} triangles, {:.2} dB against the complete file ({:.2} dB at full grid){}",
                spec.text,
                l.bytes_used,
                if l.complete { " (complete)" } else { "" },
                l.scale,
                l.mesh.triangles.len(),
                l.psnr,
                l.psnr_prefix,
                if l.forced { ", coarser than the tolerance to be lighter" } else { "" }
            );
            meshes.push((part_name(spec, l.bytes_used), l.mesh));
        }
        println!("lod time      {:.3} s", t.elapsed().as_secs_f64());
        return write_gltf(&output, &meshes, d.up(), true);
    }
    let mut meshes = Vec::new();
    for spec in &specs {
        let t = Instant::now();
        let (out, dec) = decode_mesh(
            &d,
            &input,
            spec.budget,
            level,
            iso,
            rec,
            extractor.extractor(),
        )?;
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
        meshes.push((part_name(spec, dec.bytes_used), out));
    }
    if to_gltf {
        return write_gltf(&output, &meshes, d.up(), false);
    }
    mesh::write(&output, &meshes[0].1)?;
    println!("wrote         {}", output.display());
    Ok(())
}

/// The name of a budget's scene, node and mesh: its size as given and the bytes it decoded.
fn part_name(spec: &SizeSpec, bytes_used: usize) -> String {
    if spec.text.chars().all(|c| c.is_ascii_digit()) {
        format!("{bytes_used} bytes")
    } else {
        format!("{} ({bytes_used} bytes)", spec.text)
    }
}

/// Writes the meshes as glTF, turned to +Y up from `up`, as levels of detail if `lod`.
fn write_gltf(
    output: &Path,
    meshes: &[(String, Mesh)],
    up: Option<UpAxis>,
    lod: bool,
) -> Result<()> {
    let parts: Vec<gltf::Part> = meshes
        .iter()
        .map(|(name, mesh)| gltf::Part { name, mesh })
        .collect();
    gltf::write_with(output, &parts, &gltf::Options { up, lod })?;
    if let Some(u) = up.filter(|&u| u != UpAxis::PosY) {
        println!("axes          {u} up in the file, turned to +Y up for glTF");
    }
    println!("wrote         {}", output.display());
    Ok(())
}
