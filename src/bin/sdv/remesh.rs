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
}

pub(crate) fn run(args: RemeshArgs) -> Result<()> {
    let RemeshArgs {
        input,
        output,
        grid,
    } = args;
    let (_, vol, _) = mesh_volume(&input, &grid)?;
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
    Ok(())
}
