"""The numpy reference renderer (core.render): scene geometry, analytic cases, quadrature."""

import struct
import zlib

import numpy as np
import pytest

from brdf_slices.core import envmap, render
from brdf_slices.core.brdf import UTIA_GRID, TabulatedBRDF
from brdf_slices.core.errors import BRDFSlicesError

from test_lut import ward_table


def lambert(rho=(0.2, 0.5, 0.8)):
    return TabulatedBRDF(UTIA_GRID, np.broadcast_to(np.asarray(rho) / np.pi, UTIA_GRID.shape + (3,)).copy())


def test_frames():
    hit, n, t, b = render.preview_frames(64)
    assert hit.sum() == pytest.approx(np.pi * 32 ** 2, rel=0.02)
    for a in (n, t, b):
        assert np.allclose(np.linalg.norm(a[hit], axis=-1), 1.0)
    assert np.allclose((n * t).sum(-1)[hit], 0, atol=1e-12) and np.allclose(b, np.cross(n, t))
    assert np.all(n[hit][:, 1] <= 0)  # the visible hemisphere faces the camera on −Y
    assert np.all(t[hit][:, 2] >= 0)  # along the meridians toward +Z
    c = 32  # near the centre: n ≈ −Y, t ≈ +Z, b = n × t ≈ −X (image left)
    assert np.allclose(n[c, c], [0, -1, 0], atol=0.03) and np.allclose(t[c, c], [0, 0, 1], atol=0.03)
    assert np.allclose(b[c, c], [-1, 0, 0], atol=0.03)
    assert n[0 + 10, c][2] > 0 and n[c, 10][0] < 0  # image row 0 is the top, column 0 the left
    _, _, t90, _ = render.preview_frames(64, tangent_rotation=90.0)
    assert np.allclose(t90[hit], np.cross(n, t)[hit])  # +90° turns t onto b


def test_lambert_under_suns_is_analytic():
    rho = np.array([0.2, 0.5, 0.8])
    hit, n, _, _ = render.preview_frames(48)
    for light in ("front", "left"):
        image = render.render_preview(lambert(rho), light=light, size=48)
        cos = np.clip(n @ render.sun_direction(light), 0, None)
        assert np.allclose(image, (rho / np.pi) * cos[..., None] * hit[..., None], atol=1e-6)
    assert np.allclose(render.sun_direction("left"), [-np.sin(np.pi / 3), -0.5, 0])
    both = render.render_preview(lambert(rho), light=["front", "left"], size=48)
    single = [render.render_preview(lambert(rho), light=k, size=48) for k in ("front", "left")]
    assert np.allclose(both, single[0] + single[1], atol=1e-6)


def test_lambert_under_uniform_environment():
    env = envmap.EnvironmentMap(np.ones((64, 128, 3), dtype=np.float32))
    rho = np.array([0.2, 0.5, 0.8])
    image = render.render_preview(lambert(rho), env=env, size=32, env_lights=512)
    mask = render.psnr_mask(32)
    assert np.allclose(image[mask], rho, rtol=0.02)


def test_tangent_rotation_equals_shifted_table():
    """Rotating t by k·7.5° about n is the table shifted by k steps in both azimuths."""
    brdf = ward_table()
    k = 6  # 45°
    shifted = TabulatedBRDF(brdf.grid, np.roll(np.roll(brdf.values, k, axis=1), k, axis=3))
    a = render.render_preview(brdf, light="left", size=40, tangent_rotation=45.0)
    b = render.render_preview(shifted, light="left", size=40)
    assert render.psnr(a, b) > 90
    c = render.render_preview(brdf, light="left", size=40)
    assert render.psnr(a, c) < 40  # and the rotation matters for this anisotropic material


def test_environment_quadrature_converges():
    """The default quadrature (median cut, 2048 regions) agrees with a quadrature over every
    pixel of the map."""
    rng = np.random.default_rng(5)
    px = np.kron(rng.random((16, 32, 3)), np.ones((4, 4, 1))).astype(np.float32) ** 3
    px[10:12, 85:87] = 300.0
    env = envmap.EnvironmentMap(px)
    brdf = ward_table()
    dense = render.render_preview(brdf, env=env, size=24, env_width=128)  # all 8192 pixels
    default = render.render_preview(brdf, env=env, size=24)
    assert render.psnr(default, dense) > 45


def test_psnr_and_errors():
    a = np.random.default_rng(0).random((16, 16, 3))
    assert render.psnr(a, a) == float("inf")
    b = a.copy()
    b[0, 0] += 10  # a corner pixel, outside radius 0.96
    assert render.psnr(b, a) == float("inf")
    b[8, 8] += 0.1
    mse = 3 * 0.01 / (3 * render.psnr_mask(16).sum())
    assert render.psnr(b, a) == pytest.approx(10 * np.log10(a[render.psnr_mask(16)].max() ** 2 / mse))
    with pytest.raises(BRDFSlicesError):
        render.render_preview(lambert())
    with pytest.raises(BRDFSlicesError, match="unknown preview light"):
        render.render_preview(lambert(), light="top")


def test_png_writer(tmp_path):
    img = (np.arange(5 * 7 * 3) % 256).astype(np.uint8).reshape(5, 7, 3)
    render.write_png(tmp_path / "a.png", img)
    data = (tmp_path / "a.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    idat = data[data.index(b"IDAT") + 4:data.index(b"IEND") - 8]
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (w, h) == (7, 5) and np.array_equal(raw[:, 1:].reshape(5, 7, 3), img)
    assert render.to_srgb8(np.array([[[0.0, 1.0, 0.5]]]))[0, 0].tolist() == [0, 255, 188]


def test_cli_reference_render_of_a_measurement(tmp_path):
    """INPUT may be a slice measurement: it is reconstructed with the default method first."""
    from brdf_slices import cli
    from brdf_slices.core import io
    from brdf_slices.core.formats.exr import read_exr
    from brdf_slices.core.reconstruct import reconstruct
    from brdf_slices.core.slices import simulate
    brdf = ward_table()
    measurement = simulate(brdf)
    io.write_measurement(tmp_path / "m.exr", measurement)
    out = tmp_path / "r.exr"
    assert cli.main(["reference-render", str(tmp_path / "m.exr"), "-o", str(out), "--size", "32"]) == 0
    channels, _ = read_exr(out)
    got = np.stack([channels[c] for c in "RGB"], axis=-1)
    expected = render.render_preview(reconstruct(io.read_measurement(tmp_path / "m.exr")), light="front", size=32)
    assert np.allclose(got, expected, atol=1e-6)
    assert cli.main(["reference-render", str(tmp_path / "m.exr"), "-o", str(tmp_path / "r.png"), "--size", "16",
                     "--light", "left"]) == 0
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    assert cli.main(["reference-render", str(tmp_path / "m.exr"), "-o", str(tmp_path / "no" / "r.exr")]) == 1
    assert cli.main(["reference-render", str(tmp_path / "m.exr"), "-o", str(out), "--env", "nope"]) == 1
