"""The reference renderer: the canonical preview scene (issue 4) by deterministic quadrature.

Scene (Blender world axes): an orthographic camera on −Y looking toward +Y, image up +Z, image
right +X, ortho scale 2; a unit sphere at the origin; black background.  At a sphere point with
normal n the tangent is t = normalize(Z − (n·Z) n) (along the meridians toward +Z), rotated
about n by the tangent rotation, and b = n × t.  Every pixel sees the view direction −Y.
Pixel value = ∫ L(ωi) f(ωi, ωv) max(cos θi, 0) dωi: a sun of irradiance E adds f · E · cos θi,
an environment map adds the sum over its pixels of f · L · ΔΩ · cos θi.  The BRDF is read with
the interpolation of :mod:`core.lut` (the shaders' interpolation).

Images are float32 (H, W, C) with rows top-down (row 0 = top of the picture).
"""

import numpy as np

from .errors import BRDFSlicesError
from .lut import _split_phi, _split_theta, continuous_indices

__all__ = ["LIGHTS", "sun_direction", "preview_frames", "view_collapsed", "collapsed_lookup", "render_lights",
           "render_preview", "psnr", "psnr_mask", "to_srgb8", "write_png"]

LIGHTS = ("front", "left")
PSNR_RADIUS = 0.96
REFERENCE_ENV_LIGHTS = 2048


def sun_direction(light):
    """Direction *to* the sun (world) of the named preview light: ``front`` −Y, ``left`` 60° left."""
    if light == "front":
        return np.array([0.0, -1.0, 0.0])
    if light == "left":
        a = np.radians(60.0)
        return np.array([-np.sin(a), -np.cos(a), 0.0])
    raise BRDFSlicesError(f"unknown preview light {light!r} (expected one of {', '.join(LIGHTS)})")


def preview_frames(size, tangent_rotation=0.0):
    """Per-pixel shading frames of the preview sphere.

    Returns ``(hit, n, t, b)``: ``hit`` (size, size) bool for pixel centres on the sphere,
    ``n, t, b`` (size, size, 3) world normal, tangent and bitangent (zero off the sphere).
    ``tangent_rotation`` in degrees rotates t about n (counter-clockwise seen from outside).
    """
    size = int(size)
    if size < 1:
        raise BRDFSlicesError(f"image size must be positive, got {size}")
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    x = np.broadcast_to(c[None, :], (size, size))
    z = np.broadcast_to(-c[:, None], (size, size))
    r2 = x * x + z * z
    hit = r2 < 1.0
    n = np.stack([x, -np.sqrt(np.clip(1.0 - r2, 0.0, None)), z], axis=-1) * hit[..., None]
    t = np.array([0.0, 0.0, 1.0]) - n[..., 2:3] * n
    norm = np.linalg.norm(t, axis=-1, keepdims=True)
    t = np.where(norm > 1e-12, t / np.where(norm > 1e-12, norm, 1.0), 0.0)
    r = np.radians(float(tangent_rotation))
    t = t * np.cos(r) + np.cross(n, t) * np.sin(r)
    b = np.cross(n, t)
    return hit, n, t, b


def view_collapsed(brdf, theta_v, phi_v):
    """Per-pixel table over (θi, φi) with the view interpolation done: (P, nθ, nφ, C) float32."""
    grid, table = brdf.grid, np.asarray(brdf.values, dtype=np.float32)
    sv, uv = continuous_indices(theta_v, phi_v, grid)
    c0, c1, fc = _split_theta(sv, grid.theta.size)
    d0, d1, fd = _split_phi(uv, grid.phi.size)
    out = 0.0
    for ic, wc in ((c0, 1 - fc), (c1, fc)):
        for idd, wd in ((d0, 1 - fd), (d1, fd)):
            w = (wc * wd).astype(np.float32)[:, None, None, None]
            out = out + w * np.moveaxis(table[:, :, ic, idd, :], 2, 0)
    return out


def collapsed_lookup(table, theta_i, phi_i, grid):
    """BRDF values (P, J, C) of per-pixel tables (:func:`view_collapsed`) at light angles (P, J),
    bilinear in (θi, φi) as :func:`core.lut.evaluate`."""
    n_t, n_p = grid.theta.size, grid.phi.size
    flat = table.reshape(-1, table.shape[-1])
    si, ui = continuous_indices(theta_i, phi_i, grid)
    a0, a1, fa = _split_theta(si, n_t)
    b0, b1, fb = _split_phi(ui, n_p)
    base = (np.arange(theta_i.shape[0]) * (n_t * n_p))[:, None]
    f = 0.0
    for ia, wa in ((a0, 1 - fa), (a1, fa)):
        for ib, wb in ((b0, 1 - fb), (b1, fb)):
            f = f + (wa * wb)[..., None] * flat[base + ia * n_p + ib]
    return f


def render_lights(brdf, directions, radiance, size=128, tangent_rotation=0.0, chunk=1 << 21):
    """Render the preview sphere lit by directional lights.

    ``directions`` (J, 3) unit vectors to the lights (world), ``radiance`` (J, C) their
    irradiance (a sun) or L·ΔΩ (an environment-map cell).  Returns (size, size, C) float32.
    """
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    radiance = np.asarray(radiance, dtype=np.float64)
    if radiance.ndim == 1:
        radiance = np.repeat(radiance[:, None], brdf.n_channels, axis=1)
    if radiance.shape != (directions.shape[0], brdf.n_channels):
        raise BRDFSlicesError(f"light radiance has shape {radiance.shape}, expected "
                              f"({directions.shape[0]}, {brdf.n_channels})")
    hit, n, t, b = preview_frames(size, tangent_rotation)
    image = np.zeros((size, size, brdf.n_channels), dtype=np.float32)
    idx = np.nonzero(hit.ravel())[0]
    if idx.size == 0 or directions.shape[0] == 0:
        return image
    n, t, b = (a.reshape(-1, 3)[idx] for a in (n, t, b))
    view = np.array([0.0, -1.0, 0.0])
    theta_v = np.arccos(np.clip(n @ view, -1.0, 1.0))
    phi_v = np.arctan2(b @ view, t @ view)
    result = np.zeros((idx.size, brdf.n_channels), dtype=np.float64)
    step = min(4096, max(1, chunk // max(1, directions.shape[0])))
    for lo in range(0, idx.size, step):
        sl = slice(lo, lo + step)
        table = view_collapsed(brdf, theta_v[sl], phi_v[sl])
        dirs = directions.T.astype(np.float32)
        cos_i = n[sl].astype(np.float32) @ dirs
        theta_i = np.arccos(np.clip(cos_i, -1.0, 1.0))
        phi_i = np.arctan2(b[sl].astype(np.float32) @ dirs, t[sl].astype(np.float32) @ dirs)
        f = collapsed_lookup(table, theta_i, phi_i, brdf.grid)
        weight = np.clip(cos_i, 0.0, None)[..., None] * radiance[None, :, :].astype(np.float32)
        result[sl] = np.sum(f * weight, axis=1, dtype=np.float64)
    image.reshape(-1, brdf.n_channels)[idx] = result
    return image


def render_preview(brdf, light=None, env=None, size=128, tangent_rotation=0.0, env_strength=1.0,
                   env_lights=REFERENCE_ENV_LIGHTS, env_width=None):
    """Render the canonical preview (module docstring) of a TabulatedBRDF.

    ``light``: ``"front"``, ``"left"``, a list of them, or None; each a sun of irradiance 1.
    ``env``: an :class:`core.envmap.EnvironmentMap` (or None) of strength ``env_strength``.  Its
    integral is a quadrature over ``env_lights`` median-cut regions of the full map (each region
    a direction with its total L·ΔΩ, :func:`core.envmap.median_cut`), or, when ``env_width`` is
    given, over every pixel of the map box-downsampled to ``env_width`` × ``env_width/2``.  On
    grace the default (2048 regions) agrees with a 256 × 128 pixel quadrature to about 70 dB.
    """
    directions, radiance = [], []
    lights = [] if light is None else ([light] if isinstance(light, str) else list(light))
    for name in lights:
        directions.append(sun_direction(name)[None, :])
        radiance.append(np.ones((1, brdf.n_channels)))
    if env is not None:
        if env_width is not None:
            d, w = env.downsample(env_width).quadrature()
        else:
            from .envmap import median_cut
            d, w = median_cut(env, env_lights)
        w = w * float(env_strength)
        if brdf.n_channels == 1:
            w = w @ np.array([[0.2126], [0.7152], [0.0722]])
        directions.append(d)
        radiance.append(w)
    if not directions:
        raise BRDFSlicesError("the preview needs a light (front, left) or an environment map")
    return render_lights(brdf, np.concatenate(directions), np.concatenate(radiance), size, tangent_rotation)


def psnr_mask(size, radius=PSNR_RADIUS):
    """Pixels whose centres lie within ``radius`` of the sphere's centre (issue 4)."""
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    return (c[None, :] ** 2 + c[:, None] ** 2) < radius ** 2


def psnr(image, reference, radius=PSNR_RADIUS):
    """10·log10(max(ref)² / MSE) over the pixels within ``radius`` (issue 4), in dB."""
    image, reference = np.asarray(image, dtype=np.float64), np.asarray(reference, dtype=np.float64)
    if image.shape != reference.shape:
        raise BRDFSlicesError(f"images differ in shape: {image.shape} vs {reference.shape}")
    mask = psnr_mask(reference.shape[0], radius)
    a, r = image[mask], reference[mask]
    mse = float(np.mean((a - r) ** 2))
    peak = float(np.max(r))
    if mse == 0.0:
        return float("inf")
    return 10.0 * np.log10(peak * peak / mse)


def to_srgb8(image, exposure=0.0):
    """Linear float image (H, W, C) to 8-bit sRGB (H, W, 3) for looking at."""
    image = np.asarray(image, dtype=np.float64) * 2.0 ** exposure
    if image.ndim == 2:
        image = image[..., None]
    if image.shape[-1] == 1:
        image = np.repeat(image, 3, axis=-1)
    x = np.clip(image[..., :3], 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def write_png(path, rgb8):
    """Write an 8-bit RGB image (H, W, 3), rows top-down, as PNG (atomic)."""
    import os
    import struct
    import zlib
    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    h, w = rgb8.shape[:2]
    raw = b"".join(b"\x00" + rgb8[row].tobytes() for row in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    path = os.fspath(path)
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)
    return path
