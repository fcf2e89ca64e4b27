//! A file fed to the library's streaming decoder in random pieces decodes as its prefixes do:
//! the input is a file (after two bytes that choose the piece sizes). After every piece the
//! `StreamDecoder` says what `Decoder::open` of the same prefix says (need more, ready, or the
//! same error, and then it is unchanged); once ready, its coefficients (the coder resumed
//! across pieces) equal a one-shot decode of the prefix; the passes a prefix decodes in full
//! equal the whole file's; and the last prefix is the whole.
#![no_main]

use libfuzzer_sys::fuzz_target;
use libsdv::internals::stream::header_bound;
use libsdv::Error;
use libsdv::{Budget, Decoder};
use libsdv::{Status, StreamDecoder};

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let (seed, file) = (u16::from_le_bytes([data[0], data[1]]) as usize, &data[2..]);
    let whole = Decoder::open(file).ok();
    if whole.as_ref().is_some_and(|w| w.grid().len() > 1 << 16) {
        return;
    }
    let full = whole
        .as_ref()
        .and_then(|w| w.decode_coefficients(Budget::All).ok());
    let step = 1 + seed % 97;
    let mut s = StreamDecoder::new();
    let mut n = 0usize;
    loop {
        let cut = (n + step + (n * 7 + seed) % 13).min(file.len());
        let pushed = s.push(&file[n..cut]);
        let prefix = &file[..cut];
        match Decoder::open(prefix) {
            Err(Error::Truncated { .. }) => {
                let at_least = header_bound(prefix);
                assert_eq!(pushed.unwrap(), Status::NeedMore { at_least });
            }
            Err(e) => {
                let got = pushed.expect_err("the stream refuses what open refuses");
                assert_eq!(got.to_string(), e.to_string());
                assert_eq!(s.len(), n, "a refused push changes nothing");
                return;
            }
            Ok(d) => {
                if d.grid().len() > 1 << 16 {
                    return;
                }
                assert_eq!(pushed.unwrap(), Status::Ready);
                assert_eq!(s.complete(), !d.truncated());
                let one_shot = d.decode_coefficients(Budget::All);
                let resumed = s.decode_coefficients(Budget::All);
                match (one_shot, resumed) {
                    (Ok(a), Ok(b)) => {
                        assert!(a == b, "prefix {cut}: the resumed coder differs");
                        // The passes the prefix decoded in full equal the whole file's when
                        // the payload is the one the encoder wrote: the whole file is
                        // complete, so its CRC checked that. A corrupt payload in a truncated
                        // file has no such guarantee (spec/SDV.md 13.11).
                        if let Some(w) = whole.as_ref().filter(|w| !w.truncated()) {
                            let k = a.passes_complete;
                            let x = d.decode_coefficients(Budget::Passes(k)).unwrap();
                            let y = w.decode_coefficients(Budget::Passes(k)).unwrap();
                            assert!(x.coeffs == y.coeffs, "prefix {cut}: pass {k} differs");
                        }
                        if cut == file.len() {
                            if let Some(f) = &full {
                                assert!(b == *f, "the whole, fed in pieces, differs");
                            }
                        }
                    }
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                    (a, b) => panic!(
                        "prefix {cut}: one-shot {:?}, resumed {:?}",
                        a.is_ok(),
                        b.is_ok()
                    ),
                }
            }
        }
        if cut == file.len() {
            break;
        }
        n = cut;
    }
});
