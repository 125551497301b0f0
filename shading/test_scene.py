"""The test scene of :mod:`core.scene_render` built in Blender, and rendering it (issue 11).

:func:`build_test_scene` makes (or refreshes) a scene holding exactly what
:class:`core.scene_render.TestScene` describes: the plane (mesh from numpy, UV map ``UVMap``
with u along +X so its UV tangent is +X), the ball (Diffuse BSDF of the ball's albedo,
roughness 0: Lambertian), a hard sun (angle 0, strength = irradiance), a point light of radius 0
(power 4π · intensity, facts §7), the environment as an Environment Texture with Closest
interpolation read from an EXR written beside the renders, and the pinhole camera (lens,
sensor fitted horizontally, its matrix from :func:`core.scene_render.camera_frame`).  Renders
use the preview's pixel-centre sampling with 0 bounces (direct lighting, :func:`.scene.set_engine`).
bpy is imported inside the functions only.
"""

import os

import numpy as np

from ..core.errors import BRDFSlicesError
from ..core.scene_render import camera_frame

__all__ = ["TEST_SCENE", "build_test_scene", "diffuse_material", "render_test_scene", "plane_object"]

TEST_SCENE = "BRDF Slices Test Scene"


def _colour_power(rgb):
    """Blender's (strength, colour) of an RGB quantity: strength the largest channel."""
    rgb = np.asarray(rgb, dtype=np.float64)
    peak = float(rgb.max())
    return peak, (tuple(float(c) for c in rgb / peak) if peak > 0 else (1.0, 1.0, 1.0))


def diffuse_material(name, albedo, roughness=0.0):
    """A Diffuse BSDF material (Lambertian at roughness 0), rebuilt in place when it exists."""
    import bpy
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if mat.node_tree is None:
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = tuple(float(c) for c in albedo) + (1.0,)
    bsdf.inputs["Roughness"].default_value = float(roughness)
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _plane_mesh(name, half):
    import bpy
    mesh = bpy.data.meshes.get(name)
    if mesh is not None:
        return mesh
    verts = [(-half, -half, 0.0), (half, -half, 0.0), (half, half, 0.0), (-half, half, 0.0)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], [(0, 1, 2, 3)])
    layer = mesh.uv_layers.new(name="UVMap")
    layer.data.foreach_set("uv", np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=np.float32).ravel())
    mesh.validate()
    mesh.update()
    return mesh


def _world(scene, ts, name, folder):
    """The world: black, or the environment map through a Closest Environment Texture."""
    import bpy
    world = bpy.data.worlds.get(name) or bpy.data.worlds.new(name)
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    tree.nodes.clear()
    bg = tree.nodes.new("ShaderNodeBackground")
    out = tree.nodes.new("ShaderNodeOutputWorld")
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    world.color = (0.0, 0.0, 0.0)
    if ts.env is None:
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bg.inputs["Strength"].default_value = 0.0
    else:
        from ..core.formats.exr import write_exr
        from .osl import light_set_digest
        pixels = ts.env.pixels
        path = os.path.join(os.path.abspath(folder), f"test-scene-env-{light_set_digest(pixels, pixels[:1])}.exr")
        if not os.path.isfile(path):
            write_exr(path, {c: pixels[..., i] for i, c in enumerate("RGB")})
        image = bpy.data.images.load(path, check_existing=True)
        image.colorspace_settings.name = "Non-Color"
        tex = tree.nodes.new("ShaderNodeTexEnvironment")
        tex.image = image
        tex.interpolation = "Closest"
        tree.links.new(tex.outputs["Color"], bg.inputs["Color"])
        bg.inputs["Strength"].default_value = float(ts.env_strength)
    scene.world = world


def build_test_scene(ts, plane_material, folder, name=TEST_SCENE, engine="cycles", samples=16):
    """Create (or refresh) the Blender scene ``name`` of the TestScene ``ts`` with
    ``plane_material`` on the plane; the environment EXR is written into ``folder``.
    Objects: ``<name> Plane``, ``<name> Ball``, ``<name> Camera``, ``<name> Sun``, ``<name> Point``."""
    import bpy
    from mathutils import Matrix
    from .scene import build_sphere_mesh, set_engine
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the folder {folder} does not exist")
    scene = bpy.data.scenes.get(name) or bpy.data.scenes.new(name)

    def obj(suffix, data, matrix=None):
        """The object, its matrix set directly (matrix_world is read before any depsgraph update)."""
        o = bpy.data.objects.get(f"{name} {suffix}")
        if o is None:
            o = bpy.data.objects.new(f"{name} {suffix}", data)
        if o.name not in scene.collection.objects:
            scene.collection.objects.link(o)
        o.data = data
        o.matrix_world = Matrix(np.eye(4).tolist() if matrix is None else np.asarray(matrix).tolist())
        return o

    def placed(location, scale=1.0):
        m = np.diag([scale, scale, scale, 1.0])
        m[:3, 3] = location
        return m

    plane = obj("Plane", _plane_mesh(f"{name} Plane {ts.plane_half:g}", ts.plane_half))
    plane.data.materials.clear()
    plane.data.materials.append(plane_material)
    ball_mesh = bpy.data.meshes.get(f"{name} Ball") or build_sphere_mesh(f"{name} Ball", 128, 64)
    ball = obj("Ball", ball_mesh, placed(ts.sphere_center, ts.sphere_radius))
    ball.data.materials.clear()
    ball.data.materials.append(diffuse_material(f"{name} Ball", ts.sphere_albedo))
    cam_data = bpy.data.cameras.get(name) or bpy.data.cameras.new(name)
    cam_data.type = "PERSP"
    cam_data.lens, cam_data.sensor_width, cam_data.sensor_fit = float(ts.lens), float(ts.sensor), "HORIZONTAL"
    cam_data.shift_x = cam_data.shift_y = 0.0
    cam_data.clip_start, cam_data.clip_end = 0.05, 200.0
    right, up, forward = camera_frame(ts)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, ts.camera_position
    cam = obj("Camera", cam_data, m)
    scene.camera = cam
    sun_data = bpy.data.lights.get(f"{name} Sun") or bpy.data.lights.new(f"{name} Sun", "SUN")
    sun_data.energy, sun_data.color = _colour_power(ts.sun_irradiance)
    sun_data.angle = 0.0
    z = ts.sun()  # the sun's local +Z points toward it (it shines along −Z)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, z * 10.0
    obj("Sun", sun_data, m)
    point_data = bpy.data.lights.get(f"{name} Point") or bpy.data.lights.new(f"{name} Point", "POINT")
    intensity, point_data.color = _colour_power(ts.point_intensity)
    point_data.energy = 4.0 * np.pi * intensity
    point_data.shadow_soft_size = 0.0
    obj("Point", point_data, placed(ts.point_position))
    _world(scene, ts, name, folder)
    r = scene.render
    r.resolution_x = r.resolution_y = int(ts.size)
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.film_transparent = False
    r.use_compositing = r.use_sequencer = False
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.color_mode = "RGB"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    set_engine(scene, engine, samples)
    scene.frame_set(1)
    return scene


def plane_object(scene):
    """The test scene's plane object."""
    return scene.objects[f"{scene.name} Plane"]


def render_test_scene(scene, out_path, engine="cycles", samples=16):
    """Render the test scene into the EXR ``out_path`` (atomically); returns (size, size, 3) float32
    pixels, rows top-down.  An OSL plane material turns Cycles' OSL on."""
    from .scene import render_to_exr, set_engine
    set_engine(scene, engine, samples)
    mat = plane_object(scene).active_material
    scene.cycles.shading_system = bool(mat is not None and mat.get("brdf_slices_shader") == "osl")
    return render_to_exr(scene, out_path)
