//! Stage timings for `bench/speed.py` (issue 6), each stage timed alone in memory (no file
//! reading), wall and CPU seconds, medians of `--runs`:
//!
//! * on the signed distance of a torus on an n³ grid (default 512; `--n 0` skips it): marching
//!   cubes (vertices on their edges, as a peer's), the chord compensation after it, forward
//!   and inverse lifting of the quantised volume (the encoder's `q` and steps). With
//!   `--raw PATH` the volume is also written as little-endian float32, x fastest, so a peer can
//!   extract the same surface;
//! * with `--sdv FILE`: the decode of its first `--bytes` bytes (default 30000) to a mesh, stage
//!   by stage: headers, coefficients (the coder), inverse lifting, dequantisation, marching
//!   cubes, chord compensation.
//!
//! `cargo run --release --example speed_stages -- [--n 512] [--runs 5] [--raw PATH]
//! [--sdv FILE --bytes N]`; prints one JSON object.

use libsdv::internals::wavelet::{lifting, quantize, Layout};
use libsdv::surface::{compensate::compensate, try_extract_mesh_placed, Placement};
use libsdv::{Budget, Decoder, Reconstruction};
use libsdv::{Grid, Volume};
use rayon::prelude::*;
use std::io::Write;
use std::time::Instant;

/// Torus in the unit cube: major radius 0.3, minor radius 0.12, axis z, centred.
fn torus(n: usize) -> Volume<f32> {
    let grid = Grid {
        origin: [0.0; 3],
        h: 1.0 / (n - 1) as f64,
        dims: [n; 3],
    };
    let mut data = vec![0f32; grid.len()];
    data.par_chunks_mut(n * n)
        .enumerate()
        .for_each(|(k, layer)| {
            for j in 0..n {
                for i in 0..n {
                    let p = grid.position(i, j, k);
                    let (x, y, z) = (p[0] - 0.5, p[1] - 0.5, p[2] - 0.5);
                    let ring = (x * x + y * y).sqrt() - 0.3;
                    layer[i + n * j] = ((ring * ring + z * z).sqrt() - 0.12) as f32;
                }
            }
        });
    Volume { grid, data }
}

/// CPU seconds used by this process so far (all threads; Linux `/proc/self/stat`, 10 ms
/// ticks), or NaN where that is not available.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    match (f.get(11), f.get(12)) {
        (Some(u), Some(s)) => match (u.parse::<f64>(), s.parse::<f64>()) {
            (Ok(u), Ok(s)) => (u + s) / 100.0,
            _ => f64::NAN,
        },
        _ => f64::NAN,
    }
}

/// Wall and CPU seconds of one call.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let c = cpu_seconds();
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64(), cpu_seconds() - c)
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Per-run wall and CPU seconds of one stage.
#[derive(Default)]
struct Runs {
    wall: Vec<f64>,
    cpu: Vec<f64>,
}

impl Runs {
    fn push(&mut self, wall: f64, cpu: f64) {
        self.wall.push(wall);
        self.cpu.push(cpu);
    }
    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "s": median(&self.wall),
            "cpu_s": median(&self.cpu),
            "runs_s": self.wall,
        })
    }
}

fn volume_stages(
    n: usize,
    runs: usize,
    raw: Option<&str>,
) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let vol = torus(n);
    if let Some(path) = raw {
        let mut bytes = Vec::with_capacity(vol.data.len() * 4);
        for v in &vol.data {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::File::create(path)?.write_all(&bytes)?;
    }
    let (mut mc, mut comp) = (Runs::default(), Runs::default());
    let (mut triangles, mut vertices) = (0, 0);
    for _ in 0..runs {
        let (m, w, c) = timed(|| try_extract_mesh_placed(&vol, 0.0, Placement::Cubic));
        let mut m = m?;
        mc.push(w, c);
        let ((), w, c) = timed(|| compensate(&mut m, &vol, 0.0));
        comp.push(w, c);
        triangles = m.triangles.len();
        vertices = m.positions.len();
    }
    // The encoder's quantisation (1/64 cell) and default steps, as `codec::encode_volume`.
    let q = vol.grid.h / 64.0;
    let coeffs = quantize::quantize(&vol.data, q);
    drop(vol);
    let layout = Layout::new([n; 3], Layout::default_steps([n; 3], 2, 8))?;
    let (mut fwd, mut inv) = (Runs::default(), Runs::default());
    let mut work = coeffs.clone();
    for _ in 0..runs {
        work.copy_from_slice(&coeffs);
        let ((), w, c) = timed(|| lifting::forward(&mut work, &layout));
        fwd.push(w, c);
        let ((), w, c) = timed(|| lifting::inverse(&mut work, &layout));
        inv.push(w, c);
    }
    if work != coeffs {
        return Err("lifting did not invert exactly".into());
    }
    Ok(serde_json::json!({
        "n": n,
        "steps": layout.len(),
        "marching_cubes": mc.json(),
        "compensation": comp.json(),
        "triangles": triangles,
        "vertices": vertices,
        "lifting_forward": fwd.json(),
        "lifting_inverse": inv.json(),
    }))
}

fn decode_stages(
    path: &str,
    prefix: usize,
    runs: usize,
) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let file = std::fs::read(path)?;
    let bytes = &file[..prefix.min(file.len())];
    let [mut open, mut coder, mut inverse, mut deq, mut mc, mut comp, mut total]: [Runs; 7] =
        Default::default();
    let (mut triangles, mut used, mut dims) = (0, 0, [0; 3]);
    for _ in 0..runs {
        let c0 = cpu_seconds();
        let t0 = Instant::now();
        let (dec, w, c) = timed(|| Decoder::open(bytes));
        let dec = dec?;
        open.push(w, c);
        let (d, w, c) = timed(|| dec.decode_coefficients(Budget::All));
        let d = d?;
        coder.push(w, c);
        used = dec.payload_offset() + d.bytes_used;
        // The inverse with the decoder's estimate of what the prefix leaves unknown.
        let bound = dec.estimate_bounds(&d, Reconstruction::Estimated);
        let ((q, e), w, c) =
            timed(|| lifting::inverse_into_estimated(d.coeffs, dec.layout(), 0, &bound));
        inverse.push(w, c);
        let (data, w, c) = timed(|| quantize::dequantize(&q, dec.header().quant_step));
        deq.push(w, c);
        dims = e;
        let grid = Grid {
            dims: e,
            ..dec.grid()
        };
        let vol = Volume { grid, data };
        let (m, w, c) = timed(|| try_extract_mesh_placed(&vol, 0.0, Placement::Cubic));
        let mut m = m?;
        mc.push(w, c);
        let ((), w, c) = timed(|| compensate(&mut m, &vol, 0.0));
        comp.push(w, c);
        total.push(t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
        triangles = m.triangles.len();
    }
    Ok(serde_json::json!({
        "file": path,
        "prefix_bytes": bytes.len(),
        "bytes_used": used,
        "dims": dims,
        "triangles": triangles,
        "open": open.json(),
        "coefficients": coder.json(),
        "inverse_lifting": inverse.json(),
        "dequantize": deq.json(),
        "marching_cubes": mc.json(),
        "compensation": comp.json(),
        "total": total.json(),
    }))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut n = 512usize;
    let mut runs = 5usize;
    let mut raw: Option<String> = None;
    let mut sdv: Option<String> = None;
    let mut prefix = 30_000usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--n" => n = value()?.parse()?,
            "--runs" => runs = value()?.parse()?,
            "--raw" => raw = Some(value()?),
            "--sdv" => sdv = Some(value()?),
            "--bytes" => prefix = value()?.parse()?,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    if (n != 0 && n < 8) || runs == 0 {
        return Err("--n must be 0 or at least 8, and --runs at least 1".into());
    }
    let mut out = serde_json::json!({
        "runs": runs,
        "threads": rayon::current_num_threads(),
    });
    if n > 0 {
        out["volume"] = volume_stages(n, runs, raw.as_deref())?;
    }
    if let Some(path) = &sdv {
        out["decode"] = decode_stages(path, prefix, runs)?;
    }
    println!("{out}");
    Ok(())
}
