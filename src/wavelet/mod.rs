//! Reversible integer LeGall 5/3 lifting (paper V.A).

pub mod layout;

pub use layout::{Layout, Region, Step};
