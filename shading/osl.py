"""The OSL shader (``brdf_lut.osl``): the tabulated BRDF evaluated in Cycles OSL (CPU).

The script is stored in the .blend as an internal text (``brdf_lut.osl``) so a saved file
does not depend on where the extension is installed.  Pitfalls handled here (facts §7):
Blender's bundled modules are exposed first (``oslquery``, or the node gets no sockets), the
context scene's engine is Cycles while the script is assigned, and texture paths are absolute.
The scene must render with ``scene.cycles.shading_system = True`` (done by the preview).
bpy is imported inside the functions only.
"""

import os

import numpy as np

from ..core.errors import BRDFSlicesError
from ..core.names import safe_filename

__all__ = ["OSL_PATH", "OSL_ENV_LIGHTS", "script_text", "add_script_node", "set_environment",
           "write_light_list", "light_set_digest", "rows_up"]

OSL_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "brdf_lut.osl")
OSL_ENV_LIGHTS = 256
"""Median-cut lights of the OSL environment integral at its default quality."""
_TEXT = "brdf_lut.osl"


def script_text():
    """The internal text holding the shader (created, or refreshed from the package file)."""
    import bpy
    with open(OSL_PATH, encoding="utf-8") as fh:
        source = fh.read()
    text = bpy.data.texts.get(_TEXT) or bpy.data.texts.new(_TEXT)
    if text.as_string() != source:
        text.from_string(source)
    return text


def rows_up():
    """1 where OSL ``texture()`` counts t from the bottom row of the file, else 0.

    Measured (probe shaders reading single texels of a known EXR): Blender 4.5 and 5.0 read
    file row 0 at t = 0 (OIIO's top-down convention), 5.2 and 5.3 the last row (bottom-up, as
    Blender's own images); s and the bilinear filter are unchanged.  5.1 (not measured) is taken
    to be as 5.2.
    """
    import bpy
    return int(tuple(bpy.app.version) >= (5, 1, 0))


def add_script_node(tree, lut_image):
    """A Script node running the shader on LUT ``lut_image``, its grid inputs set."""
    import bpy
    from . import nodes
    from .scene import expose_bundled_modules
    expose_bundled_modules()
    node = tree.nodes.new("ShaderNodeScript")
    node.mode = "INTERNAL"
    scene = bpy.context.scene
    engine = scene.render.engine
    scene.render.engine = "CYCLES"
    try:
        node.script = script_text()
    finally:
        scene.render.engine = engine
    if "Lut" not in node.inputs:
        raise BRDFSlicesError("the OSL script node got no sockets (OSL is unavailable in this Blender)")
    lay = nodes.lut_layout(lut_image)
    node.inputs["Lut"].default_value = nodes._abspath(lut_image)
    node.inputs["ThetaCount"].default_value = len(lay["theta"])
    node.inputs["ThetaStart"].default_value = lay["theta"][0]
    node.inputs["ThetaStep"].default_value = lay["theta"][1] - lay["theta"][0]
    node.inputs["PhiCount"].default_value = lay["phi_count"]
    node.inputs["Pad"].default_value = lay["pad"]
    node.inputs["RowsUp"].default_value = rows_up()
    return node


def light_set_digest(directions, colours):
    """A short hash of a light set (names files and node groups after their content)."""
    import hashlib
    data = np.ascontiguousarray(directions, dtype=np.float64).tobytes() + np.ascontiguousarray(
        colours, dtype=np.float64).tobytes()
    return hashlib.sha256(data).hexdigest()[:10]


def write_light_list(path, directions, colours):
    """Write a light list EXR: width K, row 0 directions (R, G, B = x, y, z), row 1 colours."""
    from ..core.exr import write_exr
    pixels = np.stack([np.asarray(directions, dtype=np.float32), np.asarray(colours, dtype=np.float32)])
    write_exr(path, {c: pixels[..., i] for i, c in enumerate("RGB")}, {"brdfSlices.layout": "light-list/1"})
    return path


def set_environment(node, lut_image, env, n_lights=None, strength=1.0, folder=None):
    """Point the script node at a light list of ``env`` (median cut), or switch it off (None)."""
    from ..core.envmap import median_cut
    node.inputs["RowsUp"].default_value = rows_up()  # a file saved in another Blender
    if env is None:
        node.inputs["LightCount"].default_value = 0
        node.inputs["Lights"].default_value = ""
        return
    n_lights = int(n_lights or OSL_ENV_LIGHTS)
    folder = os.path.abspath(folder or os.path.dirname(node.inputs["Lut"].default_value))
    directions, colours = median_cut(env, n_lights)
    # the content hash is in the name: OSL caches textures by file name for the process's life
    digest = light_set_digest(directions, colours)
    path = os.path.join(folder, f"{safe_filename(env.name, 'env')}-{digest}_lights{len(directions)}.exr")
    write_light_list(path, directions, colours)
    node.inputs["Lights"].default_value = path
    node.inputs["LightCount"].default_value = len(directions)
    node.inputs["LightStrength"].default_value = float(strength)
