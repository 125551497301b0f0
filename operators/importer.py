"""``import_scene.brdf_slices``: File > Import > BRDF Slices, several files at once, and a
FileHandler so a file dropped on the 3D viewport or the shader editor is imported.

Each file becomes one material: the measurement (or full BRDF) is stored in it, reconstructed
with the default method, baked into a lookup texture and given the BRDF Slices node setup
(options let a script stop earlier).  A file that fails leaves nothing behind (its material,
images and written files are removed) and the others are still imported.

The import can be cancelled (issue 13): Esc in the UI (it then runs as a modal operator, the
reconstruction in a background thread as in ``brdf_slices.reconstruct``), SIGINT or SIGTERM
headless (``core.cancel``).  The file being imported is then removed again, whatever step it was
in; the files imported before it are kept, and the report says which.
"""

import os

import bpy
from bpy.props import BoolProperty, CollectionProperty, StringProperty
from bpy.types import FileHandler, Operator, OperatorFileListElement
from bpy_extras.io_utils import ImportHelper

from ..core.cancel import Cancelled, Interrupts
from ..core.errors import BRDFSlicesError
from . import pipeline

FILTER_GLOB = ";".join("*" + e for e in pipeline.EXTENSIONS)


def _interactive(context):
    """A window that takes events (not the bpy module or ``blender -b``, which have a window too)."""
    return not bpy.app.background and context.window is not None


class ImportRun:
    """The files of one import, one file at a time, each in a :class:`pipeline.Transaction`:
    :meth:`begin` reads the next file, makes its material and starts its reconstruction (a
    ``pipeline.ReconstructionJob``); once the job is done :meth:`end` bakes and builds it;
    :meth:`abandon` removes the file in progress (cancel)."""

    def __init__(self, paths, context, build=True):
        self.paths, self.context, self.build = list(paths), context, build
        self.k, self.imported, self.failed, self.messages = 0, [], [], []
        self.tx = self.mat = self.job = None

    @property
    def current(self):
        return self.paths[self.k] if self.k < len(self.paths) else None

    @property
    def busy(self):
        """A file is in progress and its reconstruction has not finished."""
        return self.job is not None and not self.job.done

    def _fail(self, error):
        self.tx.__exit__(type(error), error, None)  # removes what the file made so far
        self.failed.append(str(error))
        self.tx = self.mat = self.job = None
        self.k += 1

    def begin(self):
        path = self.current
        self.tx = pipeline.Transaction().__enter__()
        try:
            data, messages = pipeline.read_input(path)
            if self.build:  # before the reconstruction, naming the file (the bake named neither)
                from ..shading.commands import check_bakeable
                check_bakeable(data, path)
            self.messages += messages
            self.mat = pipeline.new_material(data, os.path.abspath(bpy.path.abspath(path)), context=self.context)
            if self.build:
                self.job = pipeline.ReconstructionJob(self.mat).start()
        except BRDFSlicesError as error:
            self._fail(error)

    def end(self):
        try:
            if self.job is not None:
                self.mat = self.job.finish()[0]
                pipeline.bake_material(self.mat, transaction=self.tx, context=self.context)
                pipeline.build_material(self.mat)
        except BRDFSlicesError as error:
            self._fail(error)
            return
        self.tx.__exit__(None, None, None)
        self.imported.append(self.mat)
        self.tx = self.mat = self.job = None
        self.k += 1

    def abandon(self):
        if self.job is not None:
            self.job.cancel()  # (a running numpy call finishes unused)
        if self.tx is not None:
            self.tx.__exit__(Cancelled, Cancelled(), None)
        self.tx = self.mat = self.job = None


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

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _progress(self, context):
        run = self._run
        context.window_manager.progress_update(run.k)
        if run.current is not None:
            self._status(context, f"BRDF Slices: importing {os.path.basename(run.current)} ({run.k + 1}/"
                         f"{len(run.paths)}){' (Esc to cancel)' if _interactive(context) else ''}")

    def execute(self, context):
        paths = self._paths()
        if not paths:
            self.report({'ERROR'}, "No file given")
            return {'CANCELLED'}
        self._run = ImportRun(paths, context, build=self.build_material)
        context.window_manager.progress_begin(0, len(paths))
        if _interactive(context):  # the UI: step by step on a timer, Esc cancels
            self._timer = context.window_manager.event_timer_add(0.05, window=context.window)
            context.window_manager.modal_handler_add(self)
            self._progress(context)
            return {'RUNNING_MODAL'}
        cancelled = None
        with Interrupts() as stop:  # headless: SIGINT / SIGTERM cancel
            try:
                while self._run.current is not None:
                    self._progress(context)
                    self._run.begin()
                    while self._run.busy and not stop.requested:
                        self._run.job.wait(0.1)
                    if stop.requested:
                        break
                    if self._run.tx is not None:
                        self._run.end()
                    stop.check()
            except Cancelled:
                pass
            cancelled = stop.requested
            if cancelled:
                self._run.abandon()
        return self._done(context, cancelled)

    def modal(self, context, event):
        run = self._run
        if event.type == 'ESC':
            run.abandon()
            return self._done(context, "Esc")
        if event.type != 'TIMER':
            return {'RUNNING_MODAL'}  # the import owns the window until it ends (Esc)
        if run.tx is None:
            if run.current is None:
                return self._done(context, None)
            self._progress(context)
            run.begin()
        elif not run.busy:
            run.end()
        return {'RUNNING_MODAL'}

    def _done(self, context, cancelled):
        run, wm = self._run, context.window_manager
        if getattr(self, "_timer", None) is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._status(context, None)
        for message in run.messages:
            self.report({'WARNING'}, message)
        # one failure among several files is a warning (the others are imported), else an error
        for message in run.failed:
            self.report({'WARNING'} if run.imported or cancelled else {'ERROR'}, message)
        names = ", ".join(m.name for m in run.imported)
        if cancelled:
            rest = len(run.paths) - len(run.imported) - len(run.failed)
            self.report({'WARNING'}, f"Import cancelled ({cancelled}): kept {len(run.imported)} material(s)"
                        f"{': ' + names if names else ''}; {rest} file(s) not imported, nothing of them is left")
            return {'FINISHED'} if run.imported else {'CANCELLED'}  # (FINISHED: the kept ones can be undone)
        if not run.imported:
            return {'CANCELLED'}
        if self.assign and len(run.imported) == 1:
            replaced = pipeline.assign_to_object(context.active_object, run.imported[0])
            if replaced is not None:
                self.report({'INFO'}, f"'{run.imported[0].name}' replaces '{replaced.name}' in the active slot of "
                            f"'{context.active_object.name}'; '{replaced.name}' is kept in the file"
                            + (" (fake user)" if replaced.use_fake_user else ""))
        self.report({'INFO'} if not run.failed else {'WARNING'},
                    f"Imported {len(run.imported)} material(s): {names}" +
                    (f"; {len(run.failed)} failed" if run.failed else ""))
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
