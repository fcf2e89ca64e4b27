//! Failures, panics and pointer checks: the statuses and the per-thread last error, the panic
//! boundary (`guard`) every entry point runs in, checked slices and handles, and the helpers
//! that read and write structs only as far as the caller's ABI minor knows them.

use super::*;

/// A failed call: its status and message.
pub(crate) struct Fail {
    pub(crate) status: sdv_status,
    pub(crate) msg: String,
}

pub(crate) type R<T> = std::result::Result<T, Fail>;

pub(crate) fn fail(status: sdv_status, msg: impl Into<String>) -> Fail {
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
pub(crate) const ERROR_CAP: usize = 1024;

thread_local! {
    /// The last message, NUL-terminated, overwritten in place: a pointer that
    /// [`sdv_last_error`] handed out never dangles while its thread lives.
    pub(crate) static LAST_ERROR: Cell<[u8; ERROR_CAP]> = const { Cell::new([0; ERROR_CAP]) };
}

pub(crate) fn set_error(msg: &str) {
    let msg = msg.replace('\0', "\\0");
    let mut cut = msg.len().min(ERROR_CAP - 1);
    while !msg.is_char_boundary(cut) {
        cut -= 1;
    }
    let mut buf = [0u8; ERROR_CAP];
    buf[..cut].copy_from_slice(&msg.as_bytes()[..cut]);
    let _ = LAST_ERROR.try_with(|e| e.set(buf));
}

pub(crate) fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Runs one entry point: a failure or a panic becomes its status and the thread's message.
pub(crate) fn run<T>(name: &str, f: impl FnOnce() -> R<T>) -> Result<T, sdv_status> {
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
pub(crate) fn guard(name: &str, f: impl FnOnce() -> R<sdv_status>) -> sdv_status {
    run(name, f).unwrap_or_else(|s| s)
}

/// [`run`] for an entry point that returns a value, `fallback` on failure.
pub(crate) fn guard_value<T>(name: &str, fallback: T, f: impl FnOnce() -> R<T>) -> T {
    run(name, f).unwrap_or(fallback)
}

/// Runs `f` on the worker threads `sdv_set_threads` asked for, all joined before this returns.
pub(crate) fn parallel<T: Send>(f: impl FnOnce() -> T + Send) -> R<T> {
    threads::parallel(f).map_err(|e| fail(SDV_ERR_NO_MEMORY, e))
}

pub(crate) fn null(what: &str) -> Fail {
    fail(SDV_ERR_NULL, format!("{what} is NULL"))
}

pub(crate) fn check_abi(abi_version: u32) -> R<()> {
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
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, len: usize, what: &str) -> R<&'a [T]> {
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
pub(crate) unsafe fn handle<'a, T>(ptr: *const T, what: &str) -> R<&'a T> {
    ptr.as_ref().ok_or_else(|| null(what))
}

pub(crate) unsafe fn handle_mut<'a, T>(ptr: *mut T, what: &str) -> R<&'a mut T> {
    ptr.as_mut().ok_or_else(|| null(what))
}

/// Checks an out-parameter and sets it to NULL, so a failure leaves NULL there.
pub(crate) unsafe fn out_param<'a, T>(ptr: *mut *mut T, what: &str) -> R<&'a mut *mut T> {
    let out = ptr.as_mut().ok_or_else(|| null(what))?;
    *out = std::ptr::null_mut();
    Ok(out)
}

pub(crate) fn boxed<T>(v: T) -> *mut T {
    Box::into_raw(Box::new(v))
}

/// A vector of `n` copies of the elements from `f`, failing instead of aborting when memory
/// runs out.
pub(crate) fn try_vec<T>(n: usize, what: &str) -> R<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        fail(
            SDV_ERR_NO_MEMORY,
            format!("{what}: cannot allocate {n} elements"),
        )
    })?;
    Ok(v)
}

pub(crate) unsafe fn path_arg(path: *const c_char, what: &str) -> R<PathBuf> {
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

pub(crate) fn grid_of(g: &Grid) -> sdv_grid {
    sdv_grid {
        dims: g.dims,
        origin: g.origin,
        cell: g.h,
    }
}

/// The ABI minor of a version `check_abi` accepted.
pub(crate) fn minor_of(abi_version: u32) -> u32 {
    abi_version & 0xff
}

/// Bytes of `sdv_encode_options` a caller of ABI minor `minor` knows.
pub(crate) fn options_len(minor: u32) -> usize {
    match minor {
        0 => offset_of!(sdv_encode_options, up_axis),
        _ => std::mem::size_of::<sdv_encode_options>(),
    }
}

/// Bytes of `sdv_info` a caller of ABI minor `minor` knows.
pub(crate) fn info_len(minor: u32) -> usize {
    match minor {
        0 => offset_of!(sdv_info, up_axis),
        _ => std::mem::size_of::<sdv_info>(),
    }
}

/// `*dst = value`, writing only its first `len` bytes (the fields the caller knows).
pub(crate) unsafe fn write_prefix<T: Copy>(dst: *mut T, value: &T, len: usize) {
    std::ptr::copy_nonoverlapping(
        (value as *const T).cast::<u8>(),
        dst.cast::<u8>(),
        len.min(std::mem::size_of::<T>()),
    );
}

/// `*src`'s first `len` bytes over `default` (the fields the caller knows).
pub(crate) unsafe fn read_prefix<T: Copy>(src: *const T, default: T, len: usize) -> T {
    let mut v = default;
    std::ptr::copy_nonoverlapping(
        src.cast::<u8>(),
        (&mut v as *mut T).cast::<u8>(),
        len.min(std::mem::size_of::<T>()),
    );
    v
}

pub(crate) fn stage_code(s: Stage) -> u32 {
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
pub(crate) struct Callback {
    f: unsafe extern "C" fn(*mut c_void, u32, f64) -> i32,
    user: *mut c_void,
}

// SAFETY: the caller promises the callback may be called from any thread with its `user`
// (sdv.h); the reporter never calls it twice at once.
unsafe impl Send for Callback {}
unsafe impl Sync for Callback {}

impl Callback {
    pub(crate) fn new(f: sdv_progress_fn, user: *mut c_void) -> Option<Callback> {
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
pub(crate) fn with_progress<T>(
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

/// The `SDV_SIGN_` value of a HEAD `sign_method` (spec §5).
pub(crate) fn sign_code(method: SignMethod) -> u32 {
    match method {
        SignMethod::Paper => SDV_SIGN_PAPER,
        SignMethod::Pseudonormal => SDV_SIGN_PSEUDONORMAL,
        SignMethod::Winding => SDV_SIGN_WINDING,
        SignMethod::Unsigned => SDV_SIGN_UNSIGNED,
        SignMethod::Scalar => SDV_SIGN_VOLUME,
        SignMethod::Other(_) => SDV_SIGN_OTHER,
    }
}

pub(crate) fn up_code(up: Option<UpAxis>) -> u32 {
    UpAxis::to_u8(up) as u32
}

pub(crate) fn up_axis(code: u32, what: &str) -> R<Option<UpAxis>> {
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
