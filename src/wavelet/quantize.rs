//! Quantisation of distances to integers before the reversible lifting (paper V.A; DESIGN.md,
//! "Wavelet").
//!
//! A distance `d` (world units) becomes `round(d / q)`, clamped to `±`[`MAX_QUANT`]. The clamp
//! keeps every value inside the integer transform far from `i32` overflow:
//!
//! * one 5/3 lifting step maps a line whose samples are bounded by `M` to low-pass values
//!   bounded by `‖h̃‖₁·M + 3/4` and high-pass values bounded by `‖g̃‖₁·M + 1/2`, where `h̃`
//!   and `g̃` are the analysis filters (paper eq. 4 and 6) and the constants bound the floors;
//! * iterated along one axis the equivalent low-pass filter's `ℓ¹` norm rises from 1.5 and
//!   converges below [`LOWPASS_GAIN_1D`] (1.716 after 12 levels), the equivalent high-pass
//!   filter's below [`HIGHPASS_GAIN_1D`] (2.867);
//! * the 3-D transform is separable, so a low-pass value is bounded by `1.72³·M ≈ 5.1·M` and
//!   a high-pass coefficient by `2.87·1.72²·M ≈ 8.5·M`; the rounding terms add at most a few
//!   hundred in total for any number of steps that fits in a volume.
//!
//! With `M = 2²⁴` every coefficient stays below `2²⁷·1.1 < 2²⁸` and every intermediate sum
//! (two low-pass values) below `2²⁸`: three bits of headroom for the coder's per-subband weight
//! shifts. Distances that far from the surface (2²⁴ steps of `q`) are discarded by the
//! threshold anyway. The bound is checked by a test from the filters themselves.

use crate::{Error, Result};
use rayon::prelude::*;

/// Largest magnitude of a quantised distance, `2²⁴`.
pub const MAX_QUANT: i32 = 1 << 24;

/// Upper bound of the `ℓ¹` norm of the iterated 1-D analysis low-pass filter, any depth.
pub const LOWPASS_GAIN_1D: f64 = 1.72;

/// Upper bound of the `ℓ¹` norm of the iterated 1-D analysis high-pass filter, any depth.
pub const HIGHPASS_GAIN_1D: f64 = 2.87;

/// Bound on the magnitude of every coefficient the forward transform makes from quantised
/// input (see the module documentation): `2²⁸`.
pub const MAX_COEFF: i32 = 1 << 28;

/// Checks that `q` is a usable quantisation step: finite and positive.
pub fn check_step(q: f64) -> Result<()> {
    if q.is_finite() && q > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "quantisation step {q} must be finite and positive"
        )))
    }
}

/// Quantises distances with step `q`: `round(d / q)` (half away from zero), clamped to
/// `±`[`MAX_QUANT`], and never 0: a result of 0 becomes −1 for a negative distance and +1
/// otherwise, so no sample changes side. Infinities clamp, NaN becomes +1.
///
/// # Panics
/// If `q` is not finite and positive (see [`check_step`]).
pub fn quantize(dist: &[f32], q: f64) -> Vec<i32> {
    assert!(
        check_step(q).is_ok(),
        "quantisation step {q} is not positive"
    );
    let inv = 1.0 / q;
    let lim = MAX_QUANT as f64;
    dist.par_iter()
        .map(|&d| {
            let v = (d as f64 * inv).round().clamp(-lim, lim);
            // NaN stays NaN through clamp; `as` maps it to 0.
            match v as i32 {
                // Never 0: every sample stays at least one quantum on its own side (0 and above
                // is outside), so a sample just inside cannot round onto the outside and a
                // one-sample component survives a complete decode. The surface moves by < q.
                0 if d < 0.0 => -1,
                0 => 1,
                v => v,
            }
        })
        .collect()
}

/// The distances `c · q` of quantised values.
pub fn dequantize(c: &[i32], q: f64) -> Vec<f32> {
    c.par_iter().map(|&v| (v as f64 * q) as f32).collect()
}

/// [`dequantize`] in the buffer of `c` (no second volume in memory).
pub fn dequantize_into(c: Vec<i32>, q: f64) -> Vec<f32> {
    c.into_iter().map(|v| (v as f64 * q) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ℓ¹` norms of the iterated analysis filters `h̃(z)·h̃(z²)·…` and of the high-pass
    /// `g̃(z^{2^{k-1}})·h̃(z)…h̃(z^{2^{k-2}})`, levels `1..=levels`.
    fn cascade_norms(levels: usize) -> Vec<(f64, f64)> {
        let ht = [-0.125, 0.25, 0.75, 0.25, -0.125];
        let gt = [-0.5, 1.0, -0.5];
        let conv = |a: &[f64], f: &[f64], s: usize| {
            let mut o = vec![0.0; a.len() + (f.len() - 1) * s];
            for (i, x) in a.iter().enumerate() {
                for (k, y) in f.iter().enumerate() {
                    o[i + k * s] += x * y;
                }
            }
            o
        };
        let mut low = vec![1.0];
        let mut out = Vec::new();
        for k in 0..levels {
            let high = conv(&low, &gt, 1 << k);
            low = conv(&low, &ht, 1 << k);
            let n = |v: &[f64]| v.iter().map(|x: &f64| x.abs()).sum::<f64>();
            out.push((n(&low), n(&high)));
        }
        out
    }

    #[test]
    fn documented_gains_bound_the_filters() {
        let norms = cascade_norms(12);
        for &(l, h) in &norms {
            assert!(l < LOWPASS_GAIN_1D && h < HIGHPASS_GAIN_1D, "{l} {h}");
        }
        // Increments shrink geometrically: the limit is within 1e-3 of level 12.
        let (l11, h11) = norms[10];
        let (l12, h12) = norms[11];
        assert!(l12 - l11 < 1e-3 && h12 - h11 < 1e-3);
        assert!(l12 + 2e-3 < LOWPASS_GAIN_1D && h12 + 2e-3 < HIGHPASS_GAIN_1D);
        // The bound of the module documentation, with the rounding allowance.
        let m = MAX_QUANT as f64;
        let low3 = LOWPASS_GAIN_1D.powi(3);
        let high = HIGHPASS_GAIN_1D * LOWPASS_GAIN_1D.powi(2);
        assert!(high * m + 1000.0 < MAX_COEFF as f64);
        assert!(2.0 * low3 * m + 1000.0 < MAX_COEFF as f64);
    }

    #[test]
    fn round_trip_within_half_a_step() {
        let q = 0.01;
        let d: Vec<f32> = (0..1000).map(|i| (i as f32 - 500.0) * 0.00731).collect();
        let back = dequantize(&quantize(&d, q), q);
        for (a, b) in d.iter().zip(&back) {
            // Near zero a sample is held one step on its own side.
            let bound = if a.abs() < 0.5 * q as f32 { q } else { 0.5 * q };
            assert!((a - b).abs() <= bound as f32 + 1e-6, "{a} {b}");
        }
    }

    #[test]
    fn no_sample_quantises_to_zero_or_changes_side() {
        let d = [-1e-9f32, -0.004, 0.0, 1e-9, 0.004, -0.006, 0.006];
        assert_eq!(quantize(&d, 0.01), vec![-1, -1, 1, 1, 1, -1, 1]);
    }

    #[test]
    fn clamps_and_non_finite() {
        let c = quantize(
            &[1e30, -1e30, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 2.5],
            1.0,
        );
        assert_eq!(c, vec![MAX_QUANT, -MAX_QUANT, MAX_QUANT, -MAX_QUANT, 1, 3]);
        assert!(check_step(0.0).is_err());
        assert!(check_step(f64::NAN).is_err());
        assert!(check_step(1e-3).is_ok());
    }
}
