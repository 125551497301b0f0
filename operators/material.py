"""``brdf_slices.create_material``: give the material the BRDF Slices shader (``shading.material``).

The node setup reads the material's lookup texture (baked first when there is none or it is
stale) and has a Rotation input for the anisotropy axis.  The material is lit by the scene: its
lights and world, with shadows, kept in sync by ``shading.sync`` (issue 11; the preferences'
environment lights only the preview sphere).  Node groups and images are reused: running it
again rebuilds the material's nodes without duplicating data.
"""

import math

from bpy.props import EnumProperty, FloatProperty
from bpy.types import Operator

from ..core.errors import BRDFSlicesError
from . import pipeline
from .common import MaterialOperatorMixin, material_or_error
from .props import settings

SHADERS = (
    ('nodes', "Node Group", "Shader nodes (Cycles and EEVEE): the BRDF lookup for every light "
     "and sampled directions of the world, with Raycast shadows (Blender 5.1+)"),
    ('osl', "OSL", "OSL script (Cycles CPU with Open Shading Language on)"),
)
TANGENTS = (
    ('uv', "UV Map", "Tangent along the UV map's U direction (the material's reference direction)"),
    ('meridian', "Meridian", "Tangent along the meridians toward +Z (the preview sphere's frame)"),
)


class BRDF_SLICES_OT_create_material(MaterialOperatorMixin, Operator):
    """Build the BRDF Slices shader for the material from its lookup texture"""

    bl_idname = "brdf_slices.create_material"
    bl_label = "Create Material"
    bl_options = {'REGISTER', 'UNDO'}

    rotation: FloatProperty(name="Rotation", subtype='ANGLE', default=0.0, min=-2 * math.pi, max=2 * math.pi,
                            description="Rotation of the anisotropy axis about the normal")
    shader: EnumProperty(name="Shader", items=SHADERS, default='nodes')
    tangent: EnumProperty(name="Tangent", items=TANGENTS, default='uv')

    def execute(self, context):
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        try:
            with pipeline.Transaction() as tx:
                if settings(mat).lut_image is None or settings(mat).result_key != pipeline.result_key(mat):
                    pipeline.bake_material(mat, transaction=tx, context=context)
                pipeline.build_material(mat, rotation=self.rotation, shader=self.shader, tangent=self.tangent)
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        if self.shader == 'osl' and context.scene is not None and not context.scene.cycles.shading_system:
            context.scene.cycles.shading_system = True  # or the OSL material renders black
            self.report({'INFO'}, "Turned on Open Shading Language in the scene's Cycles settings")
        from ..shading import sync
        for text in sync.last_warnings():
            self.report({'WARNING'}, text)
        self.report({'INFO'}, f"{mat.name}: BRDF Slices shader ({self.shader}), lit by the scene")
        return {'FINISHED'}
