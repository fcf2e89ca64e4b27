//! `sdv sdf`.

use super::common::*;

/// Signed-distance volume of a mesh, written as NRRD (float32) for inspection.
#[derive(clap::Args)]
pub(crate) struct SdfArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) grid: GridArgs,
}

pub(crate) fn run(args: SdfArgs) -> Result<()> {
    let SdfArgs {
        input,
        output,
        grid,
    } = args;
    let m = read_mesh_for(&input, &grid)?;
    let g = grid_for(&m, grid.sizing(), &input)?;
    print_grid(&g);
    let opts = grid.options();
    let (vol, stats) = distance(&m, &g, &opts).map_err(|e| named(&input, e))?;
    print_distance(&stats);
    libsdv::export::nrrd::write(&output, &vol)?;
    println!("wrote         {}", output.display());
    Ok(())
}
