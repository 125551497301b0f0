"""Fault injection for the library export (issue 13): a run killed (SIGKILL) at seeded points -
while an asset file is half written, while the manifest is replaced, between the renames that
replace a material folder - or stopped by a full disk, a refused write or a vanished folder, then
run again, gives the library a clean run gives: the same assets, no duplicates, every .blend opens
with its asset data and preview, no stray temporary files; and what the library held before the
failed run is still there, complete.

The export runs in-process in small driver processes (bpy, ~1.5 s each); a kill is a real
SIGKILL of that process at the k-th fault point (``operators.library.FAULT``)."""

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from extension_harness import REPO, blender_env, make_data

pytestmark = pytest.mark.blender

OPTIONS = {"method": "linear", "preview_size": 32, "preview_samples": 1}

DRIVER = r"""
import errno, json, os, shutil, signal, sys
import numpy as np
import bpy
from brdf_slices.core import io
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.operators import library, pipeline

jobs_file, out_file = sys.argv[1:3]
library.worker_setup()
points, state = [], {"fault": None}


def fault(point):
    points.append(point)
    f = state["fault"]
    if f is None or len(points) != f["at"]:
        return
    if f["do"] == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if f["do"] == "vanish":
        shutil.rmtree(f["lib"])
        return
    code = {"enospc": errno.ENOSPC, "eacces": errno.EACCES}[f["do"]]
    raise OSError(code, os.strerror(code), os.path.join(f["lib"], "x"))


library.FAULT = fault
real_write = io.write_brdf


def write_brdf(path, brdf):  # an asset file half on disk at a fault point, then written whole
    real_write(path, brdf)
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)
    library._fault("half-written " + os.path.basename(path))
    real_write(path, brdf)


io.write_brdf = write_brdf


def inspect(lib):
    files = {}
    for root, dirs, names in os.walk(lib):
        for n in names:
            p = os.path.join(root, n)
            files[os.path.relpath(p, lib)] = library.batch.file_sha256(p)
    blends = {}
    for rel in files:
        if rel.endswith(".blend"):
            with pipeline.Transaction() as tx:
                with bpy.data.libraries.load(os.path.join(lib, rel), link=False, assets_only=True) as (src, dst):
                    dst.materials = list(src.materials)
                mat = dst.materials[0] if dst.materials else None
                px = np.zeros(32 * 32 * 4, np.float32)
                if mat is not None and mat.preview is not None:
                    mat.preview.image_pixels_float.foreach_get(px)
                blends[rel] = {"assets": len(dst.materials), "asset_data": mat is not None and mat.asset_data is not None,
                               "preview": list(mat.preview.image_size) if mat is not None and mat.preview else None,
                               "lit": float(px.reshape(-1, 4)[:, :3].max())}
                tx.remove_created()
    manifest = json.load(open(os.path.join(lib, library.MANIFEST))) if os.path.isfile(os.path.join(lib, library.MANIFEST)) else None
    on_disk = {d: library.read_entry(os.path.join(lib, d)) for d in (os.listdir(lib) if os.path.isdir(lib) else [])}
    return {"files": files, "blends": blends, "manifest": manifest,
            "on_disk": {d: e[1] for d, e in on_disk.items() if e is not None}}


out = []
for job in json.load(open(jobs_file)):
    if job["op"] == "copy":
        shutil.copy(job["src"], job["dst"])
        continue
    if job["op"] == "copytree":
        shutil.copytree(job["src"], job["dst"])
        continue
    if job["op"] == "inspect":
        out.append(inspect(job["lib"]))
        continue
    points.clear()
    state["fault"] = dict(job["fault"], lib=job["lib"]) if job.get("fault") else None
    try:
        results, _ = library.export_library(job["inputs"], job["lib"], in_process=True, progress=False, **job["options"])
        out.append({"points": list(points), "status": [[r.label, r.status, r.reason] for r in results]})
    except BRDFSlicesError as error:
        out.append({"points": list(points), "error": str(error)})
    state["fault"] = None
json.dump(out, open(out_file, "w"))
"""


def _driver(tmp_path, name, jobs):
    """Start a driver process on ``jobs``; returns (process, output file)."""
    (tmp_path / "driver.py").write_text(DRIVER)
    jobs_file, out = tmp_path / f"{name}-jobs.json", tmp_path / f"{name}-out.json"
    jobs_file.write_text(json.dumps(jobs))
    env = blender_env(tmp_path / "user", tmp_path / "tmp")
    proc = subprocess.Popen([sys.executable, str(tmp_path / "driver.py"), str(jobs_file), str(out)], env=env,
                            cwd=str(REPO), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return proc, out


def _run(tmp_path, name, jobs, timeout=240):
    proc, out = _driver(tmp_path, name, jobs)
    _, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0 and out.is_file(), (proc.returncode, err[-3000:])
    return json.loads(out.read_text())


def _export(lib, inputs, fault=None):
    return {"op": "export", "lib": str(lib), "inputs": [str(p) for p in inputs], "options": OPTIONS, "fault": fault}


def _same_library(got, ref):
    """The library ``got`` (inspect) equals the clean run's ``ref``: same files, manifest entries,
    BRDF bytes; every .blend one asset with asset data and a lit 32² preview; nothing temporary."""
    assert sorted(got["files"]) == sorted(ref["files"]), sorted(set(got["files"]) ^ set(ref["files"]))
    for rel, sha in ref["files"].items():
        if rel.endswith((".bin", "_mosaic.exr")):
            assert got["files"][rel] == sha, rel
    g, r = got["manifest"]["entries"], ref["manifest"]["entries"]
    assert sorted(g) == sorted(r)
    for key in r:
        for field in ("name", "folder", "input_sha256", "settings_sha256"):
            assert g[key][field] == r[key][field], (key, field)
        assert sorted(g[key]["files"]) == sorted(r[key]["files"])
        assert all(got["files"][rel] == sha for rel, sha in g[key]["files"].items())
    assert len(got["blends"]) == len(r)  # one asset per input, none twice
    for rel, b in got["blends"].items():
        assert b["assets"] == 1 and b["asset_data"] and b["preview"] == [32, 32] and b["lit"] > 0.05, (rel, b)
    assert not any(".brdf_slices-staging" in f or f.endswith(".tmp") for f in got["files"])


def _complete_folders(lib):
    """Material folder -> complete (its entry file's files all on disk with their hashes)."""
    from brdf_slices.operators import library
    out = {}
    for name in os.listdir(lib):
        entry = library.read_entry(os.path.join(lib, name))
        if os.path.isdir(os.path.join(lib, name)) and not name.startswith("."):
            out[name] = entry is not None and library._outputs_intact(str(lib), entry[1]["files"])
    return out


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """Inputs (three materials, two of them named alike), a library of their first version, and
    the clean runs the trials are compared with: the second version (one input changed) exported
    into an empty folder and into the first library."""
    from brdf_slices.core import io
    from brdf_slices.core.brdf import TabulatedBRDF
    root = tmp_path_factory.mktemp("faults")
    data = make_data(root / "data")
    inputs = root / "inputs"
    inputs.mkdir()
    paths = [inputs / "fabric_meas.exr", inputs / "fabric_full.bin", inputs / "fabric_meas.csv"]
    for key, p in zip(("meas_exr", "brdf_bin", "meas_csv"), paths):
        shutil.copy(data[key], p)
    brdf = io.read_brdf(data["brdf_bin"])
    v1, v2 = root / "data" / "full_v1.bin", root / "data" / "full_v2.bin"
    shutil.copy(data["brdf_bin"], v1)
    io.write_brdf(str(v2), TabulatedBRDF(brdf.grid, np.asarray(brdf.values) * 0.5, brdf.channels))
    libs = {k: root / k for k in ("v1", "ref", "update")}
    out = _run(root, "clean", [
        _export(libs["v1"], paths),
        {"op": "copy", "src": str(v2), "dst": str(paths[1])},
        _export(libs["ref"], paths),
        {"op": "copytree", "src": str(libs["v1"]), "dst": str(libs["update"])},
        _export(libs["update"], paths),
        {"op": "inspect", "lib": str(libs["ref"])},
        {"op": "inspect", "lib": str(libs["update"])},
        {"op": "inspect", "lib": str(libs["v1"])},
    ])
    first, empty, update, ref, updated, old = out
    assert [s[1] for s in first["status"]] == ["done"] * 3, first
    assert {s[0]: s[1] for s in update["status"]} == {"fabric_meas": "skipped", "fabric_full": "done",
                                                      "fabric_meas-2": "skipped"}, update
    _same_library(updated, ref)  # updating a library gives what a fresh export gives
    assert sorted(ref["manifest"]["entries"][str(p)]["folder"] for p in paths) == \
        ["fabric_full", "fabric_meas", "fabric_meas-2"]
    return {"root": root, "paths": paths, "libs": libs, "ref": ref, "old": old, "empty_points": empty["points"],
            "update_points": update["points"]}


def _trial_points(points, must, n, rng):
    """``n`` fault points (1-based): the first of each name in ``must``, the rest seeded at random."""
    chosen = [next(i + 1 for i, p in enumerate(points) if p.startswith(m)) for m in must]
    rest = [i for i in range(1, len(points) + 1) if i not in chosen]
    return sorted(chosen + rng.sample(rest, n - len(chosen)))


def test_killed_at_random_points_the_rerun_gives_the_clean_library(setup, tmp_path):
    rng = random.Random(13)
    paths, ref = setup["paths"], setup["ref"]
    # the first point of each name in the lists, and one more of each run at random (7 trials)
    trials = [("empty", k) for k in _trial_points(setup["empty_points"], ("half-written", "write brdf_slices_library"),
                                                   3, rng)]
    trials += [("update", k) for k in _trial_points(setup["update_points"], ("aside", "write brdf_slices_library",
                                                                              "half-written"), 4, rng)]
    libs = []
    for i, (start, k) in enumerate(trials):
        lib = tmp_path / f"trial{i}-{start}-{k}"
        if start == "update":
            shutil.copytree(setup["libs"]["v1"], lib)
        libs.append(lib)
    for pair in range(0, len(trials), 2):  # two at a time (two cores)
        procs = [(_driver(tmp_path, f"kill{i}", [_export(libs[i], paths, {"at": trials[i][1], "do": "kill"})]),
                  libs[i]) for i in range(pair, min(pair + 2, len(trials)))]
        for (proc, out), lib in procs:  # each was killed at its point: no output, a signal exit
            _, err = proc.communicate(timeout=240)
            assert proc.returncode == -signal.SIGKILL and not out.exists(), (lib, proc.returncode, err[-2000:])
    for (start, k), lib in zip(trials, libs):
        if start == "update":  # what the library held before: every folder complete, in place or (killed
            folders = _complete_folders(lib)  # between the two renames of a replacement) aside, put back next run
            aside = [n.split(".previous-")[0] for n in os.listdir(lib / ".brdf_slices-staging")
                     if ".previous-" in n] if (lib / ".brdf_slices-staging").is_dir() else []
            assert set(folders) | set(aside) >= {"fabric_meas", "fabric_full", "fabric_meas-2"}, (lib.name, folders)
            assert all(folders.values()), (lib.name, folders)
    jobs = []
    for lib in libs:
        jobs += [_export(lib, paths), {"op": "inspect", "lib": str(lib)}]
    out = _run(tmp_path, "rerun", jobs)
    for (start, k), lib, run, got in zip(trials, libs, out[0::2], out[1::2]):
        point = (setup["empty_points"] if start == "empty" else setup["update_points"])[k - 1]
        assert "error" not in run and all(s[1] in ("done", "skipped") for s in run["status"]), (lib.name, point, run)
        _same_library(got, ref)


def test_a_full_disk_or_refused_write_stops_the_run_and_keeps_the_library(setup, tmp_path):
    rng = random.Random(29)
    paths, ref, old = setup["paths"], setup["ref"], setup["old"]
    writes = [i + 1 for i, p in enumerate(setup["update_points"]) if p.startswith(("write ", "half-written", "staged"))]
    faults = [{"at": k, "do": "enospc"} for k in sorted(rng.sample(writes, 3))]
    faults += [{"at": writes[-1], "do": "eacces"}]  # the manifest, after the material was written
    empty_recorded = setup["empty_points"].index("recorded") + 1
    libs, jobs = [], []
    for i, fault in enumerate(faults + [{"at": empty_recorded, "do": "vanish"}]):
        lib = tmp_path / f"full{i}-{fault['do']}-{fault['at']}"
        if fault["do"] != "vanish":
            shutil.copytree(setup["libs"]["v1"], lib)
        libs.append(lib)
        jobs += [_export(lib, paths, fault), {"op": "inspect", "lib": str(lib)}, _export(lib, paths),
                 {"op": "inspect", "lib": str(lib)}]
    out = _run(tmp_path, "full", jobs)
    for i, lib in enumerate(libs):
        failed, before, rerun, after = out[4 * i: 4 * i + 4]
        assert "error" in failed, (lib.name, failed)
        message = failed["error"]
        assert message.startswith(str(lib)) and "cannot write" in message and "run the same command again" in message, \
            message
        assert message.count("\n") == 0
        if "vanish" not in lib.name:  # the first library is all there: each material as it was or all new
            for key, entry in old["manifest"]["entries"].items():
                now = before["on_disk"][entry["folder"]]
                assert all(before["files"].get(rel) == sha for rel, sha in now["files"].items()), (lib.name, key)
                if before["manifest"]["entries"][key] != now:  # the new one, not yet recorded: adopted next time
                    assert now["input_sha256"] != entry["input_sha256"], (lib.name, key)
                if now["input_sha256"] == entry["input_sha256"]:
                    assert now == entry and before["manifest"]["entries"][key] == entry
            assert not any(".brdf_slices-staging" in f or f.endswith(".tmp") for f in before["files"]), before["files"]
        assert "error" not in rerun, rerun
        _same_library(after, ref)


def _cli(args, env, **kw):
    return subprocess.Popen([sys.executable, "-m", "brdf_slices.cli", "library", *map(str, args), "--no-progress",
                             "--method", "linear", "--preview-size", "32", "--preview-samples", "1"],
                            env=env, cwd=str(REPO), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def _wait_for_assets(lib, n, proc, timeout=180):
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        if os.path.isdir(lib) and sum(os.path.isfile(os.path.join(lib, d, f"{d}.blend")) for d in os.listdir(lib)) >= n:
            return True
        time.sleep(0.05)
    return False


def test_cli_two_at_once_ctrl_c_sigkill_and_an_immediate_rerun(tmp_path):
    """With worker processes (--jobs 2): a second export of the same folder refuses while the
    first runs (paused meanwhile); Ctrl-C (SIGINT to the process group, as a terminal sends it)
    ends the workers, keeps what finished and says how to resume; SIGKILL of the whole group after
    the next asset, then a re-run at once: it takes the lock, and the library holds each material once."""
    data = make_data(tmp_path / "data")
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    for i in range(6):
        shutil.copy(data["meas_exr"], inputs / f"m{i}.exr")
    lib = tmp_path / "lib"
    env = blender_env(tmp_path / "user", tmp_path / "tmp")
    first = _cli([inputs, "-o", lib, "--jobs", "2"], env)
    assert _wait_for_assets(lib, 1, first), first.communicate()
    # paused (holding its lock) while the second export starts and refuses: on a fast machine the
    # first would otherwise finish all six before the Ctrl-C
    os.killpg(first.pid, signal.SIGSTOP)
    try:
        second = _cli([inputs, "-o", lib], env)
        out, err = second.communicate(timeout=120)
    finally:
        os.killpg(first.pid, signal.SIGINT)  # pending until it runs on: it meets the Ctrl-C mid-run
        os.killpg(first.pid, signal.SIGCONT)
    assert second.returncode == 1 and "another export is writing this library" in err and str(lib) in err, (out, err)
    out, err = first.communicate(timeout=60)
    assert first.returncode == 130, (out, err[-3000:])
    assert "interrupted: the " in out and "are kept" in out and "Run the same command again to resume" in out, out
    assert "Traceback" not in err, err[-3000:]
    kept = sum(os.path.isfile(lib / d / f"{d}.blend") for d in os.listdir(lib) if not d.startswith("."))
    third = _cli([inputs, "-o", lib, "--jobs", "2"], env)
    assert _wait_for_assets(lib, kept + 1, third), third.communicate()
    os.killpg(third.pid, signal.SIGKILL)
    third.communicate(timeout=60)
    fourth = _cli([inputs, "-o", lib, "--jobs", "2"], env)  # at once: the kernel released the lock
    out, err = fourth.communicate(timeout=240)
    assert fourth.returncode == 0 and "6 inputs:" in out and "0 failed" in out, (out, err[-3000:])
    folders = sorted(d for d in os.listdir(lib) if not d.startswith(".") and os.path.isdir(lib / d))
    assert folders == [f"m{i}" for i in range(6)], folders  # no m0-2: nothing exported twice
    manifest = json.loads((lib / "brdf_slices_library.json").read_text())
    assert sorted(e["folder"] for e in manifest["entries"].values()) == folders
    assert not (lib / ".brdf_slices-staging").exists()
