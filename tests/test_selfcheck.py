"""The self-check (core/reconstruct/selfcheck.py): a bootstrap on the reconstruction itself."""

import json

import numpy as np
import pytest

from brdf_slices.core import metrics, models
from brdf_slices.core.brdf import UTIA_GRID, TabulatedBRDF
from brdf_slices.core.reconstruct import reconstruct, selfcheck
from brdf_slices.core.slices import measurement_plan, simulate

selfcheck_module = __import__("sys").modules["brdf_slices.core.reconstruct.selfcheck"]


def lift(m, rec=None):
    """dB the ruled bootstrap raised the self-check's figure by (0 where it has none)."""
    sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, "halfvector", rec)
    both = selfcheck_module.combined(sse, ruled, selfcheck_module.RULED_PENALTY["halfvector"])
    return float(10 * np.log10(np.sum(sse) / np.sum(both)))


def short(check):
    """dB the axial and the extrapolation agreements fall short of the fitted sets' least (0 where
    there are none)."""
    return (selfcheck_module.agreement_shortfall(check["axial_agreement_db"], check["method"])
            + beyond(check))


def beyond(check):
    """dB the extrapolation agreement falls short of the fitted sets' least (0 where it has none)."""
    return selfcheck_module.agreement_shortfall(check["extrapolation_agreement_db"], check["method"],
                                                selfcheck_module.EXTRAPOLATION_AGREEMENT)


@pytest.fixture(scope="module")
def fabric():
    ref = models.tabulate(models.demo_fabric(), name="demo_fabric")
    return ref, simulate(ref)


def test_prediction_within_its_band(fabric):
    """The calibrated prediction holds the truth within the ± it states (demo fabric and a metal)."""
    steel = models.tabulate(models.demo_materials()["metal_brushed_steel"])
    for ref, m in (fabric, (steel, simulate(steel))):
        for method in ("halfvector", "linear"):
            check = selfcheck(m, method)
            true = metrics.psnr(ref.values, reconstruct(m, method).values)
            assert check["calibrated"] and check["method"] == method
            assert abs(check["predicted_psnr_db"] - true) <= check["uncertainty_db"], (ref.name, method, check)
            offset, band = selfcheck_module.CALIBRATION[method]
            assert check["predicted_psnr_db"] == pytest.approx(check["bootstrap_psnr_db"] + offset, abs=0.011)
            room = check["rule_room_db"] or 0.0
            assert (room > 0) == (method == "halfvector")  # the front rule's room (halfvector only)
            up = lift(m) if method == "halfvector" else 0.0
            widened = band + selfcheck_module.WIDENING * (abs(check["disagreement_db"]) + room + up + short(check))
            assert check["uncertainty_db"] == pytest.approx(widened, abs=0.011)


def test_result_shape_and_json(fabric):
    _, m = fabric
    check = selfcheck(m)
    assert set(check) == {"method", "calibrated", "predicted_psnr_db", "uncertainty_db", "bootstrap_psnr_db",
                          "disagreement_db", "sharpening_db", "rule_change_db", "rule_room_db", "axial_agreement_db", "extrapolation_agreement_db",
                          "unmeasured_agreement_db", "mirror_room_db", "held_out_psnr_db",
                          "relative_rms", "per_class",
                          "worst_pair", "note"}
    assert set(check["per_class"]) <= {0.0, 15.0, 30.0, 45.0, 60.0} and check["per_class"]
    assert all(np.isfinite(v) for v in check["per_class"].values())
    assert check["worst_pair"][0] in UTIA_GRID.theta and check["worst_pair"][1] in UTIA_GRID.theta
    assert check["relative_rms"] == pytest.approx(10 ** (-check["predicted_psnr_db"] / 20), rel=1e-3)
    assert check["held_out_psnr_db"] < check["predicted_psnr_db"]  # held-out slices: the pessimistic figure
    assert "dB" in check["note"] and json.loads(json.dumps(check))["method"] == "halfvector"


def test_reconstruction_passed_in_gives_the_same(fabric):
    _, m = fabric
    rec = reconstruct(m)
    assert selfcheck(m, reconstruction=rec) == selfcheck(m)


def test_bootstrap_turns_the_reconstruction(fabric):
    """The turned table is R rotated by 60° (8 azimuth steps) about the normal, exactly; the
    pooled errors are those of the variants."""
    from brdf_slices.core.brdf import TabulatedBRDF
    _, m = fabric
    rec = reconstruct(m)
    turned, again = selfcheck_module.bootstrap(m, "halfvector", reconstruction=rec)
    assert np.array_equal(turned, np.roll(rec.values, (8, 8), axis=(1, 3)))
    assert again.shape == turned.shape and not np.array_equal(again, turned)
    sse, count = selfcheck_module.bootstrap_errors(m, "halfvector", reconstruction=rec, variants=[(60.0, 1)])
    assert sse.shape == (6, 6) and count == turned.size
    assert np.sum(sse) == pytest.approx(np.sum((again - turned) ** 2), rel=1e-12)
    # pooled: the shifted variants, where θi = θv their mean with the unshifted ones
    per = {v: selfcheck_module.bootstrap_errors(m, "halfvector", reconstruction=rec, variants=[v])[0]
           for v in selfcheck_module.VARIANTS + selfcheck_module.KEEP_VARIANTS}
    assert selfcheck_module.KEEP_VARIANTS == tuple((r, 0) for r, _ in selfcheck_module.VARIANTS)
    shifted = sum(per[v] for v in selfcheck_module.VARIANTS)
    kept = sum(per[v] for v in selfcheck_module.KEEP_VARIANTS)
    equal = np.eye(6, dtype=bool)
    total = np.sum(np.where(equal, (shifted + kept) / 2, shifted))
    pooled, pooled_count, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=rec)
    assert np.sum(pooled) == pytest.approx(total, rel=1e-12) and pooled_count == count * len(selfcheck_module.VARIANTS)
    # the self-check bootstraps halfvector without the front rule (BOOTSTRAP_PARAMS) on R made without
    # the isotropic choices either (STAND_IN_PARAMS), pooling the bootstraps of R with those of the
    # sharpened stand-in, half and half
    assert selfcheck_module.BOOTSTRAP_PARAMS["halfvector"] == {"front_ratio": 0.0}
    base, params = selfcheck_module.stand_in(m, "halfvector", rec)
    assert params == {"front_ratio": 0.0} and not np.array_equal(base.values, rec.values)
    np.testing.assert_array_equal(base.values, reconstruct(m, front_ratio=0.0, isotropic_ratio=0.0).values)
    total, _, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=base, **params)
    sharp_table = TabulatedBRDF(m.grid, selfcheck_module.sharpened(base.values, m.grid), channels=m.channels)
    sharp, _, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=sharp_table, **params)
    peak = np.max(np.abs(m.samples()))
    # and, per subspace, the smaller of that and the penalised errors of the bootstrap with the rule on rec
    ruled, _, _, _ = selfcheck_module.bootstrap_pool(m, "halfvector", rec, True)
    both = selfcheck_module.combined(0.5 * (total + sharp), ruled, selfcheck_module.RULED_PENALTY["halfvector"])
    expected = 10 * np.log10(peak ** 2 / (np.sum(both) / pooled_count))
    check = selfcheck(m, reconstruction=rec)
    assert check["bootstrap_psnr_db"] == pytest.approx(expected, abs=0.006)
    assert check["sharpening_db"] == pytest.approx(10 * np.log10(np.sum(sharp) / np.sum(total)), abs=0.006)
    shifted, _ = selfcheck_module.bootstrap_errors(m, "halfvector", base, selfcheck_module.VARIANTS, **params)
    kept, _ = selfcheck_module.bootstrap_errors(m, "halfvector", base, selfcheck_module.KEEP_VARIANTS, **params)
    disagreement = 10 * np.log10(shifted.sum() / np.where(equal, kept, shifted).sum())
    assert check["disagreement_db"] == pytest.approx(disagreement, abs=0.006)
    # a method the parameters leave alone is bootstrapped on the reconstruction given
    lin = reconstruct(m, "linear")
    assert selfcheck_module.stand_in(m, "linear", lin) == (lin, {})
    # halfvector asked for without its rule still gets R without the isotropic choices
    again, again_params = selfcheck_module.stand_in(m, "halfvector", base, front_ratio=0.0)
    assert again_params == {"front_ratio": 0.0} and again is not base
    np.testing.assert_array_equal(again.values, base.values)


def test_bootstrap_keeps_the_rules_chosen_on_the_data():
    """A material where halfvector switches rules in some subspaces: the bootstrap applies the
    choices made on the real measurement (``apply(..., choices=)``), not those the turned table
    would suggest."""
    from brdf_slices.core.brdf import TabulatedBRDF
    from brdf_slices.core.reconstruct import prepare
    from brdf_slices.core.reconstruct.operator import channel_major
    from brdf_slices.core.slices import plan_of
    ref = models.tabulate(models.generality_families()["retro"]["retro_tape_yellow_100"])
    m = simulate(ref)
    chosen = prepare(m).choices(channel_major(m.samples(), m.n_samples).T)
    assert chosen  # the retro-reflector switches rules
    rec = reconstruct(m)
    turned, again = selfcheck_module.bootstrap(m, "halfvector", rotation=60.0, shift=1, reconstruction=rec)
    table = TabulatedBRDF(m.grid, turned, channels=m.channels)
    shifted = simulate(table, m.alpha, m.beta + m.grid.phi_step, plan=plan_of(m))
    op = prepare(shifted)
    np.testing.assert_array_equal(again, op.apply(shifted.samples(), choices=chosen))
    assert op.choices(channel_major(shifted.samples(), shifted.n_samples).T) != chosen  # choosing again differs


def test_retro_peak_widens_the_band():
    """A retro-reflector peaks at ωi = ωv, which the real diagonal slices measure where θi = θv
    and the shifted bootstraps miss: on R with its isotropic choices the two bootstraps disagree
    by several dB (on the self-check's stand-in the isotropic subspaces' errors outweigh it); the ±
    widens by half the disagreement and the rule's room; the demo fabric hardly disagrees."""
    ref = models.tabulate(models.RetroReflector(rho_d=0.2, rho_retro=0.5, width_u=0.1, width_v=0.15, rotation=20.0))
    m = simulate(ref)
    params = selfcheck_module.BOOTSTRAP_PARAMS["halfvector"]
    _, _, disagreement = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=reconstruct(m, **params), **params)
    assert disagreement > 3
    check = selfcheck(m)
    band = selfcheck_module.CALIBRATION["halfvector"][1]
    assert check["uncertainty_db"] == pytest.approx(band + selfcheck_module.WIDENING * (
        abs(check["disagreement_db"]) + check["rule_room_db"] + lift(m) + short(check)), abs=0.011)
    fabric = selfcheck(simulate(models.tabulate(models.demo_fabric())))
    assert abs(fabric["disagreement_db"]) < 1


def test_isotropic_subspaces_are_tested_on_a_stand_in_without_them():
    """A woven cloth read by the isotropic rule in several subspaces: R is made without those
    choices (the rows' reading differs there, equal elsewhere), the bootstrap still applies them,
    and the bootstrap is worse than that of R with them (which is blind to their anisotropy)."""
    from brdf_slices.core.reconstruct import prepare
    ref = models.tabulate(models.generality_families()["woven"]["woven_polyester_twill_100"])
    m = simulate(ref)
    chosen = dict(prepare(m, front_ratio=0.0).choices(m.samples()))
    iso = [key for key, rule in chosen.items() if rule == "isotropic"]
    assert len(iso) >= 3
    base, params = selfcheck_module.stand_in(m, "halfvector", None)
    with_them = reconstruct(m, **params)
    changed = np.any(base.values != with_them.values, axis=(1, 3, 4))
    assert all(changed[a, b] for a, b in iso) and not changed[0, :].any()
    assert set(zip(*np.nonzero(np.triu(changed)))) <= set(chosen)   # only where a rule was chosen
    sse, count, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=base, **params)
    blind, _, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=with_them, **params)
    assert 10 * np.log10(np.sum(sse) / np.sum(blind)) > 2


def test_front_rule_room():
    """The ± widens by half the rule's room −10 log10(1 − q), q = (rule change)/(expected error
    without the rule), capped: large on a velvet, where the rule changes the table by as much as that
    error, small on the demo fabric; the change is the mean squared difference of the two tables."""
    room = selfcheck_module.rule_room
    assert room(40.0, 60.0, 0.0) == pytest.approx(-10 * np.log10(1 - 0.01))
    assert room(40.0, 30.0, 0.0) == pytest.approx(-10 * np.log10(1 - selfcheck_module.RULE_CAP))
    assert room(40.0, np.inf, -4.0) == 0.0 and room(np.inf, np.inf, -4.0) == 0.0
    assert room(np.inf, 50.0, -4.0) == room(40.0, 20.0, 0.0) == pytest.approx(-10 * np.log10(1 - selfcheck_module.RULE_CAP))
    ref = models.tabulate(models.generality_families()["velvet"]["velvet_microfibre_grey_125"])
    m = simulate(ref)
    rec = reconstruct(m)
    check = selfcheck(m, reconstruction=rec)
    diff = np.mean((rec.values - reconstruct(m, front_ratio=0.0).values) ** 2)
    assert check["rule_change_db"] == pytest.approx(10 * np.log10(np.max(np.abs(m.samples())) ** 2 / diff), abs=0.006)
    sse, _, count, _, _, _ = selfcheck_module.bootstrap_parts(m, "halfvector", rec)   # the rule-less bootstrap
    unruled = 10 * np.log10(np.max(np.abs(m.samples())) ** 2 / (np.sum(sse) / count))
    assert check["rule_room_db"] == pytest.approx(room(unruled, check["rule_change_db"],
                                                       selfcheck_module.CALIBRATION_UNRULED["halfvector"]), abs=0.02)
    assert check["rule_room_db"] > 5 and selfcheck(simulate(models.tabulate(models.demo_fabric())))["rule_room_db"] < 3
    assert selfcheck(m, "linear")["rule_room_db"] is None


def test_combined_takes_the_smaller_error_per_subspace():
    """Per subspace the rule-less error or the ruled one times 10^(penalty/10), whichever is smaller."""
    sse, ruled = np.array([[4.0, 1.0], [2.0, 8.0]]), np.array([[1.0, 1.0], [0.1, 0.5]])
    np.testing.assert_allclose(selfcheck_module.combined(sse, ruled, 3.0),
                               [[10 ** 0.3, 1.0], [0.1 * 10 ** 0.3, 0.5 * 10 ** 0.3]])
    assert selfcheck_module.combined(sse, None, 3.0) is sse
    np.testing.assert_array_equal(selfcheck_module.combined(sse, ruled, 100.0), sse)


def test_ruled_bootstrap_raises_a_sheen():
    """A Charlie sheen, on which the front rule gains ~20 dB (against +2.6 dB on the tuning set):
    the bootstrap with the rule beats the rule-less one by far more than its penalty in the
    equal-elevation subspaces, so the combined bootstrap, and the prediction, rise by several dB
    towards the truth (still below it) and the ± widens by half that lift; on the demo fabric, where the rule gains as on the tuning set, by little;
    other plans have no ruled bootstrap."""
    ref = models.tabulate(models.generality_families()["sheen"]["sheen_wool_red_5"])
    m = simulate(ref)
    rec = reconstruct(m)
    check = selfcheck(m, reconstruction=rec)
    band = selfcheck_module.CALIBRATION["halfvector"][1]
    assert check["uncertainty_db"] == pytest.approx(band + selfcheck_module.WIDENING * (
        abs(check["disagreement_db"]) + check["rule_room_db"] + lift(m, rec) + short(check)), abs=0.011)
    sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, "halfvector", rec)
    peak = np.max(np.abs(m.samples()))
    unruled = 10 * np.log10(peak ** 2 / (np.sum(sse) / count))
    assert check["bootstrap_psnr_db"] > unruled + 5
    assert check["predicted_psnr_db"] < metrics.psnr(ref.values, rec.values)   # nearer the truth, still below it
    theta = m.grid.theta
    equal = np.eye(theta.size, dtype=bool) & (theta[:, None] > 0)
    assert np.all(10 ** (selfcheck_module.RULED_PENALTY["halfvector"] / 10) * ruled[equal] < sse[equal])
    fabric = simulate(models.tabulate(models.demo_fabric()))
    assert 0 <= lift(fabric) < 1.5
    assert selfcheck_module.bootstrap_parts(simulate(ref, alpha=90.0, beta=90.0), "halfvector")[1] is None


def test_line_sums():
    """Sums over the azimuth lines φi − φv = k Δφ of each subspace, checked by brute force."""
    rng = np.random.default_rng(3)
    table = rng.uniform(0.0, 1.0, (3, 8, 3, 8, 2))
    out = selfcheck_module.line_sums(table)
    assert out.shape == (3, 3, 8)
    for a, b, k in ((0, 0, 0), (1, 2, 3), (2, 1, 7)):
        assert out[a, b, k] == pytest.approx(sum(table[a, p, b, (p - k) % 8].sum() for p in range(8)), rel=1e-12)
    np.testing.assert_allclose(out.sum(-1), table.sum(axis=(1, 3, 4)), rtol=1e-12)


def test_axial_agreement():
    """The figure is the mean squared difference of R and linear within AXIAL_BAND lines of the axial
    line (θi, θv > 0) over the bootstrap error there; R = linear gives no agreement to measure but an
    infinite shortfall, capped; a woven poplin, whose hidden error lies beside the axial line,
    falls short of the fitted sets and its ± widens by WIDENING × that; a fitted material does not."""
    ref = models.tabulate(models.generality_families()["woven"]["woven_cotton_poplin_10"])
    m = simulate(ref)
    rec, lin = reconstruct(m), reconstruct(m, "linear")
    n, band = m.grid.phi.size, selfcheck_module.AXIAL_BAND
    lines = np.zeros((6, 6, n))
    lines[1:, 1:, n // 2 - band:n // 2 + band + 1] = 2.0   # α = 180°: the axial line is k = n/2
    lines[0, :, :] = lines[:, 0, :] = 100.0                 # θ = 0 subspaces are left out
    d = selfcheck_module.line_sums((rec.values - lin.values) ** 2)[1:, 1:, n // 2 - band:n // 2 + band + 1].sum() / rec.values.size
    expected = 10 * np.log10(d / (2.0 * 25 * (2 * band + 1) / 10.0))
    assert selfcheck_module.axial_agreement(m, rec, lines, 10.0) == pytest.approx(expected, rel=1e-9)
    assert selfcheck_module.axial_agreement(m, lin, lines, 10.0) == -np.inf
    assert selfcheck_module.agreement_shortfall(-np.inf, "halfvector") == selfcheck_module.AGREEMENT_CAP
    assert selfcheck_module.axial_agreement(m, lin, 0 * lines, 10.0) is None
    assert selfcheck_module.agreement_shortfall(None, "halfvector") == 0.0
    assert selfcheck_module.agreement_shortfall(0.0, "linear") == 0.0
    check = selfcheck(m, reconstruction=rec)
    sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, "halfvector", rec, lines=True)
    both = selfcheck_module.combined(sse, ruled, selfcheck_module.RULED_PENALTY["halfvector"])
    assert both.shape == (6, 6, n) and check["axial_agreement_db"] == pytest.approx(
        selfcheck_module.axial_agreement(m, rec, both, count), abs=0.006)
    assert short(check) - beyond(check) > 3 and "beside the mirror line" in check["note"]
    band_db = selfcheck_module.CALIBRATION["halfvector"][1]
    assert check["uncertainty_db"] == pytest.approx(band_db + selfcheck_module.WIDENING * (
        abs(check["disagreement_db"]) + check["rule_room_db"] + lift(m, rec) + short(check)), abs=0.011)
    assert abs(check["predicted_psnr_db"] - metrics.psnr(ref.values, rec.values)) <= check["uncertainty_db"]
    steel = simulate(models.tabulate(models.demo_materials()["metal_brushed_steel"]))
    fitted = selfcheck(steel)
    assert short(fitted) == 0.0 and "beside the mirror line" not in fitted["note"]


def half_elevation(ti, tv, u):
    """Degrees of ωh's elevation for light at (θi, u) and view at (θv, 0), brute force."""
    wi = np.array([np.sin(np.radians(ti)) * np.cos(np.radians(u)), np.sin(np.radians(ti)) * np.sin(np.radians(u)),
                   np.cos(np.radians(ti))])
    h = wi + np.array([np.sin(np.radians(tv)), 0.0, np.cos(np.radians(tv))])
    return np.degrees(np.arccos(h[2] / np.linalg.norm(h)))


def test_extrapolated_lines():
    """The lines above every swept half-vector elevation: on the UTIA plan the axial slices and those
    with θ = 0 sweep 0–37.5°; the mask holds exactly the lines of a larger elevation (brute force);
    at α = 90° the axial slices sweep others, and the mask follows them."""
    m = simulate(models.tabulate(models.demo_fabric()))
    np.testing.assert_allclose(np.degrees(selfcheck_module.swept_elevations(m)), [0, 7.5, 15, 22.5, 30, 37.5], atol=1e-9)
    for plan, top in ((m, 37.5), (simulate(models.tabulate(models.demo_fabric()), 90.0, 90.0), None)):
        mask = selfcheck_module.extrapolated_lines(plan)
        top = np.degrees(selfcheck_module.swept_elevations(plan)).max() if top is None else top
        theta, n = plan.grid.theta, plan.grid.phi.size
        brute = np.array([[[half_elevation(a, b, k * plan.grid.phi_step) > top + 1e-6 for k in range(n)]
                           for b in theta] for a in theta])
        np.testing.assert_array_equal(mask, brute)
    mask = selfcheck_module.extrapolated_lines(m)
    assert mask[3, 3, 0] and not mask[3, 3, 24] and not mask[0, 5].any() and mask[1, 5, 0] and not mask[1, 5, 24]
    assert not mask[:3, :3].any() and mask.sum() == 463


def test_swept_elevations_need_three_samples():
    """A slice of fewer than SWEPT_MIN samples sweeps nothing: with the (0°, 75°) slices (θh 37.5°, the
    highest swept on the UTIA plan) cut to one or two samples the highest swept elevation is 30° and
    more lines count as extrapolated (a single sample of spread 0 used to count); with three, 37.5°."""
    from dataclasses import replace
    from brdf_slices.core.measurement import Slice
    m = simulate(models.tabulate(models.demo_fabric()))
    top = [s for s in m.slices if tuple(sorted(s.pair)) == (0.0, 75.0)]
    assert top and all(s.phi_v.size >= 3 for s in top) and selfcheck_module.SWEPT_MIN == 3
    rest = [s for s in m.slices if tuple(sorted(s.pair)) != (0.0, 75.0)]
    full = selfcheck_module.extrapolated_lines(m).sum()
    for size, highest in ((1, 30.0), (2, 30.0), (3, 37.5)):
        cut = [Slice(s.kind, s.theta_i, s.theta_v, s.phi_v[:size], s.values[:size]) for s in top]
        test = replace(m, slices=rest + cut)
        assert np.degrees(selfcheck_module.swept_elevations(test)).max() == pytest.approx(highest)
        assert (selfcheck_module.extrapolated_lines(test).sum() > full) == (highest < 37.5)


def test_extrapolation_agreement():
    """The figure is the mean squared difference of R and linear over the extrapolated lines over the
    bootstrap error there; R = linear gives −inf, capped as a shortfall; a woven poplin, whose hidden
    error lies above the swept elevations, falls short of the fitted sets and its ± widens by WIDENING
    × that (with the note); a fitted material does not."""
    ref = models.tabulate(models.generality_families()["woven"]["woven_cotton_poplin_10"])
    m = simulate(ref)
    rec, lin = reconstruct(m), reconstruct(m, "linear")
    where = selfcheck_module.extrapolated_lines(m)
    lines = np.where(where, 2.0, 100.0)
    d = selfcheck_module.line_sums((rec.values - lin.values) ** 2)[where].sum() / rec.values.size
    expected = 10 * np.log10(d / (2.0 * where.sum() / 10.0))
    assert selfcheck_module.extrapolation_agreement(m, rec, lines, 10.0) == pytest.approx(expected, rel=1e-9)
    assert selfcheck_module.extrapolation_agreement(m, rec, lines, 10.0, lin) == pytest.approx(expected, rel=1e-9)
    assert selfcheck_module.extrapolation_agreement(m, lin, lines, 10.0) == -np.inf
    assert selfcheck_module.extrapolation_agreement(m, lin, 0 * lines, 10.0) is None
    least = selfcheck_module.EXTRAPOLATION_AGREEMENT
    assert selfcheck_module.agreement_shortfall(-np.inf, "halfvector", least) == selfcheck_module.AGREEMENT_CAP
    assert selfcheck_module.agreement_shortfall(least["halfvector"] - 1.5, "halfvector", least) == pytest.approx(1.5)
    check = selfcheck(m, reconstruction=rec)
    sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, "halfvector", rec, lines=True)
    both = selfcheck_module.combined(sse, ruled, selfcheck_module.RULED_PENALTY["halfvector"])
    assert check["extrapolation_agreement_db"] == pytest.approx(
        selfcheck_module.extrapolation_agreement(m, rec, both, count), abs=0.006)
    assert beyond(check) > 3 and "above the swept elevations" in check["note"]
    steel = simulate(models.tabulate(models.demo_materials()["metal_brushed_steel"]))
    fitted = selfcheck(steel)
    assert fitted["extrapolation_agreement_db"] > least["halfvector"] and beyond(fitted) == 0.0
    assert "above the swept elevations" not in fitted["note"]
    assert selfcheck(steel, "linear")["extrapolation_agreement_db"] is None   # halfvector's figure only


def test_held_out_lines(fabric):
    """The held-out slices' squared errors by azimuth line sum to those of held_out_errors, every
    left-out value counted once, on the lines of the left-out slices' subspaces."""
    _, m = fabric
    sse, n = selfcheck_module.held_out_lines(m)
    rows = selfcheck_module._held_out_rows(m, "halfvector", __import__("brdf_slices.core.reconstruct",
                                           fromlist=["method_parameters"]).method_parameters("halfvector", {}))
    total = sum(left.size for _, left, _, _ in rows) * len(m.channels)
    assert n.sum() == total and n[0].sum() == 0 and n[:, 0].sum() == 0
    errors = selfcheck_module.held_out_errors(m)
    counts = {}
    for pair, left, _, _ in rows:
        counts[tuple(sorted(pair))] = counts.get(tuple(sorted(pair)), 0) + left.size * len(m.channels)
    assert sse.sum() == pytest.approx(sum(errors[p] * counts[p] for p in errors), rel=1e-9)


def test_sharpened_stand_in():
    """Only the two azimuth lines beside the mirror line of the θi = θv > 0 subspaces change: to the
    geometric mean of the mirror value and the next line; an odd azimuth count changes nothing."""
    rng = np.random.default_rng(7)
    values = rng.uniform(0.1, 2.0, UTIA_GRID.shape + (3,))
    out = selfcheck_module.sharpened(values, UTIA_GRID)
    changed = np.any(out != values, axis=-1)
    t, p = 3, 5  # θi = θv = 45°, φi = 37.5°: φv = φi − 180° ∓ 7.5° (indices p − 23, p − 25)
    for k in (23, 25):
        q = (p - k) % 48
        np.testing.assert_allclose(out[t, p, t, q], np.sqrt(values[t, p, t, (p - k + 1) % 48]
                                                            * values[t, p, t, (p - k - 1) % 48]), rtol=1e-14)
    expected = np.zeros(changed.shape, bool)
    i = np.arange(48)
    for t in range(1, 6):
        for k in (23, 25):
            expected[t, i, t, (i - k) % 48] = True
    assert np.array_equal(changed, expected)
    odd = __import__("brdf_slices.core.brdf", fromlist=["Grid"]).Grid.regular(15.0, 360 / 45, 75.0)
    table = rng.uniform(0.1, 2.0, odd.shape + (3,))
    assert np.array_equal(selfcheck_module.sharpened(table, odd), table)


def test_sampling_limited_lobe_lowers_the_prediction():
    """A rough lobe peaked at the grazing mirror line: the sharpened stand-in's bootstrap is worse
    than R's, so the pooled prediction drops; other plans (the mirror line unmeasured) skip it."""
    ref = models.tabulate(models.generality_families()["ggx"]["ggx_rough_plastic_95"])
    m = simulate(ref)
    rec = reconstruct(m)
    check = selfcheck(m, reconstruction=rec)
    sse, count, _ = selfcheck_module.pooled_errors(m, "halfvector", reconstruction=rec)
    alone = 10 * np.log10(np.max(np.abs(m.samples())) ** 2 / (np.sum(sse) / count))
    assert check["sharpening_db"] > 3 and check["bootstrap_psnr_db"] < alone - 2
    assert selfcheck(simulate(ref, alpha=90.0, beta=90.0))["sharpening_db"] is None


def test_a_lambertian_is_exact():
    """Constant subspaces are reconstructed exactly from any slices: the bootstrap has no error."""
    ref = models.tabulate(models.Ward(rho_d=(0.5, 0.4, 0.3), rho_s=0.0))
    check = selfcheck(simulate(ref))
    assert check["bootstrap_psnr_db"] > 100 and check["predicted_psnr_db"] > 100
    assert np.isfinite(check["uncertainty_db"]) and np.isfinite(check["rule_room_db"])
    assert check["axial_agreement_db"] is None or check["axial_agreement_db"] > selfcheck_module.AXIAL_AGREEMENT["halfvector"]


def test_prediction_follows_the_truth():
    """Over a roughness series the predictions rank like the true PSNRs, each within its band."""
    true, predicted = [], []
    for alpha_x in (0.3, 0.15, 0.05):
        ref = models.tabulate(models.Ward(rho_d=0.3, rho_s=0.2, alpha_x=alpha_x, alpha_y=0.4, rotation=20))
        m = simulate(ref)
        check = selfcheck(m)
        true.append(metrics.psnr(ref.values, reconstruct(m).values))
        predicted.append(check["predicted_psnr_db"])
        assert abs(predicted[-1] - true[-1]) <= check["uncertainty_db"] + 0.5, (alpha_x, true[-1], check)  # 90 % band
    assert np.argsort(true).tolist() == np.argsort(predicted).tolist() and true[-1] - true[0] > 3


def test_other_geometries_use_their_own_calibration(fabric, monkeypatch):
    ref, m = fabric
    other = simulate(ref, alpha=90.0, beta=90.0)
    check = selfcheck(other)
    assert selfcheck_module.geometry_class(other) == "on-grid" and selfcheck_module.geometry_class(m) == "utia"
    assert selfcheck_module.geometry_class(simulate(ref, n_samples=37, phi_offset=3.3)) == "off-grid"
    offset, band = selfcheck_module.CALIBRATION_OTHER["on-grid"]["halfvector"]
    widening = selfcheck_module.WIDENING * abs(check["disagreement_db"])
    assert check["rule_room_db"] is None and check["axial_agreement_db"] is None   # UTIA plan only
    assert not check["calibrated"] and check["uncertainty_db"] == pytest.approx(band + widening, abs=0.011)
    assert check["predicted_psnr_db"] == pytest.approx(check["bootstrap_psnr_db"] + offset, abs=0.011)
    assert "on-grid plan" in check["note"]
    # a method without its own: the UTIA offset, the ± doubled
    lin = selfcheck(other, "linear")
    assert lin["uncertainty_db"] == pytest.approx(2 * selfcheck_module.CALIBRATION["linear"][1] + selfcheck_module.WIDENING
                                                  * abs(lin["disagreement_db"]), abs=0.011)


def test_device_mode_is_its_own_class(fabric):
    """A plan measuring a few elevation pairs at α = β = 180° (paper Fig. 3's device mode) is not the
    UTIA calibration geometry: no axial agreement over pairs both methods only fill in, no rule room,
    its own calibration (or the doubled UTIA ± before one is fitted)."""
    ref, m = fabric
    device = simulate(ref, pairs=[(15.0, 45.0), (45.0, 45.0), (30.0, 60.0), (60.0, 60.0)])
    assert selfcheck_module.every_pair_measured(m) and not selfcheck_module.every_pair_measured(device)
    assert selfcheck_module.geometry_class(device) == "partial"
    check = selfcheck(device)
    assert not check["calibrated"] and check["axial_agreement_db"] is None and check["rule_room_db"] is None
    assert "device mode" in check["note"] and "beside the mirror line" not in check["note"]
    offset, _ = selfcheck_module.CALIBRATION_OTHER.get("partial", {}).get(
        "halfvector", (selfcheck_module.CALIBRATION["halfvector"][0], None))
    assert check["predicted_psnr_db"] == pytest.approx(check["bootstrap_psnr_db"] + offset, abs=0.011)


DEVICE = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0), (30.0, 60.0), (60.0, 60.0)]


def test_unmeasured_subspaces_and_agreement():
    """The unmeasured subspaces are the pairs (either order, θ = 0 too) no slice measures; the agreement
    is the methods' mean squared difference there over the bootstrap's error there (a constructed sse
    with other values elsewhere); equal tables give −inf, nothing at all None; the UTIA plan has none."""
    ref = models.tabulate(models.demo_fabric())
    m = simulate(ref, pairs=DEVICE)
    theta = m.grid.theta
    mask = selfcheck_module.unmeasured_subspaces(m)
    brute = np.array([[tuple(sorted((a, b))) not in DEVICE for b in theta] for a in theta])
    np.testing.assert_array_equal(mask, brute)
    assert mask[0, 0] and not mask[3, 3] and not mask[1, 3] and not mask[3, 1] and mask.sum() == 36 - 10
    rec, lin = reconstruct(m), reconstruct(m, "linear")
    sse = np.where(mask, 3.0, 1000.0)
    d = np.sum((rec.values - lin.values) ** 2, axis=(1, 3, 4))[mask].sum() / rec.values.size
    expected = 10 * np.log10(d / (3.0 * mask.sum() / 50.0))
    assert selfcheck_module.unmeasured_agreement(m, rec, sse, 50.0) == pytest.approx(expected, rel=1e-9)
    assert selfcheck_module.unmeasured_agreement(m, rec, sse, 50.0, lin) == pytest.approx(expected, rel=1e-9)
    assert selfcheck_module.unmeasured_agreement(m, lin, sse, 50.0) == -np.inf
    assert selfcheck_module.unmeasured_agreement(m, lin, 0 * sse, 50.0) is None
    full = simulate(ref)
    assert not selfcheck_module.unmeasured_subspaces(full).any()
    assert selfcheck_module.unmeasured_agreement(full, rec, sse, 50.0) is None


def test_mirror_gap():
    """The unmeasured mirror cells ((0°, 0°) whole, the mirror line of (15°, 15°), (30°, 30°), (75°, 75°))
    bracketed by the nearest measured mirror value M and M cos²θm / cos²θ: inside it no gap; one channel
    of (0°, 0°) 1 below M cos²45° adds nφ² / size; the far end adds the distance to the other end; the
    mirror room is that against the predicted error; no equal-elevation pair measured: None."""
    ref = models.tabulate(models.demo_fabric())
    m = simulate(ref, pairs=DEVICE)
    grid, n = m.grid, m.grid.phi.size
    mirror = {t: m.slice("axial", t, t).values.mean(axis=0) for t in (45.0, 60.0)}
    table = np.array(reconstruct(m).values, dtype=np.float64)
    p = np.arange(n)
    for k, near in ((0, 45.0), (1, 45.0), (2, 45.0), (5, 60.0)):   # inside the bracket: the measured value
        if k == 0:
            table[0, :, 0, :] = mirror[near]
        else:
            table[k, (p + n // 2) % n, k, p] = mirror[near]
    rec = TabulatedBRDF(grid, table, channels=m.channels)
    assert selfcheck_module.mirror_gap(m, rec) == 0.0
    low = mirror[45.0] * np.cos(np.radians(45.0)) ** 2   # at θ = 0 the bracket is [M/2, M]
    table[0, :, 0, :, 1] = low[1] - 1.0
    rec = TabulatedBRDF(grid, table, channels=m.channels)
    assert selfcheck_module.mirror_gap(m, rec) == pytest.approx(n * n / table.size)
    far = selfcheck_module.mirror_gap(m, rec, far=True)
    others = sum(float(np.sum(np.maximum(np.abs(table[k, (p + n // 2) % n, k, p] - mirror[t] * min(r, 1)),
                                         np.abs(table[k, (p + n // 2) % n, k, p] - mirror[t] * max(r, 1))) ** 2))
                 for k, t, r in ((1, 45.0, 0.5 / np.cos(np.radians(15.0)) ** 2), (2, 45.0, 0.5 / 0.75),
                                 (5, 60.0, 0.25 / np.cos(np.radians(75.0)) ** 2)))
    zero = n * n * (np.sum((mirror[45.0] - low) ** 2) - (mirror[45.0][1] - low[1]) ** 2 + (mirror[45.0][1] - low[1] + 1) ** 2)
    assert far == pytest.approx((zero + others) / table.size)
    peak = 2.0
    assert selfcheck_module.mirror_room(n * n / table.size, 30.0, peak) == pytest.approx(
        10 * np.log10(1 + n * n / table.size / (peak ** 2 * 1e-3)))
    assert selfcheck_module.mirror_room(None, 30.0, peak) == 0.0
    assert selfcheck_module.mirror_gap(simulate(ref, pairs=[(15.0, 45.0), (30.0, 60.0)]), rec) is None


def test_held_out_pairs():
    """Each measured pair left out whole and read from the method's table of the rest: exact on a
    Lambertian, not on a fabric; fewer than two pairs: nothing."""
    flat = simulate(models.tabulate(models.Ward(rho_d=(0.5, 0.4, 0.3), rho_s=0.0)), pairs=DEVICE)
    errors = selfcheck_module.held_out_pairs(flat)
    assert set(errors) == set(DEVICE) and max(errors.values()) < 1e-20
    fabric = simulate(models.tabulate(models.demo_fabric()), pairs=DEVICE)
    assert min(selfcheck_module.held_out_pairs(fabric).values()) > 1e-6
    assert selfcheck_module.held_out_pairs(simulate(models.tabulate(models.demo_fabric()), pairs=DEVICE[:1])) == {}


def test_device_mode_widens_by_its_figures():
    """In device mode the ± is the class's band + WIDENING × |disagreement| + PARTIAL_WIDENING ×
    (the unmeasured agreement's shortfall + the mirror room); a Lafortune lobe, whose unmeasured mirror
    cells the method fills outside the bracket the measured mirror values give, gets a mirror room
    (1 dB since the candidates reach beyond the nearest measured pair, several dB before, when (0°, 0°)
    read ≈ 0) and the note says so; the UTIA plan has neither figure."""
    ref = models.tabulate(models.generality_families()["lafortune"]["lafortune_brushed_alu_20"])
    m = simulate(ref, pairs=DEVICE)
    check = selfcheck(m)
    _, band = selfcheck_module.CALIBRATION_OTHER["partial"]["halfvector"]
    short = min(max(selfcheck_module.UNMEASURED_AGREEMENT["halfvector"] - check["unmeasured_agreement_db"], 0.0),
                selfcheck_module.PARTIAL_CAP)
    assert check["mirror_room_db"] > 0.5 and "unmeasured mirror configurations" in check["note"]
    assert "over the unmeasured pairs" not in check["note"]   # its agreement is above the fitted least
    assert check["uncertainty_db"] == pytest.approx(band + selfcheck_module.WIDENING * abs(check["disagreement_db"])
                                                    + selfcheck_module.PARTIAL_WIDENING * (short + check["mirror_room_db"]),
                                                    abs=0.02)
    utia = selfcheck(simulate(ref))
    assert utia["unmeasured_agreement_db"] is None and utia["mirror_room_db"] is None
    # a velvet, whose methods disagree over the unmeasured pairs hardly more than its bootstrap errs there
    velvet = selfcheck(simulate(models.tabulate(models.generality_families()["velvet"]["velvet_nap_blue_80"]),
                                pairs=DEVICE))
    assert velvet["unmeasured_agreement_db"] < selfcheck_module.UNMEASURED_AGREEMENT["halfvector"] - 2
    assert "over the unmeasured pairs" in velvet["note"] and velvet["mirror_room_db"] < 0.05


def test_a_table_switched_to_the_direction_metric():
    """Where halfvector reads the whole table by its direction metric (the linen cloth at the UTIA
    plan), the held-out figure is that of the direction metric's rows, and the axial agreement (which
    would flag the switch itself: that table agrees with linear beside the axial line) is not taken."""
    from brdf_slices.core.reconstruct.halfvector import DIRECTION_METRIC
    ref = models.tabulate(models.generality_families()["microcylinder"]["microcylinder_linen_plain_0"])
    m = simulate(ref)
    assert selfcheck_module._direction_switched(m, "halfvector", {})
    check = selfcheck(m)
    assert check["axial_agreement_db"] is None and "beside the mirror line" not in check["note"]
    assert check["extrapolation_agreement_db"] is not None   # taken there too (module docstring, seventh round)
    peak = float(np.max(np.abs(m.samples())))
    errors = selfcheck_module.held_out_errors(m, "halfvector", **DIRECTION_METRIC)
    inner = [(a, b) for a in m.grid.theta for b in m.grid.theta if a > 0 and b > 0]
    mean = float(np.mean(list(errors.values())))
    held = 10 * np.log10(peak ** 2 / (sum(errors.get(tuple(sorted(p)), mean) for p in inner) / m.grid.theta.size ** 2))
    assert check["held_out_psnr_db"] == pytest.approx(held, abs=0.006)
    assert held != pytest.approx(selfcheck(m, direction_ratio=0.0)["held_out_psnr_db"], abs=0.05)
    assert abs(check["predicted_psnr_db"] - metrics.psnr(ref.values, reconstruct(m).values)) <= check["uncertainty_db"]


def test_large_measurements_skip_the_held_out_slices(fabric, monkeypatch):
    _, m = fabric
    full = selfcheck(m)
    monkeypatch.setattr(selfcheck_module, "HELD_OUT_LIMIT", m.n_samples - 1)
    quick = selfcheck(m)
    assert quick["held_out_psnr_db"] is None and "held-out" not in quick["note"]
    assert quick["predicted_psnr_db"] == full["predicted_psnr_db"] and full["held_out_psnr_db"] is not None


def test_no_selfcheck_on_very_fine_grids(fabric, monkeypatch):
    _, m = fabric
    monkeypatch.setattr(selfcheck_module, "SIZE_LIMIT", m.grid.theta.size ** 2 * m.grid.phi.size ** 2 * 3 - 1)
    check = selfcheck(m)
    assert check["predicted_psnr_db"] is None and check["bootstrap_psnr_db"] is None
    assert "coarser grid" in check["note"]


def test_nothing_to_check():
    ref = models.tabulate(models.demo_fabric())
    m = simulate(ref, plan=[p for p in measurement_plan(UTIA_GRID) if p.theta_i == 0.0])
    check = selfcheck(m)
    assert check["predicted_psnr_db"] is None and check["bootstrap_psnr_db"] is None
    assert "nothing to check" in check["note"]
