"""Environment maps (core.envmap): Radiance decoding, Blender's orientation, quadrature, median cut."""

import numpy as np
import pytest

from brdf_slices.core import envmap
from brdf_slices.core.envmap import EnvironmentMap
from brdf_slices.core.formats import radiance
from brdf_slices.core.errors import BRDFSlicesError


def write_hdr(path, rgbe, rle=True):
    """Write (H, W, 4) uint8 RGBE pixels as a Radiance file (new-style RLE or flat scanlines)."""
    h, w, _ = rgbe.shape
    out = bytearray(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=2.0\n\n" + f"-Y {h} +X {w}\n".encode())
    for row in rgbe:
        if not rle:
            out += row.tobytes()
            continue
        out += bytes([2, 2, w >> 8, w & 255])
        for c in range(4):
            data = row[:, c]
            x = 0
            while x < w:
                run = 1
                while x + run < w and run < 127 and data[x + run] == data[x]:
                    run += 1
                if run >= 3:
                    out += bytes([128 + run, data[x]])
                    x += run
                else:
                    n = min(128, w - x)
                    out += bytes([n]) + data[x:x + n].tobytes()
                    x += n
    path.write_bytes(bytes(out))


def test_rgbe_decoding_like_blender(tmp_path):
    rgbe = np.zeros((2, 16, 4), dtype=np.uint8)
    rgbe[0, 0] = (128, 64, 0, 129)  # mantissa·2^(e−136): 1.0, 0.5, 0
    rgbe[0, 1] = (200, 200, 200, 0)  # e = 0 is black
    rgbe[1, 3:12] = (10, 20, 30, 140)  # a run
    for rle in (True, False):
        write_hdr(tmp_path / "a.hdr", rgbe, rle)
        px = radiance.read_hdr(tmp_path / "a.hdr")
        assert px.shape == (2, 16, 3) and px.dtype == np.float32
        assert np.array_equal(px[0, 0], [1.0, 0.5, 0.0]) and np.array_equal(px[0, 1], [0, 0, 0])
        assert np.allclose(px[1, 5], np.array([10, 20, 30]) * 16.0)


def test_bad_hdr_files(tmp_path):
    (tmp_path / "x.hdr").write_bytes(b"not radiance")
    with pytest.raises(BRDFSlicesError, match="x.hdr"):
        radiance.read_hdr(tmp_path / "x.hdr")
    rgbe = np.full((4, 16, 4), 100, dtype=np.uint8)
    write_hdr(tmp_path / "t.hdr", rgbe)
    data = (tmp_path / "t.hdr").read_bytes()
    (tmp_path / "t.hdr").write_bytes(data[:-20])
    with pytest.raises(BRDFSlicesError, match="truncated"):
        radiance.read_hdr(tmp_path / "t.hdr")
    with pytest.raises(BRDFSlicesError, match="not found"):
        envmap.load_envmap(tmp_path / "missing.hdr")
    with pytest.raises(BRDFSlicesError, match="no environment map file or bundled studio light"):
        envmap.load_envmap("no_such_light")
    write_hdr(tmp_path / "odd.hdr", np.full((3, 16, 4), 100, dtype=np.uint8))
    with pytest.raises(BRDFSlicesError, match="neither lat-long"):
        envmap.load_envmap(tmp_path / "odd.hdr")


def test_orientation_matches_blender_environment_texture():
    """facts §7: u = 0.5 − atan2(y, x)/2π, v = 1 − acos(z)/π (v = 0 at the bottom)."""
    h, w = 32, 64
    px = np.zeros((h, w, 3), dtype=np.float32)
    px[h // 2 - 1:h // 2 + 1, w // 2 - 1:w // 2 + 1, 0] = 1  # image centre
    px[h // 2 - 1:h // 2 + 1, w // 4 - 1:w // 4 + 1, 1] = 1  # u = 0.25
    px[0, :, 2] = 1  # top row
    env = EnvironmentMap(px)
    e = 0.01
    assert env.lookup([1, 0, e])[0] == 1 and env.lookup([1, 0, -e])[0] == 1  # centre faces +X
    assert env.lookup([0, 1, e])[1] == 1  # u = 0.25 faces +Y
    assert env.lookup([0, 0, 1])[2] == 1 and env.lookup([0, 0, -1])[2] == 0  # top row is +Z
    assert env.lookup([-1, 0, e]).sum() == 0 and env.lookup([0, -1, e]).sum() == 0
    d = envmap.equirect_directions(h, w)
    idx = np.arange(h * w).reshape(h, w).astype(np.float32)
    back = EnvironmentMap(np.repeat(idx[..., None], 3, axis=-1)).lookup(d)[..., 0]
    assert np.array_equal(back, idx)


def test_quadrature_and_downsample():
    h, w = 64, 128
    assert np.isclose(envmap.equirect_solid_angles(h, w).sum() * w, 4 * np.pi)
    env = EnvironmentMap(np.ones((h, w, 3), dtype=np.float32))
    for n in ([0, 0, 1], [1, 0, 0], [0.3, -0.5, 0.2]):
        n = np.array(n) / np.linalg.norm(n)
        assert np.allclose(env.irradiance(n), np.pi, rtol=2e-3)
    rng = np.random.default_rng(3)
    env = EnvironmentMap(rng.random((h, w, 3)).astype(np.float32) ** 4)
    small = env.downsample(32)
    assert small.shape == (16, 32)
    assert np.allclose(small.quadrature()[1].sum(axis=0), env.quadrature()[1].sum(axis=0), rtol=1e-5)


@pytest.mark.parametrize("k", [1, 2, 7, 32, 100])
def test_median_cut_counts_and_energy(k):
    rng = np.random.default_rng(k)
    px = (rng.random((32, 64, 3)) ** 6).astype(np.float32)
    px[5, 40] = 500.0  # a small bright source
    env = EnvironmentMap(px)
    d, c = envmap.median_cut(env, k)
    assert d.shape == (k, 3) and c.shape == (k, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.allclose(c.sum(axis=0), env.quadrature()[1].sum(axis=0), rtol=1e-9)
    if k >= 32:
        sun = envmap.equirect_directions(32, 64)[5, 40]
        assert np.max(d @ sun) > 0.999


def test_median_cut_of_tiny_map_and_bad_count():
    env = EnvironmentMap(np.ones((2, 4, 3), dtype=np.float32))
    d, c = envmap.median_cut(env, 64)
    assert d.shape == (8, 3)  # one light per pixel at most
    with pytest.raises(BRDFSlicesError):
        envmap.median_cut(env, 0)


def test_angular_probe_orientation(tmp_path):
    """Debevec angular map: the centre faces +Y, image up +Z, image right +X."""
    s = 64
    px = np.zeros((s, s, 3), dtype=np.float32)
    px[s // 2 - 2:s // 2 + 2, s // 2 - 2:s // 2 + 2, 0] = 1  # centre
    px[s // 4 - 2:s // 4 + 2, s // 2 - 2:s // 2 + 2, 1] = 1  # half way up: 90° from forward, toward +Z
    px[s // 2 - 2:s // 2 + 2, 3 * s // 4 - 2:3 * s // 4 + 2, 2] = 1  # half way right: toward +X
    env = EnvironmentMap(envmap.angular_to_equirect(px))
    assert env.lookup([0, 1, 0])[0] == 1
    assert env.lookup([0, 0, 1])[1] == 1
    assert env.lookup([1, 0, 0])[2] == 1
    assert env.lookup([0, -1, 0]).sum() == 0


def test_shared_grace(shared_envmaps):
    env = envmap.load_envmap(shared_envmaps / "grace.hdr")
    assert env.shape == (128, 256) and env.name == "grace"
    assert np.all(env.pixels >= 0) and env.pixels.max() > 100  # the bright windows


def test_bundled_studio_lights():
    names = envmap.studio_light_names()
    if not names:
        pytest.skip("bpy's studio lights not found")
    assert {"forest", "studio", "city"} <= set(names)
    env = envmap.load_envmap("forest")
    assert env.shape == (512, 1024) and np.all(np.isfinite(env.pixels))
