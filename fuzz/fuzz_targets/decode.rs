//! Decode of arbitrary bytes (spec/SDV.md section 11): `Ok` or `Err`, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use libsdv::{Budget, Decoder};

fuzz_target!(|data: &[u8]| {
    let Ok(d) = Decoder::open(data) else { return };
    // Refuse what would take much memory: the fuzzer's limit is for bugs, not for big grids.
    if d.grid().len() > 1 << 18 {
        return;
    }
    if let Ok(all) = d.decode(Budget::All, 0) {
        assert_eq!(all.volume.data.len(), all.volume.grid.len());
    }
    let _ = d.decode(Budget::All, d.levels());
    let _ = d.decode(Budget::Passes(2), 0);
    let _ = d.decode(
        Budget::Bytes(d.payload_offset() + d.payload_present() / 2),
        0,
    );
});
