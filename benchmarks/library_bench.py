"""Library export throughput (issue 6): materials per minute for a 50-material library with
1 and 2 worker processes and with Dask distributed (a LocalCluster of 2 worker processes), then
an incremental re-run (everything unchanged).

    .venv/bin/python benchmarks/library_bench.py [-n 50] [--method M] [--repeat R] [-o docs/library_bench.md]

The inputs are slice measurements simulated from the ten demo models of ``core.models``, each at
``n / 10`` rotations of its anisotropy axis.  Every configuration exports into a fresh folder
through the real command line (``python -m brdf_slices.cli library``), so process start-up,
worker start-up (bpy import) and the preview renders are included.  Blender's folders go to a
temporary folder (BLENDER_USER_RESOURCES, XDG_CACHE_HOME, TMPDIR).
"""

import argparse
import dataclasses
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_inputs(folder, n):
    from brdf_slices.core import io, models, slices
    os.makedirs(folder, exist_ok=True)
    demo = models.demo_materials()
    per = max(1, -(-n // len(demo)))
    paths = []
    for k in range(per):
        for name, model in demo.items():
            if len(paths) == n:
                break
            variant = dataclasses.replace(model, rotation=(model.rotation + 17.0 * k) % 180.0)
            m = slices.simulate(models.tabulate(variant, name=f"{name}_{k}"))
            m.name = f"{name}_{k}"
            path = os.path.join(folder, f"{name}_{k}.exr")
            io.write_measurement(path, m)
            paths.append(path)
    return paths


def _children_cpu():
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(args, env):
    load = os.getloadavg()[0]
    cpu = _children_cpu()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "brdf_slices.cli", "library", *args, "--no-progress"],
                          capture_output=True, text=True, env=env, cwd=ROOT)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"library {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr[-3000:]}")
    return seconds, proc.stdout.strip().splitlines()[0], (load + os.getloadavg()[0]) / 2, _children_cpu() - cpu


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-n", type=int, default=50, help="materials (default 50)")
    p.add_argument("--method", default=None, help="reconstruction method (default: the core's default)")
    p.add_argument("--repeat", type=int, default=1, help="runs per configuration; the fastest counts")
    p.add_argument("-o", "--output", default=os.path.join(ROOT, "docs", "library_bench.md"))
    a = p.parse_args(argv)
    from brdf_slices.core.reconstruct import DEFAULT_METHOD
    method = a.method or DEFAULT_METHOD
    tmp = tempfile.mkdtemp(prefix="brdfslices-library-bench-")
    try:
        env = dict(os.environ)
        for var, sub in (("BLENDER_USER_RESOURCES", "user"), ("XDG_CACHE_HOME", "cache"), ("TMPDIR", "tmp")):
            env[var] = os.path.join(tmp, sub)
            os.makedirs(env[var])
        inputs = os.path.join(tmp, "inputs")
        make_inputs(inputs, a.n)
        rows = []
        configs = [("1 process", ["--jobs", "1"]), ("2 processes", ["--jobs", "2"]),
                   ("Dask LocalCluster, 2 workers", ["--scheduler", "local", "--jobs", "2"])]
        for label, extra in configs:
            best = None
            for k in range(a.repeat):  # each into a fresh folder; the fastest run counts
                out = os.path.join(tmp, f"lib-{label.split()[0].lower()}-{k}")
                r = run([inputs, "-o", out, "--method", method, *extra], env)
                best = r if best is None or r[0] < best[0] else best
            seconds, line, load, cpu = best
            rows.append((label, seconds, a.n / seconds * 60.0, line, load, cpu))
            print(f"{label}: {seconds:.1f} s, {a.n / seconds * 60.0:.1f} materials/min", file=sys.stderr)
        seconds, line, load, cpu = run([inputs, "-o", out, "--method", method, "--jobs", "2"], env)
        rows.append(("re-run, all unchanged", seconds, None, line, load, cpu))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    cmd = "  .venv/bin/python benchmarks/library_bench.py" + (f" -n {a.n}" if a.n != 50 else "") + \
        (f" --method {a.method}" if a.method else "") + (f" --repeat {a.repeat}" if a.repeat != 1 else "")
    text = [
        "# Library export benchmark", "",
        f"{a.n} slice measurements (the demo models at several axis rotations), method `{method}`, "
        "preview 128² with 4 samples, exported by `./brdfslices library` into a fresh folder"
        + (f", the fastest of {a.repeat} runs per configuration." if a.repeat > 1 else "."), "",
        "```", cmd, "```", "",
        f"Machine: {os.cpu_count()} cores, {platform.platform()}, Python {platform.python_version()}. "
        f"Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.", "",
        "| configuration | wall time (s) | materials / min | CPU s (all processes) | load average |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for label, seconds, rate, _, load, cpu in rows:
        text.append(f"| {label} | {seconds:.1f} | {'' if rate is None else f'{rate:.1f}'} | {cpu:.1f} | {load:.1f} |")
    text += ["", "Load average: the 1-minute load of the machine around the run (mean of start and end); "
             "above 2 (the core count) other processes were competing for the CPU.  CPU s: user + system time "
             "of the command and every worker process it waited for (Dask workers included), which other "
             "load does not inflate.", "",
             "Summary lines:", ""] + [f"- {label}: `{line}`" for label, _, _, line, _, _ in rows]
    with open(a.output, "w", encoding="utf-8") as f:
        f.write("\n".join(text) + "\n")
    print(json.dumps([r[:3] for r in rows]))


if __name__ == "__main__":
    main()
