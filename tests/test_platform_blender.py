"""The Blender facts the code relies on (facts §7, docs/platform.md), checked in the running Blender.

The suite runs on bpy 5.2.4 and, in the compatibility runs, on 5.3.1 and 4.5.17, so each fact is
re-checked on every supported version; a Blender that changes one fails here first, by name.
"""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from brdf_slices.core import envmap  # noqa: E402  (after bpy)
from brdf_slices.core.formats.exr import read_exr  # noqa: E402
from brdf_slices.operators.commands import builder_path  # noqa: E402
from brdf_slices.shading import scene  # noqa: E402

pytestmark = [pytest.mark.blender, pytest.mark.compat]

VERSION = tuple(bpy.app.version)


def test_supported_version():
    assert VERSION >= (4, 5, 0), "blender_version_min is 4.5.0 (the oldest version tested)"


def test_bundled_modules_give_oslquery():
    """With the bpy module, oslquery (which the OSL script node needs) is importable only after
    ``expose_bundled_modules``."""
    scene.expose_bundled_modules()
    import oslquery  # noqa: F401  (the import is the check)


def test_eevee_engine_id_is_one_blender_offers():
    offered = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    engine = scene.engine_id("eevee")
    assert engine in offered
    assert engine == ("BLENDER_EEVEE" if VERSION >= (5, 0, 0) else "BLENDER_EEVEE_NEXT")


def test_raycast_node_from_5_1():
    """The Raycast shader node (shadows in the node group) exists from Blender 5.1 on."""
    assert hasattr(bpy.types, "ShaderNodeRaycast") == (VERSION >= (5, 1, 0))


def test_non_color_float_image_saves_exr_values_unchanged(tmp_path):
    """``Image.save`` keeps float values only with the Non-Color colour space; pixel rows run
    bottom-up in Blender and top-down in the file."""
    values = np.linspace(0.0, 3.0, 4 * 2 * 4, dtype=np.float32).reshape(2, 4, 4)  # rows bottom-up
    values[..., 3] = 1.0
    image = bpy.data.images.new("platform-check", 4, 2, float_buffer=True)
    try:
        image.colorspace_settings.name = "Non-Color"
        image.pixels.foreach_set(values.ravel())
        path = str(tmp_path / "check.exr")
        image.filepath_raw = path
        image.file_format = "OPEN_EXR"
        image.save()
    finally:
        bpy.data.images.remove(image)
    channels, _ = read_exr(path)
    np.testing.assert_allclose(channels["R"], values[::-1, :, 0], rtol=1e-3)  # half floats by default


def test_studio_light_worlds_inside_the_wheel():
    folder = envmap.studio_light_dir()
    assert folder is not None and folder.endswith(os.path.join("datafiles", "studiolights", "world"))
    assert f"{VERSION[0]}.{VERSION[1]}" in folder
    assert {"city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset"} <= set(
        envmap.studio_light_names())


def test_cli_command_registration():
    assert callable(bpy.utils.register_cli_command) and callable(bpy.utils.unregister_cli_command)


def test_extension_builder_inside_the_wheel():
    path = builder_path()
    assert os.path.isfile(path)
    assert os.sep + f"{VERSION[0]}.{VERSION[1]}" + os.sep in path


def test_render_result_pixels_are_empty_headless():
    """Renders are read back from the written file (``Render Result`` has no pixels headless)."""
    result = bpy.data.images.get("Render Result")
    assert result is None or len(result.pixels) == 0
