"""Blender mesh data in and out of sdv_lib: what the import and export operators execute.

Each operation is split in three so that the long middle part can run on a Python thread
(`jobs.Job`) while Blender stays responsive: `prepare_*` (main thread: reads Blender data,
checks the options, may raise ValueError), `*_work(plan, progress)` (no bpy: the libsdv calls)
and `finish_*` (main thread: creates the objects, writes the report).

Axes. The export writes Blender's world coordinates turned by Forward/Up (`axis_conversion`,
the defaults Y forward and Z up leave them as they are, as Blender's PLY and STL exporters do)
and scaled, and records the Up axis in the file. The import turns a file that records its up
axis so that this axis points up in Blender (+Z), by the same rotation `sdv decode -o x.glb`
followed by Blender's glTF importer applies, so both land alike; Forward/Up apply to files that
record none (or to every file with "Up from File" off).
"""

import os
from dataclasses import dataclass

import bpy
import numpy as np
from bpy_extras.io_utils import axis_conversion

from . import sdv_lib

# path -> ((mtime, size), FileInfo or error text): the import dialog redraws often.
_info_cache = {}

SIGN_RULES = {
    "AUTO": sdv_lib.SIGN_AUTO,
    "PSEUDONORMAL": sdv_lib.SIGN_PSEUDONORMAL,
    "WINDING": sdv_lib.SIGN_WINDING,
    "UNSIGNED": sdv_lib.SIGN_UNSIGNED,
}

# File axes -> Blender axes for a file recording each up axis: the rotation to +Y up that
# `sdv decode -o x.glb` applies (src/format/header.rs, UpAxis::rotation_to_y_up), then glTF's
# Y up to Blender's Z up as Blender's glTF importer does ((x, y, z) -> (x, -z, y)).
_GLTF_TO_BLENDER = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=np.float64)
_TO_Y_UP = {
    "Y": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    "Z": [[1, 0, 0], [0, 0, 1], [0, -1, 0]],
    "-Z": [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
    "X": [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
    "-X": [[0, 1, 0], [-1, 0, 0], [0, 0, 1]],
    "-Y": [[1, 0, 0], [0, -1, 0], [0, 0, -1]],
}
FROM_RECORDED_UP = {
    up: _GLTF_TO_BLENDER @ np.array(r, dtype=np.float64) for up, r in _TO_Y_UP.items()
}


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


def size_text(n):
    if n < 1_000_000:
        return f"{n / 1000:.1f} KB"
    if n < 1_000_000_000:
        return f"{n / 1e6:.2f} MB"
    return f"{n / 1e9:.2f} GB"


def cached_info(path):
    """The header of `path` as FileInfo, an error text, or None when no file is chosen."""
    if not path or not os.path.isfile(path):
        return None
    st = os.stat(path)
    key = (st.st_mtime_ns, st.st_size)
    hit = _info_cache.get(path)
    if hit is not None and hit[0] == key:
        return hit[1]
    try:
        info = sdv_lib.read_info(read_bytes(path))
    except (OSError, sdv_lib.SdvError) as e:
        info = str(e)
    _info_cache.clear()
    _info_cache[path] = (key, info)
    return info


def scale_of(op, context, importing=False):
    """File units per Blender unit: Scale, times the scene's unit scale (metres per Blender
    unit) with "Scene Unit"; an import uses the inverse."""
    scale = op.global_scale
    if op.use_scene_unit:
        unit = context.scene.unit_settings.scale_length
        scale = scale / unit if importing else scale * unit
    return scale


def _turn(forward, up, to_file):
    """Blender -> file axes (`to_file`) or file -> Blender, for a file's Forward/Up."""
    if forward[-1] == up[-1]:
        raise ValueError(f"Forward {forward} and Up {up} must be different axes")
    if to_file:
        return np.array(axis_conversion(to_forward=forward, to_up=up), dtype=float)
    return np.array(axis_conversion(from_forward=forward, from_up=up), dtype=float)


def export_matrix(op, context):
    """Blender world -> file coordinates: the axes turned by Forward/Up, times the scale."""
    return _turn(op.axis_forward, op.axis_up, True) * scale_of(op, context)


def import_matrix(op, context, info):
    """File -> Blender coordinates (3x3) for a file whose header is `info`, and a text saying
    which axes were used."""
    if op.use_file_up and info.up_name in FROM_RECORDED_UP:
        turn, how = FROM_RECORDED_UP[info.up_name], f"up {info.up_name} from the file"
    else:
        turn = _turn(op.axis_forward, op.axis_up, False)
        how = f"forward {op.axis_forward}, up {op.axis_up}"
        if info.up_axis == sdv_lib.UP_UNKNOWN:
            how += " (the file records no up axis)"
    return turn * scale_of(op, context, importing=True), how


# ---------------------------------------------------------------------------------------------
# Import


# (path, mtime, size, level) -> bytes or error text, for the import dialog.
_memory_cache = {}


def cached_decode_memory(path, level):
    """The working memory of a decode of `path` at `level` (bytes), or an error text."""
    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size, level)
    if key not in _memory_cache:
        _memory_cache.clear()
        try:
            _memory_cache[key] = sdv_lib.decode_memory(read_bytes(path), level)
        except (OSError, sdv_lib.SdvError) as e:
            _memory_cache[key] = str(e)
    return _memory_cache[key]


def budget_of(op, info):
    """Bytes the import operator's budget asks for (at least the header). A budget of 0
    bytes or 0 % is a ValueError: it would decode nothing."""
    if op.budget_mode == "FRACTION":
        if op.fraction <= 0.0:
            raise ValueError("a budget of 0 % decodes nothing; choose a fraction above 0")
        want = round(op.fraction * info.file_bytes)
    else:
        if op.budget_bytes <= 0:
            raise ValueError("a budget of 0 bytes decodes nothing; choose at least the header")
        want = op.budget_bytes
    return max(int(want), info.header_bytes)


def level_of(op, info, budget):
    """The resolution level to decode at: the operator's (0, the finest, by default), or with
    "Lighter Mesh" the budget's: level ceil(log2(file / bytes decoded)), at most the file's
    coarsest."""
    if not op.lighter_mesh:
        return op.level
    share = min(budget, info.bytes_present) / max(info.file_bytes, 1)
    level = 0
    while level < info.levels and share * 2**level < 0.999:  # 0.999: bytes are whole
        level += 1
    return level


@dataclass
class ImportPlan:
    path: str
    name: str
    data: bytes
    info: object
    budget: int
    level: int
    matrix: object
    axes: str


def prepare_import(context, path, op):
    """Reads `path` and checks the operator's budget and level against it (main thread)."""
    data = read_bytes(path)
    info = sdv_lib.read_info(data)
    budget = budget_of(op, info)
    level = level_of(op, info, budget)
    if level > info.levels:
        raise ValueError(f"resolution level {level} beyond the file's coarsest, {info.levels}")
    matrix, axes = import_matrix(op, context, info)
    name = os.path.splitext(os.path.basename(path))[0] or "sdv"
    return ImportPlan(path, name, data, info, budget, level, matrix, axes)


def import_work(plans, progress):
    """Decodes each plan (no bpy: may run on a thread). Returns [(plan, Surface)]."""
    out = []
    for i, plan in enumerate(plans):
        progress.begin(i / len(plans), (i + 1) / len(plans))
        surface, _ = sdv_lib.decode(
            plan.data, budget_bytes=plan.budget, level=plan.level, progress=progress
        )
        if surface.triangle_count == 0:
            what = "the whole file" if surface.complete else f"{surface.bytes_used} bytes"
            raise ValueError(
                f"{os.path.basename(plan.path)}: the surface decoded from {what} at level "
                f"{plan.level} is empty"
                + ("" if surface.complete else "; decode more bytes or a finer level")
            )
        out.append((plan, surface))
    return out


def finish_import(context, decoded, smooth):
    """Creates one object per decoded surface (main thread). Returns (objects, texts)."""
    objects, texts = [], []
    for plan, surface in decoded:
        obj = _new_object(context, plan, surface, smooth)
        objects.append(obj)
        info, nv, nt = plan.info, surface.vertex_count, surface.triangle_count
        text = (
            f"Imported {obj.name}: {nv} vertices, {nt} triangles from {surface.bytes_used} of "
            f"{info.file_bytes} bytes ({surface.passes_complete} of {info.passes} passes, "
            f"level {plan.level}, grid {' x '.join(map(str, surface.dims))}; {plan.axes})"
        )
        if info.unsigned:
            text += f"; an unsigned file: the shell at {sdv_lib.UNSIGNED_ISO_CELLS} cell"
        if info.bytes_present < info.file_bytes:
            text += f"; the file is incomplete ({info.bytes_present} of {info.file_bytes} bytes)"
        texts.append(text)
    select_only(context, objects)
    return objects, texts


def _new_object(context, plan, surface, smooth):
    nv, nt = surface.vertex_count, surface.triangle_count
    co = np.frombuffer(surface.positions, dtype=np.float32).reshape(-1, 3).astype(np.float64)
    co = (co @ plan.matrix.T).astype(np.float32)
    tri = np.frombuffer(surface.indices, dtype=np.uint32).reshape(-1, 3).astype(np.int32)
    if np.linalg.det(plan.matrix) < 0:
        tri = tri[:, ::-1]  # a mirroring axis choice would turn the faces inside out
    mesh = bpy.data.meshes.new(plan.name)
    mesh.vertices.add(nv)
    mesh.vertices.foreach_set("co", co.ravel())
    mesh.loops.add(3 * nt)
    mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(tri).ravel())
    mesh.polygons.add(nt)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * nt, 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.validate(clean_customdata=False)
    # Set both ways: since Blender 4.1 a new mesh is smooth unless told otherwise.
    mesh.polygons.foreach_set("use_smooth", np.full(len(mesh.polygons), smooth, dtype=bool))
    mesh.update()
    obj = bpy.data.objects.new(plan.name, mesh)
    context.collection.objects.link(obj)
    # What was decoded, shown under Object Properties > Custom Properties.
    obj["sdv_bytes_used"] = surface.bytes_used
    obj["sdv_file_bytes"] = plan.info.file_bytes
    obj["sdv_passes"] = surface.passes_complete
    obj["sdv_level"] = plan.level
    obj["sdv_cell"] = surface.cell
    obj["sdv_up_axis"] = plan.info.up_name or "unknown"
    return obj


def select_only(context, objects):
    for o in context.view_layer.objects:
        o.select_set(False)
    for o in objects:
        o.select_set(True)
    if objects:
        context.view_layer.objects.active = objects[-1]


# ---------------------------------------------------------------------------------------------
# Export

_KINDS = {"MESH", "CURVE", "SURFACE", "META", "FONT"}


def export_objects(context, op):
    """The objects the export operator's limits leave: a named collection (Collection
    Exporters) alone, else the view layer's objects limited to the selection (the active one
    when nothing is selected), the visible ones and the active collection, as asked."""
    name = getattr(op, "collection", "")
    if name:
        coll = bpy.data.collections.get(name)
        if coll is None:
            raise ValueError(f"no collection named {name!r}")
        return [o for o in coll.all_objects if o.type in _KINDS]
    objs = list(context.view_layer.objects)
    if op.use_selection:
        chosen = [o for o in objs if o.select_get()]
        if not chosen and context.active_object is not None:
            chosen = [context.active_object]
        objs = chosen
    if op.use_visible:
        objs = [o for o in objs if o.visible_get()]
    if op.use_active_collection:
        inside = set(context.view_layer.active_layer_collection.collection.all_objects)
        objs = [o for o in objs if o in inside]
    return [o for o in objs if o.type in _KINDS]


def _limits_text(op):
    parts = [p for p, on in (("selected", op.use_selection), ("visible", op.use_visible),
                             ("in the active collection", op.use_active_collection)) if on]
    return "mesh objects" + (" (" + ", ".join(parts) + ")" if parts else "")


def bounds(context, objects, matrix, evaluated):
    """The file-coordinate bounding box of `objects` from their bounding boxes (cheap: no
    triangles are gathered), or None when there is none. `evaluated` asks the depsgraph for
    the modifiers' result; a dialog's draw uses the objects' own boxes (what the viewport last
    evaluated), as it may not evaluate."""
    depsgraph = context.evaluated_depsgraph_get() if evaluated else None
    pts = []
    for obj in objects:
        src = obj.evaluated_get(depsgraph) if evaluated else obj
        corners = np.array([tuple(c) for c in src.bound_box], dtype=np.float64)
        m = np.array(obj.matrix_world, dtype=np.float64)
        pts.append((corners @ m[:3, :3].T + m[:3, 3]) @ matrix.T)
    if not pts:
        return None
    pts = np.concatenate(pts)
    return pts.min(axis=0), pts.max(axis=0)


def grid_args(op):
    if op.sizing == "RESOLUTION":
        return op.resolution, 0.0
    return 0, op.cell


def estimate(context, op, in_draw=False):
    """(objects, EncodeEstimate or None) for the export operator's current settings."""
    objects = export_objects(context, op)
    box = bounds(context, objects, export_matrix(op, context), op.apply_modifiers and not in_draw)
    if box is None:
        return objects, None
    resolution, cell = grid_args(op)
    est = sdv_lib.encode_estimate(box[0], box[1], resolution, cell, SIGN_RULES[op.sign])
    return objects, est


def refusal(est):
    """The text refusing an encode that needs more memory than the machine has, or None."""
    if est is None or est.fits:
        return None
    nx, ny, nz = est.dims
    return (
        f"grid {nx} x {ny} x {nz} needs about {size_text(est.bytes)} to encode, but "
        f"{size_text(est.available)} are available; lower the resolution"
    )


def gather_triangles(context, objects, apply_modifiers, matrix):
    """The triangles of `objects` in file coordinates (world, then `matrix`): flat float32
    positions, flat uint32 indices."""
    depsgraph = context.evaluated_depsgraph_get()
    all_pos, all_idx, base = [], [], 0
    for obj in objects:
        src = obj.evaluated_get(depsgraph) if apply_modifiers else obj
        mesh = src.to_mesh(preserve_all_data_layers=False, depsgraph=depsgraph)
        try:
            mesh.calc_loop_triangles()
            nv, nt = len(mesh.vertices), len(mesh.loop_triangles)
            if nv == 0 or nt == 0:
                continue
            co = np.empty(3 * nv, dtype=np.float32)
            mesh.vertices.foreach_get("co", co)
            tri = np.empty(3 * nt, dtype=np.int32)
            mesh.loop_triangles.foreach_get("vertices", tri)
        finally:
            src.to_mesh_clear()
        m = np.array(obj.matrix_world, dtype=np.float64)
        m3 = matrix @ m[:3, :3]
        world = co.reshape(-1, 3).astype(np.float64) @ m3.T + matrix @ m[:3, 3]
        tri = tri.reshape(-1, 3)
        if np.linalg.det(m3) < 0:
            tri = tri[:, ::-1]  # a mirroring transform turns the faces inside out
        all_pos.append(world.astype(np.float32))
        all_idx.append(tri.astype(np.uint32) + base)
        base += nv
    if not all_pos:
        return None, None
    return np.concatenate(all_pos).ravel(), np.ascontiguousarray(np.concatenate(all_idx).ravel())


@dataclass
class ExportPlan:
    path: str
    objects: int
    positions: object
    indices: object
    kwargs: dict
    up: str


def export_path(path):
    """`path` with the .sdv extension (added when missing)."""
    return bpy.path.ensure_ext(path, ".sdv")


def prepare_export(context, path, op):
    """Gathers the triangles and checks the options and the memory (main thread)."""
    if not path:
        raise ValueError("no file path given")
    objects, est = estimate(context, op)
    if not objects:
        raise ValueError(f"no {_limits_text(op)} to export")
    text = refusal(est)
    if text is not None:
        raise ValueError(text)
    quality = {"PSNR": ("target_psnr", op.target_psnr), "ERROR": ("target_error", op.target_error)}
    kwargs = {}
    if op.quality in quality:
        key, value = quality[op.quality]
        if value <= 0:
            raise ValueError(f"the {op.quality.lower()} target must be above 0")
        if op.target_kb > 0:
            raise ValueError("a size cap or a quality target, not both: set one of them to 0/None")
        kwargs[key] = value
    matrix = export_matrix(op, context)
    pos, idx = gather_triangles(context, objects, op.apply_modifiers, matrix)
    if pos is None:
        raise ValueError("the objects have no faces")
    resolution, cell = grid_args(op)
    kwargs.update(
        resolution=resolution,
        cell=cell,
        max_bytes=round(op.target_kb * 1000),
        sign=SIGN_RULES[op.sign],
        up_axis=sdv_lib.UP_AXES.index(op.axis_up),
    )
    return ExportPlan(export_path(path), len(objects), pos, idx, kwargs, op.axis_up)


def export_work(plan, progress):
    """Encodes, checks that the file holds a surface, writes it (no bpy: may run on a thread).
    Returns (bytes, FileInfo, Surface)."""
    progress.begin(0.0, 0.85)
    data = sdv_lib.encode(plan.positions, plan.indices, progress=progress, **plan.kwargs)
    progress.begin(0.85, 1.0)
    surface, info = sdv_lib.decode(data, progress=progress)
    if surface.triangle_count == 0:
        raise ValueError(
            "the encoded surface is empty, nothing written: an open sheet (a plane, cloth) "
            "encloses nothing under a signed rule; use Sign: Unsigned Shell"
        )
    tmp = plan.path + ".part"
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, plan.path)
    return data, info, surface


def finish_export(plan, result):
    data, info, surface = result
    nx, ny, nz = info.dims
    return (
        f"Exported {plan.objects} object(s), {len(plan.positions) // 3} vertices, "
        f"{len(plan.indices) // 3} triangles to {os.path.basename(plan.path)}: {len(data)} "
        f"bytes, {info.passes} passes, grid {nx} x {ny} x {nz}, up {plan.up}; it decodes to "
        f"{surface.vertex_count} vertices"
    )
