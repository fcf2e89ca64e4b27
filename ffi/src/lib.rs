//! The C ABI of libsdv (issues 7 and 22): `libsdv.so`, `libsdv.a` and `sdv.h` (generated from
//! this file by cbindgen; `tests/header.rs` fails when the committed header drifts).
//!
//! Every entry point catches panics, checks its pointers and sizes, and reports failure as an
//! [`sdv_status`] with a per-thread message ([`sdv_last_error`]); nothing aborts the host.
//! Structs that grew in a later ABI minor are read and written only as far as the caller's
//! minor knows them (the `abi_version` every constructor takes).
//!
//! This file holds the ABI's version, constants and types; the functions live by domain in
//! `error.rs` (statuses, the last error, the panic boundary `guard`, pointer checks),
//! `version.rs` (versions, status names, thread count), `mesh.rs`, `encode.rs`, `decode.rs`
//! (`sdv_decoder`, a thin layer over `libsdv::StreamDecoder`), `volume.rs` and
//! `threads.rs` (the workers of each call).
#![allow(non_camel_case_types, clippy::missing_safety_doc)]
// The negative statuses are written as casts so that cbindgen writes
// `#define SDV_ERR_NULL (sdv_status)-1`, which parses as one operand in any expression.
#![allow(clippy::unnecessary_cast)]

use libsdv::{
    Budget, EncodeOptions, Entropy, Error, Grid, Limits, Mesh, Progress, Reconstruction, Reporter,
    SignMethod, Signing, Sizing, Stage, Status, StreamDecoder, StreamInfo, UpAxis, Volume,
    DECODE_BYTES_PER_SAMPLE,
};
use std::cell::Cell;
use std::ffi::{c_char, c_void, CStr};
use std::mem::offset_of;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// The ABI version of this header: `(major << 8) | minor`. Pass it to every constructor; the
/// library refuses a caller whose major differs from its own or whose minor is newer, and
/// serves an older minor exactly as that minor's header describes (see the policy above).
pub const SDV_ABI_VERSION: u32 = 0x0101;

/// The library release this header comes with (`sdv_version()` gives the one linked). Releases
/// and ABI versions are numbered apart: see the stability policy at the top.
pub const SDV_VERSION_MAJOR: u32 = 0;
/// See `SDV_VERSION_MAJOR`.
pub const SDV_VERSION_MINOR: u32 = 1;
/// See `SDV_VERSION_MAJOR`.
pub const SDV_VERSION_PATCH: u32 = 0;

/// The most threads `sdv_set_threads` accepts; the count a call uses is also capped at the
/// machine's cores.
pub const SDV_MAX_THREADS: u32 = 256;

/// `sdv_encode_options.sign` (the default): repair the mesh, then pseudonormals where they
/// are exact (a clean closed mesh) and generalised winding numbers otherwise (open,
/// non-manifold or overlapping meshes: the solid they bound, so faces inside it or loose
/// sheets are left out). What the command line's `--sign auto` does.
pub const SDV_SIGN_AUTO: u32 = 2;
/// `sdv_encode_options.sign`: angle-weighted pseudonormals (exact for closed manifolds; the
/// surface passes through every face of an open mesh too).
pub const SDV_SIGN_PSEUDONORMAL: u32 = 0;
/// `sdv_encode_options.sign`: the paper's sign rules.
pub const SDV_SIGN_PAPER: u32 = 1;
/// `sdv_encode_options.sign`: repair, then generalised winding numbers.
pub const SDV_SIGN_WINDING: u32 = 3;
/// `sdv_encode_options.sign` (ABI 1.1): unsigned distances, for a sheet with no inside (a
/// plane, a cloth): the decoded surface is a thin closed shell around it.
pub const SDV_SIGN_UNSIGNED: u32 = 4;
/// `sdv_info.sign` (ABI 1.1): the file was encoded from a volume with its own signs (a scalar
/// field's isosurface, or `sdv_encode_volume`).
pub const SDV_SIGN_VOLUME: u32 = 5;
/// `sdv_info.sign` (ABI 1.1): the file records a sign rule this library does not know.
pub const SDV_SIGN_OTHER: u32 = 6;
/// `sdv_encode_options.entropy`: adaptive binary arithmetic coding (the default).
pub const SDV_ENTROPY_ARITHMETIC: u32 = 0;
/// `sdv_encode_options.entropy`: raw decision bits, deflated (for comparison).
pub const SDV_ENTROPY_RAW_DEFLATE: u32 = 1;
/// Decode budget: every byte present (`amount` is ignored).
pub const SDV_BUDGET_ALL: u32 = 0;
/// Decode budget: the first `amount` bytes of the file, headers included.
pub const SDV_BUDGET_BYTES: u32 = 1;
/// Decode budget: the first `amount` coding passes.
pub const SDV_BUDGET_PASSES: u32 = 2;

/// `up_axis` (ABI 1.1): the file records no up direction.
pub const SDV_UP_UNKNOWN: u32 = 0;
/// `up_axis`: +X is up.
pub const SDV_UP_POS_X: u32 = 1;
/// `up_axis`: +Y is up (glTF's convention).
pub const SDV_UP_POS_Y: u32 = 2;
/// `up_axis`: +Z is up (Blender's convention).
pub const SDV_UP_POS_Z: u32 = 3;
/// `up_axis`: -X is up.
pub const SDV_UP_NEG_X: u32 = 4;
/// `up_axis`: -Y is up.
pub const SDV_UP_NEG_Y: u32 = 5;
/// `up_axis`: -Z is up.
pub const SDV_UP_NEG_Z: u32 = 6;

/// Progress stage (ABI 1.1): the signed-distance transform of a mesh.
pub const SDV_STAGE_DISTANCE: u32 = 1;
/// Progress stage: quantisation, wavelet transform and thresholding.
pub const SDV_STAGE_TRANSFORM: u32 = 2;
/// Progress stage: coding, and fitting the file to `max_bytes` or a quality target.
pub const SDV_STAGE_CODING: u32 = 3;
/// Progress stage: decoding coefficients and the inverse wavelet transform.
pub const SDV_STAGE_DECODING: u32 = 4;
/// Progress stage: extracting the surface (marching cubes).
pub const SDV_STAGE_SURFACE: u32 = 5;

/// What a call did: `SDV_OK` (0) and `SDV_NEED_MORE` (1) are not failures; every negative
/// status is, and then `sdv_last_error()` says what went wrong and where. Later ABI minors
/// may add negative statuses: treat an unknown one as a failure.
pub type sdv_status = i32;

/// Success.
pub const SDV_OK: sdv_status = 0;
/// Not a failure: the decoder has not yet received the whole header (signature, HEAD, BAND,
/// PASS, DATA's length and tag); append more bytes. `sdv_last_error()` and
/// `sdv_info.header_bytes` say how long the header is at least (exactly, once the length
/// and tag of the last chunk before DATA are in).
pub const SDV_NEED_MORE: sdv_status = 1;
/// A required pointer argument was NULL.
pub const SDV_ERR_NULL: sdv_status = -1 as sdv_status;
/// Malformed input: a corrupt file, an index out of range, a non-finite value, a bad option.
pub const SDV_ERR_INVALID: sdv_status = -2 as sdv_status;
/// Well-formed input that this version does not support.
pub const SDV_ERR_NOT_SUPPORTED: sdv_status = -3 as sdv_status;
/// A size or count beyond a limit (refused before allocating).
pub const SDV_ERR_TOO_LARGE: sdv_status = -4 as sdv_status;
/// The caller's `SDV_ABI_VERSION` is not compatible with this library.
pub const SDV_ERR_ABI: sdv_status = -5 as sdv_status;
/// Memory could not be allocated.
pub const SDV_ERR_NO_MEMORY: sdv_status = -6 as sdv_status;
/// A file could not be read or written.
pub const SDV_ERR_IO: sdv_status = -7 as sdv_status;
/// `sdv_decoder_open` was given a prefix that ends before the payload starts.
pub const SDV_ERR_TRUNCATED: sdv_status = -8 as sdv_status;
/// A bug in libsdv (a caught panic); the handles passed in are still valid.
pub const SDV_ERR_INTERNAL: sdv_status = -9 as sdv_status;
/// (ABI 1.1) The call stopped because its progress callback asked it to; it returned nothing
/// (every out-parameter handle is NULL) and the handles passed in are unchanged.
pub const SDV_ERR_CANCELLED: sdv_status = -10 as sdv_status;

/// A progress callback (ABI 1.1): `fraction` in [0, 1] of the whole call is done, now in
/// `stage` (an `SDV_STAGE_` value). Return 0 to go on, anything else to cancel: the call then
/// returns `SDV_ERR_CANCELLED` at its next step and does not call again. Calls come from any
/// thread (a worker of the call or the calling thread), never two at once, with fractions
/// that never decrease, and never after the call has returned. The callback must not call
/// back into libsdv with the same handle, nor unwind (no C++ exception, no longjmp).
pub type sdv_progress_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, stage: u32, fraction: f64) -> i32>;

/// A triangle mesh owned by the library: `float[3]` positions and `uint32_t[3]` triangles.
pub struct sdv_mesh {
    mesh: Mesh,
}

/// A byte buffer owned by the library (an encoded `.sdv` file).
pub struct sdv_buffer {
    bytes: Vec<u8>,
}

/// A signed-distance volume owned by the library: distances in the units of the encoded mesh,
/// negative inside (see "Volumes" at the top).
pub struct sdv_volume {
    vol: Volume<f32>,
}

/// A decoder: opened on a whole file or a prefix, or fed bytes as they arrive.
// A thin layer over the library's `stream::StreamDecoder`, which holds the bytes.
pub struct sdv_decoder {
    stream: StreamDecoder,
    /// The ABI minor of the caller that created it (which fields of `sdv_info` it knows).
    minor: u32,
    /// Set by `sdv_decoder_set_memory_limit`; 0 for the default.
    memory_limit: u64,
    progress: Option<Callback>,
}

/// A regular grid: sample `(i, j, k)` sits at `origin + cell * (i, j, k)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_grid {
    /// Samples along x, y and z.
    pub dims: [usize; 3],
    /// Position of sample (0, 0, 0), in the units of the encoded mesh.
    pub origin: [f64; 3],
    /// Cell width (the same along every axis).
    pub cell: f64,
}

/// Encoder settings. Fill with `sdv_encode_options_init`, then change what you need. The
/// fields after `quant` are ABI 1.1: a caller built against 1.0 has a shorter struct, and the
/// library neither reads nor writes them for it (they take their defaults).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct sdv_encode_options {
    /// Samples along the longest axis of the grid, a margin of 3 cells on every side included
    /// (at least 8); 0 to use `cell` instead. Default 128.
    pub resolution: u32,
    /// Cell width in the mesh's units, used when `resolution` is 0. Default 0.
    pub cell: f64,
    /// Largest file size in bytes: the payload is cut to fit; 0 for no limit. Default 0. A
    /// limit below the size of the file's headers (about 1 KB) is `SDV_ERR_INVALID`; with a
    /// quality target it is `SDV_ERR_INVALID` too (one or the other).
    pub max_bytes: usize,
    /// `SDV_SIGN_AUTO` (default), `SDV_SIGN_PSEUDONORMAL`, `SDV_SIGN_PAPER`,
    /// `SDV_SIGN_WINDING` or `SDV_SIGN_UNSIGNED`. Ignored by `sdv_encode_volume`.
    pub sign: u32,
    /// `SDV_ENTROPY_ARITHMETIC` (default) or `SDV_ENTROPY_RAW_DEFLATE`.
    pub entropy: u32,
    /// Quantisation step as a fraction of the cell width. Default 1/64.
    pub quant: f64,
    /// (1.1) The up direction of the input's coordinates, recorded in the file (`SDV_UP_`
    /// values; default `SDV_UP_UNKNOWN`, which records none). The samples are not rotated.
    pub up_axis: u32,
    /// (1.1) Cut the file at the shortest prefix whose surface reaches this PSNR in dB
    /// (20·log10 of the bounding-box diagonal over the RMS surface error), as measured by the
    /// encoder against the input (a mesh, or a volume's own zero isosurface); 0 for none.
    /// What the command line's `--psnr` does. Costs about one decode and one surface
    /// comparison per pass of the file.
    pub target_psnr: f64,
    /// (1.1) The same as a relative RMS surface error (`--error`; 0.001 is 60 dB); 0 for
    /// none. At most one of `max_bytes`, `target_psnr` and `target_error` may be set.
    pub target_error: f64,
    /// (1.1) Called as the encode progresses, and can cancel it; NULL for none.
    pub progress: sdv_progress_fn,
    /// (1.1) Passed to `progress` as `user`.
    pub progress_user: *mut c_void,
}

/// What a decoder knows about its file. `up_axis` is ABI 1.1.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_info {
    /// The full-resolution grid (level 0).
    pub grid: sdv_grid,
    /// The coarsest level: levels 0 (full) to `levels` may be decoded; level `l` has cell
    /// `grid.cell * 2^l` and the same origin as level 0 (its sample `(i, j, k)` is level 0's
    /// sample `(2^l i, 2^l j, 2^l k)`).
    pub levels: u32,
    /// Coding passes in the file's index (a budget of this many passes decodes everything).
    pub passes: u32,
    /// Passes whose bytes are all present.
    pub passes_present: u32,
    /// Bytes before the payload: the smallest byte budget. Before the header is complete
    /// (`SDV_NEED_MORE`), the least it can be: exact once the length and tag of the last chunk
    /// before DATA have arrived (for files libsdv writes, the `meta` chunk's).
    pub header_bytes: usize,
    /// The size of the whole file, as its header declares it.
    pub file_bytes: usize,
    /// Bytes received so far.
    pub bytes_present: usize,
    /// 1 when every byte of the file is present and its checksum verified, else 0.
    pub complete: i32,
    /// (1.1) The up direction the file records (`SDV_UP_` values), `SDV_UP_UNKNOWN` if none.
    pub up_axis: u32,
    /// (1.1) The sign rule the file was encoded with (HEAD `sign_method`): an `SDV_SIGN_`
    /// value, never `SDV_SIGN_AUTO` (the rule auto chose is recorded). For
    /// `SDV_SIGN_UNSIGNED` files the surface `sdv_decoder_decode` returns is the level set at
    /// half a cell of the decoded grid, a shell around the sheet.
    pub sign: u32,
}

/// What one decode used.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_decode_stats {
    /// The length of the shortest prefix of the file that gives this same decode (volume,
    /// `passes_complete` and `complete`), headers included: at most the budget, and the whole
    /// file (its final checksum included) when `complete` is 1.
    pub bytes_used: usize,
    /// Coding passes decoded to their end.
    pub passes_complete: u32,
    /// 1 when the whole file was present and every pass was decoded, else 0.
    pub complete: i32,
    /// The grid of the decoded volume (coarser than the file's when `level` > 0).
    pub grid: sdv_grid,
}

// The functions, by domain (as rustls-ffi splits its crate). Declared after the types above
// and in this order so that cbindgen writes sdv.h in the order it always had.
mod error;

mod version;

mod mesh;

mod encode;

mod decode;

mod volume;

mod threads;

#[allow(unused_imports)]
use decode::*;
#[allow(unused_imports)]
use encode::*;
use error::*;
#[allow(unused_imports)]
use mesh::*;
#[allow(unused_imports)]
use version::*;
#[allow(unused_imports)]
use volume::*;

#[cfg(test)]
mod tests {
    use super::*;

    fn last_error() -> String {
        unsafe { CStr::from_ptr(sdv_last_error()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_panic_becomes_a_status_and_a_message() {
        let st = guard("sdv_test", || panic!("boom {}", 7));
        assert_eq!(st, SDV_ERR_INTERNAL);
        assert!(
            last_error().contains("sdv_test: internal error"),
            "{}",
            last_error()
        );
        assert!(last_error().contains("boom 7"));
        assert_eq!(guard_value("sdv_test", 5usize, || panic!("x")), 5);
    }

    #[test]
    fn failures_set_the_message_and_successes_keep_it() {
        let st = guard("sdv_a", || Err(fail(SDV_ERR_INVALID, "bad\0thing")));
        assert_eq!(st, SDV_ERR_INVALID);
        assert_eq!(last_error(), "sdv_a: bad\\0thing");
        assert_eq!(guard("sdv_b", || Ok(SDV_OK)), SDV_OK);
        assert_eq!(last_error(), "sdv_a: bad\\0thing");
        let p = sdv_last_error();
        guard("sdv_c", || Err(fail(SDV_ERR_INVALID, "é".repeat(2000))));
        assert_eq!(p, sdv_last_error(), "the buffer is overwritten in place");
        let e = last_error();
        assert!(
            e.len() < ERROR_CAP && e.len() > 1000 && e.ends_with('é'),
            "{e}"
        );
    }

    #[test]
    fn abi_versions() {
        assert!(check_abi(SDV_ABI_VERSION).is_ok());
        assert!(check_abi(SDV_ABI_VERSION & !0xff).is_ok());
        for bad in [0, SDV_ABI_VERSION + 1, SDV_ABI_VERSION + 0x100, u32::MAX] {
            assert_eq!(check_abi(bad).err().map(|f| f.status), Some(SDV_ERR_ABI));
        }
    }

    #[test]
    fn slices_are_checked() {
        let v = [1.0f32, 2.0, 3.0];
        unsafe {
            assert_eq!(slice(v.as_ptr(), 3, "v").ok().unwrap(), &v);
            assert!(slice::<f32>(std::ptr::null(), 0, "v")
                .ok()
                .unwrap()
                .is_empty());
            assert_eq!(
                slice::<f32>(std::ptr::null(), 1, "v").err().unwrap().status,
                SDV_ERR_NULL
            );
            let odd = (v.as_ptr() as *const u8).add(1) as *const f32;
            assert_eq!(slice(odd, 1, "v").err().unwrap().status, SDV_ERR_INVALID);
            assert_eq!(
                slice(v.as_ptr(), usize::MAX / 2, "v").err().unwrap().status,
                SDV_ERR_TOO_LARGE
            );
        }
    }

    #[test]
    fn thread_counts_are_bounded() {
        assert_eq!(sdv_set_threads(SDV_MAX_THREADS + 1), SDV_ERR_INVALID);
        assert!(last_error().contains("SDV_MAX_THREADS"), "{}", last_error());
        assert_eq!(sdv_get_threads(), 1);
        assert_eq!(sdv_set_threads(SDV_MAX_THREADS), SDV_OK);
        assert_eq!(sdv_get_threads(), threads::cores().min(SDV_MAX_THREADS));
        assert_eq!(sdv_set_threads(0), SDV_OK);
        assert_eq!(sdv_get_threads(), 1);
    }

    #[test]
    fn old_callers_see_only_their_fields() {
        let mut o = std::mem::MaybeUninit::<sdv_encode_options>::uninit();
        let p = o.as_mut_ptr();
        let size = std::mem::size_of::<sdv_encode_options>();
        unsafe { p.cast::<u8>().write_bytes(0xAA, size) };
        assert_eq!(unsafe { sdv_encode_options_init(0x0100, p) }, SDV_OK);
        let known = options_len(0);
        let bytes = unsafe { std::slice::from_raw_parts(p.cast::<u8>(), size) };
        assert!(
            bytes[known..].iter().all(|&b| b == 0xAA),
            "1.1 fields untouched"
        );
        assert_eq!(known, 40);
        assert_eq!(info_len(0), 100);
        // What a 1.0 caller's bytes mean: the known fields, the rest defaults.
        let read = unsafe { read_prefix(p, default_options(), known) };
        assert_eq!(read.sign, SDV_SIGN_AUTO);
        assert_eq!(read.target_psnr, 0.0);
        assert!(read.progress.is_none());
    }

    #[test]
    fn status_names_match_the_enum() {
        for (s, want) in [
            (SDV_OK, "SDV_OK"),
            (SDV_NEED_MORE, "SDV_NEED_MORE"),
            (SDV_ERR_NULL, "SDV_ERR_NULL"),
            (SDV_ERR_INTERNAL, "SDV_ERR_INTERNAL"),
            (SDV_ERR_TRUNCATED, "SDV_ERR_TRUNCATED"),
            (SDV_ERR_CANCELLED, "SDV_ERR_CANCELLED"),
        ] {
            let name = unsafe { CStr::from_ptr(sdv_status_name(s)) };
            assert_eq!(name.to_str().unwrap(), want);
        }
    }
}
