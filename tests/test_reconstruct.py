"""Reconstruction: stencil geometry (facts §4), exactness, reciprocity, θ = 0, device mode."""

import numpy as np
import pytest

from brdf_slices.core.brdf import Grid, TabulatedBRDF, UTIA_GRID, to_cartesian
from brdf_slices.core.errors import BRDFSlicesError
from brdf_slices.core.reconstruct import METHODS, prepare, reconstruct, anisotropy
from brdf_slices.core.reconstruct import stencil
from brdf_slices.core.reconstruct.geometry import SliceSamples, wrap
from brdf_slices.core.slices import measurement_plan, simulate


def table(grid, f):
    """Tabulate f(wi, wv) -> (..., C) on a grid."""
    t, p = np.radians(grid.theta), np.radians(grid.phi)
    ti, pi, tv, pv = np.meshgrid(t, p, t, p, indexing="ij")
    values = f(to_cartesian(ti, pi), to_cartesian(tv, pv))
    channels = ("R", "G", "B")[: values.shape[-1]] if values.shape[-1] == 3 else ("Y",)
    return TabulatedBRDF(grid, values, channels=channels, name="test")


def fibre(axis_deg=20.0, width=0.15):
    """A reciprocal anisotropic lobe where ωh·u ≈ 0 (the paper's highlight condition)."""
    u = np.array([np.cos(np.radians(axis_deg)), np.sin(np.radians(axis_deg)), 0.0])

    def f(wi, wv):
        h = wi + wv
        h = h / np.linalg.norm(h, axis=-1, keepdims=True)
        lobe = np.exp(-((h @ u) / width) ** 2)
        return np.stack([0.2 + 2 * lobe, 0.1 + lobe, 0.05 + 0 * lobe], axis=-1)
    return f


def isotropic(wi, wv):
    h = wi + wv
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    v = 0.1 + 3 * np.exp(-(1 - h[..., 2]) / 0.05)
    return np.stack([v, 0.5 * v, 0.25 * v], axis=-1)


@pytest.fixture(scope="module")
def fabric():
    return table(UTIA_GRID, fibre())


def random_geometry(rng, n):
    ti, tv = rng.uniform(0.05, 1.5, n), rng.uniform(0.05, 1.5, n)
    alpha, beta = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n)
    pi, pv = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n)
    return ti, tv, alpha, beta, pi, pv


def test_stencil_points_reproduce_half_vector_azimuth_and_lie_on_slices():
    rng = np.random.default_rng(1)
    ti, tv, alpha, beta, pi, pv = random_geometry(rng, 20000)
    si, sv = np.sin(ti), np.sin(tv)
    ok = (np.abs(si - sv) > 1e-3) & (np.hypot(sv + si * np.cos(alpha), si * np.sin(alpha)) > 1e-3)
    phi_h, length = stencil.half_azimuth(ti, tv, pi, pv)
    ok &= length > 1e-3
    b_v = stencil.axial_point(ti, tv, alpha, phi_h)
    a_v = stencil.diagonal_point(ti, tv, beta, phi_h)
    b_i = b_v - alpha                      # on the axial slice by construction (eq. 1)
    a_i = 2 * np.pi - a_v + beta           # on the diagonal slice
    h_b, _ = stencil.half_azimuth(ti, tv, b_i, b_v)
    h_a, _ = stencil.half_azimuth(ti, tv, a_i, a_v)
    assert ok.mean() > 0.95
    assert np.max(np.abs(wrap(h_b - phi_h))[ok]) < 1e-9
    assert np.max(np.abs(wrap(h_a - phi_h))[ok]) < 1e-9
    assert np.max(np.abs(wrap(b_i - b_v + alpha))) < 1e-12
    assert np.max(np.abs(wrap(a_i + a_v - 2 * np.pi - beta))) < 1e-12


def test_printed_equation_6_misses_the_stencil_condition():
    """facts §4: eq. 6-7 as printed do not satisfy eq. 4-5 (kept as evidence for the closed forms)."""
    rng = np.random.default_rng(2)
    ti, tv, alpha, beta, pi, pv = random_geometry(rng, 2000)
    phi_h, _ = stencil.half_azimuth(ti, tv, pi, pv)
    c1, c2 = np.sin(tv) * np.sin(phi_h), np.sin(tv) * np.cos(phi_h)
    c3 = lambda v: np.sin(ti) * np.cos(v) * np.sin(phi_h)
    c4 = lambda v: np.sin(ti) * np.sin(v) * np.cos(phi_h)
    c5 = lambda v: np.sin(ti) * np.cos(v) * np.cos(phi_h)
    c6 = lambda v: np.sin(ti) * np.sin(v) * np.sin(phi_h)
    b_v = np.arctan2(c1 + c3(alpha) - c4(alpha), c2 - c5(alpha) - c6(alpha))
    h_b, _ = stencil.half_azimuth(ti, tv, b_v - alpha, b_v)
    assert np.median(np.abs(wrap(h_b - phi_h))) > 0.1


def test_slice_interpolation_is_linear_and_periodic():
    s = SliceSamples(np.radians([0.0, 90.0, 180.0, 270.0]), np.array([10, 11, 12, 13]))
    idx, w = s.weights(np.radians(np.array([45.0, 315.0, 90.0, 360.0])))
    assert idx.tolist() == [[10, 11], [13, 10], [11, 12], [10, 11]]
    assert np.allclose(w, [[0.5, 0.5], [0.5, 0.5], [1, 0], [1, 0]])


@pytest.mark.parametrize("method", list(METHODS))
def test_measured_samples_are_reproduced_exactly(fabric, method):
    m = simulate(fabric)
    rec = reconstruct(m, method)
    theta = list(UTIA_GRID.theta)
    for s in m.slices:
        i, j = theta.index(s.theta_i), theta.index(s.theta_v)
        a = np.round(s.phi_i(m.alpha, m.beta) / 7.5).astype(int) % 48
        b = np.round(s.phi_v / 7.5).astype(int) % 48
        assert np.array_equal(rec.values[i, a, j, b], s.values), (s.kind, s.pair)
        # reciprocity: the mirror subspace holds the same sample at swapped azimuths
        assert np.array_equal(rec.values[j, b, i, a], s.values), (s.kind, s.pair)


@pytest.mark.parametrize("method", list(METHODS))
def test_reconstruction_is_reciprocal(fabric, method):
    rec = reconstruct(simulate(fabric), method).values
    assert np.allclose(rec, rec.transpose(2, 3, 0, 1, 4), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", list(METHODS))
def test_zero_elevation_subspaces_come_exactly_from_one_slice(fabric, method):
    ref = fabric.values
    rec = reconstruct(simulate(fabric), method).values
    assert np.allclose(rec[0], ref[0], rtol=0, atol=1e-12)        # θi = 0: all φi, φv
    assert np.allclose(rec[:, :, 0], ref[:, :, 0], rtol=0, atol=1e-12)


def test_isotropic_input_auto_equals_linear():
    m = simulate(table(UTIA_GRID, isotropic))
    score, per = anisotropy(m)
    assert score < 1e-12 and max(per.values()) < 1e-12
    assert np.array_equal(reconstruct(m, "auto").values, reconstruct(m, "linear").values)


def test_stencil_beats_linear_where_elevations_differ(fabric):
    m = simulate(fabric)
    ref = fabric.values
    lin, st = reconstruct(m, "linear").values, reconstruct(m, "stencil").values
    i, j = 1, 5  # (15°, 75°)
    err = lambda r: np.mean((r[i, :, j] - ref[i, :, j]) ** 2)
    assert err(st) < 0.5 * err(lin)
    assert anisotropy(m)[0] > 0.1


def test_stencil_is_exact_for_functions_of_the_half_vector_azimuth():
    """With dense slices a BRDF that depends on φh only is reproduced up to interpolation error."""
    grid = Grid.regular(15.0, 2.0, 75.0)
    f = lambda wi, wv: (1.5 + np.cos(2 * np.arctan2(wi[..., 1] + wv[..., 1], wi[..., 0] + wv[..., 0])))[..., None]
    ref = table(grid, f)
    plan = [p for p in measurement_plan(grid, n_samples=720) if p.theta_i == 15.0 and p.theta_v == 60.0]
    m = simulate(ref, plan=plan)
    st = reconstruct(m, "stencil").values[1, :, 4]
    lin = reconstruct(m, "linear").values[1, :, 4]
    assert np.max(np.abs(st - ref.values[1, :, 4])) < 2e-3
    assert np.max(np.abs(lin - ref.values[1, :, 4])) > 0.3


def test_off_grid_samples_and_other_alpha_beta(fabric):
    m = simulate(fabric, alpha=150.0, beta=200.0, n_samples=37, phi_offset=3.3)
    for method in METHODS:
        rec = reconstruct(m, method).values
        assert np.all(np.isfinite(rec))
        assert 10 * np.log10(fabric.values.max() ** 2 / np.mean((rec - fabric.values) ** 2)) > 10


def test_device_mode_fills_unmeasured_pairs(fabric):
    pairs = [(15.0, 45.0), (45.0, 75.0), (15.0, 75.0), (45.0, 45.0)]
    m = simulate(fabric, plan=measurement_plan(UTIA_GRID, pairs=pairs))
    op = prepare(m, "linear")
    assert len(op.fills) == 36 - 7
    rec = reconstruct(m, "hybrid").values
    assert np.all(np.isfinite(rec))
    assert np.allclose(rec, rec.transpose(2, 3, 0, 1, 4))
    # a filled pair is a convex combination of covered ones
    assert rec[2, :, 2].min() >= fabric.values.min() - 1e-12


def test_operator_is_cached_and_shared_between_materials(fabric):
    a = simulate(fabric)
    b = simulate(table(UTIA_GRID, fibre(70.0, 0.3)))
    assert prepare(a, "stencil") is prepare(b, "stencil")
    ra = prepare(a, "stencil").apply(a.samples())
    assert np.array_equal(ra, reconstruct(a, "stencil").values)


def test_streaming_equals_kept_operator(fabric):
    m = simulate(fabric)
    for method in ("linear", "auto"):
        assert np.array_equal(reconstruct(m, method, keep=False).values, reconstruct(m, method).values)


def test_bad_method_and_parameters(fabric):
    m = simulate(fabric)
    with pytest.raises(BRDFSlicesError, match="unknown method 'cubic'"):
        reconstruct(m, "cubic")
    with pytest.raises(BRDFSlicesError, match="no parameter"):
        reconstruct(m, "linear", min_delta_theta=10)
    with pytest.raises(BRDFSlicesError, match="must be a number"):
        reconstruct(m, "hybrid", min_delta_theta="x")
    m.slices[3].values[5, 0] = np.nan
    with pytest.raises(BRDFSlicesError, match="NaN"):
        reconstruct(m, "linear")


def test_halfvector_without_kept_rows_streams_the_same_rows(fabric):
    """Very fine grids do not keep the rows: halfvector searches them subspace by subspace at
    apply time (no fallback to another method)."""
    import warnings
    m = simulate(fabric)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = reconstruct(m, "halfvector", keep=False)
    assert rec.metadata["rows"] == "streamed" and prepare(m, "halfvector", keep=False).nbytes == 0
    assert "rows" not in reconstruct(m, "halfvector").metadata
    assert np.allclose(rec.values, reconstruct(m, "halfvector").values, rtol=1e-12, atol=1e-12)


def _retro_band_error(rec, ref):
    """Mean squared error where |φi − φv| ≤ 15° in the subspaces θi = θv > 0 (the front view)."""
    phi = np.radians(UTIA_GRID.phi)
    band = np.abs(wrap(phi[:, None] - phi[None, :])) <= np.radians(15.01)
    return np.mean([np.mean((rec[k, :, k][band] - ref[k, :, k][band]) ** 2) for k in range(1, 6)])


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_uses_an_extra_slice_family(fabric, method):
    """A retro-reflection slice (φi = φv) as a third family: kept exactly, reciprocal, and it
    makes the front-view neighbourhood better than the classic two alone."""
    from brdf_slices.core.measurement import RETRO
    m = simulate(fabric, families=(RETRO,))
    assert [f.name for f in m.families] == ["axial", "diagonal", "retro"]
    assert sum(s.kind == "retro" for s in m.slices) == 15
    rec = reconstruct(m, method).values
    theta = list(UTIA_GRID.theta)
    for s in m.slices:
        i, j = theta.index(s.theta_i), theta.index(s.theta_v)
        a = np.round(s.phi_i(m.alpha, m.beta) / 7.5).astype(int) % 48
        b = np.round(s.phi_v / 7.5).astype(int) % 48
        assert np.array_equal(rec[i, a, j, b], s.values), (s.kind, s.pair)
    assert np.allclose(rec, rec.transpose(2, 3, 0, 1, 4), rtol=1e-12, atol=1e-12)
    classic = reconstruct(simulate(fabric), method).values
    assert _retro_band_error(rec, fabric.values) < 0.2 * _retro_band_error(classic, fabric.values)


def test_linear_blends_any_number_of_slices_by_inverse_distance():
    from brdf_slices.core.reconstruct.operator import blend, blend_many
    rng = np.random.default_rng(4)
    d = rng.uniform(0, 1, (3, 50))
    d[:, :5] = 0.0
    d[2, 5:10] = 0.0
    one = lambda k: (np.full((50, 1), k), np.ones((50, 1)), d[k])
    two = blend(*one(0), *one(1))
    assert np.allclose(blend_many([one(0), one(1)])[1], two[1]) and np.allclose(two[1].sum(1), 1)
    idx, w = blend_many([one(0), one(1), one(2)])
    assert np.allclose(w.sum(axis=1), 1.0)
    assert np.allclose(w[:5], 1 / 3) and np.allclose(w[5:10], [0, 0, 1])     # zero distances share
    expected = (1 / d[:, 10:]) / (1 / d[:, 10:]).sum(axis=0)
    assert np.allclose(w[10:], expected.T)


def test_slice_families_are_checked():
    from brdf_slices.core.measurement import RETRO, Slice, SliceFamily, SliceMeasurement
    with pytest.raises(BRDFSlicesError, match="unknown type"):
        SliceFamily("retro", "radial", 0.0)
    with pytest.raises(BRDFSlicesError, match="one word"):
        SliceFamily("two words", "axial", 0.0)
    with pytest.raises(BRDFSlicesError, match="classic families"):
        Slice(SliceFamily("axial", "axial", 10.0), 15, 15, [0.0], [1.0])
    with pytest.raises(BRDFSlicesError, match="unknown slice kind 'retro'"):
        Slice("retro", 15, 15, [0.0], [1.0])
    other = SliceFamily("retro", "axial", 5.0)
    with pytest.raises(BRDFSlicesError, match="defined twice"):
        SliceMeasurement(180, 180, [Slice(RETRO, 15, 15, [0.0], [1.0]), Slice(other, 30, 30, [0.0], [1.0])],
                         UTIA_GRID, ("Y",))
    s = Slice(SliceFamily("tilted", "diagonal", 40.0), 15, 30, [10.0], [1.0])
    assert s.type == "diagonal" and s.phi_i(180.0, 180.0).tolist() == [30.0]


def test_orbit_rows_equal_the_rows_they_reduce(monkeypatch):
    """OrbitRows: rows equal up to a sample permutation (of the group the permutations generate)
    are read once from the permuted sample vectors; any table order; rows that only hash alike
    stay their own (every row colliding); one-entry rows exactly."""
    from brdf_slices.core.reconstruct import operator
    rng = np.random.default_rng(3)
    n = 40
    turn, flip = np.roll(np.arange(n), n // 4), -np.arange(n) % n          # do not commute: a group of 8
    base_idx, base_w = rng.integers(0, n, (30, 5)), rng.uniform(0, 1, (30, 5))
    base_w[::4, 2:] = 0.0                                                  # rows with fewer entries
    base_w[1::7] = np.eye(5)[0]                                           # one-hot rows
    images = [base_idx, turn[base_idx], flip[base_idx], turn[flip[base_idx]], rng.integers(0, n, (30, 5))]
    rows = operator.SparseRows(np.concatenate(images), np.tile(base_w, (5, 1)))
    table = rng.permutation(np.repeat(np.arange(rows.n_rows), 2))
    samples = rng.uniform(0, 1, (n, 3))
    plain = rows.apply(np.ascontiguousarray(samples.T)).T[table]
    orbit = operator.OrbitRows(rows, n, [turn, flip], table)
    assert orbit.perms.shape[0] == 8 and orbit.n_reps < 2.5 * 30
    got = orbit.apply(samples)
    assert got.flags.c_contiguous and np.allclose(got, plain, rtol=1e-14, atol=0)
    needed = rng.uniform(size=table.size) < 0.3                          # only the representatives these read
    groups, n_reps, source = orbit.restrict(needed)
    part = orbit.values(samples, np.empty((n_reps * orbit.perms.shape[0], 3)), groups)
    assert n_reps < orbit.n_slots and np.all(source[~needed] == -1)   # (value slots: representatives in batches)
    assert np.array_equal(part[source[needed]], got[needed])
    one = np.isin(table % 30, np.arange(1, 30, 7))
    assert np.array_equal(got[one], plain[one])
    wide = operator.OrbitRows(rows, n, [rng.permutation(n), turn], table)   # a large group, cut
    assert np.allclose(wide.apply(samples), plain, rtol=1e-14, atol=0)
    monkeypatch.setattr(operator, "_hash_multipliers", lambda k, seed: np.zeros((2, k, 1), dtype=np.uint64))
    colliding = operator.OrbitRows(rows, n, [turn, flip], table)
    assert colliding.n_reps > orbit.n_reps and np.allclose(colliding.apply(samples), plain, rtol=1e-14, atol=0)
