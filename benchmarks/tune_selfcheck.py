"""Calibrate the self-check: true raw PSNR − bootstrap PSNR per method (core/reconstruct/selfcheck.py).

Run: ``nice .venv/bin/python benchmarks/tune_selfcheck.py [--methods a,b] [--write] [--geometries]``
(about six minutes on two cores for every method, three with ``--methods halfvector``).  The
offset of each method is the mean of (true − bootstrap) over the tuning and demo sets, its ±
the largest prediction error there (the 90th percentile left too many of the generality
families outside); the generality families (``fibre``, ``retro``, ``paint``) are only
reported, never fitted.
Prints per set the prediction error's mean (bias), standard deviation (spread) and how many
materials fall inside the ±, a per-material table of the default method, and the
``CALIBRATION`` line; ``--write`` puts that line into selfcheck.py.  ``--geometries`` fits the
default method's ``CALIBRATION_OTHER`` per geometry class on the tuning and demo sets (``on-grid``:
α = β = 90° and α = 135°, β = 45°; ``off-grid``: 37 samples per slice) and reports every set there.
"""

import argparse
import math
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import REPORT_SETS, TUNING_SETS, tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import DEFAULT_METHOD, METHODS, reconstruct, selfcheck  # noqa: E402
from brdf_slices.core.slices import simulate  # noqa: E402

selfcheck_module = sys.modules["brdf_slices.core.reconstruct.selfcheck"]  # the package exports the function
SELFCHECK = selfcheck_module.__file__
GEOMETRIES = {"α = β = 90°": ("on-grid", {"alpha": 90.0, "beta": 90.0}),
              "α = 135°, β = 45°": ("on-grid", {"alpha": 135.0, "beta": 45.0}),
              "off-grid (37 samples from 3.3°, α = 150°, β = 200°)": (
                  "off-grid", {"alpha": 150.0, "beta": 200.0, "n_samples": 37, "phi_offset": 3.3})}


def figures(items, methods, **simulate_options):
    """{method: [(name, true dB, bootstrap dB)]}."""
    out = {m: [] for m in methods}
    for name, ref, m in items:
        if simulate_options:
            m = simulate(ref, **simulate_options)
        for method in methods:
            rec = reconstruct(m, method)
            check = selfcheck(m, method, reconstruction=rec)
            out[method].append((name, metrics.psnr(ref.values, rec.values), check["bootstrap_psnr_db"]))
    return out


def stats(rows, offset, band):
    """(bias, spread, max |error|, inside the band, count) of the prediction error true − predicted."""
    err = np.array([t - (b + offset) for _, t, b in rows])
    return err.mean(), err.std(), np.abs(err).max(), int(np.sum(np.abs(err) <= band + 1e-9)), err.size


def summary(rows, offset, band):
    bias, spread, worst, inside, n = stats(rows, offset, band)
    return f"bias {bias:+.2f} dB, spread {spread:.2f} dB, max |error| {worst:.2f} dB, inside ± {band:.1f}: {inside}/{n}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--write", action="store_true", help="write the CALIBRATION line into selfcheck.py")
    parser.add_argument("--geometries", action="store_true")
    args = parser.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    sets = {which: tables(which) for which in TUNING_SETS + REPORT_SETS}
    data = {which: figures(items, methods) for which, items in sets.items()}
    calib = dict(selfcheck_module.CALIBRATION)
    for method in methods:
        fit = [r for which in TUNING_SETS for r in data[which][method]]
        offset = float(np.mean([t - b for _, t, b in fit]))
        band = math.ceil(10 * max(abs(t - b - offset) for _, t, b in fit) - 1e-9) / 10
        calib[method] = (round(offset, 1), band)
        print(f"\n{method}: offset {offset:+.2f} dB, ± {band:.1f} dB (fitted on {' + '.join(TUNING_SETS)})")
        for which in sets:
            tag = "fitted" if which in TUNING_SETS else "not fitted"
            print(f"  {which:7s} ({tag:10s}): {summary(data[which][method], calib[method][0], band)}")
    print("\n| method | offset | ± | set | bias | spread | max error | inside ± |\n|---|---|---|---|---|---|---|---|")
    for method in methods:
        offset, band = calib[method]
        for k, which in enumerate(sets):
            bias, spread, worst, inside, n = stats(data[which][method], offset, band)
            head = f"| `{method}` | {offset:+.1f} dB | {band:.1f} dB" if k == 0 else "| | |"
            tag = "fitted" if which in TUNING_SETS else "not fitted"
            print(f"{head} | {which} ({tag}) | {bias:+.2f} | {spread:.2f} | {worst:.2f} | {inside}/{n} |")
    if DEFAULT_METHOD in methods:
        offset, band = calib[DEFAULT_METHOD]
        print(f"\n| material | set | true | predicted | bootstrap | error |\n|---|---|---|---|---|---|")
        for which in sets:
            for name, t, b in data[which][DEFAULT_METHOD]:
                print(f"| {name} | {which} | {t:.1f} | {b + offset:.1f} ± {band:.1f} | {b:.1f} | {t - b - offset:+.1f} |")
    line = "CALIBRATION = {" + ", ".join(f'"{m}": ({o}, {u})' for m, (o, u) in calib.items()) + "}"
    print("\n" + line)
    lines = {"CALIBRATION": line}
    if args.geometries and DEFAULT_METHOD in methods:
        # other plans: per geometry class, fitted on the tuning and demo sets at its geometries
        other = {label: (kind, {which: figures(sets[which], [DEFAULT_METHOD], **options)[DEFAULT_METHOD]
                                for which in sets}) for label, (kind, options) in GEOMETRIES.items()}
        fitted = {}
        for kind in dict.fromkeys(k for k, _ in other.values()):
            fit = [r for k, by_set in other.values() if k == kind for which in TUNING_SETS for r in by_set[which]]
            offset = float(np.mean([t - b for _, t, b in fit]))
            band = math.ceil(10 * max(abs(t - b - offset) for _, t, b in fit) - 1e-9) / 10
            fitted[kind] = (round(offset, 1), band)
            print(f"\n{kind} plans, {DEFAULT_METHOD}: offset {offset:+.2f} dB, ± {band:.1f} dB "
                  f"(fitted on {' + '.join(TUNING_SETS)})")
        print("\n| plan | class | offset | ± | set | bias | spread | max error | inside ± |\n"
              "|---|---|---|---|---|---|---|---|---|")
        for label, (kind, by_set) in other.items():
            offset, band = fitted[kind]
            for which, rows in by_set.items():
                bias, spread, worst, inside, n = stats(rows, offset, band)
                tag = "fitted" if which in TUNING_SETS else "not fitted"
                print(f"| {label} | {kind} | {offset:+.1f} | {band:.1f} | {which} ({tag}) | {bias:+.2f} | {spread:.2f} | "
                      f"{worst:.2f} | {inside}/{n} |")
        lines["CALIBRATION_OTHER"] = "CALIBRATION_OTHER = {" + ", ".join(
            f'"{kind}": {{"{DEFAULT_METHOD}": ({o}, {u})}}' for kind, (o, u) in fitted.items()) + "}"
        print(lines["CALIBRATION_OTHER"])
    if args.write:
        text = open(SELFCHECK, encoding="utf-8").read()
        for name, new in lines.items():
            text = re.sub(name + r" = \{.*?\}\n", new.replace("\\", "\\\\") + "\n", text, count=1, flags=re.S)
        with open(SELFCHECK, "w", encoding="utf-8") as f:
            f.write(text)
        print(f"written to {SELFCHECK}")


if __name__ == "__main__":
    main()
