"""The reconstruction methods as the Blender side sees them (no bpy here).

``core.reconstruct.METHODS`` maps a method name to its module; a module's ``PARAMETERS`` maps
a parameter name to ``(default, description)``.  This module turns that into
:class:`ParameterSpec` records the property groups and the CLI are built from, so a method
added to the core appears in the panel, the operator and ``material --param`` by itself.
"""

from dataclasses import dataclass

__all__ = ["ParameterSpec", "method_names", "default_method", "parameter_specs", "coerce_parameters"]


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a method: ``kind`` is ``"float"``, ``"int"``, ``"bool"`` or ``"str"``."""

    name: str
    default: object
    description: str
    kind: str


def _registry():
    from ..core import reconstruct
    return reconstruct


def method_names():
    """Names of the reconstruction methods, in the core's order."""
    return list(_registry().METHODS)


def default_method():
    """The core's default method name."""
    return _registry().DEFAULT_METHOD


def _kind(value):
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    return "str"


def parameter_specs(method):
    """The :class:`ParameterSpec` list of ``method`` (empty for a method without parameters)."""
    module = _registry().METHODS[method]
    specs = []
    for name, entry in getattr(module, "PARAMETERS", {}).items():
        default, description = (entry if isinstance(entry, tuple) else (entry, ""))[:2]
        specs.append(ParameterSpec(str(name), default, str(description), _kind(default)))
    return specs


def coerce_parameters(method, values):
    """``values`` (name -> value or string, e.g. from ``--param k=v``) checked against the
    method's parameters and converted (``core.reconstruct.method_parameters``); raises
    BRDFSlicesError naming the unknown or bad parameter."""
    full = _registry().method_parameters(method, values)
    return {name: full[name] for name in values}
