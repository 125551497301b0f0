"""What the material operators share: which material they act on, and the poll."""

import bpy
from bpy.props import StringProperty

from . import storage


def context_material(context):
    """The material of the panel or node editor, else the active object's active material."""
    mat = getattr(context, "material", None)
    space = getattr(context, "space_data", None)
    if mat is None and space is not None and getattr(space, "type", "") == 'NODE_EDITOR':
        if isinstance(getattr(space, "id", None), bpy.types.Material):
            mat = space.id
    obj = getattr(context, "active_object", None) or getattr(context, "object", None)
    if mat is None and obj is not None:
        mat = obj.active_material
    return mat


class MaterialOperatorMixin:
    """``material``: name of the material to act on (empty: the context's material)."""

    material: StringProperty(name="Material", description="Material to act on (empty: the active one)",
                             options={'SKIP_SAVE'})

    def target(self, context):
        if self.material:
            return bpy.data.materials.get(self.material)
        return context_material(context)

    @classmethod
    def poll(cls, context):
        # The panel only shows the buttons for a material with data; scripts may name any
        # material, so the poll asks only that one exists (execute checks the target).
        mat = context_material(context)
        if mat is not None and storage.has_data(mat):
            return True
        if any(storage.has_data(m) for m in bpy.data.materials):
            return True
        cls.poll_message_set("No material holds a BRDF Slices measurement (import one first)")
        return False


def material_or_error(op, context):
    mat = op.target(context)
    if mat is None:
        raise_message = f"no material named '{op.material}'" if op.material else "no active material"
        op.report({'ERROR'}, raise_message)
        return None
    if not storage.has_data(mat):
        op.report({'ERROR'}, f"material '{mat.name}' holds no BRDF Slices measurement (import one first)")
        return None
    return mat
