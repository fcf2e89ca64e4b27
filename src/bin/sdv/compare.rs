//! `sdv compare`.

use super::common::*;

/// Metro-style surface error between two meshes (relative to A's bounding-box diagonal).
#[derive(clap::Args)]
pub(crate) struct CompareArgs {
    pub(crate) a: PathBuf,
    pub(crate) b: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Surface samples per mesh.
    #[arg(long)]
    pub(crate) samples: Option<usize>,
}

pub(crate) fn run(args: CompareArgs) -> Result<()> {
    let CompareArgs {
        a,
        b,
        json,
        samples,
    } = args;
    let ma = read_mesh(&a)?;
    let mb = read_mesh(&b)?;
    let mut opts = CompareOptions::default();
    if let Some(n) = samples {
        opts.samples = n;
    }
    let c = stage("comparing", || compare(&ma, &mb, &opts))?;
    let (ta, tb) = (welded_topology(&ma), welded_topology(&mb));
    if json {
        let mut v = c.to_json();
        if let Ok(mut obj) = serde_json::from_str::<serde_json::Value>(&v) {
            let topo = |t: &surface::Topology| {
                serde_json::json!({
                    "components": t.components,
                    "genus": t.genus,
                    "boundary_edges": t.boundary_edges,
                    "nonmanifold_edges": t.nonmanifold_edges,
                    "misoriented_edges": t.misoriented_edges,
                    "euler": t.euler,
                })
            };
            obj["topology_a"] = topo(&ta);
            obj["topology_b"] = topo(&tb);
            v = obj.to_string();
        }
        println!("{v}");
    } else {
        println!("{c}");
        println!("topology A    {}", topology_line(&ta));
        println!("topology B    {}", topology_line(&tb));
        if (ta.components, ta.genus) != (tb.components, tb.genus) {
            println!("warning       the two surfaces differ in components or genus");
        }
    }
    Ok(())
}
