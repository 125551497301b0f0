"""Anisotropic stencils: interpolation along curves of constant half-vector azimuth.

References
----------
Vávra & Filip, "BRDF Interpolation using Anisotropic Stencils", eq. 3–5 and 8.  The closed
forms printed as eq. 6–7 do not satisfy eq. 4–5 (facts §4); the exact ones used here:

* φh(P) = atan2(yi + yv, xi + xv) (eq. 3).
* Axial slice (eq. 4), φi = φv − α: the horizontal half vector is the fixed vector
  v0 = sin θi (cos α, −sin α) + sin θv (1, 0) rotated by φv, so φh(B) = φv + arg v0 and
  φv^B = φh(P) − arg v0.  Degenerate where v0 = 0 (sin θi = sin θv and α = 180°).
* Diagonal slice (eq. 5), φi = 2π − φv + β: with ψ = φv − β/2 the horizontal half vector,
  rotated by −β/2, is ((sin θi + sin θv) cos ψ, (sin θv − sin θi) sin ψ), an ellipse, so with
  δ = φh(P) − β/2 and σ = sign(sin θv − sin θi):
  ψ^A = atan2(σ (sin θv + sin θi) sin δ, σ (sin θv − sin θi) cos δ).
  Degenerate where sin θi = sin θv.
* P = s_A(φv^B) · d_A/(d_A + d_B) + s_D(φv^A) · d_B/(d_A + d_B) (eq. 8), d the Euclidean
  distances on the azimuthal torus from P to A (diagonal) and B (axial).

Where a stencil is degenerate, or φh(P) is undefined (ωi + ωv vertical), the row falls back to
the linear method.  Further slice families (axial-type with offset α', diagonal-type with β')
give one more stencil point each, by the same closed forms; all points are blended by inverse
distance (eq. 8 for two).
"""

import numpy as np

from . import linear
from .geometry import TWO_PI, wrap
from .operator import blend_many

NAME = "stencil"
PARAMETERS = {}
ELEVATION_DEPENDENT = True
DEGENERATE = 1e-9


def half_azimuth(theta_i, theta_v, phi_i, phi_v):
    """φh of points in one subspace (eq. 3) and the length of the horizontal half vector."""
    si, sv = np.sin(theta_i), np.sin(theta_v)
    hx = si * np.cos(phi_i) + sv * np.cos(phi_v)
    hy = si * np.sin(phi_i) + sv * np.sin(phi_v)
    return np.arctan2(hy, hx), np.hypot(hx, hy)


def axial_point(theta_i, theta_v, alpha, phi_h):
    """View azimuth φv^B of the axial-slice point with half-vector azimuth φh (eq. 4)."""
    si, sv = np.sin(theta_i), np.sin(theta_v)
    return np.mod(phi_h - np.arctan2(-si * np.sin(alpha), sv + si * np.cos(alpha)), TWO_PI)


def diagonal_point(theta_i, theta_v, beta, phi_h):
    """View azimuth φv^A of the diagonal-slice point with half-vector azimuth φh (eq. 5)."""
    si, sv = np.sin(theta_i), np.sin(theta_v)
    sigma = np.sign(sv - si)
    delta = phi_h - beta / 2
    psi = np.arctan2(sigma * (sv + si) * np.sin(delta), sigma * (sv - si) * np.cos(delta))
    return np.mod(beta / 2 + psi, TWO_PI)


def torus_distance(phi_i, phi_v, qi, qv):
    """Euclidean distance on the (φi, φv) torus (nearest copy in each coordinate)."""
    return np.hypot(wrap(phi_i - qi), wrap(phi_v - qv))


def degenerate(line, theta_i, theta_v):
    """True where the stencil point on ``line`` is not unique (facts §4)."""
    si, sv = np.sin(theta_i), np.sin(theta_v)
    if line.type == "axial":
        return np.hypot(sv + si * np.cos(line.offset), si * np.sin(line.offset)) < DEGENERATE
    return abs(sv - si) < DEGENERATE


def stencil_point(line, theta_i, theta_v, phi_h):
    """View azimuth of the point of ``line`` with half-vector azimuth φh (eq. 4 or 5)."""
    if line.type == "axial":
        return axial_point(theta_i, theta_v, line.offset, phi_h)
    return diagonal_point(theta_i, theta_v, line.offset, phi_h)


def subspace_rows(geom, az):
    """Rows (idx, w) of one subspace with two or more slices (θi, θv > 0) at azimuths ``az``."""
    ti, tv = geom.theta_i, geom.theta_v
    si, sv = np.sin(ti), np.sin(tv)
    lines = geom.slices
    if any(degenerate(line, ti, tv) for line in lines):
        return linear.subspace_rows(geom, az)
    hx = si * az.cos_i + sv * az.cos_v
    hy = si * az.sin_i + sv * az.sin_v
    phi_h = np.arctan2(hy, hx)
    readings = []
    for line in lines:
        q_v = stencil_point(line, ti, tv, phi_h)
        idx, w = line.samples.weights(q_v)
        readings.append((idx, w, torus_distance(az.phi_i, az.phi_v, line.phi_i(q_v), q_v)))
    idx, w = blend_many(readings)
    bad = np.flatnonzero(np.hypot(hx, hy) < DEGENERATE)
    if bad.size:
        f_idx, f_w = linear.subspace_rows(geom, az.subset(bad))
        width = max(idx.shape[1], f_idx.shape[1])
        idx, w = _pad(idx, width), _pad(w, width)
        idx[bad], w[bad] = _pad(f_idx, width), _pad(f_w, width)
    return idx, w


def _pad(a, width):
    return np.pad(a, ((0, 0), (0, width - a.shape[1])))
