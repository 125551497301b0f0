"""The tables of docs/accuracy.md: per material, per |Δθ| class, device mode, off-grid samples.

Run: ``.venv/bin/python benchmarks/accuracy_tables.py [--renders] [--plans] [--json OUT.json]``.
Raw PSNR (dB) of the full table, as ``./brdfslices evaluate``; ``--renders`` adds reference
renders (front and left sun, the grace environment map when ../shared/envmaps has it), also
with a retro-reflection slice family measured besides the classic two; ``--plans`` the other
α, β of issue 12 (90°/90°, 135°/45°) on every set, the generality families reported apart
(nothing is tuned on them).
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import DEVICE_PAIRS, REPORT_SETS, materials, tables  # noqa: E402

from brdf_slices.core import metrics, models, render  # noqa: E402
from brdf_slices.core.measurement import RETRO  # noqa: E402
from brdf_slices.core.brdf import UTIA_GRID  # noqa: E402
from brdf_slices.core.reconstruct import DEFAULT_METHOD, reconstruct, selfcheck  # noqa: E402
from brdf_slices.core.slices import measurement_plan, simulate  # noqa: E402

METHODS = ("linear", "hybrid", "auto", DEFAULT_METHOD)
FORMER = {"front_ratio": 0.0, "isotropic_ratio": 0.1}   # halfvector's defaults before the front rule (issue 12)
GRACE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "envmaps", "grace.hdr")


def per_material(items, **simulate_options):
    rows = []
    for name, ref, m in items:
        if simulate_options:
            m = simulate(ref, **simulate_options)
        rows.append({"name": name, **{k: metrics.psnr(ref.values, reconstruct(m, k).values) for k in METHODS},
                     "former": metrics.psnr(ref.values, reconstruct(m, DEFAULT_METHOD, **FORMER).values)})
    return rows


def print_rows(title, rows):
    print(f"\n{title}\n| material | " + " | ".join(METHODS) + f" | {DEFAULT_METHOD} − linear | former "
          f"{DEFAULT_METHOD} | gain over former |")
    print("|---" * (len(METHODS) + 4) + "|")
    for r in rows:
        print(f"| {r['name']} | " + " | ".join(f"{r[k]:.2f}" for k in METHODS)
              + f" | {r[DEFAULT_METHOD] - r['linear']:+.2f} | {r['former']:.2f}"
              + f" | {r[DEFAULT_METHOD] - r['former']:+.2f} |")
    mean = {k: np.mean([r[k] for r in rows]) for k in METHODS + ("former",)}
    gains = [r[DEFAULT_METHOD] - r["linear"] for r in rows]
    over = [r[DEFAULT_METHOD] - r["former"] for r in rows]
    print("| **mean** | " + " | ".join(f"{mean[k]:.2f}" for k in METHODS) + f" | {np.mean(gains):+.2f} "
          f"(min {np.min(gains):+.2f}) | {mean['former']:.2f} | {np.mean(over):+.2f} (min {np.min(over):+.2f}) |")


def per_class(items):
    print(f"\nper |Δθ| class, raw dB (peak = global max): hybrid / {DEFAULT_METHOD}")
    print("| material | " + " | ".join(f"{d}°" for d in (0, 15, 30, 45, 60)) + " |")
    print("|---" * 6 + "|")
    out = {}
    for name, ref, m in items:
        res = {k: metrics.psnr_per_elevation_difference(ref.values, reconstruct(m, k).values, ref.grid.theta)
               for k in ("hybrid", DEFAULT_METHOD)}
        out[name] = res
        cells = []
        for d in (0.0, 15.0, 30.0, 45.0, 60.0):
            h, n = res["hybrid"][d], res[DEFAULT_METHOD][d]
            cells.append(f"{h:.1f} / {'**' if n > h else ''}{n:.1f}{'**' if n > h else ''}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    return out


PLANS = ((90.0, 90.0), (135.0, 45.0))


def other_plans(sets):
    """Mean PSNR of linear and the default at the other α, β, and where the default loses."""
    print(f"\nother plans: linear / {DEFAULT_METHOD} mean, materials where {DEFAULT_METHOD} ≤ linear")
    print("| α / β | set | linear | former " + DEFAULT_METHOD + " | " + DEFAULT_METHOD +
          " | losses (worst margin) |\n|---|---|---|---|---|---|")
    out = {}
    for alpha, beta in PLANS:
        for which in sets:
            rows = []
            for name, model in materials(which).items():
                ref = models.tabulate(model, name=name)
                m = simulate(ref, alpha=alpha, beta=beta)
                rows.append((name, metrics.psnr(ref.values, reconstruct(m, "linear").values),
                             metrics.psnr(ref.values, reconstruct(m, DEFAULT_METHOD).values),
                             metrics.psnr(ref.values, reconstruct(m, DEFAULT_METHOD, **FORMER).values)))
            out[f"{alpha:g}/{beta:g}/{which}"] = rows
            lost = [r[0] for r in rows if r[2] <= r[1]]
            print(f"| {alpha:g}° / {beta:g}° | {which} | {np.mean([r[1] for r in rows]):.2f} | "
                  f"{np.mean([r[3] for r in rows]):.2f} | {np.mean([r[2] for r in rows]):.2f} | "
                  f"{len(lost)} of {len(rows)} "
                  f"({min(r[2] - r[1] for r in rows):+.2f}) {' '.join(lost)} |")
    return out


def renders(items, size=64, families=()):
    from brdf_slices.core.envmap import load_envmap
    env = load_envmap(GRACE) if os.path.exists(GRACE) else None
    extra = f", with slice families {[f.name for f in families]}" if families else ""
    print(f"\nreference renders ({size}², render PSNR dB{extra}): linear / former {DEFAULT_METHOD} / {DEFAULT_METHOD}")
    print("| material | front | left |" + (" grace |" if env is not None else ""))
    print("|---|---|---|" + ("---|" if env is not None else ""))
    out = {}
    for name, ref, m in items:
        if families:
            m = simulate(ref, families=families)
        recs = {k: reconstruct(m, k) for k in ("linear", DEFAULT_METHOD)}
        recs["former"] = reconstruct(m, DEFAULT_METHOD, **FORMER)
        cells = {}
        setups = [("front", {"light": "front"}), ("left", {"light": "left"})]
        if env is not None:
            setups.append(("grace", {"env": env, "env_lights": 256}))
        for label, kw in setups:
            img_ref = render.render_preview(ref, size=size, **kw)
            cells[label] = {k: render.psnr(render.render_preview(r, size=size, **kw), img_ref) for k, r in recs.items()}
        out[name] = cells
        print(f"| {name} | " + " | ".join(f"{c['linear']:.1f} / {c['former']:.1f} / {c[DEFAULT_METHOD]:.1f}"
                                         for c in cells.values()) + " |")
    means = {label: np.mean([out[n][label][DEFAULT_METHOD] for n in out]) for label in next(iter(out.values()))}
    mins = {label: np.min([out[n][label][DEFAULT_METHOD] for n in out]) for label in means}
    print(f"| **{DEFAULT_METHOD} mean (min)** | " + " | ".join(f"{means[k]:.1f} ({mins[k]:.1f})" for k in means) + " |")
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--renders", action="store_true")
    parser.add_argument("--plans", action="store_true")
    parser.add_argument("--json")
    args = parser.parse_args()
    report = {}
    for which in ("demo", "tuning"):
        items = tables(which)
        report[which] = rows = per_material(items)
        print_rows(f"{which} set, UTIA plan, α = β = 180°", rows)
        report[which + "_classes"] = per_class(items)
        sc = []
        for (name, ref, m), r in zip(items, rows):
            c = selfcheck(m)
            sc.append((name, r[DEFAULT_METHOD], c["predicted_psnr_db"], c["uncertainty_db"], c["held_out_psnr_db"]))
        print(f"\nself-check ({which}): | material | true | predicted ± | held-out |")
        for name, true, pred, unc, held in sc:
            print(f"| {name} | {true:.1f} | {pred:.1f} ± {unc:.1f} | {held:.1f} |")
        if which == "demo":
            report["offgrid"] = rows = per_material(items, alpha=150.0, beta=200.0, n_samples=37, phi_offset=3.3)
            print_rows("demo set, off-grid: 37 samples per slice from 3.3°, α = 150°, β = 200°", rows)
            plan = measurement_plan(UTIA_GRID, pairs=DEVICE_PAIRS)
            report["device"] = rows = per_material(items, plan=plan)
            print_rows(f"demo set, device mode: pairs {DEVICE_PAIRS}", rows)
        if args.renders:
            report[which + "_renders"] = renders(items)
            report[which + "_renders_retro"] = renders(items, families=(RETRO,))
    if args.renders:
        for which in REPORT_SETS:
            print(f"\n{which} family (reported, never tuned on):")
            report[which + "_renders"] = renders(tables(which))
    if args.plans:
        report["plans"] = other_plans(("demo", "tuning") + REPORT_SETS)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1, default=str)


if __name__ == "__main__":
    main()
