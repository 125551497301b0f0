"""Per-subspace choice between stencil and linear, driven by detected anisotropy.

The paper's limitation (stencils hurt isotropic materials) suggests toggling methods by the
anisotropy detected in the axial slices (:mod:`.anisotropy`).  ``auto`` uses the stencil in a
subspace when the hybrid rule allows it (|θi − θv| ≥ min_delta_theta), the subspace's axial
slice varies by more than ``min_subspace_score`` and the material's score exceeds
``min_material_score``; linear elsewhere.  An isotropic material has constant axial slices,
score 0, so ``auto`` is exactly ``linear`` on it.

Because the choice depends on the data, ``auto`` prepares both candidate operators once per
geometry and picks per subspace at apply time.
"""

NAME = "auto"
PARAMETERS = {
    "min_delta_theta": (45.0, "use stencils only where |θi − θv| ≥ this (degrees)"),
    "min_subspace_score": (0.05, "axial-slice variation above which a subspace counts as anisotropic"),
    "min_material_score": (0.05, "median variation above which the material counts as anisotropic"),
}

import numpy as np

from ..errors import BRDFSlicesError
from .anisotropy import anisotropy
from .operator import channel_major, finish


class AutoOperator:
    """Linear and hybrid-stencil operators for one geometry; chooses per subspace per material."""

    def __init__(self, linear_op, stencil_op, grid, min_delta_theta, min_subspace_score, min_material_score):
        self.linear, self.stencil, self.grid = linear_op, stencil_op, grid
        self.min_delta_theta = min_delta_theta
        self.min_subspace_score = min_subspace_score
        self.min_material_score = min_material_score
        self.n_samples = linear_op.n_samples
        self.method = "auto"
        self.params = {"min_delta_theta": min_delta_theta, "min_subspace_score": min_subspace_score,
                       "min_material_score": min_material_score}
        self._combined = {}

    @property
    def nbytes(self):
        return self.linear.nbytes + self.stencil.nbytes

    def choices(self, measurement):
        """{(θi, θv): 'stencil' | 'linear'} for the covered pairs of a measurement."""
        material, scores = anisotropy(measurement)
        out = {}
        for (a, b), score in scores.items():
            stencil_ok = (material > self.min_material_score and score > self.min_subspace_score
                          and abs(a - b) >= self.min_delta_theta - 1e-9)
            out[(a, b)] = out[(b, a)] = "stencil" if stencil_ok else "linear"
        return out

    def apply(self, samples, measurement):
        if measurement.n_samples != self.n_samples:
            raise BRDFSlicesError("measurement does not match the prepared geometry")
        theta = [float(t) for t in self.grid.theta]
        chosen = frozenset((theta.index(a), theta.index(b)) for (a, b), v in self.choices(measurement).items()
                           if v == "stencil" and a in theta and b in theta)
        samples_t = channel_major(samples, self.n_samples)
        shape = (samples_t.shape[0],) + self.grid.shape
        if self.linear._rows is None:  # streaming (very fine grids)
            out = np.zeros(shape)
            self.linear.stream_into(out, samples_t, only=self.linear.covered - chosen)
            self.stencil.stream_into(out, samples_t, only=chosen)
            return finish(out, self.linear.fills)
        rows = self._combined.get(chosen)
        if rows is None:
            n_t, n_p = self.grid.theta.size, self.grid.phi.size
            mask = np.zeros((n_t, n_p, n_t, n_p), dtype=bool)
            for ti, tv in chosen:
                mask[ti, :, tv, :] = True
            rows = self.linear._rows.select(mask.ravel(), self.stencil._rows)
            self._combined[chosen] = rows
            while len(self._combined) > 16:
                self._combined.pop(next(iter(self._combined)))
        return finish(rows.apply(samples_t).reshape(shape), self.linear.fills)
