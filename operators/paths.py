"""Where the extension writes its files (baked LUTs, previews).

As an extension: ``bpy.utils.extension_path_user(__package__, path=...)``, i.e.
``<user resources>/extensions/.user/<repo>/brdf_slices/<sub>``.  That call raises ValueError
when the package is not loaded as an extension (``./brdfslices`` through the bpy module, or
an add-on folder); the documented fallback is then, in this order:

1. ``$BRDF_SLICES_USER_DIR/<sub>`` when that environment variable is set;
2. Blender's user data folder: ``bpy.utils.user_resource('DATAFILES', path="brdf_slices/<sub>")``.

Both follow ``BLENDER_USER_RESOURCES``, so tests keep Blender's writes out of the home folder.
The LUT folder set in the preferences overrides both for lookup textures.
"""

import os

from . import ADDON_PACKAGE

ENV_VARIABLE = "BRDF_SLICES_USER_DIR"


def user_dir(sub=""):
    """The user folder ``sub`` of this extension, created when missing."""
    import bpy
    try:
        path = bpy.utils.extension_path_user(ADDON_PACKAGE, path=sub, create=True)
        if path:
            return path
    except ValueError:
        pass  # not loaded as an extension
    if os.environ.get(ENV_VARIABLE):
        path = os.path.join(os.environ[ENV_VARIABLE], sub)
    else:
        path = bpy.utils.user_resource('DATAFILES', path=os.path.join("brdf_slices", sub))
    os.makedirs(path, exist_ok=True)
    return path


def lut_dir(context=None):
    """Folder for baked lookup textures: the preferences' LUT folder, else ``user_dir("luts")``."""
    import bpy
    from . import prefs
    folder = prefs.get(context).lut_folder
    if folder:
        folder = bpy.path.abspath(folder)
        os.makedirs(folder, exist_ok=True)
        return folder
    return user_dir("luts")


def preview_dir():
    return user_dir("previews")
