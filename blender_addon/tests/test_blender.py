"""The add-on in a real Blender (the bpy module): install the extension zip, export a
subdivided, moved monkey, import it back at three budgets, check the bounding box and surface
error (`sdv compare --json`), then corrupt and truncated files; then the issue 22 points, each
a regression test: sign rules (an open cube, a plane), empty surfaces, flat shading, the level
default, zero budgets, axes and scale (with the round trips through .sdv and through `sdv
decode -o x.glb` and Blender's glTF importer, measured in cells), progress and Esc, quality
targets, export limits, Collection Exporters, the extension, the memory refusal.

Usage: python test_blender.py ZIP SDV_BINARY WORK_DIR
Run with BLENDER_USER_RESOURCES set to an empty temporary folder (tests/blender.rs does).
Exits non-zero on the first failed check.
"""

import json
import os
import struct
import subprocess
import sys
import time
from types import SimpleNamespace

ZIP, SDV, WORK = sys.argv[1:4]
assert os.environ.get("BLENDER_USER_RESOURCES"), "set BLENDER_USER_RESOURCES to a temp folder"
HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.dirname(HERE)
MODULE = "bl_ext.user_default.sdv_io"


T0 = time.time()


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print(f"ok   {time.time() - T0:5.1f} s  {what}", flush=True)


def plain_python_checks():
    """sdv_lib without Blender: a missing library and a wrong ABI give clear messages."""
    code = (
        "import importlib.util, sys\n"
        "spec = importlib.util.spec_from_file_location('sdv_lib', sys.argv[1])\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "m.ABI_VERSION = int(sys.argv[2])\n"
        "try:\n    m.load()\nexcept m.SdvError as e:\n    print('SdvError:', e)\n"
        "else:\n    print('loaded', m.library_version())\n"
    )
    lib = os.path.join(ADDON, "sdv_lib.py")
    so = os.environ["SDV_LIBRARY_BUILT"]

    def run(env_lib, abi):
        env = dict(os.environ, SDV_LIBRARY=env_lib)
        out = subprocess.run(
            [sys.executable, "-c", code, lib, str(abi)], env=env, capture_output=True, text=True
        )
        return out.stdout + out.stderr

    missing = run("/nonexistent/libsdv.so", 0x0101)
    check("libsdv not found" in missing, f"missing library named: {missing.strip()[:90]}")
    wrong = run(so, 0x0200)
    check("ABI 1.1" in wrong and "needs 2.0" in wrong, f"wrong ABI named: {wrong.strip()[:90]}")
    newer = run(so, 0x01FF)
    check("needs 1.255" in newer, f"newer minor refused: {newer.strip()[:90]}")
    good = run(so, 0x0101)
    check(good.startswith("loaded"), f"right ABI loads: {good.strip()}")


plain_python_checks()

import bpy  # noqa: E402  (after the plain-Python checks, which need no Blender)
import addon_utils  # noqa: E402
import bmesh  # noqa: E402
from array import array  # noqa: E402

print("Blender", bpy.app.version_string, flush=True)
bpy.ops.wm.read_factory_settings(use_empty=True)

# Install the built zip into the user repository and enable it, as a user would.
res = bpy.ops.extensions.package_install_files(
    filepath=ZIP, repo="user_default", enable_on_install=True
)
check(res == {"FINISHED"}, f"extension zip installed: {res}")
if MODULE not in bpy.context.preferences.addons:
    addon_utils.enable(MODULE, default_set=True)
check(MODULE in bpy.context.preferences.addons, f"{MODULE} enabled")
check(hasattr(bpy.ops.import_scene, "sdv") and hasattr(bpy.ops.export_scene, "sdv"), "operators")
labels = []
for fn in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize():
    labels.append(getattr(fn, "__module__", ""))
check(any(m.startswith(MODULE) for m in labels), "File > Import menu entry registered")
check(hasattr(bpy.types, "IO_FH_sdv"), "drag-and-drop FileHandler registered")
sdv_lib = sys.modules[MODULE + ".sdv_lib"]
check(os.path.dirname(sdv_lib.load()._name).endswith("lib"), "library loaded from the zip")

addon = sys.modules[MODULE]
blender_io = sys.modules[MODULE + ".blender_io"]
jobs = sys.modules[MODULE + ".jobs"]
check(sdv_lib.ABI_VERSION == 0x0101 and sdv_lib.load().sdv_abi_version() >= 0x0101, "ABI 1.1")


def expect_error(fn, words, what, **kw):
    """Runs an operator that must fail with a report naming all `words`; returns the text."""
    try:
        res = fn(**kw)
    except RuntimeError as e:
        text = str(e).strip()
        missing = [w for w in words if w not in text]
        check(not missing, f"{what}: {text.splitlines()[-1][:150]}")
        return text
    raise AssertionError(f"{what}: no error, {res}")


def new_objects(before):
    return [o for o in bpy.data.objects if o not in before]


def import_one(path, **kw):
    before = set(bpy.data.objects)
    res = bpy.ops.import_scene.sdv(filepath=path, **kw)
    new = new_objects(before)
    assert res == {"FINISHED"} and len(new) == 1, (res, new)
    return new[0]


def world_verts(obj):
    mw = obj.matrix_world
    return [tuple(mw @ v.co) for v in obj.data.vertices]


def world_triangles(obj):
    deps = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(deps)
    me = ev.to_mesh()
    me.calc_loop_triangles()
    mw = obj.matrix_world
    verts = [tuple(mw @ v.co) for v in me.vertices]
    tris = [tuple(t.vertices) for t in me.loop_triangles]
    ev.to_mesh_clear()
    return verts, tris


def write_ply(path, verts, tris):
    with open(path, "wb") as f:
        head = (
            "ply\nformat binary_little_endian 1.0\n"
            f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n"
        )
        f.write(head.encode())
        for v in verts:
            f.write(struct.pack("<3f", *v))
        for t in tris:
            f.write(struct.pack("<B3i", 3, *t))


def bbox(verts):
    return [min(v[i] for v in verts) for i in range(3)], [max(v[i] for v in verts) for i in range(3)]


def bbox_offsets(verts, ref, cell):
    """(centre difference, extent difference) of two point sets' bounding boxes, the largest
    over the axes, in cells."""
    (lo, hi), (lo0, hi0) = bbox(verts), bbox(ref)
    centre = max(abs((a + b) - (c + d)) / 2 for a, b, c, d in zip(lo, hi, lo0, hi0)) / cell
    extent = max(abs((b - a) - (d - c)) for a, b, c, d in zip(lo, hi, lo0, hi0)) / cell
    return centre, extent


def mesh_volume(obj):
    me = obj.data
    mw = obj.matrix_world
    co = [mw @ v.co for v in me.vertices]
    vol = 0.0
    for p in me.polygons:
        a, b, c = (co[i] for i in p.vertices[:3])
        vol += a.dot(b.cross(c)) / 6.0
    return vol


def boundary_edges(obj):
    uses = {}
    for p in obj.data.polygons:
        for k in p.edge_keys:
            uses[k] = uses.get(k, 0) + 1
    return sum(1 for n in uses.values() if n != 2)


def select(*objs):
    bpy.ops.object.select_all(action="DESELECT")
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[-1] if objs else None


def clear_scene():
    """Every object and added collection gone (factory settings would disable the add-on)."""
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)


def rna_prop(op, name):
    return op.get_rna_type().properties[name]


# ---------------------------------------------------------------------------------------------
# The monkey: export, imports at three budgets, the dialog, broken files.

# A subdivided monkey, moved, rotated and scaled: the export must bake all of it.
bpy.ops.mesh.primitive_monkey_add(location=(1.0, 2.0, 3.0), rotation=(0.3, 0.0, 0.5))
monkey = bpy.context.active_object
monkey.scale = (1.5, 1.5, 1.5)
sub = monkey.modifiers.new("subsurf", "SUBSURF")
sub.levels = 2
bpy.context.view_layer.update()

orig_v, orig_t = world_triangles(monkey)
orig_ply = os.path.join(WORK, "monkey_orig.ply")
write_ply(orig_ply, orig_v, orig_t)
print(f"original: {len(orig_v)} vertices, {len(orig_t)} triangles", flush=True)

path = os.path.join(WORK, "monkey.sdv")
select(monkey)
res = bpy.ops.export_scene.sdv(filepath=path, resolution=96)
check(res == {"FINISHED"} and os.path.getsize(path) > 1000, f"exported {os.path.getsize(path)} B")
with open(path, "rb") as f:
    data = f.read()
info = sdv_lib.read_info(data)
check(info.file_bytes == len(data) and max(info.dims) == 96, f"header: grid {info.dims}")
check(info.up_axis == 3 and info.up_name == "Z", f"the file records up +Z: {info.up_axis}")

# A target size cuts the file.
small = os.path.join(WORK, "monkey_small.sdv")
res = bpy.ops.export_scene.sdv(filepath=small, resolution=96, target_kb=8.0)
check(res == {"FINISHED"} and os.path.getsize(small) <= 8000, f"target 8 KB: {os.path.getsize(small)} B")

counts, errors = [], []
lo0, hi0 = bbox(orig_v)
for fraction in (0.3, 0.6, 1.0):
    obj = import_one(path, fraction=fraction, smooth=True)
    check(obj.name.startswith("monkey"), f"import at {fraction:.0%}: object {obj.name}")
    me = obj.data
    verts = world_verts(obj)
    tris = [tuple(p.vertices) for p in me.polygons]
    counts.append(len(verts))
    lo, hi = bbox(verts)
    gap = max(max(abs(a - b) for a, b in zip(lo, lo0)), max(abs(a - b) for a, b in zip(hi, hi0)))
    cell = obj["sdv_cell"]
    check(obj["sdv_level"] == 0 and cell == info.cell, f"  the finest level by default, cell {cell:.4f}")
    check(gap <= cell, f"  bbox within a cell: off by {gap:.4f} <= cell {cell:.4f}")
    check(all(p.use_smooth for p in me.polygons), "  smooth shading")
    ply = os.path.join(WORK, f"monkey_{fraction}.ply")
    write_ply(ply, verts, tris)
    out = subprocess.run([SDV, "compare", "--json", orig_ply, ply], capture_output=True, text=True)
    check(out.returncode == 0, f"  sdv compare runs: {out.stderr.strip()[:200]}")
    # Decoded -> original: Suzanne is open (168 boundary edges, the eyes apart) and Auto signs
    # the solid it bounds, so original -> decoded also measures the eyes' faces left inside
    # and the closed holes, which no budget changes.
    err = json.loads(out.stdout)["rms_ba"]
    errors.append(err)
    print(f"  {fraction:.0%}: {len(verts)} vertices, {len(tris)} triangles, rms {err:.5f}")
check(errors[0] > errors[1] > errors[2], f"surface error falls: {[f'{e:.5f}' for e in errors]}")
check(errors[2] < 0.001, f"full file within 0.1% of the diagonal: {errors[2]:.5f}")

# "Lighter Mesh": the coarser grid the budget picks, with its cost in the tooltip.
light = import_one(path, fraction=0.3, lighter_mesh=True)
check(light["sdv_level"] == 2 and len(light.data.vertices) < counts[0] / 4,
      f"lighter mesh at 30 %: level {light['sdv_level']}, {len(light.data.vertices)} vertices "
      f"against {counts[0]} at level 0")
tip = rna_prop(bpy.ops.import_scene.sdv, "lighter_mesh").description
check(not rna_prop(bpy.ops.import_scene.sdv, "lighter_mesh").default and "error" in tip,
      f"lighter mesh off by default, its tooltip states the cost: {tip[:80]}...")
flat = import_one(path, smooth=False)
check(not any(p.use_smooth for p in flat.data.polygons), "Smooth Shading off: flat faces")


# The import dialog's facts: draw() into a recording layout, as Blender's UI would call it.
class Layout:
    def __init__(self):
        self.texts, self.props, self.use_property_split, self.enabled = [], [], False, True

    def prop(self, _data, name, **_kw):
        self.props.append(name)

    def label(self, text="", **_kw):
        self.texts.append(text)

    def box(self):
        return self

    def row(self):
        return self

    def column(self, **_kw):
        return self


def fake_op(op, **values):
    """The operator's properties at their defaults (then `values`), on a plain object."""
    fake = SimpleNamespace()
    for p in op.get_rna_type().properties:
        if p.identifier != "rna_type" and not hasattr(p, "fixed_type"):
            setattr(fake, p.identifier, getattr(p, "default", None))
    fake.files, fake.layout = [], Layout()
    for k, v in values.items():
        setattr(fake, k, v)
    return fake


op_cls = addon.IMPORT_SCENE_OT_sdv
fake = fake_op(bpy.ops.import_scene.sdv, filepath=path, fraction=0.6)
op_cls.draw(fake, bpy.context)
shown = " | ".join(fake.layout.texts)
check(
    f"{info.file_bytes} bytes" in shown and f"{info.passes} passes" in shown and " x ".join(map(str, info.dims)) in shown,
    f"dialog shows size, passes, grid: {shown[:120]}",
)
check("fraction" in fake.layout.props and "at level 0" in shown and "Up axis: Z" in shown
      and "Decode memory: about" in shown, "dialog shows the slider, level 0, the recorded up axis, the memory")
fake = fake_op(bpy.ops.import_scene.sdv, filepath=path, fraction=0.0)
op_cls.draw(fake, bpy.context)
check(any("0 %" in t for t in fake.layout.texts), "dialog flags a 0 % budget")
fake = fake_op(bpy.ops.import_scene.sdv, filepath=os.path.join(WORK, "nothing.sdv"))
op_cls.draw(fake, bpy.context)
check(any("Select a .sdv" in t for t in fake.layout.texts), "dialog without a file")

# Byte budget and a coarser level.
obj = import_one(path, budget_mode="BYTES", budget_bytes=6000, level=1)
check(0 < len(obj.data.vertices) < counts[2], "byte budget, level 1")

# Zero budgets: an error, no object.
n = len(bpy.data.objects)
expect_error(bpy.ops.import_scene.sdv, ["0 %"], "a 0 % budget is an error", filepath=path, fraction=0.0)
expect_error(bpy.ops.import_scene.sdv, ["0 bytes"], "a 0 byte budget is an error",
             filepath=path, budget_mode="BYTES", budget_bytes=0)
check(len(bpy.data.objects) == n, "  and no object made")

# Broken files: an operator error each, and Blender carries on.
bad = {
    "corrupt.sdv": data[: len(data) // 2] + bytes(b ^ 0x5A for b in data[len(data) // 2 :]),
    "truncated.sdv": data[:40],
    "header_flip.sdv": data[:8] + bytes([data[8] ^ 0xFF]) + data[9:],
    "not_sdv.sdv": b"solid cube\nendsolid\n" * 10,
    "empty.sdv": b"",
}
for name, content in bad.items():
    p = os.path.join(WORK, name)
    with open(p, "wb") as f:
        f.write(content)
    n = len(bpy.data.objects)
    text = expect_error(bpy.ops.import_scene.sdv, [name], f"{name}", filepath=p)
    assert len(bpy.data.objects) == n, text
# A prefix that reaches the payload is not broken: it is a coarser surface.
prefix = os.path.join(WORK, "monkey_prefix.sdv")
with open(prefix, "wb") as f:
    f.write(data[: len(data) // 3])
check(len(import_one(prefix).data.vertices) > 0, "a third of the file imports")
expect_error(bpy.ops.import_scene.sdv, ["level"], "a level beyond the file's is an error",
             filepath=path, level=info.levels + 1)
check(bpy.ops.import_scene.sdv(filepath=path) == {"FINISHED"}, "Blender still imports after the errors")

# Export with nothing to export.
select()
expect_error(bpy.ops.export_scene.sdv, ["no mesh objects"], "export with nothing selected",
             filepath=os.path.join(WORK, "none.sdv"))

# ---------------------------------------------------------------------------------------------
# Issue 22: sign rules, empty surfaces.

clear_scene()
bpy.ops.mesh.primitive_cube_add(location=(0.5, -1.0, 2.0))
cube = bpy.context.active_object
bm = bmesh.new()
bm.from_mesh(cube.data)
bm.faces.ensure_lookup_table()
bm.faces.remove(bm.faces[0])
bm.to_mesh(cube.data)
bm.free()
open_path = os.path.join(WORK, "open_cube.sdv")
check(bpy.ops.export_scene.sdv(filepath=open_path, resolution=48) == {"FINISHED"}, "open cube exported")
back = import_one(open_path)
vol = mesh_volume(back)
check(abs(vol - 8.0) < 0.4 and boundary_edges(back) == 0,
      f"open cube imports closed: volume {vol:.3f} (the cube's 8), {boundary_edges(back)} open edges")
pseudo = os.path.join(WORK, "open_cube_pn.sdv")
select(cube)
bpy.ops.export_scene.sdv(filepath=pseudo, resolution=48, sign="PSEUDONORMAL")
check(mesh_volume(import_one(pseudo)) < 4.0, "Pseudonormal on request: the open walls, as documented")
signs = rna_prop(bpy.ops.export_scene.sdv, "sign")
items = {i.identifier: i.description for i in signs.enum_items}
check(signs.default == "AUTO" and list(items) == ["AUTO", "PSEUDONORMAL", "WINDING", "UNSIGNED"]
      and all(len(d) > 60 for d in items.values()), f"Sign: {list(items)}, Auto default, tooltips")

bpy.ops.mesh.primitive_plane_add(location=(0.0, 0.0, 5.0))
plane = bpy.context.active_object
select(plane)
plane_path = os.path.join(WORK, "plane.sdv")
expect_error(bpy.ops.export_scene.sdv, ["empty", "Unsigned"], "a plane exported signed is an error",
             filepath=plane_path, resolution=48)
check(not os.path.exists(plane_path), "  and nothing is written")
check(bpy.ops.export_scene.sdv(filepath=plane_path, resolution=48, sign="UNSIGNED") == {"FINISHED"},
      "a plane exports as an unsigned shell")
shell = import_one(plane_path)
lo, hi = bbox(world_verts(shell))
cell = shell["sdv_cell"]
check(len(shell.data.vertices) > 0 and abs(hi[2] - lo[2] - cell) < 0.6 * cell and abs(hi[0] - lo[0] - 2.0) < 2 * cell,
      f"  imports as a shell around it: {hi[0] - lo[0]:.3f} wide, {hi[2] - lo[2]:.4f} thick (cell {cell:.4f})")
# A file whose surface is empty (a plane under pseudonormals, written by the library directly).
verts, tris = world_triangles(plane)
empty = sdv_lib.encode(array("f", [c for v in verts for c in v]), array("I", [i for t in tris for i in t]),
                       resolution=48, sign=sdv_lib.SIGN_PSEUDONORMAL)
empty_path = os.path.join(WORK, "empty_surface.sdv")
with open(empty_path, "wb") as f:
    f.write(empty)
n = len(bpy.data.objects)
expect_error(bpy.ops.import_scene.sdv, ["empty"], "importing an empty surface is an error", filepath=empty_path)
check(len(bpy.data.objects) == n, "  and no object made")

# ---------------------------------------------------------------------------------------------
# Axes and scale, and the round trips (measured in cells, reported in the log).

clear_scene()
bpy.ops.mesh.primitive_monkey_add(location=(1.0, 2.0, 3.0), rotation=(0.3, 0.0, 0.5))
monkey = bpy.context.active_object
orig_v, _ = world_triangles(monkey)
for k in ("axis_forward", "axis_up", "global_scale"):
    for op in (bpy.ops.export_scene.sdv, bpy.ops.import_scene.sdv):
        d = rna_prop(op, k).default
        want = {"axis_forward": "Y", "axis_up": "Z", "global_scale": 1.0}[k]
        assert d == want, (op, k, d)
check(True, "Forward Y, Up Z, Scale 1 on both, as Blender's PLY and STL operators")
rt = os.path.join(WORK, "roundtrip.sdv")
select(monkey)
bpy.ops.export_scene.sdv(filepath=rt, resolution=64)
with open(rt, "rb") as f:
    rt_info = sdv_lib.read_info(f.read())
back = import_one(rt)
c, e = bbox_offsets(world_verts(back), orig_v, rt_info.cell)
print(f"ROUND TRIP object -> .sdv -> object: bbox centre off by {c:.3f} cells, extent by {e:.3f} cells "
      f"(cell {rt_info.cell:.4f})")
check(c <= 1 and e <= 1, f"object -> .sdv -> object where it was: {c:.3f}, {e:.3f} cells")

glb = os.path.join(WORK, "roundtrip.glb")
out = subprocess.run([SDV, "decode", rt, "-o", glb], capture_output=True, text=True)
check(out.returncode == 0, f"sdv decode -o x.glb: {out.stderr.strip()[:200]}")
if "io_scene_gltf2" not in bpy.context.preferences.addons:
    addon_utils.enable("io_scene_gltf2", default_set=True)
before = set(bpy.data.objects)
bpy.ops.import_scene.gltf(filepath=glb)
gl = [o for o in new_objects(before) if o.type == "MESH"]
gl_v = [v for o in gl for v in world_verts(o)]
c, e = bbox_offsets(gl_v, orig_v, rt_info.cell)
print(f"ROUND TRIP object -> .sdv -> .glb -> object: bbox centre off by {c:.3f} cells, extent by "
      f"{e:.3f} cells")
check(c <= 1 and e <= 1, f"object -> .sdv -> .glb -> glTF importer upright, in place: {c:.3f}, {e:.3f} cells")

# OBJ's axes (-Z forward, Y up): Y-up coordinates in the file, +Y recorded; back in place.
yup = os.path.join(WORK, "yup.sdv")
select(monkey)
bpy.ops.export_scene.sdv(filepath=yup, resolution=64, axis_forward="-Z", axis_up="Y")
with open(yup, "rb") as f:
    y_info = sdv_lib.read_info(f.read())
check(y_info.up_name == "Y", f"Up Y is recorded: {y_info.up_name}")
oc = [(lo0 + hi0) / 2 for lo0, hi0 in zip(*bbox(orig_v))]
fc = [y_info.origin[i] + y_info.cell * (y_info.dims[i] - 1) / 2 for i in range(3)]
check(abs(fc[1] - oc[2]) < 2 * y_info.cell and abs(fc[2] + oc[1]) < 2 * y_info.cell,
      f"  the file holds Y-up coordinates: grid centre {[round(x, 2) for x in fc]}")
c, e = bbox_offsets(world_verts(import_one(yup)), orig_v, y_info.cell)
check(c <= 1 and e <= 1, f"  imported from its recorded up, in place: {c:.3f}, {e:.3f} cells")
turned = import_one(yup, use_file_up=False)
lo, hi = bbox(world_verts(turned))
lo0, hi0 = bbox(orig_v)
check(abs((hi[1] - lo[1]) - (hi0[2] - lo0[2])) < 2 * y_info.cell,
      "  Up from File off: the default Forward/Up apply (the file's Y stays Blender's Y)")
# A file from another tool: the monkey in Y-up coordinates (as OBJ and glTF hold them),
# encoded by `sdv encode --up y`; imported upright and in place.
yv = [(x, z, -y) for x, y, z in orig_v]
_, orig_tris = world_triangles(monkey)
y_ply = os.path.join(WORK, "yup_cli.ply")
write_ply(y_ply, yv, orig_tris)
y_cli = os.path.join(WORK, "yup_cli.sdv")
out = subprocess.run([SDV, "encode", y_ply, "-o", y_cli, "-r", "64", "--up", "y"], capture_output=True, text=True)
check(out.returncode == 0, f"sdv encode --up y: {out.stderr.strip()[:200]}")
c, e = bbox_offsets(world_verts(import_one(y_cli)), orig_v, y_info.cell)
check(c <= 1 and e <= 1, f"  imported upright and in place: {c:.3f}, {e:.3f} cells")

fake = fake_op(bpy.ops.export_scene.sdv, axis_forward="Z", axis_up="Z", use_selection=False)
try:
    blender_io.export_matrix(fake, bpy.context)
except ValueError as e:
    check("different axes" in str(e), f"Forward = Up is a clear error: {e}")
else:
    raise AssertionError("Forward = Up accepted")

# Scale: twice as large in the file, halved again on import.
big = os.path.join(WORK, "big.sdv")
select(monkey)
bpy.ops.export_scene.sdv(filepath=big, resolution=64, global_scale=2.0)
with open(big, "rb") as f:
    b_info = sdv_lib.read_info(f.read())
check(abs(b_info.cell - 2 * rt_info.cell) < 1e-9 * b_info.cell, f"Scale 2: cell {b_info.cell:.4f}")
c, e = bbox_offsets(world_verts(import_one(big, global_scale=0.5)), orig_v, rt_info.cell)
check(c <= 1 and e <= 1, f"  imported at scale 0.5, in place: {c:.3f}, {e:.3f} cells")

# Scene Unit: a scene in centimetres (unit scale 0.01) writes metres, and reads them back.
bpy.context.scene.unit_settings.scale_length = 0.01
cm = os.path.join(WORK, "cm.sdv")
select(monkey)
bpy.ops.export_scene.sdv(filepath=cm, resolution=64, use_scene_unit=True)
with open(cm, "rb") as f:
    cm_info = sdv_lib.read_info(f.read())
check(abs(cm_info.cell - 0.01 * rt_info.cell) < 1e-9, f"Scene Unit: the file in metres, cell {cm_info.cell:.6f}")
c, e = bbox_offsets(world_verts(import_one(cm, use_scene_unit=True)), orig_v, rt_info.cell)
check(c <= 1 and e <= 1, f"  and back in place: {c:.3f}, {e:.3f} cells")
bpy.context.scene.unit_settings.scale_length = 1.0

# ---------------------------------------------------------------------------------------------
# Progress and cancelling: the library's callback, the job thread, the modal operator.

verts, tris = world_triangles(monkey)
pos = array("f", [c for v in verts for c in v])
idx = array("I", [i for t in tris for i in t])
prog = sdv_lib.Progress()
enc = sdv_lib.encode(pos, idx, resolution=64, progress=prog)
check(prog.calls > 2 and prog.overall > 0.99, f"encode progress: {prog.calls} calls, {prog.overall:.2f}")
prog = sdv_lib.Progress()
sdv_lib.decode(enc, progress=prog)
check(prog.calls > 0 and prog.overall > 0.99, f"decode progress: {prog.calls} calls")
prog = sdv_lib.Progress()
prog.cancel = True
try:
    sdv_lib.encode(pos, idx, resolution=64, progress=prog)
except sdv_lib.SdvCancelled:
    check(True, "a cancelled encode raises SdvCancelled")
else:
    raise AssertionError("cancel ignored")
job = jobs.Job(lambda p: sdv_lib.encode(pos, idx, resolution=96, progress=p)).start()
seen = []
while not job.wait(0.01):
    seen.append(job.progress.overall)
    if job.progress.calls > 0:
        job.cancel()
check(isinstance(job.error, sdv_lib.SdvCancelled) and seen == sorted(seen),
      f"a job cancelled once it reported ({len(seen)} polls, {max(seen, default=0):.2f} done)")


class FakeWM:
    """Records what the modal operator does with the window manager."""

    def __init__(self):
        self.updates, self.handlers, self.begun, self.ended = [], [], 0, 0

    def event_timer_add(self, _step, window=None):
        return TIMER

    def event_timer_remove(self, _timer):
        pass

    def modal_handler_add(self, op):
        self.handlers.append(op)

    def progress_begin(self, _a, _b):
        self.begun += 1

    def progress_update(self, v):
        self.updates.append(v)

    def progress_end(self):
        self.ended += 1


class FakeContext:
    """bpy.context with a window, so the operator runs its work on a thread."""

    def __init__(self):
        self.window, self.window_manager, self.workspace = object(), FakeWM(), None

    def __getattr__(self, name):
        return getattr(bpy.context, name)


TIMER = object()


def run_modal(op, cls, esc_after=None, **values):
    """Runs cls.execute then cls.modal on timer events (an Esc after `esc_after` polls)."""
    fake = fake_op(op, **values)
    fake.reports = []
    fake.report = lambda kind, text: fake.reports.append((next(iter(kind)), text))
    for name in ("run", "modal", "_stop", "_status", "_finish", "_what", "_paths", "execute", "bl_label"):
        attr = getattr(cls, name, None)
        setattr(fake, name, attr.__get__(fake) if callable(attr) else attr)
    fake._interactive, fake._job, fake._timer = True, None, None
    ctx = FakeContext()
    res = fake.execute(ctx)
    assert res == {"RUNNING_MODAL"}, (res, fake.reports)
    polls = 0
    if esc_after == 0:
        res = fake.modal(ctx, SimpleNamespace(type="ESC", value="PRESS", timer=None))
    while res == {"RUNNING_MODAL"}:
        time.sleep(0.02)
        polls += 1
        if esc_after is not None and polls == esc_after:
            res = fake.modal(ctx, SimpleNamespace(type="ESC", value="PRESS", timer=None))
        res = fake.modal(ctx, SimpleNamespace(type="TIMER", value="NOTHING", timer=TIMER))
    return res, fake.reports, ctx.window_manager


select(monkey)
mp = os.path.join(WORK, "modal.sdv")
res, reports, wm = run_modal(bpy.ops.export_scene.sdv, addon.EXPORT_SCENE_OT_sdv, filepath=mp, resolution=96)
check(res == {"FINISHED"} and os.path.exists(mp) and wm.handlers and wm.begun == wm.ended == 1
      and wm.updates == sorted(wm.updates) and wm.updates[-1] == 1000,
      f"modal export: {len(wm.updates)} progress updates, {reports[-1][1][:60]}...")
cp = os.path.join(WORK, "modal_cancelled.sdv")
res, reports, wm = run_modal(bpy.ops.export_scene.sdv, addon.EXPORT_SCENE_OT_sdv, esc_after=0,
                             filepath=cp, resolution=96)
check(res == {"CANCELLED"} and not os.path.exists(cp) and "cancelled" in reports[-1][1]
      and wm.ended == 1, f"Esc cancels an export: {reports[-1]}")
n = len(bpy.data.objects)
res, reports, wm = run_modal(bpy.ops.import_scene.sdv, addon.IMPORT_SCENE_OT_sdv, filepath=mp)
check(res == {"FINISHED"} and len(bpy.data.objects) == n + 1, f"modal import: {reports[-1][1][:60]}...")
res, reports, wm = run_modal(bpy.ops.import_scene.sdv, addon.IMPORT_SCENE_OT_sdv, esc_after=0, filepath=mp)
check(res == {"CANCELLED"} and len(bpy.data.objects) == n + 1, f"Esc cancels an import: {reports[-1]}")

# ---------------------------------------------------------------------------------------------
# Quality targets, limits, Collection Exporters, the extension, the memory refusal.

full = os.path.join(WORK, "q_full.sdv")
q = os.path.join(WORK, "q_psnr.sdv")
select(monkey)
bpy.ops.export_scene.sdv(filepath=full, resolution=48)
bpy.ops.export_scene.sdv(filepath=q, resolution=48, quality="PSNR", target_psnr=45.0)
qe = os.path.join(WORK, "q_error.sdv")
bpy.ops.export_scene.sdv(filepath=qe, resolution=48, quality="ERROR", target_error=0.01)
sizes = [os.path.getsize(p) for p in (qe, q, full)]
check(sizes[0] < sizes[1] < sizes[2], f"quality targets cut the file: 1% error {sizes[0]} B, 45 dB {sizes[1]} B, all {sizes[2]} B")
expect_error(bpy.ops.export_scene.sdv, ["not both"], "a size cap and a quality target together",
             filepath=q, resolution=64, quality="PSNR", target_psnr=45.0, target_kb=5.0)

# Limits: a hidden cube far off and a cube in another collection (besides a plain monkey).
clear_scene()
bpy.ops.mesh.primitive_monkey_add()
monkey = bpy.context.active_object
bpy.ops.mesh.primitive_cube_add(location=(20.0, 0.0, 0.0))
hidden = bpy.context.active_object
hidden.hide_set(True)
side = bpy.data.collections.new("Side")
bpy.context.scene.collection.children.link(side)
bpy.ops.mesh.primitive_cube_add(location=(0.0, -20.0, 0.0))
other = bpy.context.active_object
for c in list(other.users_collection):
    c.objects.unlink(other)
side.objects.link(other)


def exported_x_y(**kw):
    p = os.path.join(WORK, "limits.sdv")
    assert bpy.ops.export_scene.sdv(filepath=p, resolution=48, use_selection=False, **kw) == {"FINISHED"}
    with open(p, "rb") as f:
        i = sdv_lib.read_info(f.read())
    return [i.origin[a] + i.cell * (i.dims[a] - 1) for a in (0, 1)], [i.origin[0], i.origin[1]]


(hx, hy), (lx, ly) = exported_x_y()
check(hx > 19 and ly < -19, "everything: the hidden cube and the other collection's")
(hx, hy), (lx, ly) = exported_x_y(use_visible=True)
check(hx < 19 and ly < -19, "Visible Only leaves the hidden cube out")
layer = bpy.context.view_layer.layer_collection
bpy.context.view_layer.active_layer_collection = layer.children["Side"]
(hx, hy), (lx, ly) = exported_x_y(use_active_collection=True)
check(hx < 2 and hy < -18, "Active Collection: only its cube")
bpy.context.view_layer.active_layer_collection = layer

# Collection Exporters use the FileHandler's bl_export_operator.
check(addon.IO_FH_sdv.bl_export_operator == "export_scene.sdv", "FileHandler declares bl_export_operator")
bpy.context.view_layer.active_layer_collection = layer.children["Side"]
cx = os.path.join(WORK, "collection_export.sdv")
with bpy.context.temp_override(collection=side):
    res = bpy.ops.collection.exporter_add(name="IO_FH_sdv")
    check(res == {"FINISHED"} and len(side.exporters) == 1, "a Collection Exporter for .sdv is added")
    props = side.exporters[0].export_properties
    props.filepath = cx
    props.resolution = 32
    res = bpy.ops.collection.export_all()
with open(cx, "rb") as f:
    ci = sdv_lib.read_info(f.read())
check(res == {"FINISHED"} and ci.origin[1] < -20 and ci.origin[1] + ci.cell * ci.dims[1] < -18,
      "Collection Exporters write the collection's objects alone")
bpy.context.view_layer.active_layer_collection = layer

# A path without .sdv gets it.
select(monkey)
noext = os.path.join(WORK, "no_extension")
check(bpy.ops.export_scene.sdv(filepath=noext, resolution=32) == {"FINISHED"}
      and os.path.exists(noext + ".sdv") and not os.path.exists(noext), "a path without .sdv gets it")

# A grid beyond the machine's memory: refused with the estimate, at once, in the dialog too.
est = blender_io.estimate(bpy.context, fake_op(bpy.ops.export_scene.sdv, resolution=1290))[1]
if est.fits:
    print(f"skip: this machine has {est.available} bytes, enough for {est.bytes}")
else:
    t0 = time.time()
    huge = os.path.join(WORK, "huge.sdv")
    expect_error(bpy.ops.export_scene.sdv, ["needs about", "available"],
                 "a resolution beyond the machine's memory is refused", filepath=huge, resolution=1290)
    check(time.time() - t0 < 5 and not os.path.exists(huge), f"  before any work ({time.time() - t0:.2f} s)")
    fake = fake_op(bpy.ops.export_scene.sdv, resolution=1290)
    addon.EXPORT_SCENE_OT_sdv.draw(fake, bpy.context)
    check(any("needs about" in t for t in fake.layout.texts), f"  the dialog shows it: {fake.layout.texts[-1]}")
fake = fake_op(bpy.ops.export_scene.sdv, resolution=64)
addon.EXPORT_SCENE_OT_sdv.draw(fake, bpy.context)
check(any(t.startswith("Memory: about") for t in fake.layout.texts), f"the dialog shows the memory: {fake.layout.texts[-1]}")

addon_utils.disable(MODULE)
check(not hasattr(bpy.types, "IO_FH_sdv"), "add-on disables cleanly")

# Straight from a checkout: blender_addon/ imported as a package finds target/release/libsdv.so.
code = (
    "import os, sys, bpy\n"
    "sys.path.insert(0, sys.argv[1])\n"
    "import blender_addon\n"
    "blender_addon.register()\n"
    "bpy.ops.wm.read_factory_settings(use_empty=True)\n"
    "bpy.ops.mesh.primitive_monkey_add()\n"
    "p = os.path.join(sys.argv[2], 'checkout.sdv')\n"
    "assert bpy.ops.export_scene.sdv(filepath=p, resolution=48) == {'FINISHED'}\n"
    "assert bpy.ops.import_scene.sdv(filepath=p, fraction=0.5) == {'FINISHED'}\n"
    "print('CHECKOUT OK', len(bpy.context.active_object.data.vertices))\n"
)
env = {k: v for k, v in os.environ.items() if k != "SDV_LIBRARY"}
out = subprocess.run(
    [sys.executable, "-c", code, os.path.dirname(ADDON), WORK], env=env, capture_output=True, text=True
)
check("CHECKOUT OK" in out.stdout, f"registered from the checkout: {out.stdout.strip()[-60:]}{out.stderr[-300:]}")
print("ALL OK")
