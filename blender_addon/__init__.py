"""Signed Distance Volume (.sdv): File > Import / Export for libsdv's progressive surfaces.

The operators are thin: properties, a draw for the import's file facts, and `execute` calling
`sdv_lib` (libsdv through its C ABI) and `blender_io` (mesh data in and out of Blender).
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
from bpy_extras.io_utils import ExportHelper, ImportHelper

try:
    from bpy_extras.io_utils import poll_file_object_drop
except ImportError:  # older than the helper: the 3D viewport only

    def poll_file_object_drop(context):
        return context.area is not None and context.area.type == "VIEW_3D"


from . import blender_io, sdv_lib


def _size(n):
    return f"{n / 1000:.1f} KB" if n < 1_000_000 else f"{n / 1e6:.2f} MB"


class IMPORT_SCENE_OT_sdv(bpy.types.Operator, ImportHelper):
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
        description="Share of the file to decode: more bytes give a finer surface",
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
    auto_level: BoolProperty(
        name="Automatic Level",
        description="Choose the resolution level from the budget: every halving of the share "
        "of the file decoded halves the grid resolution (the whole file gives level 0)",
        default=True,
    )
    level: IntProperty(
        name="Resolution Level",
        description="0 decodes the full grid; level L a grid 2^L times coarser",
        min=0,
        max=16,
        default=0,
    )
    smooth: BoolProperty(name="Smooth Shading", default=True)

    def _paths(self):
        if self.files and self.directory:
            return [os.path.join(self.directory, f.name) for f in self.files if f.name]
        return [self.filepath]

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "budget_mode")
        if self.budget_mode == "FRACTION":
            layout.prop(self, "fraction", slider=True)
        else:
            layout.prop(self, "budget_bytes")
        layout.prop(self, "auto_level")
        row = layout.row()
        row.enabled = not self.auto_level
        row.prop(self, "level")
        layout.prop(self, "smooth")
        info = blender_io.cached_info(self.filepath)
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
        used = min(blender_io.budget_of(self, info), info.bytes_present)
        level = blender_io.level_of(self, info)
        box.label(text=f"Decodes {_size(used)} of {_size(info.file_bytes)} at level {level}")

    def invoke(self, context, event):
        # A dropped file has its path set: the options popup; else the file browser.
        if hasattr(self, "invoke_popup"):
            return self.invoke_popup(context)
        return ImportHelper.invoke(self, context, event)

    def execute(self, context):
        try:
            sdv_lib.load()
        except sdv_lib.SdvError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        imported = []
        for path in self._paths():
            try:
                obj, text = blender_io.import_file(context, path, self)
            except (OSError, sdv_lib.SdvError, ValueError) as e:
                self.report({"ERROR"}, f"Cannot import {path}: {e}")
                return {"CANCELLED"}
            imported.append(obj)
            self.report({"INFO"}, text)
        blender_io.select_only(context, imported)
        return {"FINISHED"}


class EXPORT_SCENE_OT_sdv(bpy.types.Operator, ExportHelper):
    """Export mesh objects as a progressive signed-distance volume (.sdv)"""

    bl_idname = "export_scene.sdv"
    bl_label = "Export SDV"
    bl_options = {"REGISTER", "PRESET"}

    filename_ext = ".sdv"
    filter_glob: StringProperty(default="*.sdv", options={"HIDDEN"})

    use_selection: BoolProperty(
        name="Selected Only",
        description="Export the selected objects (the active one when nothing is selected); "
        "off exports every visible mesh object",
        default=True,
    )
    apply_modifiers: BoolProperty(name="Apply Modifiers", default=True)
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
        description="Samples along the longest axis, a margin of 3 cells each side included",
        min=8,
        max=1024,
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
        name="Target Size (KB)",
        description="Largest file size in KB (1000 bytes); the file is cut to fit. 0: no limit",
        min=0.0,
        default=0.0,
    )

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "use_selection")
        layout.prop(self, "apply_modifiers")
        layout.prop(self, "sizing")
        layout.prop(self, "resolution" if self.sizing == "RESOLUTION" else "cell")
        layout.prop(self, "target_kb")

    def execute(self, context):
        try:
            text = blender_io.export_file(context, self.filepath, self)
        except (OSError, sdv_lib.SdvError, ValueError) as e:
            self.report({"ERROR"}, f"Cannot export {self.filepath}: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, text)
        return {"FINISHED"}


class IO_FH_sdv(bpy.types.FileHandler):
    """Drag and drop .sdv files into the 3D viewport"""

    bl_idname = "IO_FH_sdv"
    bl_label = "Signed Distance Volume"
    bl_import_operator = "import_scene.sdv"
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
