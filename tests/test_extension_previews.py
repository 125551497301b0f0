"""The built zip in the running Blender (5.2 LTS here, 5.3 and 4.5 LTS in the compatibility runs):
installed offline with ``package_install_files``, a measurement imported, and its OSL and EEVEE
previews compared with its Cycles node-group preview (issue 10: >= 40 dB and >= 30 dB).

Run in the session's EEVEE subprocess, after its other jobs (conftest.eevee_jobs; EEVEE aborts a
process without EGL, facts §7); the tests read its result.
"""

import pytest

from extension_harness import ADDON, built_zip, eevee_job, job_result, make_data

pytestmark = [pytest.mark.blender, pytest.mark.compat]

SCENARIO = r"""
import importlib, os, sys
import numpy as np
import bpy
R = {"version": bpy.app.version_string}
bpy.ops.wm.read_factory_settings(use_empty=True)
R["install"] = sorted(bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                                enable_on_install=True))
metrics = importlib.import_module("ADDON.core.metrics")
bpy.ops.import_scene.brdf_slices(filepath=meas_path)
mat = bpy.data.materials[-1]
osl_mat = mat.copy()
osl_mat.name = mat.name + " OSL"

def preview(material, engine, light):
    bpy.ops.brdf_slices.render_preview(material=material.name, engine=engine, light=light, size=64, samples=1)
    image = material.brdf_slices.preview_image
    px = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    return px.reshape(image.size[1], image.size[0], 4)[..., :3].astype(np.float64)

try:
    bpy.ops.brdf_slices.create_material(material=osl_mat.name, shader="osl")
    R["created"] = True
    for light in ("front", "left"):
        nodes = preview(mat, "cycles", light)
        R[f"max_{light}"] = float(nodes.max())
        R[f"osl_{light}"] = float(metrics.psnr(nodes, preview(osl_mat, "cycles", light)))
        R[f"eevee_{light}"] = float(metrics.psnr(nodes, preview(mat, "eevee", light)))
except Exception as error:  # reported by the tests, with the Blender version
    R["error"] = f"{type(error).__name__}: {error}"
result(R)
""".replace("ADDON", ADDON)


def _inputs(folder):
    return {"zip_path": built_zip(folder / "dist"), "meas_path": make_data(folder / "data")["meas_exr"]}


eevee_job("previews", SCENARIO, prepare=_inputs, installs=True)


@pytest.fixture(scope="module")
def previews(eevee_jobs):
    R = job_result(eevee_jobs, "previews")
    assert R["install"] == ["FINISHED"], R
    assert "error" not in R, f"Blender {R['version']}: {R['error']}"
    return R


@pytest.mark.parametrize("light", ["front", "left"])
def test_osl_preview_agrees_with_the_node_group(previews, light):
    assert previews[f"max_{light}"] > 0.01, "the node-group preview is black"
    value = previews[f"osl_{light}"]
    assert value >= 40.0, f"Blender {previews['version']}, {light}: OSL vs node group {value:.1f} dB"


@pytest.mark.parametrize("light", ["front", "left"])
def test_eevee_preview_agrees_with_cycles(previews, light):
    value = previews[f"eevee_{light}"]
    assert value >= 30.0, f"Blender {previews['version']}, {light}: EEVEE vs Cycles {value:.1f} dB"
