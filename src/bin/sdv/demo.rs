//! `sdv demo`.

use super::common::*;

/// The small mesh built into the binary for `sdv demo`: the low-resolution Stanford bunny
/// (public domain per its npm package; see tests/data/README.md).
const DEMO_MESH: &[u8] = include_bytes!("../../../tests/data/bunny_npm.ply");

/// The main job on the built-in bunny: encode it, decode prefixes, measure each.
#[derive(clap::Args)]
pub(crate) struct DemoArgs {
    #[arg(long, default_value_t = 64)]
    pub(crate) resolution: usize,
}

pub(crate) fn run(args: DemoArgs) -> Result<()> {
    let DemoArgs { resolution } = args;
    let m = mesh::read_bytes("bunny_npm.ply", DEMO_MESH)?;
    println!(
        "mesh          built-in bunny, {} vertices, {} triangles",
        m.positions.len(),
        m.triangles.len()
    );
    let opts = EncodeOptions {
        sizing: Sizing::Resolution(resolution),
        ..EncodeOptions::default()
    };
    let (bytes, report) = stage("encoding", || libsdv::encode_mesh(&m, &opts))?;
    print_grid(&report.grid);
    if let Some(stats) = &report.distance {
        print_distance(stats);
    }
    print_report(&report);
    let dec = Decoder::open(&bytes)?;
    println!("prefix bytes  passes  triangles  PSNR (dB)");
    let mut budgets: Vec<usize> = [1000, 2000, 4000, 8000, 16000, 32000]
        .into_iter()
        .filter(|&b| b < bytes.len() && b > dec.payload_offset())
        .collect();
    budgets.push(bytes.len());
    for b in budgets {
        let d = dec.decode(Budget::Bytes(b), 0)?;
        let out = surface::extract_mesh(&d.volume);
        let psnr = if out.triangles.is_empty() {
            "-".to_string()
        } else {
            let metric = CompareOptions {
                samples: 100_000,
                ..CompareOptions::default()
            };
            format!("{:.2}", compare(&m, &out, &metric)?.psnr)
        };
        println!(
            "{b:>12}  {:>6}  {:>9}  {psnr}",
            d.passes_complete,
            out.triangles.len()
        );
    }
    Ok(())
}
