"""Would a lower bound on D² let the half-vector search skip diagonal slices on the fine grid?

For one subspace of the bench's θ 5° / φ 1° grid (``--pair``, grid indices) every searched point's
diagonal (general) slices are scored as usual; a slice could be skipped where a lower bound of its D²
— its half-vector elevation and θd ranges and its elevation pair, the terms an index over those
features would bucket — exceeds the point's fourth-best slice minimum (rigid slices included, the
neighbours kept).  Prints the share of slice scores that are still needed, and the share a perfect
bound (each slice's own minimum) would still need.

Run: ``OMP_NUM_THREADS=1 nice .venv/bin/python benchmarks/fine_grid_prune_bound.py`` (about 15 s).
"""

import argparse

import numpy as np

from brdf_slices.commands import bench
from brdf_slices.core import models
from brdf_slices.core.reconstruct import neighbours, prepare


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pair", type=int, nargs=2, default=(3, 7), help="grid indices (θi, θv) of the subspace")
    args = parser.parse_args()
    m = bench.fine_measurement(models.demo_fabric())
    op = prepare(m, "halfvector", keep=False, front_ratio=0)
    s = op._slices
    members = [row[row >= 0] for row in s.pad]
    h_lo, h_hi = np.array([(s.h[x, 2].min(), s.h[x, 2].max()) for x in members]).T
    g_lo, g_hi = np.array([(s.g[x].min(), s.g[x].max()) for x in members]).T
    minima, rigid, found, state = neighbours._GeneralScores.minima, neighbours._rigid_scores_turned, [], {}

    def rigid_spy(*a, **k):
        out = rigid(*a, **k)
        state["rigid"] = out[0]   # (every point of the call)
        return out

    init = neighbours._GeneralScores.__init__

    def init_spy(self, p, slices, rows, sig):   # keep what the bound needs per point and slice
        init(self, p, slices, rows, sig)
        h_p, _, _, g_p, e_p = p
        sh, se, sd, _ = sig
        gap = lambda x, lo, hi: np.maximum(np.maximum(lo[None] - x[:, None], x[:, None] - hi[None]), 0.0)
        ti, tv = slices.slice_ti[len(slices.rigid) + rows], slices.slice_tv[len(slices.rigid) + rows]
        de = np.minimum((ti - e_p[0]) ** 2 + (tv - e_p[1]) ** 2, (tv - e_p[0]) ** 2 + (ti - e_p[1]) ** 2)
        self.bound = (gap(h_p[:, 2], h_lo[rows], h_hi[rows]) ** 2 / sh ** 2 + de[None] / se ** 2
                      + gap(g_p, g_lo[rows], g_hi[rows]) ** 2 / sd ** 2)

    def minima_spy(self, lo, hi):
        out = minima(self, lo, hi)
        bound, d2 = self.bound[lo:hi], out[0].T   # (minima: (slices, points))
        assert np.all(bound <= d2 + 1e-3), "not a lower bound"
        found.append((state["rigid"][lo:hi], bound, d2))
        return out

    neighbours._rigid_scores_turned = rigid_spy
    neighbours._GeneralScores.__init__, neighbours._GeneralScores.minima = init_spy, minima_spy
    op._block(*args.pair)
    total = needed = exact = rigid_only = 0
    for d2_rigid, bound, d2 in found:
        fourth = np.sort(np.concatenate([d2_rigid, d2], axis=1), axis=1)[:, 3, None] + 0.01
        total += bound.size
        needed += np.count_nonzero(bound <= fourth)
        exact += np.count_nonzero(d2 <= fourth)   # a perfect lower bound: the slice's own minimum
        rigid_only += np.count_nonzero(d2 <= np.sort(d2_rigid, axis=1)[:, 3, None] + 0.01)
    print(f"subspace {tuple(args.pair)}: {total} diagonal slice scores, {needed / total:.1%} still needed "
          f"({1 - needed / total:.1%} could be skipped); with a perfect lower bound {exact / total:.1%} "
          f"(against the fourth-best rigid slice, known before any diagonal one is scored: {rigid_only / total:.1%})")


if __name__ == "__main__":
    main()
