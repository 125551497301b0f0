"""Property groups persisted in the .blend: ``Material.brdf_slices``.

What a material remembers (issue 3, "persist in the .blend"): where it came from, the chosen
reconstruction method and each method's parameters, the quality figures of the last
reconstruction, the anisotropy score, and its lookup-texture and preview images.  The
measurement itself is stored next to it by :mod:`.storage` (plain numbers in an ID property).

Methods come from ``core.reconstruct.METHODS`` at registration: one property group per method
holds its parameters (:func:`build_parameter_groups`), so a method added to the core gets its
settings in the panel without changes here.  The method is stored as a string (not an enum
index), so files keep their method when the list of methods changes.
"""

import json

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)
from bpy.types import PropertyGroup

from . import methods

ATTRIBUTE = "brdf_slices"
"""Name of the pointer property on ``bpy.types.Material``."""

SOURCE_KINDS = (
    ("MEASUREMENT", "Slice Measurement", "Measured slices, reconstructed into a full BRDF"),
    ("BRDF", "Tabulated BRDF", "A full tabulated BRDF, used as it is"),
)

_ENUM_CACHE = []  # Blender needs Python to keep dynamic enum strings alive


def method_items(self=None, context=None):
    """Enum items of the reconstruction methods (identifier, label, description, icon, number)."""
    items = []
    for i, name in enumerate(methods.method_names()):
        module_doc = (methods._registry().METHODS[name].__doc__ or "").strip().splitlines()
        items.append((name, name.replace("_", " ").title(), module_doc[0] if module_doc else name, "NONE", i))
    if items != _ENUM_CACHE[:]:
        _ENUM_CACHE[:] = items
    return _ENUM_CACHE


def _method_index(name):
    names = methods.method_names()
    return names.index(name) if name in names else names.index(methods.default_method())


def _get_method(self):
    return _method_index(self.method_name or methods.default_method())


def _set_method(self, value):
    self.method_name = methods.method_names()[value]


def _property_for(spec):
    if spec.kind == "bool":
        return BoolProperty(name=spec.name.replace("_", " ").title(), description=spec.description,
                            default=spec.default)
    if spec.kind == "int":
        return IntProperty(name=spec.name.replace("_", " ").title(), description=spec.description,
                           default=spec.default)
    if spec.kind == "float":
        return FloatProperty(name=spec.name.replace("_", " ").title(), description=spec.description,
                             default=spec.default, precision=3)
    return StringProperty(name=spec.name.replace("_", " ").title(), description=spec.description,
                          default=str(spec.default))


class BRDFSLICES_PG_material(PropertyGroup):
    """Per-material settings and results of BRDF Slices."""

    source_path: StringProperty(name="Source File", subtype='FILE_PATH',
                                description="The measurement or BRDF file this material was imported from")
    source_kind: EnumProperty(name="Source Kind", items=SOURCE_KINDS, default='MEASUREMENT')
    method_name: StringProperty(name="Method Name", description="Reconstruction method (stored by name)")
    method: EnumProperty(name="Method", description="Reconstruction method", items=method_items,
                         get=_get_method, set=_set_method)
    # params: PointerProperty(type=<built at registration>), see build_parameter_groups()
    quality: StringProperty(name="Quality", description="Quality figures of the last reconstruction (JSON)")
    anisotropy: FloatProperty(name="Anisotropy", description="Anisotropy score of the measurement "
                              "(median variation of its axial slices; 0 = isotropic)", default=-1.0)
    result_key: StringProperty(name="Result Key", description="Hash of measurement, method and parameters "
                               "of the BRDF the lookup texture was baked from")
    environment: StringProperty(name="Environment", description="Environment map lighting the shader "
                                "(file or bundled studio-light name; empty: none)")
    lut_image: PointerProperty(name="Lookup Texture", type=bpy.types.Image)
    preview_image: PointerProperty(name="Preview", type=bpy.types.Image)

    def parameters(self, method=None):
        """The parameter values of ``method`` (default: the chosen one) as a plain dict."""
        method = method or self.method
        group = getattr(self.params, method, None)
        if group is None:
            return {}
        # Blender keeps FloatProperty in single precision: 7 significant digits give back the
        # decimal that was set (0.05, not 0.0500000007)
        return {spec.name: (float(f"{getattr(group, spec.name):.7g}") if spec.kind == "float"
                            else getattr(group, spec.name)) for spec in methods.parameter_specs(method)}

    def set_parameters(self, method, values):
        group = getattr(self.params, method)
        for name, value in methods.coerce_parameters(method, values).items():
            setattr(group, name, value)

    def quality_figures(self):
        """The stored quality report as a dict (empty when there is none)."""
        try:
            return json.loads(self.quality) if self.quality else {}
        except ValueError:
            return {}


_GROUPS = {}  # built once per process: re-enabling registers the same classes again
CLASSES = []  # the parameter groups, their container, then BRDFSLICES_PG_material


def build_parameter_groups():
    """Create one PropertyGroup per method from its ``PARAMETERS`` and the container holding them."""
    if CLASSES:
        return
    annotations = {}
    for name in methods.method_names():
        cls = type(f"BRDFSLICES_PG_params_{name}", (PropertyGroup,), {
            "__annotations__": {s.name: _property_for(s) for s in methods.parameter_specs(name)},
            "__doc__": f"Parameters of the {name} reconstruction method",
        })
        _GROUPS[name] = cls
        annotations[name] = PointerProperty(type=cls)
    container = type("BRDFSLICES_PG_params", (PropertyGroup,), {
        "__annotations__": annotations, "__doc__": "Parameters of every reconstruction method"})
    BRDFSLICES_PG_material.__annotations__["params"] = PointerProperty(type=container)
    CLASSES.extend([*_GROUPS.values(), container, BRDFSLICES_PG_material])


def attach():
    setattr(bpy.types.Material, ATTRIBUTE, PointerProperty(type=BRDFSLICES_PG_material))


def detach():
    if hasattr(bpy.types.Material, ATTRIBUTE):
        delattr(bpy.types.Material, ATTRIBUTE)


def settings(material):
    """``material.brdf_slices`` (the classes must be registered)."""
    return getattr(material, ATTRIBUTE)
