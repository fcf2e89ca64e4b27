//! Round trips, prefixes, determinism and budgets of the progressive coder.

use super::*;
use crate::wavelet::{Layout, Region};

/// Tiny deterministic PRNG (xorshift64*).
struct Rng(u64);
impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn fill(dims: [usize; 3], r: Region, c: &mut [i32], mut f: impl FnMut(usize, &mut i32)) {
    for z in 0..r.size[2] {
        for y in 0..r.size[1] {
            for x in 0..r.size[0] {
                let i = r.start[0] + x + dims[0] * (r.start[1] + y + dims[1] * (r.start[2] + z));
                f(i, &mut c[i]);
            }
        }
    }
}

/// Sparse coefficients decaying towards fine subbands, with a zero block per subband.
/// `density` in per mille at the coarsest subband level.
fn synth(l: &Layout, seed: u64, density: u64) -> Vec<i32> {
    let d = l.dims;
    let mut c = vec![0i32; d[0] * d[1] * d[2]];
    let mut r = Rng::new(seed);
    let levels = l.len().div_ceil(3).max(1);
    fill(d, l.lowpass(), &mut c, |_, v| {
        *v = r.below(4000) as i32 - 2000;
    });
    for j in 0..l.len() {
        let level = j / 3; // 0 = finest
        let amp = 8u64 << (2 * level);
        let dens = (density * (level as u64 + 1) / levels as u64).max(5);
        let b = l.subband(j);
        fill(d, b, &mut c, |_, v| {
            if r.below(1000) < dens {
                let m = r.below(amp) as i32 + 1;
                *v = if r.next() & 1 == 0 { m } else { -m };
            }
        });
        // A zero block in the middle of the subband.
        let zb = Region {
            start: [0, 1, 2].map(|a| b.start[a] + b.size[a] / 4),
            size: b.size.map(|s| s / 2),
        };
        fill(d, zb, &mut c, |_, v| *v = 0);
    }
    c
}

/// Coefficients clustered near a sphere, like thresholded distance volumes (paper V.B): in
/// each subband, nonzero only within about a sample of the sphere, magnitudes decaying
/// towards fine subbands, signs mostly following the side of the surface.
fn shell(l: &Layout, seed: u64) -> Vec<i32> {
    let d = l.dims;
    let mut c = vec![0i32; d[0] * d[1] * d[2]];
    let mut r = Rng::new(seed);
    let put = |reg: Region, amp: u64, c: &mut [i32], r: &mut Rng, low: bool| {
        let s = reg.size.map(|v| v as f64);
        let mut k = 0;
        fill(d, reg, c, |_, v| {
            let p = [
                k % reg.size[0],
                (k / reg.size[0]) % reg.size[1],
                k / (reg.size[0] * reg.size[1]),
            ];
            k += 1;
            let u: Vec<f64> = (0..3).map(|a| (p[a] as f64 + 0.5) / s[a] - 0.5).collect();
            let dist = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt() - 0.3;
            let width = 1.5 / s[0].min(s[1]).min(s[2]);
            if low {
                *v = (dist * amp as f64) as i32;
            } else if dist.abs() < width {
                let m = (r.below(amp) + amp / 2) as i32 + 1;
                let flip = r.below(8) == 0;
                *v = if (dist < 0.0) != flip { -m } else { m };
            }
        });
    };
    put(l.lowpass(), 4000, &mut c, &mut r, true);
    for j in 0..l.len() {
        put(l.subband(j), 6u64 << (2 * (j / 3)), &mut c, &mut r, false);
    }
    c
}

fn layouts() -> Vec<Layout> {
    [
        ([9, 7, 5], 3),
        ([16, 16, 16], 9),
        ([17, 13, 11], 6),
        ([33, 20, 9], 6),
        ([8, 8, 8], 0),
        ([5, 6, 7], 1),
        ([12, 10, 14], 2),
        ([40, 24, 31], 9),
    ]
    .iter()
    .map(|&(d, s)| Layout::new(d, s).unwrap())
    .collect()
}

/// Quantisation steps per cell for the distance prediction in these tests (small values).
const SCALE: u32 = 4;

fn opts(entropy: Entropy) -> CoderOptions {
    CoderOptions {
        entropy,
        scale: SCALE,
        ..CoderOptions::default()
    }
}

fn sq_err(a: &[i32], b: &[i32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum()
}

fn dec(e: &Encoded, l: &Layout, bytes: usize, w: &[u8], ent: Entropy) -> Decoded {
    decode(
        &e.payload[..bytes],
        &e.ends(),
        l,
        e.top_plane,
        w,
        SCALE,
        ent,
        None,
    )
    .unwrap()
}

#[test]
fn full_decode_is_exact() {
    for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
        for (k, l) in layouts().iter().enumerate() {
            for seed in 0..4u64 {
                let c = synth(l, seed * 31 + k as u64, 50 + 200 * seed);
                let e = encode(&c, l, &opts(ent)).unwrap();
                assert_eq!(e.passes.len(), pass_count(e.top_plane));
                for (k, p) in e.passes.iter().enumerate() {
                    assert_eq!(pass_at(e.top_plane, k), Some((p.plane, p.kind)));
                }
                assert_eq!(pass_at(e.top_plane, e.passes.len()), None);
                let d = dec(&e, l, e.payload.len(), &[], ent);
                assert!(d.complete, "{ent:?} {:?}", l.dims);
                assert_eq!(d.passes_complete, e.passes.len());
                assert_eq!(d.coeffs, c, "{ent:?} {:?} seed {seed}", l.dims);
                assert!(d.bytes_used <= e.payload.len());
                // The reported prefix is enough.
                assert_eq!(dec(&e, l, d.bytes_used, &[], ent).coeffs, c);
            }
        }
    }
}

#[test]
fn zero_and_extreme_arrays_round_trip() {
    let l = Layout::new([11, 9, 7], 6).unwrap();
    let n = 11 * 9 * 7;
    let mut r = Rng::new(5);
    let extreme: Vec<i32> = (0..n)
        .map(|_| match r.below(5) {
            0 => i32::MIN,
            1 => i32::MAX,
            2 => -1,
            3 => 0,
            _ => r.next() as i32,
        })
        .collect();
    for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
        for c in [vec![0; n], extreme.clone(), vec![-1; n]] {
            let e = encode(&c, &l, &opts(ent)).unwrap();
            let d = dec(&e, &l, e.payload.len(), &[], ent);
            assert!(d.complete);
            assert_eq!(d.coeffs, c);
        }
    }
    let e = encode(&vec![0; n], &l, &opts(Entropy::Arithmetic)).unwrap();
    assert_eq!(e.top_plane, 0);
    assert!(
        e.payload.len() < 40,
        "all-zero costs {} bytes",
        e.payload.len()
    );
}

/// Every prefix: no panic, each coefficient no worse than 0, the reported prefix suffices,
/// and at pass ends the error bounds of bit-plane coding hold and the squared error does not
/// grow.
fn check_prefixes(c: &[i32], l: &Layout, ent: Entropy, stride: usize) {
    let e = encode(c, l, &opts(ent)).unwrap();
    let len = e.payload.len();
    let mut last_passes = 0;
    let mut lens: Vec<usize> = (0..=len).step_by(stride).collect();
    lens.extend(e.passes.iter().map(|p| p.end));
    lens.push(len);
    lens.sort_unstable();
    lens.dedup();
    for &n in &lens {
        let d = dec(&e, l, n, &[], ent);
        assert!(d.passes_complete >= last_passes);
        last_passes = d.passes_complete;
        assert!(d.bytes_used <= n);
        for (i, (&v, &r)) in c.iter().zip(&d.coeffs).enumerate() {
            assert!(
                (v as i64 - r as i64).abs() <= (v as i64).abs(),
                "{ent:?} prefix {n}: coefficient {i} = {v} reconstructed as {r}"
            );
        }
        let again = dec(&e, l, d.bytes_used, &[], ent);
        assert_eq!(again.coeffs, d.coeffs, "{ent:?} prefix {n}");
        assert_eq!(again.passes_complete, d.passes_complete);
    }
    let mut prev = sq_err(c, &vec![0; c.len()]);
    for (k, p) in e.passes.iter().enumerate() {
        let d = dec(&e, l, p.end, &[], ent);
        assert!(
            d.passes_complete > k,
            "{ent:?}: pass {k} not complete at its end"
        );
        let by_passes = decode(
            &e.payload,
            &e.ends(),
            l,
            e.top_plane,
            &[],
            SCALE,
            ent,
            Some(k + 1),
        )
        .unwrap();
        assert_eq!(by_passes.passes_complete, k + 1);
        if d.passes_complete == k + 1 {
            assert_eq!(d.coeffs, by_passes.coeffs, "{ent:?} pass {k}");
        }
        let linf = c
            .iter()
            .zip(&by_passes.coeffs)
            .map(|(&v, &r)| (v as i64 - r as i64).unsigned_abs())
            .max()
            .unwrap();
        let bound = match p.kind {
            PassKind::Sorting => 1u64 << p.plane,
            PassKind::Refinement => (1u64 << p.plane) - 1,
        };
        assert!(linf <= bound, "pass {k}: L-inf {linf} > {bound}");
        let err = sq_err(c, &by_passes.coeffs);
        assert!(
            err <= prev,
            "{ent:?} pass {k}: squared error grew {prev} -> {err}"
        );
        prev = err;
    }
    assert_eq!(prev, 0.0);
}

#[test]
fn every_byte_prefix_of_a_small_case_decodes() {
    let l = Layout::new([9, 8, 7], 6).unwrap();
    let c = synth(&l, 77, 300);
    check_prefixes(&c, &l, Entropy::Arithmetic, 1);
    check_prefixes(&c, &l, Entropy::RawDeflate, 1);
}

#[test]
fn strided_prefixes_of_larger_cases_decode() {
    for (k, l) in layouts().iter().enumerate() {
        let c = synth(l, 900 + k as u64, 150);
        for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
            check_prefixes(&c, l, ent, 97);
        }
    }
}

#[test]
fn encoding_is_deterministic() {
    let l = Layout::new([33, 20, 9], 6).unwrap();
    let c = synth(&l, 3, 200);
    for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
        assert_eq!(
            encode(&c, &l, &opts(ent)).unwrap(),
            encode(&c, &l, &opts(ent)).unwrap()
        );
    }
}

#[test]
fn max_bytes_cuts_a_prefix_of_the_full_payload() {
    let l = Layout::new([40, 24, 31], 9).unwrap();
    let c = synth(&l, 11, 200);
    for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
        let full = encode(&c, &l, &opts(ent)).unwrap();
        let mut budgets: Vec<usize> = vec![0, 1, 5, 100, 777, full.payload.len() + 10];
        budgets.extend(full.passes.iter().map(|p| p.end));
        budgets.extend(full.passes.iter().map(|p| p.end + 3));
        for m in budgets {
            let o = CoderOptions {
                entropy: ent,
                weights: vec![],
                max_bytes: Some(m),
                scale: SCALE,
            };
            let cut = encode(&c, &l, &o).unwrap();
            assert!(cut.payload.len() <= m);
            assert_eq!(cut.payload[..], full.payload[..cut.payload.len()]);
            assert_eq!(cut.payload.len(), m.min(full.payload.len()), "{ent:?} {m}");
            assert_eq!(cut.passes[..], full.passes[..cut.passes.len()]);
            assert!(full.passes[cut.passes.len()..].iter().all(|p| p.end > m));
            assert_eq!(cut.top_plane, full.top_plane);
        }
    }
}

#[test]
fn weights_round_trip_and_reorder() {
    let l = Layout::new([17, 13, 11], 6).unwrap();
    let c = synth(&l, 21, 250);
    let mut w = vec![0u8; l.len() + 1];
    for (j, x) in w.iter_mut().enumerate() {
        *x = (j % 4) as u8;
    }
    for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
        let o = CoderOptions {
            entropy: ent,
            weights: w.clone(),
            max_bytes: None,
            scale: SCALE,
        };
        let e = encode(&c, &l, &o).unwrap();
        let d = dec(&e, &l, e.payload.len(), &w, ent);
        assert!(d.complete);
        assert_eq!(d.coeffs, c);
        for p in &e.passes {
            let d = dec(&e, &l, p.end, &w, ent);
            for (&v, &r) in c.iter().zip(&d.coeffs) {
                assert!((v as i64 - r as i64).abs() <= (v as i64).abs());
            }
        }
        // Wrong weights length is an error.
        assert!(decode(
            &e.payload,
            &e.ends(),
            &l,
            e.top_plane,
            &w[1..],
            SCALE,
            ent,
            None
        )
        .is_err());
    }
    // A weighted magnitude beyond 32 bits is an error, not a wrap.
    let mut big = vec![0i32; c.len()];
    big[0] = 1 << 30;
    let o = CoderOptions {
        entropy: Entropy::Arithmetic,
        weights: vec![3; l.len() + 1],
        max_bytes: None,
        scale: SCALE,
    };
    assert!(encode(&big, &l, &o).is_err());
}

#[test]
fn bad_arguments_are_errors() {
    let l = Layout::new([9, 7, 5], 3).unwrap();
    assert!(decode(&[], &[], &l, 32, &[], SCALE, Entropy::Arithmetic, None).is_err());
    assert!(encode(&[0; 10], &l, &CoderOptions::default()).is_err());
    let bad = CoderOptions {
        weights: vec![40; l.len() + 1],
        ..CoderOptions::default()
    };
    assert!(encode(&[0; 315], &l, &bad).is_err());
}

#[test]
fn garbage_decodes_without_panic() {
    let l = Layout::new([17, 13, 11], 6).unwrap();
    let mut r = Rng::new(99);
    for k in 0..40 {
        let bytes: Vec<u8> = (0..r.below(3000)).map(|_| r.next() as u8).collect();
        let top = (k % 32) as u8;
        // Segment ends anywhere in the data, in order, as a PASS index may list them.
        let mut ends: Vec<usize> = (0..r.below(8))
            .map(|_| r.below(bytes.len() as u64 + 1) as usize)
            .collect();
        ends.sort();
        for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
            for ends in [&[][..], &ends] {
                let d = decode(&bytes, ends, &l, top, &[], SCALE, ent, None).unwrap();
                assert_eq!(d.coeffs.len(), 17 * 13 * 11);
                assert!(d.bytes_used <= bytes.len());
            }
        }
    }
}

#[test]
fn arithmetic_beats_raw_deflate_on_sparse_decaying_data() {
    let mut total = [0usize; 2];
    for (k, l) in [
        Layout::new([64, 64, 64], 9).unwrap(),
        Layout::new([96, 80, 57], 9).unwrap(),
    ]
    .iter()
    .enumerate()
    {
        let c = synth(l, 1234 + k as u64, 100);
        compare(&c, l, &mut total);
        let c = shell(l, 77 + k as u64);
        compare(&c, l, &mut total);
    }
    println!("total ratio {:.3}", total[0] as f64 / total[1] as f64);
}

fn compare(c: &[i32], l: &Layout, total: &mut [usize; 2]) {
    {
        let a = encode(c, l, &opts(Entropy::Arithmetic)).unwrap();
        let z = encode(c, l, &opts(Entropy::RawDeflate)).unwrap();
        let nz = c.iter().filter(|&&v| v != 0).count();
        println!(
            "{:?}: {} nonzero of {}; arithmetic {} B, raw+deflate {} B, ratio {:.3}",
            l.dims,
            nz,
            c.len(),
            a.payload.len(),
            z.payload.len(),
            a.payload.len() as f64 / z.payload.len() as f64
        );
        assert!(a.payload.len() < z.payload.len());
        total[0] += a.payload.len();
        total[1] += z.payload.len();
        let d = dec(&a, l, a.payload.len(), &[], Entropy::Arithmetic);
        assert_eq!(d.coeffs, c);
    }
}

/// A real pipeline field: the exact distance volume of a torus (paper IV), quantised to
/// h/64, lifted and thresholded by the support sphere (paper V).
fn torus_field(dims: [usize; 3], steps: usize) -> (Layout, Vec<i32>) {
    use crate::volume::{Grid, Volume};
    let h = 1.0 / 40.0;
    let grid = Grid {
        origin: [0.0; 3],
        h,
        dims,
    };
    let mut dist = Volume::filled(grid, 0f32);
    let c = dims.map(|n| (n as f64 - 1.0) * h / 2.0);
    let (big, small) = (0.55, 0.22);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let p = [
                    x as f64 * h - c[0],
                    y as f64 * h - c[1],
                    z as f64 * h - c[2],
                ];
                let ring = (p[0] * p[0] + p[1] * p[1]).sqrt() - big;
                let d = (ring * ring + p[2] * p[2]).sqrt() - small;
                dist.data[x + dims[0] * (y + dims[1] * z)] = d as f32;
            }
        }
    }
    let layout = Layout::new(dims, steps).unwrap();
    let mut coeffs = crate::wavelet::quantize::quantize(&dist.data, h / 64.0);
    crate::wavelet::lifting::forward(&mut coeffs, &layout);
    crate::threshold::threshold(
        &mut coeffs,
        &layout,
        &dist,
        crate::threshold::ThresholdMode::Sphere,
    );
    (layout, coeffs)
}

#[test]
fn arithmetic_beats_raw_deflate_at_every_pass_on_a_real_field() {
    let (l, c) = torus_field([64, 64, 28], 9);
    assert!(c.iter().filter(|&&v| v != 0).count() > 5000);
    let a = encode(&c, &l, &opts(Entropy::Arithmetic)).unwrap();
    let z = encode(&c, &l, &opts(Entropy::RawDeflate)).unwrap();
    assert_eq!(a.passes.len(), z.passes.len());
    let mut worst: f64 = 0.0;
    for (pa, pz) in a.passes.iter().zip(&z.passes) {
        if pz.end >= 200 {
            worst = worst.max(pa.end as f64 / pz.end as f64);
        }
    }
    println!(
        "torus: {} vs {} bytes, worst pass ratio {worst:.3}",
        a.payload.len(),
        z.payload.len()
    );
    assert!(worst < 0.75, "worst pass ratio {worst:.3}");
    let d = dec(&a, &l, a.payload.len(), &[], Entropy::Arithmetic);
    assert_eq!(d.coeffs, c);
}

#[test]
fn distance_prediction_pays_on_a_thresholded_field() {
    // spec/SDV.md §13.6a: the field is quantised to h/64, so 64 steps per cell.
    let (l, c) = torus_field([64, 64, 28], 9);
    let with = |scale| CoderOptions {
        scale,
        ..CoderOptions::default()
    };
    let p = encode(&c, &l, &with(64)).unwrap();
    let q = encode(&c, &l, &with(0)).unwrap();
    println!(
        "torus: {} bytes predicted, {} without",
        p.payload.len(),
        q.payload.len()
    );
    assert!(p.payload.len() < q.payload.len());
    let d = decode(
        &p.payload,
        &p.ends(),
        &l,
        p.top_plane,
        &[],
        64,
        Entropy::Arithmetic,
        None,
    )
    .unwrap();
    assert_eq!(d.coeffs, c);
    // A prefix decodes with the same prediction (the state before each plane).
    let half = p.passes[p.passes.len() / 2];
    let d = decode(
        &p.payload[..half.end],
        &p.ends(),
        &l,
        p.top_plane,
        &[],
        64,
        Entropy::Arithmetic,
        None,
    )
    .unwrap();
    let e = decode(
        &p.payload,
        &p.ends(),
        &l,
        p.top_plane,
        &[],
        64,
        Entropy::Arithmetic,
        Some(p.passes.len() / 2 + 1),
    )
    .unwrap();
    assert_eq!(d.coeffs, e.coeffs);
}

#[test]
fn entropy_codes_are_known_or_refused() {
    assert_eq!(Entropy::from_u8(0).unwrap(), Entropy::Arithmetic);
    assert_eq!(Entropy::from_u8(1).unwrap(), Entropy::RawDeflate);
    for c in [2u8, 7, 255] {
        match Entropy::from_u8(c) {
            Err(crate::Error::NotSupported(m)) => assert!(m.contains(&c.to_string()), "{m}"),
            other => panic!("entropy {c}: {other:?}"),
        }
    }
}

/// Feeds `e`'s payload to a [`Resumable`] in pieces from `rng` (runs of 1-byte pieces, pieces
/// ending at and next to the pass ends, and larger ones) and checks after every piece that
/// it holds what a one-shot [`decode`] of the bytes so far returns, in every field.
fn check_resumable(e: &Encoded, l: &Layout, w: &[u8], scale: u32, ent: Entropy, rng: &mut Rng) {
    let ends = e.ends();
    let n = e.payload.len();
    let mut cuts: Vec<usize> = Vec::new();
    let mut at = 0;
    while at < n {
        let step = match rng.below(6) {
            0 | 1 => 1,
            2 => 1 + rng.below(8) as usize,
            3 => {
                // To the next pass end, or one before or past it.
                let next = ends.iter().copied().find(|&x| x > at).unwrap_or(n);
                (next + rng.below(3) as usize).saturating_sub(at + 1).max(1)
            }
            _ => 1 + rng.below((n / 8).max(2) as u64) as usize,
        };
        at = (at + step).min(n);
        cuts.push(at);
    }
    let mut r = Resumable::new(l, e.top_plane, w, scale, ent).unwrap();
    let fresh = r.decoded();
    let none = decode(&[], &ends, l, e.top_plane, w, scale, ent, None).unwrap();
    assert_eq!(fresh, none);
    for &cut in &cuts {
        let prefix = &e.payload[..cut];
        r.advance(prefix, &ends, crate::progress::Progress::NONE)
            .unwrap();
        let want = decode(prefix, &ends, l, e.top_plane, w, scale, ent, None).unwrap();
        let got = r.decoded();
        assert_eq!(
            got.bytes_used, want.bytes_used,
            "bytes used at {cut} of {n}"
        );
        assert_eq!(got.passes_complete, want.passes_complete, "passes at {cut}");
        assert_eq!(got.complete, want.complete, "complete at {cut}");
        assert!(got.coeffs == want.coeffs, "coefficients at {cut} of {n}");
    }
    // Pushing the same bytes again changes nothing; a shorter payload starts again.
    r.advance(&e.payload, &ends, crate::progress::Progress::NONE)
        .unwrap();
    let all = decode(&e.payload, &ends, l, e.top_plane, w, scale, ent, None).unwrap();
    assert_eq!(r.decoded(), all);
    let half = &e.payload[..n / 2];
    r.advance(half, &ends, crate::progress::Progress::NONE)
        .unwrap();
    let want = decode(half, &ends, l, e.top_plane, w, scale, ent, None).unwrap();
    assert_eq!(r.decoded(), want);
    assert!(r.memory() > 4 * l.dims.iter().product::<usize>());
}

#[test]
fn resumable_decoder_matches_one_shot_decodes_of_every_piece() {
    let mut rng = Rng::new(23);
    for (k, l) in layouts().iter().enumerate() {
        let c = if k % 2 == 0 {
            synth(l, k as u64, 300)
        } else {
            shell(l, k as u64)
        };
        for ent in [Entropy::Arithmetic, Entropy::RawDeflate] {
            let e = encode(&c, l, &opts(ent)).unwrap();
            check_resumable(&e, l, &[], SCALE, ent, &mut rng);
        }
        // Without the distance prediction, and with weights.
        let e = encode(&c, l, &CoderOptions::default()).unwrap();
        check_resumable(&e, l, &[], 0, Entropy::Arithmetic, &mut rng);
        let w: Vec<u8> = (0..=l.len()).map(|j| (j % 3) as u8).collect();
        let o = CoderOptions {
            weights: w.clone(),
            ..opts(Entropy::Arithmetic)
        };
        let e = encode(&c, l, &o).unwrap();
        check_resumable(&e, l, &w, SCALE, Entropy::Arithmetic, &mut rng);
    }
}

#[test]
fn resumable_decoder_matches_on_a_real_field_and_a_cut_payload() {
    let mut rng = Rng::new(7);
    let (l, c) = torus_field([40, 36, 20], 9);
    let with = |scale, max_bytes| CoderOptions {
        scale,
        max_bytes,
        ..CoderOptions::default()
    };
    let e = encode(&c, &l, &with(64, None)).unwrap();
    check_resumable(&e, &l, &[], 64, Entropy::Arithmetic, &mut rng);
    // An encoder cut at a budget lists only the passes complete in its payload.
    let cut = encode(&c, &l, &with(64, Some(e.payload.len() / 3))).unwrap();
    assert!(cut.passes.len() < e.passes.len());
    check_resumable(&cut, &l, &[], 64, Entropy::Arithmetic, &mut rng);
}

#[test]
fn a_cancelled_advance_resumes_where_it_stopped() {
    use crate::progress::{Progress, Reporter};
    let (l, c) = torus_field([40, 36, 20], 9);
    let o = CoderOptions {
        scale: 64,
        ..CoderOptions::default()
    };
    let e = encode(&c, &l, &o).unwrap();
    let ends = e.ends();
    let all = decode(
        &e.payload,
        &ends,
        &l,
        e.top_plane,
        &[],
        64,
        Entropy::Arithmetic,
        None,
    )
    .unwrap();
    for stop in [1, 2, 5, 11, 17] {
        let mut r = Resumable::new(&l, e.top_plane, &[], 64, Entropy::Arithmetic).unwrap();
        let half = &e.payload[..e.payload.len() / 2];
        let mut calls = 0;
        let rep = Reporter::new(|_, _| {
            calls += 1;
            calls < stop
        });
        match r.advance(half, &ends, rep.progress()) {
            Err(crate::Error::Cancelled) => {}
            other => panic!("stop after {stop} reports: {other:?}"),
        }
        r.advance(half, &ends, Progress::NONE).unwrap();
        let want = decode(
            half,
            &ends,
            &l,
            e.top_plane,
            &[],
            64,
            Entropy::Arithmetic,
            None,
        )
        .unwrap();
        assert_eq!(r.decoded(), want, "stop after {stop} reports");
        r.advance(&e.payload, &ends, Progress::NONE).unwrap();
        assert_eq!(r.decoded(), all);
    }
}

#[test]
fn resumable_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Resumable>();
}
