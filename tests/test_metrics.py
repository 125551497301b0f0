"""PSNR metrics (core/metrics.py) against hand-computed values."""

import math

import numpy as np
import pytest

from brdf_slices.core import metrics
from brdf_slices.core.brdf import UTIA_GRID, TabulatedBRDF
from brdf_slices.core.errors import BRDFSlicesError


def table(seed=0, scale=5.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, scale, UTIA_GRID.shape + (3,))


def test_constant_error_known_value():
    ref = table()
    ref[1, 2, 3, 4, 0] = 8.0  # the peak M
    for e in (0.5, 0.01):
        assert metrics.psnr(ref, ref + e) == pytest.approx(20 * math.log10(8.0 / e), abs=1e-9)
        assert metrics.psnr(ref, ref - e) == pytest.approx(20 * math.log10(8.0 / e), abs=1e-9)


def test_known_value_mixed_errors():
    ref = np.array([1.0, 2.0, 4.0, 0.0])
    test = np.array([1.0, 3.0, 4.0, 2.0])  # MSE = (1 + 4) / 4
    assert metrics.psnr(ref, test) == pytest.approx(10 * math.log10(16 / 1.25), abs=1e-12)


def test_identical_inputs_give_inf():
    ref = table()
    assert metrics.psnr(ref, ref.copy()) == math.inf
    assert metrics.psnr(ref, ref, domain="log") == math.inf
    assert np.all(metrics.psnr_per_subspace(ref, ref) == math.inf)
    assert metrics.psnr(np.zeros(5), np.zeros(5)) == math.inf


def test_log_domain_known_value():
    ref = np.array([0.0, 1.0, math.e - 1, 10.0])
    test = ref.copy()
    test[1] = math.e ** 2 - 1  # log1p: 2 instead of log 2
    expected_mse = (2 - math.log(2)) ** 2 / 4
    assert metrics.psnr(ref, test, domain="log") == pytest.approx(
        10 * math.log10(math.log1p(10.0) ** 2 / expected_mse), abs=1e-12)
    # constant error in the log domain
    ref = table()
    ref[0, 0, 0, 0, 0] = 9.0
    test = np.expm1(np.log1p(ref) + 0.1)
    assert metrics.psnr(ref, test, domain="log") == pytest.approx(20 * math.log10(math.log(10.0) / 0.1), abs=1e-9)


def test_mask_uses_selected_values_and_global_peak():
    ref = table()
    ref[0, 0, 0, 0, :] = 10.0
    mask = np.zeros(UTIA_GRID.shape, dtype=bool)
    mask[2:4] = True  # a grid-shaped mask applies to all channels
    test = ref.copy()
    test[mask] += 0.2
    test[~mask] += 3.0  # outside the mask: ignored
    assert metrics.psnr(ref, test, mask=mask) == pytest.approx(20 * math.log10(10 / 0.2), abs=1e-9)
    assert metrics.psnr(ref, test, mask=~mask) == pytest.approx(20 * math.log10(10 / 3.0), abs=1e-9)
    full_mask = np.broadcast_to(mask[..., None], ref.shape)
    assert metrics.psnr(ref, test, mask=full_mask) == pytest.approx(metrics.psnr(ref, test, mask=mask), abs=1e-12)
    # masked values only identical -> inf
    test[mask] = ref[mask]
    assert metrics.psnr(ref, test, mask=mask) == math.inf


def test_tabulated_brdf_inputs():
    values = table()
    ref = TabulatedBRDF(UTIA_GRID, values)
    test = TabulatedBRDF(UTIA_GRID, values * 1.01)
    assert metrics.psnr(ref, test) == pytest.approx(metrics.psnr(values, values * 1.01), abs=1e-12)
    assert metrics.psnr_per_subspace(ref, test).shape == (6, 6)


def test_per_subspace_known_values_with_global_peak():
    ref = table(scale=1.0)
    ref[5, 0, 5, 0, 2] = 4.0  # global peak, in subspace (5, 5)
    test = ref.copy()
    errors = np.arange(1, 37, dtype=float).reshape(6, 6) / 100
    test += errors[:, None, :, None, None]
    per = metrics.psnr_per_subspace(ref, test)
    np.testing.assert_allclose(per, 20 * np.log10(4.0 / errors), atol=1e-9)
    # the whole-table figure pools the subspace MSEs
    assert metrics.psnr(ref, test) == pytest.approx(10 * math.log10(16 / np.mean(errors ** 2)), abs=1e-9)
    # log domain: global peak log(1 + 4)
    log_per = metrics.psnr_per_subspace(ref, test, domain="log")
    i, j = 2, 3
    mse = np.mean((np.log1p(ref[i, :, j]) - np.log1p(test[i, :, j])) ** 2)
    assert log_per[i, j] == pytest.approx(10 * math.log10(math.log(5.0) ** 2 / mse), abs=1e-9)


def test_per_subspace_mask_and_channelless_input():
    ref = table()[..., 0]
    ref[0, 0, 0, 0] = 6.0
    test = ref + 0.3
    mask = np.zeros(ref.shape, dtype=bool)
    mask[1, :, 2] = True
    per = metrics.psnr_per_subspace(ref, test, mask=mask)
    assert per[1, 2] == pytest.approx(20 * math.log10(6.0 / 0.3), abs=1e-9)
    assert np.isnan(per).sum() == 35


def test_per_elevation_difference():
    ref = table(scale=1.0)
    ref[0, 0, 0, 0, 0] = 2.0
    errors = np.abs(np.subtract.outer(np.arange(6), np.arange(6))) * 0.01 + 0.01
    test = ref + errors[:, None, :, None, None]
    classes = metrics.psnr_per_elevation_difference(ref, test, UTIA_GRID.theta)
    assert list(classes) == [0.0, 15.0, 30.0, 45.0, 60.0, 75.0]
    for k, (delta, db) in enumerate(classes.items()):
        assert db == pytest.approx(20 * math.log10(2.0 / (0.01 * (k + 1))), abs=1e-9)
    with pytest.raises(BRDFSlicesError, match="theta axis"):
        metrics.psnr_per_elevation_difference(ref, test, [0, 15])


def test_large_tables_in_blocks(monkeypatch):
    ref = table(1)
    test = ref + np.random.default_rng(2).normal(0, 0.1, ref.shape)
    whole = metrics.psnr(ref, test), metrics.psnr_per_subspace(ref, test)
    monkeypatch.setattr(metrics, "_BLOCK", 1000)  # one θi row per block
    assert metrics.psnr(ref, test) == pytest.approx(whole[0], abs=1e-9)
    np.testing.assert_allclose(metrics.psnr_per_subspace(ref, test), whole[1], atol=1e-9)


@pytest.mark.parametrize("bad", ["nan_ref", "nan_test", "inf_test"])
def test_nan_input_is_an_error(bad):
    ref, test = table(), table(1)
    {"nan_ref": ref, "nan_test": test, "inf_test": test}[bad][1, 1, 1, 1, 1] = (
        math.inf if bad == "inf_test" else math.nan)
    with pytest.raises(BRDFSlicesError, match="NaN"):
        metrics.psnr(ref, test)
    with pytest.raises(BRDFSlicesError, match="NaN"):
        metrics.psnr_per_subspace(ref, test)


def test_shape_and_argument_errors():
    ref = table()
    with pytest.raises(BRDFSlicesError, match="different shapes"):
        metrics.psnr(ref, ref[..., :2])
    with pytest.raises(BRDFSlicesError, match="domain"):
        metrics.psnr(ref, ref, domain="srgb")
    with pytest.raises(BRDFSlicesError, match="mask"):
        metrics.psnr(ref, ref, mask=np.ones((6, 48), dtype=float))
    with pytest.raises(BRDFSlicesError, match="does not match"):
        metrics.psnr(ref, ref, mask=np.ones((6, 47), dtype=bool))
    with pytest.raises(BRDFSlicesError, match="selects no values"):
        metrics.psnr(ref, ref + 1, mask=np.zeros(ref.shape, dtype=bool))
    with pytest.raises(BRDFSlicesError, match="positive peak"):
        metrics.psnr(np.zeros(4), np.ones(4))
    with pytest.raises(BRDFSlicesError, match="log"):
        metrics.psnr(ref, ref - 10, domain="log")
    with pytest.raises(BRDFSlicesError, match="per-subspace"):
        metrics.psnr_per_subspace(ref[0, 0], ref[0, 0])
