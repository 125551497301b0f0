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

__all__ = ["OSL_PATH", "OSL_ENV_LIGHTS", "OSL_WORLD_SAMPLES", "script_text",
           "add_script_node", "set_environment", "write_light_list", "light_set_digest", "rows_up",
           "scene_light_table", "env_region_table", "env_pool_tables", "set_scene_lights", "clear_scene_lights"]

OSL_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "brdf_lut.osl")
OSL_ENV_LIGHTS = 256
"""Median-cut lights of the OSL environment integral at its default quality."""
OSL_WORLD_SAMPLES = 4
"""World directions the OSL shader traces per shading sample (stratified over the energy pool)."""
_TEXT = "brdf_lut.osl"
_KINDS = {"SUN": 0.0, "POINT": 1.0, "SPOT": 2.0, "AREA": 3.0}
_POOLS = {}
"""map digest -> (pool, L/p map, N): the last few worlds' energy pools (:func:`env_pool_tables`)."""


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


def _assign_script(node):
    """Give the script node the shader text: Blender's bundled modules exposed first (``oslquery``,
    or the node gets no sockets) and Cycles as the context scene's engine while it compiles (facts §7)."""
    import bpy
    from .scene import expose_bundled_modules
    expose_bundled_modules()
    scene = bpy.context.scene
    engine = scene.render.engine
    scene.render.engine = "CYCLES"
    try:
        node.script = script_text()
    finally:
        scene.render.engine = engine


def add_script_node(tree, lut_image):
    """A Script node running the shader on LUT ``lut_image``, its grid inputs set."""
    node = tree.nodes.new("ShaderNodeScript")
    node.mode = "INTERNAL"
    _assign_script(node)
    if "Lut" not in node.inputs:
        raise BRDFSlicesError("the OSL script node got no sockets (OSL is unavailable in this Blender)")
    return set_lut(node, lut_image)


def set_lut(node, lut_image):
    """Point the script node at LUT ``lut_image``: its file and grid inputs."""
    from . import nodes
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
    from ..core.formats.exr import write_exr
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


# --- the scene's lighting (issue 11, docs/scene-rendering.md) -------------------------------------

def _write_table(path, rows, layout):
    """Write a small float table EXR: ``rows`` (R, K, 3) or (R, K, 4) (RGBA), row 0 on top."""
    from ..core.formats.exr import write_exr
    rows = np.asarray(rows, dtype=np.float32)
    write_exr(path, {c: rows[..., i] for i, c in enumerate("RGBA"[:rows.shape[-1]])}, {"brdfSlices.layout": layout})
    return path


def scene_light_table(lights):
    """The light table of :class:`.lights.SceneLight` s: (8, K, 3), one column per light.

    Rows: (kind 0 sun/1 point/2 spot/3 area, radius, shadow), colour (Blender's units, facts §7),
    position, direction the light points along, (cos of the spot's half angle, 1/(smoothstep
    width), 0) or the area's (size x, size y, ellipse), the area's axis x, axis y, its spread
    terms (tan a, normalisation, 0) (:func:`.lights.spread_terms`).
    """
    from .lights import spread_terms
    columns = []
    for light in lights:
        if light.kind not in _KINDS:
            raise BRDFSlicesError(f"light {light.name!r}: the OSL shader cannot follow a {light.kind} light")
        row4 = (0.0, 0.0, 0.0)
        if light.kind == "SPOT":
            cos_half = float(np.cos(0.5 * light.spot_size))
            width = (1.0 - cos_half) * float(light.spot_blend)
            row4 = (cos_half, 1.0 / width if width > 1e-9 else 1e9, 0.0)
        elif light.kind == "AREA":
            row4 = (light.size_x, light.size_y, 1.0 if light.shape in ("DISK", "ELLIPSE") else 0.0)
        columns.append([(_KINDS[light.kind], float(light.radius), float(getattr(light, "shadow", True))),
                        tuple(light.color), tuple(light.position), tuple(light.direction), row4,
                        tuple(light.axis_x), tuple(light.axis_y), spread_terms(light.spread) + (0.0,)])
    return np.asarray(columns, dtype=np.float64).reshape(-1, 8, 3).transpose(1, 0, 2)


def env_region_table(world):
    """The region table (2, K, 3) of a world given as ``(directions, colours)`` of a median cut:
    row 0 the direction, row 1 L·ΔΩ (fixed points; black ones left out)."""
    try:
        directions, colours = (np.asarray(a, dtype=np.float64).reshape(-1, 3) for a in world)
    except (TypeError, ValueError):
        raise BRDFSlicesError("the world must be an EnvironmentMap or (directions, colours) of a median cut") from None
    if directions.shape != colours.shape:
        raise BRDFSlicesError(f"world directions {directions.shape} and colours {colours.shape} differ in shape")
    keep = np.any(colours > 0, axis=1)
    return np.stack([directions[keep], colours[keep]])


def env_pool_tables(env):
    """The energy pool of a captured world for the shader: ``(pool (rows, width, 4), map of L/p
    (H, W, 3), N)``, the node group's pool (:func:`.nodes.world_pool`), so both shaders draw world
    directions in proportion to their energy; cached by the map's content (the sync calls this
    on every change in the viewport)."""
    from . import nodes
    key = light_set_digest(env.pixels, np.zeros(0))
    if key not in _POOLS:
        table, density = nodes.world_pool(env)
        if len(_POOLS) >= 8:
            _POOLS.pop(next(iter(_POOLS)))
        _POOLS[key] = (nodes.pool_layout(table), env.pixels.astype(np.float64) / density[..., None], len(table))
    return _POOLS[key]


def _table_file(folder, stem, table, layout):
    """The table's EXR in ``folder``, named by its content and written only if it is not there yet."""
    digest = light_set_digest(table, np.zeros(0))
    path = os.path.join(folder, f"{stem}-{digest}.exr")
    if not os.path.isfile(path):
        _write_table(path, table, layout)
    return path


def set_scene_lights(node, lights, world, folder=None, samples=OSL_WORLD_SAMPLES):
    """Point the script node at the scene's ``lights`` (:class:`.lights.SceneLight` list) and
    ``world`` (a captured :class:`core.envmap.EnvironmentMap`, drawn by :func:`env_pool_tables`;
    ``(directions, colours)`` of a median cut, fixed points; None: no world), with shadows.

    Content-hashed table EXRs (OSL caches textures by file name for the process's life) are
    written into ``folder`` (default: beside the LUT); nothing is rewritten when nothing
    changed.  The preview's fixed lighting (suns, light list) is left to the caller.
    Returns the files the node reads.
    """
    _ensure_sockets(node)
    folder = os.path.abspath(folder or os.path.dirname(node.inputs["Lut"].default_value))
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the folder for the OSL light tables {folder} does not exist")
    _set(node, "RowsUp", rows_up())
    files = []
    table = scene_light_table(lights)
    if table.shape[1]:
        path = _table_file(folder, "scene-lights", table, "scene-lights/2")
        files.append(path)
        _set(node, "SceneLights", path)
    else:
        _set(node, "SceneLights", "")
    _set(node, "SceneLightCount", table.shape[1])
    from ..core.envmap import EnvironmentMap
    pool_path = map_path = regions_path = ""
    pool_size = region_count = 0
    pool_width = 512
    if isinstance(world, EnvironmentMap):
        pool, ratio, pool_size = env_pool_tables(world)
        pool_width = pool.shape[1]
        pool_path = _table_file(folder, "world-pool", pool, "world-pool/1")
        map_path = _table_file(folder, f"{safe_filename(world.name, 'world')}-energy", ratio, "lat-long-over-p/1")
        files += [pool_path, map_path]
    elif world is not None:
        regions = env_region_table(world)
        region_count = regions.shape[1]
        if region_count:
            regions_path = _table_file(folder, "world-regions", regions, "world-regions/1")
            files.append(regions_path)
    for name, value in (("EnvPool", pool_path), ("EnvPoolSize", pool_size), ("EnvPoolWidth", pool_width),
                        ("EnvMap", map_path), ("EnvRegions", regions_path), ("EnvRegionCount", region_count),
                        ("EnvSamples", int(samples))):
        _set(node, name, value)
    return files


def _ensure_sockets(node):
    """Give a script node made by an older version of the shader the current inputs (the text
    is refreshed and reassigned with Cycles as the context engine, as in :func:`add_script_node`)."""
    if "EnvPool" in node.inputs and "RowsUp" in node.inputs:
        return
    _assign_script(node)
    if "EnvPool" not in node.inputs:
        raise BRDFSlicesError("the OSL script node did not get the scene-lighting inputs (OSL is unavailable)")


def clear_scene_lights(node):
    """Switch the scene's lighting off on the script node (the preview's lighting stays)."""
    if "SceneLights" not in node.inputs:
        return
    for name, value in (("SceneLights", ""), ("SceneLightCount", 0), ("EnvRegions", ""), ("EnvRegionCount", 0),
                        ("EnvMap", ""), ("EnvPool", ""), ("EnvPoolSize", 0)):
        if name in node.inputs:  # (a node of an older shader lacks the newest inputs)
            _set(node, name, value)


def _set(node, name, value):
    """Write an input only when it differs (a write re-syncs Cycles' shaders)."""
    sock = node.inputs[name]
    if sock.default_value != value:
        sock.default_value = value
