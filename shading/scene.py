"""The canonical preview scene (issue 4) in Blender, and rendering it.

Same scene as :mod:`core.render`: orthographic camera on −Y looking toward +Y (image up +Z),
ortho scale 2; a unit sphere at the origin (built from numpy, smooth, exact radial normals,
UV map with u along the meridians toward +Z so the UV tangent is the meridian tangent);
black world; suns ``front`` (to the light −Y) and ``left`` (60° to the image left), strength 1
(irradiance 1 W/m²); linear float EXR output.  Cycles samples the pixel centre
(Blackman-Harris, width 0.01, facts §7) without denoising or adaptive sampling.
bpy is imported inside the functions only.
"""

import math
import os

import numpy as np

from ..core.errors import BRDFSlicesError
from ..core.render import LIGHTS

__all__ = ["PREVIEW_SCENE", "ENGINES", "engine_id", "setup_preview_scene", "render_preview", "build_sphere_mesh",
           "expose_bundled_modules", "render_to_exr"]

PREVIEW_SCENE = "BRDF Slices Preview"
ENGINES = {"cycles": "CYCLES", "eevee": "BLENDER_EEVEE"}
"""Engine ids by name; :func:`engine_id` picks the id the running Blender offers (4.2–4.5 call EEVEE
``BLENDER_EEVEE_NEXT``, facts §7)."""
EEVEE_FILTER = 0.01
"""EEVEE pixel filter size (px) of the pixel-centre renders (:func:`set_engine`)."""
_SUN_ROTATION = {"front": (math.radians(90.0), 0.0, 0.0), "left": (math.radians(90.0), 0.0, math.radians(-60.0))}


def engine_id(engine):
    """The render engine id of ``engine`` (``"cycles"`` or ``"eevee"``) that this Blender offers.

    EEVEE is ``BLENDER_EEVEE`` in 5.0+ and ``BLENDER_EEVEE_NEXT`` in 4.2–4.5 (facts §7): the id is
    chosen from the engines the running Blender lists, not from its version number.
    """
    import bpy
    if engine != "eevee":
        return ENGINES[engine]  # Cycles is an add-on engine, not among the built-in ids below
    offered = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    for wanted in ("BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"):
        if wanted in offered:
            return wanted
    raise BRDFSlicesError(f"this Blender ({bpy.app.version_string}) has no EEVEE render engine")


def expose_bundled_modules():
    """Make Blender's bundled modules (oslquery, OpenImageIO) importable with the bpy module (facts §7)."""
    import bpy
    expose = getattr(bpy.utils, "expose_bundled_modules", None)
    if expose is not None:
        expose()


def build_sphere_mesh(name, segments=256, rings=128):
    """A unit UV sphere mesh built from numpy arrays (fast; facts §7).

    Smooth shaded with exact radial custom normals; UV map ``UVMap`` with u = latitude
    (0 at the −Z pole, 1 at +Z) and v = longitude, so the UV tangent runs along the meridians
    toward +Z.
    """
    import bpy
    theta = np.arange(1, rings) * (np.pi / rings)
    phi = np.arange(segments) * (2 * np.pi / segments)
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi)[None, :], np.sin(theta)[:, None] * np.sin(phi)[None, :],
                     np.broadcast_to(np.cos(theta)[:, None], (rings - 1, segments))], axis=-1).reshape(-1, 3)
    verts = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    south = verts.shape[0] - 1

    def idx(k, j):
        return 1 + (k - 1) * segments + (j % segments)

    faces, uvs = [], []
    for j in range(segments):
        faces.append((0, idx(1, j), idx(1, j + 1)))
        uvs += [(1.0, (j + 0.5) / segments), (1.0 - 1.0 / rings, j / segments),
                (1.0 - 1.0 / rings, (j + 1) / segments)]
    for k in range(1, rings - 1):
        uk, uk1 = 1.0 - k / rings, 1.0 - (k + 1) / rings
        for j in range(segments):
            faces.append((idx(k, j), idx(k + 1, j), idx(k + 1, j + 1), idx(k, j + 1)))
            uvs += [(uk, j / segments), (uk1, j / segments), (uk1, (j + 1) / segments), (uk, (j + 1) / segments)]
    for j in range(segments):
        faces.append((idx(rings - 1, j), south, idx(rings - 1, j + 1)))
        uvs += [(1.0 / rings, j / segments), (0.0, (j + 0.5) / segments), (1.0 / rings, (j + 1) / segments)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], faces)
    layer = mesh.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", np.asarray(uvs, dtype=np.float32).ravel())
    mesh.shade_smooth()
    mesh.normals_split_custom_set_from_vertices(verts.tolist())
    mesh.validate()
    mesh.update()
    return mesh


def setup_preview_scene(size=128, samples=1, engine="cycles", name=PREVIEW_SCENE, sphere_segments=256):
    """Create (or reuse) the preview scene ``name``; returns it.  Objects: ``<name> Camera``,
    ``<name> Sphere``, ``<name> Sun front``, ``<name> Sun left``."""
    import bpy
    if engine not in ENGINES:
        raise BRDFSlicesError(f"unknown engine {engine!r} (expected one of {', '.join(ENGINES)})")
    scene = bpy.data.scenes.get(name) or bpy.data.scenes.new(name)
    world = bpy.data.worlds.get(name) or bpy.data.worlds.new(name)
    if world.node_tree is None:
        world.use_nodes = True
    bg = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
    if bg is not None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    world.color = (0.0, 0.0, 0.0)
    scene.world = world

    def obj(obj_name, data):
        o = bpy.data.objects.get(obj_name)
        if o is None:
            o = bpy.data.objects.new(obj_name, data)
        if o.name not in scene.collection.objects:
            scene.collection.objects.link(o)
        return o

    cam_data = bpy.data.cameras.get(name) or bpy.data.cameras.new(name)
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = 2.0
    cam_data.clip_start, cam_data.clip_end = 0.1, 100.0
    cam_data.shift_x = cam_data.shift_y = 0.0
    cam_data.sensor_fit = "AUTO"
    cam = obj(f"{name} Camera", cam_data)
    cam.location = (0.0, -10.0, 0.0)
    cam.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.camera = cam
    mesh_name = f"{name} Sphere {sphere_segments}"
    mesh = bpy.data.meshes.get(mesh_name) or build_sphere_mesh(mesh_name, sphere_segments, sphere_segments // 2)
    sphere = obj(f"{name} Sphere", mesh)
    sphere.data = mesh
    sphere.location = (0.0, 0.0, 0.0)
    sphere.rotation_euler = (0.0, 0.0, 0.0)
    sphere.scale = (1.0, 1.0, 1.0)
    for light in LIGHTS:
        data = bpy.data.lights.get(f"{name} Sun {light}") or bpy.data.lights.new(f"{name} Sun {light}", "SUN")
        data.energy = 1.0
        data.color = (1.0, 1.0, 1.0)
        data.angle = 0.0
        sun = obj(f"{name} Sun {light}", data)
        sun.rotation_euler = _SUN_ROTATION[light]
        sun.location = (0.0, -5.0, 0.0)
    render = scene.render
    render.resolution_x = render.resolution_y = int(size)
    render.resolution_percentage = 100
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    render.film_transparent = False
    render.use_compositing = False
    render.use_sequencer = False
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    render.image_settings.exr_codec = "ZIP"
    render.image_settings.color_mode = "RGB"
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    scene.display_settings.display_device = "sRGB"
    set_engine(scene, engine, samples)
    scene.frame_set(1)
    return scene


def set_engine(scene, engine, samples):
    """Engine and sampling for pixel-centre renders (facts §7): Cycles' Blackman-Harris of width
    0.01, EEVEE's filter of 0.01 px.  Not 0 in EEVEE: a zero filter turns its sub-pixel jitter
    off, so every sample sees the same shading position, the node group's random numbers (a
    White Noise of the position) repeat and its Monte Carlo estimate never converges (measured:
    29.3 dB at 16, 64 and 256 samples; 0.01 px: 40 dB at 16, docs/scene-bench.md)."""
    scene.render.engine = engine_id(engine)
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = int(samples)
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.pixel_filter_type = "BLACKMAN_HARRIS"
    cycles.filter_width = 0.01
    cycles.max_bounces = 0
    cycles.seed = 0
    if engine == "eevee":
        scene.eevee.taa_render_samples = int(samples)
        scene.render.filter_size = EEVEE_FILTER


def render_preview(material, out_path, light="front", env=None, engine="cycles", size=128, samples=1,
                   tangent_rotation=None, env_lights=None, env_strength=1.0, scene=None, lights_folder=None):
    """Render ``material`` on the preview sphere into the EXR ``out_path``; returns the pixels.

    ``light``: ``"front"``, ``"left"``, a list of them, or None; ``env``: an
    :class:`core.envmap.EnvironmentMap` or None (the material's environment lighting, with
    ``env_lights`` median-cut lights); ``tangent_rotation``: degrees, sets the material's
    Rotation input when given.  An OSL material's environment light list is written into
    ``lights_folder`` (default: the output folder).  The render is written atomically and read
    back from the file (facts §7); returns float32 (size, size, 3), rows top-down.  One sample is
    enough for the BRDF Slices shaders (they are deterministic at the pixel centre).
    """
    from . import material as _material
    lights = [] if light is None else ([light] if isinstance(light, str) else list(light))
    for name in lights:
        if name not in LIGHTS:
            raise BRDFSlicesError(f"unknown preview light {name!r} (expected one of {', '.join(LIGHTS)})")
    if not lights and env is None:
        raise BRDFSlicesError("the preview needs a light (front, left) or an environment map")
    scene = scene or setup_preview_scene(size, samples, engine)
    scene.render.resolution_x = scene.render.resolution_y = int(size)
    set_engine(scene, engine, samples)
    if material.get("brdf_slices_shader") == "osl":
        if engine != "cycles":
            raise BRDFSlicesError("the OSL shader renders with Cycles only (use --shader nodes for EEVEE)")
        scene.cycles.shading_system = True
    else:
        scene.cycles.shading_system = False
    sphere = scene.objects[f"{scene.name} Sphere"]
    sphere.data.materials.clear()
    sphere.data.materials.append(material)
    if tangent_rotation is not None:
        _material.set_rotation(material, math.radians(float(tangent_rotation)))
    _material.clear_scene_lighting(material)  # the preview's own suns and environment light it
    _material.drive_suns(material, [scene.objects[f"{scene.name} Sun {name}"] for name in lights])
    _material.set_material_environment(material, env, env_lights, env_strength,
                                       lights_folder=lights_folder or os.path.dirname(os.path.abspath(out_path)))
    scene.frame_set(1)
    return render_to_exr(scene, out_path)


def render_to_exr(scene, out_path):
    """Render ``scene`` with its camera into the float EXR ``out_path``, written atomically (a
    temporary file beside it, renamed) and read back from the file (facts §7: the Render Result
    has no pixels headless); returns float32 (H, W, 3), rows top-down.  SIGINT or SIGTERM during
    the render raises :class:`core.cancel.Cancelled` after it, and nothing is written."""
    import bpy
    from ..core.formats.exr import read_exr
    out_path = os.path.abspath(os.fspath(out_path))
    folder = os.path.dirname(out_path)
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the output folder {folder} does not exist", out_path)
    r = scene.render
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.color_mode = "RGB"
    tmp = os.path.join(folder, f".{os.path.basename(out_path)}.{os.getpid()}.render.exr")
    r.filepath, r.use_file_extension = tmp, False
    from ..core.cancel import Interrupts
    try:
        with Interrupts() as stop:
            bpy.ops.render.render(write_still=True, scene=scene.name)
        stop.check()  # Ctrl-C or SIGTERM during the render: Blender swallowed it and wrote the image anyway
        if not os.path.isfile(tmp):
            raise BRDFSlicesError("Blender did not write the render", out_path)
        channels, _ = read_exr(tmp)
        pixels = np.stack([channels[c] for c in "RGB"], axis=-1)
        os.replace(tmp, out_path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return pixels
