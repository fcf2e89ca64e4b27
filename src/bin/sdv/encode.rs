//! `sdv encode`: a mesh, or an isosurface of a volume file with `--iso` (paper IV.B).

use super::common::*;
use super::isosurface::{print_field, FieldArgs};
use libsdv::{field_distance, IsoOptions, ZeroSetRule};

/// Encode a mesh, or the isosurface of a volume (`--iso`), as a progressive .sdv file.
#[derive(clap::Args)]
pub(crate) struct EncodeArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// Treat the input as a scalar volume (NRRD, MetaImage, VTK, NIfTI, INRIMAGE, raw) and
    /// encode its isosurface at this value. The grid is the field's own unless --resolution
    /// or --cell say otherwise (anisotropic fields: the largest cell at most
    /// s_min * sqrt(s_min / s_max) that divides s_max into whole cells, for the smallest and
    /// largest spacings; 0.8 for 3.2 x 3.2 x 1.5).
    #[arg(long)]
    pub(crate) iso: Option<f64>,
    /// With --iso: Newton iterations refining each linearised closest point (implies
    /// --zero-set linear).
    #[arg(long, default_value_t = 0, requires = "iso")]
    pub(crate) newton: usize,
    /// With --iso: closest points on the field's own marching-cubes surface (surface, the
    /// default: exact distances to the reference isosurface), or the paper's gradient-linearised
    /// ones (linear, IV.B).
    #[arg(long, value_enum, requires = "iso")]
    pub(crate) zero_set: Option<ZeroSetArg>,
    #[command(flatten)]
    pub(crate) grid: GridArgs,
    #[command(flatten)]
    pub(crate) codec: CodecArgs,
    #[command(flatten)]
    pub(crate) field: FieldArgs,
    /// Where the file ends: floor (the default) stops after the first pass whose surface is
    /// within 0.1 dB of the full file's PSNR, as the encoder measures it against the input
    /// (the mesh, or the field's isosurface); full codes every bit plane.
    #[arg(long, value_enum, default_value_t = DepthArg::Floor)]
    pub(crate) depth: DepthArg,
    /// After thresholding, compare the topology of the reconstruction with that of the
    /// unthresholded one and warn where components or genus changed (paper V.B).
    #[arg(long)]
    pub(crate) verify: bool,
}

pub(crate) fn run(args: EncodeArgs) -> Result<()> {
    if let Some(iso) = args.iso {
        return run_field(args, iso);
    }
    let EncodeArgs {
        input,
        output,
        grid,
        codec: c,
        verify,
        depth,
        ..
    } = args;
    if libsdv::field::is_volume_path(&input) {
        return Err(Error::invalid(format!(
            "{}: a volume file needs --iso VALUE (the isosurface to encode)",
            input.display()
        )));
    }
    let (m, vol, stats) = mesh_volume(&input, &grid)?;
    let mut opts = encode_options(&grid, &c);
    opts.sign = stats.signing;
    opts.depth = depth.depth();
    finish(
        &vol,
        &opts,
        Some(&m),
        target_psnr(&c),
        verify,
        &input,
        &output,
    )
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum DepthArg {
    Floor,
    Full,
}

impl DepthArg {
    fn depth(self) -> libsdv::Depth {
        match self {
            DepthArg::Floor => libsdv::Depth::default(),
            DepthArg::Full => libsdv::Depth::Full,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ZeroSetArg {
    Surface,
    Linear,
}

/// The PSNR asked for by `--psnr` or `--error`.
fn target_psnr(c: &CodecArgs) -> Option<f64> {
    c.psnr.or(c.error.map(|e| 20.0 * (1.0 / e).log10()))
}

fn run_field(args: EncodeArgs, iso: f64) -> Result<()> {
    let EncodeArgs {
        input,
        output,
        grid,
        codec: c,
        field,
        newton,
        zero_set,
        verify,
        depth,
        ..
    } = args;
    let rule = match zero_set {
        Some(ZeroSetArg::Surface) => ZeroSetRule::Surface,
        Some(ZeroSetArg::Linear) => ZeroSetRule::Linear,
        None if newton > 0 => ZeroSetRule::Linear,
        None => ZeroSetRule::Surface,
    };
    let f = field.read(&input)?;
    print_field(&f);
    let sizing = (grid.resolution.is_some() || grid.cell.is_some()).then(|| grid.sizing());
    let g = f.distance_grid(sizing).map_err(|e| named(&input, e))?;
    print_grid(&g);
    let mut opts = encode_options(&grid, &c);
    opts.sign = Signing::Scalar;
    opts.depth = depth.depth();
    let (vol, stats) = stage("distance transform", || {
        field_distance(&f, &g, &IsoOptions { iso, newton, rule })
    })
    .map_err(|e| named(&input, e))?;
    println!(
        "distance      {:.3} s (zero set {:.3} s, {} samples, {}; propagation {:.3} s, {:.2} updates per sample)",
        (stats.time_zero_set + stats.time_propagation).as_secs_f64(),
        stats.time_zero_set.as_secs_f64(),
        stats.zero_set,
        match rule {
            ZeroSetRule::Surface => "closest points on the field's marching-cubes surface".into(),
            ZeroSetRule::Linear => format!("linearised, newton {newton}"),
        },
        stats.time_propagation.as_secs_f64(),
        stats.updates_per_sample
    );
    println!("sign          field >= {iso} is positive");
    // With a target error or the floor, the reference is the field's own isosurface.
    let reference = match (target_psnr(&c), opts.depth) {
        (None, libsdv::Depth::Full) => None,
        _ => Some(f.isosurface(iso as f32).map_err(|e| named(&input, e))?),
    };
    finish(
        &vol,
        &opts,
        reference.as_ref(),
        target_psnr(&c),
        verify,
        &input,
        &output,
    )
}

/// Codes `vol` (to the floor or the whole file, `--size`, or the shortest prefix reaching a
/// target PSNR against `reference`, the surface `vol` was made from) and writes the file.
fn finish(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    reference: Option<&Mesh>,
    target: Option<f64>,
    verify: bool,
    input: &Path,
    output: &Path,
) -> Result<()> {
    let (bytes, report) = match (target, reference) {
        (Some(db), Some(reference)) => stage("fitting the size to the target error", || {
            let (bytes, report, reached) =
                libsdv::encode_volume_to_psnr(vol, reference, opts, db, 200_000)?;
            println!("target        {db:.2} dB; reached {reached:.2} dB");
            Ok((bytes, report))
        }),
        (_, Some(reference)) => stage("wavelet and coding", || {
            libsdv::encode_volume_against(vol, reference, opts)
        }),
        (_, None) => stage("wavelet and coding", || libsdv::encode_volume(vol, opts)),
    }
    .map_err(|e| named(input, e))?;
    if verify {
        stage("verifying topology", || {
            verify_threshold(vol, opts, report.steps)
        })
        .map_err(|e| named(input, e))?;
    }
    print_report(&report);
    print_depth(&report, opts.depth);
    if let Some(up) = opts.up {
        println!("up axis       {up} (recorded: version 1.1)");
    }
    libsdv::write_atomic(output, |w| w.write_all(&bytes))?;
    println!("wrote         {}", output.display());
    Ok(())
}

/// The paper's verification step (V.B): the surface of the thresholded coefficients against the
/// surface of all of them, both reconstructed losslessly; prints both and warns on a change.
fn verify_threshold(vol: &Volume<f32>, opts: &EncodeOptions, steps: usize) -> Result<()> {
    let surface_of = |mode: ThresholdMode| -> Result<_> {
        let v = libsdv::lossless_volume(vol, opts, steps, mode)?;
        Ok(surface::topology(&surface::extract_mesh(&v)))
    };
    let all = surface_of(ThresholdMode::None)?;
    let kept = surface_of(opts.threshold)?;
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

/// The report's line on where the file ends (issue 25): at the floor, and why, or at full
/// depth.
fn print_depth(r: &libsdv::EncodeReport, depth: libsdv::Depth) {
    match (r.floor, depth) {
        (Some(f), libsdv::Depth::Floor { tolerance_db }) if f.passes == r.passes_total => {
            println!(
                "depth         full: the floor is not reached ({:.2} dB against {}; the passes \
                 before the last lose more than {tolerance_db} dB)",
                f.psnr_full,
                if f.given_reference {
                    "the input"
                } else {
                    "the volume's zero set"
                },
            )
        }
        (Some(f), libsdv::Depth::Floor { tolerance_db }) => println!(
            "depth         floor: stopped after pass {} of {} (plane {}): {:.2} dB against {}, \
             full depth {:.2} dB in {} bytes; the later passes gain less than {tolerance_db} dB \
             (--depth full keeps them)",
            f.passes,
            r.passes_total,
            f.plane,
            f.psnr,
            if f.given_reference {
                "the input"
            } else {
                "the volume's zero set"
            },
            f.psnr_full,
            f.bytes_full
        ),
        (None, libsdv::Depth::Floor { .. }) => {
            println!("depth         full: the whole file has no surface to measure a floor on")
        }
        (_, libsdv::Depth::Full) => println!("depth         full: every bit plane (--depth full)"),
    }
}
