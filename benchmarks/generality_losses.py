"""Where the default method loses to ``linear`` on the generality families, whole table, one plan.

Per family (:data:`tuning.REPORT_SETS`, or ``--sets``): the mean raw PSNR of ``linear`` and of
``halfvector`` (with ``--variant NAME=VALUE[,NAME=VALUE]`` also of that variant, each material marked
where its table is bit-identical to the default's), and the materials where ``halfvector`` ≤
``linear`` with their margins.  Nothing here is tuned on: issue 12's "never lose to the original
method" reported per material (docs/accuracy.md, "Round six's two fixes").

Run: ``nice .venv/bin/python benchmarks/generality_losses.py [--sets a,b] [--alpha 180 --beta 180]
[--variant front_evidence_neighbours=0,front_lift_ramp=0,front_lift_contrast=0]`` (about a minute).
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from diagnose_losses import parse_variant  # noqa: E402
from tuning import REPORT_SETS, tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import reconstruct  # noqa: E402
from brdf_slices.core.slices import simulate  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", default=",".join(REPORT_SETS))
    parser.add_argument("--alpha", type=float, default=180.0)
    parser.add_argument("--beta", type=float, default=180.0)
    parser.add_argument("--variant", type=parse_variant, help="NAME=VALUE[,NAME=VALUE] of halfvector")
    args = parser.parse_args()
    label, params = (args.variant[0], args.variant[1][1]) if args.variant else (None, None)
    print(f"α = {args.alpha:g}°, β = {args.beta:g}°, whole-table raw PSNR (dB)"
          + (f"; variant {label}" if label else ""))
    losses, count = [], 0
    for which in args.sets.split(","):
        rows = []
        for name, ref, m in tables(which):
            if (args.alpha, args.beta) != (180.0, 180.0):
                m = simulate(ref, alpha=args.alpha, beta=args.beta)
            lin, hv = (reconstruct(m, method) for method in ("linear", "halfvector"))
            row = [name, metrics.psnr(ref.values, lin.values), metrics.psnr(ref.values, hv.values)]
            if params is not None:
                var = reconstruct(m, "halfvector", **params)
                row += [metrics.psnr(ref.values, var.values), np.array_equal(var.values, hv.values)]
                print(f"  {name:40s} linear {row[1]:6.2f}  halfvector {row[2]:6.2f}  variant {row[3]:6.2f}"
                      + ("  (identical)" if row[4] else ""), flush=True)
            rows.append(row)
            count += 1
            losses += [(name, row[2] - row[1])] if row[2] <= row[1] else []
        mean = np.mean([r[1:4] for r in rows], axis=0)
        print(f"{which:14s} linear {mean[0]:6.2f}  halfvector {mean[1]:6.2f}"
              + (f"  variant {mean[2]:6.2f}" if params is not None else "")
              + f"  losses {sum(r[2] <= r[1] for r in rows)} of {len(rows)}", flush=True)
    print(f"{len(losses)} of {count} materials lose to linear (summed shortfall {-sum(d for _, d in losses):.2f} dB): "
          + ", ".join(f"{name} {d:+.2f}" for name, d in losses))


if __name__ == "__main__":
    main()
