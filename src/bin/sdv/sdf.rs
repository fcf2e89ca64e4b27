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
    let (_, vol, _) = mesh_volume(&input, &grid)?;
    libsdv::export::nrrd::write(&output, &vol)?;
    println!("wrote         {}", output.display());
    Ok(())
}
