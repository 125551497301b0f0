"""``brdf_slices.bake_lut``: write the material's lookup texture and load it as an image.

The texture is the ``core.lut`` layout, an EXR written by ``core.formats.exr`` (OpenEXR, or its numpy
codec where OpenEXR is missing), loaded with colour space Non-Color.  Files go to the
LUT folder of the preferences, else the extension's user folder (:mod:`.paths`); a file with the
same table is reused, and so is an image datablock of the same file.  ``pack`` packs the EXR
into the .blend (the shader reads the layout from the image's properties, not the file).
"""

from bpy.props import BoolProperty, StringProperty
from bpy.types import Operator

from ..core.errors import BRDFSlicesError
from . import pipeline
from .common import MaterialOperatorMixin, material_or_error


class BRDF_SLICES_OT_bake_lut(MaterialOperatorMixin, Operator):
    """Bake the reconstructed BRDF into a lookup texture (EXR) and load it as an image"""

    bl_idname = "brdf_slices.bake_lut"
    bl_label = "Bake Lookup Texture"
    bl_options = {'REGISTER', 'UNDO'}

    directory: StringProperty(name="Folder", subtype='DIR_PATH', options={'SKIP_SAVE'},
                              description="Where to write the EXR (empty: the preferences' LUT folder)")
    relative: BoolProperty(name="Relative Path", default=False,
                           description="Store the image path relative to the saved .blend")
    pack: BoolProperty(name="Pack into .blend", default=False,
                       description="Pack the EXR into the .blend, so the file works on other machines")

    def execute(self, context):
        mat = material_or_error(self, context)
        if mat is None:
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            with pipeline.Transaction() as tx:
                image = pipeline.bake_material(mat, folder=self.directory or None, relative=self.relative,
                                               transaction=tx, context=context)
                pipeline.refresh_material(mat)  # a built shader now reads the new texture
                if self.pack and image.packed_file is None:
                    image.pack()
        except BRDFSlicesError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        self.report({'INFO'}, f"{mat.name}: lookup texture {image.filepath}")
        return {'FINISHED'}
