//! The cost of bricking (issue 24's design measurement): one distance volume coded unbricked,
//! as independent tiles, and as code-blocks under a shared coarse transform, each decoded at
//! the same byte budgets and measured with the library's metric (as `sdv compare` does)
//! against the input mesh, or for a field (a file or `procedural:mixing:...`, with `--iso`)
//! against the field's own isosurface (as `sdv isosurface` makes it). An experiment, not the format: the bricked streams are the existing
//! coder's, and the container around them (directory, layer headers, integrity words) is
//! counted by the byte model printed with the results (DESIGN.md, "Bricks (issue 24)").
//!
//! `cargo run --release --example brick_cost -- MESH|FIELD [--iso V] [--resolution 256]
//! [--bricks 32,64,128] [--halo 0,4,0:1] [--budgets 8000,12000,20000,32000,50000]
//! [--samples 500000] [--no-blocks] [--fine 3,4,5] [--tile-levels N]`
//!
//! - **unbricked**: `encode_volume`'s file, decoded by `Decoder` at `Budget::Bytes`.
//! - **tiles** (brick `b`, halo `h`, or `a:c` for `a` below and `c` above: `0:1` makes every
//!   window `b + 1` samples, odd at every level, so that the 5/3 lifting's symmetric extension
//!   leaves a linear ramp without details at the tile's faces): each brick's samples plus `h`
//!   on every side (clamped to
//!   the grid) are quantised, lifted (the most levels the window allows), thresholded and
//!   coded alone; a brick whose window (at least one sample beyond the brick) has one sign and
//!   no distance under one cell is empty: no payload, its samples filled with that sign and
//!   its smallest distance. Decoded bricks keep their own samples only and are stitched into
//!   one grid before marching cubes.
//! - **blocks** (brick `b`): the whole grid transformed as unbricked, thresholded as
//!   unbricked; the levels finer than `log2(b) - 1` grouped by brick (each brick's part of
//!   every fine subband, the zerotrees under it, packed into a brick-sized layout whose
//!   low-pass block is zero) and coded per brick; the coarse low-pass block with the coarser
//!   levels coded as one stream. The distance prediction of §13.6a needs the coarse
//!   reconstruction, which a brick's own layout does not have, so it is off in the bricks
//!   (`scale` 0); `unbricked-nopred` measures what that alone costs.
//!
//! In both bricked forms the streams' passes are interleaved into layers aligned by bit plane
//! (a stream whose top plane is `t` starts in layer `2 (T - t)`, `T` the highest), so any
//! prefix gives every stream a prefix of its own.

use libsdv::internals::codec::transform;
use libsdv::internals::coder::{self, CoderOptions};
use libsdv::internals::format::{self, SdvFile};
use libsdv::internals::wavelet::{estimate, lifting, quantize, Layout};
use libsdv::metric::{compare, CompareOptions};
use libsdv::{surface, Budget, Decoder, EncodeOptions, Grid, Mesh, Sizing, Volume};
use std::alloc::{GlobalAlloc, Layout as AllocLayout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::time::Instant;

/// The system allocator, counting the bytes live and their peak (per-brick memory).
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded to `System` unchanged; the counters only observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: AllocLayout) -> *mut u8 {
        let p = System.alloc(l);
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Relaxed) + l.size();
            PEAK.fetch_max(now, Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: AllocLayout) {
        System.dealloc(p, l);
        LIVE.fetch_sub(l.size(), Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: AllocLayout, new: usize) -> *mut u8 {
        let q = System.realloc(p, l, new);
        if !q.is_null() {
            if new >= l.size() {
                let now = LIVE.fetch_add(new - l.size(), Relaxed) + new - l.size();
                PEAK.fetch_max(now, Relaxed);
            } else {
                LIVE.fetch_sub(l.size() - new, Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Starts a peak measurement: the bytes live now.
fn peak_start() -> usize {
    let now = LIVE.load(Relaxed);
    PEAK.store(now, Relaxed);
    now
}

/// Bytes above `base` at the peak since [`peak_start`].
fn peak_since(base: usize) -> usize {
    PEAK.load(Relaxed).saturating_sub(base)
}

type Res<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// Bytes of `v` as an unsigned LEB128 varint.
fn varint_len(mut v: usize) -> usize {
    let mut n = 1;
    while v >= 128 {
        v >>= 7;
        n += 1;
    }
    n
}

/// One coded stream of a bricked file: a brick's (or the coarse block's) coder output and
/// what decoding it needs.
struct Stream {
    layout: Layout,
    weights: Vec<u8>,
    scale: u32,
    enc: coder::Encoded,
}

impl Stream {
    fn ends(&self) -> Vec<usize> {
        self.enc.ends()
    }
    /// The stream's pass `k` as a byte range of its payload.
    fn segment(&self, k: usize) -> (usize, usize) {
        let lo = if k == 0 {
            0
        } else {
            self.enc.passes[k - 1].end
        };
        // The last pass also carries the coder's final flush bytes (spec §7).
        if k + 1 == self.enc.passes.len() {
            return (lo, self.enc.payload.len());
        }
        (lo, self.enc.passes[k].end)
    }
    /// Decodes the first `n` payload bytes to coefficients, and the §13.8a bounds.
    fn decode(&self, n: usize) -> Res<(Vec<i32>, Vec<i32>, usize)> {
        let d = coder::decode(
            &self.enc.payload[..n],
            &self.ends(),
            &self.layout,
            self.enc.top_plane,
            &self.weights,
            self.scale,
            libsdv::Entropy::Arithmetic,
            None,
        )?;
        let bound = if d.complete {
            vec![0; self.layout.len() + 1]
        } else {
            estimate::bounds(self.enc.top_plane, d.passes_complete, &self.weights)
        };
        Ok((d.coeffs, bound, d.passes_complete))
    }
}

/// The interleaving of streams into layers aligned by bit plane, and its byte model.
struct Layers {
    /// Number of layers.
    count: usize,
    /// Per layer: (stream, pass) in stream order.
    members: Vec<Vec<(usize, usize)>>,
}

impl Layers {
    fn new(streams: &[Option<Stream>]) -> Layers {
        let top = streams
            .iter()
            .flatten()
            .map(|s| s.enc.top_plane)
            .max()
            .unwrap_or(0);
        let count = coder::pass_count(top);
        let mut members = vec![Vec::new(); count];
        for (i, s) in streams.iter().enumerate() {
            let Some(s) = s else { continue };
            let first = 2 * (top - s.enc.top_plane) as usize;
            for k in 0..s.enc.passes.len() {
                members[first + k].push((i, k));
            }
        }
        Layers { count, members }
    }
    /// A layer's header: one varint length per stream it holds, and a CRC-32.
    fn header_bytes(&self, streams: &[Option<Stream>], l: usize) -> usize {
        4 + self.members[l]
            .iter()
            .map(|&(i, k)| {
                let (a, b) = streams[i].as_ref().unwrap().segment(k);
                varint_len(b - a)
            })
            .sum::<usize>()
    }
    /// A layer's length: its header and its segments.
    fn layer_bytes(&self, streams: &[Option<Stream>], l: usize) -> usize {
        self.header_bytes(streams, l)
            + self.members[l]
                .iter()
                .map(|&(i, k)| {
                    let (a, b) = streams[i].as_ref().unwrap().segment(k);
                    b - a
                })
                .sum::<usize>()
    }
    /// The layer table at the front: one varint length per layer (to hop to any layer's
    /// header without reading the layers before it).
    fn table_bytes(&self, streams: &[Option<Stream>]) -> usize {
        (0..self.count)
            .map(|l| varint_len(self.layer_bytes(streams, l)))
            .sum()
    }
    /// Payload bytes each stream gets from `avail` bytes of layers, and the layer headers
    /// those bytes hold; `free`: as if the headers took no bytes (to separate their cost).
    fn split(
        &self,
        streams: &[Option<Stream>],
        mut avail: usize,
        free: bool,
    ) -> (Vec<usize>, usize) {
        let mut got = vec![0; streams.len()];
        let mut headers = 0;
        'layers: for l in 0..self.count {
            let h = if free {
                0
            } else {
                self.header_bytes(streams, l)
            };
            if avail < h {
                break;
            }
            avail -= h;
            headers += h;
            for &(i, k) in &self.members[l] {
                let (a, b) = streams[i].as_ref().unwrap().segment(k);
                let take = (b - a).min(avail);
                got[i] += take;
                avail -= take;
                if avail == 0 {
                    break 'layers;
                }
            }
        }
        (got, headers)
    }
    fn total(&self, streams: &[Option<Stream>]) -> usize {
        (0..self.count).map(|l| self.layer_bytes(streams, l)).sum()
    }
}

/// What a bricked coding measured.
struct Bricked {
    name: String,
    /// Bytes before the layers: the file's headers without a PASS index, the brick
    /// directory, the layer table.
    front: usize,
    directory: usize,
    table: usize,
    /// Bytes of all layer headers (lengths and CRCs) in the complete file.
    layer_headers: usize,
    total: usize,
    bricks: usize,
    empty: usize,
    /// Samples coded (halos counted) over samples of the grid.
    coded_ratio: f64,
    /// Per brick: encode seconds and peak bytes (coded bricks only).
    enc_time: Vec<f64>,
    enc_peak: Vec<usize>,
    /// Per budget: PSNR, topology, decode seconds per brick (max), peak bytes per brick
    /// decode (max), bricks with no payload byte, overhead bytes within the budget.
    points: Vec<Point>,
}

struct Point {
    budget: usize,
    psnr: f64,
    /// PSNR had the directory and layer headers cost nothing.
    psnr_free: f64,
    /// Bytes of the shared coarse stream within the budget (blocks; 0 for tiles).
    coarse: usize,
    components: usize,
    genus: Option<i64>,
    boundary: usize,
    starved: usize,
    overhead: usize,
    dec_time_max: f64,
    dec_peak_max: usize,
}

struct Args {
    path: String,
    /// Grid resolution (a mesh: default 256; a field: its own samples unless given).
    resolution: Option<usize>,
    /// Iso value of a field input.
    iso: Option<f64>,
    bricks: Vec<usize>,
    halos: Vec<[usize; 2]>,
    budgets: Vec<usize>,
    samples: usize,
    blocks: bool,
    /// Fine levels grouped by brick in `blocks` (empty: the most a brick allows).
    fine: Vec<usize>,
    /// Most levels of a tile's transform (default: the unbricked file's).
    tile_levels: Option<usize>,
}

fn parse_list(s: &str) -> Res<Vec<usize>> {
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<usize>()
                .map_err(|e| format!("{x}: {e}").into())
        })
        .collect()
}

/// `h` (both sides) or `a:c` (below, above), comma-separated.
fn parse_halos(s: &str) -> Res<Vec<[usize; 2]>> {
    s.split(',')
        .map(|x| -> Res<[usize; 2]> {
            Ok(match x.split_once(':') {
                Some((a, c)) => [a.trim().parse()?, c.trim().parse()?],
                None => {
                    let h = x.trim().parse()?;
                    [h, h]
                }
            })
        })
        .collect()
}

fn parse_args() -> Res<Args> {
    let mut it = std::env::args().skip(1);
    let mut a = Args {
        path: String::new(),
        resolution: None,
        iso: None,
        bricks: vec![32, 64, 128],
        halos: vec![[0, 0], [4, 4]],
        budgets: vec![8000, 12000, 20000, 32000, 50000],
        samples: libsdv::metric::DEFAULT_SAMPLES,
        blocks: true,
        fine: Vec::new(),
        tile_levels: None,
    };
    while let Some(x) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{x} needs a value"));
        match x.as_str() {
            "--resolution" => a.resolution = Some(val()?.parse()?),
            "--iso" => a.iso = Some(val()?.parse()?),
            "--bricks" => a.bricks = parse_list(&val()?)?,
            "--halo" => a.halos = parse_halos(&val()?)?,
            "--budgets" => a.budgets = parse_list(&val()?)?,
            "--samples" => a.samples = val()?.parse()?,
            "--no-blocks" => a.blocks = false,
            "--fine" => a.fine = parse_list(&val()?)?,
            "--tile-levels" => a.tile_levels = Some(val()?.parse()?),
            s if s.starts_with("--") => return Err(format!("unknown option {s}").into()),
            s => a.path = s.to_string(),
        }
    }
    if a.path.is_empty() {
        return Err("usage: brick_cost MESH|FIELD [--iso V] [--resolution N] [--bricks 32,64,128] [--halo 0,4,0:1] \
                    [--budgets 8000,...] [--samples N] [--no-blocks] [--fine 3,4,5] [--tile-levels N]"
            .into());
    }
    if a.bricks.iter().any(|&b| b < 4) {
        return Err("--bricks: every brick size must be at least 4".into());
    }
    Ok(a)
}

/// PSNR and topology of `vol`'s surface against `reference`.
fn measure(
    reference: &Mesh,
    vol: &Volume<f32>,
    samples: usize,
) -> Res<(f64, usize, Option<i64>, usize)> {
    let m = surface::extract_mesh(vol);
    if m.triangles.is_empty() {
        return Ok((f64::NEG_INFINITY, 0, None, 0));
    }
    let c = compare(
        reference,
        &m,
        &CompareOptions {
            samples,
            ..CompareOptions::default()
        },
    )?;
    let mut w = m.clone();
    w.merge_coincident();
    let t = surface::topology(&w);
    Ok((c.psnr, t.components, t.genus, t.boundary_edges))
}

/// Copies the box `[lo, lo + size)` of `src` (dims `sd`) out, x fastest.
fn crop<T: Copy>(src: &[T], sd: [usize; 3], lo: [usize; 3], size: [usize; 3]) -> Vec<T> {
    let mut out = Vec::with_capacity(size[0] * size[1] * size[2]);
    for k in 0..size[2] {
        for j in 0..size[1] {
            let row = lo[0] + sd[0] * (lo[1] + j + sd[1] * (lo[2] + k));
            out.extend_from_slice(&src[row..row + size[0]]);
        }
    }
    out
}

/// Writes `src` (dims `size`) into the box at `lo` of `dst` (dims `dd`).
fn paste<T: Copy>(dst: &mut [T], dd: [usize; 3], lo: [usize; 3], size: [usize; 3], src: &[T]) {
    for k in 0..size[2] {
        for j in 0..size[1] {
            let row = lo[0] + dd[0] * (lo[1] + j + dd[1] * (lo[2] + k));
            let s = size[0] * (j + size[1] * k);
            dst[row..row + size[0]].copy_from_slice(&src[s..s + size[0]]);
        }
    }
}

/// The bricks of a grid: origin and size of each, x fastest.
fn bricks_of(dims: [usize; 3], b: usize) -> Vec<([usize; 3], [usize; 3])> {
    let n = dims.map(|d| d.div_ceil(b));
    let mut out = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let o = [i * b, j * b, k * b];
                let s = [0, 1, 2].map(|a| b.min(dims[a] - o[a]));
                out.push((o, s));
            }
        }
    }
    out
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut w = v.to_vec();
    w.sort_by(|a, b| a.total_cmp(b));
    w[w.len() / 2]
}

/// The file's headers without a pass index (what a bricked file keeps of the unbricked
/// one's: signature, HEAD, BAND, meta, DATA framing and CRC).
fn base_header(unbricked: &[u8]) -> Res<usize> {
    let r = format::read(unbricked)?;
    Ok(format::write(&SdvFile {
        passes: Vec::new(),
        payload: Vec::new(),
        ..r.file
    })
    .len())
}

/// Independent tiles of size `b` with halo `halo`, of at most `max_levels` levels.
#[allow(clippy::too_many_arguments)]
fn tiles(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    reference: &Mesh,
    args: &Args,
    base: usize,
    b: usize,
    halo: [usize; 2],
    max_levels: usize,
) -> Res<Bricked> {
    let g = vol.grid;
    let dims = g.dims;
    let q = opts.quant * g.h;
    let list = bricks_of(dims, b);
    let mut streams: Vec<Option<Stream>> = Vec::new();
    // Per brick: the window's origin and size, and the fill of an empty brick.
    let mut windows = Vec::new();
    let mut fills: Vec<Option<f32>> = Vec::new();
    let (mut enc_time, mut enc_peak) = (Vec::new(), Vec::new());
    let mut coded = 0usize;
    for &(o, s) in &list {
        let reach = halo[0].max(halo[1]).max(1);
        let lo = [0, 1, 2].map(|a| o[a].saturating_sub(reach));
        let hi = [0, 1, 2].map(|a| (o[a] + s[a] + reach).min(dims[a]));
        let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let near = crop(&vol.data, dims, lo, size);
        let pos = near.iter().all(|&d| d > 0.0);
        let neg = near.iter().all(|&d| d < 0.0);
        let far = near.iter().all(|&d| d.abs() as f64 >= g.h);
        if (pos || neg) && far {
            let core = crop(&vol.data, dims, o, s);
            let m = core.iter().fold(f32::INFINITY, |m, &d| m.min(d.abs()));
            // Stored as whole cells in the directory's byte.
            let cells = (m as f64 / g.h).floor().clamp(1.0, 127.0);
            fills.push(Some(((if pos { 1.0 } else { -1.0 }) * cells * g.h) as f32));
            streams.push(None);
            windows.push((lo, size));
            continue;
        }
        let lo = [0, 1, 2].map(|a| o[a].saturating_sub(halo[0]));
        let hi = [0, 1, 2].map(|a| (o[a] + s[a] + halo[1]).min(dims[a]));
        let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
        coded += size[0] * size[1] * size[2];
        let t = Instant::now();
        let base_mem = peak_start();
        let wvol = Volume {
            grid: Grid {
                origin: g.position(lo[0], lo[1], lo[2]),
                h: g.h,
                dims: size,
            },
            data: crop(&vol.data, dims, lo, size),
        };
        // At most the unbricked file's levels (unless --tile-levels says otherwise), so that
        // the weighting's shifts, one per level, are the same as unbricked.
        let steps = Layout::default_steps(size, 2, args.tile_levels.unwrap_or(max_levels));
        let layout = Layout::new(size, steps)?;
        let (coeffs, _) = transform(&wvol, &layout, q, opts.threshold);
        let weights = opts.weighting.shifts(&layout);
        let scale = coder::scale(g.h, q);
        let enc = coder::encode(
            &coeffs,
            &layout,
            &CoderOptions {
                entropy: opts.entropy,
                weights: weights.clone(),
                max_bytes: None,
                scale,
            },
        )?;
        drop((coeffs, wvol));
        enc_peak.push(peak_since(base_mem));
        enc_time.push(t.elapsed().as_secs_f64());
        streams.push(Some(Stream {
            layout,
            weights,
            scale,
            enc,
        }));
        fills.push(None);
        windows.push((lo, size));
    }
    let layers = Layers::new(&streams);
    // Directory: per brick one byte (empty: sign and fill cells; coded: a kind byte) and a
    // top-plane byte for a coded brick.
    let directory = list.len() + streams.iter().flatten().count();
    let table = layers.table_bytes(&streams);
    // The layer table goes at the end of the file (a random-access reader reads it first; a
    // prefix does not need it).
    let front = base + directory;
    let layer_headers: usize = (0..layers.count)
        .map(|l| layers.header_bytes(&streams, l))
        .sum();
    let total = front + layers.total(&streams) + table;
    let rebuild = |got: &[usize]| -> Res<(Volume<f32>, usize, f64, usize)> {
        let mut grid = vec![0f32; g.len()];
        let (mut dec_time_max, mut dec_peak_max, mut starved) = (0f64, 0usize, 0usize);
        for (i, &(o, s)) in list.iter().enumerate() {
            let (lo, size) = windows[i];
            match (&streams[i], fills[i]) {
                (None, Some(f)) => paste(&mut grid, dims, o, s, &vec![f; s[0] * s[1] * s[2]]),
                (Some(st), _) => {
                    if got[i] == 0 {
                        starved += 1;
                    }
                    let t = Instant::now();
                    let base_mem = peak_start();
                    let (c, bound, _) = st.decode(got[i])?;
                    let (v, _) = lifting::inverse_into_estimated(c, &st.layout, 0, &bound);
                    let d = quantize::dequantize_into(v, q);
                    let off = [0, 1, 2].map(|a| o[a] - lo[a]);
                    let core = crop(&d, size, off, s);
                    paste(&mut grid, dims, o, s, &core);
                    dec_peak_max = dec_peak_max.max(peak_since(base_mem));
                    dec_time_max = dec_time_max.max(t.elapsed().as_secs_f64());
                }
                _ => unreachable!("a brick is coded or empty"),
            }
        }
        let v = Volume {
            grid: g,
            data: grid,
        };
        Ok((v, starved, dec_time_max, dec_peak_max))
    };
    let mut points = Vec::new();
    for &budget in &args.budgets {
        let budget_used = budget.min(total);
        let (got, headers) = layers.split(&streams, budget_used.saturating_sub(front), false);
        let (v, starved, dec_time_max, dec_peak_max) = rebuild(&got)?;
        let (psnr, components, genus, boundary) = measure(reference, &v, args.samples)?;
        let (free, _) = layers.split(&streams, budget_used.saturating_sub(base), true);
        let psnr_free = measure(reference, &rebuild(&free)?.0, args.samples)?.0;
        points.push(Point {
            psnr_free,
            coarse: 0,
            budget: budget_used,
            psnr,
            components,
            genus,
            boundary,
            starved,
            overhead: directory + headers,
            dec_time_max,
            dec_peak_max,
        });
    }
    Ok(Bricked {
        name: if halo[0] == halo[1] {
            format!("tiles {b} halo {}", halo[0])
        } else {
            format!("tiles {b} halo {}:{}", halo[0], halo[1])
        },
        front,
        directory,
        table,
        layer_headers,
        total,
        bricks: list.len(),
        empty: streams.iter().filter(|s| s.is_none()).count(),
        coded_ratio: coded as f64 / g.len() as f64,
        enc_time,
        enc_peak,
        points,
    })
}

/// Code-blocks of size `b` under the whole grid's transform (`layout`, `coeffs` as the
/// unbricked encoder makes them).
#[allow(clippy::too_many_arguments)]
fn blocks(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    reference: &Mesh,
    args: &Args,
    base: usize,
    b: usize,
    fine_levels: Option<usize>,
    layout: &Layout,
    coeffs: &[i32],
) -> Res<Bricked> {
    let g = vol.grid;
    let dims = g.dims;
    let q = opts.quant * g.h;
    let weights = opts.weighting.shifts(layout);
    let nb = layout.len();
    // Fine levels: a brick of b samples holds b / 2^lf ≥ 2 low-pass samples per axis.
    let most = ((b.trailing_zeros() as usize).saturating_sub(1)).min(nb / 3);
    let lf = fine_levels.map_or(most, |f| f.min(most));
    let fine = 3 * lf;
    let list = bricks_of(dims, b);
    let mut streams: Vec<Option<Stream>> = Vec::new();
    let (mut enc_time, mut enc_peak) = (Vec::new(), Vec::new());
    // Stream 0: the coarse block (the low-pass after `fine` steps, transformed further).
    let ce = layout.extent_after(fine);
    let coarse_layout = Layout::new(ce, nb - fine)?;
    let coarse_w = weights[fine..].to_vec();
    let coarse = crop(coeffs, dims, [0; 3], ce);
    // The coarse block's cell is 2^lf cells: its prediction's scale is steps per that cell.
    let scale = coder::scale(g.h * (1u64 << lf) as f64, q);
    let enc = coder::encode(
        &coarse,
        &coarse_layout,
        &CoderOptions {
            entropy: opts.entropy,
            weights: coarse_w.clone(),
            max_bytes: None,
            scale,
        },
    )?;
    streams.push(Some(Stream {
        layout: coarse_layout,
        weights: coarse_w,
        scale,
        enc,
    }));
    // Where brick-local subband j sits in the global one: the brick origin on that subband's
    // grid.
    let place = |j: usize, o: [usize; 3]| -> [usize; 3] {
        let before = layout.steps_before(j);
        let ax = layout.steps[j].axis;
        [0, 1, 2].map(|a| o[a] >> (before[a] + (a == ax) as usize))
    };
    let mut bl_layouts = Vec::new();
    for &(o, s) in &list {
        let t = Instant::now();
        let base_mem = peak_start();
        let bl = Layout::new(s, fine).map_err(|e| format!("brick at {o:?} of {s:?}: {e}"))?;
        let mut c = vec![0i32; s[0] * s[1] * s[2]];
        let mut any = false;
        for j in 0..fine {
            let gr = layout.subband(j);
            let lr = bl.subband(j);
            let p = place(j, o);
            let from = [0, 1, 2].map(|a| gr.start[a] + p[a]);
            let part = crop(coeffs, dims, from, lr.size);
            any |= part.iter().any(|&v| v != 0);
            paste(&mut c, s, lr.start, lr.size, &part);
        }
        if !any {
            streams.push(None);
            bl_layouts.push(bl);
            continue;
        }
        let mut w = weights[..fine].to_vec();
        w.push(weights[nb]);
        let enc = coder::encode(
            &c,
            &bl,
            &CoderOptions {
                entropy: opts.entropy,
                weights: w.clone(),
                max_bytes: None,
                scale: 0,
            },
        )?;
        drop(c);
        enc_peak.push(peak_since(base_mem));
        enc_time.push(t.elapsed().as_secs_f64());
        streams.push(Some(Stream {
            layout: bl.clone(),
            weights: w,
            scale: 0,
            enc,
        }));
        bl_layouts.push(bl);
    }
    let layers = Layers::new(&streams);
    let directory = list.len() + streams.iter().flatten().count();
    let table = layers.table_bytes(&streams);
    let front = base + directory;
    let layer_headers: usize = (0..layers.count)
        .map(|l| layers.header_bytes(&streams, l))
        .sum();
    let total = front + layers.total(&streams) + table;
    let rebuild = |got: &[usize]| -> Res<(Volume<f32>, usize, f64, usize)> {
        let mut all = vec![0i32; g.len()];
        let mut bound = vec![0i32; nb + 1];
        let (mut dec_time_max, mut dec_peak_max, mut starved) = (0f64, 0usize, 0usize);
        let cs = streams[0].as_ref().unwrap();
        let (cc, cb, _) = cs.decode(got[0])?;
        paste(&mut all, dims, [0; 3], ce, &cc);
        bound[fine..nb].copy_from_slice(&cb[..nb - fine]);
        for (i, &(o, s)) in list.iter().enumerate() {
            let Some(st) = &streams[i + 1] else { continue };
            if got[i + 1] == 0 {
                starved += 1;
            }
            let t = Instant::now();
            let base_mem = peak_start();
            let (c, bb, _) = st.decode(got[i + 1])?;
            let bl = &bl_layouts[i];
            for j in 0..fine {
                let gr = layout.subband(j);
                let lr = bl.subband(j);
                let p = place(j, o);
                let from = [0, 1, 2].map(|a| gr.start[a] + p[a]);
                let part = crop(&c, s, lr.start, lr.size);
                paste(&mut all, dims, from, lr.size, &part);
                // The widest bound of any brick (bricks differ by at most a pass).
                bound[j] = bound[j].max(bb[j]);
            }
            dec_peak_max = dec_peak_max.max(peak_since(base_mem));
            dec_time_max = dec_time_max.max(t.elapsed().as_secs_f64());
        }
        let (v, _) = lifting::inverse_into_estimated(all, layout, 0, &bound);
        let v = Volume {
            grid: g,
            data: quantize::dequantize_into(v, q),
        };
        Ok((v, starved, dec_time_max, dec_peak_max))
    };
    let mut points = Vec::new();
    for &budget in &args.budgets {
        let budget_used = budget.min(total);
        let (got, headers) = layers.split(&streams, budget_used.saturating_sub(front), false);
        let (v, starved, dec_time_max, dec_peak_max) = rebuild(&got)?;
        let (psnr, components, genus, boundary) = measure(reference, &v, args.samples)?;
        let (free, _) = layers.split(&streams, budget_used.saturating_sub(base), true);
        let psnr_free = measure(reference, &rebuild(&free)?.0, args.samples)?.0;
        points.push(Point {
            psnr_free,
            coarse: got[0],
            budget: budget_used,
            psnr,
            components,
            genus,
            boundary,
            starved,
            overhead: directory + headers,
            dec_time_max,
            dec_peak_max,
        });
    }
    Ok(Bricked {
        name: format!("blocks {b} (fine levels {lf})"),
        front,
        directory,
        table,
        layer_headers,
        total,
        bricks: list.len(),
        empty: streams.iter().skip(1).filter(|s| s.is_none()).count(),
        coded_ratio: 1.0,
        enc_time,
        enc_peak,
        points,
    })
}

/// The unbricked file's payload re-coded without the distance prediction (what the blocks'
/// bricks give up), as a bricked layer model of one stream would see it.
fn unbricked_nopred(
    vol: &Volume<f32>,
    opts: &EncodeOptions,
    reference: &Mesh,
    args: &Args,
    base: usize,
    layout: &Layout,
    coeffs: &[i32],
) -> Res<Vec<(usize, f64)>> {
    let q = opts.quant * vol.grid.h;
    let weights = opts.weighting.shifts(layout);
    let enc = coder::encode(
        coeffs,
        layout,
        &CoderOptions {
            entropy: opts.entropy,
            weights: weights.clone(),
            max_bytes: None,
            scale: 0,
        },
    )?;
    // The unbricked file's headers: its base and a PASS index of 4 bytes per pass.
    let front = base + 4 * enc.passes.len();
    let st = Stream {
        layout: layout.clone(),
        weights,
        scale: 0,
        enc,
    };
    let mut out = Vec::new();
    for &budget in &args.budgets {
        let n = budget.saturating_sub(front).min(st.enc.payload.len());
        let (c, bound, _) = st.decode(n)?;
        let (v, _) = lifting::inverse_into_estimated(c, layout, 0, &bound);
        let v = Volume {
            grid: vol.grid,
            data: quantize::dequantize_into(v, q),
        };
        out.push((front + n, measure(reference, &v, args.samples)?.0));
    }
    Ok(out)
}

fn main() -> Res<()> {
    let args = parse_args()?;
    let t_all = Instant::now();
    let path = std::path::Path::new(&args.path);
    let t = Instant::now();
    // A field (a file or `procedural:...`) at --iso, measured against its own isosurface; or
    // a mesh, measured against itself.
    let (mesh, vol, opts) = if libsdv::field::is_volume_path(path) {
        let iso = args.iso.ok_or("a field needs --iso")?;
        let f = libsdv::field::read(path)?;
        let g = f.distance_grid(args.resolution.map(Sizing::Resolution))?;
        let (vol, _) = libsdv::field_distance(&f, &g, &libsdv::IsoOptions::new(iso))?;
        let opts = EncodeOptions {
            sign: libsdv::Signing::Scalar,
            ..EncodeOptions::default()
        };
        (f.isosurface(iso as f32)?, vol, opts)
    } else {
        let mesh = libsdv::mesh::read(path)?;
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(args.resolution.unwrap_or(256)),
            ..EncodeOptions::default()
        };
        let (vol, _, opts) = libsdv::mesh_volume(&mesh, &opts)?;
        (mesh, vol, opts)
    };
    let g = vol.grid;
    println!(
        "# {} at resolution {}: grid {}x{}x{} ({} samples), distance {:.2} s",
        args.path,
        args.resolution.map_or("default".into(), |r| r.to_string()),
        g.dims[0],
        g.dims[1],
        g.dims[2],
        g.len(),
        t.elapsed().as_secs_f64()
    );

    // Unbricked.
    let t = Instant::now();
    let base_mem = peak_start();
    let (file, report) = libsdv::encode_volume(&vol, &opts)?;
    let unb_peak = peak_since(base_mem);
    let unb_time = t.elapsed().as_secs_f64();
    let dec = Decoder::open(&file)?;
    let base = base_header(&file)?;
    println!(
        "unbricked: {} B ({} steps, {} passes, headers {} B of which PASS {} B), encode {:.2} s, \
         peak {:.1} MB",
        file.len(),
        report.steps,
        report.passes,
        dec.payload_offset() + 4,
        dec.payload_offset() + 4 - base,
        unb_time,
        unb_peak as f64 / 1e6
    );
    let mut unb = Vec::new();
    for &budget in &args.budgets {
        let n = budget.min(file.len());
        let d = dec.decode(Budget::Bytes(n), 0)?;
        let (psnr, comp, genus, bnd) = measure(&mesh, &d.volume, args.samples)?;
        println!("  {n:>7} B  {psnr:6.2} dB  components {comp} genus {genus:?} boundary {bnd}");
        unb.push((n, psnr));
    }

    let layout = Layout::new(g.dims, report.steps)?;
    let q = opts.quant * g.h;
    let (coeffs, _) = transform(&vol, &layout, q, opts.threshold);
    let nopred = unbricked_nopred(&vol, &opts, &mesh, &args, base, &layout, &coeffs)?;
    println!(
        "unbricked, no distance prediction: {}",
        nopred
            .iter()
            .map(|(n, p)| format!("{n} B {p:.2} dB"))
            .collect::<Vec<_>>()
            .join(", ")
    );

    let mut runs = Vec::new();
    for &b in &args.bricks {
        for &h in &args.halos {
            runs.push(tiles(
                &vol,
                &opts,
                &mesh,
                &args,
                base,
                b,
                h,
                report.steps / 3,
            )?);
            print_run(runs.last().unwrap(), &unb);
        }
        if args.blocks {
            let fines: Vec<Option<usize>> = if args.fine.is_empty() {
                vec![None]
            } else {
                let most = (b.trailing_zeros() as usize).saturating_sub(1);
                let mut f: Vec<usize> = args.fine.iter().map(|&f| f.min(most)).collect();
                f.dedup();
                f.into_iter().map(Some).collect()
            };
            for f in fines {
                runs.push(blocks(
                    &vol, &opts, &mesh, &args, base, b, f, &layout, &coeffs,
                )?);
                print_run(runs.last().unwrap(), &unb);
            }
        }
    }

    // The summary table (markdown).
    println!("\n| coding | file B | {} |", {
        args.budgets
            .iter()
            .map(|b| format!("{} KB", b / 1000))
            .collect::<Vec<_>>()
            .join(" | ")
    });
    println!("|---|---:|{}", "---:|".repeat(args.budgets.len()));
    println!(
        "| unbricked | {} | {} |",
        file.len(),
        unb.iter()
            .map(|(_, p)| format!("{p:.2}"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!(
        "| unbricked, no prediction | — | {} |",
        nopred
            .iter()
            .zip(&unb)
            .map(|((_, p), (_, u))| format!("{p:.2} ({:+.2})", p - u))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    for r in &runs {
        println!(
            "| {} | {} | {} |",
            r.name,
            r.total,
            r.points
                .iter()
                .zip(&unb)
                .map(|(p, (_, u))| format!("{:.2} ({:+.2})", p.psnr, p.psnr - u))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    println!("\nThe same with the directory and layer headers free (the coding's own cost):\n");
    println!("| coding | {} |", {
        args.budgets
            .iter()
            .map(|b| format!("{} KB", b / 1000))
            .collect::<Vec<_>>()
            .join(" | ")
    });
    println!("|---|{}", "---:|".repeat(args.budgets.len()));
    for r in &runs {
        println!(
            "| {} | {} |",
            r.name,
            r.points
                .iter()
                .zip(&unb)
                .map(|(p, (_, u))| format!("{:.2} ({:+.2})", p.psnr_free, p.psnr_free - u))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    println!(
        "\nThe cost in bytes: the share of each budget that the unbricked file does not need to \
         reach the same PSNR (its curve interpolated linearly in log-bytes between the budgets, \
         extended from the first two below them), and that per brick with surface:\n"
    );
    println!("| coding | bricks with surface | {} |", {
        args.budgets
            .iter()
            .map(|b| format!("{} KB", b / 1000))
            .collect::<Vec<_>>()
            .join(" | ")
    });
    println!("|---|---:|{}", "---:|".repeat(args.budgets.len()));
    for r in &runs {
        let coded = r.bricks - r.empty;
        println!(
            "| {} | {} | {} |",
            r.name,
            coded,
            r.points
                .iter()
                .map(|p| match unbricked_bytes(&unb, p.psnr) {
                    Some(e) if coded > 0 => {
                        let lost = p.budget as f64 - e;
                        format!(
                            "{:.0} % ({:.0} B)",
                            100.0 * lost / p.budget as f64,
                            lost / coded as f64
                        )
                    }
                    _ => "—".into(),
                })
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    println!(
        "\n| coding | bricks | empty | coded samples / grid | directory B | layer table B | \
         layer headers B (all) | overhead at {} KB | encode s per brick (median / max) | \
         encode peak MB per brick (max) | decode s per brick (max) | decode peak MB per brick (max) |",
        args.budgets[0] / 1000
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in &runs {
        let mx = r.enc_time.iter().cloned().fold(0.0, f64::max);
        let pk = r.enc_peak.iter().cloned().max().unwrap_or(0);
        let dt = r.points.iter().map(|p| p.dec_time_max).fold(0.0, f64::max);
        let dp = r.points.iter().map(|p| p.dec_peak_max).max().unwrap_or(0);
        println!(
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {:.3} / {:.3} | {:.1} | {:.3} | {:.1} |",
            r.name,
            r.bricks,
            r.empty,
            r.coded_ratio,
            r.directory,
            r.table,
            r.layer_headers,
            r.points[0].overhead,
            median(&r.enc_time),
            mx,
            pk as f64 / 1e6,
            dt,
            dp as f64 / 1e6
        );
    }
    println!(
        "\nunbricked encode {:.2} s, peak {:.1} MB (whole grid); run {:.0} s",
        unb_time,
        unb_peak as f64 / 1e6,
        t_all.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The bytes at which the unbricked curve `unb` (budget, PSNR) reaches `psnr`: linear in
/// log-bytes between its points, extended from its first two below them; `None` above its
/// last point or where it does not rise.
fn unbricked_bytes(unb: &[(usize, f64)], psnr: f64) -> Option<f64> {
    let seg = unb
        .windows(2)
        .find(|w| w[0].1 <= psnr && psnr <= w[1].1)
        .or_else(|| (unb.len() >= 2 && psnr < unb[0].1).then(|| &unb[..2]))?;
    let ((b0, p0), (b1, p1)) = (seg[0], seg[1]);
    if p1 <= p0 {
        return None;
    }
    let t = (psnr - p0) / (p1 - p0);
    Some(((b0 as f64).ln() + t * ((b1 as f64).ln() - (b0 as f64).ln())).exp())
}

fn print_run(r: &Bricked, unb: &[(usize, f64)]) {
    println!(
        "{}: {} B total (front {} B: directory {} B, layer table {} B; layer headers {} B), \
         {} bricks, {} empty",
        r.name, r.total, r.front, r.directory, r.table, r.layer_headers, r.bricks, r.empty
    );
    for (p, (_, u)) in r.points.iter().zip(unb) {
        println!(
            "  {:>7} B  {:6.2} dB ({:+.2}; index free {:.2}, {:+.2})  components {} genus {:?} \
             boundary {}  starved {}  overhead {} B  coarse stream {} B",
            p.budget,
            p.psnr,
            p.psnr - u,
            p.psnr_free,
            p.psnr_free - u,
            p.components,
            p.genus,
            p.boundary,
            p.starved,
            p.overhead,
            p.coarse
        );
    }
}
