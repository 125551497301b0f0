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
the linear method.
"""

import numpy as np

from . import linear
from .geometry import TWO_PI, wrap
from .operator import blend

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


def subspace_rows(geom, az):
    """Rows (idx, w) of one subspace with both slices (θi, θv > 0) at azimuths ``az``."""
    ti, tv = geom.theta_i, geom.theta_v
    si, sv = np.sin(ti), np.sin(tv)
    v0 = np.hypot(sv + si * np.cos(geom.alpha), si * np.sin(geom.alpha))
    if v0 < DEGENERATE or abs(sv - si) < DEGENERATE:
        return linear.subspace_rows(geom, az)
    hx = si * az.cos_i + sv * az.cos_v
    hy = si * az.sin_i + sv * az.sin_v
    phi_h = np.arctan2(hy, hx)
    b_v = axial_point(ti, tv, geom.alpha, phi_h)
    a_v = diagonal_point(ti, tv, geom.beta, phi_h)
    d_b = torus_distance(az.phi_i, az.phi_v, geom.axial_phi_i(b_v), b_v)
    d_a = torus_distance(az.phi_i, az.phi_v, geom.diagonal_phi_i(a_v), a_v)
    ib, wb = geom.axial.weights(b_v)
    ia, wa = geom.diagonal.weights(a_v)
    idx, w = blend(ib, wb, d_b, ia, wa, d_a)
    bad = np.flatnonzero(np.hypot(hx, hy) < DEGENERATE)
    if bad.size:
        f_idx, f_w = linear.subspace_rows(geom, az.subset(bad))
        width = max(idx.shape[1], f_idx.shape[1])
        idx, w = _pad(idx, width), _pad(w, width)
        idx[bad], w[bad] = _pad(f_idx, width), _pad(f_w, width)
    return idx, w


def _pad(a, width):
    return np.pad(a, ((0, 0), (0, width - a.shape[1])))
