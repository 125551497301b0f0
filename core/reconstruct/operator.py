"""Reconstruction operators: built once per geometry, applied to any number of materials.

Every method here is linear in the measured samples, so a reconstruction is a sparse matrix
from the sample vector (N, C) to the table (θi, φi, θv, φv, C).  A method supplies the rows
of one subspace (``subspace_rows``); this module adds what all methods share:

* subspaces with θi = 0 or θv = 0 come exactly from one slice (the BRDF depends on one
  azimuth only there; facts §3);
* grid points that are measured samples reproduce them exactly;
* a subspace with only one slice kind available is read from that slice by projection;
* a subspace known only through its mirror (θv, θi) is the mirror's transpose (reciprocity);
* subspaces neither measured nor covered by reciprocity (the device mode of paper Fig. 3)
  are filled from the nearest covered elevation pairs (see :func:`fill_rules`).

Rows are built in a subspace's local sample numbering and cached by slice geometry, so a
method that does not depend on the elevations (linear) builds one set of rows for the whole
grid.  Kept rows are stored in an ELL layout (four (sample, weight) entries per row, grouped by
entry count) plus a short list of extras for the few rows that need more.
"""

import threading
from dataclasses import dataclass

import numpy as np

from ..errors import BRDFSlicesError
from ..measurement import AXIAL, DIAGONAL
from .geometry import TWO_PI, FamilySlice, wrap

MAIN_WIDTH = 8
FILL_NEIGHBOURS = 4


class SparseRows:
    """Rows of a sparse matrix: ``out[r] = Σ_k w[r, k] · samples[idx[r, k]]``.

    Stored channel-major: ``idx``/``w`` are (K, rows).  With ``compact=True`` zero entries
    are moved last, K is cut to ``MAIN_WIDTH`` and the rest of the few longer rows is kept in
    ``extra_rows/extra_idx/extra_w``; rows are applied in groups of equal entry count, each
    group's values written one after another behind the samples, and the rows read from there
    by one gather (copies of a sample read the sample itself).
    """

    def __init__(self, idx, w, compact=True):
        idx = np.asarray(idx)
        w = np.asarray(w, dtype=np.float64)
        if not compact:
            self.idx = np.ascontiguousarray(idx.T, dtype=np.intp)
            self.w = np.ascontiguousarray(w.T)
            self.extra_rows = np.zeros(0, dtype=np.intp)
            self.extra_idx = np.zeros((0, 0), dtype=np.intp)
            self.extra_w = np.zeros((0, 0))
            self._groups = (None,)
            return
        # channel-major (K, rows), each row's nonzero entries first in their order: a stable
        # partition, each entry scattered to its place (counted along the short axis K)
        idx, w = np.ascontiguousarray(idx.T, dtype=np.intp), np.ascontiguousarray(w.T)
        nonzero = w != 0
        before = np.cumsum(nonzero, axis=0)
        nnz = nonzero.sum(axis=0)
        k, n = w.shape
        place = np.where(nonzero, before - 1, nnz + np.arange(k)[:, None] - before) * n + np.arange(n)
        idx, w = _scatter(np.where(nonzero, idx, 0), place), _scatter(w, place)
        width = min(MAIN_WIDTH, k)
        self.idx, self.w = idx[:width], w[:width]
        rows = np.flatnonzero(nnz > width)
        self.extra_rows = rows
        self.extra_idx = np.ascontiguousarray(idx[width:, rows])
        self.extra_w = np.ascontiguousarray(w[width:, rows])
        self._groups = None

    @classmethod
    def concatenate(cls, parts, row_maps, n_rows):
        """One SparseRows of ``n_rows`` rows from compact parts; part row r goes to
        ``row_map[r]``, its sample numbers through the part's ``sample_map``.  Rows no part
        covers are zero.  ``parts`` holds (rows, sample_map) pairs."""
        self = cls.__new__(cls)
        width = max(p.idx.shape[0] for p, _ in parts)
        self.idx = np.zeros((width, n_rows), dtype=np.intp)
        self.w = np.zeros((width, n_rows))
        extra = []
        for (p, sample_map), rows in zip(parts, row_maps):
            k = p.idx.shape[0]
            self.idx[:k, rows] = sample_map[p.idx]
            self.w[:k, rows] = p.w
            if p.extra_rows.size:
                extra.append((rows[p.extra_rows], sample_map[p.extra_idx], p.extra_w))
        kx = max([e[1].shape[0] for e in extra], default=0)
        pad = lambda a: np.pad(a, ((0, kx - a.shape[0]), (0, 0)))
        self.extra_rows = np.concatenate([e[0] for e in extra]) if extra else np.zeros(0, dtype=np.intp)
        self.extra_idx = np.concatenate([pad(e[1]) for e in extra], axis=1) if extra else np.zeros((0, 0), np.intp)
        self.extra_w = np.concatenate([pad(e[2]) for e in extra], axis=1) if extra else np.zeros((0, 0))
        self._groups = None
        return self

    @property
    def n_rows(self):
        return self.idx.shape[1]

    @property
    def nbytes(self):
        return sum(a.nbytes for a in (self.idx, self.w, self.extra_rows, self.extra_idx, self.extra_w))

    def _plan(self, n_samples):
        """Rows grouped by entry count (work proportional to the non-zeros), computed once:
        [(first value, idx, w, each weight twice)] and, per row, where its value is: behind the
        ``n_samples`` samples at the group's values, on its sample (one entry of weight 1), or on
        the zero after the values (no entries)."""
        nnz = np.count_nonzero(self.w, axis=0)
        nnz[self.extra_rows] = self.idx.shape[0]
        copy = (nnz == 1) & (self.w[0] == 1) & ~np.isin(np.arange(nnz.size), self.extra_rows)
        nnz[copy] = 0
        perm = np.argsort(nnz, kind="stable")
        ends = np.cumsum(np.bincount(nnz, minlength=self.idx.shape[0] + 1))
        groups, source, start = [], np.empty(nnz.size, dtype=np.intp), n_samples
        for k in range(1, self.idx.shape[0] + 1):
            rows = perm[ends[k - 1]:ends[k]]
            if rows.size:
                w = np.ascontiguousarray(self.w[:k, rows])
                groups.append((start, np.ascontiguousarray(self.idx[:k, rows]), w,
                               np.repeat(w, 2, axis=1)))   # each weight twice: see apply
                source[rows] = start + np.arange(rows.size)
                start += rows.size
        source[copy] = self.idx[0, copy]
        source[(nnz == 0) & ~copy] = start
        self._groups = groups, source, start + 1, n_samples
        return self._groups

    def apply(self, samples_t):
        """Channel-major (C, N) samples -> channel-major (C, rows) values.

        Channels go in pairs as the real and imaginary parts of one complex gather (the same
        sums in the same order, about a fifth faster than two gathers)."""
        n_c, n_s = samples_t.shape
        if self._groups is not None and self._groups[0] is None:   # (not compact: every row in order)
            out = np.empty((n_c, self.n_rows))
            for c in range(n_c):
                _gather_sum(samples_t[c], self.idx, self.w, out[c])
            return out
        plan = self._groups
        groups, source, size, _ = plan if plan is not None and plan[-1] == n_s else self._plan(n_s)
        # [samples | each group's values | 0] per channel (pairs of channels as complex numbers),
        # written in order, then one gather in row order: no scatter into the rows
        n_pairs = n_c // 2
        ext = np.empty((n_pairs, size), dtype=complex)
        alone = np.empty((n_c - 2 * n_pairs, size))
        for p in range(n_pairs):
            ext[p, :n_s].real, ext[p, :n_s].imag = samples_t[2 * p], samples_t[2 * p + 1]
        alone[:, :n_s] = samples_t[2 * n_pairs:]
        ext[:, -1] = alone[:, -1] = 0.0
        for start, idx, w, twice in groups:
            end = start + idx.shape[1]
            for p in range(n_pairs):
                _gather_sum(ext[p, :n_s], idx, twice, ext[p, start:end])
            for c in range(alone.shape[0]):
                _gather_sum(alone[c, :n_s], idx, w, alone[c, start:end])
        out = np.empty((n_c, self.n_rows))
        for p in range(n_pairs):
            v = ext[p].take(source)
            out[2 * p], out[2 * p + 1] = v.real, v.imag
        for c in range(alone.shape[0]):
            alone[c].take(source, out=out[2 * n_pairs + c], mode="clip")   # (indices in range: no buffering)
        if self.extra_rows.size:
            for c, s in enumerate(samples_t):
                out[c, self.extra_rows] += (self.extra_w * s[self.extra_idx]).sum(axis=0)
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
        result.extra_idx = np.concatenate([pad(self.extra_idx, kx)[:, keep_self],
                                           pad(other.extra_idx, kx)[:, keep_other]], axis=1)
        result.extra_w = np.concatenate([pad(self.extra_w, kx)[:, keep_self],
                                         pad(other.extra_w, kx)[:, keep_other]], axis=1)
        result._groups = None
        return result


class OrbitRows:
    """The rows of a table read through a symmetry of the measurement (applied by one gather per
    row of each symmetry orbit instead of per table value).

    A permutation P of the samples that maps the measurement onto itself (a half turn, a
    reflection) turns a row (idx, w) into the row (P[idx], w) of the image point, whose value
    Σ w · s[P[idx]] is the same row read from the permuted samples s[P].  So the rows are reduced
    to one representative per orbit (rows equal entry by entry up to a permutation of the closed
    group; equal rows too, e.g. a subspace and its transpose), applied once to the (N, G·C) stack
    of the permuted sample vectors, and each table value is picked from its representative's
    column block.  Found by hashing two entries a row and checked entry by entry: a row that does not
    match its representative stays its own (same values to float64 rounding; one-entry rows exactly).
    """

    CHUNK = 1024   # representatives per gather (the gathered block stays in the L2 cache)
    HASHED = 2     # entries of a row hashed

    def __init__(self, rows, n_samples, perms, table_rows, hash_seed=1):
        idx, w = _dense(rows)
        self.perms = perms = _closure([np.arange(n_samples)] + [np.asarray(p, dtype=np.intp) for p in perms])
        self._perms_t = np.ascontiguousarray(perms.T)
        n_g, (k_max, n_rows) = perms.shape[0], idx.shape
        zero = w == 0
        idx = np.where(zero, n_samples, idx)        # zero entries on a sentinel sample that every permutation fixes
        ext = np.concatenate([perms, np.full((n_g, 1), n_samples)], axis=1)
        inverse = np.argsort(ext, axis=1)
        # hash of the row each row would come from through each permutation, from its first HASHED
        # entries (sample · m, weight bits · m; rows are told apart by the exact check below)
        k_hash = min(self.HASHED, k_max)
        m_idx, m_w = _hash_multipliers(k_hash, hash_seed)
        terms = inverse[:, None, :].astype(np.uint64) * m_idx[None]      # (G, k_hash, N + 1)
        terms[:, :, n_samples] = 0
        h = np.empty((n_g, n_rows), dtype=np.uint64)
        h[:] = (np.where(zero[:k_hash], 0.0, w[:k_hash]).view(np.uint64) * m_w).sum(axis=0)
        for g in range(n_g):
            for k in range(k_hash):
                h[g] += np.take(terms[g, k], idx[k])
        g = h.argmin(axis=0)                     # the permutation of the least hash (ties: the first)
        key = np.take_along_axis(h, g[None, :], 0)[0]
        order = np.argsort(key)                  # rows of equal hash together; any one of them first
        new = np.ones(n_rows, dtype=bool)
        new[1:] = key[order[1:]] != key[order[:-1]]
        first, rep = order[new], np.empty(n_rows, dtype=np.intp)
        rep[order] = np.cumsum(new) - 1
        rep_idx = np.take(inverse, g[first] * (n_samples + 1) + np.take(idx, first, axis=1))
        rep_w = np.take(w, first, axis=1)
        # exact check: each row is its representative read through its permutation
        mapped = np.take(ext, g * (n_samples + 1) + np.take(rep_idx, rep, axis=1))
        bad = np.flatnonzero(~np.all((mapped == idx) & (np.take(rep_w, rep, axis=1) == w), axis=0))
        if bad.size:
            rep[bad], g[bad] = first.size + np.arange(bad.size), 0
            rep_idx, rep_w = np.concatenate([rep_idx, idx[:, bad]], 1), np.concatenate([rep_w, w[:, bad]], 1)
        rep_idx = np.where(rep_w == 0, 0, rep_idx)
        # nonzero entries first; one-entry rows of weight one are copies, the others are applied
        # in groups of equal width, rows shorter than the commonest width padded to it (weight 0
        # on the row's own first sample: fewer, longer gathers)
        first_nonzero = np.argsort(rep_w == 0, axis=0, kind="stable")
        rep_idx, rep_w = np.take_along_axis(rep_idx, first_nonzero, 0), np.take_along_axis(rep_w, first_nonzero, 0)
        nnz = np.count_nonzero(rep_w, axis=0)
        rep_idx = np.where(rep_w == 0, rep_idx[0], rep_idx)
        copies = (nnz == 1) & (rep_w[0] == 1)
        common = np.bincount(nnz[~copies]).argmax() if not copies.all() else 1
        width = np.where(copies, 0, np.maximum(nnz, common))
        # (entries within the width by their sample's orbit, the least sample it maps to: the same
        # order, so the same sums, whichever row of an orbit is its representative)
        inside = np.arange(k_max) < np.maximum(width, 1)[:, None]
        by_orbit = np.argsort(np.where(inside, perms.min(axis=0)[rep_idx.T], n_samples), axis=1, kind="stable")
        self._idx = np.take_along_axis(np.where(inside, rep_idx.T, n_samples), by_orbit, 1)
        self._w = np.take_along_axis(rep_w.T, by_orbit, 1)
        self._idx[copies, 0] = rep_idx[0, copies]
        self._width, self.n_reps = width, width.size
        key = np.ascontiguousarray(np.concatenate([width[:, None], self._idx], axis=1))
        order = np.argsort(key.view(np.dtype((np.void, key.itemsize * key.shape[1]))).ravel(), kind="stable")
        key = key[order]   # (rows of one width and samples together: sorted as bytes)
        new = np.ones(order.size, dtype=bool)
        new[1:] = np.any(key[1:] != key[:-1], axis=1)
        self._same = np.empty(order.size, dtype=np.intp)   # per representative: which reads the same samples
        self._same[order] = np.cumsum(new) - 1
        self._groups, slot, self.n_slots = self._batches(np.arange(self.n_reps))
        self._rep_g = rep * n_g + g   # per row: its representative and permutation
        self._source = (slot[rep] * n_g + g)[np.asarray(table_rows)]
        self._table_rows = np.asarray(table_rows)
        self._lock, self._buffers = threading.Lock(), (np.zeros(0), None)

    def _batches(self, reps):
        """(groups, slot of each representative, slots) to compute the representatives ``reps``:
        those of one width that read the same samples together, one gather and one product of 4 or
        2 weight rows (matrix products: each row's sums the same, bit for bit, in any batch; a
        single row would be a matrix-vector product, rounded otherwise), batches filled with
        phantom rows (weight 0, read by nothing); copies (width 0) one by one."""
        sets, k = self._same[reps], self._width[reps]
        order = np.argsort(sets, kind="stable")
        new = np.ones(order.size, dtype=bool)
        new[1:] = sets[order[1:]] != sets[order[:-1]]
        first = np.flatnonzero(new)
        count = np.diff(np.append(first, order.size))
        sets, j = np.repeat(np.arange(first.size), count), np.arange(order.size) - np.repeat(first, count)
        k, c = k[order], np.repeat(count, count)
        rest = c % 4
        size = np.where(k == 0, 1, np.where(j < c - rest, 4, np.where(rest == 3, 4, 2)))
        odd = np.flatnonzero((count % 2 == 1) & (k[first] > 0))   # sets whose last batch has a phantom
        k, size = np.append(k, k[first[odd]]), np.append(size, np.where(count[odd] % 4 == 3, 4, 2))
        sets, j, members = np.append(sets, odd), np.append(j, count[odd]), np.append(reps[order], np.full(odd.size, -1))
        by_batch = np.argsort(((k * 8 + 4 - size) * max(first.size, 1) + sets) * (max(count.max(initial=0), 1) + 1) + j)
        slots, k, size = members[by_batch], k[by_batch], size[by_batch]
        slot = np.full(self.n_reps, -1)
        slot[slots[slots >= 0]] = np.flatnonzero(slots >= 0)
        groups = []
        bounds = np.flatnonzero(np.diff(np.concatenate([[-1], k * 8 + size, [-1]])))
        for a, b in zip(bounds[:-1], bounds[1:]):   # (k, size) runs
            sel, n_b, n_k = slots[a:b], int(size[a]), max(int(k[a]), 1)
            w = np.where(sel[:, None] >= 0, self._w[sel, :n_k], 0.0).reshape(-1, n_b, n_k)
            groups.append((int(a), np.ascontiguousarray(self._idx[sel[::n_b], :n_k]),
                           None if k[a] == 0 else np.ascontiguousarray(w)))
        return groups, slot, slots.size

    def apply(self, samples):
        """(N, C) samples (C-contiguous float64) -> (table points, C) values, C-contiguous."""
        values = np.empty((self.n_slots * self.perms.shape[0], samples.shape[1]))
        return self.values(samples, values).take(self._source, axis=0)

    def restrict(self, needed):
        """(groups, value slots, source) that compute only the representatives the table points
        ``needed`` (boolean) read: ``source`` is those points' rows of :meth:`values`, −1 elsewhere."""
        n_g, read = self.perms.shape[0], self._rep_g[self._table_rows]
        groups, slot, n_slots = self._batches(np.unique(read[needed] // n_g))
        return groups, n_slots, np.where(needed, slot[read // n_g] * n_g + read % n_g, -1)

    def values(self, samples, out, groups=None):
        """The representatives' values for every permutation into ``out`` (representatives · G, C)
        (all, or the ``groups`` of :meth:`restrict`)."""
        stack = samples.take(self._perms_t, axis=0).reshape(samples.shape[0], -1)   # permuted sample vectors
        values = out.reshape(-1, stack.shape[1])
        groups = self._groups if groups is None else groups
        size = self.CHUNK * max([g[1].shape[1] for g in groups], default=1) * stack.shape[1]
        mine = self._lock.acquire(blocking=False)   # the work buffer kept between calls (fresh pages cost)
        try:
            if not mine or self._buffers[0].size < size:
                buf = np.empty(size)
                if mine:
                    self._buffers = (buf, None)
            buf = self._buffers[0] if mine else buf
            for start, idx, w in groups:
                b = 1 if w is None else w.shape[1]
                rows_into(values[start:start + idx.shape[0] * b].reshape(-1, b, stack.shape[1]), stack, idx, w, buf,
                          self.CHUNK)
            return out
        finally:
            if mine:
                self._lock.release()


def rows_into(out, x, idx, w, buf, chunk):
    """out[r, j] = Σ_k w[r, j, k] · x[idx[r, k]] over rows of ``x`` (w None: copies of x[idx[r, 0]]),
    ``chunk`` rows at a time (the gathered block stays in the cache); ``out`` (n, b, ·), ``w`` (n, b, K):
    b weight rows on the same samples."""
    if w is None:
        x.take(idx[:, 0], axis=0, out=out[:, 0], mode="clip")
        return
    n_k, width = idx.shape[1], x.shape[1]
    for a in range(0, idx.shape[0], chunk):
        b = min(idx.shape[0], a + chunk)
        block = buf[:(b - a) * n_k * width].reshape(b - a, n_k, width)
        x.take(idx[a:b], axis=0, out=block, mode="clip")
        np.matmul(w[a:b], block, out=out[a:b])


def _scatter(x, place):
    """x with each entry moved to the flat position ``place`` (a permutation)."""
    out = np.empty_like(x)
    out.ravel()[place.ravel()] = x.ravel()
    return out


def _hash_multipliers(k, seed):
    """Random odd 64-bit multipliers of a row's k samples and k weights (the hash wraps around)."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, 2**62, size=(2, k, 1), dtype=np.int64).astype(np.uint64) * np.uint64(2) + np.uint64(1)


def _dense(rows):
    """(idx, w) of every row of a SparseRows, (K, rows), its extra entries after the main ones."""
    if not rows.extra_rows.size:
        return rows.idx, rows.w
    kx = rows.extra_idx.shape[0]
    idx = np.pad(rows.idx, ((0, kx), (0, 0)))
    w = np.pad(rows.w, ((0, kx), (0, 0)))
    idx[rows.idx.shape[0]:, rows.extra_rows] = rows.extra_idx
    w[rows.idx.shape[0]:, rows.extra_rows] = rows.extra_w
    return idx, w


def _closure(perms, limit=8):
    """The group generated by sample permutations (composition), as a (G, N) array, identity first;
    cut at ``limit`` elements (fewer rows are reduced then; the check keeps every row right)."""
    group = [perms[0]]
    todo = list(perms[1:])
    while todo and len(group) < limit:
        p = todo.pop()
        if not any(np.array_equal(p, q) for q in group):
            group.append(p)
            todo += [p[q] for q in group] + [q[p] for q in group]
    return np.stack(group)


def _gather_sum(s, idx, w, out=None):
    """Σ_k w[k] · s[idx[k]] for float or complex ``s`` (``w`` then holds each weight twice, for
    the real and imaginary lanes), gathered with np.take (several times faster than s[idx]) into
    reused buffers (into ``out`` if given, contiguous)."""
    v = s.take(idx[0]) if out is None else s.take(idx[0], out=out, mode="clip")
    if w is None:
        return v
    lanes = v.view(np.float64)
    lanes *= w[0]
    term = np.empty_like(v)
    term_lanes = term.view(np.float64)
    for k in range(1, idx.shape[0]):
        s.take(idx[k], out=term, mode="clip")   # (indices in range: no buffering)
        term_lanes *= w[k]
        lanes += term_lanes
    return v


@dataclass(frozen=True, eq=False)
class AzimuthGrid:
    """Flattened (φi, φv) of one subspace in radians (rows in [φi, φv] row-major order), with
    their sines and cosines, shared by every subspace of a grid."""

    phi_i: np.ndarray
    phi_v: np.ndarray
    cos_i: np.ndarray
    sin_i: np.ndarray
    cos_v: np.ndarray
    sin_v: np.ndarray

    @classmethod
    def of(cls, grid):
        phi = np.radians(grid.phi)
        phi_i, phi_v = (a.ravel() for a in np.meshgrid(phi, phi, indexing="ij"))
        return cls(phi_i, phi_v, np.cos(phi_i), np.sin(phi_i), np.cos(phi_v), np.sin(phi_v))

    def subset(self, mask):
        return AzimuthGrid(*(a[mask] for a in (self.phi_i, self.phi_v, self.cos_i, self.sin_i,
                                               self.cos_v, self.sin_v)))


def project(line, phi_i, phi_v):
    """Orthogonal projection onto the nearest copy of a slice line on the torus (facts §5).

    ``line`` is a :class:`.geometry.FamilySlice`.  Returns ``(idx, w, distance)``:
    interpolation entries (…, 2) along the slice at the foot and the Euclidean distance to it
    in azimuthal space.  With u = φi − φv an axial-type line is u = −offset; with
    s = φi + φv a diagonal-type line is s = 2π + offset.  Tie rule: a point exactly halfway
    between two copies (offset ±π) takes the mean of both feet.
    """
    if line.type == AXIAL:
        delta = wrap(phi_i - phi_v + line.offset)          # offset in u from the nearest copy
        foot = phi_v + delta / 2
        sign = 1.0
    else:
        delta = wrap(phi_i + phi_v - TWO_PI - line.offset)   # offset in s from the nearest copy
        foot = phi_v - delta / 2
        sign = -1.0
    samples = line.samples
    distance = np.abs(delta) * np.sqrt(0.5)
    idx, w = samples.weights(foot)
    tie = np.abs(np.abs(delta) - np.pi) < 1e-12
    if np.any(tie):
        idx2, w2 = samples.weights(foot - sign * delta)    # the other copy's foot
        half = np.where(tie[..., None], 0.5, 1.0)
        idx = np.concatenate([idx, idx2], axis=-1)
        w = np.concatenate([w * half, np.where(tie[..., None], w2 * 0.5, 0.0)], axis=-1)
    return idx, w, distance


def project_onto_slice(geom, kind, phi_i, phi_v):
    """:func:`project` onto the classic ``axial`` or ``diagonal`` slice of ``geom``."""
    line = FamilySlice(AXIAL, geom.alpha, geom.axial) if kind == AXIAL else FamilySlice(DIAGONAL, geom.beta,
                                                                                        geom.diagonal)
    return project(line, phi_i, phi_v)


def blend(idx_a, w_a, d_a, idx_b, w_b, d_b):
    """Inverse-distance blend of two slice readings (paper eq. 8, facts §5):
    value = v_a · d_b / (d_a + d_b) + v_b · d_a / (d_a + d_b); equal weights where both are 0."""
    return blend_many([(idx_a, w_a, d_a), (idx_b, w_b, d_b)])


def blend_many(readings):
    """Inverse-distance blend of any number of slice readings (idx, w, d): weights
    ∝ 1/d_k, i.e. Π_{j≠k} d_j / Σ_k Π_{j≠k} d_j (eq. 8 for two); where several distances are
    0 those readings share equally."""
    d = np.stack([r[2] for r in readings], axis=-1)
    others = np.stack([np.prod(np.delete(d, k, axis=-1), axis=-1) for k in range(d.shape[-1])], axis=-1)
    total = others.sum(axis=-1, keepdims=True)
    zero = d == 0
    share = np.where(total > 0, others / np.where(total > 0, total, 1.0),
                     np.where(zero, 1.0, 0.0) / np.maximum(zero.sum(axis=-1, keepdims=True), 1))
    return (np.concatenate([r[0] for r in readings], axis=-1),
            np.concatenate([r[1] * share[..., k, None] for k, r in enumerate(readings)], axis=-1))


def one_slice_rows(geom, az):
    """Rows of a subspace with θi = 0 or θv = 0, or with one slice only.

    θi = 0: B depends on φv alone, so every slice sample with the same φv gives it; θv = 0:
    B depends on φi alone (axial-type: φv = φi + offset, diagonal-type: φv = 2π + offset − φi).
    Otherwise the single available slice is read at the orthogonal projection.  The first
    available slice is used (classic axial, diagonal, then the other families).
    """
    line = geom.slices[0]
    if geom.theta_i == 0.0:
        return line.samples.weights(az.phi_v)
    if geom.theta_v == 0.0:
        q = az.phi_i + line.offset if line.type == AXIAL else TWO_PI + line.offset - az.phi_i
        return line.samples.weights(q)
    idx, w, _ = project(line, az.phi_i, az.phi_v)
    return idx, w


def sample_hits(geom, az):
    """[(rows, local sample numbers)] per slice: the grid points that are measured samples."""
    out = []
    for line in geom.slices:
        rows = np.flatnonzero(line.on_line(az.phi_i, az.phi_v))
        hit = line.samples.is_sample(az.phi_v[rows])
        out.append((rows[hit >= 0], hit[hit >= 0]))
    return out


def exact_samples(geom, az, idx, w, sample_map=None, hits=None):
    """Make rows at measured sample positions one-hot on that sample (measured values are kept);
    ``sample_map`` turns local sample numbers into the numbers ``idx`` uses; ``hits`` is
    :func:`sample_hits` if already known (it depends on the slices' azimuths only)."""
    for rows, hit in sample_hits(geom, az) if hits is None else hits:
        if rows.size:
            idx[rows] = 0
            w[rows] = 0.0
            idx[rows, 0] = hit if sample_map is None else sample_map[hit]
            w[rows, 0] = 1.0
    return idx, w


def subspace_method(method, geom, params):
    """The module that reconstructs ``geom`` (a method may delegate per subspace)."""
    while hasattr(method, "choose"):
        method = method.choose(geom, **params)
    return method


def build_subspace(method, geom, az, params):
    """(idx, w) of all rows of one covered subspace, in local sample numbers."""
    if geom.theta_i == 0.0 or geom.theta_v == 0.0 or len(geom.slices) < 2:
        idx, w = one_slice_rows(geom, az)
    else:
        idx, w = method.subspace_rows(geom, az, **method_params(method, params))
    idx, w = np.array(idx), np.array(w, dtype=np.float64)
    if geom.theta_i != 0.0 and geom.theta_v != 0.0:
        idx, w = exact_samples(geom, az, idx, w)
    return idx, w


def method_params(method, params):
    return {k: v for k, v in params.items() if k in method.PARAMETERS}


def fill_rules(grid, covered):
    """How each uncovered elevation pair is filled (device mode, paper Fig. 3d).

    An uncovered pair (θi, θv) is the inverse-square-distance weighted mean, at the same
    (φi, φv), of the ``FILL_NEIGHBOURS`` nearest covered pairs in the (θi, θv) plane, all
    pairs tied with the last one included (so the rule is deterministic and, the covered set
    being closed under reciprocity, the filled table is reciprocal).  ``covered`` holds grid
    index pairs; returns {(ti, tv): [(si, sv, weight), ...]}.
    """
    if not covered:
        raise BRDFSlicesError("the measurement covers no elevation pair of the grid")
    theta = grid.theta
    cov = sorted(covered)
    rules = {}
    for ti in range(theta.size):
        for tv in range(theta.size):
            if (ti, tv) in covered:
                continue
            d2 = np.array([(theta[ti] - theta[a]) ** 2 + (theta[tv] - theta[b]) ** 2 for a, b in cov])
            cutoff = np.sort(d2)[min(FILL_NEIGHBOURS, len(cov)) - 1]
            near = np.flatnonzero(d2 <= cutoff * (1 + 1e-12))
            w = 1.0 / d2[near]
            w /= w.sum()
            rules[(ti, tv)] = [(cov[k][0], cov[k][1], float(wk)) for k, wk in zip(near, w)]
    return rules


class Operator:
    """A prepared reconstruction for one geometry and method.

    ``apply(samples)`` maps the (N, C) sample vector of any measurement with this geometry to
    the (θi, φi, θv, φv, C) table.  With ``keep=False`` the elevation-dependent rows are
    rebuilt at every apply, one subspace at a time, so memory stays near the size of the
    output (for very fine grids).
    """

    def __init__(self, grid, geometries, method, params, n_samples, keep=True):
        self.grid = grid
        self.method = method
        self.params = dict(params)
        self.n_samples = int(n_samples)
        theta = [float(t) for t in grid.theta]
        geoms = {(theta.index(a), theta.index(b)): g for (a, b), g in geometries.items()
                 if a in theta and b in theta}
        # subspaces known only through the mirror are the mirror's transpose
        self.transposed = {k: (k[1], k[0]) for k, g in geoms.items() if g.mirrored and (k[1], k[0]) in geoms}
        self._geoms = {k: g for k, g in geoms.items() if k not in self.transposed}
        self.fills = fill_rules(grid, set(geoms))
        self._az = AzimuthGrid.of(grid)
        self._row_cache = {}
        self._rows = self._merged_rows() if keep else None

    @property
    def covered(self):
        """Grid indices (ti, tv) of the subspaces reconstructed from slices (or their mirror)."""
        return set(self._geoms) | set(self.transposed)

    def _subspace_rows(self, geom, compact):
        """Rows of one subspace; rows that do not depend on the elevations are built once."""
        method = subspace_method(self.method, geom, self.params)
        dependent = getattr(method, "ELEVATION_DEPENDENT", True)
        key = (method.NAME, geom.key(dependent))
        rows = self._row_cache.get(key)
        if rows is None:
            rows = SparseRows(*build_subspace(method, geom, self._az, self.params), compact=compact or not dependent)
            if compact or not dependent:
                self._row_cache[key] = rows
        return rows

    def _merged_rows(self):
        n_t, n_p = self.grid.theta.size, self.grid.phi.size
        table = np.arange(n_t * n_p * n_t * n_p).reshape(n_t, n_p, n_t, n_p)
        parts, maps = [], []
        for key, geom in sorted(self._geoms.items()):
            part = (self._subspace_rows(geom, compact=True), geom.sample_index)
            parts.append(part)
            maps.append(table[key[0], :, key[1], :].ravel())
            for t_key, source in self.transposed.items():
                if source == key:
                    parts.append(part)
                    maps.append(table[t_key[0], :, t_key[1], :].T.ravel())
        self._row_cache.clear()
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
        """Write the covered subspaces (or those in ``only``) into a channel-major table,
        building rows one subspace at a time."""
        n_c, n_p = samples_t.shape[0], self.grid.phi.size
        for (ti, tv), geom in sorted(self._geoms.items()):
            mirror = [k for k, s in self.transposed.items() if s == (ti, tv) and (only is None or k in only)]
            if only is not None and (ti, tv) not in only and not mirror:
                continue
            rows = self._subspace_rows(geom, compact=False)
            block = rows.apply(samples_t[:, geom.sample_index]).reshape(n_c, n_p, n_p)
            if only is None or (ti, tv) in only:
                out[:, ti, :, tv, :] = block
            for a, b in mirror:
                out[:, a, :, b, :] = block.transpose(0, 2, 1)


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
