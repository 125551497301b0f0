"""Extension preferences: default method, LUT folder, default environment map (issue 3, UI).

:func:`get` returns the preferences, or an object with the same defaults when the package runs
without being enabled as an add-on (``./brdfslices`` through the bpy module).
"""

import os

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy.types import AddonPreferences

from . import ADDON_PACKAGE, methods

ENV_FILE = "FILE"
_ENV_CACHE = []
_METHOD_CACHE = []


def studio_light_names():
    """Names of Blender's bundled world HDRIs (``datafiles/studiolights/world``), e.g. ``forest``."""
    folder = bpy.utils.system_resource('DATAFILES', path=os.path.join("studiolights", "world"))
    if not folder or not os.path.isdir(folder):
        return []
    return sorted(os.path.splitext(f)[0] for f in os.listdir(folder) if f.lower().endswith((".exr", ".hdr")))


def studio_light_path(name):
    """File of the bundled world HDRI ``name`` or None."""
    folder = bpy.utils.system_resource('DATAFILES', path=os.path.join("studiolights", "world"))
    for ext in (".exr", ".hdr"):
        path = os.path.join(folder or "", name + ext)
        if os.path.isfile(path):
            return path
    return None


def _environment_items(self, context):
    items = [(n, n.title(), f"Blender's bundled studio light '{n}'", "WORLD", i)
             for i, n in enumerate(studio_light_names())]
    items.append((ENV_FILE, "File", "An HDR or EXR environment map file", "FILE_IMAGE", len(items)))
    _ENV_CACHE[:] = items
    return _ENV_CACHE


def _env_index(self):
    names = [i[0] for i in _environment_items(self, None)]
    value = self.environment_name
    return names.index(value) if value in names else 0


def _env_set(self, index):
    self.environment_name = _environment_items(self, None)[index][0]


def _method_items(self, context):
    _METHOD_CACHE[:] = [(n, n.replace("_", " ").title(), "", "NONE", i)
                        for i, n in enumerate(methods.method_names())]
    return _METHOD_CACHE


def _method_get(self):
    names = methods.method_names()
    value = self.default_method_name or methods.default_method()
    return names.index(value) if value in names else names.index(methods.default_method())


def _method_set(self, index):
    self.default_method_name = methods.method_names()[index]


class BRDFSLICES_AP_preferences(AddonPreferences):
    bl_idname = ADDON_PACKAGE

    # the enums below store their choice by name in these (enum indices change with the lists)
    default_method_name: StringProperty(options={'HIDDEN'})
    environment_name: StringProperty(default="forest", options={'HIDDEN'})
    default_method: EnumProperty(name="Default Method", items=_method_items, get=_method_get, set=_method_set,
                                 description="Reconstruction method of newly imported measurements")
    lut_folder: StringProperty(name="LUT Folder", subtype='DIR_PATH',
                               description="Where baked lookup textures are written "
                               "(empty: the extension's user folder)")
    environment: EnumProperty(name="Environment", items=_environment_items, get=_env_index, set=_env_set,
                              description="Default environment map of the preview")
    environment_file: StringProperty(name="Environment File", subtype='FILE_PATH',
                                     description="HDR/EXR environment map used when Environment is 'File'")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "default_method")
        layout.prop(self, "lut_folder")
        layout.prop(self, "environment")
        if self.environment == ENV_FILE:
            layout.prop(self, "environment_file")


class Defaults:
    """What :func:`get` returns when the add-on is not enabled (same fields as the preferences)."""

    default_method = property(lambda self: methods.default_method())
    lut_folder = ""
    environment = "forest"
    environment_file = ""


def get(context=None):
    """The add-on preferences, or :class:`Defaults` when the add-on is not enabled."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_PACKAGE)
    return addon.preferences if addon is not None and addon.preferences is not None else Defaults()


def environment_spec(context=None):
    """The default environment for previews: a file path, or a bundled studio-light name."""
    p = get(context)
    if p.environment == ENV_FILE:
        return bpy.path.abspath(p.environment_file) if p.environment_file else None
    return p.environment
