//! Decode fed in random chunk sizes equals decode of the whole: the input is a file (after
//! two bytes that choose the chunk sizes); each growing prefix that reaches the payload
//! decodes, the passes it decodes in full equal the whole file's, and the last prefix is the whole.
#![no_main]

use libfuzzer_sys::fuzz_target;
use libsdv::codec::{Budget, Decoder};

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let (seed, file) = (u16::from_le_bytes([data[0], data[1]]) as usize, &data[2..]);
    let Ok(whole) = Decoder::open(file) else {
        return;
    };
    if whole.grid().len() > 1 << 16 {
        return;
    }
    let Ok(full) = whole.decode_coefficients(Budget::All) else {
        return;
    };
    let start = whole.payload_offset();
    let step = 1 + seed % 97;
    let mut n = start;
    loop {
        let n_cut = n.min(file.len());
        let d = Decoder::open(&file[..n_cut]).expect("a prefix reaching the payload opens");
        let part = d
            .decode_coefficients(Budget::All)
            .expect("a prefix decodes");
        // The passes the prefix decoded in full equal the whole file's when the payload is
        // the one the encoder wrote: the whole file is complete, so its CRC checked that. A
        // corrupt payload in a truncated file has no such guarantee (spec/SDV.md 13.11).
        let k = part.passes_complete;
        let a = d.decode_coefficients(Budget::Passes(k)).unwrap();
        let b = whole.decode_coefficients(Budget::Passes(k)).unwrap();
        assert!(
            whole.truncated() || a.coeffs == b.coeffs,
            "prefix {n_cut}: pass {k} differs from the whole"
        );
        if n_cut == file.len() {
            assert!(
                part.coeffs == full.coeffs,
                "the whole, fed in pieces, differs"
            );
            break;
        }
        n += step + (n * 7 + seed) % 13;
    }
});
