//! Rebuilds the conformance vectors of `spec/conformance/` (spec/SDV.md section 14):
//! `cargo run --release --example make_conformance [-- DIR]`. Deterministic: the same bytes
//! every run; `tests/conformance.rs` regenerates into a temporary directory and compares.
#![allow(dead_code)]

use libsdv::internals::wavelet::{lifting, Layout};
use libsdv::Entropy;
use libsdv::Signing;
use libsdv::Sizing;
use libsdv::ThresholdMode;
use libsdv::UpAxis;
use libsdv::{encode_mesh, encode_volume, Budget, Decoder, Depth, EncodeOptions, Weighting};
use libsdv::{Grid, Mesh, Volume};
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::path::Path;

const SIGNATURE: [u8; 8] = [0x8D, b'S', b'D', b'V', 0x0D, 0x0A, 0x1A, 0x0A];

/// A file split into its chunks: (tag, data).
type Chunks = Vec<([u8; 4], Vec<u8>)>;

fn split(bytes: &[u8]) -> Chunks {
    let mut out = Vec::new();
    let mut p = 8;
    while p < bytes.len() {
        let n = u32::from_le_bytes(bytes[p..p + 4].try_into().unwrap()) as usize;
        let tag: [u8; 4] = bytes[p + 4..p + 8].try_into().unwrap();
        out.push((tag, bytes[p + 8..p + 8 + n].to_vec()));
        p += 12 + n;
    }
    out
}

fn chunk(tag: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut out = (data.len() as u32).to_le_bytes().to_vec();
    out.extend_from_slice(tag);
    out.extend_from_slice(data);
    let mut h = crc32fast::Hasher::new();
    h.update(tag);
    h.update(data);
    out.extend_from_slice(&h.finalize().to_le_bytes());
    out
}

fn join(chunks: &Chunks) -> Vec<u8> {
    let mut out = SIGNATURE.to_vec();
    for (t, d) in chunks {
        out.extend(chunk(t, d));
    }
    out
}

fn find(chunks: &Chunks, tag: &[u8; 4]) -> usize {
    chunks.iter().position(|(t, _)| t == tag).unwrap()
}

/// Applies `f` to the data of chunk `tag` and rebuilds the file with correct CRCs.
fn edit(bytes: &[u8], tag: &[u8; 4], f: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut c = split(bytes);
    let i = find(&c, tag);
    f(&mut c[i].1);
    join(&c)
}

/// A distance volume of `dims` samples (cell 1, origin 0) from a signed-distance function.
fn field(dims: [usize; 3], f: impl Fn(f64, f64, f64) -> f64) -> Volume<f32> {
    let grid = Grid {
        origin: [0.0; 3],
        h: 1.0,
        dims,
    };
    let mut data = Vec::with_capacity(grid.len());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(i as f64, j as f64, k as f64) as f32);
            }
        }
    }
    Volume { grid, data }
}

fn sphere(c: [f64; 3], r: f64) -> impl Fn(f64, f64, f64) -> f64 {
    move |x, y, z| ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt() - r
}

fn opts(steps: Option<usize>) -> EncodeOptions {
    EncodeOptions {
        quant: 1.0 / 16.0,
        steps,
        // The vectors are the whole coding of each volume (issue 25: not cut at the floor).
        depth: Depth::Full,
        ..EncodeOptions::default()
    }
}

/// The largest number of steps `dims` allows.
fn max_steps(dims: [usize; 3]) -> usize {
    let mut s = 0;
    while Layout::new(dims, s + 1).is_ok() {
        s += 1;
    }
    s
}

fn octahedron(r: f32, c: f32) -> Mesh {
    let positions = vec![
        [c + r, c, c],
        [c - r, c, c],
        [c, c + r, c],
        [c, c - r, c],
        [c, c, c + r],
        [c, c, c - r],
    ];
    let triangles = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    Mesh {
        positions,
        triangles,
    }
}

/// SHA-256 of the decoded integer volume (section 14): little-endian i32, x fastest.
pub fn volume_hash(v: &[i32]) -> String {
    let mut h = Sha256::new();
    for x in v {
        h.update(x.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Integer volume after the inverse transform of `budget` of `bytes`.
pub fn decoded_hash(bytes: &[u8], budget: Budget) -> libsdv::Result<String> {
    let d = Decoder::open(bytes)?;
    let c = d.decode_coefficients(budget)?;
    let (vol, _) = lifting::inverse_to(&c.coeffs, d.layout(), 0);
    Ok(volume_hash(&vol))
}

/// Hashes of the complete decoding at every coarser level `1..=S/3` (section 12.2): the
/// low-pass block `e_{3l}` after undoing steps `S − 1 … 3l`, x fastest.
pub fn level_hashes(bytes: &[u8]) -> libsdv::Result<Vec<String>> {
    let d = Decoder::open(bytes)?;
    let c = d.decode_coefficients(Budget::All)?;
    Ok((1..=d.levels())
        .map(|l| volume_hash(&lifting::inverse_to(&c.coeffs, d.layout(), l).0))
        .collect())
}

/// Hashes at every pass boundary 0..=P, and at a few payload prefixes.
fn hashes(bytes: &[u8]) -> (Value, Value) {
    let d = Decoder::open(bytes).unwrap();
    let passes: Vec<String> = (0..=d.passes().len())
        .map(|k| decoded_hash(bytes, Budget::Passes(k)).unwrap())
        .collect();
    let have = d.payload_present();
    let mut cuts: Vec<usize> = vec![have / 3, have / 2, have.saturating_sub(1)];
    // Bytes past the last listed pass (a budget cut inside a pass, or P = 0): no pass hash
    // describes their maximal decoding, so the whole payload present is one of the prefixes.
    let listed = d.passes().last().map_or(0, |p| p.end as usize);
    if have > listed {
        cuts.push(have);
    }
    cuts.dedup();
    let prefixes: Vec<Value> = cuts
        .into_iter()
        .filter(|&n| n < have || n > listed)
        .map(|n| {
            json!({"bytes": n,
            "sha256": decoded_hash(bytes, Budget::Bytes(d.payload_offset() + n)).unwrap()})
        })
        .collect();
    (json!(passes), json!(prefixes))
}

/// The valid vectors: (file name, source description, bytes).
fn valid() -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let mut v = Vec::new();
    let mut add = |name, what, vol: Volume<f32>, o: EncodeOptions| {
        v.push((name, what, encode_volume(&vol, &o).unwrap().0));
    };
    add(
        "sphere.sdv",
        "sphere r 5 in 16^3, default steps (9, the most that leave a low-pass block of 2 samples \
         a side), surface weighting, arithmetic",
        field([16, 16, 16], sphere([7.5, 7.2, 7.9], 5.0)),
        opts(None),
    );
    add(
        "torus.sdv",
        "genus-1 torus R 6 r 2.5 in 20x20x12, raw+deflate",
        field([20, 20, 12], |x, y, z| {
            let q = ((x - 9.6).powi(2) + (y - 9.3).powi(2)).sqrt() - 6.0;
            (q * q + (z - 5.7).powi(2)).sqrt() - 2.5
        }),
        EncodeOptions {
            entropy: Entropy::RawDeflate,
            ..opts(None)
        },
    );
    add(
        "torus_ac.sdv",
        "the same torus, arithmetic, support-box thresholding",
        field([20, 20, 12], |x, y, z| {
            let q = ((x - 9.6).powi(2) + (y - 9.3).powi(2)).sqrt() - 6.0;
            (q * q + (z - 5.7).powi(2)).sqrt() - 2.5
        }),
        EncodeOptions {
            threshold: ThresholdMode::Support,
            ..opts(None)
        },
    );
    add(
        "two_spheres.sdv",
        "two components (spheres r 3.5) in 24x12x12, no weighting",
        field([24, 12, 12], |x, y, z| {
            sphere([5.5, 5.5, 5.5], 3.5)(x, y, z).min(sphere([17.2, 6.1, 5.8], 3.5)(x, y, z))
        }),
        EncodeOptions {
            weighting: Weighting::None,
            ..opts(None)
        },
    );
    add(
        "plate.sdv",
        "thin plate |z - 4.3| - 0.6 in 13x11x9 (odd sizes), no thresholding",
        field([13, 11, 9], |_, _, z| (z - 4.3).abs() - 0.6),
        EncodeOptions {
            threshold: ThresholdMode::None,
            ..opts(None)
        },
    );
    add(
        "box_24x8x5.sdv",
        "box in a non-cubic 24x8x5 grid, steps 5, explicit shifts",
        field([24, 8, 5], |x, y, z| {
            let q = [
                (x - 11.5).abs() - 8.0,
                (y - 3.5).abs() - 2.0,
                (z - 2.0).abs() - 1.2,
            ];
            let out =
                (q[0].max(0.0).powi(2) + q[1].max(0.0).powi(2) + q[2].max(0.0).powi(2)).sqrt();
            out + q[0].max(q[1]).max(q[2]).min(0.0)
        }),
        EncodeOptions {
            weighting: Weighting::Shifts(vec![0, 1, 0, 2, 1, 3]),
            ..opts(Some(5))
        },
    );
    add(
        "odd_7x5x9.sdv",
        "sphere in 7x5x9 (the layout example of section 12.1), steps 4",
        field([7, 5, 9], sphere([3.1, 2.2, 4.3], 2.2)),
        opts(Some(4)),
    );
    add(
        "one_step.sdv",
        "sphere in 9x9x9, one step",
        field([9, 9, 9], sphere([4.2, 4.0, 3.7], 3.0)),
        opts(Some(1)),
    );
    let d = [12, 10, 6];
    add(
        "max_steps.sdv",
        "sphere in 12x10x6 with the most steps the grid allows (11)",
        field(d, sphere([5.6, 4.4, 2.7], 2.5)),
        opts(Some(max_steps(d))),
    );
    add(
        "max_steps_raw.sdv",
        "the same, raw+deflate",
        field(d, sphere([5.6, 4.4, 2.7], 2.5)),
        EncodeOptions {
            entropy: Entropy::RawDeflate,
            ..opts(Some(max_steps(d)))
        },
    );
    add(
        "zero_steps.sdv",
        "sphere in 6x5x4, no lifting step (S = 0: the low-pass block is the volume)",
        field([6, 5, 4], sphere([2.5, 2.0, 1.5], 1.8)),
        opts(Some(0)),
    );
    add(
        "tiny.sdv",
        "plane x = 1.3 in 4x2x2, 3 steps, q = h/4, no thresholding or weighting (spec/example.md)",
        field([4, 2, 2], |x, y, z| x - 1.3 + 0.2 * y - 0.1 * z),
        EncodeOptions {
            quant: 0.25,
            threshold: ThresholdMode::None,
            weighting: Weighting::None,
            ..opts(Some(3))
        },
    );
    add(
        "up_z.sdv",
        "sphere r 3 in 10x8x6, up axis +Z recorded (version 1.1, HEAD byte 61 = 3)",
        field([10, 8, 6], sphere([4.6, 3.4, 2.7], 3.0)),
        EncodeOptions {
            up: Some(UpAxis::PosZ),
            ..opts(None)
        },
    );
    add(
        "quant_round.sdv",
        "sphere r 3.5 in 12^3, quant_step 0.4 with cell 1: the binary64 quotient 1 / 0.4 is 2.5 \
         exactly, so s = 3 (13.6a), while the exact ratio of the two stored numbers is below 2.5",
        field([12, 12, 12], sphere([5.3, 5.6, 5.1], 3.5)),
        EncodeOptions {
            quant: 0.4,
            ..opts(None)
        },
    );
    let mesh = octahedron(4.0, 1.3);
    let mo = EncodeOptions {
        sizing: Sizing::Resolution(15),
        sign: Signing::Paper,
        ..opts(None)
    };
    v.push((
        "octahedron.sdv",
        "octahedron mesh, resolution 15, paper sign rules",
        encode_mesh(&mesh, &mo).unwrap().0,
    ));
    v
}

/// Must-accept edge cases derived from `base`.
fn accept(
    base: &[u8],
    torus: &[u8],
    sphere_vol: &Volume<f32>,
) -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let mut v = Vec::new();
    // no passes: a budget of exactly the headers
    let o = opts(None);
    let full = encode_volume(sphere_vol, &o).unwrap().0;
    let overhead = full.len() - split(&full).last().unwrap().1.len();
    let none = encode_volume(
        sphere_vol,
        &EncodeOptions {
            max_bytes: Some(overhead),
            ..o.clone()
        },
    )
    .unwrap()
    .0;
    v.push((
        "no_passes.sdv",
        "a file budget equal to the complete file's headers: the shorter PASS leaves room for \
         48 payload bytes, so PASS lists 8 passes (zero_passes.sdv has P = 0)",
        none,
    ));
    let cut = encode_volume(
        sphere_vol,
        &EncodeOptions {
            max_bytes: Some(overhead + 300),
            ..o
        },
    )
    .unwrap()
    .0;
    v.push((
        "budget_300.sdv",
        "encoder stopped at a 300-byte payload: PASS lists only the complete passes",
        cut,
    ));
    let mut c = split(base);
    c.insert(1, (*b"teSt", b"an unknown ancillary chunk".to_vec()));
    v.push((
        "ancillary.sdv",
        "unknown ancillary chunk teSt after HEAD",
        join(&c),
    ));
    let mut c = split(base);
    let h = find(&c, b"HEAD");
    c[h].1[1] = 2; // the newest known minor (1.1) + 1
    c[h].1[2..4].copy_from_slice(&0x0100u16.to_le_bytes()); // ignorable flag bit 8
    c[h].1[61] = 7; // an up value 1.1 does not define: not recorded in a newer minor
    c[h].1[62] = 0x5A; // reserved in 1.1, ignored in a newer minor
    c[h].1.extend_from_slice(&[0xAB; 8]); // appended HEAD field
    v.push((
        "minor_plus_one.sdv",
        "version 1.2: HEAD of 72 bytes, flag bit 8, up value 7 (not recorded), non-zero \
         reserved HEAD bytes",
        join(&c),
    ));
    // P = 0: a budget of exactly the headers with an empty pass index, and one 2 bytes more
    // (the first pass of the sphere ends at byte 3, so PASS stays empty).
    let mut c = split(&full);
    let p = find(&c, b"PASS");
    c[p].1.clear();
    let last = c.len() - 1;
    c[last].1.clear();
    let bare = join(&c).len();
    for (name, what, extra) in [
        (
            "zero_passes.sdv",
            "encoder stopped at a budget of exactly the headers with an empty PASS: P = 0 and \
             an empty DATA, decodes to zero",
            0,
        ),
        (
            "zero_passes_cut.sdv",
            "encoder stopped 2 payload bytes into the first pass: P = 0, and a maximal \
             decoding reads those 2 bytes (section 7)",
            2,
        ),
    ] {
        let b = encode_volume(
            sphere_vol,
            &EncodeOptions {
                max_bytes: Some(bare + extra),
                ..opts(None)
            },
        )
        .unwrap()
        .0;
        v.push((name, what, b));
    }
    let mut c = split(base);
    c.insert(1, (*b"mETA", vec![0xFF, 0xFE, b'x']));
    v.push((
        "ancillary_case.sdv",
        "an ancillary chunk mETA holding bytes that are not UTF-8: tags match byte for byte, so \
         it is not meta and is skipped",
        join(&c),
    ));
    let mut c = split(base);
    let h = find(&c, b"HEAD");
    c[h].1[1] = 2;
    v.push((
        "minor_plus_one_short.sdv",
        "version 1.2 with a HEAD of 64 bytes, the shortest any minor may have",
        join(&c),
    ));
    let torus_len = split(torus).last().unwrap().1.len();
    v.push((
        "truncated_raw.sdv",
        "the raw+deflate torus cut in the middle of DATA (13.10: the bits of a partial stream)",
        torus[..torus.len() - 4 - torus_len / 2].to_vec(),
    ));
    let data_len = split(base).last().unwrap().1.len();
    let t = base.len() - 4 - data_len / 2;
    v.push((
        "truncated.sdv",
        "the sphere cut in the middle of DATA",
        base[..t].to_vec(),
    ));
    v.push((
        "truncated_crc.sdv",
        "the sphere with the last 2 bytes of DATA's CRC missing",
        base[..base.len() - 2].to_vec(),
    ));
    v
}

/// Must-fail files: (name, expected error class, what).
fn fail(base: &[u8]) -> Vec<(&'static str, &'static str, &'static str, Vec<u8>)> {
    let mut v = Vec::new();
    let mut b = base.to_vec();
    b[0] = 0x89;
    v.push(("xsignature.sdv", "Invalid", "bad signature", b));
    let mut b = base.to_vec();
    b[8 + 8 + 20] ^= 1; // a byte of HEAD's origin
    v.push(("xcrc_head.sdv", "Invalid", "HEAD CRC mismatch", b));
    let mut b = base.to_vec();
    let n = b.len();
    b[n - 1] ^= 0x40;
    v.push(("xcrc_data.sdv", "Invalid", "DATA CRC mismatch", b));
    let mut c = split(base);
    c.insert(3, (*b"QUUX", vec![1, 2, 3]));
    v.push((
        "xcritical.sdv",
        "NotSupported",
        "unknown critical chunk QUUX",
        join(&c),
    ));
    let mut c = split(base);
    c.insert(0, (*b"QUUX", vec![1, 2, 3]));
    v.push((
        "xcritical_first.sdv",
        "Invalid",
        "unknown critical chunk before HEAD: the first chunk must be HEAD (4.3)",
        join(&c),
    ));
    v.push((
        "xmajor.sdv",
        "NotSupported",
        "version_major 2",
        edit(base, b"HEAD", |d| d[0] = 2),
    ));
    v.push((
        "xmajor_long_head.sdv",
        "NotSupported",
        "version_major 2 with a 100-byte HEAD: the major is read before the length is judged",
        edit(base, b"HEAD", |d| {
            d[0] = 2;
            d.resize(100, 0);
        }),
    ));
    let mut c = split(base);
    c.swap(1, 2);
    v.push(("xorder.sdv", "Invalid", "PASS before BAND", join(&c)));
    let mut c = split(base);
    let m = c.remove(find(&c, b"meta"));
    c.push(m);
    v.push(("xafter_data.sdv", "Invalid", "a chunk after DATA", join(&c)));
    let mut c = split(base);
    let p = c[find(&c, b"PASS")].clone();
    c.insert(3, p);
    v.push(("xduplicate.sdv", "Invalid", "PASS twice", join(&c)));
    v.push((
        "xdims_overflow.sdv",
        "TooLarge",
        "dims 65536 x 65536 x 16: over 2^31 samples",
        edit(base, b"HEAD", |d| {
            d[4..8].copy_from_slice(&65536u32.to_le_bytes());
            d[8..12].copy_from_slice(&65536u32.to_le_bytes());
        }),
    ));
    v.push((
        "xdims_zero.sdv",
        "Invalid",
        "dims[1] = 0",
        edit(base, b"HEAD", |d| {
            d[8..12].copy_from_slice(&0u32.to_le_bytes())
        }),
    ));
    v.push((
        "xsteps.sdv",
        "Invalid",
        "steps 13: too many for 16^3",
        edit(base, b"HEAD", |d| d[56] = 13),
    ));
    v.push((
        "xband.sdv",
        "Invalid",
        "BAND one weight too many",
        edit(base, b"BAND", |d| d.push(0)),
    ));
    v.push((
        "xband_weight.sdv",
        "Invalid",
        "BAND weight 32",
        edit(base, b"BAND", |d| d[1] = 32),
    ));
    v.push((
        "xband_length.sdv",
        "Invalid",
        "BAND one entry short",
        edit(base, b"BAND", |d| d.truncate(d.len() - 1)),
    ));
    v.push((
        "xpass_end.sdv",
        "Invalid",
        "last PASS end beyond DATA length",
        edit(base, b"PASS", |d| {
            let n = d.len();
            let e = u32::from_le_bytes(d[n - 4..].try_into().unwrap()) + 1000;
            d[n - 4..].copy_from_slice(&e.to_le_bytes());
        }),
    ));
    v.push((
        "xpass_decrease.sdv",
        "Invalid",
        "PASS entry 4 end below entry 3",
        edit(base, b"PASS", |d| {
            d[16..20].copy_from_slice(&0u32.to_le_bytes())
        }),
    ));
    let mut b = base.to_vec();
    b.push(0);
    v.push(("xtrailing.sdv", "Invalid", "a byte after DATA", b));
    let c = split(base);
    let pass_end = 8 + c[..3].iter().map(|(_, d)| 12 + d.len()).sum::<usize>();
    v.push((
        "xshort.sdv",
        "Invalid",
        "ends inside PASS",
        base[..pass_end - 6].to_vec(),
    ));
    v.push((
        "xshort_data_tag.sdv",
        "Invalid",
        "ends inside DATA's length and tag",
        base[..base.len() - 4 - split(base).last().unwrap().1.len() - 2].to_vec(),
    ));
    let mut b = base.to_vec();
    b[12] = b'1'; // HEAD tag byte
    v.push(("xtag.sdv", "Invalid", "tag H1AD", b));
    v.push((
        "xentropy.sdv",
        "NotSupported",
        "entropy 2",
        edit(base, b"HEAD", |d| d[57] = 2),
    ));
    v.push((
        "xflags.sdv",
        "NotSupported",
        "critical flag bit 0",
        edit(base, b"HEAD", |d| d[2] = 1),
    ));
    v.push((
        "xreserved.sdv",
        "Invalid",
        "non-zero HEAD reserved byte in a 1.0 file",
        edit(base, b"HEAD", |d| d[62] = 1),
    ));
    let up = |d: &mut Vec<u8>| {
        d[1] = 1;
        d[61] = 3;
    };
    v.push((
        "xup.sdv",
        "Invalid",
        "up value 7 in a 1.1 file (only 0-6 are defined)",
        edit(base, b"HEAD", |d| {
            up(d);
            d[61] = 7;
        }),
    ));
    v.push((
        "xup_reserved.sdv",
        "Invalid",
        "non-zero HEAD reserved byte 63 in a 1.1 file",
        edit(base, b"HEAD", |d| {
            up(d);
            d[63] = 1;
        }),
    ));
    v.push((
        "xup_minor.sdv",
        "Invalid",
        "up axis 3 in HEAD byte 61 of a 1.0 file (a reserved byte there)",
        edit(base, b"HEAD", |d| d[61] = 3),
    ));
    v.push((
        "xhead_length_up.sdv",
        "Invalid",
        "HEAD of 65 bytes in a 1.1 file",
        edit(base, b"HEAD", |d| {
            up(d);
            d.push(0);
        }),
    ));
    v.push((
        "xhead_length.sdv",
        "Invalid",
        "HEAD of 65 bytes in a 1.0 file",
        edit(base, b"HEAD", |d| d.push(0)),
    ));
    v.push((
        "xcell.sdv",
        "Invalid",
        "cell = 0",
        edit(base, b"HEAD", |d| {
            d[40..48].copy_from_slice(&0f64.to_le_bytes())
        }),
    ));
    v.push((
        "xquant_nan.sdv",
        "Invalid",
        "quant_step NaN",
        edit(base, b"HEAD", |d| {
            d[48..56].copy_from_slice(&f64::NAN.to_le_bytes())
        }),
    ));
    v.push((
        "xtop_plane.sdv",
        "Invalid",
        "top_plane 32",
        edit(base, b"HEAD", |d| d[58] = 32),
    ));
    v.push((
        "xmeta_utf8.sdv",
        "Invalid",
        "meta not UTF-8",
        edit(base, b"meta", |d| d[0] = 0xFF),
    ));
    let mut b = base.to_vec();
    b[8..12].copy_from_slice(&(1u32 << 25).to_le_bytes()); // HEAD length 2^25
    v.push((
        "xlength.sdv",
        "Invalid",
        "HEAD length 2^25: a malformed length, not truncation",
        b,
    ));
    v.extend(fail_order(base));
    v
}

/// Must-fail files that pin the order of checks (spec §11.1): several faults, or a fault where
/// two rules could apply.
fn fail_order(base: &[u8]) -> Vec<(&'static str, &'static str, &'static str, Vec<u8>)> {
    let mut v = Vec::new();
    let major2 = edit(base, b"HEAD", |d| d[0] = 2);
    v.push((
        "xmajor_short.sdv",
        "NotSupported",
        "ends inside HEAD after its first data byte, version_major 2: the major is judged on \
         the first byte (step 5), before truncation",
        major2[..8 + 8 + 1].to_vec(),
    ));
    v.push((
        "xshort_head.sdv",
        "Invalid",
        "ends inside HEAD after version_major 1 and the minor byte",
        base[..8 + 8 + 2].to_vec(),
    ));
    let mut b = major2.clone();
    b[8..12].copy_from_slice(&(1u32 << 25).to_le_bytes());
    v.push((
        "xmajor_huge_head.sdv",
        "NotSupported",
        "version_major 2 and HEAD length 2^25: the major before the length limits",
        b,
    ));
    v.push((
        "xhead_empty.sdv",
        "Invalid",
        "HEAD of length 0 (the byte after its tag is the CRC's, no version)",
        edit(base, b"HEAD", |d| d.clear()),
    ));
    v.push((
        "xhead_short_minor.sdv",
        "Invalid",
        "HEAD of 63 bytes in a version 1.2 file: no minor allows fewer than 64",
        edit(base, b"HEAD", |d| {
            d[1] = 2;
            d.truncate(63);
        }),
    ));
    let mut c = split(base);
    let last = c.len() - 1;
    c[last].0 = *b"DaTA";
    v.push((
        "xtag_case.sdv",
        "NotSupported",
        "DATA's tag written DaTA: tags match byte for byte, so an unknown critical chunk",
        join(&c),
    ));
    let mut c = split(base);
    let m = c[find(&c, b"meta")].clone();
    c.insert(find(&c, b"meta"), m);
    v.push(("xmeta_twice.sdv", "Invalid", "meta twice", join(&c)));
    let crc_bad = |mut b: Vec<u8>| {
        b[8 + 8 + 64] ^= 0x10; // HEAD's CRC
        b
    };
    v.push((
        "xmajor_crc.sdv",
        "NotSupported",
        "version_major 2 and a wrong HEAD CRC: the major before the CRC",
        crc_bad(major2.clone()),
    ));
    v.push((
        "xflags_crc.sdv",
        "Invalid",
        "critical flag bit 0 and a wrong HEAD CRC: the CRC before the fields",
        crc_bad(edit(base, b"HEAD", |d| d[2] = 1)),
    ));
    v.push((
        "xflags_reserved.sdv",
        "Invalid",
        "critical flag bit 0 and a non-zero reserved byte in a 1.0 file: reserved bytes first",
        edit(base, b"HEAD", |d| {
            d[2] = 1;
            d[62] = 1;
        }),
    ));
    let huge = |d: &mut Vec<u8>| {
        d[4..8].copy_from_slice(&65536u32.to_le_bytes());
        d[8..12].copy_from_slice(&65536u32.to_le_bytes());
    };
    v.push((
        "xflags_dims.sdv",
        "NotSupported",
        "critical flag bit 0 and dims over 2^31 samples: flags before dims",
        edit(base, b"HEAD", |d| {
            huge(d);
            d[2] = 1;
        }),
    ));
    v.push((
        "xdims_entropy.sdv",
        "TooLarge",
        "dims over 2^31 samples and entropy 2: dims before entropy",
        edit(base, b"HEAD", |d| {
            huge(d);
            d[57] = 2;
        }),
    ));
    v.push((
        "xentropy_steps.sdv",
        "NotSupported",
        "entropy 2 and steps 13 (too many for 16^3): entropy before steps",
        edit(base, b"HEAD", |d| {
            d[56] = 13;
            d[57] = 2;
        }),
    ));
    let mut b = {
        let mut c = split(base);
        c.insert(3, (*b"QUUX", vec![1, 2, 3]));
        join(&c)
    };
    let unknown_at = 8 + split(base)[..3]
        .iter()
        .map(|(_, d)| 12 + d.len())
        .sum::<usize>();
    v.push((
        "xcritical_short.sdv",
        "NotSupported",
        "ends inside an unknown critical chunk: its tag is judged before truncation",
        b[..unknown_at + 9].to_vec(),
    ));
    b[unknown_at + 8 + 3] ^= 1; // QUUX's CRC
    v.push((
        "xcritical_crc.sdv",
        "NotSupported",
        "an unknown critical chunk with a wrong CRC: its tag before its CRC",
        b,
    ));
    let mut b = base.to_vec();
    b.extend(chunk(b"QUUX", &[1, 2, 3]));
    v.push((
        "xcritical_after_data.sdv",
        "Invalid",
        "an unknown critical chunk after DATA: bytes after DATA, not a chunk",
        b,
    ));
    let mut c = split(base);
    let mut h = c[find(&c, b"HEAD")].clone();
    h.1[0] = 2;
    c.insert(2, h);
    v.push((
        "xhead_twice_major.sdv",
        "Invalid",
        "a second HEAD, version_major 2, after BAND: the order before the major",
        join(&c),
    ));
    v
}

/// Writes every vector and `manifest.json` into `dir`.
pub fn generate(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let sphere_vol = field([16, 16, 16], sphere([7.5, 7.2, 7.9], 5.0));
    let valid = valid();
    let base = valid[0].2.clone();
    let torus = valid[1].2.clone();
    let mut entries = Vec::new();
    for (class, list) in [
        ("valid", valid),
        ("accept", accept(&base, &torus, &sphere_vol)),
    ] {
        for (name, what, bytes) in list {
            let (passes, prefixes) = hashes(&bytes);
            let d = Decoder::open(&bytes).unwrap();
            let h = d.header();
            entries.push(json!({
                "file": name, "class": class, "expect": "ok", "source": what,
                "version": format!("{}.{}", h.version_major, h.version_minor),
                "up": UpAxis::to_u8(h.up),
                "dims": h.dims, "steps": h.steps, "entropy": h.entropy,
                "top_plane": h.top_plane, "passes": d.passes().len(),
                "truncated": d.truncated(), "bytes": bytes.len(),
                "pass_hashes": passes, "prefix_hashes": prefixes,
                "level_hashes": level_hashes(&bytes).unwrap(),
            }));
            std::fs::write(dir.join(name), &bytes)?;
        }
    }
    for (name, class, what, bytes) in fail(&base) {
        entries.push(json!({
            "file": name, "class": "fail", "expect": class, "source": what,
            "bytes": bytes.len(),
        }));
        std::fs::write(dir.join(name), &bytes)?;
    }
    let manifest = json!({
        "format": "sdv 1.1 conformance vectors (spec/SDV.md section 14)",
        "up": "the up axis a reader reports (HEAD byte 61, section 5): 0 not recorded, 1 +X, \
               2 +Y, 3 +Z, 4 -X, 5 -Y, 6 -Z",
        "hash": "SHA-256 of the decoded integer volume: the quantised distance samples after the \
                 full inverse transform, before multiplying by quant_step, as little-endian int32, \
                 x fastest (dims[0]*dims[1]*dims[2]*4 bytes)",
        "pass_hashes": "entry k: the hash after decoding the first k passes (k = 0 .. passes)",
        "prefix_hashes": "the hash of the maximal decoding of the first `bytes` payload bytes \
                          (section 13.11); the whole payload present is listed when it extends \
                          past the last listed pass",
        "level_hashes": "entry l-1: the hash at level l = 1 .. steps/3 (section 12.2: the block \
                         e_3l after undoing steps S-1 .. 3l) of the maximal decoding of all the \
                         payload bytes present (section 14.2)",
        "expect": "ok, or the error class a reader must report (section 11)",
        "generator": "cargo run --release --example make_conformance",
        "vectors": entries,
    });
    let mut text = serde_json::to_string_pretty(&manifest).unwrap();
    text.push('\n');
    std::fs::write(dir.join("manifest.json"), text)
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/spec/conformance").to_string());
    generate(Path::new(&dir)).expect("writing the vectors");
    println!("wrote {dir}");
}
