//! Bounded, seeded mutation of the conformance vectors (spec/SDV.md section 11): bit flips,
//! byte overwrites, truncations, splices and chunk-length edits. Every open and decode must
//! return `Ok` or `Err`, never panic; a truncation of a valid file must never be an error
//! once it reaches the payload.

use libsdv::{Budget, Decoder};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// xorshift64*: a small seeded generator, so every run tries the same mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn vectors() -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("spec/conformance");
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "sdv"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

/// Opens and decodes `bytes` every way a reader might; `Err` is fine, a panic is not.
fn exercise(bytes: &[u8]) -> libsdv::Result<()> {
    let d = Decoder::open(bytes)?;
    let all = d.decode(Budget::All, 0)?;
    assert_eq!(all.volume.data.len(), all.volume.grid.len());
    if d.levels() > 0 {
        d.decode(Budget::All, d.levels())?;
    }
    d.decode(Budget::Passes(3), 0)?;
    let off = d.payload_offset();
    d.decode(Budget::Bytes(off + d.payload_present() / 2), 0)?;
    Ok(())
}

fn mutate(rng: &mut Rng, a: &[u8], b: &[u8]) -> Vec<u8> {
    let mut m = a.to_vec();
    match rng.below(6) {
        0 => {
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(m.len());
                m[i] ^= 1 << rng.below(8);
            }
        }
        1 => {
            let i = rng.below(m.len());
            m[i] = rng.next() as u8;
        }
        2 => m.truncate(rng.below(m.len())),
        3 => {
            let i = rng.below(m.len());
            let j = rng.below(b.len());
            m.truncate(i);
            m.extend_from_slice(&b[j..]);
        }
        4 => {
            // a chunk length field: near the start of a chunk, an extreme or a small change
            let i = 8 + rng.below(m.len().saturating_sub(12));
            let v = match rng.below(3) {
                0 => u32::MAX,
                1 => rng.next() as u32,
                _ => (rng.below(64) as u32).wrapping_sub(32),
            };
            m[i..i + 4].copy_from_slice(&v.to_le_bytes());
        }
        _ => {
            // the payload bytes only: exercise the coders on garbage
            let start = m.len() / 2;
            for x in &mut m[start..] {
                if rng.below(8) == 0 {
                    *x = rng.next() as u8;
                }
            }
        }
    }
    m
}

#[test]
fn mutated_vectors_never_panic() {
    let vs = vectors();
    assert!(vs.len() >= 40);
    let mut rng = Rng(0x5D5_C0DE_2026);
    let (mut ok, mut err) = (0usize, 0usize);
    for round in 0..3000 {
        let (na, a) = &vs[round % vs.len()];
        let (_, b) = &vs[rng.below(vs.len())];
        let m = mutate(&mut rng, a, b);
        match catch_unwind(AssertUnwindSafe(|| exercise(&m))) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(_)) => err += 1,
            Err(_) => panic!(
                "round {round}: a mutation of {na} panicked ({} bytes)",
                m.len()
            ),
        }
    }
    // both outcomes occur: the mutations reach the payload decoder and the checks
    assert!(ok > 100 && err > 100, "ok {ok}, err {err}");
}

#[test]
fn every_truncation_inside_data_decodes() {
    for (name, bytes) in vectors() {
        if name.starts_with('x') {
            continue;
        }
        let d = Decoder::open(&bytes).unwrap();
        let start = d.payload_offset();
        for n in start..=bytes.len() {
            let r = catch_unwind(AssertUnwindSafe(|| exercise(&bytes[..n])));
            match r {
                Ok(Ok(())) => {}
                Ok(Err(e)) => panic!("{name} cut at {n}: {e}"),
                Err(_) => panic!("{name} cut at {n} panicked"),
            }
        }
        for n in 0..start {
            assert!(Decoder::open(&bytes[..n]).is_err(), "{name} cut at {n}");
        }
    }
}

/// Inputs the fuzzers found (fuzz/regressions/README.md): each must open and decode without
/// a panic or an error once they reach the payload; for a complete file, the passes a
/// prefix decodes in full must equal the whole file's.
#[test]
fn fuzz_regressions() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "sdv") {
            continue;
        }
        n += 1;
        let bytes = std::fs::read(&p).unwrap();
        let _ = exercise(&bytes);
        let Ok(whole) = Decoder::open(&bytes) else {
            continue;
        };
        if whole.truncated() {
            // a corrupt payload whose CRC is cut: decoding must only not fail (13.11)
            for cut in whole.payload_offset()..=bytes.len() {
                exercise(&bytes[..cut]).unwrap();
            }
            continue;
        }
        for cut in whole.payload_offset()..=bytes.len() {
            let d = Decoder::open(&bytes[..cut]).unwrap();
            let k = d.decode_coefficients(Budget::All).unwrap().passes_complete;
            let a = d.decode_coefficients(Budget::Passes(k)).unwrap();
            let b = whole.decode_coefficients(Budget::Passes(k)).unwrap();
            assert!(a.coeffs == b.coeffs, "{}: cut {cut}, pass {k}", p.display());
        }
    }
    assert!(n >= 1, "no regression files in {}", dir.display());
}
