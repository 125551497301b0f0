"""Per-subspace slice geometry shared by the reconstruction methods.

A :class:`SubspaceGeometry` describes one elevation pair (θi, θv) as a method sees it: the
axial slice (φi = φv − α) and the diagonal slice (φi = 2π − φv + β) with their sample
azimuths.  Samples are numbered *locally* (axial first, then diagonal, each sorted by φv);
``sample_index`` maps local numbers to positions in the measurement's sample vector, so rows
built for one subspace serve every subspace with the same slice geometry.

Where a pair was not measured but its mirror (θv, θi) was, reciprocity B(ωi, ωv) = B(ωv, ωi)
turns the mirror's slices into slices of this pair: a mirrored axial slice is an axial slice
with α' = −α, a mirrored diagonal slice a diagonal slice with the same β, each sample's new
view azimuth being its old light azimuth.

Slices of further families (:class:`..measurement.SliceFamily`, e.g. the retro-reflection
slice) are ``extra`` :class:`FamilySlice` entries, numbered after the classic two; mirrored
like the classic ones (an axial-type offset changes sign).  :attr:`SubspaceGeometry.slices`
lists all of a subspace's slices, classic first, so a method can use every family.
"""

from dataclasses import dataclass

import numpy as np

from ..measurement import AXIAL, DIAGONAL

TWO_PI = 2.0 * np.pi
SNAP = 1e-9  # interpolation parameters this close to a sample read the sample itself


def wrap(angle):
    """Wrap radians into [−π, π)."""
    return np.mod(angle + np.pi, TWO_PI) - np.pi


class SliceSamples:
    """Sample azimuths φv (radians, sorted in [0, 2π)) of one slice and their local numbers."""

    def __init__(self, phi_v, index):
        self.phi_v = np.asarray(phi_v, dtype=np.float64)
        self.index = np.asarray(index, dtype=np.intp)
        n = self.phi_v.size
        self.step = TWO_PI / n
        expected = self.phi_v[0] + self.step * np.arange(n)
        self.uniform = n > 1 and bool(np.all(np.abs(self.phi_v - expected) < 1e-12)) and bool(
            np.all(np.diff(self.index) == 1))

    def key(self):
        return (self.phi_v.tobytes(), int(self.index[0]))

    def weights(self, phi_v):
        """Linear interpolation along the slice at view azimuths ``phi_v`` (radians, periodic).

        Returns ``(idx, w)`` of shape (..., 2): the two neighbouring samples (local numbers)
        and their weights.  A slice of one sample is constant.
        """
        n = self.phi_v.size
        q = np.mod(phi_v, TWO_PI)
        if n == 1:
            idx = np.broadcast_to(self.index[0], q.shape + (2,))
            w = np.zeros(q.shape + (2,))
            w[..., 0] = 1.0
            return idx, w
        if self.uniform:
            x = np.mod(q - self.phi_v[0], TWO_PI) / self.step
            lower = np.floor(x)
            t = x - lower
            lower = lower.astype(np.intp) % n
            upper = lower + 1
            upper[upper == n] = 0
            base = self.index[0]
            lo_idx, up_idx = lower + base, upper + base
        else:
            upper = np.searchsorted(self.phi_v, q, side="right")  # first sample above q
            lower = upper - 1                                      # -1 wraps to the last one
            upper = upper % n
            lo = self.phi_v[lower]
            span = np.mod(self.phi_v[upper] - lo, TWO_PI)
            span = np.where(span == 0, TWO_PI, span)
            t = np.mod(q - lo, TWO_PI) / span
            lo_idx, up_idx = self.index[lower], self.index[upper]
        t = np.where(t > 1.0 - SNAP, 1.0, np.where(t < SNAP, 0.0, t))  # samples are read exactly
        return np.stack([lo_idx, up_idx], axis=-1), np.stack([1.0 - t, t], axis=-1)

    def is_sample(self, phi_v, tol=1e-9):
        """Local sample number (or −1) at each azimuth: where a grid point is a measured sample."""
        q = np.mod(phi_v, TWO_PI)
        k = np.searchsorted(self.phi_v, q)
        best = np.full(q.shape, -1, dtype=np.intp)
        for cand in (k - 1, k % self.phi_v.size):
            d = np.abs(wrap(q - self.phi_v[cand]))
            best = np.where((d < tol) & (best < 0), self.index[cand], best)
        return best


@dataclass(frozen=True, eq=False)
class FamilySlice:
    """One slice of a subspace as a line of the torus: ``type`` ``axial`` (φi = φv − offset) or
    ``diagonal`` (φi = 2π − φv + offset), ``offset`` in radians, and its samples."""

    type: str
    offset: float
    samples: SliceSamples

    def phi_i(self, phi_v):
        return phi_v - self.offset if self.type == AXIAL else TWO_PI - phi_v + self.offset

    def on_line(self, phi_i, phi_v, tol=1e-9):
        """True where (φi, φv) lies on this slice's line."""
        if self.type == AXIAL:
            return np.abs(wrap(phi_i - phi_v + self.offset)) < tol
        return np.abs(wrap(phi_i + phi_v - TWO_PI - self.offset)) < tol

    def key(self):
        return (self.type, self.offset, self.samples.key())


@dataclass(frozen=True, eq=False)
class SubspaceGeometry:
    """What a method needs to reconstruct the subspace (θi, θv) of the grid.

    ``theta_i``/``theta_v``/``alpha``/``beta`` are in radians; ``axial``/``diagonal`` are
    :class:`SliceSamples` or None when that slice is unavailable; ``sample_index`` maps local
    sample numbers to the measurement's sample vector; ``mirrored`` is True when every slice
    comes from the mirror pair by reciprocity.
    """

    theta_i: float
    theta_v: float
    alpha: float
    beta: float
    axial: SliceSamples
    diagonal: SliceSamples
    sample_index: np.ndarray
    mirrored: bool = False
    extra: tuple = ()

    @property
    def slices(self):
        """Every available slice as a :class:`FamilySlice`, classic axial and diagonal first."""
        out = [FamilySlice(AXIAL, self.alpha, self.axial)] if self.axial is not None else []
        if self.diagonal is not None:
            out.append(FamilySlice(DIAGONAL, self.beta, self.diagonal))
        return out + list(self.extra)

    def axial_phi_i(self, phi_v):
        return phi_v - self.alpha

    def diagonal_phi_i(self, phi_v):
        return TWO_PI - phi_v + self.beta

    def key(self, elevation_dependent):
        """What rows built for this subspace depend on (local sample numbering)."""
        elevations = (self.theta_i, self.theta_v) if elevation_dependent else (
            self.theta_i == 0.0, self.theta_v == 0.0)
        return (self.alpha, self.beta, elevations,
                None if self.axial is None else self.axial.key(),
                None if self.diagonal is None else self.diagonal.key(), tuple(f.key() for f in self.extra))


def _sorted_slice(phi_v_deg, global_index, start):
    phi = np.mod(np.radians(np.asarray(phi_v_deg, dtype=np.float64)), TWO_PI)
    order = np.argsort(phi, kind="stable")
    return SliceSamples(phi[order], start + np.arange(phi.size)), np.asarray(global_index)[order]


def subspace_geometries(measurement):
    """Map (θi, θv) in degrees -> :class:`SubspaceGeometry` for every pair that a slice or
    reciprocity covers (own slices first, mirrored ones where a kind is missing)."""
    families = measurement.families
    own = {}
    for s, start in zip(measurement.slices, measurement.offsets()):
        own.setdefault(s.pair, {})[s.kind] = (s, np.arange(start, start + s.phi_v.size))
    result = {}
    for pair in sorted(set(own) | {(b, a) for (a, b) in own}):
        mine = own.get(pair, {})
        mirror = own.get((pair[1], pair[0]), {})
        parts, slices, n = [], [], 0
        for family in families:
            offset = np.radians(family.offset)
            if family.name in mine:
                s, idx = mine[family.name]
                phi = s.phi_v
            elif family.name in mirror:
                s, idx = mirror[family.name]
                phi = s.phi_i(measurement.alpha, measurement.beta)
                if family.type == AXIAL:
                    offset = -offset
            else:
                slices.append(None)
                continue
            samples, global_idx = _sorted_slice(phi, idx, n)
            slices.append(FamilySlice(family.type, offset, samples))
            parts.append(global_idx)
            n += global_idx.size
        axial, diagonal = slices[0], slices[1]
        result[pair] = SubspaceGeometry(
            np.radians(pair[0]), np.radians(pair[1]), np.radians(measurement.alpha) if axial is None else axial.offset,
            np.radians(measurement.beta), None if axial is None else axial.samples,
            None if diagonal is None else diagonal.samples, np.concatenate(parts), mirrored=not mine,
            extra=tuple(f for f in slices[2:] if f is not None))
    return result
