"""Half-vector interpolation over all measured samples of all subspaces (beyond the paper).

The paper's premise is that an anisotropic BRDF is nearly constant along the half-vector
azimuth inside one subspace; for the usual reflectance models it holds across subspaces too:
the value is a lobe in the half vector ωh times a factor that changes slowly with the
elevations (Fresnel, shadowing, the 1/(4 ωh·ωi max(cos θi, cos θv)) Jacobian, sheen).  So
every measured sample of every subspace says something about the same lobe, and the
paper's future work, "general interpolation of anisotropic BRDFs from any sparsely
distributed samples", becomes scattered-data interpolation in the space

    D² = |ωh − ωh'|²/σh² + |e − e'|²/σe² + (θd − θd')²/σd² + (|ωi − ωi'|² + |ωv − ωv'|²)/σw²

(``theta_d_cos`` replaces θd by 1 − cos θd or a softened θd; measured, not the default) with
ωh the unit half vector, e = (θi, θv) the elevation pair, θd the difference angle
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
* Each chosen slice is read between its two samples nearest the point of least D² on it
  (``along_slice``; :mod:`.neighbours` finds it in closed form where light and view turn
  together).
* Alternatives by evidence (:meth:`HalfVectorOperator.choices`): every slice of a subspace is
  predicted without itself by the half-vector rows and by each alternative; a subspace
  (θi ≠ θv) whose left-out axial slice the isotropic rule (B a function of φi − φv, read from
  the diagonal slice) predicts ``1/isotropic_ratio`` times better uses it — the paper's
  "detect anisotropy and switch", per subspace; an equal-elevation subspace reads its front
  view |φi − φv| ≤ ``front_band`` by the isotropic rule where its tested neighbours chose it
  (the retro configurations are measured only where its diagonal slice crosses φi = φv).
* The direction metric by evidence (``direction_ratio``; α = β = 180°, every pair measured): cloths whose lobes are functions
  of the angles about each yarn (Sadeghi et al. 2013) are not functions of ωh; beside the measured
  mirror line the rows then read another configuration with the same ωh.  Where the rows of
  :data:`DIRECTION_METRIC` (ωi and ωv matched themselves) predict the left-out slices better in
  total and ``1/direction_ratio`` times better in the geometric mean over the subspaces, the whole
  table is theirs (docs/halfvector-variants.txt, "Direction metric").
* Rows are data-independent, so the method is a sparse operator (prepared once per
  geometry) like the others, plus the alternative rows it may switch to.  Its rows reference
  samples of any subspace, so it has its own operator class (:class:`HalfVectorOperator`)
  built on :class:`.operator.SparseRows`.
* Exactness and symmetry: subspaces with θi = 0 or θv = 0 that were measured come exactly
  from their slice (facts §3, :func:`.operator.one_slice_rows`); a grid point that is a
  measured sample has D = 0 and reproduces it; (θv, θi) is the transpose of (θi, θv), which
  the metric makes exact reciprocity.
* Device mode (only some pairs measured) and off-grid or non-uniform samples need nothing
  special: unmeasured pairs are interpolated from the samples of the nearest measured ones.
* Grids too fine to keep the rows (``keep=False``) search them subspace by subspace at apply time
  (``STREAM_THREADS`` subspaces at a time).

Defaults: measured by ``benchmarks/tune_halfvector.py`` on tuning materials that are not the
demo set (see docs/accuracy.md).
"""

import ctypes
import mmap
import os
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..brdf import to_cartesian
from ..errors import BRDFSlicesError
from . import front, linear
from . import neighbours as neighbours_mod
from .geometry import TWO_PI, subspace_geometries, wrap
from .operator import (AzimuthGrid, OrbitRows, SparseRows, blend_many, build_subspace, channel_major,
                       exact_samples, project, sample_hits)

NAME = "halfvector"
PARAMETERS = {
    "sigma_h": (0.05, "half-vector distance scale (chord of the unit sphere)"),
    "sigma_e": (0.5, "elevation-pair distance scale (radians)"),
    "neighbours": (4.0, "number of nearest samples each value is interpolated from"),
    "radius": (0.8, "only samples whose elevation pair is this close (radians)"),
    "sigma_d": (0.07, "difference-angle θd scale (radians)"),
    "sigma_w": (2.0, "light/view direction distance scale (chord; separates equal half vectors)"),
    "isotropic_ratio": (0.1, "isotropic rule where it predicts the left-out axial slice this much better (0: never)"),
    "front_band": (30.0, "θi = θv: read |φi − φv| ≤ this (degrees) by the isotropic rule where the neighbours chose it"),
    "linear_ratio": (0.0, "linear rule where it predicts the subspace's left-out slices this much better (0: never)"),
    "theta_d_cos": (0.0, "difference-angle term in 1 − cos θd instead of θd (1: flat near the front view)"),
    "along_slice": (1.0, "read each neighbouring slice between its two samples nearest the point (0: nearest sample)"),
    "front_ratio": (1.0, "lobe from the slices sweeping the point's half-vector elevation × the factor "
                         "measured on the diagonal slice at the same φi − φv (1: ratio, 2: difference, 0: off; "
                         "module front)"),
    "front_ratio_band": (180.0, "where: |φi − φv| ≤ this (degrees)"),
    "front_sigma_d": (2.0, "θd scale of that lobe reading (radians)"),
    "front_ratio_reach": (90.0, "only where a slice turning light and view together has its half vector "
                                "this close to the point's elevation (degrees)"),
    "front_ratio_taper": (40.0, "the band's last degrees blend the rule into the rows (degrees)"),
    "front_tilt_interpolate": (1.0, "read the lobe between the swept elevations below and above (0: the nearest)"),
    "front_evidence": (2.0, "where the axial slice tells, by how well the rule and the rows predict it left out: "
                            "1 the rule only if not worse, 2 both weighted by the inverse of their errors "
                            "(0: the rule always; 3: with the diagonal slice's errors near φi = φv pooled, "
                            "4: the smaller of the two weights; module front)"),
    "front_evidence_snap": (0.2, "with weights (2): a weight ≥ 1 − this reads the rule alone, ≤ this the rows alone "
                                 "(no blend; 0: always blend)"),
    "direction_ratio": (0.7, "at α = β = 180° with every elevation pair measured, the whole table by the direction metric (DIRECTION_METRIC) where its rows "
                             "predict the left-out slices better in total and this much better in the geometric mean "
                             "over the subspaces (0: never)"),
    "front_evidence_neighbours": (1.0, "above every swept elevation, weigh the rule by tested subspaces' axial evidence "
                                       "pooled: 1 θi = θv (no evidence of its own at α = 180°) by its neighbour a step "
                                       "up, 2 every subspace by those tested there, 3 by all tested (0: off; module front)"),
    "front_lift_ramp": (1.0, "with neighbours' evidence: only where the rule carries the lobe above the highest "
                             "swept elevation, fully this many degrees above it (0: the whole subspace)"),
    "front_lift_contrast": (2.0, "with a ramp: in full only where the lobe carried to the point is this many times "
                                 "(or 1/this) the lobe where its factor was measured (0: everywhere)"),
}


# The direction metric (``direction_ratio``): ωi and ωv matched themselves (σw, σe small), ωh and θd
# nearly ignored, two neighbours: |ω·t − ω'·t| ≤ |ω − ω'| for every tangent t, so it keeps the
# longitudinal angles about any yarn (Sadeghi et al. 2013's thread lobes), which the ωh metric keeps
# only summed, (ωi + ωv)·t.  docs/halfvector-variants.txt "Direction metric".
DIRECTION_METRIC = {"sigma_h": 1.0, "sigma_e": 0.2, "sigma_w": 0.2, "sigma_d": 1.0, "neighbours": 2.0}
DIRECTION_CHOICE = ("metric", "direction")   # the item :meth:`HalfVectorOperator.choices` adds when it switches
DIRECTION_PROBE = 8   # the direction test reads every 8th left-out row first (an exact early exit)

STREAM_THREADS = min(2, os.cpu_count() or 1)  # threads searching subspaces at apply time (no kept rows)
RULES = ("isotropic", "linear")  # the alternatives a subspace may switch to, by evidence


def sample_directions(measurement):
    """Light and view directions (N, 3) of every sample, in the measurement's sample order,
    and the number of the slice each sample belongs to (N,)."""
    wi, wv = [], []
    for s in measurement.slices:
        wi.append(to_cartesian(np.radians(s.theta_i), np.radians(s.phi_i(measurement.alpha, measurement.beta))))
        wv.append(to_cartesian(np.radians(s.theta_v), np.radians(s.phi_v)))
    group = np.repeat(np.arange(len(measurement.slices)), [s.phi_v.size for s in measurement.slices])
    return np.concatenate(wi), np.concatenate(wv), group


def neighbour_rows(wi_p, wv_p, wi_s, wv_s, group_s, sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius,
                   **options):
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
    options = dict(search_options({name: default for name, (default, _) in PARAMETERS.items()}), **options)
    slices = neighbours_mod.SampleSlices(wi_s, wv_s, group_s, options["feature"])
    return rows_from(slices, wi_p, wv_p, (sigma_h, sigma_e, sigma_w, sigma_d, neighbours, radius), **options)


def search_options(params):
    """Keyword options of :func:`.neighbours.nearest` from the method's parameters."""
    return {"feature": FEATURES[int(params["theta_d_cos"])], "along": bool(params["along_slice"])}


FEATURES = ("angle", "cos", "soft")


def rows_from(slices, wi_p, wv_p, shepard, exclude=None, exclude_points=None, **options):
    """:func:`.neighbours.nearest` with the Shepard parameters ``shepard`` as one tuple."""
    return neighbours_mod.nearest(wi_p, wv_p, slices, *shepard, exclude=exclude, exclude_points=exclude_points,
                                  **options)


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
        self.keep = bool(keep)
        theta = [float(t) for t in grid.theta]
        self._geoms = geoms = {(theta.index(a), theta.index(b)): g
                               for (a, b), g in subspace_geometries(measurement).items()}
        self.covered = set(geoms)
        wi_s, wv_s, group_s = sample_directions(measurement)
        self._options = search_options(params)
        self._slices = neighbours_mod.SampleSlices(wi_s, wv_s, group_s, self._options["feature"])
        turn = half_turn(measurement)
        turn_a = _azimuth_map(grid.phi, grid.phi + 180.0)
        self._half_turn = None if turn is None or turn_a is None else (turn, turn_a)
        self._reflection = reflection(measurement, wi_s, wv_s, group_s)
        self._orbit_cache, self._hits = {}, {}
        self._az = az = AzimuthGrid.of(grid)
        self._t = t = np.radians(grid.theta)
        n_t, n_p = t.size, grid.phi.size
        self.blocks = [(a, b, (a * n_t - a * (a - 1) // 2 + b - a) * n_p * n_p) for a in range(n_t)
                       for b in range(a, n_t)]
        self._rows = None
        self._group, self._loo = group_s, {}
        if keep:
            parts = [self._block(a, b) for a, b, _ in self.blocks]
            maps = [np.arange(start, start + n_p * n_p) for _, _, start in self.blocks]
            self._rows = SparseRows.concatenate(parts, maps, len(self.blocks) * n_p * n_p)
        self._evidence_setup(geoms, group_s, az, t, params)
        self._orbit_rows, self._plans = {}, {}
        if keep:
            self.orbit_rows(frozenset())
        self._front = front.FrontRule(self, params, rows_from, keep=keep)
        # direction_ratio: the measurement's geometry for the second operator, built when first
        # chosen; the evidence when first needed (an apply), only where α = β = 180° and every
        # elevation pair is measured (elsewhere it misleads: docs/halfvector-variants.txt)
        ratio = float(params.get("direction_ratio", 0.0))
        self._direction = measurement if ratio > 0 else None
        self._direction_tested = (ratio > 0 and all(abs(wrap(np.radians(x) - np.pi)) < 1e-9
                                                    for x in (measurement.alpha, measurement.beta))
                                  and all((a, b) in geoms for a, b, _ in self.blocks))
        self._direction_evidence = self._direction_op = self._direction_probe = None

    def _block(self, a, b):
        """(rows, sample map) of the subspace (a, b), a ≤ b, rows in (φi, φv) order."""
        g, t = self._geoms.get((a, b)), self._t
        if (t[a] == 0.0 or t[b] == 0.0) and g is not None:
            # (one slice's rows in local numbers: the same for every subspace with its azimuths)
            key = ("one slice", g.key(False))
            rows = self._orbit_cache.get(key)
            if rows is None:
                rows = self._orbit_cache[key] = SparseRows(*build_subspace(linear, g, self._az, {}))
            return rows, g.sample_index
        loo = self._loo_points(a, b) if self.keep else None
        idx, w = self._block_rows(t[a], t[b], self._az, (g if g is not None else True) if a == b else None, loo, g)
        return SparseRows(idx, w, compact=self.keep), np.arange(self.n_samples)

    def _loo_points(self, a, b):
        """Leave-one-slice-out points of the subspace (a, b): every sample of each of its slices
        (θi, θv > 0, two or more slices), the slice's group label, and per slice its samples."""
        g = self._geoms.get((a, b))
        if self._t[a] == 0.0 or g is None or len(g.slices) < 2:
            return None
        phi_v = [line.samples.phi_v for line in g.slices]
        phi_i = [line.phi_i(p) for line, p in zip(g.slices, phi_v)]
        lefts = [g.sample_index[line.samples.index] for line in g.slices]
        labels = np.concatenate([np.full(left.size, self._group[left[0]]) for left in lefts])
        return np.concatenate(phi_i), np.concatenate(phi_v), labels, lefts

    def _loo_rows(self, a, b):
        """[(slice, left-out samples, idx, w)] of the half-vector rows predicting each slice of
        (a, b) without it (computed with the block's own rows when they are kept)."""
        kept = self._loo.pop((a, b), None)   # (one pop: a second thread finds None and searches)
        if kept is not None:
            return kept
        phi_i, phi_v, labels, lefts = self._loo_points(a, b)
        idx, w = rows_from(self._slices, to_cartesian(self._t[a], phi_i), to_cartesian(self._t[b], phi_v),
                           shepard_parameters(self.params), exclude_points=labels, **self._options)
        return self._split_loo(a, b, lefts, idx, w)

    def _split_loo(self, a, b, lefts, idx, w):
        cuts = np.cumsum([0] + [left.size for left in lefts])
        return [(line, left, idx[c0:c1], w[c0:c1])
                for line, left, c0, c1 in zip(self._geoms[(a, b)].slices, lefts, cuts[:-1], cuts[1:])]

    def _block_rows(self, theta_i, theta_v, az, equal=None, loo=None, geom=None):
        """Shepard rows of one subspace, searched for one point of each symmetry orbit.

        * Where θi = θv (``equal``: its geometry, or True), (φv, φi) is the mirror of (φi, φv)
          and has the same row, so the subspace is reciprocal whatever rounding does to ties;
          measured samples then read themselves again (``geom``, the subspace's geometry: not
          their mirror twin, equal only up to the data's own reciprocity; nor, on slices
          longer than ``neighbours.COARSE``, searched at a stride, a sample beside them).
        * When every slice has an even number of uniform samples (:func:`half_turn`), turning
          light and view by π maps the measurement onto itself (axial lines to themselves,
          diagonal lines φi + φv = const by 2π), so (φi + π, φv + π) reads the turned samples
          of the row of (φi, φv): D² is invariant under rotations about the normal.
        * Likewise the reflection φ -> β − φ of both directions where it maps the measurement
          onto itself (α = 0 or 180°, samples placed symmetrically; :func:`reflection`): D² is
          invariant under reflections too, and like the turn it keeps each sample's order
          (light, view), so the rows it maps are the rows searched (up to rounding).  It joins
          the points searched for the mirror and the turn (not through the mirror, which swaps
          the orders of tied samples).
        """
        idx, w, searched = self._searched_rows(theta_i, theta_v, az, equal, loo)[:3]
        # point p reads searched point src[p] through the sample map maps[code[p]] (its reflection
        # image, then the half turn): one gather of the rows, one of their sample numbers
        # (in the (K, points) layout SparseRows keeps: no transposes of the whole subspace)
        src, code, maps = self._orbit_maps(equal is not None, theta_i > 0 and theta_v > 0)
        w = np.take(np.ascontiguousarray(w[:searched.size].T), src, axis=1).T
        idx = np.take(np.ascontiguousarray(idx[:searched.size].T), src, axis=1)
        if maps is not None:
            idx += code * self.n_samples
            idx = np.take(maps, idx)
        idx = idx.T
        if geom is not None:  # measured samples read themselves (long slices are searched at a stride)
            key = geom.key(False)
            if key not in self._hits:
                self._hits[key] = sample_hits(geom, az)
            idx, w = exact_samples(geom, az, idx, w, geom.sample_index, self._hits[key])
        return idx, w

    def _searched_rows(self, theta_i, theta_v, az, equal, loo, need=None):
        """(idx, w, searched, subset) of :meth:`_block_rows`: the rows of the points it searches
        (grid numbers ``searched``), the leave-one-slice-out points' after them (kept in
        ``_loo``); with ``need`` (a mask over ``searched``, no ``loo``) only the rows of the points
        ``searched[subset]`` (those needed and the bases of their turned copies, so that the
        rigid slices' scores are the same; ``subset`` None: all)."""
        # (at θi = 0 or θv = 0 a configuration may be its own reflection under another grid φ:
        # its tied samples would swap, so no reflection there)
        key = (equal is not None, theta_i > 0 and theta_v > 0)
        searched = self._orbits(*key)[2]
        turned = self._searched_directions(key, az, theta_i, theta_v, turned_only=True)
        skip = subset = None
        if need is not None and loo is None:
            if turned is not None:
                need[turned[0]] = True
            subset = np.flatnonzero(need)
        wi, wv, turned = self._searched_directions(key, az, theta_i, theta_v, subset)
        if subset is not None:
            if turned is not None:   # (the same bases, numbered in the subset)
                number = np.empty(searched.size, dtype=np.intp)
                number[subset] = np.arange(subset.size)
                turned = (number[turned[0]], np.take(turned[1], subset), np.take(turned[2], subset), turned[3])
        if loo is not None:  # the leave-one-slice-out points ride along (same elevations)
            wi, wv = np.concatenate([wi, to_cartesian(theta_i, loo[0])]), np.concatenate([wv, to_cartesian(theta_v, loo[1])])
            skip, turned = np.concatenate([np.full(searched.size, -1), loo[2]]), None
        idx, w = rows_from(self._slices, wi, wv, shepard_parameters(self.params), exclude_points=skip,
                           turned=turned, **self._options)
        if loo is not None:
            key = (int(np.argmin(np.abs(self._t - theta_i))), int(np.argmin(np.abs(self._t - theta_v))))
            self._loo[key] = self._split_loo(*key, loo[3], idx[searched.size:], w[searched.size:])
        return idx, w, searched, subset

    def _searched_directions(self, key, az, theta_i, theta_v, subset=None, turned_only=False):
        """(ωi, ωv, turned) of the points :meth:`_searched_rows` searches (``subset``: of those
        points only): ``to_cartesian`` from the azimuths' cosines and sines, cached per orbit key
        (the same points in every subspace), and, where θi, θv > 0, all the points' turned copies
        (:func:`.neighbours._turned_copies`, also the same in every such subspace: it reads
        azimuths only; ``turned_only``: just them)."""
        if ("directions",) + key not in self._orbit_cache:
            searched = self._orbits(*key)[2]
            phi = az.phi_i[searched], az.phi_v[searched]
            self._orbit_cache[("directions",) + key] = [(np.cos(x), np.sin(x)) for x in phi], {}
        trig, turned = self._orbit_cache[("directions",) + key]
        # (sin and cos of an array, as to_cartesian takes them: numpy's vector and scalar paths may round apart)
        theta = np.array([theta_i, theta_v], dtype=np.float64)
        vectors = lambda trig: [np.stack([s * cos_sin[0], s * cos_sin[1], np.full(cos_sin[0].size, c)], axis=-1)
                                for s, c, cos_sin in zip(np.sin(theta), np.cos(theta), trig)]
        both = theta_i > 0 and theta_v > 0
        if both and "copies" not in turned:   # (from the azimuths alone, whichever thread adds it)
            turned["copies"] = neighbours_mod._turned_copies(*[np.stack([c, s, np.zeros(c.size)], axis=-1)
                                                                for c, s in trig])
        copies = turned["copies"] if both else None
        if turned_only:
            return copies
        if subset is not None:
            trig = [(np.take(c, subset), np.take(s, subset)) for c, s in trig]
        return (*vectors(trig), copies)

    def _stream_rules(self, block, rule, keys, exclude, lifts, samples_c):
        """(part, replaced) of a subspace ``block`` (a, b, start) of the streamed apply: the front
        rule's part (:meth:`.front.FrontRule.part`, its excluded points left out; its readings are
        closed forms: any thread, any order) and the points whose values are replaced whatever the
        rows give (the alternative ``rule``'s, the front rule's at share 1): not searched."""
        a, b, start = block
        part = None
        if (a, b) in keys:
            part = self._front.part((a, b), samples_c, keys[(a, b)], lifts.get((a, b), 1.0))
            if part is not None and (a, b) in exclude:
                where, mix, vals = part
                use = ~exclude[(a, b)][where]
                part = where[use], mix[use], vals[:, use]
        replaced = np.zeros(self.grid.phi.size ** 2, dtype=bool)
        if rule is not None:
            replaced[self._alt_rows[rule][(a, b)] - start] = True
        if part is not None:
            replaced[part[0][np.broadcast_to(part[1], part[0].shape) >= 1.0]] = True
        return part, replaced

    def _block_values(self, a, b, samples_t, variants, replaced=None):
        """(C, n_p²) values of the subspace (a, b), a ≤ b, from channel-major samples (C, N)
        (streamed apply): :meth:`_block`'s rows applied, but the searched rows applied once per
        sample map their orbit reads them through (``variants``: {map: the samples through it},
        filled as needed) and the values, not the rows, spread over the orbits, then the measured
        grid points set to their samples — the same sums as :meth:`_block`'s rows, without the
        (K, n_p²) gathers of their sample numbers and weights.  ``replaced`` (n_p²,): grid points
        whose values the caller replaces whatever they are (an alternative rule's, the front
        rule's at share 1): a searched point whose whole orbit is replaced is not searched (its
        points' values are 0 here)."""
        g, t = self._geoms.get((a, b)), self._t
        if (t[a] == 0.0 or t[b] == 0.0) and g is not None:
            rows, sample_map = self._block(a, b)
            return rows.apply(samples_t[:, sample_map])
        mirror, reflect = a == b, t[a] > 0 and t[b] > 0
        src, code, maps = self._orbit_maps(mirror, reflect)
        need = None
        if replaced is not None and replaced.any():
            need = np.zeros(self._orbits(mirror, reflect)[2].size, dtype=bool)
            need[np.take(src, np.flatnonzero(~replaced))] = True
            need[0] |= not need.any()   # (a search of no points has no elevations: one point)
        idx, w, searched, subset = self._searched_rows(t[a], t[b], self._az, (g if g is not None else True) if mirror
                                                       else None, None, need)
        rows, n_c, n_s = SparseRows(idx, w, compact=False), samples_t.shape[0], self.n_samples

        def spread(read):   # (…, rows searched) -> (…, searched.size), 0 where not searched
            if subset is None:
                return read
            full = np.zeros(read.shape[:-1] + (searched.size,))
            full[..., subset] = read
            return full
        if maps is None:
            values = spread(rows.apply(samples_t))
            values = np.take(values, src, axis=1)
        else:
            key = (mirror, reflect)
            heavy, light, flat = self._map_reads(key)
            if key not in variants:   # the samples through each map: (maps · C, N) of the heavy ones
                through = lambda m: np.take(samples_t, maps[m * n_s:(m + 1) * n_s], axis=1)
                variants[key] = (np.concatenate([through(m) for m in heavy]), [through(m) for m, _ in light])
            ext, ext_light = variants[key]
            read = [spread(rows.apply(ext).reshape(len(heavy), n_c, -1)).transpose(1, 0, 2).reshape(n_c, -1)]
            number = None
            if subset is not None:   # (a searched point's row among the subset's, −1: not searched)
                number = np.full(searched.size, -1)
                number[subset] = np.arange(subset.size)
            for (_, few), x in zip(light, ext_light):
                if number is None:
                    read.append(SparseRows(idx[few], w[few], compact=False).apply(x))
                    continue
                at = number[few]
                part = np.zeros((n_c, few.size))
                if np.any(at >= 0):
                    part[:, at >= 0] = SparseRows(idx[at[at >= 0]], w[at[at >= 0]], compact=False).apply(x)
                read.append(part)
            read = np.concatenate(read, axis=1) if len(read) > 1 else read[0]
            values = np.empty((n_c, src.size))
            for c in range(n_c):
                np.take(read[c], flat, out=values[c])
        if g is not None:  # measured samples read themselves (long slices are searched at a stride)
            hits = g.key(False)
            if hits not in self._hits:
                self._hits[hits] = sample_hits(g, self._az)
            for at, hit in self._hits[hits]:
                values[:, at] = samples_t[:, g.sample_index[hit]]
        return values

    def _map_reads(self, key):
        """(heavy, light, flat) for :meth:`_block_values`, cached: the sample maps many searched
        rows are read through (``heavy``: every row applied through each), the others with the
        few rows read through them (``light``: [(map, rows)]; at α = β = 180° four of six maps
        serve under 400 of 129 600 points), and where each grid point's value is among the
        values of the heavy maps (map by map), then of the light ones."""
        if ("reads",) + key not in self._orbit_cache:
            src, code, maps = self._orbit_maps(*key)
            n_rows = self._orbits(*key)[2].size
            reads = [(m, np.flatnonzero(code == m)) for m in range(maps.size // self.n_samples)]
            reads = [(m, at, np.unique(src[at])) for m, at in reads if at.size]
            heavy = [m for m, _, few in reads if few.size > n_rows // 4] or [reads[0][0]]
            light, start, flat = [], len(heavy) * n_rows, np.empty(src.size, dtype=np.intp)
            for m, at, few in reads:
                if m in heavy:
                    flat[at] = heavy.index(m) * n_rows + src[at]
                else:
                    flat[at] = start + np.searchsorted(few, src[at])
                    light.append((m, few))
                    start += few.size
            self._orbit_cache[("reads",) + key] = heavy, light, flat
        return self._orbit_cache[("reads",) + key]

    def _orbit_maps(self, mirror, reflect):
        """(src, code, maps) of :meth:`_orbits`, cached: grid point p reads searched row src[p]
        through the sample map maps[code[p] · N:(code[p] + 1) · N] (None: all the identity)."""
        key = ("maps", mirror, reflect)
        if key not in self._orbit_cache:
            turned, back, _, via, again, images = self._orbits(mirror, reflect)
            src = again[back] if images else back
            first = np.zeros(back.size, dtype=np.intp) if not images else via[back]
            turn = np.zeros(back.size, dtype=bool) if turned is None else turned
            ident = np.arange(self.n_samples)
            table = [ident] + list(images)
            if turned is not None:
                table += [self._half_turn[0][m] for m in table]
            code = first + turn * (len(images) + 1)
            maps = None if len(table) == 1 else np.concatenate(table)
            self._orbit_cache[key] = (src, code, maps)
        return self._orbit_cache[key]

    def _orbits(self, mirror, reflect):
        """How :meth:`_block_rows` reads a subspace from the points it searches (the same for
        every subspace of the grid with the same ``mirror`` and ``reflect``, cached):
        (turned, back, searched, via, again, images).  With "own" points one per orbit of the
        turn and the mirror, point p reads own point ``back[p]`` (turned by π where
        ``turned[p]``), and own point q reads point ``searched[again[q]]`` (grid numbers) through
        ``images[via[q] − 1]``'s sample map where ``via[q]`` > 0."""
        key = (mirror, reflect)
        if key in self._orbit_cache:
            return self._orbit_cache[key]
        n_p = self.grid.phi.size
        i, j = np.divmod(np.arange(n_p * n_p), n_p)
        orbit = [(i, j, False)]
        if mirror:
            orbit.append((j, i, False))
        if self._half_turn is not None:
            orbit += [(self._half_turn[1][a], self._half_turn[1][b], True) for a, b, _ in orbit]
        codes = np.stack([a * n_p + b for a, b, _ in orbit])
        pick = codes.argmin(axis=0)
        source = codes[pick, np.arange(codes.shape[1])]
        turned = np.array([t for _, _, t in orbit])[pick]
        own, back = np.unique(source, return_inverse=True)
        searched, via, again, images = own, None, None, []
        if self._reflection is not None and reflect:  # join own points that are reflections of each other
            flip_s, flip_a = self._reflection
            a, b = np.divmod(own, n_p)
            images = [(flip_a[a] * n_p + flip_a[b], flip_s)]
            if self._half_turn is not None:
                turn_s, turn_a = self._half_turn
                images.append((flip_a[turn_a[a]] * n_p + flip_a[turn_a[b]], flip_s[turn_s]))
            cand = np.stack([own] + [c for c, _ in images])
            cand = np.where(np.isin(cand, own), cand, n_p * n_p)
            via = cand.argmin(axis=0)
            searched, again = np.unique(cand[via, np.arange(own.size)], return_inverse=True)
        self._orbit_cache[key] = out = (turned if turned.any() else None, back, searched, via, again,
                                        [samples for _, samples in images])
        return out

    def _direction_setup(self):
        """The evidence of ``direction_ratio``: every slice of every subspace with two or more slices
        predicted without itself by the half-vector rows and by the direction metric's rows, as
        (subspace number of each left-out sample, left-out samples, (idx, w) of the rows, (idx, w) of
        the direction rows, number of subspaces, (the rows' segments among the evidence's
        (:meth:`_segment_errors`), their subspace numbers)); None without such slices."""
        own, segments = {}, []
        for k, (key, rule, left, idx, w) in enumerate(self._segments):
            if rule is None:
                own.setdefault(key, []).append((left, idx, w))
                segments.append((k, key))
        shepard = shepard_parameters(dict(self.params, **DIRECTION_METRIC))
        parts, number = [], {}   # number: each tested subspace's number among them
        for a, b, _ in self.blocks:
            points = self._loo_points(a, b)
            if points is None:
                continue
            phi_i, phi_v, labels, _ = points
            # (without segments, all ratios 0: the rows' own left-out rows)
            mine = own.get((a, b)) or [seg[1:] for seg in self._loo_rows(a, b)]
            d_idx, d_w = rows_from(self._slices, to_cartesian(self._t[a], phi_i), to_cartesian(self._t[b], phi_v),
                                   shepard, exclude_points=labels, **self._options)
            left = np.concatenate([m[0] for m in mine])
            number[(a, b)] = len(parts)
            parts.append((left, (np.concatenate([m[1] for m in mine]), np.concatenate([m[2] for m in mine])),
                          (d_idx, d_w)))
        if not parts:
            return None
        sub = np.concatenate([np.full(left.size, n) for n, (left, _, _) in enumerate(parts)])
        own_segments = (np.array([k for k, _ in segments], dtype=np.intp),
                        np.array([number[key] for _, key in segments], dtype=np.intp))
        return (sub, np.concatenate([left for left, _, _ in parts]), front.padded_rows([rows for _, rows, _ in parts]),
                front.padded_rows([rows for _, _, rows in parts]), len(parts), own_segments)

    def _direction_choice(self, samples_t, choices):
        """(switch to the direction metric?, the choices to pass on, :meth:`_segment_errors` where
        computed): from the evidence (``choices`` None: the direction rows' squared left-out error,
        summed over each subspace's slices, below the rows' in total and below ``direction_ratio``
        times theirs in the geometric mean over the subspaces) or from :data:`DIRECTION_CHOICE`
        among ``choices``."""
        if choices is not None:
            items = frozenset(dict(choices).items())
            if DIRECTION_CHOICE in items and self._direction is None:
                raise BRDFSlicesError("the choices ask for halfvector's direction metric, which direction_ratio = 0 "
                                      "turns off: set direction_ratio > 0")
            return DIRECTION_CHOICE in items, items - {DIRECTION_CHOICE}, None
        if not self._direction_tested:
            return False, None, None
        if self._direction_evidence is None:
            self._direction_evidence = self._direction_setup() or ()
        if not self._direction_evidence:
            return False, None, None
        sub, left, rows, direction, n_sub, (own, own_sub) = self._direction_evidence
        segments = self._segment_errors(samples_t.T)   # (all: the rows' errors too; reused by the apply)
        err = [np.bincount(own_sub, segments[own], minlength=n_sub) if segments is not None
               else np.bincount(sub, _left_out_error(samples_t, *rows, left), minlength=n_sub)]
        # every DIRECTION_PROBE-th direction row first: squared errors are ≥ 0, so where these alone
        # exceed the rows' total (with a margin for the sums' rounding) the test fails, the rest unread
        if self._direction_probe is None:
            self._direction_probe = tuple(np.ascontiguousarray(a[::DIRECTION_PROBE]) for a in direction + (left,))
        if _left_out_error(samples_t, *self._direction_probe).sum() > err[0].sum() * (1.0 + 1e-9):
            return False, None, segments
        err.append(np.bincount(sub, _left_out_error(samples_t, *direction, left), minlength=n_sub))
        total = err[0].sum(), err[1].sum()
        floor = 1e-12 * (total[0] + total[1]) + 1e-300
        ratio = np.log((err[1] + floor) / (err[0] + floor))
        mean = np.exp(ratio.sum() / ratio.size)   # (np.mean's sum and division)
        return bool(total[1] < total[0] and mean < float(self.params["direction_ratio"])), None, segments

    def _direction_operator(self):
        """The half-vector operator of the same geometry with :data:`DIRECTION_METRIC` (built when
        first chosen)."""
        if self._direction_op is None:
            from . import KEEP_LIMIT_BYTES
            params = dict(self.params, **DIRECTION_METRIC, direction_ratio=0.0)
            # (kept too only while both operators' rows stay within the limit prepare keeps rows by)
            keep = self.keep and 2 * self.nbytes <= KEEP_LIMIT_BYTES
            self._direction_op = HalfVectorOperator(self._direction, params, keep)
        return self._direction_op

    def _evidence_setup(self, geoms, group_s, az, t, params):
        """The alternatives and the evidence to choose them, per subspace with θi, θv > 0 and
        two or more slices: every slice predicted without itself by the half-vector rows, by
        the linear rule from the subspace's other slices (facts §5) and, for the axial slice
        where θi ≠ θv, by the isotropic rule from the diagonal slice."""
        self.ratios = {rule: float(params[f"{rule}_ratio"]) for rule in RULES}
        self._alternatives, self._combined, self._stacked, self._read = {}, {}, None, None
        self._segments = []      # (key, rule or None for the half-vector rows, left, idx, w)
        self._loo_axial = {}     # (a, b): (samples, (idx, w), its segment) of the axial slice predicted without it
        self._alt_rows = {}
        self.front_band = np.radians(float(params["front_band"]))
        self._checked = set()
        if not any(self.ratios.values()):
            return
        for a, b, start in self.blocks:
            g = geoms.get((a, b))
            if t[a] == 0.0 or g is None or len(g.slices) < 2:
                continue
            block = np.arange(start, start + self.grid.phi.size ** 2)
            lines = g.slices
            for k, (line, left, h_idx, h_w) in enumerate(self._loo_rows(a, b)):
                phi_v = line.samples.phi_v
                phi_i = line.phi_i(phi_v)
                self._segments.append(((a, b), None, left, h_idx, h_w))
                if line.samples is g.axial:   # the front rule's evidence reads the same prediction
                    self._loo_axial[(a, b)] = (left, (h_idx, h_w), len(self._segments) - 1)
                if self.ratios["linear"] > 0:
                    idx, w = blend_many([project(o, phi_i, phi_v) for j, o in enumerate(lines) if j != k])
                    self._segments.append(((a, b), "linear", left, g.sample_index[idx], w))
                if (self.ratios["isotropic"] > 0 and k == 0 and a != b and g.axial is not None
                        and g.diagonal is not None):
                    idx, w = isotropic_rows(g, phi_i, phi_v)
                    self._segments.append(((a, b), "isotropic", left, g.sample_index[idx], w))
            for rule, where in self._alternative_rules(a, b).items():
                self._alt_rows.setdefault(rule, {})[(a, b)] = block[where]

    def _alternative_table(self, rule):
        """The kept rows of ``rule`` wherever it may replace the half-vector rows, built when a
        subspace first chooses it."""
        if rule not in self._alternatives:
            starts = {(a, b): start for a, b, start in self.blocks}
            parts, maps = [], []
            for (a, b), rows in self._alt_rows[rule].items():
                where = rows - starts[(a, b)]
                idx, w = self._alternative(rule, a, b)
                parts.append((SparseRows(idx[where], w[where]), self._geoms[(a, b)].sample_index))
                maps.append(rows)
            self._alternatives[rule] = SparseRows.concatenate(parts, maps, self._rows.n_rows)
        return self._alternatives[rule]

    def _alternative_rules(self, a, b):
        """{rule: rows of the block it may replace} for the subspace (a, b)."""
        g, n_p = self._geoms[(a, b)], self.grid.phi.size
        everywhere = np.ones(n_p * n_p, dtype=bool)
        rules = {"linear": everywhere} if self.ratios["linear"] > 0 else {}
        if g.axial is not None and g.diagonal is not None and self.ratios["isotropic"] > 0:
            if a != b:
                rules["isotropic"] = everywhere
            elif self.front_band > 0:
                rules["front"] = np.abs(wrap(self._az.phi_i - self._az.phi_v)) <= self.front_band + 1e-9
        return rules

    def _alternative(self, rule, a, b):
        """(idx, w) of every row of the block (a, b) by ``rule``, in local sample numbers."""
        g, az = self._geoms[(a, b)], self._az
        if rule == "linear":
            return build_subspace(linear, g, az, {})
        return exact_samples(g, az, *(np.array(x) for x in isotropic_rows(g, az.phi_i, az.phi_v)))

    def choices(self, samples):
        """{(a, b): rule} for the subspaces where an alternative rule predicts the subspace's
        own left-out slices better than the half-vector rows by its ratio (mean squared error):

        * ``isotropic`` (a < b): the left-out axial slice at least 1/isotropic_ratio times
          better — the subspace behaves isotropically and its diagonal slice is read along
          φi − φv = const;
        * ``linear``: all left-out slices, by linear_ratio — the subspace is better read from its
          own slices than from its neighbours (so the default does not lose to the original
          method where the plan or the material makes that so);
        * with ``direction_ratio``, :data:`DIRECTION_CHOICE` and the choices of the direction
          metric's operator where its evidence chose it (:meth:`_direction_choice`).
        """
        samples_t = channel_major(samples, self.n_samples)
        switch, _, err = self._direction_choice(samples_t, None)
        if switch:
            return self._direction_operator().choices(samples) | {DIRECTION_CHOICE}
        return self._choose(samples, err)[0]

    def _choose(self, samples, err=None):
        """(:meth:`choices`, the squared error of each left-out prediction (segment), summed over
        its samples and channels, or None): the front rule's evidence reads the rows' errors on
        the axial slices from it (``err``: :meth:`_segment_errors` of ``samples``, all or those
        read, if computed)."""
        err = self._segment_errors(samples, only_read=True) if err is None else err
        if err is None:
            return frozenset(), None
        _, _, _, _, groups, members, own, group_starts = self._stacked
        if not groups:
            return frozenset(), err
        # per (subspace, rule): the alternative's error and the half-vector rows' on the same slices
        alt, mine = np.add.reduceat(err[members], group_starts), np.add.reduceat(err[own], group_starts)
        chosen = {}
        for (key, rule), e, e_own in zip(groups, alt.tolist(), mine.tolist()):
            if e < self.ratios[rule] * e_own and chosen.get(key) != "isotropic":
                chosen[key] = rule
        # the front view of θi = θv (|φi − φv| ≤ front_band) by the isotropic rule where the
        # neighbouring subspaces (a−1, a) and (a, a+1) that were checked all chose it
        for key in self._alt_rows.get("front", {}):
            a = key[0]
            votes = [chosen.get(k) == "isotropic" for k in ((a - 1, a), (a, a + 1)) if k in self._checked]
            if votes and all(votes):
                chosen[key] = "front"
        return frozenset(chosen.items()), err

    def _segment_errors(self, samples, only_read=False):
        """Squared error of each left-out prediction (segment) of (N, C) ``samples``, summed over
        its samples and channels (None without segments); ``only_read``: of the segments the
        choices and the front rule's evidence read, 0 for the others (e.g. the rows' predictions
        of diagonal slices where no linear rule is offered)."""
        if not self._segments:
            return None
        if self._stacked is None:
            self._stack_segments()
        starts, left, idx, w, which = self._read_segments() if only_read else self._stacked[:4] + (None,)
        if not starts.size:   # (nothing read: no rule offered and no evidence for the front rule)
            return np.zeros(len(self._segments))
        values = np.ascontiguousarray(np.asarray(samples, dtype=np.float64).T)   # channel-major (C, N)
        miss = np.einsum("pk,cpk->cp", w, values.take(idx, axis=1))
        miss -= values.take(left, axis=1)
        err = np.add.reduceat(np.square(miss, out=miss), starts, axis=1).sum(axis=0)
        if which is None:
            return err
        out = np.zeros(len(self._segments))
        out[which] = err
        return out

    def _read_segments(self):
        """(starts, left-out samples, idx, w, segment numbers) of :meth:`_stack_segments`' stack
        cut to the segments :meth:`_choose` and the front rule's evidence read (cached)."""
        if self._read is None:
            starts, left, idx, w, _, members, own = self._stacked[:7]
            evidence = self._front._evidence_segments
            which = np.unique(np.concatenate([members, own] + ([] if evidence is None else [evidence])))
            sizes = np.diff(np.append(starts, left.size))[which]
            rows = np.concatenate([np.zeros(0, np.intp)] + [np.arange(a, a + n) for a, n in zip(starts[which], sizes)])
            self._read = (np.cumsum(np.append(0, sizes))[:-1], left[rows], idx[rows], w[rows], which)
        return self._read

    def _stack_segments(self):
        """Every left-out prediction as one gather: (segment starts, left-out samples, idx, w,
        [(key, rule)], the segments of each (key, rule) one after another, the half-vector
        segment of the same slice for each, where each (key, rule) starts)."""
        segs = self._segments
        self._checked = {seg[0] for seg in segs if seg[1] == "isotropic"}
        width = max(seg[3].shape[1] for seg in segs)
        pad = lambda x: np.pad(x, ((0, 0), (0, width - x.shape[1])))
        starts = np.cumsum([0] + [seg[2].size for seg in segs])[:-1]
        cat = lambda j: np.concatenate([pad(seg[j]) for seg in segs])
        own_of, groups, last = np.arange(len(segs)), {}, -1
        for k, (key, rule, _, _, _) in enumerate(segs):
            if rule is None:
                last = k
            else:
                own_of[k] = last
                groups.setdefault((key, rule), []).append(k)
        # (no group: no alternative rule offered anywhere, e.g. a device plan of equal-elevation pairs)
        members = np.array([k for m in groups.values() for k in m], dtype=np.intp)
        group_starts = np.cumsum([0] + [len(m) for m in groups.values()])[:-1].astype(np.intp)
        self._stacked = (starts, np.concatenate([seg[2] for seg in segs]), cat(3), cat(4), list(groups), members,
                         own_of[members], group_starts)

    def _checked_choices(self, choices):
        """``choices`` as :meth:`choices` returns them, each rule one this operator has for
        that subspace."""
        chosen = frozenset(dict(choices).items())
        for key, rule in chosen:
            if key not in self._alt_rows.get(rule, {}):
                raise BRDFSlicesError(f"halfvector has no rule {rule!r} for the subspace {key}")
        return chosen

    def isotropic_subspaces(self, samples):
        """Grid index pairs (a, b), a < b, read by the isotropic rule (:meth:`choices`)."""
        return frozenset(key for key, rule in self.choices(samples) if rule == "isotropic")

    def rows_for(self, chosen):
        """The rows with the chosen alternative rules in their subspaces (cached per choice)."""
        if not chosen:
            return self._rows
        rows = self._combined.get(chosen)
        if rows is None:
            rows = self._rows
            for rule in RULES + ("front",):
                mask = np.zeros(self._rows.n_rows, dtype=bool)
                for key, covered in self._alt_rows.get(rule, {}).items():
                    if (key, rule) in chosen:
                        mask[covered] = True
                if mask.any():
                    rows = rows.select(mask, self._alternative_table(rule))
            self._combined[chosen] = rows
            while len(self._combined) > 16:
                self._combined.pop(next(iter(self._combined)))
        return rows

    def orbit_rows(self, chosen):
        """:meth:`rows_for` as :class:`.operator.OrbitRows` over the whole table (the lower triangle
        read from the upper, the symmetries of :meth:`_orbits` from one representative; cached)."""
        rows = self._orbit_rows.get(chosen)
        if rows is None:
            n_t, n_p = self._t.size, self.grid.phi.size
            table = np.empty((n_t, n_p, n_t, n_p), dtype=np.intp)
            for a, b, start in self.blocks:
                block = np.arange(start, start + n_p * n_p).reshape(n_p, n_p)
                table[b, :, a, :] = block.T
                table[a, :, b, :] = block
            perms = [p[0] for p in (self._half_turn, self._reflection) if p is not None]
            rows = self._orbit_rows[chosen] = OrbitRows(self.rows_for(chosen), self.n_samples, perms, table.ravel())
            while len(self._orbit_rows) > 16:
                self._orbit_rows.pop(next(iter(self._orbit_rows)))
        return rows

    def _front_choice(self, rules, accepted):
        """({subspace the front rule reads: its weight}, {subspace: local points it leaves}): it
        refines the isotropic rule, and a chosen ``front`` band keeps its isotropic reading."""
        keys = {key: w for key, w in accepted.items() if rules.get(key) in (None, "isotropic", "front")}
        starts = {(a, b): start for a, b, start in self.blocks}
        exclude = {}
        for key in keys:
            if rules.get(key) == "front":
                exclude[key] = np.zeros(self.grid.phi.size ** 2, dtype=bool)
                exclude[key][self._alt_rows["front"][key] - starts[key]] = True
        return keys, exclude

    def _apply_plan(self, chosen, orbit, keys, exclude, n_c, lifted=frozenset()):
        """How the kept apply reads the table for these choices (cached): the representatives of
        the rows still read (:meth:`.operator.OrbitRows.restrict`: not those of points the front
        rule replaces whole), their count of value rows, each table point's row of the values
        (the rule's readings, then the rows, then the blends) and the blends' (row, reading, mix
        per channel (``n_c``), bounds of each subspace of ``kept_keys``: the blends run by subspace,
        ``front_lift_ramp``'s reach at each: blended in the subspaces ``lifted``)."""
        weighted = frozenset(k for k, w in keys.items() if w < 1.0)   # the evidence's weights: blended points
        key = (chosen, frozenset(keys), frozenset(exclude), weighted, n_c, lifted)
        plan = self._plans.get(key)
        if plan is None:
            src, at, mirror, mix, owner, guard = self._front.selection(keys, exclude)
            weighted_owner = [k for k, sub in enumerate(self._front.kept_keys) if sub in weighted]
            lifted_owner = [k for k, sub in enumerate(self._front.kept_keys) if sub in lifted]
            whole = (mix >= 1.0) & ~np.isin(owner, weighted_owner) & ((guard == 0) | ~np.isin(owner, lifted_owner))
            needed = np.ones(orbit._source.size, dtype=bool)
            needed[at[whole]] = needed[mirror[whole]] = False
            groups, n_reps, source = orbit.restrict(needed)
            n_rows, n_v = n_reps * orbit.perms.shape[0], self._front.n_values
            source += n_v
            part = np.flatnonzero(~whole)
            part = part[np.argsort(owner[part], kind="stable")]   # by subspace: its weight scales a run
            share = np.repeat(mix[part, None], n_c, axis=1)   # per value (no broadcast over a short axis)
            runs = np.concatenate([[0], np.cumsum(np.bincount(owner[part], minlength=len(self._front.kept_keys)))])
            taper = (source[at[part]], src[part], share, runs, guard[part])
            source[at[whole]] = source[mirror[whole]] = src[whole]
            source[at[part]] = source[mirror[part]] = n_v + n_rows + np.arange(part.size)
            plan = self._plans[key] = (groups, n_rows, source, taper)
            while len(self._plans) > 16:
                self._plans.pop(next(iter(self._plans)))
        return plan

    @property
    def nbytes(self):
        return (0 if self._rows is None else self._rows.nbytes) + (0 if self._direction_op is None
                                                                   else self._direction_op.nbytes)

    def apply(self, samples, measurement=None, choices=None):
        """Reconstruct the full table (θi, φi, θv, φv, C) from (N, C) samples.

        ``choices`` ({(a, b): rule} or its items, as :meth:`choices` returns) applies those rule
        choices instead of choosing from ``samples`` (the self-check's bootstrap keeps the
        choices made on the real measurement).  Where the direction metric is chosen (by its
        evidence, or :data:`DIRECTION_CHOICE` among ``choices``) the whole apply is that of the
        direction metric's operator (:meth:`_direction_operator`).  Without kept rows (very fine grids) each
        subspace's rows are searched, applied and dropped in turn, so memory stays near the size
        of the output."""
        samples_t = channel_major(samples, self.n_samples)
        switch, choices, errors = self._direction_choice(samples_t, choices)
        if switch:
            return self._direction_operator().apply(samples, measurement, choices)
        n_c, n_p = samples_t.shape[0], self.grid.phi.size
        if choices is None:
            chosen, errors = self._choose(samples_t.T, errors)
        else:   # (the rows' left-out errors still give the front rule's evidence, as without given choices)
            chosen, errors = self._checked_choices(choices), self._segment_errors(samples_t.T)
        rules = dict(chosen)
        samples_c = np.ascontiguousarray(samples_t.T)

        if self.keep:  # C-contiguous (θi, φi, θv, φv, C): one gather from [rule | rows | blends]
            orbit, n_v = self.orbit_rows(chosen), self._front.n_values
            if not n_v:
                return orbit.apply(samples_c).reshape(self.grid.shape + (n_c,))
            values = np.empty((n_v + orbit.n_slots * orbit.perms.shape[0] + self._front.n_taper, n_c))
            self._front.values_into(samples_c, values[:n_v], samples_t=samples_t)
            lifts = {}
            keys, exclude = self._front_choice(rules, self._front.accepted(samples_c, values[:n_v], errors, lifts))
            lifted = frozenset(k for k, w in lifts.items() if w < 1.0)
            groups, n_rows, source, taper = self._apply_plan(chosen, orbit, keys, exclude, n_c, lifted)
            orbit.values(samples_c, values[n_v:n_v + n_rows], groups)
            if lifted:   # the rule's share where it carries the lobe upwards (front_lift_ramp)
                contrast = None
                if self._front.contrasting:   # read again with the contrast (only where a lift weighs)
                    contrast = np.empty(n_v)
                    self._front.values_into(samples_c, values[:n_v], contrast)
                lift = np.repeat([lifts.get(sub, 1.0) for sub in self._front.kept_keys], np.diff(taper[3]))
                share = self._front.lift_share(taper[4], lift, None if contrast is None else contrast[taper[1]])
                taper = taper[:2] + (taper[2] * share[:, None], taper[3])
            blend_taper(values, n_v + n_rows, taper, np.array([keys.get(sub, 1.0) for sub in self._front.kept_keys]))
            return values.take(source, axis=0).reshape(self.grid.shape + (n_c,))
        lifts = {}
        keys, exclude = self._front_choice(rules, self._front.accepted(samples_c, errors=errors, lifts=lifts))
        out = small_pages(np.empty((n_c,) + self.grid.shape))
        variants = {}

        def stream(block):   # subspace by subspace, on STREAM_THREADS threads (numpy releases the GIL)
            a, b, start = block
            rule = rules.get((a, b))
            part, replaced = self._stream_rules(block, rule, keys, exclude, lifts, samples_c)
            values = self._block_values(a, b, samples_t, variants, replaced)
            if rule is not None:
                where = self._alt_rows[rule][(a, b)] - start
                idx, w = self._alternative(rule, a, b)
                values[:, where] = SparseRows(idx[where], w[where]).apply(
                    samples_t[:, self._geoms[(a, b)].sample_index])
            if (a, b) in keys:
                self._front.put(values, part)
            place_block(out, a, b, values.reshape(n_c, n_p, n_p))

        with ThreadPoolExecutor(STREAM_THREADS) as pool:
            list(pool.map(stream, self.blocks))
        return np.moveaxis(out, 0, -1)


def _left_out_error(samples_t, idx, w, left):
    """Squared error of each left-out prediction Σ_k w[p, k] · s[idx[p, k]] of the sample ``left[p]``,
    channels summed, from channel-major (C, N) samples."""
    miss = np.einsum("pk,cpk->cp", w, samples_t.take(idx, axis=1))
    miss -= samples_t.take(left, axis=1)
    return np.square(miss, out=miss).sum(axis=0)


def small_pages(a):
    """``a`` (not yet written), its memory mapped in base pages where the kernel can be told
    (Linux: madvise MADV_NOHUGEPAGE over its whole pages; numpy asks for transparent huge pages for
    arrays of 4 MiB and more).  The streamed output is written once: here first touching the fine
    grid's 796 MB in huge pages cost 4–7 s of system CPU when the machine's free memory had to be
    assembled into huge pages, in base pages 0.3 s (``benchmarks/fine_grid_phases.py``)."""
    advise = getattr(mmap, "MADV_NOHUGEPAGE", None)
    if advise is None or not sys.platform.startswith("linux") or a.nbytes < 1 << 24:
        return a
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        start = -(-a.ctypes.data // mmap.PAGESIZE) * mmap.PAGESIZE
        end = (a.ctypes.data + a.nbytes) // mmap.PAGESIZE * mmap.PAGESIZE
        libc.madvise(start, end - start, advise)   # (advice only: a failure changes nothing)
    except (OSError, AttributeError):
        pass
    return a


def place_block(out, a, b, block):
    """Write the subspace (a, b)'s (C, n, n) values into ``out`` (C, θi, φi, θv, φv) and, a ≠ b,
    its transpose into (b, a) (reciprocity).  Here the output's pages are first touched: on the
    fine grid that is most of this step's time, system time for fresh memory (0.3–7 s of CPU on
    this machine's VM, whatever the order of the writes; ``benchmarks/fine_grid_phases.py``)."""
    out[:, a, :, b, :] = block
    if a != b:
        out[:, b, :, a, :] = block.transpose(0, 2, 1)


def blend_taper(values, start, taper, weights=None):
    """values[start:start + n] = rows + mix · w · (rule − rows) at the taper points, ``taper`` of
    :meth:`HalfVectorOperator._apply_plan` (their rows, rule readings, mix, each kept subspace's
    run of points), w the evidence's ``weights`` per kept subspace (1 where not given): its run
    scaled in place where w < 1."""
    if taper[0].size:
        blend, read = values[start:start + taper[0].size], values[:start]
        # (read from the rows before ``start``: out not overlapping the input, no temporary copy of it;
        # indices in range: no buffering)
        read.take(taper[0], axis=0, out=blend, mode="clip")
        diff = read.take(taper[1], axis=0)
        diff -= blend
        diff *= taper[2]
        bounds = taper[3]
        for k in [] if weights is None else np.flatnonzero(weights < 1.0):
            diff[bounds[k]:bounds[k + 1]] *= weights[k]
        blend += diff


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


def reflection(measurement, wi, wv, group):
    """(sample map, grid azimuth map) of the reflection φ -> β − φ of light and view, or None
    unless it maps every sample to a sample of the same slice and the grid's azimuths to grid
    azimuths (α = 0 or 180° and samples placed symmetrically).  D² is invariant under it (it
    preserves every dot product and elevation)."""
    c = np.radians(measurement.beta)
    flip = lambda w: np.stack([np.cos(c) * w[:, 0] + np.sin(c) * w[:, 1], np.sin(c) * w[:, 0] - np.cos(c) * w[:, 1],
                               w[:, 2]], axis=1)
    samples = _sample_map(wi, wv, flip(wi), flip(wv), group)
    azimuths = _azimuth_map(measurement.grid.phi, measurement.beta - measurement.grid.phi)
    return None if samples is None or azimuths is None else (samples, azimuths)


def _azimuth_map(phi, image):
    """Grid index of each azimuth ``image`` (degrees), or None unless all are grid azimuths."""
    phi, image = np.mod(np.asarray(phi, dtype=np.float64), 360.0), np.mod(image, 360.0)
    k = np.searchsorted(phi, image) % phi.size
    for cand in (k, (k - 1) % phi.size):
        near = np.abs(np.mod(phi[cand] - image + 180.0, 360.0) - 180.0) < 1e-9
        k = np.where(near, cand, k)
    ok = np.abs(np.mod(phi[k] - image + 180.0, 360.0) - 180.0) < 1e-9
    return k if ok.all() else None


def _sample_map(wi, wv, wi_image, wv_image, group):
    """Sample number of each image configuration (same slice), or None unless every image is a
    sample."""
    key = lambda a, b: np.concatenate([np.round(np.concatenate([a, b], axis=1) * 1e8), group[:, None]], axis=1)
    both = np.concatenate([key(wi, wv), key(wi_image, wv_image)])
    # equal rows grouped (np.unique(axis=0)'s first index and inverse, by a stable lexsort: faster)
    order = np.lexsort(both.T[::-1])
    rows = both[order]
    new = np.ones(order.size, dtype=bool)
    new[1:] = np.any(rows[1:] != rows[:-1], axis=1)
    first, inverse = order[new], np.empty(order.size, dtype=np.intp)
    inverse[order] = np.cumsum(new) - 1
    n = wi.shape[0]
    target = first[inverse[n:]]
    # (every sample its own row: a bincount, not np.unique's hash table, 0.07 s on the fine grid)
    if np.any(target >= n) or np.bincount(inverse[:n]).max(initial=0) > 1:
        return None
    image = np.concatenate([wi_image, wv_image], axis=1)
    if np.max(np.abs(np.concatenate([wi, wv], axis=1)[target] - image)) > 1e-9:
        return None
    return target


def shepard_parameters(params):
    return (params["sigma_h"], params["sigma_e"], params["sigma_w"], params["sigma_d"], params["neighbours"],
            params["radius"])


def build(measurement, values, keep):
    if values["front_lift_ramp"] < 0 or values["front_evidence_neighbours"] not in (0, 1, 2, 3) \
            or not (values["front_lift_contrast"] == 0 or values["front_lift_contrast"] > 1):
        raise BRDFSlicesError("halfvector needs front_lift_ramp ≥ 0, front_lift_contrast 0 or > 1 and "
                              "front_evidence_neighbours 0, 1, 2 or 3")
    if not 0.0 <= values["front_evidence_snap"] < 0.5:
        raise BRDFSlicesError("halfvector needs 0 ≤ front_evidence_snap < 0.5")
    if values["isotropic_ratio"] < 0 or values["linear_ratio"] < 0 or values["direction_ratio"] < 0:
        raise BRDFSlicesError(f"halfvector needs isotropic_ratio ≥ 0, linear_ratio ≥ 0 and direction_ratio ≥ 0 "
                              f"(given {values['isotropic_ratio']:g}, {values['linear_ratio']:g}, "
                              f"{values['direction_ratio']:g})")
    if int(values["neighbours"]) < 1 or values["sigma_h"] <= 0 or values["sigma_e"] <= 0 or values["radius"] < 0 \
            or values["sigma_w"] <= 0 or values["sigma_d"] <= 0:
        raise BRDFSlicesError("halfvector needs neighbours ≥ 1, positive sigma_h, sigma_e, sigma_w, sigma_d and radius ≥ 0")
    return HalfVectorOperator(measurement, values, keep)
