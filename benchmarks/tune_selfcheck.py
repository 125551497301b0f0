"""Calibrate the self-check: true raw PSNR − held-out PSNR per method on the tuning materials.

Run: ``.venv/bin/python benchmarks/tune_selfcheck.py``.  Prints the per-material figures for
the tuning and the demo set and the (offset, spread) = (median, standard deviation) of the
difference on the tuning set, the values of ``core.reconstruct.selfcheck.CALIBRATION``; on the
demo set it reports how far the calibrated prediction is from the truth.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import METHODS, reconstruct, selfcheck  # noqa: E402


def differences(which):
    out = {m: [] for m in METHODS}
    for name, ref, m in tables(which):
        line = []
        for method in METHODS:
            true = metrics.psnr(ref.values, reconstruct(m, method).values)
            held = selfcheck(m, method)["held_out_psnr_db"]
            out[method].append(true - held)
            line.append(f"{method} {true:5.1f}/{held:5.1f}")
        print(f"{which:6s} {name:24s} true/held-out: " + "  ".join(line), flush=True)
    return out


def main():
    tune = differences("tuning")
    calib = {m: (round(float(np.median(d)), 1), round(float(np.std(d)), 1)) for m, d in tune.items()}
    print("CALIBRATION =", calib)
    demo = differences("demo")
    for m, d in demo.items():
        err = np.array(d) - calib[m][0]
        print(f"demo {m:10s}: prediction error mean {err.mean():+.2f} dB, max |error| {np.abs(err).max():.2f} dB, "
              f"held-out below the truth on {int(np.sum(np.array(d) > 0))}/{len(d)}")


if __name__ == "__main__":
    main()
