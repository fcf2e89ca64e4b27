//! libsdv: surfaces stored as progressive, wavelet-compressed signed-distance volumes.
//!
//! The method is Laney, Bertram, Duchaineau and Max, *Multiresolution Distance Volumes for
//! Progressive Surface Compression*. Each module below is one stage of the pipeline
//! (see `DESIGN.md`): a mesh or scalar field becomes a signed-distance [`volume::Volume`],
//! a wavelet transform and a distance-based threshold keep what shapes the surface, and a
//! zerotree coder writes the bits most important first.

pub mod codec;
pub mod coder;
pub mod distance;
pub mod error;
#[cfg(feature = "export")]
pub mod export;
pub mod field;
pub mod format;
pub mod geometry;
pub mod io;
pub mod mesh;
pub mod metric;
pub mod progress;
pub mod source;
pub mod stream;
pub mod surface;
pub mod threshold;
pub mod volume;
pub mod wavelet;

pub use error::{Error, Result};
pub use mesh::Mesh;
pub use volume::{Grid, Volume};
