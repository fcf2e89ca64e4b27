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
    /// Topology: for a mesh, its components, genus, boundary and non-manifold edges, what repair
    /// would change and which sign rule auto would pick; for a .sdv file, the same for the
    /// surface of every decoded prefix (one per coding pass).
    #[arg(long)]
    pub(crate) topology: bool,
    /// With --topology on a .sdv file: decode at this level (each level halves the grid).
    #[arg(long, default_value_t = 0)]
    pub(crate) level: usize,
}

pub(crate) fn run(args: InfoArgs) -> Result<()> {
    let InfoArgs {
        input,
        merge,
        json,
        topology,
        level,
    } = args;
    let is_sdv = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("sdv"));
    if is_sdv {
        let d = open_sdv(&input)?;
        if topology {
            return prefix_topology(&d, level, json).map_err(|e| named(&input, e));
        }
        print_sdv_info(&d, json);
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
    if topology {
        println!("welded        {}", topology_line(&welded_topology(&m)));
        let mut r = m.clone();
        let report = libsdv::mesh::repair::repair(&mut r);
        println!("repair        {report}");
        println!("repaired      {}", topology_line(&surface::topology(&r)));
        println!("volume        {:.6} after repair", r.signed_volume());
        let (s, why) = libsdv::choose_signing(&r);
        println!("sign auto     {} ({why})", s.name());
    }
    Ok(())
}

/// The topology of the surface of every decoded prefix: one line per coding pass.
fn prefix_topology(d: &Decoder, level: usize, json: bool) -> Result<()> {
    let mut rows = Vec::new();
    if !json {
        println!("passes  bytes      topology of the decoded surface (level {level})");
    }
    for k in 0..=d.passes().len() {
        let dec = d.decode(Budget::Passes(k), level)?;
        let t = surface::topology(&surface::extract_mesh(&dec.volume));
        if json {
            rows.push(serde_json::json!({
                "passes": k,
                "bytes": dec.bytes_used,
                "components": t.components,
                "genus": t.genus,
                "boundary_edges": t.boundary_edges,
                "nonmanifold_edges": t.nonmanifold_edges,
                "triangles": t.faces,
            }));
        } else {
            println!("{k:>6}  {:<9}  {}", dec.bytes_used, topology_line(&t));
        }
    }
    if json {
        println!("{}", serde_json::Value::Array(rows));
    }
    Ok(())
}
