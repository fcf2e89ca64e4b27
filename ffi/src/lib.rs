//! The C ABI of libsdv (issues 7 and 22): `libsdv.so`, `libsdv.a` and `sdv.h` (generated from
//! this file by cbindgen; `tests/header.rs` fails when the committed header drifts).
//!
//! Every entry point catches panics, checks its pointers and sizes, and reports failure as an
//! [`sdv_status`] with a per-thread message ([`sdv_last_error`]); nothing aborts the host.
//! Structs that grew in a later ABI minor are read and written only as far as the caller's
//! minor knows them (the `abi_version` every constructor takes).
#![allow(non_camel_case_types, clippy::missing_safety_doc)]
// The negative statuses are written as casts so that cbindgen writes
// `#define SDV_ERR_NULL (sdv_status)-1`, which parses as one operand in any expression.
#![allow(clippy::unnecessary_cast)]

mod threads;

use libsdv::codec::{self, Budget, EncodeOptions, Limits, Reconstruction, DECODE_BYTES_PER_SAMPLE};
use libsdv::coder::Entropy;
use libsdv::distance::Signing;
use libsdv::format::header::{self, UpAxis};
use libsdv::progress::{Progress, Reporter, Stage};
use libsdv::stream::{Status, StreamDecoder, StreamInfo};
use libsdv::volume::Sizing;
use libsdv::{Error, Grid, Mesh, Volume};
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

// ---------------------------------------------------------------------------------------------
// Errors, panics and pointer checks.

/// A failed call: its status and message.
struct Fail {
    status: sdv_status,
    msg: String,
}

type R<T> = std::result::Result<T, Fail>;

fn fail(status: sdv_status, msg: impl Into<String>) -> Fail {
    Fail {
        status,
        msg: msg.into(),
    }
}

impl From<Error> for Fail {
    fn from(e: Error) -> Fail {
        let status = match &e {
            Error::Io { .. } => SDV_ERR_IO,
            Error::Invalid(_) | Error::Truncated { .. } => SDV_ERR_INVALID,
            Error::NotSupported(_) => SDV_ERR_NOT_SUPPORTED,
            Error::TooLarge(_) => SDV_ERR_TOO_LARGE,
            Error::Cancelled => SDV_ERR_CANCELLED,
        };
        fail(status, e.to_string())
    }
}
/// Bytes of the per-thread message buffer, its terminating NUL included.
const ERROR_CAP: usize = 1024;

thread_local! {
    /// The last message, NUL-terminated, overwritten in place: a pointer that
    /// [`sdv_last_error`] handed out never dangles while its thread lives.
    static LAST_ERROR: Cell<[u8; ERROR_CAP]> = const { Cell::new([0; ERROR_CAP]) };
}

fn set_error(msg: &str) {
    let msg = msg.replace('\0', "\\0");
    let mut cut = msg.len().min(ERROR_CAP - 1);
    while !msg.is_char_boundary(cut) {
        cut -= 1;
    }
    let mut buf = [0u8; ERROR_CAP];
    buf[..cut].copy_from_slice(&msg.as_bytes()[..cut]);
    let _ = LAST_ERROR.try_with(|e| e.set(buf));
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Runs one entry point: a failure or a panic becomes its status and the thread's message.
fn run<T>(name: &str, f: impl FnOnce() -> R<T>) -> Result<T, sdv_status> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => {
            set_error(&format!("{name}: {}", e.msg));
            Err(e.status)
        }
        Err(p) => {
            let text = panic_text(p.as_ref());
            // Dropping a payload can itself panic; keep that inside too.
            let _ = catch_unwind(AssertUnwindSafe(move || drop(p)));
            set_error(&format!("{name}: internal error (please report): {text}"));
            Err(SDV_ERR_INTERNAL)
        }
    }
}

/// [`run`] for an entry point that returns a status.
fn guard(name: &str, f: impl FnOnce() -> R<sdv_status>) -> sdv_status {
    run(name, f).unwrap_or_else(|s| s)
}

/// [`run`] for an entry point that returns a value, `fallback` on failure.
fn guard_value<T>(name: &str, fallback: T, f: impl FnOnce() -> R<T>) -> T {
    run(name, f).unwrap_or(fallback)
}

/// Runs `f` on the worker threads `sdv_set_threads` asked for, all joined before this returns.
fn parallel<T: Send>(f: impl FnOnce() -> T + Send) -> R<T> {
    threads::parallel(f).map_err(|e| fail(SDV_ERR_NO_MEMORY, e))
}

fn null(what: &str) -> Fail {
    fail(SDV_ERR_NULL, format!("{what} is NULL"))
}

fn check_abi(abi_version: u32) -> R<()> {
    let (major, minor) = (abi_version >> 8, abi_version & 0xff);
    let (ours, our_minor) = (SDV_ABI_VERSION >> 8, SDV_ABI_VERSION & 0xff);
    if major != ours || minor > our_minor {
        return Err(fail(
            SDV_ERR_ABI,
            format!(
                "ABI version {major}.{minor} ({abi_version:#06x}) asked for, but this library \
                 implements {ours}.{our_minor}: rebuild against its sdv.h"
            ),
        ));
    }
    Ok(())
}

/// `len` elements at `ptr` (NULL allowed when `len` is 0), checked for NULL, alignment and size.
unsafe fn slice<'a, T>(ptr: *const T, len: usize, what: &str) -> R<&'a [T]> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(null(what));
    }
    if (ptr as usize) % std::mem::align_of::<T>() != 0 {
        return Err(fail(
            SDV_ERR_INVALID,
            format!(
                "{what} is not aligned to {} bytes",
                std::mem::align_of::<T>()
            ),
        ));
    }
    match len.checked_mul(std::mem::size_of::<T>()) {
        Some(b) if b <= isize::MAX as usize => Ok(std::slice::from_raw_parts(ptr, len)),
        _ => Err(fail(
            SDV_ERR_TOO_LARGE,
            format!("{what}: {len} elements do not fit in memory"),
        )),
    }
}

/// A reference through a handle pointer, or `SDV_ERR_NULL`.
unsafe fn handle<'a, T>(ptr: *const T, what: &str) -> R<&'a T> {
    ptr.as_ref().ok_or_else(|| null(what))
}

unsafe fn handle_mut<'a, T>(ptr: *mut T, what: &str) -> R<&'a mut T> {
    ptr.as_mut().ok_or_else(|| null(what))
}

/// Checks an out-parameter and sets it to NULL, so a failure leaves NULL there.
unsafe fn out_param<'a, T>(ptr: *mut *mut T, what: &str) -> R<&'a mut *mut T> {
    let out = ptr.as_mut().ok_or_else(|| null(what))?;
    *out = std::ptr::null_mut();
    Ok(out)
}

fn boxed<T>(v: T) -> *mut T {
    Box::into_raw(Box::new(v))
}

/// A vector of `n` copies of the elements from `f`, failing instead of aborting when memory
/// runs out.
fn try_vec<T>(n: usize, what: &str) -> R<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        fail(
            SDV_ERR_NO_MEMORY,
            format!("{what}: cannot allocate {n} elements"),
        )
    })?;
    Ok(v)
}

unsafe fn path_arg(path: *const c_char, what: &str) -> R<PathBuf> {
    if path.is_null() {
        return Err(null(what));
    }
    let bytes = CStr::from_ptr(path).to_bytes();
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        Ok(PathBuf::from(std::ffi::OsStr::from_bytes(bytes)))
    }
    #[cfg(not(unix))]
    {
        std::str::from_utf8(bytes)
            .map(PathBuf::from)
            .map_err(|_| fail(SDV_ERR_INVALID, format!("{what} is not UTF-8")))
    }
}

fn grid_of(g: &Grid) -> sdv_grid {
    sdv_grid {
        dims: g.dims,
        origin: g.origin,
        cell: g.h,
    }
}

/// The ABI minor of a version `check_abi` accepted.
fn minor_of(abi_version: u32) -> u32 {
    abi_version & 0xff
}

/// Bytes of `sdv_encode_options` a caller of ABI minor `minor` knows.
fn options_len(minor: u32) -> usize {
    match minor {
        0 => offset_of!(sdv_encode_options, up_axis),
        _ => std::mem::size_of::<sdv_encode_options>(),
    }
}

/// Bytes of `sdv_info` a caller of ABI minor `minor` knows.
fn info_len(minor: u32) -> usize {
    match minor {
        0 => offset_of!(sdv_info, up_axis),
        _ => std::mem::size_of::<sdv_info>(),
    }
}

/// `*dst = value`, writing only its first `len` bytes (the fields the caller knows).
unsafe fn write_prefix<T: Copy>(dst: *mut T, value: &T, len: usize) {
    std::ptr::copy_nonoverlapping(
        (value as *const T).cast::<u8>(),
        dst.cast::<u8>(),
        len.min(std::mem::size_of::<T>()),
    );
}

/// `*src`'s first `len` bytes over `default` (the fields the caller knows).
unsafe fn read_prefix<T: Copy>(src: *const T, default: T, len: usize) -> T {
    let mut v = default;
    std::ptr::copy_nonoverlapping(
        src.cast::<u8>(),
        (&mut v as *mut T).cast::<u8>(),
        len.min(std::mem::size_of::<T>()),
    );
    v
}

fn stage_code(s: Stage) -> u32 {
    match s {
        Stage::Distance => SDV_STAGE_DISTANCE,
        Stage::Transform => SDV_STAGE_TRANSFORM,
        Stage::Coding => SDV_STAGE_CODING,
        Stage::Decoding => SDV_STAGE_DECODING,
        Stage::Surface => SDV_STAGE_SURFACE,
    }
}

/// A C progress callback and its user pointer.
#[derive(Clone, Copy)]
struct Callback {
    f: unsafe extern "C" fn(*mut c_void, u32, f64) -> i32,
    user: *mut c_void,
}

// SAFETY: the caller promises the callback may be called from any thread with its `user`
// (sdv.h); the reporter never calls it twice at once.
unsafe impl Send for Callback {}
unsafe impl Sync for Callback {}

impl Callback {
    fn new(f: sdv_progress_fn, user: *mut c_void) -> Option<Callback> {
        f.map(|f| Callback { f, user })
    }

    /// Calls the callback: true to go on.
    fn call(&self, stage: Stage, fraction: f64) -> bool {
        // SAFETY: the caller's callback, called as sdv.h describes.
        unsafe { (self.f)(self.user, stage_code(stage), fraction) == 0 }
    }
}

/// Runs `f` with the progress of `cb` (or none), and maps the library's cancellation to
/// `SDV_ERR_CANCELLED`.
fn with_progress<T>(
    cb: Option<Callback>,
    f: impl FnOnce(Progress<'_>) -> libsdv::Result<T>,
) -> R<T> {
    match cb {
        None => Ok(f(Progress::NONE)?),
        Some(cb) => {
            let reporter = Reporter::new(move |stage, fraction| cb.call(stage, fraction));
            let out = f(reporter.progress());
            if reporter.cancelled() {
                return Err(fail(
                    SDV_ERR_CANCELLED,
                    "cancelled: the progress callback returned nonzero",
                ));
            }
            Ok(out?)
        }
    }
}

/// The `SDV_SIGN_` value of a HEAD `sign_method` byte (spec §5).
fn sign_code(method: u8) -> u32 {
    match method {
        header::SIGN_PAPER => SDV_SIGN_PAPER,
        header::SIGN_PSEUDONORMAL => SDV_SIGN_PSEUDONORMAL,
        header::SIGN_WINDING => SDV_SIGN_WINDING,
        header::SIGN_UNSIGNED => SDV_SIGN_UNSIGNED,
        header::SIGN_SCALAR => SDV_SIGN_VOLUME,
        _ => SDV_SIGN_OTHER,
    }
}

fn up_code(up: Option<UpAxis>) -> u32 {
    UpAxis::to_u8(up) as u32
}

fn up_axis(code: u32, what: &str) -> R<Option<UpAxis>> {
    u8::try_from(code)
        .ok()
        .and_then(|c| UpAxis::from_u8(c).ok())
        .ok_or_else(|| {
            fail(
                SDV_ERR_INVALID,
                format!("{what} {code} is not an SDV_UP_ value (0 to 6)"),
            )
        })
}

// ---------------------------------------------------------------------------------------------
// Versions, errors and threads.

const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut v = 0u32;
    let mut i = 0;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

const VERSION: u32 = (parse_u32(env!("CARGO_PKG_VERSION_MAJOR")) << 16)
    | (parse_u32(env!("CARGO_PKG_VERSION_MINOR")) << 8)
    | parse_u32(env!("CARGO_PKG_VERSION_PATCH"));

const _: () = assert!(
    VERSION == (SDV_VERSION_MAJOR << 16) | (SDV_VERSION_MINOR << 8) | SDV_VERSION_PATCH,
    "SDV_VERSION_* must match the crate's version in ffi/Cargo.toml"
);

/// The library's version as `(major << 16) | (minor << 8) | patch`.
#[no_mangle]
pub extern "C" fn sdv_version() -> u32 {
    VERSION
}

/// The library's version as a static string, such as "0.1.0".
#[no_mangle]
pub extern "C" fn sdv_version_string() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The ABI version the library implements (compare with `SDV_ABI_VERSION`).
#[no_mangle]
pub extern "C" fn sdv_abi_version() -> u32 {
    SDV_ABI_VERSION
}

/// The message of the most recent failure (or `SDV_NEED_MORE`) on the calling thread, or ""
/// if there was none; never NULL. Calls that succeed leave it unchanged. The buffer is owned by
/// the library and stays valid while the calling thread lives; the next failing call on this
/// thread overwrites it in place (messages longer than 1023 bytes are cut).
#[no_mangle]
pub extern "C" fn sdv_last_error() -> *const c_char {
    static EMPTY: &CStr = c"";
    catch_unwind(|| LAST_ERROR.try_with(|e| e.as_ptr() as *const c_char).ok())
        .ok()
        .flatten()
        .unwrap_or(EMPTY.as_ptr())
}

/// A short static name for `status`, such as "SDV_ERR_INVALID"; never NULL.
#[no_mangle]
pub extern "C" fn sdv_status_name(status: sdv_status) -> *const c_char {
    let s: &CStr = match status {
        SDV_OK => c"SDV_OK",
        SDV_NEED_MORE => c"SDV_NEED_MORE",
        SDV_ERR_NULL => c"SDV_ERR_NULL",
        SDV_ERR_INVALID => c"SDV_ERR_INVALID",
        SDV_ERR_NOT_SUPPORTED => c"SDV_ERR_NOT_SUPPORTED",
        SDV_ERR_TOO_LARGE => c"SDV_ERR_TOO_LARGE",
        SDV_ERR_ABI => c"SDV_ERR_ABI",
        SDV_ERR_NO_MEMORY => c"SDV_ERR_NO_MEMORY",
        SDV_ERR_IO => c"SDV_ERR_IO",
        SDV_ERR_TRUNCATED => c"SDV_ERR_TRUNCATED",
        SDV_ERR_INTERNAL => c"SDV_ERR_INTERNAL",
        SDV_ERR_CANCELLED => c"SDV_ERR_CANCELLED",
        _ => c"(unknown status)",
    };
    s.as_ptr()
}

/// Sets how many threads each later encode, decode, mesh read and surface extraction uses,
/// for every thread of the process: 0 or 1 (the default) one worker, `n` up to
/// `SDV_MAX_THREADS` that many, but never more than the machine's cores
/// (`sdv_get_threads()` says what was set). Each call starts its workers and joins them
/// before it returns, so no libsdv thread outlives a call. May be called at any time from any
/// thread: calls already running keep the count they started with. `n` above
/// `SDV_MAX_THREADS` is `SDV_ERR_INVALID` and changes nothing. (ABI 1.0 declared this
/// function `void`; its callers may ignore the status.)
#[no_mangle]
pub extern "C" fn sdv_set_threads(n: u32) -> sdv_status {
    guard("sdv_set_threads", || {
        if n > SDV_MAX_THREADS {
            return Err(fail(
                SDV_ERR_INVALID,
                format!(
                    "{n} threads asked for; at most SDV_MAX_THREADS ({SDV_MAX_THREADS}) are \
                     allowed, and this machine has {} cores",
                    threads::cores()
                ),
            ));
        }
        threads::set(n);
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) The worker threads each call uses now: what `sdv_set_threads` asked for, capped
/// at the machine's cores; 1 by default.
#[no_mangle]
pub extern "C" fn sdv_get_threads() -> u32 {
    threads::get()
}

// ---------------------------------------------------------------------------------------------
// Meshes.

/// Reads a mesh file (OBJ, PLY, OFF, STL, glTF/GLB, optionally gzipped `.gz`), chosen by
/// extension. On success `*out` is a new mesh to free with `sdv_mesh_free`; on failure NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_read_file(
    abi_version: u32,
    path: *const c_char,
    out: *mut *mut sdv_mesh,
) -> sdv_status {
    guard("sdv_mesh_read_file", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        let path = path_arg(path, "path")?;
        let mesh = parallel(|| libsdv::mesh::read(&path))??;
        *out = boxed(sdv_mesh { mesh });
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) Reads a mesh from the `size` bytes at `data`, in `format`: "obj", "ply", "off",
/// "stl", "glb" or "gltf" (a `.gltf` whose buffers are embedded as data URIs), each also with
/// ".gz" appended for gzipped bytes (case-insensitive). The bytes are only read during the
/// call. On success `*out` is a new mesh to free with `sdv_mesh_free`; on failure NULL. An
/// unknown format is `SDV_ERR_NOT_SUPPORTED`, malformed bytes `SDV_ERR_INVALID` with the
/// line or offset.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_read_memory(
    abi_version: u32,
    data: *const u8,
    size: usize,
    format: *const c_char,
    out: *mut *mut sdv_mesh,
) -> sdv_status {
    guard("sdv_mesh_read_memory", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        if format.is_null() {
            return Err(null("format"));
        }
        let format = CStr::from_ptr(format).to_bytes();
        let ok = !format.is_empty()
            && format.len() <= 16
            && format
                .iter()
                .all(|c| c.is_ascii_alphanumeric() || *c == b'.');
        if !ok {
            return Err(fail(
                SDV_ERR_NOT_SUPPORTED,
                format!(
                    "format \"{}\" is not a mesh format (obj, ply, off, stl, glb or gltf, \
                     optionally with .gz)",
                    String::from_utf8_lossy(&format[..format.len().min(32)])
                ),
            ));
        }
        let name = format!("(memory).{}", String::from_utf8_lossy(format));
        let bytes = slice(data, size, "data")?;
        let mesh = parallel(|| libsdv::mesh::read_bytes(&name, bytes))??;
        *out = boxed(sdv_mesh { mesh });
        Ok(SDV_OK)
    })
}

/// Writes `mesh` as binary PLY (`.ply`) or OBJ (`.obj`), chosen by extension. A failure leaves
/// no partial file.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_write_file(
    mesh: *const sdv_mesh,
    path: *const c_char,
) -> sdv_status {
    guard("sdv_mesh_write_file", || {
        let mesh = handle(mesh, "mesh")?;
        let path = path_arg(path, "path")?;
        parallel(|| libsdv::mesh::write(&path, &mesh.mesh))??;
        Ok(SDV_OK)
    })
}
/// Number of vertices; 0 when `mesh` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_vertex_count(mesh: *const sdv_mesh) -> usize {
    guard_value("sdv_mesh_vertex_count", 0, || {
        Ok(handle(mesh, "mesh")?.mesh.positions.len())
    })
}

/// Number of triangles; 0 when `mesh` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_triangle_count(mesh: *const sdv_mesh) -> usize {
    guard_value("sdv_mesh_triangle_count", 0, || {
        Ok(handle(mesh, "mesh")?.mesh.triangles.len())
    })
}

/// `3 * sdv_mesh_vertex_count(mesh)` floats, x y z per vertex, owned by the mesh; NULL when the
/// mesh has no vertices or is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_positions(mesh: *const sdv_mesh) -> *const f32 {
    guard_value("sdv_mesh_positions", std::ptr::null(), || {
        let m = &handle(mesh, "mesh")?.mesh;
        Ok(if m.positions.is_empty() {
            std::ptr::null()
        } else {
            m.positions.as_ptr().cast()
        })
    })
}

/// `3 * sdv_mesh_triangle_count(mesh)` vertex indices, three per triangle, counter-clockwise
/// seen from outside, owned by the mesh; NULL when the mesh has no triangles or is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_indices(mesh: *const sdv_mesh) -> *const u32 {
    guard_value("sdv_mesh_indices", std::ptr::null(), || {
        let m = &handle(mesh, "mesh")?.mesh;
        Ok(if m.triangles.is_empty() {
            std::ptr::null()
        } else {
            m.triangles.as_ptr().cast()
        })
    })
}

/// Frees a mesh; NULL is allowed and does nothing.
#[no_mangle]
pub unsafe extern "C" fn sdv_mesh_free(mesh: *mut sdv_mesh) {
    if !mesh.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(mesh))));
    }
}

// ---------------------------------------------------------------------------------------------
// Encoding.

/// Fills `opts` with the defaults (resolution 128, no size limit, `SDV_SIGN_AUTO`, arithmetic
/// coding, quantisation 1/64 of a cell, no up axis, no quality target, no progress callback),
/// as far as the caller's ABI minor knows the struct.
#[no_mangle]
pub unsafe extern "C" fn sdv_encode_options_init(
    abi_version: u32,
    opts: *mut sdv_encode_options,
) -> sdv_status {
    guard("sdv_encode_options_init", || {
        handle_mut(opts, "opts")?;
        check_abi(abi_version)?;
        write_prefix(opts, &default_options(), options_len(minor_of(abi_version)));
        Ok(SDV_OK)
    })
}

/// The defaults `sdv_encode_options_init` writes, and that a NULL `opts` means.
fn default_options() -> sdv_encode_options {
    sdv_encode_options {
        resolution: 128,
        cell: 0.0,
        max_bytes: 0,
        sign: SDV_SIGN_AUTO,
        entropy: SDV_ENTROPY_ARITHMETIC,
        quant: 1.0 / 64.0,
        up_axis: SDV_UP_UNKNOWN,
        target_psnr: 0.0,
        target_error: 0.0,
        progress: None,
        progress_user: std::ptr::null_mut(),
    }
}

/// What the C options ask of an encode.
struct Encode {
    opts: EncodeOptions,
    /// The PSNR to reach, from `target_psnr` or `target_error`.
    target: Option<f64>,
    progress: Option<Callback>,
}

fn encode_options(o: &sdv_encode_options) -> R<Encode> {
    let bad = |m: String| fail(SDV_ERR_INVALID, m);
    let sizing = if o.resolution > 0 {
        Sizing::Resolution(o.resolution as usize)
    } else if o.cell.is_finite() && o.cell > 0.0 {
        Sizing::Cell(o.cell)
    } else {
        return Err(bad(format!(
            "opts: resolution is 0 and cell {} is not a positive width",
            o.cell
        )));
    };
    let sign = match o.sign {
        SDV_SIGN_PSEUDONORMAL => Signing::Pseudonormal,
        SDV_SIGN_PAPER => Signing::Paper,
        SDV_SIGN_AUTO => Signing::Auto,
        SDV_SIGN_WINDING => Signing::Winding,
        SDV_SIGN_UNSIGNED => Signing::Unsigned,
        s => return Err(bad(format!("opts: sign {s} is not an SDV_SIGN_ value"))),
    };
    let entropy = match o.entropy {
        SDV_ENTROPY_ARITHMETIC => Entropy::Arithmetic,
        SDV_ENTROPY_RAW_DEFLATE => Entropy::RawDeflate,
        e => {
            return Err(bad(format!(
                "opts: entropy {e} is not an SDV_ENTROPY_ value"
            )))
        }
    };
    let up = up_axis(o.up_axis, "opts: up_axis")?;
    let target = match (o.target_psnr, o.target_error) {
        (p, e) if p != 0.0 && e != 0.0 => {
            return Err(bad(format!(
                "opts: target_psnr {p} and target_error {e} are both set; set one"
            )))
        }
        (p, _) if p != 0.0 => {
            if !(p.is_finite() && p > 0.0) {
                return Err(bad(format!(
                    "opts: target_psnr {p} is not a positive number of dB"
                )));
            }
            Some(p)
        }
        (_, e) if e != 0.0 => {
            if !(e.is_finite() && e > 0.0 && e < 1.0) {
                return Err(bad(format!(
                    "opts: target_error {e} is not a relative error between 0 and 1"
                )));
            }
            Some(20.0 * (1.0 / e).log10())
        }
        _ => None,
    };
    if target.is_some() && o.max_bytes > 0 {
        return Err(bad(format!(
            "opts: max_bytes {} and a quality target are both set; set one",
            o.max_bytes
        )));
    }
    Ok(Encode {
        opts: EncodeOptions {
            sizing,
            sign,
            quant: o.quant,
            entropy,
            max_bytes: (o.max_bytes > 0).then_some(o.max_bytes),
            up,
            ..EncodeOptions::default()
        },
        target,
        progress: Callback::new(o.progress, o.progress_user),
    })
}

/// The caller's options (as far as its ABI minor knows them), or the defaults for NULL.
unsafe fn options_arg(abi_version: u32, opts: *const sdv_encode_options) -> R<Encode> {
    if opts.is_null() {
        return encode_options(&default_options());
    }
    let o = read_prefix(opts, default_options(), options_len(minor_of(abi_version)));
    encode_options(&o)
}

/// Samples the surface comparison of a quality target takes (as the command line).
const TARGET_SAMPLES: usize = 200_000;

/// Encodes a triangle mesh: `positions` holds `3 * vertex_count` floats (x y z per vertex),
/// `indices` `3 * triangle_count` vertex indices. `opts` may be NULL for the defaults. On
/// success `*out` is a new buffer holding the `.sdv` file, to free with `sdv_buffer_free`; on
/// failure NULL. The arrays are only read during the call. Fails with `SDV_ERR_INVALID` for no
/// triangles, an index out of range, a non-finite coordinate, all vertices in one point or a
/// bad option, `SDV_ERR_TOO_LARGE` for a grid beyond the memory available (see
/// `sdv_encode_memory_estimate`), and `SDV_ERR_CANCELLED` when `opts->progress` asked.
#[no_mangle]
pub unsafe extern "C" fn sdv_encode(
    abi_version: u32,
    positions: *const f32,
    vertex_count: usize,
    indices: *const u32,
    triangle_count: usize,
    opts: *const sdv_encode_options,
    out: *mut *mut sdv_buffer,
) -> sdv_status {
    guard("sdv_encode", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        let too_many = |what: &str, n: usize| {
            fail(
                SDV_ERR_TOO_LARGE,
                format!("{what}: {n} is too many to hold three values each"),
            )
        };
        let nv = vertex_count
            .checked_mul(3)
            .ok_or_else(|| too_many("vertex_count", vertex_count))?;
        let nt = triangle_count
            .checked_mul(3)
            .ok_or_else(|| too_many("triangle_count", triangle_count))?;
        let p = slice(positions, nv, "positions")?;
        let t = slice(indices, nt, "indices")?;
        let enc = options_arg(abi_version, opts)?;
        let mut mesh = Mesh {
            positions: try_vec(vertex_count, "positions")?,
            triangles: try_vec(triangle_count, "indices")?,
        };
        mesh.positions
            .extend(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        mesh.triangles
            .extend(t.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        let bytes = parallel(|| {
            with_progress(enc.progress, |p| match enc.target {
                None => codec::encode_mesh_with(&mesh, &enc.opts, p).map(|(b, _)| b),
                Some(db) => {
                    codec::encode_mesh_to_psnr_with(&mesh, &enc.opts, db, TARGET_SAMPLES, p)
                        .map(|(b, _, _)| b)
                }
            })
        })??;
        *out = boxed(sdv_buffer { bytes });
        Ok(SDV_OK)
    })
}

/// Encodes a signed-distance volume on `grid`: `samples` holds `dims[0] * dims[1] * dims[2]`
/// floats, x fastest (sample `(i, j, k)` at `i + dims[0] * (j + dims[1] * k)`), each a finite
/// distance, negative inside (see "Volumes" at the top); a NaN or infinite sample is
/// `SDV_ERR_INVALID`, naming the first. `opts` may be NULL; its `resolution`, `cell` and
/// `sign` are ignored. A quality target is measured against the volume's own zero
/// isosurface. On success `*out` is a new buffer, to free with `sdv_buffer_free`.
#[no_mangle]
pub unsafe extern "C" fn sdv_encode_volume(
    abi_version: u32,
    grid: *const sdv_grid,
    samples: *const f32,
    sample_count: usize,
    opts: *const sdv_encode_options,
    out: *mut *mut sdv_buffer,
) -> sdv_status {
    guard("sdv_encode_volume", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        let g = handle(grid, "grid")?;
        let grid = Grid {
            origin: g.origin,
            h: g.cell,
            dims: g.dims,
        };
        let n = grid.checked_len()?;
        if n != sample_count {
            return Err(fail(
                SDV_ERR_INVALID,
                format!(
                    "sample_count {sample_count} does not match the {}x{}x{} grid ({n} samples)",
                    g.dims[0], g.dims[1], g.dims[2]
                ),
            ));
        }
        if !(g.cell.is_finite() && g.cell > 0.0) || g.origin.iter().any(|o| !o.is_finite()) {
            return Err(fail(
                SDV_ERR_INVALID,
                format!(
                    "grid: origin {:?} and cell {} must be finite, the cell positive",
                    g.origin, g.cell
                ),
            ));
        }
        let s = slice(samples, n, "samples")?;
        if let Some(i) = s.iter().position(|v| !v.is_finite()) {
            let (x, y) = (i % g.dims[0], i / g.dims[0]);
            return Err(fail(
                SDV_ERR_INVALID,
                format!(
                    "samples[{i}] (sample ({}, {}, {})) is {}: every sample must be a finite \
                     distance",
                    x,
                    y % g.dims[1],
                    y / g.dims[1],
                    s[i]
                ),
            ));
        }
        let enc = options_arg(abi_version, opts)?;
        let mut data = try_vec(n, "samples")?;
        data.extend_from_slice(s);
        let vol = Volume { grid, data };
        let bytes = parallel(|| {
            with_progress(enc.progress, |p| match enc.target {
                None => codec::encode_volume_with(&vol, &enc.opts, p).map(|(b, _)| b),
                Some(db) => {
                    let reference = libsdv::surface::try_extract_mesh_at(&vol, 0.0)?;
                    if reference.triangles.is_empty() {
                        return Err(Error::invalid(
                            "opts: a quality target needs a surface to measure, but the \
                             volume has no zero isosurface",
                        ));
                    }
                    codec::encode_volume_to_psnr_with(
                        &vol,
                        &reference,
                        &enc.opts,
                        db,
                        TARGET_SAMPLES,
                        p,
                    )
                    .map(|(b, _, _)| b)
                }
            })
        })??;
        *out = boxed(sdv_buffer { bytes });
        Ok(SDV_OK)
    })
}

/// Peak working memory of a mesh encode, per sample of its grid: the distance transform's
/// state, the volume, then the coefficients and the coder's state. Measured as peak resident
/// memory over samples for the bunny at resolution 128 and 256: 24 bytes with pseudonormal
/// signs, 29 with winding numbers (DESIGN.md, "The C library"); 32 leaves a margin.
const ENCODE_BYTES_PER_SAMPLE: u64 = 32;

/// (ABI 1.1) What encoding a mesh with bounding box `lo`..`hi` (3 doubles each, in the mesh's
/// units) and `opts` (NULL for the defaults) would take, with no work done: `*grid` the grid
/// it would use, `*bytes` its peak working memory (the mesh's own arrays not included) and
/// `*available` the memory this machine has available now (0 if it cannot tell). Each output
/// may be NULL. Returns `SDV_ERR_TOO_LARGE`, with both figures in the message, when `*bytes`
/// exceeds `*available` (the outputs are filled all the same) or the grid exceeds the format's
/// 2^31 samples; `SDV_ERR_INVALID` for a bad box or option.
#[no_mangle]
pub unsafe extern "C" fn sdv_encode_memory_estimate(
    abi_version: u32,
    lo: *const f64,
    hi: *const f64,
    opts: *const sdv_encode_options,
    bytes: *mut u64,
    available: *mut u64,
    grid: *mut sdv_grid,
) -> sdv_status {
    guard("sdv_encode_memory_estimate", || {
        check_abi(abi_version)?;
        let lo = slice(lo, 3, "lo")?;
        let hi = slice(hi, 3, "hi")?;
        let enc = options_arg(abi_version, opts)?;
        let (lo, hi) = ([lo[0], lo[1], lo[2]], [hi[0], hi[1], hi[2]]);
        if lo.iter().chain(&hi).any(|v| !v.is_finite()) || (0..3).any(|a| hi[a] < lo[a]) {
            return Err(fail(
                SDV_ERR_INVALID,
                format!("bounding box {lo:?} to {hi:?} is not finite with lo <= hi"),
            ));
        }
        let g = Grid::around(lo, hi, enc.opts.sizing)?;
        let need = g.len() as u64 * ENCODE_BYTES_PER_SAMPLE;
        let avail = libsdv::volume::available_memory();
        if let Some(b) = bytes.as_mut() {
            *b = need;
        }
        if let Some(a) = available.as_mut() {
            *a = avail.unwrap_or(0);
        }
        if let Some(gr) = grid.as_mut() {
            *gr = grid_of(&g);
        }
        match avail {
            Some(a) if need > a => Err(fail(
                SDV_ERR_TOO_LARGE,
                format!(
                    "grid {}x{}x{} needs about {} MiB to encode, but {} MiB are available",
                    g.dims[0],
                    g.dims[1],
                    g.dims[2],
                    need.div_ceil(1 << 20),
                    a >> 20
                ),
            )),
            _ => Ok(SDV_OK),
        }
    })
}

/// The buffer's bytes, owned by the buffer; NULL when `buf` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_buffer_data(buf: *const sdv_buffer) -> *const u8 {
    guard_value("sdv_buffer_data", std::ptr::null(), || {
        Ok(handle(buf, "buf")?.bytes.as_ptr())
    })
}

/// The buffer's size in bytes; 0 when `buf` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_buffer_size(buf: *const sdv_buffer) -> usize {
    guard_value("sdv_buffer_size", 0, || Ok(handle(buf, "buf")?.bytes.len()))
}

/// Frees a buffer; NULL is allowed and does nothing.
#[no_mangle]
pub unsafe extern "C" fn sdv_buffer_free(buf: *mut sdv_buffer) {
    if !buf.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(buf))));
    }
}

// ---------------------------------------------------------------------------------------------
// Decoding.

impl sdv_decoder {
    fn new(minor: u32) -> sdv_decoder {
        sdv_decoder {
            stream: StreamDecoder::new(),
            minor,
            memory_limit: 0,
            progress: None,
        }
    }

    /// The file size the header declares, once it is known.
    fn file_bytes(&self) -> Option<usize> {
        self.stream.info().map(|i| i.file_len())
    }

    /// The limits a decode is held to now: the caller's memory limit, or the default's.
    fn limits(&self) -> Limits {
        let mut l = Limits::default();
        if self.memory_limit > 0 {
            l.max_memory = self.memory_limit;
        }
        l
    }

    /// Appends `data`; on failure the decoder is as it was.
    fn append(&mut self, data: &[u8]) -> R<sdv_status> {
        let old = self.stream.len();
        if let Some(total) = self.file_bytes() {
            if data.len() > total - old {
                return Err(fail(
                    SDV_ERR_INVALID,
                    format!(
                        "{} bytes appended to {old}, but the file is {total} bytes long",
                        data.len()
                    ),
                ));
            }
        }
        self.stream.try_reserve(data.len()).map_err(|_| {
            fail(
                SDV_ERR_NO_MEMORY,
                format!("cannot grow the buffer to {} bytes", old + data.len()),
            )
        })?;
        self.stream.set_limits(self.limits());
        match self.stream.push(data)? {
            Status::Ready => Ok(SDV_OK),
            Status::NeedMore { at_least } => {
                set_error(&format!(
                    "sdv_decoder_append: {} bytes present; the header is at least {at_least} \
                     bytes (exact once the last chunk before DATA has begun)",
                    self.stream.len()
                ));
                Ok(SDV_NEED_MORE)
            }
        }
    }

    /// What the header says, or `None` before the header is whole.
    fn info(&self) -> Option<StreamInfo<'_>> {
        self.stream.info()
    }

    /// Working memory of a decode of this file (any level): the library's estimate, which
    /// its limit is compared against.
    fn decode_memory(d: &StreamInfo<'_>) -> u64 {
        d.grid().len() as u64 * DECODE_BYTES_PER_SAMPLE
    }

    /// `SDV_ERR_TOO_LARGE` when a decode would exceed the memory limit.
    fn check_memory(&self, d: &StreamInfo<'_>) -> R<()> {
        let need = Self::decode_memory(d);
        let limit = self.limits().max_memory;
        if need > limit {
            let [nx, ny, nz] = d.grid().dims;
            return Err(fail(
                SDV_ERR_TOO_LARGE,
                format!(
                    "grid {nx}x{ny}x{nz} needs about {} MiB to decode; the limit is {} MiB",
                    need.div_ceil(1 << 20),
                    limit >> 20
                ),
            ));
        }
        Ok(())
    }
}

/// Creates an incremental decoder with no bytes yet: feed it with `sdv_decoder_append` and
/// decode whenever you like once the header is in. Free with `sdv_decoder_free`. For
/// untrusted input, set a memory limit (`sdv_decoder_set_memory_limit`) before appending.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_new(
    abi_version: u32,
    out: *mut *mut sdv_decoder,
) -> sdv_status {
    guard("sdv_decoder_new", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        *out = boxed(sdv_decoder::new(minor_of(abi_version)));
        Ok(SDV_OK)
    })
}

/// Opens a whole `.sdv` file or any prefix of one that reaches the payload (a shorter one gives
/// `SDV_ERR_TRUNCATED`). The bytes are copied. On success `*out` is a new decoder, to free with
/// `sdv_decoder_free` (more bytes may still be appended); on failure NULL. A corrupt file
/// (bad signature, a checksum mismatch, a malformed header, bytes after the last chunk) is
/// `SDV_ERR_INVALID`; a newer format version or an unknown required chunk
/// `SDV_ERR_NOT_SUPPORTED`; a grid beyond the default memory limit (8 GiB or the memory
/// available, whichever is less) `SDV_ERR_TOO_LARGE`.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_open(
    abi_version: u32,
    data: *const u8,
    size: usize,
    out: *mut *mut sdv_decoder,
) -> sdv_status {
    guard("sdv_decoder_open", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        let bytes = slice(data, size, "data")?;
        let mut dec = sdv_decoder::new(minor_of(abi_version));
        match dec.append(bytes)? {
            SDV_OK => {
                *out = boxed(dec);
                Ok(SDV_OK)
            }
            _ => Err(fail(
                SDV_ERR_TRUNCATED,
                format!(
                    "file is {size} bytes, shorter than its header: at least {} bytes are \
                     needed before the payload starts",
                    libsdv::stream::header_bound(bytes)
                ),
            )),
        }
    })
}

/// Appends the next `size` bytes of the file (NULL is allowed when `size` is 0). Returns
/// `SDV_OK` once the header is complete (decoding is possible from then on), `SDV_NEED_MORE`
/// before that (`sdv_decoder_info` then says how long the header is at least), and a failure
/// for a corrupt file, bytes past its end, or a header whose grid exceeds the memory limit
/// (`SDV_ERR_TOO_LARGE`); after a failure the decoder is unchanged and still usable.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_append(
    dec: *mut sdv_decoder,
    data: *const u8,
    size: usize,
) -> sdv_status {
    guard("sdv_decoder_append", || {
        let dec = handle_mut(dec, "dec")?;
        let bytes = slice(data, size, "data")?;
        dec.append(bytes)
    })
}

/// What the decoder knows: `SDV_OK` and `*info` filled, or `SDV_NEED_MORE` before the header
/// is complete, with only `bytes_present` and `header_bytes` (the least the header can be)
/// set.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_info(
    dec: *mut sdv_decoder,
    info: *mut sdv_info,
) -> sdv_status {
    guard("sdv_decoder_info", || {
        let dec = handle_mut(dec, "dec")?;
        handle_mut(info, "info")?;
        let len = info_len(dec.minor);
        let mut out = sdv_info {
            bytes_present: dec.stream.len(),
            ..sdv_info::default()
        };
        let file_bytes = dec.file_bytes().unwrap_or(0);
        let Some(d) = dec.info() else {
            out.header_bytes = dec.stream.header_bound();
            write_prefix(info, &out, len);
            set_error(&format!(
                "sdv_decoder_info: the header is not complete yet: {} bytes present, at least {} \
                 needed",
                out.bytes_present, out.header_bytes
            ));
            return Ok(SDV_NEED_MORE);
        };
        out.grid = grid_of(&d.grid());
        out.levels = d.levels() as u32;
        out.passes = d.passes().len() as u32;
        out.passes_present = d.passes_present() as u32;
        out.header_bytes = d.payload_offset();
        out.file_bytes = file_bytes;
        out.complete = i32::from(d.complete());
        out.up_axis = up_code(d.up());
        out.sign = sign_code(d.header().sign_method);
        write_prefix(info, &out, len);
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) Caps the working memory of this decoder's decodes at `bytes` (0: the default,
/// 8 GiB or the memory available, whichever is less), the library's `codec::Limits`. A header
/// whose grid would need more is refused by `sdv_decoder_append` with `SDV_ERR_TOO_LARGE`
/// before anything is allocated for it; set the limit before appending untrusted bytes. When
/// the header is already in and needs more, this returns `SDV_ERR_TOO_LARGE` (the limit is
/// set all the same, and decodes are refused).
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_set_memory_limit(
    dec: *mut sdv_decoder,
    bytes: u64,
) -> sdv_status {
    guard("sdv_decoder_set_memory_limit", || {
        let dec = handle_mut(dec, "dec")?;
        dec.memory_limit = bytes;
        dec.stream.set_limits(dec.limits());
        match dec.info() {
            Some(d) => dec.check_memory(&d).map(|()| SDV_OK),
            None => Ok(SDV_OK),
        }
    })
}

/// (ABI 1.1) The working memory in bytes a decode at `level` of this file would take (the
/// figure the memory limit is compared against; the output mesh or volume comes on top), as
/// soon as the header is in: `SDV_NEED_MORE` before. `level` beyond `sdv_info.levels` is
/// `SDV_ERR_INVALID`.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_memory(
    dec: *mut sdv_decoder,
    level: u32,
    bytes: *mut u64,
) -> sdv_status {
    guard("sdv_decoder_memory", || {
        let dec = handle_mut(dec, "dec")?;
        let out = handle_mut(bytes, "bytes")?;
        let Some(d) = dec.info() else {
            set_error("sdv_decoder_memory: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        check_level(&d, level)?;
        *out = sdv_decoder::decode_memory(&d);
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) Sets the progress callback of this decoder's later decodes (`fn` NULL for none);
/// `user` is passed to it. Stages `SDV_STAGE_DECODING` then, when a mesh is asked for,
/// `SDV_STAGE_SURFACE`; a nonzero return cancels the decode (`SDV_ERR_CANCELLED`, nothing
/// output, the decoder unchanged).
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_set_progress(
    dec: *mut sdv_decoder,
    r#fn: sdv_progress_fn,
    user: *mut c_void,
) -> sdv_status {
    guard("sdv_decoder_set_progress", || {
        let dec = handle_mut(dec, "dec")?;
        dec.progress = Callback::new(r#fn, user);
        Ok(SDV_OK)
    })
}

fn check_level(d: &StreamInfo<'_>, level: u32) -> R<()> {
    if level as usize > d.levels() {
        return Err(fail(
            SDV_ERR_INVALID,
            format!(
                "level {level} asked for, but this file has levels 0 to {}",
                d.levels()
            ),
        ));
    }
    Ok(())
}

/// The grid a decode at `level` gives (checked by [`check_level`]).
fn level_grid(d: &StreamInfo<'_>, level: u32) -> Grid {
    let full = d.grid();
    let level = level as usize;
    let dims = if level == 0 {
        full.dims
    } else {
        d.layout().extent_after(3 * level)
    };
    Grid {
        origin: full.origin,
        h: full.h * (1u64 << level) as f64,
        dims,
    }
}

fn budget_of(budget: u32, amount: usize) -> R<Budget> {
    match budget {
        SDV_BUDGET_ALL => Ok(Budget::All),
        SDV_BUDGET_BYTES => Ok(Budget::Bytes(amount)),
        SDV_BUDGET_PASSES => Ok(Budget::Passes(amount)),
        b => Err(fail(
            SDV_ERR_INVALID,
            format!("budget {b} is not an SDV_BUDGET_ value"),
        )),
    }
}

/// One decode and, if asked, its surface, with the decoder's progress callback.
fn decode_one(
    dec: &mut sdv_decoder,
    budget: Budget,
    level: u32,
    want_mesh: bool,
) -> R<Option<(codec::Decoded, Option<Mesh>, usize)>> {
    let progress = dec.progress;
    let file_bytes = dec.file_bytes().unwrap_or(0);
    dec.stream.set_limits(dec.limits());
    let Some(d) = dec.info() else {
        return Ok(None);
    };
    check_level(&d, level)?;
    // The estimate covers any level.
    dec.check_memory(&d)?;
    let stream = &mut dec.stream;
    let (decoded, mesh) = parallel(|| {
        with_progress(progress, |p| {
            let split = if want_mesh { 0.7 } else { 1.0 };
            let decoded = stream.decode_with(
                budget,
                level as usize,
                Reconstruction::Estimated,
                p.part(0.0, split),
            )?;
            let mesh = if want_mesh {
                let s = p.part(split, 1.0);
                let info = stream.info().expect("decoded, so the header is in");
                let iso = info.surface_iso(decoded.volume.grid.h);
                let m = libsdv::surface::try_extract_mesh_at_with(&decoded.volume, iso, s)?;
                s.report(Stage::Surface, 1.0)?;
                Some(m)
            } else {
                None
            };
            Ok((decoded, mesh))
        })
    })??;
    // A complete decode is determined by the whole file: its final CRC says it is complete.
    let used = if decoded.complete {
        file_bytes
    } else {
        decoded.bytes_used
    };
    Ok(Some((decoded, mesh, used)))
}

fn stats_of(decoded: &codec::Decoded, used: usize) -> sdv_decode_stats {
    sdv_decode_stats {
        bytes_used: used,
        passes_complete: decoded.passes_complete as u32,
        complete: i32::from(decoded.complete),
        grid: grid_of(&decoded.volume.grid),
    }
}

/// Decodes the bytes present at resolution `level` (0 = full; see `sdv_info.levels`), limited
/// by `budget`: `SDV_BUDGET_ALL`, `SDV_BUDGET_BYTES` (the first `amount` bytes of the file,
/// at least `sdv_info.header_bytes`) or `SDV_BUDGET_PASSES` (the first `amount` passes).
/// Any prefix decodes: bytes or passes beyond those present are simply not used, and the
/// payload's checksum can only be verified once the whole file is present. The mesh is in the
/// units of the encoded mesh; it may have no triangles when very few payload bytes are used.
/// It is the zero set, or for an unsigned file (`sdv_info.sign` is `SDV_SIGN_UNSIGNED`) the
/// level set at half a cell of the decoded grid: a closed shell around the sheet.
/// What a prefix leaves unknown is estimated from the smoothness of the distance (spec/SDV.md
/// §13.8a); a whole file decodes exactly. The mesh's vertices sit slightly off the zero set,
/// so that its flat triangles straddle the curved surface instead of lying on its concave side.
/// `level` beyond `sdv_info.levels`, a byte budget below `sdv_info.header_bytes` or an unknown
/// `budget` is `SDV_ERR_INVALID`; a decode beyond the memory limit `SDV_ERR_TOO_LARGE`; a
/// cancel from the progress callback `SDV_ERR_CANCELLED`.
///
/// Outputs, each optional (NULL when not wanted): `*mesh`, that surface as a new mesh;
/// `*volume`, the distance volume as a new volume; `*stats`, what the decode used. The mesh
/// and volume are the caller's to free; on any status but `SDV_OK` they are set to NULL.
/// Before the header is complete this returns `SDV_NEED_MORE` and outputs nothing.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_decode(
    dec: *mut sdv_decoder,
    budget: u32,
    amount: usize,
    level: u32,
    mesh: *mut *mut sdv_mesh,
    volume: *mut *mut sdv_volume,
    stats: *mut sdv_decode_stats,
) -> sdv_status {
    guard("sdv_decoder_decode", || {
        let mut mesh = mesh.as_mut();
        let mut volume = volume.as_mut();
        if let Some(m) = mesh.as_deref_mut() {
            *m = std::ptr::null_mut();
        }
        if let Some(v) = volume.as_deref_mut() {
            *v = std::ptr::null_mut();
        }
        let dec = handle_mut(dec, "dec")?;
        let budget = budget_of(budget, amount)?;
        let Some((decoded, m, used)) = decode_one(dec, budget, level, mesh.is_some())? else {
            set_error("sdv_decoder_decode: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        if let Some(s) = stats.as_mut() {
            *s = stats_of(&decoded, used);
        }
        if let (Some(out), Some(m)) = (mesh, m) {
            *out = boxed(sdv_mesh { mesh: m });
        }
        if let Some(out) = volume {
            *out = boxed(sdv_volume {
                vol: decoded.volume,
            });
        }
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) The grid a decode at `level` gives (what `sdv_decode_stats.grid` will say), to
/// size a buffer for `sdv_decoder_decode_volume_into`: `SDV_NEED_MORE` before the header is
/// in, `SDV_ERR_INVALID` for a level beyond `sdv_info.levels`.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_level_grid(
    dec: *mut sdv_decoder,
    level: u32,
    grid: *mut sdv_grid,
) -> sdv_status {
    guard("sdv_decoder_level_grid", || {
        let dec = handle_mut(dec, "dec")?;
        let out = handle_mut(grid, "grid")?;
        let Some(d) = dec.info() else {
            set_error("sdv_decoder_level_grid: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        check_level(&d, level)?;
        *out = grid_of(&level_grid(&d, level));
        Ok(SDV_OK)
    })
}

/// (ABI 1.1) `sdv_decoder_decode` of the volume alone, into the caller's `samples`: `capacity`
/// floats, at least `dims[0] * dims[1] * dims[2]` of `sdv_decoder_level_grid(dec, level)`
/// (fewer is `SDV_ERR_INVALID`, naming both counts, with nothing written). The samples are
/// written x fastest as `sdv_volume_samples` gives them; `*stats` (may be NULL) as for
/// `sdv_decoder_decode`. On failure `samples` may have been partly written.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_decode_volume_into(
    dec: *mut sdv_decoder,
    budget: u32,
    amount: usize,
    level: u32,
    samples: *mut f32,
    capacity: usize,
    stats: *mut sdv_decode_stats,
) -> sdv_status {
    guard("sdv_decoder_decode_volume_into", || {
        let dec = handle_mut(dec, "dec")?;
        let budget = budget_of(budget, amount)?;
        let Some(d) = dec.info() else {
            set_error("sdv_decoder_decode_volume_into: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        check_level(&d, level)?;
        let n = level_grid(&d, level).len();
        if capacity < n {
            let [nx, ny, nz] = level_grid(&d, level).dims;
            return Err(fail(
                SDV_ERR_INVALID,
                format!(
                    "capacity {capacity} floats is less than the {n} samples of level {level}'s \
                     {nx}x{ny}x{nz} grid"
                ),
            ));
        }
        if samples.is_null() {
            return Err(null("samples"));
        }
        if (samples as usize) % std::mem::align_of::<f32>() != 0 {
            return Err(fail(SDV_ERR_INVALID, "samples is not aligned to 4 bytes"));
        }
        let Some((decoded, _, used)) = decode_one(dec, budget, level, false)? else {
            return Ok(SDV_NEED_MORE);
        };
        let data = &decoded.volume.data;
        if data.len() != n {
            return Err(fail(
                SDV_ERR_INTERNAL,
                format!("decoded {} samples, expected {n}", data.len()),
            ));
        }
        // SAFETY: the caller promises `capacity` writable floats at `samples`; n <= capacity.
        std::ptr::copy_nonoverlapping(data.as_ptr(), samples, n);
        if let Some(s) = stats.as_mut() {
            *s = stats_of(&decoded, used);
        }
        Ok(SDV_OK)
    })
}

/// Frees a decoder; NULL is allowed and does nothing.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_free(dec: *mut sdv_decoder) {
    if !dec.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(dec))));
    }
}

// ---------------------------------------------------------------------------------------------
// Distance volumes.

/// Writes the volume's grid to `*grid`.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_grid(
    volume: *const sdv_volume,
    grid: *mut sdv_grid,
) -> sdv_status {
    guard("sdv_volume_grid", || {
        let v = handle(volume, "volume")?;
        let g = handle_mut(grid, "grid")?;
        *g = grid_of(&v.vol.grid);
        Ok(SDV_OK)
    })
}

/// Number of samples, `dims[0] * dims[1] * dims[2]`; 0 when `volume` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_sample_count(volume: *const sdv_volume) -> usize {
    guard_value("sdv_volume_sample_count", 0, || {
        Ok(handle(volume, "volume")?.vol.data.len())
    })
}

/// The signed distances, x fastest (sample `(i, j, k)` at `i + dims[0] * (j + dims[1] * k)`),
/// negative inside (see "Volumes" at the top), owned by the volume; NULL when `volume` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_samples(volume: *const sdv_volume) -> *const f32 {
    guard_value("sdv_volume_samples", std::ptr::null(), || {
        Ok(handle(volume, "volume")?.vol.data.as_ptr())
    })
}

/// The `iso` isosurface of the volume (below `iso` is inside) as a new mesh in `*out`, to free
/// with `sdv_mesh_free`; `iso` 0 gives the surface `sdv_decoder_decode` returns for a signed
/// file, and half the volume's cell for an unsigned one (`sdv_info.sign`).
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_extract_mesh(
    volume: *const sdv_volume,
    iso: f32,
    out: *mut *mut sdv_mesh,
) -> sdv_status {
    guard("sdv_volume_extract_mesh", || {
        let out = out_param(out, "out")?;
        let v = handle(volume, "volume")?;
        let mesh = parallel(|| libsdv::surface::try_extract_mesh_at(&v.vol, iso))??;
        *out = boxed(sdv_mesh { mesh });
        Ok(SDV_OK)
    })
}

/// Frees a volume; NULL is allowed and does nothing.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_free(volume: *mut sdv_volume) {
    if !volume.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(volume))));
    }
}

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
