"""core/formats/exr.py: strict header types, atomic writes, deterministic bytes, clear errors."""

import os

import numpy as np
import pytest

from brdf_slices.core.formats import exr
from brdf_slices.core.errors import BRDFSlicesError


@pytest.fixture(autouse=True, params=["openexr", "numpy"])
def exr_backend(request, monkeypatch):
    """Every test runs with the OpenEXR package and with the numpy codec (its fallback)."""
    monkeypatch.setattr(exr, "FORCE_BACKEND", request.param)
    return request.param


def _channels(h=5, w=7, seed=0):
    rng = np.random.default_rng(seed)
    return {"R": rng.random((h, w)), "G": rng.standard_normal((h, w)) * 1e6, "B": np.full((h, w), -0.0)}


def test_round_trip_pixels_and_header(tmp_path):
    path = tmp_path / "a.exr"
    ch = _channels()
    header = {"note": "θ° text", "count": -7, "scale": 0.25, "names": ["x", "y"], "steps": [1.5, 2.0, 7.5]}
    exr.write_exr(path, ch, header)
    got, h = exr.read_exr(path)
    assert sorted(got) == ["B", "G", "R"]
    for name in ch:
        assert got[name].dtype == np.float32 and got[name].shape == (5, 7)
        np.testing.assert_array_equal(got[name], ch[name].astype(np.float32))
    for key, value in header.items():
        assert h[key] == value
    assert np.signbit(got["B"]).all()  # -0.0 survives


def test_nan_inf_and_half_pixels(tmp_path):
    path = tmp_path / "special.exr"
    data = np.array([[np.nan, np.inf, -np.inf, 3.0]])
    exr.write_exr(path, {"Y": data, "H": data.astype(np.float16)})
    got, _ = exr.read_exr(path)
    np.testing.assert_array_equal(got["Y"], data.astype(np.float32))  # NaN == NaN here
    assert got["H"].dtype == np.float32


def test_deterministic_bytes(tmp_path):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    exr.write_exr(a, _channels(64, 64), {"k": "v"})
    exr.write_exr(b, _channels(64, 64), {"k": "v"})
    assert a.read_bytes() == b.read_bytes()
    assert b"capDate" not in a.read_bytes()


@pytest.mark.parametrize("value, why", [
    (0.1, "32-bit EXR float"), (2 ** 40, "32-bit EXR int"), ([], "empty list"),
    ([1, "a"], "only strings or only numbers"), ([0.1, 1.0], "32-bit float"), (object(), "unsupported type")])
def test_header_values_that_would_not_survive_are_refused(tmp_path, value, why):
    path = tmp_path / "h.exr"
    with pytest.raises(BRDFSlicesError, match=why) as error:
        exr.write_exr(path, _channels(), {"attr": value})
    assert str(path) in str(error.value)
    assert os.listdir(tmp_path) == []


def test_int_list_is_kept_as_floats(tmp_path):
    # the binding silently drops lists of ints; write_exr stores them as a float vector
    path = tmp_path / "ints.exr"
    exr.write_exr(path, _channels(), {"ints": [1, 2, 3]})
    assert exr.read_exr(path)[1]["ints"] == [1.0, 2.0, 3.0]


def test_structural_attributes_refused(tmp_path):
    with pytest.raises(BRDFSlicesError, match="set by the writer"):
        exr.write_exr(tmp_path / "s.exr", _channels(), {"dataWindow": "x"})


@pytest.mark.parametrize("channels, why", [
    ({}, "no channels"), ({"R": np.zeros(4)}, "expected \\(height, width\\)"),
    ({"R": np.zeros((2, 2)), "G": np.zeros((2, 3))}, "the others"),
    ({"R": np.full((2, 2), 1e300)}, "float32 range"), ({"R": np.zeros((2, 2), dtype=bool)}, "expected numbers")])
def test_bad_channels_leave_nothing(tmp_path, channels, why):
    with pytest.raises(BRDFSlicesError, match=why):
        exr.write_exr(tmp_path / "bad.exr", channels)
    assert os.listdir(tmp_path) == []


def test_write_into_missing_folder(tmp_path):
    with pytest.raises(BRDFSlicesError, match="does not exist"):
        exr.write_exr(tmp_path / "missing" / "a.exr", _channels())
    assert os.listdir(tmp_path) == []


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "keep.exr"
    exr.write_exr(path, _channels())
    before = path.read_bytes()
    with pytest.raises(BRDFSlicesError):
        exr.write_exr(path, {"R": np.full((2, 2), 1e300)})
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["keep.exr"]


def test_atomic_output_removes_temp_on_exception(tmp_path):
    with pytest.raises(RuntimeError):
        with exr.atomic_output(tmp_path / "x.bin") as tmp:
            with open(tmp, "wb") as f:
                f.write(b"partial")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []


def test_written_file_is_not_private(tmp_path):
    path = tmp_path / "perm.exr"
    exr.write_exr(path, _channels())
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_missing_folder_garbage_and_empty_files(tmp_path):
    with pytest.raises(BRDFSlicesError, match="file not found"):
        exr.read_exr(tmp_path / "none.exr")
    with pytest.raises(BRDFSlicesError, match="folder"):
        exr.read_exr(tmp_path)
    for name, data in (("garbage.exr", b"not an image at all" * 10), ("empty.exr", b"")):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(BRDFSlicesError, match="not an EXR") as error:
            exr.read_exr(tmp_path / name)
        assert name in str(error.value)
    (tmp_path / "magic.exr").write_bytes(exr.EXR_MAGIC + b"\x02\x00\x00\x00junk")
    with pytest.raises(BRDFSlicesError, match="magic.exr"):
        exr.read_exr(tmp_path / "magic.exr")


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9, 0.999])
def test_truncated_file(tmp_path, fraction):
    path = tmp_path / "t.exr"
    exr.write_exr(path, _channels(64, 64))
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])
    with pytest.raises(BRDFSlicesError) as error:
        exr.read_exr(path)
    assert "t.exr" in str(error.value)


def test_absurd_size_refused_before_reading(tmp_path):
    path = tmp_path / "big.exr"
    exr.write_exr(path, {"Y": np.zeros((40, 50))})
    with pytest.raises(BRDFSlicesError, match="larger than the 1000 pixels"):
        exr.read_exr(path, max_pixels=1000)
    # a forged header: patch the dataWindow to 2^15 × 2^15 (the file is far too small for it)
    data = bytearray(path.read_bytes())
    i = data.index(b"dataWindow\x00box2i\x00") + len(b"dataWindow\x00box2i\x00") + 4
    data[i + 8:i + 16] = np.array([2 ** 15 - 1, 2 ** 15 - 1], dtype="<i4").tobytes()
    path.write_bytes(bytes(data))
    with pytest.raises(BRDFSlicesError, match="larger than"):
        exr.read_exr(path)


def test_header_only(tmp_path):
    path = tmp_path / "h.exr"
    exr.write_exr(path, _channels(), {"brdfSlices.format": "x/1"})
    assert exr.read_exr_header(path)["brdfSlices.format"] == "x/1"
    assert exr.is_exr_file(path) and not exr.is_exr_file(tmp_path / "nothing")


# --------------------------------------------------------------------------- numpy codec vs OpenEXR

def _write_with(backend, monkeypatch, *args, **kwargs):
    monkeypatch.setattr(exr, "FORCE_BACKEND", backend)
    exr.write_exr(*args, **kwargs)


def _read_with(backend, monkeypatch, path):
    monkeypatch.setattr(exr, "FORCE_BACKEND", backend)
    return exr.read_exr(path)


@pytest.mark.parametrize("compression", ["ZIP", "ZIPS", "RLE", "NONE"])
@pytest.mark.parametrize("writer, reader", [("openexr", "numpy"), ("numpy", "openexr")])
def test_codecs_read_each_other(tmp_path, monkeypatch, compression, writer, reader):
    path = tmp_path / "x.exr"
    ch = _channels(37, 41)  # 37 rows: a last ZIP block of 5 lines
    ch["R"][3, :20] = 0.5  # runs for RLE
    ch["phi_v"] = np.full((37, 41), np.nan)
    header = {"s": "é", "v": ["a", ""], "i": 2 ** 31 - 1, "f": -0.75, "fl": [0.5], "a" * 40: "long name"}
    _write_with(writer, monkeypatch, path, ch, header, compression=compression)
    got, h = _read_with(reader, monkeypatch, path)
    assert sorted(got) == sorted(ch)
    for name in ch:
        np.testing.assert_array_equal(got[name], ch[name].astype(np.float32))
    assert {k: h[k] for k in header} == header


def test_numpy_codec_reads_half_channels(tmp_path, monkeypatch):
    import OpenEXR

    path = tmp_path / "half.exr"
    data = np.linspace(-2, 2, 60, dtype=np.float16).reshape(6, 10)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                 {"Y": data, "Z": data.astype(np.float32)}).write(str(path))
    got, _ = _read_with("numpy", monkeypatch, path)
    np.testing.assert_array_equal(got["Y"], data.astype(np.float32))


def test_numpy_codec_refuses_what_it_cannot_decode(tmp_path, monkeypatch):
    path = tmp_path / "piz.exr"
    _write_with("openexr", monkeypatch, path, _channels(), compression="PIZ")
    with pytest.raises(BRDFSlicesError, match="piz.exr: PIZ compressed EXR files need the OpenEXR package"):
        _read_with("numpy", monkeypatch, path)


def test_numpy_codec_is_deterministic_and_compresses(tmp_path, monkeypatch):
    smooth = {"R": np.tile(np.linspace(0, 1, 288), (288, 1))}
    _write_with("numpy", monkeypatch, tmp_path / "a.exr", smooth)
    _write_with("numpy", monkeypatch, tmp_path / "b.exr", smooth)
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()
    assert (tmp_path / "a.exr").stat().st_size < 288 * 288 * 4 / 2


@pytest.mark.parametrize("backend", ["openexr", "numpy"])
def test_corrupted_bytes_give_our_error_or_a_valid_image(tmp_path, monkeypatch, backend):
    """Random byte damage never escapes as another exception type."""
    path = tmp_path / "c.exr"
    _write_with("openexr", monkeypatch, path, _channels(20, 20), {"brdfSlices.format": "x/1"})
    good = path.read_bytes()
    rng = np.random.default_rng(7)
    for _ in range(60):
        data = bytearray(good)
        for i in rng.integers(4, len(data), 3):
            data[i] = int(rng.integers(256))
        path.write_bytes(bytes(data))
        try:
            channels, _ = _read_with(backend, monkeypatch, path)
        except BRDFSlicesError as error:
            assert "c.exr" in str(error)
        else:
            assert all(c.dtype == np.float32 for c in channels.values())


def test_without_the_openexr_package(tmp_path, monkeypatch):
    """In a process where ``import OpenEXR`` fails, the numpy codec takes over."""
    import subprocess
    import sys

    script = (
        "import sys; sys.modules['OpenEXR'] = None\n"
        "import numpy as np\n"
        "from brdf_slices.core.formats import exr, utia\n"
        "from brdf_slices.core.brdf import TabulatedBRDF, UTIA_GRID\n"
        "assert exr.backend() == 'numpy'\n"
        "b = TabulatedBRDF(UTIA_GRID, np.random.default_rng(0).random(UTIA_GRID.shape + (3,)))\n"
        f"utia.write_utia_mosaic({str(tmp_path / 'm.exr')!r}, b)\n"
        f"r = utia.read_utia_mosaic({str(tmp_path / 'm.exr')!r})\n"
        "assert np.array_equal(r.values, b.values.astype(np.float32))\n"
        "print('ok')\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.stdout.strip() == "ok", result.stderr
    assert _read_with("openexr", monkeypatch, tmp_path / "m.exr")[0]["R"].shape == (288, 288)


# --------------------------------------------------------------------------- hostile files (issue 7)

def _forge(path, old, new):
    data = path.read_bytes()
    assert old in data and len(old) == len(new)
    path.write_bytes(data.replace(old, new, 1))


def test_unknown_attribute_types_are_opaque_on_both_backends(tmp_path):
    path = tmp_path / "opaque.exr"
    exr.write_exr(path, _channels(), {"brdfSlices.name": "x", "other": 3})
    _forge(path, b"brdfSlices.name\0string\0", b"brdfSlices.name\0\xffzzzzz\0")
    header = exr.read_exr_header(path)
    value = header["brdfSlices.name"]
    assert isinstance(value, exr.OpaqueAttribute)
    assert "EXR attribute of type" in repr(value)   # repr never fails, even on a corrupt type name
    assert header["other"] == 3
    channels, _ = exr.read_exr(path)
    assert set(channels) == set(_channels())


@pytest.mark.parametrize("compression", ["NONE", "ZIP"])
def test_pixels_claimed_beyond_what_the_file_can_hold_are_refused(tmp_path, compression):
    """A dataWindow under MAX_PIXELS but far above what the file's bytes can decode to."""
    path = tmp_path / "claim.exr"
    exr.write_exr(path, {"Y": np.zeros((4, 4))}, compression=compression)
    data = bytearray(path.read_bytes())
    i = data.index(b"dataWindow\x00box2i\x00") + len(b"dataWindow\x00box2i\x00") + 4
    data[i + 8:i + 16] = np.array([7999, 7999], dtype="<i4").tobytes()   # 8000² < MAX_PIXELS
    path.write_bytes(bytes(data))
    with pytest.raises(BRDFSlicesError, match="cannot be held by a file of") as error:
        exr.read_exr(path)
    assert "claim.exr" in str(error.value)


def test_large_real_files_pass_the_plausibility_check(tmp_path):
    path = tmp_path / "flat.exr"
    exr.write_exr(path, {c: np.zeros((600, 600)) for c in "RGB"})   # constant: compresses ~1000×
    channels, _ = exr.read_exr(path)
    assert channels["R"].shape == (600, 600)
