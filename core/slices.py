"""Slice geometry, measurement plans and simulated measurements (paper eq. 1, facts §3).

A *plan* lists the slices a device records: for each elevation pair an axial slice
(φi = φv − α) and a diagonal slice (φi = 2π − φv + β), each with its own view azimuths, and
optionally slices of further families (e.g. the retro-reflection slice φi = φv,
:data:`.measurement.RETRO`).
:func:`simulate` samples a full tabulated BRDF along a plan, interpolating bilinearly on the
(φi, φv) torus when samples fall between grid points.
"""

from dataclasses import dataclass

import numpy as np

from .brdf import TabulatedBRDF
from .errors import BRDFSlicesError
from .measurement import AXIAL, DIAGONAL, Slice, SliceMeasurement, slice_phi_i

__all__ = ["PlannedSlice", "measurement_plan", "plan_of", "simulate", "sample_count", "distinct_directions", "torus_interpolate"]


@dataclass(frozen=True)
class PlannedSlice:
    """One slice of a plan: kind (``axial``, ``diagonal`` or a :class:`.measurement.SliceFamily`),
    elevations (degrees) and view azimuths ``phi_v`` (degrees)."""

    kind: str
    theta_i: float
    theta_v: float
    phi_v: tuple


def _azimuths(n, offset=0.0):
    """n equally spaced azimuths (degrees), rounded to float32 so measurement files store
    them exactly."""
    phi = np.mod(offset + 360.0 * np.arange(n) / n, 360.0).astype(np.float32).astype(np.float64)
    return tuple(float(x) for x in np.mod(phi, 360.0))


def measurement_plan(grid, pairs=None, n_samples=None, phi_offset=0.0, reciprocity=True, families=()):
    """The slices a device records on ``grid``.

    Parameters
    ----------
    grid : Grid
        Reconstruction grid; its θ axis gives the elevations.
    pairs : sequence of (θi, θv) in degrees, optional
        Elevation pairs to measure (the device mode of paper Fig. 3 measures only a few).
        Default: every pair of grid elevations, reduced by reciprocity to θi ≤ θv.
    n_samples : int, optional
        Samples per slice (default: the grid's azimuth count, 48 on the UTIA grid).
    phi_offset : float
        Azimuth of the first sample of every slice (degrees); non-zero gives off-grid samples.
    reciprocity : bool
        With the default pairs, measure only θi ≤ θv (the mirror pair follows by reciprocity).
    families : sequence of SliceFamily
        Extra slice families, each measured (``n_samples`` azimuths) in every pair with
        θi, θv > 0, after the classic two.

    Notes
    -----
    Where θi = 0 or θv = 0 the BRDF depends on one azimuth only, so one (axial) slice is
    measured; where θi = θv = 0 the subspace is a single value and one sample is measured.
    """
    n = grid.phi.size if n_samples is None else int(n_samples)
    if n < 1:
        raise BRDFSlicesError(f"samples per slice must be positive, got {n}")
    if pairs is None:
        t = [float(x) for x in grid.theta]
        pairs = [(a, b) for a in t for b in t if (a <= b or not reciprocity)]
    plan = []
    for theta_i, theta_v in pairs:
        theta_i, theta_v = float(theta_i), float(theta_v)
        if theta_i == 0.0 and theta_v == 0.0:
            plan.append(PlannedSlice(AXIAL, theta_i, theta_v, _azimuths(1, phi_offset)))
        elif theta_i == 0.0 or theta_v == 0.0:
            plan.append(PlannedSlice(AXIAL, theta_i, theta_v, _azimuths(n, phi_offset)))
        else:
            for kind in (AXIAL, DIAGONAL) + tuple(families):
                plan.append(PlannedSlice(kind, theta_i, theta_v, _azimuths(n, phi_offset)))
    return plan


def plan_of(measurement):
    """The plan a measurement followed (its slices' kinds, elevations and azimuths)."""
    return [PlannedSlice(s.kind if s.family is None else s.family, s.theta_i, s.theta_v,
                         tuple(float(p) for p in s.phi_v)) for s in measurement.slices]


def sample_count(plan):
    """Number of samples a plan records (see ``docs/sampling.md`` for the UTIA setup)."""
    return int(sum(len(s.phi_v) for s in plan))


def torus_interpolate(subspace, phi_i, phi_v):
    """Bilinear interpolation of one (φi, φv, C) subspace at azimuths in degrees (periodic)."""
    n_i, n_v = subspace.shape[0], subspace.shape[1]
    x = np.mod(np.asarray(phi_i, dtype=np.float64), 360.0) * (n_i / 360.0)
    y = np.mod(np.asarray(phi_v, dtype=np.float64), 360.0) * (n_v / 360.0)
    x0 = np.floor(x).astype(np.int64)
    y0 = np.floor(y).astype(np.int64)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    x0 %= n_i
    y0 %= n_v
    x1 = (x0 + 1) % n_i
    y1 = (y0 + 1) % n_v
    return ((1 - fx) * (1 - fy) * subspace[x0, y0] + fx * (1 - fy) * subspace[x1, y0]
            + (1 - fx) * fy * subspace[x0, y1] + fx * fy * subspace[x1, y1])


def simulate(brdf, alpha=180.0, beta=180.0, plan=None, name=None, **plan_options):
    """Simulate a slice measurement of a full BRDF (paper eq. 1).

    Parameters
    ----------
    brdf : TabulatedBRDF
        The reference.  Its grid becomes the measurement's reconstruction grid.
    alpha, beta : float
        Initial azimuth differences of the axial and diagonal slices (degrees).
    plan : list of PlannedSlice, optional
        Default ``measurement_plan(brdf.grid, **plan_options)``.

    Examples
    --------
    >>> from brdf_slices.core import models
    >>> m = simulate(models.tabulate(models.demo_fabric()))
    >>> m.n_samples
    1921
    """
    if not isinstance(brdf, TabulatedBRDF):
        raise BRDFSlicesError("simulate needs a tabulated BRDF")
    grid = brdf.grid
    if plan is None:
        plan = measurement_plan(grid, **plan_options)
    index = {float(t): k for k, t in enumerate(grid.theta)}
    slices = []
    for p in plan:
        if p.theta_i not in index or p.theta_v not in index:
            raise BRDFSlicesError(f"slice elevations ({p.theta_i:g}°, {p.theta_v:g}°) are not on the BRDF's grid")
        phi_v = np.asarray(p.phi_v, dtype=np.float64)
        phi_i = slice_phi_i(p.kind, phi_v, alpha, beta)
        sub = brdf.subspace(index[p.theta_i], index[p.theta_v])
        slices.append(Slice(p.kind, p.theta_i, p.theta_v, phi_v, torus_interpolate(sub, phi_i, phi_v)))
    return SliceMeasurement(alpha, beta, slices, grid, channels=brdf.channels, units=brdf.units,
                            name=brdf.name if name is None else name)


def distinct_directions(plan, alpha=180.0, beta=180.0):
    """Number of distinct (ωi, ωv) direction pairs a plan records.

    Two samples are the same measurement when they are the same pair of directions: the two
    slices of a subspace cross (twice for α = β = 180°), reciprocity identifies (ωi, ωv) with
    (ωv, ωi) (a θi = θv subspace holds each pair twice), and at θ = 0 the azimuth is void.
    """
    seen = set()
    for p in plan:
        phi_v = np.asarray(p.phi_v, dtype=np.float64)
        phi_i = slice_phi_i(p.kind, phi_v, alpha, beta)
        for a, b in zip(np.round(phi_i, 9) % 360.0, np.round(phi_v, 9) % 360.0):
            light = (p.theta_i, None if p.theta_i == 0.0 else float(a))
            view = (p.theta_v, None if p.theta_v == 0.0 else float(b))
            seen.add(tuple(sorted((light, view), key=lambda d: (d[0], -1.0 if d[1] is None else d[1]))))
    return len(seen)
