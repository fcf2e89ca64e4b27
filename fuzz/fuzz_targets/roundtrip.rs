//! Encode–decode round trip of a small volume made from the input: encoding is
//! deterministic, and the complete file decodes to exactly the coefficients encoded.
#![no_main]

use libfuzzer_sys::fuzz_target;
use libsdv::internals::codec::transform;
use libsdv::internals::wavelet::Layout;
use libsdv::Entropy;
use libsdv::ThresholdMode;
use libsdv::{encode_volume, Budget, Decoder, Depth, EncodeOptions, Weighting};
use libsdv::{Grid, Volume};

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    let dims = [
        1 + data[0] as usize % 12,
        1 + data[1] as usize % 12,
        1 + data[2] as usize % 12,
    ];
    let grid = Grid {
        origin: [0.0; 3],
        h: 1.0,
        dims,
    };
    let body = &data[6..];
    let samples: Vec<f32> = (0..grid.len())
        .map(|i| {
            body.get(i % body.len().max(1))
                .map_or(1.0, |&b| (b as i8) as f32 / 8.0)
        })
        .collect();
    let vol = Volume {
        grid,
        data: samples,
    };
    let most = (0..=12)
        .take_while(|&s| Layout::new(dims, s).is_ok())
        .last()
        .unwrap_or(0);
    let steps = data[3] as usize % (most + 1);
    let opts = EncodeOptions {
        quant: [1.0 / 16.0, 1.0 / 3.0, 1.0][data[4] as usize % 3],
        steps: Some(steps),
        entropy: if data[5] & 1 == 0 {
            Entropy::Arithmetic
        } else {
            Entropy::RawDeflate
        },
        weighting: if data[5] & 2 == 0 {
            Weighting::Surface
        } else {
            Weighting::None
        },
        threshold: if data[5] & 4 == 0 {
            ThresholdMode::None
        } else {
            ThresholdMode::Sphere
        },
        // The whole coding: the check below is of the complete file (issue 25's floor ends
        // default files earlier).
        depth: Depth::Full,
        ..EncodeOptions::default()
    };
    let (a, _) = encode_volume(&vol, &opts).expect("encoding a valid volume");
    let (b, _) = encode_volume(&vol, &opts).expect("encoding a valid volume");
    assert!(a == b, "encoding is not deterministic");
    let d = Decoder::open(&a).expect("opening a fresh file");
    let got = d
        .decode_coefficients(Budget::All)
        .expect("decoding a fresh file");
    let layout = Layout::new(dims, steps).unwrap();
    let (want, _) = transform(&vol, &layout, opts.quant * grid.h, opts.threshold);
    assert!(
        got.coeffs == want,
        "the complete file does not decode to its coefficients"
    );
});
