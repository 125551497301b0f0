"""The half-vector method (issue 5): accuracy against linear, device mode, off-grid samples,
its operator, and the leave-one-slice-out self-check."""

import numpy as np
import pytest

from brdf_slices.core import metrics, models
from brdf_slices.core.brdf import UTIA_GRID, TabulatedBRDF, to_cartesian
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.core.reconstruct import DEFAULT_METHOD, METHODS, prepare, reconstruct, selfcheck
from brdf_slices.core.reconstruct.halfvector import DIRECTION_METRIC, neighbour_rows
from brdf_slices.core.slices import measurement_plan, simulate


DEFAULT_SCALES = (0.05, 0.5, 2.0, 0.07, 4)   # (σh, σe, σw, σd, neighbours) of the defaults
DIRECTION_SCALES = tuple(DIRECTION_METRIC[k] for k in ("sigma_h", "sigma_e", "sigma_w", "sigma_d", "neighbours"))


@pytest.fixture(scope="module")
def materials():
    mats = models.demo_materials()
    names = ("fabric_twill_red", "fabric_velvet_15", "metal_brushed_gold_40", "plastic_near_isotropic")
    return {n: models.tabulate(mats[n], name=n) for n in names}


def test_halfvector_is_the_default_and_registered():
    assert DEFAULT_METHOD == "halfvector" and "halfvector" in METHODS
    assert set(METHODS["halfvector"].PARAMETERS) == {"sigma_h", "sigma_e", "sigma_w", "sigma_d", "neighbours",
                                                     "radius", "isotropic_ratio", "linear_ratio", "front_band",
                                                     "theta_d_cos", "along_slice", "front_ratio", "front_ratio_band",
                                                     "front_sigma_d", "front_ratio_reach", "front_evidence",
                                                     "front_tilt_interpolate", "front_ratio_taper",
                                                     "front_evidence_snap", "direction_ratio", "front_evidence_neighbours",
                                                     "front_lift_ramp", "front_lift_contrast"}


def test_beats_linear_by_a_wide_margin_on_every_kind_of_material(materials):
    for name, ref in materials.items():
        m = simulate(ref)
        gain = metrics.psnr(ref.values, reconstruct(m).values) - metrics.psnr(ref.values, reconstruct(m, "linear").values)
        assert gain > (8.0 if "velvet" in name else 15.0), (name, gain)


def test_device_mode_and_off_grid_samples_beat_linear(materials):
    ref = materials["fabric_twill_red"]
    pairs = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0)]
    for m, margin in ((simulate(ref, plan=measurement_plan(UTIA_GRID, pairs=pairs)), 1.5),
                      (simulate(ref, alpha=150.0, beta=200.0, n_samples=37, phi_offset=3.3), 1.0)):
        hv, lin = reconstruct(m, "halfvector").values, reconstruct(m, "linear").values
        assert np.all(np.isfinite(hv))
        assert np.allclose(hv, hv.transpose(2, 3, 0, 1, 4), rtol=1e-12, atol=1e-12)
        assert metrics.psnr(ref.values, hv) > metrics.psnr(ref.values, lin) + margin


def test_an_unmeasured_pair_reaches_beyond_its_nearest_measured_one():
    """Device mode without θ = 0: normal incidence (0°, 0°) was read from the nearest pair in
    elevation alone ((15°, 45°), whose half vectors never reach the normal): 0.07 where the truth is
    2.2; the candidates now reach ``radius`` beyond the nearest measured pair, (45°, 45°)'s mirror
    samples among them."""
    ref = models.tabulate(models.GGX())
    pairs = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0), (30.0, 60.0), (60.0, 60.0)]
    rec = reconstruct(simulate(ref, plan=measurement_plan(UTIA_GRID, pairs=pairs))).values
    assert rec[0, 0, 0, 0, 1] == pytest.approx(ref.values[0, 0, 0, 0, 1], rel=0.3)


@pytest.mark.parametrize("pairs", [[(45.0, 45.0)], [(45.0, 45.0), (60.0, 60.0)], [(0.0, 45.0), (45.0, 45.0)]])
def test_device_plans_where_no_rule_is_offered(materials, pairs):
    """Plans of equal-elevation pairs offer no alternative rule anywhere (no (subspace, rule) group
    to choose): the kept and the streamed rows reconstruct, and the measured samples come back."""
    m = simulate(materials["fabric_twill_red"], plan=measurement_plan(UTIA_GRID, pairs=pairs))
    kept, streamed = (reconstruct(m, keep=keep).values for keep in (True, False))
    assert np.all(np.isfinite(kept)) and np.allclose(kept, streamed, rtol=1e-12, atol=1e-14)
    s = m.slices[-1]
    t_i, t_v = (int(np.flatnonzero(np.isclose(UTIA_GRID.theta, t))[0]) for t in (s.theta_i, s.theta_v))
    p_i, p_v = (np.round(np.mod(phi, 360.0) / UTIA_GRID.phi_step).astype(int) % UTIA_GRID.phi.size
                for phi in (s.phi_i(m.alpha, m.beta), s.phi_v))
    assert np.allclose(kept[t_i, p_i, t_v, p_v], s.values, rtol=1e-9)


def test_rows_are_convex_exact_at_samples_and_reciprocal():
    rng = np.random.default_rng(3)
    wi = to_cartesian(np.radians(30.0), rng.uniform(0, 2 * np.pi, 300))
    wv = to_cartesian(np.radians(60.0), rng.uniform(0, 2 * np.pi, 300))
    args = (0.05, 0.3, 2.0, 0.1, 4, 10.0)
    group = np.arange(300) // 30  # ten slices
    idx, w = neighbour_rows(wi[:50], wv[:50], wi, wv, group, *args)
    assert np.allclose(w.sum(axis=1), 1.0) and np.all(w >= 0)
    on_self = lambda idx, w: np.all(np.where(idx == np.arange(50)[:, None], w, 0.0).sum(axis=1) == 1.0)
    assert on_self(idx, w)                                             # the samples themselves
    assert on_self(*neighbour_rows(wv[:50], wi[:50], wi, wv, group, *args))   # the mirror configurations
    p = to_cartesian(np.radians(30.0), rng.uniform(0, 2 * np.pi, 40)), to_cartesian(np.radians(60.0),
                                                                                   rng.uniform(0, 2 * np.pi, 40))
    idx, w = neighbour_rows(*p, wi, wv, group, *args)
    assert np.allclose(w.sum(axis=1), 1.0) and np.all(w >= 0)
    # four slices, each read at one sample or between two neighbouring samples of that slice
    for r, q in zip(idx, w):
        used = r[q > 0]
        assert len(set(group[used])) == 4 and len(used) <= 8
    one = neighbour_rows(*p, wi, wv, group, *args, along=False)
    assert one[0].shape[1] == 8 and np.count_nonzero(one[1], axis=1).max() == 4


def test_samples_with_the_same_half_vector_stay_apart():
    """At θi = θv, α = 180° the whole axial slice has ωh = normal; each sample is still exact."""
    t, p = np.radians(UTIA_GRID.theta), np.radians(UTIA_GRID.phi)
    ti, pi, tv, pv = np.meshgrid(t, p, t, p, indexing="ij")
    wi, wv = to_cartesian(ti, pi), to_cartesian(tv, pv)
    values = (1.0 + wi[..., 0] ** 2 + wv[..., 0] ** 2)[..., None]  # reciprocal, varies about ωh
    m = simulate(TabulatedBRDF(UTIA_GRID, values, channels=("Y",)))
    rec = reconstruct(m, "halfvector").values
    s = m.slice("axial", 45.0, 45.0)
    a = np.round(s.phi_i(180.0, 180.0) / 7.5).astype(int) % 48
    b = np.round(s.phi_v / 7.5).astype(int) % 48
    assert np.ptp(s.values[:, 0]) > 0.01 and np.array_equal(rec[3, a, 3, b], s.values)


def test_operator_is_cached_fast_to_apply_and_linear_in_the_samples(materials):
    a = simulate(materials["fabric_twill_red"])
    b = simulate(materials["metal_brushed_gold_40"])
    op = prepare(a, "halfvector", front_ratio=0)   # the ratio-corrected front band is not linear
    assert op is prepare(b, "halfvector", front_ratio=0)
    sa, sb = a.samples(), b.samples()
    assert np.allclose(op.apply(2 * sa - sb), 2 * op.apply(sa) - op.apply(sb), rtol=1e-10, atol=1e-12)
    assert reconstruct(a, "halfvector", neighbours=6).metadata["params"]["neighbours"] == 6.0


def test_isotropic_subspaces_are_chosen_by_evidence(materials):
    """The isotropic rule replaces the half-vector rows only where the axial slice says so."""
    for name, expect_some in (("fabric_twill_red", False), ("plastic_near_isotropic", True)):
        ref = materials[name]
        m = simulate(ref)
        on = {"isotropic_ratio": 0.1, "front_ratio": 0}   # the isotropic rule alone, without the front rule
        op = prepare(m, "halfvector", **on)
        chosen = op.isotropic_subspaces(m.samples())
        assert bool(chosen) == expect_some, (name, chosen)
        assert all(a < b for a, b in chosen)
        never = reconstruct(m, "halfvector", isotropic_ratio=0, front_ratio=0).values
        # measured: the switch costs 0.04 dB on this plastic since the rows read along slices
        # (and gained 0.16 dB on the demo and tuning sets together without the front rule)
        assert metrics.psnr(ref.values, reconstruct(m, **on).values) >= metrics.psnr(ref.values, never) - 0.1



def test_bad_parameters():
    m = simulate(models.tabulate(models.demo_fabric()))
    with pytest.raises(BRDFSlicesError, match="positive"):
        reconstruct(m, "halfvector", sigma_h=0)
    with pytest.raises(BRDFSlicesError, match="direction_ratio ≥ 0"):
        reconstruct(m, "halfvector", direction_ratio=-1)
    with pytest.raises(BRDFSlicesError, match="radius ≥ 0"):
        reconstruct(m, "halfvector", radius=-0.1)
    assert reconstruct(m, "halfvector", radius=0).values.shape == m.grid.shape + (3,)   # its own pair's slices


def test_selfcheck_is_a_calibrated_near_lower_bound(materials):
    for name, ref in materials.items():
        m = simulate(ref)
        for method in ("halfvector", "linear"):
            check = selfcheck(m, method)
            true = metrics.psnr(ref.values, reconstruct(m, method).values)
            assert check["held_out_psnr_db"] < true + 1.0, (name, method)  # a (near) lower bound
            assert abs(check["predicted_psnr_db"] - true) < 3 * check["uncertainty_db"] + 1.5, (name, method)
            assert set(check["per_class"]) <= {0.0, 15.0, 30.0, 45.0, 60.0} and "dB" in check["note"]
    assert selfcheck(m)["method"] == DEFAULT_METHOD


def test_selfcheck_without_pairs_to_check():
    ref = models.tabulate(models.demo_fabric())
    m = simulate(ref, plan=[p for p in measurement_plan(UTIA_GRID) if p.theta_i == 0.0])
    check = selfcheck(m)
    assert check["predicted_psnr_db"] is None and "nothing to check" in check["note"]


def test_front_view_of_an_isotropic_material_is_read_from_the_crossing():
    """θi = θv, φi ≈ φv (light beside the camera): where the neighbouring subspaces chose the
    isotropic rule, the band |φi − φv| ≤ front_band reads the diagonal slice at the same φi − φv
    (its crossing with φi = φv on the line itself), exact for an isotropic BRDF."""
    t, p = np.radians(UTIA_GRID.theta), np.radians(UTIA_GRID.phi)
    ti, pi, tv, pv = np.meshgrid(t, p, t, p, indexing="ij")
    wi, wv = to_cartesian(ti, pi), to_cartesian(tv, pv)
    d = wi - wv
    values = (0.1 + 2.0 * np.exp(-(d ** 2).sum(-1) / 0.05))[..., None]     # an isotropic retro lobe
    ref = TabulatedBRDF(UTIA_GRID, values, channels=("Y",))
    m = simulate(ref)
    on = {"isotropic_ratio": 0.1, "front_ratio": 0}
    op = prepare(m, "halfvector", **on)
    chosen = dict(op.choices(m.samples()))
    assert {k for k, r in chosen.items() if r == "front"} == {(k, k) for k in range(1, 6)}
    u = np.degrees(np.abs(((p[:, None] - p[None, :]) + np.pi) % (2 * np.pi) - np.pi))
    band = u <= 30.01
    on_samples = band & (np.abs(u / 15.0 - np.round(u / 15.0)) < 1e-6)  # the diagonal samples u every 15°
    err = lambda rec, where: max(np.max(np.abs(rec[k, :, k][where] - values[k, :, k][where])) for k in range(1, 6))
    with_rule, without = reconstruct(m, **on).values, reconstruct(m, front_band=0, **on).values
    assert err(with_rule, on_samples) < 1e-9 < 0.3 < err(without, on_samples)
    assert err(with_rule, band) < 0.5 * err(without, band)


def test_linear_switch_needs_evidence(materials):
    """linear_ratio: a subspace switches to the linear rows only where its own slices, left out
    one at a time, are predicted better by the subspace's other slices (never by themselves)."""
    ref = materials["fabric_twill_red"]
    m = simulate(ref)
    op = prepare(m, "halfvector", linear_ratio=1.0)
    linear_ones = [k for k, rule in op.choices(m.samples()) if rule == "linear"]
    assert len(linear_ones) < 5   # of the 15 subspaces with θi, θv > 0
    psnr = metrics.psnr(ref.values, reconstruct(m, "halfvector", linear_ratio=1.0).values)
    assert psnr > metrics.psnr(ref.values, reconstruct(m, "linear").values) + 15


def test_apply_with_given_choices(materials):
    """apply(samples, choices=...) uses those rule choices instead of choosing from the samples."""
    m = simulate(materials["plastic_near_isotropic"])
    other = simulate(materials["fabric_twill_red"]).samples()
    op = prepare(m, "halfvector", isotropic_ratio=0.1)
    chosen = op.choices(m.samples())
    assert chosen and not op.choices(other)
    assert np.array_equal(op.apply(m.samples(), choices=chosen), op.apply(m.samples()))
    assert np.array_equal(op.apply(m.samples(), choices=dict(chosen)), op.apply(m.samples()))
    assert np.array_equal(op.apply(other, choices=frozenset()), op.apply(other))
    frozen = op.apply(other, choices=chosen)
    assert not np.array_equal(frozen, op.apply(other))
    changed = {(a, b) for a, b in zip(*np.nonzero(np.any(frozen != op.apply(other), axis=(1, 3, 4))))}
    assert changed == {k for k, _ in chosen} | {k[::-1] for k, _ in chosen}   # and their transposes
    key = next(k for k, _ in chosen)
    with pytest.raises(BRDFSlicesError, match="no rule 'linear'"):
        op.apply(other, choices={key: "linear"})


def test_rigid_scores_of_turned_points_are_shared():
    """Points turned about the normal by whole sample steps share one rigid-slice search (the
    nearest sample moves by the turn); other turns are searched directly; same scores either way."""
    from brdf_slices.core.reconstruct import neighbours as nb
    rng = np.random.default_rng(5)
    n = 24
    phi_s = np.arange(n) * 2 * np.pi / n
    wi = np.concatenate([to_cartesian(np.radians(t), phi_s + np.pi) for t in (30.0, 45.0, 60.0)])
    wv = np.concatenate([to_cartesian(np.radians(t), phi_s) for t in (40.0, 45.0, 50.0)])
    s = nb.SampleSlices(wi, wv, np.repeat(np.arange(3), n))
    whole = lambda: rng.integers(0, n, 60) * 2 * np.pi / n
    for turns in (whole(), rng.uniform(0, 2 * np.pi, 60), whole()):
        u = rng.choice([0.3, 1.1, 2.5], 60)
        wi_p, wv_p = to_cartesian(np.radians(35.0), turns + u), to_cartesian(np.radians(45.0), turns)
        h = nb.half_vectors(wi_p, wv_p)
        p = (h, wi_p, wv_p, nb.theta_d_feature(wi_p, h, "angle"), (np.radians(35.0), np.radians(45.0)))
        rows, sig = np.array([0, 2]), (0.05, 0.5, 0.07, 2.0)
        direct = nb._rigid_scores(p, s, rows, sig)
        d2, at = nb._rigid_scores_turned(p, s, rows, sig, wi_p, wv_p)
        pts, cols = (a.ravel() for a in np.meshgrid(np.arange(60), np.arange(2), indexing="ij"))
        turned = (d2,) + at(pts, cols)
        assert np.allclose(direct[0], turned[0], rtol=1e-12, atol=1e-9)
        assert np.allclose(direct[3][pts, cols], turned[3], rtol=0, atol=1e-12)   # offsets along the slice
        for k in (1, 2, 4):                                                         # samples, orders, positions
            assert np.array_equal(direct[k][pts, cols], turned[k])
    assert len(nb._turned_copies(wi_p, wv_p)[0]) == 3


def test_reflection_symmetry_reads_the_rows_it_would_search(materials, monkeypatch):
    """At α = β = 180° the reflection φ -> β − φ maps the measurement onto itself: the points it
    joins read the reflected rows, the same as searching them (float32 scores aside)."""
    from brdf_slices.core.reconstruct import clear_cache, halfvector
    m = simulate(materials["metal_brushed_gold_40"])
    other = simulate(materials["metal_brushed_gold_40"], alpha=90.0, beta=90.0)   # axial u -> −u: not itself
    assert halfvector.reflection(other, *halfvector.sample_directions(other)) is None
    clear_cache()
    joined = prepare(m, "halfvector")
    assert joined._reflection is not None
    monkeypatch.setattr(halfvector, "reflection", lambda *args: None)
    clear_cache()
    searched = prepare(m, "halfvector")
    clear_cache()
    a, b = joined.apply(m.samples()), searched.apply(m.samples())
    assert np.max(np.abs(a - b)) < 1e-6 * np.max(b)


def test_long_slices_are_scored_at_a_stride_and_still_exact_at_samples():
    """Slices longer than COARSE samples are scored at LONG points; a measured sample still
    reads itself (and its mirror), kept rows or streamed."""
    from brdf_slices.core.brdf import Grid
    from brdf_slices.core.reconstruct import neighbours as nb
    grid = Grid.regular(30.0, 5.0, 60.0)                     # 72 samples a slice
    m = simulate(models.tabulate(models.demo_fabric(), grid=grid))
    assert prepare(m, "halfvector")._slices.stride == int(np.ceil(72 / nb.LONG)) > 1
    theta = list(grid.theta)
    for keep in (True, False):
        rec = reconstruct(m, "halfvector", keep=keep).values
        for sl in m.slices:
            i, j = theta.index(sl.theta_i), theta.index(sl.theta_v)
            a = np.round(sl.phi_i(m.alpha, m.beta) / 5.0).astype(int) % 72
            b = np.round(sl.phi_v / 5.0).astype(int) % 72
            assert np.array_equal(rec[i, a, j, b], sl.values) and np.array_equal(rec[j, b, i, a], sl.values)


def test_orbit_rows_equal_the_plain_rows_on_every_geometry(materials):
    """Kept rows are applied through their symmetry orbits (OrbitRows); on random samples the
    table equals the plain rows placed by subspace and transpose, on the plans these tests use,
    with alternative rules chosen too."""
    from brdf_slices.core.brdf import Grid
    ref = materials["plastic_near_isotropic"]
    rng = np.random.default_rng(7)
    plans = [simulate(ref), simulate(ref, alpha=90.0, beta=90.0), simulate(ref, alpha=135.0, beta=45.0),
             simulate(ref, plan=measurement_plan(UTIA_GRID, pairs=[(0.0, 0.0), (30.0, 45.0), (60.0, 60.0)])),
             simulate(ref, alpha=150.0, beta=200.0, n_samples=37, phi_offset=3.3),
             simulate(models.tabulate(models.demo_fabric(), grid=Grid.regular(30.0, 5.0, 60.0)))]
    for m in plans:
        op = prepare(m, "halfvector", front_ratio=0)   # the rows alone (the front rule comes after them)
        n_p = m.grid.phi.size
        for chosen in {frozenset(), op.choices(m.samples())}:
            samples = rng.uniform(0.0, 1.0, (m.n_samples, 3))
            flat = op.rows_for(chosen).apply(np.ascontiguousarray(samples.T))
            plain = np.empty((3,) + m.grid.shape)
            for a, b, start in op.blocks:
                block = flat[:, start:start + n_p * n_p].reshape(3, n_p, n_p)
                plain[:, b, :, a, :] = block.transpose(0, 2, 1)
                plain[:, a, :, b, :] = block
            got = op.apply(samples, choices=chosen)
            assert got.flags.c_contiguous and np.allclose(got, np.moveaxis(plain, 0, -1), rtol=1e-13, atol=0)
    op = prepare(plans[0], "halfvector")
    assert op.orbit_rows(frozenset()).perms.shape[0] == 4   # UTIA plan: the half turn and the reflection
    assert op.orbit_rows(frozenset()).n_reps < op.rows_for(frozenset()).n_rows / 4


def lobe_only(shape_of_h):
    """A table whose value is a function of the half vector alone (the premise with a constant
    factor): the front view (θ, φ, θ, φ) equals the axial sample of (0, 2θ) at φv = φ."""
    t, p = np.radians(UTIA_GRID.theta), np.radians(UTIA_GRID.phi)
    ti, pi, tv, pv = np.meshgrid(t, p, t, p, indexing="ij")
    h = to_cartesian(ti, pi) + to_cartesian(tv, pv)
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    values = shape_of_h(h)
    return TabulatedBRDF(UTIA_GRID, values, channels=("R", "G", "B")[:values.shape[-1]])


def front_error(rec, ref, thetas):
    """Largest |error| on the front lines φi = φv of the subspaces (θ, θ), θ in ``thetas`` (indices)."""
    j = np.arange(UTIA_GRID.phi.size)
    return max(np.max(np.abs(rec[k, j, k, j] - ref[k, j, k, j])) for k in thetas)


def test_front_band_is_exact_for_a_half_vector_lobe_and_keeps_samples_and_reciprocity():
    """front_ratio (module front): with B = g(ωh) (two channels, an anisotropic lobe) the front
    lines of (15°, 15°) and (30°, 30°) are read where axial slices of other pairs cross the same
    half vector, and the factor measured at the crossings is 1: exact there; elsewhere the table
    keeps every measured sample and stays reciprocal."""
    ref = lobe_only(lambda h: np.stack([0.05 + np.exp(-(h[..., 0] * 0.8 + h[..., 1] * 0.6) ** 2 / 0.01),
                                        0.2 + 3.0 * np.exp(-(h[..., 0] ** 2 / 0.02 + h[..., 1] ** 2 / 0.2))], -1))
    m = simulate(ref)
    rec, old = reconstruct(m).values, reconstruct(m, front_ratio=0).values
    assert front_error(rec, ref.values, (1, 2)) < 1e-9 < 0.05 < front_error(old, ref.values, (1, 2))
    assert np.allclose(rec, rec.transpose(2, 3, 0, 1, 4), rtol=0, atol=1e-12)
    probe = simulate(TabulatedBRDF(UTIA_GRID, rec, channels=ref.channels))
    assert np.allclose(probe.samples(), m.samples(), rtol=0, atol=1e-12)


def test_front_ratio_carries_the_measured_factor_and_is_homogeneous():
    """B = g(ωh) · F(θi, θv) with a factor the lobe reading cannot know: the ratio measured on
    the diagonal slice (at the crossings φi = φv for the front view) restores it (2: a
    difference, for additive terms); scaling the samples scales the reconstruction (the ratio
    is of degree 0)."""
    lobe = lambda h: (0.3 + np.exp(-(h[..., 0] * 0.6 - h[..., 1] * 0.8) ** 2 / 0.02))[..., None]
    t = np.radians(UTIA_GRID.theta)
    factor = (1.0 + 2.0 * np.sin(t)[:, None, None, None] * np.sin(t)[None, None, :, None])[..., None]
    ref = lobe_only(lambda h: lobe(h) * factor)
    m = simulate(ref)
    rec = reconstruct(m).values
    for k in (1, 2):   # the front of (θ, θ) is F(θ, θ)/F(0, 2θ) = 1 + 2 sin²θ times the source's value
        assert front_error(rec, ref.values, (k,)) < 0.02 * ref.values[k, :, k].max()
    assert front_error(rec, ref.values, (1, 2)) < 0.2 * front_error(reconstruct(m, front_ratio=0).values,
                                                                    ref.values, (1, 2))
    op = prepare(m, "halfvector")
    assert np.allclose(op.apply(3.0 * m.samples()), 3.0 * op.apply(m.samples()), rtol=1e-10, atol=1e-13)
    assert np.all(np.isfinite(reconstruct(m, front_ratio=2).values))


def test_front_rule_read_by_turned_classes_equals_point_by_point_and_streamed(materials, monkeypatch):
    """The front rule reads one configuration per φi − φv and subspace and turns its rows to the
    other points (front.turns); the same table (to float rounding) as reading every point
    (turns off) and as the streamed apply, on plans with and without whole-step turns, and the
    kept apply's plan (rows still read, the rule's readings, the blends) for alternative choices;
    weights are rounded to 12 digits, so tables agree to about 1e-12 of the peak."""
    from brdf_slices.core.brdf import Grid
    from brdf_slices.core.reconstruct import clear_cache, front
    ref = materials["fabric_twill_red"]
    rng = np.random.default_rng(11)
    plans = [simulate(ref), simulate(ref, alpha=135.0, beta=45.0),
             simulate(models.tabulate(models.demo_fabric(), grid=Grid.regular(30.0, 5.0, 60.0)))]
    for m in plans:
        samples = rng.uniform(0.5, 1.0, (m.n_samples, 2))
        op = prepare(m, "halfvector")
        assert op._front._turn is not None and op._front._kept.steps == m.grid.phi.size
        kept = op.apply(samples)
        peak = np.abs(kept).max()
        streamed = prepare(m, "halfvector", keep=False).apply(samples)
        assert np.max(np.abs(streamed - kept)) < 1e-9 * peak
        for chosen in (frozenset(), frozenset((k, "isotropic") for k in list(op._alt_rows.get("isotropic", {}))[:3])):
            assert np.max(np.abs(op.apply(samples, choices=chosen)
                                 - prepare(m, "halfvector", keep=False).apply(samples, choices=chosen))) < 1e-9 * peak
        clear_cache()
        with monkeypatch.context() as patch:
            patch.setattr(front, "turns", lambda slices, phi: None)
            each = prepare(m, "halfvector")
            assert each._front._turn is None and each._front._kept.steps == 1
            assert np.max(np.abs(each.apply(samples) - kept)) < 1e-9 * peak
        clear_cache()
    off = simulate(ref, alpha=150.0, beta=200.0, n_samples=37, phi_offset=3.3)   # 37 samples: no whole-step turns
    assert front.turns(prepare(off, "halfvector")._slices, off.grid.phi) is None


def test_rigid_nearest_is_the_search_of_one_rigid_slice():
    """neighbours.rigid_nearest (the front rule's lobe readings, closed form point by point) reads
    what neighbours.nearest reads with one neighbour from that slice alone."""
    from brdf_slices.core.reconstruct import neighbours as nb
    rng = np.random.default_rng(2)
    n = 24
    phi_s = np.arange(n) * 2 * np.pi / n
    wi = np.concatenate([to_cartesian(np.radians(t), phi_s + np.pi) for t in (30.0, 0.0, 60.0)])
    wv = np.concatenate([to_cartesian(np.radians(t), phi_s) for t in (40.0, 45.0, 50.0)])
    wi = np.concatenate([wi, to_cartesian(np.radians(20.0), rng.uniform(0, 2 * np.pi, 5))])   # uneven
    wv = np.concatenate([wv, to_cartesian(np.radians(20.0), rng.uniform(0, 2 * np.pi, 5) + 1.0)])
    s = nb.SampleSlices(wi, wv, np.repeat(np.arange(4), [n, n, n, 5]))
    assert len(s.rigid) == 3
    wi_p, wv_p = to_cartesian(np.radians(35.0), rng.uniform(0, 7, 50)), to_cartesian(np.radians(45.0), rng.uniform(0, 7, 50))
    sig = (0.05, 0.5, 2.0, 2.0)
    for j in range(3):
        idx, w = nb.rigid_nearest(wi_p, wv_p, s, np.full(50, j), *sig)
        ref_idx, ref_w = nb.nearest(wi_p, wv_p, s, *sig, 1, np.inf, exclude=np.delete(s.labels, j))
        value = lambda i, ww: (ww * s.h[i, 0]).sum(axis=1)
        assert np.allclose(value(idx, w), value(ref_idx, ref_w), rtol=0, atol=1e-12)
        assert np.all(np.isin(idx, s.rigid[j])) and np.allclose(w.sum(axis=1), 1.0)


def test_front_evidence_weights_the_rule_and_the_rows_by_their_left_out_errors(materials):
    """front_evidence = 2: in a subspace whose axial slice tells, the rule and the half-vector
    rows are blended by the inverse of their errors on it, left out (weight e'/(e + e')); the hard
    test (1) keeps the rule exactly where that weight is ≥ ½; kept and streamed rows agree."""
    m = simulate(materials["fabric_twill_red"], alpha=135.0, beta=45.0)
    samples = m.samples()
    weights = prepare(m, "halfvector", front_evidence_snap=0.0)._front.accepted(samples)
    tested = {key: w for key, w in weights.items() if w < 1.0}
    assert len(tested) > 5 and all(0.0 < w < 1.0 for w in tested.values())
    hard = prepare(m, "halfvector", front_evidence=1)._front.accepted(samples)
    assert set(hard) == {key for key, w in weights.items() if w >= 0.5} != set(weights)
    rows, rule = reconstruct(m, front_ratio=0).values, reconstruct(m, front_evidence=0).values
    soft = reconstruct(m, front_evidence_snap=0.0).values
    for (a, b), w in tested.items():   # the rule's share (taper and all) scaled by w
        for x, y in ((a, b), (b, a)):
            assert np.allclose(soft[x, :, y], w * rule[x, :, y] + (1 - w) * rows[x, :, y], rtol=0, atol=1e-12)
    assert not np.allclose(soft, rule) and not np.allclose(soft, rows)
    assert np.allclose(reconstruct(m, keep=False, front_evidence_snap=0.0).values, soft, rtol=0, atol=1e-12)


def test_a_snapped_evidence_weight_reads_the_rule_or_the_rows_alone_exactly(materials):
    """front_evidence_snap = s: a weight ≥ 1 − s reads the rule alone (the table equals the rule's
    without evidence there, bit for bit), ≤ s the rows alone (equal to no front rule), the others
    blend as without the snap; streamed rows agree; s outside [0, ½) is refused."""
    m = simulate(materials["fabric_twill_red"], alpha=135.0, beta=45.0)
    exact = prepare(m, "halfvector", front_evidence_snap=0.0)._front.accepted(m.samples())
    snap = 0.3
    one = {key for key, w in exact.items() if 1.0 - snap <= w < 1.0}
    zero = {key for key, w in exact.items() if w <= snap}
    assert len(one) >= 2 and len(zero) >= 2
    assert prepare(m, "halfvector", front_evidence_snap=snap)._front.accepted(m.samples()) == {
        key: 1.0 if key in one else w for key, w in exact.items() if key not in zero}
    snapped = reconstruct(m, front_evidence_snap=snap).values
    blended = reconstruct(m, front_evidence_snap=0.0).values
    rule, rows = reconstruct(m, front_evidence=0).values, reconstruct(m, front_ratio=0).values
    for keys, table in ((one, rule), (zero, rows), (set(exact) - one - zero, blended)):
        for a, b in keys:
            for x, y in ((a, b), (b, a)):
                assert np.array_equal(snapped[x, :, y], table[x, :, y]), (a, b)
    assert not np.allclose(snapped, blended)
    assert np.allclose(reconstruct(m, front_evidence_snap=snap, keep=False).values, snapped, rtol=0, atol=1e-12)
    for bad in (-0.1, 0.5):
        with pytest.raises(BRDFSlicesError, match="front_evidence_snap"):
            prepare(m, "halfvector", front_evidence_snap=bad)


def test_direction_metric_reads_the_nearby_configuration_beside_the_mirror_line():
    """Beside the measured mirror line (α = 180°, (60°, 75°), φi − φv = −172.5°) the half-vector
    metric's nearest sample is the axial slice turned by 45° (the same ωh, another configuration
    in the frame of the threads); the direction metric (DIRECTION_METRIC) reads the axial samples
    within one step of the point in both azimuths (issue 12)."""
    from brdf_slices.core.reconstruct import halfvector
    m = simulate(lobe_only(lambda h: np.ones(h.shape[:-1] + (1,))))
    wi_s, wv_s, group = halfvector.sample_directions(m)
    wi_p, wv_p = to_cartesian(np.radians(60.0), 0.0)[None], to_cartesian(np.radians(75.0), np.radians(172.5))[None]
    gap = lambda w, phi: np.degrees(np.abs(np.angle(np.exp(1j * (np.arctan2(w[:, 1], w[:, 0]) - np.radians(phi))))))
    for scales, near in ((DEFAULT_SCALES, False), (DIRECTION_SCALES, True)):
        idx, w = neighbour_rows(wi_p, wv_p, wi_s, wv_s, group, *scales, 0.8)
        top = idx[0, np.argmax(w[0])]
        same = np.isclose(wi_s[top, 2], wi_p[0, 2]) and np.isclose(wv_s[top, 2], wv_p[0, 2])
        assert same   # the subspace's own axial slice either way
        moved = max(gap(wi_s[top:top + 1], 0.0)[0], gap(wv_s[top:top + 1], 172.5)[0])
        assert (moved <= 7.5 + 1e-9) if near else (moved >= 30.0), (scales, moved)


def test_direction_metric_switches_by_evidence_only_at_the_utia_plan(materials):
    """direction_ratio (default 0.7): at α = β = 180° the whole table by the direction metric where its
    left-out slice predictions win in total and in the geometric mean over the subspaces: on a
    microcylinder linen (Sadeghi et al. 2013, the loss of issue 12) it switches and beats linear,
    which the half-vector rows do not (streamed as kept); on the fixture's materials it does not
    (their tables bit-identical to direction_ratio = 0); its choice round-trips through
    ``apply(choices=)``; at α = 90°, β = 90° or in device mode (some pairs) it is never tested."""
    from brdf_slices.core.reconstruct.halfvector import DIRECTION_CHOICE
    linen = models.tabulate(models.generality_families()["microcylinder"]["microcylinder_linen_plain_0"])
    m = simulate(linen)
    op = prepare(m, "halfvector")
    chosen = op.choices(m.samples())
    assert DIRECTION_CHOICE in chosen
    table = op.apply(m.samples())
    off = prepare(m, "halfvector", direction_ratio=0.0)
    psnr = lambda x: metrics.psnr(linen.values, x)
    assert psnr(table) > psnr(reconstruct(m, "linear").values) + 1.0 > psnr(off.apply(m.samples())) + 2.0
    assert np.array_equal(op.apply(m.samples(), choices=chosen), table)
    rows = off.apply(m.samples(), choices=frozenset())
    assert np.array_equal(op.apply(m.samples(), choices=frozenset()), rows)   # without the item: the rows
    assert np.allclose(table, table.transpose(2, 3, 0, 1, 4), rtol=1e-12, atol=1e-12)
    streamed = prepare(m, "halfvector", keep=False).apply(m.samples())
    assert np.allclose(streamed, table, rtol=1e-12, atol=1e-15)
    for name in ("fabric_twill_red", "metal_brushed_gold_40"):
        other = simulate(materials[name])
        op = prepare(other, "halfvector")
        assert DIRECTION_CHOICE not in op.choices(other.samples())
        assert np.array_equal(op.apply(other.samples()),
                              prepare(other, "halfvector", direction_ratio=0.0).apply(other.samples()))
    off = prepare(other, "halfvector", direction_ratio=0.0)
    assert off._direction is None
    with pytest.raises(BRDFSlicesError, match="direction_ratio = 0 turns off"):
        off.apply(other.samples(), choices={DIRECTION_CHOICE})
    device = measurement_plan(UTIA_GRID, pairs=[(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0)])
    for plan in ({"alpha": 90.0, "beta": 90.0}, {"alpha": 180.0, "beta": 90.0}, {"plan": device}):
        other = simulate(linen, **plan)
        op = prepare(other, "halfvector")
        assert DIRECTION_CHOICE not in op.choices(other.samples()) and op._direction_evidence is None


def test_direction_test_stops_early_only_where_the_full_test_fails(materials, monkeypatch):
    """The direction test reads every DIRECTION_PROBE-th left-out row of the direction metric first and
    stops where their squared errors alone exceed the rows' total: the same decision and errors as
    reading every row, stopping on the twill (its direction errors are many times the rows') and not on
    the linen, where the direction metric wins."""
    from brdf_slices.core.reconstruct import halfvector
    linen = models.tabulate(models.generality_families()["microcylinder"]["microcylinder_linen_plain_0"])
    calls = []
    read = halfvector._left_out_error
    monkeypatch.setattr(halfvector, "_left_out_error", lambda *a: calls.append(a[1].shape[0]) or read(*a))
    for ref, wins in ((materials["fabric_twill_red"], False), (linen, True)):
        m = simulate(ref)
        op = prepare(m, "halfvector")
        samples_t = np.ascontiguousarray(m.samples().T)
        calls.clear()
        early = op._direction_choice(samples_t, None)
        probed = list(calls)
        probe, op._direction_probe = op._direction_probe, tuple(a[:0] for a in op._direction_probe)
        try:   # (no rows first: every row read)
            full = op._direction_choice(samples_t, None)
        finally:
            op._direction_probe = probe
        assert early[0] == full[0] == wins and np.array_equal(early[2], full[2])
        every = op._direction_evidence[3][0].shape[0]   # (the direction metric's left-out rows)
        assert probed == [probe[0].shape[0]] + ([every] if wins else []) and probe[0].shape[0] < every


@pytest.mark.parametrize("scales", [DEFAULT_SCALES, DIRECTION_SCALES],
                         ids=["defaults", "direction metric"])
def test_search_returns_the_brute_force_neighbours(monkeypatch, scales):
    """The search (closed form along rigid slices, per configuration where points are turned
    copies, float32 scores of the other slices, points in chunks) gives each point the K slices
    nearest by the metric evaluated exactly over every sample in both orders, each read at its
    nearest sample with Shepard weights 1/D² (points where the K-th and next slice, or a chosen
    slice's two best samples, tie within float32 rounding aside)."""
    from brdf_slices.core.reconstruct import neighbours as nb
    monkeypatch.setattr(nb, "CHUNK", 200)   # several chunks per call
    scored, rigid_scores = [], nb._rigid_scores
    monkeypatch.setattr(nb, "_rigid_scores", lambda p, *a: scored.append(len(p[0])) or rigid_scores(p, *a))
    rng = np.random.default_rng(11)
    n, pairs = 24, [(20, 30), (30, 45), (40, 50), (35, 35), (50, 60), (25, 55), (10, 40)]
    phi = np.arange(n) * 2 * np.pi / n + 0.1
    wi, wv = [], []
    for ti, tv in pairs:   # axial φi = φv − π and diagonal φi = 3π − φv slices (α = β = 180°)
        for phi_i in (phi - np.pi, 3 * np.pi - phi):
            wi.append(to_cartesian(np.radians(ti), phi_i))
            wv.append(to_cartesian(np.radians(tv), phi))
    normal = np.array([[0.0, 0.0, 1.0]])   # and the one sample at θi = θv = 0 (any turn of itself)
    wi, wv = np.concatenate(wi + [normal]), np.concatenate(wv + [normal])
    group = np.append(np.repeat(np.arange(2 * len(pairs)), n), 2 * len(pairs))
    s = nb.SampleSlices(wi, wv, group)
    assert len(s.rigid) == len(pairs) + 1 and len(s.general) == len(pairs)
    members = [np.flatnonzero(group == j) for j in range(group.max() + 1)]
    sh, se, sw, sd, k = scales[:4] + (int(scales[4]),)
    grid = np.arange(n) * 2 * np.pi / n          # turned copies of 24 configurations
    a, b = np.meshgrid(grid, grid, indexing="ij")
    a = a.ravel()
    sets = [(a, b.ravel()), (rng.uniform(0, 2 * np.pi, 300), rng.uniform(0, 2 * np.pi, 300))]
    checked = total = 0
    for phi_i, phi_v in sets:
        wi_p, wv_p = to_cartesian(np.radians(33.0), phi_i), to_cartesian(np.radians(47.0), phi_v)
        idx, w = nb.nearest(wi_p, wv_p, s, sh, se, sw, sd, k, np.inf, along=False)
        assert scored.pop() <= (n + 1 if phi_i is a else len(phi_i))   # the grid: once per φi − φv (± π may split one)
        h_p, h_s = nb.half_vectors(wi_p, wv_p), s.h
        g_p = nb.theta_d_feature(wi_p, h_p, "angle")
        sq = lambda x, y: ((x[:, None, :] - y[None, :, :]) ** 2).sum(axis=-1)
        d2 = np.minimum(*[sq(h_p, h_s) / sh ** 2 + ((np.radians(33.0) - nb.elevations(x)) ** 2
                                                     + (np.radians(47.0) - nb.elevations(y)) ** 2)[None] / se ** 2
                          + (g_p[:, None] - s.g[None]) ** 2 / sd ** 2 + (sq(wi_p, x) + sq(wv_p, y)) / sw ** 2
                          for x, y in ((wi, wv), (wv, wi))])
        least = np.stack([d2[:, m].min(axis=1) for m in members], axis=1)      # (P, slice)
        nearest_sample = np.stack([m[d2[:, m].argmin(axis=1)] for m in members], axis=1)
        gap = np.stack([np.diff(np.sort(d2[:, m], axis=1)[:, :2], axis=1)[:, 0] if m.size > 1
                        else np.full(len(d2), np.inf) for m in members], axis=1)
        best = np.sort(least, axis=1)
        top = np.argsort(least, axis=1, kind="stable")[:, :k]
        for q in range(len(d2)):
            total += 1
            tol = 1e-3 * (1.0 + best[q, k])
            if best[q, k] - best[q, k - 1] < tol or np.any(gap[q, top[q]] < tol):
                continue
            checked += 1
            want = np.sort(nearest_sample[q, top[q]])
            order = np.argsort(idx[q, :k])
            assert np.array_equal(idx[q, :k][order], want), q
            shepard = 1.0 / d2[q, want]
            assert np.allclose(w[q, :k][order], shepard / shepard.sum(), rtol=1e-9, atol=0) and not w[q, k:].any()
    assert checked > 0.9 * total


def test_retro_side_evidence_is_off_by_default_and_tests_the_rule_where_it_acts(materials):
    """front_evidence = 3/4 (module front, the diagonal samples near φi = φv, each predicted by
    the rule from its neighbours' factor and by the rows without the diagonal): off by default;
    for B = g(ωh) the rule reads them near exactly (e < 10⁻³ e' in (15°, 15°), (30°, 30°)); where
    the axial slice tells, 4 takes the smaller weight and 3 pools the errors (a weight between the
    two, a mediant); without axial evidence the weight stays 1."""
    ref = lobe_only(lambda h: (0.05 + np.exp(-(h[..., 0] * 0.8 + h[..., 1] * 0.6) ** 2 / 0.01))[..., None])
    m = simulate(ref)
    assert prepare(m, "halfvector")._front._retro is None
    errors = prepare(m, "halfvector", front_evidence=3)._front._retro_errors(m.samples())
    for key in ((1, 1), (2, 2)):
        assert errors[key][0] < 1e-3 * errors[key][1]
    m = simulate(materials["fabric_twill_red"], alpha=135.0, beta=45.0)
    samples = m.samples()
    axial = prepare(m, "halfvector", front_evidence_snap=0.0)._front.accepted(samples)
    four = prepare(m, "halfvector", front_evidence=4, front_evidence_snap=0.0)._front
    three = prepare(m, "halfvector", front_evidence=3, front_evidence_snap=0.0)._front.accepted(samples)
    retro = {key: b / (a + b) for key, (a, b) in four._retro_errors(samples).items()}
    weights, tested = four.accepted(samples), set(retro) & set(four._evidence_keys)
    assert len(tested) > 5 and any(retro[key] < axial[key] - 0.05 for key in tested)
    for key in tested:
        assert weights[key] == min(axial[key], retro[key])
        assert min(axial[key], retro[key]) - 1e-12 <= three[key] <= max(axial[key], retro[key]) + 1e-12
    m = simulate(materials["metal_brushed_gold_40"])
    for mode in (2, 3, 4):
        front = prepare(m, "halfvector", front_evidence=mode)._front
        assert (2, 2) not in front._evidence_keys and front.accepted(m.samples())[(2, 2)] == 1.0


def test_streamed_output_is_mapped_in_base_pages():
    """The streamed apply's output (written once, huge pages cost seconds of system time to first
    touch on the bench's 796 MB): halfvector.small_pages leaves the array as it is and, on Linux,
    marks its whole pages not eligible for transparent huge pages (/proc/self/smaps)."""
    import sys
    from brdf_slices.core.reconstruct import halfvector
    a = np.empty(1 << 23)
    assert halfvector.small_pages(a) is a
    a[:] = 1.0
    small = np.empty(1000)
    assert halfvector.small_pages(small) is small   # (small arrays: nothing to do)
    if not sys.platform.startswith("linux"):
        return
    start = a.ctypes.data + 4096
    eligible, inside = None, False
    with open("/proc/self/smaps") as f:
        for line in f:
            head = line.split()[0]
            if "-" in head and ":" not in head:
                lo, hi = (int(x, 16) for x in head.split("-"))
                inside = lo <= start < hi
            elif inside and head == "THPeligible:":
                eligible = int(line.split()[1])
    assert eligible == 0


def test_neighbours_evidence_weighs_the_rule_above_the_swept_elevations(materials):
    """front_evidence_neighbours (module front; issue 12, the silk cloths' front renders; the default
    is 1 with front_lift_ramp 1 and front_lift_contrast 2): on the silk crêpe the rows predict the neighbours' axial slices
    better, so 1 gives the subspaces (60°, 60°), (75°, 75°) above every swept elevation (37.5° on the
    UTIA plan), which have no evidence of their own at α = 180°, a weight < 0.8 and changes them
    only; with front_lift_ramp only their points with θh above 37.5° change, with
    front_lift_contrast by less at every point; 2 changes only subspaces with both elevations above
    37.5°; kept and streamed agree; where the evidence favours the rule (the demo twill) the table is
    the default's; bad values are refused."""
    ref = models.tabulate(models.generality_families()["microcylinder"]["microcylinder_silk_crepe_30"])
    m = simulate(ref)
    samples = m.samples()
    off = dict(front_evidence_neighbours=0, front_lift_ramp=0.0, front_lift_contrast=0.0)
    base = prepare(m, "halfvector", **off).apply(samples)
    default = dict(front_evidence_neighbours=1, front_lift_ramp=1.0, front_lift_contrast=2.0)
    assert np.array_equal(prepare(m, "halfvector").apply(samples), prepare(m, "halfvector", **default).apply(samples))
    weights = prepare(m, "halfvector", front_evidence_neighbours=1)._front.accepted(samples)
    assert all(weights.get((k, k), 0.0) < 0.8 for k in (4, 5))   # (60°, 60°), (75°, 75°): not the rule alone
    assert prepare(m, "halfvector", **off)._front.accepted(samples)[(4, 4)] == 1.0
    n_t = ref.values.shape[0]
    phi, t = np.radians(ref.grid.phi), np.radians(60.0)
    h = to_cartesian(t, phi[:, None]) + to_cartesian(t, phi[None, :])
    theta_h = np.degrees(np.arctan2(np.hypot(h[..., 0], h[..., 1]), h[..., 2]))
    ramped = None
    for mode, ramp, contrast in ((1, 0.0, 0.0), (1, 1.0, 0.0), (1, 1.0, 2.0), (2, 1.0, 0.0)):
        params = dict(off, front_evidence_neighbours=mode, front_lift_ramp=ramp, front_lift_contrast=contrast)
        out = prepare(m, "halfvector", **params).apply(samples)
        streamed = prepare(m, "halfvector", keep=False, **params).apply(samples)
        assert np.allclose(streamed, out, rtol=0, atol=1e-9 * np.abs(out).max())
        changed = np.abs(out - base).max(axis=(1, 3, 4)) > 1e-12
        allowed = np.eye(n_t, dtype=bool) if mode == 1 else np.minimum.outer(np.arange(n_t), np.arange(n_t)) >= 3
        assert changed[4, 4] and not changed[~allowed].any() and not changed[:3, :3].any()
        assert metrics.psnr(ref.values, out) > metrics.psnr(ref.values, base) + 1.0
        if ramp:   # only where the half vector is above the highest swept elevation (37.5°)
            moved = np.abs(out[4, :, 4, :] - base[4, :, 4, :]).max(axis=-1) > 1e-12
            assert moved.any() and np.all(theta_h[moved] > 37.5)
        if mode == 1 and ramp and not contrast:
            ramped = out
        elif contrast:   # a larger share of the rule everywhere: nearer the default
            assert np.all(np.abs(out - base) <= np.abs(ramped - base) + 1e-12)
            assert np.abs(out - base).sum() < 0.99 * np.abs(ramped - base).sum()
    m = simulate(materials["fabric_twill_red"])   # its neighbours' evidence favours the rule: the table unchanged
    params = dict(front_evidence_neighbours=2, front_lift_ramp=1.0, front_lift_contrast=2.0)
    assert np.array_equal(prepare(m, "halfvector", **params).apply(m.samples()),
                          reconstruct(m, **off).values)
    assert np.array_equal(reconstruct(m).values, reconstruct(m, **off).values)
    for bad in ({"front_evidence_neighbours": 5}, {"front_lift_ramp": -1}, {"front_lift_contrast": 0.5}):
        with pytest.raises(BRDFSlicesError, match="front_evidence_neighbours"):
            prepare(m, "halfvector", **bad)
