//! The ideal cost of every context (spec/SDV.md §13.6) on the coefficients of complete `.sdv`
//! files, against what the range coder writes.
//!
//! `cargo run --release --example coder_contexts -- FILE.sdv... [--min DECISIONS]` (contexts
//! with fewer decisions, default 5000, are summed but not listed).

use libsdv::internals::coder::{self, CoderOptions};
use libsdv::Entropy;
use libsdv::{Budget, Decoder};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut files, mut min) = (Vec::new(), 5000u64);
    while let Some(a) = args.next() {
        if a == "--min" {
            min = args.next().ok_or("--min needs a count")?.parse()?;
        } else {
            files.push(a);
        }
    }
    if files.is_empty() {
        return Err("usage: coder_contexts FILE.sdv... [--min DECISIONS]".into());
    }
    let families = &coder::FAMILIES;
    let n = families[6].0;
    for path in files {
        let bytes = std::fs::read(&path)?;
        let dec = Decoder::open(&bytes)?;
        let h = dec.header();
        let d = dec.decode_coefficients(Budget::All)?;
        if !d.complete {
            return Err(format!("{path}: the payload is incomplete").into());
        }
        let opts = CoderOptions {
            entropy: Entropy::Arithmetic,
            weights: dec.subbands().iter().map(|s| s.weight).collect(),
            max_bytes: None,
            scale: coder::scale(h.cell, h.quant_step),
        };
        // Per context: decisions, ones, ideal bits.
        let mut by = vec![(0u64, 0u64, 0f64); n];
        coder::trace(&d.coeffs, dec.layout(), &opts, |x| {
            if let Some(e) = by.get_mut(x.context) {
                e.0 += 1;
                e.1 += x.bit as u64;
                e.2 += x.cost();
            }
        })?;
        let real = coder::encode(&d.coeffs, dec.layout(), &opts)?;
        let total: f64 = by.iter().map(|e| e.2).sum();
        println!(
            "{path}: ideal {:.0} bytes, range coder {} bytes ({:+.2} %, {} segments)",
            total / 8.0,
            real.payload.len(),
            100.0 * (real.payload.len() as f64 * 8.0 / total.max(1.0) - 1.0),
            real.passes.len()
        );
        for k in 0..6 {
            let range = families[k].0..families[k + 1].0;
            let (c, bits) = by[range]
                .iter()
                .fold((0u64, 0f64), |(c, b), e| (c + e.0, b + e.2));
            println!(
                "{:10} {c:9} decisions {:8.0} bytes {:.3} bits each",
                families[k].1,
                bits / 8.0,
                bits / c.max(1) as f64
            );
        }
        for (x, &(c, ones, bits)) in by.iter().enumerate() {
            if c >= min {
                println!(
                    "ctx {x:4}: {c:9} decisions, {:.3} ones, {:9.0} bytes ({:.3} bits each)",
                    ones as f64 / c as f64,
                    bits / 8.0,
                    bits / c as f64
                );
            }
        }
    }
    Ok(())
}
