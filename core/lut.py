"""The lookup texture (LUT): a tabulated BRDF baked into one EXR image for the shaders.

Layout ``brdf-slices-lut/1`` (docs/shading.md)
-------------------------------------------------
The 4-D table ``values[θi, φi, θv, φv, c]`` (facts §6 order) becomes a mosaic of
``nθ × nθ`` tiles, like the UTIA mosaic: tile row = θi index, tile column = θv index.  Each
tile is ``(nφ + 2) × (nφ + 2)`` pixels: inside it, pixel row ``1 + j`` holds φi index ``j`` and
pixel column ``1 + k`` holds φv index ``k``; row/column 0 repeats φ index ``nφ − 1`` and row/
column ``nφ + 1`` repeats φ index 0, so bilinear texture filtering interpolates φ across the
360° wrap without crossing into a neighbouring tile.  θ is interpolated explicitly by the
shader (four tile lookups).  Rows are stored top-down (EXR row 0 = θi index 0, first padding
row); the image is linear float32 RGB (Non-Color in Blender).  A one-channel BRDF is written
to R, G and B.

The header holds the grid and the layout (keys ``brdfSlices.*``, all strings).

Interpolation (the same in the reference renderer, the node group and the OSL shader)
----------------------------------------------------------------------------------------
Continuous indices ``s = clamp((θ − θ0)/Δθ, 0, nθ − 1)`` and ``u = (φ/Δφ) mod nφ``; the value is
the quadrilinear blend of the table in (sθi, uφi, sθv, uφv), linear in θ with the top row held
constant beyond the last elevation (θ > 75° on the UTIA grid), periodic in φ.
"""

import os

import numpy as np

from .brdf import Grid, TabulatedBRDF
from .errors import BRDFSlicesError

__all__ = ["LAYOUT", "PAD", "bake_lut", "write_lut", "read_lut", "lut_from_pixels", "tile_size",
           "continuous_indices", "evaluate", "evaluate_local"]

LAYOUT = "brdf-slices-lut/1"
PAD = 1


def tile_size(grid):
    """Side of one padded tile in pixels (nφ + 2)."""
    return grid.phi.size + 2 * PAD


def bake_lut(brdf):
    """Bake ``brdf`` into LUT pixels.

    Returns ``(pixels, header)``: ``pixels`` float32 of shape (H, W, 3), rows top-down, and the
    header dict of strings (layout, grid, name, units, channel names).  Deterministic: identical
    input gives bit-identical pixels.
    """
    if not isinstance(brdf, TabulatedBRDF):
        raise BRDFSlicesError(f"bake_lut needs a TabulatedBRDF, got {type(brdf).__name__}")
    values = np.asarray(brdf.values, dtype=np.float32)
    if values.shape[-1] == 1:
        values = np.repeat(values, 3, axis=-1)
    elif values.shape[-1] != 3:
        raise BRDFSlicesError(f"the LUT holds 1 or 3 channels; BRDF {brdf.name!r} has {values.shape[-1]}")
    if not np.all(np.isfinite(values)):
        raise BRDFSlicesError(f"BRDF {brdf.name!r} holds NaN or infinite values; the LUT needs finite ones")
    n_theta, n_phi = brdf.grid.theta.size, brdf.grid.phi.size
    padded = np.pad(values, ((0, 0), (PAD, PAD), (0, 0), (PAD, PAD), (0, 0)), mode="wrap")
    side = n_phi + 2 * PAD
    pixels = np.ascontiguousarray(padded.reshape(n_theta * side, n_theta * side, 3))
    header = {
        "brdfSlices.layout": LAYOUT,
        "brdfSlices.theta": ",".join(repr(float(t)) for t in brdf.grid.theta),
        "brdfSlices.phiCount": str(n_phi),
        "brdfSlices.pad": str(PAD),
        "brdfSlices.name": str(brdf.name),
        "brdfSlices.units": str(brdf.units),
        "brdfSlices.channels": ",".join(brdf.channels),
    }
    return pixels, header


def lut_from_pixels(pixels, header, path=None):
    """The TabulatedBRDF held by LUT ``pixels`` (H, W, 3) with ``header`` (inverse of bake_lut)."""
    if header.get("brdfSlices.layout") != LAYOUT:
        raise BRDFSlicesError(f"not a BRDF Slices lookup texture (layout {header.get('brdfSlices.layout')!r}, "
                              f"expected {LAYOUT!r})", path)
    pixels = np.asarray(pixels)
    try:
        theta = np.array([float(t) for t in str(header["brdfSlices.theta"]).split(",")])
        n_phi = int(header["brdfSlices.phiCount"])
        pad = int(header["brdfSlices.pad"])
    except (KeyError, ValueError) as error:
        raise BRDFSlicesError(f"lookup texture header is incomplete or wrong: {error}", path) from None
    channels = tuple(str(header.get("brdfSlices.channels", "R,G,B")).split(","))
    if not (1 <= n_phi <= 100000 and 0 <= pad <= 16 and 1 <= theta.size <= 10000):
        raise BRDFSlicesError(f"lookup texture header gives an implausible grid ({theta.size} elevations, "
                              f"{n_phi} azimuths, padding {pad})", path)
    if len(channels) not in (1, 3):
        raise BRDFSlicesError(f"lookup texture header names {len(channels)} channels, expected 1 or 3", path)
    side = n_phi + 2 * pad
    expected = (theta.size * side, theta.size * side, 3)
    if pixels.shape != expected:
        raise BRDFSlicesError(f"lookup texture has pixels of shape {pixels.shape}, the header says {expected}", path)
    try:
        grid = Grid(theta, np.arange(n_phi) * (360.0 / n_phi))
    except BRDFSlicesError as error:
        raise BRDFSlicesError(f"lookup texture header has a bad grid: {error}", path) from None
    tiles = pixels.reshape(theta.size, side, theta.size, side, 3)
    values = tiles[:, pad:pad + n_phi, :, pad:pad + n_phi, :]
    if len(channels) == 1:
        values = values[..., :1]
    return TabulatedBRDF(grid, np.ascontiguousarray(values), channels=channels,
                         name=header.get("brdfSlices.name", "brdf"), units=header.get("brdfSlices.units", "1/sr"),
                         metadata={"lut": str(path) if path else None})


def write_lut(path, brdf):
    """Bake ``brdf`` and write the LUT EXR to ``path`` atomically; returns the path."""
    from .formats import exr
    pixels, header = bake_lut(brdf)
    channels = {name: pixels[..., i] for i, name in enumerate("RGB")}
    exr.write_exr(os.fspath(path), channels, header)
    return path


def read_lut(path):
    """Read a LUT EXR written by :func:`write_lut` back into a TabulatedBRDF (float32 values)."""
    from .formats import exr
    channels, header = exr.read_exr(os.fspath(path))
    missing = [c for c in "RGB" if c not in channels]
    if missing:
        raise BRDFSlicesError(f"lookup texture lacks channels {missing}", path)
    pixels = np.stack([channels[c] for c in "RGB"], axis=-1)
    header = {str(k): (v.decode() if isinstance(v, bytes) else str(v)) for k, v in header.items()}
    return lut_from_pixels(pixels, header, path)


# --- the interpolation shared by every renderer ------------------------------------------------

def continuous_indices(theta, phi, grid):
    """Continuous table indices ``(s, u)`` of elevations/azimuths in radians (module docstring)."""
    theta0 = np.radians(grid.theta[0])
    step = np.radians(grid.theta[1] - grid.theta[0]) if grid.theta.size > 1 else 1.0
    theta, phi = np.asarray(theta), np.asarray(phi)
    s = np.clip((theta - theta.dtype.type(theta0)) / theta.dtype.type(step), 0.0, grid.theta.size - 1)
    u = np.mod(phi / phi.dtype.type(np.radians(grid.phi_step)), grid.phi.size)
    return s, u


def _split_theta(s, n):
    i0 = np.minimum(np.floor(s), max(n - 2, 0)).astype(np.intp)
    return i0, np.minimum(i0 + 1, n - 1), s - i0


def _split_phi(u, n):
    j0 = np.floor(u).astype(np.intp)
    f = u - j0
    j0 = np.mod(j0, n)
    return j0, np.mod(j0 + 1, n), f


def evaluate(brdf, theta_i, phi_i, theta_v, phi_v):
    """BRDF values (..., channels) at angles in radians, quadrilinear (module docstring)."""
    grid, table = brdf.grid, brdf.values
    n_t, n_p = grid.theta.size, grid.phi.size
    si, ui = continuous_indices(theta_i, phi_i, grid)
    sv, uv = continuous_indices(theta_v, phi_v, grid)
    si, ui, sv, uv = np.broadcast_arrays(si, ui, sv, uv)
    a = _split_theta(si, n_t)
    b = _split_phi(ui, n_p)
    c = _split_theta(sv, n_t)
    d = _split_phi(uv, n_p)
    out = 0.0
    for ia, wa in ((a[0], 1 - a[2]), (a[1], a[2])):
        for ib, wb in ((b[0], 1 - b[2]), (b[1], b[2])):
            for ic, wc in ((c[0], 1 - c[2]), (c[1], c[2])):
                for idd, wd in ((d[0], 1 - d[2]), (d[1], d[2])):
                    w = (wa * wb * wc * wd)[..., None]
                    out = out + w * table[ia, ib, ic, idd]
    return out


def evaluate_local(brdf, wi, wv):
    """BRDF values for local-frame unit directions ``wi``, ``wv`` (..., 3) (facts §2)."""
    wi, wv = np.asarray(wi, dtype=np.float64), np.asarray(wv, dtype=np.float64)
    theta_i = np.arccos(np.clip(wi[..., 2], -1.0, 1.0))
    theta_v = np.arccos(np.clip(wv[..., 2], -1.0, 1.0))
    return evaluate(brdf, theta_i, np.arctan2(wi[..., 1], wi[..., 0]), theta_v, np.arctan2(wv[..., 1], wv[..., 0]))
