//! Per pass, the arithmetic coder's bytes against raw bits and deflate, and where the
//! arithmetic bits go (the ideal cost of each context family, spec/SDV.md §13.6), for the
//! coefficients of complete `.sdv` files, with the files' own weights and scale.
//!
//! `cargo run --release --example coder_report -- FILE.sdv... [--brief]` (`--brief`: the last
//! six passes only).

use libsdv::internals::coder::{self, CoderOptions, PassKind};
use libsdv::Entropy;
use libsdv::{Budget, Decoder};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let brief = args.iter().any(|a| a == "--brief");
    let files: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    if files.is_empty() {
        return Err("usage: coder_report FILE.sdv... [--brief]".into());
    }
    let families = &coder::FAMILIES;
    for path in files {
        let bytes = std::fs::read(path)?;
        let dec = Decoder::open(&bytes)?;
        let h = dec.header();
        let d = dec.decode_coefficients(Budget::All)?;
        if !d.complete {
            return Err(format!("{path}: the payload is incomplete").into());
        }
        let layout = dec.layout();
        let opts = |entropy| CoderOptions {
            entropy,
            weights: dec.subbands().iter().map(|s| s.weight).collect(),
            max_bytes: None,
            scale: coder::scale(h.cell, h.quant_step),
        };
        let t = std::time::Instant::now();
        let a = coder::encode(&d.coeffs, layout, &opts(Entropy::Arithmetic))?;
        let te = t.elapsed().as_secs_f64();
        let z = coder::encode(&d.coeffs, layout, &opts(Entropy::RawDeflate))?;
        // Ideal cost per family and pass, and of the decisions about zeros.
        let mut per_pass = vec![[0f64; 6]; a.passes.len()];
        let (mut count, mut cost, mut zero) = ([0u64; 6], [0f64; 6], 0.0);
        coder::trace(&d.coeffs, layout, &opts(Entropy::Arithmetic), |x| {
            let f = families[1..].iter().position(|&(s, _)| x.context < s);
            let f = f.unwrap_or(5);
            let c = x.cost();
            if let Some(p) = per_pass.get_mut(x.pass) {
                p[f] += c;
            }
            count[f] += 1;
            cost[f] += c;
            if x.zero {
                zero += c;
            }
        })?;
        println!(
            "{path}: {} coefficients, top plane {}; re-encoded {} bytes ({}) in {te:.3} s, \
             raw+deflate {} bytes ({:.1} % saved)",
            d.coeffs.len(),
            a.top_plane,
            a.payload.len(),
            if a.passes.len() == dec.passes().len() {
                "the file's passes"
            } else {
                "other passes than the file's"
            },
            z.payload.len(),
            100.0 * (1.0 - a.payload.len() as f64 / z.payload.len().max(1) as f64)
        );
        println!(
            "pass pl k   arith     raw  saved |   lip   off  setA  setB  sign  refine (bytes)"
        );
        let mut worst = f64::MAX;
        for (k, (pa, pz)) in a.passes.iter().zip(&z.passes).enumerate() {
            let r = 100.0 * (1.0 - pa.end as f64 / pz.end.max(1) as f64);
            if pz.end > 0 {
                worst = worst.min(r);
            }
            if brief && k + 6 < a.passes.len() {
                continue;
            }
            let f = per_pass[k].map(|c| c / 8.0);
            println!(
                "{k:3} {:3} {} {:7} {:7} {r:5.1} | {:5.0} {:5.0} {:5.0} {:5.0} {:5.0} {:5.0}",
                pa.plane,
                if pa.kind == PassKind::Sorting {
                    "S"
                } else {
                    "R"
                },
                pa.end,
                pz.end,
                f[0],
                f[1],
                f[2],
                f[3],
                f[4],
                f[5]
            );
        }
        println!("worst saving {worst:.1} % (at a pass end)");
        println!(
            "decisions about zero coefficients and all-zero sets cost {:.0} bytes",
            zero / 8.0
        );
        for (k, (_, name)) in families[..6].iter().enumerate() {
            println!(
                "{name:10} {:9} decisions {:8.0} bytes {:.3} bits each",
                count[k],
                cost[k] / 8.0,
                cost[k] / count[k].max(1) as f64
            );
        }
    }
    Ok(())
}
