"""The BRDF Slices panel, in Material Properties and in the Shader Editor sidebar.

It shows the measurement summary (elevation pairs, α, β, sample count, anisotropy score), the
method and its parameters, the reconstruct / bake / material / preview buttons, the lighting
(the scene's, and whether the node group can cast shadows in this Blender), the quality figures
of the last reconstruction and the preview image.
"""

from bpy.types import Panel

from . import methods, pipeline, storage
from .common import context_material
from .props import settings

_QUALITY_LABELS = (
    ("method", "Method", "{}"),
    ("seconds", "Time", "{:.3f} s"),
    ("selfcheck_psnr_db", "Self-check PSNR", "{:.1f} dB"),
    ("selfcheck_uncertainty_db", "Self-check ±", "{:.1f} dB"),
    ("selfcheck_held_out_psnr_db", "Held-out Slices", "{:.1f} dB"),
    ("sample_residual", "Sample Residual", "{:.2e}"),
    ("stencil_subspaces", "Stencil Subspaces", "{}"),
    ("subspaces_covered", "Covered Subspaces", "{}"),
    ("negative_fraction", "Negative Values", "{:.2%}"),
    ("value_max", "Max Value", "{:.4g}"),
)


def draw_brdf_slices(layout, context):
    mat = context_material(context)
    if mat is None:
        layout.label(text="No active material")
        layout.operator("import_scene.brdf_slices", icon='IMPORT')
        return
    if not storage.has_data(mat):
        layout.label(text="Not a BRDF Slices material")
        layout.operator("import_scene.brdf_slices", icon='IMPORT')
        return
    s = settings(mat)
    box = layout.box()
    try:
        lines = pipeline.measurement_summary(mat)
    except Exception as error:  # damaged stored data: show it, do not break the UI
        lines = [f"Stored data unreadable: {error}"]
    for line in lines:
        box.label(text=line)
    if s.source_kind == 'MEASUREMENT' and s.anisotropy >= 0:
        box.label(text=f"Anisotropy score {s.anisotropy:.3f}")

    if s.source_kind == 'MEASUREMENT':
        col = layout.column()
        col.use_property_split = True
        col.prop(s, "method")
        group = getattr(s.params, s.method, None)
        for spec in methods.parameter_specs(s.method) if group is not None else []:
            col.prop(group, spec.name)
        layout.operator("brdf_slices.reconstruct", icon='FILE_REFRESH').material = mat.name
    row = layout.row(align=True)
    row.operator("brdf_slices.bake_lut", icon='TEXTURE').material = mat.name
    row.operator("brdf_slices.create_material", icon='MATERIAL').material = mat.name
    layout.operator("brdf_slices.render_preview", icon='RENDER_STILL').material = mat.name
    draw_lighting(layout, mat)

    figures = s.quality_figures()
    if figures:
        box = layout.box()
        box.label(text="Quality", icon='INFO')
        grid = box.grid_flow(columns=2, even_columns=True)
        for key, label, fmt in _QUALITY_LABELS:
            if key in figures:
                grid.label(text=label)
                grid.label(text=fmt.format(figures[key]))
        if figures.get("selfcheck_note"):
            box.label(text=figures["selfcheck_note"])
    if s.lut_image is not None:
        layout.label(text=f"LUT: {s.lut_image.name}", icon='IMAGE_DATA')
    if s.preview_image is not None:
        s.preview_image.preview_ensure()
        layout.template_icon(icon_value=s.preview_image.preview.icon_id, scale=8.0)


def draw_lighting(layout, mat):
    """Where the material's light comes from, and the node group's shadow support (issue 11)."""
    from ..shading import material as shading_material
    from ..shading import nodes
    if mat.node_tree is None or "BRDF Slices" not in mat.node_tree.nodes:
        return
    if not shading_material.uses_scene_lighting(mat):
        layout.label(text="Lighting: fixed (preview suns / environment)", icon='LIGHT_SUN')
        return
    layout.label(text="Lighting: the scene's lights and world", icon='WORLD')
    if mat.get("brdf_slices_shader", "nodes") == "nodes" and not nodes.has_raycast():
        box = layout.box()
        box.label(text="No shadows: the node group needs Blender 5.1+", icon='ERROR')
        box.label(text="(Raycast node). Use the OSL shader for shadows.")
    import bpy
    from ..shading import sync
    if bpy.context.scene is not None and sync.render_advice(bpy.context.scene, [mat]):
        box = layout.box()
        box.label(text="EEVEE Filter Size 0: the noise never averages out", icon='ERROR')
        box.label(text="Set Render > Film > Filter Size above 0 (e.g. 0.01 px).")


class BRDFSLICES_PT_material(Panel):
    bl_label = "BRDF Slices"
    bl_idname = "BRDFSLICES_PT_material"
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return context.material is not None or context.object is not None

    def draw(self, context):
        draw_brdf_slices(self.layout, context)


class BRDFSLICES_PT_node_editor(Panel):
    bl_label = "BRDF Slices"
    bl_idname = "BRDFSLICES_PT_node_editor"
    bl_space_type = 'NODE_EDITOR'
    bl_region_type = 'UI'
    bl_category = "BRDF Slices"

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return space is not None and getattr(space, "tree_type", "") == 'ShaderNodeTree'

    def draw(self, context):
        draw_brdf_slices(self.layout, context)


CLASSES = (BRDFSLICES_PT_material, BRDFSLICES_PT_node_editor)
