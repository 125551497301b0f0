"""Half-vector interpolation over all measured samples of all subspaces (beyond the paper).

The paper's premise is that an anisotropic BRDF is nearly constant along the half-vector
azimuth inside one subspace; for the usual reflectance models it holds across subspaces too:
the value is a lobe in the half vector ωh times a factor that changes slowly with the
elevations (Fresnel, shadowing, the 1/(4 ωh·ωi max(cos θi, cos θv)) Jacobian, sheen).  So
every measured sample of every subspace says something about the same lobe, and the
paper's future work, "general interpolation of anisotropic BRDFs from any sparsely
distributed samples", becomes scattered-data interpolation in the space

    D² = |ωh − ωh'|²/σh² + |e − e'|²/σe² + (θd − θd')²/σd² + (|ωi − ωi'|² + |ωv − ωv'|²)/σw²

with ωh the unit half vector, e = (θi, θv) the elevation pair, θd the difference angle
(between ωi and ωh) and the last term separating configurations that share ωh, e and θd (the
rotation about ωh; e.g. the whole axial slice at θi = θv, α = 180°, has ωh = normal).  Each
sample enters in both orders (ωi, ωv) and (ωv, ωi), D taking the nearer (reciprocity; ωh and
θd are symmetric).  A grid point takes the inverse-square-distance weighted mean (Shepard
interpolation, weights 1/D²) of the nearest sample of each of its ``neighbours`` nearest
slices, among the samples whose elevation pair lies within ``radius``.

* The half-vector term lets the highlight of P be read wherever a slice of *any* subspace
  crossed the same half vector, e.g. the axial slice of a neighbouring elevation pair, which
  the paper's two-slice stencil cannot use; the other terms keep the slowly varying factors
  local.
* Isotropic subspaces, by evidence: where a subspace (θi ≠ θv) predicts its own left-out
  axial slice ``1/isotropic_ratio`` times better by isotropy (B a function of φi − φv, read
  from the diagonal slice) than by the half-vector rows, that subspace uses the isotropic
  rule (:func:`isotropic_rows`); the paper's "detect anisotropy and switch", per subspace.
* Rows are data-independent, so the method is a sparse operator (prepared once per
  geometry) like the others, plus the isotropic rows it may switch to.  Its rows reference
  samples of any subspace, so it has its own operator class (:class:`HalfVectorOperator`)
  built on :class:`.operator.SparseRows`.
* Exactness and symmetry: subspaces with θi = 0 or θv = 0 that were measured come exactly
  from their slice (facts §3, :func:`.operator.one_slice_rows`); a grid point that is a
  measured sample has D = 0 and reproduces it; (θv, θi) is the transpose of (θi, θv), which
  the metric makes exact reciprocity.
* Device mode (only some pairs measured) and off-grid or non-uniform samples need nothing
  special: unmeasured pairs are interpolated from the samples of the nearest measured ones.
* Grids too fine to keep the rows (``keep=False``) fall back to the streamed linear operator.

Defaults: measured by ``benchmarks/tune_halfvector.py`` on tuning materials that are not the
demo set (see docs/accuracy.md).
"""

import numpy as np

from ..brdf import to_cartesian
from ..errors import BRDFSlicesError
from . import linear
from .geometry import TWO_PI, subspace_geometries
from .operator import AzimuthGrid, Operator, SparseRows, build_subspace, channel_major, exact_samples

NAME = "halfvector"
PARAMETERS = {
    "sigma_h": (0.05, "half-vector distance scale (chord of the unit sphere)"),
    "sigma_e": (0.5, "elevation-pair distance scale (radians)"),
    "neighbours": (4.0, "number of nearest samples each value is interpolated from"),
    "radius": (0.8, "only samples whose elevation pair is this close (radians)"),
    "sigma_d": (0.07, "difference-angle θd scale (radians)"),
    "sigma_w": (2.0, "light/view direction distance scale (chord; separates equal half vectors)"),
    "isotropic_ratio": (0.1, "isotropic rule where it predicts the left-out axial slice this much better (0: never)"),
}

EXACT = 1e-9  # D² below this: the grid point is the sample


def half_vectors(wi, wv):
    h = wi + wv
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def sample_directions(measurement):
    """Light and view directions (N, 3) of every sample, in the measurement's sample order,
    and the number of the slice each sample belongs to (N,)."""
    wi, wv = [], []
    for s in measurement.slices:
        wi.append(to_cartesian(np.radians(s.theta_i), np.radians(s.phi_i(measurement.alpha, measurement.beta))))
        wv.append(to_cartesian(np.radians(s.theta_v), np.radians(s.phi_v)))
    group = np.repeat(np.arange(len(measurement.slices)), [s.phi_v.size for s in measurement.slices])
    return np.concatenate(wi), np.concatenate(wv), group


def _angle(a, b):
    return np.arccos(np.clip((a * b).sum(axis=-1), -1.0, 1.0))


def _elevations(w):
    return np.arccos(np.clip(w[..., 2], -1.0, 1.0))


def smallest(score, k):
    """Column numbers (P, k) of the k smallest entries of each row of ``score`` (overwritten).

    k passes of argmin: for the few neighbours used here about ten times faster than
    ``np.argpartition``."""
    rows = np.arange(score.shape[0])
    out = np.empty((score.shape[0], k), dtype=np.intp)
    for j in range(k):
        out[:, j] = score.argmin(axis=1)
        score[rows, out[:, j]] = np.inf
    return out


CHUNK = 1 << 22  # score entries per block of points (16 MiB of float32)


def neighbour_rows(wi_p, wv_p, wi_s, wv_s, group_s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius):
    """(idx, w) of shape (P, K): the Shepard rows of the configurations (``wi_p``, ``wv_p``)
    (P, 3), all of one elevation pair, from the samples (``wi_s``, ``wv_s``) (N, 3) of the
    slices ``group_s`` (N,): the nearest sample of each of the K nearest slices.

    D² = |ωh − ωh'|²/σh² + |e − e'|²/σe² + (θd − θd')²/σd² + (|ωi − ωi'|² + |ωv − ωv'|²)/σw²,
    e the elevation pair, taken over the nearer of the sample's two orders (ωi, ωv) and
    (ωv, ωi) (reciprocity; ωh and θd are symmetric).  The last term separates configurations
    with the same half vector, elevations and θd (the rotation about ωh), e.g. the axial slice
    at θi = θv, α = 180°, where ωh is the normal for every sample.  For unit vectors
    |a − b|² = 2 − 2 a·b, so the ranking is two float32 matrix products; the chosen D² are
    recomputed in float64.  Taking at most one neighbour per slice spreads the K neighbours
    over several slice curves instead of K adjacent samples of one (+0.9 dB on the demo set,
    +1.3 dB on the tuning set).  Points are processed in blocks of at most ``CHUNK`` scores.
    """
    step = max(1, CHUNK // max(1, wi_s.shape[0]))
    if wi_p.shape[0] > step:
        parts = [_neighbour_rows(wi_p[k:k + step], wv_p[k:k + step], wi_s, wv_s, group_s, sigma_h, sigma_e,
                                 sigma_w, sigma_d, neighbours, radius) for k in range(0, wi_p.shape[0], step)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    return _neighbour_rows(wi_p, wv_p, wi_s, wv_s, group_s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius)


def _per_group(group):
    """(G, L) positions of each group's members, padded with −1."""
    labels, inverse, counts = np.unique(group, return_inverse=True, return_counts=True)
    order = np.argsort(inverse, kind="stable")
    pad = np.full((labels.size, counts.max()), -1, dtype=np.intp)
    rank = np.arange(group.size) - np.repeat(np.cumsum(counts) - counts, counts)
    pad[inverse[order], rank] = order
    return pad


def _neighbour_rows(wi_p, wv_p, wi_s, wv_s, group_s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius):
    e_p = np.array([_elevations(wi_p[0]), _elevations(wv_p[0])])
    t_i, t_v = _elevations(wi_s), _elevations(wv_s)
    de_direct = (t_i - e_p[0]) ** 2 + (t_v - e_p[1]) ** 2
    de_swap = (t_v - e_p[0]) ** 2 + (t_i - e_p[1]) ** 2
    de = np.minimum(de_direct, de_swap)
    cand = np.flatnonzero(de <= radius * radius + 1e-12)
    if cand.size == 0:
        cand = np.flatnonzero(de <= de.min() + 1e-12)
    cand = cand[np.argsort(group_s[cand], kind="stable")]  # each slice's samples contiguous
    wi_s, wv_s, de_direct, de_swap = wi_s[cand], wv_s[cand], de_direct[cand], de_swap[cand]
    pad = _per_group(group_s[cand])
    starts = pad[:, 0]
    h_p, h_s = half_vectors(wi_p, wv_p), half_vectors(wi_s, wv_s)
    c_p, c_s = _angle(wi_p, h_p), _angle(wi_s, h_s)  # θd, the same for both orders
    k = int(min(max(neighbours, 1), pad.shape[0]))

    def scores(near=None):
        """D² of both orders, as the float32 ranking (near=None) or in float64 at ``near``."""
        out = []
        for s_i, s_v, e in ((wi_s, wv_s, de_direct), (wv_s, wi_s, de_swap)):
            if near is None:
                left = np.concatenate([h_p, wi_p, wv_p, np.ones((h_p.shape[0], 1)), c_p[:, None]], axis=1)
                right = np.concatenate([-2.0 / sigma_h ** 2 * h_s.T, -2.0 / sigma_w ** 2 * s_i.T,
                                        -2.0 / sigma_w ** 2 * s_v.T, (e / sigma_e ** 2 + c_s ** 2 / sigma_d ** 2)[None],
                                        -2.0 / sigma_d ** 2 * c_s[None]])
                out.append(left.astype(np.float32) @ right.astype(np.float32))
            else:
                dot = lambda a, b: np.einsum("pc,pkc->pk", a, b[near])
                out.append(np.maximum(2.0 - 2.0 * dot(h_p, h_s), 0.0) / sigma_h ** 2 + e[near] / sigma_e ** 2
                           + np.maximum(4.0 - 2.0 * (dot(wi_p, s_i) + dot(wv_p, s_v)), 0.0) / sigma_w ** 2
                           + (c_p[:, None] - c_s[near]) ** 2 / sigma_d ** 2)
        return out

    direct, swap = scores()
    score = np.minimum(direct, swap, out=direct)
    groups = smallest(np.minimum.reduceat(score, starts, axis=1), k)     # the k nearest slices
    members = pad[groups]                                                  # (P, k, L)
    points = np.arange(score.shape[0])[:, None, None]
    best = np.where(members >= 0, score[points, np.maximum(members, 0)], np.inf).argmin(axis=2)
    near = np.take_along_axis(members, best[..., None], axis=2)[..., 0]    # nearest sample of each
    direct, swap = scores(near)
    dk = np.minimum(direct, swap)
    w = 1.0 / np.maximum(dk, EXACT)
    w /= w.sum(axis=1, keepdims=True)
    # a grid point that is a sample reads it alone: the sample measured in this order first,
    # else the one measured in the mirrored order (reciprocity).  float32 scores cannot
    # separate such a sample from its mirror twin, so near-zero scores are checked in float64.
    offset = 2.0 / sigma_h ** 2 + 4.0 / sigma_w ** 2 + c_p ** 2 / sigma_d ** 2  # D² = score + offset
    rows, cols = np.nonzero(score < (1e-2 - offset)[:, None])
    if rows.size:
        pair = lambda a, b: np.einsum("pc,pc->p", a[rows], b[cols])
        d = [np.maximum(2.0 - 2.0 * pair(h_p, h_s), 0.0) / sigma_h ** 2 + e[cols] / sigma_e ** 2
             + np.maximum(4.0 - 2.0 * (pair(wi_p, s_i) + pair(wv_p, s_v)), 0.0) / sigma_w ** 2
             + (c_p[rows] - c_s[cols]) ** 2 / sigma_d ** 2
             for s_i, s_v, e in ((wi_s, wv_s, de_direct), (wv_s, wi_s, de_swap))]
        for exact in (d[1] < EXACT, d[0] < EXACT):  # the direct match is written last and wins
            near[rows[exact], 0] = cols[exact]
            w[rows[exact]] = 0.0
            w[rows[exact], 0] = 1.0
    return cand[near], w


def isotropic_rows(geom, phi_i, phi_v):
    """(idx, w) in local numbers: the isotropic rule, B depends on φi − φv only (facts §3: the
    axial slice of an isotropic BRDF is constant), so P reads the diagonal slice where
    φi − φv is the same: φv' = (2π + β − (φi − φv))/2 and φv' + π, half each."""
    centre = (TWO_PI + geom.beta - (phi_i - phi_v)) / 2
    parts = [geom.diagonal.weights(centre + k * np.pi) for k in (0, 1)]
    return np.concatenate([p[0] for p in parts], axis=-1), 0.5 * np.concatenate([p[1] for p in parts], axis=-1)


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
        wi_s, wv_s, group_s = sample_directions(measurement)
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
                    idx, w = neighbour_rows(wi, wv, wi_s, wv_s, group_s, *shepard_parameters(params))
                    part = SparseRows(idx, w), np.arange(self.n_samples)
                parts.append(part)
                maps.append(rows)
                self.blocks.append((a, b, start))
                start += n_p * n_p
        self._rows = SparseRows.concatenate(parts, maps, start)
        self._isotropic_setup(geoms, wi_s, wv_s, group_s, az, t, params)

    def _isotropic_setup(self, geoms, wi_s, wv_s, group_s, az, t, params):
        """Rows of the isotropic rule and the evidence to choose it (subspaces θi ≠ θv, both > 0,
        with both slices): the axial slice predicted without itself by each rule."""
        self.ratio = float(params["isotropic_ratio"])
        self.checks, parts, maps = [], [], []
        self._stacked = None
        n_p = self.grid.phi.size
        if self.ratio <= 0:
            return
        for a, b, start in self.blocks:
            g = geoms.get((a, b))
            if a == b or t[a] == 0.0 or g is None or g.axial is None or g.diagonal is None:
                continue
            phi_v = g.axial.phi_v
            phi_i = g.axial_phi_i(phi_v)
            left = g.sample_index[g.axial.index]
            rest = np.setdiff1d(np.arange(self.n_samples), left)
            h_idx, h_w = neighbour_rows(to_cartesian(t[a], phi_i), to_cartesian(t[b], phi_v), wi_s[rest], wv_s[rest],
                                        group_s[rest], *shepard_parameters(params))
            i_idx, i_w = isotropic_rows(g, phi_i, phi_v)
            self.checks.append(((a, b), left, rest[h_idx], h_w, g.sample_index[i_idx], i_w))
            idx, w = exact_samples(g, az, *(np.array(x) for x in isotropic_rows(g, az.phi_i, az.phi_v)))
            parts.append((SparseRows(idx, w), g.sample_index))
            maps.append(np.arange(start, start + n_p * n_p))
        self._isotropic = SparseRows.concatenate(parts, maps, self._rows.n_rows) if parts else None
        self._combined = {}

    def isotropic_subspaces(self, samples):
        """Grid index pairs (a, b), a < b, where the isotropic rule predicts the left-out axial
        slice at least 1/isotropic_ratio times better (mean squared error) than the half-vector
        rows: there the subspace behaves isotropically and its diagonal slice is read along
        φi − φv = const."""
        if not self.checks:
            return frozenset()
        if self._stacked is None:  # all checks as one gather: (keys, segment starts, left, rows)
            cat = lambda j: np.concatenate([c[j] for c in self.checks])
            starts = np.cumsum([0] + [c[1].size for c in self.checks])[:-1]
            self._stacked = ([c[0] for c in self.checks], starts, cat(1), cat(2), cat(3), cat(4), cat(5))
        keys, starts, left, h_idx, h_w, i_idx, i_w = self._stacked
        truth = samples[left]
        err = lambda idx, w: np.add.reduceat((np.einsum("pk,pkc->pc", w, samples[idx]) - truth) ** 2, starts).sum(1)
        e_h, e_i = err(h_idx, h_w), err(i_idx, i_w)
        chosen = [k for k, a, b in zip(keys, e_h, e_i) if b < self.ratio * a]
        return frozenset(chosen)

    def rows_for(self, chosen):
        """The rows with the isotropic rule in the ``chosen`` subspaces (cached per choice)."""
        if not chosen:
            return self._rows
        rows = self._combined.get(chosen)
        if rows is None:
            mask = np.zeros(self._rows.n_rows, dtype=bool)
            size = self.grid.phi.size ** 2
            for a, b, start in self.blocks:
                if (a, b) in chosen:
                    mask[start:start + size] = True
            rows = self._rows.select(mask, self._isotropic)
            self._combined[chosen] = rows
            while len(self._combined) > 16:
                self._combined.pop(next(iter(self._combined)))
        return rows

    @property
    def nbytes(self):
        return 0 if self.fallback is not None else self._rows.nbytes

    def apply(self, samples, measurement=None):
        """Reconstruct the full table (θi, φi, θv, φv, C) from (N, C) samples."""
        if self.fallback is not None:
            return self.fallback.apply(samples)
        samples_t = channel_major(samples, self.n_samples)
        n_c, n_p = samples_t.shape[0], self.grid.phi.size
        flat = self.rows_for(self.isotropic_subspaces(samples_t.T)).apply(samples_t)
        out = np.empty((n_c,) + self.grid.shape)
        size = n_p * n_p
        for a, b, start in self.blocks:
            block = flat[:, start:start + size].reshape(n_c, n_p, n_p)
            out[:, a, :, b, :] = block
            if a != b:
                out[:, b, :, a, :] = block.transpose(0, 2, 1)
        return np.moveaxis(out, 0, -1)


def shepard_parameters(params):
    return (params["sigma_h"], params["sigma_e"], params["sigma_w"], params["sigma_d"], params["neighbours"],
            params["radius"])


def build(measurement, values, keep):
    if values["isotropic_ratio"] < 0:
        raise BRDFSlicesError("halfvector needs isotropic_ratio ≥ 0")
    if int(values["neighbours"]) < 1 or values["sigma_h"] <= 0 or values["sigma_e"] <= 0 or values["radius"] < 0 \
            or values["sigma_w"] <= 0 or values["sigma_d"] <= 0:
        raise BRDFSlicesError("halfvector needs neighbours ≥ 1 and positive sigma_h, sigma_e, sigma_w, sigma_d, radius")
    return HalfVectorOperator(measurement, values, keep)
