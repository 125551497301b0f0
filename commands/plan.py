"""``brdfslices plan [--budget N] [--json OUT]``: which measurement plan to use (core/plan.py).

Simulates the candidate plans (other α/β, a retro-reflection slice family, more samples where
the self-check is least certain) at an equal sample count on the analytic model sets and
prints the expected accuracy of each: whole table, per |θi − θv| class, sphere renders.
"""

import json
import sys

from ..core import plan
from ..core.errors import BRDFSlicesError
from ..core.formats.exr import atomic_output
from .common import output_folder

ENV_WIDTH = 256  # the environment map is box-downsampled to this width once (renders are 32² by default)


def add_arguments(parser):
    parser.add_argument("--budget", type=int, default=None,
                        help="samples per plan (default: the UTIA plan's count, 1681 on the UTIA grid)")
    parser.add_argument("--sets", default=",".join(plan.DEFAULT_SETS), help="model sets (default: all of "
                        + ", ".join(plan.DEFAULT_SETS) + ")")
    parser.add_argument("--materials", default=None, help="comma-separated material names to keep (default: all)")
    parser.add_argument("--method", default=None, help="reconstruction method (default: the project's default)")
    parser.add_argument("--size", type=int, default=32, help="render size in pixels (default 32)")
    parser.add_argument("--env", default="forest", metavar="FILE|NAME|none",
                        help="environment map for the environment render, a bundled studio light name, "
                             "or 'none' (default forest; skipped with a note when Blender's lights are absent)")
    parser.add_argument("--plans", default=None, help="comma-separated candidate names to keep (default: all)")
    parser.add_argument("--grid", default="15:7.5:75", metavar="THETA_STEP:PHI_STEP:THETA_MAX",
                        help="the reconstruction grid in degrees (default 15:7.5:75, the UTIA grid)")
    parser.add_argument("--json", metavar="OUT.json", help="write the report as JSON")
    parser.add_argument("--sheet", metavar="OUT.png",
                        help="write a contact sheet: the first material of each set, front/left/environment, "
                             "reference and every plan (64² each)")


def _environment(name):
    from ..core.envmap import load_envmap, studio_light_names
    if name.lower() == "none":
        return None
    if name == "forest" and "forest" not in studio_light_names():
        print("brdfslices: note: Blender's studio lights are not installed; no environment render", file=sys.stderr)
        return None
    env = load_envmap(name)
    small = env.downsample(ENV_WIDTH) if env.pixels.shape[1] > ENV_WIDTH else env
    small.name = env.name
    return small


def _grid(text):
    from ..core.brdf import Grid
    try:
        theta_step, phi_step, theta_max = (float(x) for x in text.split(":"))
    except ValueError:
        raise BRDFSlicesError(f"--grid takes THETA_STEP:PHI_STEP:THETA_MAX in degrees, got {text!r}") from None
    if not (theta_step > 0 and phi_step > 0 and 0 < theta_max < 90):
        raise BRDFSlicesError(f"--grid needs positive steps and 0 < THETA_MAX < 90, got {text!r}")
    for what, n in (("PHI_STEP must divide 360", 360.0 / phi_step), ("THETA_MAX must be a multiple of "
                                                                     "THETA_STEP", theta_max / theta_step)):
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):  # Grid.regular rounded it: another grid than asked
            raise BRDFSlicesError(f"--grid: {what}, got {text!r}")
    return Grid.regular(theta_step, phi_step, theta_max)


def run(args):
    for path in (args.json, args.sheet):
        if path:
            output_folder(path)
    if args.size < 8:
        raise BRDFSlicesError(f"--size must be at least 8 pixels, got {args.size}")
    if args.budget is not None and args.budget < 1:
        raise BRDFSlicesError(f"--budget must be a positive number of samples, got {args.budget}")
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    materials = [m.strip() for m in args.materials.split(",") if m.strip()] if args.materials else None
    env = _environment(args.env)
    progress = lambda c: print(f"  [{c.name}] {c.n_samples} samples", file=sys.stderr)
    names = [m.strip() for m in args.plans.split(",") if m.strip()] if args.plans else None
    grid = _grid(args.grid)
    chosen, focus, candidates = plan.choose(args.budget, sets, grid, args.method, materials, names)
    report = plan.report(chosen, focus, candidates, args.budget, grid, args.method, args.size, env, progress)
    print(plan.format_report(report))
    if args.sheet:
        from ..core.render import write_png
        first = {name: mats[name] for mats in chosen.values() for name in list(mats)[:1]}
        write_png(args.sheet, plan.contact_sheet(candidates, first, grid, args.method, 64, env))
        print(f"contact sheet: {args.sheet} (rows: {', '.join(first)} × front, left"
              f"{', environment' if env is not None else ''}; columns: reference, "
              f"{', '.join(c.name for c in candidates)})")
    if args.json:
        with atomic_output(args.json) as tmp:
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(report, f, indent=1)
                f.write("\n")
    return 0
