//! Encoding: options, `sdv_encode` of a mesh, `sdv_encode_volume`, memory estimates and
//! the output buffer.

use super::*;
use libsdv::Depth;

/// Fills `opts` with the defaults (resolution 128, no size limit, `SDV_SIGN_AUTO`, arithmetic
/// coding, quantisation 1/64 of a cell, no up axis, no quality target, no progress callback),
/// as far as the caller's ABI minor knows the struct.
///
/// Depth: encodes through this ABI code every bit plane (a whole file decodes `complete`), as
/// before issue 25. The command line and the Rust library end a file by default where its
/// surface stops improving (`sdv encode --depth floor`); that choice needs a field of this
/// struct, an ABI minor of its own, and is not offered here yet.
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
pub(crate) fn default_options() -> sdv_encode_options {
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
pub(crate) struct Encode {
    opts: EncodeOptions,
    /// The PSNR to reach, from `target_psnr` or `target_error`.
    target: Option<f64>,
    progress: Option<Callback>,
}

pub(crate) fn encode_options(o: &sdv_encode_options) -> R<Encode> {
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
            // Every bit plane, as before issue 25: a C caller keeps the bytes and the
            // `complete` of a whole file it was written for (see `sdv_encode_options_init`).
            depth: Depth::Full,
            ..EncodeOptions::default()
        },
        target,
        progress: Callback::new(o.progress, o.progress_user),
    })
}

/// The caller's options (as far as its ABI minor knows them), or the defaults for NULL.
pub(crate) unsafe fn options_arg(abi_version: u32, opts: *const sdv_encode_options) -> R<Encode> {
    if opts.is_null() {
        return encode_options(&default_options());
    }
    let o = read_prefix(opts, default_options(), options_len(minor_of(abi_version)));
    encode_options(&o)
}

/// Samples the surface comparison of a quality target takes (as the command line).
pub(crate) const TARGET_SAMPLES: usize = 200_000;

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
                None => libsdv::encode_mesh_with(&mesh, &enc.opts, p).map(|(b, _)| b),
                Some(db) => {
                    libsdv::encode_mesh_to_psnr_with(&mesh, &enc.opts, db, TARGET_SAMPLES, p)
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
                None => libsdv::encode_volume_with(&vol, &enc.opts, p).map(|(b, _)| b),
                Some(db) => {
                    let reference = libsdv::surface::try_extract_mesh_at(&vol, 0.0)?;
                    if reference.triangles.is_empty() {
                        return Err(Error::invalid(
                            "opts: a quality target needs a surface to measure, but the \
                             volume has no zero isosurface",
                        ));
                    }
                    libsdv::encode_volume_to_psnr_with(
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
pub(crate) const ENCODE_BYTES_PER_SAMPLE: u64 = 32;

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
        let avail = libsdv::available_memory();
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 25: encodes through the C ABI stay at full depth, with or without a size limit.
    #[test]
    fn c_encodes_code_every_bit_plane() {
        for max_bytes in [0, 5000] {
            let e = encode_options(&sdv_encode_options {
                max_bytes,
                ..default_options()
            })
            .ok()
            .unwrap();
            assert_eq!(e.opts.depth, Depth::Full);
            assert_eq!(e.opts.max_bytes, (max_bytes > 0).then_some(max_bytes));
        }
    }
}
