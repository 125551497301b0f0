"""``brdfslices evaluate REF...``: simulate, reconstruct with each method, compare (paper Fig. 11).

REF is a full BRDF file (.bin or mosaic .exr), ``demo`` for the built-in set of analytic
materials (:func:`core.models.demo_materials`), or ``demo:NAME`` for one of them.
"""

import json
import sys

from ..core import io, models
from ..core.errors import BRDFSlicesError
from ..core.evaluate import evaluate, format_table, plot_report
from ..core.formats.exr import atomic_output
from ..core.reconstruct import METHODS
from .common import add_slice_options, output_folder


def add_arguments(parser):
    parser.add_argument("references", nargs="+", metavar="REF",
                        help="full BRDF files, 'demo' (built-in materials) or 'demo:NAME'")
    parser.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods (default: all)")
    add_slice_options(parser)
    parser.add_argument("--json", metavar="OUT.json", help="write the report as JSON")
    parser.add_argument("--plot", metavar="OUT.png", help="write a PNG chart of the PSNRs")


def references(names):
    """TabulatedBRDFs for the CLI's REF arguments, read lazily one at a time."""
    demo = models.demo_materials()
    for name in names:
        if name == "demo":
            for key, model in demo.items():
                yield models.tabulate(model, name=key)
        elif name.startswith("demo:"):
            key = name[5:]
            if key not in demo:
                raise BRDFSlicesError(f"no built-in material {key!r}; available: {', '.join(demo)}")
            yield models.tabulate(demo[key], name=key)
        else:
            yield io.read_brdf(name)


def write_json(path, report):
    with atomic_output(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2, allow_nan=True)
            f.write("\n")


def run(args):
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for path in (args.json, args.plot):
        if path:
            output_folder(path)
    progress = lambda k, r: print(f"  [{k}] {r['name']}", file=sys.stderr)
    report = evaluate(references(args.references), methods, args.alpha, args.beta, progress=progress)
    print(format_table(report))
    if args.json:
        write_json(args.json, report)
    if args.plot:
        plot_report(report, args.plot)
    return 0
