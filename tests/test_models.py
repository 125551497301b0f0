"""Analytic BRDF models (core/models.py): reciprocity, energy, isotropic limit, known values."""

import math
import time

import numpy as np
import pytest

from brdf_slices.core import models
from brdf_slices.core.brdf import UTIA_GRID, Grid, to_cartesian
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.core.models import (GGX, AshikhminShirley, DiffractionGrating, Fabric, Fibre, KajiyaKay, Lafortune,
                                     LaminatedCloth, LayeredPaint, MicrocylinderCloth, MicroflakeVolume, PoulinFournier,
                                     Principled, RetroReflector, Sheen, ThinFilmGGX, Velvet, Ward, WovenCloth)

DEMO = models.demo_materials()
FAMILIES = models.generality_families()
FRESH = {f: FAMILIES[f] for f in ("microflake", "thinfilm")}   # round seven's families
EIGHTH = models._round_eight_families()   # round eight's, released into generality_families
ALL = dict(DEMO, demo_fabric=models.demo_fabric(), ward_default=Ward(), as_default=AshikhminShirley(),
           fabric_default=Fabric(), fibre_default=Fibre(), retro_default=RetroReflector(), paint_default=LayeredPaint(),
           woven_default=WovenCloth(), velvet_default=Velvet(), ggx_default=GGX(), kajiya_default=KajiyaKay(),
           lafortune_default=Lafortune(), principled_default=Principled(), sheen_default=Sheen(),
           microcylinder_default=MicrocylinderCloth(), poulin_fournier_default=PoulinFournier(),
           microflake_default=MicroflakeVolume(), thin_film_default=ThinFilmGGX(),
           grating_default=DiffractionGrating(), laminated_default=LaminatedCloth(),
           **{name: m for family in FAMILIES.values() for name, m in family.items()})


def random_directions(rng, n, max_theta_deg=89.0):
    theta = np.radians(rng.uniform(0, max_theta_deg, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return to_cartesian(theta, phi)


def rotate_z(w, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.stack([c * w[..., 0] - s * w[..., 1], s * w[..., 0] + c * w[..., 1], w[..., 2]], axis=-1)


@pytest.mark.parametrize("name", sorted(ALL))
def test_reciprocity(name):
    rng = np.random.default_rng(1)
    wi, wv = random_directions(rng, 5000), random_directions(rng, 5000)
    f, g = ALL[name].evaluate(wi, wv), ALL[name].evaluate(wv, wi)
    assert f.shape == (5000, 3)
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    assert np.max(np.abs(f - g) / np.maximum(1.0, np.abs(f))) <= 1e-12


@pytest.mark.parametrize("name", sorted(ALL))
def test_zero_at_and_below_horizon(name):
    rng = np.random.default_rng(2)
    up = random_directions(rng, 200)
    down = up * np.array([1, 1, -1])
    flat = np.concatenate([up[:, :2] / np.linalg.norm(up[:, :2], axis=1, keepdims=True), np.zeros((200, 1))], 1)
    model = ALL[name]
    for a, b in ((up, down), (down, up), (down, down), (up, flat), (flat, up)):
        assert np.all(model.evaluate(a, b) == 0)


# incidence directions of the energy tests: θ 0°, 30°, 60°, 75°, 85° at φ 0 and 1.1 rad
ENERGY_DIRECTIONS = to_cartesian(np.radians([0, 30, 60, 75, 85])[:, None], np.array([0.0, 1.1])[None, :]).reshape(-1, 3)
COARSE, FINE = (48, 96), (192, 384)  # quadrature points (θh, φh)


def albedo_within_bound(model, directions):
    """Albedo at ``directions`` ≤ 1: first with COARSE quadrature (within 0.4 % of 128 × 256 points on
    every material here); where that leaves less than 5 % margin, again with FINE."""
    albedo = models.directional_albedo(model, directions, *COARSE)
    tight = np.any(albedo > 0.95, axis=-1)
    if np.any(tight):
        albedo[tight] = models.directional_albedo(model, directions[tight], *FINE)
    assert np.all(albedo <= 1.0 + 1e-3), albedo.max()
    return albedo


@pytest.mark.parametrize("name", sorted(ALL))
def test_energy_bound(name):
    assert np.all(albedo_within_bound(ALL[name], ENERGY_DIRECTIONS) > 0)


def test_albedo_vectorised_over_directions():
    model = FAMILIES["woven"]["woven_silk_charmeuse_55"]
    many = models.directional_albedo(model, ENERGY_DIRECTIONS[:3].reshape(3, 1, 3), *COARSE)
    assert many.shape == (3, 1, 3)
    for k in range(3):
        np.testing.assert_allclose(many[k, 0], models.directional_albedo(model, ENERGY_DIRECTIONS[k], *COARSE),
                                   rtol=1e-12)


@pytest.mark.parametrize("model", [
    Ward(rho_d=0.0, rho_s=1.0, alpha_x=0.5, alpha_y=0.5),
    Ward(rho_d=0.0, rho_s=1.0, alpha_x=1.0, alpha_y=0.05, rotation=33),
    Ward(rho_d=0.5, rho_s=0.5, alpha_x=0.3, alpha_y=0.1),
    AshikhminShirley(rd=0.0, rs=1.0, nu=1, nv=100),
    AshikhminShirley(rd=1.0, rs=0.0, nu=10, nv=10),
    AshikhminShirley(rd=1.0, rs=0.5, nu=10, nv=1000),
    Fabric(rho_d=0, rho_warp=1, rho_weft=0, rho_sheen=0, width_warp=2.0, falloff=100.0),
    Fabric(rho_d=0, rho_warp=0.5, rho_weft=0.5, rho_sheen=0, width_warp=0.03, width_weft=0.05, falloff=100.0),
    Fabric(rho_d=0, rho_warp=0, rho_weft=0, rho_sheen=1, sheen_exponent=0.01),
    Fibre(rho_d=0, rho_r=1, rho_tt=0, rho_trt=0, shift=0, width=40),
    Fibre(rho_d=0, rho_r=0, rho_tt=1, rho_trt=0, shift=-10, width=2, tt_width=5, weft_fraction=0.5),
    Fibre(rho_d=0, rho_r=0, rho_tt=0, rho_trt=1, shift=-10, width=30, rotation=40),
    RetroReflector(rho_d=0, rho_retro=1, rho_coat=0, width_u=0.05, width_v=0.05),
    RetroReflector(rho_d=0, rho_retro=1, rho_coat=0, width_u=1.0, width_v=0.3, rotation=20),
    RetroReflector(rho_d=0, rho_retro=0, rho_coat=1, coat_roughness=0.05),
    LayeredPaint(rho_d=0, rho_base=1, rho_coat=0, alpha_x=0.5, alpha_y=0.5, ior=1.0),
    LayeredPaint(rho_d=0, rho_base=1, rho_coat=0, alpha_x=0.02, alpha_y=0.4, ior=2.0, rotation=50),
    LayeredPaint(rho_d=0.5, rho_base=0, rho_coat=0.5, coat_roughness=0.02),
    WovenCloth(rho_d=0, rho_warp=1, rho_weft=0, width_warp=0.03, bend_warp=60, twist_warp=30),
    WovenCloth(rho_d=0, rho_warp=0.5, rho_weft=0.5, width_warp=1.5, width_weft=0.05, bend_warp=0, bend_weft=90),
    Velvet(rho_d=0, rho_sheen=1, sheen_exponent=0.2, pile_tilt=0),
    Velvet(rho_d=0, rho_sheen=1, sheen_exponent=20, pile_tilt=80, rotation=30),
    GGX(rho_d=0, rho_s=1, f0=1, alpha_x=0.03, alpha_y=0.03),
    GGX(rho_d=0, rho_s=1, f0=1, alpha_x=0.02, alpha_y=1.0, rotation=40),
    GGX(rho_d=0.5, rho_s=0.5, f0=0.0, alpha_x=2.0, alpha_y=0.5),
    KajiyaKay(rho_d=0, rho_primary=1, rho_secondary=0, exponent_primary=0.3, shift_primary=0),
    KajiyaKay(rho_d=0, rho_primary=0.5, rho_secondary=0.5, exponent_primary=1000, shift_primary=-60,
              exponent_secondary=2, shift_secondary=80, rotation=25),
    Lafortune(rho_d=0, rho_1=1, c_1=(-1, -1, 1), exponent_1=0.2),
    Lafortune(rho_d=0, rho_1=0.5, c_1=(-3, 0.1, 0.2), exponent_1=1, rho_2=0.5, c_2=(1, 1, 1), exponent_2=0.5),
    Lafortune(rho_d=0, rho_1=1, c_1=(-1, -0.05, 1), exponent_1=500, rotation=70),
    Principled(base_color=0.5, roughness=1.0, anisotropic=1.0, sheen=1.0, sheen_tint=0.0),
    Principled(base_color=1.0, metallic=1.0, roughness=0.15, anisotropic=1.0, rotation=60),
    Principled(base_color=0.4, specular=1.0, roughness=0.6, clearcoat=1.0, clearcoat_gloss=1.0),
    Sheen(rho_d=0, rho_sheen=1 / models._sheen_albedo(1.0), sheen_roughness=1.0, rho_s=0),
    Sheen(rho_d=0, rho_sheen=0.7, sheen_roughness=0.1, rho_s=0.05),
    Sheen(rho_d=0, rho_sheen=0, rho_s=1, f0=1, alpha_x=0.02, alpha_y=1.0, rotation=20),
    MicrocylinderCloth(albedo_1=1, albedo_2=1, isotropic=0, ior=1.0, rotation=35),
    MicrocylinderCloth(albedo_1=0, albedo_2=0, ior=3.0, width_surface=1.0, offsets_1=(-90, 0, 90), offsets_2=(60,)),
    PoulinFournier(rho_d=0, rho_s=1, exponent=1, height=1, spacing=2),
    PoulinFournier(rho_d=1, rho_s=0, height=0.5, spacing=1.8, rotation=30, quadrature=6),  # a smooth integrand
    PoulinFournier(rho_d=0, rho_s=1, exponent=3, shape="grooves", height=0.2, spacing=1.2, rotation=60),
    MicroflakeVolume(albedo=1, rho_multiple=0, rho_base=1, optical_depth=0.01, roughness=1.0),
    MicroflakeVolume(albedo=1, rho_multiple=0, rho_base=0, optical_depth=50, roughness=0.02, fibre_tilt=90),
    MicroflakeVolume(albedo=1, rho_multiple=0.6, rho_base=1, optical_depth=0.5, roughness=0.05, fibre_tilt=90),
    ThinFilmGGX(rho_d=0, rho_s=1, film_thickness=0, base_ior=0.05, base_k=20, alpha_x=0.03, alpha_y=0.03),
    ThinFilmGGX(rho_d=0, rho_s=1, film_ior=2.4, film_thickness=400, base_ior=0.2, base_k=4, alpha_x=0.02,
                alpha_y=1.0, rotation=40),
], ids=repr)
def test_energy_bound_extreme_parameters(model):
    albedo_within_bound(model, to_cartesian(np.radians([0, 45, 75, 89]), 0.4))


def test_albedo_quadrature_known_values():
    lambert = Ward(rho_d=(1.0, 0.5, 0.25), rho_s=0.0)
    albedo = models.directional_albedo(lambert, to_cartesian(np.radians([0, 40, 80]), 0.3), 128, 256)
    np.testing.assert_allclose(albedo, np.tile((1.0, 0.5, 0.25), (3, 1)), rtol=2e-4)  # horizon cut-off: 1.2e-4
    # a very sharp bounded Ward lobe at normal incidence reflects (almost) all of ρs
    sharp = Ward(rho_d=0.0, rho_s=1.0, alpha_x=0.02, alpha_y=0.02)
    albedo = models.directional_albedo(sharp, np.array([0.0, 0.0, 1.0]), 128, 256)
    assert np.all((albedo > 0.99) & (albedo <= 1.0))


def hemisphere_quadrature(n_theta=120, n_phi=240):
    """Unit half vectors h (n_theta, n_phi, 3) over the upper hemisphere and their weights (Gauss–Legendre
    in θ, midpoint rule in φ; the lobes below integrate to 1 within 1e-11 at these sizes)."""
    x, w = np.polynomial.legendre.leggauss(n_theta)
    theta = np.pi / 4 * (x + 1)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    return to_cartesian(theta[:, None], phi[None, :]), (np.pi / 4 * w * np.sin(theta))[:, None] * (2 * np.pi / n_phi)


def test_fibre_lobe_normalised_over_hemisphere():
    """∫ D dωh = 1 over the hemisphere when the longitudinal falloff is switched off."""
    h, weights = hemisphere_quadrature()
    for width in (0.05, 0.2, 1.0):
        fabric = Fabric(width_warp=width, falloff=1e6, rotation=17.0)
        total = np.sum(fabric.fibre_lobe(h[..., 0], h[..., 1], 17.0, width) * weights)
        assert total == pytest.approx(1.0, rel=1e-9)


def test_woven_and_velvet_lobes_normalised_over_hemisphere():
    """∫ D dωh = 1 over the hemisphere for any fibre tangent or pile direction (the normalisations
    of :class:`WovenCloth` and :class:`Velvet`)."""
    h, weights = hemisphere_quadrature()
    for width, bend, twist in ((0.05, 0.0, 0.0), (0.1, 40.0, 15.0), (0.5, 90.0, -30.0)):
        cloth = WovenCloth(width_warp=width, bend_warp=bend, twist_warp=twist)
        lobe = cloth.yarn_lobe(h[..., 0], h[..., 1], h[..., 2], 23.0, width, bend, twist)
        assert np.sum(lobe * weights) == pytest.approx(1.0, rel=1e-9)
    for k, tilt in ((0.5, 0.0), (2.0, 30.0), (6.0, 70.0)):
        velvet = Velvet(sheen_exponent=k, pile_tilt=tilt, rotation=40.0)
        assert np.sum(velvet.sheen(h[..., 0], h[..., 1], h[..., 2]) * weights) == pytest.approx(1.0, rel=1e-9)


def test_kajiya_kay_hand_value_and_cone():
    """At normal light and view t·n = sin s, so S = cos 2s; the cone's normalisation B(p) is
    ∫ cos^p over [−π/2, π/2]; the highlight lies on the thread's mirror cone t·ωv = −t·ωi."""
    kk = KajiyaKay(rho_d=(0.1, 0.05, 0.0), rho_primary=(0.2, 0.2, 0.2), exponent_primary=50.0, shift_primary=-6.0,
                   rho_secondary=(0.3, 0.2, 0.1), exponent_secondary=10.0, shift_secondary=9.0, rotation=30.0)
    x = np.linspace(-np.pi / 2, np.pi / 2, 200001)
    for p in (0.3, 10.0, 50.0):
        assert models._cosine_power_norm(p) == pytest.approx(np.trapezoid(np.cos(x) ** p, x) if hasattr(
            np, "trapezoid") else np.trapz(np.cos(x) ** p, x), rel=1e-6)
    n = np.array([0.0, 0.0, 1.0])
    lobe = lambda p, s: math.cos(math.radians(2 * s)) ** p / (2 * math.pi * models._cosine_power_norm(p))
    expected = (np.array(kk.rho_d) / np.pi + np.array(kk.rho_primary) * lobe(50.0, -6.0)
                + np.array(kk.rho_secondary) * lobe(10.0, 9.0))
    np.testing.assert_allclose(kk.evaluate(n, n), expected, rtol=1e-12)
    bare = KajiyaKay(rho_d=0, rho_primary=1, rho_secondary=0, exponent_primary=200.0, shift_primary=0.0)
    wi = to_cartesian(math.radians(50), math.radians(10))  # thread along x: t·ωi = sin 50° cos 10°
    on = np.array([-wi[0], 0.6 * math.sqrt(1 - wi[0] ** 2), 0.8 * math.sqrt(1 - wi[0] ** 2)])  # t·ωv = −t·ωi
    off = to_cartesian(math.radians(50), math.radians(-10))  # t·ωv = +t·ωi: S = cos 2βi < 0
    peak = 1 / (2 * math.pi * models._cosine_power_norm(200.0) * max(wi[2], on[2]))
    assert bare.evaluate(wi, on)[0] == pytest.approx(peak, rel=1e-10)
    assert bare.evaluate(wi, off)[0] == 0.0


def test_lafortune_hand_values():
    """The mirror lobe C = (−1, −1, 1) at normal incidence: f = ρ (p + 1)/(2π) cos^p θv, albedo
    ρ (p + 1)/(p + 2); a retro lobe C = (1, 1, 1) peaks at ωv = ωi; the axes turn with ``rotation``."""
    mirror = Lafortune(rho_d=(0.1, 0.2, 0.0), rho_1=(0.5, 0.4, 0.3), c_1=(-1, -1, 1), exponent_1=10.0)
    n = np.array([0.0, 0.0, 1.0])
    wv = to_cartesian(math.radians(35), 1.0)
    np.testing.assert_allclose(mirror.evaluate(n, wv), np.array(mirror.rho_d) / np.pi + np.array(mirror.rho_1) * 11
                               / (2 * np.pi) * math.cos(math.radians(35)) ** 10, rtol=1e-12)
    bare = Lafortune(rho_d=0, rho_1=1, c_1=(-1, -1, 1), exponent_1=10.0)
    assert models.directional_albedo(bare, n, *COARSE)[0] == pytest.approx(11 / 12, rel=1e-4)
    retro = Lafortune(rho_d=0, rho_1=0, rho_2=1, c_2=(1, 1, 1), exponent_2=20.0)
    wi = to_cartesian(math.radians(60), 0.5)
    assert retro.evaluate(wi, wi)[0] == pytest.approx(21 / (2 * np.pi), rel=1e-12)
    assert retro.evaluate(wi, to_cartesian(math.radians(60), 0.5 + np.pi))[0] < 1e-3
    aniso = Lafortune(rho_d=0, rho_1=1, c_1=(-1, -0.5, 1), exponent_1=5.0, rotation=40.0)
    ref = Lafortune(rho_d=0, rho_1=1, c_1=(-1, -0.5, 1), exponent_1=5.0)
    np.testing.assert_allclose(aniso.evaluate(rotate_z(wi, 40), rotate_z(wv, 40)), ref.evaluate(wi, wv), rtol=1e-12)


def test_woven_cloth_hand_value_and_band():
    """At normal light and view h = n, so h·t(u) = sin u; the highlight is a band across the yarn."""
    cloth = WovenCloth(rho_d=(0.1, 0.2, 0.3), rho_warp=(0.3, 0.2, 0.1), rho_weft=(0.2, 0.2, 0.2), width_warp=0.1,
                       width_weft=0.2, bend_warp=30.0, bend_weft=10.0, rotation=20.0)
    n = np.array([0.0, 0.0, 1.0])
    u = np.radians(np.linspace(-30, 30, 200001))
    norm = lambda s: math.pi * s * math.sqrt(2 * math.pi) * math.erf(1 / (s * math.sqrt(2)))
    d_warp = np.mean(np.exp(-0.5 * (np.sin(u) / 0.1) ** 2)) / norm(0.1)
    u = np.radians(np.linspace(-10, 10, 200001))
    d_weft = np.mean(np.exp(-0.5 * (np.sin(u) / 0.2) ** 2)) / norm(0.2)
    expected = np.array(cloth.rho_d) / np.pi + (np.array(cloth.rho_warp) * d_warp + np.array(cloth.rho_weft) * d_weft) / 4
    np.testing.assert_allclose(cloth.evaluate(n, n), expected, rtol=2e-3)  # midpoint rule vs the continuous mean
    # a bent yarn (warp along x) lights h tilted along the yarn up to the bend, and not beyond
    bare = WovenCloth(rho_d=0, rho_warp=1, rho_weft=0, width_warp=0.03, bend_warp=30.0)
    tilt = lambda deg: to_cartesian(math.radians(deg), 0.0)  # ωi = ωv = h, tilted along the yarn
    assert bare.evaluate(tilt(20), tilt(20))[0] > 0.5 * bare.evaluate(tilt(5), tilt(5))[0]
    assert bare.evaluate(tilt(45), tilt(45))[0] < 1e-6 * bare.evaluate(tilt(20), tilt(20))[0]


def test_velvet_hand_value_and_pile():
    """At normal light and view D = sin^k τ / norm; an upright pile peaks towards grazing."""
    velvet = Velvet(rho_d=(0.1, 0.0, 0.05), rho_sheen=(0.5, 0.3, 0.2), sheen_exponent=2.0, pile_tilt=30.0, rotation=10)
    n = np.array([0.0, 0.0, 1.0])
    d = math.sin(math.radians(30)) ** 2 / (4 * math.pi / 3)  # ∫ sin²θ over the hemisphere = 4π/3
    np.testing.assert_allclose(velvet.evaluate(n, n), np.array(velvet.rho_d) / np.pi + np.array(velvet.rho_sheen) * d / 4,
                               rtol=1e-12)
    upright = Velvet(rho_d=0, rho_sheen=1, sheen_exponent=2.0, pile_tilt=0.0)
    back = lambda deg: to_cartesian(math.radians(deg), 0.3)
    values = [upright.evaluate(back(t), back(t))[0] for t in (10, 40, 70, 85)]
    assert values[0] < values[1] < values[2] < values[3]
    assert upright.evaluate(n, n)[0] == 0.0  # h along the pile


def test_ggx_hand_value_and_tails():
    """At normal light and view D = 1/(π αx αy), G2 = 1 and F = F0; GGX's tails are heavier
    than those of a Ward lobe of the same width."""
    ggx = GGX(rho_d=(0.1, 0.05, 0.0), rho_s=(0.8, 0.7, 0.6), f0=(0.9, 0.5, 0.2), alpha_x=0.1, alpha_y=0.3, rotation=25)
    n = np.array([0.0, 0.0, 1.0])
    expected = np.array(ggx.rho_d) / np.pi + np.array(ggx.rho_s) * np.array(ggx.f0) / (4 * np.pi * 0.1 * 0.3)
    np.testing.assert_allclose(ggx.evaluate(n, n), expected, rtol=1e-13)
    bare = GGX(rho_d=0, rho_s=1, f0=1, alpha_x=0.1, alpha_y=0.1)
    ward = Ward(rho_d=0, rho_s=1, alpha_x=0.1, alpha_y=0.1)
    far = to_cartesian(math.radians(40), 0.0)  # h 20° from the normal at normal light
    assert bare.evaluate(n, far)[0] / bare.evaluate(n, n)[0] > 100 * ward.evaluate(n, far)[0] / ward.evaluate(n, n)[0]


def test_principled_hand_values():
    """Burley 2012 (appendix) by hand: at normal light and view FL = FV = FH = 0, so f = (1 − m) C/π
    + Cspec0 / (4π αx αy) + 0.25 c · 0.04 GTR1(1) / 4; in the mirror configuration at 60° along the
    axis (h = n, cos θd = ½) every Schlick weight is 1/32; at retro-reflection cos θd = 1 and
    Fd90 = 0.5 + 2r."""
    p = Principled(base_color=(0.5, 0.2, 0.1), metallic=0.3, specular=0.6, specular_tint=0.4, roughness=0.5,
                   anisotropic=0.6, sheen=0.8, sheen_tint=0.7, clearcoat=0.5, clearcoat_gloss=0.4, rotation=25.0)
    c = np.array(p.base_color)
    tint = c / (0.3 * 0.5 + 0.6 * 0.2 + 0.1 * 0.1)
    spec0 = 0.7 * 0.08 * 0.6 * (0.6 + 0.4 * tint) + 0.3 * c
    aspect = math.sqrt(1 - 0.9 * 0.6)
    ax, ay = 0.25 / aspect, 0.25 * aspect
    a2 = (0.1 - 0.099 * 0.4) ** 2
    gtr1 = lambda x: (a2 - 1) / (math.pi * math.log(a2) * (1 + (a2 - 1) * x * x))
    n = np.array([0.0, 0.0, 1.0])
    expected = 0.7 * c / np.pi + spec0 / (4 * np.pi * ax * ay) + 0.25 * 0.5 * 0.04 * gtr1(1.0) / 4
    np.testing.assert_allclose(p.evaluate(n, n), expected, rtol=1e-13)
    s60, w = math.sin(math.radians(60)), 1 / 32
    wi, wv = to_cartesian(math.radians(60), math.radians(25)), to_cartesian(math.radians(60), math.radians(205))
    g = lambda a_u, a_v, u, v: 1 / (0.5 + math.sqrt((a_u * u) ** 2 + (a_v * v) ** 2 + 0.25))  # cos θ = ½
    diffuse = c / np.pi * (1 + (2 * 0.5 * 0.25 - 0.5) * w) ** 2
    sheen = 0.8 * (0.3 + 0.7 * tint) * w
    spec = g(ax, ay, s60, 0) ** 2 / (np.pi * ax * ay) * (spec0 + (1 - spec0) * w)
    coat = 0.25 * 0.5 * gtr1(1.0) * (0.04 + 0.96 * w) * g(0.25, 0.25, s60, 0) ** 2
    np.testing.assert_allclose(p.evaluate(wi, wv), 0.7 * (diffuse + sheen) + spec + coat, rtol=1e-13)
    diffuse = c / np.pi * (1 + (0.5 + 2 * 0.5 - 1) * w) ** 2
    spec = g(ax, ay, s60, 0) ** 2 / (np.pi * ax * ay * (s60 ** 2 / ax ** 2 + 0.25) ** 2) * spec0
    coat = 0.25 * 0.5 * gtr1(0.5) * 0.04 * g(0.25, 0.25, s60, 0) ** 2
    np.testing.assert_allclose(p.evaluate(wi, wi), 0.7 * diffuse + spec + coat, rtol=1e-13)


def test_principled_anisotropy_and_rotation():
    """anisotropic = 0 is isotropic; otherwise the highlight is longer along the axis (αx > αy), and
    the rotation turns the material."""
    rng = np.random.default_rng(7)
    wi, wv = random_directions(rng, 1000), random_directions(rng, 1000)
    iso = Principled(base_color=0.3, roughness=0.4, clearcoat=0.5, rotation=30.0)
    np.testing.assert_allclose(iso.evaluate(rotate_z(wi, 50), rotate_z(wv, 50)), iso.evaluate(wi, wv), rtol=1e-12)
    brushed = Principled(base_color=0.9, metallic=1.0, roughness=0.3, anisotropic=0.9, rotation=30.0)
    n, tilt = np.array([0.0, 0.0, 1.0]), lambda deg: to_cartesian(math.radians(30), math.radians(deg))
    assert brushed.evaluate(n, tilt(30))[0] > 10 * brushed.evaluate(n, tilt(120))[0]
    turned = Principled(**{**vars(brushed), "rotation": 65.0})
    np.testing.assert_allclose(turned.evaluate(rotate_z(wi, 35), rotate_z(wv, 35)), brushed.evaluate(wi, wv),
                               rtol=1e-12)


def test_principled_albedo_estimate():
    """The constructor's estimate is the albedo at its directions and rejects Burley's diffuse where
    it gains energy (white, rough); the estimate is at least the albedo at the energy test's directions."""
    with pytest.raises(BRDFSlicesError, match="albedo reaches"):
        Principled(base_color=1.0, roughness=1.0)
    for model in FAMILIES["principled"].values():
        albedo = models.directional_albedo(model, ENERGY_DIRECTIONS, *COARSE)
        assert albedo.max() <= models._estimated_max_albedo(model) + 1e-3 <= 1.0 + 2e-3


def test_sheen_hand_value_and_charlie_normalised():
    """Estevez & Kulla: ∫ D cos θh dωh = 1; at retro-reflection 60° along the fibres h = ωi, so
    D = (2 + 1/r) sin^(1/r) 60° / (2π), the visibility is 1/(4 (½ + ½ − ¼)) = 1/3, and the GGX lobe
    has F = F0 and G2 = 1/(1 + 2Λ)."""
    h, weights = hemisphere_quadrature()
    for r in (0.1, 0.5, 1.0):
        assert np.sum(models._charlie(h[..., 2], r) * h[..., 2] * weights) == pytest.approx(1.0, rel=1e-9)
    s = Sheen(rho_d=(0.2, 0.1, 0.0), rho_sheen=(0.4, 0.3, 0.2), sheen_roughness=0.4, rho_s=(0.1, 0.2, 0.1),
              f0=(0.05, 0.5, 1.0), alpha_x=0.2, alpha_y=0.5, rotation=15.0)
    w = to_cartesian(math.radians(60), math.radians(15))
    s60, t60 = math.sin(math.radians(60)), math.tan(math.radians(60))
    sheen = (2 + 2.5) / (2 * math.pi) * s60 ** 2.5 / 3
    d = 1 / (math.pi * 0.2 * 0.5 * (s60 ** 2 / 0.04 + 0.25) ** 2)
    g2 = 1 / (1 + (math.sqrt(1 + 0.04 * t60 ** 2) - 1))
    expected = np.array(s.rho_d) / np.pi + np.array(s.rho_sheen) * sheen + np.array(s.rho_s) * np.array(s.f0) * d * g2
    np.testing.assert_allclose(s.evaluate(w, w), expected, rtol=1e-13)
    assert s.evaluate(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))[0] == pytest.approx(
        0.2 / np.pi + 0.1 * 0.05 / (4 * np.pi * 0.2 * 0.5), rel=1e-13)  # h = n: no sheen


def test_sheen_albedo_bound_is_the_supremum():
    """A(r) (the sheen's albedo at grazing light) bounds the albedo at every incidence (it rises
    towards grazing) and agrees with finer quadrature."""
    lobe = models._SheenLobe(0.3)
    albedo = models.directional_albedo(lobe, to_cartesian(np.radians([0, 30, 60, 80, 89, 89.9]), 0.0), *COARSE)[:, 0]
    assert np.all(np.diff(albedo) > 0) and albedo[-1] <= models._sheen_albedo(0.3)
    grazing = models.directional_albedo(lobe, to_cartesian(math.radians(89.999), 0.0), *FINE)[0]
    assert models._sheen_albedo(0.3) == pytest.approx(grazing, rel=2e-3)
    model = Sheen(rho_d=0.3, rho_sheen=0.5, sheen_roughness=0.3, rho_s=0.2, alpha_x=0.1, alpha_y=0.3, rotation=90)
    swapped = Sheen(rho_d=0.3, rho_sheen=0.5, sheen_roughness=0.3, rho_s=0.2, alpha_x=0.3, alpha_y=0.1)
    rng = np.random.default_rng(8)
    wi, wv = random_directions(rng, 500), random_directions(rng, 500)
    np.testing.assert_allclose(model.evaluate(wi, wv), swapped.evaluate(wi, wv), rtol=1e-12)
    with pytest.raises(BRDFSlicesError, match="Sheen: the reflectances sum"):
        Sheen(rho_d=0.3, rho_sheen=0.6, sheen_roughness=0.3, rho_s=0.2)


def test_ward_hand_values():
    ward = Ward(rho_d=(0.2, 0.1, 0.05), rho_s=(0.3, 0.4, 0.5), alpha_x=0.15, alpha_y=0.4, rotation=23)
    n = np.array([0.0, 0.0, 1.0])
    expected = np.array(ward.rho_d) / np.pi + np.array(ward.rho_s) / (4 * np.pi * 0.15 * 0.4)
    np.testing.assert_allclose(ward.evaluate(n, n), expected, rtol=1e-14)
    # retro-reflection at 30° along the x axis: h = 2ω, hx/hz = tan 30°, h·h/hz⁴ = 1/(4 cos⁴ 30°)
    ward = Ward(rho_d=0.0, rho_s=1.0, alpha_x=0.5, alpha_y=0.2)
    w = to_cartesian(math.radians(30), 0.0)
    expected = 1 / (math.pi * 0.5 * 0.2) / (4 * math.cos(math.radians(30)) ** 4) * math.exp(-(1 / 3) / 0.25)
    np.testing.assert_allclose(ward.evaluate(w, w), expected, rtol=1e-13)


def test_ashikhmin_shirley_hand_value_at_normal():
    model = AshikhminShirley(rd=(0.3, 0.2, 0.1), rs=(0.05, 0.1, 0.2), nu=200, nv=20, rotation=70)
    n = np.array([0.0, 0.0, 1.0])
    rd, rs = np.array(model.rd), np.array(model.rs)
    expected = math.sqrt(201 * 21) / (8 * math.pi) * rs + 28 / (23 * math.pi) * rd * (1 - rs) * (31 / 32) ** 2
    np.testing.assert_allclose(model.evaluate(n, n), expected, rtol=1e-13)


def test_fabric_hand_value_at_normal():
    fabric = Fabric(rho_d=(0.2, 0.1, 0.1), rho_warp=(0.3, 0.2, 0.1), rho_weft=(0.1, 0.2, 0.3),
                    width_warp=0.07, width_weft=0.2, rotation=12, axis_angle=70)
    n = np.array([0.0, 0.0, 1.0])

    def peak(s):
        return 1 / (math.pi * s * math.sqrt(2 * math.pi) * math.erf(1 / (s * math.sqrt(2))))

    expected = (np.array(fabric.rho_d) / np.pi + np.array(fabric.rho_warp) * peak(0.07) / 4
                + np.array(fabric.rho_weft) * peak(0.2) / 4)
    np.testing.assert_allclose(fabric.evaluate(n, n), expected, rtol=1e-13)


def test_fibre_hand_value_at_normal():
    fibre = Fibre(rho_d=(0.1, 0.1, 0.2), rho_r=(0.2, 0.2, 0.2), rho_tt=(0.3, 0.2, 0.1), rho_trt=(0.1, 0.1, 0.1),
                  shift=-6.0, width=8.0, tt_width=25.0, rotation=33.0)
    n = np.array([0.0, 0.0, 1.0])
    g = lambda x, w: math.exp(-0.5 * (x / w) ** 2) / (w * math.sqrt(2 * math.pi))
    a, b, c = math.radians(-6.0), math.radians(8.0), math.radians(25.0)
    # θh = 0, φ = 0 about the thread: R and TRT back-scatter at cos(0)/4, TT at the far tail of its lobe
    lobes = np.array([g(-a, b) / 4, g(a / 2, b / 2) * g(math.pi, c), g(1.5 * a, 2 * b) / 4]) / 2
    expected = (np.array(fibre.rho_d) / np.pi + lobes[0] * np.array(fibre.rho_r) + lobes[1] * np.array(fibre.rho_tt)
                + lobes[2] * np.array(fibre.rho_trt))
    np.testing.assert_allclose(fibre.evaluate(n, n), expected, rtol=1e-13)


def test_fibre_lobes_about_the_thread():
    """R peaks on the shifted specular cone of the thread; TT forward through it (φ = π)."""
    fibre = Fibre(rho_d=0, rho_r=1, rho_tt=0, rho_trt=0, shift=-5.0, width=3.0, rotation=0.0)
    wi = np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))])  # 30° along the thread
    lon = np.radians(np.linspace(-60, 60, 241))
    wv = np.stack([np.sin(lon), np.zeros_like(lon), np.cos(lon)], axis=-1)
    f = fibre.evaluate(wi, wv)[:, 0]
    assert math.degrees(lon[np.argmax(f)]) == pytest.approx(-40.0, abs=0.6)  # θh = (30° + θv)/2 = −5°
    tt = Fibre(rho_d=0, rho_r=0, rho_tt=1, rho_trt=0, shift=0.0, width=10.0, tt_width=10.0)
    side = lambda s: np.array([0.0, s * math.sin(math.radians(60)), math.cos(math.radians(60))])
    assert tt.evaluate(side(1), side(-1))[0] > 100 * tt.evaluate(side(1), side(1))[0]


def test_retro_reflector_hand_value_and_shape():
    retro = RetroReflector(rho_d=(0.1, 0.0, 0.0), rho_retro=(0.5, 0.4, 0.3), width_u=0.1, width_v=0.2,
                           rho_coat=(0.05, 0.05, 0.05), coat_roughness=0.1, rho_sheen=(0.1, 0.1, 0.1),
                           sheen_exponent=2.0, rotation=15.0)
    w = to_cartesian(math.radians(40), 0.7)
    cos = math.cos(math.radians(40))
    coat = Ward(rho_d=0.0, rho_s=1.0, alpha_x=0.1, alpha_y=0.1).evaluate(w, w)[0]
    expected = (np.array(retro.rho_d) / np.pi + np.array(retro.rho_retro) / (2 * np.pi * 0.2 ** 2 * cos)
                + 0.05 * coat + 0.1 * (1 - cos * cos) ** 2 / np.pi)
    np.testing.assert_allclose(retro.evaluate(w, w), expected, rtol=1e-13)
    bare = RetroReflector(rho_d=0, rho_retro=1, rho_coat=0, width_u=0.1, width_v=0.2, rotation=15.0)
    r, n = math.radians(15), np.array([0.0, 0.0, 1.0])
    moved = [n + 0.1 * np.array(d) for d in ((math.cos(r), math.sin(r), 0), (-math.sin(r), math.cos(r), 0))]
    along, across = (bare.evaluate(n, m / np.linalg.norm(m))[0] for m in moved)
    assert along < 0.75 * across < 0.75 * bare.evaluate(n, n)[0]  # narrower along the axis, peak at ωv = ωi


def test_layered_paint_hand_value_at_normal():
    paint = LayeredPaint(rho_d=(0.1, 0.0, 0.2), rho_base=(0.4, 0.3, 0.2), alpha_x=0.1, alpha_y=0.3,
                         rho_coat=(0.05, 0.05, 0.05), coat_roughness=0.04, ior=1.5, rotation=20)
    n = np.array([0.0, 0.0, 1.0])
    through = (1 - 0.04) ** 2  # (1 − F0)² with F0 = (0.5/2.5)²
    expected = (0.05 / (4 * np.pi * 0.04 ** 2) + through * (np.array(paint.rho_d) / np.pi
                + np.array(paint.rho_base) / (4 * np.pi * 0.1 * 0.3 * 1.5 ** 2)))
    np.testing.assert_allclose(paint.evaluate(n, n), expected, rtol=1e-13)
    # the base lobe is seen through the refracting coat: narrower in the outer directions
    off = to_cartesian(math.radians(20), math.radians(20 + 90))  # across the brushing direction
    bare = LayeredPaint(rho_d=0, rho_base=1, rho_coat=0, alpha_x=0.1, alpha_y=0.3, rotation=20, ior=1.5)
    flat = LayeredPaint(rho_d=0, rho_base=1, rho_coat=0, alpha_x=0.1, alpha_y=0.3, rotation=20, ior=1.0)
    assert bare.evaluate(off, off)[0] / bare.evaluate(n, n)[0] > flat.evaluate(off, off)[0] / flat.evaluate(n, n)[0]


def test_generality_families():
    assert set(FAMILIES) == {"fibre", "retro", "paint", "woven", "velvet", "ggx", "kajiya", "lafortune", "principled",
                             "sheen", "microcylinder", "grooves", "microflake", "thinfilm", "grating", "laminated"}
    names = [n for family in FAMILIES.values() for n in family]
    assert len(names) == len(set(names)) >= 10 and not set(names) & set(DEMO)
    assert all(len(family) >= 4 for family in FAMILIES.values())
    assert {type(m) for m in FAMILIES["fibre"].values()} == {Fibre}
    assert {type(m) for m in FAMILIES["retro"].values()} == {RetroReflector}
    assert {type(m) for m in FAMILIES["paint"].values()} == {LayeredPaint}
    assert {type(m) for m in FAMILIES["woven"].values()} == {WovenCloth}
    assert {type(m) for m in FAMILIES["velvet"].values()} == {Velvet}
    assert {type(m) for m in FAMILIES["ggx"].values()} == {GGX}
    assert {type(m) for m in FAMILIES["kajiya"].values()} == {KajiyaKay}
    assert {type(m) for m in FAMILIES["lafortune"].values()} == {Lafortune}
    assert {type(m) for m in FAMILIES["principled"].values()} == {Principled}
    assert {type(m) for m in FAMILIES["sheen"].values()} == {Sheen}
    assert {type(m) for m in FAMILIES["microcylinder"].values()} == {MicrocylinderCloth}
    assert {type(m) for m in FAMILIES["grooves"].values()} == {PoulinFournier}
    assert {type(m) for m in FAMILIES["grating"].values()} == {DiffractionGrating}
    assert {type(m) for m in FAMILIES["laminated"].values()} == {LaminatedCloth}
    assert models.generality_families() == FAMILIES


def test_fabric_highlight_on_the_stencil_curve():
    """The fibre lobe peaks where ωh·u = 0 (paper): moving h off that plane by 3σ divides it by e^4.5."""
    fabric = Fabric(rho_d=0, rho_warp=1, rho_weft=0, rho_sheen=0, width_warp=0.05, falloff=1e6, rotation=30)
    u = np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    across = np.array([-u[1], u[0], 0.0])
    wi = to_cartesian(math.radians(40), math.radians(30 + 90 + 25))
    for offset, ratio in ((0.0, 1.0), (0.15, math.exp(-4.5))):
        h = 0.6 * across + offset * u
        h = h + np.array([0, 0, math.sqrt(1 - h @ h)])
        wv = 2 * (h @ wi) * h - wi
        h0 = 0.6 * across + np.array([0, 0, 0.8])
        wv0 = 2 * (h0 @ wi) * h0 - wi
        value = fabric.evaluate(wi, wv)[0] * (h @ wi) * max(wi[2], wv[2])
        value0 = fabric.evaluate(wi, wv0)[0] * (h0 @ wi) * max(wi[2], wv0[2])
        assert value / value0 == pytest.approx(ratio, rel=1e-10)


@pytest.mark.parametrize("model", [Ward(alpha_x=0.2, alpha_y=0.2), AshikhminShirley(nu=50, nv=50)], ids=repr)
def test_isotropic_limit(model):
    rng = np.random.default_rng(3)
    theta_i, theta_v = np.radians(rng.uniform(0, 85, 50)), np.radians(rng.uniform(0, 85, 50))
    delta = rng.uniform(0, 2 * np.pi, 50)
    ref = model.evaluate(to_cartesian(theta_i, 0.0), to_cartesian(theta_v, delta))
    for phi in (0.3, 1.7, 4.0):
        f = model.evaluate(to_cartesian(theta_i, phi), to_cartesian(theta_v, phi + delta))
        np.testing.assert_allclose(f, ref, rtol=1e-10, atol=1e-14)
    rotated = type(model)(**{**vars(model), "rotation": 41.0})
    wi, wv = to_cartesian(theta_i, 1.0), to_cartesian(theta_v, 1.0 + delta)
    np.testing.assert_allclose(rotated.evaluate(wi, wv), model.evaluate(wi, wv), rtol=1e-10, atol=1e-14)


def test_rotation_by_90_swaps_axes():
    rng = np.random.default_rng(4)
    wi, wv = random_directions(rng, 2000), random_directions(rng, 2000)
    pairs = [
        (Ward(alpha_x=0.1, alpha_y=0.4, rotation=90), Ward(alpha_x=0.4, alpha_y=0.1, rotation=0)),
        (AshikhminShirley(nu=300, nv=8, rotation=90), AshikhminShirley(nu=8, nv=300, rotation=0)),
        (Fabric(rho_warp=(0.3, 0.1, 0.1), rho_weft=(0.1, 0.1, 0.3), width_warp=0.05, width_weft=0.2, rotation=90),
         Fabric(rho_warp=(0.1, 0.1, 0.3), rho_weft=(0.3, 0.1, 0.1), width_warp=0.2, width_weft=0.05, rotation=0)),
    ]
    for a, b in pairs:
        np.testing.assert_allclose(a.evaluate(wi, wv), b.evaluate(wi, wv), rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("name", ["metal_brushed_steel", "metal_brushed_gold_40", "fabric_skew_green_120"])
def test_rotation_turns_the_material(name):
    """A model rotated by ρ seen from directions rotated by ρ equals the unrotated model."""
    rng = np.random.default_rng(5)
    wi, wv = random_directions(rng, 1000), random_directions(rng, 1000)
    model = DEMO[name]
    turned = type(model)(**{**vars(model), "rotation": model.rotation + 35.0})
    np.testing.assert_allclose(turned.evaluate(rotate_z(wi, 35), rotate_z(wv, 35)), model.evaluate(wi, wv),
                               rtol=1e-10, atol=1e-14)
    assert not np.allclose(turned.evaluate(wi, wv), model.evaluate(wi, wv))


def test_broadcasting():
    rng = np.random.default_rng(6)
    wi, wv = random_directions(rng, 5), random_directions(rng, 7)
    for model in (Ward(), AshikhminShirley(), Fabric()):
        f = model.evaluate(wi[:, None, :], wv[None, :, :])
        assert f.shape == (5, 7, 3)
        for a in range(5):
            np.testing.assert_allclose(f[a], model.evaluate(wi[a], wv), rtol=1e-15)
        assert model.evaluate(wi[0], wv[0]).shape == (3,)


def test_tabulate_matches_evaluate_and_is_fast():
    model = models.demo_fabric()
    start = time.perf_counter()
    table = models.tabulate(model)
    assert time.perf_counter() - start < 1.0  # ~10 ms here; the brief asks for "well under a second"
    assert table.grid == UTIA_GRID and table.values.shape == (6, 48, 6, 48, 3)
    assert table.units == "1/sr" and table.name == "fabric" and table.metadata["model"]["model"] == "Fabric"
    for ti, pi, tv, pv in [(0, 0, 0, 0), (2, 5, 4, 29), (5, 47, 1, 3), (3, 10, 3, 34)]:
        wi = to_cartesian(math.radians(15 * ti), math.radians(7.5 * pi))
        wv = to_cartesian(math.radians(15 * tv), math.radians(7.5 * pv))
        np.testing.assert_allclose(table.values[ti, pi, tv, pv], model.evaluate(wi, wv), rtol=1e-14)
    # θi = 0 is one direction: every φi row is the same
    assert np.all(table.values[0] == table.values[0, :1])


def test_tabulate_chunking_and_dtype():
    grid = Grid.regular(15.0, 5.0, 75.0)
    model = DEMO["metal_brushed_gold_40"]
    whole = models.tabulate(model, grid, name="gold", chunk_pairs=1 << 30)
    pieces = models.tabulate(model, grid, name="gold", chunk_pairs=1000)
    assert whole.name == "gold" and np.array_equal(whole.values, pieces.values)
    single = models.tabulate(model, grid, dtype=np.float32)
    assert single.values.dtype == np.float32
    np.testing.assert_allclose(single.values, whole.values, rtol=1e-6)


def test_demo_materials():
    again = models.demo_materials()
    assert len(DEMO) >= 8 and list(DEMO) == list(again)
    assert all(DEMO[k] == again[k] for k in DEMO)
    kinds = [type(m).__name__ for m in DEMO.values()]
    assert kinds.count("Fabric") >= 5
    assert len({m.rotation for m in DEMO.values() if isinstance(m, Fabric)}) >= 5
    assert {"metal_brushed_steel", "metal_brushed_gold_40", "satin_ribbon_45", "plastic_near_isotropic",
            "paint_isotropic"} <= set(DEMO)
    iso = DEMO["paint_isotropic"]
    assert isinstance(iso, AshikhminShirley) and iso.nu == iso.nv
    assert isinstance(models.demo_fabric(), Fabric) and models.demo_fabric() == models.demo_fabric()
    for name, model in DEMO.items():
        params = models.model_parameters(model)
        assert params["model"] == type(model).__name__ and "rotation" in params
        values = models.tabulate(model).values
        assert np.all(np.isfinite(values)) and np.all(values >= 0), name


@pytest.mark.parametrize("make", [
    lambda: Ward(rho_d=-0.1),
    lambda: Ward(rho_d=0.6, rho_s=0.6),
    lambda: Ward(alpha_x=0.0),
    lambda: Ward(alpha_y=float("nan")),
    lambda: AshikhminShirley(rs=1.5),
    lambda: AshikhminShirley(nu=-1),
    lambda: Fabric(rho_d=0.5, rho_warp=0.3, rho_weft=0.3),
    lambda: Fabric(width_warp=0),
    lambda: Fabric(rho_sheen=(0.1, 0.2)),
    lambda: Fibre(rho_r=0.5, rho_tt=0.5, rho_trt=0.1),
    lambda: Fibre(width=0),
    lambda: Fibre(weft_fraction=1.5),
    lambda: Fibre(shift=float("inf")),
    lambda: RetroReflector(rho_d=0.5, rho_retro=0.6),
    lambda: RetroReflector(width_u=-0.1),
    lambda: LayeredPaint(rho_d=0.3, rho_base=0.6, rho_coat=0.2),
    lambda: LayeredPaint(ior=0.8),
    lambda: LayeredPaint(alpha_y=0),
    lambda: WovenCloth(rho_d=0.5, rho_warp=0.4, rho_weft=0.2),
    lambda: WovenCloth(width_weft=0),
    lambda: WovenCloth(bend_warp=95),
    lambda: WovenCloth(twist_weft=float("nan")),
    lambda: Velvet(rho_d=0.6, rho_sheen=0.5),
    lambda: Velvet(sheen_exponent=0),
    lambda: Velvet(pile_tilt=90),
    lambda: GGX(rho_d=0.2, rho_s=0.9),
    lambda: GGX(f0=1.2),
    lambda: GGX(alpha_x=0),
    lambda: KajiyaKay(rho_d=0.5, rho_primary=0.3, rho_secondary=0.3),
    lambda: KajiyaKay(exponent_secondary=0),
    lambda: KajiyaKay(shift_primary=90),
    lambda: Lafortune(rho_d=0.6, rho_1=0.5),
    lambda: Lafortune(c_1=(-1, -1, 0)),
    lambda: Lafortune(c_2=(1, 1)),
    lambda: Lafortune(exponent_1=-2),
    lambda: Principled(base_color=1.2),
    lambda: Principled(metallic=1.5),
    lambda: Principled(roughness=float("nan")),
    lambda: Principled(anisotropic=-0.1),
    lambda: Principled(rotation=float("inf")),
    lambda: Sheen(rho_d=0.5, rho_sheen=0.5, rho_s=0.2),
    lambda: Sheen(sheen_roughness=0),
    lambda: Sheen(sheen_roughness=1.5),
    lambda: Sheen(f0=1.2),
    lambda: Sheen(alpha_y=0),
    lambda: MicrocylinderCloth(albedo_1=1, albedo_2=1, isotropic=1, ior=1.0),  # albedo 1.12
    lambda: MicrocylinderCloth(coverage_1=0.7, coverage_2=0.4),
    lambda: MicrocylinderCloth(coverage_2=-0.1),
    lambda: MicrocylinderCloth(offsets_1=(-25, 95)),
    lambda: MicrocylinderCloth(offsets_2=()),
    lambda: MicrocylinderCloth(offsets_1=(-25, 25), lengths_1=(1.0,)),
    lambda: MicrocylinderCloth(lengths_2=(1.0, 0.0)),
    lambda: MicrocylinderCloth(offsets_1="wide"),
    lambda: MicrocylinderCloth(ior=0.9),
    lambda: MicrocylinderCloth(isotropic=1.5),
    lambda: MicrocylinderCloth(width_surface=0),
    lambda: PoulinFournier(rho_d=0.3, rho_s=0.8),
    lambda: PoulinFournier(shape="ridges"),
    lambda: PoulinFournier(height=1.2),
    lambda: PoulinFournier(height=0),
    lambda: PoulinFournier(height=1.0, spacing=1.9),
    lambda: PoulinFournier(exponent=float("nan")),
    lambda: PoulinFournier(quadrature=1),
    lambda: PoulinFournier(quadrature=16.5),
    lambda: MicroflakeVolume(albedo=1.2),
    lambda: MicroflakeVolume(rho_base=(0.1, 0.2)),
    lambda: MicroflakeVolume(albedo=0.8, rho_multiple=0.7),  # more than albedo² = 0.64
    lambda: MicroflakeVolume(albedo=1, rho_multiple=1, rho_base=1, optical_depth=1, roughness=0.5),  # albedo 1.16
    lambda: MicroflakeVolume(optical_depth=0),
    lambda: MicroflakeVolume(roughness=0),
    lambda: MicroflakeVolume(roughness=1.5),
    lambda: MicroflakeVolume(fibre_tilt=95),
    lambda: MicroflakeVolume(rotation=float("nan")),
    lambda: ThinFilmGGX(rho_d=0.2, rho_s=0.9),
    lambda: ThinFilmGGX(film_ior=0.9),
    lambda: ThinFilmGGX(film_thickness=-1),
    lambda: ThinFilmGGX(film_ior=2.4, film_thickness=500),  # optical thickness 1200 nm
    lambda: ThinFilmGGX(film_thickness=float("nan")),
    lambda: ThinFilmGGX(base_ior=0),
    lambda: ThinFilmGGX(base_ior=0.8, base_k=0),  # a dielectric base below 1: total internal reflection
    lambda: ThinFilmGGX(base_k=(1, -1, 1)),
    lambda: ThinFilmGGX(alpha_y=0),
    lambda: DiffractionGrating(rho_d=0.1, rho_s=0.1, rho_grating=0.9),
    lambda: DiffractionGrating(period=300.0),
    lambda: DiffractionGrating(period=3000.0),
    lambda: DiffractionGrating(width=0.01),
    lambda: DiffractionGrating(depth=-1.0),
    lambda: DiffractionGrating(depth=300.0),
    lambda: DiffractionGrating(width=0),
    lambda: DiffractionGrating(base_k=0.0),
    lambda: DiffractionGrating(f0=1.5),
    lambda: DiffractionGrating(rotation=float("nan")),
    lambda: LaminatedCloth(coat_ior=0.9),
    lambda: LaminatedCloth(coat_ior=3.5),
    lambda: LaminatedCloth(coat_roughness=0),
    lambda: LaminatedCloth(coat_absorption=-0.1),
    lambda: LaminatedCloth(thread_ior=0.95),
    lambda: LaminatedCloth(coverage_1=0.7, coverage_2=0.4),
    lambda: LaminatedCloth(offsets_1=(-25, 95)),
    lambda: LaminatedCloth(albedo_1=1, albedo_2=1, coverage_1=0.5, coverage_2=0.5, isotropic=1, thread_ior=1.0,
                           coat_ior=1.0),  # the bare cloth's albedo 1.12
])
def test_bad_parameters(make):
    with pytest.raises(BRDFSlicesError):
        make()


def test_bad_direction_shape():
    with pytest.raises(BRDFSlicesError, match="last axis of 3"):
        Ward().evaluate(np.zeros((4, 2)), np.zeros((4, 3)))


def test_microcylinder_hand_value_at_normal():
    """At normal light and view a thread bent by u has θi = θv = θh = u, θd = 0, φd = 0 (so M = 1 and
    cos(φd/2) = 1) and cos θ about it cos u: fs M cos² u = F g(γs, u) + (1 − F)² A ((1 − kd) g(γv, u) + kd)
    cos u / 2, F = ((η − 1)/(η + 1))², summed with the coverages and length weights."""
    cloth = MicrocylinderCloth(albedo_1=(0.6, 0.3, 0.1), albedo_2=(0.1, 0.2, 0.5), coverage_1=0.55, coverage_2=0.35,
                               offsets_1=(0.0, 20.0), lengths_1=(3.0, 1.0), offsets_2=(-10.0,), ior=1.5, isotropic=0.3,
                               width_surface=8.0, width_volume=16.0, rotation=37.0)
    g = lambda x, w: math.exp(-0.5 * (x / math.radians(w)) ** 2) / (math.radians(w) * math.sqrt(2 * math.pi))
    f0 = 0.04  # ((1.5 − 1)/(1.5 + 1))²

    def thread(u):
        u = math.radians(u)
        return (f0 * g(u, 8.0) * math.cos(u) ** 2,
                (1 - f0) ** 2 * (0.7 * g(u, 16.0) + 0.3) * math.cos(u) / 2)

    (s0, v0), (s20, v20), (s10, v10) = thread(0.0), thread(20.0), thread(-10.0)
    surface = 0.55 * (0.75 * s0 + 0.25 * s20) + 0.35 * s10
    expected = (surface + 0.55 * (0.75 * v0 + 0.25 * v20) * np.array(cloth.albedo_1)
                + 0.35 * v10 * np.array(cloth.albedo_2))
    n = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(cloth.evaluate(n, n), expected, rtol=1e-12)


def test_microcylinder_fresnel_and_lobes():
    """The dielectric Fresnel against the s/p formulas; the surface lobe lies on the thread's mirror
    cone (θv = −θi about t) and the volume lobe is coloured by the thread's albedo."""
    eta, angle = 1.46, math.radians(50)
    cos_t = math.sqrt(1 - (math.sin(angle) / eta) ** 2)
    rs = ((math.cos(angle) - eta * cos_t) / (math.cos(angle) + eta * cos_t)) ** 2
    rp = ((cos_t - eta * math.cos(angle)) / (cos_t + eta * math.cos(angle))) ** 2
    fresnel = models._fresnel_dielectric(eta, np.array([1.0, math.cos(angle), 0.0]))
    np.testing.assert_allclose(fresnel, [((eta - 1) / (eta + 1)) ** 2, (rs + rp) / 2, 1.0], rtol=1e-12)
    shiny = MicrocylinderCloth(albedo_1=0, albedo_2=0, coverage_1=1.0, coverage_2=0.0, offsets_1=(0.0,),
                               width_surface=3.0)  # warp along x
    wi = to_cartesian(math.radians(40), 0.0)
    lon = np.radians(np.linspace(-80, 80, 321))
    f = shiny.evaluate(wi, np.stack([np.sin(lon), np.zeros_like(lon), np.cos(lon)], axis=-1))[:, 0]
    assert math.degrees(lon[np.argmax(f)]) == pytest.approx(-40.0, abs=0.5)
    red = MicrocylinderCloth(albedo_1=(0.5, 0.0, 0.0), albedo_2=(0.0, 0.0, 0.5), coverage_1=1.0, coverage_2=0.0)
    f = red.evaluate(wi, to_cartesian(math.radians(30), 2.0))
    assert f[0] > f[1] == pytest.approx(f[2], rel=1e-12)  # the weft is absent: only the warp's colour


@pytest.mark.parametrize("model", [MicrocylinderCloth(rotation=20.0, offsets_2=(-10.0, 30.0)),
                                   PoulinFournier(shape="grooves", height=0.6, spacing=1.9, rotation=20.0),
                                   MicroflakeVolume(fibre_tilt=50.0, rotation=20.0), ThinFilmGGX(rotation=20.0),
                                   DiffractionGrating(alpha_x=0.04, alpha_y=0.1, rotation=20.0),
                                   LaminatedCloth(offsets_2=(-10.0, 30.0), rotation=20.0)],
                         ids=repr)
def test_fresh_models_rotation_turns_the_material(model):
    rng = np.random.default_rng(8)
    wi, wv = random_directions(rng, 1000), random_directions(rng, 1000)
    turned = type(model)(**{**vars(model), "rotation": model.rotation + 35.0})
    np.testing.assert_allclose(turned.evaluate(rotate_z(wi, 35), rotate_z(wv, 35)), model.evaluate(wi, wv),
                               rtol=1e-10, atol=1e-14)
    assert not np.allclose(turned.evaluate(wi, wv), model.evaluate(wi, wv))


@pytest.mark.parametrize("shape", ["cylinders", "grooves"])
def test_poulin_fournier_hand_value_at_normal(shape):
    """At normal light and view every point is lit and seen, n·ω = cos α on the arc and r·ω = cos 2α:
    f = [∫ fμ cos²α dα over [−α0, α0] + (d − 2 sin α0) fμ(n)] / d, for cylinders and grooves alike."""
    model = PoulinFournier(rho_d=(0.3, 0.2, 0.1), rho_s=(0.2, 0.3, 0.4), exponent=30.0, shape=shape, height=0.7,
                           spacing=2.3, rotation=12.0, quadrature=48)
    a0 = math.acos(0.3)
    alpha = np.linspace(-a0, a0, 400001)
    trapezoid = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    arc_d = trapezoid(np.cos(alpha) ** 2, alpha) / np.pi
    arc_s = trapezoid(32 / (2 * np.pi) * np.clip(np.cos(2 * alpha), 0, None) ** 30 * np.cos(alpha) ** 2, alpha)
    land = 2.3 - 2 * math.sin(a0)
    expected = (np.array(model.rho_d) * (arc_d + land / np.pi)
                + np.array(model.rho_s) * (arc_s + land * 32 / (2 * np.pi)))
    n = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(model.evaluate(n, n), expected / 2.3, rtol=1e-8)


def test_poulin_fournier_lit_profile_projects_onto_the_period():
    """The lit arcs and land (the shadowing by the neighbours) project onto exactly d cos θ: the
    energy bound's premise.  Across the axis, ∫ n·ω dα = ωb (cos lo − cos hi) + ωz (sin hi − sin lo)
    on cylinders (ωb of the opposite sign on grooves)."""
    rng = np.random.default_rng(9)
    w = random_directions(rng, 4000, max_theta_deg=89.9)
    for shape in ("cylinders", "grooves"):
        for height, spacing in ((1.0, 2.0), (1.0, 3.7), (0.35, 1.6), (0.8, 2.1)):
            model = PoulinFournier(shape=shape, height=height, spacing=spacing)
            lo, hi, x0, x1 = model.lit(w[:, 0], w[:, 2])
            sign = 1.0 if shape == "cylinders" else -1.0
            arc = np.where(hi > lo, sign * w[:, 0] * (np.cos(lo) - np.cos(hi)) + w[:, 2] * (np.sin(hi) - np.sin(lo)), 0)
            np.testing.assert_allclose(arc + np.maximum(x1 - x0, 0) * w[:, 2], spacing * w[:, 2], rtol=1e-9, atol=1e-12)


def test_poulin_fournier_highlight_across_the_cylinders():
    """The cylinders' normals fan out across the axis: the highlight is stretched across it; the
    default Gauss–Legendre order is within 1e-3 of the peak of a 64-node one."""
    model = PoulinFournier(rho_d=0, rho_s=1, exponent=100.0, height=1.0, spacing=2.2, rotation=30.0)
    n = np.array([0.0, 0.0, 1.0])
    across, along = to_cartesian(math.radians(40), math.radians(120)), to_cartesian(math.radians(40), math.radians(30))
    assert model.evaluate(n, across)[0] > 1e4 * model.evaluate(n, along)[0]
    vinyl = FAMILIES["grooves"]["grooves_vinyl_record_165"]
    rng = np.random.default_rng(10)
    wi, wv = random_directions(rng, 3000), random_directions(rng, 3000)
    fine = PoulinFournier(**{**vars(vinyl), "quadrature": 64}).evaluate(wi, wv)
    assert np.max(np.abs(vinyl.evaluate(wi, wv) - fine)) <= 1e-3 * fine.max()


def test_round_seven_families():
    """Round seven's two families (added by someone who ran no reconstruction on them): their models,
    names unlike any other, and tables on the UTIA grid without NaN or negatives."""
    assert {type(m) for m in FRESH["microflake"].values()} == {MicroflakeVolume}
    assert {type(m) for m in FRESH["thinfilm"].values()} == {ThinFilmGGX}
    names = [n for family in FRESH.values() for n in family]
    old = {n for f, family in FAMILIES.items() if f not in FRESH for n in family} | set(DEMO)
    assert len(names) == len(set(names)) == 10 and not set(names) & old
    for family in FRESH.values():
        assert len({m.rotation for m in family.values()}) == 5
    assert {m.fibre_tilt for m in FRESH["microflake"].values()} >= {15.0, 90.0}  # upright piles and lying fibres
    assert min(m.base_k[0] for m in FRESH["thinfilm"].values()) == 0.0  # a dielectric base among the metals
    for name, model in (m for family in FRESH.values() for m in family.items()):
        params = models.model_parameters(model)
        assert params["model"] == type(model).__name__ and "rotation" in params
        values = models.tabulate(model, name=name).values
        assert values.shape == UTIA_GRID.shape + (3,) and np.all(np.isfinite(values)) and np.all(values >= 0), name


def sggx_matrix(tilt, rotation, roughness):
    """S = σ² t tᵀ + (I − t tᵀ) of a fibre tilted by ``tilt`` from the normal towards ``rotation`` (degrees)."""
    t = to_cartesian(math.radians(tilt), math.radians(rotation))
    return roughness ** 2 * np.outer(t, t) + np.eye(3) - np.outer(t, t)


def microflake_by_hand(model, wi, wv):
    """The class formula from the SGGX matrix itself (det S, S⁻¹), not from the closed forms in t."""
    S = sggx_matrix(model.fibre_tilt, model.rotation, model.roughness)
    h = (wi + wv) / np.linalg.norm(wi + wv)
    d = 1 / (math.pi * math.sqrt(np.linalg.det(S)) * (h @ np.linalg.inv(S) @ h) ** 2)
    si, sv = math.sqrt(wi @ S @ wi), math.sqrt(wv @ S @ wv)
    ti, tv = math.exp(-model.optical_depth * si / wi[2]), math.exp(-model.optical_depth * sv / wv[2])
    return (np.array(model.albedo) * d * (1 - ti * tv) / (4 * (si * wv[2] + sv * wi[2]))
            + np.array(model.rho_multiple) * (1 - ti) * (1 - tv) / math.pi + np.array(model.rho_base) * ti * tv / math.pi)


def test_microflake_hand_values():
    """Normal light and view: fibres lying in the surface (t ⊥ n) give D(n) = 1/(π σ), σ(n) = 1; upright
    fibres (t = n) D(n) = σ³/π, σ(n) = σ; an oblique pair against det S and S⁻¹ of the SGGX matrix."""
    n = np.array([0.0, 0.0, 1.0])
    kw = dict(albedo=(0.9, 0.5, 0.2), rho_multiple=(0.3, 0.2, 0.01), rho_base=(0.1, 0.2, 0.3), optical_depth=1.5,
              roughness=0.2)
    lying = MicroflakeVolume(**kw, fibre_tilt=90.0, rotation=25.0)
    t = math.exp(-1.5)
    expected = (np.array(kw["albedo"]) / (math.pi * 0.2) * (1 - t * t) / 8
                + np.array(kw["rho_multiple"]) * (1 - t) ** 2 / math.pi + np.array(kw["rho_base"]) * t * t / math.pi)
    np.testing.assert_allclose(lying.evaluate(n, n), expected, rtol=1e-13)
    upright = MicroflakeVolume(**kw, fibre_tilt=0.0)
    t = math.exp(-1.5 * 0.2)
    expected = (np.array(kw["albedo"]) * 0.2 ** 3 / math.pi * (1 - t * t) / (8 * 0.2)
                + np.array(kw["rho_multiple"]) * (1 - t) ** 2 / math.pi + np.array(kw["rho_base"]) * t * t / math.pi)
    np.testing.assert_allclose(upright.evaluate(n, n), expected, rtol=1e-13)
    tilted = MicroflakeVolume(**kw, fibre_tilt=50.0, rotation=30.0)
    for wi, wv in ((to_cartesian(math.radians(40), math.radians(10)), to_cartesian(math.radians(60), math.radians(200))),
                   (to_cartesian(math.radians(75), math.radians(30)), to_cartesian(math.radians(20), math.radians(95)))):
        np.testing.assert_allclose(tilted.evaluate(wi, wv), microflake_by_hand(tilted, wi, wv), rtol=1e-12)


def test_microflake_projected_area_and_isotropic_limit():
    """σ(ω) = ∫ (ω·m)⁺ D(m) dm over the sphere (what makes the phase function D(h)/(4σ(ωi)) integrate to 1);
    spheres (σ = 1) in a deep layer give the classical single scattering α/(4π (cos θi + cos θv))."""
    x, w = np.polynomial.legendre.leggauss(400)
    m = to_cartesian(np.arccos(x)[:, None], ((np.arange(800) + 0.5) * (2 * np.pi / 800))[None, :])
    weights = w[:, None] * (2 * np.pi / 800)
    rng = np.random.default_rng(11)
    for roughness, tilt in ((0.1, 60.0), (0.4, 0.0), (1.0, 90.0)):
        model = MicroflakeVolume(roughness=roughness, fibre_tilt=tilt, rotation=20.0)
        d = model.distribution(m[..., 0], m[..., 1], m[..., 2])
        for omega in random_directions(rng, 3):
            area = np.sum(d * np.clip(m @ omega, 0, None) * weights)
            assert area == pytest.approx(float(model.projected_area(*omega)), rel=1e-5)  # the kink of (ω·m)⁺
    spheres = MicroflakeVolume(albedo=(0.9, 0.6, 0.3), rho_multiple=0, rho_base=0, optical_depth=200.0, roughness=1.0)
    wi, wv = random_directions(rng, 500, 85.0), random_directions(rng, 500, 85.0)
    expected = np.array(spheres.albedo) / (4 * np.pi * (wi[:, 2:] + wv[:, 2:]))
    np.testing.assert_allclose(spheres.evaluate(wi, wv), expected, rtol=1e-12)


def fresnel_conductor(c, n):
    """Unpolarised Fresnel reflectance from air onto a complex index n at cos θ = c (s and p amplitudes)."""
    nc = np.sqrt(n * n - (1 - c * c) + 0j)
    rs, rp = (c - nc) / (c + nc), (n * n * c - nc) / (n * n * c + nc)
    return 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


def test_thin_film_airy_reflectance():
    """No film (d = 0, or a film of index 1) leaves the base's Fresnel reflectance; at normal incidence a
    quarter-wave film gives ((n3 − n2²)/(n3 + n2²))² and a half-wave film the bare base's ((1 − n3)/(1 + n3))²."""
    c = np.linspace(0.0, 1.0, 21)
    for n in (complex(2.74, 3.81), complex(0.21, 3.9), complex(1.52, 0.0)):
        np.testing.assert_allclose(models._airy_reflectance(c, 2.4, n, 0.0, [550.0], [1.0]), fresnel_conductor(c, n),
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(models._airy_reflectance(c, 1.0, n, 321.0, [480.0], [1.0]), fresnel_conductor(c, n),
                                   rtol=1e-12, atol=1e-15)
    n2, n3, wavelength = 2.3, 1.52, 550.0
    quarter = models._airy_reflectance(np.array(1.0), n2, n3, wavelength / (4 * n2), [wavelength], [1.0])
    half = models._airy_reflectance(np.array(1.0), n2, n3, wavelength / (2 * n2), [wavelength], [1.0])
    assert quarter == pytest.approx(((n3 - n2 ** 2) / (n3 + n2 ** 2)) ** 2, rel=1e-12)
    assert half == pytest.approx(((1 - n3) / (1 + n3)) ** 2, rel=1e-12)


def test_thin_film_hand_value_and_colour_shift():
    """At normal light and view D = 1/(π αx αy), G2 = 1 and h·ωi = 1: f = ρd/π + ρs R/(4π αx αy), R the
    normal-incidence Airy reflectance (r12 = (1 − n2)/(1 + n2), r23 = (n2 − n3)/(n2 + n3)) averaged over
    8 Gauss–Legendre wavelengths per band.  Anodised titanium is blue at normal incidence and its
    colour changes with h·ωi; the 8 wavelengths follow the band mean (96) on the family's films."""
    model = ThinFilmGGX(rho_d=(0.05, 0.02, 0.0), rho_s=(0.9, 0.95, 1.0), film_ior=2.4, film_thickness=55.0,
                        base_ior=(2.74, 2.54, 2.20), base_k=(3.81, 3.43, 3.04), alpha_x=0.06, alpha_y=0.25,
                        rotation=30.0)
    x, w = np.polynomial.legendre.leggauss(8)
    r12 = (1 - 2.4) / (1 + 2.4)
    band = []
    for (lo, hi), n3 in zip(((600, 700), (500, 600), (400, 500)), (2.74 + 3.81j, 2.54 + 3.43j, 2.20 + 3.04j)):
        r23 = (2.4 - n3) / (2.4 + n3)
        z = np.exp(4j * np.pi * 2.4 * 55.0 / (0.5 * (lo + hi) + 0.5 * (hi - lo) * x))
        band.append(np.sum(w / 2 * np.abs((r12 + r23 * z) / (1 + r12 * r23 * z)) ** 2))
    n = np.array([0.0, 0.0, 1.0])
    expected = np.array(model.rho_d) / np.pi + np.array(model.rho_s) * np.array(band) / (4 * np.pi * 0.06 * 0.25)
    np.testing.assert_allclose(model.evaluate(n, n), expected, rtol=1e-12)
    red, green, blue = (r[0] for r in model.reflectance(np.array([1.0])))
    assert blue > green > 2 * red
    shifted = np.array([r[0] for r in model.reflectance(np.array([0.3]))])
    assert np.ptp(shifted / shifted.sum() - np.array([red, green, blue]) / (red + green + blue)) > 0.05
    c = np.linspace(0.1, 1.0, 181)
    x96, w96 = np.polynomial.legendre.leggauss(96)
    for film in FRESH["thinfilm"].values():
        for (lo, hi), eta, k, r8 in zip(models._BANDS, film.base_ior, film.base_k, film.reflectance(c)):
            r96 = models._airy_reflectance(c, film.film_ior, complex(eta, k), film.film_thickness,
                                           0.5 * (lo + hi) + 0.5 * (hi - lo) * x96, w96 / 2)
            assert np.max(np.abs(r8 - r96)) <= 1e-4
        nodes, table = film.reflectance_table()  # what evaluate reads, against the exact R
        anywhere = np.random.default_rng(12).uniform(0.0, 1.0, 20000)
        for exact, tabulated in zip(film.reflectance(anywhere), table):
            assert np.max(np.abs(np.interp(anywhere, nodes, tabulated) - exact)) <= 1e-5


def test_round_eight_families():
    """Round eight's two families (added by someone who ran no reconstruction on them), released into
    generality_families after the self-check's seventh design was frozen; their models, five materials each with rotations spread
    over 0–180°, names unlike any other, and tables on the UTIA grid without NaN or negatives."""
    assert set(EIGHTH) == {"grating", "laminated"} and all(FAMILIES[f] == EIGHTH[f] for f in EIGHTH)
    assert {type(m) for m in EIGHTH["grating"].values()} == {DiffractionGrating}
    assert {type(m) for m in EIGHTH["laminated"].values()} == {LaminatedCloth}
    names = [n for family in EIGHTH.values() for n in family]
    old = {n for f, family in FAMILIES.items() if f not in EIGHTH for n in family} | set(DEMO)
    assert len(names) == len(set(names)) == 10 and not set(names) & old
    for family in EIGHTH.values():
        rotations = sorted(m.rotation for m in family.values())
        assert len(set(rotations)) == 5 and rotations[0] < 30 and rotations[-1] > 150 and max(rotations) < 180
    assert {m.period for m in EIGHTH["grating"].values()} >= {740.0, 1600.0}  # the DVD and CD track pitches
    assert min(m.thread_ior for m in EIGHTH["laminated"].values()) < 1.1  # impregnated cloths among laminates
    for name, model in (m for family in EIGHTH.values() for m in family.items()):
        params = models.model_parameters(model)
        assert params["model"] == type(model).__name__ and "rotation" in params
        values = models.tabulate(model, name=name).values
        assert values.shape == UTIA_GRID.shape + (3,) and np.all(np.isfinite(values)) and np.all(values >= 0), name
        assert values.max() > 1.0, name  # the grid sees a highlight


def bessel_series(m, x, terms=60):
    """J_m(x) = Σ_k (−1)^k (x/2)^(2k+m) / (k! (k+m)!)."""
    return sum((-1) ** k * (x / 2) ** (2 * k + m) / float(math.factorial(k) * math.factorial(k + m)) for k in range(terms))


def test_grating_special_functions():
    """erfc to its stated 1.2e-7; the band average of a Gaussian against a brute-force mean; J_m² against the
    power series, and Σ_m J_m² = 1 (Jacobi–Anger) where the kept orders hold all the power."""
    x = np.linspace(-6.0, 26.0, 3201)
    exact = np.array([math.erfc(v) for v in x])
    assert np.max(np.abs(models._erfc(x) - exact) / exact) <= 1.2e-7
    p = np.linspace(-0.2, 0.8, 201)
    xs = 0.3 + (np.arange(4000) + 0.5) * (0.15 / 4000)  # midpoints
    brute = np.mean(np.exp(-0.5 * ((p[:, None] - xs) / 0.02) ** 2), axis=1) / (0.02 * math.sqrt(2 * math.pi))
    np.testing.assert_allclose(models._band_gauss(p, 0.3, 0.45, 0.02), brute, rtol=2e-6, atol=1e-9)
    assert np.all(models._band_gauss(np.linspace(-50, 50, 1001), 0.3, 0.45, 0.02) >= 0)
    nodes, table = models._bessel_squared_table(24, 6.0)
    for m in (0, 1, 2, 5, 9):
        np.testing.assert_allclose(table[m], bessel_series(m, nodes) ** 2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(table[0] + 2 * table[1:].sum(axis=0), 1.0, rtol=0, atol=1e-12)


def test_grating_orders_where_the_grating_equation_puts_them():
    """Order m of wavelength λ leaves at (ωi + ωv)·g = m λ/d (the grating equation), widened by g_σ and averaged
    over the channel's band [λ0, λ1]: at p = (ωi + ωv)·g, q = 0 a channel is ρg F(h·ωi) J_m(ψ)² g_σ(0)
    (erf((p − m λ0/d)/√2σ) − erf((p − m λ1/d)/√2σ)) / (2 m (λ1 − λ0)/d), ψ = 2π a (cos θi + cos θv)/λc, and
    no other order of that channel reaches it; at normal and oblique light, at the band's centre, its
    edges and beyond them."""
    d, a, sigma = 1500.0, 60.0, 0.02
    model = DiffractionGrating(rho_d=0.0, rho_s=0.0, rho_grating=(0.9, 0.8, 0.7), period=d, depth=a, width=sigma,
                               rotation=30.0)
    g = np.array([-math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0])  # across the grooves
    for c, ((lo, hi), n, k) in enumerate(zip(models._BANDS, model.base_ior, model.base_k)):
        centre = 0.5 * (lo + hi)
        for wi in (np.array([0.0, 0.0, 1.0]), to_cartesian(math.asin(0.3), math.radians(30 + 90))):
            for m in (1, -1, 2):
                for lam in (centre, lo, hi, lo - 20.0, hi + 20.0):
                    p = m * lam / d
                    t = p - wi @ g  # ωv·g
                    wv = t * g + np.array([0, 0, math.sqrt(1 - t * t)])
                    cos_d = 0.5 * np.linalg.norm(wi + wv)
                    psi = 2 * math.pi * a * (wi[2] + wv[2]) / centre
                    x0, x1 = sorted((m * lo / d, m * hi / d))
                    band = (math.erf((p - x0) / (math.sqrt(2) * sigma)) - math.erf((p - x1) / (math.sqrt(2) * sigma))
                            ) / (2 * (x1 - x0))
                    expected = (model.rho_grating[c] * fresnel_conductor(cos_d, complex(n, k))
                                * bessel_series(abs(m), psi) ** 2 * band / (sigma * math.sqrt(2 * math.pi)))
                    assert model.evaluate(wi, wv)[c] == pytest.approx(expected, rel=1e-6)


def test_grating_mirror_limit_and_albedo():
    """A flat relief (a = 0) leaves the zero order alone: f = ρg F(h·ωi) g_σ(p) g_σ(q), whose albedo at normal
    light is ρg F(1) up to the variation of F over the lobe; a relief moves the power into the orders: the
    albedo is the sum of the propagating orders' F J_m(ψ)² (the evanescent orders' share is lost, as in
    scalar theory)."""
    flat = DiffractionGrating(rho_d=0.0, rho_s=0.0, rho_grating=1.0, depth=0.0, width=0.03, rotation=10.0)
    rng = np.random.default_rng(13)
    wi, wv = random_directions(rng, 2000), random_directions(rng, 2000)
    s = wi + wv
    q, p = models._rotate(s[:, 0], s[:, 1], 10.0)
    gauss = np.exp(-0.5 * (p * p + q * q) / 0.03 ** 2) / (2 * math.pi * 0.03 ** 2)
    for c in range(3):
        fres = fresnel_conductor(0.5 * np.linalg.norm(s, axis=1), complex(flat.base_ior[c], flat.base_k[c]))
        np.testing.assert_allclose(flat.evaluate(wi, wv)[:, c], fres * gauss, rtol=1e-12, atol=1e-20)
    normal = np.array([0.0, 0.0, 1.0])
    f1 = np.array([fresnel_conductor(1.0, complex(n, k)) for n, k in zip(flat.base_ior, flat.base_k)])
    np.testing.assert_allclose(models.directional_albedo(flat, normal, *FINE), f1, rtol=2e-3)
    deep = DiffractionGrating(**{**vars(flat), "depth": 100.0, "period": 750.0, "width": 0.02})
    assert deep.evaluate(normal, normal)[1] < 0.5 * flat.evaluate(normal, normal)[1]
    # d = 750 nm: only the orders 0 and ±1 propagate; their band-averaged power F J_m(ψc)² is the albedo
    expected = []
    for (lo, hi), n, k in zip(models._BANDS, deep.base_ior, deep.base_k):
        lam = lo + (np.arange(400) + 0.5) * (hi - lo) / 400
        sin_v = lam / 750.0
        cos_v = np.sqrt(1 - sin_v ** 2)
        first = fresnel_conductor(0.5 * np.hypot(sin_v, 1 + cos_v), complex(n, k))
        first = first * bessel_series(1, 2 * np.pi * 100.0 * (1 + cos_v) / (0.5 * (lo + hi))) ** 2
        zero = fresnel_conductor(1.0, complex(n, k)) * bessel_series(0, 4 * np.pi * 100.0 / (0.5 * (lo + hi))) ** 2
        expected.append(zero + 2 * np.mean(first))
    np.testing.assert_allclose(models.directional_albedo(deep, normal, *FINE), expected, rtol=5e-3)


def test_laminated_cloth_hand_value_at_normal():
    """At normal light and view the coat's GGX gives F0 / (4π α²), F0 = ((η − 1)/(η + 1))², and the cloth is
    seen unrefracted through (1 − F0)² e^{−2τ} / η²."""
    model = LaminatedCloth(albedo_1=(0.5, 0.3, 0.1), albedo_2=(0.2, 0.3, 0.4), offsets_1=(0.0, 15.0),
                           offsets_2=(-10.0,), coat_ior=1.5, coat_roughness=0.1, coat_absorption=(0.1, 0.2, 0.4),
                           rotation=25.0)
    n = np.array([0.0, 0.0, 1.0])
    f0 = (0.5 / 2.5) ** 2
    tau = np.array(model.coat_absorption)
    expected = f0 / (4 * math.pi * 0.01) + (1 - f0) ** 2 * np.exp(-2 * tau) * model.cloth().evaluate(n, n) / 2.25
    np.testing.assert_allclose(model.evaluate(n, n), expected, rtol=1e-12)


def test_laminated_cloth_without_a_coat_is_the_cloth():
    """η = 1 and no absorption: no refraction, no Fresnel, no compression, no coat reflection."""
    model = LaminatedCloth(coat_ior=1.0, coat_absorption=0.0, offsets_2=(-10.0, 30.0), rotation=50.0)
    rng = np.random.default_rng(14)
    wi, wv = random_directions(rng, 3000), random_directions(rng, 3000)
    np.testing.assert_allclose(model.evaluate(wi, wv), model.cloth().evaluate(wi, wv), rtol=1e-9, atol=1e-12)


def test_laminated_cloth_highlight_moves_by_snell():
    """A thread bent out of the surface by u = 10°, lit along the normal, mirrors the light to θ' = −2u along
    the thread; under a coat of index η that direction leaves at asin(η sin 2u) = 30.87° (η = 1.5) instead of
    20°.  Bent by 25°, the highlight lies at 50°, beyond the critical angle 41.8°: the coat traps it."""
    def peak(model, lo, hi):
        theta = np.radians(np.linspace(lo, hi, 4001))
        wv = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1)
        f = model.evaluate(np.array([0.0, 0.0, 1.0]), wv)[:, 0]
        return math.degrees(theta[np.argmax(f)]), f.max()
    thread = dict(albedo_1=0.0, albedo_2=0.0, coverage_1=1.0, coverage_2=0.0, offsets_2=(0.0,), thread_ior=1.5,
                  isotropic=0.0, width_surface=1.0, width_volume=2.0, coat_roughness=0.005, coat_absorption=0.0)
    bent = LaminatedCloth(offsets_1=(10.0,), coat_ior=1.5, **thread)
    assert peak(bent.cloth(), -40, -10)[0] == pytest.approx(-20.0, abs=0.3)
    assert peak(bent, -40, -10)[0] == pytest.approx(-math.degrees(math.asin(1.5 * math.sin(math.radians(20)))), abs=0.3)
    steep = LaminatedCloth(offsets_1=(25.0,), coat_ior=1.5, **thread)
    assert peak(steep, -89, -15)[1] < 1e-3 * peak(steep.cloth(), -89, -15)[1]


class _LayerOnly:
    """A :class:`LaminatedCloth` without its coat's reflection (for :func:`models.directional_albedo`)."""

    def __init__(self, model):
        self.model = model

    def evaluate(self, wi, wv):
        wi, wv = np.broadcast_arrays(np.asarray(wi, float), np.asarray(wv, float))
        r = self.model.coat_roughness
        coat = GGX(rho_d=0.0, rho_s=1.0, f0=1.0, alpha_x=r, alpha_y=r).evaluate(wi, wv)[..., 0]
        cos_d = 0.5 * np.linalg.norm(wi + wv, axis=-1)
        return self.model.evaluate(wi, wv) - (coat * models._fresnel_dielectric(self.model.coat_ior, cos_d))[..., None]


def test_laminated_cloth_layer_within_the_light_let_in():
    """The cloth seen through the coat reflects at most the light the coat lets in, (1 − F(η, cos θi)) times
    the cloth's albedo at the refracted direction (cos θv dωv = η² cos θv' dωv' maps the outside hemisphere
    onto the cone inside the critical angle), and light from the cone outside it never returns."""
    model = EIGHTH["laminated"]["laminated_pu_nylon_taffeta_red_0"]
    eta = model.coat_ior
    for theta in (0.0, 50.0, 80.0):
        wi = to_cartesian(math.radians(theta), math.radians(model.rotation + 30.0))
        inside = np.array([wi[0] / eta, wi[1] / eta, math.sqrt(1 - (wi[0] ** 2 + wi[1] ** 2) / eta ** 2)])
        layer = models.directional_albedo(_LayerOnly(model), wi, *COARSE)
        cloth = models.directional_albedo(model.cloth(), inside, *COARSE)
        let_in = 1 - models._fresnel_dielectric(eta, wi[2])
        assert np.all(layer <= 1.01 * let_in * cloth) and np.all(layer > 0.3 * let_in * cloth)
