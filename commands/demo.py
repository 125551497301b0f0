"""``brdfslices demo``: the main job on built-in data, into ``out/demo/``.

Synthesizes the demo fabric (:func:`core.models.demo_fabric`), simulates its slice
measurement (UTIA setup, α = β = 180°), reconstructs it with every method, and writes the
reference, the measurement, each reconstruction, the PSNR table (text and JSON) and the chart.
Later stages (the Blender material and renders) are added by the extension and shading
packages when they are available.
"""

import importlib
import os
import sys

from ..core import io, models
from ..core.evaluate import evaluate, format_table, plot_report
from ..core.formats.exr import atomic_output
from ..core.reconstruct import METHODS, reconstruct
from ..core.slices import simulate
from .evaluate import write_json

# (module, function) of optional later stages: f(out_dir, reference_path, measurement_path) -> None
STAGES = ((".operators.commands", "demo_stage"), (".shading.commands", "demo_stage"),
          (".shading.commands", "demo_scene_stage"))


def add_arguments(parser):
    parser.add_argument("-o", "--output", default=os.path.join("out", "demo"), help="folder (default out/demo)")
    parser.add_argument("--core-only", action="store_true", help="skip the Blender stages (material, renders)")


def run(args):
    out = os.path.abspath(args.output)
    os.makedirs(out, exist_ok=True)
    say = lambda text: print(f"demo: {text}", file=sys.stderr)
    reference = models.tabulate(models.demo_fabric(), name="demo_fabric")
    ref_path = os.path.join(out, "reference.bin")
    io.write_brdf(ref_path, reference)
    measurement = simulate(reference)
    meas_path = os.path.join(out, "measurement.exr")
    io.write_measurement(meas_path, measurement)
    say(f"measurement {meas_path}: {measurement.n_samples} samples")
    for method in METHODS:
        path = os.path.join(out, f"reconstruction_{method}.bin")
        io.write_brdf(path, reconstruct(measurement, method))
        say(f"reconstruction {path}")
    report = evaluate([reference])
    table = format_table(report)
    print(table)
    with atomic_output(os.path.join(out, "psnr.txt")) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(table + "\n")
    write_json(os.path.join(out, "psnr.json"), report)
    try:
        import matplotlib  # noqa: F401 (only whether it is there: the chart is the one optional output)
    except ImportError:
        say(f"table and JSON in {out}; no chart psnr.png: matplotlib is not installed in this Python "
            f"(pip install matplotlib)")
    else:
        plot_report(report, os.path.join(out, "psnr.png"))
        say(f"table, JSON and chart in {out}")
    if not args.core_only:
        for module_name, function in STAGES:
            try:
                module = importlib.import_module(module_name, __package__.rpartition(".")[0])
            except ModuleNotFoundError:
                continue
            stage = getattr(module, function, None)
            if stage is not None:
                stage(out, ref_path, meas_path)
    return 0
