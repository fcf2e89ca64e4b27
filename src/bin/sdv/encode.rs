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
    let opts = encode_options(&grid, &c);
    let (vol, stats) = distance(&m, &g, &grid.options()).map_err(|e| named(&input, e))?;
    print_distance(&stats, opts.sign);
    let target = c.psnr.or(c.error.map(|e| 20.0 * (1.0 / e).log10()));
    let (bytes, report) = match target {
        None => stage("wavelet and coding", || codec::encode_volume(&vol, &opts)),
        Some(db) => stage("fitting the size to the target error", || {
            let (bytes, report, reached) =
                codec::encode_volume_to_psnr(&vol, &m, &opts, db, 200_000)?;
            println!("target        {db:.2} dB; reached {reached:.2} dB");
            Ok((bytes, report))
        }),
    }
    .map_err(|e| named(&input, e))?;
    print_report(&report);
    libsdv::io::write_atomic(&output, |w| w.write_all(&bytes))?;
    println!("wrote         {}", output.display());
    Ok(())
}
