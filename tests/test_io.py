"""core/io.py: dispatch by content and extension, clear errors for everything else."""

import os

import numpy as np
import pytest

from brdf_slices.core import io
from brdf_slices.core.formats import exr, measurement_io, utia
from brdf_slices.core.brdf import Grid, TabulatedBRDF, UTIA_GRID
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.core.measurement import AXIAL, DIAGONAL, Slice, SliceMeasurement


@pytest.fixture(autouse=True, params=["openexr", "numpy"])
def exr_backend(request, monkeypatch):
    """Every test runs with the OpenEXR package and with the numpy codec (its fallback)."""
    monkeypatch.setattr(exr, "FORCE_BACKEND", request.param)
    return request.param


@pytest.fixture
def brdf():
    rng = np.random.default_rng(3)
    return TabulatedBRDF(UTIA_GRID, rng.random(UTIA_GRID.shape + (3,)), name="b")


@pytest.fixture
def measurement():
    slices = [Slice(AXIAL, 0, 15, [0.0, 7.5, 90.0], np.arange(9.0).reshape(3, 3)),
              Slice(DIAGONAL, 15, 15, [0.0, 180.0], np.ones((2, 3)))]
    return SliceMeasurement(180, 180, slices, UTIA_GRID, name="m")


def test_brdf_bin_and_mosaic(tmp_path, brdf):
    io.write_brdf(tmp_path / "b.bin", brdf)
    io.write_brdf(tmp_path / "b.exr", brdf)
    for name in ("b.bin", "b.exr"):
        got = io.read_any(tmp_path / name)
        assert isinstance(got, TabulatedBRDF)
        np.testing.assert_array_equal(got.values, brdf.values.astype(got.values.dtype))
        assert isinstance(io.read_brdf(tmp_path / name), TabulatedBRDF)
    assert io.file_kind(tmp_path / "b.bin") == "brdf-bin" and io.file_kind(tmp_path / "b.exr") == "brdf-mosaic"


def test_measurements_exr_and_csv(tmp_path, measurement):
    io.write_measurement(tmp_path / "m.exr", measurement)
    io.write_measurement(tmp_path / "m.csv", measurement)
    io.write_measurement(tmp_path / "m.meas", measurement)  # any other name: the EXR format
    assert exr.is_exr_file(tmp_path / "m.meas") and not exr.is_exr_file(tmp_path / "m.csv")
    for name in ("m.exr", "m.csv", "m.meas"):
        for reader in (io.read_any, io.read_measurement):
            got = reader(tmp_path / name)
            assert isinstance(got, SliceMeasurement) and got.n_samples == 5
            assert got.slices[0].values.tolist() == measurement.slices[0].values.tolist()


def test_wrong_kind_errors(tmp_path, brdf, measurement):
    io.write_brdf(tmp_path / "b.exr", brdf)
    io.write_measurement(tmp_path / "m.exr", measurement)
    with pytest.raises(BRDFSlicesError, match="m.exr: this is a slice measurement, not a full tabulated BRDF"):
        io.read_brdf(tmp_path / "m.exr")
    with pytest.raises(BRDFSlicesError, match="b.exr: this is a full tabulated BRDF, not a slice measurement"):
        io.read_measurement(tmp_path / "b.exr")


def test_lookup_texture_is_named(tmp_path):
    path = tmp_path / "lut.exr"
    exr.write_exr(path, {"R": np.zeros((4, 4))}, {"brdfSlices.layout": "brdf-slices-lut/1"})
    for reader in (io.read_any, io.read_brdf, io.read_measurement):
        with pytest.raises(BRDFSlicesError, match="lut.exr: this is a lookup texture"):
            reader(path)


def test_content_wins_over_extension(tmp_path, brdf):
    utia.write_utia_mosaic(tmp_path / "mosaic.bin", brdf)  # an EXR named .bin
    assert io.file_kind(tmp_path / "mosaic.bin") == "brdf-mosaic"
    (tmp_path / "fake.exr").write_bytes(b"\0" * utia.UTIA_BIN_BYTES)
    with pytest.raises(BRDFSlicesError, match="fake.exr: not an EXR file"):
        io.read_any(tmp_path / "fake.exr")


def test_missing_folder_unknown(tmp_path):
    with pytest.raises(BRDFSlicesError, match="none.bin: file not found"):
        io.read_any(tmp_path / "none.bin")
    with pytest.raises(BRDFSlicesError, match="is a folder"):
        io.read_brdf(tmp_path)
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(BRDFSlicesError, match="x.txt: unknown file type '.txt'"):
        io.read_any(tmp_path / "x.txt")
    (tmp_path / "noext").write_text("hello")
    with pytest.raises(BRDFSlicesError, match="no extension"):
        io.read_measurement(tmp_path / "noext")


def test_garbage_files(tmp_path):
    (tmp_path / "g.bin").write_bytes(os.urandom(1000))
    with pytest.raises(BRDFSlicesError, match="g.bin: a UTIA .bin file must hold exactly 1990656 bytes"):
        io.read_any(tmp_path / "g.bin")
    (tmp_path / "g.csv").write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(BRDFSlicesError, match="g.csv"):
        io.read_any(tmp_path / "g.csv")


def test_write_brdf_errors_leave_nothing(tmp_path, brdf, measurement):
    with pytest.raises(BRDFSlicesError, match="use .bin or .exr"):
        io.write_brdf(tmp_path / "b.png", brdf)
    with pytest.raises(BRDFSlicesError, match="expected a TabulatedBRDF"):
        io.write_brdf(tmp_path / "b.exr", measurement)
    with pytest.raises(BRDFSlicesError, match="expected a SliceMeasurement"):
        io.write_measurement(tmp_path / "m.exr", brdf)
    fine = TabulatedBRDF(Grid.regular(15, 5, 75), np.zeros(Grid.regular(15, 5, 75).shape + (3,)))
    with pytest.raises(BRDFSlicesError, match="only the UTIA grid"):
        io.write_brdf(tmp_path / "fine.bin", fine)
    with pytest.raises(BRDFSlicesError, match="does not exist"):
        io.write_brdf(tmp_path / "missing" / "b.bin", brdf)
    assert os.listdir(tmp_path) == []
    io.write_brdf(tmp_path / "fine.exr", fine)
    assert io.read_brdf(tmp_path / "fine.exr").grid == fine.grid


def test_measurement_module_round_trip_via_io(tmp_path, measurement):
    path = tmp_path / "m.exr"
    measurement_io.write_measurement(path, measurement)
    assert io.file_kind(path) == "measurement-exr"


def test_check_reports_physical_problems_as_warnings(tmp_path):
    import warnings
    from brdf_slices.core import models
    from brdf_slices.core.errors import BRDFSlicesWarning
    grid = Grid.regular(30.0, 30.0, 60.0)
    good = models.tabulate(models.demo_fabric(), grid)
    path = tmp_path / "good.exr"
    io.write_brdf(path, good)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        io.read_any(path, check=True)                 # nothing to report
    values = good.values.copy()
    values[1, 2, 2, 5] *= 3.0                         # a reciprocity violation
    io.write_brdf(tmp_path / "bad.exr", TabulatedBRDF(grid, values))
    with pytest.warns(BRDFSlicesWarning, match="bad.exr: reciprocity: 1 of"):
        io.read_brdf(tmp_path / "bad.exr", check=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        io.read_brdf(tmp_path / "bad.exr")           # off by default
    m = SliceMeasurement(180.0, 180.0, [Slice(AXIAL, 30.0, 30.0, [0.0, 90.0], [[-1.0], [1.0]])], grid, ("Y",))
    io.write_measurement(tmp_path / "m.csv", m)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        io.read_measurement(tmp_path / "m.csv", check=True)
    texts = [str(w.message) for w in caught if issubclass(w.category, BRDFSlicesWarning)]
    negatives = [t for t in texts if "negative" in t]
    assert negatives == [f"{tmp_path / 'm.csv'}: 1 negative of 2 measured values (kept as stored)"], texts
