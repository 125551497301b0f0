"""CPU time of the half-vector search on the bench's fine grid (θ 5°, φ 1°), subspace by subspace.

For some subspaces (grid indices) the rows are built by ``HalfVectorOperator._block`` (the search of
the points of one orbit, then the others read by symmetry; the streamed apply's ``_block_values`` makes
the same search and spreads values instead of rows). Prints the thread CPU per subspace (the fastest of
``--rounds``), and how much of it is the search itself (``neighbours.nearest``) and its parts. The demo
fabric's slices (``commands/bench.py``).

``--streamed`` times the streamed apply's ``_block_values`` instead, given the points the front rule
replaces as the stream gives them (``_stream_rules``: those points are not searched where their whole
orbit is), and the subspaces' values.

Figures (``nice … fine_grid_search_time.py [--streamed]``, two runs each, interleaved with 2ae9e68's
tree first on PYTHONPATH, load 5): ``_block`` 89.0 / 79.0 ms a subspace at 2ae9e68, 62.8 / 64.6 ms at
edfa9d1 (the same rows); ``--streamed`` 81.6 / 75.9 ms at 2ae9e68 (no ``_stream_rules``: every orbit
searched), 39.0 / 35.0 ms now.

Run: ``nice .venv/bin/python benchmarks/fine_grid_search_time.py`` (about 20 s; no OMP_NUM_THREADS,
as in the bench: every product of the search is small enough for one BLAS thread).  With another
tree's package first on PYTHONPATH it times that tree's search (the parts it has).
"""

import argparse
import time
from collections import defaultdict

import numpy as np

from brdf_slices.commands import bench
from brdf_slices.core import models
from brdf_slices.core.reconstruct import neighbours, prepare
from brdf_slices.core.reconstruct.operator import channel_major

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


def streamed(op, m):
    """A function (a, b) -> the subspace's values as the streamed apply computes them (without the
    rules' own readings), the front rule's replaced points given as the stream gives them."""
    samples_t = channel_major(m.samples(), op.n_samples)
    samples_c = np.ascontiguousarray(samples_t.T)
    chosen, errors = op._choose(samples_c, None)
    rules, lifts = dict(chosen), {}
    keys, exclude = op._front_choice(rules, op._front.accepted(samples_c, errors=errors, lifts=lifts))
    starts, variants = {(a, b): start for a, b, start in op.blocks}, {}
    if not hasattr(op, "_stream_rules"):   # (an older tree: every orbit searched)
        return lambda pair: op._block_values(*pair, samples_t, variants)

    def run(pair):
        replaced = op._stream_rules(pair + (starts[pair],), rules.get(pair), keys, exclude, lifts, samples_c)[1]
        return op._block_values(*pair, samples_t, variants, replaced)
    return run


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--streamed", action="store_true", help="time _block_values as the streamed apply runs it")
    args = parser.parse_args()
    m = bench.fine_measurement(models.demo_fabric())
    op = prepare(m, "halfvector", keep=False)
    run = lambda pair: op._block(*pair)
    if args.streamed:
        run = streamed(op, m)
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
            run(pair)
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
