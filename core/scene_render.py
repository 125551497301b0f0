"""The exact direct-lighting reference of a test scene (issue 11): a plane under an occluding ball.

Scene (Blender world axes, metres): a square plane z = 0 of half-size ``plane_half`` with
normal +Z and tangent +X (rotated about +Z by ``tangent_rotation``), bitangent n × t; a ball
of radius ``sphere_radius`` at ``sphere_center`` (Lambertian, albedo ``sphere_albedo``); a hard
sun (irradiance ``sun_irradiance`` W/m² on a surface facing it, facts §7), a point light of
radius 0 (intensity ``point_intensity`` W/sr, so E = I cos θ / d²) and an environment map
(Blender's Environment Texture orientation with Closest interpolation: piecewise constant per
texel, :mod:`core.envmap`) of strength ``env_strength``.  A pinhole camera at
``camera_position`` looks at ``camera_target`` (image up toward +Z), focal length ``lens`` mm
on a ``sensor`` mm wide sensor fitted horizontally, square pixels; each pixel is its centre ray.

Pixel value (direct lighting only, as Cycles with 0 bounces):
    L = Σ_lights f(ωi, ωv) E_light cos θi V + Σ_env-directions f(ωi, ωv) L_env ΔΩ cos θi V
with V the visibility (the ball shadows the plane; the plane shadows the ball), f read with
the interpolation of :mod:`core.lut` (the shaders' interpolation), or ρ/π for a Lambertian.
The environment integral is a quadrature over every texel of the map split into S × S cells of
equal solid angle (``env_subdivision`` S, each its own visibility test), so it converges to the
exact integral as S grows: only the cells that straddle the ball's outline are in error.
Camera rays that miss the plane and the ball see the environment (nearest texel).

Images are float32 (H, W, C), rows top-down.  Pure numpy.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from .brdf import UTIA_GRID, TabulatedBRDF
from .envmap import EnvironmentMap, equirect_solid_angles
from .errors import BRDFSlicesError
from .render import collapsed_lookup, view_collapsed

__all__ = ["TestScene", "lambertian", "camera_frame", "camera_rays", "environment_cells", "render_scene",
           "shadow_centre"]


@dataclass(frozen=True)
class TestScene:
    """The test scene's geometry and lights (module docstring); frozen, ``replace()`` to vary it."""

    size: int = 64
    plane_half: float = 3.0
    sphere_center: tuple = (0.25, 0.1, 0.75)
    sphere_radius: float = 0.5
    sphere_albedo: tuple = (0.5, 0.5, 0.5)
    sun_direction: tuple = (-0.45, 0.55, 0.70)
    sun_irradiance: tuple = (3.0, 2.9, 2.7)
    point_position: tuple = (-1.0, -0.6, 1.6)
    point_intensity: tuple = (8.0, 6.8, 5.2)
    env: EnvironmentMap = field(default=None, compare=False)
    env_strength: float = 0.3
    env_subdivision: int = 2
    camera_position: tuple = (0.0, -4.6, 3.4)
    camera_target: tuple = (0.0, 0.1, 0.35)
    lens: float = 40.0
    sensor: float = 36.0
    tangent_rotation: float = 0.0

    def sun(self):
        """Unit direction toward the sun."""
        d = np.asarray(self.sun_direction, dtype=np.float64)
        return d / np.linalg.norm(d)

    def with_env(self, env, strength=1.0):
        return replace(self, env=env, env_strength=float(strength))


def lambertian(albedo, grid=UTIA_GRID, name="lambertian"):
    """A constant table ρ/π (RGB ``albedo``): a Lambertian reflector as a TabulatedBRDF."""
    albedo = np.asarray(albedo, dtype=np.float64).reshape(-1)
    if albedo.size != 3 or np.any(albedo < 0) or np.any(albedo > 1):
        raise BRDFSlicesError(f"a Lambertian albedo is three values in 0..1, got {albedo.tolist()}")
    values = np.broadcast_to(albedo / np.pi, grid.shape + (3,)).copy()
    return TabulatedBRDF(grid, values, name=name)


def camera_frame(scene):
    """``(right, up, forward)`` world unit vectors of the camera (Blender: local X, Y, −Z)."""
    pos = np.asarray(scene.camera_position, dtype=np.float64)
    forward = np.asarray(scene.camera_target, dtype=np.float64) - pos
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        raise BRDFSlicesError("the test camera must not look straight up or down")
    right /= np.linalg.norm(right)
    return right, np.cross(right, forward), forward


def camera_rays(scene):
    """Unit ray directions (size, size, 3) through the pixel centres, rows top-down."""
    size = int(scene.size)
    if size < 1:
        raise BRDFSlicesError(f"image size must be positive, got {size}")
    right, up, forward = camera_frame(scene)
    c = ((np.arange(size) + 0.5) / size - 0.5) * (scene.sensor / scene.lens)
    d = forward + c[None, :, None] * right + (-c)[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _sphere_hit(origins, directions, center, radius):
    """Distance along unit ``directions`` to the ball's near side (inf for a miss or behind)."""
    oc = np.asarray(center) - origins
    tca = np.einsum("...k,...k->...", oc, directions)
    d2 = np.einsum("...k,...k->...", oc, oc) - tca * tca
    inside = radius * radius - d2
    t = tca - np.sqrt(np.clip(inside, 0.0, None))
    return np.where((inside > 0) & (t > 1e-9), t, np.inf)


def _plane_hit(origins, directions, half):
    """Distance along ``directions`` to the square plane z = 0 (inf for a miss)."""
    dz = directions[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dz < 0, -origins[..., 2] / dz, np.inf)
    p = origins + np.where(np.isfinite(t), t, 0.0)[..., None] * directions
    inside = (np.abs(p[..., 0]) <= half) & (np.abs(p[..., 1]) <= half) & (t > 1e-9)
    return np.where(inside, t, np.inf)


def environment_cells(env, subdivision=2, strength=1.0):
    """Directions (N, 3) and weights L·ΔΩ (N, 3) of every texel split into S × S cells of equal
    solid angle (uniform in cos θ and longitude), the texel's radiance in each (Closest)."""
    s = int(subdivision)
    if s < 1:
        raise BRDFSlicesError(f"the environment subdivision must be at least 1, got {s}")
    h, w = env.shape
    edges = np.cos(np.arange(h + 1) * (np.pi / h))
    k = (np.arange(s) + 0.5) / s
    cos_t = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * k[None, :]).reshape(-1)  # (h·s,)
    u = ((np.arange(w)[:, None] + k[None, :]) / w).reshape(-1)  # (w·s,)
    phi = np.pi - 2.0 * np.pi * u
    sin_t = np.sqrt(np.clip(1.0 - cos_t * cos_t, 0.0, None))
    d = np.stack([sin_t[:, None] * np.cos(phi)[None, :], sin_t[:, None] * np.sin(phi)[None, :],
                  np.broadcast_to(cos_t[:, None], (h * s, w * s))], axis=-1)
    texel = np.repeat(np.repeat(env.pixels.astype(np.float64), s, axis=0), s, axis=1)
    omega = np.repeat(equirect_solid_angles(h, w), s) / (s * s)
    weights = texel * omega[:, None, None] * float(strength)
    return d.reshape(-1, 3), weights.reshape(-1, 3)


def shadow_centre(scene, light="sun"):
    """Where the ball's centre projects onto the plane from the sun (or the point light)."""
    c = np.asarray(scene.sphere_center, dtype=np.float64)
    if light == "sun":
        d = scene.sun()
    elif light == "point":
        d = np.asarray(scene.point_position, dtype=np.float64) - c
    else:
        raise BRDFSlicesError(f"unknown light {light!r} (expected sun or point)")
    return c - d * (c[2] / d[2])


def _lights_at(scene, points, normals, occluder, env_dirs, env_weights):
    """Per point: directions (P, J, 3) to the lights, their E (P, J, 3) and visibility (P, J)."""
    n_pts = points.shape[0]
    dirs, power, dist = [], [], []
    sun = scene.sun()
    dirs.append(np.broadcast_to(sun, (n_pts, 3)))
    power.append(np.broadcast_to(np.asarray(scene.sun_irradiance, dtype=np.float64), (n_pts, 3)))
    dist.append(np.full(n_pts, np.inf))
    to_point = np.asarray(scene.point_position, dtype=np.float64) - points
    d = np.linalg.norm(to_point, axis=-1)
    dirs.append(to_point / d[:, None])
    power.append(np.asarray(scene.point_intensity, dtype=np.float64)[None, :] / (d * d)[:, None])
    dist.append(d)
    dirs = np.stack(dirs, axis=1)
    power = np.stack(power, axis=1)
    dist = np.stack(dist, axis=1)
    if env_dirs is not None:
        dirs = np.concatenate([dirs, np.broadcast_to(env_dirs, (n_pts,) + env_dirs.shape)], axis=1)
        power = np.concatenate([power, np.broadcast_to(env_weights, (n_pts,) + env_weights.shape)], axis=1)
        dist = np.concatenate([dist, np.full((n_pts, env_dirs.shape[0]), np.inf)], axis=1)
    cos = np.einsum("pk,pjk->pj", normals, dirs)
    visible = (cos > 0) & (occluder(points[:, None, :], dirs) >= dist)
    return dirs, power, cos, visible


def _shade_plane(brdf, scene, points, view, env_dirs, env_weights, chunk):
    """Reflected radiance (P, C) of plane points seen along ``view`` (toward the camera)."""
    r = np.radians(float(scene.tangent_rotation))
    n = np.array([0.0, 0.0, 1.0])
    t = np.array([np.cos(r), np.sin(r), 0.0])
    b = np.cross(n, t)
    theta_v = np.arccos(np.clip(view @ n, -1.0, 1.0))
    phi_v = np.arctan2(view @ b, view @ t)
    center, radius = np.asarray(scene.sphere_center, dtype=np.float64), float(scene.sphere_radius)
    n_dirs = 2 + (0 if env_dirs is None else env_dirs.shape[0])
    out = np.zeros((points.shape[0], brdf.n_channels))
    step = max(1, chunk // n_dirs)
    for lo in range(0, points.shape[0], step):
        sl = slice(lo, lo + step)
        pts = points[sl]
        dirs, power, cos, visible = _lights_at(scene, pts, np.broadcast_to(n, pts.shape),
                                               lambda o, d: _sphere_hit(o, d, center, radius), env_dirs,
                                               env_weights)
        table = view_collapsed(brdf, theta_v[sl], phi_v[sl])
        theta_i = np.arccos(np.clip(cos, -1.0, 1.0)).astype(np.float32)
        phi_i = np.arctan2(dirs @ b, dirs @ t).astype(np.float32)
        f = collapsed_lookup(table, theta_i, phi_i, brdf.grid)
        weight = np.where(visible, cos, 0.0)[..., None] * power
        out[sl] = np.sum(f * weight.astype(np.float32), axis=1, dtype=np.float64)
    return out


def _shade_sphere(scene, points, env_dirs, env_weights):
    """Radiance (P, 3) of the Lambertian ball at surface ``points`` (the plane shadows it)."""
    center = np.asarray(scene.sphere_center, dtype=np.float64)
    normals = (points - center) / float(scene.sphere_radius)
    out = np.zeros((points.shape[0], 3))
    n_dirs = 2 + (0 if env_dirs is None else env_dirs.shape[0])
    step = max(1, (1 << 20) // n_dirs)
    lift = normals * 1e-6
    for lo in range(0, points.shape[0], step):
        sl = slice(lo, lo + step)
        _, power, cos, visible = _lights_at(scene, points[sl] + lift[sl], normals[sl],
                                            lambda o, d: _plane_hit(o, d, scene.plane_half), env_dirs,
                                            env_weights)
        out[sl] = np.sum(np.where(visible, cos, 0.0)[..., None] * power, axis=1)
    return out * (np.asarray(scene.sphere_albedo, dtype=np.float64) / np.pi)


def render_scene(brdf, scene=TestScene(), chunk=1 << 20):
    """Render the test scene with the plane's BRDF ``brdf`` (a TabulatedBRDF; :func:`lambertian`).

    Returns ``(image, masks)``: float32 (size, size, 3) and a dict of (size, size) bool masks
    ``plane``, ``sphere`` and ``background`` (which surface each pixel centre sees).
    """
    if brdf.n_channels != 3:
        raise BRDFSlicesError(f"the test scene renders RGB BRDFs, got {brdf.n_channels} channel(s)")
    size = int(scene.size)
    rays = camera_rays(scene).reshape(-1, 3)
    origin = np.broadcast_to(np.asarray(scene.camera_position, dtype=np.float64), rays.shape)
    t_plane = _plane_hit(origin, rays, scene.plane_half)
    t_sphere = _sphere_hit(origin, rays, scene.sphere_center, scene.sphere_radius)
    sphere = np.isfinite(t_sphere) & (t_sphere < t_plane)
    plane = np.isfinite(t_plane) & ~sphere
    background = ~(plane | sphere)
    env_dirs = env_weights = None
    if scene.env is not None:
        env_dirs, env_weights = environment_cells(scene.env, scene.env_subdivision, scene.env_strength)
        keep = np.any(env_weights > 0, axis=1)
        env_dirs, env_weights = env_dirs[keep], env_weights[keep]
    image = np.zeros((size * size, 3))
    if np.any(plane):
        up = env_dirs[:, 2] > 0 if env_dirs is not None else None
        pts = origin[plane] + t_plane[plane][:, None] * rays[plane]
        view = -rays[plane]
        image[plane] = _shade_plane(brdf, scene, pts, view, None if up is None else env_dirs[up],
                                    None if up is None else env_weights[up], chunk)
    if np.any(sphere):
        pts = origin[sphere] + t_sphere[sphere][:, None] * rays[sphere]
        image[sphere] = _shade_sphere(scene, pts, env_dirs, env_weights)
    if scene.env is not None and np.any(background):
        image[background] = scene.env.lookup(rays[background]) * float(scene.env_strength)
    masks = {"plane": plane.reshape(size, size), "sphere": sphere.reshape(size, size),
             "background": background.reshape(size, size)}
    return image.reshape(size, size, 3).astype(np.float32), masks
