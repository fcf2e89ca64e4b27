//! Tests of the `.sdv` container against spec/SDV.md.

use super::chunk::{crc, FRAMING};
use super::header::*;
use super::*;

fn sample_header() -> Header {
    Header {
        version_major: VERSION_MAJOR,
        version_minor: VERSION_MINOR_BASE,
        dims: [7, 5, 9],
        origin: [-1.5, 0.25, 3.0],
        cell: 0.125,
        quant_step: 1.0 / 1024.0,
        steps: 4,
        entropy: ENTROPY_ARITHMETIC,
        top_plane: 3,
        sign_method: SIGN_WINDING,
        threshold_mode: THRESHOLD_DISTANCE,
        flags: 0,
        up: None,
    }
}

fn sample() -> SdvFile {
    let header = sample_header();
    let layout = header.validate().unwrap();
    let subbands = SubbandEntry::table(&layout, &[0, 1, 2, 3, 4]);
    // Seven of the eight passes of planes 3..0; pass 1 (refinement of the top plane) is empty.
    let ends = [5, 5, 9, 14, 20, 27, 33];
    let passes = ends
        .iter()
        .enumerate()
        .map(|(i, &end)| PassEntry {
            plane: 3 - (i / 2) as u8,
            kind: (i % 2) as u8,
            end,
        })
        .collect();
    SdvFile {
        header,
        subbands,
        passes,
        payload: (0..36u8).map(|i| i.wrapping_mul(37) ^ 0x5A).collect(),
        meta: Some("libsdv 0.1.0 --resolution 64".to_string()),
    }
}

/// The chunks `write` would emit for `f`, to be edited and rebuilt with [`build`].
fn chunks(f: &SdvFile) -> Vec<(ChunkTag, Vec<u8>)> {
    let mut c = vec![
        (HEAD, f.header.encode()),
        (BAND, encode_band(&f.subbands)),
        (PASS, encode_pass(&f.passes)),
    ];
    if let Some(m) = &f.meta {
        c.push((META, m.as_bytes().to_vec()));
    }
    c.push((DATA, f.payload.clone()));
    c
}

fn build(chunks: &[(ChunkTag, Vec<u8>)]) -> Vec<u8> {
    let mut out = SIGNATURE.to_vec();
    for (t, d) in chunks {
        chunk::put(&mut out, *t, d);
    }
    out
}

fn invalid(bytes: &[u8], needle: &str) {
    match read(bytes) {
        Err(Error::Invalid(m)) => {
            let m = m.to_string();
            assert!(m.contains(needle), "{m:?} lacks {needle:?}")
        }
        other => panic!("expected Invalid containing {needle:?}, got {other:?}"),
    }
}

fn not_supported(bytes: &[u8], needle: &str) {
    match read(bytes) {
        Err(Error::NotSupported(m)) => assert!(m.contains(needle), "{m:?} lacks {needle:?}"),
        other => panic!("expected NotSupported containing {needle:?}, got {other:?}"),
    }
}

fn with_header(edit: impl FnOnce(&mut Header)) -> Vec<u8> {
    let mut f = sample();
    edit(&mut f.header);
    write(&f)
}

/// Offset of the first byte of chunk `tag`'s framing in `bytes` written by `write`.
fn chunk_offset(bytes: &[u8], tag: ChunkTag) -> usize {
    let mut pos = SIGNATURE.len();
    loop {
        let len = u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
        if bytes[pos + 4..pos + 8] == tag.0 {
            return pos;
        }
        pos += len + FRAMING;
    }
}

#[test]
fn round_trip() {
    let f = sample();
    f.validate().unwrap();
    let bytes = write(&f);
    let r = read(&bytes).unwrap();
    assert_eq!(r.file, f);
    assert!(!r.truncated);
    assert_eq!(r.payload_total, 36);
    assert_eq!(r.passes_complete, 7);
    assert_eq!(r.payload_offset, bytes.len() - 36 - 4);
    // Without meta, and with no passes at all.
    let mut g = sample();
    g.meta = None;
    g.passes.clear();
    g.payload.clear();
    assert_eq!(read(&write(&g)).unwrap().file, g);
}

#[test]
fn layout_of_the_bytes() {
    let f = sample();
    let b = write(&f);
    assert_eq!(b[..8], [0x8D, b'S', b'D', b'V', 0x0D, 0x0A, 0x1A, 0x0A]);
    assert_eq!(b[8..16], [64, 0, 0, 0, b'H', b'E', b'A', b'D']);
    assert_eq!(b[16..18], [1, 0]); // version 1.0
    assert_eq!(b[20..24], 7u32.to_le_bytes()); // dims[0] at HEAD offset 4
    assert_eq!(b[16 + 56], 4); // steps at HEAD offset 56
    let band = 8 + FRAMING + HEAD_LEN;
    assert_eq!(b[band..band + 8], [5, 0, 0, 0, b'B', b'A', b'N', b'D']);
    // The weights; the low-pass block's last.
    assert_eq!(b[band + 8..band + 13], [0, 1, 2, 3, 4]);
    let pass = band + 8 + 5 * BAND_ENTRY_LEN + 4;
    assert_eq!(b[pass..pass + 8], [28, 0, 0, 0, b'P', b'A', b'S', b'S']);
    // Each entry is the pass's end.
    assert_eq!(b[pass + 8..pass + 12], f.passes[0].end.to_le_bytes());
    let total = 8 + 5 * FRAMING + HEAD_LEN + 5 + 7 * 4 + f.meta.unwrap().len() + 36;
    assert_eq!(b.len(), total);
}

#[test]
fn write_is_deterministic() {
    let f = sample();
    let a = write(&f);
    assert_eq!(a, write(&f.clone()));
    assert_eq!(write(&read(&a).unwrap().file), a);
}

#[test]
fn every_prefix_is_truncated_or_short() {
    let f = sample();
    let bytes = write(&f);
    let off = read(&bytes).unwrap().payload_offset;
    for n in 0..=bytes.len() {
        let prefix = &bytes[..n];
        if n < off {
            let e = read(prefix).err();
            let Some(Error::Truncated { have, need, .. }) = e else {
                panic!("prefix {n}: {e:?}");
            };
            let m = e.as_ref().map(|e| e.to_string()).unwrap_or_default();
            assert!(m.contains("shorter than its header"), "prefix {n}: {m}");
            assert!(
                m.contains(&format!("at least {need} bytes")),
                "prefix {n}: {m}"
            );
            assert_eq!(have, n, "prefix {n}");
            assert!(
                need > n && need <= off,
                "prefix {n}: need {need}, header {off}"
            );
        } else {
            let r = read(prefix).unwrap_or_else(|e| panic!("prefix {n}: {e}"));
            let have = (n - off).min(36);
            assert_eq!(r.truncated, n < bytes.len(), "prefix {n}");
            assert_eq!(r.file.payload, f.payload[..have], "prefix {n}");
            assert_eq!(r.payload_total, 36);
            let done = f.passes.iter().filter(|p| p.end as usize <= have).count();
            assert_eq!(r.passes_complete, done, "prefix {n}");
        }
    }
    // Only DATA's CRC is missing: the payload is whole but the file still counts as truncated.
    let r = read(&bytes[..bytes.len() - 2]).unwrap();
    assert!(r.truncated);
    assert_eq!(r.passes_complete, 7);
    assert_eq!(r.file.payload, f.payload);
}

#[test]
fn bad_signature() {
    let mut b = write(&sample());
    b[0] = 0x89;
    invalid(&b, "signature");
    let mut b = write(&sample());
    b[4] = b'\n'; // CR LF translated to LF LF
    invalid(&b, "signature");
    invalid(b"SDV", "signature");
}

#[test]
fn versions() {
    not_supported(&with_header(|h| h.version_major = 2), "version_major 2");
    not_supported(&with_header(|h| h.version_major = 0), "version_major 0");
    // A newer minor is read, and its longer HEAD and non-zero reserved bytes are ignored.
    let f = sample();
    let mut c = chunks(&f);
    c[0].1[1] = 7;
    c[0].1[62] = 1;
    c[0].1.extend_from_slice(&[9; 16]);
    let r = read(&build(&c)).unwrap();
    assert_eq!(r.file.header.version_minor, 7);
    assert_eq!(r.file.payload, f.payload);
    // In 1.0 the HEAD is exactly 64 bytes and its reserved bytes are zero.
    let mut c = chunks(&f);
    c[0].1.push(0);
    invalid(
        &build(&c),
        "data length 65, but the chunk allows exactly 64",
    );
    let mut c = chunks(&f);
    c[0].1[63] = 1;
    invalid(&build(&c), "reserved");
}

#[test]
fn header_fields() {
    invalid(
        &with_header(|h| h.dims[1] = 0),
        "dims[1] is 0: must be at least 1 (spec §5)",
    );
    match read(&with_header(|h| h.dims = [u32::MAX; 3])) {
        Err(Error::TooLarge(m)) => assert!(m.contains("dims"), "{m}"),
        other => panic!("{other:?}"),
    }
    match read(&with_header(|h| h.dims = [65536, 32769, 1])) {
        Err(Error::TooLarge(m)) => assert!(m.contains("dims"), "{m}"),
        other => panic!("{other:?}"),
    }
    invalid(&with_header(|h| h.cell = 0.0), "cell");
    invalid(&with_header(|h| h.cell = -1.0), "cell");
    invalid(&with_header(|h| h.cell = f64::NAN), "cell");
    invalid(&with_header(|h| h.quant_step = f64::INFINITY), "quant_step");
    invalid(&with_header(|h| h.quant_step = 0.0), "quant_step");
    invalid(&with_header(|h| h.origin[2] = f64::NAN), "origin[2]");
    invalid(&with_header(|h| h.top_plane = 32), "top_plane");
    invalid(
        &with_header(|h| {
            h.dims = [4, 4, 4];
            h.steps = 9;
        }),
        "steps",
    );
    not_supported(&with_header(|h| h.entropy = 2), "entropy");
    not_supported(&with_header(|h| h.flags = 1), "flags");
    // Ignorable flag bits and unknown informational codes are accepted.
    let b = with_header(|h| {
        h.flags = 0x8000;
        h.sign_method = 200;
    });
    assert_eq!(read(&b).unwrap().file.header.flags, 0x8000);
}

#[test]
fn subband_table() {
    let bad = |edit: &dyn Fn(&mut Vec<SubbandEntry>), needle: &str| {
        let mut f = sample();
        edit(&mut f.subbands);
        match f.validate() {
            Err(Error::Invalid(m)) => assert!(m.to_string().contains(needle), "{m}"),
            other => panic!("{other:?}"),
        }
        f
    };
    // BAND stores only weights: a table that differs from the layout cannot be written, and
    // is refused before writing.
    let f = bad(&|s| s[1].axis = 0, "axis");
    assert_eq!(read(&write(&f)).unwrap().file.subbands, sample().subbands);
    bad(&|s| s[4].axis = 2, "axis");
    bad(&|s| s[2].start[2] += 1, "tile");
    bad(&|s| s[4].size[0] -= 1, "tile");
    let f = bad(&|s| s[3].weight = 32, "weight");
    invalid(&write(&f), "BAND entry 3 weight is 32");
    // A count that does not match steps is caught by the BAND length.
    let f = bad(&|s| s.truncate(4), "entries");
    invalid(&write(&f), "steps = 4 needs 5 weights");
}

#[test]
fn pass_index() {
    let bad = |edit: &dyn Fn(&mut SdvFile), needle: &str| {
        let mut f = sample();
        edit(&mut f);
        invalid(&write(&f), needle);
    };
    bad(
        &|f| f.passes[3].end = 4,
        "entry 3 end is 4: must not be before",
    );
    bad(&|f| f.passes[6].end = 37, "beyond the DATA length 36");
    // PASS stores only ends: entry i is pass i of the sequence, and an in-memory index out of
    // sequence is refused before writing.
    let seq = |edit: &dyn Fn(&mut SdvFile), needle: &str| {
        let mut f = sample();
        edit(&mut f);
        match f.validate() {
            Err(Error::Invalid(m)) => assert!(m.to_string().contains(needle), "{m}"),
            other => panic!("{other:?}"),
        }
    };
    seq(&|f| f.passes[0].plane = 2, "PASS entry 0 is plane 2");
    seq(&|f| f.passes[2].plane = 3, "PASS entry 2 is plane 3");
    seq(&|f| f.passes[1].kind = 0, "kind");
    assert_eq!(
        read(&write(&sample())).unwrap().file.passes,
        sample().passes
    );
    bad(
        &|f| {
            f.passes.push(PassEntry {
                plane: 0,
                kind: 1,
                end: 36,
            });
            f.passes.push(PassEntry {
                plane: 0,
                kind: 0,
                end: 36,
            });
        },
        "data length 36, but the chunk allows a multiple of 4, at most 32",
    );
}

#[test]
fn crc_errors_name_the_chunk() {
    let f = sample();
    let good = write(&f);
    for tag in [HEAD, BAND, PASS, META, DATA] {
        let mut b = good.clone();
        let at = chunk_offset(&b, tag);
        b[at + 9] ^= 0x40; // a data byte (or, for DATA, a payload byte)
        invalid(&b, &format!("{tag} chunk at byte {at}: CRC mismatch"));
    }
    // A wrong stored CRC on DATA itself.
    let mut b = good.clone();
    let n = b.len();
    b[n - 1] ^= 1;
    invalid(&b, "DATA chunk");
}

#[test]
fn chunk_lengths() {
    let good = write(&sample());
    // A length far beyond the file is malformed, not truncation.
    for tag in [HEAD, BAND, PASS, META] {
        let mut b = good.clone();
        let at = chunk_offset(&b, tag);
        b[at..at + 4].copy_from_slice(&0xFFFF_FF00u32.to_le_bytes());
        invalid(&b, &format!("{tag} chunk at byte {at}"));
        invalid(&b, "data length");
    }
    // A plausible ancillary length that runs past the end reads as a short prefix.
    let mut c = chunks(&sample());
    c.insert(3, (ChunkTag(*b"thmb"), vec![1; 100]));
    let b = build(&c);
    let at = chunk_offset(&b, ChunkTag(*b"thmb"));
    match read(&b[..at + 50]) {
        Err(e @ Error::Truncated { .. }) => {
            assert!(e.to_string().contains("shorter than its header"), "{e}")
        }
        other => panic!("expected Truncated, got {other:?}"),
    }
    // A 32 MiB ancillary chunk is over the limit.
    let mut b = good.clone();
    let at = chunk_offset(&b, META);
    b[at..at + 4].copy_from_slice(&(1u32 << 25).to_le_bytes());
    invalid(&b, "allows at most 16777216 bytes");
    // DATA may declare more than is present: that is truncation, and nothing is reserved for it.
    let mut b = good.clone();
    let at = chunk_offset(&b, DATA);
    b[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let r = read(&b).unwrap();
    assert!(r.truncated);
    assert_eq!(r.payload_total, u32::MAX as usize);
    assert_eq!(r.file.payload.len(), 36 + 4); // the old CRC now reads as payload
    assert_eq!(r.passes_complete, 7);
}

#[test]
fn chunk_order() {
    let f = sample();
    let c = chunks(&f);
    let (head, band, pass, meta, data) = (&c[0], &c[1], &c[2], &c[3], &c[4]);
    let order =
        |list: &[&(ChunkTag, Vec<u8>)]| build(&list.iter().map(|&x| x.clone()).collect::<Vec<_>>());
    invalid(
        &order(&[band, head, pass, data]),
        "first chunk must be HEAD",
    );
    invalid(
        &order(&[meta, head, band, pass, data]),
        "first chunk must be HEAD",
    );
    invalid(
        &order(&[head, pass, band, data]),
        "PASS must come after BAND",
    );
    invalid(&order(&[head, band, pass, band, data]), "duplicate BAND");
    invalid(&order(&[head, band, band, pass, data]), "duplicate BAND");
    invalid(&order(&[head, head, band, pass, data]), "duplicate HEAD");
    invalid(&order(&[head, band, pass, pass, data]), "duplicate PASS");
    invalid(
        &order(&[head, band, meta, pass, meta, data]),
        "duplicate meta",
    );
    invalid(&order(&[head, band, data]), "DATA must come after");
    let mut b = order(&[head, band, pass, data]);
    b.extend_from_slice(&[0; 3]);
    invalid(&b, "3 bytes after the DATA chunk");
    // meta may sit anywhere between HEAD and DATA.
    let r = read(&order(&[head, meta, band, pass, data])).unwrap();
    assert_eq!(r.file, f);
}

#[test]
fn unknown_chunks() {
    let f = sample();
    let mut c = chunks(&f);
    c.insert(2, (ChunkTag(*b"ziPs"), vec![7; 33]));
    c.insert(1, (ChunkTag(*b"xtra"), Vec::new()));
    let r = read(&build(&c)).unwrap();
    assert_eq!(r.file, f);
    let mut c = chunks(&f);
    c.insert(3, (ChunkTag(*b"Zipx"), vec![1, 2, 3]));
    not_supported(&build(&c), "Zipx chunk at byte");
    let mut c = chunks(&f);
    c.insert(3, (ChunkTag(*b"ab1c"), Vec::new()));
    invalid(&build(&c), "not four ASCII letters");
    let mut c = chunks(&f);
    c[3].1 = vec![0xFF, 0xFE];
    invalid(&build(&c), "not UTF-8");
}

#[test]
fn crc_covers_tag_and_data() {
    let b = write(&sample());
    let at = chunk_offset(&b, PASS);
    let len = 7 * PASS_ENTRY_LEN;
    let stored = u32::from_le_bytes(b[at + 8 + len..at + 12 + len].try_into().unwrap());
    assert_eq!(stored, crc(PASS, &b[at + 8..at + 8 + len]));
}

#[test]
fn head_offsets_match_the_spec_table() {
    let h = Header {
        version_major: 1,
        version_minor: 2,
        dims: [0x0403_0201, 0x0807_0605, 0x0C0B_0A09],
        origin: [1.0, 2.0, 3.0],
        cell: 4.0,
        quant_step: 5.0,
        steps: 0xA1,
        entropy: 0xA2,
        top_plane: 0xA3,
        sign_method: 0xA4,
        threshold_mode: 0xA5,
        flags: 0xBBAA,
        up: Some(UpAxis::NegX),
    };
    let b = h.encode();
    assert_eq!(b.len(), HEAD_LEN);
    assert_eq!(b[..4], [1, 2, 0xAA, 0xBB]);
    assert_eq!(b[4..16], [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
    for (i, v) in [1.0f64, 2.0, 3.0, 4.0, 5.0].iter().enumerate() {
        assert_eq!(b[16 + 8 * i..24 + 8 * i], v.to_le_bytes());
    }
    assert_eq!(b[56..64], [0xA1, 0xA2, 0xA3, 0xA4, 0xA5, 4, 0, 0]);
    assert_eq!(Header::decode(&b).unwrap(), h);
}

#[test]
fn spec_example_layout() {
    // spec/SDV.md §12.1, dims (7, 5, 9) and 4 steps.
    let t = SubbandEntry::table(&Layout::new([7, 5, 9], 4).unwrap(), &[]);
    let rows: Vec<_> = t.iter().map(|e| (e.axis, e.start, e.size)).collect();
    assert_eq!(
        rows,
        [
            (0, [4, 0, 0], [3, 5, 9]),
            (1, [0, 3, 0], [4, 2, 9]),
            (2, [0, 0, 5], [4, 3, 4]),
            (0, [2, 0, 0], [2, 3, 5]),
            (LOWPASS_AXIS, [0, 0, 0], [2, 3, 5]),
        ]
    );
}

#[test]
fn mutations_never_panic_and_agree_with_validate() {
    let f = sample();
    let check = |bytes: &[u8]| {
        if let Ok(r) = read(bytes) {
            assert!(r.file.payload.len() <= r.payload_total);
            assert!(r.passes_complete <= r.file.passes.len());
            if !r.truncated {
                r.file.validate().unwrap();
            }
        }
    };
    // Raw byte damage anywhere (mostly caught by the CRCs).
    let good = write(&f);
    for i in 0..good.len() {
        for x in [0x01, 0x80, 0xFF] {
            let mut b = good.clone();
            b[i] ^= x;
            check(&b);
        }
    }
    // Damage inside chunk data with the CRC recomputed, so the field checks must catch it.
    let base = chunks(&f);
    let mut accepted = 0;
    for c in 0..base.len() {
        for i in 0..base[c].1.len() {
            for x in [0x01, 0x80, 0xFF] {
                let mut m = base.clone();
                m[c].1[i] ^= x;
                let b = build(&m);
                check(&b);
                accepted += read(&b).is_ok() as usize;
            }
        }
    }
    // Weights, informational codes, origin bits, meta text and payload bytes may change freely.
    assert!(accepted > 0);
}

#[test]
fn up_axis_byte() {
    // 1.1 records the up axis in HEAD byte 61 (spec §5); 0 is "not recorded".
    for up in UpAxis::ALL {
        let b = with_header(|h| {
            h.version_minor = VERSION_MINOR_UP;
            h.up = Some(up);
        });
        let r = read(&b).unwrap();
        assert_eq!(r.file.header.up, Some(up));
        assert_eq!(UpAxis::from_u8(up as u8).unwrap(), Some(up));
        assert_eq!(UpAxis::parse(up.name()).unwrap(), up);
    }
    assert_eq!(UpAxis::from_u8(0).unwrap(), None);
    assert!(UpAxis::from_u8(7).is_err());
    assert!(UpAxis::parse("w").is_err());
    assert_eq!(UpAxis::parse("Z").unwrap(), UpAxis::PosZ);
    let r = read(&with_header(|h| h.version_minor = VERSION_MINOR_UP)).unwrap();
    assert_eq!(r.file.header.up, None);
    // A value 1.1 does not define is Invalid in a 1.1 file, and so is a non-zero byte 62.
    let f = sample();
    let mut c = chunks(&f);
    c[0].1[1] = VERSION_MINOR_UP;
    c[0].1[61] = 7;
    invalid(&build(&c), "HEAD up (byte 61) is 7: must be");
    let mut c = chunks(&f);
    c[0].1[1] = VERSION_MINOR_UP;
    c[0].1[62] = 1;
    invalid(&build(&c), "reserved bytes 62..64");
    // In 1.0 byte 61 is reserved.
    let mut c = chunks(&f);
    c[0].1[61] = 3;
    invalid(&build(&c), "reserved bytes 61..64");
    // A newer minor: a known value is read, an unknown one is "not recorded".
    let mut c = chunks(&f);
    c[0].1[1] = VERSION_MINOR + 1;
    c[0].1[61] = 3;
    assert_eq!(read(&build(&c)).unwrap().file.header.up, Some(UpAxis::PosZ));
    c[0].1[61] = 200;
    assert_eq!(read(&build(&c)).unwrap().file.header.up, None);
    // A header with an up axis but version 1.0 is refused by a writer's validation.
    let mut h = sample_header();
    h.up = Some(UpAxis::PosZ);
    assert!(h.validate().is_err());
}

#[test]
fn rotations_to_y_up_are_proper() {
    for up in UpAxis::ALL {
        let r = up.rotation_to_y_up();
        let v = up.vector();
        let m: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| r[i][j] * v[j]).sum())
            .collect();
        assert_eq!(m, vec![0.0, 1.0, 0.0], "{up}");
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert_eq!(det, 1.0, "{up}");
    }
}

/// The [`FormatError`] `read` gives for `bytes`, which must be an Invalid format error.
fn format_error(bytes: &[u8]) -> FormatError {
    match read(bytes) {
        Err(e) => match e.format_error() {
            Some(f) => f.clone(),
            None => panic!("expected a format error, got {e:?}"),
        },
        Ok(_) => panic!("expected a format error, the file reads"),
    }
}

#[test]
fn a_crc_mismatch_is_typed() {
    let good = write(&sample());
    let at = chunk_offset(&good, BAND);
    let mut b = good.clone();
    b[at + 8] ^= 0x01; // the first weight
    let len = 5;
    let stored = u32::from_le_bytes(b[at + 8 + len..at + 12 + len].try_into().unwrap());
    let computed = crc(BAND, &b[at + 8..at + 8 + len]);
    assert_ne!(stored, computed);
    let e = format_error(&b);
    assert_eq!(
        e,
        FormatError::Crc {
            tag: BAND,
            at,
            stored,
            computed
        }
    );
    assert_eq!(e.class(), crate::error::Class::Invalid);
    assert!(e.to_string().contains("spec §4.1)"), "{e}");
    // DATA's own CRC.
    let mut b = good.clone();
    let n = b.len();
    b[n - 1] ^= 0x80;
    let FormatError::Crc { tag, at, .. } = format_error(&b) else {
        panic!("{:?}", format_error(&b));
    };
    assert_eq!((tag, at), (DATA, chunk_offset(&good, DATA)));
}

#[test]
fn a_wrong_chunk_order_is_typed() {
    let c = chunks(&sample());
    let (head, band, pass, data) = (&c[0], &c[1], &c[2], &c[4]);
    let build_of =
        |list: &[&(ChunkTag, Vec<u8>)]| build(&list.iter().map(|&x| x.clone()).collect::<Vec<_>>());
    let b = build_of(&[head, pass, band, data]);
    assert_eq!(
        format_error(&b),
        FormatError::ChunkOrder {
            tag: PASS,
            at: chunk_offset(&b, PASS),
            problem: Order::TooEarly
        }
    );
    let b = build_of(&[band, head, pass, data]);
    assert_eq!(
        format_error(&b),
        FormatError::ChunkOrder {
            tag: BAND,
            at: 8,
            problem: Order::NotFirst
        }
    );
    let b = build_of(&[head, band, band, pass, data]);
    let second = chunk_offset(&b, BAND) + FRAMING + band.1.len();
    assert_eq!(
        format_error(&b),
        FormatError::ChunkOrder {
            tag: BAND,
            at: second,
            problem: Order::Duplicate
        }
    );
    let b = build_of(&[head, band, data]);
    let FormatError::ChunkOrder { tag, problem, .. } = format_error(&b) else {
        panic!()
    };
    assert_eq!((tag, problem), (DATA, Order::TooEarly));
}

#[test]
fn lengths_and_fields_are_typed() {
    let mut c = chunks(&sample());
    c[0].1.push(0);
    let b = build(&c);
    assert_eq!(
        format_error(&b),
        FormatError::ChunkLength {
            tag: HEAD,
            at: 8,
            len: 65,
            allowed: Lengths::Exact(HEAD_LEN),
            minor: 0,
            steps: 0,
            top_plane: 0
        }
    );
    match format_error(&with_header(|h| h.dims[2] = 0)) {
        FormatError::Field {
            chunk,
            field,
            value,
            section,
            ..
        } => assert_eq!(
            (chunk, &*field, &*value, section),
            (HEAD, "dims[2]", "0", "5")
        ),
        e => panic!("{e:?}"),
    }
    // A version 1.1 file's up byte above 6 names the field and the value.
    let mut c = chunks(&sample());
    c[0].1[1] = VERSION_MINOR_UP;
    c[0].1[UP_OFFSET] = 9;
    match format_error(&build(&c)) {
        FormatError::Field {
            chunk,
            field,
            value,
            ..
        } => {
            assert_eq!(chunk, HEAD);
            assert!(field.starts_with("up"), "{field}");
            assert_eq!(value, "9");
        }
        e => panic!("{e:?}"),
    }
    // Classes other than Invalid keep their class.
    let e = read(&with_header(|h| h.version_major = 3)).unwrap_err();
    assert_eq!(e.class(), crate::error::Class::NotSupported);
    assert!(e.format_error().is_none());
    let e = read(&with_header(|h| h.dims = [u32::MAX; 3])).unwrap_err();
    assert_eq!(e.class(), crate::error::Class::TooLarge);
    let e = read(&with_header(|h| h.dims[0] = 0)).unwrap_err();
    assert_eq!(e.class(), crate::error::Class::Invalid);
}

#[test]
fn informational_enumerations_keep_every_byte() {
    for v in 0..=255u8 {
        let s = SignMethod::from_u8(v);
        assert_eq!(s.to_u8(), v);
        assert_eq!(
            matches!(s, SignMethod::Other(_)),
            !matches!(v, 0..=3 | 255),
            "{v}"
        );
        let t = ThresholdMethod::from_u8(v);
        assert_eq!(t.to_u8(), v);
        assert_eq!(matches!(t, ThresholdMethod::Other(_)), v > 2, "{v}");
    }
    assert_eq!(SignMethod::from_u8(SIGN_WINDING), SignMethod::Winding);
    assert_eq!(SignMethod::from_u8(SIGN_SCALAR), SignMethod::Scalar);
    assert_eq!(
        ThresholdMethod::from_u8(THRESHOLD_SUPPORT),
        ThresholdMethod::Support
    );
    // An unknown informational value reads (spec §5: a reader accepts any value) and is kept.
    let b = with_header(|h| {
        h.sign_method = 200;
        h.threshold_mode = 77;
    });
    let h = read(&b).unwrap().file.header;
    assert_eq!(h.sign(), SignMethod::Other(200));
    assert_eq!(h.threshold(), ThresholdMethod::Other(77));
    assert_eq!(sample_header().sign(), SignMethod::Winding);
    assert_eq!(sample_header().threshold(), ThresholdMethod::Distance);
}

#[test]
fn head_version_is_read_only_inside_the_chunk() {
    // A zero-length HEAD has no version byte: the byte after its tag is the CRC's (spec §11.1,
    // step 5), so the file is Invalid for its length, not NotSupported for a "major" read there.
    let mut c = chunks(&sample());
    c[0].1.clear();
    let b = build(&c);
    assert_ne!(
        b[16], VERSION_MAJOR,
        "the test needs a CRC byte that is no major version"
    );
    assert_eq!(
        format_error(&b),
        FormatError::ChunkLength {
            tag: HEAD,
            at: 8,
            len: 0,
            allowed: Lengths::Range {
                min: HEAD_LEN,
                max: header::HEAD_MAX_LEN
            },
            minor: 0,
            steps: 0,
            top_plane: 0
        }
    );
    assert!(read(&b).unwrap_err().to_string().contains("any version"));
    // One byte of HEAD data is a major version; another major is NotSupported (§10), and a
    // major 1 with a 1-byte HEAD is Invalid for its length.
    for (major, class) in [
        (2, crate::error::Class::NotSupported),
        (1, crate::error::Class::Invalid),
    ] {
        let mut c = chunks(&sample());
        c[0].1.truncate(1);
        c[0].1[0] = major;
        assert_eq!(
            read(&build(&c)).unwrap_err().class(),
            class,
            "major {major}"
        );
    }
    // A newer minor's HEAD is at least 64 bytes too (§5).
    let mut c = chunks(&sample());
    c[0].1[1] = VERSION_MINOR + 1;
    c[0].1.truncate(HEAD_LEN - 1);
    let FormatError::ChunkLength { allowed, .. } = format_error(&build(&c)) else {
        panic!()
    };
    assert_eq!(
        allowed,
        Lengths::Range {
            min: HEAD_LEN,
            max: header::HEAD_MAX_LEN
        }
    );
}
