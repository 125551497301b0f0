"""The measurement stored in the .blend (operators/storage.py), without Blender: the functions
take any mapping, so a dict stands in for the material's ID properties here (the Blender round
trip through a saved file is in test_extension_blender.py)."""

import json

import numpy as np
import pytest

from brdf_slices.core import models, slices
from brdf_slices.core.brdf import Grid
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.operators import storage


@pytest.fixture(scope="module")
def brdf():
    return models.tabulate(models.demo_fabric(), grid=Grid.regular(15.0, 15.0, 75.0), name="small")


def test_measurement_round_trip_is_exact(brdf):
    m = slices.simulate(brdf, alpha=170.0, beta=185.0, phi_offset=3.25)
    m.metadata = {"device": "gantry", "n": 3}
    block = {}
    storage.store(block, m)
    assert all(isinstance(v, (str, int, float, np.ndarray)) for v in block[storage.KEY].values())
    back = storage.load(block)
    assert (back.alpha, back.beta, back.channels, back.name, back.units) == (170.0, 185.0, m.channels, m.name, m.units)
    assert back.grid == m.grid and back.metadata == {"device": "gantry", "n": 3}
    assert [(s.kind, s.theta_i, s.theta_v) for s in back.slices] == [(s.kind, s.theta_i, s.theta_v) for s in m.slices]
    for a, b in zip(back.slices, m.slices):
        assert np.array_equal(a.phi_v, b.phi_v) and np.array_equal(a.values, b.values)
    assert storage.stored_hash(block) == storage.content_hash(m) == storage.content_hash(back)


def test_brdf_round_trip_as_float32(brdf):
    block = {}
    storage.store(block, brdf)
    back = storage.load(block)
    assert back.values.dtype == np.float32 and back.grid == brdf.grid
    assert np.array_equal(back.values, brdf.values.astype(np.float32))


def test_hash_changes_with_the_data(brdf):
    m = slices.simulate(brdf)
    h = storage.content_hash(m)
    m.slices[0].values[0, 0] += 1e-12
    assert storage.content_hash(m) != h
    assert storage.content_hash(slices.simulate(brdf, alpha=90.0)) != h


def test_nothing_stored():
    assert storage.load({}) is None and not storage.has_data({}) and storage.stored_hash({}) == ""


@pytest.mark.parametrize("damage", [
    lambda g: g.update(slice_count=np.array([1, 2, 3], dtype=np.int32)),
    lambda g: g.update(format="other"),
    lambda g: g.update(version=99),
    lambda g: g.pop("alpha"),
    lambda g: g.update(metadata="{not json"),
    lambda g: g.update(grid_n_phi=0),
    lambda g: g.update(slice_kind=np.array([7] * len(g["slice_kind"]), dtype=np.int32)),
])
def test_damaged_data_is_an_error(brdf, damage):
    block = {}
    storage.store(block, slices.simulate(brdf))
    damage(block[storage.KEY])
    with pytest.raises(BRDFSlicesError, match="damaged"):
        storage.load(block)


def test_refuses_other_types():
    with pytest.raises(BRDFSlicesError):
        storage.store({}, {"not": "a measurement"})
    assert json.loads(storage._metadata_json({"a": np.float64(1.5), "b": np.float32(2.5)})) == {"a": 1.5, "b": "2.5"}
