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
    if json {
        println!("{}", c.to_json());
    } else {
        println!("{c}");
    }
    Ok(())
}
