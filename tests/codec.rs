//! The progressive codec end to end (paper V and VI): exact full decode, every prefix
//! decodes, quality grows with the bytes, determinism, size limits, bad files.

use libsdv::internals::codec::transform;
use libsdv::metric::{compare, CompareOptions};
use libsdv::surface::{extract_mesh, try_extract_mesh_placed, Placement};
use libsdv::Entropy;
use libsdv::Error;
use libsdv::Sizing;
use libsdv::{
    encode_mesh, encode_mesh_with, Budget, Decoder, Depth, EncodeOptions, Reconstruction,
    Weighting, FLOOR_TOLERANCE_DB,
};
use libsdv::{mesh_distance, DistanceOptions, Signing};
use libsdv::{Grid, Mesh};
use libsdv::{Progress, Reporter, Stage};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

fn data(name: &str) -> Mesh {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    libsdv::mesh::read(&path).unwrap()
}

fn options(res: usize) -> EncodeOptions {
    EncodeOptions {
        sizing: Sizing::Resolution(res),
        ..EncodeOptions::default()
    }
}

#[test]
fn full_decode_reproduces_the_thresholded_coefficients() {
    let mesh = data("eight_cgal.off");
    let opts = options(40);
    let (bytes, report) = encode_mesh(&mesh, &opts).unwrap();
    let dec = Decoder::open(&bytes).unwrap();
    let (lo, hi) = mesh.bounds().unwrap();
    let grid = Grid::around(lo, hi, opts.sizing).unwrap();
    let (vol, _) = mesh_distance(&mesh, &grid, &DistanceOptions::default()).unwrap();
    let (want, _) = transform(&vol, dec.layout(), opts.quant * grid.h, opts.threshold);
    let got = dec.decode_coefficients(Budget::All).unwrap();
    assert!(got.complete);
    assert_eq!(got.coeffs, want);
    assert_eq!(report.passes, report.passes_total);
    assert!(report.threshold.kept < report.threshold.total);
}

#[test]
fn encoding_twice_gives_identical_bytes() {
    let mesh = data("bunny_npm.ply");
    let a = encode_mesh(&mesh, &options(48)).unwrap().0;
    let b = encode_mesh(&mesh, &options(48)).unwrap().0;
    assert_eq!(a, b);
}

/// Every prefix (at a stride) decodes, and the surface error falls as passes arrive. Once the
/// surface has its shape (above 30 dB; before that the first few hundred bytes can move a
/// blob either way), every pass boundary is within 5 % of the best error so far: the 5 % covers
/// the metric's sampling noise and the jitter at the grid's floor, where the last passes only
/// move vertices by fractions of a quantisation step. The full file is near the remesh floor.
/// This holds for the spec's midpoint reconstruction (§13.8); the smooth estimate of §13.8a
/// changes between passes that leave its bounds alone, so it is not monotone (see
/// `estimates_are_exact_for_whole_files_and_differ_for_prefixes`).
#[test]
fn every_prefix_decodes_and_error_falls_at_pass_boundaries() {
    let mesh = data("bunny_npm.ply");
    let (bytes, _) = encode_mesh(&mesh, &options(64)).unwrap();
    let dec = Decoder::open(&bytes).unwrap();
    let start = dec.payload_offset();
    let mut n = start;
    while n <= bytes.len() {
        let d = Decoder::open(&bytes[..n]).unwrap();
        let out = d.decode(Budget::All, 0).unwrap();
        assert!(out.bytes_used <= n);
        assert_eq!(out.volume.data.len(), out.volume.grid.len());
        n += 97;
    }
    let metric = CompareOptions {
        samples: 20_000,
        seed: 1,
    };
    let mut best = f64::INFINITY;
    let mut seen = 0;
    for k in 0..=dec.passes().len() {
        let out = dec
            .decode_with(Budget::Passes(k), 0, Reconstruction::Midpoint)
            .unwrap();
        let m = extract_mesh(&out.volume);
        if m.triangles.is_empty() {
            continue;
        }
        let c = compare(&mesh, &m, &metric).unwrap();
        if c.psnr > 30.0 {
            assert!(c.rms <= best * 1.05, "pass {k}: {} after {best}", c.rms);
            seen += 1;
        }
        best = best.min(c.rms);
    }
    assert!(seen > 5);
    assert!(best < 1e-3, "full file rms {best}");
}

/// The smooth estimate (spec §13.8a) leaves a whole file exactly as the midpoints do, and
/// changes a prefix's volume (at every level it decodes to).
#[test]
fn estimates_are_exact_for_whole_files_and_differ_for_prefixes() {
    let mesh = data("bunny_npm.ply");
    let (bytes, _) = encode_mesh(&mesh, &options(48)).unwrap();
    let dec = Decoder::open(&bytes).unwrap();
    let both = |b: Budget, level: usize| {
        let e = dec
            .decode_with(b, level, Reconstruction::Estimated)
            .unwrap();
        let m = dec.decode_with(b, level, Reconstruction::Midpoint).unwrap();
        assert_eq!(e.bytes_used, m.bytes_used);
        (e.volume.data, m.volume.data)
    };
    for level in 0..=dec.levels() {
        let (e, m) = both(Budget::All, level);
        assert_eq!(e, m, "whole file, level {level}");
    }
    let half = dec.passes().len() / 2;
    let (e, m) = both(Budget::Passes(half), 0);
    assert_ne!(e, m, "{half} passes");
    let (e, m) = both(Budget::Passes(half), 1);
    assert_ne!(e, m, "{half} passes, level 1");
    assert_eq!(
        dec.decode(Budget::Passes(half), 0).unwrap().volume.data,
        both(Budget::Passes(half), 0).0
    );
}

/// Chord compensation (DESIGN.md, "Marching cubes") brings the whole file's surface closer to
/// the original than vertices on their edges' cubic crossings, with the same triangles (the
/// bunny at 64: 66.7 against 68.4 dB).
#[test]
fn compensated_surfaces_are_closer_to_the_original() {
    let mesh = data("bunny_npm.ply");
    let (bytes, _) = encode_mesh(&mesh, &options(64)).unwrap();
    let vol = Decoder::open(&bytes)
        .unwrap()
        .decode(Budget::All, 0)
        .unwrap()
        .volume;
    let on = try_extract_mesh_placed(&vol, 0.0, Placement::Cubic).unwrap();
    let moved = try_extract_mesh_placed(&vol, 0.0, Placement::Compensated).unwrap();
    assert_eq!(on.triangles, moved.triangles);
    assert_eq!(extract_mesh(&vol), moved);
    let metric = CompareOptions {
        samples: 20_000,
        seed: 1,
    };
    let a = compare(&mesh, &on, &metric).unwrap().psnr;
    let b = compare(&mesh, &moved, &metric).unwrap().psnr;
    assert!(b > a + 0.8, "{a} dB on the edges, {b} dB compensated");
}

#[test]
fn size_limit_is_respected_and_prefix_of_full() {
    let mesh = data("bunny_npm.ply");
    let (full, _) = encode_mesh(&mesh, &options(64)).unwrap();
    let mut o = options(64);
    o.max_bytes = Some(3000);
    let (cut, report) = encode_mesh(&mesh, &o).unwrap();
    // Exactly the size asked for: the pass index lists only the passes the cut completes,
    // and the payload fills what that leaves.
    assert!(full.len() > 3000);
    assert_eq!(cut.len(), 3000);
    assert!(report.passes < report.passes_total);
    let a = Decoder::open(&cut).unwrap().decode(Budget::All, 0).unwrap();
    assert!(!a.complete);
    let b = Decoder::open(&full)
        .unwrap()
        .decode(Budget::Passes(report.passes), 0)
        .unwrap();
    // The cut file decodes at least everything its complete passes hold.
    assert!(a.passes_complete >= b.passes_complete);
    o.max_bytes = Some(100);
    let err = encode_mesh(&mesh, &o).unwrap_err().to_string();
    assert!(err.contains("headers"), "{err}");
}

#[test]
fn coarser_levels_decode_to_coarser_grids() {
    let mesh = data("bunny_npm.ply");
    let (bytes, _) = encode_mesh(&mesh, &options(64)).unwrap();
    let dec = Decoder::open(&bytes).unwrap();
    assert!(dec.levels() >= 2);
    let full = dec.decode(Budget::All, 0).unwrap();
    let one = dec.decode(Budget::All, 1).unwrap();
    assert_eq!(one.volume.grid.h, 2.0 * full.volume.grid.h);
    assert_eq!(
        one.volume.grid.dims,
        full.volume.grid.dims.map(|n| n.div_ceil(2))
    );
    let m = extract_mesh(&one.volume);
    let c = compare(&mesh, &m, &CompareOptions::default()).unwrap();
    assert!(c.psnr > 45.0, "level 1: {} dB", c.psnr);
    assert!(dec.decode(Budget::All, dec.levels() + 1).is_err());
}

#[test]
fn arithmetic_beats_raw_deflate() {
    let mesh = data("bunny_npm.ply");
    let a = encode_mesh(&mesh, &options(64)).unwrap().0;
    let mut o = options(64);
    o.entropy = Entropy::RawDeflate;
    let r = encode_mesh(&mesh, &o).unwrap().0;
    let (da, dr) = (Decoder::open(&a).unwrap(), Decoder::open(&r).unwrap());
    assert_eq!(da.passes().len(), dr.passes().len());
    // The same decisions: both full decodes give the same volume.
    assert_eq!(
        da.decode(Budget::All, 0).unwrap().volume,
        dr.decode(Budget::All, 0).unwrap().volume
    );
    assert!(a.len() < r.len(), "{} vs {}", a.len(), r.len());
}

#[test]
fn bad_files_give_clear_errors() {
    let mesh = data("eight_cgal.off");
    let (bytes, _) = encode_mesh(&mesh, &options(32)).unwrap();
    let err = |b: &[u8]| Decoder::open(b).unwrap_err().to_string();
    assert!(err(b"ply\nformat ascii 1.0\n").contains("signature"));
    assert!(err(&bytes[..20]).contains("bytes"));
    let mut bad = bytes.clone();
    bad[20] ^= 0x40; // inside HEAD
    assert!(err(&bad).to_lowercase().contains("crc"), "{}", err(&bad));
    let dec = Decoder::open(&bytes).unwrap();
    let e = dec
        .decode(Budget::Bytes(dec.payload_offset() - 1), 0)
        .unwrap_err();
    assert!(e.to_string().contains("headers"));
}

/// Surface weighting (paper VIII) sends the coarse subbands' bits first: at a mid-size budget
/// the surface is better than with plain SPIHT order.
#[test]
fn surface_weighting_beats_plain_order_at_mid_rates() {
    let mesh = data("bunny_npm.ply");
    let metric = CompareOptions {
        samples: 50_000,
        seed: 3,
    };
    let psnr = |weighting: Weighting| {
        let mut o = options(64);
        o.weighting = weighting;
        let (bytes, _) = encode_mesh(&mesh, &o).unwrap();
        let d = Decoder::open(&bytes)
            .unwrap()
            .decode(Budget::Bytes(5000), 0)
            .unwrap();
        compare(&mesh, &extract_mesh(&d.volume), &metric)
            .unwrap()
            .psnr
    };
    let (w, n) = (psnr(Weighting::Surface), psnr(Weighting::None));
    assert!(w > n + 1.0, "weighted {w:.2} dB, plain {n:.2} dB");
}

/// Rate control by error: the file is cut where the encoder's own measurement crosses the
/// target, so the whole file reaches it and is smaller than the complete coding.
#[test]
fn psnr_target_gives_the_shortest_file_that_reaches_it() {
    let mesh = data("bunny_npm.ply");
    let o = options(64);
    let (full, _) = encode_mesh(&mesh, &o).unwrap();
    let (bytes, _, reached) = libsdv::encode_mesh_to_psnr(&mesh, &o, 58.0, 50_000).unwrap();
    assert!(reached >= 58.0, "{reached}");
    assert!(
        bytes.len() < full.len() / 2,
        "{} of {}",
        bytes.len(),
        full.len()
    );
    let d = Decoder::open(&bytes)
        .unwrap()
        .decode(Budget::All, 0)
        .unwrap();
    let metric = CompareOptions {
        samples: 50_000,
        ..CompareOptions::default()
    };
    let c = compare(&mesh, &extract_mesh(&d.volume), &metric).unwrap();
    assert!((c.psnr - reached).abs() < 1e-9);
}

/// A tiny file that declares a huge grid is refused before anything is allocated for it.
#[test]
fn decoder_limits_refuse_huge_grids_before_allocating() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/known/dims_1200_cubed.sdv");
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() < 2000);
    let err = Decoder::open(&bytes).unwrap_err();
    assert!(matches!(err, libsdv::Error::TooLarge(_)), "{err}");
    assert!(err.to_string().contains("1200x1200x1200"), "{err}");
    // A small grid passes the same limits, and a tighter limit refuses it.
    let mesh = data("eight_cgal.off");
    let (ok, _) = encode_mesh(&mesh, &options(32)).unwrap();
    assert!(Decoder::open(&ok).is_ok());
    let tight = libsdv::Limits {
        max_samples: 1000,
        max_memory: u64::MAX,
    };
    assert!(Decoder::open_with(&ok, &tight).is_err());
}

/// Every report of one call: stage and fraction of the whole call.
fn reports<T>(f: impl FnOnce(Progress<'_>) -> T) -> (T, Vec<(Stage, f64)>) {
    let seen = std::sync::Mutex::new(Vec::new());
    let r = Reporter::new(|s, x| {
        seen.lock().unwrap().push((s, x));
        true
    });
    let out = f(r.progress());
    (out, seen.into_inner().unwrap())
}

/// The distinct fractions reported in `stage`, checking that they never go back.
fn steps_in(seen: &[(Stage, f64)], stage: Stage) -> usize {
    assert!(
        seen.windows(2).all(|w| w[0].1 <= w[1].1),
        "fractions went back"
    );
    let mut f: Vec<f64> = seen.iter().filter(|s| s.0 == stage).map(|s| s.1).collect();
    f.dedup();
    f.len()
}

#[test]
fn progress_moves_inside_every_stage_of_an_encode_and_a_decode() {
    for (name, sign) in [
        ("bunny_npm.ply", Signing::Pseudonormal),
        ("bunny_npm.ply", Signing::Paper),
        ("teapot_npm.ply", Signing::Winding),
    ] {
        let mesh = data(name);
        let opts = EncodeOptions {
            sign,
            ..options(48)
        };
        let (out, seen) = reports(|p| encode_mesh_with(&mesh, &opts, p));
        let (bytes, _) = out.unwrap();
        assert_eq!(
            bytes,
            encode_mesh(&mesh, &opts).unwrap().0,
            "{name} {sign:?}"
        );
        for stage in [Stage::Distance, Stage::Transform, Stage::Coding] {
            let n = steps_in(&seen, stage);
            assert!(n >= 10, "{name} {sign:?}: {n} fractions in {stage:?}");
        }
        assert_eq!(seen.last(), Some(&(Stage::Coding, 1.0)));

        let dec = Decoder::open(&bytes).unwrap();
        let (out, seen) = reports(|p| dec.decode_with_progress(Budget::All, 0, p));
        let want = dec.decode(Budget::All, 0).unwrap().volume;
        assert_eq!(out.unwrap().volume.data, want.data);
        let (m, surface) = reports(|p| libsdv::surface::try_extract_mesh_at_with(&want, 0.0, p));
        assert_eq!(
            m.unwrap(),
            libsdv::surface::try_extract_mesh_at(&want, 0.0).unwrap()
        );
        assert!(steps_in(&surface, Stage::Surface) >= 5);
        // The coefficients (per pass) and the inverse (per step) both report.
        let n = steps_in(&seen, Stage::Decoding);
        assert!(n >= 20, "{name} {sign:?}: {n} fractions in decoding");
        assert!(seen.iter().filter(|s| s.1 > 0.0 && s.1 < 0.65).count() >= 10);
        assert!(seen.iter().filter(|s| s.1 > 0.65 && s.1 < 1.0).count() >= 5);
        assert_eq!(seen.last(), Some(&(Stage::Decoding, 1.0)));
    }
}

/// Runs `f` with a callback that asks to stop at the first report for which `stop` holds;
/// returns the result, whether it asked, and how many reports came after it asked.
fn cancel_when<T>(
    stop: impl Fn(Stage, f64) -> bool + Send + Sync,
    f: impl FnOnce(Progress<'_>) -> libsdv::Result<T>,
) -> (libsdv::Result<T>, bool, usize) {
    let (asked, after) = (AtomicBool::new(false), AtomicUsize::new(0));
    let r = Reporter::new(|s, x| {
        if asked.load(Ordering::Relaxed) {
            after.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let go_on = !stop(s, x);
        asked.store(!go_on, Ordering::Relaxed);
        go_on
    });
    let out = f(r.progress());
    (out, asked.into_inner(), after.into_inner())
}

#[test]
fn a_cancel_inside_any_stage_returns_at_once_without_another_report() {
    for (name, sign) in [
        ("bunny_npm.ply", Signing::Pseudonormal),
        ("bunny_npm.ply", Signing::Paper),
        ("teapot_npm.ply", Signing::Winding),
    ] {
        let mesh = data(name);
        let opts = EncodeOptions {
            sign,
            ..options(48)
        };
        // The first report inside the distance transform after its start, then a later one;
        // then inside the transform and inside the coding.
        let (_, seen) = reports(|p| encode_mesh_with(&mesh, &opts, p));
        let distance: Vec<f64> = seen
            .iter()
            .filter(|s| s.0 == Stage::Distance && s.1 > 0.0)
            .map(|s| s.1)
            .collect();
        let first_coding = seen.iter().find(|s| s.0 == Stage::Coding).unwrap().1;
        let at: [(Stage, f64); 4] = [
            (Stage::Distance, 0.0),
            (Stage::Distance, distance[distance.len() / 2]),
            (Stage::Transform, 0.0),
            (Stage::Coding, first_coding),
        ];
        for (stage, after) in at {
            let (out, asked, later) = cancel_when(
                |s, x| s == stage && x > after,
                |p| encode_mesh_with(&mesh, &opts, p),
            );
            assert!(
                asked,
                "{name} {sign:?}: no report in {stage:?} after {after}"
            );
            assert!(
                matches!(out, Err(Error::Cancelled)),
                "{name} {sign:?} {stage:?}"
            );
            assert_eq!(
                later, 0,
                "{name} {sign:?} {stage:?}: reports after the cancel"
            );
        }
        let bytes = encode_mesh(&mesh, &opts).unwrap().0;
        let dec = Decoder::open(&bytes).unwrap();
        // In the coefficients, and in the inverse transform.
        for after in [0.0, 0.3, 0.7] {
            let (out, asked, later) = cancel_when(
                |s, x| s == Stage::Decoding && x > after,
                |p| dec.decode_with_progress(Budget::All, 0, p),
            );
            assert!(asked && matches!(out, Err(Error::Cancelled)), "{after}");
            assert_eq!(later, 0);
        }
    }
}

/// Issue 25: by default a file ends at the floor of its grid. Footbones at resolution 64 (many
/// small bones on a coarse grid) stops well before its last pass; the file is the prefix of
/// the full-depth file at a pass end, its surface within the tolerance of full depth by the
/// encoder's measure, and within 0.2 dB of it by another measure (500,000 samples, another
/// seed).
#[test]
fn default_file_stops_at_the_floor_within_the_tolerance() {
    let mesh = data("footbones.ply");
    let (short, r) = encode_mesh(&mesh, &options(64)).unwrap();
    let full_opts = EncodeOptions {
        depth: Depth::Full,
        ..options(64)
    };
    let (full, rf) = encode_mesh(&mesh, &full_opts).unwrap();
    let stop = r.floor.expect("the default encode measured its floor");
    assert!(rf.floor.is_none());
    assert_eq!(rf.passes, rf.passes_total);
    assert!(short.len() < full.len(), "{} {}", short.len(), full.len());
    assert_eq!(stop.bytes_full, full.len());
    assert!(stop.given_reference);
    assert_eq!((r.passes, r.passes_total), (stop.passes, rf.passes_total));
    assert!(stop.passes < r.passes_total);
    assert!(stop.psnr >= stop.psnr_full - FLOOR_TOLERANCE_DB);
    // The stopped file is the full file's payload cut at the end of pass `stop.passes`.
    let (ds, df) = (
        Decoder::open(&short).unwrap(),
        Decoder::open(&full).unwrap(),
    );
    assert_eq!(ds.passes(), &df.passes()[..stop.passes]);
    assert_eq!(ds.passes()[stop.passes - 1].plane, stop.plane);
    let a = ds.decode(Budget::All, 0).unwrap();
    let b = df.decode(Budget::Passes(stop.passes), 0).unwrap();
    assert_eq!(a.volume.data, b.volume.data);
    // Another measurement agrees within the 0.2 dB.
    let other = CompareOptions {
        samples: 500_000,
        seed: 7,
    };
    let psnr = |v: &libsdv::Volume<f32>| compare(&mesh, &extract_mesh(v), &other).unwrap().psnr;
    let whole = df.decode(Budget::All, 0).unwrap();
    let (p_short, p_full) = (psnr(&a.volume), psnr(&whole.volume));
    assert!(p_short > p_full - 0.2, "{p_short} against {p_full}");
}

/// `Depth::Full` is the coding as it was before issue 25 (the same bytes: this digest is of
/// the file the encoder wrote before the floor existed), and the floor's search gives the
/// same bytes on one thread and on two.
#[test]
fn full_depth_is_unchanged_and_the_floor_is_deterministic() {
    use sha2::{Digest, Sha256};
    let mesh = data("footbones.ply");
    let full_opts = EncodeOptions {
        depth: Depth::Full,
        ..options(48)
    };
    let (full, _) = encode_mesh(&mesh, &full_opts).unwrap();
    let digest: String = Sha256::digest(&full)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(digest, FULL_FOOTBONES_48);
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| encode_mesh(&mesh, &options(48)).unwrap().0)
    };
    let one = on(1);
    assert!(one.len() < full.len());
    assert_eq!(one, on(2));
}

/// SHA-256 of footbones at resolution 48, full depth (unchanged by issue 25).
const FULL_FOOTBONES_48: &str = "82cce567709b53d5581aef9ca64b5ea118bfb98bbf3b8e9272f8dd63a38722a8";

/// A volume encoded alone measures its floor against its own zero set; a tolerance that is
/// not a number of dB is refused.
#[test]
fn a_volume_alone_measures_against_its_own_zero_set() {
    let mesh = data("footbones.ply");
    let full_opts = EncodeOptions {
        depth: Depth::Full,
        ..options(48)
    };
    let (vol, _, used) = libsdv::mesh_volume(&mesh, &options(48)).unwrap();
    let (bytes, r) = libsdv::encode_volume(&vol, &used).unwrap();
    let stop = r.floor.expect("a floor measured");
    assert!(!stop.given_reference);
    assert_eq!(
        stop.bytes_full,
        encode_mesh(&mesh, &full_opts).unwrap().0.len()
    );
    assert!(bytes.len() <= stop.bytes_full);
    for bad in [f64::NAN, -0.1, f64::INFINITY] {
        let o = EncodeOptions {
            depth: Depth::Floor { tolerance_db: bad },
            ..used.clone()
        };
        let err = libsdv::encode_volume(&vol, &o).unwrap_err().to_string();
        assert!(err.contains("depth tolerance"), "{err}");
    }
}
