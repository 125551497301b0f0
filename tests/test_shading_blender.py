"""The shaders in Blender against the reference renderer (issue 4 acceptance), in bpy 5.0.1.

Cycles runs in this process (tests/conftest.py has set Blender's folders); EEVEE runs in a
subprocess through the CLI (facts §7: without EGL the whole process aborts).  PSNR is over the
pixels within radius 0.96 (core.render.psnr).
"""

import math
import os

import numpy as np
import pytest

from brdf_slices import cli
from brdf_slices.core import envmap, lut, render
from brdf_slices.core.formats.exr import read_exr

from extension_harness import eevee_job
from test_lut import ward_table

pytestmark = [pytest.mark.blender, pytest.mark.compat]
bpy = pytest.importorskip("bpy")

from brdf_slices.shading import commands, material, nodes, scene  # noqa: E402  (after bpy)


def fabric():
    try:
        from brdf_slices.core import models
        return models.tabulate(models.demo_fabric(), name="demo_fabric")
    except ImportError:
        return ward_table()


@pytest.fixture(scope="module")
def brdf():
    return fabric()


@pytest.fixture(scope="module")
def lut_image(brdf, tmp_path_factory):
    path = tmp_path_factory.mktemp("lut") / "fabric_lut.exr"
    lut.write_lut(path, brdf)
    return nodes.load_lut_image(path)


@pytest.fixture(scope="module")
def preview(tmp_path_factory):
    return scene.setup_preview_scene(128, name="BRDF Slices Test Preview")


@pytest.fixture(scope="module")
def env(shared_envmaps_or_none):
    return shared_envmaps_or_none


GRACE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "envmaps",
                     "grace.hdr")


@pytest.fixture(scope="module")
def shared_envmaps_or_none():
    return envmap.load_envmap(GRACE if os.path.isfile(GRACE) else "forest")


def read(path):
    channels, _ = read_exr(path)
    return np.stack([channels[c] for c in "RGB"], axis=-1)


@pytest.mark.parametrize("shader,filtering", [("nodes", "closest"), ("nodes", "linear"), ("osl", "closest")])
def test_cycles_suns_match_reference(brdf, lut_image, preview, tmp_path, shader, filtering):
    mat = material.build_material(f"Test {shader} {filtering}", lut_image, shader=shader, filtering=filtering)
    for light in ("front", "left"):
        out = tmp_path / f"{light}.exr"
        pixels = scene.render_preview(mat, out, light=light, size=128, scene=preview)
        ref = render.render_preview(brdf, light=light, size=128)
        assert np.array_equal(read(out), pixels)
        value = render.psnr(pixels, ref)
        assert value >= 40.0, f"{shader}/{filtering} {light}: {value:.1f} dB"
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".")]


def test_tangent_rotation_and_sun_drivers(brdf, lut_image, preview, tmp_path):
    ref = render.render_preview(brdf, light="left", size=64, tangent_rotation=30.0)
    for shader in ("osl", "nodes"):
        mat = material.build_material(f"Test rotation {shader}", lut_image, shader=shader, rotation=0.0)
        pixels = scene.render_preview(mat, tmp_path / "r.exr", light="left", size=64, tangent_rotation=30.0,
                                      scene=preview)
        assert material.brdf_node(mat).inputs["Rotation"].default_value == pytest.approx(math.radians(30.0))
        assert render.psnr(pixels, ref) >= 40, shader
    # the sun inputs follow the Sun object through drivers: turn the left sun to the front
    sun = preview.objects[f"{preview.name} Sun left"]
    try:
        sun.rotation_euler = (math.radians(90.0), 0.0, 0.0)
        sun.data.energy = 2.0
        pixels = scene.render_preview(mat, tmp_path / "d.exr", light="left", size=64, tangent_rotation=0.0,
                                      scene=preview)
    finally:
        sun.rotation_euler = (math.radians(90.0), 0.0, math.radians(-60.0))
        sun.data.energy = 1.0
    assert render.psnr(pixels, 2.0 * render.render_preview(brdf, light="front", size=64)) >= 40


def test_environment_nodes_and_osl(brdf, lut_image, preview, env, tmp_path):
    size = 64
    ref = render.render_preview(brdf, env=env, size=size)
    for shader, minimum in (("nodes", 30.0), ("osl", 35.0)):
        mat = material.build_material(f"Test env {shader}", lut_image, shader=shader)
        pixels = scene.render_preview(mat, tmp_path / f"{shader}.exr", light=None, env=env, size=size,
                                      scene=preview)
        value = render.psnr(pixels, ref)
        assert value >= minimum, f"{shader} under {env.name}: {value:.1f} dB"
    # the light list is named after its content (OSL caches textures by file name)
    lists = [f for f in os.listdir(tmp_path) if f.endswith(".exr") and "_lights" in f]
    assert len(lists) == 1 and lists[0].startswith(env.name + "-")
    dimmer = envmap.EnvironmentMap(env.pixels * 0.5, name=env.name)
    material.set_material_environment(mat, dimmer, lights_folder=str(tmp_path))
    assert len([f for f in os.listdir(tmp_path) if "_lights" in f]) == 2
    # removing the environment leaves the suns only
    material.set_material_environment(mat, None)
    pixels = scene.render_preview(mat, tmp_path / "front.exr", light="front", size=size, scene=preview)
    assert render.psnr(pixels, render.render_preview(brdf, light="front", size=size)) >= 40


def test_groups_and_images_are_reused(lut_image, env):
    material.build_material("Test reuse A", lut_image)
    groups = set(bpy.data.node_groups.keys())
    images = len(bpy.data.images)
    a = material.build_material("Test reuse A", lut_image, rotation=0.5)
    b = material.build_material("Test reuse B", lut_image)
    assert set(bpy.data.node_groups.keys()) == groups and len(bpy.data.images) == images
    assert material.brdf_node(a).node_tree is material.brdf_node(b).node_tree
    assert nodes.load_lut_image(bpy.path.abspath(lut_image.filepath)) is lut_image
    assert lut_image.colorspace_settings.name == "Non-Color"
    material.set_material_environment(a, env, n_lights=8)
    material.set_material_environment(b, env, n_lights=8)
    assert a.node_tree.nodes["BRDF Slices Environment"].node_tree is b.node_tree.nodes[
        "BRDF Slices Environment"].node_tree
    assert len([m for m in bpy.data.materials if m.name.startswith("Test reuse A")]) == 1


def test_bad_requests(lut_image, preview, tmp_path):
    from brdf_slices.core.errors import BRDFSlicesError
    with pytest.raises(BRDFSlicesError, match="unknown shader"):
        material.build_material("Test bad", lut_image, shader="glsl")
    mat = material.build_material("Test bad", lut_image, shader="osl")
    with pytest.raises(BRDFSlicesError, match="Cycles only"):
        scene.render_preview(mat, tmp_path / "x.exr", engine="eevee", scene=preview)
    with pytest.raises(BRDFSlicesError, match="not found"):
        nodes.load_lut_image(tmp_path / "missing.exr")
    with pytest.raises(BRDFSlicesError, match="output folder"):
        scene.render_preview(mat, tmp_path / "no" / "x.exr", scene=preview)


def test_cli_bake_render_and_reference(brdf, tmp_path):
    from brdf_slices.core import io
    src = tmp_path / "fabric.bin"
    io.write_brdf(src, brdf)
    assert cli.main(["bake", str(src), "-o", str(tmp_path / "lut.exr")]) == 0
    assert np.array_equal(lut.read_lut(tmp_path / "lut.exr").values, brdf.values.astype(np.float32))
    args = ["--light", "left", "--size", "64", "--tangent-rotation", "15"]
    assert cli.main(["reference-render", str(tmp_path / "lut.exr"), "-o", str(tmp_path / "ref.exr"), *args]) == 0
    assert cli.main(["render", str(src), "-o", str(tmp_path / "cy.exr"), "--shader", "osl", *args]) == 0
    assert cli.main(["render", str(src), "-o", str(tmp_path / "cy.png"), *args]) == 0
    assert (tmp_path / "cy.png").read_bytes()[:4] == b"\x89PNG"
    assert render.psnr(read(tmp_path / "cy.exr"), read(tmp_path / "ref.exr")) >= 40
    assert cli.main(["render", str(src), "-o", str(tmp_path / "x.exr"), "--engine", "eevee", "--shader", "osl"]) == 1


eevee_job("shading", f"""
    import os
    from brdf_slices import cli
    from brdf_slices.core import envmap, io, models
    src = os.path.join(folder, "fabric.bin")
    io.write_brdf(src, models.tabulate(models.demo_fabric(), name="demo_fabric"))
    env = envmap.load_envmap({GRACE!r} if os.path.isfile({GRACE!r}) else "forest").source
    renders = {{"front": ["--light", "front"], "left": ["--light", "left"], "env": ["--env", env, "--size", "64"]}}
    for name, args in renders.items():
        argv = ["render", src, "-o", os.path.join(folder, "eevee_" + name + ".exr"), "--engine", "eevee", *args]
        assert cli.main(argv) == 0, argv
""")


def test_eevee_nodes_in_subprocess(brdf, env, eevee_jobs):
    """EEVEE (node group, closest filtering): suns at 128² and the environment (32 median-cut
    lights, near EEVEE's 64 KiB uniform limit) at 64², through the CLI in the session's EEVEE
    subprocess (conftest.eevee_jobs)."""
    folder, error = eevee_jobs["shading"]
    assert error is None, error
    outs = {light: folder / f"eevee_{light}.exr" for light in ("front", "left", "env")}
    for light in ("front", "left"):
        value = render.psnr(read(outs[light]), render.render_preview(brdf, light=light, size=128))
        assert value >= 35.0, f"EEVEE {light}: {value:.1f} dB"
    value = render.psnr(read(outs["env"]), render.render_preview(brdf, env=env, size=64))
    assert value >= 30.0, f"EEVEE under {env.name}: {value:.1f} dB"


def test_envmap_pixels_match_blender(shared_envmaps_or_none):
    """core.envmap decodes .hdr (mantissa·2^(e−136)) and .exr exactly as Blender loads them."""
    sources = [envmap.studio_light_dir() + "/forest.exr"]
    if shared_envmaps_or_none.source.endswith(".hdr"):
        sources.append(shared_envmaps_or_none.source)
    for source in sources:
        image = bpy.data.images.load(source, check_existing=True)
        image.colorspace_settings.name = "Linear Rec.709"
        w, h = image.size
        px = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(px)
        px = px.reshape(h, w, 4)[::-1, :, :3]  # Blender's rows run bottom-up
        assert np.array_equal(px, envmap.load_envmap(source).pixels), source


def test_other_grid(preview, tmp_path):
    """A finer θ / coarser φ grid than UTIA's goes through the same LUT layout and shaders."""
    from brdf_slices.core.brdf import Grid
    brdf = ward_table(Grid.regular(10.0, 15.0, 80.0))
    lut.write_lut(tmp_path / "grid.exr", brdf)
    image = nodes.load_lut_image(tmp_path / "grid.exr")
    ref = render.render_preview(brdf, light="left", size=64, tangent_rotation=20.0)
    for shader in ("nodes", "osl"):
        mat = material.build_material(f"Test grid {shader}", image, shader=shader, rotation=math.radians(20.0))
        pixels = scene.render_preview(mat, tmp_path / f"{shader}.exr", light="left", size=64, scene=preview)
        assert render.psnr(pixels, ref) >= 40, shader
