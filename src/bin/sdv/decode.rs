//! `sdv decode`.

use super::common::*;

/// Decode a .sdv file (or any prefix of one) to a mesh.
#[derive(clap::Args)]
pub(crate) struct DecodeArgs {
    pub(crate) input: PathBuf,
    #[arg(short, long)]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) budget: BudgetArgs,
    /// Resolution level: 0 is full, each level halves the grid.
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
    /// Iso value in cells of the decoded grid: 0 for signed files; about 0.5 for unsigned
    /// files (a shell of that half-thickness around the sheet).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) iso: f64,
}

pub(crate) fn run(args: DecodeArgs) -> Result<()> {
    let DecodeArgs {
        input,
        output,
        budget,
        level,
        iso,
    } = args;
    let d = open_sdv(&input)?;
    let t = Instant::now();
    let dec =
        stage("decoding", || d.decode(budget.budget(), level)).map_err(|e| named(&input, e))?;
    let td = t.elapsed();
    let t = Instant::now();
    let iso = (iso * dec.volume.grid.h) as f32;
    let out = stage("marching cubes", || {
        surface::try_extract_mesh_at(&dec.volume, iso)
    })
    .map_err(|e| named(&input, e))?;
    let [nx, ny, nz] = dec.volume.grid.dims;
    println!(
        "decoded       {} bytes, {} passes{}, level {level} ({nx} x {ny} x {nz}), {:.3} s",
        dec.bytes_used,
        dec.passes_complete,
        if dec.complete { " (complete)" } else { "" },
        td.as_secs_f64()
    );
    println!(
        "surface       {:.3} s, {} vertices, {} triangles",
        t.elapsed().as_secs_f64(),
        out.positions.len(),
        out.triangles.len()
    );
    if out.triangles.is_empty() && d.header().sign_method == 3 && iso <= 0.0 {
        return Err(Error::invalid(format!(
            "{}: the file holds unsigned distances, so the zero level set is empty; use --iso 0.5",
            input.display()
        )));
    }
    mesh::write(&output, &out)?;
    println!("wrote         {}", output.display());
    Ok(())
}
