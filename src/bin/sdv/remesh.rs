//! `sdv remesh`.

use super::common::*;

/// Distance transform then marching cubes, no compression: the resolution floor.
#[derive(clap::Args)]
pub(crate) struct RemeshArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) grid: GridArgs,
    /// How the distance volume becomes a mesh: mc (marching cubes) or dual (dual contouring,
    /// which keeps sharp creases and corners).
    #[arg(long, value_enum, default_value_t = ExtractorArg::Mc)]
    pub(crate) extractor: ExtractorArg,
}

pub(crate) fn run(args: RemeshArgs) -> Result<()> {
    let RemeshArgs {
        input,
        output,
        grid,
        extractor,
    } = args;
    let (_, vol, _) = mesh_volume(&input, &grid)?;
    let t = Instant::now();
    let out = stage("surface", || {
        surface::try_extract(&vol, 0.0, extractor.extractor())
    })?;
    println!(
        "surface       {:.3} s, {} vertices, {} triangles",
        t.elapsed().as_secs_f64(),
        out.positions.len(),
        out.triangles.len()
    );
    mesh::write(&output, &out)?;
    println!("wrote         {}", output.display());
    Ok(())
}
