//! Decoding: `sdv_decoder`, a thin layer over the library's `stream::StreamDecoder`, which
//! holds the bytes as they arrive and decodes any prefix.

use super::*;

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
                    dec.stream.header_bound()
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
        out.sign = sign_code(d.header().sign());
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

pub(crate) fn check_level(d: &StreamInfo<'_>, level: u32) -> R<()> {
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
pub(crate) fn level_grid(d: &StreamInfo<'_>, level: u32) -> Grid {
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

pub(crate) fn budget_of(budget: u32, amount: usize) -> R<Budget> {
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
pub(crate) fn decode_one(
    dec: &mut sdv_decoder,
    budget: Budget,
    level: u32,
    want_mesh: bool,
) -> R<Option<(libsdv::Decoded, Option<Mesh>, usize)>> {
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

pub(crate) fn stats_of(decoded: &libsdv::Decoded, used: usize) -> sdv_decode_stats {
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
        match volume {
            Some(out) => {
                *out = boxed(sdv_volume {
                    vol: decoded.volume,
                })
            }
            // Not wanted: its memory serves the next decode (no fresh pages at each redraw).
            None => dec.stream.recycle(decoded.volume),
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
        dec.stream.recycle(decoded.volume);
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
