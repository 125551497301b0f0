"""The half-vector search's shortcuts (issue 12, the fine grid's CPU): the K nearest slices by integer
keys, the first least score by whole rows, and the streamed apply leaving out points whose values a
rule replaces whatever the rows give."""

import numpy as np

from brdf_slices.core import models
from brdf_slices.core.reconstruct import clear_cache, halfvector, neighbours, prepare
from brdf_slices.core.slices import simulate


def _stable_k(d2, labels, k):
    """The k least D² (S, n) of each column: a stable sort of D² rounded to 9 decimals, by label."""
    by_label = np.argsort(labels, kind="stable")
    rounded = np.round(d2[by_label].T, 9)
    return by_label[np.argsort(rounded, axis=1, kind="stable")[:, :k]]


def test_k_nearest_is_a_stable_sort_of_the_rounded_d2():
    rng = np.random.default_rng(3)
    for trial in range(120):
        width, n = int(rng.integers(5, 40)), int(rng.integers(1, 200))
        k = int(rng.integers(1, 5))
        d2 = rng.random((width, n)) * 10.0 ** rng.uniform(-3, 5)
        kind = trial % 4
        if kind == 1:   # exact ties (symmetric configurations)
            d2 = np.round(d2, 1)
        elif kind == 2:   # ties only after rounding to 9 decimals
            d2 = np.round(d2, 9) + rng.choice([0.0, 1e-10, 4e-10], size=d2.shape)
        elif kind == 3:   # left-out slices (inf), at least k others per point
            d2[k:][rng.random((width - k, n)) < 0.4] = np.inf
        labels = rng.permutation(width) * 3 + 7
        assert np.array_equal(neighbours._k_nearest(d2, labels, k), _stable_k(d2, labels, k)), trial
    # D² too large for the integer keys: the plain way, the same choice
    d2 = rng.random((12, 50)) * 1e7
    labels = np.arange(12)[::-1]
    assert np.array_equal(neighbours._k_nearest(d2, labels, 4), _stable_k(d2, labels, 4))


def test_first_least_is_the_first_argmin():
    rng = np.random.default_rng(4)
    for n_l in (1, 3, 24, 200):
        scores = np.round(rng.standard_normal((n_l, 500)), 1).astype(np.float32)   # many ties
        assert np.array_equal(neighbours._first_least(scores), scores.argmin(axis=0))


def test_streamed_apply_skips_the_points_the_front_rule_replaces(monkeypatch):
    """Points the front rule reads at share 1 (its values replace the rows') are not searched where
    their whole orbit is; the table is the same as searching them (to rounding) and as the kept one."""
    m = simulate(models.tabulate(models.demo_materials()["fabric_twill_red"]))
    searched, nearest = [], neighbours.nearest
    monkeypatch.setattr(neighbours, "nearest", lambda wi, *a, **k: searched.append(len(wi)) or nearest(wi, *a, **k))
    clear_cache()
    op = prepare(m, "halfvector", keep=False)
    searched.clear()
    skipping = op.apply(m.samples())
    n_skipping = sum(searched)
    values = halfvector.HalfVectorOperator._block_values
    monkeypatch.setattr(halfvector.HalfVectorOperator, "_block_values",
                        lambda self, a, b, samples_t, variants, replaced=None: values(self, a, b, samples_t, variants))
    searched.clear()
    every = op.apply(m.samples())
    assert n_skipping < 0.8 * sum(searched)
    peak = np.max(np.abs(every))
    assert np.max(np.abs(skipping - every)) <= 1e-14 * peak
    monkeypatch.undo()
    clear_cache()
    kept = prepare(m, "halfvector").apply(m.samples())
    assert np.max(np.abs(skipping - kept)) <= 1e-12 * peak


def test_rows_of_a_point_do_not_depend_on_the_points_searched_with_it():
    """A call with fewer points than neighbours gives each point its K neighbours, as a larger call."""
    from brdf_slices.core.brdf import to_cartesian
    m = simulate(models.tabulate(models.demo_materials()["fabric_twill_red"]))
    s = neighbours.SampleSlices(*halfvector.sample_directions(m))
    rng = np.random.default_rng(6)
    wi, wv = to_cartesian(np.radians(30.0), rng.uniform(0, 2 * np.pi, 40)), to_cartesian(np.radians(45.0), rng.uniform(0, 2 * np.pi, 40))
    scales = (0.05, 0.5, 2.0, 0.07, 4, 0.8)   # (σh, σe, σw, σd, neighbours, radius): the defaults
    idx, w = neighbours.nearest(wi, wv, s, *scales)
    assert idx.shape == (40, 8)
    for q in (0, 17, 39):
        one_idx, one_w = neighbours.nearest(wi[q:q + 1], wv[q:q + 1], s, *scales)
        assert one_idx.shape == (1, 8)
        assert np.array_equal(np.sort(one_idx[0, :4]), np.sort(idx[q, :4]))
        assert np.allclose(np.sort(one_w[0]), np.sort(w[q]), rtol=1e-9, atol=1e-12)


def test_a_subspace_replaced_everywhere_still_has_values():
    """Every point of a subspace replaced: one point is searched (no search of no points), the values
    there are the measured samples' (the caller replaces the rest)."""
    from brdf_slices.core.brdf import UTIA_GRID
    from brdf_slices.core.slices import measurement_plan
    twill = models.tabulate(models.demo_materials()["fabric_twill_red"])
    device = measurement_plan(UTIA_GRID, pairs=[(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0)])
    for m, pairs in ((simulate(twill), ((2, 4), (3, 3))), (simulate(twill, plan=device), ((0, 3), (0, 0)))):
        op = prepare(m, "halfvector", keep=False)
        samples_t = np.ascontiguousarray(m.samples().T)
        n = op.grid.phi.size ** 2
        for a, b in pairs:   # (θi = 0 unmeasured: searched, no turned copies to keep)
            values = op._block_values(a, b, samples_t, {}, np.ones(n, dtype=bool))
            assert values.shape == (samples_t.shape[0], n) and np.all(np.isfinite(values))
            full = op._block_values(a, b, samples_t, {})
            g = op._geoms.get((a, b))
            for at, hit in op._hits[g.key(False)] if g is not None else ():   # measured points: their samples
                assert np.array_equal(values[:, at], full[:, at])


def test_orders_left_unscored_are_never_the_nearer():
    """Far from θi = θv one order of a diagonal slice is nearer everywhere: the other is not scored,
    and each slice's least D² and order are those of scoring both."""
    from brdf_slices.core.brdf import to_cartesian
    m = simulate(models.tabulate(models.demo_materials()["fabric_twill_red"]))
    s = neighbours.SampleSlices(*halfvector.sample_directions(m))
    rng = np.random.default_rng(8)
    sig = (0.05, 0.5, 0.07, 2.0)   # (σh, σe, σd, σw): the defaults
    left_out = 0
    for ti, tv in ((15.0, 60.0), (30.0, 45.0), (45.0, 45.0)):
        wi, wv = (to_cartesian(np.radians(t), rng.uniform(0, 2 * np.pi, 300)) for t in (ti, tv))
        h = neighbours.half_vectors(wi, wv)
        p = (h, wi, wv, neighbours.theta_d_feature(wi, h, "angle"), (np.radians(ti), np.radians(tv)))
        scores = neighbours._GeneralScores(p, s, np.arange(len(s.general)), sig)
        d2, swapped = scores.minima(0, 300)
        left_out += 2 * scores.n_g - scores.kept.size
        scores.kept, scores.right_kept = np.arange(2 * scores.n_g), scores.right   # every order scored
        assert all(np.array_equal(x, y) for x, y in zip((d2, swapped), scores.minima(0, 300)))
    assert left_out > 0
