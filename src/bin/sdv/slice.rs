//! `sdv slice`.

use super::common::*;
use super::render::is_sdv;
use libsdv::export::exr;
use libsdv::export::slice::{self, Axis, SliceStyle};

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum AxisArg {
    X,
    Y,
    Z,
}

/// A slice of the distance volume as EXR (one float32 channel Y) or PNG (colour map, zero
/// contour, scale bar in cells).
#[derive(clap::Args)]
pub(crate) struct SliceArgs {
    /// A .sdv file (decoded at --bytes / --passes / --level) or a mesh (distance transform on
    /// the grid of --resolution / --cell).
    pub(crate) input: PathBuf,
    /// The .exr or .png to write.
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    /// The axis the slice is taken across.
    #[arg(long, value_enum, default_value_t = AxisArg::Z)]
    pub(crate) axis: AxisArg,
    /// Slice number along the axis (default: the middle one).
    #[arg(long, conflicts_with = "all")]
    pub(crate) index: Option<usize>,
    /// Every slice: one multi-layer EXR, or a numbered series (always for PNG, or --series).
    #[arg(long)]
    pub(crate) all: bool,
    /// With --all, write files OUTPUT_z000.exr, OUTPUT_z001.exr, ... instead of one file.
    #[arg(long, requires = "all")]
    pub(crate) series: bool,
    /// PNG: distance in cells shown at full colour (default: the slice's largest).
    #[arg(long)]
    pub(crate) range: Option<f64>,
    /// PNG: picture pixels per cell (default: about 720 pixels on the longer side).
    #[arg(long)]
    pub(crate) pixels_per_cell: Option<f64>,
    #[command(flatten)]
    pub(crate) budget: BudgetArgs,
    /// Resolution level: 0 is full, each level halves the grid.
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
    #[command(flatten)]
    pub(crate) grid: GridArgs,
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Exr,
    Png,
}

pub(crate) fn run(args: SliceArgs) -> Result<()> {
    let kind = match args
        .output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .as_deref()
    {
        Some("exr") => Kind::Exr,
        Some("png") => Kind::Png,
        _ => {
            return Err(Error::NotSupported(format!(
                "{}: slices are written as .exr or .png",
                args.output.display()
            )))
        }
    };
    let vol = if is_sdv(&args.input) {
        let d = open_sdv(&args.input)?;
        let dec = stage("decoding", || d.decode(args.budget.budget(), args.level))
            .map_err(|e| named(&args.input, e))?;
        println!(
            "decoded       {} bytes, {} passes{}",
            dec.bytes_used,
            dec.passes_complete,
            if dec.complete { " (complete)" } else { "" }
        );
        print_grid(&dec.volume.grid);
        dec.volume
    } else {
        if args.budget.bytes.is_some() || args.budget.passes.is_some() || args.level != 0 {
            return Err(Error::invalid(format!(
                "{}: --bytes, --passes and --level apply to .sdv files, not meshes",
                args.input.display()
            )));
        }
        mesh_volume(&args.input, &args.grid)?.1
    };
    let axis = match args.axis {
        AxisArg::X => Axis::X,
        AxisArg::Y => Axis::Y,
        AxisArg::Z => Axis::Z,
    };
    let n = vol.grid.dims[axis.index()];
    let slices = if args.all {
        slice::all_slices(&vol, axis)?
    } else {
        vec![slice::slice(&vol, axis, args.index.unwrap_or(n / 2))?]
    };
    let style = SliceStyle {
        pixels_per_cell: args.pixels_per_cell,
        range: args.range,
        ..SliceStyle::default()
    };
    let write_one = |path: &Path, s: &slice::Slice| -> Result<()> {
        match kind {
            Kind::Exr => exr::write(path, std::slice::from_ref(s)),
            Kind::Png => slice::picture(s, &style)?.write_png(path),
        }
    };
    if slices.len() == 1 {
        write_one(&args.output, &slices[0])?;
        println!(
            "wrote         {} (slice {} across {})",
            args.output.display(),
            slices[0].index,
            axis.name()
        );
    } else if kind == Kind::Exr && !args.series {
        exr::write(&args.output, &slices)?;
        println!(
            "wrote         {} ({} layers, one per slice across {})",
            args.output.display(),
            slices.len(),
            axis.name()
        );
    } else {
        let stem = args.output.with_extension("");
        let ext = if kind == Kind::Exr { "exr" } else { "png" };
        for s in &slices {
            let path = PathBuf::from(format!("{}_{}.{ext}", stem.display(), s.name()));
            write_one(&path, s)?;
        }
        println!(
            "wrote         {}_{}000.{ext} to {}_{}{:03}.{ext}",
            stem.display(),
            axis.name(),
            stem.display(),
            axis.name(),
            slices.len() - 1
        );
    }
    Ok(())
}
