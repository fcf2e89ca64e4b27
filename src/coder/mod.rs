//! Progressive zerotree coding (paper VI): SPIHT-style set partitioning over the subband
//! hierarchy of [`Layout`], every decision through an adaptive binary range coder with
//! contexts ([`range`]), or — to measure the gain — as raw bits deflated like the paper's
//! gzip back end ([`Entropy::RawDeflate`]).
//!
//! The payload is a sequence of passes, from the top bit plane down to plane 0, each plane a
//! sorting pass then a refinement pass. Every pass is a terminated segment, so each
//! [`Pass::end`] is an exact truncation point; any byte prefix decodes, to the last decision
//! that the prefix determines; [`Resumable`] decodes a prefix that grows, each decision
//! once.
//!
//! The rooms follow the spec: `tree.rs` the coefficient tree (spec/SDV.md §12), `contexts.rs`
//! the decoder state and the contexts (§13.3, §13.5–13.6), `prediction.rs` the distance
//! prediction (§13.6a), `passes.rs` the sorting and refinement passes (§13.4), once for the
//! encoder and the decoder, `resume.rs` the resumable decoder (§13.11), `range.rs` and `raw.rs`
//! the two entropy back ends (§13.9, §13.10). `trace.rs` serves the analysis examples.

mod contexts;
mod passes;
mod prediction;
pub mod range;
mod raw;
mod resume;
mod trace;
mod tree;

pub use resume::Resumable;
#[doc(hidden)]
pub use trace::{trace, Decision, FAMILIES};

use crate::progress::Progress;
use crate::wavelet::Layout;
use crate::{Error, Result};

/// The entropy back end for the SPIHT decisions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entropy {
    /// Adaptive binary range coder with contexts ([`range`]).
    Arithmetic,
    /// Raw decision bits, MSB first, each pass padded to a byte, deflated (raw deflate, no
    /// header) with a sync flush at each pass end.
    RawDeflate,
}

impl Entropy {
    /// The coder of a HEAD `entropy` byte (spec §5): 0 arithmetic, 1 raw bits and deflate;
    /// any other value is NotSupported, never a guess.
    pub fn from_u8(code: u8) -> crate::Result<Entropy> {
        match code {
            crate::format::header::ENTROPY_ARITHMETIC => Ok(Entropy::Arithmetic),
            crate::format::header::ENTROPY_RAW_DEFLATE => Ok(Entropy::RawDeflate),
            c => Err(crate::Error::NotSupported(format!(
                "HEAD entropy coder {c} (known: 0 arithmetic, 1 raw+deflate; spec §5)"
            ))),
        }
    }
}

/// What [`encode`] does.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CoderOptions {
    /// The entropy coder (spec §13.9).
    pub entropy: Entropy,
    /// Left shift per subband `0..layout.len()`, then one for the low-pass block (index
    /// `layout.len()`); coefficients are coded as `c << w`. Empty means all 0.
    pub weights: Vec<u8>,
    /// Cut the payload at this many bytes (the result is a prefix of the full payload).
    pub max_bytes: Option<usize>,
    /// Quantisation steps per cell, [`scale`]; 0 turns the distance prediction of the
    /// arithmetic contexts off (spec/SDV.md §13.6).
    pub scale: u32,
}

/// Quantisation steps per cell, `round(cell / quant_step)` clamped to `[0, 2^16]`, from the
/// header's floats: the scale of the decoder-side distance prediction (spec/SDV.md §13.6).
pub fn scale(cell: f64, quant_step: f64) -> u32 {
    let r = (cell / quant_step).round();
    if r.is_finite() && r > 0.0 {
        r.min(65536.0) as u32
    } else {
        0
    }
}

impl Default for CoderOptions {
    fn default() -> Self {
        CoderOptions {
            entropy: Entropy::Arithmetic,
            weights: Vec::new(),
            max_bytes: None,
            scale: 0,
        }
    }
}

/// The two passes of a bit plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PassKind {
    /// Significance of LIP entries and LIS sets.
    Sorting,
    /// One more magnitude bit for coefficients significant before this plane.
    Refinement,
}

/// One complete pass in the payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pass {
    /// The bit plane.
    pub plane: u8,
    /// Sorting or refinement.
    pub kind: PassKind,
    /// Payload byte offset where the pass ends.
    pub end: usize,
}

/// The output of [`encode`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Encoded {
    /// The coded bytes.
    pub payload: Vec<u8>,
    /// Highest bit plane coded (highest set bit of any weighted magnitude; 0 if all are 0).
    pub top_plane: u8,
    /// The passes complete in `payload`, in order. Planes `top_plane..=0`, sorting then
    /// refinement each; `2 · (top_plane + 1)` passes when nothing was cut.
    pub passes: Vec<Pass>,
}

impl Encoded {
    /// The passes' ends, as [`decode`] takes them.
    pub fn ends(&self) -> Vec<usize> {
        self.passes.iter().map(|p| p.end).collect()
    }
}

/// The output of [`decode`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decoded {
    /// Reconstructed coefficients (x-fastest, `layout.dims`): exact where every plane is
    /// known, else the middle of the remaining interval; 0 where not yet significant.
    pub coeffs: Vec<i32>,
    /// Length of the shortest payload prefix that decodes to the same result.
    pub bytes_used: usize,
    /// Passes decoded completely.
    pub passes_complete: usize,
    /// True when every pass of every plane was decoded.
    pub complete: bool,
}

/// Number of passes for a top plane.
pub fn pass_count(top_plane: u8) -> usize {
    2 * (top_plane as usize + 1)
}

/// Plane and kind of pass number `k` (0-based) for a top plane; `None` past the last pass.
pub fn pass_at(top_plane: u8, k: usize) -> Option<(u8, PassKind)> {
    if k >= pass_count(top_plane) {
        return None;
    }
    let plane = top_plane - (k / 2) as u8;
    let kind = if k % 2 == 0 {
        PassKind::Sorting
    } else {
        PassKind::Refinement
    };
    Some((plane, kind))
}

/// The per-band shifts (subbands then low-pass), checked; empty means all zero.
fn band_weights(weights: &[u8], layout: &Layout) -> Result<Vec<u8>> {
    let n = layout.len() + 1;
    if weights.is_empty() {
        return Ok(vec![0; n]);
    }
    if weights.len() != n {
        return Err(Error::invalid(format!(
            "coder weights: {} entries for {} subbands plus the low-pass block (want {n})",
            weights.len(),
            layout.len()
        )));
    }
    if let Some(j) = weights.iter().position(|&w| w > 31) {
        return Err(Error::invalid(format!(
            "coder weights: shift {} for band {j} exceeds 31",
            weights[j]
        )));
    }
    Ok(weights.to_vec())
}

/// Code `coeffs` (x-fastest, `layout.dims`, Mallat-packed) progressively (paper VI).
///
/// Errors: `coeffs` not matching the layout, bad weights, a weighted magnitude of 2^32 or
/// more, or more than 2^31 coefficients.
pub fn encode(coeffs: &[i32], layout: &Layout, opts: &CoderOptions) -> Result<Encoded> {
    encode_with(coeffs, layout, opts, Progress::NONE)
}

/// [`encode`] reporting to `progress` ([`Stage::Coding`](crate::progress::Stage::Coding))
/// per pass and every few thousand list entries within one, which can cancel it
/// ([`Error::Cancelled`]). The payload is [`encode`]'s.
pub fn encode_with(
    coeffs: &[i32],
    layout: &Layout,
    opts: &CoderOptions,
    progress: Progress<'_>,
) -> Result<Encoded> {
    let weights = band_weights(&opts.weights, layout)?;
    let tree = tree::Tree::new(layout)?;
    if coeffs.len() != tree.len() {
        return Err(Error::invalid(format!(
            "coder: {} coefficients for a {}x{}x{} layout",
            coeffs.len(),
            layout.dims[0],
            layout.dims[1],
            layout.dims[2]
        )));
    }
    let max = opts.max_bytes.unwrap_or(usize::MAX);
    match opts.entropy {
        Entropy::Arithmetic => {
            let sink = range::Encoder::new();
            passes::encode(&tree, coeffs, &weights, opts.scale, sink, max, progress)
        }
        Entropy::RawDeflate => {
            let sink = raw::Sink::new();
            passes::encode(&tree, coeffs, &weights, 0, sink, max, progress)
        }
    }
}

/// Decode a (possibly truncated) payload, at most `max_passes` passes (paper VI). `ends` are
/// the listed passes' ends (the PASS index, spec/SDV.md §7), which bound the arithmetic
/// coder's segments (§13.9).
///
/// Errors only for what no prefix of a valid stream can cause: `top_plane > 31`, bad weights,
/// a layout that is too large.
#[allow(clippy::too_many_arguments)]
pub fn decode(
    payload: &[u8],
    ends: &[usize],
    layout: &Layout,
    top_plane: u8,
    weights: &[u8],
    scale: u32,
    entropy: Entropy,
    max_passes: Option<usize>,
) -> Result<Decoded> {
    decode_with(
        payload,
        ends,
        layout,
        top_plane,
        weights,
        scale,
        entropy,
        max_passes,
        Progress::NONE,
    )
}

/// [`decode`] reporting to `progress` ([`Stage::Decoding`](crate::progress::Stage::Decoding))
/// per pass, each pass's share its bytes in `payload`, and every few thousand list entries
/// within one; the callback can cancel it ([`Error::Cancelled`]).
#[allow(clippy::too_many_arguments)]
pub fn decode_with(
    payload: &[u8],
    ends: &[usize],
    layout: &Layout,
    top_plane: u8,
    weights: &[u8],
    scale: u32,
    entropy: Entropy,
    max_passes: Option<usize>,
    progress: Progress<'_>,
) -> Result<Decoded> {
    let mut d = Resumable::new(layout, top_plane, weights, scale, entropy)?;
    d.set_max_passes(max_passes);
    d.advance(payload, ends, progress)?;
    Ok(d.into_decoded())
}

#[cfg(test)]
mod tests;
