"""Half-vector interpolation over all measured samples of all subspaces (beyond the paper).

The paper's premise is that an anisotropic BRDF is nearly constant along the half-vector
azimuth inside one subspace; for the usual reflectance models it holds across subspaces too:
the value is a lobe in the half vector ωh times a factor that changes slowly with the
elevations (Fresnel, shadowing, the 1/(4 ωh·ωi max(cos θi, cos θv)) Jacobian, sheen).  So
every measured sample of every subspace says something about the same lobe, and the
paper's future work, "general interpolation of anisotropic BRDFs from any sparsely
distributed samples", becomes scattered-data interpolation in the space

    D(P, s)² = |ωh(P) − ωh(s)|² / σh² + e(P, s)² / σe²,

with ωh the unit half vector and e the distance of the elevation pairs, taken over both
orders of the sample's pair (reciprocity: e = min(|(θi, θv) − (θi', θv')|,
|(θi, θv) − (θv', θi')|), and ωh is symmetric in ωi, ωv).  A grid point P takes the
inverse-square-distance weighted mean of its ``neighbours`` nearest samples (Shepard
interpolation, weights 1 / D²) among those whose elevation pair lies within ``radius``.

* The half-vector term lets the highlight of P be read wherever a slice of *any* subspace
  crossed the same half vector, e.g. the axial slice of a neighbouring elevation pair, which
  the paper's two-slice stencil cannot use; the elevation term keeps the slowly varying
  factor local.
* Rows are data-independent, so the method is a sparse operator (prepared once per
  geometry) like the others.  Its rows reference samples of any subspace, so it has its own
  operator class (:class:`HalfVectorOperator`) built on :class:`.operator.SparseRows`.
* Exactness and symmetry: subspaces with θi = 0 or θv = 0 that were measured come exactly
  from their slice (facts §3, :func:`.operator.one_slice_rows`); a grid point that is a
  measured sample has D = 0 and reproduces it; (θv, θi) is the transpose of (θi, θv), which
  the metric makes exact reciprocity.
* Device mode (only some pairs measured) and off-grid or non-uniform samples need nothing
  special: unmeasured pairs are interpolated from the samples of the nearest measured ones.

Defaults: measured by ``benchmarks/tune_halfvector.py`` on tuning materials that are not the
demo set (see docs/accuracy.md).
"""

import numpy as np

from ..brdf import to_cartesian
from ..errors import BRDFSlicesError
from . import linear
from .geometry import subspace_geometries
from .operator import AzimuthGrid, Operator, SparseRows, build_subspace, channel_major

NAME = "halfvector"
PARAMETERS = {
    "sigma_h": (0.05, "half-vector distance scale (chord of the unit sphere)"),
    "sigma_e": (0.2, "elevation-pair distance scale (radians)"),
    "neighbours": (4.0, "number of nearest samples each value is interpolated from"),
    "radius": (0.6, "only samples whose elevation pair is this close (radians)"),
}

EXACT = 1e-9  # D² below this: the grid point is the sample


def half_vectors(wi, wv):
    h = wi + wv
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def sample_coordinates(measurement):
    """Unit half vectors (N, 3) and elevation pairs (N, 2, radians) of every sample."""
    hs, es = [], []
    for s in measurement.slices:
        ti, tv = np.radians(s.theta_i), np.radians(s.theta_v)
        wi = to_cartesian(ti, np.radians(s.phi_i(measurement.alpha, measurement.beta)))
        wv = to_cartesian(tv, np.radians(s.phi_v))
        hs.append(half_vectors(wi, wv))
        es.append(np.broadcast_to([ti, tv], (s.phi_v.size, 2)))
    return np.concatenate(hs), np.concatenate(es)


def neighbour_rows(h_p, e_p, h_s, e_s, sigma_h, sigma_e, neighbours, radius):
    """(idx, w) of shape (P, K): the Shepard rows of points with half vectors ``h_p`` (P, 3)
    at one elevation pair ``e_p`` = (θi, θv) from samples (``h_s``, ``e_s``)."""
    d_direct = ((e_s - e_p) ** 2).sum(axis=1)
    d_swap = ((e_s[:, ::-1] - e_p) ** 2).sum(axis=1)
    de = np.minimum(d_direct, d_swap)
    cand = np.flatnonzero(de <= radius * radius + 1e-12)
    if cand.size == 0:
        cand = np.flatnonzero(de <= de.min() + 1e-12)
    dh = np.maximum(2.0 - 2.0 * (h_p @ h_s[cand].T), 0.0)
    d2 = dh / sigma_h ** 2 + de[cand] / sigma_e ** 2
    k = int(min(max(neighbours, 1), cand.size))
    near = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < cand.size else np.broadcast_to(
        np.arange(cand.size), d2.shape)
    dk = np.take_along_axis(d2, near, axis=1)
    exact = dk < EXACT
    w = np.where(exact.any(axis=1, keepdims=True), exact.astype(float), 1.0 / np.maximum(dk, EXACT))
    w /= w.sum(axis=1, keepdims=True)
    return cand[near], w


class HalfVectorOperator:
    """The half-vector interpolation for one geometry: rows of the subspaces θi ≤ θv over
    the whole sample vector; the lower triangle is their transpose."""

    method = NAME

    def __init__(self, measurement, params, keep=True):
        self.grid = grid = measurement.grid
        self.params = dict(params)
        self.n_samples = measurement.n_samples
        theta = [float(t) for t in grid.theta]
        geoms = {(theta.index(a), theta.index(b)): g for (a, b), g in subspace_geometries(measurement).items()}
        self.covered = set(geoms)
        if not keep:
            # very fine grids: the rows would not fit; fall back to the linear operator
            self.fallback = Operator(grid, subspace_geometries(measurement), linear, {}, self.n_samples, keep=False)
            return
        self.fallback = None
        h_s, e_s = sample_coordinates(measurement)
        az = AzimuthGrid.of(grid)
        t = np.radians(grid.theta)
        n_t, n_p = t.size, grid.phi.size
        self.blocks = []
        parts, maps = [], []
        start = 0
        for a in range(n_t):
            for b in range(a, n_t):
                rows = np.arange(start, start + n_p * n_p)
                if (t[a] == 0.0 or t[b] == 0.0) and (a, b) in geoms:
                    idx, w = build_subspace(linear, geoms[(a, b)], az, {})
                    part = SparseRows(idx, w), geoms[(a, b)].sample_index
                else:
                    wi = to_cartesian(t[a], az.phi_i)
                    wv = to_cartesian(t[b], az.phi_v)
                    idx, w = neighbour_rows(half_vectors(wi, wv), np.array([t[a], t[b]]), h_s, e_s,
                                            params["sigma_h"], params["sigma_e"], params["neighbours"],
                                            params["radius"])
                    part = SparseRows(idx, w), np.arange(self.n_samples)
                parts.append(part)
                maps.append(rows)
                self.blocks.append((a, b, start))
                start += n_p * n_p
        self._rows = SparseRows.concatenate(parts, maps, start)

    @property
    def nbytes(self):
        return 0 if self.fallback is not None else self._rows.nbytes

    def apply(self, samples, measurement=None):
        """Reconstruct the full table (θi, φi, θv, φv, C) from (N, C) samples."""
        if self.fallback is not None:
            return self.fallback.apply(samples)
        samples_t = channel_major(samples, self.n_samples)
        n_c, n_p = samples_t.shape[0], self.grid.phi.size
        flat = self._rows.apply(samples_t)
        out = np.empty((n_c,) + self.grid.shape)
        size = n_p * n_p
        for a, b, start in self.blocks:
            block = flat[:, start:start + size].reshape(n_c, n_p, n_p)
            out[:, a, :, b, :] = block
            if a != b:
                out[:, b, :, a, :] = block.transpose(0, 2, 1)
        return np.moveaxis(out, 0, -1)


def build(measurement, values, keep):
    if int(values["neighbours"]) < 1 or values["sigma_h"] <= 0 or values["sigma_e"] <= 0 or values["radius"] < 0:
        raise BRDFSlicesError("halfvector needs neighbours ≥ 1 and positive sigma_h, sigma_e, radius")
    return HalfVectorOperator(measurement, values, keep)
