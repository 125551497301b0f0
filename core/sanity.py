"""Physical sanity checks on data that reads fine (issue 7): warnings, never errors.

- negative values and NaN / infinite counts;
- reciprocity, f(ωi, ωv) = f(ωv, ωi): in a measurement, the samples of the (θi, θv) and (θv, θi)
  subspaces that coincide once light and view are swapped (a diagonal slice maps onto the
  diagonal slice of the swapped pair, eq. 1; an axial one onto the axial one only when
  α ∈ {0°, 180°}); in a full table, ``values[i, j, k, l]`` against ``values[k, l, i, j]``;
- energy: the directional albedo a(θi, φi) = ∫ f cos θv dωv of a full table, estimated by
  quadrature on the table's own grid, should not exceed 1 (it does first at grazing angles).

:func:`check_measurement` and :func:`check_brdf` return messages for people;
:func:`warn_problems` emits them as :class:`BRDFSlicesWarning`.
"""

import warnings

import numpy as np

from .brdf import TabulatedBRDF
from .errors import BRDFSlicesError, BRDFSlicesWarning
from .measurement import SliceMeasurement

__all__ = ["check_measurement", "check_brdf", "check", "warn_problems", "directional_albedo",
           "RECIPROCITY_TOLERANCE", "ALBEDO_TOLERANCE"]

RECIPROCITY_TOLERANCE = 0.1
"""Relative difference |f1 − f2| / mean(|f1|, |f2|) above which a reciprocal pair is reported."""
ALBEDO_TOLERANCE = 0.01
"""The albedo estimate may exceed 1 by this much (quadrature error) before it is reported."""
_ANGLE_DIGITS = 6  # azimuths that agree to 1e-6° are the same sample position
_TINY = 1e-12


def _value_counts(values, what):
    values = np.asarray(values)
    n_nan = int(np.count_nonzero(np.isnan(values)))
    n_inf = int(np.count_nonzero(np.isinf(values)))
    with np.errstate(invalid="ignore"):
        n_neg = int(np.count_nonzero(values < 0))
    out = []
    if n_neg:
        finite = values[np.isfinite(values)]
        low = float(finite.min()) if finite.size and finite.min() < 0 else float("-inf")
        out.append(f"{n_neg} of {values.size} {what} are negative (lowest {low:.4g})")
    if n_nan:
        out.append(f"{n_nan} of {values.size} {what} are NaN")
    if n_inf:
        out.append(f"{n_inf} of {values.size} {what} are infinite")
    return out


def _relative_difference(a, b):
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.maximum(0.5 * (np.abs(a) + np.abs(b)), _TINY)
        return np.abs(a - b) / scale


def _reciprocity_message(diff, count, what, tolerance, worst_where):
    finite = np.isfinite(diff)
    bad = int(np.count_nonzero(diff[finite] > tolerance))
    if not bad:
        return []
    return [f"reciprocity: {bad} of {count} {what} differ by more than {tolerance:.0%} "
            f"(worst {np.max(diff[finite]):.1%} {worst_where})"]


def _key(theta, phi):
    """Position key of one direction: azimuth rounded, and 0 where θ = 0 (φ has no meaning there)."""
    phi = np.where(np.asarray(theta) == 0.0, 0.0, np.mod(np.round(phi, _ANGLE_DIGITS), 360.0))
    return np.round(np.mod(phi, 360.0), _ANGLE_DIGITS)


def _measurement_reciprocity(m, tolerance):
    positions = {}  # (θi, θv) -> {(φi key, φv key): (values, slice label)}
    for s in m.slices:
        table = positions.setdefault(s.pair, {})
        ki = _key(s.theta_i, s.phi_i(m.alpha, m.beta))
        kv = _key(s.theta_v, s.phi_v)
        for a, b, v in zip(ki, kv, s.values):
            table.setdefault((float(a), float(b)), (v, f"{s.kind} ({s.theta_i:g}°, {s.theta_v:g}°)"))
    diffs, worst, worst_diff = [], "", -1.0
    for (ti, tv), table in positions.items():
        other = positions.get((tv, ti))
        if other is None or (ti, tv) > (tv, ti):
            continue  # each unordered pair once
        for (a, b), (v, label) in table.items():
            if ti == tv and (a, b) >= (b, a):
                continue  # inside one subspace each swapped pair once, a sample never with itself
            match = other.get((b, a))
            if match is None:
                continue
            with np.errstate(invalid="ignore"):
                finite = np.isfinite(v - match[0])
                d = float(np.max(_relative_difference(v, match[0])[finite])) if finite.any() else float("nan")
            diffs.append(d)
            if d > worst_diff:
                worst_diff, worst = d, f"between {label} at φi {a:g}°, φv {b:g}° and {match[1]} at φi {b:g}°, φv {a:g}°"
    if not diffs:
        return []
    return _reciprocity_message(np.array(diffs), len(diffs), "reciprocal sample pairs", tolerance, worst)


def check_measurement(m, reciprocity_tolerance=RECIPROCITY_TOLERANCE, values=True):
    """Sanity problems of a SliceMeasurement, as messages (empty list: nothing found).

    Checks negative / NaN / infinite sample values (unless ``values=False``: the file readers
    report those themselves) and reciprocity between the measured (θi, θv) and (θv, θi)
    subspaces (module docstring).
    """
    if not isinstance(m, SliceMeasurement):
        raise BRDFSlicesError(f"check_measurement needs a SliceMeasurement, got {type(m).__name__}")
    counts = _value_counts(m.samples(), "measured values") if values else []
    return counts + _measurement_reciprocity(m, reciprocity_tolerance)


def _albedo_weights(grid):
    """Quadrature weights w[k] · Δφ with Σ f[k, l] w[k] Δφ ≈ ∫ f cos θ dω.

    θ cells end halfway between grid elevations; the first starts at 0°, the last ends at 90°
    (the table is held constant beyond its last elevation, as the LUT does).  Exact for a
    constant f: Σ w = π, so f = 1/π (white Lambertian) gives albedo 1.
    """
    theta = grid.theta_rad
    edges = np.concatenate([[0.0], 0.5 * (theta[1:] + theta[:-1]), [np.pi / 2]])
    band = 0.5 * (np.sin(edges[1:]) ** 2 - np.sin(edges[:-1]) ** 2)  # ∫ cos θ sin θ dθ over the cell
    return band * (2 * np.pi / grid.phi.size)


def directional_albedo(brdf):
    """Albedo estimate ``a[iθi, iφi, channel]`` = Σ_θv,φv f · cos θv dωv on the table's grid."""
    weights = _albedo_weights(brdf.grid)
    values = np.asarray(brdf.values)
    out = np.empty(values.shape[:2] + values.shape[-1:])
    for i in range(values.shape[0]):  # one θi at a time (large grids)
        out[i] = np.einsum("jklc,k->jc", values[i], weights)
    return out


def _brdf_reciprocity(brdf, tolerance):
    values = np.asarray(brdf.values)
    n = values.shape[0]
    diffs, worst, worst_diff, count = [], "", -1.0, 0
    theta = brdf.grid.theta
    for i in range(n):
        for k in range(i, n):
            a = values[i, :, k, :, :]
            b = np.swapaxes(values[k, :, i, :, :], 0, 1)
            with np.errstate(invalid="ignore"):
                finite = np.isfinite(a - b)
                d = np.nanmax(np.where(finite, _relative_difference(a, b), -1.0), axis=-1)
            d = np.where(d < 0, np.nan, d)
            if i == k:
                d = d[np.triu_indices(d.shape[0], 1)]
            d = d.ravel()
            count += d.size
            diffs.append(d)
            if np.isfinite(d).any() and np.nanmax(d) > worst_diff:
                worst_diff = float(np.nanmax(d))
                worst = f"between subspaces ({theta[i]:g}°, {theta[k]:g}°) and ({theta[k]:g}°, {theta[i]:g}°)"
    return _reciprocity_message(np.concatenate(diffs), count, "reciprocal table entries", tolerance, worst)


def check_brdf(brdf, reciprocity_tolerance=RECIPROCITY_TOLERANCE, albedo_tolerance=ALBEDO_TOLERANCE,
               values=True):
    """Sanity problems of a TabulatedBRDF, as messages (empty list: nothing found).

    Checks negative / NaN / infinite values (unless ``values=False``), reciprocity of the
    table and the directional albedo (energy above 1, reported with the elevation where it
    happens).
    """
    if not isinstance(brdf, TabulatedBRDF):
        raise BRDFSlicesError(f"check_brdf needs a TabulatedBRDF, got {type(brdf).__name__}")
    out = _value_counts(brdf.values, "table values") if values else []
    out += _brdf_reciprocity(brdf, reciprocity_tolerance)
    with np.errstate(invalid="ignore"):
        albedo = directional_albedo(brdf)
        by_theta = np.nanmax(albedo, axis=(1, 2)) if np.isfinite(albedo).any() else None
    if by_theta is not None:
        above = np.flatnonzero(by_theta > 1.0 + albedo_tolerance)
        if above.size:
            theta = brdf.grid.theta
            where = ", ".join(f"{theta[i]:g}° ({by_theta[i]:.3g})" for i in above)
            grazing = " (grazing light)" if theta[above].min() >= 60 else ""
            out.append(f"energy: the directional albedo exceeds 1 at θi = {where}{grazing}; "
                       f"units {brdf.units!r}")
    return out


def check(data, **options):
    """:func:`check_measurement` or :func:`check_brdf`, whichever ``data`` is."""
    if isinstance(data, SliceMeasurement):
        return check_measurement(data, **options)
    return check_brdf(data, **options)


def warn_problems(messages, source=None):
    """Emit each message as a :class:`BRDFSlicesWarning` (prefixed with ``source``, e.g. a file)."""
    for message in messages:
        text = message if source is None else f"{source}: {message}"
        warnings.warn(text, BRDFSlicesWarning, stacklevel=2)
    return list(messages)
