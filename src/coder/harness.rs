//! Analysis harnesses (run with `--ignored --nocapture`).
#![cfg(test)]
use super::contexts::*;
use super::passes::*;
use super::range::{Context, Encoder};
use super::tree::Tree;
use super::PassKind;
use crate::progress::Progress;
use crate::wavelet::Layout;

/// Ideal cost per context on the real fixtures (run with `--ignored --nocapture`).
#[cfg(test)]
mod stats {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(Default)]
    struct Stats {
        by_addr: BTreeMap<usize, (u64, u64, f64)>,
        len: usize,
    }

    impl Sink for &mut Stats {
        fn put(&mut self, bit: bool, ctx: &mut Context) {
            let p0 = ctx.p0() as f64 / 32768.0;
            let cost = -(if bit { 1.0 - p0 } else { p0 }).log2();
            let e = self
                .by_addr
                .entry(ctx as *mut Context as usize)
                .or_default();
            e.0 += 1;
            e.1 += bit as u64;
            e.2 += cost;
            ctx.update(bit);
        }
        fn end_pass(&mut self) {}
        fn written(&self) -> usize {
            self.len
        }
        fn finish(self, _complete: bool) -> Vec<u8> {
            Vec::new()
        }
    }

    #[test]
    #[ignore]
    fn context_costs() {
        for (path, dims, steps) in [
            ("/work/fixtures/horse_208.i32", [100, 208, 175], 18),
            ("/work/fixtures/footbones_128.i32", [128, 47, 53], 15),
        ] {
            let Ok(bytes) = std::fs::read(path) else {
                continue;
            };
            let c: Vec<i32> = bytes
                .chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            let l = Layout::new(dims, steps).unwrap();
            let t = Tree::new(&l).unwrap();
            let w = vec![0u8; l.len() + 1];
            let mut s = Stats::default();
            encode(&t, &c, &w, 0, &mut s, usize::MAX, Progress::NONE).unwrap();
            let base = *s.by_addr.keys().next().unwrap();
            let sz = std::mem::size_of::<Context>();
            let total: f64 = s.by_addr.values().map(|v| v.2).sum();
            let real = encode(&t, &c, &w, 0, Encoder::new(), usize::MAX, Progress::NONE).unwrap();
            println!(
                "{path}: ideal {:.0} bytes, range coder {} bytes",
                total / 8.0,
                real.payload.len()
            );
            // The range coder comes within 0.5 % (plus segment flushes) of the ideal cost.
            let bound = total / 8.0 * 1.005 + 4.0 * real.passes.len() as f64;
            assert!((real.payload.len() as f64) < bound);
            let names = [
                (LIP, "lip"),
                (OFFSPRING, "offspring"),
                (SET_A, "set A"),
                (SET_B, "set B"),
                (SIGN, "sign"),
                (REFINE, "refine"),
                (CONTEXTS, ""),
            ];
            for k in 0..6 {
                let (mut n, mut cost) = (0u64, 0.0);
                for (a, v) in &s.by_addr {
                    let x = (a - base) / sz;
                    if x >= names[k].0 && x < names[k + 1].0 {
                        n += v.0;
                        cost += v.2;
                    }
                }
                println!(
                    "{:10} {n:8} decisions {:8.0} bytes {:.3} bits each",
                    names[k].1,
                    cost / 8.0,
                    cost / n as f64
                );
            }
            for (a, (n, ones, cost)) in &s.by_addr {
                if *n < 5000 {
                    continue;
                }
                println!(
                    "ctx {:3}: {n:8} decisions, {:.3} ones, {:9.0} bytes ({:.3} bits each)",
                    (a - base) / sz,
                    *ones as f64 / *n as f64,
                    cost / 8.0,
                    cost / *n as f64
                );
            }
        }
    }
}

/// Per pass, arithmetic against raw+deflate bytes and where the arithmetic bits go, for the
/// coefficients of real `.sdv` files named in `SDV_FILES` (comma separated), with the files'
/// own weights (run with `--ignored --nocapture`).
#[cfg(test)]
mod report {
    use super::*;

    /// Ideal cost per family and pass.
    struct Fam {
        ctx0: usize,
        cur: [f64; 6],
        per_pass: Vec<[f64; 6]>,
        zero: bool,
        zero_cost: f64,
        count: [u64; 6],
        cost: [f64; 6],
    }

    impl Sink for &mut Fam {
        fn put(&mut self, bit: bool, ctx: &mut Context) {
            let p0 = ctx.p0() as f64 / 32768.0;
            let cost = -(if bit { 1.0 - p0 } else { p0 }).log2();
            let x = (ctx as *mut Context as usize - self.ctx0) / std::mem::size_of::<Context>();
            let f = [OFFSPRING, SET_A, SET_B, SIGN, REFINE, CONTEXTS]
                .iter()
                .position(|&s| x < s)
                .unwrap();
            self.cur[f] += cost;
            self.count[f] += 1;
            self.cost[f] += cost;
            if self.zero {
                self.zero_cost += cost;
            }
            self.zero = false;
            ctx.update(bit);
        }
        fn about(&mut self, zero: bool) {
            self.zero = zero;
        }
        fn end_pass(&mut self) {
            self.per_pass.push(self.cur);
            self.cur = [0.0; 6];
        }
        fn written(&self) -> usize {
            0
        }
        fn finish(self, _complete: bool) -> Vec<u8> {
            Vec::new()
        }
        fn table(&mut self, ctx: &[Context]) {
            self.ctx0 = ctx.as_ptr() as usize;
        }
    }

    /// The coefficients, weights and scale `sdv encode MESH --resolution N` codes.
    fn mesh_coefficients(path: &str, res: usize) -> (Vec<i32>, Layout, Vec<u8>, u32) {
        use crate::codec::{mesh_volume, transform, EncodeOptions, MAX_LEVELS};
        let mesh = crate::mesh::read(std::path::Path::new(path)).unwrap();
        let opts = EncodeOptions {
            sizing: crate::volume::Sizing::Resolution(res),
            ..EncodeOptions::default()
        };
        let (vol, _, o) = mesh_volume(&mesh, &opts).unwrap();
        let dims = vol.grid.dims;
        let l = Layout::new(dims, Layout::default_steps(dims, 2, MAX_LEVELS)).unwrap();
        let (c, _) = transform(&vol, &l, o.quant * vol.grid.h, o.threshold);
        let w = o.weighting.shifts(&l);
        (c, l, w, (1.0 / o.quant).round() as u32)
    }

    /// `SDV_MESHES=path:resolution,...`: per pass, arithmetic against raw+deflate bytes.
    #[test]
    #[ignore]
    fn sdv_files() {
        let Ok(list) = std::env::var("SDV_MESHES") else {
            return;
        };
        let brief = std::env::var("SDV_BRIEF").is_ok();
        for item in list.split(',') {
            let (path, res) = item.split_once(':').unwrap();
            let (c, l, w, scale) = mesh_coefficients(path, res.parse().unwrap());
            let td = 0.0;
            let opts = |entropy| crate::coder::CoderOptions {
                entropy,
                weights: w.clone(),
                max_bytes: None,
                scale,
            };
            let a = crate::coder::encode(&c, &l, &opts(crate::coder::Entropy::Arithmetic)).unwrap();
            let z = crate::coder::encode(&c, &l, &opts(crate::coder::Entropy::RawDeflate)).unwrap();
            let t = Tree::new(&l).unwrap();
            // Family costs: a context table whose address the sink can see.
            let mut fam = Fam {
                ctx0: 0,
                cur: [0.0; 6],
                per_pass: Vec::new(),
                zero: false,
                zero_cost: 0.0,
                count: [0; 6],
                cost: [0.0; 6],
            };
            encode(&t, &c, &w, scale, &mut fam, usize::MAX, Progress::NONE).unwrap();
            let t1 = std::time::Instant::now();
            let dd = crate::coder::decode(
                &a.payload,
                &a.ends(),
                &l,
                a.top_plane,
                &w,
                scale,
                crate::coder::Entropy::Arithmetic,
                None,
            )
            .unwrap();
            let td2 = t1.elapsed().as_secs_f64();
            assert_eq!(dd.coeffs, c);
            println!(
                "{path}: file decode {td:.3} s, re-encoded decode {td2:.3} s; {} vs {} bytes ({:.1} %)",
                a.payload.len(),
                z.payload.len(),
                100.0 * (1.0 - a.payload.len() as f64 / z.payload.len() as f64)
            );
            println!("pass pl k   arith     raw  saved | lip  off  setA setB sign refine (bytes in pass)");
            let mut worst = f64::MAX;
            let mut prev = 0;
            for (k, (pa, pz)) in a.passes.iter().zip(&z.passes).enumerate() {
                let r = 100.0 * (1.0 - pa.end as f64 / pz.end.max(1) as f64);
                if pz.end > 0 {
                    worst = worst.min(r);
                }
                let f = fam.per_pass.get(k).copied().unwrap_or_default();
                if brief && k + 6 < a.passes.len() {
                    prev = pa.end;
                    continue;
                }
                println!(
                    "{k:3} {:3} {} {:7} {:7} {r:5.1} | {:5.0} {:5.0} {:5.0} {:5.0} {:5.0} {:5.0} ({})",
                    pa.plane,
                    if pa.kind == PassKind::Sorting { "S" } else { "R" },
                    pa.end,
                    pz.end,
                    f[0] / 8.0,
                    f[1] / 8.0,
                    f[2] / 8.0,
                    f[3] / 8.0,
                    f[4] / 8.0,
                    f[5] / 8.0,
                    pa.end - prev
                );
                prev = pa.end;
            }
            println!("worst saving {worst:.1} %");
            println!(
                "decisions about zero coefficients and all-zero sets cost {:.0} bytes",
                fam.zero_cost / 8.0
            );
            for (k, name) in ["lip", "offspring", "set A", "set B", "sign", "refine"]
                .iter()
                .enumerate()
            {
                println!(
                    "{name:10} {:9} decisions {:8.0} bytes {:.3} bits each",
                    fam.count[k],
                    fam.cost[k] / 8.0,
                    fam.cost[k] / fam.count[k].max(1) as f64
                );
            }
        }
    }
}
