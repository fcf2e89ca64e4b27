//! The encoder's decisions one by one, for the analysis examples (`examples/coder_*.rs`):
//! not part of the format's API.

use super::contexts::{CONTEXTS, LIP, OFFSPRING, REFINE, SET_A, SET_B, SIGN};
use super::passes::{encode, Sink};
use super::range::Context;
use super::tree::Tree;
use super::{band_weights, CoderOptions};
use crate::progress::Progress;
use crate::wavelet::Layout;
use crate::Result;

/// The context families of spec/SDV.md §13.6: the first context of each and its name, then
/// [`CONTEXTS`] (the end of the last).
#[doc(hidden)]
pub const FAMILIES: [(usize, &str); 7] = [
    (LIP, "lip"),
    (OFFSPRING, "offspring"),
    (SET_A, "set A"),
    (SET_B, "set B"),
    (SIGN, "sign"),
    (REFINE, "refinement"),
    (CONTEXTS, ""),
];

/// One decision as the arithmetic encoder codes it.
#[doc(hidden)]
#[derive(Clone, Copy, Debug)]
pub struct Decision {
    /// The pass (0-based, spec/SDV.md §13.4).
    pub pass: usize,
    /// Its context (spec/SDV.md §13.6), `0..CONTEXTS`.
    pub context: usize,
    pub bit: bool,
    /// The context's probability of a 0 before the decision, scaled by 2^15.
    pub p0: u32,
    /// A significance or set decision about a coefficient or set that is all zero.
    pub zero: bool,
}

impl Decision {
    /// Its ideal cost in bits, `−log2` of the probability the context gave it.
    pub fn cost(&self) -> f64 {
        let p0 = self.p0 as f64 / 32768.0;
        -(if self.bit { 1.0 - p0 } else { p0 }).log2()
    }
}

/// A sink that reports each decision.
struct Tracer<F> {
    f: F,
    base: usize,
    pass: usize,
    zero: bool,
}

impl<F: FnMut(Decision) + Send> Sink for Tracer<F> {
    fn put(&mut self, bit: bool, ctx: &mut Context) {
        let at = ctx as *const Context as usize;
        let context = (at - self.base) / std::mem::size_of::<Context>();
        (self.f)(Decision {
            pass: self.pass,
            context,
            bit,
            p0: ctx.p0(),
            zero: self.zero,
        });
        self.zero = false;
        ctx.update(bit);
    }
    fn end_pass(&mut self) {
        self.pass += 1;
    }
    fn written(&self) -> usize {
        0
    }
    fn finish(self, _complete: bool) -> Vec<u8> {
        Vec::new()
    }
    fn table(&mut self, ctx: &[Context]) {
        self.base = ctx.as_ptr() as usize;
    }
    fn about(&mut self, zero: bool) {
        self.zero = zero;
    }
}

/// Calls `f` with every decision that [`encode`](super::encode) codes for `coeffs` with
/// `opts` (arithmetic, its weights and scale; `max_bytes` ignored), in order.
#[doc(hidden)]
pub fn trace(
    coeffs: &[i32],
    layout: &Layout,
    opts: &CoderOptions,
    f: impl FnMut(Decision) + Send,
) -> Result<()> {
    let weights = band_weights(&opts.weights, layout)?;
    let tree = Tree::new(layout)?;
    if coeffs.len() != tree.len() {
        return Err(crate::Error::invalid(format!(
            "trace: {} coefficients for {} in the layout",
            coeffs.len(),
            tree.len()
        )));
    }
    let sink = Tracer {
        f,
        base: 0,
        pass: 0,
        zero: false,
    };
    encode(
        &tree,
        coeffs,
        &weights,
        opts.scale,
        sink,
        usize::MAX,
        Progress::NONE,
    )?;
    Ok(())
}
