"""Blender mesh data in and out of sdv_lib: what the import and export operators execute."""

import os

import bpy
import numpy as np

from . import sdv_lib

# path -> ((mtime, size), FileInfo or error text): the import dialog redraws often.
_info_cache = {}


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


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


def budget_of(op, info):
    """Bytes the import operator's budget asks for (at least the header)."""
    if op.budget_mode == "FRACTION":
        want = round(op.fraction * info.file_bytes)
    else:
        want = op.budget_bytes
    return max(int(want), info.header_bytes)


def level_of(op, info):
    """The resolution level to decode at: the operator's, or with `auto_level` the budget's
    (level ceil(log2(file / bytes decoded)), at most the file's coarsest)."""
    if not op.auto_level:
        return op.level
    share = min(budget_of(op, info), info.bytes_present) / max(info.file_bytes, 1)
    level = 0
    while level < info.levels and share * 2**level < 0.999:  # 0.999: bytes are whole
        level += 1
    return level


def import_file(context, path, op):
    """Decodes `path` at the operator's budget and level into a new object named after the
    file, in world coordinates. Returns (object, report text)."""
    data = read_bytes(path)
    info = sdv_lib.read_info(data)
    level = level_of(op, info)
    if level > info.levels:
        raise ValueError(f"resolution level {level} beyond the file's coarsest, {info.levels}")
    budget = budget_of(op, info)
    surface, info = sdv_lib.decode(data, budget_bytes=budget, level=level)
    name = os.path.splitext(os.path.basename(path))[0] or "sdv"
    mesh = bpy.data.meshes.new(name)
    nv, nt = surface.vertex_count, surface.triangle_count
    mesh.vertices.add(nv)
    mesh.vertices.foreach_set("co", np.frombuffer(surface.positions, dtype=np.float32))
    if nt:
        mesh.loops.add(3 * nt)
        mesh.loops.foreach_set("vertex_index", np.frombuffer(surface.indices, dtype=np.int32))
        mesh.polygons.add(nt)
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * nt, 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.validate(clean_customdata=False)
    if op.smooth and nt:
        mesh.shade_smooth()
    obj = bpy.data.objects.new(name, mesh)
    context.collection.objects.link(obj)
    # What was decoded, shown under Object Properties > Custom Properties.
    obj["sdv_bytes_used"] = surface.bytes_used
    obj["sdv_file_bytes"] = info.file_bytes
    obj["sdv_passes"] = surface.passes_complete
    obj["sdv_level"] = level
    obj["sdv_cell"] = surface.cell
    text = (
        f"Imported {name}: {nv} vertices, {nt} triangles from {surface.bytes_used} of "
        f"{info.file_bytes} bytes ({surface.passes_complete} of {info.passes} passes, "
        f"level {level}, grid {' x '.join(map(str, surface.dims))})"
    )
    if info.bytes_present < info.file_bytes:
        text += f"; the file is incomplete ({info.bytes_present} of {info.file_bytes} bytes)"
    return obj, text


def select_only(context, objects):
    for o in context.view_layer.objects:
        o.select_set(False)
    for o in objects:
        o.select_set(True)
    if objects:
        context.view_layer.objects.active = objects[-1]


def _export_objects(context, use_selection):
    if use_selection:
        objs = list(context.selected_objects)
        if not objs and context.active_object is not None:
            objs = [context.active_object]
    else:
        objs = [o for o in context.view_layer.objects if o.visible_get()]
    kinds = {"MESH", "CURVE", "SURFACE", "META", "FONT"}
    return [o for o in objs if o.type in kinds]


def gather_triangles(context, objects, apply_modifiers):
    """World-space triangles of `objects`: flat float32 positions, flat uint32 indices."""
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
        world = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        tri = tri.reshape(-1, 3)
        if np.linalg.det(m[:3, :3]) < 0:
            tri = tri[:, ::-1]  # a mirroring transform turns the faces inside out
        all_pos.append(world.astype(np.float32))
        all_idx.append(tri.astype(np.uint32) + base)
        base += nv
    if not all_pos:
        return None, None
    return np.concatenate(all_pos).ravel(), np.ascontiguousarray(np.concatenate(all_idx).ravel())


def export_file(context, path, op):
    """Encodes the operator's objects (modifiers applied, transforms baked) to `path`.
    Returns the report text."""
    objects = _export_objects(context, op.use_selection)
    if not objects:
        raise ValueError("no mesh object selected or active")
    pos, idx = gather_triangles(context, objects, op.apply_modifiers)
    if pos is None:
        raise ValueError("the objects have no faces")
    if op.sizing == "RESOLUTION":
        resolution, cell = op.resolution, 0.0
    else:
        resolution, cell = 0, op.cell
    data = sdv_lib.encode(
        pos, idx, resolution=resolution, cell=cell, max_bytes=round(op.target_kb * 1000)
    )
    tmp = path + ".part"
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)
    info = sdv_lib.read_info(data)
    nx, ny, nz = info.dims
    return (
        f"Exported {len(objects)} object(s), {len(pos) // 3} vertices, {len(idx) // 3} "
        f"triangles to {os.path.basename(path)}: {len(data)} bytes, {info.passes} passes, "
        f"grid {nx} x {ny} x {nz}"
    )
