//! Issue 25, part 2 (sharp features): the floor of marching cubes (with its compensation,
//! today's extractor) against dual contouring (`surface::dual`) on the same distance volumes,
//! computed as `sdv remesh` does (automatic signing, repair), and on decoded prefixes. Prints a
//! Markdown table: PSNR against the input mesh as `sdv compare` measures it, topology of the
//! welded output, and the extraction time.
//!
//! `cargo run --release --example sharp_floor -- [DIR] [MESH:RES ...] [--decoded MESH:RES:BYTES,..]`
//! (meshes are file names in DIR, default /work/shared/data/meshes; BYTES `all` for the whole
//! file). Without MESH:RES arguments it runs the list of bench/results/sharp.md.

use libsdv::metric::{compare, CompareOptions};
use libsdv::surface::dual::{try_extract_dual_with, Normals};
use libsdv::surface::{topology, try_extract_mesh_at};
use libsdv::{
    mesh_distance_with, Budget, Decoder, EncodeOptions, Grid, Mesh, Progress, SignOptions, Signing,
    Sizing, Volume,
};
use std::path::Path;
use std::time::Instant;

const DEFAULT: &[&str] = &[
    "fandisk_cgal.off:128",
    "fandisk_cgal.off:192",
    "blade_cgal.off:256",
    "horse.ply:192",
    "horse.ply:256",
    "bunny_npm.ply:128",
    "spot_triangulated.obj:128",
    "3holes_libigl.off:128",
];

/// One extractor's row.
fn row(label: &str, method: &str, input: &Mesh, vol: &Volume<f32>, iso: f32) -> libsdv::Result<()> {
    let t = Instant::now();
    let dual =
        |n: Normals, per_sheet: bool| try_extract_dual_with(vol, iso, n, per_sheet, Progress::NONE);
    let out = match method {
        "mc" => try_extract_mesh_at(vol, iso)?,
        "dc-tricubic" => dual(Normals::Tricubic, true)?,
        "dc-tricubic-1v" => dual(Normals::Tricubic, false)?,
        "dc-eno" => dual(Normals::Eno, true)?,
        "dc-eno-1v" => dual(Normals::Eno, false)?,
        "dc-hybrid" => dual(Normals::Hybrid, true)?,
        "dc-eno+comp" | "dc-eno-1v+comp" => {
            // Then marching cubes' chord compensation.
            let mut m = dual(Normals::Eno, method == "dc-eno+comp")?;
            libsdv::surface::compensate::compensate(&mut m, vol, iso);
            m
        }
        _ => {
            return Err(libsdv::Error::invalid(format!(
                "unknown extractor {method}"
            )))
        }
    };
    let secs = t.elapsed().as_secs_f64();
    let c = compare(input, &out, &CompareOptions::default())?;
    let mut w = out.clone();
    w.merge_coincident();
    let topo = topology(&w);
    println!(
        "| {label} | {method} | {:.2} | {} | {} | {} | {} | {} | {secs:.2} |",
        c.psnr,
        out.triangles.len(),
        topo.components,
        topo.genus.map_or("-".to_string(), |g| g.to_string()),
        topo.boundary_edges,
        topo.nonmanifold_edges,
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut dir = "/work/shared/data/meshes".to_string();
    let mut runs: Vec<String> = Vec::new();
    let mut decoded: Vec<String> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--decoded" {
            decoded.push(args.next().ok_or("--decoded MESH:RES:BYTES,...")?);
        } else if a.contains(':') {
            runs.push(a);
        } else {
            dir = a;
        }
    }
    if runs.is_empty() && decoded.is_empty() {
        runs = DEFAULT.iter().map(|s| s.to_string()).collect();
    }
    println!("| mesh, grid | extractor | PSNR dB | triangles | components | genus | boundary edges | non-manifold edges | extraction s |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let methods = [
        "mc",
        "dc-tricubic-1v",
        "dc-tricubic",
        "dc-eno-1v",
        "dc-eno",
        "dc-eno-1v+comp",
        "dc-eno+comp",
    ];
    for r in &runs {
        let (name, res) = r.rsplit_once(':').ok_or("MESH:RES")?;
        let res: usize = res.parse()?;
        let input = libsdv::mesh::read(&Path::new(&dir).join(name))?;
        let (lo, hi) = input.bounds().ok_or("mesh has no triangles")?;
        let grid = Grid::around(lo, hi, Sizing::Resolution(res))?;
        let sign = SignOptions {
            signing: Signing::Auto,
            repair: true,
        };
        let (vol, _) = mesh_distance_with(&input, &grid, &sign)?;
        for m in methods {
            row(&format!("{name} {res} remesh"), m, &input, &vol, 0.0)?;
        }
    }
    for d in &decoded {
        let mut parts = d.split(':');
        let name = parts.next().ok_or("MESH")?;
        let res: usize = parts.next().ok_or("RES")?.parse()?;
        let sizes = parts.next().ok_or("BYTES")?;
        let input = libsdv::mesh::read(&Path::new(&dir).join(name))?;
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(res),
            ..EncodeOptions::default()
        };
        let (bytes, _) = libsdv::encode_mesh(&input, &opts)?;
        let dec = Decoder::open(&bytes)?;
        for s in sizes.split(',') {
            let budget = if s == "all" {
                Budget::All
            } else {
                Budget::Bytes(s.parse()?)
            };
            let out = dec.decode(budget, 0)?;
            let iso = dec.surface_iso(out.volume.grid.h);
            let label = format!(
                "{name} {res} decoded {} B of {}",
                out.bytes_used,
                bytes.len()
            );
            for m in methods {
                row(&label, m, &input, &out.volume, iso)?;
            }
        }
    }
    Ok(())
}
