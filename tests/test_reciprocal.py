"""Twin slices of plans that measure both orders of an elevation pair (core/reconstruct/reciprocal.py)."""

import numpy as np
import pytest

from brdf_slices.core import models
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


def test_a_twin_is_found_only_where_light_and_view_swapped_are_a_sample(linen):
    both = simulate(linen, alpha=90.0, beta=180.0, reciprocity=False)
    folded, _ = fold_twins(both)
    gone = {(s.kind, s.pair) for s in both.slices} - {(s.kind, s.pair) for s in folded.slices}
    # the diagonal family swaps into itself for any β; the axial one only for α = 0 or 180°
    assert gone and all(kind == "diagonal" and a > b for kind, (a, b) in gone)
    assert sum(1 for s in folded.slices if s.kind == "axial") == sum(1 for s in both.slices if s.kind == "axial")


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
    # a twin off by more than the tolerance is a different configuration: nothing folds
    off = Slice("diagonal", 30.0, 15.0, b_phi + 1e-3, np.full(phi.size, 3.0))
    assert fold_twins(SliceMeasurement(180.0, 180.0, [a, off], grid, channels=("Y",)))[1] is None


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
    with pytest.raises(Exception, match="samples"):
        op.apply(one.samples())


def test_selfcheck_reads_both_orders_as_one(linen):
    """The held-out slice must not be seen through its twin (it was: 22.2 dB held out -> 26.8)."""
    from brdf_slices.core.reconstruct import selfcheck
    one, both = selfcheck(simulate(linen)), selfcheck(simulate(linen, reciprocity=False))
    for key in ("predicted_psnr_db", "uncertainty_db", "held_out_psnr_db", "bootstrap_psnr_db"):
        assert both[key] == pytest.approx(one[key], abs=0.01), key
