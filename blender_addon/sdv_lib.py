"""libsdv through its C ABI (ffi/sdv.h) with ctypes. No bpy here: plain Python can use it.

Every constructor gets ABI_VERSION; a library of another ABI major (or an older minor) is
refused with a message naming both versions. Failures raise SdvError with libsdv's message;
a call cancelled from its progress callback raises SdvCancelled.

Long calls take a `Progress`: libsdv calls it (from any of its threads, never two at once)
with the share done, and it answers whether to stop. It only stores numbers, so a Python
thread running the call and another reading the fraction need no lock; ctypes releases the
GIL during the call.
"""

import ctypes
import ctypes.util
import os
import sys
from array import array
from dataclasses import dataclass

# SDV_ABI_VERSION of the header this module was written against: (major << 8) | minor.
ABI_VERSION = 0x0101

_BUDGET_ALL = 0
_BUDGET_BYTES = 1
_OK = 0
_NEED_MORE = 1
_ERR_TOO_LARGE = -4
_ERR_CANCELLED = -10

# sdv_encode_options.sign
SIGN_PSEUDONORMAL = 0
SIGN_PAPER = 1
SIGN_AUTO = 2
SIGN_WINDING = 3
SIGN_UNSIGNED = 4
SIGN_VOLUME = 5  # sdv_info.sign: encoded from a volume with its own signs
SIGN_OTHER = 6  # sdv_info.sign: a rule this library does not know

# SDV_UP_ values (sdv_encode_options.up_axis, sdv_info.up_axis): 0 not recorded.
UP_UNKNOWN = 0
UP_AXES = ("", "X", "Y", "Z", "-X", "-Y", "-Z")  # index = code, as in bpy_extras axis names

# The level set an unsigned file's surface is, in cells of the decoded grid: what
# sdv_decoder_decode returns for it (sdv_info.sign == SIGN_UNSIGNED), as `sdv decode` does.
UNSIGNED_ISO_CELLS = 0.5

# SDV_STAGE_ values, for progress texts.
STAGES = {1: "distances", 2: "wavelet transform", 3: "coding", 4: "decoding", 5: "surface"}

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
    -10: "cancelled",
}


class SdvError(Exception):
    """A libsdv failure, or the library missing or of the wrong ABI version."""


class SdvCancelled(SdvError):
    """The call was cancelled from its progress callback (SDV_ERR_CANCELLED)."""


_PROGRESS_FN = ctypes.CFUNCTYPE(ctypes.c_int32, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_double)


class Progress:
    """Shared by the thread running a libsdv call and the one showing its progress.

    libsdv writes `stage` and `fraction` (of that call); `begin(lo, hi)` maps the next call's
    0..1 onto lo..hi of the whole job, so `overall` grows across several calls. Setting
    `cancel` makes the running call stop at its next step with SdvCancelled."""

    def __init__(self):
        self.stage = 0
        self.fraction = 0.0
        self.overall = 0.0
        self.cancel = False
        self.calls = 0
        self._lo, self._hi = 0.0, 1.0
        # Kept as an attribute: the C function pointer lives as long as this object.
        self.c_callback = _PROGRESS_FN(self._called)

    def begin(self, lo, hi):
        self._lo, self._hi = lo, hi
        self.overall = max(self.overall, lo)

    def _called(self, _user, stage, fraction):
        # Runs on a libsdv thread: plain stores only, never bpy, never an exception out.
        try:
            self.calls += 1
            self.stage = int(stage)
            self.fraction = min(max(float(fraction), 0.0), 1.0)
            self.overall = max(self.overall, self._lo + (self._hi - self._lo) * self.fraction)
            return 1 if self.cancel else 0
        except Exception:  # noqa: BLE001  (nothing may unwind into libsdv)
            return 1

    @property
    def stage_name(self):
        return STAGES.get(self.stage, "starting")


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
        # ABI 1.1
        ("up_axis", ctypes.c_uint32),
        ("target_psnr", ctypes.c_double),
        ("target_error", ctypes.c_double),
        ("progress", _PROGRESS_FN),
        ("progress_user", ctypes.c_void_p),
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
        # ABI 1.1
        ("up_axis", ctypes.c_uint32),
        ("sign", ctypes.c_uint32),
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
    up_axis: int  # an SDV_UP_ code; 0 when the file records none
    sign: int  # the SIGN_ rule the file was encoded with (sdv_info.sign)

    @property
    def unsigned(self):
        return self.sign == SIGN_UNSIGNED

    @property
    def up_name(self):
        """The recorded up axis as bpy_extras names it ("Z", "-Y", ...), "" when none."""
        return UP_AXES[self.up_axis] if 0 <= self.up_axis < len(UP_AXES) else ""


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
    iso: float  # the level set drawn, in mesh units (0, or half a cell for an unsigned file)

    @property
    def vertex_count(self):
        return len(self.positions) // 3

    @property
    def triangle_count(self):
        return len(self.indices) // 3


@dataclass(frozen=True)
class EncodeEstimate:
    """What an encode would take (sdv_encode_memory_estimate)."""

    bytes: int
    available: int  # 0 when the machine cannot tell
    dims: tuple
    cell: float

    @property
    def fits(self):
        return self.available == 0 or self.bytes <= self.available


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
    p = c.POINTER
    sigs = {
        "sdv_abi_version": ([], c.c_uint32),
        "sdv_version_string": ([], c.c_char_p),
        "sdv_last_error": ([], c.c_char_p),
        "sdv_set_threads": ([c.c_uint32], c.c_int),
        "sdv_encode_options_init": ([c.c_uint32, p(_EncodeOptions)], c.c_int),
        "sdv_encode": (
            [c.c_uint32, c.c_void_p, c.c_size_t, c.c_void_p, c.c_size_t, p(_EncodeOptions),
             p(c.c_void_p)],
            c.c_int,
        ),
        "sdv_encode_memory_estimate": (
            [c.c_uint32, p(c.c_double), p(c.c_double), p(_EncodeOptions), p(c.c_uint64),
             p(c.c_uint64), p(_Grid)],
            c.c_int,
        ),
        "sdv_buffer_data": ([c.c_void_p], c.c_void_p),
        "sdv_buffer_size": ([c.c_void_p], c.c_size_t),
        "sdv_buffer_free": ([c.c_void_p], None),
        "sdv_decoder_new": ([c.c_uint32, p(c.c_void_p)], c.c_int),
        "sdv_decoder_append": ([c.c_void_p, c.c_char_p, c.c_size_t], c.c_int),
        "sdv_decoder_open": ([c.c_uint32, c.c_char_p, c.c_size_t, p(c.c_void_p)], c.c_int),
        "sdv_decoder_info": ([c.c_void_p, p(_Info)], c.c_int),
        "sdv_decoder_set_progress": ([c.c_void_p, _PROGRESS_FN, c.c_void_p], c.c_int),
        "sdv_decoder_set_memory_limit": ([c.c_void_p, c.c_uint64], c.c_int),
        "sdv_decoder_memory": ([c.c_void_p, c.c_uint32, p(c.c_uint64)], c.c_int),
        "sdv_decoder_decode": (
            [c.c_void_p, c.c_uint32, c.c_size_t, c.c_uint32, p(c.c_void_p), p(c.c_void_p),
             p(_Stats)],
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
    # The version first: an older library lacks the 1.1 functions _bind looks up.
    try:
        lib.sdv_abi_version.restype = ctypes.c_uint32
        have = lib.sdv_abi_version()
    except AttributeError:
        raise SdvError(f"{path} is not libsdv (no sdv_abi_version)") from None
    if have >> 8 != ABI_VERSION >> 8 or (have & 0xFF) < (ABI_VERSION & 0xFF):
        raise SdvError(
            f"{path} implements libsdv ABI {have >> 8}.{have & 0xFF}; this add-on needs "
            f"{ABI_VERSION >> 8}.{ABI_VERSION & 0xFF} (same major, minor at least as new). "
            "Install the matching library."
        )
    try:
        _bind(lib)
    except AttributeError as e:
        raise SdvError(f"{path} is not libsdv (missing {e})") from None
    lib.sdv_set_threads(min(os.cpu_count() or 1, 8))
    _lib = lib
    return lib


def library_version():
    """The loaded library's version string, such as "0.1.0"."""
    return load().sdv_version_string().decode()


def _check(lib, status, what):
    if status < 0:
        msg = lib.sdv_last_error().decode("utf-8", "replace")
        if status == _ERR_CANCELLED:
            raise SdvCancelled(f"{what} cancelled")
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
        up_axis=info.up_axis,
        sign=info.sign,
    )


def read_info(data):
    """The header of a .sdv file (or a prefix reaching its payload)."""
    lib = load()
    dec = _open(lib, data)
    try:
        return _info(lib, dec)
    finally:
        lib.sdv_decoder_free(dec)


def decode_memory(data, level=0):
    """Working memory in bytes of a decode of `data` at `level` (sdv_decoder_memory)."""
    lib = load()
    dec = _open(lib, data)
    try:
        out = ctypes.c_uint64()
        _check(lib, lib.sdv_decoder_memory(dec, level, ctypes.byref(out)), "decode memory")
        return out.value
    finally:
        lib.sdv_decoder_free(dec)


def _mesh_arrays(lib, mesh):
    nv = lib.sdv_mesh_vertex_count(mesh)
    nt = lib.sdv_mesh_triangle_count(mesh)
    pos, idx = array("f"), array("I")
    if nv:
        pos.frombytes(ctypes.string_at(lib.sdv_mesh_positions(mesh), 12 * nv))
    if nt:
        idx.frombytes(ctypes.string_at(lib.sdv_mesh_indices(mesh), 12 * nt))
    return pos, idx


def decode(data, budget_bytes=None, level=0, progress=None):
    """Decodes the first `budget_bytes` bytes of a .sdv file (all when None) at resolution
    `level` (0 = full). An unsigned file's surface is its level set at half a cell (the C
    ABI's, as `sdv decode` draws it). Returns (Surface, FileInfo)."""
    lib = load()
    dec = _open(lib, data)
    mesh = ctypes.c_void_p()
    try:
        info = _info(lib, dec)
        if budget_bytes is None or budget_bytes >= info.file_bytes:
            budget, amount = _BUDGET_ALL, 0
        else:
            budget, amount = _BUDGET_BYTES, int(budget_bytes)
        if progress is not None:
            _check(lib, lib.sdv_decoder_set_progress(dec, progress.c_callback, None), "progress")
        stats = _Stats()
        status = lib.sdv_decoder_decode(
            dec, budget, amount, level, ctypes.byref(mesh), None, ctypes.byref(stats)
        )
        _check(lib, status, "decode")
        iso = UNSIGNED_ISO_CELLS * stats.grid.cell if info.unsigned else 0.0
        pos, idx = _mesh_arrays(lib, mesh)
        surface = Surface(
            positions=pos,
            indices=idx,
            bytes_used=stats.bytes_used,
            passes_complete=stats.passes_complete,
            complete=bool(stats.complete),
            dims=tuple(stats.grid.dims),
            cell=stats.grid.cell,
            iso=iso,
        )
        return surface, info
    finally:
        lib.sdv_mesh_free(mesh)
        lib.sdv_decoder_free(dec)


def _options(lib, resolution, cell, max_bytes, sign, up_axis, target_psnr, target_error):
    opts = _EncodeOptions()
    _check(lib, lib.sdv_encode_options_init(ABI_VERSION, ctypes.byref(opts)), "options")
    opts.resolution = int(resolution)
    opts.cell = float(cell)
    opts.max_bytes = int(max_bytes)
    opts.sign = int(sign)
    opts.up_axis = int(up_axis)
    opts.target_psnr = float(target_psnr)
    opts.target_error = float(target_error)
    return opts


def encode_estimate(lo, hi, resolution=128, cell=0.0, sign=SIGN_AUTO):
    """What encoding a mesh with bounding box lo..hi would take, with no work done. A grid
    beyond what the machine has is not an error here: see EncodeEstimate.fits."""
    lib = load()
    opts = _options(lib, resolution, cell, 0, sign, UP_UNKNOWN, 0.0, 0.0)
    lo_c = (ctypes.c_double * 3)(*map(float, lo))
    hi_c = (ctypes.c_double * 3)(*map(float, hi))
    need, avail, grid = ctypes.c_uint64(), ctypes.c_uint64(), _Grid()
    status = lib.sdv_encode_memory_estimate(
        ABI_VERSION, lo_c, hi_c, ctypes.byref(opts), ctypes.byref(need), ctypes.byref(avail),
        ctypes.byref(grid),
    )
    if status == _ERR_TOO_LARGE and need.value > avail.value > 0:
        status = _OK  # the figures are filled: the caller says it does not fit
    _check(lib, status, "memory estimate")
    return EncodeEstimate(need.value, avail.value, tuple(grid.dims), grid.cell)


def encode(
    positions,
    indices,
    resolution=128,
    cell=0.0,
    max_bytes=0,
    sign=SIGN_AUTO,
    up_axis=UP_UNKNOWN,
    target_psnr=0.0,
    target_error=0.0,
    progress=None,
):
    """Encodes a triangle mesh to the bytes of a .sdv file. `positions`: flat float32 x y z
    (any buffer, e.g. array('f') or a numpy array); `indices`: flat uint32, three per
    triangle, counter-clockwise seen from outside. `resolution` samples along the longest
    axis, or 0 to use `cell`; `sign` a SIGN_ rule; `up_axis` the SDV_UP_ code recorded in the
    file. At most one of `max_bytes` (a size cap), `target_psnr` (dB) and `target_error`
    (relative RMS surface error) cuts the file; 0 for none."""
    lib = load()
    pos = memoryview(positions).cast("B")
    idx = memoryview(indices).cast("B")
    if pos.nbytes % 12 or idx.nbytes % 12:
        raise SdvError("encode: positions and indices must hold whole triples of 4-byte values")
    pos_c = (ctypes.c_char * pos.nbytes).from_buffer_copy(pos) if pos.nbytes else None
    idx_c = (ctypes.c_char * idx.nbytes).from_buffer_copy(idx) if idx.nbytes else None
    opts = _options(lib, resolution, cell, max_bytes, sign, up_axis, target_psnr, target_error)
    if progress is not None:
        opts.progress = progress.c_callback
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
