"""libsdv through its C ABI (ffi/sdv.h) with ctypes. No bpy here: plain Python can use it.

Every constructor gets ABI_VERSION; a library of another ABI major (or an older minor) is
refused with a message naming both versions. Failures raise SdvError with libsdv's message.
"""

import ctypes
import ctypes.util
import os
import sys
from array import array
from dataclasses import dataclass

# SDV_ABI_VERSION of the header this module was written against: (major << 8) | minor.
ABI_VERSION = 0x0100

_BUDGET_ALL = 0
_BUDGET_BYTES = 1
_OK = 0
_NEED_MORE = 1
_ERR_ABI = -5

_STATUS = {
    -1: "a NULL argument",
    -2: "invalid input",
    -3: "not supported",
    -4: "too large",
    -5: "ABI version mismatch",
    -6: "out of memory",
    -7: "I/O error",
    -8: "truncated file",
    -9: "internal error in libsdv",
}


class SdvError(Exception):
    """A libsdv failure, or the library missing or of the wrong ABI version."""


class _Grid(ctypes.Structure):
    _fields_ = [
        ("dims", ctypes.c_size_t * 3),
        ("origin", ctypes.c_double * 3),
        ("cell", ctypes.c_double),
    ]


class _EncodeOptions(ctypes.Structure):
    _fields_ = [
        ("resolution", ctypes.c_uint32),
        ("cell", ctypes.c_double),
        ("max_bytes", ctypes.c_size_t),
        ("sign", ctypes.c_uint32),
        ("entropy", ctypes.c_uint32),
        ("quant", ctypes.c_double),
    ]


class _Info(ctypes.Structure):
    _fields_ = [
        ("grid", _Grid),
        ("levels", ctypes.c_uint32),
        ("passes", ctypes.c_uint32),
        ("passes_present", ctypes.c_uint32),
        ("header_bytes", ctypes.c_size_t),
        ("file_bytes", ctypes.c_size_t),
        ("bytes_present", ctypes.c_size_t),
        ("complete", ctypes.c_int32),
    ]


class _Stats(ctypes.Structure):
    _fields_ = [
        ("bytes_used", ctypes.c_size_t),
        ("passes_complete", ctypes.c_uint32),
        ("complete", ctypes.c_int32),
        ("grid", _Grid),
    ]


@dataclass(frozen=True)
class FileInfo:
    """What a .sdv header says (sdv_info)."""

    dims: tuple
    origin: tuple
    cell: float
    levels: int
    passes: int
    header_bytes: int
    file_bytes: int
    bytes_present: int


@dataclass
class Surface:
    """A decoded surface: flat float32 x y z positions, flat uint32 triangle indices."""

    positions: array
    indices: array
    bytes_used: int
    passes_complete: int
    complete: bool
    dims: tuple
    cell: float

    @property
    def vertex_count(self):
        return len(self.positions) // 3

    @property
    def triangle_count(self):
        return len(self.indices) // 3


_lib = None


def _library_names():
    if sys.platform.startswith("win"):
        return ["sdv.dll"]
    if sys.platform == "darwin":
        return ["libsdv.dylib"]
    return ["libsdv.so", "libsdv.so.1"]


def candidates():
    """Where the library is looked for: only $SDV_LIBRARY when set, else the add-on's lib/
    folder, the repository's target/release (an add-on run from a checkout), the system's."""
    env = os.environ.get("SDV_LIBRARY")
    if env:
        return [env]
    found = []
    # realpath too: an add-on folder symlinked into Blender's extensions finds the checkout.
    for here in dict.fromkeys(
        os.path.dirname(f(__file__)) for f in (os.path.abspath, os.path.realpath)
    ):
        for folder in (os.path.join(here, "lib"), os.path.join(here, "..", "target", "release")):
            found.extend(os.path.join(folder, name) for name in _library_names())
    system = ctypes.util.find_library("sdv")
    if system:
        found.append(system)
    return found


def _bind(lib):
    c = ctypes
    sigs = {
        "sdv_abi_version": ([], c.c_uint32),
        "sdv_version_string": ([], c.c_char_p),
        "sdv_last_error": ([], c.c_char_p),
        "sdv_set_threads": ([c.c_uint32], None),
        "sdv_encode_options_init": ([c.c_uint32, c.POINTER(_EncodeOptions)], c.c_int),
        "sdv_encode": (
            [
                c.c_uint32,
                c.c_void_p,
                c.c_size_t,
                c.c_void_p,
                c.c_size_t,
                c.POINTER(_EncodeOptions),
                c.POINTER(c.c_void_p),
            ],
            c.c_int,
        ),
        "sdv_buffer_data": ([c.c_void_p], c.c_void_p),
        "sdv_buffer_size": ([c.c_void_p], c.c_size_t),
        "sdv_buffer_free": ([c.c_void_p], None),
        "sdv_decoder_new": ([c.c_uint32, c.POINTER(c.c_void_p)], c.c_int),
        "sdv_decoder_append": ([c.c_void_p, c.c_char_p, c.c_size_t], c.c_int),
        "sdv_decoder_open": (
            [c.c_uint32, c.c_char_p, c.c_size_t, c.POINTER(c.c_void_p)],
            c.c_int,
        ),
        "sdv_decoder_info": ([c.c_void_p, c.POINTER(_Info)], c.c_int),
        "sdv_decoder_decode": (
            [
                c.c_void_p,
                c.c_uint32,
                c.c_size_t,
                c.c_uint32,
                c.POINTER(c.c_void_p),
                c.c_void_p,
                c.POINTER(_Stats),
            ],
            c.c_int,
        ),
        "sdv_decoder_free": ([c.c_void_p], None),
        "sdv_mesh_vertex_count": ([c.c_void_p], c.c_size_t),
        "sdv_mesh_triangle_count": ([c.c_void_p], c.c_size_t),
        "sdv_mesh_positions": ([c.c_void_p], c.c_void_p),
        "sdv_mesh_indices": ([c.c_void_p], c.c_void_p),
        "sdv_mesh_free": ([c.c_void_p], None),
    }
    for name, (args, res) in sigs.items():
        fn = getattr(lib, name)
        fn.argtypes = args
        fn.restype = res


def load():
    """The loaded library (cached). Raises SdvError when it is missing or of another ABI."""
    global _lib
    if _lib is not None:
        return _lib
    tried = []
    for path in candidates():
        if not os.path.isabs(path) or os.path.exists(path):
            try:
                lib = ctypes.CDLL(path)
            except OSError as e:
                tried.append(f"{path}: {e}")
                continue
            break
        tried.append(f"{path}: not found")
    else:
        raise SdvError(
            "libsdv not found. Install the add-on zip that includes it, or build it with "
            "'cargo build --release -p sdv-ffi' and set SDV_LIBRARY to the libsdv.so path. "
            "Tried: " + "; ".join(tried)
        )
    try:
        _bind(lib)
    except AttributeError as e:
        raise SdvError(f"{path} is not libsdv (missing {e})") from None
    have = lib.sdv_abi_version()
    if have >> 8 != ABI_VERSION >> 8 or (have & 0xFF) < (ABI_VERSION & 0xFF):
        raise SdvError(
            f"{path} implements libsdv ABI {have >> 8}.{have & 0xFF}; this add-on needs "
            f"{ABI_VERSION >> 8}.{ABI_VERSION & 0xFF} (same major, minor at least as new). "
            "Install the matching library."
        )
    lib.sdv_set_threads(min(os.cpu_count() or 1, 8))
    _lib = lib
    return lib


def library_version():
    """The loaded library's version string, such as "0.1.0"."""
    return load().sdv_version_string().decode()


def _check(lib, status, what):
    if status < 0:
        msg = lib.sdv_last_error().decode("utf-8", "replace")
        kind = _STATUS.get(status, f"status {status}")
        raise SdvError(f"{what}: {kind}: {msg}")
    return status


def _open(lib, data):
    dec = ctypes.c_void_p()
    buf = bytes(data)
    _check(lib, lib.sdv_decoder_open(ABI_VERSION, buf, len(buf), ctypes.byref(dec)), "open")
    return dec


def _info(lib, dec):
    info = _Info()
    _check(lib, lib.sdv_decoder_info(dec, ctypes.byref(info)), "read header")
    g = info.grid
    return FileInfo(
        dims=tuple(g.dims),
        origin=tuple(g.origin),
        cell=g.cell,
        levels=info.levels,
        passes=info.passes,
        header_bytes=info.header_bytes,
        file_bytes=info.file_bytes,
        bytes_present=info.bytes_present,
    )


def read_info(data):
    """The header of a .sdv file (or a prefix reaching its payload)."""
    lib = load()
    dec = _open(lib, data)
    try:
        return _info(lib, dec)
    finally:
        lib.sdv_decoder_free(dec)


def decode(data, budget_bytes=None, level=0):
    """Decodes the first `budget_bytes` bytes of a .sdv file (all when None) at resolution
    `level` (0 = full). Returns (Surface, FileInfo)."""
    lib = load()
    dec = _open(lib, data)
    mesh = ctypes.c_void_p()
    try:
        info = _info(lib, dec)
        if budget_bytes is None or budget_bytes >= info.file_bytes:
            budget, amount = _BUDGET_ALL, 0
        else:
            budget, amount = _BUDGET_BYTES, max(int(budget_bytes), info.header_bytes)
        stats = _Stats()
        _check(
            lib,
            lib.sdv_decoder_decode(
                dec, budget, amount, level, ctypes.byref(mesh), None, ctypes.byref(stats)
            ),
            "decode",
        )
        nv = lib.sdv_mesh_vertex_count(mesh)
        nt = lib.sdv_mesh_triangle_count(mesh)
        pos = array("f")
        idx = array("I")
        if nv:
            pos.frombytes(ctypes.string_at(lib.sdv_mesh_positions(mesh), 12 * nv))
        if nt:
            idx.frombytes(ctypes.string_at(lib.sdv_mesh_indices(mesh), 12 * nt))
        surface = Surface(
            positions=pos,
            indices=idx,
            bytes_used=stats.bytes_used,
            passes_complete=stats.passes_complete,
            complete=bool(stats.complete),
            dims=tuple(stats.grid.dims),
            cell=stats.grid.cell,
        )
        return surface, info
    finally:
        lib.sdv_mesh_free(mesh)
        lib.sdv_decoder_free(dec)


def encode(positions, indices, resolution=128, cell=0.0, max_bytes=0):
    """Encodes a triangle mesh to the bytes of a .sdv file. `positions`: flat float32 x y z
    (any buffer, e.g. array('f') or a numpy array); `indices`: flat uint32, three per
    triangle, counter-clockwise seen from outside. `resolution` samples along the longest
    axis, or 0 to use `cell`; `max_bytes` caps the file size (0: no limit)."""
    lib = load()
    pos = memoryview(positions).cast("B")
    idx = memoryview(indices).cast("B")
    if pos.nbytes % 12 or idx.nbytes % 12:
        raise SdvError("encode: positions and indices must hold whole triples of 4-byte values")
    pos_c = (ctypes.c_char * pos.nbytes).from_buffer_copy(pos) if pos.nbytes else None
    idx_c = (ctypes.c_char * idx.nbytes).from_buffer_copy(idx) if idx.nbytes else None
    opts = _EncodeOptions()
    _check(lib, lib.sdv_encode_options_init(ABI_VERSION, ctypes.byref(opts)), "options")
    opts.resolution = int(resolution)
    opts.cell = float(cell)
    opts.max_bytes = int(max_bytes)
    out = ctypes.c_void_p()
    status = lib.sdv_encode(
        ABI_VERSION,
        ctypes.cast(pos_c, ctypes.c_void_p) if pos_c is not None else None,
        pos.nbytes // 12,
        ctypes.cast(idx_c, ctypes.c_void_p) if idx_c is not None else None,
        idx.nbytes // 12,
        ctypes.byref(opts),
        ctypes.byref(out),
    )
    _check(lib, status, "encode")
    try:
        return ctypes.string_at(lib.sdv_buffer_data(out), lib.sdv_buffer_size(out))
    finally:
        lib.sdv_buffer_free(out)
