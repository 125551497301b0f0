"""``brdf_slices.render_preview``: the canonical preview sphere (shading issue) into an image.

Rendered headless in a scene of its own (camera, sphere, lights or environment), written as a
linear EXR under the extension's user folder and loaded as ``material.brdf_slices.preview_image``,
which the panel shows.

It can be cancelled (issue 13): Esc in the UI breaks Blender's render (seen through the
``render_cancel`` handler), SIGINT or SIGTERM headless (``core.cancel``).  The render goes to a
temporary file and becomes the preview only when it was not cancelled, so a cancel leaves the
previous preview file and image as they were and no data-block behind.
"""

import bpy
from bpy.props import EnumProperty, IntProperty
from bpy.types import Operator

from ..core.cancel import Cancelled, Interrupts
from ..core.errors import BRDFSlicesError
from . import pipeline, prefs
from .common import MaterialOperatorMixin, material_or_error

LIGHTS = (
    ('front', "Front", "A sun from the camera"),
    ('left', "Left", "A sun 60° to the image left"),
    ('env', "Environment", "The environment map of the preferences"),
)
ENGINES = (('cycles', "Cycles", ""), ('eevee', "EEVEE", "EEVEE (needs a GPU context or EGL)"))


class BRDF_SLICES_OT_render_preview(MaterialOperatorMixin, Operator):
    """Render the canonical preview sphere of the material into an image"""

    bl_idname = "brdf_slices.render_preview"
    bl_label = "Render Preview"
    bl_options = {'REGISTER', 'UNDO'}

    light: EnumProperty(name="Light", items=LIGHTS, default='front')
    size: IntProperty(name="Size", default=128, min=16, max=2048)
    samples: IntProperty(name="Samples", default=4, min=1, max=4096,
                         description="The shaders are noise-free; samples only smooth the silhouette")
    engine: EnumProperty(name="Engine", items=ENGINES, default='cycles')

    def execute(self, context):
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 1)
        if context.workspace is not None:
            context.workspace.status_text_set(f"BRDF Slices: rendering the preview of '{mat.name}'"
                                              f"{'' if bpy.app.background else ' (Esc to cancel)'}")
        stop = Interrupts()

        def broken(*args):  # Esc during the render: Blender ends it and calls render_cancel
            stop.request("Esc")

        bpy.app.handlers.render_cancel.append(broken)
        try:
            with stop, pipeline.Transaction():
                light, env = (None, prefs.environment_spec(context)) if self.light == 'env' else (self.light, None)
                stop.check()
                image = pipeline.render_preview(mat, light=light, env=env, size=self.size, samples=self.samples,
                                                engine=self.engine, context=context, check=stop.check)
        except Cancelled as why:
            self.report({'WARNING'}, f"Preview of '{mat.name}' cancelled ({why}); its previous preview is unchanged")
            return {'CANCELLED'}
        except BRDFSlicesError as error:
            if stop.requested:  # the render was broken off, so Blender wrote no file
                self.report({'WARNING'}, f"Preview of '{mat.name}' cancelled ({stop.requested}); "
                            "its previous preview is unchanged")
            else:
                self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        finally:
            bpy.app.handlers.render_cancel.remove(broken)
            wm.progress_end()
            if context.workspace is not None:
                context.workspace.status_text_set(None)
        self.report({'INFO'}, f"{mat.name}: preview {image.name}")
        return {'FINISHED'}
