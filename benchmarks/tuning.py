"""The material sets: tuning materials, the demo set and the generality families.

Defaults of the reconstruction methods are chosen on the tuning materials (``tune_*.py``) and
then reported on :func:`core.models.demo_materials` as well, so no default is tuned on the
evaluation set alone.  Parameters span narrower and wider lobes, other axis angles, more and
less sheen.  The families of :func:`core.models.generality_families` (``fibre``, ``retro``,
``paint``, ``woven``, ``velvet``, ``ggx``, ``kajiya``, ``lafortune``, ``principled``, ``sheen``,
``microcylinder``, ``grooves``, ``microflake``, ``thinfilm``) are for reporting only: nothing may be
tuned on them.
"""

from brdf_slices.core import models
from brdf_slices.core.slices import simulate


def tuning_materials():
    """name -> model: four fabrics, two Ward and two Ashikhmin–Shirley metals, a near-isotropic one."""
    F, W, A = models.Fabric, models.Ward, models.AshikhminShirley
    return {
        "tune_fabric_fine_10": F(rho_d=(0.20, 0.10, 0.05), rho_warp=(0.45, 0.20, 0.10), rho_weft=(0.15, 0.15, 0.30),
                                 width_warp=0.03, width_weft=0.05, falloff=0.7, rho_sheen=(0.05, 0.05, 0.05),
                                 rotation=10.0),
        "tune_fabric_wide_75": F(rho_d=(0.10, 0.20, 0.20), rho_warp=(0.25, 0.25, 0.20), rho_weft=(0.20, 0.20, 0.20),
                                 width_warp=0.15, width_weft=0.18, falloff=0.5, rho_sheen=(0.20, 0.15, 0.15),
                                 sheen_exponent=5.0, rotation=75.0),
        "tune_fabric_sheen_50": F(rho_d=(0.15, 0.05, 0.10), rho_warp=(0.20, 0.05, 0.15), rho_weft=(0.15, 0.05, 0.10),
                                  width_warp=0.12, width_weft=0.20, falloff=0.45, rho_sheen=(0.35, 0.20, 0.30),
                                  sheen_exponent=3.5, rotation=50.0),
        "tune_fabric_skew_160": F(rho_d=(0.05, 0.05, 0.20), rho_warp=(0.35, 0.35, 0.40), rho_weft=(0.30, 0.10, 0.10),
                                  width_warp=0.05, width_weft=0.08, falloff=0.8, rho_sheen=(0.05, 0.05, 0.05),
                                  rotation=160.0, axis_angle=70.0),
        "tune_ward_aluminium_25": W(rho_d=(0.03, 0.03, 0.03), rho_s=(0.70, 0.70, 0.72), alpha_x=0.08, alpha_y=0.40,
                                    rotation=25.0),
        "tune_ward_copper_100": W(rho_d=(0.05, 0.02, 0.01), rho_s=(0.60, 0.35, 0.25), alpha_x=0.12, alpha_y=0.25,
                                  rotation=100.0),
        "tune_as_titanium_70": A(rd=(0.05, 0.05, 0.06), rs=(0.55, 0.50, 0.45), nu=400.0, nv=40.0, rotation=70.0),
        "tune_as_lacquer_0": A(rd=(0.30, 0.05, 0.05), rs=(0.10, 0.10, 0.10), nu=200.0, nv=80.0, rotation=0.0),
        "tune_near_isotropic_5": W(rho_d=(0.25, 0.25, 0.30), rho_s=(0.15, 0.15, 0.15), alpha_x=0.25, alpha_y=0.28,
                                   rotation=5.0),
    }


TUNING_SETS = ("tuning", "demo")
REPORT_SETS = tuple(models.generality_families())
SETS = TUNING_SETS + REPORT_SETS
# the device mode of paper Fig. 3: a few elevation pairs measured (α = β = 180°)
DEVICE_PAIRS = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0), (30.0, 60.0), (60.0, 60.0)]


def materials(which):
    """name -> model of one set: ``tuning``, ``demo``, or a generality family (:data:`REPORT_SETS`)."""
    if which == "tuning":
        return tuning_materials()
    if which == "demo":
        return models.demo_materials()
    families = models.generality_families()
    if which not in families:
        raise ValueError(f"unknown material set {which!r}; available: {', '.join(SETS)}")
    return families[which]


def tables(which="tuning"):
    """[(name, reference table, simulated UTIA measurement)] of one set (:func:`materials`)."""
    mats = materials(which)
    out = []
    for name, model in mats.items():
        ref = models.tabulate(model, name=name)
        out.append((name, ref, simulate(ref)))
    return out
