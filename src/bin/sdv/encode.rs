//! `sdv encode`.

use super::common::*;

/// Encode a mesh as a progressive .sdv file.
#[derive(clap::Args)]
pub(crate) struct EncodeArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) grid: GridArgs,
    #[command(flatten)]
    pub(crate) codec: CodecArgs,
}

pub(crate) fn run(args: EncodeArgs) -> Result<()> {
    let EncodeArgs {
        input,
        output,
        grid,
        codec: c,
    } = args;
    let m = read_mesh_for(&input, &grid)?;
    let g = grid_for(&m, grid.sizing(), &input)?;
    print_grid(&g);
    let mut opts = encode_options(&grid, &c);
    let (vol, stats) = distance(&m, &g, &grid.options()).map_err(|e| named(&input, e))?;
    print_distance(&stats);
    if let Some(m) = stats.signing.method() {
        opts.sign = m;
    }
    let (bytes, report) = stage("wavelet and coding", || codec::encode_volume(&vol, &opts))
        .map_err(|e| named(&input, e))?;
    let bytes = restamp_sign(bytes, stats.signing)?;
    print_report(&report);
    libsdv::io::write_atomic(&output, |w| w.write_all(&bytes))?;
    println!("wrote         {}", output.display());
    Ok(())
}
