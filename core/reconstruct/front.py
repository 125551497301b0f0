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
(e.g. a measured retro slice φi = φv).  Evidence (``front_evidence``): a subspace whose
axial slice, left out, the rule predicts worse than the half-vector rows keeps the rows.  For
θi = θv every reading is averaged with the mirror point's, so the table stays reciprocal;
measured grid points keep their sample.  The ratio makes the rule data-dependent
(homogeneous of degree 1), so it is applied in ``apply``, every subspace with one gather
(streamed subspace by subspace where the rows are not kept).
"""

import numpy as np

from ..brdf import to_cartesian
from . import neighbours
from .geometry import TWO_PI, wrap
from .operator import SparseRows, sample_hits

RATIO_FLOOR = 1e-3   # of the largest sample per channel, added to both sides of a ratio
RATIO_LIMIT = 8.0    # the factor is kept within [1/limit, limit]


def rigid_tilts(slices):
    """Half-vector elevation of every slice where light and view turn together (constant along
    it): the elevations at which the lobe is read along the whole azimuth."""
    return np.array([np.arccos(np.clip(slices.h[m[0], 2], -1.0, 1.0)) for m in slices.rigid])


def first_of(back, n):
    """For each of n distinct values, the first position where ``back`` names it."""
    first = np.empty(n, dtype=np.intp)
    first[back[::-1]] = np.arange(back.size)[::-1]
    return first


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


class FrontRule:
    """Per subspace (a, b), a ≤ b: the band's points and, per point, the lobe rows at P and at
    its two diagonal points D1, D2, the measured values there and the blend share of D1; and
    the same readings at the samples of its axial slice with the half-vector rows predicting
    them without it, the evidence (``front_evidence``)."""

    def __init__(self, op, params, rows_from, keep=True):
        self.mode = int(params["front_ratio"])
        self.evidence_ratio = float(params["front_evidence"])
        self.parts, self.evidence, self._flat, self._todo, self._lazy = {}, {}, None, {}, not keep
        if self.mode not in (1, 2):
            return
        self._op, self._rows_from = op, rows_from
        self._reach = np.radians(float(params["front_ratio_reach"]))
        self._shepard = (params["sigma_h"], params["sigma_e"], params["sigma_w"], params["front_sigma_d"])
        self._sigma = (float(params["sigma_e"]), float(params["front_sigma_d"]))
        self.interpolate = bool(params["front_tilt_interpolate"])
        slices = op._slices
        self._tilt = rigid_tilts(slices)
        self._turn = turns(slices, np.asarray(op.grid.phi, dtype=np.float64))
        self._theta_d = np.array([slices.g[m[0]] for m in slices.rigid])   # constant along a rigid slice
        band = np.radians(float(params["front_ratio_band"]))
        taper = np.radians(float(params["front_ratio_taper"]))
        az, t = op._az, op._t
        for a, b, _ in op.blocks:
            g = op._geoms.get((a, b))
            if g is None or t[a] == 0.0 or t[b] == 0.0 or g.diagonal is None or not self._tilt.size:
                continue
            # the distance to the measured slices the rows read better nearby: the axial slice
            # (|φi − φv| up to the band) and any third family (e.g. the retro slice φi = φv)
            room = band - np.abs(wrap(az.phi_i - az.phi_v))
            for line in g.extra:
                room = np.minimum(room, np.abs(wrap(az.phi_i - line.phi_i(az.phi_v))))
            where = np.flatnonzero(room >= -1e-9)
            where = np.setdiff1d(where, np.concatenate([rows for rows, _ in sample_hits(g, az)]))
            mix = np.clip(room[where] / taper, 0.0, 1.0) if taper > 0 else np.ones(where.size)
            self._todo[(a, b)] = (g, where, mix)
            if keep:
                self._block_parts(a, b)
            if self.evidence_ratio > 0 and g.axial is not None:
                self._evidence(g, a, b, params)
        self._flat = self._stack(self.parts, self.evidence)

    def _block_parts(self, a, b):
        """The readings of the band of the subspace (a, b) (kept, or built in turn when streamed).

        The readings of a point turned about the normal are those of its configuration turned
        (D², the sources and the diagonal points depend on φi − φv only): where the grid and the
        rigid slices allow it (:func:`turns`) one point per φi − φv is read and the others take its
        rows with the slice samples moved by the turn."""
        g, where, mix = self._todo[(a, b)]
        az, n_p = self._op._az, self._op.grid.phi.size
        if self._turn is None:
            base, of, steps = where, np.arange(where.size), np.zeros(where.size, dtype=np.intp)
        else:
            i, j = np.divmod(where, n_p)
            u, first, of = np.unique((i - j) % n_p, return_index=True, return_inverse=True)
            of, base = of.ravel(), where[first]
            if a == b:   # the class of −u reads the mirror of u's point: the mirror points read the same rows
                slot = np.full(n_p, -1)
                slot[u] = np.arange(u.size)
                twin = slot[(-u) % n_p]
                swap = (twin >= 0) & (u > (-u) % n_p)
                base[swap] = (base[twin[swap]] % n_p) * n_p + base[twin[swap]] // n_p
            steps = (j - base[of] % n_p) % n_p
        parts = []
        for sel, p_rows, d_rows, measured, back, _ in self._readings(g, a, b, az.phi_i[base], az.phi_v[base]):
            slot = np.full(base.size, -1)
            slot[sel] = np.arange(sel.size)
            pts = np.flatnonzero(slot[of] >= 0)
            q = slot[of[pts]]
            p_rows = (self._turned(p_rows[0][q], steps[pts]), p_rows[1][q])
            at = where[pts]
            parts.append((at, mix[pts], p_rows, d_rows, measured, back[q],
                          _share(g.beta, az.phi_i[at], az.phi_v[at])))
        if parts and not self._lazy:   # streamed (threads): built, used and dropped in turn
            self.parts[(a, b)] = parts
        return parts

    def _turned(self, idx, steps):
        """Sample numbers ``idx`` (P, K) of rigid slices, each row's slices turned by ``steps`` (P,)
        grid azimuth steps (identity without :func:`turns`)."""
        if self._turn is None or not steps.any():
            return idx
        line, pos, n, ratio = self._turn
        j = line[idx]
        return self._op._slices.r_pad[j, (pos[idx] + steps[:, None] * ratio[j]) % n[j]]

    def _stack(self, part_sets, evidence):
        """Every reading of every subspace as one set of rows, one gather per apply: the lobe
        at the points P, and at their diagonal points D1, D2 (shared by the points with the same
        φi − φv) with the measured values there."""
        keys, groups = [], []
        for key, parts in part_sets.items():
            keys += [key] * len(parts)
            groups += parts
        for key, (truth, own, readings) in evidence.items():
            keys += [("evidence", key)] * len(readings)
            groups += [(target, np.ones(target.size)) + tuple(rest) for target, *rest in readings]
        if not groups:
            return None
        pad = lambda x, k: np.pad(x, ((0, 0), (0, k - x.shape[1])))
        half = lambda x, j: x[j * (x.shape[0] // 2):(j + 1) * (x.shape[0] // 2)]

        def rows(pieces):
            k = max(i.shape[1] for i, _ in pieces)
            return SparseRows(np.concatenate([pad(i, k) for i, _ in pieces]),
                              np.concatenate([pad(w, k) for _, w in pieces]))

        at_p = rows([gr[2] for gr in groups])
        offsets = np.cumsum([0] + [gr[5].max() + 1 for gr in groups])
        back = np.concatenate([gr[5] + o for gr, o in zip(groups, offsets[:-1])])
        at_d = [(rows([tuple(half(x, j) for x in gr[3]) for gr in groups]),
                 rows([tuple(half(x, j) for x in gr[4]) for gr in groups])) for j in (0, 1)]
        sizes = np.cumsum([0] + [gr[0].size for gr in groups])
        ranges = {}
        for key, c0, c1, gr in zip(keys, sizes[:-1], sizes[1:], groups):
            lo, hi, where, mix = ranges.get(key, (c0, c1, [], []))
            ranges[key] = (min(lo, c0), max(hi, c1), where + [gr[0]], mix + [gr[1]])
        ranges = {k: (lo, hi, np.concatenate(wh), np.concatenate(mx)) for k, (lo, hi, wh, mx) in ranges.items()}
        return at_p, at_d, back, np.concatenate([gr[6] for gr in groups]), ranges

    def _evidence(self, g, a, b, params):
        """The axial slice predicted without it by this rule and by the half-vector rows."""
        op, t = self._op, self._op._t
        from .halfvector import shepard_parameters   # noqa: E402 (halfvector imports this module)
        phi_v = g.axial.phi_v
        phi_i = g.axial_phi_i(phi_v)
        truth = g.sample_index[g.axial.index]
        if np.ptp(op._slices.h[truth, 2]) < 1e-9 and op._slices.h[truth[0], 2] > 1 - 1e-9:
            return   # ωh = normal along the whole slice (θi = θv, α = 180°): no evidence
        readings = self._readings(g, a, b, phi_i, phi_v)
        if not readings or sum(r[0].size for r in readings) < phi_v.size:
            return
        label = op._group[truth[0]]
        own = self._rows_from(op._slices, to_cartesian(t[a], phi_i), to_cartesian(t[b], phi_v),
                              shepard_parameters(params), exclude=[label], **op._options)
        self.evidence[(a, b)] = (truth, own, [(truth[sel],) + tuple(rest) for sel, *rest in readings])

    def _readings(self, g, a, b, phi_i, phi_v):
        """[(selection of the points, idx, w, measured idx, measured w, share)], one per source slice."""
        op, t, slices = self._op, self._op._t, self._op._slices
        n_rigid = len(slices.rigid)
        own = np.isin(slices.labels[:n_rigid], [op._group[g.sample_index[line.samples.index[0]]]
                                                for line in g.slices])
        wi, wv = to_cartesian(t[a], phi_i), to_cartesian(t[b], phi_v)
        h = wi + wv
        p_tilt = np.arctan2(np.hypot(h[:, 0], h[:, 1]), h[:, 2])
        p_d = np.arccos(np.clip((wi * h).sum(-1) / np.linalg.norm(h, axis=-1), -1.0, 1.0))
        de = np.minimum((slices.slice_ti[:n_rigid] - t[a]) ** 2 + (slices.slice_tv[:n_rigid] - t[b]) ** 2,
                        (slices.slice_tv[:n_rigid] - t[a]) ** 2 + (slices.slice_ti[:n_rigid] - t[b]) ** 2)
        score = de / self._sigma[0] ** 2 + (self._theta_d[None, :] - p_d[:, None]) ** 2 / self._sigma[1] ** 2
        diff = self._tilt[None, :] - p_tilt[:, None]
        # per point and side (swept elevation below, above) the one slice at the nearest swept
        # elevation (own slices aside) nearest in (θi, θv) and θd: the same for P and its
        # diagonal points D1, D2, which share φi − φv
        picks = []
        for side in ((diff <= 1e-9), (diff >= -1e-9)) if self.interpolate else (np.ones(diff.shape, bool),):
            gap = np.where(side & ~own[None, :], np.abs(diff), np.inf)
            level = gap.min(axis=1)
            masked = np.where(gap <= level[:, None] + 1e-6, score, np.inf)
            src = masked.argmin(axis=1)
            ok = np.isfinite(masked[np.arange(phi_i.size), src]) & (level <= self._reach + 1e-9)
            picks.append((np.where(ok, src, -1), np.where(ok, level, np.inf)))
        if len(picks) == 2:   # between two swept elevations: linear in the elevation
            (lo, g_lo), (hi, g_hi) = picks
            both = (lo >= 0) & (hi >= 0) & (lo != hi)
            w_lo = np.where(both, g_hi / np.where(both, g_lo + g_hi, 1.0), (lo >= 0).astype(float))
            hi = np.where(both | (lo < 0), hi, -1)
            sources, weights = np.stack([lo, hi], 1), np.stack([w_lo, 1.0 - w_lo], 1)
        else:
            sources, weights = picks[0][0][:, None], np.ones((phi_i.size, 1))
        usable = (sources >= 0).any(axis=1)
        out, pieces = [], []
        keys = np.unique(sources[usable], axis=0)
        for key in keys:
            sel = np.flatnonzero(usable & np.all(sources == key[None, :], axis=1))
            pairs = [(j, weights[sel, k]) for k, j in enumerate(key) if j >= 0]
            out.append((sel,) + self._group(g, a, b, phi_i[sel], phi_v[sel], pairs, pieces))
        rows = self._read(t[a], t[b], pieces)
        return [(sel, rows(p_job), rows(d_job), *rest) for sel, p_job, d_job, *rest in out]

    def _group(self, g, a, b, phi_i, phi_v, sources, pieces):
        """(P rows, D rows, measured rows at D, each point's D, share of D1) of points read from
        the same source slices; the diagonal points D1, D2 (then D2 rows) once per φi − φv.  The
        lobe rows are requested in ``pieces`` (:meth:`_request`)."""
        u, back = np.unique(np.round(wrap(phi_i - phi_v), 9), return_inverse=True)
        back = back.ravel()
        centre = (TWO_PI + g.beta - u) / 2   # the diagonal points with P's φi − φv
        d_v = np.concatenate([centre, centre + np.pi])
        d_i = TWO_PI - d_v + g.beta
        mirror = a == b   # θi = θv: every reading averaged with the mirror point's (reciprocity)
        p_rows = self._request(pieces, mirror, phi_i, phi_v, sources)
        d_rows = self._request(pieces, mirror, d_i, d_v, [(j, np.tile(s[first_of(back, u.size)], 2)) for j, s in sources])
        measured = [g.diagonal.weights(d) for d in ((d_v, d_i) if mirror else (d_v,))]  # D and its mirror
        m_idx = np.concatenate([m[0] for m in measured], axis=1)
        m_w = np.concatenate([m[1] for m in measured], axis=1) / len(measured)
        return p_rows, d_rows, (g.sample_index[m_idx], m_w), back, _share(g.beta, phi_i, phi_v)

    @staticmethod
    def _request(pieces, mirror, phi_i, phi_v, sources):
        """Ask for the lobe rows at the points from the source slices with their shares, averaged
        with the mirror point's where θi = θv: (first, last) of the pieces added."""
        orders = ((phi_i, phi_v), (phi_v, phi_i)) if mirror else ((phi_i, phi_v),)
        first = len(pieces)
        pieces += [(x, y, j, np.asarray(share) / len(orders)) for j, share in sources for x, y in orders]
        return first, len(pieces)

    def _read(self, theta_i, theta_v, pieces):
        """Every requested lobe reading of one subspace at once (:func:`.neighbours.rigid_nearest`);
        returns a function of a request giving its rows (idx, w), the pieces side by side."""
        if not pieces:
            return None
        cat = lambda k: np.concatenate([piece[k] for piece in pieces])
        sizes = np.cumsum([0] + [piece[0].size for piece in pieces])
        line = np.repeat([piece[2] for piece in pieces], np.diff(sizes))
        idx, w = neighbours.rigid_nearest(to_cartesian(theta_i, cat(0)), to_cartesian(theta_v, cat(1)),
                                          self._op._slices, line, *self._shepard)
        w *= cat(3)[:, None]

        def rows(job):
            cut = [slice(sizes[k], sizes[k + 1]) for k in range(*job)]
            # weights to 12 digits: the searches of kept and streamed rows may differ in the last
            # bits, which the ratio would carry into the table
            return (np.concatenate([idx[c] for c in cut], axis=1),
                    np.round(np.concatenate([w[c] for c in cut], axis=1), 12))
        return rows

    def _compute(self, flat, samples_t):
        """(C, n) values of every reading of ``flat``: L(P) · r, r = (B(D) + floor)/(L(D) + floor)
        blended between D1 and D2 (1: ratio), or L(P) + B(D) − L(D) (2: difference)."""
        at_p, at_d, back, share, _ = flat
        lobe = at_p.apply(samples_t)
        floor = RATIO_FLOOR * np.abs(samples_t).max(axis=1)[:, None]
        factor = []
        for lobe_rows, measured_rows in at_d:
            d, m = lobe_rows.apply(samples_t), measured_rows.apply(samples_t)
            r = np.clip((m + floor) / (d + floor), 1.0 / RATIO_LIMIT, RATIO_LIMIT) if self.mode == 1 else m - d
            factor.append(np.take(r, back, axis=1))
        blend = np.multiply(factor[0], share, out=factor[0])   # share · f1 + (1 − share) · f2, in place
        blend += np.multiply(factor[1], 1.0 - share, out=factor[1])
        return np.multiply(lobe, blend, out=lobe) if self.mode == 1 else np.add(lobe, blend, out=lobe)

    def values(self, samples_t):
        """{(a, b): (where, mix, (C, n) values) or None (computed in turn, streamed)} of the
        subspaces the rule reads: those without evidence and those whose left-out axial slice
        it predicts at least as well as the half-vector rows (``front_evidence``)."""
        parts = {key: None for key in self._todo} if self._lazy else {}
        if self._flat is None:
            return parts
        out = self._compute(self._flat, samples_t)
        ranges = self._flat[4]
        parts.update({key: (where, mix, out[:, c0:c1]) for key, (c0, c1, where, mix) in ranges.items()
                      if key[0] != "evidence"})
        for key, (truth, (h_idx, h_w), _) in self.evidence.items():
            c0, c1, where, _ = ranges[("evidence", key)]
            mine = np.sum((out[:, c0:c1] - samples_t[:, where]) ** 2)   # this rule on the left-out axial slice
            own = np.sum((np.einsum("pk,cpk->cp", h_w, samples_t[:, h_idx]) - samples_t[:, truth]) ** 2)
            if mine > self.evidence_ratio * own:   # the half-vector rows predict it better
                parts.pop(key, None)
        return parts

    def part(self, key, values, samples_t):
        """The values of the subspace ``key`` from :meth:`values`, built now when streamed."""
        if key not in values:
            return None
        if values[key] is None:
            parts = self._block_parts(*key)
            flat = self._stack({key: parts}, {}) if parts else None
            if flat is None:
                return None
            c0, c1, where, mix = flat[4][key]
            return where, mix, self._compute(flat, samples_t)[:, c0:c1]
        return values[key]

    @staticmethod
    def put(block, part):
        """Blend the values of :meth:`values` of one subspace into its block (C, n_p²) in place."""
        if part is not None:
            where, mix, vals = part
            block[:, where] = mix * vals + (1.0 - mix) * block[:, where]
