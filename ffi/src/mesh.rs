//! Meshes: reading (PLY, OBJ, OFF, STL, glTF) from files and memory, writing, accessors.

use super::*;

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
