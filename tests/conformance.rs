//! Conformance (spec/SDV.md section 14): the Rust decoder against `spec/conformance/
//! manifest.json`, the generator's determinism, and the independent Python reference decoder
//! (`spec/reference/sdv_ref.py`) on every vector and on a file freshly made from a mesh.

#[path = "../examples/make_conformance.rs"]
mod gen;

use libsdv::Error;
use libsdv::Sizing;
use libsdv::{encode_mesh, Budget, Decoder, EncodeOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn vectors() -> PathBuf {
    root().join("spec/conformance")
}

fn manifest() -> Value {
    let text = std::fs::read_to_string(vectors().join("manifest.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn class(e: &Error) -> &'static str {
    match e {
        Error::Invalid(_) | Error::Truncated { .. } => "Invalid",
        Error::NotSupported(_) => "NotSupported",
        Error::TooLarge(_) => "TooLarge",
        Error::Io { .. } => "Io",
        Error::Cancelled => "Cancelled",
    }
}

/// Opens and decodes everything present, as a reader would.
fn read(bytes: &[u8]) -> libsdv::Result<String> {
    Decoder::open(bytes)?;
    gen::decoded_hash(bytes, Budget::All)
}

#[test]
fn rust_decoder_matches_the_manifest() {
    let m = manifest();
    let list = m["vectors"].as_array().unwrap();
    assert!(list.len() >= 70, "only {} vectors", list.len());
    let mut failures = Vec::new();
    for v in list {
        let name = v["file"].as_str().unwrap();
        let bytes = std::fs::read(vectors().join(name)).unwrap();
        let expect = v["expect"].as_str().unwrap();
        assert_eq!(name.starts_with('x'), expect != "ok", "{name}: naming rule");
        if expect != "ok" {
            match read(&bytes) {
                Ok(_) => failures.push(format!("{name}: accepted, expected {expect}")),
                Err(e) if class(&e) != expect => {
                    failures.push(format!("{name}: {e} ({}), expected {expect}", class(&e)))
                }
                Err(_) => {}
            }
            continue;
        }
        let d = match Decoder::open(&bytes) {
            Ok(d) => d,
            Err(e) => {
                failures.push(format!("{name}: {e}"));
                continue;
            }
        };
        assert_eq!(d.truncated(), v["truncated"].as_bool().unwrap(), "{name}");
        let h = d.header();
        assert_eq!(
            v["version"].as_str().unwrap(),
            format!("{}.{}", h.version_major, h.version_minor),
            "{name}: version"
        );
        assert_eq!(
            v["up"].as_u64().unwrap(),
            libsdv::UpAxis::to_u8(d.up()) as u64,
            "{name}: up axis"
        );
        let want: Vec<&str> = v["pass_hashes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h.as_str().unwrap())
            .collect();
        assert_eq!(want.len(), d.passes().len() + 1, "{name}: pass count");
        for (k, w) in want.iter().enumerate() {
            let h = gen::decoded_hash(&bytes, Budget::Passes(k)).unwrap();
            if h != *w {
                failures.push(format!("{name}: pass boundary {k} differs"));
            }
        }
        let levels: Vec<String> = v["level_hashes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h.as_str().unwrap().to_string())
            .collect();
        assert_eq!(levels.len(), d.levels(), "{name}: level count");
        if gen::level_hashes(&bytes).unwrap() != levels {
            failures.push(format!("{name}: a coarser level differs"));
        }
        for p in v["prefix_hashes"].as_array().unwrap() {
            let n = p["bytes"].as_u64().unwrap() as usize;
            let h = gen::decoded_hash(&bytes, Budget::Bytes(d.payload_offset() + n)).unwrap();
            if h != p["sha256"].as_str().unwrap() {
                failures.push(format!("{name}: payload prefix {n} differs"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_vector_class_is_present() {
    let m = manifest();
    let names: Vec<&str> = m["vectors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["file"].as_str().unwrap())
        .collect();
    for want in [
        "sphere.sdv",
        "torus.sdv",
        "two_spheres.sdv",
        "plate.sdv",
        "box_24x8x5.sdv",
        "odd_7x5x9.sdv",
        "one_step.sdv",
        "max_steps.sdv",
        "no_passes.sdv",
        "ancillary.sdv",
        "minor_plus_one.sdv",
        "up_z.sdv",
        "xup.sdv",
        "xsignature.sdv",
        "xcrc_head.sdv",
        "xcritical.sdv",
        "xmajor.sdv",
        "xorder.sdv",
        "xdims_overflow.sdv",
        "xband.sdv",
        "xband_weight.sdv",
        "xpass_decrease.sdv",
        // issue 24's spec gaps (spec §4.2, §4.3, §5, §8.1, §10, §11.1, §13.6a, §13.10)
        "zero_passes.sdv",
        "zero_passes_cut.sdv",
        "quant_round.sdv",
        "truncated_raw.sdv",
        "ancillary_case.sdv",
        "minor_plus_one_short.sdv",
        "xtag_case.sdv",
        "xmeta_twice.sdv",
        "xmajor_short.sdv",
        "xmajor_huge_head.sdv",
        "xmajor_crc.sdv",
        "xhead_empty.sdv",
        "xhead_short_minor.sdv",
        "xflags_crc.sdv",
        "xflags_reserved.sdv",
        "xcritical_after_data.sdv",
    ] {
        assert!(names.contains(&want), "{want} missing from the manifest");
    }
    // An empty pass index (spec §7) is among the accepted files, with and without payload.
    let empty: Vec<u64> = m["vectors"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["passes"] == 0)
        .map(|v| v["bytes"].as_u64().unwrap())
        .collect();
    assert!(
        empty.len() >= 2 && empty[0] != empty[1],
        "P = 0 vectors: {empty:?}"
    );
    for n in &names {
        let len = std::fs::metadata(vectors().join(n)).unwrap().len();
        assert!(len < 8192, "{n} is {len} bytes");
    }
}

#[test]
fn regenerating_the_vectors_changes_nothing() {
    let tmp = std::env::temp_dir().join(format!("sdv-conformance-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    gen::generate(&tmp).unwrap();
    let list = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".sdv") || n == "manifest.json")
            .collect();
        v.sort();
        v
    };
    let (old, new) = (list(&vectors()), list(&tmp));
    assert_eq!(old, new, "the generator writes a different set of files");
    for n in &old {
        let a = std::fs::read(vectors().join(n)).unwrap();
        let b = std::fs::read(tmp.join(n)).unwrap();
        assert!(
            a == b,
            "spec/conformance/{n} differs from a fresh generation: run \
             `cargo run --release --example make_conformance` and review the change"
        );
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// The venv python that `tests/run.sh` prepares, checked for numpy.
fn python() -> PathBuf {
    let py = root().join(".venv-spec/bin/python");
    assert!(
        py.exists(),
        "{} is missing: the reference decoder needs Python 3 with numpy; run tests/run.sh \
         (python3 -m venv .venv-spec && .venv-spec/bin/pip install numpy)",
        py.display()
    );
    let ok = Command::new(&py)
        .args(["-c", "import numpy"])
        .status()
        .unwrap();
    assert!(
        ok.success(),
        "numpy is not installed in .venv-spec: run tests/run.sh"
    );
    py
}

#[test]
fn reference_decoder_agrees_on_every_vector() {
    let out = Command::new(python())
        .arg(root().join("spec/reference/sdv_ref.py"))
        .arg("--manifest")
        .arg(vectors())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "reference decoder disagrees:\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains(" 0 failures"), "{text}");
}

#[test]
fn reference_decoder_agrees_on_a_fresh_mesh_file() {
    let mesh = libsdv::mesh::read(&root().join("tests/data/eight_cgal.off")).unwrap();
    let opts = EncodeOptions {
        sizing: Sizing::Resolution(22),
        up: Some(libsdv::UpAxis::NegY),
        ..EncodeOptions::default()
    };
    let (bytes, _) = encode_mesh(&mesh, &opts).unwrap();
    let path = std::env::temp_dir().join(format!("sdv-fresh-{}.sdv", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let out = Command::new(python())
        .arg(root().join("spec/reference/sdv_ref.py"))
        .arg(&path)
        .output()
        .unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    // The reference reads the version and up axis the encoder wrote (-Y: HEAD byte 61 = 5).
    let info: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(
        (info["version"].as_str(), info["up"].as_u64()),
        (Some("1.1"), Some(5))
    );
    let got: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().nth(1).unwrap())
        .collect();
    let d = Decoder::open(&bytes).unwrap();
    assert!(d.passes().len() > 10);
    assert_eq!(got.len(), d.passes().len() + 1);
    for (k, h) in got.iter().enumerate() {
        assert_eq!(
            *h,
            gen::decoded_hash(&bytes, Budget::Passes(k)).unwrap(),
            "pass boundary {k}"
        );
    }
}

/// Differential check on seeded corruptions of the vectors: the reference decoder reports the
/// same error class as libsdv, or, when both accept, the same maximal decoding (13.11).
#[test]
fn reference_decoder_agrees_on_corrupted_vectors() {
    let py = python();
    let mut names: Vec<String> = std::fs::read_dir(vectors())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".sdv") && !n.starts_with('x'))
        .collect();
    names.sort();
    let tmp = std::env::temp_dir().join(format!("sdv-corrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let mut state = 0x0123_4567_89AB_CDEFu64;
    let mut rnd = |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n.max(1) as u64) as usize
    };
    let mut entries = Vec::new();
    for round in 0..240 {
        let name = &names[round % names.len()];
        let mut b = std::fs::read(vectors().join(name)).unwrap();
        match round % 4 {
            // a bit flip anywhere (mostly caught by a CRC)
            0 => {
                let i = rnd(b.len());
                b[i] ^= 1 << rnd(8);
            }
            // a cut anywhere
            1 => b.truncate(rnd(b.len())),
            // corrupt payload bytes with DATA's CRC cut off, so that the coder sees them; a
            // raw+deflate payload is cut instead, inside DATA: what a corrupt deflate stream
            // yields past its first corrupt element is not specified (spec §13.10), what a
            // partial one yields is
            _ => {
                let d = Decoder::open(&b).unwrap();
                let (off, have) = (d.payload_offset(), d.payload_present());
                b.truncate(off + have);
                if d.header().entropy == 1 {
                    b.truncate(off + rnd(have + 1));
                } else if have > 0 {
                    for _ in 0..1 + rnd(3) {
                        let i = off + rnd(have);
                        b[i] ^= 1 << rnd(8);
                    }
                }
            }
        }
        let file = format!("m{round:03}.sdv");
        std::fs::write(tmp.join(&file), &b).unwrap();
        let e = match read(&b) {
            Ok(h) => serde_json::json!({"file": file, "expect": "ok", "all_hash": h}),
            Err(e) => serde_json::json!({"file": file, "expect": class(&e)}),
        };
        entries.push(e);
    }
    let oks = entries.iter().filter(|e| e["expect"] == "ok").count();
    assert!(oks > 100 && oks < 230, "{oks} of 240 corruptions accepted");
    let m = serde_json::json!({ "vectors": entries });
    std::fs::write(tmp.join("manifest.json"), m.to_string()).unwrap();
    let out = Command::new(py)
        .arg(root().join("spec/reference/sdv_ref.py"))
        .arg("--manifest")
        .arg(&tmp)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains(" 0 failures"),
        "reference and libsdv disagree (files kept in {}):\n{text}{}",
        tmp.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}
