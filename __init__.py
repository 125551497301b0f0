"""BRDF Slices: slice-measured anisotropic BRDFs, as a Blender extension and a numpy library.

This file is the extension's entry point (Blender imports the package as
``bl_ext.<repository>.brdf_slices`` and calls :func:`register`).  It imports nothing from
Blender at module level, so ``import brdf_slices.core`` works in plain Python; everything that
needs ``bpy`` lives in ``operators/`` and ``shading/`` and is imported inside :func:`register`.
"""


def register():
    """Register the extension's classes, menus and command-line handler (Blender calls this)."""
    from . import operators
    operators.register()


def unregister():
    """Undo :func:`register` in reverse order (Blender calls this on disable)."""
    from . import operators
    operators.unregister()
