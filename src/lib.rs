//! libsdv: surfaces stored as progressive, wavelet-compressed signed-distance volumes.
//!
//! The method is Laney, Bertram, Duchaineau and Max, *Multiresolution Distance Volumes for
//! Progressive Surface Compression*. The pipeline's stages (see `DESIGN.md`): a mesh or scalar field becomes a signed-distance [`Volume`],
//! a wavelet transform and a distance-based threshold keep what shapes the surface, and a
//! zerotree coder writes the bits most important first.

// The stages, one module each (DESIGN.md). They are private: what a caller uses is the facade
// below (the items at the root, and five namespaces of tools); the stages themselves are reachable
// for the benches, examples and tests through the hidden `internals`.
mod codec;
mod coder;
mod distance;
mod error;
#[cfg(feature = "export")]
pub mod export;
pub mod field;
mod format;
mod geometry;
mod io;
pub mod mesh;
pub mod metric;
mod progress;
mod source;
mod stream;
pub mod surface;
mod threshold;
mod volume;
mod wavelet;

// Encoding (paper IV–VI, spec/SDV.md).
pub use codec::{
    encode_mesh, encode_mesh_to_psnr, encode_mesh_to_psnr_with, encode_mesh_with, encode_volume,
    encode_volume_against, encode_volume_against_with, encode_volume_to_psnr,
    encode_volume_to_psnr_with, encode_volume_with, lossless_volume, mesh_volume, transform, Depth,
    EncodeOptions, EncodeReport, FloorStop, Weighting, FLOOR_SAMPLES, FLOOR_TOLERANCE_DB,
    MAX_LEVELS,
};
pub use coder::Entropy;
pub use distance::{
    choose_signing, field_distance, mesh_distance, mesh_distance_with, mesh_distance_with_progress,
    DistanceOptions, DistanceStats, IsoOptions, SampleSign, SignOptions, Signing, ZeroSetRule,
};
pub use threshold::ThresholdMode;
pub use volume::{available_memory, Grid, Sizing, Volume};

// Decoding: whole files, prefixes, bytes as they arrive, any byte source (spec/SDV.md §8).
pub use codec::{Budget, Decoded, Decoder, Limits, Reconstruction, DECODE_BYTES_PER_SAMPLE};
pub use format::{Header, PassEntry, SignMethod, SubbandEntry, ThresholdMethod, UpAxis};
pub use source::{ByteSource, CallbackSource, FileSource};
pub use stream::{Status, StreamDecoder, StreamInfo};

// Errors, progress, files.
pub use error::{Class, Error, FormatError, Invalid, Lengths, Order, Result};
pub use io::write_atomic;
pub use mesh::Mesh;
pub use progress::{Counter, Progress, Reporter, Stage};

/// The stages themselves, for the benches, examples and tests: not part of the API (no
/// stability, no documentation promise).
#[doc(hidden)]
pub mod internals {
    /// The coefficient coder (paper VI, spec/SDV.md §12–§13).
    pub mod coder {
        pub use crate::coder::*;
    }
    /// The encoder and decoder stages (`transform`, ...).
    pub mod codec {
        pub use crate::codec::*;
    }
    /// The distance transform (paper IV).
    pub mod distance {
        pub use crate::distance::*;
    }
    /// The `.sdv` container (spec/SDV.md §3–§11).
    pub mod format {
        pub use crate::format::*;
    }
    /// Vector helpers.
    pub mod geometry {
        pub use crate::geometry::*;
    }
    /// The streaming decoder's helpers.
    pub mod stream {
        pub use crate::stream::*;
    }
    /// Thresholding (paper V.B).
    pub mod threshold {
        pub use crate::threshold::*;
    }
    /// Grids and volumes.
    pub mod volume {
        pub use crate::volume::*;
    }
    /// The wavelet transform (paper V.A).
    pub mod wavelet {
        pub use crate::wavelet::*;
    }
}
