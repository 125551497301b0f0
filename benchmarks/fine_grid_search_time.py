"""CPU time of the half-vector search on the bench's fine grid (θ 5°, φ 1°), subspace by subspace.

For some subspaces (grid indices) the rows are built by ``HalfVectorOperator._block`` (the search of
the points of one orbit, then the others read by symmetry; the streamed apply's ``_block_values`` makes
the same search and spreads values instead of rows). Prints the thread CPU per subspace (the fastest of
``--rounds``), and how much of it is the search itself (``neighbours.nearest``) and its parts. The demo
fabric's slices (``commands/bench.py``).

Run: ``nice .venv/bin/python benchmarks/fine_grid_search_time.py`` (about 20 s; no OMP_NUM_THREADS,
as in the bench: every product of the search is small enough for one BLAS thread).  With another
tree's package first on PYTHONPATH it times that tree's search (the parts it has).
"""

import argparse
import time
from collections import defaultdict

from brdf_slices.commands import bench
from brdf_slices.core import models
from brdf_slices.core.reconstruct import neighbours, prepare

PAIRS = ((1, 2), (3, 7), (6, 9), (2, 12), (8, 8), (13, 14))
PARTS = ("nearest", "_nearest_chunk", "_rigid_scores_turned", "_GeneralScores.minima", "_GeneralScores.scores",
         "_general_scores", "_general_samples", "exact_d2")   # those the search has (older trees: some)


def timed(owner, name, spent):
    """Wrap ``owner.name`` so that its thread CPU adds up in ``spent[name]``."""
    f = getattr(owner, name)

    def wrapper(*args, **kwargs):
        c = time.thread_time()
        try:
            return f(*args, **kwargs)
        finally:
            spent[name] += time.thread_time() - c
    setattr(owner, name, wrapper)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=4)
    args = parser.parse_args()
    op = prepare(bench.fine_measurement(models.demo_fabric()), "halfvector", keep=False)
    spent = defaultdict(float)
    for part in PARTS:
        *owner, name = part.split(".")
        owner = getattr(neighbours, owner[0], None) if owner else neighbours
        if owner is not None and hasattr(owner, name):
            timed(owner, name, spent)
    best = None
    for _ in range(args.rounds):
        spent.clear()
        c = time.thread_time()
        for pair in PAIRS:
            op._block(*pair)
        total = time.thread_time() - c
        if best is None or total < best[0]:
            best = (total, dict(spent))
    total, parts = best
    per = lambda x: 1e3 * x / len(PAIRS)
    print(f"subspaces {', '.join(map(str, PAIRS))}: {per(total):.1f} ms of CPU each (fastest of {args.rounds} rounds)")
    for name, value in parts.items():
        print(f"  {name:<22} {per(value):6.1f} ms")


if __name__ == "__main__":
    main()
