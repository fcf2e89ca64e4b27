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
    /// After thresholding, compare the topology of the reconstruction with that of the
    /// unthresholded one and warn where components or genus changed (paper V.B).
    #[arg(long)]
    pub(crate) verify: bool,
}

pub(crate) fn run(args: EncodeArgs) -> Result<()> {
    let EncodeArgs {
        input,
        output,
        grid,
        codec: c,
        verify,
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
    if verify {
        stage("verifying topology", || {
            verify_threshold(&vol, &opts, report.steps)
        })
        .map_err(|e| named(&input, e))?;
    }
    print_report(&report);
    libsdv::io::write_atomic(&output, |w| w.write_all(&bytes))?;
    println!("wrote         {}", output.display());
    Ok(())
}

/// The paper's verification step (V.B): the surface of the thresholded coefficients against the
/// surface of all of them, both reconstructed losslessly; prints both and warns on a change.
fn verify_threshold(vol: &Volume<f32>, opts: &EncodeOptions, steps: usize) -> Result<()> {
    use libsdv::wavelet::{lifting, quantize, Layout};
    let layout = Layout::new(vol.grid.dims, steps)?;
    let q = opts.quant * vol.grid.h;
    let surface_of = |mode: ThresholdMode| {
        let (mut coeffs, _) = codec::transform(vol, &layout, q, mode);
        lifting::inverse(&mut coeffs, &layout);
        let v = Volume {
            grid: vol.grid,
            data: quantize::dequantize(&coeffs, q),
        };
        surface::topology(&surface::extract_mesh(&v))
    };
    let all = surface_of(ThresholdMode::None);
    let kept = surface_of(opts.threshold);
    println!("verify        unthresholded: {}", topology_line(&all));
    println!("              thresholded:   {}", topology_line(&kept));
    if (all.components, all.genus) != (kept.components, kept.genus) {
        println!(
            "warning       thresholding changed the topology ({} -> {} components, genus {} -> {}); try --threshold none",
            all.components,
            kept.components,
            all.genus.map(|g| g.to_string()).unwrap_or_else(|| "-".into()),
            kept.genus.map(|g| g.to_string()).unwrap_or_else(|| "-".into())
        );
    }
    Ok(())
}
