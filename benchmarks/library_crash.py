"""The experiment of issue 13: ``./brdfslices library`` of 16 measurements with ``--jobs 2`` into an
empty folder, killed with SIGKILL once about 6 assets are written, then run again with the same
command, at once or a few seconds later.  Prints, per variant, the assets before the kill, the
re-run's summary line and what the library holds at the end (assets, ``-2`` folders, leftovers).

    nice .venv/bin/python benchmarks/library_crash.py [--later 5] [--workdir DIR]

Variants: the main process alone killed (as in the issue: its workers must not go on writing)
and the whole process group killed (a crash, a closed laptop); each re-run at once and after
``--later`` seconds.  Default export settings (method, 128² preview with 4 samples).
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def measurements(folder):
    """16 measurements: the 10 demo materials and 6 rotations of the demo fabric (UTIA setup)."""
    import dataclasses
    from brdf_slices.core import io, models, slices
    os.makedirs(folder, exist_ok=True)
    items = dict(models.demo_materials())
    for k, r in enumerate((10.0, 25.0, 50.0, 80.0, 100.0, 150.0)):
        items[f"fabric_rotated_{k}"] = dataclasses.replace(models.demo_fabric(), rotation=r)
    for name, model in items.items():
        m = slices.simulate(models.tabulate(model, name=name))
        m.name = name
        io.write_measurement(os.path.join(folder, f"{name}.exr"), m)
    return len(items)


def assets(lib):
    if not os.path.isdir(lib):
        return []
    return sorted(d for d in os.listdir(lib) if os.path.isfile(os.path.join(lib, d, f"{d}.blend")))


def cli(inputs, lib, env):
    return subprocess.Popen([sys.executable, "-m", "brdf_slices.cli", "library", inputs, "-o", lib, "--jobs", "2",
                             "--no-progress"], env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def variant(inputs, lib, env, group, wait):
    first = cli(inputs, lib, env)
    while first.poll() is None and len(assets(lib)) < 6:
        time.sleep(0.02)
    before = len(assets(lib))
    if group:
        os.killpg(first.pid, signal.SIGKILL)
    else:
        os.kill(first.pid, signal.SIGKILL)
    first.communicate()
    time.sleep(wait)
    start = time.perf_counter()
    again = cli(inputs, lib, env)
    out, err = again.communicate()
    seconds = time.perf_counter() - start
    folders = [d for d in os.listdir(lib) if os.path.isdir(os.path.join(lib, d)) and not d.startswith(".")]
    manifest = json.load(open(os.path.join(lib, "brdf_slices_library.json")))
    return {"killed": "process group" if group else "main process", "rerun_after_s": wait,
            "assets_at_kill": before, "rerun_exit": again.returncode,
            "rerun_summary": out.splitlines()[0] if out else err.strip().splitlines()[-1],
            "rerun_seconds": round(seconds, 1), "assets": len(assets(lib)), "folders": len(folders),
            "dash2": sorted(d for d in folders if d.endswith("-2")), "entries": len(manifest["entries"]),
            "staging_left": os.path.exists(os.path.join(lib, ".brdf_slices-staging")),
            "adopted": sum("now recorded" in line for line in out.splitlines())}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--later", type=float, default=5.0, help="seconds before the later re-run")
    parser.add_argument("--workdir", default=None)
    args = parser.parse_args()
    work = args.workdir or tempfile.mkdtemp(prefix="library-crash-")
    inputs = os.path.join(work, "in")
    n = measurements(inputs)
    env = dict(os.environ)
    rows = []
    for group in (False, True):
        for wait in (0.0, args.later):
            lib = os.path.join(work, f"lib-{'group' if group else 'main'}-{wait:g}")
            shutil.rmtree(lib, ignore_errors=True)
            rows.append(variant(inputs, lib, env, group, wait))
            print(json.dumps(rows[-1]), flush=True)
    print(f"\n{n} measurements, --jobs 2, SIGKILL after about 6 assets, then the same command again:\n")
    print("| killed | re-run after | assets at the kill | re-run | assets | `-2` folders | manifest entries |")
    print("| --- | ---: | ---: | --- | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['killed']} | {r['rerun_after_s']:g} s | {r['assets_at_kill']} | exit {r['rerun_exit']}: "
              f"{r['rerun_summary'].split(': ', 1)[-1]} | {r['assets']} | {len(r['dash2'])} | {r['entries']} |")


if __name__ == "__main__":
    main()
