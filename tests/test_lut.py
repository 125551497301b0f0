"""The lookup texture (core.lut): layout, padding, determinism, speed, I/O and interpolation."""

import time

import numpy as np
import pytest

from brdf_slices.core import lut
from brdf_slices.core.brdf import UTIA_GRID, Grid, TabulatedBRDF, to_cartesian
from brdf_slices.core.errors import BRDFSlicesError


def ward_table(grid=UTIA_GRID, alpha_x=0.15, alpha_y=0.45, rho_d=(0.3, 0.2, 0.1), rho_s=0.4):
    """An anisotropic Ward BRDF tabulated on ``grid`` (a small analytic test material)."""
    wi = to_cartesian(grid.theta_rad[:, None], grid.phi_rad[None, :])[:, :, None, None, :]
    wv = to_cartesian(grid.theta_rad[:, None], grid.phi_rad[None, :])[None, None, :, :, :]
    h = wi + wv
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    expo = -((h[..., 0] / alpha_x) ** 2 + (h[..., 1] / alpha_y) ** 2) / h[..., 2] ** 2
    spec = rho_s * np.exp(expo) / (4 * np.pi * alpha_x * alpha_y * np.sqrt(wi[..., 2] * wv[..., 2]))
    values = np.asarray(rho_d) / np.pi + spec[..., None]
    return TabulatedBRDF(grid, values, name="ward")


@pytest.fixture(scope="module")
def brdf():
    return ward_table()


def test_layout_and_padding(brdf):
    pixels, header = lut.bake_lut(brdf)
    side = 48 + 2
    assert pixels.shape == (6 * side, 6 * side, 3) and pixels.dtype == np.float32
    assert header["brdfSlices.layout"] == lut.LAYOUT
    assert header["brdfSlices.theta"] == "0.0,15.0,30.0,45.0,60.0,75.0" and header["brdfSlices.phiCount"] == "48"
    v = brdf.values.astype(np.float32)
    for a, c, j, k in [(0, 0, 0, 0), (2, 5, 7, 40), (5, 3, 47, 0), (4, 1, 13, 47)]:
        assert np.array_equal(pixels[a * side + 1 + j, c * side + 1 + k], v[a, j, c, k])
    # padding repeats the φ wrap: row/column 0 is index 47, row/column 49 is index 0
    a, c = 3, 2
    tile = pixels[a * side:(a + 1) * side, c * side:(c + 1) * side]
    assert np.array_equal(tile[0, 1:-1], v[a, 47, c, :])
    assert np.array_equal(tile[-1, 1:-1], v[a, 0, c, :])
    assert np.array_equal(tile[1:-1, 0], v[a, :, c, 47])
    assert np.array_equal(tile[1:-1, -1], v[a, :, c, 0])
    assert np.array_equal(tile[0, 0], v[a, 47, c, 47]) and np.array_equal(tile[-1, -1], v[a, 0, c, 0])


def test_bake_is_fast_and_deterministic(brdf):
    copy = TabulatedBRDF(brdf.grid, brdf.values.copy(), name=brdf.name)
    lut.bake_lut(brdf)
    start = time.perf_counter()
    a, ha = lut.bake_lut(brdf)
    elapsed = time.perf_counter() - start
    assert elapsed < 0.1, f"bake took {elapsed * 1000:.1f} ms"
    b, hb = lut.bake_lut(copy)
    assert a.tobytes() == b.tobytes() and ha == hb


def test_write_read_round_trip_and_identical_files(brdf, tmp_path):
    p1, p2 = tmp_path / "a.exr", tmp_path / "b.exr"
    lut.write_lut(p1, brdf)
    lut.write_lut(p2, brdf)
    assert p1.read_bytes() == p2.read_bytes()
    back = lut.read_lut(p1)
    assert back.grid == brdf.grid and back.name == "ward"
    assert np.array_equal(back.values, brdf.values.astype(np.float32))
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temporary files left


def test_other_grid_and_one_channel(tmp_path):
    grid = Grid.regular(10.0, 15.0, 80.0)
    values = np.random.default_rng(1).random(grid.shape + (1,))
    one = TabulatedBRDF(grid, values, channels=("Y",))
    pixels, header = lut.bake_lut(one)
    assert pixels.shape == (9 * 26, 9 * 26, 3)
    assert np.array_equal(pixels[..., 0], pixels[..., 2])
    back = lut.lut_from_pixels(pixels, header)
    assert back.channels == ("Y",) and np.array_equal(back.values, values.astype(np.float32))


def test_bad_input(brdf, tmp_path):
    bad = TabulatedBRDF(brdf.grid, brdf.values.copy())
    bad.values[1, 2, 3, 4, 0] = np.nan
    with pytest.raises(BRDFSlicesError, match="NaN"):
        lut.bake_lut(bad)
    with pytest.raises(BRDFSlicesError, match="1 or 3 channels"):
        lut.bake_lut(TabulatedBRDF(brdf.grid, brdf.values[..., :2], channels=("A", "B")))
    pixels, header = lut.bake_lut(brdf)
    with pytest.raises(BRDFSlicesError, match="not a BRDF Slices lookup texture"):
        lut.lut_from_pixels(pixels, {**header, "brdfSlices.layout": "other"})
    with pytest.raises(BRDFSlicesError, match="shape"):
        lut.lut_from_pixels(pixels[:-1], header)
    from brdf_slices.core.formats.exr import write_exr
    write_exr(tmp_path / "plain.exr", {c: np.zeros((4, 4)) for c in "RGB"})
    with pytest.raises(BRDFSlicesError, match="plain.exr"):
        lut.read_lut(tmp_path / "plain.exr")


def test_evaluate_at_nodes_and_between(brdf):
    g = brdf.grid
    ti, pi, tv, pv = np.meshgrid(g.theta_rad, g.phi_rad, g.theta_rad, g.phi_rad, indexing="ij")
    assert np.allclose(lut.evaluate(brdf, ti, pi, tv, pv), brdf.values, rtol=1e-12, atol=0)
    # halfway in φi across the wrap: the mean of indices 47 and 0
    d = np.radians(7.5)
    got = lut.evaluate(brdf, np.radians(30.0), -d / 2, np.radians(45.0), 3 * d)
    assert np.allclose(got, 0.5 * (brdf.values[2, 47, 3, 3] + brdf.values[2, 0, 3, 3]))
    # linear in θ, held constant beyond the last elevation
    got = lut.evaluate(brdf, np.radians(22.5), 0.0, np.radians(80.0), 0.0)
    assert np.allclose(got, 0.5 * (brdf.values[1, 0, 5, 0] + brdf.values[2, 0, 5, 0]))


def test_texture_bilinear_matches_evaluate(brdf):
    """What the shaders do: θ explicitly between tiles, φ by bilinear filtering of the baked
    pixels at the documented coordinates, equals the quadrilinear evaluate()."""
    pixels, _ = lut.bake_lut(brdf)
    side, n = 50, 48
    rng = np.random.default_rng(7)
    ti, tv = rng.uniform(0, np.radians(89), (2, 200))
    pi, pv = rng.uniform(-np.pi, np.pi, (2, 200))
    expected = lut.evaluate(brdf, ti, pi, tv, pv)

    def bilinear(y, x):  # pixel-centre convention of GPU/Cycles/OIIO linear filtering
        y0, x0 = np.floor(y - 0.5).astype(int), np.floor(x - 0.5).astype(int)
        fy, fx = (y - 0.5 - y0)[:, None], (x - 0.5 - x0)[:, None]
        p = pixels.astype(np.float64)
        return ((1 - fy) * ((1 - fx) * p[y0, x0] + fx * p[y0, x0 + 1])
                + fy * ((1 - fx) * p[y0 + 1, x0] + fx * p[y0 + 1, x0 + 1]))

    si, ui = lut.continuous_indices(ti, pi, brdf.grid)
    sv, uv = lut.continuous_indices(tv, pv, brdf.grid)
    a0 = np.minimum(np.floor(si), 4)
    c0 = np.minimum(np.floor(sv), 4)
    fa, fc = (si - a0)[:, None], (sv - c0)[:, None]
    got = 0
    for a, wa in ((a0, 1 - fa), (a0 + 1, fa)):
        for c, wc in ((c0, 1 - fc), (c0 + 1, fc)):
            got = got + wa * wc * bilinear(a * side + 1 + ui + 0.5, c * side + 1 + uv + 0.5)
    assert np.allclose(got, expected, rtol=1e-5, atol=1e-7)
    assert n == brdf.grid.phi.size
