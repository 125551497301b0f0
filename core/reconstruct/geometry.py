"""Per-subspace slice geometry shared by the reconstruction methods.

A :class:`SubspaceGeometry` describes one elevation pair (θi, θv) as a method sees it: the
axial slice (φi = φv − α) and the diagonal slice (φi = 2π − φv + β) with their sample
azimuths and the positions of their samples in the measurement's sample vector.  Where a pair
was not measured but its mirror (θv, θi) was, reciprocity B(ωi, ωv) = B(ωv, ωi) turns the
mirror's slices into slices of this pair: a mirrored axial slice is an axial slice with
α' = −α, a mirrored diagonal slice a diagonal slice with the same β, each sample's new view
azimuth being its old light azimuth.
"""

from dataclasses import dataclass

import numpy as np

from ..measurement import AXIAL, DIAGONAL

TWO_PI = 2.0 * np.pi
SNAP = 1e-9  # interpolation parameters this close to a sample read the sample itself


def wrap(angle):
    """Wrap radians into [−π, π)."""
    return np.mod(angle + np.pi, TWO_PI) - np.pi


@dataclass(frozen=True, eq=False)
class SliceSamples:
    """Sample azimuths φv (radians, sorted in [0, 2π)) of one slice and their sample indices."""

    phi_v: np.ndarray
    index: np.ndarray

    def weights(self, phi_v):
        """Linear interpolation along the slice at view azimuths ``phi_v`` (radians, periodic).

        Returns ``(idx, w)`` of shape (..., 2): the two neighbouring samples and their weights.
        A slice of one sample is constant.
        """
        n = self.phi_v.size
        q = np.mod(phi_v, TWO_PI)
        if n == 1:
            idx = np.broadcast_to(self.index[0], q.shape + (2,))
            w = np.zeros(q.shape + (2,))
            w[..., 0] = 1.0
            return idx, w
        upper = np.searchsorted(self.phi_v, q, side="right")  # first sample above q
        lower = upper - 1                                      # -1 wraps to the last sample
        upper = upper % n
        lo = self.phi_v[lower]
        span = np.mod(self.phi_v[upper] - lo, TWO_PI)
        span = np.where(span == 0, TWO_PI, span)
        t = np.mod(q - lo, TWO_PI) / span
        t = np.where(t > 1.0 - SNAP, 1.0, np.where(t < SNAP, 0.0, t))  # samples are read exactly
        idx = np.stack([self.index[lower], self.index[upper]], axis=-1)
        w = np.stack([1.0 - t, t], axis=-1)
        return idx, w

    def is_sample(self, phi_v, tol=1e-9):
        """Sample number (or −1) at each azimuth: where a grid point is a measured sample."""
        q = np.mod(phi_v, TWO_PI)
        k = np.searchsorted(self.phi_v, q)
        best = np.full(q.shape, -1, dtype=np.int64)
        for cand in (k - 1, k % self.phi_v.size):
            d = np.abs(wrap(q - self.phi_v[cand]))
            best = np.where((d < tol) & (best < 0), cand, best)
        return best


@dataclass(frozen=True, eq=False)
class SubspaceGeometry:
    """What a method needs to reconstruct the subspace (θi, θv) of the grid.

    ``theta_i``/``theta_v``/``alpha``/``beta`` are in radians; ``axial``/``diagonal`` are
    :class:`SliceSamples` or None when that slice is unavailable.
    """

    theta_i: float
    theta_v: float
    alpha: float
    beta: float
    axial: SliceSamples
    diagonal: SliceSamples

    def axial_phi_i(self, phi_v):
        return phi_v - self.alpha

    def diagonal_phi_i(self, phi_v):
        return TWO_PI - phi_v + self.beta


def slice_samples(phi_v_deg, index):
    phi = np.mod(np.radians(np.asarray(phi_v_deg, dtype=np.float64)), TWO_PI)
    order = np.argsort(phi, kind="stable")
    return SliceSamples(phi[order], np.asarray(index, dtype=np.int64)[order])


def subspace_geometries(measurement):
    """Map (θi, θv) in degrees -> :class:`SubspaceGeometry` for every pair that a slice or
    reciprocity covers (own slices first, mirrored ones where a kind is missing)."""
    alpha, beta = np.radians(measurement.alpha), np.radians(measurement.beta)
    own = {}
    for s, start in zip(measurement.slices, measurement.offsets()):
        own.setdefault(s.pair, {})[s.kind] = (s, np.arange(start, start + s.phi_v.size))
    result = {}
    pairs = set(own) | {(b, a) for (a, b) in own}
    for pair in pairs:
        mine = own.get(pair, {})
        mirror = own.get((pair[1], pair[0]), {})
        axial = diagonal = None
        a_alpha = alpha
        if AXIAL in mine:
            s, idx = mine[AXIAL]
            axial = slice_samples(s.phi_v, idx)
        elif AXIAL in mirror:
            s, idx = mirror[AXIAL]
            axial = slice_samples(s.phi_i(measurement.alpha, measurement.beta), idx)
            a_alpha = -alpha
        if DIAGONAL in mine:
            s, idx = mine[DIAGONAL]
            diagonal = slice_samples(s.phi_v, idx)
        elif DIAGONAL in mirror:
            s, idx = mirror[DIAGONAL]
            diagonal = slice_samples(s.phi_i(measurement.alpha, measurement.beta), idx)
        result[pair] = SubspaceGeometry(np.radians(pair[0]), np.radians(pair[1]), a_alpha, beta, axial, diagonal)
    return result
