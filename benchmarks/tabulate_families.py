"""Wall time of :func:`core.models.tabulate` for the materials of the held-out families (issue 12).

Tabulates every material of ``--sets`` (default: the round-seven families, ``microflake``, ``thinfilm``) on the UTIA grid,
best of ``--rounds``, and checks that the table is finite and non-negative; ``--fine`` also tabulates
the first material of each set once on the bench's fine grid (θ 5°, φ 1°, ``commands/bench.py``).
Nothing is reconstructed.

Run: ``nice .venv/bin/python benchmarks/tabulate_families.py --fine`` (about a minute); the figures
are in ``docs/tabulate-families.txt``.
"""

import argparse
import time

import numpy as np

from brdf_slices.commands.bench import FINE_GRID
from brdf_slices.core import models
from brdf_slices.core.brdf import UTIA_GRID


def timed(model, grid, rounds):
    """(best seconds, table values) of ``rounds`` tabulations."""
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        values = models.tabulate(model, grid=grid).values
        best = min(best, time.perf_counter() - start)
    return best, values


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", default="microflake,thinfilm", help="generality families")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--fine", action="store_true", help="also one fine-grid tabulation per set")
    args = parser.parse_args()
    families = models.generality_families()
    for which in args.sets.split(","):
        print(f"{which}: UTIA grid {UTIA_GRID.shape}, best of {args.rounds}")
        for name, model in families[which].items():
            seconds, values = timed(model, UTIA_GRID, args.rounds)
            ok = bool(np.all(np.isfinite(values)) and np.all(values >= 0))
            print(f"  {name:36s} {1000 * seconds:7.1f} ms  finite and non-negative: {ok}")
        if args.fine:
            name, model = next(iter(families[which].items()))
            seconds, values = timed(model, FINE_GRID, 1)
            ok = bool(np.all(np.isfinite(values)) and np.all(values >= 0))
            print(f"  fine grid {FINE_GRID.shape}: {name} {seconds:.1f} s  finite and non-negative: {ok}")


if __name__ == "__main__":
    main()
