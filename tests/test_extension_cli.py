"""The headless side: ``./brdfslices material MEAS -o FILE.blend`` (through the bpy module) and
``scripts/run.py`` (the ``blender -b -P`` entry), on good and bad input.  The saved .blend is
rendered in a fresh Blender process and compared with the numpy reference renderer.  The commands
are independent processes: a module fixture runs them two at a time and the tests read their results."""

import functools
import os
import subprocess
import sys

import pytest

from extension_harness import REPO, blender_env, make_data, run_script, two_at_a_time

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


def _material(data, folder):
    """The material command on the measurement, then its .blend rendered in a fresh process."""
    out = folder / "out" / "fabric.blend"
    proc = run(["-m", "brdf_slices.cli", "material", data["meas_exr"], "-o", str(out), "--method", "hybrid",
                "--param", "min_delta_theta=30"], folder)
    if proc.returncode != 0 or not out.is_file():
        return {"proc": proc, "out": out}
    luts = [f for f in os.listdir(out.parent) if f.endswith(".exr")]  # before the render writes its own
    R, _ = run_script(RENDER, [out, data["meas_exr"]], folder / "user2", folder / "tmp2")
    return {"proc": proc, "out": out, "luts": luts, "R": R}


def _bad(key):
    def job(data, folder):
        (folder / "out").mkdir()
        return {"proc": run(["-m", "brdf_slices.cli", "material", data[key], "-o", str(folder / "out" / "x.blend")],
                            folder), "out": folder / "out"}
    return job


def _unknown_parameter(data, folder):
    return {"proc": run(["-m", "brdf_slices.cli", "material", data["meas_csv"], "-o", str(folder / "out" / "x.blend"),
                         "--method", "linear", "--param", "width=3"], folder), "out": folder / "out"}


def _run_script(args, out=None):
    """``scripts/run.py -- ARGS`` (data keys in ARGS replaced by their files), ``-o`` ``out`` inside its folder."""
    def job(data, folder):
        argv = [data.get(a, a) for a in args] + (["-o", str(folder / out)] if out else [])
        return {"proc": run([str(REPO / "scripts" / "run.py"), "--", *argv], folder, cwd=folder),
                "out": folder / out if out else None}
    return job


def _demo_stage(data, folder):
    out = folder / "demo"
    out.mkdir()
    code = ("import sys; from brdf_slices.operators.commands import demo_stage; "
            "r = demo_stage(sys.argv[1], None, sys.argv[2]); print(r['material'])")
    return {"proc": run(["-c", code, str(out), data["meas_exr"]], folder), "out": out}


JOBS = {  # the slowest first; each in its own folders
    "material": _material,
    "run_good": _run_script(["material", "brdf_bin"], "a/full.blend"),
    "demo": _demo_stage,
    "run_bad": _run_script(["material", "bad_text_exr"], "b/x.blend"),
    "run_usage": _run_script(["no-such-command"]),
    "unknown_parameter": _unknown_parameter,
    **{key: _bad(key) for key in ("bad_truncated_bin", "bad_missing", "bad_lut")},
}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return make_data(tmp_path_factory.mktemp("data"))


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory):
    """Every command of this module, two processes at a time (each is one core's work): name -> its
    result dict (``proc``, ``out`` and for the material its LUT files and render ``R``)."""
    folders = {name: tmp_path_factory.mktemp(name) for name in JOBS}
    return dict(zip(JOBS, two_at_a_time([functools.partial(job, data, folders[name]) for name, job in JOBS.items()])))


def test_material_command_writes_a_blend_that_renders_like_the_reference(runs):
    proc, out = runs["material"]["proc"], runs["material"]["out"]
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert out.is_file()
    luts = runs["material"]["luts"]
    assert len(luts) == 1 and luts[0].startswith("fabric-"), luts
    assert '"method": "hybrid"' in proc.stdout
    R = runs["material"]["R"]
    assert R["lut_path"] == "//" + luts[0] and R["lut_exists"]
    assert R["samples_equal"]
    assert any(name.endswith("Sphere") for name in R["objects"])
    assert R["psnr"] >= 40.0, R


@pytest.mark.parametrize("key", ["bad_truncated_bin", "bad_missing", "bad_lut"])
def test_material_command_on_bad_input_fails_and_writes_nothing(data, runs, key):
    proc, out_dir = runs[key]["proc"], runs[key]["out"]
    assert proc.returncode == 1
    assert "brdfslices: error:" in proc.stderr and os.path.basename(data[key]) in proc.stderr, proc.stderr
    assert os.listdir(out_dir) == []


def test_material_command_rejects_unknown_parameter(runs):
    proc, out_dir = runs["unknown_parameter"]["proc"], runs["unknown_parameter"]["out"]
    assert proc.returncode == 1 and "width" in proc.stderr, proc.stderr
    assert not out_dir.exists() or os.listdir(out_dir) == []


def test_run_script_exit_codes(runs):
    good = runs["run_good"]["proc"]
    assert good.returncode == 0, good.stdout + good.stderr
    assert runs["run_good"]["out"].is_file()
    bad = runs["run_bad"]["proc"]
    assert bad.returncode != 0 and "text.exr" in bad.stderr
    assert runs["run_usage"]["proc"].returncode != 0


def test_demo_stage_saves_demo_blend(runs):
    proc, out = runs["demo"]["proc"], runs["demo"]["out"]
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "demo.blend").is_file() and "demo_fabric" in proc.stdout
    assert [f for f in os.listdir(out) if f.endswith(".exr")][0].startswith("demo_fabric-")
