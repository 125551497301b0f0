"""Reciprocal twin slices: one slice measured in both orders of its elevation pair.

A plan that measures both (θi, θv) and (θv, θi) (``measurement_plan(..., reciprocity=False)``)
records some configurations twice: by reciprocity B(ωi, ωv) = B(ωv, ωi) (facts §1), a slice of
(θi, θv) whose every sample, light and view swapped, is a sample of the same family's slice of
(θv, θi) is that slice's *twin*.  For the diagonal family that holds for any β (φi + φv is the
same in both orders); for the axial family only where the turn −α is its own inverse (α = 0 or
180°).

A method that reads every sample as a neighbour in both orders sees each twinned configuration
twice: two of its "nearest samples of different slices" are then one point, and a slice left out
to test a rule is still seen through its twin.  :func:`fold_twins` gives the measurement with each
twin dropped and the value of each twinned configuration the mean of its two readings (the
least-squares value under reciprocity); :class:`FoldedOperator` applies an operator prepared on
it to the samples of the full measurement.
"""

import numpy as np

from ..measurement import Slice, SliceMeasurement

__all__ = ["fold_twins", "FoldedOperator"]

TOLERANCE = 1e-6   # degrees: azimuths that agree this well are one configuration


def _twin_order(s, t, alpha, beta):
    """For each sample of ``s`` the index of the sample of ``t`` holding it with light and view
    swapped, or None if some sample of ``s`` has no such twin."""
    if t is None or t.phi_v.size != s.phi_v.size:
        return None
    want_v = np.mod(s.phi_i(alpha, beta), 360.0)     # t's view azimuth = s's light azimuth
    j = np.searchsorted(t.phi_v, want_v)
    j = np.where(j == t.phi_v.size, 0, j)
    gap = np.abs((t.phi_v[j] - want_v + 180.0) % 360.0 - 180.0)
    left = (j - 1) % t.phi_v.size                      # the sample on the other side of want_v
    closer = np.abs((t.phi_v[left] - want_v + 180.0) % 360.0 - 180.0) < gap
    j = np.where(closer, left, j)
    gap = np.abs((t.phi_v[j] - want_v + 180.0) % 360.0 - 180.0)
    light = np.abs((np.mod(t.phi_i(alpha, beta)[j], 360.0) - s.phi_v + 180.0) % 360.0 - 180.0)
    if np.any(gap > TOLERANCE) or np.any(light > TOLERANCE) or np.unique(j).size != j.size:
        return None
    return j


def fold_twins(measurement):
    """``(folded, pairs)``: ``measurement`` without its twin slices, and the (2, N') sample numbers
    of the full measurement whose mean is each sample of ``folded`` (the same number twice where a
    sample has no twin); ``(measurement, None)`` when nothing is twinned.  Of a twin pair the
    slice with θi < θv is kept."""
    starts = measurement.offsets()
    start_of = {id(s): int(o) for s, o in zip(measurement.slices, starts)}
    twin_of = {}   # id(kept slice) -> (dropped slice, order)
    dropped = set()
    for s in measurement.slices:
        if s.theta_i <= s.theta_v:
            continue
        t = measurement.slice(s.kind, s.theta_v, s.theta_i)
        order = _twin_order(s, t, measurement.alpha, measurement.beta)
        if order is not None:
            twin_of[id(t)] = (s, order)
            dropped.add(id(s))
    if not dropped:
        return measurement, None
    kept, first, second = [], [], []
    for s in measurement.slices:
        if id(s) in dropped:
            continue
        own = start_of[id(s)] + np.arange(s.phi_v.size)
        other = own.copy()
        values = s.values
        if id(s) in twin_of:
            d, order = twin_of[id(s)]
            other[order] = start_of[id(d)] + np.arange(d.phi_v.size)
            values = 0.5 * (s.values + d.values[np.argsort(order)])
        kept.append(Slice(s.family if s.family is not None else s.kind, s.theta_i, s.theta_v, s.phi_v, values))
        first.append(own)
        second.append(other)
    folded = SliceMeasurement(measurement.alpha, measurement.beta, kept, measurement.grid,
                              channels=measurement.channels, units=measurement.units, name=measurement.name,
                              metadata=dict(measurement.metadata))
    return folded, np.stack([np.concatenate(first), np.concatenate(second)])


class FoldedOperator:
    """An operator prepared on :func:`fold_twins`' measurement, applied to the full one's samples:
    each method taking samples first folds them (the mean of each twinned configuration's two
    readings); everything else is the inner operator's."""

    def __init__(self, inner, pairs, n_samples):
        self.inner, self.pairs, self.n_samples = inner, pairs, int(n_samples)

    def fold(self, samples):
        """(N', C) folded samples of (N, C) ``samples`` of the full measurement."""
        from .operator import channel_major
        samples = channel_major(samples, self.n_samples).T
        return 0.5 * (samples[self.pairs[0]] + samples[self.pairs[1]])

    def apply(self, samples, measurement=None, choices=None):
        return self.inner.apply(self.fold(samples), None, choices)

    def choices(self, samples):
        return self.inner.choices(self.fold(samples))

    def isotropic_subspaces(self, samples):
        return self.inner.isotropic_subspaces(self.fold(samples))

    def __getattr__(self, name):
        return getattr(self.inner, name)
