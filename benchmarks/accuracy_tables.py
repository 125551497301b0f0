"""The tables of docs/accuracy.md: per material, per |Δθ| class, device mode, off-grid samples.

Run: ``.venv/bin/python benchmarks/accuracy_tables.py [--renders] [--json OUT.json]``.
Raw PSNR (dB) of the full table, as ``./brdfslices evaluate``; ``--renders`` adds reference
renders (front and left sun, the grace environment map when ../shared/envmaps has it).
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import tables  # noqa: E402

from brdf_slices.core import metrics, render  # noqa: E402
from brdf_slices.core.brdf import UTIA_GRID  # noqa: E402
from brdf_slices.core.reconstruct import DEFAULT_METHOD, reconstruct, selfcheck  # noqa: E402
from brdf_slices.core.slices import measurement_plan, simulate  # noqa: E402

METHODS = ("linear", "hybrid", "auto", DEFAULT_METHOD)
DEVICE_PAIRS = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0), (30.0, 60.0), (60.0, 60.0)]
GRACE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "envmaps", "grace.hdr")


def per_material(items, **simulate_options):
    rows = []
    for name, ref, m in items:
        if simulate_options:
            m = simulate(ref, **simulate_options)
        rows.append({"name": name, **{k: metrics.psnr(ref.values, reconstruct(m, k).values) for k in METHODS}})
    return rows


def print_rows(title, rows):
    print(f"\n{title}\n| material | " + " | ".join(METHODS) + f" | {DEFAULT_METHOD} − linear |")
    print("|---" * (len(METHODS) + 2) + "|")
    for r in rows:
        print(f"| {r['name']} | " + " | ".join(f"{r[k]:.2f}" for k in METHODS)
              + f" | {r[DEFAULT_METHOD] - r['linear']:+.2f} |")
    mean = {k: np.mean([r[k] for r in rows]) for k in METHODS}
    gains = [r[DEFAULT_METHOD] - r["linear"] for r in rows]
    print("| **mean** | " + " | ".join(f"{mean[k]:.2f}" for k in METHODS) + f" | {np.mean(gains):+.2f} "
          f"(min {np.min(gains):+.2f}) |")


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


def renders(items, size=64):
    from brdf_slices.core.envmap import load_envmap
    env = load_envmap(GRACE) if os.path.exists(GRACE) else None
    print(f"\nreference renders ({size}², render PSNR dB): linear / {DEFAULT_METHOD}")
    print("| material | front | left |" + (" grace |" if env is not None else ""))
    print("|---|---|---|" + ("---|" if env is not None else ""))
    out = {}
    for name, ref, m in items:
        recs = {k: reconstruct(m, k) for k in ("linear", DEFAULT_METHOD)}
        cells = {}
        setups = [("front", {"light": "front"}), ("left", {"light": "left"})]
        if env is not None:
            setups.append(("grace", {"env": env, "env_lights": 256}))
        for label, kw in setups:
            img_ref = render.render_preview(ref, size=size, **kw)
            cells[label] = {k: render.psnr(render.render_preview(r, size=size, **kw), img_ref) for k, r in recs.items()}
        out[name] = cells
        print(f"| {name} | " + " | ".join(f"{c['linear']:.1f} / {c[DEFAULT_METHOD]:.1f}" for c in cells.values()) + " |")
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--renders", action="store_true")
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
                report["renders"] = renders(items)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1, default=str)


if __name__ == "__main__":
    main()
