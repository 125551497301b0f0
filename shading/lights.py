"""The scene's lighting as data: every Light object, and the World as a lat-long map (issue 11).

:func:`scene_lights` lists the visible Light objects in Blender's units (facts §7): a sun's
colour is its irradiance (W/m²), a point or spot light's its intensity P/(4π) (W/sr), an area
light's its radiance P/(π·A) (W/(m²·sr)); colour × temperature colour × 2^exposure count.

:func:`capture_world` renders the World alone (whatever its node tree: Environment Texture with
Mapping, Sky, plain colour, mixes) into a small lat-long map with a panoramic equirectangular
camera in a temporary scene that is always removed, oriented like Blender's Environment Texture
(facts §7, :mod:`core.envmap`).  The map is cached by a hash of the world's content
(:func:`world_key`), so a render is needed only after the world changed; :func:`world_lights`
is its median cut (:func:`core.envmap.median_cut`).  bpy is imported inside the functions only.
"""

import hashlib
import math
import os
import shutil
import tempfile
from dataclasses import dataclass

import numpy as np

from ..core.errors import BRDFSlicesError

__all__ = ["SceneLight", "KINDS", "CAPTURE_WIDTH", "scene_lights", "spread_terms", "node_tree_factor", "world_key",
           "cached_world", "capture_world", "world_map", "world_lights", "capture_width"]

KINDS = ("SUN", "POINT", "SPOT", "AREA")
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")
CAPTURE_WIDTH = 256
"""Least width of the captured world map (lat-long, width × width/2 pixels); a world with an
Environment Texture is captured at that image's width (up to MAX_CAPTURE_WIDTH), so every
texel is sampled at its centre and a Closest map is reproduced exactly."""
MAX_CAPTURE_WIDTH = 2048


@dataclass(frozen=True)
class SceneLight:
    """One Light object in world space, in Blender's units (module docstring)."""

    name: str
    kind: str
    color: tuple
    position: tuple
    direction: tuple
    radius: float
    spot_size: float = 0.0
    spot_blend: float = 0.0
    shape: str = ""
    size_x: float = 0.0
    size_y: float = 0.0
    axis_x: tuple = (1, 0, 0)
    axis_y: tuple = (0, 1, 0)
    shadow: bool = True
    spread: float = math.pi


def _render_visible_objects(scene, view_layer):
    """Objects of ``scene`` that render in ``view_layer``: not hidden for render, in a collection
    that is neither excluded from the view layer nor hidden for render."""
    seen, out = set(), []

    def walk(collection, layer_collection):
        if collection.hide_render or (layer_collection is not None and layer_collection.exclude):
            return
        for obj in collection.objects:
            if obj.name not in seen:
                seen.add(obj.name)
                if not obj.hide_render:
                    out.append(obj)
        layers = {lc.collection.name: lc for lc in layer_collection.children} if layer_collection else {}
        for child in collection.children:
            walk(child, layers.get(child.name))

    walk(scene.collection, view_layer.layer_collection if view_layer is not None else None)
    return out


MIN_SPREAD = math.radians(0.5)
"""Area spreads below this (a near-parallel beam) are left out with a warning: sampled uniformly
over the light's area they would be all noise."""


def spread_terms(spread):
    """(tan a, normalisation) of an area light's spread (a = spread/2), Cycles' soft-box grid
    (kernel/light/area.h, scene/light.cpp): radiance × max((tan a − tan θ)·norm, 0) with θ the
    emission direction's angle from the light's axis; norm = 1/(tan a − a) (3/a³ for a ≤ 0.05)
    keeps the light's power.  180° gives (1e30, 1e-30): a factor of 1 in float32."""
    a = 0.5 * float(spread)
    if a >= 0.5 * math.pi - 1e-6:
        return 1e30, 1e-30
    tan_a = math.tan(a)
    return tan_a, (1.0 / (tan_a - a) if a > 0.05 else 3.0 / a ** 3)


def node_tree_factor(name, data):
    """``(rgb factor, warning or None)`` of a light's node tree: Cycles multiplies colour × power
    by what its Light Output receives.  An Emission node with constant Color and Strength
    straight into the Light Output is followed (factor Color × Strength); anything else keeps
    colour × power and names the light in a warning.  Blender 5.x uses a light's node tree
    whenever there is one, 4.5 only with ``use_nodes`` (both checked with Cycles renders)."""
    import bpy
    ones = np.ones(3)
    tree = data.node_tree
    if tree is None or not (tuple(bpy.app.version) >= (5, 0, 0) or getattr(data, "use_nodes", False)):
        return ones, None
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputLight" and not n.mute]
    output = next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)
    links = output.inputs["Surface"].links if output is not None else ()
    emit = links[0].from_node if links and not links[0].is_muted else None
    if (emit is not None and emit.bl_idname == "ShaderNodeEmission" and not emit.mute
            and not emit.inputs["Color"].is_linked and not emit.inputs["Strength"].is_linked):
        colour = np.array(emit.inputs["Color"].default_value[:3], dtype=np.float64)
        return colour * float(emit.inputs["Strength"].default_value), None
    return ones, (f"light {name!r}: its node tree is not followed (only an Emission node of constant Color and "
                  "Strength into the Light Output is); its colour × power is used")


def _light_colour(data):
    rgb = np.array(data.color[:3], dtype=np.float64)
    if getattr(data, "use_temperature", False):
        rgb = rgb * np.array(data.temperature_color[:3], dtype=np.float64)
    return rgb * float(data.energy) * 2.0 ** float(getattr(data, "exposure", 0.0))


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v)
    return tuple(float(x) for x in (v / n if n > 0 else v))


def scene_lights(scene, view_layer=None):
    """Every visible Light object of ``scene``: ``(lights, warnings)``.

    Visible: rendered in ``view_layer`` (default: the scene's first), seen by diffuse or glossy
    rays (Object > Visibility), non-zero power.  A light type or setting the shaders cannot
    follow is named in a warning (light node trees beyond a constant Emission, area spreads
    below MIN_SPREAD); an area light's spread is followed (:func:`spread_terms`)."""
    if view_layer is None and len(scene.view_layers):
        view_layer = scene.view_layers[0]
    if view_layer is not None:
        view_layer.update()  # matrix_world after edits made since the last evaluation
    lights, warnings = [], []
    for obj in _render_visible_objects(scene, view_layer):
        if obj.type != "LIGHT" or obj.data is None:
            continue
        data = obj.data
        if not (getattr(obj, "visible_diffuse", True) or getattr(obj, "visible_glossy", True)):
            continue
        if data.type not in KINDS:
            warnings.append(f"light {obj.name!r}: type {data.type} is not followed by the BRDF Slices shaders")
            continue
        if data.type == "AREA" and getattr(data.cycles, "is_portal", False):
            continue  # a portal guides sampling of the world and emits nothing itself
        factor, warning = node_tree_factor(obj.name, data)
        if warning:
            warnings.append(warning)
        rgb = _light_colour(data) * factor
        if not np.any(rgb > 0):
            continue
        m = np.array(obj.matrix_world, dtype=np.float64)
        position = tuple(float(x) for x in m[:3, 3])
        direction = _unit(-m[:3, 2])
        kw = {}
        if data.type == "SUN":
            radius = 0.5 * float(data.angle)
        elif data.type in ("POINT", "SPOT"):
            radius = float(data.shadow_soft_size)
            rgb = rgb / (4.0 * math.pi)
            if data.type == "SPOT":
                kw = {"spot_size": float(data.spot_size), "spot_blend": float(data.spot_blend)}
        else:
            radius = 0.0
            sx = float(data.size) * float(np.linalg.norm(m[:3, 0]))
            sy = (float(data.size_y) if data.shape in ("RECTANGLE", "ELLIPSE") else float(data.size)) * float(
                np.linalg.norm(m[:3, 1]))
            area = sx * sy * (math.pi / 4.0 if data.shape in ("DISK", "ELLIPSE") else 1.0)
            if area <= 0:
                continue
            rgb = rgb / (math.pi * area) if getattr(data, "normalize", True) else rgb / math.pi
            spread = float(getattr(data, "spread", math.pi))
            if spread < MIN_SPREAD:
                warnings.append(f"light {obj.name!r}: an area spread of {math.degrees(spread):.2f}° (a parallel "
                                "beam) is not followed by the BRDF Slices shaders; the light is left out")
                continue
            kw = {"shape": data.shape, "size_x": sx, "size_y": sy, "axis_x": _unit(m[:3, 0]),
                  "axis_y": _unit(m[:3, 1]), "spread": spread}
        lights.append(SceneLight(name=obj.name, kind=data.type, color=tuple(float(x) for x in rgb),
                                 position=position, direction=direction, radius=radius,
                                 shadow=bool(getattr(data, "use_shadow", True)) and bool(
                                     getattr(obj, "visible_shadow", True)), **kw))
    return lights, warnings


# --- the world ------------------------------------------------------------------------------------

_CACHE = {}
"""world key -> EnvironmentMap or None (black): the captures of this session."""
_CACHE_LIMIT = 16


_UI_PROPERTIES = {"rna_type", "name", "label", "location", "location_absolute", "width", "height", "dimensions",
                  "select", "show_options", "show_preview", "hide", "show_texture", "color", "color_tag",
                  "use_custom_color", "parent", "warning_propagation", "bl_idname", "bl_label", "bl_description",
                  "bl_icon", "bl_static_type", "bl_width_default", "bl_width_min", "bl_width_max",
                  "bl_height_default", "bl_height_min", "bl_height_max"}


def _rna_values(struct, out, seen, depth=0):
    """Append the simple RNA property values of ``struct`` (and of node trees and images it
    points to) to ``out``; the content a world's look depends on."""
    import bpy
    for prop in struct.bl_rna.properties:
        ident = prop.identifier
        if ident in _UI_PROPERTIES:
            continue
        try:
            value = getattr(struct, ident)
        except Exception:  # noqa: BLE001 (some properties cannot be read in some contexts)
            continue
        if prop.type in ("BOOLEAN", "INT", "FLOAT", "STRING", "ENUM"):
            if prop.type in ("INT", "FLOAT", "BOOLEAN") and getattr(prop, "array_length", 0):
                value = tuple(value)
            out.append(f"{ident}={value!r}")
        elif prop.type == "POINTER" and depth < 4 and value is not None:
            if isinstance(value, bpy.types.Image):
                out.append(f"{ident}=image:{value.name}:{bpy.path.abspath(value.filepath)}:{tuple(value.size)}:"
                           f"{value.colorspace_settings.name}:{value.source}")
                if value.packed_file is not None:
                    out.append(f"packed:{value.packed_file.size}")
            elif isinstance(value, bpy.types.NodeTree) and value.name not in seen:
                seen.add(value.name)
                _tree_values(value, out, seen, depth + 1)
            elif isinstance(value, bpy.types.Object):  # e.g. Texture Coordinate > Object
                out.append(f"{ident}=object:{value.name}:{tuple(tuple(r) for r in value.matrix_world)}")


def _tree_values(tree, out, seen, depth=0):
    for node in tree.nodes:
        out.append(f"node:{node.name}:{node.bl_idname}:{node.mute}")
        _rna_values(node, out, seen, depth)
        for sock in node.inputs:
            if sock.is_linked or not hasattr(sock, "default_value"):
                continue
            value = sock.default_value
            try:
                value = tuple(value)
            except TypeError:
                pass
            out.append(f"in:{sock.identifier}={value!r}")
    for link in tree.links:
        out.append(f"link:{link.from_node.name}:{link.from_socket.identifier}>{link.to_node.name}:"
                   f"{link.to_socket.identifier}:{link.is_muted}")


def capture_width(world):
    """The capture width of ``world``: CAPTURE_WIDTH, or the widest Environment Texture image it
    uses (a power of two at most MAX_CAPTURE_WIDTH)."""
    width = CAPTURE_WIDTH
    trees, seen = [world.node_tree] if world is not None and world.node_tree is not None else [], set()
    while trees:
        tree = trees.pop()
        if tree.name in seen:
            continue
        seen.add(tree.name)
        for node in tree.nodes:
            if node.bl_idname == "ShaderNodeTexEnvironment" and node.image is not None:
                width = max(width, int(node.image.size[0]))
            elif getattr(node, "node_tree", None) is not None:
                trees.append(node.node_tree)
    return min(1 << (int(width) - 1).bit_length(), MAX_CAPTURE_WIDTH)


def world_key(world, width=CAPTURE_WIDTH):
    """A hash of everything the captured map of ``world`` depends on (None: no world)."""
    if world is None:
        return None
    out = [f"width={int(width)}", f"color={tuple(world.color)!r}"]
    if world.node_tree is not None:
        _tree_values(world.node_tree, out, {world.node_tree.name})
    if world.animation_data is not None or (world.node_tree is not None and world.node_tree.animation_data):
        out.append("animated")  # a driven or animated world: the frame's values are in the tree already
    return hashlib.sha256("\n".join(out).encode()).hexdigest()[:16]


def cached_world(world, width=None):
    """``(found, map)``: the cached capture of ``world`` in its current state, without rendering."""
    if world is None:
        return True, None
    key = world_key(world, width or capture_width(world))
    if key is None:
        return True, None
    if key in _CACHE:
        return True, _CACHE[key]
    return False, None


def capture_world(scene, width=None):
    """The world of ``scene`` rendered alone as a lat-long :class:`core.envmap.EnvironmentMap`
    (width × width/2, Blender's Environment Texture orientation), or None for no or a black world.

    Cycles renders the world through a panoramic equirectangular camera in a temporary scene
    (removed afterwards, also on failure), one sample at each pixel centre (Blackman-Harris of
    width 0.01, facts §7).  Cached by :func:`world_key`.  Must not run inside a render handler.
    """
    world = scene.world
    found, env = cached_world(world, width)
    if found:
        return env
    width = int(width or capture_width(world))
    env = _render_world(world, width)
    if len(_CACHE) >= _CACHE_LIMIT:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[world_key(world, width)] = env
    return env


def _render_world(world, width):
    import bpy
    from ..core.envmap import EnvironmentMap
    from .scene import render_to_exr
    height = max(width // 2, 1)
    work = tempfile.mkdtemp(prefix="brdfslices-world-")
    tmp_scene = bpy.data.scenes.new("BRDF Slices World Capture")
    cam_data = bpy.data.cameras.new("BRDF Slices World Capture")
    cam = None
    try:
        cam_data.type = "PANO"
        cam_data.panorama_type = "EQUIRECTANGULAR"
        if hasattr(cam_data, "cycles") and hasattr(cam_data.cycles, "panorama_type"):  # Blender < 4.0
            cam_data.cycles.panorama_type = "EQUIRECTANGULAR"
        cam = bpy.data.objects.new("BRDF Slices World Capture", cam_data)
        tmp_scene.collection.objects.link(cam)
        # Cycles' equirectangular camera looks along its local −Z with longitude 0 ahead: turn it to +X, up +Z
        cam.rotation_euler = (math.radians(90.0), 0.0, math.radians(-90.0))
        cam.location = (0.0, 0.0, 0.0)
        tmp_scene.camera = cam
        tmp_scene.world = world
        r = tmp_scene.render
        r.engine = "CYCLES"
        r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
        r.use_compositing = r.use_sequencer = False
        r.film_transparent = False
        tmp_scene.view_settings.view_transform = "Standard"
        tmp_scene.view_settings.look = "None"
        tmp_scene.view_settings.exposure = 0.0
        c = tmp_scene.cycles
        c.device = "CPU"
        c.samples = 1
        c.use_adaptive_sampling = c.use_denoising = False
        c.pixel_filter_type = "BLACKMAN_HARRIS"
        c.filter_width = 0.01
        c.shading_system = False
        pixels = render_to_exr(tmp_scene, os.path.join(work, "world.exr")).astype(np.float32)
    finally:
        bpy.data.scenes.remove(tmp_scene)
        if cam is not None:
            bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        shutil.rmtree(work, ignore_errors=True)
    pixels = np.where(np.isfinite(pixels), pixels, 0.0).astype(np.float32)
    if not np.any(pixels > 0):
        return None
    return EnvironmentMap(np.clip(pixels, 0.0, None), name=world.name, source=f"world {world.name}")


def world_map(scene, width=None, render=True):
    """The captured map of the scene's world (None: missing or black).  ``render=False`` returns
    the cached capture only, raising BRDFSlicesError when the world changed since (render handlers)."""
    if render:
        return capture_world(scene, width)
    found, env = cached_world(scene.world, width)
    if not found:
        raise BRDFSlicesError(f"the world {scene.world.name!r} changed since it was last captured")
    return env


def world_lights(scene, n_lights, width=None):
    """The scene's World as ``n_lights`` median-cut lights: ``(directions (K, 3) toward the light,
    colours (K, 3) = L·ΔΩ)``, or None for a missing or black world (see :func:`capture_world`)."""
    from ..core.envmap import median_cut
    env = capture_world(scene, width)
    if env is None:
        return None
    return median_cut(env, n_lights)
