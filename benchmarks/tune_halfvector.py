"""Choose the defaults of ``halfvector`` by evidence: raw PSNR gain over ``linear``.

Run: ``.venv/bin/python benchmarks/tune_halfvector.py [--json OUT.json]``.  The choice is made on
the tuning materials (:mod:`tuning`, not the demo set); the demo set is reported beside it.

``--variants`` instead compares the options added for issue 12 at the defaults (reading along the
slice, the θd feature, the front-view rule, the linear switch): table PSNR and the reference
renders (front sun, left sun, grace; 64²) on both sets, each material against the defaults of
before (``along_slice=0, front_band=0``).
"""

import argparse
import itertools
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import prepare, reconstruct  # noqa: E402

GRID = {"sigma_h": (0.04, 0.05, 0.06), "sigma_e": (0.3, 0.5, 0.8), "sigma_d": (0.07, 0.1, 0.15), "sigma_w": (2.0,),
        "neighbours": (4.0,), "radius": (0.6, 0.8), "isotropic_ratio": (0.0,)}
RATIOS = (0.0, 0.03, 0.1, 0.3, 1.0)  # second stage, at the chosen metric
BEFORE = {"along_slice": 0.0, "front_band": 0.0}  # issue 12's starting point
VARIANTS = ({}, {"along_slice": 1.0}, {"along_slice": 1.0, "front_band": 30.0},
            {"along_slice": 1.0, "front_band": 30.0, "theta_d_cos": 1.0, "sigma_d": 0.1},
            {"along_slice": 1.0, "front_band": 30.0, "theta_d_cos": 2.0},
            {"along_slice": 1.0, "front_band": 30.0, "linear_ratio": 0.5})
GRACE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "envmaps", "grace.hdr")


def variants():
    """Table and render PSNR of each variant (relative to BEFORE), per material."""
    from brdf_slices.core import render
    from brdf_slices.core.envmap import load_envmap
    setups = [("front", {"light": "front"}), ("left", {"light": "left"})]
    if os.path.exists(GRACE):
        setups.append(("grace", {"env": load_envmap(GRACE), "env_lights": 256}))
    items = tables("tuning") + tables("demo")
    refs = {name: [render.render_preview(ref, size=64, **kw) for _, kw in setups] for name, ref, _ in items}
    base = None
    for variant in VARIANTS:
        params = dict(BEFORE, **variant)
        rows = {}
        for name, ref, m in items:
            rec = reconstruct(m, "halfvector", **params)
            rows[name] = [metrics.psnr(ref.values, rec.values)] + [
                render.psnr(render.render_preview(rec, size=64, **kw), img) for (_, kw), img in zip(setups, refs[name])]
        table = np.array(list(rows.values()))
        worse = [n for n in rows if base is not None and rows[n][0] < base[n][0] - 1e-9]
        print(" ".join(f"{k}={v:g}" for k, v in variant.items()) or "before",
              "| mean " + " ".join(f"{x:.2f}" for x in table.mean(0)), "| min " + " ".join(f"{x:.2f}" for x in table.min(0)),
              "| columns table " + " ".join(label for label, _ in setups),
              f"| table worse than before: {', '.join(worse) or 'none'}", flush=True)
        if base is None:
            base = rows


def gains(sets, params, base):
    out = {}
    for which, items in sets.items():
        op = prepare(items[0][2], "halfvector", **params)
        out[which] = [metrics.psnr(ref.values, op.apply(m.samples())) - base[name] for name, ref, m in items]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json")
    parser.add_argument("--variants", action="store_true", help="compare the issue-12 options instead")
    args = parser.parse_args(argv)
    if args.variants:
        return variants()
    sets = {"tuning": tables("tuning"), "demo": tables("demo")}
    base = {name: metrics.psnr(ref.values, reconstruct(m, "linear").values)
            for items in sets.values() for name, ref, m in items}
    rows = []
    for values in itertools.product(*GRID.values()):
        params = dict(zip(GRID, values))
        g = gains(sets, params, base)
        rows.append({"params": params, **{f"{w}_mean": float(np.mean(v)) for w, v in g.items()},
                     **{f"{w}_min": float(np.min(v)) for w, v in g.items()}})
        print(" ".join(f"{k}={v:g}" for k, v in params.items()),
              " ".join(f"{w}: mean {np.mean(v):+.2f} min {np.min(v):+.2f}" for w, v in g.items()), flush=True)
    # the rule: among the settings within 0.5 dB of the best tuning mean, the best tuning minimum
    top = max(r["tuning_mean"] for r in rows)
    best = max((r for r in rows if r["tuning_mean"] >= top - 0.5), key=lambda r: r["tuning_min"])
    print("best metric on the tuning set:", best)
    stage2 = []
    for ratio in RATIOS:
        params = dict(best["params"], isotropic_ratio=ratio)
        g = gains(sets, params, base)
        stage2.append({"params": params, **{f"{w}_mean": float(np.mean(v)) for w, v in g.items()},
                       **{f"{w}_min": float(np.min(v)) for w, v in g.items()}})
        print(f"isotropic_ratio={ratio:g}", " ".join(f"{w}: mean {np.mean(v):+.2f} min {np.min(v):+.2f} ["
              + " ".join(f"{x:+.1f}" for x in v) + "]" for w, v in g.items()), flush=True)
    best = max(stage2, key=lambda r: r["tuning_mean"])
    print("best on the tuning set:", best)
    rows += stage2
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"grid": rows, "best": best}, f, indent=1)


if __name__ == "__main__":
    main()
