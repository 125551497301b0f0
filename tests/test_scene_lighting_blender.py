"""Scene lighting (issue 11): the node group lit by the scene's lights and world, with shadows.

Cycles runs in this process; EEVEE in a subprocess (facts §7).  Exact values: a Lambertian table
(ρ/π) on a plane seen from straight above, against closed forms and against Blender's own
Diffuse BSDF under the same light; the test scene of core/scene_render.py (a plane under a
ball, sun, point light, environment) against its exact direct lighting.
"""

import functools
import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from brdf_slices.core import envmap, lut, models, scene_render as sr
from brdf_slices.core.formats.exr import read_exr
from extension_harness import eevee_job, two_at_a_time

pytestmark = [pytest.mark.blender, pytest.mark.compat]
bpy = pytest.importorskip("bpy")

from brdf_slices.shading import lights, material, nodes, sync, test_scene  # noqa: E402  (after bpy)

RHO = 0.5
needs_raycast = pytest.mark.skipif(not nodes.has_raycast(), reason="no Raycast shader node (Blender < 5.1): no shadows")
BLACK = (0.0, 0.0, 0.0)
SIZE = 16  # the overhead view: SIZE² pixels over the square [-1, 1]²


def read(path):
    channels, _ = read_exr(path)
    return np.stack([channels[c] for c in "RGB"], axis=-1)


@pytest.fixture(scope="module")
def lambert_image(tmp_path_factory):
    path = tmp_path_factory.mktemp("lut") / "lambert.exr"
    lut.write_lut(path, sr.lambertian((RHO,) * 3))
    return nodes.load_lut_image(path)


def new_world(name):
    """A world with a node tree (Blender 4.5 makes new worlds without one)."""
    world = bpy.data.worlds.new(name)
    if world.node_tree is None:
        world.use_nodes = True
    return world


def overhead_scene(name, mat):
    """A plane z = 0 (side 2, UVs along x) under an orthographic camera looking down; no world."""
    scene = bpy.data.scenes.get(name) or bpy.data.scenes.new(name)
    for obj in list(scene.collection.objects):
        scene.collection.objects.unlink(obj)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    mesh.uv_layers.new(name="UVMap").data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    mesh.materials.append(mat)
    plane = bpy.data.objects.new(name + " Plane", mesh)
    cam_data = bpy.data.cameras.new(name)
    cam_data.type, cam_data.ortho_scale = "ORTHO", 2.0
    cam = bpy.data.objects.new(name + " Camera", cam_data)
    cam.location = (0.0, 0.0, 5.0)
    for obj in (plane, cam):
        scene.collection.objects.link(obj)
    scene.camera = cam
    world = new_world(name)
    world.color = (0.0, 0.0, 0.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    from brdf_slices.shading.scene import set_engine
    set_engine(scene, "cycles", 1)
    r = scene.render
    r.resolution_x = r.resolution_y = SIZE
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.use_file_extension = False
    return scene


def add_light(scene, kind, location=(0.0, 0.0, 3.0), rotation=(0.0, 0.0, 0.0), **settings):
    data = bpy.data.lights.new(f"{scene.name} {kind}", kind)
    for key, value in settings.items():
        setattr(data, key, value)
    obj = bpy.data.objects.new(f"{scene.name} {kind}", data)
    obj.location, obj.rotation_euler = location, rotation
    scene.collection.objects.link(obj)
    return obj


def render(scene, path, samples=1):
    scene.cycles.samples = samples
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return read(path)


def plane_points():
    c = (np.arange(SIZE) + 0.5) * (2.0 / SIZE) - 1.0
    x, y = np.meshgrid(c, -c)  # rows top-down: +y at the top of the picture
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


def diffuse(name):
    return test_scene.diffuse_material(name, (RHO,) * 3)


def test_scene_lights_units_and_visibility():
    scene = bpy.data.scenes.new("Units")
    sun = add_light(scene, "SUN", energy=2.0, color=(1.0, 0.5, 0.25), angle=math.radians(10.0))
    point = add_light(scene, "POINT", energy=100.0, shadow_soft_size=0.2)
    area = add_light(scene, "AREA", energy=30.0, shape="RECTANGLE", size=2.0, size_y=0.5)
    area.scale = (1.5, 1.0, 1.0)
    hidden = add_light(scene, "SPOT", energy=10.0)
    hidden.hide_render = True
    unseen = add_light(scene, "POINT", energy=10.0)
    unseen.visible_diffuse = unseen.visible_glossy = False
    found, warnings = lights.scene_lights(scene)
    assert [light.name for light in found] == [sun.name, point.name, area.name] and not warnings
    s, p, a = found
    assert s.color == pytest.approx((2.0, 1.0, 0.5)) and s.radius == pytest.approx(math.radians(5.0))
    assert s.direction == pytest.approx((0.0, 0.0, -1.0))
    assert p.color == pytest.approx((100.0 / (4 * math.pi),) * 3) and p.radius == pytest.approx(0.2)
    assert (a.size_x, a.size_y) == pytest.approx((3.0, 0.5))
    assert a.color == pytest.approx((30.0 / (math.pi * 1.5),) * 3)
    area.data.spread = math.radians(90.0)  # followed (Cycles' soft-box factor), no warning
    found, warnings = lights.scene_lights(scene)
    assert found[2].spread == pytest.approx(math.radians(90.0)) and not warnings
    assert lights.spread_terms(math.pi) == (1e30, 1e-30)
    tan_a, norm = lights.spread_terms(math.radians(90.0))  # power kept: ∫ factor cos dω over the cone = π
    t = np.linspace(0.0, math.radians(45.0), 20001)
    trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy 1.26 (Blender 4.5) has only trapz
    assert trapezoid(np.maximum((tan_a - np.tan(t)) * norm, 0) * np.cos(t) * np.sin(t), t) * 2 * math.pi == \
        pytest.approx(math.pi, rel=1e-4)
    area.data.spread = 0.0
    found, warnings = lights.scene_lights(scene)
    assert [light.name for light in found] == [sun.name, point.name]
    assert len(warnings) == 1 and area.name in warnings[0] and "spread" in warnings[0]
    area.data.spread = math.pi
    # a light's node tree: a constant Emission is followed, anything else named in a warning
    if sun.data.node_tree is None:
        sun.data.use_nodes = True  # Blender 4.5 (5.x uses a light's tree whenever there is one)
    emit = next(n for n in sun.data.node_tree.nodes if n.bl_idname == "ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 2.0
    emit.inputs["Color"].default_value = (0.5, 1.0, 1.0, 1.0)
    found, warnings = lights.scene_lights(scene)
    assert found[0].color == pytest.approx((2.0, 2.0, 1.0)) and not warnings
    value = sun.data.node_tree.nodes.new("ShaderNodeValue")
    sun.data.node_tree.links.new(value.outputs[0], emit.inputs["Strength"])
    found, warnings = lights.scene_lights(scene)
    assert found[0].color == pytest.approx((2.0, 1.0, 0.5))
    assert len(warnings) == 1 and sun.name in warnings[0] and "node tree" in warnings[0]


def test_each_light_type_against_exact_values(lambert_image, tmp_path):
    """Sun and point light against closed forms (deterministic: 1 sample); spot (cone and blend)
    against the closed form of Cycles' smoothstep cone; area against Blender's Diffuse BSDF."""
    mat = material.build_material("Scene lambert", lambert_image)
    scene = overhead_scene("Exact", mat)
    sync.sync_material(mat, scene)
    assert material.uses_scene_lighting(mat) and mat.cycles.emission_sampling == "NONE"
    p = plane_points()
    sun = add_light(scene, "SUN", energy=3.0, angle=0.0, rotation=(math.radians(30.0), 0.0, 0.0))
    sync.sync_scene(scene)
    np.testing.assert_allclose(render(scene, tmp_path / "sun.exr"), 3.0 * math.cos(math.radians(30)) * RHO / math.pi,
                               rtol=1e-4)
    bpy.data.objects.remove(sun)
    point = add_light(scene, "POINT", location=(0.3, -0.2, 1.5), energy=200.0, shadow_soft_size=0.0)
    sync.sync_scene(scene)
    d = np.asarray(point.location) - p
    r2 = np.sum(d * d, axis=-1)
    exact = 200.0 / (4 * math.pi) * d[..., 2] / r2 ** 1.5 * RHO / math.pi
    np.testing.assert_allclose(render(scene, tmp_path / "point.exr")[..., 0], exact, rtol=1e-4)
    point.data.type = "SPOT"
    point.data.spot_size, point.data.spot_blend = math.radians(60.0), 0.5
    sync.sync_scene(scene)
    cos_half = math.cos(math.radians(30.0))
    x = np.clip((d[..., 2] / np.sqrt(r2) - cos_half) / ((1 - cos_half) * 0.5), 0.0, 1.0)
    got = render(scene, tmp_path / "spot.exr")[..., 0]
    np.testing.assert_allclose(got, exact * x * x * (3 - 2 * x), rtol=1e-3, atol=1e-6)
    assert got.min() == 0.0 < got.max()  # the cone's edge crosses the picture
    # the node group against Cycles' Diffuse BSDF with the same spot: Blender's conventions
    scene.objects[f"{scene.name} Plane"].data.materials[0] = diffuse("Exact diffuse")
    np.testing.assert_allclose(render(scene, tmp_path / "spot_d.exr", 16)[..., 0], got, rtol=0.02, atol=2e-3)
    bpy.data.objects.remove(point)
    add_light(scene, "AREA", location=(0.2, 0.0, 1.2), rotation=(math.radians(20.0), 0.0, 0.0), energy=60.0,
              shape="RECTANGLE", size=0.8, size_y=0.4)
    want = render(scene, tmp_path / "area_d.exr", 256)
    scene.objects[f"{scene.name} Plane"].data.materials[0] = mat
    sync.sync_scene(scene)
    got = render(scene, tmp_path / "area.exr", 64)
    assert got.mean() == pytest.approx(want.mean(), rel=0.01)
    assert np.abs(got - want).max() < 0.05 * want.max()
    wide = want
    area = scene.objects[f"{scene.name} AREA"]
    area.data.spread = math.radians(50.0)  # Cycles' soft-box spread: narrower and brighter below
    sync.sync_scene(scene)
    got = render(scene, tmp_path / "area_s.exr", 256)  # (uniform on the light: noisier than Cycles' clamped area)
    scene.objects[f"{scene.name} Plane"].data.materials[0] = diffuse("Exact diffuse")
    want = render(scene, tmp_path / "area_sd.exr", 256)
    assert want.max() > 1.2 * wide.max() and want.min() < 0.5 * wide.min()
    assert got.mean() == pytest.approx(want.mean(), rel=0.02)
    assert np.abs(got - want).mean() < 0.02 * want.max() and np.abs(got - want).max() < 0.15 * want.max()


def test_world_capture_of_a_rotated_environment_texture():
    """An Environment Texture behind a Mapping rotated 90° about Z, captured, equals core.envmap's
    lookup of the rotated directions; black world -> None."""
    rng = np.random.default_rng(3)
    pixels = rng.random((32, 64, 3)).astype(np.float32) * 2.0
    path = os.path.join(os.environ["TMPDIR"], "capture-test.exr")
    from brdf_slices.core.formats.exr import write_exr
    write_exr(path, {c: pixels[..., i] for i, c in enumerate("RGB")})
    scene = bpy.data.scenes.new("Capture")
    world = new_world("Capture")
    scene.world = world
    tree = world.node_tree
    tex = tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(path)
    tex.image.colorspace_settings.name = "Non-Color"
    tex.interpolation = "Closest"
    mapping, coords = tree.nodes.new("ShaderNodeMapping"), tree.nodes.new("ShaderNodeTexCoord")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(90.0))
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.nodes["Background"].inputs["Strength"].default_value = 1.5
    env = lights.capture_world(scene)
    assert env.shape == (128, 256)
    d = envmap.equirect_directions(128, 256)
    rotated = np.stack([-d[..., 1], d[..., 0], d[..., 2]], axis=-1)  # Rz(90°) d
    want = 1.5 * envmap.EnvironmentMap(pixels).lookup(rotated)
    close = np.isclose(env.pixels, want, rtol=1e-5, atol=1e-6).all(axis=-1)
    assert close.mean() > 0.995  # texel edges may round either way
    assert lights.cached_world(world)[1] is env  # cached by content
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(45.0))
    assert not lights.cached_world(world)[0]  # an edit invalidates it
    k = len(lights.world_lights(scene, 16)[0])
    assert k == 16
    tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    assert lights.capture_world(scene) is None and lights.world_lights(scene, 16) is None
    assert "Capture" not in [s.name for s in bpy.data.scenes if s.name.startswith("BRDF Slices World")]


def test_dark_scene_renders_black_with_a_warning(lambert_image, tmp_path, capsys):
    mat = material.build_material("Scene dark", lambert_image)
    scene = overhead_scene("Dark", mat)
    sync.sync_material(mat, scene)
    assert any("no lights" in w for w in sync.last_warnings())
    assert "no lights and no (or a black) world" in capsys.readouterr().err
    assert not render(scene, tmp_path / "dark.exr").any()


@needs_raycast
def test_shadows_and_following_a_moved_light_before_render(lambert_image, tmp_path):
    """The ball's shadow (exact, the sun is hard), and a moved sun followed by the render_pre
    handler alone (no explicit sync)."""
    ts = sr.TestScene(size=24, point_intensity=BLACK)
    brdf = sr.lambertian((RHO,) * 3)
    mat = material.build_material("Scene shadow", lambert_image)
    scene = test_scene.build_test_scene(ts, mat, str(tmp_path), name="Shadow Scene", samples=1)
    sync.sync_material(mat, scene)
    ref, masks = sr.render_scene(brdf, ts)
    got = test_scene.render_test_scene(scene, tmp_path / "a.exr", samples=1)
    plane = masks["plane"]
    assert np.abs(got[plane] - ref[plane]).max() < 1e-3
    assert (ref[plane][..., 0] == 0).sum() > 5  # the shadow is in the picture
    sync.register()
    try:
        moved = replace(ts, sun_direction=(0.5, -0.3, 0.8))
        from mathutils import Vector
        sun = scene.objects["Shadow Scene Sun"]
        sun.rotation_mode = "QUATERNION"
        sun.rotation_quaternion = Vector((0.0, 0.0, 1.0)).rotation_difference(Vector(moved.sun()))
        again = test_scene.render_test_scene(scene, tmp_path / "b.exr", samples=1)
    finally:
        sync.unregister()
    ref2, _ = sr.render_scene(brdf, moved)
    assert np.abs(again[plane] - ref2[plane]).max() < 1e-3
    assert np.abs(again[plane] - got[plane]).max() > 0.05


@needs_raycast
@pytest.mark.parametrize("name", ["metal_brushed_steel", "fabric_twill_red"])
def test_cycles_against_the_scene_reference(name, tmp_path):
    """Cycles, node group, 64 samples, the test scene with sun, point light and environment."""
    env = envmap.load_envmap("forest").downsample(64)
    ts = sr.TestScene(size=24).with_env(env, 0.5)
    brdf = models.tabulate(models.demo_materials()[name], name=name)
    lut.write_lut(tmp_path / "lut.exr", brdf)
    mat = material.build_material(f"Scene {name}", nodes.load_lut_image(tmp_path / "lut.exr"))
    scene = test_scene.build_test_scene(ts, mat, str(tmp_path), name="Reference Scene", samples=64)
    sync.sync_material(mat, scene)
    got = test_scene.render_test_scene(scene, tmp_path / "c.exr", samples=64)
    ref, masks = sr.render_scene(brdf, ts)
    plane = masks["plane"]
    value = 10 * np.log10(ref[plane].max() ** 2 / np.mean((got[plane] - ref[plane]) ** 2))
    assert value >= 35.0, f"{name}: {value:.1f} dB"


def test_operators_give_scene_lighting_and_handlers_follow(tmp_path):
    """The fixed interfaces: import with an active object puts a scene-lit material in its active
    slot; bpy.ops.render.render() renders it with the scene's lights (the render_pre handler
    follows a changed light with no explicit sync); create_material(shader='osl') turns OSL on."""
    from brdf_slices import operators
    from brdf_slices.core import io, slices
    meas = tmp_path / "fabric.exr"
    io.write_measurement(str(meas), slices.simulate(models.tabulate(models.demo_fabric(), name="fabric")))
    scene = bpy.context.scene
    scene_objects = set(scene.collection.objects)
    hidden = [obj for obj in scene.objects if not obj.hide_render]
    for obj in hidden:  # the startup file's cube and light
        obj.hide_render = True
    mesh = bpy.data.meshes.new("Op plane")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    mesh.uv_layers.new(name="UVMap").data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    plane = bpy.data.objects.new("Op plane", mesh)
    cam = bpy.data.objects.new("Op camera", bpy.data.cameras.new("Op camera"))
    cam.data.type, cam.data.ortho_scale, cam.location = "ORTHO", 2.0, (0.0, 0.0, 5.0)
    sun = bpy.data.objects.new("Op sun", bpy.data.lights.new("Op sun", "SUN"))
    sun.data.energy, sun.data.angle = 2.0, 0.0
    for obj in (plane, cam, sun):
        scene.collection.objects.link(obj)
    old_camera, old_world = scene.camera, scene.world
    scene.camera = cam
    scene.world = None
    bpy.context.view_layer.objects.active = plane
    from brdf_slices.shading.scene import set_engine
    set_engine(scene, "cycles", 1)
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.use_file_extension = False
    operators.register()
    try:
        assert bpy.ops.import_scene.brdf_slices(filepath=str(meas)) == {"FINISHED"}
        mat = plane.active_material
        assert mat is not None and material.uses_scene_lighting(mat)

        def shot(name):
            scene.render.filepath = str(tmp_path / name)
            bpy.ops.render.render(write_still=True)
            return read(tmp_path / name)

        first = shot("a.exr")
        sun.data.energy = 4.0  # no sync call: the render_pre handler follows it
        second = shot("b.exr")
        assert first.mean() > 0 and np.allclose(second, 2.0 * first, rtol=1e-4, atol=1e-7)
        scene.cycles.shading_system = False
        assert bpy.ops.brdf_slices.create_material(material=mat.name, shader="osl") == {"FINISHED"}
        assert scene.cycles.shading_system and material.uses_scene_lighting(mat)
        osl = shot("c.exr")
        assert osl.mean() == pytest.approx(second.mean(), rel=0.05)
    finally:
        operators.unregister()
        for obj in set(scene.collection.objects) - scene_objects:
            bpy.data.objects.remove(obj)
        scene.camera, scene.world = old_camera, old_world
        for obj in hidden:
            obj.hide_render = False


EEVEE_SCRIPT = r"""
from brdf_slices.core import envmap, lut, models, scene_render as sr
from brdf_slices.shading import material, nodes, sync, test_scene
out = folder + "/eevee.exr"
ts = sr.TestScene(size=24).with_env(envmap.load_envmap("forest").downsample(64), 0.3)
brdf = models.tabulate(models.demo_materials()["metal_brushed_steel"], name="steel")
lut.write_lut(folder + "/lut.exr", brdf)
mat = material.build_material("EEVEE steel", nodes.load_lut_image(folder + "/lut.exr"))
scene = test_scene.build_test_scene(ts, mat, folder, engine="eevee", samples=16)
sync.sync_material(mat, scene)
test_scene.render_test_scene(scene, out, engine="eevee", samples=16)
"""


if nodes.has_raycast():
    eevee_job("scene_lighting", EEVEE_SCRIPT)


@needs_raycast
def test_eevee_against_the_scene_reference_in_subprocess(eevee_jobs):
    """EEVEE (screen-space Raycast shadows), 16 samples: the test scene with every light; the
    estimate converges (set_engine keeps EEVEE's sub-pixel jitter, so the random numbers change).
    Rendered in the session's EEVEE subprocess (conftest.eevee_jobs)."""
    folder, error = eevee_jobs["scene_lighting"]
    assert error is None, error
    out = folder / "eevee.exr"
    ts = sr.TestScene(size=24).with_env(envmap.load_envmap("forest").downsample(64), 0.3)
    ref, masks = sr.render_scene(models.tabulate(models.demo_materials()["metal_brushed_steel"]), ts)
    got, plane = read(out), masks["plane"]
    value = 10 * np.log10(ref[plane].max() ** 2 / np.mean((got[plane] - ref[plane]) ** 2))
    assert value >= 30.0, f"EEVEE: {value:.1f} dB"  # issue 11's EEVEE bound (29.3 dB with EEVEE's filter at 0)
    sun_only, _ = sr.render_scene(sr.lambertian((RHO,) * 3), replace(ts, point_intensity=BLACK, env=None))
    shadow = plane & (sun_only[..., 0] == 0)  # where the ball hides the sun
    assert shadow.sum() >= 5
    for image in (ref, got):
        assert image[shadow].mean() < 0.7 * image[plane & ~shadow].mean()


class PanelLayout:
    """A stand-in for a panel's layout: collects the label texts (boxes draw into it too)."""

    def __init__(self):
        self.lines = []

    def label(self, text="", icon="NONE"):  # noqa: ARG002
        self.lines.append(text)

    def box(self):
        return self


def test_eevee_with_a_zero_filter_size_is_named(lambert_image):
    """EEVEE with Film > Filter Size 0 never averages the node group's noise: the sync warns
    (naming the scene) and the panel says what to set; the user's setting is left as it is."""
    from brdf_slices.operators import panel
    from brdf_slices.shading.scene import engine_id
    mat = material.build_material("Scene EEVEE advice", lambert_image)
    scene = overhead_scene("Advice", mat)
    add_light(scene, "SUN", energy=1.0)
    scene.render.engine, scene.render.filter_size = engine_id("eevee"), 0.0
    sync.sync_material(mat, scene)
    assert [w for w in sync.last_warnings() if "Filter Size" in w and "'Advice'" in w]
    assert scene.render.filter_size == 0.0
    scene.render.filter_size = 0.01
    sync.sync_scene(scene)
    assert not [w for w in sync.last_warnings() if "Filter Size" in w]
    scene.render.engine, scene.render.filter_size = "CYCLES", 0.0  # Cycles: its own filter, no advice
    assert sync.render_advice(scene) == []

    context_scene = bpy.context.scene  # the panel reads the context's scene
    saved = context_scene.render.engine, context_scene.render.filter_size
    try:
        for size, named in ((0.0, True), (1.5, False)):
            context_scene.render.engine, context_scene.render.filter_size = engine_id("eevee"), size
            layout = PanelLayout()
            panel.draw_lighting(layout, mat)
            assert any("Filter Size" in line for line in layout.lines) == named
    finally:
        context_scene.render.engine, context_scene.render.filter_size = saved


def test_without_raycast_no_shadows_and_the_panel_says_so(lambert_image, monkeypatch):
    """Blender 4.5 has no Raycast node: the scene group is built without visibility and the
    panel points to the OSL shader (simulated here by hiding the node type)."""
    from brdf_slices.operators import panel
    mat = material.build_material("Scene no raycast", lambert_image)
    scene = overhead_scene("No raycast", mat)
    add_light(scene, "SUN", energy=1.0)
    monkeypatch.setattr(nodes, "has_raycast", lambda: False)
    sync.sync_material(mat, scene)
    group = mat.node_tree.nodes["BRDF Slices Scene"].node_tree

    def all_nodes(tree):
        for node in tree.nodes:
            yield node
            if getattr(node, "node_tree", None) is not None:
                yield from all_nodes(node.node_tree)

    assert not [n for n in all_nodes(group) if n.bl_idname == "ShaderNodeRaycast"]

    layout = PanelLayout()
    panel.draw_lighting(layout, mat)
    assert any("No shadows" in line for line in layout.lines)
    assert any("OSL" in line for line in layout.lines)
    monkeypatch.undo()
    if not nodes.has_raycast():
        return  # Blender 4.5: the real fallback, checked above
    sync.sync_material(mat, scene)  # with Raycast again: shadows back
    group = mat.node_tree.nodes["BRDF Slices Scene"].node_tree
    assert [n for n in all_nodes(group) if n.bl_idname == "ShaderNodeRaycast"]
    layout = PanelLayout()
    panel.draw_lighting(layout, mat)
    assert not any("No shadows" in line for line in layout.lines)


def test_drivers_follow_a_moved_light_without_a_sync(lambert_image):
    mat = material.build_material("Scene drivers", lambert_image)
    scene = overhead_scene("Drivers", mat)
    sun = add_light(scene, "SUN", energy=1.0)
    spot = add_light(scene, "SPOT", location=(0.0, 0.0, 2.0), energy=10.0)
    sync.sync_material(mat, scene)
    group = mat.node_tree.nodes["BRDF Slices Scene"].node_tree
    sun.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    spot.location = (1.0, 2.0, 3.0)
    scene.view_layers[0].update()  # the depsgraph evaluates the drivers
    assert tuple(group.nodes["Light 0"].inputs["To Light"].default_value) == pytest.approx((0.0, -1.0, 0.0),
                                                                                           abs=1e-6)
    assert tuple(group.nodes["Light 1"].inputs["Location"].default_value) == pytest.approx((1.0, 2.0, 3.0))
    assert tuple(group.nodes["Light 1"].inputs["Spot Axis"].default_value) == pytest.approx((0.0, 0.0, -1.0))


HEADLESS_SCRIPT = r"""
import sys
import bpy
from brdf_slices import operators
blend, out = sys.argv[1:3]
operators.register()  # as Blender does at start-up for an enabled extension
bpy.ops.wm.open_mainfile(filepath=blend)  # load_post: the world is captured, materials synced
bpy.data.objects["Headless POINT"].data.energy *= 2.0  # a script's edit before the render
scene = bpy.data.scenes["Headless"]
scene.render.filepath = out
bpy.ops.render.render(write_still=True, scene=scene.name)  # render_pre follows the light
operators.unregister()  # as Blender does when it quits
"""


def test_saved_file_renders_headless_with_handlers(lambert_image, tmp_path):
    """A saved scene-lit file opened in a fresh process with the handlers registered (what
    ``blender -b file.blend -f 1`` does with the extension enabled) renders with its world and
    lights, an edit made before the render included."""
    mat = material.build_material("Scene headless", lambert_image)
    scene = overhead_scene("Headless", mat)
    point = add_light(scene, "POINT", location=(0.0, 0.0, 1.5), energy=100.0)
    scene.world = new_world("Headless grey")
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.2, 0.2, 0.2, 1.0)
    sync.sync_material(mat, scene)
    scene.cycles.samples = 16  # the headless render's samples: the same noise as the render here
    blend = tmp_path / "headless.blend"
    bpy.data.libraries.write(str(blend), {scene}, fake_user=True)
    point.data.energy = 200.0
    sync.sync_scene(scene)
    want = render(scene, tmp_path / "here.exr", samples=16)
    out = tmp_path / "there.exr"
    proc = subprocess.run([sys.executable, "-c", HEADLESS_SCRIPT, str(blend), str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = read(out)
    assert got.mean() == pytest.approx(want.mean(), rel=0.03)
    assert np.abs(got - want).max() < 0.1 * want.max()


def test_cli_render_in_a_scene_file(lambert_image, tmp_path):
    """``render INPUT --scene FILE.blend --object NAME``: the file's camera and lights; a missing
    object is a one-line error; a file without lights or world renders black with a warning."""
    from brdf_slices.core import io
    src = tmp_path / "lambert.bin"
    io.write_brdf(src, sr.lambertian((RHO,) * 3))
    placeholder = test_scene.diffuse_material("CLI placeholder", (1.0, 1.0, 1.0))
    scene = overhead_scene("CLI", placeholder)
    blend_dark = tmp_path / "dark.blend"
    bpy.data.libraries.write(str(blend_dark), {scene}, fake_user=True)
    add_light(scene, "SUN", energy=3.0, angle=0.0)
    blend = tmp_path / "lit.blend"
    bpy.data.libraries.write(str(blend), {scene}, fake_user=True)
    code = ("import sys; from brdf_slices import cli; sys.exit(cli.main(sys.argv[1:]))")

    def run(*args):
        return functools.partial(subprocess.run, [sys.executable, "-c", code, "render", str(src), *map(str, args)],
                                 capture_output=True, text=True, timeout=300)

    lit, dark, missing = two_at_a_time([  # independent processes
        run("-o", tmp_path / "lit.exr", "--scene", blend, "--object", "CLI Plane", "--samples", "2"),
        run("-o", tmp_path / "dark.exr", "--scene", blend_dark, "--object", "CLI Plane"),
        run("-o", tmp_path / "x.exr", "--scene", blend, "--object", "Nothing")])
    proc = lit
    assert proc.returncode == 0, proc.stderr[-2000:]
    np.testing.assert_allclose(read(tmp_path / "lit.exr"), 3.0 * RHO / math.pi, rtol=1e-4)
    assert ("no Raycast shader node" in proc.stderr) == (not nodes.has_raycast()), proc.stderr[-2000:]
    proc = dark
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not read(tmp_path / "dark.exr").any()
    assert "no lights and no (or a black) world" in proc.stderr
    proc = missing
    assert proc.returncode == 1 and "no mesh object 'Nothing'" in proc.stderr and "CLI Plane" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "x.exr").exists()


def test_an_uncaptured_world_keeps_the_capture_the_material_holds(lambert_image, tmp_path):
    """In a render handler nothing may render: a world never captured in this session (a file
    from elsewhere) keeps the capture stored in the material, with a warning."""
    mat = material.build_material("Scene keep", lambert_image)
    scene = overhead_scene("Keep", mat)
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.3, 0.3, 0.3, 1.0)
    sync.sync_material(mat, scene)
    want = render(scene, tmp_path / "a.exr", samples=4)
    lights._CACHE.clear()
    sync._STATE["last_world"].clear()
    sync.sync_scene(scene, capture=False)
    assert any("changed since it was last captured" in w for w in sync.last_warnings())
    got = render(scene, tmp_path / "b.exr", samples=4)
    assert got.mean() > 0.05 and np.array_equal(got, want)


def test_viewport_changes_are_followed_by_the_depsgraph_handler(lambert_image):
    """With the handlers registered, adding a light, removing it and editing the world are
    followed after the next depsgraph update, with no sync call (background mode: the world is
    captured at once)."""
    mat = material.build_material("Scene viewport", lambert_image)
    scene = overhead_scene("Viewport", mat)
    add_light(scene, "SUN", energy=1.0)
    sync.sync_material(mat, scene)

    def slots():
        group = mat.node_tree.nodes["BRDF Slices Scene"].node_tree
        return sorted(n.name for n in group.nodes if n.name.startswith(("Light ", "World ")))

    assert slots() == ["Light 0"]
    sync.register()
    try:
        point = add_light(scene, "POINT", energy=5.0)
        scene.view_layers[0].update()
        assert slots() == ["Light 0", "Light 1"]
        bpy.data.objects.remove(point)
        scene.view_layers[0].update()
        assert slots() == ["Light 0"]
        background = scene.world.node_tree.nodes["Background"]
        background.inputs["Strength"].default_value = 1.0
        background.inputs["Color"].default_value = (0.1, 0.2, 0.3, 1.0)
        scene.view_layers[0].update()
        assert len(slots()) == 1 + material.WORLD_SLOTS
    finally:
        sync.unregister()
