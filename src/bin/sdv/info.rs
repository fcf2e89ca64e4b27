//! `sdv info`.

use super::common::*;

/// A .sdv file's header, subbands and pass index; or a mesh's counts, bounds and topology.
#[derive(clap::Args)]
pub(crate) struct InfoArgs {
    pub(crate) input: PathBuf,
    /// Merge exactly coincident vertices of a mesh first and report how many.
    #[arg(long)]
    pub(crate) merge: bool,
    /// Print JSON (for .sdv files).
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn run(args: InfoArgs) -> Result<()> {
    let InfoArgs { input, merge, json } = args;
    let is_sdv = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("sdv"));
    if is_sdv {
        print_sdv_info(&open_sdv(&input)?, json);
        return Ok(());
    }
    let mut m = read_mesh(&input)?;
    println!("vertices      {}", m.positions.len());
    println!("triangles     {}", m.triangles.len());
    if merge {
        print_merge(&m.merge_coincident());
    }
    if let Some((lo, hi)) = m.bounds() {
        println!("bounds        {lo:?} .. {hi:?}");
    }
    println!("area          {:.6}", m.area());
    println!("volume        {:.6}", m.signed_volume());
    let t = surface::topology::topology(&m);
    println!(
        "topology      {} components, {} boundary edges, {} non-manifold edges, Euler {}{}",
        t.components,
        t.boundary_edges,
        t.nonmanifold_edges,
        t.euler,
        t.genus.map(|g| format!(", genus {g}")).unwrap_or_default()
    );
    Ok(())
}
