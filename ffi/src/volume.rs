//! Distance volumes: their grid and samples, and surfaces extracted from them.

use super::*;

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
