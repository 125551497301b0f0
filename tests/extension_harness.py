"""Helpers for the extension tests (not a test module): build the zip once per session, make
test data with the core, run Blender scripts in subprocesses with their own user folders, and
the EEVEE scenarios of the test modules in one subprocess per session."""

import json
import os
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ADDON = "bl_ext.user_default.brdf_slices"
_zips = {}


def built_zip(out_dir):
    """The linux-x64 zip of ``./brdfslices build`` (built once per test session)."""
    if "linux" not in _zips:
        from brdf_slices.operators import commands
        zips = commands.build(str(out_dir))
        _zips["all"] = zips
        _zips["linux"] = next(z for z in zips if z.endswith("linux_x64.zip"))
    return _zips["linux"]


def all_zips(out_dir):
    built_zip(out_dir)
    return _zips["all"]


def make_data(folder):
    """Good and bad input files in ``folder``; returns name -> path."""
    from brdf_slices.core import io, lut, models, slices
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    brdf = models.tabulate(models.demo_fabric(), name="fabric")
    measurement = slices.simulate(brdf)
    measurement.name = "fabric"
    files = {
        "meas_exr": folder / "fabric_meas.exr",
        "meas_csv": folder / "fabric_meas.csv",
        "brdf_bin": folder / "fabric_full.bin",
        "brdf_exr": folder / "fabric_mosaic.exr",
    }
    io.write_measurement(str(files["meas_exr"]), measurement)
    io.write_measurement(str(files["meas_csv"]), measurement)
    io.write_brdf(str(files["brdf_bin"]), brdf)
    io.write_brdf(str(files["brdf_exr"]), brdf)
    bad = {
        "bad_truncated_bin": (folder / "truncated.bin", files["brdf_bin"].read_bytes()[:1000]),
        "bad_text_exr": (folder / "text.exr", b"this is not an EXR file\n"),
        "bad_csv": (folder / "garbage.csv", b"kind,theta_i\nsideways,abc\n"),
    }
    for key, (path, content) in bad.items():
        path.write_bytes(content)
        files[key] = path
    files["bad_lut"] = folder / "a_lut.exr"
    lut.write_lut(str(files["bad_lut"]), brdf)
    files["bad_missing"] = folder / "does_not_exist.exr"
    return {k: str(v) for k, v in files.items()}


def blender_env(user_dir, tmp_dir):
    env = dict(os.environ)
    env.update({"BLENDER_USER_RESOURCES": str(user_dir), "XDG_CACHE_HOME": str(Path(tmp_dir) / "cache"),
                "TMPDIR": str(tmp_dir), "PYTHONNOUSERSITE": "1"})
    Path(user_dir).mkdir(parents=True, exist_ok=True)
    (Path(tmp_dir) / "cache").mkdir(parents=True, exist_ok=True)
    return env


def two_at_a_time(calls):
    """Call the zero-argument ``calls`` (each runs one process and waits for it) two at a time, one
    per core of the 2-core machine; returns their results in order."""
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(lambda call: call(), calls))


def run_script(code, args, user_dir, tmp_dir, timeout=300):
    """Run Python ``code`` (which may import bpy) in a fresh process; it reports with
    ``result(dict)``; returns ``(dict, completed process)``."""
    tmp_dir = Path(tmp_dir)
    tmp_dir.mkdir(parents=True, exist_ok=True)
    script = tmp_dir / f"script_{abs(hash(code)) % 10**8}.py"
    prelude = textwrap.dedent("""
        import json, sys
        def result(d):
            print("RESULT " + json.dumps(d, default=str), flush=True)
    """)
    script.write_text(prelude + textwrap.dedent(code))
    proc = subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          env=blender_env(user_dir, tmp_dir), timeout=timeout, cwd=str(tmp_dir))
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if not lines:
        raise AssertionError(f"script gave no result (exit {proc.returncode}):\n{proc.stdout[-4000:]}\n"
                             f"{proc.stderr[-4000:]}")
    return json.loads(lines[-1][len("RESULT "):]), proc


EEVEE_JOBS = {}  # name -> (code, prepare, installs), registered by the test modules when imported

EEVEE_RUNNER = r"""
import json, sys, traceback
import bpy
jobs, errors = json.load(open(sys.argv[1])), {}
for name, (code, folder, given) in jobs.items():
    def result(d, folder=folder):
        with open(folder + "/result.json", "w") as f:
            json.dump(d, f, default=str)
    try:
        bpy.ops.wm.read_factory_settings()  # each job starts as in a fresh process
        exec(compile(code, "<EEVEE job " + name + ">", "exec"),
             {"__name__": "__eevee_job__", "folder": folder, "result": result, **given})
        errors[name] = None
    except BaseException:
        errors[name] = traceback.format_exc()
json.dump(errors, open(sys.argv[2], "w"))
"""


def eevee_job(name, code, prepare=None, installs=False):
    """Register ``code`` to run in the session's one EEVEE process (``run_eevee_jobs``).  Its globals:
    ``folder`` (its own, for what it writes), ``result(dict)`` (saved as ``folder/result.json``) and
    the strings ``prepare(folder)`` returns (called in the test process just before).  A job that
    ``installs`` the extension runs after the others (the add-on's handlers stay registered)."""
    EEVEE_JOBS[name] = (textwrap.dedent(code), prepare, installs)


def run_eevee_jobs(root, timeout=900):
    """Every registered job in one subprocess with its own Blender folders: EEVEE aborts a process
    without EGL (facts §7), and its start-up (bpy, EGL, the shaders) is paid once.  Returns
    name -> (folder, error): the job's traceback, or why the process gave no answer, or None."""
    root = Path(root)
    names = sorted(EEVEE_JOBS, key=lambda name: EEVEE_JOBS[name][2])  # stable: registration order otherwise
    folders = {name: root / name for name in names}
    jobs = {}
    for name in names:
        code, prepare, _ = EEVEE_JOBS[name]
        folders[name].mkdir(parents=True)
        jobs[name] = (code, str(folders[name]), prepare(folders[name]) if prepare else {})
    (root / "jobs.json").write_text(json.dumps(jobs))
    errors = root / "errors.json"
    (root / "tmp").mkdir()
    proc = subprocess.run([sys.executable, "-c", EEVEE_RUNNER, str(root / "jobs.json"), str(errors)],
                          capture_output=True, text=True, env=blender_env(root / "user", root / "tmp"),
                          timeout=timeout, cwd=str(root / "tmp"))
    found = json.loads(errors.read_text()) if errors.is_file() else {}
    missing = f"the EEVEE process gave no answer (exit {proc.returncode}): {proc.stderr[-2000:]}"
    return {name: (folders[name], found.get(name, missing)) for name in names}


def job_result(jobs, name):
    """The ``result`` dict of EEVEE job ``name`` (of ``run_eevee_jobs``), after asserting it ran."""
    folder, error = jobs[name]
    assert error is None, error
    return json.loads((folder / "result.json").read_text())
