"""Reconstruction operators: built once per geometry, applied to any number of materials.

Every method here is linear in the measured samples, so a reconstruction is a sparse matrix
from the sample vector (N, C) to the table (θi, φi, θv, φv, C).  A method supplies the rows
of one subspace (:func:`subspace_rows`); this module adds what all methods share:

* subspaces with θi = 0 or θv = 0 come exactly from one slice (the BRDF depends on one
  azimuth only there; facts §3);
* grid points that are measured samples reproduce them exactly;
* a subspace with only one slice kind available is read from that slice by projection;
* subspaces neither measured nor covered by reciprocity (the device mode of paper Fig. 3)
  are filled from the nearest covered elevation pairs (see :func:`fill_rules`).

Rows are stored in an ELL layout (a fixed number of (sample, weight) entries per row, here
four) plus a short list of extra entries for the few rows that need more; applying it is a
handful of vectorised gathers.
"""

import numpy as np

from ..errors import BRDFSlicesError
from .geometry import TWO_PI, wrap

MAIN_WIDTH = 4
FILL_NEIGHBOURS = 4


class SparseRows:
    """Rows of a sparse matrix: ``out[r] = Σ_k w[r, k] · samples[idx[r, k]]``.

    Stored channel-major for speed: ``idx``/``w`` are (K, rows) with K = 4 (zero-padded), and
    rows needing more than four entries keep the rest in ``extra_rows/extra_idx/extra_w``.
    """

    def __init__(self, idx, w):
        idx = np.asarray(idx)
        w = np.asarray(w, dtype=np.float64)
        nonzero = w != 0
        order = np.argsort(~nonzero, axis=1, kind="stable")
        idx = np.where(nonzero, idx, 0)
        idx = np.take_along_axis(idx, order, axis=1)
        w = np.take_along_axis(w, order, axis=1)
        nnz = nonzero.sum(axis=1)
        width = min(MAIN_WIDTH, idx.shape[1])
        self.idx = np.ascontiguousarray(idx[:, :width].T, dtype=np.intp)
        self.w = np.ascontiguousarray(w[:, :width].T)
        rows = np.flatnonzero(nnz > width)
        self.extra_rows = rows
        self.extra_idx = np.ascontiguousarray(idx[rows, width:].T, dtype=np.intp)
        self.extra_w = np.ascontiguousarray(w[rows, width:].T)

    @classmethod
    def concatenate(cls, parts, row_maps, n_rows):
        """One SparseRows of ``n_rows`` rows from parts whose row r goes to ``row_map[r]``;
        rows no part covers are zero."""
        self = cls.__new__(cls)
        width = max(p.idx.shape[0] for p in parts)
        self.idx = np.zeros((width, n_rows), dtype=np.intp)
        self.w = np.zeros((width, n_rows))
        extra = []
        for p, rows in zip(parts, row_maps):
            k = p.idx.shape[0]
            self.idx[:k, rows] = p.idx
            self.w[:k, rows] = p.w
            if p.extra_rows.size:
                extra.append((rows[p.extra_rows], p.extra_idx, p.extra_w))
        kx = max([e[1].shape[0] for e in extra], default=0)
        pad = lambda a: np.pad(a, ((0, kx - a.shape[0]), (0, 0)))
        self.extra_rows = np.concatenate([e[0] for e in extra]) if extra else np.zeros(0, dtype=np.intp)
        self.extra_idx = np.concatenate([pad(e[1]) for e in extra], axis=1) if extra else np.zeros((0, 0), np.intp)
        self.extra_w = np.concatenate([pad(e[2]) for e in extra], axis=1) if extra else np.zeros((0, 0))
        return self

    @property
    def n_rows(self):
        return self.idx.shape[1]

    @property
    def nbytes(self):
        return sum(a.nbytes for a in (self.idx, self.w, self.extra_rows, self.extra_idx, self.extra_w))

    def _plan(self):
        """Rows grouped by entry count (work proportional to the non-zeros), computed once."""
        nnz = np.count_nonzero(self.w, axis=0)
        nnz[self.extra_rows] = self.idx.shape[0]
        perm = np.argsort(nnz, kind="stable")
        counts = np.bincount(nnz, minlength=self.idx.shape[0] + 1)
        ends = np.cumsum(counts)
        groups = []
        for k in range(1, self.idx.shape[0] + 1):
            lo, hi = ends[k - 1], ends[k]
            if hi > lo:
                rows = perm[lo:hi]
                w = np.ascontiguousarray(self.w[:k, rows])
                groups.append((rows, np.ascontiguousarray(self.idx[:k, rows]), None if np.all(w == 1) else w))
        self._groups = groups
        return groups

    def apply(self, samples_t):
        """Channel-major (C, N) samples -> channel-major (C, rows) values."""
        groups = getattr(self, "_groups", None) or self._plan()
        out = np.zeros((samples_t.shape[0], self.n_rows))
        for c, s in enumerate(samples_t):
            o = out[c]
            for rows, idx, w in groups:
                if w is None:
                    o[rows] = s[idx[0]]
                    continue
                v = w[0] * s[idx[0]]
                for k in range(1, idx.shape[0]):
                    v += w[k] * s[idx[k]]
                o[rows] = v
            if self.extra_rows.size:
                o[self.extra_rows] += (self.extra_w * s[self.extra_idx]).sum(axis=0)
        return out

    def select(self, mask, other):
        """Rows of ``other`` where ``mask`` is True, of ``self`` elsewhere (same row count)."""
        result = SparseRows.__new__(SparseRows)
        width = max(self.idx.shape[0], other.idx.shape[0])
        pad = lambda a, k=width: np.pad(a, ((0, k - a.shape[0]), (0, 0)))
        result.idx = np.where(mask, pad(other.idx), pad(self.idx))
        result.w = np.where(mask, pad(other.w), pad(self.w))
        keep_self = ~mask[self.extra_rows]
        keep_other = mask[other.extra_rows]
        kx = max(self.extra_idx.shape[0], other.extra_idx.shape[0])
        result.extra_rows = np.concatenate([self.extra_rows[keep_self], other.extra_rows[keep_other]])
        result.extra_idx = np.concatenate([pad(self.extra_idx, kx)[:, keep_self], pad(other.extra_idx, kx)[:, keep_other]], axis=1)
        result.extra_w = np.concatenate([pad(self.extra_w, kx)[:, keep_self], pad(other.extra_w, kx)[:, keep_other]], axis=1)
        return result

    def dense(self, n_samples):
        """The rows as a dense (rows, N) matrix (for tests on small geometries)."""
        m = np.zeros((self.n_rows, n_samples))
        rows = np.broadcast_to(np.arange(self.n_rows), self.idx.shape)
        np.add.at(m, (rows.ravel(), self.idx.ravel()), self.w.ravel())
        if self.extra_rows.size:
            rows = np.broadcast_to(self.extra_rows, self.extra_idx.shape)
            np.add.at(m, (rows.ravel(), self.extra_idx.ravel()), self.extra_w.ravel())
        return m


def azimuth_grid(grid):
    """Flattened (φi, φv) of one subspace in radians, rows in [φi, φv] row-major order."""
    phi = np.radians(grid.phi)
    phi_i, phi_v = np.meshgrid(phi, phi, indexing="ij")
    return phi_i.ravel(), phi_v.ravel()


def project_onto_slice(geom, kind, phi_i, phi_v):
    """Orthogonal projection onto the nearest copy of a slice line on the torus (facts §5).

    Returns ``(idx, w, distance)``: interpolation entries (…, 2) along the slice at the foot
    and the Euclidean distance to it in azimuthal space.  With u = φi − φv the axial line is
    u = −α; with s = φi + φv the diagonal line is s = 2π + β.  Tie rule: a point exactly
    halfway between two copies (offset ±π) takes the mean of both feet.
    """
    if kind == "axial":
        delta = wrap(phi_i - phi_v + geom.alpha)          # offset in u from the nearest copy
        feet = [phi_v + delta / 2]
        samples = geom.axial
    else:
        delta = wrap(phi_i + phi_v - TWO_PI - geom.beta)   # offset in s from the nearest copy
        feet = [phi_v - delta / 2]
        samples = geom.diagonal
    distance = np.abs(delta) / np.sqrt(2.0)
    idx, w = samples.weights(feet[0])
    tie = np.abs(np.abs(delta) - np.pi) < 1e-12
    if np.any(tie):
        # the other copy is reached by the opposite offset: the foot moves by π/2 the other way
        sign = 1.0 if kind == "axial" else -1.0
        idx2, w2 = samples.weights(feet[0] - sign * delta)  # foot of −delta: φv ∓ delta/2
        idx = np.concatenate([idx, idx2], axis=-1)
        w = np.concatenate([w, np.where(tie[..., None], w2 * 0.5, 0.0)], axis=-1)
        w[..., :2] *= np.where(tie[..., None], 0.5, 1.0)
    return idx, w, distance


def blend(idx_a, w_a, d_a, idx_b, w_b, d_b):
    """Inverse-distance blend of two slice readings (paper eq. 8, facts §5):
    value = v_a · d_b / (d_a + d_b) + v_b · d_a / (d_a + d_b); equal weights where both are 0."""
    total = d_a + d_b
    safe = np.where(total > 0, total, 1.0)
    wa = np.where(total > 0, d_b / safe, 0.5)
    wb = 1.0 - wa
    return np.concatenate([idx_a, idx_b], axis=-1), np.concatenate([w_a * wa[..., None], w_b * wb[..., None]], axis=-1)


def one_slice_rows(geom, phi_i, phi_v):
    """Rows of a subspace with θi = 0 or θv = 0, or with one slice kind only.

    θi = 0: B depends on φv alone, so every slice sample with the same φv gives it; θv = 0:
    B depends on φi alone (axial: φv = φi + α, diagonal: φv = 2π + β − φi).  Otherwise the
    single available slice is read at the orthogonal projection.
    """
    kind, samples = ("axial", geom.axial) if geom.axial is not None else ("diagonal", geom.diagonal)
    if geom.theta_i == 0.0:
        return samples.weights(phi_v)
    if geom.theta_v == 0.0:
        q = phi_i + geom.alpha if kind == "axial" else TWO_PI + geom.beta - phi_i
        return samples.weights(q)
    idx, w, _ = project_onto_slice(geom, kind, phi_i, phi_v)
    return idx, w


def exact_samples(geom, phi_i, phi_v, idx, w):
    """Make rows at measured sample positions one-hot on that sample (measured values are kept)."""
    for kind, samples in (("axial", geom.axial), ("diagonal", geom.diagonal)):
        if samples is None:
            continue
        on = wrap(phi_i - phi_v + geom.alpha) if kind == "axial" else wrap(phi_i + phi_v - TWO_PI - geom.beta)
        if geom.theta_i == 0.0 or geom.theta_v == 0.0:
            continue  # one_slice_rows already reads these exactly
        hit = samples.is_sample(phi_v)
        rows = np.flatnonzero((np.abs(on) < 1e-9) & (hit >= 0))
        if rows.size:
            idx[rows] = 0
            w[rows] = 0.0
            idx[rows, 0] = samples.index[hit[rows]]
            w[rows, 0] = 1.0
    return idx, w


def build_subspace(method, geom, phi_i, phi_v, params):
    """All rows of one covered subspace for ``method`` (a module with ``subspace_rows``)."""
    if geom.theta_i == 0.0 or geom.theta_v == 0.0 or geom.axial is None or geom.diagonal is None:
        idx, w = one_slice_rows(geom, phi_i, phi_v)
    else:
        idx, w = method.subspace_rows(geom, phi_i, phi_v, **params)
    idx, w = np.array(idx), np.array(w, dtype=np.float64)
    return exact_samples(geom, phi_i, phi_v, idx, w)


def fill_rules(grid, covered):
    """How each uncovered elevation pair is filled (device mode, paper Fig. 3d).

    An uncovered pair (θi, θv) is the inverse-square-distance weighted mean, at the same
    (φi, φv), of the ``FILL_NEIGHBOURS`` nearest covered pairs in the (θi, θv) plane, all
    pairs tied with the last one included (so the rule is deterministic and, the covered set
    being closed under reciprocity, the filled table is reciprocal).  Returns {(ti, tv): [(si, sv, weight), ...]} with
    grid indices.
    """
    theta = grid.theta
    cov = sorted(covered)
    if not cov:
        raise BRDFSlicesError("the measurement covers no elevation pair of the grid")
    cov_idx = [(int(np.flatnonzero(theta == a)[0]), int(np.flatnonzero(theta == b)[0])) for a, b in cov]
    rules = {}
    for ti, a in enumerate(theta):
        for tv, b in enumerate(theta):
            if (float(a), float(b)) in covered:
                continue
            d2 = np.array([(a - ca) ** 2 + (b - cb) ** 2 for ca, cb in cov])
            cutoff = np.sort(d2)[min(FILL_NEIGHBOURS, len(cov)) - 1]
            order = np.flatnonzero(d2 <= cutoff * (1 + 1e-12))
            w = 1.0 / d2[order]
            w /= w.sum()
            rules[(ti, tv)] = [(cov_idx[k][0], cov_idx[k][1], float(wk)) for k, wk in zip(order, w)]
    return rules


class Operator:
    """A prepared reconstruction for one geometry and method.

    ``apply(samples)`` maps the (N, C) sample vector of any measurement with this geometry to
    the (θi, φi, θv, φv, C) table.  With ``keep=False`` rows are rebuilt at every apply, one
    subspace at a time, so memory stays at the size of the output (for very fine grids).
    """

    def __init__(self, grid, geometries, method, params, n_samples, keep=True):
        self.grid = grid
        self.method = method
        self.params = dict(params)
        self.n_samples = int(n_samples)
        theta = [float(t) for t in grid.theta]
        self._geoms = {(theta.index(a), theta.index(b)): g for (a, b), g in geometries.items()
                       if a in theta and b in theta}
        self.fills = fill_rules(grid, {(theta[i], theta[j]) for i, j in self._geoms})
        self._rows = None
        if keep:
            self._rows = self._merged_rows()

    def iter_subspaces(self, only=None):
        """Yield ((ti, tv), SparseRows) for the covered subspaces (or those in ``only``),
        building them on the fly."""
        phi_i, phi_v = azimuth_grid(self.grid)
        for key in sorted(self._geoms):
            if only is None or key in only:
                idx, w = build_subspace(self.method, self._geoms[key], phi_i, phi_v, self.params)
                yield key, SparseRows(idx, w)

    @property
    def covered(self):
        """Grid indices (ti, tv) of the subspaces this operator reconstructs from slices."""
        return set(self._geoms)

    def _merged_rows(self):
        n_t, n_p = self.grid.theta.size, self.grid.phi.size
        table = np.arange(n_t * n_p * n_t * n_p).reshape(n_t, n_p, n_t, n_p)
        parts, maps = [], []
        for (ti, tv), rows in self.iter_subspaces():
            parts.append(rows)
            maps.append(table[ti, :, tv, :].ravel())
        return SparseRows.concatenate(parts, maps, table.size)

    @property
    def nbytes(self):
        return 0 if self._rows is None else self._rows.nbytes

    def apply(self, samples):
        """Reconstruct the full table from (N, C) samples; returns (θi, φi, θv, φv, C).

        The result is a channel-last view of a channel-major array (the UTIA layout)."""
        samples_t = channel_major(samples, self.n_samples)
        if self._rows is not None:
            out = self._rows.apply(samples_t).reshape((samples_t.shape[0],) + self.grid.shape)
        else:
            out = np.zeros((samples_t.shape[0],) + self.grid.shape)
            self.stream_into(out, samples_t)
        return finish(out, self.fills)

    def stream_into(self, out, samples_t, only=None):
        """Write the covered subspaces (or those in ``only``) into a channel-major table."""
        n_c, n_p = samples_t.shape[0], self.grid.phi.size
        for (ti, tv), rows in self.iter_subspaces(only):
            out[:, ti, :, tv, :] = rows.apply(samples_t).reshape(n_c, n_p, n_p)


def channel_major(samples, n_samples):
    """Validated (C, N) copy of (N, C) samples."""
    samples = np.asarray(samples, dtype=np.float64)
    if samples.ndim != 2 or samples.shape[0] != n_samples:
        raise BRDFSlicesError(f"expected ({n_samples}, channels) samples, got {samples.shape}")
    return np.ascontiguousarray(samples.T)


def finish(out, fills):
    """Fill uncovered subspaces of a channel-major table and return the channel-last view."""
    for (ti, tv), sources in fills.items():
        out[:, ti, :, tv, :] = sum(wk * out[:, si, :, sv, :] for si, sv, wk in sources)
    return np.moveaxis(out, 0, -1)
