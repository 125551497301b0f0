"""``import_scene.brdf_slices``: File > Import > BRDF Slices, several files at once, and a
FileHandler so a file dropped on the 3D viewport or the shader editor is imported.

Each file becomes one material: the measurement (or full BRDF) is stored in it, reconstructed
with the default method, baked into a lookup texture and given the BRDF Slices node setup
(options let a script stop earlier).  A file that fails leaves nothing behind (its material,
images and written files are removed) and the others are still imported.
"""

import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, StringProperty
from bpy.types import FileHandler, Operator, OperatorFileListElement
from bpy_extras.io_utils import ImportHelper

from ..core.errors import BRDFSlicesError
from . import pipeline

FILTER_GLOB = ";".join("*" + e for e in pipeline.EXTENSIONS)


def import_file(path, context=None, build=True, rotation=0.0):
    """Import one file into a new material (all-or-nothing); returns ``(material, warnings)``."""
    with pipeline.Transaction() as tx:
        data, messages = pipeline.read_input(path)
        mat = pipeline.new_material(data, os.path.abspath(bpy.path.abspath(path)), context=context)
        if build:
            pipeline.reconstruct_material(mat)
            pipeline.bake_material(mat, transaction=tx, context=context)
            pipeline.build_material(mat, rotation=rotation)
    return mat, messages


class IMPORT_SCENE_OT_brdf_slices(Operator, ImportHelper):
    """Import slice measurements or tabulated BRDFs as BRDF Slices materials"""

    bl_idname = "import_scene.brdf_slices"
    bl_label = "Import BRDF Slices"
    bl_options = {'REGISTER', 'UNDO', 'PRESET'}

    filter_glob: StringProperty(default=FILTER_GLOB, options={'HIDDEN'})
    files: CollectionProperty(type=OperatorFileListElement, options={'HIDDEN', 'SKIP_SAVE'})
    directory: StringProperty(subtype='DIR_PATH', options={'HIDDEN', 'SKIP_SAVE'})
    build_material: BoolProperty(name="Build Material", default=True,
                                 description="Reconstruct, bake the lookup texture and build the shader "
                                 "(off: only store the measurement in a new material)")
    assign: BoolProperty(name="Assign to Active Object", default=True,
                         description="Put the imported material into the active object's active slot "
                         "(when one file is imported)")

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def invoke(self, context, event):
        # a dropped file (FileHandler) has its path set: confirm with the options; else the file browser
        return self.invoke_popup(context)

    def _paths(self):
        if self.files and self.directory:
            return [os.path.join(self.directory, f.name) for f in self.files if f.name]
        return [self.filepath] if self.filepath else []

    def execute(self, context):
        paths = self._paths()
        if not paths:
            self.report({'ERROR'}, "No file given")
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, len(paths))
        imported, failed = [], []
        try:
            for k, path in enumerate(paths):
                if context.workspace is not None:
                    context.workspace.status_text_set(f"BRDF Slices: importing {os.path.basename(path)} "
                                                      f"({k + 1}/{len(paths)})")
                try:
                    mat, messages = import_file(path, context, build=self.build_material)
                except BRDFSlicesError as error:
                    failed.append(str(error))
                    continue
                for message in messages:
                    self.report({'WARNING'}, message)
                imported.append(mat)
                wm.progress_update(k + 1)
        finally:
            wm.progress_end()
            if context.workspace is not None:
                context.workspace.status_text_set(None)
        # one failure among several files is a warning (the others are imported), else an error
        for message in failed:
            self.report({'WARNING'} if imported else {'ERROR'}, message)
        if not imported:
            return {'CANCELLED'}
        if self.assign and len(imported) == 1:
            pipeline.assign_to_object(context.active_object, imported[0])
        names = ", ".join(m.name for m in imported)
        self.report({'INFO'} if not failed else {'WARNING'},
                    f"Imported {len(imported)} material(s): {names}" + (f"; {len(failed)} failed" if failed else ""))
        return {'FINISHED'}


class BRDFSLICES_FH_import(FileHandler):
    """Drop a measurement or BRDF file on the 3D viewport or shader editor to import it."""

    bl_idname = "BRDFSLICES_FH_import"
    bl_label = "BRDF Slices"
    bl_import_operator = "import_scene.brdf_slices"
    bl_file_extensions = ";".join(pipeline.EXTENSIONS)

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type in {'VIEW_3D', 'NODE_EDITOR'}


def menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_brdf_slices.bl_idname, text="BRDF Slices (.bin, .exr, .csv)")


def add_menu():
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def remove_menu():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
