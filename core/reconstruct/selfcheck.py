"""How far to trust a reconstruction, from the measurement alone (a parametric bootstrap).

Leaving data out of the measurement answers the wrong question: a left-out sample has its
slice neighbours 7.5° away, a left-out slice takes the very features with it (the specular
ridge of the α = 180° axial slice) that the real reconstruction has measured.  Either way
the figure hardly follows the truth (docs/accuracy.md, "Self-check").  So the self-check
asks the reconstruction ``R`` itself (B. Efron, "Bootstrap methods", Ann. Statist. 7, 1979:
the fitted model stands in for the unknown truth):

1. turn ``R`` about the normal (whole grid steps: exact on the grid), so the material's
   features move off the places the slices crossed;
2. measure the turned table along the measurement's own slices, with the diagonal family
   shifted by whole azimuth steps (β ± Δφ: the slices fall between the diagonal samples the
   data had, which an isotropic material, unchanged by any turn, needs to be tested at all);
3. reconstruct that measurement with the same method — with the rules it chose per subspace
   on the real data, if it chooses any — and compare with the turned ``R``.

The squared errors of three such bootstraps (``VARIANTS``: 60° and β + Δφ, 30° and β − Δφ,
120° and β + Δφ) are pooled per subspace.  In the equal-elevation subspaces θi = θv the real
diagonal slice measures the retro-reflection configuration ωi = ωv (φi = φv) exactly, where
retro-reflectors, velvets and back-scattering fabrics peak; the shifted slices miss it.  So
there the pooled error is the mean of those bootstraps and of the same turns measured without
the shift (``KEEP_VARIANTS``, which keep the measured azimuths and test only the turn), and
the stated ± widens by half the disagreement of the two (``WIDENING``, dB of whole-table PSNR):
the truth lies between a bootstrap that moves the measured retro peak off the slices and one
that keeps it.

Sampling-limited lobes (issue 12, second round).  R itself is a poor stand-in where the slices
do not resolve a lobe: in the θi = θv subspaces the axial slice (α = 180°) measures the mirror
line φi − φv = 180° (ωh = n), the diagonal (β = 180°) only every second azimuth line off it
(180° ± 2k Δφ), so the lines one step beside the mirror are never measured, and at grazing
elevations one step turns ωh by ~14°, more than a rough highlight's width.  R fills them with
values near those 2Δφ away (2–3× below the truth there on a rough GGX plastic, a wide fabric
and a woven cloth), and the bootstrap, reconstructing R, cannot see it.  So on the UTIA plan
the self-check pools (half and half, per subspace, unfitted) the errors of the bootstraps of R
and of a *sharpened* stand-in (:func:`sharpened`): R with those lines replaced by the geometric
mean of their neighbours, the measured mirror value and the next diagonal line — a log-linear
continuation of the measured peak, within 6 % of the truth there on that plastic and fabric,
40 % low on the cloth.  ``sharpening_db`` is the whole-table bootstrap PSNR of R less that of
the sharpened stand-in.

The front rule (:mod:`.front`) is left out of the bootstrap: ``halfvector`` is bootstrapped with
``front_ratio`` = 0 (:data:`BOOTSTRAP_PARAMS`; R is then the former method's reconstruction, linear
in the samples) and the offset is fitted against the truth of the method with the rule.  The rule's
factor B(D)/L(D) is data-dependent, and its bootstrap did not follow the truth: with it the bootstrap
PSNR moved by −3.8 to +5.5 dB on the tuning and demo sets while the true PSNR gained a steady
+2.6 ± 1.1 dB (metals' bootstraps fell, fabrics' rose more than their truth), a prediction spread of
3.4 dB; keeping the real measurement's evidence decisions (3.4 → 4.1 dB) or leaving the diagonal
unshifted (4.0 dB shifted alone, 5.0 dB unshifted alone) did not mend it (docs/accuracy.md).

Two blind spots of that design (issue 12, fourth round):

* Subspaces read by the isotropic rule (:meth:`.halfvector.HalfVectorOperator.choices`, kept in the
  bootstrap) are isotropic in R by construction, so a turned R is R again there and only the shifted
  diagonal is tested (a half-step interpolation error, ~1/16 of the slices' squared second
  differences) — blind to anisotropy the axial slice does not show (the woven cloths were 5–9 dB
  optimistic, now 3–7 dB).  So R is reconstructed without the isotropic choices (:data:`STAND_IN_PARAMS`: the
  rows read those subspaces from their neighbours, with the anisotropy the neighbours show), and the
  bootstrap still reconstructs with the choices made on the real data.
* The front rule's gain is carried by the offset as its mean on the tuning and demo sets.  How much
  the rule changes this table is measured: d, the mean squared difference between the method's
  reconstruction and R0, the one without the rule (``rule_change_db`` = peak²/d in dB).  If the
  rule's change were orthogonal to the error it leaves, the error without the rule would be the
  error with it plus d, so the rule could gain up to −10 log10(1 − q), q = d / (the predicted
  error of R0: bootstrap PSNR + :data:`CALIBRATION_UNRULED`), capped at q = :data:`RULE_CAP`; the
  stated ± widens by ``WIDENING`` × that room (``rule_room_db``; UTIA plan only).  On the velvets
  the rule changes the table by as much as R0's expected error (q ≈ 1, gain 4–14 dB), on the
  tuning set by a fifth of it (q ≈ 0.2); the gain itself is not predicted (on the tuning set it
  does not follow q), so the velvets stay 2–10 dB pessimistic, inside the widened ± but one.

The rule's gain per material (issue 12, fifth round).  The offset carries the rule's mean gain on
the tuning and demo sets (+2.6 dB); on sheens and velvets it gains 4–25 dB, and the figure was 12.5
and 4.8 dB pessimistic there.  The rule's own evidence (the left-out axial slice, rule and rows
blended against the rows alone) does not tell that gain (correlation −0.19 on tuning + demo: it
compares with rows that lack the slice, a median 20 dB worse than the rule, and the gain lies in
the θi = θv subspaces, which have no evidence).  What tells part of it is a second bootstrap, of the method *with*
its rules on R1 = its own result (the choices made on the real data kept): per subspace the
self-check takes the smaller of the rule-less pooled error and the ruled one times
10^(``RULED_PENALTY``/10) (:func:`combined`), so the ruled bootstrap counts only where it beats the
rule-less one by more than its optimism by consistency (R1 obeys the rule's premise better than the
truth).  The penalty is the one of a 0.5 dB grid with the least spread of true − bootstrap on tuning +
demo (6 dB): spread 2.31/2.48 → 1.96/2.36 dB, sheen +12.5 → +8.1 dB, velvet +4.8 → +2.7 dB, woven
−4.6 → −6.4 dB (docs/accuracy.md).  ``bootstrap_psnr_db`` is that combined figure; the rule's room is
still taken against the rule-less bootstrap, and the stated ± widens by ``WIDENING`` × the lift
(combined − rule-less bootstrap PSNR): the truth lies between the two, as for the retro disagreement
(unfitted).  Cost: twelve more applies.

The hidden error beside the axial line (issue 12, sixth round).  On cloths whose lobes live about the
yarn, not in ωh (microcylinder cloths, woven cloths), ``halfvector``'s rows read the lines beside the
α = 180° axial (mirror) line from other subspaces' samples of the same ωh, and err there; no left-out
slice tests it (the diagonal slice crosses the axial line at two of its positions), and R is consistent
with its rows, so the bootstrap misses it (microcylinder −5.3 dB optimistic).  ``linear`` reads those
lines from the subspace's own axial slice.  The *axial agreement* (:func:`axial_agreement`) compares the
two there: the mean squared difference of the method's result and ``linear``'s within
:data:`AXIAL_BAND` lines (15°) of the axial line, over the combined bootstrap's own error there, in dB.
On the tuning and demo sets, where the lobes are narrow in ωh and ``linear`` blurs them, it is
13–30 dB; on four of the five microcylinder cloths and every woven cloth 2–12 dB: the methods disagree
there hardly more than the bootstrap's error, a regime the calibration never saw.  The stated ± widens by ``WIDENING`` × the shortfall below the
fitted sets' least (:data:`AXIAL_AGREEMENT`, written by ``benchmarks/tune_selfcheck.py --write``; capped
at :data:`AGREEMENT_CAP`); the prediction itself is unchanged (the figure flags materials on both sides:
sheens and velvets, pessimistic, fall short too).  Microcylinder 3 → 4 of 5 inside, 72 → 75 of 79 over
the families of round six (``--round6``); UTIA plan with every elevation pair only, and not where
``halfvector`` switched to its direction metric (``direction_ratio``: that table agrees with
``linear`` beside the axial line by construction).  Cost: one ``linear`` reconstruction and the
bootstrap errors kept per azimuth line (:func:`line_sums`).

The hidden error above the swept elevations (issue 12, seventh round).  The lobe is read along the
slices whose half-vector elevation stays fixed (:func:`swept_elevations`: on the UTIA plan the axial
slices and those with θ = 0, up to 37.5°); above every one of them (:func:`extrapolated_lines`, the
(θ, θ) subspaces with θ ≥ 45° about the front line and their neighbours) the front rule carries the
lobe upwards and the rows read other subspaces' diagonal samples of the same ωh.  No left-out slice
tests it, and R, consistent with its rows, hides it from the bootstrap: on the cloths, fibres and
microflake volumes the true error there is 3–10 dB above the bootstrap's (family means; tuning + demo
10 dB below).
The *extrapolation agreement* (:func:`extrapolation_agreement`) is the axial agreement's figure over
those lines: the method's and ``linear``'s tables differ there 21–59 dB above the bootstrap's error on
tuning + demo, −2 to 20 dB on those families.  The ± widens by ``WIDENING`` × its shortfall below the fitted
sets' least (:data:`EXTRAPOLATION_AGREEMENT`, written by ``benchmarks/tune_selfcheck.py --write``; capped
at :data:`AGREEMENT_CAP`); the prediction is not moved: no figure of the slices tried follows the error
on tuning + demo (|correlation| ≤ 0.33: the rule's change there over the table's level, over the
predicted error or over the bootstrap's error; its lift of the level; the held-out slices' error there;
the region's share of the level; the rule's change elsewhere, for the sheens), a least-squares slope on
the agreement (+0.05 dB/dB) or the bootstrap's error there scaled by a fitted hidden factor leave the
cloths' bias and cover fewer materials (``--round7``).  UTIA plan only, and also where ``halfvector``
switched to its direction metric.  Cost: none but the bootstrap errors per azimuth line where the axial
agreement did not keep them (one ``linear`` reconstruction is shared with it).

Device mode (issue 12, the ``partial`` class: α = β = 180°, some elevation pairs unmeasured).  The
bootstrap reconstructs a turned R along the same plan, so in the pairs no slice measures it tests R
against R's own fill-in and sees none of the fill-in's error; on the generality families the figure was
3–16 dB optimistic.  Where that error lies: in the θ = 0 subspaces and the unmeasured mirror cells (on
the lafortune cloths, retro-reflectors, grooves and gratings 40–90 % of the true error is in the (0°, 0°)
subspace, one direction pair ωi = ωv = n that ``halfvector`` fills with ≈ 0 where the mirror values
measured at (45°, 45°) are 3–8).  Two figures widen the ±, each by :data:`PARTIAL_WIDENING` (1: neither
is a midpoint between two bootstraps as the retro disagreement is):

* the *unmeasured agreement* (:func:`unmeasured_agreement`): the method's and ``linear``'s tables differ
  over the unmeasured subspaces (:func:`unmeasured_subspaces`) 5.5–13.4 dB above the bootstrap's error
  there on tuning + demo, −3.6 to 13.4 dB on the families (velvets, sheens, microflakes lowest); its
  shortfall below the fitted sets' least (:data:`UNMEASURED_AGREEMENT`, capped at :data:`PARTIAL_CAP`) widens;
* the *mirror room* (:func:`mirror_gap`, :func:`mirror_room`): the measured mirror values bracket the
  unmeasured mirror cells (the value itself, constant in θ, and a microfacet lobe's cos²-scaled one); the
  table's distance from that bracket is error the data force and no bootstrap sees, and the ± widens by
  the dB it would cost the bootstrap's figure (0–6.3 dB on tuning + demo, up to 10 dB on lafortune).

The prediction is not moved: the figures tried (those two, the pair-out PSNR of
:func:`held_out_pairs`, the held-out slices) either do not follow the error on tuning + demo or, fitted
there (a least-squares slope on bootstrap − pair-out: spread 0.65 dB), cover fewer family materials
(``benchmarks/tune_selfcheck.py --partial``).  Device mode stays the weakest place of the self-check.

The bootstrap PSNR (whole table, peak = the measured maximum) is optimistic, because ``R``
is smoother than the truth; a per-method offset measured on the tuning and demo sets
(``benchmarks/tune_selfcheck.py``) turns it into the predicted PSNR, and the largest
prediction error there (less the widening) is the stated ±.

Blind spot: errors the method makes consistently, on R as on the truth, are invisible to the
bootstrap (R is consistent with its own interpolation).  On the woven cloths the prediction stays
4–9 dB optimistic (the ruled bootstrap, consistent with the rule, adds to it), most of it in the
grazing subspace θi = θv = 75° (docs/accuracy.md).

The older leave-one-slice-out figure is still reported as ``held_out_psnr_db`` (often below the
truth, not always: docs/accuracy.md; slices predicted from the rest with the method's own rule):

* ``halfvector``: the same Shepard rows (:func:`.halfvector.neighbour_rows`), over all samples
  except the left-out slice;
* ``linear``: the other slice read at the orthogonal projection (facts §5);
* ``stencil`` (where the hybrid/auto rule uses it): the other slice at the point with the
  same half-vector azimuth (eq. 4–5).
"""

import warnings

import numpy as np

from ..errors import BRDFSlicesError
from ..measurement import SliceMeasurement
from . import hybrid, stencil
from .geometry import subspace_geometries
from .halfvector import neighbour_rows, sample_directions, shepard_parameters
from .operator import project_onto_slice
from .reciprocal import fold_twins

__all__ = ["selfcheck", "bootstrap", "bootstrap_errors", "pooled_errors", "sharpened", "held_out_errors",
           "CALIBRATION", "CALIBRATION_OTHER", "CALIBRATION_UNRULED", "BOOTSTRAP_PARAMS", "STAND_IN_PARAMS",
           "RULE_CAP", "RULED_PENALTY", "rule_room", "combined", "line_sums", "axial_agreement",
           "agreement_shortfall", "AXIAL_AGREEMENT",
           "extrapolation_agreement", "extrapolated_lines", "swept_elevations", "SWEPT_MIN", "unmeasured_subspaces",
           "unmeasured_agreement", "held_out_pairs", "mirror_gap", "mirror_room", "UNMEASURED_AGREEMENT",
           "PARTIAL_WIDENING", "PARTIAL_CAP", "held_out_lines",
           "EXTRAPOLATION_AGREEMENT", "AXIAL_BAND", "AGREEMENT_CAP", "bootstrap_parts", "stand_in", "bootstrap_pool", "geometry_class", "every_pair_measured", "SIZE_LIMIT", "ROTATION", "VARIANTS", "KEEP_VARIANTS",
           "WIDENING"]

ROTATION = 60.0  # degrees the reconstruction is turned by (snapped to whole azimuth steps)
# the bootstraps pooled by the self-check: (rotation degrees, diagonal shift in azimuth steps);
# chosen on the tuning and demo sets (the smallest spread of a few tried, docs/accuracy.md)
VARIANTS = ((60.0, 1), (30.0, -1), (120.0, 1))
# the same turns without the shift, pooled with them in the θi = θv subspaces (module docstring)
KEEP_VARIANTS = tuple((rotation, 0) for rotation, _ in VARIANTS)
WIDENING = 0.5  # the ± grows by this times |PSNR with θi = θv from VARIANTS − from KEEP_VARIANTS| (dB)
# method -> parameters its bootstrap reconstructs with (module docstring: the front rule left out)
BOOTSTRAP_PARAMS = {"halfvector": {"front_ratio": 0.0}}
# method -> parameters its stand-in R is reconstructed with (module docstring: nor the isotropic choices)
STAND_IN_PARAMS = {"halfvector": {"front_ratio": 0.0, "isotropic_ratio": 0.0}}
# method -> dB its bootstrap with the rules on its own result is penalised by before it stands in for the
# rule-less one per subspace (module docstring, fifth round; benchmarks/tune_selfcheck.py --write fits it)
RULED_PENALTY = {"halfvector": 5.5}
RULE_CAP = 0.9  # the rule's room −10 log10(1 − q) is taken at q ≤ this (10 dB; module docstring)
AXIAL_BAND = 2  # azimuth steps either side of the axial line where the agreement with linear is taken (15°)
# method -> the least axial agreement (dB) of the tuning and demo sets: below it the ± widens (module
# docstring, sixth round; benchmarks/tune_selfcheck.py --write fits it)
AXIAL_AGREEMENT = {"halfvector": 13.3}
# method -> the least extrapolation agreement (dB) of the tuning and demo sets: below it the ± widens
# (module docstring, seventh round; benchmarks/tune_selfcheck.py --write fits it)
EXTRAPOLATION_AGREEMENT = {"halfvector": 20.8}
AGREEMENT_CAP = 10.0  # dB: an agreement's shortfall widens the ± by WIDENING × at most this
# device mode (geometry class ``partial``; module docstring): method -> the least unmeasured agreement (dB)
# of the tuning and demo sets measured at tuning.DEVICE_PAIRS (benchmarks/tune_selfcheck.py --write
# --geometries fits it); below it, and by the mirror room, the ± widens by PARTIAL_WIDENING ×
UNMEASURED_AGREEMENT = {"halfvector": 7.4}
PARTIAL_WIDENING = 1.0
PARTIAL_CAP = 20.0  # dB: the unmeasured agreement's shortfall counts up to this
HELD_OUT_LIMIT = 20000  # samples; above it the held-out slices are skipped (238 s at 91 801 samples)
# table values (grid × channels); above it there is no self-check: three bootstrap reconstructions took
# 434 s on the bench's fine grid (θ 5°, φ 1°: 91 M values; the UTIA grid has 0.25 M), and it now runs 24
# (6 off the UTIA plan: no sharpened stand-in, no ruled bootstrap)
SIZE_LIMIT = 4_000_000

# method -> (offset dB, ± dB): predicted PSNR = bootstrap PSNR + offset, the mean of
# (true − bootstrap) over the tuning and demo sets; ± = the largest |true − predicted| there less
# WIDENING × the disagreement (benchmarks/tune_selfcheck.py --write rewrites these lines).
# the same per class of other geometries (geometry_class; benchmarks/tune_selfcheck.py --geometries),
# the default method only
CALIBRATION_OTHER = {"on-grid": {"halfvector": (5.6, 6.1)}, "off-grid": {"halfvector": (-2.9, 2.7)}, "partial": {"halfvector": (0.4, 4.4)}}
# method -> offset of its reconstruction without the rules left out (BOOTSTRAP_PARAMS): true PSNR of
# that reconstruction − bootstrap PSNR, mean over the tuning and demo sets (UTIA plan)
CALIBRATION_UNRULED = {"halfvector": -4.2}
CALIBRATION = {"linear": (-4.2, 2.0), "stencil": (-4.7, 1.1), "hybrid": (-4.2, 2.0), "auto": (-4.2, 2.0), "halfvector": (-2.3, 3.0)}

_rows_cache = {}


def _other_slice_rows(geom, kind, use_stencil):
    """(idx, w) in local numbers: the samples of slice ``kind`` predicted from the other slice."""
    samples = geom.axial if kind == "axial" else geom.diagonal
    phi_v = samples.phi_v
    phi_i = geom.axial_phi_i(phi_v) if kind == "axial" else geom.diagonal_phi_i(phi_v)
    other = geom.diagonal if kind == "axial" else geom.axial
    ti, tv = geom.theta_i, geom.theta_v
    si, sv = np.sin(ti), np.sin(tv)
    v0 = np.hypot(sv + si * np.cos(geom.alpha), si * np.sin(geom.alpha))
    if use_stencil and v0 > stencil.DEGENERATE and abs(sv - si) > stencil.DEGENERATE:
        phi_h, length = stencil.half_azimuth(ti, tv, phi_i, phi_v)
        q = (stencil.diagonal_point(ti, tv, geom.beta, phi_h) if kind == "axial"
             else stencil.axial_point(ti, tv, geom.alpha, phi_h))
        idx, w = other.weights(q)
        if np.all(length > stencil.DEGENERATE):
            return idx, w
    idx, w, _ = project_onto_slice(geom, "diagonal" if kind == "axial" else "axial", phi_i, phi_v)
    return idx, w


def _held_out_rows(measurement, method, params):
    """[(pair, global sample numbers of the left-out slice, idx (global), w)] of a geometry."""
    key = (measurement.geometry_key(), method, tuple(sorted(params.items())))
    if key in _rows_cache:
        return _rows_cache[key]
    geoms = subspace_geometries(measurement)
    out = []
    if method == "halfvector":
        wi, wv, group = sample_directions(measurement)
        starts = measurement.offsets()
        for s, start in zip(measurement.slices, starts):
            if s.theta_i == 0.0 or s.theta_v == 0.0 or measurement.slice(
                    "diagonal" if s.kind == "axial" else "axial", s.theta_i, s.theta_v) is None:
                continue
            left = np.arange(start, start + s.phi_v.size)
            rest = np.setdiff1d(np.arange(measurement.n_samples), left)
            idx, w = neighbour_rows(wi[left], wv[left], wi[rest], wv[rest], group[rest], *shepard_parameters(params))
            out.append((s.pair, left, rest[idx], w))
    else:
        limit = params.get("min_delta_theta", 0.0 if method == "stencil" else 1e9)
        for pair, geom in geoms.items():
            if geom.mirrored or 0.0 in pair or geom.axial is None or geom.diagonal is None:
                continue
            use = method != "linear" and abs(pair[0] - pair[1]) >= limit - 1e-9
            for kind, samples in (("axial", geom.axial), ("diagonal", geom.diagonal)):
                idx, w = _other_slice_rows(geom, kind, use)
                left = geom.sample_index[samples.index]
                out.append((pair, left, geom.sample_index[idx], w))
    if len(_rows_cache) > 16:
        _rows_cache.clear()
    _rows_cache[key] = out
    return out


def held_out_errors(measurement, method="halfvector", **params):
    """{(θi, θv): mean squared held-out error} over the measured pairs with θi, θv > 0."""
    from . import method_parameters
    values = method_parameters(method, params)
    samples = measurement.samples()
    sse = {}
    for pair, left, idx, w in _held_out_rows(measurement, method, values):
        pred = np.einsum("pk,pkc->pc", w, samples[idx])
        key = tuple(sorted(pair))
        a, n = sse.get(key, (0.0, 0))
        sse[key] = (a + float(np.sum((pred - samples[left]) ** 2)), n + pred.size)
    return {k: a / n for k, (a, n) in sse.items()}


def held_out_lines(measurement, method="halfvector", **params):
    """``(sse, n)`` (nθ, nθ, nφ) of the held-out slices (:func:`held_out_errors`) per azimuth line
    φi − φv = k Δφ (:func:`line_sums`) of the subspace each left-out sample lies in (its nearest grid
    line), both orders of the elevation pair counted at (θi, θv) of the sample."""
    from . import method_parameters
    values = method_parameters(method, params)
    samples = measurement.samples()
    grid = measurement.grid
    wi, wv, _ = sample_directions(measurement)
    t = np.radians(grid.theta)
    ti = np.argmin(np.abs(np.arccos(np.clip(wi[:, 2], -1, 1))[:, None] - t), axis=1)
    tv = np.argmin(np.abs(np.arccos(np.clip(wv[:, 2], -1, 1))[:, None] - t), axis=1)
    u = np.degrees(np.arctan2(wi[:, 1], wi[:, 0]) - np.arctan2(wv[:, 1], wv[:, 0]))
    k = np.round(u / grid.phi_step).astype(np.intp) % grid.phi.size
    sse, n = np.zeros((t.size, t.size, grid.phi.size)), np.zeros((t.size, t.size, grid.phi.size))
    for _, left, idx, w in _held_out_rows(measurement, method, values):
        pred = np.einsum("pk,pkc->pc", w, samples[idx])
        np.add.at(sse, (ti[left], tv[left], k[left]), np.sum((pred - samples[left]) ** 2, axis=-1))
        np.add.at(n, (ti[left], tv[left], k[left]), pred.shape[-1])
    return sse, n


def bootstrap(measurement, method="halfvector", rotation=ROTATION, shift=1, reconstruction=None, **params):
    """One bootstrap of the module docstring: ``(turned R, its reconstruction)`` as value arrays.

    R is turned by ``rotation`` degrees and measured with the diagonal family shifted by
    ``shift`` azimuth steps.  ``reconstruction`` is R if already at hand (a TabulatedBRDF of
    ``measurement``).  A method that chooses rules per subspace from the data (``halfvector``:
    :meth:`.halfvector.HalfVectorOperator.choices`) keeps the choices it made on the real
    measurement: the bootstrap measures the reconstruction that was made, not a new choice.
    """
    from . import prepare, reconstruct
    from ..brdf import TabulatedBRDF
    from ..slices import plan_of, simulate
    from .operator import channel_major
    with warnings.catch_warnings():  # a fine grid's fallback was reported by the reconstruction itself
        warnings.simplefilter("ignore")
        rec = reconstruction if reconstruction is not None else reconstruct(measurement, method, **params)
        grid = measurement.grid
        k = int(round(float(rotation) / grid.phi_step))
        turned = np.roll(np.asarray(rec.values, dtype=np.float64), (k, k), axis=(1, 3))
        table = TabulatedBRDF(grid, turned, channels=measurement.channels)
        again = simulate(table, measurement.alpha, measurement.beta + shift * grid.phi_step, plan=plan_of(measurement))
        op = prepare(again, method, **params)
        if not callable(getattr(op, "choices", None)) or method == "auto":
            return turned, reconstruct(again, method, **params).values
        chosen = prepare(measurement, method, **params).choices(channel_major(measurement.samples(),
                                                                             measurement.n_samples).T)
        return turned, op.apply(again.samples(), choices=chosen)


def line_sums(squares):
    """(θi, θv, k) sums of a (θi, φi, θv, φv, channels) table of squares over the azimuth lines
    φi − φv = k Δφ of each subspace (a turn about the normal keeps each line)."""
    d = np.sum(squares, axis=-1)
    p = np.arange(d.shape[1])
    return np.sum(d[:, p[:, None], :, (p[:, None] - p[None, :]) % p.size], axis=0).transpose(1, 2, 0)


def bootstrap_errors(measurement, method="halfvector", reconstruction=None, variants=None, lines=False, **params):
    """Squared bootstrap error summed over ``variants`` ((rotation, shift) pairs, default
    :data:`VARIANTS`) per subspace, (nθ, nθ) (with ``lines`` per azimuth line too, (nθ, nθ, nφ):
    :func:`line_sums`), and the number of values it sums."""
    sse, count = 0.0, 0
    for rotation, shift in VARIANTS if variants is None else variants:
        truth, test = bootstrap(measurement, method, rotation, shift, reconstruction, **params)
        sse = sse + (line_sums((test - truth) ** 2) if lines else np.sum((test - truth) ** 2, axis=(1, 3, 4)))
        count += truth.size
    return sse, count


def pooled_errors(measurement, method="halfvector", reconstruction=None, lines=False, **params):
    """``(sse, count, disagreement dB)`` as the self-check pools them (module docstring): per
    subspace the mean squared error of :data:`VARIANTS` times ``count``, where θi = θv the mean
    of it and of :data:`KEEP_VARIANTS`; the disagreement is the whole-table PSNR with the θi = θv
    subspaces from :data:`KEEP_VARIANTS` alone less that from :data:`VARIANTS` alone (``lines``: per
    azimuth line too, :func:`bootstrap_errors`)."""
    shifted, count = bootstrap_errors(measurement, method, reconstruction, VARIANTS, lines, **params)
    kept, _ = bootstrap_errors(measurement, method, reconstruction, KEEP_VARIANTS, lines, **params)
    equal = np.eye(shifted.shape[0], dtype=bool).reshape(shifted.shape[:2] + (1,) * (shifted.ndim - 2))
    alone = np.where(equal, kept, shifted).sum()
    disagreement = float(10 * np.log10(shifted.sum() / alone)) if alone > 0 and shifted.sum() > 0 else 0.0
    return np.where(equal, 0.5 * (shifted + kept), shifted), count, disagreement


def stand_in(measurement, method, reconstruction, **params):
    """``(R, params)`` the bootstrap of ``method`` uses: the reconstruction (made if None) and the
    parameters, or, where :data:`BOOTSTRAP_PARAMS` changes them, those parameters and R made by
    :data:`STAND_IN_PARAMS` (module docstring)."""
    from . import reconstruct
    boot = dict(params, **BOOTSTRAP_PARAMS.get(method, {}))
    stand = dict(boot, **STAND_IN_PARAMS.get(method, {}))
    if stand == params and reconstruction is not None:
        return reconstruction, params
    with warnings.catch_warnings():  # a fine grid's fallback is the reconstruction's own warning
        warnings.simplefilter("ignore")
        return reconstruct(measurement, method, **stand), boot


def rule_room(bootstrap_db, rule_change_db, unruled_offset):
    """The front rule's room (dB, module docstring): −10 log10(1 − q), q = d / the predicted
    error without the rule, = 10^((bootstrap + offset − rule change)/10), capped at RULE_CAP."""
    if not np.isfinite(rule_change_db):   # the rule changed nothing
        return 0.0
    excess = min(bootstrap_db + unruled_offset - rule_change_db, 0.0)   # 10 log10 q, at most 0 (q ≤ 1)
    return float(-10 * np.log10(1 - min(10 ** (excess / 10), RULE_CAP)))


def bootstrap_pool(measurement, method, reconstruction, sharpen, lines=False, **params):
    """``(sse, count, disagreement dB, sharpening dB or None)``: :func:`pooled_errors` of R, with
    ``sharpen`` (the UTIA plan) pooled half and half with those of :func:`sharpened` (R)."""
    from ..brdf import TabulatedBRDF
    sse, count, disagreement = pooled_errors(measurement, method, reconstruction, lines, **params)
    if not sharpen:
        return sse, count, disagreement, None
    table = TabulatedBRDF(measurement.grid, sharpened(reconstruction.values, measurement.grid),
                          channels=measurement.channels)
    sharp, _, _ = pooled_errors(measurement, method, table, lines, **params)
    both = np.sum(sse) > 0 and np.sum(sharp) > 0
    return 0.5 * (sse + sharp), count, disagreement, float(10 * np.log10(np.sum(sharp) / np.sum(sse))) if both else 0.0


def combined(sse, ruled, penalty_db):
    """Per subspace the smaller of the rule-less bootstrap's squared errors ``sse`` and the ruled
    bootstrap's ``ruled`` times 10^(penalty/10) (module docstring, fifth round); ``sse`` if None.
    Arrays per azimuth line (nθ, nθ, nφ) take, per subspace, the lines of the one with the smaller sum."""
    if ruled is None:
        return sse
    ruled = 10 ** (float(penalty_db) / 10) * ruled
    if np.ndim(sse) < 3:
        return np.minimum(sse, ruled)
    return np.where((np.sum(ruled, axis=-1) < np.sum(sse, axis=-1))[..., None], ruled, sse)


def bootstrap_parts(measurement, method, reconstruction=None, lines=False, **params):
    """``(sse, ruled, count, disagreement dB, sharpening dB or None, R1)`` of the self-check: the pooled
    errors of the rule-less bootstrap (:func:`stand_in`, :func:`bootstrap_pool`) and, on the UTIA plan
    for a method in :data:`RULED_PENALTY` whose bootstrap leaves rules out, those of the bootstrap with
    its rules on its own result R1 (None otherwise; R1 None too where it was not needed); ``lines``:
    per azimuth line too (:func:`bootstrap_errors`)."""
    from . import reconstruct
    calibrated = geometry_class(measurement) == "utia"
    base, boot_params = stand_in(measurement, method, reconstruction, **params)
    sse, count, disagreement, sharpening = bootstrap_pool(measurement, method, base, calibrated, lines, **boot_params)
    ruled = rec = None
    if calibrated and method in RULED_PENALTY and boot_params != params:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = reconstruction if reconstruction is not None else reconstruct(measurement, method, **params)
        ruled = bootstrap_pool(measurement, method, rec, True, lines, **params)[0]
    return sse, ruled, count, disagreement, sharpening, rec


def _linear(measurement):
    """``linear``'s reconstruction of the measurement (its warnings are the reconstruction's own)."""
    from . import reconstruct
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return reconstruct(measurement, "linear")


def _agreement(reconstruction, lin, sse_lines, count, where):
    """10 log10 of the mean squared difference of two tables over the azimuth lines ``where``
    ((nθ, nθ, nφ), :func:`line_sums`) over the bootstrap's mean squared error there (``sse_lines`` of
    ``count`` values); None where both are 0."""
    values = np.asarray(reconstruction.values, dtype=np.float64)
    d = float(np.sum(line_sums((values - lin.values) ** 2)[where])) / values.size
    e = float(np.sum(np.asarray(sse_lines)[where])) / count
    if d == 0 and e == 0:
        return None
    return float(10 * np.log10(d / e)) if d > 0 and e > 0 else (float("inf") if e == 0 else float("-inf"))


def axial_agreement(measurement, reconstruction, sse_lines, count, lin=None):
    """The axial agreement (dB, module docstring, sixth round): the mean squared difference of the
    method's reconstruction and ``linear``'s (``lin``, made if None) within :data:`AXIAL_BAND` azimuth
    lines of the axial line φi − φv = −α, over the bootstrap's own error there (``sse_lines`` of ``count``
    values, :func:`bootstrap_parts` with ``lines``), the subspaces with θi, θv > 0; None where both are 0."""
    grid = measurement.grid
    n = grid.phi.size
    k = np.arange(n)
    off = np.abs(k - int(round(-measurement.alpha / grid.phi_step)) % n)
    band = np.minimum(off, n - off) <= AXIAL_BAND
    inner = (grid.theta[:, None] > 0) & (grid.theta[None, :] > 0)
    return _agreement(reconstruction, _linear(measurement) if lin is None else lin, sse_lines, count,
                      inner[:, :, None] & band[None, None, :])


SWEPT_MIN = 3  # samples a slice needs to count as swept (one or two samples of fixed θh sweep nothing)


def swept_elevations(measurement):
    """Half-vector elevations (radians) of the slices along which ωh keeps its elevation (light and
    view turning together: the axial slices, which keep θh at any α, and those with θ = 0), where the
    front rule reads its lobe; a slice of fewer than :data:`SWEPT_MIN` samples does not count (its
    spread is 0 by having one sample, and a single high sample would empty :func:`extrapolated_lines`)."""
    from .neighbours import half_vectors
    wi, wv, group = sample_directions(measurement)
    th = np.arccos(np.clip(half_vectors(wi, wv)[:, 2], -1.0, 1.0))
    out = [th[group == g][0] for g in np.unique(group)
           if np.sum(group == g) >= SWEPT_MIN and np.ptp(th[group == g]) < 1e-9]
    return np.unique(np.round(out, 12))


def extrapolated_lines(measurement):
    """(nθ, nθ, nφ) mask of the azimuth lines φi − φv = k Δφ (:func:`line_sums`) whose half-vector
    elevation lies beyond every swept one (:func:`swept_elevations`): where the front rule carries its
    lobe upwards with no slice of its own (docs/accuracy.md, "Where it fails")."""
    grid = measurement.grid
    t, u = np.radians(grid.theta), np.radians(grid.phi_step) * np.arange(grid.phi.size)
    ti, tv, u = np.meshgrid(t, t, u, indexing="ij")   # light at (θi, u), view at (θv, 0)
    th = np.arctan2(np.hypot(np.sin(ti) * np.cos(u) + np.sin(tv), np.sin(ti) * np.sin(u)), np.cos(ti) + np.cos(tv))
    swept = swept_elevations(measurement)
    return th > (np.max(swept) if swept.size else 0.0) + 1e-6


def extrapolation_agreement(measurement, reconstruction, sse_lines, count, lin=None):
    """The extrapolation agreement (dB, module docstring, seventh round): :func:`axial_agreement`'s
    figure over the lines above every swept half-vector elevation (:func:`extrapolated_lines`)."""
    where = extrapolated_lines(measurement)
    if not where.any():
        return None
    return _agreement(reconstruction, _linear(measurement) if lin is None else lin, sse_lines, count, where)


def unmeasured_subspaces(measurement):
    """(nθ, nθ) mask of the subspaces whose elevation pair has no slice in either order (the pairs a
    device-mode plan leaves to the method, paper Fig. 3; θ = 0 ones too: one value over nφ² cells)."""
    theta = measurement.grid.theta
    measured = {tuple(sorted(s.pair)) for s in measurement.slices}
    return np.array([[not any(np.isclose(min(a, b), p[0]) and np.isclose(max(a, b), p[1])
                                                    for p in measured) for b in theta] for a in theta])


def unmeasured_agreement(measurement, reconstruction, sse, count, lin=None):
    """The unmeasured agreement (dB, module docstring, issue 12 device mode): the mean squared difference
    of the method's table and ``linear``'s (``lin``, made if None) over :func:`unmeasured_subspaces`, over
    the bootstrap's mean squared error there (``sse`` (nθ, nθ) of ``count`` values); None without such a
    subspace or where both are 0."""
    where = unmeasured_subspaces(measurement)
    if not where.any():
        return None
    lin = _linear(measurement) if lin is None else lin
    values = np.asarray(reconstruction.values, dtype=np.float64)
    d = float(np.sum((values - lin.values) ** 2, axis=(1, 3, 4))[where].sum()) / values.size
    e = float(np.sum(np.asarray(sse)[where])) / count   # both per table value, as _agreement
    if d == 0 and e == 0:
        return None
    return float(10 * np.log10(d / e)) if d > 0 and e > 0 else (float("inf") if e == 0 else float("-inf"))


def mirror_gap(measurement, reconstruction, far=False):
    """Mean squared distance per table value (module docstring, device mode) of the method's table from
    the bracket the data give its unmeasured mirror cells: in every unmeasured θi = θv subspace the
    line φi − φv = 180° (ωh = n; at θ = 0 the whole subspace, one direction pair), bracketed by the
    mirror value measured at the nearest equal-elevation pair θm (its axial slice, all ωh = n) and that
    value × cos²θm / cos²θ (a microfacet lobe's 1 / (4 cos θi cos θv), Torrance & Sparrow 1967).
    With ``far`` the distance to the farther end of the bracket (the most the data allow there, not
    the least).  None where no equal-elevation pair is measured or none is left unmeasured."""
    grid = measurement.grid
    theta, n = grid.theta, grid.phi.size
    measured = {float(t): measurement.slice("axial", t, t).values.mean(axis=0) for t in theta
                if t > 0 and measurement.slice("axial", t, t) is not None}
    todo = np.flatnonzero(np.diag(unmeasured_subspaces(measurement)))
    if not measured or not todo.size or n % 2:
        return None
    values = np.asarray(reconstruction.values, dtype=np.float64)
    p = np.arange(n)
    sse = 0.0
    for k in todo:
        near = min(measured, key=lambda t: (abs(t - theta[k]), t))
        ratio = np.cos(np.radians(near)) ** 2 / np.cos(np.radians(theta[k])) ** 2
        low, high = measured[near] * min(ratio, 1.0), measured[near] * max(ratio, 1.0)
        cells = values[k, :, k, :] if theta[k] == 0 else values[k, (p + n // 2) % n, k, p]
        if far:
            sse += float(np.sum(np.maximum(np.abs(cells - low), np.abs(cells - high)) ** 2))
        else:
            sse += float(np.sum((np.maximum(low - cells, 0.0) + np.maximum(cells - high, 0.0)) ** 2))
    return sse / values.size


def mirror_room(gap, predicted_db, peak):
    """dB the predicted PSNR would fall if the mirror gap (:func:`mirror_gap`, mean squared) were added
    to the predicted error: 10 log10(1 + gap / (peak² 10^(−predicted/10))); 0 without a gap."""
    if not gap:
        return 0.0
    return float(10 * np.log10(1 + gap / (peak ** 2 * 10 ** (-predicted_db / 10))))


def held_out_pairs(measurement, method="halfvector", **params):
    """{(θi, θv): mean squared error} of every measured pair with θi, θv > 0 left out whole (both
    slices): the method reconstructs the rest and its table is read along the left-out slices — the
    situation of an unmeasured pair; {} where fewer than two such pairs are measured."""
    from dataclasses import replace
    from ..slices import plan_of, simulate
    from . import reconstruct
    pairs = sorted({tuple(sorted(s.pair)) for s in measurement.slices if s.theta_i > 0 and s.theta_v > 0})
    if len(pairs) < 2:
        return {}
    out = {}
    for pair in pairs:
        left = [s for s in measurement.slices if tuple(sorted(s.pair)) == pair]
        rest = replace(measurement, slices=[s for s in measurement.slices if tuple(sorted(s.pair)) != pair])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = reconstruct(rest, method, **params)
        read = simulate(rec, measurement.alpha, measurement.beta, plan=plan_of(replace(measurement, slices=left)))
        out[pair] = float(np.mean([np.mean((a.values - b.values) ** 2) for a, b in zip(read.slices, left)]))
    return out


def agreement_shortfall(agreement, method, least=None):
    """dB the axial agreement lies below the least of the fitted sets (``least``, default
    :data:`AXIAL_AGREEMENT`; :data:`EXTRAPOLATION_AGREEMENT` for the extrapolation agreement), at most
    :data:`AGREEMENT_CAP`; 0 for a method without one or no agreement."""
    least = AXIAL_AGREEMENT if least is None else least
    if agreement is None or method not in least:
        return 0.0
    return float(min(max(least[method] - agreement, 0.0), AGREEMENT_CAP))


def sharpened(values, grid):
    """The sharpened stand-in of the module docstring: a copy of the table ``values`` (θi, φi, θv,
    φv, channels) where, in every θi = θv > 0 subspace, the two azimuth lines φi − φv = 180° ± Δφ
    beside the mirror line hold the geometric mean of their neighbours (180° and 180° ± 2Δφ)."""
    out = np.array(values, dtype=np.float64)
    n = grid.phi.size
    if n % 2:
        return out
    p = np.arange(n)
    for t in np.flatnonzero(grid.theta > 0):
        for k in (n // 2 - 1, n // 2 + 1):  # φi − φv = k Δφ: φv index p − k
            a = np.clip(out[t, p, t, (p - k + 1) % n], 0, None)
            b = np.clip(out[t, p, t, (p - k - 1) % n], 0, None)
            out[t, p, t, (p - k) % n] = np.sqrt(a * b)
    return out


def every_pair_measured(measurement):
    """Whether every elevation pair of the grid with θi, θv > 0 has a slice (in either order)."""
    measured = {tuple(sorted(s.pair)) for s in measurement.slices}
    theta = [float(t) for t in measurement.grid.theta if t > 0]
    return all(any(np.isclose(a, p[0]) and np.isclose(b, p[1]) for p in measured)
               for i, a in enumerate(theta) for b in theta[i:])


PLAN_LABELS = {"partial": "some elevation pairs unmeasured (device mode)", "on-grid": "on-grid plan",
               "off-grid": "off-grid plan"}


def geometry_class(measurement):
    """``utia`` (α = β = 180°, samples on the grid azimuths, every elevation pair: the calibration
    geometry), ``partial`` (the same but some pairs with θi, θv > 0 unmeasured: the device mode of
    paper Fig. 3), ``on-grid`` (other α or β, samples on the grid) or ``off-grid``."""
    step = measurement.grid.phi_step
    aligned = all(s.phi_v.size in (1, measurement.grid.phi.size) and np.allclose(s.phi_v / step, np.round(s.phi_v / step))
                  for s in measurement.slices)
    if not aligned:
        return "off-grid"
    if measurement.alpha % 360.0 != 180.0 or measurement.beta % 360.0 != 180.0:
        return "on-grid"
    return "utia" if every_pair_measured(measurement) else "partial"


def _direction_switched(measurement, method, params):
    """Whether ``halfvector`` reads this measurement by its direction metric (``direction_ratio``)."""
    if method != "halfvector":
        return False
    from . import prepare
    from .halfvector import DIRECTION_CHOICE
    from .operator import channel_major
    op = prepare(measurement, method, **params)
    return DIRECTION_CHOICE in op.choices(channel_major(measurement.samples(), measurement.n_samples).T)


def selfcheck(measurement, method=None, reconstruction=None, **params):
    """A reference-free estimate of the reconstruction's quality.

    Returns ``{"method", "predicted_psnr_db", "uncertainty_db", "bootstrap_psnr_db",
    "disagreement_db", "sharpening_db", "rule_change_db", "rule_room_db", "axial_agreement_db",
    "extrapolation_agreement_db", "unmeasured_agreement_db", "mirror_room_db", "held_out_psnr_db",
    "relative_rms",
    "per_class": {|Δθ| degrees: bootstrap dB},
    "worst_pair": [θi, θv], "calibrated", "note"}``: the raw PSNR (dB, as
    :func:`core.metrics.psnr`) the reconstruction is expected to reach, ± ``uncertainty_db``
    (the band held every tuning and demo material, widened by :data:`WIDENING` ×
    ``disagreement_db``, ``rule_room_db``, the lift of the ruled bootstrap and the shortfall of
    ``axial_agreement_db`` below :data:`AXIAL_AGREEMENT` and of ``extrapolation_agreement_db`` below
    :data:`EXTRAPOLATION_AGREEMENT`; in device mode by :data:`PARTIAL_WIDENING` × the shortfall of
    ``unmeasured_agreement_db`` below :data:`UNMEASURED_AGREEMENT` and ``mirror_room_db``, module
    docstring); ``relative_rms`` =
    10^(−predicted/20), the RMS error as a fraction of the peak value.  ``calibrated`` is
    False for geometries other than the UTIA one (α = β = 180°, grid-aligned samples, every
    elevation pair): then the offset and ± of ``CALIBRATION_OTHER`` for its class
    (:func:`geometry_class`: ``on-grid`` fitted at α = β = 90° and α = 135°/β = 45°, ``off-grid``
    at 37 samples per slice, ``partial`` at the device mode's six pairs), or for a
    method without one the UTIA offset with a doubled ±.  ``reconstruction`` may pass the method's result if the
    caller has it (``halfvector`` reconstructs again without its front rule, :data:`BOOTSTRAP_PARAMS`).
    Values are None when no pair with θi, θv > 0 has both slices;
    ``held_out_psnr_db`` is None above ``HELD_OUT_LIMIT`` samples, everything above
    ``SIZE_LIMIT`` table values (very fine grids, with a note).
    """
    from . import DEFAULT_METHOD, reconstruct
    if not isinstance(measurement, SliceMeasurement):
        raise BRDFSlicesError("the self-check needs a slice measurement")
    method = DEFAULT_METHOD if method is None else method
    if method == "halfvector":   # as the method reads it: twin slices folded (reciprocal.py), none seen twice
        measurement = fold_twins(measurement)[0]
    if method == "auto":
        family, held_params = "hybrid", {"min_delta_theta": params.get("min_delta_theta", hybrid.PARAMETERS[
            "min_delta_theta"][0])}
    else:
        family, held_params = method, params
    result = {"method": method, "calibrated": False, "predicted_psnr_db": None, "uncertainty_db": None,
              "bootstrap_psnr_db": None, "disagreement_db": None, "sharpening_db": None, "rule_change_db": None,
              "rule_room_db": None, "axial_agreement_db": None, "extrapolation_agreement_db": None,
              "unmeasured_agreement_db": None, "mirror_room_db": None,
              "held_out_psnr_db": None,
              "relative_rms": None,
              "per_class": {}, "worst_pair": None}
    kinds = {}
    for s in measurement.slices:
        if s.theta_i > 0 and s.theta_v > 0:
            kinds.setdefault(s.pair, set()).add(s.kind)
    if not any({"axial", "diagonal"} <= k for k in kinds.values()):
        result["note"] = "no elevation pair with both slices and θi, θv > 0: nothing to check against"
        return result
    size = int(np.prod(measurement.grid.shape)) * len(measurement.channels)
    if size > SIZE_LIMIT:
        result["note"] = (f"no self-check on a grid this fine ({size / 1e6:.0f} M values; it reconstructs up to 24 "
                          f"more times): check a measurement of the same plan on a coarser grid")
        return result
    peak = float(np.max(np.abs(measurement.samples())))
    theta = measurement.grid.theta
    db = lambda e: float(10 * np.log10(peak ** 2 / e)) if e > 0 else float("inf")
    held = None
    switched = _direction_switched(measurement, method, params)
    if switched:   # the held-out rows as the table's own (the direction metric's scales)
        from .halfvector import DIRECTION_METRIC
        held_params = dict(held_params, **DIRECTION_METRIC)
    if measurement.n_samples <= HELD_OUT_LIMIT:
        # held-out slices, pooled over ordered pairs: θ = 0 pairs are exact, unmeasured pairs
        # with θ > 0 take the mean error of the measured ones
        errors = held_out_errors(measurement, family, **held_params)
        inner = [(a, b) for a in theta for b in theta if a > 0 and b > 0]
        mean_err = float(np.mean(list(errors.values())))
        held = db(sum(errors.get(tuple(sorted(p)), mean_err) for p in inner) / theta.size ** 2)
    kind = geometry_class(measurement)
    calibrated = kind == "utia"
    # (a table switched to the direction metric agrees with linear beside the axial line by construction)
    axial = calibrated and method in AXIAL_AGREEMENT and not switched
    above = calibrated and method in EXTRAPOLATION_AGREEMENT
    lines = axial or above
    unruled_sse, ruled, count, disagreement, sharpening, rec = bootstrap_parts(measurement, method, reconstruction,
                                                                               lines, **params)
    sse = combined(unruled_sse, ruled, RULED_PENALTY.get(method, 0.0))
    agreement = extrapolation = None
    if lines:   # the hidden errors beside the axial line and above the swept elevations (sixth, seventh round)
        if rec is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rec = reconstruction if reconstruction is not None else reconstruct(measurement, method, **params)
        lin = _linear(measurement)
        agreement = axial_agreement(measurement, rec, sse, count, lin) if axial else None
        extrapolation = extrapolation_agreement(measurement, rec, sse, count, lin) if above else None
        sse, unruled_sse = np.sum(sse, axis=-1), np.sum(unruled_sse, axis=-1)
    boot = db(float(np.sum(sse)) / count)
    offset, spread = CALIBRATION.get(method, CALIBRATION[family])
    if not calibrated:
        other = CALIBRATION_OTHER.get(kind, {})
        offset, spread = other.get(method, other.get(family, (offset, 2.0 * spread)))
    predicted = boot + offset
    unmeasured = mirror = None
    if kind == "partial" and method in UNMEASURED_AGREEMENT:   # device mode: the unmeasured pairs
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if rec is None:
                rec = reconstruction if reconstruction is not None else reconstruct(measurement, method, **params)
        unmeasured = unmeasured_agreement(measurement, rec, sse, count)
        mirror = mirror_room(mirror_gap(measurement, rec), boot, peak)
    change = room = None
    if calibrated and method in CALIBRATION_UNRULED:   # the rule's change (module docstring)
        boot_params = dict(params, **BOOTSTRAP_PARAMS.get(method, {}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if rec is None:
                rec = reconstruction if reconstruction is not None else reconstruct(measurement, method, **params)
            unruled = reconstruct(measurement, method, **boot_params)
        change = db(float(np.mean((np.asarray(rec.values, dtype=np.float64) - unruled.values) ** 2)))
        room = rule_room(db(float(np.sum(unruled_sse)) / count), change, CALIBRATION_UNRULED[method])
    lift = boot - db(float(np.sum(unruled_sse)) / count)   # what the ruled bootstrap added (≥ 0)
    shortfall = agreement_shortfall(agreement, method)
    beyond = agreement_shortfall(extrapolation, method, EXTRAPOLATION_AGREEMENT)
    unseen = 0.0 if unmeasured is None else float(min(max(UNMEASURED_AGREEMENT[method] - unmeasured, 0.0), PARTIAL_CAP))
    spread = (spread + WIDENING * (abs(disagreement) + (room or 0.0) + lift + shortfall + beyond)
              + PARTIAL_WIDENING * (unseen + (mirror or 0.0)))
    worst = np.unravel_index(np.argmax(sse), sse.shape)
    per_value = count / sse.size  # values per subspace (all variants)
    delta = np.round(np.abs(theta[:, None] - theta[None, :]), 6)
    classes = {float(d): db(float(np.sum(sse[delta == d])) / (per_value * np.sum(delta == d)))
               for d in np.unique(delta)}
    result.update({
        "predicted_psnr_db": round(predicted, 2), "uncertainty_db": round(spread, 2),
        "bootstrap_psnr_db": round(boot, 2), "disagreement_db": round(disagreement, 2),
        "sharpening_db": None if sharpening is None else round(sharpening, 2),
        "rule_change_db": None if change is None else round(change, 2),
        "rule_room_db": None if room is None else round(room, 2),
        "axial_agreement_db": None if agreement is None else round(agreement, 2),
        "extrapolation_agreement_db": None if extrapolation is None else round(extrapolation, 2),
        "unmeasured_agreement_db": None if unmeasured is None else round(unmeasured, 2),
        "mirror_room_db": None if mirror is None else round(mirror, 2),
        "held_out_psnr_db": None if held is None else round(held, 2),
        "relative_rms": float(10 ** (-predicted / 20)),
        "per_class": {float(k): round(float(v) + offset, 2) for k, v in classes.items() if np.isfinite(v)},
        "worst_pair": [float(theta[worst[0]]), float(theta[worst[1]])], "calibrated": calibrated,
    })
    result["note"] = (f"expected raw PSNR {predicted:.1f} ± {spread:.1f} dB (RMS error ≈ "
                      f"{100 * result['relative_rms']:.2g}% of the peak); "
                      + (f"held-out slices predicted at {held:.1f} dB; " if held is not None else "")
                      + f"least certain near θi, θv = {result['worst_pair'][0]:g}°, {result['worst_pair'][1]:g}°"
                      + (f"; unlike the calibration materials beside the mirror line (± widened by "
                         f"{WIDENING * shortfall:.1f} dB)" if shortfall > 0 else "")
                      + (f"; unlike the calibration materials above the swept elevations, which no slice "
                         f"tests (± widened by {WIDENING * beyond:.1f} dB)" if beyond > 0 else "")
                      + (f"; unlike the calibration materials over the unmeasured pairs (± widened by "
                         f"{PARTIAL_WIDENING * unseen:.1f} dB)" if unseen > 0 else "")
                      + (f"; at the unmeasured mirror configurations the table lies outside what the measured "
                         f"mirror values allow, which no slice tests (± widened by {PARTIAL_WIDENING * mirror:.1f} dB)"
                         if mirror and mirror >= 0.05 else "")
                      + ("" if calibrated else f"; {PLAN_LABELS[kind]}: calibrated on other plans than this one (wider ±)"))
    return result
