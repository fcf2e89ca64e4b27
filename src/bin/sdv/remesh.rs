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
    let (m, vol, _) = mesh_volume(&input, &grid)?;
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
    warn_lost_parts(&m, &out, vol.grid.h);
    mesh::write(&output, &out)?;
    println!("wrote         {}", output.display());
    Ok(())
}

/// Says so when the surface lost or split parts of the input `m` (issue 25: a part thinner than
/// a cell of width `h` vanishes or breaks up without a word otherwise).
fn warn_lost_parts(m: &Mesh, out: &Mesh, h: f64) {
    let before = welded_topology(m).components;
    let after = surface::topology(out).components;
    let h = if h >= 0.01 {
        format!("{h:.4}")
    } else {
        format!("{h:.3e}")
    };
    if out.triangles.is_empty() {
        println!(
            "warning       the surface is empty: the input is thinner than a cell ({h}) everywhere; a finer --resolution or --cell may keep it"
        );
    } else if after != before {
        println!(
            "warning       the surface has {after} components where the input has {before}: parts thinner than a cell ({h}) split or vanish, overlapping shells merge; a finer --resolution or --cell may keep thin parts"
        );
    }
}
