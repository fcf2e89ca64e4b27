//! The C ABI of libsdv (issue 7): `libsdv.so`, `libsdv.a` and `sdv.h` (generated from this file
//! by cbindgen; `tests/header.rs` fails when the committed header drifts).
//!
//! Every entry point catches panics, checks its pointers and sizes, and reports failure as an
//! [`sdv_status`] with a per-thread message ([`sdv_last_error`]); nothing aborts the host.
#![allow(non_camel_case_types, clippy::missing_safety_doc)]

use libsdv::codec::{self, Budget, Decoder, EncodeOptions};
use libsdv::coder::Entropy;
use libsdv::distance::Signing;
use libsdv::volume::Sizing;
use libsdv::{Error, Grid, Mesh, Volume};
use std::cell::Cell;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};

/// The ABI version of this header: `(major << 8) | minor`. Pass it to every constructor; the
/// library refuses a caller whose major differs from its own or whose minor is newer.
pub const SDV_ABI_VERSION: u32 = 0x0100;

/// `sdv_encode_options.sign` (the default): angle-weighted pseudonormals (exact for closed
/// manifolds; the surface passes through every face of an open mesh too).
pub const SDV_SIGN_PSEUDONORMAL: u32 = 0;
/// `sdv_encode_options.sign`: the paper's sign rules.
pub const SDV_SIGN_PAPER: u32 = 1;
/// `sdv_encode_options.sign`: repair the mesh, then pseudonormals where they are exact and
/// generalised winding numbers otherwise (open, non-manifold or overlapping meshes: the solid
/// they bound, so faces inside it or loose sheets are left out).
pub const SDV_SIGN_AUTO: u32 = 2;
/// `sdv_encode_options.sign`: repair, then generalised winding numbers.
pub const SDV_SIGN_WINDING: u32 = 3;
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

/// What a call did. `SDV_OK` and `SDV_NEED_MORE` are not failures; every negative status is,
/// and then `sdv_last_error()` says what went wrong and where.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum sdv_status {
    /// Success.
    SDV_OK = 0,
    /// Not a failure: the decoder has not yet received the whole header (signature, HEAD, BAND,
    /// PASS); append more bytes. `sdv_last_error()` says how many are needed at least.
    SDV_NEED_MORE = 1,
    /// A required pointer argument was NULL.
    SDV_ERR_NULL = -1,
    /// Malformed input: a corrupt file, an index out of range, a bad option.
    SDV_ERR_INVALID = -2,
    /// Well-formed input that this version does not support.
    SDV_ERR_NOT_SUPPORTED = -3,
    /// A size or count beyond a limit (refused before allocating).
    SDV_ERR_TOO_LARGE = -4,
    /// The caller's `SDV_ABI_VERSION` is not compatible with this library.
    SDV_ERR_ABI = -5,
    /// Memory could not be allocated.
    SDV_ERR_NO_MEMORY = -6,
    /// A file could not be read or written.
    SDV_ERR_IO = -7,
    /// `sdv_decoder_open` was given a prefix that ends before the payload starts.
    SDV_ERR_TRUNCATED = -8,
    /// A bug in libsdv (a caught panic); the handles passed in are still valid.
    SDV_ERR_INTERNAL = -9,
}

use sdv_status::*;

/// A triangle mesh owned by the library: `float[3]` positions and `uint32_t[3]` triangles.
pub struct sdv_mesh {
    mesh: Mesh,
}

/// A byte buffer owned by the library (an encoded `.sdv` file).
pub struct sdv_buffer {
    bytes: Vec<u8>,
}

/// A signed-distance volume owned by the library (negative inside).
pub struct sdv_volume {
    vol: Volume<f32>,
}

/// A decoder: opened on a whole file or a prefix, or fed bytes as they arrive.
pub struct sdv_decoder {
    bytes: Vec<u8>,
    /// Opened once the header is complete; reopened when bytes arrived since.
    open: Option<Decoder>,
    opened_at: usize,
}

/// A regular grid: sample `(i, j, k)` sits at `origin + cell * (i, j, k)`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_grid {
    /// Samples along x, y and z.
    pub dims: [usize; 3],
    pub origin: [f64; 3],
    /// Cell width (the same along every axis).
    pub cell: f64,
}

/// Encoder settings. Fill with `sdv_encode_options_init`, then change what you need.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct sdv_encode_options {
    /// Samples along the longest axis of the grid, a margin of 3 cells on every side included
    /// (at least 8); 0 to use `cell` instead. Default 128.
    pub resolution: u32,
    /// Cell width in the mesh's units, used when `resolution` is 0. Default 0.
    pub cell: f64,
    /// Largest file size in bytes: the payload is cut to fit; 0 for no limit. Default 0. A
    /// limit below the size of the file's headers (about 1 KB) is `SDV_ERR_INVALID`.
    pub max_bytes: usize,
    /// `SDV_SIGN_PSEUDONORMAL` (default), `SDV_SIGN_PAPER`, `SDV_SIGN_AUTO` or `SDV_SIGN_WINDING`.
    pub sign: u32,
    /// `SDV_ENTROPY_ARITHMETIC` (default) or `SDV_ENTROPY_RAW_DEFLATE`.
    pub entropy: u32,
    /// Quantisation step as a fraction of the cell width. Default 1/64.
    pub quant: f64,
}

/// What a decoder knows about its file.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_info {
    /// The full-resolution grid (level 0).
    pub grid: sdv_grid,
    /// The coarsest level: levels 0 (full) to `levels` may be decoded; level `l` has cell
    /// `grid.cell * 2^l`.
    pub levels: u32,
    /// Coding passes in the file's index (a budget of this many passes decodes everything).
    pub passes: u32,
    /// Passes whose bytes are all present.
    pub passes_present: u32,
    /// Bytes before the payload: the smallest byte budget.
    pub header_bytes: usize,
    /// The size of the whole file, as its header declares it.
    pub file_bytes: usize,
    /// Bytes received so far.
    pub bytes_present: usize,
    /// 1 when every byte of the file is present and its checksum verified, else 0.
    pub complete: i32,
}

/// What one decode used.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct sdv_decode_stats {
    /// File bytes that contributed, headers included.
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
            Error::Invalid(_) => SDV_ERR_INVALID,
            Error::NotSupported(_) => SDV_ERR_NOT_SUPPORTED,
            Error::TooLarge(_) => SDV_ERR_TOO_LARGE,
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

/// Worker threads per call; 0 and 1 mean the calling thread alone.
static THREADS: AtomicU32 = AtomicU32::new(1);

/// Runs `f` on the calling thread alone (the default), or on a pool of `THREADS` worker threads
/// that are joined before this returns, so no libsdv thread outlives a call. When no pool can
/// be started it runs `f` on the calling thread without one.
fn parallel<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    let threads = THREADS.load(Ordering::Relaxed).max(1) as usize;
    let mut f = Some(f);
    let slot = &mut f;
    let pooled = if threads == 1 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .use_current_thread()
            .build()
            .map(|pool| pool.install(|| slot.take().map(|f| f())))
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_scoped(
                |t| t.run(),
                |pool| pool.install(|| slot.take().map(|f| f())),
            )
    };
    match pooled {
        Ok(Some(v)) => v,
        _ => (f.take().expect("the pool did not run the call"))(),
    }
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

// ---------------------------------------------------------------------------------------------
// Versions and errors.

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
pub extern "C" fn sdv_status_name(status: i32) -> *const c_char {
    let s: &CStr = match status {
        0 => c"SDV_OK",
        1 => c"SDV_NEED_MORE",
        -1 => c"SDV_ERR_NULL",
        -2 => c"SDV_ERR_INVALID",
        -3 => c"SDV_ERR_NOT_SUPPORTED",
        -4 => c"SDV_ERR_TOO_LARGE",
        -5 => c"SDV_ERR_ABI",
        -6 => c"SDV_ERR_NO_MEMORY",
        -7 => c"SDV_ERR_IO",
        -8 => c"SDV_ERR_TRUNCATED",
        -9 => c"SDV_ERR_INTERNAL",
        _ => c"(unknown status)",
    };
    s.as_ptr()
}

/// Sets how many threads each encode, decode and surface extraction uses, for every thread of
/// the process: 0 or 1 (the default) runs on the calling thread alone; `n` > 1 starts `n`
/// worker threads for each such call and joins them before it returns. (With `n` > 1 valgrind
/// may count the worker threads' bookkeeping as "possibly lost"; it is freed lazily.)
#[no_mangle]
pub extern "C" fn sdv_set_threads(n: u32) {
    THREADS.store(n, Ordering::Relaxed);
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
        let mesh = libsdv::mesh::read(&path)?;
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
        libsdv::mesh::write(&path, &mesh.mesh)?;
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

/// Fills `opts` with the defaults (resolution 128, no size limit, pseudonormal signs,
/// arithmetic coding, quantisation 1/64 of a cell).
#[no_mangle]
pub unsafe extern "C" fn sdv_encode_options_init(
    abi_version: u32,
    opts: *mut sdv_encode_options,
) -> sdv_status {
    guard("sdv_encode_options_init", || {
        let opts = handle_mut(opts, "opts")?;
        check_abi(abi_version)?;
        *opts = default_options();
        Ok(SDV_OK)
    })
}

/// The defaults `sdv_encode_options_init` writes, and that a NULL `opts` means.
fn default_options() -> sdv_encode_options {
    sdv_encode_options {
        resolution: 128,
        cell: 0.0,
        max_bytes: 0,
        sign: SDV_SIGN_PSEUDONORMAL,
        entropy: SDV_ENTROPY_ARITHMETIC,
        quant: 1.0 / 64.0,
    }
}

fn encode_options(o: &sdv_encode_options) -> R<EncodeOptions> {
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
    Ok(EncodeOptions {
        sizing,
        sign,
        quant: o.quant,
        entropy,
        max_bytes: (o.max_bytes > 0).then_some(o.max_bytes),
        ..EncodeOptions::default()
    })
}

unsafe fn options_arg(opts: *const sdv_encode_options) -> R<EncodeOptions> {
    match opts.as_ref() {
        Some(o) => encode_options(o),
        None => encode_options(&default_options()),
    }
}

/// Encodes a triangle mesh: `positions` holds `3 * vertex_count` floats (x y z per vertex),
/// `indices` `3 * triangle_count` vertex indices. `opts` may be NULL for the defaults. On
/// success `*out` is a new buffer holding the `.sdv` file, to free with `sdv_buffer_free`; on
/// failure NULL. The arrays are only read during the call. Fails with `SDV_ERR_INVALID` for no
/// triangles, an index out of range, a non-finite coordinate, all vertices in one point or a
/// bad option, and `SDV_ERR_TOO_LARGE` for a grid beyond the memory available.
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
        let opts = options_arg(opts)?;
        let mut mesh = Mesh {
            positions: try_vec(vertex_count, "positions")?,
            triangles: try_vec(triangle_count, "indices")?,
        };
        mesh.positions
            .extend(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        mesh.triangles
            .extend(t.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        let (bytes, _) = parallel(|| codec::encode_mesh(&mesh, &opts))?;
        *out = boxed(sdv_buffer { bytes });
        Ok(SDV_OK)
    })
}

/// Encodes a signed-distance volume (negative inside) on `grid`: `samples` holds
/// `dims[0] * dims[1] * dims[2]` floats, x fastest (sample `(i, j, k)` at
/// `i + dims[0] * (j + dims[1] * k)`). `opts` may be NULL; its `resolution` and `cell` are
/// ignored. On success `*out` is a new buffer, to free with `sdv_buffer_free`.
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
        let opts = options_arg(opts)?;
        let mut data = try_vec(n, "samples")?;
        data.extend_from_slice(s);
        let vol = Volume { grid, data };
        let (bytes, _) = parallel(|| codec::encode_volume(&vol, &opts))?;
        *out = boxed(sdv_buffer { bytes });
        Ok(SDV_OK)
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

/// True for the format's error for a prefix that ends before the payload starts.
fn is_short(e: &Error) -> bool {
    matches!(e, Error::Invalid(m) if m.contains("shorter than its header"))
}

impl sdv_decoder {
    fn new() -> sdv_decoder {
        sdv_decoder {
            bytes: Vec::new(),
            open: None,
            opened_at: 0,
        }
    }

    /// The file size the header declares, once it is known.
    fn file_bytes(&self) -> Option<usize> {
        self.open
            .as_ref()
            .map(|d| d.payload_offset() + d.payload_total() + 4)
    }

    /// Appends `data`; on failure the decoder is as it was.
    fn append(&mut self, data: &[u8]) -> R<sdv_status> {
        let old = self.bytes.len();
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
        self.bytes.try_reserve(data.len()).map_err(|_| {
            fail(
                SDV_ERR_NO_MEMORY,
                format!("cannot grow the buffer to {} bytes", old + data.len()),
            )
        })?;
        self.bytes.extend_from_slice(data);
        // The payload cannot be wrong until it is whole (its CRC follows it): open only to
        // read the header, and again to check the finished file.
        if self.open.is_some() && Some(self.bytes.len()) != self.file_bytes() {
            return Ok(SDV_OK);
        }
        match Decoder::open(&self.bytes) {
            Ok(d) => {
                self.open = Some(d);
                self.opened_at = self.bytes.len();
                Ok(SDV_OK)
            }
            Err(e) if self.open.is_none() && is_short(&e) => {
                set_error(&format!("sdv_decoder_append: {e}"));
                Ok(SDV_NEED_MORE)
            }
            Err(e) => {
                self.bytes.truncate(old);
                Err(e.into())
            }
        }
    }

    /// The decoder on every byte present, or `None` before the header is whole.
    fn current(&mut self) -> R<Option<&Decoder>> {
        if self.open.is_some() && self.opened_at != self.bytes.len() {
            self.open = Some(Decoder::open(&self.bytes)?);
            self.opened_at = self.bytes.len();
        }
        Ok(self.open.as_ref())
    }
}

/// Creates an incremental decoder with no bytes yet: feed it with `sdv_decoder_append` and
/// decode whenever you like once the header is in. Free with `sdv_decoder_free`.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_new(
    abi_version: u32,
    out: *mut *mut sdv_decoder,
) -> sdv_status {
    guard("sdv_decoder_new", || {
        let out = out_param(out, "out")?;
        check_abi(abi_version)?;
        *out = boxed(sdv_decoder::new());
        Ok(SDV_OK)
    })
}

/// Opens a whole `.sdv` file or any prefix of one that reaches the payload (a shorter one gives
/// `SDV_ERR_TRUNCATED`). The bytes are copied. On success `*out` is a new decoder, to free with
/// `sdv_decoder_free` (more bytes may still be appended); on failure NULL. A corrupt file
/// (bad signature, a checksum mismatch, a malformed header, bytes after the last chunk) is
/// `SDV_ERR_INVALID`; a newer format version or an unknown required chunk
/// `SDV_ERR_NOT_SUPPORTED`.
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
        let mut dec = sdv_decoder::new();
        match dec.append(bytes)? {
            SDV_OK => {
                *out = boxed(dec);
                Ok(SDV_OK)
            }
            _ => {
                let e = Decoder::open(bytes).err().map(|e| e.to_string());
                Err(fail(SDV_ERR_TRUNCATED, e.unwrap_or_default()))
            }
        }
    })
}

/// Appends the next `size` bytes of the file (NULL is allowed when `size` is 0). Returns
/// `SDV_OK` once the header is complete (decoding is possible from then on), `SDV_NEED_MORE`
/// before that, and a failure for a corrupt file or bytes past its end; after a failure the
/// decoder is unchanged and still usable.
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

/// What the decoder knows: `SDV_OK` and `*info` filled, or `SDV_NEED_MORE` (with only
/// `bytes_present` set) before the header is complete.
#[no_mangle]
pub unsafe extern "C" fn sdv_decoder_info(
    dec: *mut sdv_decoder,
    info: *mut sdv_info,
) -> sdv_status {
    guard("sdv_decoder_info", || {
        let dec = handle_mut(dec, "dec")?;
        let info = handle_mut(info, "info")?;
        *info = sdv_info {
            bytes_present: dec.bytes.len(),
            ..sdv_info::default()
        };
        let file_bytes = dec.file_bytes().unwrap_or(0);
        let Some(d) = dec.current()? else {
            set_error("sdv_decoder_info: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        let present = d.payload_present();
        info.grid = grid_of(&d.grid());
        info.levels = d.levels() as u32;
        info.passes = d.passes().len() as u32;
        info.passes_present = d
            .passes()
            .iter()
            .filter(|p| p.end as usize <= present)
            .count() as u32;
        info.header_bytes = d.payload_offset();
        info.file_bytes = file_bytes;
        info.complete = i32::from(!d.truncated());
        Ok(SDV_OK)
    })
}

/// Decodes the bytes present at resolution `level` (0 = full; see `sdv_info.levels`), limited
/// by `budget`: `SDV_BUDGET_ALL`, `SDV_BUDGET_BYTES` (the first `amount` bytes of the file,
/// at least `sdv_info.header_bytes`) or `SDV_BUDGET_PASSES` (the first `amount` passes).
/// Any prefix decodes: bytes or passes beyond those present are simply not used, and the
/// payload's checksum can only be verified once the whole file is present. The mesh is in the
/// units of the encoded mesh; it may have no triangles when very few payload bytes are used.
/// What a prefix leaves unknown is estimated from the smoothness of the distance (spec/SDV.md
/// §13.8a); a whole file decodes exactly. The mesh's vertices sit slightly off the zero set,
/// so that its flat triangles straddle the curved surface instead of lying on its concave side.
/// `level` beyond `sdv_info.levels`, a byte budget below `sdv_info.header_bytes` or an unknown
/// `budget` is `SDV_ERR_INVALID`.
///
/// Outputs, each optional (NULL when not wanted): `*mesh`, the zero isosurface as a new mesh;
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
        let budget = match budget {
            SDV_BUDGET_ALL => Budget::All,
            SDV_BUDGET_BYTES => Budget::Bytes(amount),
            SDV_BUDGET_PASSES => Budget::Passes(amount),
            b => {
                return Err(fail(
                    SDV_ERR_INVALID,
                    format!("budget {b} is not an SDV_BUDGET_ value"),
                ))
            }
        };
        let Some(d) = dec.current()? else {
            set_error("sdv_decoder_decode: the header is not complete yet");
            return Ok(SDV_NEED_MORE);
        };
        let want_mesh = mesh.is_some();
        let (decoded, m) = parallel(|| -> libsdv::Result<_> {
            let decoded = d.decode(budget, level as usize)?;
            let m = if want_mesh {
                Some(libsdv::surface::try_extract_mesh_at(&decoded.volume, 0.0)?)
            } else {
                None
            };
            Ok((decoded, m))
        })?;
        if let Some(s) = stats.as_mut() {
            *s = sdv_decode_stats {
                bytes_used: decoded.bytes_used,
                passes_complete: decoded.passes_complete as u32,
                complete: i32::from(decoded.complete),
                grid: grid_of(&decoded.volume.grid),
            };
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
/// negative inside, owned by the volume; NULL when `volume` is NULL.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_samples(volume: *const sdv_volume) -> *const f32 {
    guard_value("sdv_volume_samples", std::ptr::null(), || {
        Ok(handle(volume, "volume")?.vol.data.as_ptr())
    })
}

/// The `iso` isosurface of the volume (below `iso` is inside) as a new mesh in `*out`, to free
/// with `sdv_mesh_free`; `iso` 0 gives the surface `sdv_decoder_decode` returns.
#[no_mangle]
pub unsafe extern "C" fn sdv_volume_extract_mesh(
    volume: *const sdv_volume,
    iso: f32,
    out: *mut *mut sdv_mesh,
) -> sdv_status {
    guard("sdv_volume_extract_mesh", || {
        let out = out_param(out, "out")?;
        let v = handle(volume, "volume")?;
        let mesh = parallel(|| libsdv::surface::try_extract_mesh_at(&v.vol, iso))?;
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
    fn parallel_runs_on_one_or_many_threads() {
        use rayon::prelude::*;
        let sum = |n: u64| parallel(move || (0..n).into_par_iter().sum::<u64>());
        assert_eq!(sum(1000), 499500);
        assert_eq!(parallel(rayon::current_num_threads), 1);
        sdv_set_threads(3);
        assert_eq!(sum(1000), 499500);
        assert_eq!(parallel(rayon::current_num_threads), 3);
        sdv_set_threads(1);
    }

    #[test]
    fn status_names_match_the_enum() {
        for s in [
            SDV_OK,
            SDV_NEED_MORE,
            SDV_ERR_NULL,
            SDV_ERR_INTERNAL,
            SDV_ERR_TRUNCATED,
        ] {
            let name = unsafe { CStr::from_ptr(sdv_status_name(s as i32)) };
            assert_eq!(name.to_str().unwrap(), format!("{s:?}"));
        }
    }
}
