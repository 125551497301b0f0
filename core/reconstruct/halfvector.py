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
from . import neighbours as neighbours_mod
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

FEATURE = "angle"  # g(θd) of the difference-angle term (see neighbours.theta_d_feature)


def sample_directions(measurement):
    """Light and view directions (N, 3) of every sample, in the measurement's sample order,
    and the number of the slice each sample belongs to (N,)."""
    wi, wv = [], []
    for s in measurement.slices:
        wi.append(to_cartesian(np.radians(s.theta_i), np.radians(s.phi_i(measurement.alpha, measurement.beta))))
        wv.append(to_cartesian(np.radians(s.theta_v), np.radians(s.phi_v)))
    group = np.repeat(np.arange(len(measurement.slices)), [s.phi_v.size for s in measurement.slices])
    return np.concatenate(wi), np.concatenate(wv), group


CHUNK = 1 << 22  # score entries per block of points (16 MiB of float32)


def neighbour_rows(wi_p, wv_p, wi_s, wv_s, group_s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius,
                   feature=None):
    """(idx, w) of shape (P, K): the Shepard rows of the configurations (``wi_p``, ``wv_p``)
    (P, 3), all of one elevation pair, from the samples (``wi_s``, ``wv_s``) (N, 3) of the
    slices ``group_s`` (N,): the nearest sample of each of the K nearest slices.

    D² = |ωh − ωh'|²/σh² + |e − e'|²/σe² + (g(θd) − g(θd'))²/σd² + (|ωi − ωi'|² + |ωv − ωv'|²)/σw²,
    e the elevation pair, taken over the nearer of the sample's two orders (ωi, ωv) and
    (ωv, ωi) (reciprocity; ωh and θd are symmetric).  The last term separates configurations
    with the same half vector, elevations and θd (the rotation about ωh), e.g. the axial slice
    at θi = θv, α = 180°, where ωh is the normal for every sample.  Taking at most one
    neighbour per slice spreads the K neighbours over several slice curves instead of K
    adjacent samples of one (+0.9 dB on the demo set, +1.3 dB on the tuning set).  The search
    is :func:`.neighbours.nearest` (closed form along slices where light and view rotate
    together).
    """
    feature = FEATURE if feature is None else feature
    slices = neighbours_mod.SampleSlices(wi_s, wv_s, group_s, feature)
    return rows_from(slices, wi_p, wv_p, (sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius), feature)


def rows_from(slices, wi_p, wv_p, shepard, feature, exclude=None):
    """:func:`.neighbours.nearest` in blocks of points that keep the dense scores small."""
    step = max(1, CHUNK // max(1, 2 * slices.pad.size))
    parts = [neighbours_mod.nearest(wi_p[k:k + step], wv_p[k:k + step], slices, *shepard, feature=feature,
                                    exclude=exclude) for k in range(0, wi_p.shape[0], step)]
    if len(parts) == 1:
        return parts[0]
    return np.concatenate([q[0] for q in parts]), np.concatenate([q[1] for q in parts])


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
        self._slices = neighbours_mod.SampleSlices(wi_s, wv_s, group_s, FEATURE)
        self._half_turn = half_turn(measurement)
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
                    idx, w = self._block_rows(t[a], t[b], az, geoms.get((a, b), True) if a == b else None)
                    part = SparseRows(idx, w), np.arange(self.n_samples)
                parts.append(part)
                maps.append(rows)
                self.blocks.append((a, b, start))
                start += n_p * n_p
        self._rows = SparseRows.concatenate(parts, maps, start)
        self._isotropic_setup(geoms, wi_s, wv_s, group_s, az, t, params)

    def _block_rows(self, theta_i, theta_v, az, equal=None):
        """Shepard rows of one subspace, searched for one point of each symmetry orbit.

        * Where θi = θv (``equal``: its geometry, or True), (φv, φi) is the mirror of (φi, φv)
          and has the same row, so the subspace is reciprocal whatever rounding does to ties;
          measured samples then read themselves again (not their mirror twin, equal only up
          to the data's own reciprocity).
        * When every slice has an even number of uniform samples (:func:`half_turn`), turning
          light and view by π maps the measurement onto itself (axial lines to themselves,
          diagonal lines φi + φv = const by 2π), so (φi + π, φv + π) reads the turned samples
          of the row of (φi, φv): D² is invariant under rotations about the normal.
        """
        n_p = self.grid.phi.size
        i, j = np.divmod(np.arange(n_p * n_p), n_p)
        orbit = [(i, j, False)]
        if equal is not None:
            orbit.append((j, i, False))
        if self._half_turn is not None and n_p % 2 == 0:
            orbit += [((a + n_p // 2) % n_p, (b + n_p // 2) % n_p, True) for a, b, _ in orbit]
        codes = np.stack([a * n_p + b for a, b, _ in orbit])
        pick = codes.argmin(axis=0)
        source = codes[pick, np.arange(codes.shape[1])]
        turned = np.array([t for _, _, t in orbit])[pick]
        own, back = np.unique(source, return_inverse=True)
        idx, w = rows_from(self._slices, to_cartesian(theta_i, az.phi_i[own]), to_cartesian(theta_v, az.phi_v[own]),
                           shepard_parameters(self.params), FEATURE)
        idx, w = idx[back], w[back]
        if turned.any():
            idx[turned] = self._half_turn[idx[turned]]
        if equal is not None and equal is not True:
            idx, w = exact_samples(equal, az, idx, w, equal.sample_index)
        return idx, w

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
            h_idx, h_w = rows_from(self._slices, to_cartesian(t[a], phi_i), to_cartesian(t[b], phi_v),
                                   shepard_parameters(params), FEATURE, exclude=np.unique(group_s[left]))
            i_idx, i_w = isotropic_rows(g, phi_i, phi_v)
            self.checks.append(((a, b), left, h_idx, h_w, g.sample_index[i_idx], i_w))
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


def half_turn(measurement):
    """Sample numbers of the measurement turned by π about the normal (sample k -> the sample
    at φv + π of the same slice), or None unless every slice has an even number of uniform
    samples (the single sample at θi = θv = 0 maps to itself)."""
    out, start = [], 0
    for s in measurement.slices:
        n = s.phi_v.size
        if n == 1 and s.theta_i == 0.0 and s.theta_v == 0.0:
            out.append(np.array([start]))
        elif n % 2 or np.max(np.abs(np.diff(np.append(s.phi_v, s.phi_v[0] + 360.0)) - 360.0 / n)) > 1e-9:
            return None
        else:
            out.append(start + (np.arange(n) + n // 2) % n)
        start += n
    return np.concatenate(out)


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
