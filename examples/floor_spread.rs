//! How much the encoder's own floor measurement (`Depth::Floor`, issue 25) can be off: the
//! difference PSNR(A) − PSNR(B) of two decoded surfaces against one reference, measured with
//! different sample seeds at several sample counts; prints its mean and standard deviation.
//! The default tolerance (`FLOOR_TOLERANCE_DB`) leaves three of these deviations of the 200,000
//! samples the encoder uses to the 0.2 dB the issue allows.
//!
//! usage: floor_spread REFERENCE A B [SEEDS]   (meshes; A and B typically the default and the
//! full-depth decode of one file)

use libsdv::metric::{compare, CompareOptions};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: floor_spread REFERENCE A B [SEEDS]".into());
    }
    let read = |i: usize| libsdv::mesh::read(Path::new(&args[i]));
    let (reference, a, b) = (read(1)?, read(2)?, read(3)?);
    let seeds: u64 = args.get(4).map_or(Ok(6), |s| s.parse())?;
    println!("| samples | mean PSNR(A) − PSNR(B) dB | standard deviation dB | seeds |");
    println!("|---|---|---|---|");
    for samples in [50_000, 100_000, 200_000, 500_000] {
        let mut diffs = Vec::new();
        for seed in 0..seeds {
            let opts = CompareOptions { samples, seed };
            diffs.push(compare(&reference, &a, &opts)?.psnr - compare(&reference, &b, &opts)?.psnr);
        }
        let n = diffs.len() as f64;
        let mean = diffs.iter().sum::<f64>() / n;
        let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        println!("| {samples} | {mean:+.4} | {:.4} | {seeds} |", var.sqrt());
    }
    Ok(())
}
