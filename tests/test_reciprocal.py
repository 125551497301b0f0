"""Twin slices of plans that measure both orders of an elevation pair (core/reconstruct/reciprocal.py)."""

import numpy as np
import pytest

from brdf_slices.core import metrics, models
from brdf_slices.core.measurement import Slice, SliceMeasurement
from brdf_slices.core.reconstruct import clear_cache, prepare, reconstruct
from brdf_slices.core.reconstruct.reciprocal import FoldedOperator, fold_twins
from brdf_slices.core.slices import simulate


@pytest.fixture(scope="module")
def linen():
    return models.tabulate(models.generality_families()["microcylinder"]["microcylinder_linen_plain_0"])


def _keys(m):
    return [s.key() for s in m.slices]


def test_both_orders_fold_to_the_one_order_plan(linen):
    one = simulate(linen)
    both = simulate(linen, reciprocity=False)
    folded, pairs = fold_twins(both)
    assert both.n_samples > one.n_samples
    assert _keys(folded) == _keys(one)
    np.testing.assert_allclose(folded.samples(), one.samples(), rtol=1e-12, atol=0)   # the model: reciprocal to rounding
    assert pairs.shape == (2, one.n_samples)
    assert fold_twins(one) == (one, None)


def test_a_twin_is_found_only_where_light_and_view_swapped_stay_on_the_line(linen):
    both = simulate(linen, alpha=90.0, beta=180.0, reciprocity=False)
    folded, _ = fold_twins(both)
    gone = {(s.kind, s.pair) for s in both.slices} - {(s.kind, s.pair) for s in folded.slices}
    # the diagonal family swaps onto itself for any β, the axial one (offset α) only for α = 0 or 180°,
    # and any family where the twin's light is the normal (θv = 0: its azimuth means nothing)
    assert {(k, p) for k, p in gone if k == "axial"} == {("axial", (t, 0.0)) for t in (15.0, 30.0, 45.0, 60.0, 75.0)}
    assert all(a > b for _, (a, b) in gone)
    assert {p for k, p in gone if k == "diagonal"} == {p for k, p in ((s.kind, s.pair) for s in both.slices)
                                                       if k == "diagonal" and p[0] > p[1] > 0}
    assert fold_twins(folded)[1] is None   # folding twice changes nothing


def test_twins_between_the_samples_join_the_kept_slice(linen):
    """Azimuths not symmetric under the swap (offset 3.3°): the swapped samples fall between the kept
    slice's; they join it (before: nothing folded, 28.18 dB one order against 26.88 both)."""
    both = simulate(linen, reciprocity=False, phi_offset=3.3)
    folded, pairs = fold_twins(both)
    one = simulate(linen, phi_offset=3.3)
    assert len(folded.slices) == len(one.slices)
    assert [s.pair for s in folded.slices] == [s.pair for s in one.slices]
    assert pairs.shape[1] == folded.n_samples and folded.n_samples < both.n_samples
    swapped = [s for s in folded.slices if s.kind == "diagonal" and 0 < s.theta_i < s.theta_v]
    assert swapped and all(s.phi_v.size == 96 for s in swapped)   # 48 own + 48 swapped between them
    rec = prepare(both).apply(both.samples())
    assert metrics.psnr(linen, rec) >= metrics.psnr(linen, prepare(one).apply(one.samples())) - 0.05
def test_twinned_readings_are_averaged():
    grid = models.UTIA_GRID
    phi = np.arange(0.0, 360.0, 30.0)
    a = Slice("diagonal", 15.0, 30.0, phi, np.ones(phi.size))
    b_phi = np.mod(a.phi_i(180.0, 180.0), 360.0)   # light and view swapped
    b = Slice("diagonal", 30.0, 15.0, b_phi, np.full(phi.size, 3.0))
    m = SliceMeasurement(180.0, 180.0, [a, b], grid, channels=("Y",))
    folded, pairs = fold_twins(m)
    assert len(folded.slices) == 1 and folded.slices[0].pair == (15.0, 30.0)
    np.testing.assert_array_equal(folded.samples(), np.full((phi.size, 1), 2.0))
    # a twin off by more than the tolerance holds other configurations of the line: they join, unaveraged
    off = Slice("diagonal", 30.0, 15.0, b_phi + 1e-3, np.full(phi.size, 3.0))
    folded, pairs = fold_twins(SliceMeasurement(180.0, 180.0, [a, off], grid, channels=("Y",)))
    assert len(folded.slices) == 1 and folded.n_samples == 2 * phi.size and np.all(pairs[0] == pairs[1])
    assert sorted(folded.samples().ravel()) == [1.0] * phi.size + [3.0] * phi.size


def test_halfvector_on_both_orders_is_the_table_of_one_order(linen):
    """Measuring each configuration twice must not change the table: before the fold the twins
    took two of the four neighbours' places and hid every left-out slice (linen 28.1 -> 23.2 dB)."""
    clear_cache()
    one, both = simulate(linen), simulate(linen, reciprocity=False)
    op = prepare(both)
    assert isinstance(op, FoldedOperator) and op.n_samples == both.n_samples
    np.testing.assert_allclose(op.apply(both.samples()), prepare(one).apply(one.samples()), rtol=1e-9, atol=1e-14)
    assert sorted(map(str, op.choices(both.samples()))) == sorted(map(str, prepare(one).choices(one.samples())))
    rec = reconstruct(both)
    assert rec.values.shape == linen.values.shape
    assert op.inner is prepare(fold_twins(both)[0])   # one operator for the fold, shared through the cache
    with pytest.raises(AttributeError, match="inner"):
        op.rows_for(frozenset())
    with pytest.raises(Exception, match="samples"):
        op.apply(one.samples())


def test_selfcheck_reads_both_orders_as_one(linen):
    """The held-out slice must not be seen through its twin (it was: 22.2 dB held out -> 26.8)."""
    from brdf_slices.core.reconstruct import selfcheck
    one, both = selfcheck(simulate(linen)), selfcheck(simulate(linen, reciprocity=False))
    for key in ("predicted_psnr_db", "uncertainty_db", "held_out_psnr_db", "bootstrap_psnr_db"):
        assert both[key] == pytest.approx(one[key], abs=0.01), key
