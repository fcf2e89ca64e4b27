//! Where the time of issue 23's streaming measurement goes, stage by stage, in Rust over
//! [`StreamDecoder`]: the file pushed in pieces, a full decode to a mesh at every tenth (as
//! `bench/stream.c` does through the C library), each decode split into the resumed coder
//! (`advance` with the coefficients), the reconstruction (estimate and inverse lifting,
//! dequantisation) and the surface (marching cubes, chord compensation); then one decode of
//! the whole file, split the same way. The last streamed mesh must equal the one-shot mesh.
//!
//! `cargo run --release --example stream_probe -- FILE.sdv [PIECE_BYTES] [THREADS]`
//! (defaults 1024 and 1, the C library's default).

use libsdv::internals::wavelet::{lifting, quantize};
use libsdv::surface::{compensate::compensate, try_extract_mesh_placed, Placement};
use libsdv::{Budget, Decoder, Grid, Mesh, Reconstruction, Status, StreamDecoder, Volume};
use std::time::Instant;

/// Seconds of each stage of one decode.
#[derive(Clone, Copy, Default)]
struct Stages {
    coder: f64,
    inverse: f64,
    dequantize: f64,
    cubes: f64,
    compensate: f64,
}

impl Stages {
    fn total(&self) -> f64 {
        self.coder + self.inverse + self.dequantize + self.cubes + self.compensate
    }
    fn add(&mut self, o: &Stages) {
        self.coder += o.coder;
        self.inverse += o.inverse;
        self.dequantize += o.dequantize;
        self.cubes += o.cubes;
        self.compensate += o.compensate;
    }
    fn row(&self, what: &str) {
        println!(
            "{what:>10} {:8.3} {:8.3} {:8.3} {:8.3} {:8.3} {:8.3}",
            self.coder,
            self.inverse,
            self.dequantize,
            self.cubes,
            self.compensate,
            self.total()
        );
    }
}

/// CPU seconds of all this process's threads so far (Linux `/proc/self/task/*/schedstat`,
/// nanoseconds), NaN where that is not available: unlike wall time, it leaves out the time
/// other processes on a shared machine take.
fn cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    let mut ns = 0u64;
    for t in tasks.flatten() {
        let stat = std::fs::read_to_string(t.path().join("schedstat")).unwrap_or_default();
        ns += stat
            .split_whitespace()
            .next()
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0);
    }
    ns as f64 * 1e-9
}

fn secs<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

/// The rest of a decode once the coefficients are in, timed: as the library's reconstruction
/// (the decoder's estimate of what the prefix leaves unknown, the inverse to level 0, the
/// dequantisation), then the surface at the file's iso value.
fn rest(
    head: &Decoder,
    d: libsdv::internals::coder::Decoded,
    iso_of: impl Fn(f64) -> f32,
    st: &mut Stages,
) -> Result<(Mesh, Volume<f32>), Box<dyn std::error::Error>> {
    let bound = head.estimate_bounds(&d, Reconstruction::Estimated);
    let ((q, dims), t) =
        secs(|| lifting::inverse_into_estimated(d.coeffs, head.layout(), 0, &bound));
    st.inverse = t;
    let (data, t) = secs(|| quantize::dequantize_into(q, head.header().quant_step));
    st.dequantize = t;
    let vol = Volume {
        grid: Grid {
            dims,
            ..head.grid()
        },
        data,
    };
    let iso = iso_of(vol.grid.h);
    let (m, t) = secs(|| try_extract_mesh_placed(&vol, iso, Placement::Cubic));
    st.cubes = t;
    let mut m = m?;
    let ((), t) = secs(|| compensate(&mut m, &vol, iso));
    st.compensate = t;
    Ok((m, vol))
}

/// The share of samples of `b` that differ from `a` (bit for bit), and of those next to a
/// sign change of `b` (a face neighbour on the other side of 0).
fn changes(a: &Volume<f32>, b: &Volume<f32>) -> (f64, f64) {
    if a.grid.dims != b.grid.dims {
        return (1.0, 1.0);
    }
    let [nx, ny, nz] = b.grid.dims;
    let (mut diff, mut near, mut near_diff) = (0usize, 0usize, 0usize);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let at = i + nx * (j + ny * k);
                let d = a.data[at].to_bits() != b.data[at].to_bits();
                diff += d as usize;
                let inside = b.data[at] < 0.0;
                let mut edge = false;
                for (o, ok) in [(1, i + 1 < nx), (nx, j + 1 < ny), (nx * ny, k + 1 < nz)] {
                    edge |= ok && (b.data[at + o] < 0.0) != inside;
                }
                if edge {
                    near += 1;
                    near_diff += d as usize;
                }
            }
        }
    }
    (
        diff as f64 / b.data.len() as f64,
        near_diff as f64 / near.max(1) as f64,
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        return Err("usage: stream_probe FILE.sdv [PIECE_BYTES] [THREADS]".into());
    };
    let piece: usize = args.get(1).map_or(Ok(1024), |s| s.parse())?.max(1);
    let threads: usize = args.get(2).map_or(Ok(1), |s| s.parse())?.max(1);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()?;
    let file = std::fs::read(path)?;

    println!(
        "{path}: {} bytes in {piece}-byte pieces, {threads} thread(s); seconds",
        file.len()
    );
    println!(
        "{:>10} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "decode", "coder", "inverse", "dequant", "cubes", "compens", "total"
    );
    let (t0, c0) = (Instant::now(), cpu_seconds());
    let mut diagnostics = 0.0;
    let mut s = StreamDecoder::new();
    let (mut push, mut sum) = (0.0, Stages::default());
    let (mut next, mut at) = (1usize, 0usize);
    let mut last = Mesh::default();
    let mut held = 0;
    let mut prev: Option<Volume<f32>> = None;
    while at < file.len() {
        let n = piece.min(file.len() - at);
        let (status, t) = secs(|| s.push(&file[at..at + n]));
        push += t;
        at += n;
        let ready = status? == Status::Ready;
        while next <= 10 && at >= file.len() * next / 10 {
            if ready {
                let mut st = Stages::default();
                let (d, t) = secs(|| s.decode_coefficients(Budget::All));
                st.coder = t;
                // The header alone, for the reconstruction's parameters (not timed).
                let (head, t) = secs(|| Decoder::open(&file[..s.header_bound()]));
                let head = head?;
                diagnostics += t;
                let info = s.info().ok_or("ready, so the header is in")?;
                let (m, vol) = rest(&head, d?, |h| info.surface_iso(h), &mut st)?;
                // What changed since the last decode: samples (bit for bit), and the samples
                // within a cell of the surface (a sign change to a face neighbour).
                let ((changed, near), t) = secs(|| match &prev {
                    Some(p) => changes(p, &vol),
                    None => (1.0, 1.0),
                });
                diagnostics += t;
                last = m;
                // The volume of the decode before goes back to the stream, as a viewer's
                // (and the C library's) would once its surface is out.
                if let Some(p) = prev.replace(vol) {
                    s.recycle(p);
                }
                st.row(&format!("{}%", 10 * next));
                println!(
                    "{:>10} changed since the decode before: {:.1} % of the samples, {:.1} % \
                     of those next to a sign change",
                    "",
                    100.0 * changed,
                    100.0 * near
                );
                sum.add(&st);
                held = held.max(s.memory());
            }
            next += 1;
        }
    }
    // Without the probe's own diagnostics (the header opened again, the changes counted).
    let streamed = t0.elapsed().as_secs_f64() - diagnostics;
    let streamed_cpu = cpu_seconds() - c0 - diagnostics;
    sum.row("10 decodes");
    println!("{:>10} {push:8.3}", "pushes");

    let (t1, c1) = (Instant::now(), cpu_seconds());
    let mut once = Stages::default();
    let dec = Decoder::open(&file)?;
    let (d, t) = secs(|| dec.decode_coefficients(Budget::All));
    once.coder = t;
    let (whole, _) = rest(&dec, d?, |h| dec.surface_iso(h), &mut once)?;
    let one = t1.elapsed().as_secs_f64();
    let one_cpu = cpu_seconds() - c1;
    once.row("one-shot");
    if whole != last {
        return Err("the last streamed mesh differs from the one-shot mesh".into());
    }
    println!(
        "streamed {streamed:.3} s, one decode {one:.3} s: {:.2}x; CPU {streamed_cpu:.3} s and \
         {one_cpu:.3} s: {:.2}x; {} triangles (the same); the stream holds {:.1} MB",
        streamed / one,
        streamed_cpu / one_cpu,
        whole.triangles.len(),
        held as f64 / 1e6
    );
    Ok(())
}
