//! Reversible integer LeGall 5/3 lifting (paper V.A): quantisation, the lifting steps and the
//! subband layout.

pub mod estimate;
pub mod layout;
pub mod lifting;
pub mod quantize;

pub use layout::{Layout, Region, Step};
pub use lifting::{forward, inverse, inverse_into, inverse_to};
pub use quantize::{dequantize, quantize};
