//! Versions, the last error and its status names, and the worker-thread count.

use super::*;

pub(crate) const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut v = 0u32;
    let mut i = 0;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

pub(crate) const VERSION: u32 = (parse_u32(env!("CARGO_PKG_VERSION_MAJOR")) << 16)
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
