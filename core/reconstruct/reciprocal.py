"""Reciprocal twin slices: one slice line measured in both orders of its elevation pair.

A plan that measures both (θi, θv) and (θv, θi) (``measurement_plan(..., reciprocity=False)``, or
a lab measuring every ordered pair) records some configurations twice: by reciprocity
B(ωi, ωv) = B(ωv, ωi) (facts §1), a slice of (θi, θv) with light and view swapped lies on the line
of the same family's slice of (θv, θi) — its *twin* — whenever swapping maps the family's line
onto itself: for the diagonal type (φi + φv is the same in both orders) at any β, for the axial
type only where its turn −offset is its own inverse (offset 0 or 180°), and for any family where
θv = 0 (the light of the swapped slice is the normal, where azimuth means nothing).

A method that reads every sample as a neighbour in both orders sees each twinned configuration
twice: two of its "nearest samples of different slices" are then one point, and a slice left out
to test a rule is still seen through its twin.  :func:`fold_twins` gives the measurement with each
twin merged into the kept slice (θi < θv): the swapped samples join it, and where one coincides
with a sample of the kept slice the configuration's value is the mean of its two readings (the
least-squares value under reciprocity).  :class:`FoldedOperator` applies an operator prepared on
the folded measurement to the samples of the full one.
"""

import numpy as np

from ..measurement import Slice, SliceMeasurement

__all__ = ["fold_twins", "FoldedOperator"]

TOLERANCE = 1e-6   # degrees: azimuths that agree this well are one configuration


def _angle(a, b):
    """|a − b| in degrees, wrapped to [0, 180]."""
    return np.abs((np.asarray(a) - b + 180.0) % 360.0 - 180.0)


def _swaps_onto_its_line(s, family):
    """Whether every sample of ``s`` (θi > θv), light and view swapped, lies on the line of the
    slice of (θv, θi) of the same ``family`` (a :class:`.measurement.SliceFamily`)."""
    return s.theta_v == 0.0 or family.type == "diagonal" or _angle(family.offset, 0.0) % 180.0 < TOLERANCE


def _swapped_view(s, alpha, beta):
    """View azimuths of the samples of ``s`` with light and view swapped (= their light azimuths)."""
    return np.mod(s.phi_i(alpha, beta), 360.0)


def fold_twins(measurement):
    """``(folded, pairs)``: ``measurement`` with each twin slice (θi > θv) merged into its twin, and
    the (2, N') sample numbers of the full measurement whose mean is each sample of ``folded`` (the
    same number twice where a configuration was read once); ``(measurement, None)`` when no slice
    has a twin."""
    starts = {id(s): int(o) for s, o in zip(measurement.slices, measurement.offsets())}
    merged = {}    # id(kept slice) -> the twin merged into it
    for s in measurement.slices:
        if s.theta_i <= s.theta_v:
            continue
        t = measurement.slice(s.kind, s.theta_v, s.theta_i)
        if t is not None and _swaps_onto_its_line(s, measurement.family(s.kind)):
            merged[id(t)] = s
    if not merged:
        return measurement, None
    dropped = {id(d) for d in merged.values()}
    samples = measurement.samples()
    kept, first, second = [], [], []
    for s in measurement.slices:
        if id(s) in dropped:
            continue
        phi = s.phi_v
        a = starts[id(s)] + np.arange(phi.size)
        b = a.copy()
        d = merged.get(id(s))
        if d is not None:
            swapped, numbers = _swapped_view(d, measurement.alpha, measurement.beta), starts[id(d)] + np.arange(d.phi_v.size)
            gap = _angle(swapped[:, None], phi[None, :])
            nearest = np.argmin(gap, axis=1)
            same = gap[np.arange(swapped.size), nearest] <= TOLERANCE
            b[nearest[same]] = numbers[same]
            phi = np.concatenate([phi, swapped[~same]])
            a, b = np.concatenate([a, numbers[~same]]), np.concatenate([b, numbers[~same]])
            order = np.argsort(phi, kind="stable")
            phi, a, b = phi[order], a[order], b[order]
        kept.append(Slice(s.family if s.family is not None else s.kind, s.theta_i, s.theta_v, phi,
                          0.5 * (samples[a] + samples[b])))
        first.append(a)
        second.append(b)
    folded = SliceMeasurement(measurement.alpha, measurement.beta, kept, measurement.grid,
                              channels=measurement.channels, units=measurement.units, name=measurement.name,
                              metadata=dict(measurement.metadata))
    return folded, np.stack([np.concatenate(first), np.concatenate(second)])


class FoldedOperator:
    """An operator prepared on :func:`fold_twins`' measurement, applied to the full one's samples.

    ``apply``, ``choices`` and ``isotropic_subspaces`` fold the samples first (the mean of each
    twinned configuration's readings); the geometry's attributes (``grid``, ``covered``, ``nbytes``,
    ``params``, ``method``, ``keep``) are the inner operator's.  Nothing else is forwarded: the inner
    operator's other methods take the folded measurement's samples (``inner``)."""

    FORWARDED = ("grid", "covered", "nbytes", "params", "method", "keep")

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
        if name in FoldedOperator.FORWARDED:
            return getattr(self.inner, name)
        raise AttributeError(f"{type(self).__name__} has no {name!r} (the folded measurement's operator is .inner)")
