"""``./brdfslices library`` with real bpy in subprocesses (issue 6): export a small library with
a corrupted input among good ones, reopen it (moved elsewhere) in a fresh factory-settings Blender,
append a material, render it and compare with the render made before export; a second run changes
nothing; a changed input is exported again without touching the rest or foreign assets; the
operator of the installed extension; the same batch on a Dask LocalCluster of 2 worker processes."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from extension_harness import REPO, blender_env, built_zip, make_data, run_script

pytestmark = pytest.mark.blender

FOREIGN_CATALOG = "0b0b0b0b-0000-4000-8000-000000000000:Someone/Else:Someone-Else\n"


def cli(args, tmp_path, name):
    env = blender_env(tmp_path / f"user-{name}", tmp_path / f"tmp-{name}")
    return subprocess.run([sys.executable, "-m", "brdf_slices.cli", "library", *map(str, args), "--no-progress"],
                          capture_output=True, text=True, env=env, cwd=str(REPO), timeout=300)


def snapshot(folder):
    """rel path -> (sha256, mtime_ns) of every file under ``folder``."""
    out = {}
    for root, _, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = (hashlib.sha256(fh.read()).hexdigest(), os.stat(p).st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    root = tmp_path_factory.mktemp("library")
    data = make_data(root / "data")
    inputs = root / "inputs"
    inputs.mkdir()
    for key in ("meas_exr", "brdf_bin", "bad_truncated_bin", "bad_text_exr"):
        shutil.copy(data[key], inputs / os.path.basename(data[key]))
    out = root / "lib"
    (out / "foreign").mkdir(parents=True)
    (out / "foreign" / "foreign.blend").write_bytes(b"not ours")
    (out / "blender_assets.cats.txt").write_text("VERSION 1\n\n" + FOREIGN_CATALOG)
    first = cli([inputs, "-o", out, "--jobs", "2"], root, "first")
    snap = snapshot(out)
    second = cli([inputs, "-o", out, "--jobs", "2"], root, "second")
    return {"root": root, "inputs": inputs, "out": out, "first": first, "second": second, "snap": snap,
            "snap2": snapshot(out), "manifest": json.loads((out / "brdf_slices_library.json").read_text())}


def test_export_reports_the_corrupted_inputs_and_exports_the_good_ones(lib):
    p = lib["first"]
    assert p.returncode == 1, p.stdout + p.stderr  # some inputs failed
    assert "4 inputs: 2 done, 0 skipped, 2 failed" in p.stdout, p.stdout + p.stderr[-3000:]
    assert "truncated: " in p.stdout and "truncated.bin" in p.stdout and "text.exr" in p.stdout
    files = sorted(os.path.relpath(os.path.join(r, f), lib["out"]) for r, _, fs in os.walk(lib["out"]) for f in fs)
    for name in ("fabric_meas", "fabric_full"):
        assert f"{name}/{name}.blend" in files and f"{name}/{name}_mosaic.exr" in files
        assert f"{name}/{name}.bin" in files and f"{name}/{name}-preview.exr" in files
        assert any(f.startswith(f"{name}/{name}-") and f.endswith(".exr") and "preview" not in f for f in files)
    assert not any(".brdf_slices-staging" in f or f.endswith(".tmp") for f in files), files
    assert not any("truncated" in f or f.startswith("text") for f in files)
    # what it does not own is left alone; the catalog file keeps the other catalog
    assert (lib["out"] / "foreign" / "foreign.blend").read_bytes() == b"not ours"
    cats = (lib["out"] / "blender_assets.cats.txt").read_text()
    assert FOREIGN_CATALOG in cats and ":BRDF Slices:BRDF Slices" in cats
    entries = lib["manifest"]["entries"]
    assert sorted(os.path.basename(k) for k in entries) == ["fabric_full.bin", "fabric_meas.exr"]
    meta = entries[str(lib["inputs"] / "fabric_meas.exr")]["metadata"]
    assert meta["alpha"] == 180.0 and meta["beta"] == 180.0 and meta["source_kind"] == "measurement"
    assert meta["quality"]["sample_residual"] < 1e-6 and meta["anisotropy"] > 0.05
    assert meta["anisotropy_axis_deg"] is not None
    full = entries[str(lib["inputs"] / "fabric_full.bin")]["metadata"]  # the same fabric, tabulated
    assert full["source_kind"] == "tabulated BRDF" and full["alpha"] is None
    assert abs(full["anisotropy"] - meta["anisotropy"]) < 0.02
    assert abs((full["anisotropy_axis_deg"] - meta["anisotropy_axis_deg"] + 90) % 180 - 90) < 2.0


def test_second_run_changes_nothing(lib):
    p = lib["second"]
    assert "4 inputs: 0 done, 2 skipped, 2 failed" in p.stdout, p.stdout + p.stderr[-3000:]
    assert lib["snap2"] == lib["snap"]  # same files, same bytes, same modification times


REOPEN = r"""
import os, sys
import numpy as np
import bpy
blend, preview, cats = sys.argv[1:4]
bpy.ops.wm.read_factory_settings(use_empty=True)
with bpy.data.libraries.load(blend, link=False, assets_only=True) as (src, dst):
    assets = list(src.materials)
    dst.materials = list(src.materials)
mat = dst.materials[0]
appended = {"objects": len(bpy.data.objects), "scenes": len(bpy.data.scenes), "images": len(bpy.data.images)}
a = mat.asset_data
w, h = mat.preview.image_size
px = np.zeros(w * h * 4, np.float32)
mat.preview.image_pixels_float.foreach_get(px)
px = px.reshape(h, w, 4)
images = [(i.filepath, os.path.isfile(bpy.path.abspath(i.filepath, library=i.library))) for i in bpy.data.images]
from brdf_slices.shading import material as shading_material
lighting = mat.get(shading_material.LIGHTING)  # as appended, before the preview below drives its suns
drivers = bool(mat.node_tree.animation_data and mat.node_tree.animation_data.drivers)
from brdf_slices.shading import scene as sc
from brdf_slices.core import io, render
from brdf_slices.core.formats.exr import read_exr
from brdf_slices.operators import storage
pix = sc.render_preview(mat, os.path.join(os.environ["TMPDIR"], "again.exr"), light=["front", "left"], size=128,
                        samples=4)
ch, _ = read_exr(preview)
before = np.stack([ch[c] for c in "RGB"], -1)
folder = os.path.dirname(blend)
stem = os.path.splitext(os.path.basename(blend))[0]
b_bin = io.read_brdf(os.path.join(folder, stem + ".bin"))
b_exr = io.read_brdf(os.path.join(folder, stem + "_mosaic.exr"))
result({"lighting": lighting, "drivers": drivers, "assets": assets, "catalog": a.catalog_id, "tags": sorted(t.name for t in a.tags),
        "description": a.description, "meta": {k: a[k] for k in a.keys()},
        "preview": [w, h], "preview_alpha_corner": float(px[0, 0, 3]), "preview_alpha_centre": float(px[h // 2, w // 2, 3]),
        "preview_max": float(px[..., :3].max()),
        "images": images, "stored": storage.load(mat) is not None, "appended": appended,
        "max_abs": float(np.abs(pix - before).max()), "psnr": float(render.psnr(pix, before)),
        "lit": float(before.max()), "bin_vs_mosaic": float(np.abs(b_bin.values - b_exr.values).max()),
        "bin_max": float(np.abs(b_bin.values).max())})
"""


def test_reopened_library_material_renders_like_before_export(lib, tmp_path):
    moved = tmp_path / "moved"  # relative paths: the library works from anywhere
    shutil.copytree(lib["out"], moved)
    R, proc = run_script(REOPEN, [moved / "fabric_meas" / "fabric_meas.blend",
                                  moved / "fabric_meas" / "fabric_meas-preview.exr",
                                  moved / "blender_assets.cats.txt"], tmp_path / "user", tmp_path / "tmp")
    cid = [line.split(":")[0] for line in (moved / "blender_assets.cats.txt").read_text().splitlines()
           if line.endswith(":BRDF Slices:BRDF Slices")]
    assert R["assets"] == ["fabric_meas"] and R["catalog"] == cid[0]
    assert R["lighting"] == "scene" and not R["drivers"], "an asset is lit by the scene it is placed in (issue 11)"
    assert {"BRDF Slices", "measurement", "anisotropic"} <= set(R["tags"])
    for key in ("source_file", "source_sha256", "alpha", "beta", "method", "quality", "anisotropy",
                "anisotropy_axis_deg", "rotation_deg"):
        assert key in R["meta"], (key, R["meta"])
    assert "α 180°" in R["description"]
    assert R["preview"] == [128, 128] and R["preview_alpha_corner"] == 0.0 and R["preview_alpha_centre"] == 1.0
    assert 0.5 < R["preview_max"] <= 1.0
    assert len(R["images"]) == 1 and R["images"][0][1], R["images"]  # the LUT beside the .blend
    assert str(moved) in R["images"][0][0]
    assert R["stored"] and R["appended"] == {"objects": 0, "scenes": 1, "images": 1}, R["appended"]  # nothing more
    assert R["lit"] > 0.05
    assert R["psnr"] >= 60.0, R  # same scene, same renderer: identical up to float noise
    assert R["bin_vs_mosaic"] <= 1e-6 * R["bin_max"]


def test_changed_input_is_exported_again_alone(lib, tmp_path):
    from brdf_slices.core import io
    out, inputs = lib["out"], lib["inputs"]
    before = snapshot(out)
    from brdf_slices.core.brdf import TabulatedBRDF
    brdf = io.read_brdf(str(inputs / "fabric_full.bin"))
    io.write_brdf(str(inputs / "fabric_full.bin"), TabulatedBRDF(brdf.grid, np.asarray(brdf.values) * 0.5,
                                                                 brdf.channels))
    p = cli([inputs / "fabric_full.bin", inputs / "fabric_meas.exr", "-o", out], tmp_path, "changed")
    assert p.returncode == 0 and "2 inputs: 1 done, 1 skipped, 0 failed" in p.stdout, p.stdout + p.stderr[-3000:]
    after = snapshot(out)
    for rel, value in before.items():
        if rel.startswith("fabric_meas") or rel.startswith("foreign") or rel == "blender_assets.cats.txt":
            assert after[rel] == value, rel
    old_lut = [r for r in before if r.startswith("fabric_full/fabric_full-") and "preview" not in r]
    new_lut = [r for r in after if r.startswith("fabric_full/fabric_full-") and "preview" not in r]
    assert len(old_lut) == len(new_lut) == 1 and old_lut != new_lut  # the stale LUT (owned) was removed
    assert after["fabric_full/fabric_full.blend"][0] != before["fabric_full/fabric_full.blend"][0]


OPERATOR = r"""
import os, sys
import bpy
zip_path, inputs, out = sys.argv[1:4]
bpy.ops.wm.read_factory_settings(use_empty=False)
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
mine = bpy.data.materials.new("fabric_meas")  # the user's own material of the same name
COLL = ("materials", "images", "node_groups", "objects", "meshes", "scenes", "worlds", "lights", "cameras")
counts = lambda: {c: len(getattr(bpy.data, c)) for c in COLL}
before = counts()
ret = bpy.ops.brdf_slices.export_library(inputs=inputs, output=out)
in_menu = any(getattr(f, "__name__", "") == "menu_export" for f in bpy.types.TOPBAR_MT_file_export._dyn_ui_initialize())
result({"ret": sorted(ret), "same": counts() == before, "mine": mine.name, "files": sorted(os.listdir(out)),
        "sub": sorted(os.listdir(os.path.join(out, "fabric_meas"))) if os.path.isdir(os.path.join(out, "fabric_meas")) else [],
        "menu": in_menu})
"""


def test_operator_of_the_installed_extension_leaves_the_open_file_unchanged(lib, tmp_path):
    zip_path = built_zip(tmp_path / "dist")
    out = tmp_path / "oplib"
    inputs = f"{lib['inputs'] / 'fabric_meas.exr'};{lib['inputs'] / 'text.exr'}"
    R, proc = run_script(OPERATOR, [zip_path, inputs, out], tmp_path / "user", tmp_path / "tmp")
    assert R["ret"] == ["FINISHED"] and R["same"] and R["mine"] == "fabric_meas", (R, proc.stderr[-3000:])
    assert "blender_assets.cats.txt" in R["files"] and "brdf_slices_library.json" in R["files"]
    assert "fabric_meas.blend" in R["sub"] and R["menu"]
    assert "text.exr" in proc.stderr or "text.exr" in proc.stdout  # the bad input is reported


def test_dask_local_cluster_runs_the_same_batch(lib, tmp_path):
    pytest.importorskip("distributed")  # not in the compatibility venvs
    from brdf_slices.core.formats.exr import read_exr
    out = tmp_path / "dask"
    p = cli([lib["inputs"], "-o", out, "--scheduler", "local", "--jobs", "2"], tmp_path, "dask")
    assert p.returncode == 1 and "4 inputs: 2 done, 0 skipped, 2 failed" in p.stdout, p.stdout + p.stderr[-3000:]
    entries = json.loads((out / "brdf_slices_library.json").read_text())["entries"]
    for key, entry in entries.items():
        if os.path.basename(key) == "fabric_meas.exr":
            ours = lib["manifest"]["entries"][key]
            assert sorted(entry["files"]) == sorted(ours["files"])
            for rel in entry["files"]:
                if rel.endswith((".bin", "_mosaic.exr")):
                    assert entry["files"][rel] == ours["files"][rel], rel  # byte-identical BRDF files
            a, _ = read_exr(str(out / "fabric_meas" / "fabric_meas-preview.exr"))
            b, _ = read_exr(str(lib["out"] / "fabric_meas" / "fabric_meas-preview.exr"))
            assert all(np.array_equal(a[c], b[c]) for c in "RGB")


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dask_scheduler_address_runs_the_batch_on_its_workers(lib, tmp_path):
    """A scheduler and a worker started with Dask's own command line on 127.0.0.1, as a cluster
    elsewhere would be; the export only gets the address."""
    pytest.importorskip("distributed")  # not in the compatibility venvs
    import time
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = _free_port()
    env = blender_env(tmp_path / "user-worker", tmp_path / "tmp-worker")
    procs = []
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--host", "127.0.0.1",
                                       "--nthreads", "1", "--nworkers", "1", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        time.sleep(1)  # the client waits for the scheduler, tasks wait for the worker
        out = tmp_path / "remote"
        p = cli([lib["inputs"] / "fabric_meas.exr", lib["inputs"] / "text.exr", "-o", out,
                 "--scheduler", f"tcp://127.0.0.1:{port}"], tmp_path, "remote")
    finally:
        for proc in reversed(procs):  # the worker first, while its scheduler answers (both at once: ~9 s)
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert p.returncode == 1 and "2 inputs: 1 done, 0 skipped, 1 failed" in p.stdout, p.stdout + p.stderr[-3000:]
    entry = json.loads((out / "brdf_slices_library.json").read_text())["entries"][str(lib["inputs"] / "fabric_meas.exr")]
    ours = lib["manifest"]["entries"][str(lib["inputs"] / "fabric_meas.exr")]
    assert entry["files"]["fabric_meas/fabric_meas.bin"] == ours["files"]["fabric_meas/fabric_meas.bin"]
