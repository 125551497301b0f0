"""``brdf_slices.reconstruct``: reconstruct the material's stored measurement with a method.

From the UI (invoke) the numerical work runs in a background thread (numpy only, no bpy) while
a modal timer shows progress in the window and the status bar; Esc cancels (the result is then
discarded and the material keeps its previous state).  From scripts (execute) it runs at once.
The parameters are the material's (``material.brdf_slices.params.<method>``), edited in the panel.
A material that already has a lookup texture gets it re-baked and its shader rebuilt on it, so
the material shows the result.
"""

import bpy
import json

from bpy.props import BoolProperty, EnumProperty, StringProperty
from bpy.types import Operator

from ..core.errors import BRDFSlicesError
from . import pipeline, props
from .common import MaterialOperatorMixin, material_or_error

CURRENT = "CURRENT"
_ITEMS = []


def _method_items(self, context):
    _ITEMS[:] = [(CURRENT, "Material's Method", "The method set on the material", "NONE", 0)] + [
        (name, label, desc, icon, number + 1) for name, label, desc, icon, number in props.method_items()]
    return _ITEMS


def summary(report):
    """One line for the status bar / info report."""
    if report.get("method") == "tabulated":
        return "Tabulated BRDF, used as it is"
    parts = [f"{report['method']} in {report['seconds']:.2f} s", f"anisotropy {report['anisotropy']:.3f}",
             f"sample residual {report['sample_residual']:.2e}"]
    if "stencil_subspaces" in report:
        parts.append(f"{report['stencil_subspaces']} stencil subspaces")
    if report.get("negative_fraction", 0) > 0:
        parts.append(f"{100 * report['negative_fraction']:.2f}% negative values")
    return ", ".join(parts)


class BRDF_SLICES_OT_reconstruct(MaterialOperatorMixin, Operator):
    """Reconstruct the full BRDF from the material's slice measurement"""

    bl_idname = "brdf_slices.reconstruct"
    bl_label = "Reconstruct BRDF"
    bl_options = {'REGISTER', 'UNDO'}

    method: EnumProperty(name="Method", items=_method_items,
                         description="Reconstruction method (default: the one set on the material)")
    parameters: StringProperty(name="Parameters", options={'SKIP_SAVE'},
                               description="Method parameters as JSON, e.g. {\"min_delta_theta\": 45} "
                               "(empty: the material's; for scripts)")
    update_texture: BoolProperty(name="Update Lookup Texture", default=True,
                                 description="Re-bake the lookup texture when the material has one")

    def _method(self):
        return None if self.method == CURRENT else self.method

    def _parameters(self):
        if not self.parameters:
            return None
        try:
            params = json.loads(self.parameters)
        except ValueError as error:
            raise BRDFSlicesError(f"parameters are not JSON ({error}): {self.parameters!r}") from None
        if not isinstance(params, dict):
            raise BRDFSlicesError(f"parameters must be a JSON object, got {self.parameters!r}")
        return params

    def _finish(self, context, mat, method, values, brdf, report):
        had_lut = props.settings(mat).lut_image is not None
        with pipeline.Transaction() as tx:
            pipeline.apply_reconstruction(mat, method, values, brdf, report)
            if self.update_texture and had_lut:
                pipeline.bake_material(mat, transaction=tx, context=context)
                pipeline.refresh_material(mat)
        self.report({'INFO'}, f"{mat.name}: {summary(report)}")

    def execute(self, context):
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        try:
            data, method, values = pipeline.prepare_reconstruction(mat, self._method(), self._parameters())
            brdf, report = pipeline.compute_reconstruction(data, method, values)
            self._finish(context, mat, method, values, brdf, report)
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        return {'FINISHED'}

    def invoke(self, context, event):
        if context.window is None:  # no window to run a modal timer in (background, scripts)
            return self.execute(context)
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        try:
            self._job = pipeline.ReconstructionJob(mat, self._method(), self._parameters()).start()
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        self._ticks = 0
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        self._status(context, f"BRDF Slices: reconstructing '{mat.name}' with {self._job.method} (Esc to cancel)")
        return {'RUNNING_MODAL'}

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        self._status(context, None)

    def modal(self, context, event):
        if event.type == 'ESC':
            self._job.cancel()
            self._end(context)
            self.report({'WARNING'}, "Reconstruction cancelled; the material is unchanged")
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        self._ticks += 1
        context.window_manager.progress_update(min(95, self._ticks))  # the core gives no finer progress
        if not self._job.done:
            return {'RUNNING_MODAL'}
        self._end(context)
        try:
            had_lut = self._job.material_name in bpy.data.materials and \
                props.settings(bpy.data.materials[self._job.material_name]).lut_image is not None
            with pipeline.Transaction() as tx:
                mat, brdf, report = self._job.finish()
                if self.update_texture and had_lut:
                    pipeline.bake_material(mat, transaction=tx, context=context)
                    pipeline.refresh_material(mat)
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        self.report({'INFO'}, f"{mat.name}: {summary(report)}")
        return {'FINISHED'}
