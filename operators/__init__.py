"""The Blender side of BRDF Slices: operators, panel, preferences, stored data, CLI handler.

Nothing here imports ``bpy`` at module level: ``cli.py`` imports ``operators.commands`` to build
its parser in plain Python.  The submodules that define Blender classes are imported inside
:func:`register`.

Registration (issue 3): one tuple of classes (:func:`classes`) registered in order and
unregistered in reverse; no ``sys.path`` or ``sys.modules`` changes; the package name comes from
``__package__`` (:data:`ADDON_PACKAGE`).
"""

ADDON_PACKAGE = __package__.rpartition(".")[0]
"""The extension's module name: ``bl_ext.<repo>.brdf_slices`` as an extension, ``brdf_slices``
as a plain package.  Used as the preferences ``bl_idname`` and for user data folders."""


def classes():
    """The registered classes, in registration order (property groups before their users)."""
    from . import bake, importer, library, material, panel, prefs, preview, props, reconstruct
    return (
        *props.CLASSES,
        prefs.BRDFSLICES_AP_preferences,
        importer.IMPORT_SCENE_OT_brdf_slices,
        importer.BRDFSLICES_FH_import,
        reconstruct.BRDF_SLICES_OT_reconstruct,
        bake.BRDF_SLICES_OT_bake_lut,
        material.BRDF_SLICES_OT_create_material,
        preview.BRDF_SLICES_OT_render_preview,
        library.operator_class(),
        *panel.CLASSES,
    )


def register():
    import bpy
    from ..shading import sync
    from . import cli_handler, importer, library, props
    props.build_parameter_groups()
    try:
        for cls in classes():
            bpy.utils.register_class(cls)
        props.attach()
        importer.add_menu()
        library.add_menu()
        cli_handler.register()
        sync.register()
    except Exception:
        unregister()  # a failed enable leaves nothing registered
        raise


def unregister():
    import bpy
    from ..shading import sync
    from . import cli_handler, importer, library, props
    sync.unregister()
    cli_handler.unregister()
    library.remove_menu()
    importer.remove_menu()
    props.detach()
    for cls in reversed(classes()):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)


def is_registered():
    """Whether BRDF Slices (this package or the enabled extension) is registered in this Blender."""
    import bpy
    from . import props
    return hasattr(bpy.types.Material, props.ATTRIBUTE)
