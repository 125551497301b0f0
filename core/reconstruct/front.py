"""A subspace read as a lobe from the slices that sweep its half vector, times the factor its
diagonal slice measures (issue 12; first for the front view θi = θv, φi = φv).

With the light beside the camera every pixel asks for θi = θv, φi = φv (ωh = ωi = ωv, θd = 0);
with α = β = 180° those configurations are measured only where the diagonal slice crosses
φi = φv.  The half-vector premise, B ≈ lobe(ωh) · F(θi, θv, θd), splits a point P of a subspace
(θi, θv) in two readings:

* the lobe L(P), read along one slice where light and view turn together (at its point of least
  D², :mod:`.neighbours`): along such a slice ωh sweeps every azimuth at one elevation.  Of the
  other subspaces' slices at the swept elevation nearest P's (below and above it, linear in
  the elevation between the two: ``front_tilt_interpolate``), the one nearest in (θi, θv) and
  θd (scale ``front_sigma_d``) — e.g. the axial slice of (0, 2θ) for the front view of (θ, θ);
* the factor F: at fixed elevations θd and the half-vector elevation depend on φi − φv only;
  the diagonal slice has two points D1, D2 with P's φi − φv (P turned about the normal, the
  isotropic rule's points) where the factor is *measured*: r_k = B(D_k)/L(D_k) (floored at
  RATIO_FLOOR of the channel peak, clipped to [1/RATIO_LIMIT, RATIO_LIMIT]; ``front_ratio`` = 2:
  the difference B(D_k) − L(D_k) instead).  P reads L(P) · r, r blended between D1 and D2 by the
  half-vector azimuth, (1 ± cos(φ − φD1))/2.

For B = lobe(ωh) · F(θi, θv, θd) at a swept elevation the rule is exact (tests/test_halfvector.py).
It reads |φi − φv| ≤ ``front_ratio_band`` of every measured subspace with θi, θv > 0, a
diagonal slice, blended into the half-vector rows over the band's last ``front_ratio_taper``
degrees (the rows read the axial samples next to them better) and as near a third slice family
(e.g. a measured retro slice φi = φv).  Evidence (``front_evidence`` = 2): where a subspace's
axial slice, left out, is predicted by the rule with squared error e and by the half-vector rows
with e', the two are blended there with the rule's share e'/(e + e') (two predictions weighted
by the inverse of their measured errors; 1: the rows wherever e > e', the former hard test;
chosen on the tuning set, docs/accuracy.md), a share within ``front_evidence_snap`` of 1 or 0
read as the rule or the rows alone (no blend, no rows read where the rule replaces them whole); above
every swept elevation, where the rule carries the lobe upwards and θi = θv has no evidence of its own
at α = 180°, ``front_evidence_neighbours`` weighs it by tested subspaces' evidence (``front_lift_ramp``,
``front_lift_contrast``: only there, where the lobe carried departs from the crossings'; off by default,
docs/halfvector-variants.txt "Neighbours' evidence").  For
θi = θv every reading is averaged with the mirror point's, so the table stays reciprocal;
measured grid points keep their sample.  The ratio makes the rule data-dependent
(homogeneous of degree 1), so it is applied in ``apply``; everything else is prepared: the
readings depend on φi − φv and turn with the point (D² is invariant under turns about the
normal), so one point per φi − φv and subspace is read and the others take its rows turned
(:class:`Readings`, :class:`Stack`: a few gathers per apply for all subspaces; streamed
subspace by subspace where the rows are not kept).
"""

import numpy as np

from ..brdf import to_cartesian
from . import neighbours
from .geometry import TWO_PI, wrap
from .operator import rows_into, sample_hits

RATIO_FLOOR = 1e-3   # of the largest sample per channel, added to both sides of a ratio
RATIO_LIMIT = 8.0    # the factor is kept within [1/limit, limit]
RETRO_BAND = np.radians(30.0)   # front_evidence ≥ 3: the diagonal samples with |φi − φv| ≤ this


def ratio_floor(samples, samples_t=None):
    """RATIO_FLOOR of the largest |sample| per channel of (N, C) samples (reduced along the
    contiguous axis of their channel-major copy ``samples_t``, made if not given: several times
    faster than along N with C = 3)."""
    return RATIO_FLOOR * np.abs(np.ascontiguousarray(samples.T) if samples_t is None else samples_t).max(axis=1)


def rigid_tilts(slices):
    """Half-vector elevation of every slice where light and view turn together (constant along
    it): the elevations at which the lobe is read along the whole azimuth."""
    return np.array([np.arccos(np.clip(slices.h[m[0], 2], -1.0, 1.0)) for m in slices.rigid])


def _share(beta, phi_i, phi_v):
    """Share of D1 in the factor of P, (1 + cos(φh(P) − φh(D1)))/2 (φh the half-vector azimuth,
    both elevations > 0), D1 the diagonal point with P's φi − φv."""
    d_v = (TWO_PI + beta - np.round(wrap(phi_i - phi_v), 9)) / 2
    mean = lambda x, y: y + wrap(x - y) / 2
    return 0.5 * (1.0 + np.cos(mean(phi_i, phi_v) - mean(TWO_PI - d_v + beta, d_v)))


def turns(slices, phi):
    """(slice, position, count, samples per grid step) of every sample of the rigid slices
    (slice −1 elsewhere), or None unless the grid's azimuths ``phi`` (degrees) are uniform and
    each rigid slice has one sample or uniform samples, a whole number per grid step: then a
    configuration turned by a grid step has its nearest samples on each rigid slice moved by that
    number (D² is invariant under turns about the normal)."""
    n_p = phi.size
    if n_p < 2 or np.max(np.abs(np.diff(phi) - 360.0 / n_p)) > 1e-9 or abs(phi[-1] - phi[0] + 360.0 / n_p - 360.0) > 1e-9:
        return None
    n = slices.r_count if slices.rigid else np.zeros(0, dtype=np.intp)
    if np.any((n > 1) & (~slices.r_uniform_arr | (n % n_p != 0))):
        return None
    line, pos = np.full(slices.wi.shape[0], -1), np.zeros(slices.wi.shape[0], dtype=np.intp)
    for j, members in enumerate(slices.r_members):
        line[members], pos[members] = j, np.arange(members.size)
    return line, pos, n, np.where(n > 1, n // n_p, 0)


def _rule_share(e, e_own):
    """The rule's share e'/(e + e') by its and the rows' left-out squared errors (the two predictions
    weighted by the inverse of their errors; 1 where both are 0)."""
    return e_own / (e + e_own) if e + e_own > 0 else 1.0

class Readings:
    """The rule's readings of a set of points by class: a class is one configuration (its base
    point) and its turns about the normal by 0, 1, …, ``steps`` − 1 grid steps (:func:`turns`;
    one step: the point itself).

    ``lobe`` (idx, w) (n, E): the lobe rows at the base points (sample numbers of rigid slices,
    turned with the class); ``at_d``: per diagonal point D1, D2 of the base (P turned about the
    normal onto the diagonal slice, the same for every turn of it) (lobe idx, lobe w, measured
    idx, measured w); ``share`` (n, steps): the share of D1 at each point; ``points`` (n, steps):
    the point (local grid number, or the number of an evidence sample), −1 for none; ``mix``
    (n, steps): the rule's share against the half-vector rows.  With ``reads`` (classes,) the
    classes are more than the n read: class c takes the values of read class ``reads[c]``
    (``points`` and ``mix`` are then per class; e.g. θi = θv, where the class of −u is the mirror
    of u's and has its values)."""

    def __init__(self, lobe, at_d, share, points, mix, reads=None):
        self.lobe, self.at_d, self.share, self.points, self.mix = lobe, at_d, share, points, mix
        self.reads = np.arange(points.shape[0]) if reads is None else reads


class Stack:
    """The readings of several subspaces (same steps) applied together: per apply one gather of
    the turned rigid samples (steps > 1), one of the lobe rows (grouped by their number of
    entries), one of the D rows, and the factor blended in place."""

    def __init__(self, parts, turned):
        keys = [key for key, r in parts]
        self.keys = keys
        # per class (the parts' classes one after another): its subspace, points, mix and its first
        # row of :meth:`values`; per class read (sorted by their count of lobe entries: runs of one
        # width): its share
        self.key_of = np.concatenate([np.full(r.points.shape[0], k) for k, (_, r) in enumerate(parts)])
        cat = lambda get: np.concatenate([get(r) for _, r in parts])
        self.points, self.mix = cat(lambda r: r.points), cat(lambda r: r.mix)
        idx, w, nnz = _nonzero_first(*padded_rows([r.lobe for _, r in parts]))
        order = np.argsort(nnz, kind="stable")
        idx, w, nnz = idx[order], w[order], nnz[order]
        self.share = cat(lambda r: r.share)[order]
        self.steps = self.share.shape[1]
        rank = np.argsort(order)
        offsets = np.cumsum([0] + [r.share.shape[0] for _, r in parts])
        self.row_of = rank[np.concatenate([r.reads + start for (_, r), start in zip(parts, offsets)])] * self.steps
        # the D rows, one set: lobe at D1, at D2, measured at D1, at D2
        d_idx, d_w = padded_rows([r.at_d[k][j:j + 2] for j in (0, 2) for k in (0, 1) for _, r in parts])
        n = order.size
        perm = np.concatenate([order + k * n for k in range(4)])
        d_idx, d_w, d_nnz = _nonzero_first(d_idx[perm], d_w[perm])
        # read channel-major by width (3 values a row: an einsum a width beats batched products),
        # then put back in order (D1, D2 lobe, D1, D2 measured)
        d_order = np.argsort(d_nnz, kind="stable")
        self.at_d = [(c0, c1, idx, w[:, 0]) for c0, c1, idx, w in
                     _width_groups(d_idx[d_order], d_w[d_order], d_nnz[d_order])]
        self.d_back = np.argsort(d_order)
        self.windows = None
        if self.steps > 1:   # the rows read the turned samples: one row of them per sample used
            used, idx = np.unique(idx, return_inverse=True)
            idx = idx.reshape(w.shape)
            self.windows = turned(used, np.arange(self.steps))
        self.empty = np.flatnonzero(nnz == 0)   # (no lobe rows: none, as every class has a source)
        self.groups = _width_groups(idx, w, nnz)
        # [share, 1] per point: the factor share · (r1 − r2) + r2 as one batched product
        self.share2 = np.ascontiguousarray(np.stack([self.share, np.ones_like(self.share)], axis=2))

    def values(self, samples, mode, floor, out=None, contrast=None, samples_t=None):
        """(n, steps, C) values: L(P) · (r2 + s · (r1 − r2)), r_k = (B(D_k) + floor)/(L(D_k) + floor)
        clipped (1: ratio), or L(P) + (B − L)(D2) + s · ((B − L)(D1) − (B − L)(D2)) (2: difference).
        ``contrast`` (n · steps,): filled with |ln(ΣL(P)/Σ(s · L(D1) + (1 − s) · L(D2)))| (channels summed,
        floored), how far the lobe carried to P departs from where its factor was measured.
        ``samples_t``: the samples' channel-major (C, N) copy, if at hand."""
        n, n_c = self.share.shape[0], samples.shape[1]
        x = samples if self.windows is None else samples.take(self.windows, axis=0).reshape(-1, self.steps * n_c)
        lobe = np.zeros((n, 1, self.steps * n_c)) if out is None else out.reshape(n, 1, self.steps * n_c)
        if out is not None and self.empty.size:
            lobe[self.empty] = 0.0
        for c0, c1, idx, w in self.groups:
            apply_rows(x, idx, w, lobe[c0:c1])
        lobe = lobe.reshape(n, self.steps, n_c)
        samples_t = np.ascontiguousarray(samples.T) if samples_t is None else samples_t
        d = np.zeros((n_c, self.d_back.size))   # channel-major: long inner loops
        for c0, c1, idx, w in self.at_d:
            np.einsum("pk,cpk->cp", w, samples_t.take(idx, axis=1), out=d[:, c0:c1])
        d = d.take(self.d_back, axis=1).reshape(n_c, 2, 2, n)
        if mode == 1:
            d += floor[:, None, None, None]
            r = np.divide(d[:, 1], d[:, 0], out=d[:, 1])
            np.minimum(np.maximum(r, 1.0 / RATIO_LIMIT, out=r), RATIO_LIMIT, out=r)   # (np.clip's, in place)
        else:
            r = d[:, 1] - d[:, 0]
        if contrast is not None:
            at_d = d[:, 0].sum(axis=0) + (0.0 if mode == 1 else floor.sum())   # (2, n): ΣL(D1), ΣL(D2), floored
            near = self.share * at_d[0][:, None] + (1.0 - self.share) * at_d[1][:, None]
            contrast[:] = np.abs(np.log(np.maximum(lobe.sum(axis=2) + floor.sum(), 1e-300)
                                        / np.maximum(near, 1e-300))).ravel()
        # (n, 2, C) contiguous: [r1 − r2, r2] per class for one batched product with [share, 1]
        factor = np.matmul(self.share2, np.ascontiguousarray(np.stack([r[:, 0] - r[:, 1], r[:, 1]]).transpose(2, 0, 1)))
        return np.multiply(lobe, factor, out=lobe) if mode == 1 else np.add(lobe, factor, out=lobe)


def _nonzero_first(idx, w):
    """Rows (n, K) with their nonzero entries first, and their counts."""
    first = np.argsort(w == 0, axis=1, kind="stable")
    idx, w = np.take_along_axis(idx, first, 1), np.take_along_axis(w, first, 1)
    return idx, w, np.count_nonzero(w, axis=1)


def _width_groups(idx, w, nnz):
    """[(first, last, idx, w (n, 1, k))] of rows (n, K) whose entries are nonzero first, in contiguous
    runs of equal count k (``nnz``; rows with none are left out): each run gathered at its width."""
    bounds = np.flatnonzero(np.diff(np.concatenate([[-1], nnz, [-1]])))
    return [(c0, c1, np.ascontiguousarray(idx[c0:c1, :nnz[c0]]), np.ascontiguousarray(w[c0:c1, None, :nnz[c0]]))
            for c0, c1 in zip(bounds[:-1], bounds[1:]) if nnz[c0] > 0]


def padded_rows(rows):
    """(idx, w) of several row sets one after another, padded with zero weights to the widest."""
    width = max(i.shape[1] for i, _ in rows)
    n = sum(i.shape[0] for i, _ in rows)
    idx, w = np.zeros((n, width), dtype=np.intp), np.zeros((n, width))
    start = 0
    for i, ww in rows:
        idx[start:start + i.shape[0], :i.shape[1]] = i
        w[start:start + i.shape[0], :ww.shape[1]] = ww
        start += i.shape[0]
    return idx, w


def apply_rows(x, idx, w, out):
    """out (n, 1, width) = Σ_k w[r, 0, k] · x[idx[r, k]] over the rows of ``x`` (·, width), in
    chunks of about 64 K values (:func:`.operator.rows_into`)."""
    if idx.shape[0]:
        chunk = max(64, (1 << 16) // (idx.shape[1] * x.shape[1]))
        rows_into(out, x, idx, w, np.empty(min(chunk, idx.shape[0]) * idx.shape[1] * x.shape[1]), chunk)
    return out


class FrontRule:
    """Per subspace (a, b), a ≤ b: the band's points, read by class (:class:`Readings`), and the
    same readings at the samples of its axial slice with the half-vector rows predicting them
    without it, the evidence (``front_evidence``)."""

    def __init__(self, op, params, rows_from, keep=True):
        self.mode = int(params["front_ratio"])
        self.evidence_mode = int(params["front_evidence"])
        self.snap = float(params.get("front_evidence_snap", 0.0))
        self.neighbours = int(params.get("front_evidence_neighbours", 0))
        self._todo, self._kept, self._evidence_stack, self._selections, self._shares = {}, None, None, {}, {}
        self._class_cache, self._plan_cache = {}, {}
        self._evidence_rows, self._evidence_segments, self.n_taper, self._retro = None, None, 0, None
        self._guard = {}
        if self.mode not in (1, 2):
            return
        self._op, self._rows_from = op, rows_from
        self._reach = np.radians(float(params["front_ratio_reach"]))
        self._shepard = (params["sigma_h"], params["sigma_e"], params["sigma_w"], params["front_sigma_d"])
        self._sigma = (float(params["sigma_e"]), float(params["front_sigma_d"]))
        self._ramp = np.radians(float(params.get("front_lift_ramp", 0.0)))
        self._contrast = float(params.get("front_lift_contrast", 0.0))
        self.interpolate = bool(params["front_tilt_interpolate"])
        slices = op._slices
        self._tilt = rigid_tilts(slices)
        self._turn = turns(slices, np.asarray(op.grid.phi, dtype=np.float64))
        self._theta_d = np.array([slices.g[m[0]] for m in slices.rigid])   # constant along a rigid slice
        band = np.radians(float(params["front_ratio_band"]))
        taper = np.radians(float(params["front_ratio_taper"]))
        az, t = op._az, op._t
        kept, evidence, retro = [], [], []
        room_axial = band - np.abs(wrap(az.phi_i - az.phi_v))   # (the same in every subspace)
        for a, b, _ in op.blocks:
            g = op._geoms.get((a, b))
            if g is None or t[a] == 0.0 or t[b] == 0.0 or g.diagonal is None or not self._tilt.size:
                continue
            # the distance to the measured slices the rows read better nearby: the axial slice
            # (|φi − φv| up to the band) and any third family (e.g. the retro slice φi = φv)
            room = room_axial
            for line in g.extra:
                room = np.minimum(room, np.abs(wrap(az.phi_i - line.phi_i(az.phi_v))))
            inside = room >= -1e-9
            key = g.key(False)   # (the grid points that are samples depend on the slices' azimuths only)
            if key not in op._hits:
                op._hits[key] = sample_hits(g, az)
            for rows, _ in op._hits[key]:   # measured grid points keep their sample
                inside[rows] = False
            where = np.flatnonzero(inside)
            mix = np.clip(room / taper, 0.0, 1.0) if taper > 0 else np.ones(room.size)
            self._todo[(a, b)] = (g, where, mix)
            if self.neighbours and (a == b or self.neighbours >= 2) and self._ramp > 0:
                self._guard[(a, b)] = self.lift_ramp(t[a], t[b])
            if keep:
                kept.append(((a, b), self._block_readings(a, b)))
            if self.evidence_mode in (1, 2, 3, 4) and g.axial is not None:
                evidence.append(((a, b), self._evidence(g, a, b, params)))
            if self.evidence_mode in (3, 4):
                retro.append(((a, b), self._retro_evidence(g, a, b, params)))
        found = self._run([gen for _, gen in kept + evidence + retro])   # every lobe reading in one call
        kept, evidence, retro = ([(key, r) for (key, _), r in zip(part, found[start:]) if r is not None]
                                 for part, start in ((kept, 0), (evidence, len(kept)),
                                                     (retro, len(kept) + len(evidence))))
        if retro:
            self._retro_setup(retro)
        # the evidence's readings ride with the kept ones where both are read by the same turns
        together = bool(kept) and all(r.share.shape[1] == kept[0][1].share.shape[1] for _, (r, _, _, _) in evidence)
        if kept:
            self._kept = stack = Stack(kept + [(("evidence", key), r) for key, (r, _, _, _) in evidence if together],
                                       self._turned)
            n_t, n_p = t.size, op.grid.phi.size
            grid = np.array([key[0] != "evidence" for key in stack.keys])[stack.key_of]
            a, b = (np.array([key[k] if key[0] != "evidence" else 0 for key in stack.keys])[stack.key_of]
                    for k in (0, 1))
            cls, step = np.nonzero((stack.points >= 0) & grid[:, None])
            i, j = np.divmod(stack.points[cls, step], n_p)
            a, b = a[cls], b[cls]
            # per point read: its value, subspace, local number, share, place in the table and its
            # mirror's (itself where θi = θv: the mirror point has its own reading)
            guard = np.zeros(cls.size)   # front_lift_ramp's reach at each point read (0: none)
            for k, key in enumerate(stack.keys):
                if key in self._guard:
                    mine = stack.key_of[cls] == k
                    guard[mine] = self._guard[key][stack.points[cls[mine], step[mine]]]
            self._entries = (stack.row_of[cls] + step, stack.key_of[cls], stack.points[cls, step],
                             stack.mix[cls, step], ((a * n_p + i) * n_t + b) * n_p + j,
                             np.where(a == b, ((a * n_p + i) * n_t + b) * n_p + j, ((b * n_p + j) * n_t + a) * n_p + i),
                             guard)
            # the points blended with the rows: the taper's, and with weighted evidence any of them
            blended = self._entries[3] < 1.0 if self.evidence_mode not in (2, 3, 4) else self._entries[3] >= 0.0
            blended |= guard > 0
            self.n_taper = int(np.count_nonzero(blended))
        if evidence:   # per sample predicted: its reading's row, the sample, its subspace; the rows' rows
            stack = self._kept if together else Stack([(key, r) for key, (r, _, _, _) in evidence], self._turned)
            self._evidence_keys = [key for key, _ in evidence]
            number = {("evidence", key) if together else key: k for k, key in enumerate(self._evidence_keys)}
            slot = np.array([number.get(key, -1) for key in stack.keys])   # evidence subspace of each stack key
            cls, step = np.nonzero((stack.points >= 0) & (slot[stack.key_of] >= 0)[:, None])
            key_of = np.concatenate([np.full(truth.size, k) for k, (_, (_, truth, _, _)) in enumerate(evidence)])
            idx, w = padded_rows([own for _, (_, _, own, _) in evidence])
            self._evidence_stack = None if together else stack
            segments = [segment for _, (_, _, _, segment) in evidence]   # the rows' errors known from the choice
            self._evidence_segments = None if None in segments else np.array(segments)
            self._evidence_rows = ((stack.row_of[cls] + step, stack.points[cls, step], slot[stack.key_of[cls]]),
                                   (idx, w[:, None, :], np.concatenate([truth for _, (_, truth, _, _) in evidence]), key_of))

    def lift_ramp(self, theta_i, theta_v):
        """Per grid point of a subspace (φi, φv order) how far the rule carries the lobe above the
        highest swept elevation (``front_lift_ramp`` = G): min(1, gap/G), gap the point's half-vector
        elevation above it; the neighbours' weight (``front_evidence_neighbours``) scales the rule's
        share there by 1 − (1 − w) · this."""
        az = self._op._az
        h = to_cartesian(theta_i, az.phi_i) + to_cartesian(theta_v, az.phi_v)
        gap = np.arctan2(np.hypot(h[:, 0], h[:, 1]), h[:, 2]) - self._tilt.max()
        return np.clip(gap / self._ramp, 0.0, 1.0)

    def _run(self, generators):
        """The return values of generators of :meth:`_classes`'s requests, each kind of request
        (the sources of the points, their lobe readings by :func:`.neighbours.rigid_nearest`)
        answered for all of them at once."""
        out, pending = [None] * len(generators), [(k, gen, None) for k, gen in enumerate(generators)]
        while pending:
            waiting = []
            for k, gen, answer in pending:
                try:
                    waiting.append((k, gen, gen.send(answer)))
                except StopIteration as stop:
                    out[k] = stop.value
            pending = []
            for kind in dict.fromkeys(request[0] for _, _, request in waiting):
                asking = [(k, gen, request) for k, gen, (of, request) in waiting if of == kind]
                pending += [(k, gen, answer) for (k, gen, _), answer in
                            zip(asking, self._answer(kind, [request for _, _, request in asking]))]
        return out

    def _answer(self, kind, requests):
        """Answers to requests of one kind, computed together and split back."""
        sizes = np.cumsum([0] + [request[0].shape[0] for request in requests])
        cat = lambda j: np.concatenate([request[j] for request in requests])
        if kind == "sources":
            result = self._sources(*(cat(j) for j in range(5)))
        else:
            result = neighbours.rigid_nearest(cat(0), cat(1), self._op._slices, cat(2), *self._shepard)
        return [tuple(x[c0:c1] for x in result) for c0, c1 in zip(sizes[:-1], sizes[1:])]

    def _block_readings(self, a, b):
        """The :class:`Readings` of the band of the subspace (a, b) (kept, or built in turn when
        streamed), or None.

        The readings of a point turned about the normal are those of its configuration turned
        (D², the sources and the diagonal points depend on φi − φv only): where the grid and the
        rigid slices allow it (:func:`turns`) one point per φi − φv is read and the others take its
        rows with the slice samples moved by the turn."""
        g, where, mix = self._todo[(a, b)]
        if not where.size:
            return None
        az = self._op._az
        key = (g.key(False), a == b)   # (what the band, its classes and mix depend on)
        if key not in self._class_cache:
            self._class_cache[key] = self._band_classes(g, a == b, where, mix)
        base, reads, points, own, mix_p, share = self._class_cache[key]
        usable, lobe, at_d = yield from self._classes(g, a, b, az.phi_i[base[own]], az.phi_v[base[own]])
        if not usable.any():
            return None
        number = np.full(reads.size, -1)
        number[own[usable]] = np.arange(np.count_nonzero(usable))
        keep = number[reads] >= 0     # the classes whose read class is usable
        return Readings(lobe, at_d, share[usable], points[keep], mix_p[keep], number[reads[keep]])

    def _band_classes(self, g, mirror, where, mix):
        """(base, reads, points, own, mix, share) of :meth:`_block_readings` for the band points
        ``where`` of a subspace (``mirror``: θi = θv): the same for every subspace with the same
        band (cached per geometry key)."""
        az, n_p = self._op._az, self._op.grid.phi.size
        if self._turn is None:
            base, points = where, where[:, None]
            turned, reads = points, np.arange(where.size)
        else:
            i, j = np.divmod(where, n_p)
            u, first = np.unique((i - j) % n_p, return_index=True)
            base, reads = where[first], np.arange(u.size)
            if mirror:   # the class of −u is the mirror of u's (its base the mirror of u's base): the
                # mirror points have the same rows (the readings average both orders), so its values
                slot = np.full(n_p, -1)
                slot[u] = np.arange(u.size)
                twin = slot[(-u) % n_p]
                swap = (twin >= 0) & (u > (-u) % n_p)
                base[swap] = (base[twin[swap]] % n_p) * n_p + base[twin[swap]] // n_p
                reads[swap] = twin[swap]
            k = np.arange(n_p)
            bi, bj = np.divmod(base, n_p)
            turned = ((bi[:, None] + k) % n_p) * n_p + (bj[:, None] + k) % n_p
            inside = np.zeros(n_p * n_p, dtype=bool)
            inside[where] = True
            points = np.where(inside[turned], turned, -1)
        own = np.flatnonzero(reads == np.arange(reads.size))
        if g.beta not in self._shares:   # (the share of every grid point, the same in every subspace)
            self._shares[g.beta] = _share(g.beta, az.phi_i, az.phi_v)
        return (base, reads, points, own, np.where(points >= 0, mix[np.maximum(points, 0)], 0.0),
                self._shares[g.beta][turned[own]])

    def _turned(self, idx, steps):
        """(U, S): sample numbers ``idx`` (U,) of rigid slices turned by each of ``steps`` (S,) grid
        azimuth steps (identity without :func:`turns`)."""
        if self._turn is None or not steps.any():
            return np.repeat(idx[:, None], steps.size, axis=1)
        line, pos, n, ratio = self._turn
        j = np.take(line, idx)[:, None]   # (per sample once, then one flat np.take of the turns)
        pad = self._op._slices.r_pad
        moved = (np.take(pos, idx)[:, None] + steps[None, :] * np.take(ratio, j)) % np.take(n, j)
        return np.take(pad, j * pad.shape[1] + moved)

    def _evidence(self, g, a, b, params):
        """The axial slice predicted without it by this rule and by the half-vector rows:
        (readings, the samples, the rows' idx and w, their segment of the rows' own
        leave-one-slice-out errors or None), or None."""
        op, t = self._op, self._op._t
        from .halfvector import shepard_parameters   # noqa: E402 (halfvector imports this module)
        phi_v = g.axial.phi_v
        phi_i = g.axial_phi_i(phi_v)
        truth = g.sample_index[g.axial.index]
        if np.ptp(op._slices.h[truth, 2]) < 1e-9 and op._slices.h[truth[0], 2] > 1 - 1e-9:
            return None   # ωh = normal along the whole slice (θi = θv, α = 180°): no evidence
        label = op._group[truth[0]]
        known = op._loo_axial.get((a, b))   # the rows' own leave-one-slice-out search, if it ran
        segment = None
        if known is not None and np.array_equal(known[0], truth):
            own, segment = known[1], known[2]
        else:
            own = self._rows_from(op._slices, to_cartesian(t[a], phi_i), to_cartesian(t[b], phi_v),
                                  shepard_parameters(params), exclude=[label], **op._options)
        n_p = op.grid.phi.size
        steps = np.mod(phi_v - phi_v[0], TWO_PI) * (n_p / TWO_PI)
        k = np.rint(steps).astype(np.intp) % n_p
        if self._turn is not None and np.max(np.abs(steps - np.rint(steps))) < 1e-6 and np.unique(k).size == k.size:
            # the samples are turns of the first by whole grid steps (one φi − φv): one class
            points = np.full((1, n_p), -1)
            points[0, k] = truth
            turn = np.arange(n_p) * (TWO_PI / n_p)
            share = _share(g.beta, phi_i[0] + turn, phi_v[0] + turn)[None, :]
            phi_i, phi_v = phi_i[:1], phi_v[:1]
        else:
            points, share = truth[:, None], _share(g.beta, phi_i, phi_v)[:, None]
        usable, lobe, at_d = yield from self._classes(g, a, b, phi_i, phi_v)
        if not usable.all():
            return None
        return Readings(lobe, at_d, share, points, (points >= 0).astype(float)), truth, own, segment

    def _own(self, g):
        """Which rigid slices are the subspace's own (not read as sources)."""
        op = self._op
        return np.isin(op._slices.labels[:len(op._slices.rigid)],
                       [op._group[g.sample_index[line.samples.index[0]]] for line in g.slices])

    def _sources(self, theta_i, theta_v, phi_i, phi_v, own):
        """(sources, weights) (P, S): per point (elevations, azimuths (P,), its subspace's own rigid
        slices (P, R)) the rigid slices the lobe is read from and their shares (−1, 0 for none)."""
        slices = self._op._slices
        n_rigid = len(slices.rigid)
        wi, wv = to_cartesian(theta_i, phi_i), to_cartesian(theta_v, phi_v)
        h = wi + wv
        p_tilt = np.arctan2(np.hypot(h[:, 0], h[:, 1]), h[:, 2])
        p_d = np.arccos(np.clip((wi * h).sum(-1) / np.linalg.norm(h, axis=-1), -1.0, 1.0))
        ti, tv, a, b = slices.slice_ti[None, :n_rigid], slices.slice_tv[None, :n_rigid], theta_i[:, None], theta_v[:, None]
        de = np.minimum((ti - a) ** 2 + (tv - b) ** 2, (tv - a) ** 2 + (ti - b) ** 2)
        score = de / self._sigma[0] ** 2 + (self._theta_d[None, :] - p_d[:, None]) ** 2 / self._sigma[1] ** 2
        diff = self._tilt[None, :] - p_tilt[:, None]
        # per point and side (swept elevation below, above) the one slice at the nearest swept
        # elevation (own slices aside) nearest in (θi, θv) and θd: the same for P and its
        # diagonal points D1, D2, which share φi − φv
        picks = []
        for side in ((diff <= 1e-9), (diff >= -1e-9)) if self.interpolate else (np.ones(diff.shape, bool),):
            gap = np.where(side & ~own, np.abs(diff), np.inf)
            level = gap.min(axis=1)
            masked = np.where(gap <= level[:, None] + 1e-6, score, np.inf)
            src = masked.argmin(axis=1)
            ok = np.isfinite(masked[np.arange(phi_i.size), src]) & (level <= self._reach + 1e-9)
            picks.append((np.where(ok, src, -1), np.where(ok, level, np.inf)))
        if len(picks) == 1:
            return picks[0][0][:, None], (picks[0][0] >= 0)[:, None].astype(float)
        (lo, g_lo), (hi, g_hi) = picks   # between two swept elevations: linear in the elevation
        both = (lo >= 0) & (hi >= 0) & (lo != hi)
        w_lo = np.where(both, g_hi / np.where(both, g_lo + g_hi, 1.0), (lo >= 0).astype(float))
        hi = np.where(both | (lo < 0), hi, -1)
        return np.stack([lo, hi], 1), np.where(np.stack([lo, hi], 1) >= 0, np.stack([w_lo, 1.0 - w_lo], 1), 0.0)

    def _classes(self, g, a, b, phi_i, phi_v):
        """(usable, lobe rows, D rows) of points (P,): the lobe rows at the points and at their
        diagonal points D1, D2, each averaged with the mirror point's where θi = θv
        (reciprocity), all read by :func:`.neighbours.rigid_nearest`; the measured rows at D1, D2
        (and their mirrors).  A generator: it asks for the points' sources, then for the lobe
        readings, and :meth:`_run` answers every subspace's requests of a kind together."""
        t = self._op._t
        sources, weights = yield "sources", (np.full(phi_i.size, t[a]), np.full(phi_i.size, t[b]), phi_i, phi_v,
                                             np.broadcast_to(self._own(g), (phi_i.size, len(self._op._slices.rigid))))
        usable = (sources >= 0).any(axis=1)
        sources, weights, phi_i, phi_v = sources[usable], weights[usable], phi_i[usable], phi_v[usable]
        d_v = (TWO_PI + g.beta - np.round(wrap(phi_i - phi_v), 9)) / 2   # D1: the diagonal point with P's φi − φv
        d_v = (d_v, d_v + np.pi)
        d_i = tuple(TWO_PI - d + g.beta for d in d_v)
        mirror = a == b
        pieces = [(x, y, sources[:, k], weights[:, k] / (1 + mirror))
                  for p_i, p_v in ((phi_i, phi_v), (d_i[0], d_v[0]), (d_i[1], d_v[1]))
                  for k in range(sources.shape[1]) for x, y in (((p_i, p_v), (p_v, p_i)) if mirror else ((p_i, p_v),))]
        cat = lambda k: np.concatenate([piece[k] for piece in pieces])
        idx, w = yield "lobe", (to_cartesian(t[a], cat(0)), to_cartesian(t[b], cat(1)), np.maximum(cat(2), 0))
        w = w * cat(3)[:, None]
        n, per = phi_i.size, len(pieces) // 3
        # (point set, piece, point, 2) -> per point set (point, pieces side by side); weights to 12
        # digits: kept and streamed readings may differ in the last bits, which the ratio would carry
        side = lambda x: x.reshape(3, per, n, 2).transpose(0, 2, 1, 3).reshape(3, n, 2 * per)
        idx, w = side(idx), np.round(side(w), 12)
        at_d = []
        for k in (0, 1):
            measured = [g.diagonal.weights(d) for d in ((d_v[k], d_i[k]) if mirror else (d_v[k],))]  # D and its mirror
            at_d.append((idx[1 + k], w[1 + k], g.sample_index[np.concatenate([m[0] for m in measured], axis=1)],
                         np.concatenate([m[1] for m in measured], axis=1) / len(measured)))
        return usable, (idx[0], w[0]), at_d

    def accepted(self, samples, values=None, errors=None, lifts=None):
        """{subspace: the rule's weight} for these (N, C) samples, the subspaces the rule reads:
        those without evidence (weight 1) and, by the left-out axial slice's squared errors e of
        the rule and e' of the half-vector rows, ``front_evidence`` = 1: those with e ≤ e'
        (weight 1); 2: every one, weighted e'/(e + e') (the two predictions by the inverse of
        their errors), a weight within ``front_evidence_snap`` of 1 (of 0) snapped to the rule (to the
        rows) alone; 3 and 4 (:meth:`_retro_evidence`, where the axial slice tells): the retro side's
        errors pooled with the axial slice's, or the smaller of the two weights.  ``values``: :meth:`values_into`'s, where the evidence rides along; ``errors``: the
        rows' left-out errors of :meth:`.halfvector.HalfVectorOperator._choose` (e' read from them)."""
        keys, axial = dict.fromkeys(self._todo, 1.0), {}
        if self._evidence_rows is not None:
            (src, truth, key_of), (h_idx, h_w, h_truth, h_key) = self._evidence_rows
            if self._evidence_stack is not None:
                floor = ratio_floor(samples)
                values = self._evidence_stack.values(samples, self.mode, floor).reshape(-1, samples.shape[1])
            elif values is None:
                values = np.empty((self.n_values, samples.shape[1]))
                self.values_into(samples, values)
            mine = values.take(src, axis=0)
            n = len(self._evidence_keys)
            mine -= samples.take(truth, axis=0)
            mine = np.bincount(key_of, np.square(mine, out=mine).sum(axis=1), n)
            if errors is not None and self._evidence_segments is not None:
                own = errors[self._evidence_segments]
            else:
                own = apply_rows(samples, h_idx, h_w, np.empty((h_idx.shape[0], 1, samples.shape[1])))[:, 0]
                own = np.bincount(h_key, ((own - samples[h_truth]) ** 2).sum(axis=1), n)
            for key, e, e_own in zip(self._evidence_keys, mine, own):
                if self.evidence_mode in (2, 3, 4):
                    keys[key] = _rule_share(e, e_own)
                    axial[key] = (e, e_own)
                elif e > e_own:
                    del keys[key]
        if self.neighbours and axial:
            self._neighbour_weights(keys if lifts is None or not self._guard else lifts, axial)
            for key in [] if lifts is None else list(lifts):   # snapped as the weights are (below)
                lifts[key] = self._snapped(lifts[key])
        if self._retro is not None:   # where the axial slice tells: 3 both sides' errors pooled, 4 the smaller weight
            for key, (e, e_own) in self._retro_errors(samples).items():
                w = _rule_share(e, e_own)
                if key not in axial:   # (θi = θv at α = 180°: both errors tiny, measured to decide wrongly)
                    continue
                if self.evidence_mode == 4:
                    keys[key] = min(keys[key], w)
                else:
                    e, e_own = e + axial[key][0], e_own + axial[key][1]
                    keys[key] = _rule_share(e, e_own)
        if self.evidence_mode in (2, 3, 4):
            for key in list(keys):   # snapped: 1 the rule alone (its points need no rows), 0 the rows alone
                keys[key] = self._snapped(keys[key])
                if keys[key] == 0.0:
                    del keys[key]
        return keys

    def _snapped(self, weight):
        """``weight`` within ``front_evidence_snap`` of 1 (of 0) as 1 (as 0)."""
        return 1.0 if weight >= 1.0 - self.snap else 0.0 if weight <= self.snap else weight

    def _neighbour_weights(self, keys, axial):
        """``front_evidence_neighbours``: the subspaces above every swept elevation (where the rule
        carries the lobe upwards) weighed by the axial evidence of tested subspaces pooled,
        Σe'/(Σe + Σe') (the two predictions by the inverse of their errors, as ``front_evidence`` = 2):
        1: each (θ, θ) without evidence of its own (ωh = normal along its axial slice at α = 180°)
        by its neighbour a step up, (θ, θ + step) (the top: a step down); every subspace with both
        elevations above by 2: the tested subspaces there, 3: every tested subspace."""
        for key, near in self._neighbour_plan(tuple(axial)):
            e_own, total = sum(axial[k][1] for k in near), sum(axial[k][0] + axial[k][1] for k in near)
            if total > 0 and (key in keys or key in self._guard):
                keys[key] = min(keys.get(key, 1.0), e_own / total)

    def _neighbour_plan(self, tested):
        """[(subspace, the tested subspaces pooled for it)] of :meth:`_neighbour_weights` (the pooling
        order that of ``tested``; depends on the geometry only: cached per tuple of tested subspaces)."""
        plan = self._plan_cache.get(tested)
        if plan is None:
            t = [float(x) for x in self._op._t]
            top = float(self._tilt.max()) if self._tilt.size else 0.0
            above = lambda k: min(t[k[0]], t[k[1]]) > top + 1e-9
            if self.neighbours >= 2:
                near = [k for k in tested if above(k)] if self.neighbours == 2 else list(tested)
                plan = [(k, near) for k in self._todo if above(k)]
            else:
                step = float(np.min(np.diff(t))) if len(t) > 1 else 0.0
                plan = []
                for key in self._todo:
                    a, b = key
                    if a == b and key not in tested and above(key):
                        near = [k for k in tested if a in k and abs(t[k[0]] - t[k[1]]) <= step + 1e-9]
                        plan.append((key, [k for k in near if k[0] == a] or near))
            plan = self._plan_cache[tested] = plan
        return plan

    def _retro_errors(self, samples):
        """{subspace: (e, e')} on the diagonal slice's samples nearest the retro line
        (:meth:`_retro_evidence`): the squared errors of the rule and of the rows."""
        stack, truth, keys, (h_idx, h_w, h_key) = self._retro
        n = len(keys)
        mine = stack.values(samples, self.mode, ratio_floor(samples)).reshape(-1, samples.shape[1])[stack.row_of]
        e = np.bincount(stack.key_of, ((mine - samples[truth[stack.points[:, 0]]]) ** 2).sum(axis=1), n)
        own = apply_rows(samples, h_idx, h_w, np.empty((h_idx.shape[0], 1, samples.shape[1])))[:, 0]
        e_own = np.bincount(h_key, ((own - samples[truth]) ** 2).sum(axis=1), n)
        return dict(zip(keys, zip(e, e_own)))

    def _retro_setup(self, retro):
        """One stack of every subspace's retro-side readings, their samples and the rows'."""
        start, truths = 0, []
        for _, (readings, truth, _) in retro:
            readings.points = readings.points + start
            start += truth.size
            truths.append(truth)
        stack = Stack([(key, r) for key, (r, _, _) in retro], self._turned)
        idx, w = padded_rows([own for _, (_, _, own) in retro])
        key_of = np.concatenate([np.full(truth.size, k) for k, truth in enumerate(truths)])
        self._retro = (stack, np.concatenate(truths), [key for key, _ in retro], (idx, w[:, None, :], key_of))

    def _retro_evidence(self, g, a, b, params):
        """The evidence where the rule acts (``front_evidence`` ≥ 3): each diagonal sample D with
        |φi − φv| ≤ RETRO_BAND predicted by the rule built without it, L(D) times the factor its two
        neighbours on the slice measure, (B(D−) + B(D+))/(L(D−) + L(D+)) (the lobe read at a swept
        elevation carried across azimuth, as to the retro line), and by the half-vector rows
        without the diagonal slice: (readings, samples, rows) or None."""
        from .halfvector import shepard_parameters   # noqa: E402 (halfvector imports this module)
        op, t = self._op, self._op._t
        phi_v = g.diagonal.phi_v
        phi_i = g.diagonal_phi_i(phi_v)
        n = phi_v.size
        near = np.abs(wrap(phi_i - phi_v)) <= RETRO_BAND + 1e-9
        if n < 3 or not near.any():
            return None
        sel = np.flatnonzero(near | np.roll(near, 1) | np.roll(near, -1))
        usable, (l_idx, l_w), _ = yield from self._classes(g, a, b, phi_i[sel], phi_v[sel])
        row = np.full(n, -1)
        row[sel[usable]] = np.arange(np.count_nonzero(usable))
        close = lambda k: np.abs(wrap(np.roll(phi_v, k) - phi_v)) <= 1.5 * TWO_PI / n   # a neighbour, not a gap
        test = np.flatnonzero(near & (row >= 0) & (np.roll(row, 1) >= 0) & (np.roll(row, -1) >= 0)
                              & close(1) & close(-1))
        if not test.size:
            return None
        everyone = g.sample_index[g.diagonal.index]
        truth, lo, hi = everyone[test], (test - 1) % n, (test + 1) % n
        lobe_d = (np.concatenate([l_idx[row[lo]], l_idx[row[hi]]], axis=1),
                  np.concatenate([l_w[row[lo]], l_w[row[hi]]], axis=1) / 2)
        at_d = [lobe_d + (np.stack([everyone[lo], everyone[hi]], axis=1), np.full((test.size, 2), 0.5))] * 2
        own = self._rows_from(op._slices, to_cartesian(t[a], phi_i[test]), to_cartesian(t[b], phi_v[test]),
                              shepard_parameters(params), exclude=[op._group[everyone[0]]], **op._options)
        points = np.arange(test.size)[:, None]
        return Readings((l_idx[row[test]], l_w[row[test]]), at_d, np.ones(points.shape), points,
                        np.ones(points.shape)), truth, own

    @property
    def contrasting(self):
        """Whether the apply needs :meth:`Stack.values`'s contrast (``front_lift_contrast`` with a ramp)."""
        return bool(self._guard) and self._contrast > 1.0

    @property
    def n_values(self):
        """Rows of :meth:`values_into` (kept readings: classes × steps)."""
        return 0 if self._kept is None else self._kept.share.size

    def values_into(self, samples, out, contrast=None, samples_t=None):
        """The kept readings' values (classes · steps, C) into ``out`` (and :meth:`Stack.values`'s
        ``contrast``); ``samples_t`` the samples' channel-major copy, if at hand."""
        self._kept.values(samples, self.mode, ratio_floor(samples, samples_t), out, contrast, samples_t)

    def lift_share(self, ramp, lift, contrast):
        """Factor on the rule's share at points where it carries the lobe upwards: 1 − (1 − w) · ramp ·
        c, w the neighbours' weight ``lift`` (:meth:`accepted`), ``ramp`` :meth:`lift_ramp`'s, c =
        min(1, contrast / ln K) (``front_lift_contrast`` = K; c = 1 without): the rule gives way where the
        lobe it carries differs from the one where the factor was measured, not where it is flat there."""
        if self._contrast > 1.0:
            ramp = ramp * np.minimum(contrast / np.log(self._contrast), 1.0)
        return 1.0 - (1.0 - lift) * ramp

    def selection(self, keys, exclude):
        """(row of :meth:`values_into`, table point, its mirror, mix, subspace number in
        ``kept_keys``) of every kept reading the rule writes in the subspaces ``keys``, except at
        the local points ``exclude[key]`` (boolean masks); cached per choice."""
        choice = (frozenset(keys), frozenset(exclude))
        sel = self._selections.get(choice)
        if sel is None:
            src, key_of, local, mix, at, mirror, guard = self._entries
            use = np.array([key in keys for key in self._kept.keys])[key_of]
            for k, key in enumerate(self._kept.keys):
                if key in exclude:
                    mine = key_of == k
                    use[mine] &= ~exclude[key][local[mine]]
            pick = np.flatnonzero(use)
            sel = self._selections[choice] = (src[pick], at[pick], mirror[pick], mix[pick], key_of[pick], guard[pick])
            while len(self._selections) > 16:
                self._selections.pop(next(iter(self._selections)))
        return sel

    @property
    def kept_keys(self):
        """The subspaces of the kept readings, in :meth:`selection`'s numbering."""
        return [] if self._kept is None else self._kept.keys

    def part(self, key, samples, weight=1.0, lift=1.0):
        """(where, mix, (C, n) values) of the subspace ``key`` (streamed: read now), or None;
        ``weight``: the evidence's (:meth:`accepted`), ``lift`` the neighbours' weight w where the rule
        carries the lobe upwards: the share there times 1 − (1 − w) · :meth:`lift_ramp`."""
        readings = self._run([self._block_readings(*key)])[0]
        if readings is None:
            return None
        stack = Stack([(key, readings)], self._turned)
        floor = ratio_floor(samples)
        guarded = key in self._guard and lift < 1.0
        contrast = np.empty(stack.share.size) if guarded and self._contrast > 1.0 else None
        values = stack.values(samples, self.mode, floor, contrast=contrast).reshape(-1, samples.shape[1])
        flat = np.flatnonzero(stack.points >= 0)   # (1-D np.take: faster than fancy indexing)
        rows = np.take(stack.row_of, flat // stack.points.shape[1]) + flat % stack.points.shape[1]
        where, mix = np.take(stack.points, flat), np.take(stack.mix, flat) * weight
        if guarded:
            mix = mix * self.lift_share(self._guard[key][where], lift, None if contrast is None else contrast[rows])
        return where, mix, np.take(values, rows, axis=0).T

    @staticmethod
    def put(block, part):
        """Blend :meth:`part` into its block (C, n_p²) in place: rows + mix · (rule − rows), as the
        kept apply's :func:`.halfvector.blend_taper` (``vals`` is overwritten)."""
        if part is not None:
            where, mix, vals = part
            rows = np.take(block, where, axis=1)
            vals -= rows
            vals *= mix
            rows += vals
            block[:, where] = rows
