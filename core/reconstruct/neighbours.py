"""Nearest slice samples in the half-vector metric, without scoring every sample.

The half-vector method (:mod:`.halfvector`) reads each grid point P from the nearest sample of
each of its K nearest slices in

    D² = |ωh − ωh'|²/σh² + |e − e'|²/σe² + (g(θd) − g(θd'))²/σd² + (|ωi − ωi'|² + |ωv − ωv'|²)/σw²,

both orders of every sample (reciprocity).  What makes this fast:

* **Rigid slices in closed form.**  Along an axial-type slice (φi − φv constant, and every
  slice with θi = 0 or θv = 0) light and view rotate together about the normal, so e and θd
  are constant and ωh, ωi, ωv rotate rigidly by the slice parameter r.  With x_c = x_x + i x_y
  and p·R_r x = p_z x_z + Re(conj(p_c) x_c e^{ir}), D²(r) = K − Re(Z e^{ir}) with

      Z = 2/σh² conj(h_c) h0_c + 2/σw² (conj(i_c) i0_c + conj(v_c) v0_c),

  (i0, v0, h0 the slice's first sample), a single sinusoid: its minimum is at r* = −arg Z and
  the nearest *sample* is the one nearest to r* in angle.  That is O(1) per (point, slice)
  instead of one score per sample, and it is computed once per configuration up to a turn about
  the normal (:func:`_rigid_scores_turned`).
* **Other slices** (diagonal-type, where light and view counter-rotate) are scored densely, as
  float32 matrix products over their samples padded to a common length, laid out (slice,
  sample, point) so that the per-slice minimum is a vectorised elementwise minimum, a block of
  ``BLOCK`` points at a time (its scores stay in cache); the chosen slices' scores are the same
  products again, one per slice and order, and the ``argmin`` is taken for them only; an order
  of a slice that the elevation pair puts farther than the other at every sample and point is
  not scored (:meth:`_GeneralScores._orders_kept`).  What
  depends on the elevation pair alone (the candidate slices, the rigid slices' scores per
  configuration, the general slices' sample features) is computed once per call of
  :func:`nearest`, which takes every point of the pair.  Slices longer than ``COARSE`` samples are
  scored at ``LONG`` points (a stride) and read where a parabola through those scores puts the
  minimum (on the bench's fine grid, 360 samples a slice: 24 points give 39.0 dB on the demo
  fabric and 48.1 dB on the brushed gold against 38.9 and 47.4 dB at 48 points); a
  point considers its ``MAX_SLICES`` nearest slices in elevation (every slice of the UTIA plan),
  so on dense plans the work per point is that of the UTIA plan.
* The K nearest slices by their minimum D² (ties to the lower slice number), then D² of the
  chosen samples in float64.  With ``along`` each chosen slice is read between its two samples
  nearest its minimum (r* for rigid slices, a parabola's vertex otherwise).

A grid point that coincides with a sample (D² below ``EXACT``) reads that sample alone: the one
measured in this order if there is one, else the mirrored one (reciprocity).
"""

import numpy as np

EXACT = 1e-9  # D² below this: the grid point is the sample
PAD = np.float32(1e30)  # score of padding columns
COARSE = 48  # general slices up to this many samples are scored at every sample
LONG = 24  # longer ones at this many (a stride), read where a parabola through them puts the minimum
MAX_SLICES = 36  # candidate slices per point at most (every slice of the UTIA plan)
SNAP = 1e-9  # shares along a slice below this read the sample itself
BLAS_WORK = 1 << 18  # m·n·k of one float32 matrix product: OpenBLAS runs it on one thread
TIE = 1e-9  # relative D² difference below which the two orders of a rigid slice's sample tie
TWIN = 1e-2  # D² below which float32 scores count as an exact match (the direct order is kept)
ORDER_MARGIN = 0.05  # D² by which one order of a slice must be nearer everywhere for the other to go unscored


def half_vectors(wi, wv):
    h = wi + wv
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def elevations(w):
    return np.arccos(np.clip(w[..., 2], -1.0, 1.0))


def theta_d_feature(wi, h, kind):
    """g(θd): ``angle`` θd itself, ``cos`` 1 − cos θd (flat near θd = 0, the front view)."""
    c = np.clip((wi * h).sum(axis=-1), -1.0, 1.0)
    if kind == "angle":
        return np.arccos(c)
    if kind == "cos":
        return 1.0 - c
    return np.sqrt(np.arccos(c) ** 2 + SOFT ** 2) - SOFT


SOFT = 0.45


class SampleSlices:
    """The samples of a measurement grouped by slice, each slice either *rigid* (light and
    view rotate together: closed form) or *general* (scored densely)."""

    def __init__(self, wi, wv, group, feature="angle"):
        self.wi, self.wv = np.asarray(wi, dtype=np.float64), np.asarray(wv, dtype=np.float64)
        self.group = np.asarray(group)
        self.h = half_vectors(self.wi, self.wv)
        self.g = theta_d_feature(self.wi, self.h, feature)
        self.ti, self.tv = elevations(self.wi), elevations(self.wv)
        # per sample and order (direct, swapped): the (light, view) directions and elevations as
        # the metric pairs them with a point's, then ωh and g: one gather in exact_d2
        direct = np.concatenate([self.wi, self.wv, self.ti[:, None], self.tv[:, None]], axis=1)
        swapped = np.concatenate([self.wv, self.wi, self.tv[:, None], self.ti[:, None]], axis=1)
        hg = np.concatenate([self.h, self.g[:, None]], axis=1)                # (N, 4)
        self.paired = np.stack([np.concatenate([direct, hg], axis=1), np.concatenate([swapped, hg], axis=1)],
                               axis=1)                                          # (N, 2, 12)
        labels, inverse = np.unique(self.group, return_inverse=True)
        order = np.argsort(inverse, kind="stable")
        counts = np.bincount(inverse, minlength=labels.size)
        starts = np.concatenate([[0], np.cumsum(counts)])
        self.rigid, self.general, rigid_labels, general_labels = [], [], [], []
        for j in range(labels.size):
            members = order[starts[j]:starts[j + 1]]
            rigid = self._is_rigid(members)
            (self.rigid if rigid else self.general).append(members)
            (rigid_labels if rigid else general_labels).append(labels[j])
        self.labels = np.array(rigid_labels + general_labels)
        self.slice_ti = np.array([self.ti[m[0]] for m in self.rigid + self.general])
        self.slice_tv = np.array([self.tv[m[0]] for m in self.rigid + self.general])
        self._prepare_rigid()
        self._prepare_general()

    def _is_rigid(self, members):
        """True when every sample is the first one rotated about the normal."""
        wi, wv = self.wi[members], self.wv[members]
        if np.ptp(self.ti[members]) > 1e-9 or np.ptp(self.tv[members]) > 1e-9:
            return False
        if members.size == 1 or np.all(wi[:, 2] > 1 - 1e-12) or np.all(wv[:, 2] > 1 - 1e-12):
            return True
        u = np.arctan2(wi[:, 1], wi[:, 0]) - np.arctan2(wv[:, 1], wv[:, 0])
        return bool(np.all(np.abs(np.mod(u - u[0] + np.pi, 2 * np.pi) - np.pi) < 1e-9))

    def _prepare_rigid(self):
        """Per rigid slice: reference sample, rotation angles r of its samples (sorted)."""
        self.r_angles, self.r_members, self.r_uniform = [], [], []
        for m in self.rigid:
            ref = m[0]
            # rotation angle of each sample relative to the first: the azimuth of whichever
            # direction is not the normal
            w = self.wv if self.tv[ref] > 1e-12 else self.wi
            r = np.mod(np.arctan2(w[m, 1], w[m, 0]) - np.arctan2(w[ref, 1], w[ref, 0]), 2 * np.pi)
            order = np.argsort(r, kind="stable")
            r, m = r[order], m[order]
            n = r.size
            step = 2 * np.pi / n
            uniform = n > 1 and bool(np.all(np.abs(r - (r[0] + step * np.arange(n))) < 1e-9))
            self.r_angles.append(r)          # r[0] = 0: the reference sample itself
            self.r_members.append(m)
            self.r_uniform.append(uniform)
        if not self.rigid:
            return
        ref = np.array([m[0] for m in self.r_members])
        self.r_count = np.array([m.size for m in self.r_members])
        self.r_uniform_arr = np.array(self.r_uniform)
        self.r_pad = np.zeros((len(self.r_members), self.r_count.max()), dtype=np.intp)
        self.r_angles_pad = np.zeros(self.r_pad.shape)
        for j, r in enumerate(self.r_angles):
            self.r_angles_pad[j, :r.size] = r
        # |angle| to the previous and the next sample of each (R, L, 2): the share along the slice
        self.r_gap = np.zeros(self.r_pad.shape + (2,))
        for j, r in enumerate(self.r_angles):
            for side, step in enumerate((-1, 1)):
                self.r_gap[j, :r.size, side] = np.abs(np.mod(r[(np.arange(r.size) + step) % r.size] - r + np.pi,
                                                             2 * np.pi) - np.pi)
        self.r_cos = np.zeros(self.r_pad.shape)
        self.r_sin = np.zeros(self.r_pad.shape)
        for j, (m, r) in enumerate(zip(self.r_members, self.r_angles)):
            self.r_pad[j, :m.size] = m
            self.r_cos[j, :m.size], self.r_sin[j, :m.size] = np.cos(r), np.sin(r)
        self.r_atan = np.arctan2(self.r_sin, self.r_cos)   # (each sample's angle as _rigid_scores reads it)
        self.ref_i, self.ref_v, self.ref_h, self.ref_g = self.wi[ref], self.wv[ref], self.h[ref], self.g[ref]

    def _prepare_general(self):
        """General slices padded to one length L: (G, L) sample numbers, −1 for padding."""
        if not self.general:
            self.pad = self.coarse = np.zeros((0, 1), dtype=np.intp)
            self.stride = 1
            return
        length = max(m.size for m in self.general)
        self.pad = np.full((len(self.general), length), -1, dtype=np.intp)
        for j, m in enumerate(self.general):
            self.pad[j, :m.size] = m
        self.pad_count = np.array([m.size for m in self.general])
        self.stride = 1 if length <= COARSE else int(np.ceil(length / LONG))
        self.coarse = self.pad[:, ::self.stride]


def _product(a, b):
    """a @ b in blocks of rows small enough for one BLAS thread (see ``BLAS_WORK``)."""
    step = max(1, BLAS_WORK // max(1, a.shape[1] * b.shape[1]))
    if a.shape[0] <= step:
        return a @ b
    return np.concatenate([a[k:k + step] @ b for k in range(0, a.shape[0], step)])


def _rigid_scores(p, s, rows, sig):
    """(D², sample, swapped) of the nearest sample of each rigid slice in ``rows`` (P, R).

    Both orders at once: D²(r) = K − Re(Z e^{ir}) with K and Z = Zr + i Zi linear in the
    point's features, so one small matrix product gives K, Zr and Zi of every column."""
    h_p, wi_p, wv_p, g_p, e_p = p
    sh, se, sd, sw = sig
    n_r = rows.size
    h0, g0 = np.tile(s.ref_h[rows], (2, 1)), np.tile(s.ref_g[rows], 2)
    a0 = np.concatenate([s.ref_i[rows], s.ref_v[rows]])      # direct order, then swapped
    b0 = np.concatenate([s.ref_v[rows], s.ref_i[rows]])
    de = (elevations(a0) - e_p[0]) ** 2 + (elevations(b0) - e_p[1]) ** 2
    ch, cw = 2.0 / sh ** 2, 2.0 / sw ** 2
    zr = np.stack([ch * h0[:, 0], ch * h0[:, 1], cw * a0[:, 0], cw * a0[:, 1], cw * b0[:, 0], cw * b0[:, 1]])
    zi = np.stack([ch * h0[:, 1], -ch * h0[:, 0], cw * a0[:, 1], -cw * a0[:, 0], cw * b0[:, 1], -cw * b0[:, 0]])
    kk = np.stack([-ch * h0[:, 2], -cw * a0[:, 2], -cw * b0[:, 2], -2.0 / sd ** 2 * g0, np.full(g0.size, 1 / sd ** 2)])
    right = np.concatenate([np.concatenate([zr, zi, np.zeros_like(zr)], axis=1),
                            np.concatenate([np.zeros((5, 2 * g0.size)), kk], axis=1)])
    left = np.concatenate([h_p[:, :2], wi_p[:, :2], wv_p[:, :2], h_p[:, 2:], wi_p[:, 2:], wv_p[:, 2:],
                           g_p[:, None], g_p[:, None] ** 2], axis=1)
    out = _product(left, right)
    n_c = g0.size
    z_re, z_im = out[:, :n_c], out[:, n_c:2 * n_c]
    k = out[:, 2 * n_c:] + (ch + 2 * cw + de / se ** 2 + g0 ** 2 / sd ** 2)[None, :]
    r_star = np.mod(np.arctan2(-z_im, z_re), 2 * np.pi)
    cols = np.tile(rows, 2)
    # nearest sample in angle: uniform slices all at once (r_k = k · 2π/n), others one by one
    n = s.r_count[cols]
    pos = np.rint(r_star * (n / (2 * np.pi))).astype(np.intp) % n
    for col in np.flatnonzero(~s.r_uniform_arr[cols]):
        r = s.r_angles[cols[col]]
        hi = np.searchsorted(r, r_star[:, col]) % r.size
        lo = (hi - 1) % r.size
        dist = lambda q: np.abs(np.mod(r_star[:, col] - r[q] + np.pi, 2 * np.pi) - np.pi)
        pos[:, col] = np.where(dist(lo) <= dist(hi), lo, hi)
    flat = cols[None, :] * s.r_pad.shape[1] + pos
    d2 = k - (z_re * s.r_cos.ravel()[flat] - z_im * s.r_sin.ravel()[flat])   # K − Re(Z e^{ir})
    idx = s.r_pad.ravel()[flat]
    # the swapped order only where nearer beyond rounding (ties, e.g. at θi = θv, keep the direct
    # order whatever the rounding)
    better = d2[:, n_r:] < d2[:, :n_r] - TIE * (1.0 + np.abs(d2[:, :n_r]))
    pick = lambda a: np.where(better, a[:, n_r:], a[:, :n_r])
    # where along the slice the minimum lies: r* − r(sample)
    offset = np.mod(r_star - np.take(s.r_atan, flat) + np.pi, 2 * np.pi) - np.pi
    return pick(d2), pick(idx), better, pick(offset), pick(pos)


def _turned_copies(wi_p, wv_p, tol=1e-10):
    """(base, group, ρ, keys): points that are the same configuration turned about the normal,
    as ``group[p]`` (the number of its base) and the azimuth ρ of the direction that is not the
    normal (``base`` the first point of each group, ``keys`` its rounded φi − φv).  None where
    both directions are the normal."""
    turns = wv_p if np.all(wv_p[:, 2] < 1 - 1e-12) else wi_p
    if np.any(turns[:, 2] > 1 - 1e-12):
        return None
    rho = np.arctan2(turns[:, 1], turns[:, 0])
    other = wi_p if turns is wv_p else wv_p
    u = np.where(other[:, 2] > 1 - 1e-12, 0.0,
                 np.mod(np.arctan2(other[:, 1], other[:, 0]) - rho + np.pi, 2 * np.pi) - np.pi)
    keys, base, group = np.unique(np.round(u / tol), return_index=True, return_inverse=True)
    return base, group.ravel(), rho, keys


def _rigid_scores_turned(p, s, rows, sig, wi_p, wv_p, copies=None):
    """:func:`_rigid_scores` from the points' turned copies: a rigid slice's D² to R_ρ P is
    its D² to P with the slice turned by −ρ (D² is invariant under rotations about the
    normal), so on a uniform slice whose sample step divides ρ (any ρ for the sample at
    θi = θv = 0) the nearest sample moves by ρ/step and its D², order and offset stay.  Scored once per configuration (per φi − φv on a
    grid: the first point of each); the direct scores where the steps do not divide.  Returns
    D² (P, R) (a view of an (R, P) array: :func:`_nearest_chunk` reads it by slice) and a
    function (points, columns) -> (sample, swapped, offset, position) for the entries asked for
    (``copies``: :func:`_turned_copies` of the points, if known)."""
    copies = _turned_copies(wi_p, wv_p) if copies is None else copies
    n = s.r_count[rows]
    if copies is not None and np.all(s.r_uniform_arr[rows] | (n == 1)):
        base, group, rho = copies[:3]
        # (the one sample at θi = θv = 0 is every turn of itself)
        pole = (n == 1) & (s.slice_ti[rows] == 0.0) & (s.slice_tv[rows] == 0.0)
        counts = np.unique(n[~pole])
        turn = rho - rho[base][group]
        steps = turn[:, None] * (counts / (2 * np.pi))[None, :]
        if np.max(np.abs(steps - np.rint(steps)), initial=0.0) <= 1e-6:
            h_p, wi, wv, g_p, e_p = p
            d2, _, better, offset, pos = _rigid_scores((h_p[base], wi[base], wv[base], g_p[base], e_p), s, rows, sig)

            def at(pts, cols):   # (flat np.take: faster than fancy indexing with two index arrays)
                q = np.take(group, pts) * rows.size + cols
                n_c = np.take(n, cols)
                shift = np.rint(np.take(turn, pts) * (n_c / (2 * np.pi))).astype(np.intp)
                moved = (np.take(pos, q) + shift) % n_c
                return (np.take(s.r_pad, np.take(rows, cols) * s.r_pad.shape[1] + moved), np.take(better, q),
                        np.take(offset, q), moved)
            return np.take(np.ascontiguousarray(d2.T), group, axis=1).T, at
    d2, idx, better, offset, pos = _rigid_scores(p, s, rows, sig)
    return np.ascontiguousarray(d2.T).T, lambda pts, cols: (idx[pts, cols], better[pts, cols], offset[pts, cols], pos[pts, cols])


class _GeneralScores:
    """Float32 scores of the general slices ``rows`` for points of one elevation pair: D² =
    score + offset per sample and order, one matrix product per block of ``BLOCK`` points (the
    (2G, L, BLOCK) scores stay in cache; a product small enough for one BLAS thread: a threaded
    product on a shared machine spends more CPU waiting than it saves).  :meth:`minima` gives
    each slice's least D² (both orders), :meth:`scores` the scores along the chosen slices."""

    def __init__(self, p, s, rows, sig):
        h_p, wi_p, wv_p, g_p, e_p = p
        sh, se, sd, sw = sig
        pad = s.coarse[rows]                                     # (G, L / stride)
        flat = np.maximum(pad, 0).ravel()
        h_s, g_s = s.h[flat], s.g[flat]
        self.left = left = np.empty((11, h_p.shape[0]), dtype=np.float32)   # (features, points)
        left[0:3], left[3:6], left[6:9], left[9], left[10] = h_p.T, wi_p.T, wv_p.T, 1.0, g_p
        self.offset = 2.0 / sh ** 2 + 4.0 / sw ** 2 + g_p ** 2 / sd ** 2
        right, terms = [], []
        for a_s, b_s in ((s.wi[flat], s.wv[flat]), (s.wv[flat], s.wi[flat])):
            de = (elevations(a_s) - e_p[0]) ** 2 + (elevations(b_s) - e_p[1]) ** 2
            const = np.where(pad.ravel() >= 0, de / se ** 2 + g_s ** 2 / sd ** 2, PAD)
            right.append(np.concatenate([-2.0 / sh ** 2 * h_s, -2.0 / sw ** 2 * a_s, -2.0 / sw ** 2 * b_s,
                                         const[:, None], -2.0 / sd ** 2 * g_s[:, None]], axis=1))
            terms.append(de / se ** 2)
        self.n_g, self.n_l = pad.shape
        self.right = np.concatenate(right).astype(np.float32).reshape(2 * self.n_g, self.n_l, -1)
        self.kept = self._orders_kept(pad >= 0, terms, np.linalg.norm(s.wi[flat] - s.wv[flat], axis=1),
                                      np.sqrt(np.max(np.sum((wi_p - wv_p) ** 2, axis=1), initial=0.0)), sw)
        self.right_kept = self.right if self.kept.size == self.right.shape[0] else self.right[self.kept]

    def _orders_kept(self, real, terms, chords, chord_p, sw):
        """The (order · G + slice) batches :meth:`minima` scores: an order of a slice is left out
        where the other is nearer at every sample and point by more than ``ORDER_MARGIN`` (far
        beyond float32 rounding), so that the least D² and its order are those of the kept one.
        Swapping a sample's order changes D² by Δe + 2 (ωi − ωv)·(ωi' − ωv')/σw² (ωh and θd stay),
        the last term at most 2 |ωi − ωv| |ωi' − ωv'|/σw² in size: far from θi = θv the elevation
        pair's Δe decides (on the bench's fine grid a quarter of the products)."""
        shape = real.shape
        delta = (terms[1] - terms[0]).reshape(shape)
        slack = 2.0 * chord_p * np.where(real, chords.reshape(shape), 0.0).max(axis=1) / sw ** 2 + ORDER_MARGIN
        swapped_off = np.where(real, delta, np.inf).min(axis=1) > slack
        direct_off = np.where(real, delta, -np.inf).max(axis=1) < -slack
        return np.flatnonzero(np.concatenate([~direct_off, ~swapped_off]))

    def minima(self, lo, hi):
        """(D² (G, n), swapped (G, n)) of the points lo..hi: the least D² of each slice, its order."""
        low = np.empty((self.kept.size, hi - lo), dtype=np.float32)
        for k in range(lo, hi, BLOCK):
            part = self.left[:, k:min(hi, k + BLOCK)]
            n = part.shape[1]
            part = np.ascontiguousarray(part if n > 1 else np.repeat(part, 2, axis=1))   # (see scores)
            np.min(np.matmul(self.right_kept, part)[:, :, :n], axis=1, out=low[:, k - lo:k - lo + n])
        if self.kept.size < 2 * self.n_g:   # (an order left out: never the nearer)
            low, kept = np.full((2 * self.n_g, hi - lo), np.inf, dtype=np.float32), low
            low[self.kept] = kept
        low = low.reshape(2, self.n_g, -1).astype(np.float64) + self.offset[None, None, lo:hi]
        # float32 cannot split a sample from its mirrored twin: where the direct order is
        # (numerically) exact, it stays
        swapped = (low[1] < low[0]) & (low[0] > TWIN)
        return np.where(swapped, low[1], low[0]), swapped

    def scores(self, points, cols, swapped):
        """(order, scores (L, n) float32): the scores (the float32 products :meth:`minima` takes
        the least of) of slices ``cols`` in their order ``swapped`` at ``points``, entries sorted
        by slice and order (``order``: the entries' permutation, stable), a product per slice and
        order."""
        key = swapped * self.n_g + cols
        # (a stable sort of 16-bit keys is a radix sort: ten times faster than of intp)
        order = np.argsort(key.astype(np.int16) if 2 * self.n_g < 1 << 15 else key, kind="stable")
        sorted_key = np.take(key, order)
        cuts = np.concatenate([[0], np.flatnonzero(np.diff(sorted_key)) + 1, [order.size]])
        # the points' features in that order (one gather), each run's scores into its columns
        left = np.take(self.left, np.take(points, order), axis=1)
        run_scores = np.empty((self.n_l, order.size), dtype=np.float32)
        width = max(2, BLAS_WORK // (self.n_l * self.right.shape[2]))   # one BLAS thread a product
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            right = self.right[sorted_key[c0]]
            for k in range(c0, c1, width):
                e = min(c1, k + width)
                if e - k > 1:
                    np.matmul(right, left[:, k:e], out=run_scores[:, k:e])
                else:   # (two columns at least: a matrix-vector product would sum in another order)
                    run_scores[:, k] = (right @ left[:, [k, k]])[:, 0]
        return order, run_scores


BLOCK = 256  # points scored by one product of :class:`_GeneralScores`


def _general_samples(s, rows, scores, cols):
    """For general slices ``rows[cols]`` with their coarse ``scores`` (L, n) (float32, read in float64):
    the nearest sample, its neighbour on the side of the minimum of a parabola through the three
    scores around it, the share of that neighbour (the parabola's vertex, 0..½).  Slices scored at a
    stride (long slices) are read where the parabola through the coarse scores puts the minimum."""
    which = np.take(rows, cols)
    count = np.take(s.pad_count, which)
    n_l, n = scores.shape
    best = _first_least(scores) * s.stride
    # (flat np.take: several times faster than fancy indexing with two index arrays)
    pad = lambda q: np.take(s.pad.ravel(), which * s.pad.shape[1] + q)
    column = np.arange(n)
    if s.stride > 1:  # the scores are of every stride-th sample: a parabola through the coarse
        # scores says where along the slice the minimum lies; read the slice there
        n_c = np.maximum(1, (count + s.stride - 1) // s.stride)
        cb = best // s.stride
        at = lambda q: np.take(scores.ravel(), q % n_c * n + column).astype(np.float64)
        lo, mid, hi = at(cb - 1), at(cb), at(cb + 1)
        curve = lo - 2 * mid + hi
        shift = np.where(curve > 0, np.clip(0.5 * (lo - hi) / np.where(curve > 0, curve, 1.0), -1, 1), 0.0)
        where = (cb + shift) * s.stride
        near = np.rint(where)
        step_to = ((near + np.where(where >= near, 1, -1)) % count).astype(np.intp)
        return pad(near.astype(np.intp) % count), pad(step_to), np.abs(where - near)
    at = lambda q: np.take(scores.ravel(), q * n + column).astype(np.float64)
    lo, mid, hi = at((best - 1) % count), at(best), at((best + 1) % count)
    curve = lo - 2 * mid + hi
    vertex = np.where(curve > 0, 0.5 * (lo - hi) / np.where(curve > 0, curve, 1.0), 0.0)
    vertex = np.where(count > 2, np.clip(vertex, -0.5, 0.5), 0.0)
    step_to = (best + np.where(vertex >= 0, 1, -1)) % count
    return pad(best), pad(step_to), np.abs(vertex)


def _first_least(scores):
    """``scores.argmin(axis=0)`` of (L, n) scores by whole rows: the least of each column, then the
    first row holding it as the largest of (L − row) where a row holds it (an argmin along the
    first axis costs numpy a call per column)."""
    n_l = scores.shape[0]
    if n_l > 127:
        return scores.argmin(axis=0)
    rank = np.arange(n_l, 0, -1, dtype=np.int8)[:, None]
    top = np.multiply(scores == scores.min(axis=0), rank, dtype=np.int8).max(axis=0, initial=0)
    if not top.all():   # (NaN: the plain way)
        return scores.argmin(axis=0)
    return n_l - top.astype(np.intp)


def exact_d2(p, s, idx, swapped, sig):
    """D² (float64) of points (P,) against samples ``idx`` (P, K) in the given order (``e_p``: the
    points' elevations, scalars or (P, 1))."""
    h_p, wi_p, wv_p, g_p, e_p = p
    sh, se, sd, sw = sig
    # (P, K, 12): np.take of whole rows, several times faster than fancy indexing
    pair = np.take(s.paired.reshape(-1, 12), 2 * idx + swapped, axis=0)
    hg = pair[..., 8:]
    dot = lambda x, y: np.einsum("pc,pkc->pk", x, y)
    de = (pair[..., 6] - e_p[0]) ** 2 + (pair[..., 7] - e_p[1]) ** 2
    return (np.maximum(2.0 - 2.0 * dot(h_p, hg[..., :3]), 0.0) / sh ** 2 + de / se ** 2
            + (g_p[:, None] - hg[..., 3]) ** 2 / sd ** 2
            + np.maximum(4.0 - 2.0 * (dot(wi_p, pair[..., :3]) + dot(wv_p, pair[..., 3:6])), 0.0) / sw ** 2)


def rigid_nearest(wi_p, wv_p, s, line, sigma_h, sigma_e, sigma_w, sigma_d, along=True):
    """(idx, w) (P, 2): :func:`nearest` with one neighbour from one rigid slice per point (``line``
    (P,), numbers of ``s.rigid``), the closed form point by point (no scores of other slices; the
    points may have any elevations)."""
    sig = (sigma_h, sigma_e, sigma_d, sigma_w)
    h_p = half_vectors(wi_p, wv_p)
    g_p = theta_d_feature(wi_p, h_p, "angle")
    e_p = elevations(wi_p), elevations(wv_p)
    ch, cw, cd = 2.0 / sigma_h ** 2, 2.0 / sigma_w ** 2, 1.0 / sigma_d ** 2
    h0, g0 = s.ref_h[line], s.ref_g[line]
    cplx = lambda w: w[:, 0] + 1j * w[:, 1]
    d2, z, k = [], [], []
    for a0, b0 in ((s.ref_i[line], s.ref_v[line]), (s.ref_v[line], s.ref_i[line])):   # direct, swapped order
        de = (elevations(a0) - e_p[0]) ** 2 + (elevations(b0) - e_p[1]) ** 2
        z.append(ch * np.conj(cplx(h_p)) * cplx(h0) + cw * (np.conj(cplx(wi_p)) * cplx(a0)
                                                          + np.conj(cplx(wv_p)) * cplx(b0)))
        k.append(ch + 2 * cw + de / sigma_e ** 2 + cd * (g_p - g0) ** 2
                 - ch * h_p[:, 2] * h0[:, 2] - cw * (wi_p[:, 2] * a0[:, 2] + wv_p[:, 2] * b0[:, 2]))
    n = s.r_count[line]
    pos, r_star = [], []
    for zz, kk in zip(z, k):   # D²(r) = K − Re(Z e^{ir}), least at r* = −arg Z; the sample nearest r*
        rs = np.mod(np.arctan2(-zz.imag, zz.real), 2 * np.pi)
        q = np.rint(rs * (n / (2 * np.pi))).astype(np.intp) % n
        for j in np.unique(line[~s.r_uniform_arr[line] & (n > 1)]):   # other slices one by one
            at = np.flatnonzero(line == j)
            r = s.r_angles[j]
            hi = np.searchsorted(r, rs[at]) % r.size
            lo = (hi - 1) % r.size
            dist = lambda x: np.abs(np.mod(rs[at] - r[x] + np.pi, 2 * np.pi) - np.pi)
            q[at] = np.where(dist(lo) <= dist(hi), lo, hi)
        d2.append(kk - (zz * np.exp(1j * s.r_angles_pad[line, q])).real)
        pos.append(q)
        r_star.append(rs)
    better = d2[1] < d2[0] - TIE * (1.0 + np.abs(d2[0]))
    pick = lambda x: np.where(better, x[1], x[0])
    pos, r_star = pick(pos), pick(r_star)
    off = np.mod(r_star - s.r_angles_pad[line, pos] + np.pi, 2 * np.pi) - np.pi
    near = s.r_pad[line, pos]
    step_to = (pos + np.where(off >= 0, 1, -1)) % n
    gap = s.r_gap[line, pos, (off >= 0).astype(np.intp)]
    f = np.where(gap > 0, np.abs(off) / np.where(gap > 0, gap, 1.0), 0.0)
    share = np.where(n > 1, np.clip(f, 0.0, 1.0), 0.0)
    dk = exact_d2((h_p, wi_p, wv_p, g_p, (e_p[0][:, None], e_p[1][:, None])), s, near[:, None], better[:, None],
                  sig)[:, 0]
    share = np.where((share < SNAP) | (dk < EXACT) | (not along), 0.0, share)
    return np.stack([near, s.r_pad[line, step_to]], axis=1), np.stack([1.0 - share, share], axis=1)


def nearest(wi_p, wv_p, s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius, feature="angle",
            exclude=None, along=True, exclude_points=None, turned=None):
    """(idx, w) (P, 2K) Shepard rows of points (``wi_p``, ``wv_p``) of one elevation pair from the
    :class:`SampleSlices` ``s`` (sample numbers of ``s``), leaving out the slices numbered in
    ``exclude`` (group labels) for every point and the slice ``exclude_points[p]`` (a label, or
    −1) for point p (leave-one-slice-out predictions batched with the grid's points).  What
    depends on the pair only (candidate slices, the rigid slices' scores per configuration, the
    general slices' sample features) is computed once; the points then go in chunks of
    ``CHUNK``.  ``turned``: :func:`_turned_copies` of the points where the caller has it (it
    reads their azimuths only)."""
    sig = (sigma_h, sigma_e, sigma_d, sigma_w)
    h_p = half_vectors(wi_p, wv_p)
    e_p = (float(elevations(wi_p[0])), float(elevations(wv_p[0])))
    p = (h_p, wi_p, wv_p, theta_d_feature(wi_p, h_p, feature), e_p)
    de = np.minimum((s.slice_ti - e_p[0]) ** 2 + (s.slice_tv - e_p[1]) ** 2,
                    (s.slice_tv - e_p[0]) ** 2 + (s.slice_ti - e_p[1]) ** 2)
    allowed = np.ones(de.size, dtype=bool) if exclude is None else ~np.isin(s.labels, exclude)
    if not allowed.any():
        raise ValueError("no slices left to interpolate from")
    reach = radius + float(np.sqrt(de[allowed].min()))   # about the nearest measured pair (device mode)
    cand = allowed & (de <= reach * reach + 1e-12)
    if cand.sum() > MAX_SLICES:  # dense plans: the nearest slices in elevation only
        ranked = np.flatnonzero(cand)[np.lexsort((s.labels[cand], de[cand]))]
        cand = np.zeros(de.size, dtype=bool)
        cand[ranked[:MAX_SLICES]] = True
    n_rigid = len(s.rigid)
    rigid_rows = np.flatnonzero(cand[:n_rigid])
    general_rows = np.flatnonzero(cand[n_rigid:])
    rigid = _rigid_scores_turned(p, s, rigid_rows, sig, wi_p, wv_p, turned) if rigid_rows.size else None
    general = _GeneralScores(p, s, general_rows, sig) if general_rows.size else None
    labels = s.labels[np.concatenate([rigid_rows, n_rigid + general_rows])]
    search = (p, s, sig, rigid_rows, general_rows, rigid, general, labels, int(neighbours), along)
    n_p, k = wi_p.shape[0], int(min(max(neighbours, 1), labels.size))
    idx, w = np.empty((n_p, 2 * k), dtype=np.intp), np.empty((n_p, 2 * k))
    for lo in range(0, n_p, CHUNK):
        _nearest_chunk(search, lo, min(n_p, lo + CHUNK), None if exclude_points is None else exclude_points[lo:lo + CHUNK],
                       (idx, w))
    return idx, w


CHUNK = 4096  # points whose slices are chosen together
RANK_BITS = 6  # slices per point below 2 ** RANK_BITS: the integer keys of :func:`_k_nearest`
KEY_LIMIT = 1e6  # D² below this: its key rint(D² · 10⁹) sorts as np.round(D², 9) (distinct floats)


def _k_nearest(d2, labels, k):
    """(n, k) rows of the k least D² of each column of ``d2`` (S, n) (S slices, n points) in
    order, ties (symmetric configurations) to the lower slice label, D² compared rounded to 9
    decimals whatever the rounding before, so every numpy gives the same rows.

    As integer keys rint(D² · 10⁹) · 2^RANK_BITS + the slice's rank by label (np.round(x, 9) is
    rint(x · 10⁹) / 10⁹: the same order, the same ties), each of the k minima one elementwise
    minimum over the S rows (a row-wise argmin of a few dozen values costs numpy a call a row)."""
    by_label = np.argsort(labels, kind="stable")
    width, n = d2.shape
    most = d2.max(initial=-np.inf)   # (NaN: the plain way; inf: excluded slices, look further)
    excluded = most == np.inf
    if excluded:
        most = np.max(d2, initial=-np.inf, where=d2 < np.inf)
    if width > 1 << RANK_BITS or not most < KEY_LIMIT:
        rounded = np.round(np.take(d2, by_label, axis=0).T, 9)   # (the plain way: a stable sort's first k)
        chosen = np.empty((n, k), dtype=np.intp)
        rows = np.arange(n)
        for slot in range(k):
            best = rounded.argmin(axis=1)
            chosen[:, slot] = best
            rounded[rows, best] = np.inf
        return np.take(by_label, chosen)
    big = 2 * KEY_LIMIT * 1e9   # excluded slices (D² = inf): after every other
    keys = d2 * 1e9
    if excluded:
        np.minimum(keys, big, out=keys)
    keys = np.rint(keys, out=keys).astype(np.int64)
    keys <<= RANK_BITS
    rank = np.empty(width, dtype=np.int64)
    rank[by_label] = np.arange(width)
    keys += rank[:, None]
    chosen = np.empty((k, n), dtype=np.intp)
    cols = np.arange(n)
    for slot in range(k):   # a chosen slice then counts as excluded (as the plain way's inf)
        least = keys.min(axis=0) & ((1 << RANK_BITS) - 1)
        row = np.take(by_label, least)
        chosen[slot] = row
        keys.ravel()[row * n + cols] = (int(big) << RANK_BITS) + least
    return np.ascontiguousarray(chosen.T)


def _nearest_chunk(search, lo, hi, exclude_points, out):
    """:func:`nearest` for the points lo..hi of its call, into its ``out`` (idx, w) rows lo..hi."""
    p, s, sig, rigid_rows, general_rows, rigid, general, labels, neighbours, along = search
    n_p = hi - lo
    d2 = np.empty((rigid_rows.size + general_rows.size, n_p))   # (slice, point)
    if rigid is not None:
        d2[:rigid_rows.size] = rigid[0].T[:, lo:hi]
    if general is not None:
        d2[rigid_rows.size:], general_swapped = general.minima(lo, hi)
    if exclude_points is not None:
        d2[labels[:, None] == exclude_points[None, :]] = np.inf
    k = int(min(max(neighbours, 1), d2.shape[0]))
    chosen = _k_nearest(d2, labels, k)
    general_chosen = chosen >= rigid_rows.size
    # the chosen samples, their order and, along the slice, the second sample on the side of the
    # continuous minimum and its share
    near, other = np.empty(chosen.shape, dtype=np.intp), np.empty(chosen.shape, dtype=np.intp)
    order, share = np.empty(chosen.shape, dtype=bool), np.zeros(chosen.shape)
    # (entries by their flat place in the (points, k) arrays: 1-D gathers and scatters)
    if general_chosen.any():
        flat = np.flatnonzero(general_chosen)
        pts = flat // k
        cols = np.take(chosen, flat) - rigid_rows.size
        swapped = np.take(general_swapped, cols * n_p + pts)   # (minima's (G, points) array)
        order.ravel()[flat] = swapped
        by_slice, scores = general.scores(lo + pts, cols, swapped)
        flat = np.take(flat, by_slice)
        for a, x in zip((near, other, share), _general_samples(s, general_rows, scores, np.take(cols, by_slice))):
            a.ravel()[flat] = x
    if rigid is not None and not general_chosen.all():
        flat = np.flatnonzero(~general_chosen)
        col = np.take(chosen, flat)
        j = np.take(rigid_rows, col)
        sample, swapped, off, pos = rigid[1](lo + flat // k, col)
        near.ravel()[flat], order.ravel()[flat] = sample, swapped
        n = np.take(s.r_count, j)
        ahead = off >= 0
        step_to = (pos + np.where(ahead, 1, -1)) % n
        row = j * s.r_pad.shape[1]
        gap = np.take(s.r_gap, (row + pos) * 2 + ahead)
        f = np.where(gap > 0, np.abs(off) / np.where(gap > 0, gap, 1.0), 0.0)
        other.ravel()[flat] = np.take(s.r_pad, row + step_to)
        share.ravel()[flat] = np.where(n > 1, np.clip(f, 0.0, 1.0), 0.0)
    h_p, wi_p, wv_p, g_p, e_p = p
    dk = exact_d2((h_p[lo:hi], wi_p[lo:hi], wv_p[lo:hi], g_p[lo:hi], e_p), s, near, order, sig)
    if along:
        share = np.where((share < SNAP) | (dk < EXACT), 0.0, share)   # a sample itself reads only itself
    else:
        share[:] = 0.0
    w = 1.0 / np.maximum(dk, EXACT)
    w /= w.sum(axis=1, keepdims=True)
    # a grid point that is a sample reads it alone; the order it was measured in wins
    hit = dk < EXACT
    rows = np.flatnonzero(hit.any(axis=1))
    if rows.size:
        prefer = np.where(hit[rows] & ~order[rows] & (share[rows] == 0), 3,
                          np.where(hit[rows] & (share[rows] == 0), 2, np.where(hit[rows], 1, 0))).argmax(axis=1)
        first = lambda a: a[rows, prefer]
        near[rows, 0], other[rows, 0], share[rows, 0] = first(near), first(other), first(share)
        w[rows] = 0.0
        w[rows, 0] = 1.0
    idx, weights = out
    idx[lo:hi, :k], idx[lo:hi, k:] = near, other
    np.multiply(w, 1.0 - share, out=weights[lo:hi, :k])
    np.multiply(w, share, out=weights[lo:hi, k:])
