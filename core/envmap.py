"""Environment maps: reading, Blender's orientation, quadrature and median-cut lights.

An :class:`EnvironmentMap` holds a latitude-longitude (equirectangular) float32 RGB image with
rows top-down, oriented exactly like Blender's Environment Texture node (facts §7): a world
direction d maps to u = 0.5 − atan2(d.y, d.x)/(2π), v = 1 − acos(d.z)/π with v = 0 at the
bottom, so the image centre faces +X, u = 0.25 faces +Y and the top row is +Z.

Sources (:func:`load_envmap`): Radiance ``.hdr`` (RGBE, decoded as mantissa·2^(e−136) like
Blender 5.0, facts §7), ``.exr`` (channels R, G, B), Debevec angular light probes (a square
image; the centre faces +Y, image up +Z, image right +X; converted to lat-long), and Blender's
bundled studio-light HDRIs by name (``forest``, ``studio``, ... found in the bpy package
without importing bpy).
"""

import glob
import importlib.util
import os
from dataclasses import dataclass

import numpy as np

from .errors import BRDFSlicesError
from .formats.radiance import read_hdr

__all__ = ["EnvironmentMap", "load_envmap", "studio_light_dir", "studio_light_names",
           "equirect_directions", "equirect_solid_angles", "angular_to_equirect", "median_cut",
           "median_cut_regions"]

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def equirect_directions(height, width):
    """World directions (H, W, 3) of the pixel centres of a lat-long map (rows top-down)."""
    theta = (np.arange(height) + 0.5) * (np.pi / height)
    u = (np.arange(width) + 0.5) / width
    phi = np.pi - 2.0 * np.pi * u  # u = 0.5 − atan2(y, x)/(2π)
    st = np.sin(theta)[:, None]
    return np.stack([st * np.cos(phi)[None, :], st * np.sin(phi)[None, :],
                     np.broadcast_to(np.cos(theta)[:, None], (height, width))], axis=-1)


def equirect_solid_angles(height, width):
    """Solid angle (H,) of one pixel in each row of a lat-long map; they sum to 4π."""
    edges = np.cos(np.arange(height + 1) * (np.pi / height))
    return (edges[:-1] - edges[1:]) * (2.0 * np.pi / width)


@dataclass(eq=False)
class EnvironmentMap:
    """A lat-long environment map, ``pixels`` (H, W, 3) float32 radiance, rows top-down."""

    pixels: np.ndarray
    name: str = "environment"
    source: str = ""

    def __post_init__(self):
        pixels = np.asarray(self.pixels, dtype=np.float32)
        if pixels.ndim != 3 or pixels.shape[2] != 3 or pixels.shape[0] < 1 or pixels.shape[1] < 2:
            raise BRDFSlicesError(f"environment map pixels have shape {pixels.shape}, expected (H, W, 3)",
                                  self.source or None)
        if not np.all(np.isfinite(pixels)):
            raise BRDFSlicesError("environment map holds NaN or infinite pixels", self.source or None)
        self.pixels = pixels

    @property
    def shape(self):
        return self.pixels.shape[:2]

    def lookup(self, directions):
        """Radiance (..., 3) in world ``directions`` (nearest pixel, Blender's orientation)."""
        d = np.asarray(directions, dtype=np.float64)
        h, w = self.shape
        u = 0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2 * np.pi)
        theta = np.arccos(np.clip(d[..., 2] / np.linalg.norm(d, axis=-1), -1.0, 1.0))
        col = np.mod(np.floor(u * w), w).astype(np.intp)
        row = np.clip(np.floor(theta / np.pi * h), 0, h - 1).astype(np.intp)
        return self.pixels[row, col]

    def downsample(self, width):
        """A map of ``width`` × ``width/2`` pixels (solid-angle-weighted box filter; energy kept).

        Returns ``self`` when the map is already that small or smaller.
        """
        h, w = self.shape
        width = int(width)
        if width >= w or w % width or h % (width // 2) or width < 2:
            if width >= w:
                return self
            raise BRDFSlicesError(f"cannot box-downsample a {w} × {h} map to width {width}", self.source or None)
        fy, fx = h // (width // 2), w // width
        weights = equirect_solid_angles(h, w)[:, None, None]
        num = (self.pixels * weights).reshape(h // fy, fy, width, fx, 3).sum(axis=(1, 3))
        den = (np.broadcast_to(weights, (h, w, 1))).reshape(h // fy, fy, width, fx, 1).sum(axis=(1, 3))
        return EnvironmentMap((num / den).astype(np.float32), self.name, self.source)

    def quadrature(self):
        """Pixel-centre directions (N, 3) and weights L·ΔΩ (N, 3) of every pixel."""
        h, w = self.shape
        d = equirect_directions(h, w).reshape(-1, 3)
        weights = (self.pixels.astype(np.float64) * equirect_solid_angles(h, w)[:, None, None]).reshape(-1, 3)
        return d, weights

    def irradiance(self, normal):
        """Irradiance E = ∫ L max(n·ω, 0) dω on a surface with world ``normal`` (RGB)."""
        d, w = self.quadrature()
        return np.clip(d @ np.asarray(normal, dtype=np.float64), 0.0, None) @ w


# --- readers ------------------------------------------------------------------------------------

def _read_exr_rgb(path):
    from .formats.exr import read_exr
    channels, _ = read_exr(path)
    names = {n.split(".")[-1].upper(): n for n in channels}
    if all(c in names for c in "RGB"):
        return np.stack([channels[names[c]] for c in "RGB"], axis=-1)
    if "Y" in names:
        return np.repeat(channels[names["Y"]][..., None], 3, axis=-1)
    raise BRDFSlicesError(f"EXR environment map has no R, G, B (or Y) channels (has {sorted(channels)})", path)


def angular_to_equirect(pixels, width=None):
    """Resample a Debevec angular light probe (square, centre facing +Y) to a lat-long map.

    Angular map: for a direction whose angle from the forward axis (+Y) is γ, the image point
    lies at radius γ/π from the centre (radius 1 = the backward direction), in the direction
    of the direction's (x, z) components (image right = +X, image up = +Z).  Nearest pixel.
    """
    pixels = np.asarray(pixels, dtype=np.float32)
    size = pixels.shape[0]
    width = int(width or 2 * size)
    d = equirect_directions(width // 2, width)
    gamma = np.arccos(np.clip(d[..., 1], -1.0, 1.0))
    s = np.hypot(d[..., 0], d[..., 2])
    r = gamma / np.pi
    ux = np.where(s > 1e-12, d[..., 0] / np.where(s > 1e-12, s, 1.0), 0.0) * r
    uy = np.where(s > 1e-12, d[..., 2] / np.where(s > 1e-12, s, 1.0), 0.0) * r
    col = np.clip(np.floor((ux + 1.0) * 0.5 * size), 0, size - 1).astype(np.intp)
    row = np.clip(np.floor((1.0 - uy) * 0.5 * size), 0, size - 1).astype(np.intp)
    return pixels[row, col]


def _bpy_folder():
    """The folder of the bpy package (Blender's ``scripts/modules/bpy`` or the bpy wheel)."""
    try:
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        return list(spec.submodule_search_locations)[0]
    return os.path.dirname(spec.origin) if spec.origin else None


def studio_light_dir():
    """Blender's bundled world HDRI folder (``<version>/datafiles/studiolights/world``) or None."""
    folder = _bpy_folder()
    if folder is None:
        return None
    here = os.path.abspath(folder)
    for _ in range(5):  # wheel: bpy/5.0/datafiles; Blender: 5.0/scripts/modules/bpy -> 5.0/datafiles
        for candidate in sorted(glob.glob(os.path.join(here, "*", "datafiles", "studiolights", "world"))) + [
                os.path.join(here, "datafiles", "studiolights", "world")]:
            if os.path.isdir(candidate):
                return candidate
        here = os.path.dirname(here)
    return None


def studio_light_names():
    """Names of Blender's bundled world HDRIs (``city``, ``forest``, ...), sorted."""
    folder = studio_light_dir()
    if folder is None:
        return []
    return sorted(os.path.splitext(f)[0] for f in os.listdir(folder) if f.endswith((".exr", ".hdr")))


def load_envmap(source, projection="auto"):
    """An :class:`EnvironmentMap` from a file path or a bundled studio-light name.

    ``projection``: ``"equirect"``, ``"angular"`` or ``"auto"`` (square images are angular
    probes, 2:1 images lat-long; anything else is refused).
    """
    source = os.fspath(source)
    path = source
    if not os.path.exists(source) and os.sep not in source and "." not in source:
        folder = studio_light_dir()
        names = studio_light_names()
        if source not in names:
            where = f" (bundled: {', '.join(names)})" if names else " (no Blender studio lights found)"
            raise BRDFSlicesError(f"no environment map file or bundled studio light named {source!r}{where}")
        path = os.path.join(folder, source + ".exr")
    if not os.path.isfile(path):
        raise BRDFSlicesError("environment map file not found", path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".hdr" or ext == ".pic":
        pixels = read_hdr(path)
    elif ext == ".exr":
        pixels = _read_exr_rgb(path)
    else:
        raise BRDFSlicesError(f"unsupported environment map format {ext!r} (use .hdr or .exr)", path)
    h, w = pixels.shape[:2]
    if projection == "auto":
        projection = "angular" if h == w else "equirect" if w == 2 * h else None
        if projection is None:
            raise BRDFSlicesError(f"environment map of {w} × {h} pixels is neither lat-long (2:1) nor an "
                                  f"angular probe (square); pass the projection explicitly", path)
    if projection == "angular":
        if h != w:
            raise BRDFSlicesError(f"an angular light probe must be square, this one is {w} × {h}", path)
        pixels = angular_to_equirect(pixels)
    elif projection != "equirect":
        raise BRDFSlicesError(f"unknown projection {projection!r} (equirect, angular or auto)", path)
    name = os.path.splitext(os.path.basename(path))[0]
    env = EnvironmentMap(pixels, name=name, source=path)
    return env


# --- median cut (Debevec 2005) -----------------------------------------------------------------

def median_cut_regions(env, n_lights=64):
    """The ``n_lights`` pixel rectangles ``(r0, r1, c0, c1)`` (rows top-down, end exclusive) of
    Debevec's median cut of ``env``, as used by :func:`median_cut`."""
    n_lights = int(n_lights)
    if n_lights < 1:
        raise BRDFSlicesError(f"median cut needs at least one light, got {n_lights}")
    h, w = env.shape
    energy = (env.pixels.astype(np.float64) * equirect_solid_angles(h, w)[:, None, None]) @ LUMINANCE
    sin_theta = np.sin((np.arange(h) + 0.5) * (np.pi / h))

    def split(r0, r1, c0, c1):
        tall = (r1 - r0) >= (c1 - c0) * 2.0 * sin_theta[(r0 + r1) // 2]  # rows span π/h, columns 2π/w
        if (tall and r1 - r0 >= 2) or c1 - c0 < 2:
            k = r0 + _median_index(energy[r0:r1, c0:c1].sum(axis=1))
            return [(r0, k, c0, c1), (k, r1, c0, c1)]
        k = c0 + _median_index(energy[r0:r1, c0:c1].sum(axis=0))
        return [(r0, r1, c0, k), (r0, r1, k, c1)]

    regions = [(0, h, 0, w)]
    while len(regions) < n_lights:
        splittable = [i for i, (r0, r1, c0, c1) in enumerate(regions) if r1 - r0 > 1 or c1 - c0 > 1]
        if not splittable:
            break
        budget = n_lights - len(regions)
        if len(splittable) > budget:
            splittable.sort(key=lambda i: -energy[regions[i][0]:regions[i][1], regions[i][2]:regions[i][3]].sum())
        chosen = set(splittable[:budget])
        regions = [part for i, r in enumerate(regions) for part in (split(*r) if i in chosen else [r])]
    return regions


def median_cut(env, n_lights=64):
    """Split the map into ``n_lights`` regions of about equal energy (Debevec's median cut).

    The energy of a pixel is its luminance times its solid angle; level by level every region
    is cut across its longer side (longitude measured on the sphere, × sin θ) at the energy
    median; when a full level would overshoot ``n_lights`` (or a region is one pixel), the most
    energetic regions are cut first (:func:`median_cut_regions`).  Returns ``(directions (K, 3),
    colours (K, 3))`` with K = ``n_lights`` (fewer only if the map has fewer pixels): each
    region's energy-weighted mean direction (normalised) and its total L·ΔΩ, so
    Σ f(ωk) colour_k cos θk approximates the integral.
    """
    regions = median_cut_regions(env, n_lights)
    h, w = env.shape
    d = equirect_directions(h, w)
    weights = env.pixels.astype(np.float64) * equirect_solid_angles(h, w)[:, None, None]
    energy = weights @ LUMINANCE
    directions, colours = [], []
    for r0, r1, c0, c1 in regions:
        e = energy[r0:r1, c0:c1]
        dd = d[r0:r1, c0:c1].reshape(-1, 3)
        v = (e.reshape(-1, 1) * dd).sum(axis=0) if e.sum() > 0 else dd.sum(axis=0)
        norm = np.linalg.norm(v)
        v = v / norm if norm > 0 else dd[len(dd) // 2]
        directions.append(v)
        colours.append(weights[r0:r1, c0:c1].reshape(-1, 3).sum(axis=0))
    return np.array(directions), np.array(colours)


def _median_index(profile):
    """Cut index in 1..len-1 splitting ``profile`` into two halves of nearly equal sum."""
    c = np.cumsum(profile)
    if c[-1] <= 0:
        return len(profile) // 2
    k = int(np.searchsorted(c, 0.5 * c[-1])) + 1
    return min(max(k, 1), len(profile) - 1)
