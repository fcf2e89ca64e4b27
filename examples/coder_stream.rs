//! The resumable coefficient decoder on a real file: its payload pushed in pieces, the
//! coefficients reconstructed at every tenth, against one decode of the whole payload
//! (issue 23's streaming measurement, the coder's share).
//!
//! `cargo run --release --example coder_stream -- FILE.sdv [PIECE_BYTES] [REDRAWS]`
//! (defaults 1024 and 10).

use libsdv::internals::coder::{self, Resumable};
use libsdv::Decoder;
use libsdv::Entropy;
use libsdv::Progress;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        return Err("usage: coder_stream FILE.sdv [PIECE_BYTES] [REDRAWS]".into());
    };
    let piece: usize = args.get(1).map_or(Ok(1024), |s| s.parse())?.max(1);
    let redraws: usize = args.get(2).map_or(Ok(10), |s| s.parse())?.max(1);
    let bytes = std::fs::read(path)?;
    let dec = Decoder::open(&bytes)?;
    let h = dec.header();
    let off = dec.payload_offset();
    let payload = &bytes[off..off + dec.payload_present()];
    let ends: Vec<usize> = dec.passes().iter().map(|p| p.end as usize).collect();
    let weights: Vec<u8> = dec.subbands().iter().map(|s| s.weight).collect();
    let scale = coder::scale(h.cell, h.quant_step);
    let entropy = Entropy::from_u8(h.entropy)?;
    let layout = dec.layout();

    let t = Instant::now();
    let once = coder::decode(
        payload,
        &ends,
        layout,
        h.top_plane,
        &weights,
        scale,
        entropy,
        None,
    )?;
    let one = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut r = Resumable::new(layout, h.top_plane, &weights, scale, entropy)?;
    let (mut advance, mut rebuild) = (0.0, 0.0);
    let mut next = 1;
    let mut peak = 0;
    let mut have = 0;
    let mut spare = Vec::new();
    while have < payload.len() {
        have = (have + piece).min(payload.len());
        let a = Instant::now();
        r.advance(&payload[..have], &ends, Progress::NONE)?;
        advance += a.elapsed().as_secs_f64();
        peak = peak.max(r.memory());
        if have * redraws >= next * payload.len() {
            // As a viewer through StreamDecoder::recycle: the last reconstruction's memory.
            let b = Instant::now();
            let d = r.decoded_in(std::mem::take(&mut spare));
            rebuild += b.elapsed().as_secs_f64();
            spare = std::hint::black_box(d).coeffs;
            next += 1;
        }
    }
    let streamed = t.elapsed().as_secs_f64();
    let last = r.decoded();
    if last != once {
        return Err("the streamed decode differs from the one-shot decode".into());
    }
    println!(
        "{path}: {} payload bytes, {} passes; one decode {one:.3} s",
        payload.len(),
        once.passes_complete
    );
    println!(
        "pushed in {piece}-byte pieces, {redraws} reconstructions: {streamed:.3} s ({:.2}x; \
         advance {advance:.3} s, reconstruct {rebuild:.3} s), {:.1} MB held",
        streamed / one,
        peak as f64 / 1e6
    );
    Ok(())
}
