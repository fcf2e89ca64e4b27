"""The add-on in a real Blender (the bpy module): install the extension zip, export a
subdivided, moved monkey, import it back at three budgets, check vertex counts, bounding box
and surface error (`sdv compare --json`), then corrupt and truncated files.

Usage: python test_blender.py ZIP SDV_BINARY WORK_DIR
Run with BLENDER_USER_RESOURCES set to an empty temporary folder (tests/blender.rs does).
Exits non-zero on the first failed check.
"""

import importlib.util
import json
import os
import struct
import subprocess
import sys

ZIP, SDV, WORK = sys.argv[1:4]
assert os.environ.get("BLENDER_USER_RESOURCES"), "set BLENDER_USER_RESOURCES to a temp folder"
HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.dirname(HERE)
MODULE = "bl_ext.user_default.sdv_io"


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print("ok  ", what, flush=True)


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

    missing = run("/nonexistent/libsdv.so", 0x0100)
    check("libsdv not found" in missing, f"missing library named: {missing.strip()[:90]}")
    wrong = run(so, 0x0200)
    check("ABI 1.0" in wrong and "needs 2.0" in wrong, f"wrong ABI named: {wrong.strip()[:90]}")
    good = run(so, 0x0100)
    check(good.startswith("loaded"), f"right ABI loads: {good.strip()}")


plain_python_checks()

import bpy  # noqa: E402  (after the plain-Python checks, which need no Blender)
import addon_utils  # noqa: E402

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

# A subdivided monkey, moved, rotated and scaled: the export must bake all of it.
bpy.ops.mesh.primitive_monkey_add(location=(1.0, 2.0, 3.0), rotation=(0.3, 0.0, 0.5))
monkey = bpy.context.active_object
monkey.scale = (1.5, 1.5, 1.5)
sub = monkey.modifiers.new("subsurf", "SUBSURF")
sub.levels = 2
bpy.context.view_layer.update()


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


orig_v, orig_t = world_triangles(monkey)
orig_ply = os.path.join(WORK, "monkey_orig.ply")
write_ply(orig_ply, orig_v, orig_t)
print(f"original: {len(orig_v)} vertices, {len(orig_t)} triangles", flush=True)

path = os.path.join(WORK, "monkey.sdv")
bpy.ops.object.select_all(action="DESELECT")
monkey.select_set(True)
res = bpy.ops.export_scene.sdv(filepath=path, resolution=96)
check(res == {"FINISHED"} and os.path.getsize(path) > 1000, f"exported {os.path.getsize(path)} B")
with open(path, "rb") as f:
    data = f.read()
info = sdv_lib.read_info(data)
check(info.file_bytes == len(data) and max(info.dims) == 96, f"header: grid {info.dims}")

# A target size cuts the file.
small = os.path.join(WORK, "monkey_small.sdv")
res = bpy.ops.export_scene.sdv(filepath=small, resolution=96, target_kb=8.0)
check(res == {"FINISHED"} and os.path.getsize(small) <= 8000, f"target 8 KB: {os.path.getsize(small)} B")

counts, errors = [], []
lo0, hi0 = bbox(orig_v)
for fraction in (0.3, 0.6, 1.0):
    before = set(bpy.data.objects)
    res = bpy.ops.import_scene.sdv(filepath=path, fraction=fraction, smooth=True)
    new = [o for o in bpy.data.objects if o not in before]
    check(res == {"FINISHED"} and len(new) == 1, f"import at {fraction:.0%}")
    obj = new[0]
    check(obj.name.startswith("monkey"), f"object named after the file: {obj.name}")
    me = obj.data
    verts = [tuple(obj.matrix_world @ v.co) for v in me.vertices]
    tris = [tuple(p.vertices) for p in me.polygons]
    counts.append(len(verts))
    lo, hi = bbox(verts)
    gap = max(max(abs(a - b) for a, b in zip(lo, lo0)), max(abs(a - b) for a, b in zip(hi, hi0)))
    cell = obj["sdv_cell"]
    check(cell == info.cell * 2 ** obj["sdv_level"], f"  level {obj['sdv_level']}, cell {cell:.4f}")
    check(gap <= cell, f"  bbox within a cell: off by {gap:.4f} <= cell {cell:.4f}")
    check(all(p.use_smooth for p in me.polygons), "  smooth shading")
    ply = os.path.join(WORK, f"monkey_{fraction}.ply")
    write_ply(ply, verts, tris)
    out = subprocess.run([SDV, "compare", "--json", orig_ply, ply], capture_output=True, text=True)
    check(out.returncode == 0, f"  sdv compare runs: {out.stderr.strip()[:200]}")
    # Original -> decoded: Suzanne is open (168 boundary edges) and the decoded surface is
    # closed, so decoded -> original also measures the closed holes, which no budget removes.
    err = json.loads(out.stdout)["rms_ab"]
    errors.append(err)
    print(f"  {fraction:.0%}: {len(verts)} vertices, {len(tris)} triangles, rms {err:.5f}")
check(counts[0] < counts[1] < counts[2], f"vertex counts grow: {counts}")
check(errors[0] > errors[1] > errors[2], f"surface error falls: {[f'{e:.5f}' for e in errors]}")
check(errors[2] < 0.001, f"full file within 0.1% of the diagonal: {errors[2]:.5f}")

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


op_cls = sys.modules[MODULE].IMPORT_SCENE_OT_sdv
fake = type("Op", (), {})()
fake.layout, fake.filepath, fake.budget_mode, fake.fraction = Layout(), path, "FRACTION", 0.6
fake.auto_level, fake.level, fake.budget_bytes = True, 0, 0
op_cls.draw(fake, bpy.context)
shown = " | ".join(fake.layout.texts)
check(
    f"{info.file_bytes} bytes" in shown and f"{info.passes} passes" in shown and " x ".join(map(str, info.dims)) in shown,
    f"dialog shows size, passes, grid: {shown[:120]}",
)
check("fraction" in fake.layout.props and "at level 1" in shown, "dialog shows the slider, level")
fake.filepath = os.path.join(WORK, "nothing.sdv")
fake.layout = Layout()
op_cls.draw(fake, bpy.context)
check(any("Select a .sdv" in t for t in fake.layout.texts), "dialog without a file")

# Byte budget and a coarser level.
before = set(bpy.data.objects)
res = bpy.ops.import_scene.sdv(filepath=path, budget_mode="BYTES", budget_bytes=6000, auto_level=False, level=1)
new = [o for o in bpy.data.objects if o not in before]
check(res == {"FINISHED"} and 0 < len(new[0].data.vertices) < counts[2], "byte budget, level 1")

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
    try:
        bpy.ops.import_scene.sdv(filepath=p)
    except RuntimeError as e:
        msg = str(e).strip().splitlines()[-1] if str(e).strip() else ""
        check(name in str(e) and len(bpy.data.objects) == n, f"{name}: error {msg[:110]}")
    else:
        raise AssertionError(f"{name} imported without an error")
# A prefix that reaches the payload is not broken: it is a coarser surface.
prefix = os.path.join(WORK, "monkey_prefix.sdv")
with open(prefix, "wb") as f:
    f.write(data[: len(data) // 3])
before = set(bpy.data.objects)
res = bpy.ops.import_scene.sdv(filepath=prefix)
new = [o for o in bpy.data.objects if o not in before]
check(res == {"FINISHED"} and len(new[0].data.vertices) > 0, "a third of the file imports")

level = bpy.ops.import_scene.sdv
try:
    level(filepath=path, auto_level=False, level=info.levels + 1)
except RuntimeError as e:
    check("level" in str(e), "a level beyond the file's is an error")
else:
    raise AssertionError("level beyond the file imported")

res = bpy.ops.import_scene.sdv(filepath=path)
check(res == {"FINISHED"}, "Blender still imports after the errors")

# Export with nothing to export.
bpy.ops.object.select_all(action="DESELECT")
bpy.context.view_layer.objects.active = None
try:
    bpy.ops.export_scene.sdv(filepath=os.path.join(WORK, "none.sdv"))
except RuntimeError as e:
    check("no mesh object" in str(e), "export with nothing selected is an error")
else:
    raise AssertionError("export with nothing selected succeeded")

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
