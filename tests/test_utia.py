"""core/formats/utia.py: UTIA .bin and mosaic EXR (facts §6): layout, orientation, exact round trips."""

import os
import time

import numpy as np
import pytest

from brdf_slices.core.formats import exr, utia
from brdf_slices.core.brdf import Grid, TabulatedBRDF, UTIA_GRID
from brdf_slices.core.errors import BRDFSlicesError, BRDFSlicesWarning


@pytest.fixture(autouse=True, params=["openexr", "numpy"])
def exr_backend(request, monkeypatch):
    """Every test runs with the OpenEXR package and with the numpy codec (its fallback)."""
    monkeypatch.setattr(exr, "FORCE_BACKEND", request.param)
    return request.param


def _brdf(grid=UTIA_GRID, channels=("R", "G", "B"), seed=1):
    rng = np.random.default_rng(seed)
    return TabulatedBRDF(grid, rng.random(grid.shape + (len(channels),)) * 10, channels, name="random")


def test_bin_layout_matches_facts_index(tmp_path):
    """index = c·288·288 + 288·(48·iθi + iφi) + 48·iθv + iφv (facts §6)."""
    flat = np.arange(3 * 288 * 288, dtype="<f8")
    path = tmp_path / "index.bin"
    flat.tofile(path)
    b = utia.read_utia_bin(path)
    assert b.grid == UTIA_GRID and b.values.shape == (6, 48, 6, 48, 3) and b.values.dtype == np.float64
    rng = np.random.default_rng(0)
    for _ in range(200):
        c, ti, pi, tv, pv = (int(rng.integers(n)) for n in (3, 6, 48, 6, 48))
        assert b.values[ti, pi, tv, pv, c] == c * 288 * 288 + 288 * (48 * ti + pi) + 48 * tv + pv
    assert b.name == "index"


def test_bin_round_trip_bit_exact(tmp_path):
    b = _brdf()
    b.values[0, 0, 0, 0, 0] = -0.0
    b.values[1, 2, 3, 4, 1] = 5e-324  # denormal
    path = tmp_path / "x.bin"
    utia.write_utia_bin(path, b)
    assert path.stat().st_size == utia.UTIA_BIN_BYTES == 1_990_656
    r = utia.read_utia_bin(path)
    assert r.values.tobytes() == b.values.tobytes()
    utia.write_utia_bin(tmp_path / "y.bin", r)
    assert (tmp_path / "y.bin").read_bytes() == path.read_bytes()


def test_bin_is_fast(tmp_path):
    b = _brdf()
    path = tmp_path / "speed.bin"
    utia.write_utia_bin(path, b)
    utia.read_utia_bin(path)
    start = time.perf_counter()
    for _ in range(5):
        utia.write_utia_bin(path, b)
        utia.read_utia_bin(path)
    assert (time.perf_counter() - start) / 5 < 0.25  # ~10 ms here; generous for slow CI disks


@pytest.mark.parametrize("size", [0, 8, utia.UTIA_BIN_BYTES - 8, utia.UTIA_BIN_BYTES + 1, 2 * utia.UTIA_BIN_BYTES])
def test_bin_wrong_size(tmp_path, size):
    path = tmp_path / "wrong.bin"
    path.write_bytes(b"\0" * size)
    with pytest.raises(BRDFSlicesError) as error:
        utia.read_utia_bin(path)
    message = str(error.value)
    assert f"{size} bytes" in message and "1990656" in message and "wrong.bin" in message


def test_bin_missing_and_folder(tmp_path):
    with pytest.raises(BRDFSlicesError, match="file not found"):
        utia.read_utia_bin(tmp_path / "none.bin")
    with pytest.raises(BRDFSlicesError, match="folder"):
        utia.read_utia_bin(tmp_path)


def test_bin_refuses_other_grids_and_channels(tmp_path):
    with pytest.raises(BRDFSlicesError, match="only the UTIA grid"):
        utia.write_utia_bin(tmp_path / "g.bin", _brdf(Grid.regular(15, 15, 75)))
    with pytest.raises(BRDFSlicesError, match="3 channels"):
        utia.write_utia_bin(tmp_path / "c.bin", _brdf(channels=("Y",)))
    assert os.listdir(tmp_path) == []


def test_bin_into_missing_folder_leaves_nothing(tmp_path):
    with pytest.raises(BRDFSlicesError, match="does not exist"):
        utia.write_utia_bin(tmp_path / "no" / "x.bin", _brdf())
    assert os.listdir(tmp_path) == []


def test_negative_and_nan_reported_not_clamped(tmp_path):
    b = _brdf()
    b.values[0, 1, 2, 3, 0] = -1.5
    b.values[1, 1, 1, 1, 1] = -2.0
    b.values[2, 2, 2, 2, 2] = np.nan
    b.values[3, 3, 3, 3, 0] = np.inf
    path = tmp_path / "bad.bin"
    utia.write_utia_bin(path, b)
    with pytest.warns(BRDFSlicesWarning, match="2 negative and 1 NaN and 1 infinite") as record:
        r = utia.read_utia_bin(path)
    assert "bad.bin" in str(record[0].message)
    assert r.values[0, 1, 2, 3, 0] == -1.5 and np.isnan(r.values[2, 2, 2, 2, 2])
    mosaic = tmp_path / "bad.exr"
    utia.write_utia_mosaic(mosaic, r)
    with pytest.warns(BRDFSlicesWarning, match="2 negative and 1 NaN and 1 infinite"):
        m = utia.read_utia_mosaic(mosaic)
    assert m.values[1, 1, 1, 1, 1] == -2.0


def test_mosaic_orientation_alta_flipped(tmp_path):
    """Element (iθi, iφi, iθv, iφv) = (1, 2, 3, 4) is matrix row 48+2, column 144+4; written
    at EXR row 287 − 50 = 237 (top = 0)."""
    b = TabulatedBRDF(UTIA_GRID, np.zeros(UTIA_GRID.shape + (3,)))
    b.values[1, 2, 3, 4] = (1.0, 2.0, 3.0)
    path = tmp_path / "o.exr"
    utia.write_utia_mosaic(path, b)
    channels, header = exr.read_exr(path)
    assert header["brdfSlices.orientation"] == "alta-flipped"
    assert channels["R"].shape == (288, 288)
    for c, name in enumerate("RGB"):
        assert np.argwhere(channels[name]).tolist() == [[237, 148]]
        assert channels[name][237, 148] == c + 1
    assert utia.read_utia_mosaic(path).values[1, 2, 3, 4].tolist() == [1.0, 2.0, 3.0]


def test_mosaic_without_attributes_is_read_as_alta(tmp_path):
    """A bare 288×288 RGB EXR (as ALTA writes it): UTIA grid, flipped rows."""
    img = np.zeros((288, 288))
    img[287 - (48 * 5 + 47), 0] = 7.0  # matrix row of θi 75°, φi 352.5°
    path = tmp_path / "alta.exr"
    exr.write_exr(path, {"R": img, "G": img * 2, "B": img * 3})
    b = utia.read_utia_mosaic(path)
    assert b.grid == UTIA_GRID and b.name == "alta" and b.values.dtype == np.float32
    assert b.values[5, 47, 0, 0].tolist() == [7.0, 14.0, 21.0]
    assert np.count_nonzero(b.values) == 3


def test_mosaic_matrix_orientation(tmp_path):
    img = np.zeros((288, 288))
    img[1, 2] = 1.0
    path = tmp_path / "m.exr"
    exr.write_exr(path, {"R": img, "G": img, "B": img}, {"brdfSlices.orientation": "matrix"})
    assert utia.read_utia_mosaic(path).values[0, 1, 0, 2, 0] == 1.0
    utia.write_utia_mosaic(tmp_path / "m2.exr", utia.read_utia_mosaic(path), orientation="matrix")
    assert exr.read_exr(tmp_path / "m2.exr")[0]["R"][1, 2] == 1.0


def test_mosaic_round_trip_float32_exact(tmp_path):
    b = _brdf()
    a_path, b_path = tmp_path / "a.exr", tmp_path / "b.exr"
    utia.write_utia_mosaic(a_path, b)
    first = utia.read_utia_mosaic(a_path)
    np.testing.assert_array_equal(first.values, b.values.astype(np.float32))
    utia.write_utia_mosaic(b_path, first)
    second = utia.read_utia_mosaic(b_path)
    assert second.values.tobytes() == first.values.tobytes()
    assert a_path.read_bytes() == b_path.read_bytes()
    assert (second.name, second.channels, second.grid) == ("random", ("R", "G", "B"), UTIA_GRID)


def test_mosaic_any_grid_and_channels(tmp_path):
    grid = Grid.regular(theta_step=20, phi_step=30, theta_max=80 - 20)  # θ 0..60, 12 azimuths
    b = _brdf(grid, channels=("Z", "A"))
    path = tmp_path / "g.exr"
    utia.write_utia_mosaic(path, b)
    channels, header = exr.read_exr(path)
    assert channels["Z"].shape == (48, 48) and header["brdfSlices.channels"] == ["Z", "A"]
    r = utia.read_utia_mosaic(path)
    assert r.grid == grid and r.channels == ("Z", "A")
    np.testing.assert_array_equal(r.values, b.values.astype(np.float32))


def test_mosaic_exact_header_numbers(tmp_path):
    grid = Grid(np.array([0.0, 0.1, 0.2]) * 3, np.arange(7) * (360 / 7))
    b = _brdf(grid, channels=("Y",))
    utia.write_utia_mosaic(tmp_path / "odd.exr", b)
    r = utia.read_utia_mosaic(tmp_path / "odd.exr")
    assert r.grid == grid
    assert r.grid.theta.tobytes() == grid.theta.tobytes()


@pytest.mark.parametrize("shape, header, why", [
    ((100, 100), {}, "needs 288 × 288"),
    ((288, 288), {"brdfSlices.theta": "0 15"}, "only one of"),
    ((288, 288), {"brdfSlices.theta": "0 15", "brdfSlices.phiStep": "7.5"}, "needs 96 × 96"),
    ((96, 96), {"brdfSlices.theta": "0 fifteen", "brdfSlices.phiStep": "7.5"}, "not a list of numbers"),
    ((96, 96), {"brdfSlices.theta": "0 15", "brdfSlices.phiStep": "7"}, "does not divide"),
    ((96, 96), {"brdfSlices.theta": "15 0", "brdfSlices.phiStep": "7.5"}, "regular increasing"),
    ((288, 288), {"brdfSlices.orientation": "sideways"}, "unknown brdfSlices.orientation"),
    ((288, 288), {"brdfSlices.format": "brdf-slices-mosaic/9"}, "version '9' is not supported"),
    ((288, 288), {"brdfSlices.format": "brdf-slices-measurement/1"}, "not a brdf-slices-mosaic file"),
    ((288, 288), {"brdfSlices.layout": "brdf-slices-lut/1"}, "lookup texture"),
])
def test_mosaic_bad_headers(tmp_path, shape, header, why):
    path = tmp_path / "bad.exr"
    img = np.zeros(shape)
    exr.write_exr(path, {"R": img, "G": img, "B": img}, header)
    with pytest.raises(BRDFSlicesError, match=why) as error:
        utia.read_utia_mosaic(path)
    assert "bad.exr" in str(error.value)


def test_mosaic_missing_channels(tmp_path):
    path = tmp_path / "y.exr"
    exr.write_exr(path, {"Y": np.zeros((288, 288))})
    with pytest.raises(BRDFSlicesError, match="lacks channel\\(s\\) R, G, B; it has Y"):
        utia.read_utia_mosaic(path)


def test_mosaic_write_refuses_overflow_and_leaves_nothing(tmp_path):
    b = _brdf()
    b.values[0, 0, 0, 0, 0] = 1e300
    with pytest.raises(BRDFSlicesError, match="float32 range"):
        utia.write_utia_mosaic(tmp_path / "o.exr", b)
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- hostile headers (issue 7)

@pytest.mark.parametrize("header, why", [
    ({"brdfSlices.theta": "0 15", "brdfSlices.phiStep": "1e-320"}, "larger than this reader accepts"),
    ({"brdfSlices.theta": "0 15", "brdfSlices.phiStep": "0.0001"}, "larger than this reader accepts"),
    ({"brdfSlices.theta": " ".join(str(t) for t in range(0, 90)), "brdfSlices.phiStep": "1"}, "larger than"),
    ({"brdfSlices.orientation": 3}, "brdfSlices.orientation is 3, expected a string"),
    ({"brdfSlices.channels": 2.5}, "expected a list of names"),
    ({"brdfSlices.name": [1.0, 2.0]}, "brdfSlices.name is \\[1.0, 2.0\\], expected a string"),
    ({"brdfSlices.theta": 15, "brdfSlices.phiStep": "7.5"}, "brdfSlices.theta is 15, expected a string"),
])
def test_mosaic_hostile_headers_refused_before_pixels(tmp_path, monkeypatch, header, why):
    path = tmp_path / "hostile.exr"
    img = np.zeros((288, 288))
    exr.write_exr(path, {"R": img, "G": img, "B": img}, header)
    monkeypatch.setattr(utia, "read_exr", lambda *a: pytest.fail("pixels read before the header was checked"))
    with pytest.raises(BRDFSlicesError, match=why) as error:
        utia.read_utia_mosaic(path)
    assert "hostile.exr" in str(error.value)


def test_mosaic_unknown_attribute_type_is_refused_by_name(tmp_path):
    path = tmp_path / "opaque.exr"
    utia.write_utia_mosaic(path, _brdf(Grid.regular(30.0, 30.0, 60.0)))
    data = path.read_bytes()
    tag = b"brdfSlices.orientation\0string\0"
    path.write_bytes(data.replace(tag, b"brdfSlices.orientation\0\xadtrin\xff\0", 1))
    with pytest.raises(BRDFSlicesError, match="brdfSlices.orientation is <EXR attribute of type"):
        utia.read_utia_mosaic(path)
