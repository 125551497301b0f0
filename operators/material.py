"""``brdf_slices.create_material``: give the material the BRDF Slices shader (shading issue).

The node setup reads the material's lookup texture (baked first when there is none) and has a
rotation input for the anisotropy axis.  Existing node groups and images are reused: running
it again updates the material instead of duplicating data.
"""

import math

from bpy.props import EnumProperty, FloatProperty
from bpy.types import Operator

from ..core.errors import BRDFSlicesError
from . import pipeline
from .common import MaterialOperatorMixin, material_or_error
from .props import settings

SHADERS = (
    ('nodes', "Node Group", "Shader nodes (Cycles and EEVEE): the BRDF lookup for sun lights and "
     "representative directions of the environment"),
    ('osl', "OSL", "OSL script (Cycles CPU): the BRDF integrated over the environment and lights"),
)


class BRDFSLICES_OT_create_material(MaterialOperatorMixin, Operator):
    """Build the BRDF Slices shader for the material from its lookup texture"""

    bl_idname = "brdf_slices.create_material"
    bl_label = "Create Material"
    bl_options = {'REGISTER', 'UNDO'}

    rotation: FloatProperty(name="Rotation", subtype='ANGLE', default=0.0, min=-2 * math.pi, max=2 * math.pi,
                            description="Rotation of the anisotropy axis about the normal")
    shader: EnumProperty(name="Shader", items=SHADERS, default='nodes')

    def execute(self, context):
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        try:
            with pipeline.Transaction() as tx:
                if settings(mat).lut_image is None or settings(mat).result_key != pipeline.result_key(mat):
                    pipeline.bake_material(mat, transaction=tx, context=context)
                pipeline.build_material(mat, rotation=math.degrees(self.rotation), shader=self.shader)
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        self.report({'INFO'}, f"{mat.name}: BRDF Slices shader ({self.shader})")
        return {'FINISHED'}
