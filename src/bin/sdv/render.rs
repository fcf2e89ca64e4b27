//! `sdv render`, and what `decode`, `slice` and `progressive` share with it: budget lists,
//! view arguments, reading an `.sdv` or a mesh.

use super::common::*;
use libsdv::export::render::{self, Camera, RenderOptions, View};

/// A budget as written on the command line: a size (units as for --size) or `all`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SizeSpec {
    /// The text as given, for names and labels.
    pub(crate) text: String,
    pub(crate) budget: Budget,
}

/// Parses `8KB`, `30000` or `all`.
pub(crate) fn parse_size_or_all(text: &str) -> std::result::Result<SizeSpec, String> {
    let t = text.trim();
    let budget = if t.eq_ignore_ascii_case("all") {
        Budget::All
    } else {
        Budget::Bytes(parse_size(t)?)
    };
    Ok(SizeSpec {
        text: t.to_string(),
        budget,
    })
}

/// Whether `path` is read as a `.sdv` file (by its extension) rather than a mesh.
pub(crate) fn is_sdv(path: &Path) -> bool {
    path.extension()
        .map(|e| e.eq_ignore_ascii_case("sdv"))
        .unwrap_or(false)
}

/// The camera and picture arguments.
#[derive(Args, Clone)]
pub(crate) struct ViewArgs {
    /// Camera direction: front, back, left, right, top, bottom, iso, or AZIMUTH,ELEVATION in
    /// degrees.
    #[arg(long, default_value = "iso", allow_hyphen_values = true)]
    pub(crate) view: String,
    /// The axis that points up: x, y, z, -x, -y or -z (default: the one a .sdv file records,
    /// else y).
    #[arg(long, allow_hyphen_values = true)]
    pub(crate) up: Option<String>,
    /// Picture size in pixels, WIDTHxHEIGHT.
    #[arg(long, value_parser = parse_dims)]
    pub(crate) size: Option<(usize, usize)>,
    /// Samples per pixel along each side, 1 to 4.
    #[arg(long, default_value_t = 3)]
    pub(crate) supersample: usize,
    /// No shadows.
    #[arg(long)]
    pub(crate) no_shadows: bool,
    /// No ambient occlusion.
    #[arg(long)]
    pub(crate) no_occlusion: bool,
}

impl ViewArgs {
    /// The camera direction, with `--up` if given, else the up axis `recorded` in the file
    /// (spec/SDV.md §5), else +Y.
    pub(crate) fn view(&self, recorded: Option<UpAxis>) -> Result<View> {
        let v = match (&self.up, recorded) {
            (Some(text), _) => View::default().with_up(text)?,
            (None, Some(up)) => View::default().with_up_axis(up),
            (None, None) => View::default(),
        };
        v.with(&self.view)
    }
    pub(crate) fn options(&self) -> Result<RenderOptions> {
        if !(1..=4).contains(&self.supersample) {
            return Err(Error::invalid(format!(
                "--supersample {} must be 1 to 4",
                self.supersample
            )));
        }
        Ok(RenderOptions {
            supersample: self.supersample,
            shadows: !self.no_shadows,
            occlusion: !self.no_occlusion,
            ..RenderOptions::default()
        })
    }
}

/// Parses `800x600`.
pub(crate) fn parse_dims(text: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("'{text}' is not a picture size (try 800x600)");
    let (w, h) = text.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!(
            "picture size {text} must be 1 to 8192 pixels a side"
        ));
    }
    Ok((w, h))
}

/// Decodes `budget` at `level` and extracts the surface with `extractor`.
///
/// The surface is the level set at `iso_cells` cells of the decoded grid; `None` means 0 for
/// signed files and ½ for unsigned ones (a shell of that half-thickness around the sheet).
pub(crate) fn decode_mesh(
    d: &Decoder,
    input: &Path,
    budget: Budget,
    level: usize,
    iso_cells: Option<f64>,
    rec: libsdv::Reconstruction,
    extractor: surface::Extractor,
) -> Result<(Mesh, libsdv::Decoded)> {
    let dec =
        stage("decoding", || d.decode_with(budget, level, rec)).map_err(|e| named(input, e))?;
    let h = dec.volume.grid.h;
    let iso = iso_cells.map_or_else(|| d.surface_iso(h), |c| (c * h) as f32);
    let m = stage("surface", || {
        surface::try_extract(&dec.volume, iso, extractor)
    })
    .map_err(|e| named(input, e))?;
    Ok((m, dec))
}

/// Render a shaded picture of a .sdv file's surface (any prefix) or of a mesh.
#[derive(clap::Args)]
pub(crate) struct RenderArgs {
    /// A .sdv file, or a mesh (PLY, OBJ, OFF, STL, glTF).
    pub(crate) input: PathBuf,
    /// The PNG to write.
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) budget: BudgetArgs,
    /// Resolution level: 0 is full, each level halves the grid.
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
    #[command(flatten)]
    pub(crate) view: ViewArgs,
}

pub(crate) fn run(args: RenderArgs) -> Result<()> {
    let RenderArgs {
        input,
        output,
        budget,
        level,
        view,
    } = args;
    let (w, h) = view.size.unwrap_or((960, 720));
    let mut recorded = None;
    let m = if is_sdv(&input) {
        let d = open_sdv(&input)?;
        recorded = d.up();
        let (m, dec) = decode_mesh(
            &d,
            &input,
            budget.budget(),
            level,
            None,
            Default::default(),
            Default::default(),
        )?;
        println!(
            "decoded       {} bytes, {} passes{}, {} triangles",
            dec.bytes_used,
            dec.passes_complete,
            if dec.complete { " (complete)" } else { "" },
            m.triangles.len()
        );
        m
    } else {
        if budget.bytes.is_some() || budget.passes.is_some() || level != 0 {
            return Err(Error::invalid(format!(
                "{}: --bytes, --passes and --level apply to .sdv files, not meshes",
                input.display()
            )));
        }
        read_mesh(&input)?
    };
    if m.triangles.is_empty() {
        return Err(Error::invalid(format!(
            "{}: the surface is empty at this budget; nothing to render",
            input.display()
        )));
    }
    let cam = Camera::fit(&m.positions, &view.view(recorded)?, w, h)?;
    let t = Instant::now();
    let r = stage("rendering", || render::render(&m, &cam, &view.options()?))?;
    r.image.write_png(&output)?;
    println!(
        "rendered      {w} x {h}, {:.1} % covered, {:.3} s",
        100.0 * r.coverage,
        t.elapsed().as_secs_f64()
    );
    println!("wrote         {}", output.display());
    Ok(())
}
