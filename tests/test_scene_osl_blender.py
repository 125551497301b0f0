"""The OSL shader in the test scene (issue 11) against the exact reference (core/scene_render.py).

Small images (40², a 32 × 16 world) in Cycles in this process.  Cycles' own Diffuse BSDF
checks the scene itself (calibration); the OSL shader on a metal and a fabric must reach 35 dB
at 64 samples, show the ball's shadow, and follow spot and area lights like Cycles does.
"""

import math
import os

import numpy as np
import pytest

from brdf_slices.core import envmap, lut, models, scene_render as sr
from brdf_slices.core.errors import BRDFSlicesError

pytestmark = [pytest.mark.blender, pytest.mark.compat]
bpy = pytest.importorskip("bpy")

from brdf_slices.shading import lights, material, nodes, osl, test_scene  # noqa: E402  (after bpy)
from brdf_slices.shading.scene import expose_bundled_modules  # noqa: E402

def psnr(image, reference, mask):
    a, r = image[mask].astype(np.float64), reference[mask].astype(np.float64)
    return 10.0 * np.log10(r.max() ** 2 / np.mean((a - r) ** 2))


@pytest.fixture(scope="module")
def world():
    return envmap.load_envmap("forest").downsample(32)


@pytest.fixture(scope="module")
def ts(world):
    return sr.TestScene(size=40).with_env(world, 0.3)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return str(tmp_path_factory.mktemp("scene"))


@pytest.fixture(scope="module")
def blender_scene(ts, folder):
    expose_bundled_modules()
    return test_scene.build_test_scene(ts, test_scene.diffuse_material("Test Scene Diffuse", (0.8, 0.6, 0.4)), folder)


@pytest.fixture(scope="module")
def reference(ts):
    """name -> (table, reference image, masks), computed once per module."""
    cache = {}

    def get(name):
        if name not in cache:
            brdf = models.tabulate(models.demo_materials()[name])
            cache[name] = (brdf,) + sr.render_scene(brdf, ts)
        return cache[name]
    return get


def osl_material(brdf, name, folder):
    path = os.path.join(folder, f"{name}_lut.exr")
    lut.write_lut(path, brdf)
    return material.build_material(name, nodes.load_lut_image(path), shader="osl")


def put_on_plane(scene, mat):
    plane = test_scene.plane_object(scene)
    plane.data.materials.clear()
    plane.data.materials.append(mat)


def scaled_world(ts):
    return envmap.EnvironmentMap(ts.env.pixels * ts.env_strength, name=ts.env.name)


def test_cycles_diffuse_bsdf_calibrates_the_scene(ts, blender_scene, folder):
    mat = test_scene.diffuse_material("Test Scene Diffuse", (0.8, 0.6, 0.4))
    put_on_plane(blender_scene, mat)
    ref, masks = sr.render_scene(sr.lambertian((0.8, 0.6, 0.4)), ts)
    pixels = test_scene.render_test_scene(blender_scene, os.path.join(folder, "diffuse.exr"), samples=128)
    plane = masks["plane"]
    np.testing.assert_allclose(pixels[plane].mean(axis=0), ref[plane].mean(axis=0), rtol=0.005)
    assert psnr(pixels, ref, plane) >= 30.0
    assert psnr(pixels, ref, masks["sphere"]) >= 30.0  # the ball is Lambertian and shadowed by the plane


@pytest.mark.parametrize("name,diffuse", [("metal_brushed_steel", False), ("fabric_twill_red", True)])
def test_osl_converges_to_the_exact_direct_lighting(ts, blender_scene, folder, reference, name, diffuse):
    brdf, ref, masks = reference(name)
    mat = osl_material(brdf, f"Test Scene {name}", folder)
    put_on_plane(blender_scene, mat)
    found, warnings = lights.scene_lights(blender_scene)
    assert sorted(light.kind for light in found) == ["POINT", "SUN"] and not warnings
    osl.set_scene_lights(material.brdf_node(mat), found, scaled_world(ts), folder=folder)
    plane = masks["plane"]
    pixels = test_scene.render_test_scene(blender_scene, os.path.join(folder, f"{name}.exr"), samples=64)
    value = psnr(pixels, ref, plane)
    assert value >= 35.0, f"{name}: {value:.1f} dB"
    # the sun's shadow of the ball: as dark as the reference there (the world's and point light's share)
    d = sr.shadow_centre(ts) - np.asarray(ts.camera_position)
    row, col = np.unravel_index(np.argmax(sr.camera_rays(ts) @ (d / np.linalg.norm(d))), plane.shape)
    block = (slice(row - 1, row + 2), slice(col - 1, col + 2), 1)
    assert plane[block[:2]].all()
    assert pixels[block].mean() == pytest.approx(float(ref[block].mean()), rel=0.1)
    if diffuse:  # on the fabric the sun's share is most of the light: the shadow is plain to see
        assert ref[block].mean() < 0.6 * float(np.median(ref[plane][:, 1]))


def test_median_cut_points_as_the_world(ts, blender_scene, folder, reference):
    """The world given as fixed median-cut directions (what a caller without the map has)."""
    brdf, ref, masks = reference("fabric_twill_red")
    mat = osl_material(brdf, "Test Scene points", folder)
    put_on_plane(blender_scene, mat)
    found, _ = lights.scene_lights(blender_scene)
    osl.set_scene_lights(material.brdf_node(mat), found, envmap.median_cut(scaled_world(ts), 256), folder=folder)
    pixels = test_scene.render_test_scene(blender_scene, os.path.join(folder, "points.exr"), samples=64)
    assert psnr(pixels, ref, masks["plane"]) >= 33.0


@pytest.mark.parametrize("kind,spread", [("SPOT", None), ("AREA", None), ("AREA", 60.0)])
def test_spot_and_area_lights_as_cycles_does(folder, kind, spread):
    """A Lambertian table in OSL against Cycles' Diffuse BSDF under a spot (cone, blend) and an
    area light (rectangle, sampled; 180° or Cycles' soft-box spread), with the ball's shadow."""
    ts = sr.TestScene(size=32, sun_irradiance=(0, 0, 0), point_intensity=(0, 0, 0))
    rho = (0.7, 0.5, 0.3)
    scene = test_scene.build_test_scene(ts, test_scene.diffuse_material("Test Scene Lambert", rho), folder,
                                        name=f"Test Scene {kind} {spread}")
    from mathutils import Euler, Matrix
    data = bpy.data.lights.new(f"Test {kind}", kind)
    data.energy = 200.0
    if kind == "SPOT":
        data.spot_size, data.spot_blend, data.shadow_soft_size = math.radians(50.0), 0.4, 0.0
    else:
        data.shape, data.size, data.size_y = "RECTANGLE", 1.2, 0.6
        if spread is not None:
            data.spread = math.radians(spread)
    obj = bpy.data.objects.new(f"Test {kind}", data)
    scene.collection.objects.link(obj)
    for other in scene.objects:
        if other.type == "LIGHT" and other is not obj:
            other.hide_render = True
    obj.matrix_world = Matrix.Translation((-0.5, -0.8, 2.2)) @ Euler(
        (math.radians(25.0), math.radians(-15.0), 0.3)).to_matrix().to_4x4()
    cycles = test_scene.render_test_scene(scene, os.path.join(folder, f"{kind}-diffuse.exr"), samples=128)
    mat = osl_material(sr.lambertian(rho), f"Test Scene Lambert {kind}", folder)
    put_on_plane(scene, mat)
    found, _ = lights.scene_lights(scene)
    assert [light.kind for light in found] == [kind]
    osl.set_scene_lights(material.brdf_node(mat), found, None, folder=folder)
    pixels = test_scene.render_test_scene(scene, os.path.join(folder, f"{kind}-osl.exr"), samples=128)
    plane = sr.render_scene(sr.lambertian(rho), ts)[1]["plane"]
    assert cycles[plane].max() > 0.05
    assert psnr(pixels, cycles, plane) >= 38.0
    if spread is not None:
        assert found[0].spread == pytest.approx(math.radians(spread))


def test_light_tables_are_named_by_content(ts, folder):
    mat = osl_material(models.tabulate(models.demo_fabric()), "Test Scene tables", folder)
    node = material.brdf_node(mat)
    sun = lights.SceneLight("Sun", "SUN", (1.0, 1.0, 1.0), (0, 0, 0), (0.0, 0.0, -1.0), 0.0)
    sub = os.path.join(folder, "tables")
    os.mkdir(sub)
    first = osl.set_scene_lights(node, [sun], scaled_world(ts), folder=sub)
    assert len(first) == 3 and node.inputs["SceneLightCount"].default_value == 1
    pool_size = node.inputs["EnvPoolSize"].default_value  # the world drawn by energy (nodes.world_pool)
    assert pool_size == 4 * 32 * 16 and node.inputs["EnvRegionCount"].default_value == 0
    stamp = [os.stat(p).st_mtime_ns for p in first]
    assert osl.set_scene_lights(node, [sun], scaled_world(ts), folder=sub) == first
    assert [os.stat(p).st_mtime_ns for p in first] == stamp  # nothing rewritten
    brighter = lights.SceneLight("Sun", "SUN", (2.0, 2.0, 2.0), (0, 0, 0), (0.0, 0.0, -1.0), 0.0)
    second = osl.set_scene_lights(node, [brighter], None, folder=sub)
    assert len(second) == 1 and second[0] != first[0]
    assert node.inputs["EnvPoolSize"].default_value == 0 and node.inputs["EnvMap"].default_value == ""
    osl.clear_scene_lights(node)
    assert node.inputs["SceneLightCount"].default_value == 0
    with pytest.raises(BRDFSlicesError, match="EnvironmentMap"):
        osl.set_scene_lights(node, [], "forest", folder=sub)
    with pytest.raises(BRDFSlicesError, match="cannot follow"):
        osl.set_scene_lights(node, [lights.SceneLight("Mesh", "MESH", (1, 1, 1), (0, 0, 0), (0, 0, -1), 0.0)], None,
                             folder=sub)
    with pytest.raises(BRDFSlicesError, match="does not exist"):
        osl.set_scene_lights(node, [], None, folder=os.path.join(folder, "missing"))


def test_a_node_of_an_older_shader_gets_the_new_inputs(folder):
    mat = osl_material(models.tabulate(models.demo_fabric()), "Test Scene old node", folder)
    node = material.brdf_node(mat)
    lut_path = node.inputs["Lut"].default_value
    text = bpy.data.texts.new("old_brdf_lut.osl")  # a shader of before issue 11: no scene inputs
    text.from_string('shader brdf_lut(string Lut = "", int LightCount = 0, output color Color = 0) { Color = 0; }')
    scene = bpy.context.scene
    engine, scene.render.engine = scene.render.engine, "CYCLES"
    try:
        node.script = text
    finally:
        scene.render.engine = engine
    assert "SceneLights" not in node.inputs
    osl.set_scene_lights(node, [], None, folder=folder)
    assert "SceneLights" in node.inputs and node.inputs["Lut"].default_value == lut_path
