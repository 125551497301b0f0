"""Choose the defaults of ``halfvector`` by evidence: raw PSNR gain over ``linear``.

Run: ``.venv/bin/python benchmarks/tune_halfvector.py [--json OUT.json]``.  The choice is made on
the tuning materials (:mod:`tuning`, not the demo set); the demo set is reported beside it.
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


def gains(sets, params, base):
    out = {}
    for which, items in sets.items():
        op = prepare(items[0][2], "halfvector", **params)
        out[which] = [metrics.psnr(ref.values, op.apply(m.samples())) - base[name] for name, ref, m in items]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json")
    args = parser.parse_args(argv)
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
