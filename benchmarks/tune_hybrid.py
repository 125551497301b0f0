"""Measure the default switch of ``hybrid``: raw PSNR vs ``min_delta_theta``.

Run: ``.venv/bin/python benchmarks/tune_hybrid.py``.  Stencils are used where
|θi − θv| ≥ min_delta_theta; 0 is the stencil everywhere (degenerate subspaces fall back to
linear), 90 is linear everywhere.  The default is the best mean over the tuning materials
(:mod:`tuning`); the demo set is reported beside it, as is the per-class table that explains it.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import reconstruct  # noqa: E402

SWITCHES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)


def main():
    best = {}
    for which in ("tuning", "demo"):
        items = tables(which)
        means = {}
        for d in SWITCHES:
            means[d] = float(np.mean([metrics.psnr(ref.values, reconstruct(m, "hybrid", min_delta_theta=d).values)
                                      for _, ref, m in items]))
        print(f"{which:7s} mean raw PSNR by min_delta_theta: "
              + "  ".join(f"{d:g}°: {v:.3f}" for d, v in means.items()))
        best[which] = max(means, key=means.get)
        # per class: stencil vs linear, pooled over the set (why the switch sits where it does)
        sums = {}
        for _, ref, m in items:
            for name in ("linear", "stencil"):
                per = metrics.psnr_per_elevation_difference(ref.values, reconstruct(m, name).values, ref.grid.theta)
                for k, v in per.items():
                    sums.setdefault((name, k), []).append(v)
        print(f"{which:7s} per |Δθ| class, mean dB linear / stencil: " + "  ".join(
            f"{k:g}°: {np.mean(sums[('linear', k)]):.2f}/{np.mean(sums[('stencil', k)]):.2f}"
            for k in sorted({k for _, k in sums}) if np.isfinite(np.mean(sums[('linear', k)]))))
    print("best switch: tuning", best["tuning"], "demo", best["demo"])


if __name__ == "__main__":
    main()
