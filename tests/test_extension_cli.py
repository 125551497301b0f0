"""The headless side: ``./brdfslices material MEAS -o FILE.blend`` (through the bpy module) and
``scripts/run.py`` (the ``blender -b -P`` entry), on good and bad input.  The saved .blend is
rendered in a fresh Blender process and compared with the numpy reference renderer."""

import os
import subprocess
import sys

import pytest

from extension_harness import REPO, blender_env, make_data, run_script

pytestmark = pytest.mark.blender

RENDER = r"""
import os, sys
import numpy as np
import bpy
blend, meas = sys.argv[1:3]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
scene.render.resolution_x = scene.render.resolution_y = 48
scene.cycles.samples = 2
out = os.path.join(os.path.dirname(blend), "render.exr")
scene.render.filepath = out
scene.render.use_file_extension = False
bpy.ops.render.render(write_still=True)
from brdf_slices.core import io, reconstruct, render
from brdf_slices.core.formats.exr import read_exr
from brdf_slices.operators import storage
ch, _ = read_exr(out)
image = np.stack([ch[c] for c in "RGB"], axis=-1)
mat = bpy.data.materials["fabric"]
brdf = reconstruct.reconstruct(storage.load(mat), "hybrid", min_delta_theta=30)  # as the material was built
reference = render.render_preview(brdf, light=["front", "left"], size=48)
lut = bpy.data.images[mat["brdf_slices_lut"]]
result({"psnr": float(render.psnr(image, reference)), "objects": sorted(o.name for o in scene.objects),
        "lut_path": lut.filepath, "lut_exists": os.path.isfile(bpy.path.abspath(lut.filepath)),
        "samples_equal": bool(np.array_equal(storage.load(mat).samples(), io.read_measurement(meas).samples()))})
"""


def run(args, tmp_path, cwd=REPO):
    env = blender_env(tmp_path / "user", tmp_path / "tmp")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=str(cwd),
                          timeout=300)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return make_data(tmp_path_factory.mktemp("data"))


def test_material_command_writes_a_blend_that_renders_like_the_reference(data, tmp_path):
    out = tmp_path / "out" / "fabric.blend"
    proc = run(["-m", "brdf_slices.cli", "material", data["meas_exr"], "-o", str(out), "--method", "hybrid",
                "--param", "min_delta_theta=30"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert out.is_file()
    luts = [f for f in os.listdir(out.parent) if f.endswith(".exr")]
    assert len(luts) == 1 and luts[0].startswith("fabric-"), luts
    assert '"method": "hybrid"' in proc.stdout
    R, _ = run_script(RENDER, [out, data["meas_exr"]], tmp_path / "user2", tmp_path / "tmp2")
    assert R["lut_path"] == "//" + luts[0] and R["lut_exists"]
    assert R["samples_equal"]
    assert any(name.endswith("Sphere") for name in R["objects"])
    assert R["psnr"] >= 40.0, R


@pytest.mark.parametrize("key", ["bad_truncated_bin", "bad_missing", "bad_lut"])
def test_material_command_on_bad_input_fails_and_writes_nothing(data, tmp_path, key):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    proc = run(["-m", "brdf_slices.cli", "material", data[key], "-o", str(out_dir / "x.blend")], tmp_path)
    assert proc.returncode == 1
    assert "brdfslices: error:" in proc.stderr and os.path.basename(data[key]) in proc.stderr, proc.stderr
    assert os.listdir(out_dir) == []


def test_material_command_rejects_unknown_parameter(data, tmp_path):
    out_dir = tmp_path / "out"
    proc = run(["-m", "brdf_slices.cli", "material", data["meas_csv"], "-o", str(out_dir / "x.blend"),
                "--method", "linear", "--param", "width=3"], tmp_path)
    assert proc.returncode == 1 and "width" in proc.stderr, proc.stderr
    assert not out_dir.exists() or os.listdir(out_dir) == []


def test_run_script_exit_codes(data, tmp_path):
    script = str(REPO / "scripts" / "run.py")
    out = tmp_path / "a" / "full.blend"
    good = run([script, "--", "material", data["brdf_bin"], "-o", str(out)], tmp_path, cwd=tmp_path)
    assert good.returncode == 0, good.stdout + good.stderr
    assert out.is_file()
    bad = run([script, "--", "material", data["bad_text_exr"], "-o", str(tmp_path / "b" / "x.blend")], tmp_path,
              cwd=tmp_path)
    assert bad.returncode != 0 and "text.exr" in bad.stderr
    usage = run([script, "--", "no-such-command"], tmp_path, cwd=tmp_path)
    assert usage.returncode != 0


def test_demo_stage_saves_demo_blend(data, tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    code = ("import sys; from brdf_slices.operators.commands import demo_stage; "
            "r = demo_stage(sys.argv[1], None, sys.argv[2]); print(r['material'])")
    proc = run(["-c", code, str(out), data["meas_exr"]], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "demo.blend").is_file() and "demo_fabric" in proc.stdout
    assert [f for f in os.listdir(out) if f.endswith(".exr")][0].startswith("demo_fabric-")
