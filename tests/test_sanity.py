"""core.sanity: negative values, NaNs, reciprocity and energy checks reported as warnings."""

import warnings

import numpy as np
import pytest

from brdf_slices.core import models, sanity
from brdf_slices.core.brdf import Grid, TabulatedBRDF, UTIA_GRID
from brdf_slices.core.errors import BRDFSlicesError, BRDFSlicesWarning
from brdf_slices.core.measurement import Slice, SliceMeasurement
from brdf_slices.core.slices import simulate

COARSE = Grid.regular(30.0, 30.0, 60.0)


@pytest.fixture(scope="module")
def fabric():
    return models.tabulate(models.demo_fabric(), COARSE)


def test_good_data_has_no_problems(fabric):
    assert sanity.check_brdf(fabric) == []
    m = simulate(fabric, reciprocity=False)
    assert sanity.check_measurement(m) == []
    assert sanity.check(m) == [] and sanity.check(fabric) == []


def test_lambertian_albedo_is_one_on_any_grid():
    for grid in (UTIA_GRID, COARSE, Grid.regular(5.0, 10.0, 85.0)):
        b = TabulatedBRDF(grid, np.full(grid.shape + (1,), 1 / np.pi), ("Y",))
        np.testing.assert_allclose(sanity.directional_albedo(b), 1.0, rtol=1e-12)


def test_albedo_estimate_close_to_the_model_quadrature():
    model = models.demo_fabric()
    b = models.tabulate(model, UTIA_GRID)
    table = sanity.directional_albedo(b)
    wi = np.array([0.0, 0.0, 1.0])
    reference = models.directional_albedo(model, wi)
    np.testing.assert_allclose(table[0].mean(axis=0), reference, rtol=0.15)


def test_negative_and_nan_counts(fabric):
    values = fabric.values.copy()
    values[0, 0, 1, 2, 0] = -0.5
    values[1, 3, 2, 4, 1] = np.nan
    values[2, 1, 2, 1, 2] = np.inf
    messages = sanity.check_brdf(TabulatedBRDF(COARSE, values))
    text = "\n".join(messages)
    assert "1 of" in text and "negative (lowest -0.5)" in text
    assert "are NaN" in text and "are infinite" in text


def test_brdf_reciprocity_violation_is_found(fabric):
    values = fabric.values.copy()
    values[1, 2, 2, 5, :] *= 1.5   # (30°, φ 60°; 60°, φ 150°) no longer equals its mirror
    messages = sanity.check_brdf(TabulatedBRDF(COARSE, values))
    assert len(messages) == 1 and messages[0].startswith("reciprocity: 1 of")
    assert "(30°, 60°) and (60°, 30°)" in messages[0]
    values = fabric.values.copy()
    values[2, 1, 2, 4, 0] *= 2.0   # inside one subspace θi = θv
    assert "reciprocity: 1 of" in sanity.check_brdf(TabulatedBRDF(COARSE, values))[0]


def test_energy_above_one_at_grazing_angles(fabric):
    values = fabric.values.copy()
    values[-1, :, -1] *= 20.0   # θi = θv = 60°: a bright grazing lobe, still reciprocal
    messages = sanity.check_brdf(TabulatedBRDF(COARSE, values, units="1/sr"))
    energy = [m for m in messages if m.startswith("energy")]
    assert len(energy) == 1 and "θi = 60°" in energy[0] and "grazing" in energy[0]
    assert not any(m.startswith("reciprocity") for m in messages)


def _measurement(values_ab, values_ba, alpha=180.0):
    phi = np.arange(12) * 30.0
    slices = [Slice("diagonal", 30.0, 60.0, phi, values_ab), Slice("diagonal", 60.0, 30.0, phi, values_ba)]
    return SliceMeasurement(alpha, 180.0, slices, COARSE, channels=("Y",))


def test_measurement_reciprocity_compares_coinciding_samples():
    # diagonal slice, β = 180: φi = 540 − φv; the swapped sample of (φi, φv) is at φv' = φi.
    phi = np.arange(12) * 30.0
    phi_i = np.mod(540.0 - phi, 360.0)
    # a reciprocal BRDF: value at (30°, φi; 60°, φv) = h(φi, φv); mirror at (60°, φv; 30°, φi) = h(φi, φv)
    h = lambda pi, pv: 1.0 + 0.2 * np.cos(np.radians(pi)) + 0.1 * np.sin(np.radians(pv))
    ab = h(phi_i, phi)[:, None]
    ba = h(phi, phi_i)[:, None]   # mirror slice: its φv is the first pair's φi
    assert sanity.check_measurement(_measurement(ab, ba)) == []
    bad = ba.copy()
    bad[3] *= 1.5
    messages = sanity.check_measurement(_measurement(ab, bad))
    assert len(messages) == 1
    assert "reciprocity: 1 of 12 reciprocal sample pairs" in messages[0]
    assert "diagonal (30°, 60°)" in messages[0] and "diagonal (60°, 30°)" in messages[0]


def test_measurement_without_mirror_pairs_is_not_checked_for_reciprocity(fabric):
    m = simulate(fabric)   # θi ≤ θv only: no coinciding samples except inside θi = θv subspaces
    assert sanity.check_measurement(m) == []


def test_measurement_negative_and_nan(fabric):
    m = simulate(fabric, reciprocity=False)
    m.slices[2].values[0, 0] = -1.0
    m.slices[3].values[1, 1] = np.nan
    text = "\n".join(sanity.check_measurement(m))
    assert "negative (lowest -1)" in text and "are NaN" in text


def test_warn_problems_emits_brdfslices_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = sanity.warn_problems(["a problem", "another"], "file.exr")
    assert out == ["a problem", "another"]
    assert [str(w.message) for w in caught] == ["file.exr: a problem", "file.exr: another"]
    assert all(issubclass(w.category, BRDFSlicesWarning) for w in caught)


def test_wrong_types_raise():
    with pytest.raises(BRDFSlicesError):
        sanity.check_measurement(np.zeros(3))
    with pytest.raises(BRDFSlicesError):
        sanity.check_brdf("not a brdf")
