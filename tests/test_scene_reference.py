"""The exact direct-lighting reference of the test scene (core/scene_render.py): analytic checks."""

from dataclasses import replace

import numpy as np
import pytest

from brdf_slices.core import lut, scene_render as sr
from brdf_slices.core.envmap import EnvironmentMap
from brdf_slices.core.errors import BRDFSlicesError

from test_lut import ward_table

RHO = (0.8, 0.5, 0.2)
BLACK = (0.0, 0.0, 0.0)


def sun_only(**kw):
    return sr.TestScene(size=kw.pop("size", 24), point_intensity=BLACK, **kw)


def plane_points(scene):
    """Plane points of the pixel centres (independent of the renderer's hit code)."""
    rays = sr.camera_rays(scene)
    o = np.asarray(scene.camera_position)
    t = -o[2] / rays[..., 2]
    return o + t[..., None] * rays


def pixel_of(scene, point):
    """(row, column) of the pixel whose centre ray passes nearest to ``point``."""
    rays = sr.camera_rays(scene)
    d = np.asarray(point) - np.asarray(scene.camera_position)
    d /= np.linalg.norm(d)
    return np.unravel_index(np.argmax(rays @ d), rays.shape[:2])


def test_lambertian_plane_under_a_sun_is_e_rho_over_pi():
    scene = sun_only()
    image, masks = sr.render_scene(sr.lambertian(RHO), scene)
    lit = masks["plane"] & (image[..., 0] > 0)
    expected = np.asarray(scene.sun_irradiance) * scene.sun()[2] * np.asarray(RHO) / np.pi
    np.testing.assert_allclose(image[lit], np.broadcast_to(expected, image[lit].shape), rtol=1e-6)
    assert lit.sum() > 0.8 * masks["plane"].sum()


def test_point_light_inverse_square():
    scene = sr.TestScene(size=16, sun_irradiance=BLACK, sphere_center=(0.0, 0.0, -5.0))  # ball out of the way
    image, masks = sr.render_scene(sr.lambertian(RHO), scene)
    p = plane_points(scene)
    to_light = np.asarray(scene.point_position) - p
    d2 = np.sum(to_light ** 2, axis=-1)
    cos = to_light[..., 2] / np.sqrt(d2)
    expected = (cos / d2)[..., None] * np.asarray(scene.point_intensity) * np.asarray(RHO) / np.pi
    plane = masks["plane"]
    assert plane.sum() > 100
    np.testing.assert_allclose(image[plane], expected[plane], rtol=1e-5)


def test_constant_environment_gives_rho_l_and_the_ball_takes_some():
    env = EnvironmentMap(np.full((16, 32, 3), 0.7, dtype=np.float32), name="grey")
    dark = dict(sun_irradiance=BLACK, point_intensity=BLACK)
    far = sr.TestScene(size=16, sphere_center=(0.0, 0.0, -5.0), **dark).with_env(env, 2.0)
    image, masks = sr.render_scene(sr.lambertian(RHO), far)
    expected = 2.0 * 0.7 * np.asarray(RHO)  # E = π L, f = ρ/π (the cells are exact in cos θ)
    np.testing.assert_allclose(image[masks["plane"]], np.broadcast_to(expected, image[masks["plane"]].shape),
                               rtol=1e-6)
    np.testing.assert_allclose(image[masks["background"]], 1.4, rtol=1e-6)
    near = sr.TestScene(size=16, env_subdivision=4, **dark).with_env(env, 2.0)
    shaded, masks = sr.render_scene(sr.lambertian(RHO), near)
    # the ball hides a cap of half-angle α at polar angle β: E = π L (1 − sin²α cos β)
    oc = np.asarray(near.sphere_center) - plane_points(near)
    dist = np.linalg.norm(oc, axis=-1)
    factor = 1.0 - (near.sphere_radius / dist) ** 2 * (oc[..., 2] / dist)
    plane = masks["plane"]
    np.testing.assert_allclose(shaded[plane], expected * factor[plane][:, None], rtol=0.01)
    assert factor[plane].min() < 0.9


def test_sun_shadow_falls_where_the_ball_projects():
    scene = sun_only(size=48)
    image, masks = sr.render_scene(sr.lambertian(RHO), scene)
    centre = sr.shadow_centre(scene)
    row, col = pixel_of(scene, centre)
    assert masks["plane"][row, col] and np.all(image[row, col] == 0)
    # a plane point one ball radius beyond the shadow's outline (along the sun's horizontal) is lit
    away = centre + 2.5 * scene.sphere_radius * np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    assert image[pixel_of(scene, away)][0] > 0
    # the shadowed pixels are those whose ray to the sun meets the ball
    p = plane_points(scene)
    oc = np.asarray(scene.sphere_center) - p
    tca = oc @ scene.sun()
    inside = (np.sum(oc * oc, axis=-1) - tca ** 2 < scene.sphere_radius ** 2) & (tca > 0)
    dark = masks["plane"] & (image[..., 0] == 0)
    assert np.array_equal(dark, masks["plane"] & inside) and dark.sum() > 10


def test_tabulated_plane_matches_lut_evaluate():
    brdf = ward_table()
    scene = sun_only(size=12, tangent_rotation=30.0, sphere_center=(0.0, 0.0, -5.0))
    image, masks = sr.render_scene(brdf, scene)
    p = plane_points(scene)
    view = np.asarray(scene.camera_position) - p
    view /= np.linalg.norm(view, axis=-1, keepdims=True)
    r = np.radians(30.0)
    t, b = np.array([np.cos(r), np.sin(r), 0.0]), np.array([-np.sin(r), np.cos(r), 0.0])
    s = scene.sun()
    f = lut.evaluate(brdf, np.arccos(s[2]), np.arctan2(s @ b, s @ t), np.arccos(view[..., 2]),
                     np.arctan2(view @ b, view @ t))
    expected = f * (np.asarray(scene.sun_irradiance) * s[2])
    plane = masks["plane"]
    np.testing.assert_allclose(image[plane], expected[plane], rtol=2e-4)


def test_environment_subdivision_converges_at_the_shadow_edge():
    env = EnvironmentMap(np.linspace(0.1, 2.0, 8 * 16 * 3).reshape(8, 16, 3).astype(np.float32), name="ramp")
    base = sr.TestScene(size=20, sun_irradiance=BLACK, point_intensity=BLACK).with_env(env)
    images = {s: sr.render_scene(sr.lambertian(RHO), replace(base, env_subdivision=s))[0] for s in (2, 4, 8)}
    err = {s: np.abs(images[s] - images[8]).max() for s in (2, 4)}
    assert err[4] < 0.6 * err[2] and err[4] < 0.02 * images[8].max()


def test_the_ball_is_lambertian_and_shadowed_by_the_plane():
    scene = sun_only(size=48, sun_direction=(0.0, 0.0, 1.0))
    image, masks = sr.render_scene(sr.lambertian(RHO), scene)
    top = pixel_of(scene, np.asarray(scene.sphere_center) + [0.0, 0.0, scene.sphere_radius * 0.999])
    assert masks["sphere"][top]
    assert image[top][0] == pytest.approx(scene.sun_irradiance[0] * 0.5 / np.pi, rel=0.02)
    low = sr.TestScene(size=48, sun_irradiance=BLACK, point_position=(0.25, 0.1, -0.5), point_intensity=(5, 5, 5))
    image, masks = sr.render_scene(sr.lambertian(RHO), low)  # a light under the plane reaches nothing
    assert not np.any(image[masks["sphere"]] > 0) and not np.any(image[masks["plane"]] > 0)


def test_bad_input_is_refused():
    with pytest.raises(BRDFSlicesError, match="albedo"):
        sr.lambertian((1.5, 0.0, 0.0))
    with pytest.raises(BRDFSlicesError, match="straight"):
        sr.render_scene(sr.lambertian(RHO), sr.TestScene(size=4, camera_position=(0, 0, 5), camera_target=(0, 0, 0)))
    with pytest.raises(BRDFSlicesError, match="subdivision"):
        env = EnvironmentMap(np.ones((4, 8, 3), dtype=np.float32))
        sr.render_scene(sr.lambertian(RHO), sr.TestScene(size=4, env_subdivision=0).with_env(env))


def test_world_pool_draws_every_cell_and_by_energy():
    """The world pool both shaders draw from (shading.nodes.world_pool, pure numpy): every cell
    has an entry, the extra entries follow energy, p = count/(N ΔΩ) is a density (Σ p ΔΩ = 1),
    so the weight L/(M p) of M stratified draws is unbiased; the image layout keeps the order."""
    from brdf_slices.core.envmap import LUMINANCE, equirect_solid_angles
    from brdf_slices.shading.nodes import pool_layout, world_pool
    rng = np.random.default_rng(5)
    pixels = (rng.random((16, 32, 3)) ** 4).astype(np.float32)
    pixels[3, 7] = 40.0  # a small bright source
    env = EnvironmentMap(pixels, name="pool test")
    table, density = world_pool(env)
    omega = equirect_solid_angles(16, 32)
    assert len(table) == 4 * 16 * 32 and density.shape == (16, 32)
    assert float((density * omega[:, None]).sum()) == pytest.approx(1.0, rel=1e-9)
    cells = {(round(float(u0) * 32), round(float(np.arccos(z1)) / np.pi * 16)) for u0, _, _, z1 in table}
    assert len(cells) == 16 * 32  # every cell drawn at least once
    energy = (pixels.astype(np.float64) @ LUMINANCE) * omega[:, None]
    counts = density * omega[:, None] * len(table)
    np.testing.assert_allclose(counts, np.rint(counts), atol=1e-6)
    assert counts[3, 7] == pytest.approx(1 + 3 * 16 * 32 * energy[3, 7] / energy.sum(), abs=1.0)
    rows = pool_layout(table)
    assert rows.shape == (len(table) // 512 + (len(table) % 512 > 0), 512, 4)
    np.testing.assert_array_equal(rows.reshape(-1, 4)[:len(table)], table)
