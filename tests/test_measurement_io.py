"""core/formats/measurement_io.py: the EXR measurement format and the CSV import (docs/measurement-format.md)."""

import os

import numpy as np
import pytest

from brdf_slices.core.formats import exr, measurement_io as mio
from brdf_slices.core.brdf import Grid, UTIA_GRID
from brdf_slices.core.errors import BRDFSlicesError, BRDFSlicesWarning
from brdf_slices.core.measurement import AXIAL, DIAGONAL, Slice, SliceMeasurement


@pytest.fixture(autouse=True, params=["openexr", "numpy"])
def exr_backend(request, monkeypatch):
    """Every test runs with the OpenEXR package and with the numpy codec (its fallback)."""
    monkeypatch.setattr(exr, "FORCE_BACKEND", request.param)
    return request.param


def _measurement(grid=UTIA_GRID, alpha=180.0, beta=180.0, channels=("R", "G", "B"), seed=2):
    """Slices of different lengths, off-grid float32-exact azimuths, HDR values."""
    rng = np.random.default_rng(seed)
    slices = []
    for kind, ti, tv, n in ((AXIAL, 0, 0, 1), (AXIAL, 0, 30, 48), (AXIAL, 15, 45, 13),
                            (DIAGONAL, 15, 45, 100), (DIAGONAL, 75, 75, 5)):
        phi = np.float32(rng.uniform(0, 360, n)).astype(np.float64)
        values = rng.lognormal(0, 3, (n, len(channels)))
        slices.append(Slice(kind, ti, tv, phi, values))
    return SliceMeasurement(alpha, beta, slices, grid, channels, units="1/sr", name="test material",
                            metadata={"device": "gantry", "run": 3})


def _assert_same(a, b, float32=True):
    assert (a.alpha, a.beta, a.grid, a.channels, a.units, a.name) == (b.alpha, b.beta, b.grid, b.channels,
                                                                      b.units, b.name)
    assert len(a.slices) == len(b.slices)
    for s, t in zip(a.slices, b.slices):
        assert (s.kind, s.theta_i, s.theta_v) == (t.kind, t.theta_i, t.theta_v)
        assert s.phi_v.tobytes() == t.phi_v.tobytes()
        expected = s.values.astype(np.float32).astype(np.float64) if float32 else s.values
        assert t.values.tobytes() == expected.tobytes()


def test_exr_round_trip_exact(tmp_path):
    m = _measurement()
    path = tmp_path / "m.exr"
    mio.write_measurement(path, m)
    r = mio.read_measurement(path)
    _assert_same(m, r)
    assert r.metadata == {"device": "gantry", "run": 3}
    mio.write_measurement(tmp_path / "again.exr", r)
    assert (tmp_path / "again.exr").read_bytes() == path.read_bytes()


def _with_families():
    """The test measurement plus a retro-reflection slice and a tilted diagonal-type family."""
    from brdf_slices.core.measurement import RETRO, SliceFamily
    m = _measurement()
    tilted = SliceFamily("tilted", DIAGONAL, 37.25)
    m.slices += [Slice(RETRO, 30, 30, [0.0, 7.5, 100.25], np.ones((3, 3))),
                 Slice(tilted, 15, 45, [1.0, 2.0], np.full((2, 3), 2.0)),
                 Slice(RETRO, 15, 45, [5.0], np.full((1, 3), 3.0))]
    return SliceMeasurement(m.alpha, m.beta, m.slices, m.grid, m.channels, m.units, m.name, m.metadata)


@pytest.mark.parametrize("suffix", [".exr", ".csv"])
def test_extra_slice_families_round_trip(tmp_path, suffix):
    m = _with_families()
    path = tmp_path / f"f{suffix}"
    (mio.write_measurement if suffix == ".exr" else mio.write_measurement_csv)(path, m)
    r = (mio.read_measurement if suffix == ".exr" else mio.read_measurement_csv)(path)
    _assert_same(m, r, float32=suffix == ".exr")
    assert r.families == m.families and [f.text() for f in r.families[2:]] == ["retro axial 0.0",
                                                                               "tilted diagonal 37.25"]
    assert r.metadata == {k: v if suffix == ".exr" else str(v) for k, v in m.metadata.items()}
    assert [s.phi_i(r.alpha, r.beta).tolist() for s in r.slices[-2:]] == [[36.25, 35.25], [5.0]]


def test_extra_slice_family_errors(tmp_path):
    for families, message in ((["retro axial"], "not 'NAME TYPE OFFSET'"), (["retro radial 0"], "unknown type"),
                              (["axial axial 0", "tilted diagonal 37.25"], "classic kind"),
                              (["tilted diagonal 37.25"], "unknown slice kind 'retro'")):
        _write_raw(tmp_path / "bad.exr", _with_families(), {"brdfSlices.families": families})
        with pytest.raises(BRDFSlicesError, match=message) as error:
            mio.read_measurement(tmp_path / "bad.exr")
        assert "bad.exr" in str(error.value)
    csv = tmp_path / "f.csv"
    csv.write_text("# alpha = 180\n# beta = 180\n# family.retro = axial zero\nkind,theta_i,theta_v,phi_v,Y\n"
                   "retro,15,15,0,1\n")
    with pytest.raises(BRDFSlicesError, match="line 3: .*offset 'zero' is not a number"):
        mio.read_measurement_csv(csv)
    csv.write_text("# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v,Y\nretro,15,15,0,1\n")
    with pytest.raises(BRDFSlicesError, match="line 4: unknown slice kind 'retro'"):
        mio.read_measurement_csv(csv)


def test_exr_layout_is_documented_one(tmp_path):
    m = _measurement()
    path = tmp_path / "layout.exr"
    mio.write_measurement(path, m)
    channels, header = exr.read_exr(path)
    assert header["brdfSlices.format"] == "brdf-slices-measurement/1"
    assert header["brdfSlices.alpha"] == "180.0" and header["brdfSlices.beta"] == "180.0"
    assert header["brdfSlices.theta"] == "0.0 15.0 30.0 45.0 60.0 75.0"
    assert header["brdfSlices.phiStep"] == "7.5"
    assert header["brdfSlices.channels"] == ["R", "G", "B"]
    assert header["brdfSlices.slices"][2] == "axial 15.0 45.0 13"
    assert sorted(channels) == ["B", "G", "R", "phi_v"]
    assert channels["phi_v"].shape == (5, 100)
    row = channels["phi_v"][2]
    np.testing.assert_array_equal(row[:13], m.slices[2].phi_v.astype(np.float32))
    assert np.isnan(row[13:]).all() and np.isnan(channels["R"][2, 13:]).all()
    assert channels["G"][2, 4] == np.float32(m.slices[2].values[4, 1])


def test_exr_any_alpha_beta_and_grid_exact(tmp_path):
    grid = Grid(np.arange(3) * 0.7 * 3, np.arange(7) * (360 / 7))
    assert repr(float(grid.theta[1])) == "2.0999999999999996"  # needs all 17 digits
    slices = [Slice(AXIAL, grid.theta[1], grid.theta[2], [0.5, 200.25], [[1.0], [2.0]])]
    m = SliceMeasurement(179.3, -0.1, slices, Grid(grid.theta, grid.phi), ("Y",))
    path = tmp_path / "odd.exr"
    mio.write_measurement(path, m)
    r = mio.read_measurement(path)
    assert (r.alpha, r.beta) == (179.3, -0.1) and r.grid == grid
    assert r.slices[0].theta_i == m.slices[0].theta_i


def test_exr_azimuths_rounded_to_float32(tmp_path):
    phi = np.arange(100) * 3.6  # 3.6 is not a float32
    m = SliceMeasurement(180, 180, [Slice(AXIAL, 0, 15, phi, np.ones(100))], UTIA_GRID, ("Y",))
    mio.write_measurement(tmp_path / "r.exr", m)
    got = mio.read_measurement(tmp_path / "r.exr").slices[0].phi_v
    np.testing.assert_array_equal(got, phi.astype(np.float32))
    assert np.max(np.abs(got - phi)) < 2e-5


def test_exr_azimuths_that_merge_in_float32_refused(tmp_path):
    s = Slice(AXIAL, 0, 15, [10.0, 10.0 + 1e-7], [1.0, 2.0])
    m = SliceMeasurement(180, 180, [s], UTIA_GRID, ("Y",))
    with pytest.raises(BRDFSlicesError, match="coincide once rounded to float32"):
        mio.write_measurement(tmp_path / "c.exr", m)
    assert os.listdir(tmp_path) == []


def test_exr_writer_refuses_nan_and_reserved_names(tmp_path):
    m = _measurement()
    m.slices[1].values[3, 0] = np.nan
    with pytest.raises(BRDFSlicesError, match="axial slice \\(θi 0°, θv 30°\\), sample 3"):
        mio.write_measurement(tmp_path / "n.exr", m)
    bad = SliceMeasurement(180, 180, [Slice(AXIAL, 0, 15, [0.0], [1.0])], UTIA_GRID, ("phi_v",))
    with pytest.raises(BRDFSlicesError, match="reserved name"):
        mio.write_measurement(tmp_path / "p.exr", bad)
    with pytest.raises(BRDFSlicesError, match="does not exist"):
        mio.write_measurement(tmp_path / "nowhere" / "m.exr", _measurement())
    assert os.listdir(tmp_path) == []


def _write_raw(path, m, header_changes=(), drop=(), pixels=None):
    """Write ``m``, then rewrite the file with a changed header / pixels."""
    mio.write_measurement(path, m)
    channels, header = exr.read_exr(path)
    custom = {k: v for k, v in header.items() if k.startswith("brdfSlices.")}
    custom.update(dict(header_changes))
    for key in drop:
        custom.pop(key)
    if pixels:
        pixels(channels)
    exr.write_exr(path, channels, custom)


@pytest.mark.parametrize("key", ["brdfSlices.alpha", "brdfSlices.beta", "brdfSlices.theta", "brdfSlices.phiStep",
                                 "brdfSlices.channels", "brdfSlices.slices"])
def test_missing_attribute(tmp_path, key):
    path = tmp_path / "miss.exr"
    _write_raw(path, _measurement(), drop=[key])
    with pytest.raises(BRDFSlicesError, match=f"lacks the attribute\\(s\\) {key}") as error:
        mio.read_measurement(path)
    assert "miss.exr" in str(error.value)


@pytest.mark.parametrize("changes, why", [
    ({"brdfSlices.format": "brdf-slices-measurement/2"}, "version '2' is not supported"),
    ({"brdfSlices.format": "brdf-slices-mosaic/1"}, "not a brdf-slices-measurement file"),
    ({"brdfSlices.alpha": "left"}, "not a list of numbers"),
    ({"brdfSlices.beta": "nan"}, "not one finite number"),
    ({"brdfSlices.phiStep": "7"}, "does not divide 360"),
    ({"brdfSlices.theta": "0 15 30"}, "not on the reconstruction grid"),
    ({"brdfSlices.channels": ["R", "G", "X"]}, "lacks the channel\\(s\\) X"),
    ({"brdfSlices.slices": ["axial 0 0 1"]}, "lists 1 slices but the image has 5 rows"),
    ({"brdfSlices.slices": ["axial 0 0 1", "axial 0 30 48", "axial 15 45 12", "diagonal 15 45 100",
                            "diagonal 75 75 5"]}, "row 2, axial slice .*says 12 samples but the row holds 13"),
    ({"brdfSlices.slices": ["axial 0 0 1", "axial 0 30 48", "axial 15 45 14", "diagonal 15 45 100",
                            "diagonal 75 75 5"]}, "says 14 samples but the row holds 13"),
    ({"brdfSlices.slices": ["axial 0 0 1", "axial 0 30 48", "sideways 15 45 13", "diagonal 15 45 100",
                            "diagonal 75 75 5"]}, "unknown slice kind 'sideways'"),
    ({"brdfSlices.slices": ["axial 0 0 1", "axial 0 30", "axial 15 45 13", "diagonal 15 45 100",
                            "diagonal 75 75 5"]}, "entry 1 'axial 0 30' is not"),
    ({"brdfSlices.slices": ["axial 0 0 1", "axial 0 30 48", "axial 15 45 13", "diagonal 15 45 101",
                            "diagonal 75 75 5"]}, "sample count 101 is not within 1..100"),
    ({"brdfSlices.metadata": "{not json"}, "not valid JSON"),
])
def test_bad_header(tmp_path, changes, why):
    path = tmp_path / "bad.exr"
    _write_raw(path, _measurement(), changes)
    with pytest.raises(BRDFSlicesError, match=why) as error:
        mio.read_measurement(path)
    assert "bad.exr" in str(error.value)


def test_not_a_measurement(tmp_path):
    path = tmp_path / "plain.exr"
    exr.write_exr(path, {"R": np.zeros((2, 2))})
    with pytest.raises(BRDFSlicesError, match="no brdfSlices.format header attribute"):
        mio.read_measurement(path)
    exr.write_exr(path, {"R": np.zeros((2, 2))}, {"brdfSlices.layout": "brdf-slices-lut/1"})
    with pytest.raises(BRDFSlicesError, match="lookup texture"):
        mio.read_measurement(path)


def test_nan_in_values_names_slice_and_sample(tmp_path):
    path = tmp_path / "dead.exr"

    def kill(channels):
        channels["G"][3, 7] = np.nan
        channels["R"][3, 9] = np.inf

    _write_raw(path, _measurement(), pixels=kill)
    with pytest.raises(BRDFSlicesError, match="row 3, diagonal slice \\(θi 15°, θv 45°\\), sample 7 .*dead pixel"):
        mio.read_measurement(path)
    with pytest.warns(BRDFSlicesWarning, match="dropped 2 samples"):
        r = mio.read_measurement(path, on_nan="drop")
    assert r.slices[3].phi_v.size == 98 and r.n_samples == _measurement().n_samples - 2
    with pytest.raises(BRDFSlicesError, match="on_nan"):
        mio.read_measurement(path, on_nan="ignore")


def test_nan_azimuth_inside_count(tmp_path):
    path = tmp_path / "phi.exr"
    _write_raw(path, _measurement(), pixels=lambda c: c["phi_v"].__setitem__((1, 5), np.nan))
    with pytest.raises(BRDFSlicesError, match="row 1, axial slice .*47 finite azimuths"):
        mio.read_measurement(path)


def test_negative_values_warned_and_kept(tmp_path):
    m = _measurement()
    m.slices[2].values[0, 0] = -0.5
    path = tmp_path / "neg.exr"
    mio.write_measurement(path, m)
    with pytest.warns(BRDFSlicesWarning, match="neg.exr: 1 negative"):
        r = mio.read_measurement(path)
    assert r.slices[2].values[0, 0] == -0.5


# --------------------------------------------------------------------------- CSV

CSV_TEXT = """\
# a hand-made measurement
# alpha = 180
# beta = 170
# units = relative
# name = felt
kind,theta_i,theta_v,phi_v,R,G,B
axial,0,0,0,1,2,3
axial,15,30,0,0.5,0.25,0.125
axial, 15, 30, 90, 0.6, 0.3, 0.1
Axial,15,30,-90,0.7,0.35,0.2

diagonal,15,30,45,1e3,2e-3,3
"""


def test_csv_read(tmp_path):
    path = tmp_path / "felt.csv"
    path.write_text(CSV_TEXT)
    m = mio.read_measurement_csv(path)
    assert (m.alpha, m.beta, m.units, m.name, m.channels) == (180.0, 170.0, "relative", "felt", ("R", "G", "B"))
    assert m.grid == UTIA_GRID and m.pairs == [(0.0, 0.0), (15.0, 30.0)] and m.n_samples == 5
    s = m.slice(AXIAL, 15.0, 30.0)
    assert s.phi_v.tolist() == [0.0, 90.0, 270.0] and s.values[2].tolist() == [0.7, 0.35, 0.2]


def test_csv_grid_comments_and_argument(tmp_path):
    path = tmp_path / "g.csv"
    path.write_text("# alpha = 90\n# beta = 0\n# theta = 0, 10, 20\n# phi_step = 5\n# lab = north\n"
                    "kind,theta_i,theta_v,phi_v,Y\naxial,10,20,2.5,1\n")
    m = mio.read_measurement_csv(path)
    assert m.grid == Grid(np.array([0.0, 10, 20]), np.arange(72) * 5.0) and m.metadata == {"lab": "north"}
    assert mio.read_measurement_csv(path, grid=Grid.regular(10, 1, 80)).grid.phi.size == 360


def test_csv_round_trip_exact(tmp_path):
    m = _measurement()
    m.metadata = {"device": "gantry"}
    path = tmp_path / "m.csv"
    mio.write_measurement_csv(path, m)
    r = mio.read_measurement_csv(path)
    _assert_same(m, r, float32=False)
    assert r.metadata == {"device": "gantry"}
    mio.write_measurement_csv(tmp_path / "again.csv", r)
    assert (tmp_path / "again.csv").read_bytes() == path.read_bytes()


def test_csv_unusual_channel_names_round_trip(tmp_path):
    s = Slice(AXIAL, 0, 15, [1.0, 2.0], [[1.0, 2.0], [3.0, 4.0]])
    m = SliceMeasurement(180, 180, [s], UTIA_GRID, ("550nm, s-pol", 'x"y'), name="odd")
    mio.write_measurement_csv(tmp_path / "o.csv", m)
    assert mio.read_measurement_csv(tmp_path / "o.csv").channels == ("550nm, s-pol", 'x"y')


def _csv_error(tmp_path, text, **kwargs):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(BRDFSlicesError) as error:
        mio.read_measurement_csv(path, **kwargs)
    assert "bad.csv" in str(error.value)
    return str(error.value)


COLUMNS = "kind,theta_i,theta_v,phi_v,R\n"
HEAD = "# alpha = 180\n# beta = 180\n" + COLUMNS


@pytest.mark.parametrize("text, why", [
    ("# beta = 180\nkind,theta_i,theta_v,phi_v,R\naxial,0,15,0,1\n", "missing the comment line '# alpha"),
    ("# alpha = 180\nkind,theta_i,theta_v,phi_v,R\naxial,0,15,0,1\n", "missing the comment line '# beta"),
    ("# alpha = north\n# beta = 180\nkind,theta_i,theta_v,phi_v,R\naxial,0,15,0,1\n", "line 1: '# alpha'"),
    ("# alpha = 180\n# beta = 180\nkind,theta,phi,R\n", "line 3: the header line must be"),
    ("# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v\n", "line 3: the header line must be"),
    (HEAD + "axial,0,15,0,1\naxial,0,15,7.5\n", "line 5: 4 fields, the header line has 5"),
    (HEAD + "axial,0,15,0,1\nsideways,0,15,7.5,1\n", "line 5: unknown slice kind 'sideways'"),
    (HEAD + "axial,0,15,0,one\n", "line 4: not a number"),
    (HEAD + "axial,0,15,nan,1\n", "line 4: non-finite angle"),
    (HEAD + "axial,0,15,0,1\naxial,0,15,10,2\naxial,0,15,360,3\n", "lines 4 and 6: the same azimuth"),
    (HEAD + "axial,0,15,0,1\naxial,0,15,10,nan\n", "line 5 (φv 10°) has a non-finite value"),
    (HEAD + "axial,0,16,0,1\n", "not on the reconstruction grid"),
    (HEAD + "axial,0,95,0,1\n", "outside"),
    (HEAD, "no data lines"),
    ("# alpha = 180\n", "no header line"),
    ("# alpha = 180\n# beta = 180\n# phi_step = 7\n" + COLUMNS + "axial,0,15,0,1\n", "does not divide 360"),
    ("# alpha = 180\n# beta = 180\n# theta = 0 x\n" + COLUMNS + "axial,0,15,0,1\n", "line 3: '# theta'"),
])
def test_csv_errors_name_file_and_line(tmp_path, text, why):
    assert why in _csv_error(tmp_path, text)


def test_csv_nan_drop_and_negative_warning(tmp_path):
    path = tmp_path / "w.csv"
    path.write_text(HEAD + "axial,0,15,0,1\naxial,0,15,10,nan\naxial,0,15,20,-1\n")
    with pytest.warns(BRDFSlicesWarning) as record:
        m = mio.read_measurement_csv(path, on_nan="drop")
    messages = " ".join(str(w.message) for w in record)
    assert "dropped 1 samples" in messages and "1 negative" in messages
    assert m.slices[0].phi_v.tolist() == [0.0, 20.0] and m.slices[0].values[1, 0] == -1.0


def test_csv_missing_folder_binary(tmp_path):
    with pytest.raises(BRDFSlicesError, match="file not found"):
        mio.read_measurement_csv(tmp_path / "none.csv")
    with pytest.raises(BRDFSlicesError, match="folder"):
        mio.read_measurement_csv(tmp_path)
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00garbage\x81")
    with pytest.raises(BRDFSlicesError, match="not a text file"):
        mio.read_measurement_csv(tmp_path / "bin.csv")


def test_csv_writer_refuses_multiline_text_and_leaves_nothing(tmp_path):
    m = _measurement()
    m.name = "two\nlines"
    with pytest.raises(BRDFSlicesError, match="one comment line"):
        mio.write_measurement_csv(tmp_path / "x.csv", m)
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- hostile files (issue 7)

def _rewrite(path, **changes):
    """Rewrite a measurement EXR with some header attributes replaced (None removes one)."""
    channels, header = exr.read_exr(path)
    header = {k: v for k, v in header.items() if k.startswith("brdfSlices.")}
    for key, value in changes.items():
        key = "brdfSlices." + key
        if value is None:
            header.pop(key, None)
        else:
            header[key] = value
    exr.write_exr(path, channels, header)


@pytest.mark.parametrize("changes, why", [
    ({"metadata": "[" * 100000}, "is not valid JSON"),
    ({"metadata": "{\"a\":" * 100000}, "is not valid JSON"),
    ({"phiStep": "1e-320"}, "larger than this reader accepts"),
    ({"phiStep": "0.0001"}, "larger than this reader accepts"),
    ({"channels": 3}, "expected a list of names"),
    ({"slices": 1.5}, "expected a list of names"),
    ({"alpha": [1.0]}, "brdfSlices.alpha is \\[1.0\\], expected a string"),
    ({"units": 7}, "brdfSlices.units is 7, expected a string"),
    ({"slices": ["axial 0.0 0.0 1"]}, "lists 1 slices but the image has 5 rows"),
])
def test_exr_hostile_headers_refused_before_pixels(tmp_path, monkeypatch, changes, why):
    path = tmp_path / "hostile.exr"
    mio.write_measurement(path, _measurement())
    _rewrite(path, **changes)
    monkeypatch.setattr(mio, "read_exr", lambda *a: pytest.fail("pixels read before the header was checked"))
    with pytest.raises(BRDFSlicesError, match=why) as error:
        mio.read_measurement(path)
    assert "hostile.exr" in str(error.value)


def test_exr_signalling_nan_is_a_dead_pixel_not_a_warning(tmp_path, exr_backend):
    path = tmp_path / "snan.exr"
    m = _measurement()
    mio.write_measurement(path, m)
    channels, header = exr.read_exr(path)
    g = channels["G"].copy()
    g.view(np.uint32)[2, 3] = 0x7F800001   # a signalling NaN
    channels["G"] = g
    exr.write_exr(path, channels, {k: v for k, v in header.items() if k.startswith("brdfSlices.")})
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(BRDFSlicesError, match="non-finite value"):
            mio.read_measurement(path)


@pytest.mark.parametrize("comment, why", [
    ("# phi_step = 1e-320", "larger than this reader accepts"),
    ("# phi_step = 0.00000036", "larger than this reader accepts"),
    ("# theta = " + " ".join(str(t) for t in range(90)) + "\n# phi_step = 1", "larger than this reader accepts"),
])
def test_csv_grid_claims_refused(tmp_path, comment, why):
    path = tmp_path / "big.csv"
    path.write_text(f"# alpha = 180\n# beta = 180\n{comment}\nkind,theta_i,theta_v,phi_v,Y\naxial,0,0,0,1\n")
    with pytest.raises(BRDFSlicesError, match=why) as error:
        mio.read_measurement_csv(path)
    assert "big.csv" in str(error.value)


def test_csv_too_large_is_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "huge.csv"
    path.write_text("# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v,Y\n" + "axial,0,0,0,1\n" * 100)
    monkeypatch.setattr(mio, "MAX_CSV_BYTES", 1000)
    with pytest.raises(BRDFSlicesError, match="larger than the 1000 bytes") as error:
        mio.read_measurement_csv(path)
    assert "huge.csv" in str(error.value)
