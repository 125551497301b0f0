"""Anisotropy detected from the measurement itself (paper, "Limitations"; [13]).

For an isotropic BRDF the axial slice (light and camera rotating together) is constant, so its
variation measures anisotropy.  The score of a subspace is the coefficient of variation
(standard deviation / mean) of the channel-mean axial slice; the material's score is the
median over subspaces with θi, θv > 0.
"""

import numpy as np

from ..measurement import AXIAL

__all__ = ["anisotropy"]


def anisotropy(measurement):
    """(material score, {(θi, θv): score}) from the axial slices of ``measurement``."""
    scores = {}
    for s in measurement.slices:
        if s.kind != AXIAL or s.theta_i == 0.0 or s.theta_v == 0.0 or s.phi_v.size < 2:
            continue
        y = s.values.mean(axis=1)
        mean = float(np.mean(np.abs(y)))
        scores[s.pair] = float(np.std(y) / mean) if mean > 0 else 0.0
    material = float(np.median(list(scores.values()))) if scores else 0.0
    return material, scores
