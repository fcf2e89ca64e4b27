"""Signed Distance Volume (.sdv): File > Import / Export for libsdv's progressive surfaces.

The operators are thin: properties, a draw for the dialog's facts, and `execute` calling
`blender_io` (Blender data in and out) and `sdv_lib` (libsdv through its C ABI). Started from
the menu or a file drop, the libsdv part runs on a thread (`jobs.Job`) under a modal timer
that shows its progress and cancels on Esc; called from a script, it runs at once.
"""

import os

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    StringProperty,
)
from bpy_extras.io_utils import ExportHelper, ImportHelper, orientation_helper

try:
    from bpy_extras.io_utils import poll_file_object_drop
except ImportError:  # older than the helper: the 3D viewport only

    def poll_file_object_drop(context):
        return context.area is not None and context.area.type == "VIEW_3D"


from . import blender_io, jobs, sdv_lib

_size = blender_io.size_text

# Forward/Up and scale as Blender's own PLY and STL operators have them (Y forward, Z up,
# scale 1): Blender's coordinates go into the file unchanged.
_AXIS_DEFAULTS = dict(axis_forward="Y", axis_up="Z")


def _scale_property():
    return FloatProperty(
        name="Scale",
        description="Value by which to enlarge or shrink the objects with respect to the "
        "world's origin",
        min=1e-6,
        max=1e6,
        soft_min=0.001,
        soft_max=1000.0,
        default=1.0,
    )


def _scene_unit_property(what):
    return BoolProperty(
        name="Scene Unit",
        description=f"Apply the current scene's unit (as defined by unit scale) to {what} "
        "data: the file holds metres",
        default=False,
    )


class _Background:
    """Runs an operator's libsdv work on a thread with progress and Esc, when interactive.

    `invoke` sets `_interactive`; `execute` then calls `run(context, work, finish)`: with a
    window, `work(progress)` goes to a `jobs.Job` and a timer polls it (`modal`); otherwise (a
    script, background Blender, redo) it runs at once. `finish(context, result)` runs on the
    main thread either way and returns the operator's result set."""

    _interactive = False
    _job = None
    _timer = None

    def run(self, context, work, finish):
        window = getattr(context, "window", None)
        if not (self._interactive and window is not None):
            return self._finish(context, finish, lambda: work(sdv_lib.Progress()))
        self._interactive = False  # a redo runs at once
        self._job = jobs.Job(work).start()
        self._finish_fn = finish
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 1000)
        self._status(context, "starting")
        return {"RUNNING_MODAL"}

    def _status(self, context, text):
        workspace = getattr(context, "workspace", None)
        if workspace is not None:
            workspace.status_text_set(text)

    def modal(self, context, event):
        job = self._job
        if job is None:
            return {"CANCELLED"}
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
            self._status(context, f"{self.bl_label}: cancelling...")
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":  # any timer: a poll costs nothing
            return {"PASS_THROUGH"}
        p = job.progress
        context.window_manager.progress_update(int(1000 * p.overall))
        if not job.done:
            self._status(
                context, f"{self.bl_label}: {p.stage_name} {100 * p.overall:.0f} % (Esc cancels)"
            )
            return {"RUNNING_MODAL"}
        self._stop(context)

        def result():
            if job.error is not None:
                raise job.error
            return job.result

        return self._finish(context, self._finish_fn, result)

    def _stop(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._status(context, None)
        self._job = None

    def _finish(self, context, finish, result):
        try:
            return finish(context, result())
        except sdv_lib.SdvCancelled:
            self.report({"WARNING"}, f"{self.bl_label} cancelled")
            return {"CANCELLED"}
        except (OSError, sdv_lib.SdvError, ValueError) as e:
            self.report({"ERROR"}, f"{self._what()}: {e}")
            return {"CANCELLED"}
        except Exception as e:  # noqa: BLE001  (a bug here must not leave the job's state)
            self.report({"ERROR"}, f"{self._what()}: internal error: {type(e).__name__}: {e}")
            return {"CANCELLED"}

    def cancel(self, context):
        # Blender ends the operator (a file closed, Blender quitting): stop the thread too.
        if self._job is not None:
            self._job.cancel()
            self._job.wait(5.0)
            self._stop(context)


@orientation_helper(**_AXIS_DEFAULTS)
class IMPORT_SCENE_OT_sdv(_Background, bpy.types.Operator, ImportHelper):
    """Import a progressive signed-distance volume (.sdv) at a chosen level of detail"""

    bl_idname = "import_scene.sdv"
    bl_label = "Import SDV"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filename_ext = ".sdv"
    filter_glob: StringProperty(default="*.sdv", options={"HIDDEN"})
    files: CollectionProperty(
        type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"}
    )
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})

    budget_mode: EnumProperty(
        name="Budget",
        items=(
            ("FRACTION", "Fraction", "Decode this fraction of the file's bytes"),
            ("BYTES", "Bytes", "Decode the first this many bytes of the file"),
        ),
        default="FRACTION",
    )
    fraction: FloatProperty(
        name="Fraction",
        description="Share of the file to decode: more bytes give a finer surface (above 0)",
        subtype="FACTOR",
        min=0.0,
        max=1.0,
        default=1.0,
    )
    budget_bytes: IntProperty(
        name="Bytes",
        description="Bytes of the file to decode, headers included (at least the header size)",
        min=0,
        default=100_000,
    )
    lighter_mesh: BoolProperty(
        name="Lighter Mesh",
        description="Decode on a coarser grid chosen from the budget: every halving of the "
        "share decoded doubles the cell. Far fewer vertices (about 4x per halving), but at the "
        "same bytes a much larger surface error (at 10 % of a file about 70x that of the "
        "finest level, which keeps the bytes' detail)",
        default=False,
    )
    level: IntProperty(
        name="Resolution Level",
        description="0 (the default) decodes the full grid, the most accurate surface for any "
        "budget; level L a grid 2^L times coarser, with about 4^L times fewer vertices",
        min=0,
        max=16,
        default=0,
    )
    smooth: BoolProperty(
        name="Smooth Shading",
        description="Shade the faces smooth; off gives flat faces",
        default=True,
    )
    use_file_up: BoolProperty(
        name="Up from File",
        description="When the file records its up axis (files from this add-on and `sdv "
        "encode --up`), turn it to Blender's up (+Z) as `sdv decode -o x.glb` and the glTF "
        "importer would; Forward/Up then apply only to files that record none",
        default=True,
    )
    global_scale: _scale_property()
    use_scene_unit: _scene_unit_property("imported")

    def _paths(self):
        if self.files and self.directory:
            return [os.path.join(self.directory, f.name) for f in self.files if f.name]
        return [self.filepath]

    def _what(self):
        return "Cannot import"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "budget_mode")
        if self.budget_mode == "FRACTION":
            layout.prop(self, "fraction", slider=True)
        else:
            layout.prop(self, "budget_bytes")
        layout.prop(self, "lighter_mesh")
        row = layout.row()
        row.enabled = not self.lighter_mesh
        row.prop(self, "level")
        layout.prop(self, "smooth")
        layout.prop(self, "global_scale")
        layout.prop(self, "use_scene_unit")
        layout.prop(self, "use_file_up")
        info = blender_io.cached_info(self.filepath)
        recorded = not isinstance(info, str) and info is not None and info.up_name
        col = layout.column()
        col.enabled = not (self.use_file_up and recorded)
        col.prop(self, "axis_forward")
        col.prop(self, "axis_up")
        box = layout.box()
        if isinstance(info, str):
            box.label(text=info, icon="ERROR")
            return
        if info is None:
            box.label(text="Select a .sdv file to see its size, passes and grid")
            return
        nx, ny, nz = info.dims
        box.label(text=f"File: {_size(info.file_bytes)} ({info.file_bytes} bytes)")
        if info.bytes_present < info.file_bytes:
            box.label(text=f"Incomplete: {info.bytes_present} bytes present", icon="INFO")
        box.label(text=f"Header: {info.header_bytes} bytes, {info.passes} passes")
        box.label(text=f"Grid: {nx} x {ny} x {nz}, cell {info.cell:.4g}, levels 0-{info.levels}")
        box.label(text=f"Up axis: {info.up_name or 'not recorded'}"
                  + (", unsigned (a shell)" if info.unsigned else ""))
        try:
            used = min(blender_io.budget_of(self, info), info.bytes_present)
        except ValueError as e:
            box.label(text=str(e), icon="ERROR")
            return
        level = blender_io.level_of(self, info, used)
        box.label(text=f"Decodes {_size(used)} of {_size(info.file_bytes)} at level {level}")
        if level <= info.levels:
            mem = blender_io.cached_decode_memory(self.filepath, level)
            box.label(text=mem if isinstance(mem, str) else f"Decode memory: about {_size(mem)}")

    def invoke(self, context, event):
        self._interactive = True
        # A dropped file has its path set: the options popup; else the file browser.
        if hasattr(self, "invoke_popup"):
            return self.invoke_popup(context)
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        try:
            sdv_lib.load()
            plans = [blender_io.prepare_import(context, p, self) for p in self._paths()]
        except (OSError, sdv_lib.SdvError, ValueError) as e:
            self.report({"ERROR"}, f"Cannot import {self.filepath}: {e}")
            return {"CANCELLED"}
        smooth = self.smooth

        def finish(context, decoded):
            _, texts = blender_io.finish_import(context, decoded, smooth)
            for text in texts:
                self.report({"INFO"}, text)
            return {"FINISHED"}

        return self.run(context, lambda p: blender_io.import_work(plans, p), finish)


@orientation_helper(**_AXIS_DEFAULTS)
class EXPORT_SCENE_OT_sdv(_Background, bpy.types.Operator, ExportHelper):
    """Export mesh objects as a progressive signed-distance volume (.sdv)"""

    bl_idname = "export_scene.sdv"
    bl_label = "Export SDV"
    bl_options = {"REGISTER", "PRESET"}

    filename_ext = ".sdv"
    filter_glob: StringProperty(default="*.sdv", options={"HIDDEN"})
    # Set by Collection Exporters (the FileHandler's bl_export_operator): that collection only.
    collection: StringProperty(
        name="Source Collection",
        description="Export only objects from this collection (and its children)",
        default="",
    )

    use_selection: BoolProperty(
        name="Selected Only",
        description="Export the selected objects (the active one when nothing is selected)",
        default=True,
    )
    use_visible: BoolProperty(
        name="Visible Only", description="Export visible objects only", default=False
    )
    use_active_collection: BoolProperty(
        name="Active Collection",
        description="Export objects in the active collection (and its children) only",
        default=False,
    )
    apply_modifiers: BoolProperty(
        name="Apply Modifiers", description="Apply modifiers to exported meshes", default=True
    )
    sign: EnumProperty(
        name="Sign",
        description="How inside is told from outside",
        items=(
            ("AUTO", "Auto", "Repair the mesh, then pseudonormals where they are exact and "
             "winding numbers elsewhere. Right for almost every mesh, closed or with holes "
             "(a cube with a face missing comes out closed)"),
            ("PSEUDONORMAL", "Pseudonormal", "Angle-weighted pseudonormals, no repair: exact "
             "and fastest for closed, clean meshes; an open mesh comes out as open walls"),
            ("WINDING", "Winding Numbers", "Repair, then generalised winding numbers "
             "everywhere: the solid that an open, overlapping or self-intersecting mesh "
             "encloses (loose sheets and faces inside it are left out); slower"),
            ("UNSIGNED", "Unsigned Shell", "No inside: distances only. For sheets that "
             "enclose nothing (a plane, cloth, leaves), which a signed rule leaves empty; the "
             "import is a closed shell half a cell thick around them"),
        ),
        default="AUTO",
    )
    sizing: EnumProperty(
        name="Grid",
        items=(
            ("RESOLUTION", "Resolution", "Samples along the longest axis"),
            ("CELL", "Cell Size", "Cell width in scene units"),
        ),
        default="RESOLUTION",
    )
    resolution: IntProperty(
        name="Resolution",
        description="Samples along the longest axis, a margin of 3 cells each side included; "
        "memory grows with its cube",
        min=8,
        max=4096,
        soft_max=1024,
        default=128,
    )
    cell: FloatProperty(
        name="Cell Size",
        description="Cell width in scene units",
        min=1e-6,
        default=0.02,
        subtype="DISTANCE",
    )
    target_kb: FloatProperty(
        name="Size Cap (KB)",
        description="Largest file size in KB (1000 bytes); the file is cut to fit. 0: no limit",
        min=0.0,
        default=0.0,
    )
    quality: EnumProperty(
        name="Quality Target",
        description="Cut the file at the shortest prefix reaching a surface quality (as `sdv "
        "encode --psnr` / `--error`); instead of a size cap. Costs about one decode and "
        "comparison per pass",
        items=(
            ("NONE", "None", "Keep every pass (or cut at the size cap)"),
            ("PSNR", "PSNR", "Shortest prefix whose surface reaches this PSNR in dB "
             "(20 log10 of the bounding box diagonal over the RMS surface error)"),
            ("ERROR", "Error", "Shortest prefix whose RMS surface error, relative to the "
             "bounding box diagonal, is at most this (0.001 is 60 dB)"),
        ),
        default="NONE",
    )
    target_psnr: FloatProperty(
        name="PSNR (dB)", description="Surface PSNR to reach", min=0.0, default=60.0
    )
    target_error: FloatProperty(
        name="Error",
        description="Relative RMS surface error to reach",
        min=0.0,
        max=1.0,
        default=0.001,
        precision=5,
    )
    global_scale: _scale_property()
    use_scene_unit: _scene_unit_property("exported")

    def _what(self):
        return f"Cannot export {self.filepath}"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        if not self.collection:
            col = layout.column(heading="Limit to")
            col.prop(self, "use_selection")
            col.prop(self, "use_visible")
            col.prop(self, "use_active_collection")
        layout.prop(self, "apply_modifiers")
        layout.prop(self, "sign")
        layout.prop(self, "sizing")
        layout.prop(self, "resolution" if self.sizing == "RESOLUTION" else "cell")
        layout.prop(self, "target_kb")
        layout.prop(self, "quality")
        if self.quality != "NONE":
            layout.prop(self, "target_psnr" if self.quality == "PSNR" else "target_error")
        layout.prop(self, "global_scale")
        layout.prop(self, "use_scene_unit")
        layout.prop(self, "axis_forward")
        layout.prop(self, "axis_up")
        box = layout.box()
        try:
            objects, est = blender_io.estimate(context, self, in_draw=True)
        except (sdv_lib.SdvError, ValueError) as e:
            box.label(text=str(e), icon="ERROR")
            return
        if est is None:
            box.label(text="Nothing to export", icon="ERROR")
            return
        nx, ny, nz = est.dims
        box.label(text=f"{len(objects)} object(s); grid {nx} x {ny} x {nz}, cell {est.cell:.4g}")
        refusal = blender_io.refusal(est)
        if refusal:
            box.label(text=refusal, icon="ERROR")
        else:
            free = f" of {_size(est.available)} available" if est.available else ""
            box.label(text=f"Memory: about {_size(est.bytes)}{free}")

    def invoke(self, context, event):
        self._interactive = True
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        try:
            sdv_lib.load()
            plan = blender_io.prepare_export(context, self.filepath, self)
        except (OSError, sdv_lib.SdvError, ValueError) as e:
            self.report({"ERROR"}, f"{self._what()}: {e}")
            return {"CANCELLED"}

        def finish(context, result):
            self.report({"INFO"}, blender_io.finish_export(plan, result))
            return {"FINISHED"}

        return self.run(context, lambda p: blender_io.export_work(plan, p), finish)


class IO_FH_sdv(bpy.types.FileHandler):
    """Drag and drop .sdv files into the 3D viewport; Collection Exporters"""

    bl_idname = "IO_FH_sdv"
    bl_label = "Signed Distance Volume"
    bl_import_operator = "import_scene.sdv"
    bl_export_operator = "export_scene.sdv"
    bl_file_extensions = ".sdv"

    @classmethod
    def poll_drop(cls, context):
        return poll_file_object_drop(context)


def menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_sdv.bl_idname, text="Signed Distance Volume (.sdv)")


def menu_export(self, context):
    self.layout.operator(EXPORT_SCENE_OT_sdv.bl_idname, text="Signed Distance Volume (.sdv)")


_classes = (IMPORT_SCENE_OT_sdv, EXPORT_SCENE_OT_sdv, IO_FH_sdv)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
