"""Calibrate the self-check: true raw PSNR − bootstrap PSNR per method (core/reconstruct/selfcheck.py).

Run: ``nice .venv/bin/python benchmarks/tune_selfcheck.py --write --geometries`` rewrites everything
the calibration feeds: the ``CALIBRATION``, ``CALIBRATION_OTHER`` (and
``CALIBRATION_UNRULED``, ``RULED_PENALTY``, ``AXIAL_AGREEMENT``: the fitted sets' least axial agreement,
``EXTRAPOLATION_AGREEMENT``: their least extrapolation agreement), ``docs/selfcheck-calibration.txt``
(this script's whole output) and the generated tables of docs/accuracy.md's "Self-check" section
(between its ``<!-- selfcheck:NAME -->`` markers; ``--no-accuracy`` leaves that file alone).
``--methods halfvector --sets tuning,demo`` is the quick mode for trying changes (nothing is
written unless ``--write``; a partial run writes only the constants it fitted, never the docs).

The offset of each method is the mean of (true − bootstrap) over the tuning and demo sets, its
± the largest prediction error there less ``WIDENING`` × (the material's bootstrap disagreement +
the front rule's room; the self-check adds that back per measurement).  The room needs
``CALIBRATION_UNRULED``, fitted first: the mean of (true PSNR of the method without its rule −
bootstrap) on the same sets.  The generality families
(:func:`core.models.generality_families`) are only reported, never fitted; ``EXAMINED`` names
those whose results were looked at while the self-check was designed (since round four all of
them), any others are reported as unseen.
Prints per set the prediction error's mean (bias), standard deviation (spread) and how many
materials fall inside the ±, a per-material table of the default method and the constants.
``--geometries`` fits the default method's ``CALIBRATION_OTHER`` per geometry class on the tuning
and demo sets (``on-grid``: α = β = 90° and α = 135°, β = 45°; ``off-grid``: 37 samples per slice;
``partial``: the device mode's six elevation pairs, :data:`tuning.DEVICE_PAIRS`) and reports every set there.  ``--time`` only times the default method's self-check of the demo
fabric (UTIA plan): the first measurement of the geometry, with every cache empty, and a second
measurement of the same geometry (another material), its reconstruction passed in as the panel does;
as committed, without the extrapolation agreement (round six's cost), without the axial agreement too
(round five's) and without the ruled bootstrap either (round four's), twice each in turn; then the device
mode's (:data:`tuning.DEVICE_PAIRS`) as committed and without its figures (``UNMEASURED_AGREEMENT`` emptied).
``--front`` only compares, for the default method on the UTIA plan, ways to bootstrap it with its
front rule (issue 12, third round; docs/accuracy.md); it writes nothing.
``--round4`` only prints the fourth round's study (issue 12; docs/accuracy.md): for the default method
on the UTIA plan, where the true error of the isotropic subspaces and of the grazing θi = θv subspace
lies against their bootstrap, the front rule's gain against its change of the table, and the
designs compared.
``--round5`` only prints the fifth round's study (issue 12; docs/accuracy.md): for the default method on
the UTIA plan, the front rule's gain per material against what the measurement tells of it (the rule's
evidence, per-class offsets, the bootstrap with the rule) and the designs compared.
``--round6`` only prints the sixth round's study (issue 12): for the default method on the UTIA plan, the
axial agreement with ``linear`` per material for bands of 1–4 azimuth steps, then the designs that widen
the ± by its shortfall below the fitted sets' least, against round five's.
``--round7`` only prints the seventh round's study (issue 12): for the default method on the UTIA plan, per
material the figures of the lines above every swept half-vector elevation (the rule's change, ``linear``'s
difference, the held-out slices' error, the level, against the bootstrap's error there; and from the truth
the hidden error there and the rule's gain), their correlations with round six's prediction error, then the
designs: the ± widened by each figure's excess beyond the fitted sets' extreme, the prediction moved by a
fitted slope or a fitted hidden factor, against round six's.  Pass the families with ``--sets``.
``--partial`` only prints the device-mode study (issue 12, the ``partial`` class, :data:`tuning.DEVICE_PAIRS`;
about 2 min): per material the unmeasured agreement, the pair-out PSNR, the held-out slices and the mirror
rooms, their correlations with the committed prediction's error, per family means, then the designs (each
fitted on tuning + demo); pass the families with ``--sets``; it writes nothing.
``--alternatives`` only compares, for the default method on the UTIA plan, the stand-ins and
corrections tried for sampling-limited lobes in issue 12 (docs/accuracy.md); it writes nothing.
"""

import argparse
import math
import os
import re
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import DEVICE_PAIRS, REPORT_SETS, TUNING_SETS, tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.brdf import TabulatedBRDF  # noqa: E402
from brdf_slices.core.reconstruct import DEFAULT_METHOD, METHODS, reconstruct, selfcheck  # noqa: E402
from brdf_slices.core.slices import simulate  # noqa: E402

selfcheck_module = sys.modules["brdf_slices.core.reconstruct.selfcheck"]  # the package exports the function
SELFCHECK = os.path.realpath(selfcheck_module.__file__)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TEXT = os.path.join(ROOT, "docs", "selfcheck-calibration.txt")
ACCURACY = os.path.join(ROOT, "docs", "accuracy.md")
# generality families whose self-check results were looked at while designing it (issue 12): the first
# six in rounds one to three; kajiya and lafortune, added unseen in round two, were looked at in round
# four (docs/accuracy.md).  None is fitted on.
# principled and sheen, added unseen in round five, were looked at in round five (the rule's gain);
# microcylinder and grooves, added unseen in round six, were looked at in round six (--round6, the axial
# agreement); microflake and thinfilm joined after round six's design was frozen and were looked at in
# round seven (--round7, the extrapolation agreement); families added later are reported as unseen.
EXAMINED = ("fibre", "retro", "paint", "woven", "velvet", "ggx", "kajiya", "lafortune", "principled", "sheen",
            "microcylinder", "grooves", "microflake", "thinfilm")
GEOMETRIES = {"α = β = 90°": ("on-grid", {"alpha": 90.0, "beta": 90.0}),
              "α = 135°, β = 45°": ("on-grid", {"alpha": 135.0, "beta": 45.0}),
              "off-grid (37 samples from 3.3°, α = 150°, β = 200°)": (
                  "off-grid", {"alpha": 150.0, "beta": 200.0, "n_samples": 37, "phi_offset": 3.3}),
              "device mode (six pairs, α = β = 180°)": ("partial", {"pairs": DEVICE_PAIRS})}


def tag(which):
    if which in TUNING_SETS:
        return "fitted"
    return "not fitted, examined" if which in EXAMINED else "not fitted, unseen"


def figures(items, methods, **simulate_options):
    """{method: [(name, true dB, bootstrap dB without the rule, disagreement dB, sharpening dB or None,
    rule change dB or None, true dB without the rule or None, parts or None, axial agreement dB or
    None, extrapolation agreement dB or None, unmeasured agreement dB or None, mirror room dB or None)]},
    parts = (the pooled
    errors without the rule, with it (:func:`selfcheck.bootstrap_parts`), values, peak) where the
    self-check combines them; :func:`with_rooms` turns them into fitted rows."""
    out = {m: [] for m in methods}
    for name, ref, m in items:
        if simulate_options:
            m = simulate(ref, **simulate_options)
        for method in methods:
            rec = reconstruct(m, method)
            check = selfcheck(m, method, reconstruction=rec)
            unruled = parts = None
            boot = check["bootstrap_psnr_db"]
            if check["rule_change_db"] is not None:
                bare = reconstruct(m, method, **selfcheck_module.BOOTSTRAP_PARAMS[method])
                unruled = metrics.psnr(ref.values, bare.values)
                sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, method, rec)
                if ruled is not None:
                    parts = (sse, ruled, count, float(np.max(np.abs(m.samples()))))
                    boot = _db(parts, None)
                    now = _db(parts, selfcheck_module.RULED_PENALTY[method])
                    assert abs(now - check["bootstrap_psnr_db"]) < 0.011, (name, now, check["bootstrap_psnr_db"])
            out[method].append((name, metrics.psnr(ref.values, rec.values), boot, check["disagreement_db"],
                                check["sharpening_db"], check["rule_change_db"], unruled, parts,
                                check["axial_agreement_db"], check["extrapolation_agreement_db"],
                                check["unmeasured_agreement_db"], check["mirror_room_db"]))
    return out


def _db(parts, penalty):
    """Bootstrap PSNR of parts: without the rule (``penalty`` None) or combined (:func:`selfcheck.combined`)."""
    sse, ruled, count, peak = parts
    sse = sse if penalty is None else selfcheck_module.combined(sse, ruled, penalty)
    return float(10 * np.log10(peak ** 2 * count / np.sum(sse)))


PENALTIES = np.arange(0.0, 10.01, 0.5)   # the grid the ruled bootstrap's penalty is chosen on (dB)


def fit_penalty(rows):
    """The penalty of :data:`PENALTIES` whose combined bootstrap has the least spread of (true −
    bootstrap) over ``rows`` (the fitted sets), or None where no row has a ruled bootstrap."""
    rows = [r for r in rows if r[7] is not None]
    if not rows:
        return None
    spread = [np.std([r[1] - _db(r[7], k) for r in rows]) for k in PENALTIES]
    return float(PENALTIES[int(np.argmin(spread))])


def fit_unruled(rows):
    """The offset of the reconstruction without the rule (true − bootstrap, mean, 0.1 dB), or None."""
    pairs = [(u, b) for _, _, b, _, _, change, u, *_ in rows if change is not None]
    return round(float(np.mean([u - b for u, b in pairs])), 1) if pairs else None


def fit_agreement(rows, column=8):
    """The least axial agreement of ``rows`` (the fitted sets; :func:`selfcheck.axial_agreement`; with
    ``column`` 9 the extrapolation agreement), 0.1 dB down, or None where no row has one."""
    values = [r[column] for r in rows if r[column] is not None]
    return math.floor(10 * min(values) + 1e-9) / 10 if values else None


def with_rooms(rows, unruled, penalty=None, agreement=None, extrapolation=None, unmeasured=None):
    """Rows (name, true, bootstrap, disagreement, sharpening, rule room dB, bootstrap without the rule,
    agreement shortfall dB, extrapolation agreement shortfall dB[, device mode's widening / WIDENING])
    with the bootstrap combined at ``penalty``, the rule's room of :func:`selfcheck.rule_room` at the
    fitted offset ``unruled`` against the one without the rule (0 where there is no rule), the axial
    agreement's shortfall below ``agreement``, the extrapolation agreement's below ``extrapolation``
    (capped, 0 without one) and, on a device-mode plan, PARTIAL_WIDENING × (the unmeasured agreement's
    shortfall below ``unmeasured`` + the mirror room) in WIDENING's units."""
    short = lambda a, least, cap=selfcheck_module.AGREEMENT_CAP: 0.0 if a is None or least is None else min(
        max(least - a, 0.0), cap)
    scale = selfcheck_module.PARTIAL_WIDENING / selfcheck_module.WIDENING
    return [(name, t, b if parts is None or penalty is None else _db(parts, penalty), d, sharp,
             0.0 if change is None else selfcheck_module.rule_room(b, change, unruled), b, short(a, agreement),
             short(x, extrapolation))
            + (() if u is None and mirror is None else
               (scale * (short(u, unmeasured, selfcheck_module.PARTIAL_CAP) + (mirror or 0.0)),))
            for name, t, b, d, sharp, change, _, parts, a, x, u, mirror in rows]


def widening(row):
    """What the self-check adds to the ± of one row: WIDENING × (|disagreement| + rule room + the
    lift of the ruled bootstrap, row[2] − row[6], + the agreements' shortfalls, row[7:]; 0 for rows
    without them)."""
    return selfcheck_module.WIDENING * (abs(row[3]) + row[5] + (row[2] - row[6] if len(row) > 6 else 0.0)
                                        + sum(row[7:]))


def fit(rows):
    """(offset, ±) of rows fitted on: the mean error (to 0.1 dB) and the largest error about that
    rounded offset less the widening, 0.1 dB up (so every fitted material lies inside its ±)."""
    offset = round(float(np.mean([r[1] - r[2] for r in rows])), 1)
    band = max(max(abs(r[1] - r[2] - offset) - widening(r) for r in rows), 0.0)   # never below 0
    return offset, math.ceil(10 * band - 1e-9) / 10


def stats(rows, offset, band):
    """(bias, spread, max |error|, inside the band, count) of the prediction error true − predicted."""
    err = np.array([r[1] - (r[2] + offset) for r in rows])
    width = np.array([band + widening(r) for r in rows])
    return err.mean(), err.std(), np.abs(err).max(), int(np.sum(np.abs(err) <= width + 1e-9)), err.size


def summary(rows, offset, band):
    bias, spread, worst, inside, n = stats(rows, offset, band)
    return f"bias {bias:+.2f} dB, spread {spread:.2f} dB, max |error| {worst:.2f} dB, inside ±: {inside}/{n}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--sets", default=",".join(TUNING_SETS + REPORT_SETS),
                        help="material sets (the tuning and demo sets are always fitted on)")
    parser.add_argument("--write", action="store_true",
                        help="rewrite the constants in selfcheck.py, docs/selfcheck-calibration.txt and docs/accuracy.md")
    parser.add_argument("--geometries", action="store_true")
    parser.add_argument("--no-accuracy", action="store_true",
                        help="with --write: leave docs/accuracy.md as it is (its tables are in the calibration text)")
    parser.add_argument("--time", action="store_true", help="only time the self-check (module docstring)")
    parser.add_argument("--front", action="store_true",
                        help="only compare ways to bootstrap the front rule (writes nothing)")
    parser.add_argument("--round4", action="store_true",
                        help="only the fourth round's study: isotropic subspaces, the rule's gain (writes nothing)")
    parser.add_argument("--round5", action="store_true",
                        help="only the fifth round's study: the front rule's gain per material (writes nothing)")
    parser.add_argument("--round6", action="store_true",
                        help="only the sixth round's study: the axial agreement with linear (writes nothing)")
    parser.add_argument("--round7", action="store_true",
                        help="only the seventh round's study: figures above the swept elevations (writes nothing)")
    parser.add_argument("--partial", action="store_true",
                        help="only the device-mode study: the partial class's figures and designs (writes nothing)")
    parser.add_argument("--alternatives", action="store_true",
                        help="only compare the stand-ins and corrections tried in issue 12 (writes nothing)")
    args = parser.parse_args()
    if args.time:
        return timing()
    if args.front:
        return front_variants([w for w in args.sets.split(",") if w])
    if args.round4:
        return round_four([w for w in args.sets.split(",") if w])
    if args.round5:
        return round_five([w for w in args.sets.split(",") if w])
    if args.round6:
        return round_six([w for w in args.sets.split(",") if w])
    if args.round7:
        return round_seven([w for w in args.sets.split(",") if w])
    if args.partial:
        return partial_study([w for w in args.sets.split(",") if w])
    if args.alternatives:
        return alternatives([w for w in args.sets.split(",") if w])
    methods = [m for m in args.methods.split(",") if m]
    names = list(dict.fromkeys(TUNING_SETS + tuple(w for w in args.sets.split(",") if w)))
    full = set(methods) == set(METHODS) and set(names) == set(TUNING_SETS + REPORT_SETS)
    out = []

    def say(text=""):
        print(text, flush=True)
        out.append(text)

    sets = {which: tables(which) for which in names}
    raw = {which: figures(items, methods) for which, items in sets.items()}
    calib = dict(selfcheck_module.CALIBRATION)
    unruled = dict(selfcheck_module.CALIBRATION_UNRULED)
    for method in methods:
        offset = fit_unruled([r for which in TUNING_SETS for r in raw[which][method]])
        if offset is not None:
            unruled[method] = offset
    penalty = dict(selfcheck_module.RULED_PENALTY)
    for method in methods:
        k = fit_penalty([r for which in TUNING_SETS for r in raw[which][method]])
        if k is not None:
            penalty[method] = k
    agreement = dict(selfcheck_module.AXIAL_AGREEMENT)
    for method in methods:
        a = fit_agreement([r for which in TUNING_SETS for r in raw[which][method]])
        if a is not None:
            agreement[method] = a
    extrapolation = dict(selfcheck_module.EXTRAPOLATION_AGREEMENT)
    for method in methods:
        a = fit_agreement([r for which in TUNING_SETS for r in raw[which][method]], 9)
        if a is not None:
            extrapolation[method] = a
    data = {which: {method: with_rooms(raw[which][method], unruled.get(method), penalty.get(method),
                                       agreement.get(method), extrapolation.get(method))
                    for method in methods} for which in sets}
    for method in methods:
        calib[method] = fit([r for which in TUNING_SETS for r in data[which][method]])
        rule = (f"; without the rule: bootstrap {unruled[method]:+.1f} dB" if method in unruled else "")
        rule += (f"; the ruled bootstrap penalised by {penalty[method]:g} dB" if method in penalty else "")
        rule += (f"; axial agreement below {agreement[method]:g} dB widens" if method in agreement else "")
        rule += (f"; extrapolation agreement below {extrapolation[method]:g} dB widens" if method in extrapolation else "")
        say(f"\n{method}: offset {calib[method][0]:+.1f} dB, ± {calib[method][1]:.1f} dB + "
            f"{selfcheck_module.WIDENING:g} × (|disagreement| + rule room + ruled lift + agreement shortfalls) "
            f"(fitted on {' + '.join(TUNING_SETS)}{rule})")
        for which in sets:
            say(f"  {which:7s} ({tag(which):20s}): {summary(data[which][method], *calib[method])}")
    tables_md = {}
    lines = ["| method | offset | ± | set | bias | spread | max error | inside ± |", "|---|---|---|---|---|---|---|---|"]
    for method in methods:
        offset, band = calib[method]
        for k, which in enumerate(sets):
            bias, spread, worst, inside, n = stats(data[which][method], offset, band)
            head = f"| `{method}` | {offset:+.1f} dB | {band:.1f} dB" if k == 0 else "| | |"
            lines.append(f"{head} | {which} ({tag(which)}) | {bias:+.2f} | {spread:.2f} | {worst:.2f} | {inside}/{n} |")
    tables_md["methods"] = lines
    if DEFAULT_METHOD in methods:
        offset, band = calib[DEFAULT_METHOD]
        lines = ["| material | set | true | predicted | bootstrap | without the rule | disagreement | sharpening "
                 "| rule room | axial agreement (shortfall) | extrapolation agreement (shortfall) | error |",
                 "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for which in sets:
            for row, raw_row in zip(data[which][DEFAULT_METHOD], raw[which][DEFAULT_METHOD]):
                name, t, b, d, sharp, room, b0, short, beyond = row
                sharp = "–" if sharp is None else f"{sharp:+.1f}"
                agree = "–" if raw_row[8] is None else f"{raw_row[8]:.1f} ({short:.1f})"
                agree += " | " + ("–" if raw_row[9] is None else f"{raw_row[9]:.1f} ({beyond:.1f})")
                lines.append(f"| {name} | {which} | {t:.1f} | {b + offset:.1f} ± {band + widening(row):.1f} | {b:.1f} | "
                             f"{b0:.1f} | {d:+.1f} | {sharp} | {room:.1f} | {agree} | {t - b - offset:+.1f} |")
        tables_md["materials"] = lines
    for text in tables_md.values():
        say()
        for line in text:
            say(line)
    constants = {"CALIBRATION": "CALIBRATION = {" + ", ".join(f'"{m}": ({o}, {u})' for m, (o, u) in calib.items()) + "}",
                 "CALIBRATION_UNRULED": "CALIBRATION_UNRULED = {" + ", ".join(f'"{m}": {o}' for m, o in unruled.items()) + "}",
                 "RULED_PENALTY": "RULED_PENALTY = {" + ", ".join(f'"{m}": {k:g}' for m, k in penalty.items()) + "}",
                 "AXIAL_AGREEMENT": "AXIAL_AGREEMENT = {" + ", ".join(f'"{m}": {a:g}' for m, a in agreement.items()) + "}",
                 "EXTRAPOLATION_AGREEMENT": "EXTRAPOLATION_AGREEMENT = {" + ", ".join(
                     f'"{m}": {a:g}' for m, a in extrapolation.items()) + "}"}
    say("\n" + constants["CALIBRATION"])
    for name in ("CALIBRATION_UNRULED", "RULED_PENALTY", "AXIAL_AGREEMENT", "EXTRAPOLATION_AGREEMENT"):
        say(constants[name])
    if args.geometries and DEFAULT_METHOD in methods:
        # other plans: per geometry class, fitted on the tuning and demo sets at its geometries
        raw_other = {label: (kind, {which: figures(sets[which], [DEFAULT_METHOD], **options)[DEFAULT_METHOD]
                                    for which in sets}) for label, (kind, options) in GEOMETRIES.items()}
        # device mode: the fitted sets' least unmeasured agreement (selfcheck.UNMEASURED_AGREEMENT)
        unmeasured = dict(selfcheck_module.UNMEASURED_AGREEMENT)
        least = fit_agreement([r for k, by_set in raw_other.values() if k == "partial" for which in TUNING_SETS
                               for r in by_set[which]], 10)
        if least is not None:
            unmeasured[DEFAULT_METHOD] = least
        other = {label: (kind, {which: with_rooms(rows, None, unmeasured=unmeasured.get(DEFAULT_METHOD))
                                for which, rows in by_set.items()}) for label, (kind, by_set) in raw_other.items()}
        fitted = {}
        for kind in dict.fromkeys(k for k, _ in other.values()):
            fitted[kind] = fit([r for k, by_set in other.values() if k == kind for which in TUNING_SETS
                                for r in by_set[which]])
            say(f"\n{kind} plans, {DEFAULT_METHOD}: offset {fitted[kind][0]:+.1f} dB, ± {fitted[kind][1]:.1f} dB "
                f"(fitted on {' + '.join(TUNING_SETS)})")
        lines = ["| plan | class | offset | ± | set | bias | spread | max error | inside ± |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for label, (kind, by_set) in other.items():
            offset, band = fitted[kind]
            for which, rows in by_set.items():
                bias, spread, worst, inside, n = stats(rows, offset, band)
                lines.append(f"| {label} | {kind} | {offset:+.1f} | {band:.1f} | {which} ({tag(which)}) | {bias:+.2f} | "
                             f"{spread:.2f} | {worst:.2f} | {inside}/{n} |")
        tables_md["geometries"] = lines
        say()
        for line in lines:
            say(line)
        constants["CALIBRATION_OTHER"] = "CALIBRATION_OTHER = {" + ", ".join(
            f'"{kind}": {{"{DEFAULT_METHOD}": ({o}, {u})}}' for kind, (o, u) in fitted.items()) + "}"
        constants["UNMEASURED_AGREEMENT"] = "UNMEASURED_AGREEMENT = {" + ", ".join(
            f'"{m}": {a:g}' for m, a in unmeasured.items()) + "}"
        say(constants["CALIBRATION_OTHER"])
        say(constants["UNMEASURED_AGREEMENT"])
    if args.write:
        write(constants, tables_md if full and args.geometries else None, out, accuracy=not args.no_accuracy)


def _timed(measurements):
    """ms of the default method's self-check of each measurement, every cache emptied first, its
    reconstruction passed in as the panel does."""
    from brdf_slices.core.reconstruct import clear_cache
    clear_cache()
    ms = []
    for m in measurements:
        rec = reconstruct(m)
        start = time.perf_counter()
        selfcheck(m, reconstruction=rec)
        ms.append(1000 * (time.perf_counter() - start))
    return ms


def timing():
    """The panel's self-check timed as the module docstring says, twice per design in turn: as
    committed, without the extrapolation agreement (EXTRAPOLATION_AGREEMENT emptied: round six's cost),
    without the axial agreement either (AXIAL_AGREEMENT emptied: round five's cost) and without the
    ruled bootstrap either (RULED_PENALTY emptied too: round four's cost)."""
    from brdf_slices.core import models
    names = ("RULED_PENALTY", "AXIAL_AGREEMENT", "EXTRAPOLATION_AGREEMENT")
    committed = tuple(dict(getattr(selfcheck_module, n)) for n in names)
    tables = [simulate(models.tabulate(model)) for model in (models.demo_fabric(), models.demo_materials()["metal_brushed_steel"])]
    designs = (("as committed", committed), ("without the extrapolation agreement", committed[:2] + ({},)),
               ("without it and the axial agreement", (committed[0], {}, {})),
               ("without them and the ruled bootstrap", ({}, {}, {})))
    try:
        for label, design in designs * 2:
            for n, value in zip(names, design):
                setattr(selfcheck_module, n, value)
            ms = _timed(tables)
            print(f"{DEFAULT_METHOD} self-check, UTIA plan, {label}: first measurement of the geometry {ms[0]:.0f} ms "
                  f"(the shifted geometries' operators prepared), the next {ms[1]:.0f} ms", flush=True)
    finally:
        for n, value in zip(names, committed):
            setattr(selfcheck_module, n, value)
    m = tables[0]   # the extrapolation agreement alone (its one line sum and mask), the tables at hand
    rec, lin = reconstruct(m), reconstruct(m, "linear")
    sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, DEFAULT_METHOD, rec, lines=True)
    both = selfcheck_module.combined(sse, ruled, committed[0][DEFAULT_METHOD])
    ms = []
    for _ in range(20):
        start = time.perf_counter()
        selfcheck_module.extrapolation_agreement(m, rec, both, count, lin)
        ms.append(1000 * (time.perf_counter() - start))
    print(f"the extrapolation agreement alone (demo fabric, its tables at hand): {np.median(ms):.1f} ms (median of 20)")
    device = [simulate(models.tabulate(model), pairs=DEVICE_PAIRS)
              for model in (models.demo_fabric(), models.demo_materials()["metal_brushed_steel"])]
    kept = dict(selfcheck_module.UNMEASURED_AGREEMENT)
    try:
        for label, value in (("as committed", kept), ("without its figures (UNMEASURED_AGREEMENT emptied)", {})) * 2:
            selfcheck_module.UNMEASURED_AGREEMENT = value
            ms = _timed(device)
            print(f"{DEFAULT_METHOD} self-check, device mode (tuning.DEVICE_PAIRS), {label}: first measurement of the "
                  f"geometry {ms[0]:.0f} ms, the next {ms[1]:.0f} ms", flush=True)
    finally:
        selfcheck_module.UNMEASURED_AGREEMENT = kept


def front_variants(names):
    """The default method's prediction error (offset fitted on the tuning and demo sets) when its
    bootstrap keeps the front rule (R and reconstructions with it; its shifted or unshifted
    bootstraps alone), or leaves it out (the reconstructions without it, of R with it or of R
    without it: the self-check's choice); and the rule's gain in true and in bootstrap PSNR."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    off = dict(selfcheck_module.BOOTSTRAP_PARAMS[DEFAULT_METHOD])
    keys = ("with the rule", "with it, shifted alone", "with it, unshifted alone", "R with it, rows without",
            "without the rule (kept)")
    rows = {which: [] for which in names}
    for which in names:
        for name, ref, m in tables(which):
            peak = float(np.max(np.abs(m.samples())))
            db = lambda e, n: 10 * np.log10(peak ** 2 / (np.sum(e) / n))
            rec, rec_off = reconstruct(m, DEFAULT_METHOD), reconstruct(m, DEFAULT_METHOD, **off)
            true, true_off = metrics.psnr(ref.values, rec.values), metrics.psnr(ref.values, rec_off.values)
            boot = {}
            for key, table, params in ((keys[0], rec, {}), (keys[3], rec, off), (keys[4], rec_off, off)):
                sse, n, _, _ = selfcheck_module.bootstrap_pool(m, DEFAULT_METHOD, table, True, **params)
                boot[key] = db(sse, n)
            for key, variants in ((keys[1], selfcheck_module.VARIANTS), (keys[2], selfcheck_module.KEEP_VARIANTS)):
                sse, n = selfcheck_module.bootstrap_errors(m, DEFAULT_METHOD, rec, variants)
                boot[key] = db(sse, n)
            rows[which].append((true, true_off, boot))
            print(f"{which:9s} {name:30s} true {true:5.1f} (without the rule {true_off:5.1f}) bootstrap "
                  + " / ".join(f"{boot[k]:5.1f}" for k in keys), flush=True)
    fitted = [r for which in TUNING_SETS for r in rows[which]]
    gain = np.array([t - t0 for t, t0, _ in fitted])
    moved = np.array([b[keys[0]] - b[keys[4]] for _, _, b in fitted])
    print(f"\nthe front rule on {' + '.join(TUNING_SETS)}: true PSNR {gain.mean():+.1f} ± {gain.std():.1f} dB, "
          f"bootstrap PSNR {moved.min():+.1f} to {moved.max():+.1f} dB")
    print("| bootstrap | offset | " + " | ".join(names) + " |\n|---|---|" + "---|" * len(names))
    for key in keys:
        offset = float(np.mean([t - b[key] for t, _, b in fitted]))
        cells = []
        for which in names:
            err = np.array([t - b[key] - offset for t, _, b in rows[which]])
            cells.append(f"{err.mean():+.1f} / {err.std():.1f}")
        print(f"| {key} | {offset:+.1f} | " + " | ".join(cells) + " |")


def print_design_header(families):
    """The header of a design comparison (round four's and five's studies)."""
    print("\n| design | offset | band | " + " | ".join(families) + " | all inside |\n|---|---|---|"
          + "---|" * len(families) + "---|")


def print_design_row(label, table, fitted, sets, families):
    """One design's row: offset and band fitted on the ``fitted`` rows of ``table``, then bias / spread /
    inside per family of ``sets`` and the total inside."""
    offset, band = fit([t for t, f in zip(table, fitted) if f])
    cells, total = [], 0
    for which in families:
        bias, spread, _, inside, _ = stats([t for t, w in zip(table, sets) if w == which], offset, band)
        cells.append(f"{bias:+.1f} / {spread:.2f} / {inside}")
        total += inside
    print(f"| {label} | {offset:+.1f} | {band:.1f} | " + " | ".join(cells) + f" | {total}/{len(table)} |")


def round_four(names):
    """The fourth round's study (module docstring): per family, the isotropic subspaces' true
    error against the bootstrap of R with and without those choices, and the grazing subspace's;
    per material the rule's true gain against its change q; the designs, fitted on tuning + demo."""
    from brdf_slices.core.reconstruct import prepare
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    boot_params = selfcheck_module.BOOTSTRAP_PARAMS[DEFAULT_METHOD]
    rows, iso = [], {which: [] for which in names}
    print("| material | set | true gain of the rule | 10 log10 q | room |\n|---|---|---|---|---|")
    for which in names:
        for name, ref, m in tables(which):
            peak = float(np.max(np.abs(m.samples())))
            db = lambda mse: float(10 * np.log10(peak ** 2 / mse))
            rec = reconstruct(m, DEFAULT_METHOD)
            bare = reconstruct(m, DEFAULT_METHOD, **boot_params)
            without, _ = selfcheck_module.stand_in(m, DEFAULT_METHOD, None)
            chosen = [key for key, rule in prepare(m, DEFAULT_METHOD, **boot_params).choices(m.samples()) if rule == "isotropic"]
            stand_ins = (("R", bare, boot_params), ("R'", without, boot_params), ("R's", _scaled(m, bare, without, chosen),
                         boot_params), ("R0 with the rule", bare, {}), ("R1", rec, boot_params), ("R1 with the rule", rec, {}))
            pools = {key: selfcheck_module.bootstrap_pool(m, DEFAULT_METHOD, table, True, **params)
                     for key, table, params in stand_ins}
            truth = np.asarray(ref.values)
            row = {"set": which, "true": metrics.psnr(truth, rec.values), "bare": metrics.psnr(truth, bare.values),
                   "change": db(np.mean((rec.values - bare.values) ** 2)),
                   **{key: db(np.sum(p[0]) / p[1]) for key, p in pools.items()},
                   **{"dis " + key: p[2] for key, p in pools.items()},
                   "R and R' pooled": db(0.5 * (np.sum(pools["R"][0]) + np.sum(pools["R'"][0])) / pools["R"][1])}
            # the grazing θi = θv subspace: its share of the true error, true over bootstrap error there
            true_sub = np.sum((rec.values - truth) ** 2, axis=(1, 3, 4))
            top = truth.shape[0] - 1
            row["grazing"] = (true_sub[top, top] / true_sub.sum(), 10 * np.log10(
                true_sub[top, top] / truth[0, :, 0].size / (pools["R'"][0][top, top] / (pools["R'"][1] / truth.shape[0] ** 2))))
            rows.append(row)
            if chosen:   # per value, channels summed: the true error and the two bootstraps' there
                at = lambda e: np.sum([e[a, b] for a, b in chosen])
                true_e = at(np.sum((bare.values - truth) ** 2, axis=(1, 3, 4))) / (truth[0, :, 0].size * len(chosen))
                per = [at(p[0]) / (p[1] / truth.shape[0] ** 2 * len(chosen)) for p in (pools["R"], pools["R'"])]
                iso[which].append((len(chosen), 10 * np.log10(true_e / per[0]), 10 * np.log10(true_e / per[1])))
            unruled = selfcheck_module.CALIBRATION_UNRULED[DEFAULT_METHOD]   # as committed
            row["q"] = row["R'"] + unruled - row["change"]
            room = selfcheck_module.rule_room(row["R'"], row["change"], unruled)
            print(f"| {name} | {which} | {row['true'] - row['bare']:+.1f} | {row['q']:+.1f} | {room:.1f} |", flush=True)
    print("\nisotropic subspaces (halfvector without the rule): true over bootstrap error there, dB")
    print("| set | materials with some | subspaces | R (with the choices) | R' (without them) |\n|---|---|---|---|---|")
    for which, entries in iso.items():
        if entries:
            e = np.array(entries)
            print(f"| {which} | {len(entries)} | {int(e[:, 0].sum())} | {e[:, 1].mean():+.1f} | {e[:, 2].mean():+.1f} |")
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    print("\nthe grazing subspace θi = θv = 75° (halfvector, R'): share of the true error, true over bootstrap error")
    print("| set | share | true / bootstrap |\n|---|---|---|")
    for which in dict.fromkeys(sets):
        g = np.array([r["grazing"] for r in rows if r["set"] == which])
        print(f"| {which} | {100 * g[:, 0].mean():.0f} % | {g[:, 1].mean():+.1f} dB |")
    gain = np.array([r["true"] - r["bare"] for r in rows])
    q = np.array([r["q"] for r in rows])
    print(f"correlation of the rule's true gain with q (dB): {np.corrcoef(q[fitted], gain[fitted])[0, 1]:+.2f} on "
          f"{' + '.join(TUNING_SETS)}, {np.corrcoef(q, gain)[0, 1]:+.2f} on all")
    # the designs: (stand-in's bootstrap, its disagreement, a shift of the prediction, the rule's room)
    g = lambda r, stand_in: r[stand_in + " with the rule"] - r[stand_in]   # the rule's gain bootstrapped
    designs = {"round three (R with the isotropic choices)": ("R", "R", lambda r: 0.0, False),
               "round three's R and the rule's room": ("R", "R", lambda r: 0.0, True),
               "R and R' pooled half and half": ("R and R' pooled", "R'", lambda r: 0.0, False),
               "R' in part, scaled by the isotropic evidence, and the room": ("R's", "R's", lambda r: 0.0, True),
               "R' (without them)": ("R'", "R'", lambda r: 0.0, False),
               "R' and ½ g(R1)": ("R'", "R'", lambda r: 0.5 * g(r, "R1"), False),
               "R', ¼ (g(R0) + g(R1)) and the room": ("R'", "R'", lambda r: 0.25 * (g(r, "R0") + g(r, "R1")), True),
               "R' and the rule's room (kept)": ("R'", "R'", lambda r: 0.0, True)}
    for r in rows:
        r["R0"] = r["R"]
    families = list(dict.fromkeys(sets))
    print_design_header(families)
    for label, (key, dis, shift, room) in designs.items():
        unruled = round(float(np.mean([r["bare"] - r[key] for r, f in zip(rows, fitted) if f])), 1)
        table = [(None, r["true"], r[key] + shift(r), r["dis " + dis], None,
                  selfcheck_module.rule_room(r[key], r["change"], unruled) if room else 0.0) for r in rows]
        print_design_row(label, table, fitted, sets, families)


def evidence_ratios(m):
    """{subspace (a, b): (e_blend, e_rows)} of the default method's front-rule evidence on ``m``: the
    squared errors of its left-out axial slice predicted by the rule and the rows blended with the
    rule's share (as :meth:`FrontRule.accepted` weighs them) and by the rows alone.  Reads the
    rule's private evidence rows (no accessor exists; core/reconstruct/front.py is not this script's)."""
    from brdf_slices.core.reconstruct import front, prepare
    from brdf_slices.core.reconstruct.operator import channel_major
    op = prepare(m, DEFAULT_METHOD)
    samples = np.ascontiguousarray(channel_major(m.samples(), m.n_samples).T)
    rule = op._front
    if rule._evidence_rows is None:
        return {}
    share = rule.accepted(samples)
    (src, truth, key_of), (h_idx, h_w, h_truth, h_key) = rule._evidence_rows
    if rule._evidence_stack is not None:
        values = rule._evidence_stack.values(samples, rule.mode, front.ratio_floor(samples)).reshape(-1, samples.shape[1])
    else:
        values = np.empty((rule.n_values, samples.shape[1]))
        rule.values_into(samples, values)
    mine = values[src]
    own = front.apply_rows(samples, h_idx, h_w, np.empty((h_idx.shape[0], 1, samples.shape[1])))[:, 0]
    a, b = np.lexsort((truth, key_of)), np.lexsort((h_truth, h_key))   # the same samples in one order
    assert np.array_equal(truth[a], h_truth[b]) and np.array_equal(key_of[a], h_key[b])
    mine, own, measured, key_of = mine[a], own[b], samples[truth[a]], key_of[a]
    out = {}
    for k, key in enumerate(rule._evidence_keys):
        w, sel = share.get(key, 0.0), key_of == k
        out[key] = (float(np.sum((w * mine[sel] + (1 - w) * own[sel] - measured[sel]) ** 2)),
                    float(np.sum((own[sel] - measured[sel]) ** 2)))
    return out


def round_five(names):
    """The fifth round's study (module docstring): per material the front rule's true gain against
    the gain its evidence measures, and the designs that carry the rule's gain per material, each
    fitted on tuning + demo (offset: the mean; the named parameter by its stated criterion)."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    off = selfcheck_module.BOOTSTRAP_PARAMS[DEFAULT_METHOD]
    unruled_offset = selfcheck_module.CALIBRATION_UNRULED[DEFAULT_METHOD]
    rows = []
    for which in names:
        for name, ref, m in tables(which):
            rec = reconstruct(m, DEFAULT_METHOD)
            bare = reconstruct(m, DEFAULT_METHOD, **off)
            check = selfcheck(m, reconstruction=rec)
            sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, DEFAULT_METHOD, rec)
            peak = float(np.max(np.abs(m.samples())))
            parts = (sse, ruled, count, peak)
            b0 = _db(parts, None)
            ev = evidence_ratios(m)
            pooled = sum(e for e, _ in ev.values()) / sum(e for _, e in ev.values())
            ratio = np.full(sse.shape, pooled)   # subspaces without evidence (θi = θv) take the pooled ratio
            for (a, b), (e, e_rows) in ev.items():
                ratio[a, b] = ratio[b, a] = e / e_rows if e_rows > 0 else 1.0
            theta = m.grid.theta
            ratio[(theta[:, None] == 0) | (theta[None, :] == 0)] = 1.0
            delta = np.abs(theta[:, None] - theta[None, :])
            classes = [np.sum(sse[(delta == 0) & (theta[:, None] > 0)]), np.sum(sse[~((delta == 0) & (theta[:, None] > 0))])]
            rows.append({"set": which, "name": name, "true": metrics.psnr(ref.values, rec.values),
                         "bare": metrics.psnr(ref.values, bare.values), "b0": b0, "parts": parts,
                         "b1": float(10 * np.log10(peak ** 2 * count / np.sum(ruled))),
                         "evidence": -10 * np.log10(np.sum(sse * ratio) / np.sum(sse)),
                         "classes": np.array(classes) / count / peak ** 2, "dis": check["disagreement_db"],
                         "room": selfcheck_module.rule_room(b0, check["rule_change_db"], unruled_offset)})
            print(f"  {which:10s} {name:32s} gain {rows[-1]['true'] - rows[-1]['bare']:+5.1f} dB, measured by the "
                  f"evidence {rows[-1]['evidence']:+5.1f} dB", flush=True)
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    gain = np.array([r["true"] - r["bare"] for r in rows])
    measured = np.array([r["evidence"] for r in rows])
    print(f"\ncorrelation of the rule's true gain with the gain its evidence measures: "
          f"{np.corrcoef(measured[fitted], gain[fitted])[0, 1]:+.2f} on {' + '.join(TUNING_SETS)}, "
          f"{np.corrcoef(measured, gain)[0, 1]:+.2f} on all")
    true = np.array([r["true"] for r in rows])
    b0 = np.array([r["b0"] for r in rows])
    residual = true - b0
    # the evidence's gain: weight by least squares of the residual on the fitted sets
    weight = np.polyfit(measured[fitted], residual[fitted], 1)[0]
    # per-class offsets (θi = θv > 0, the rest): the pair of a 0.5 dB grid with the least spread
    grid = np.arange(-8.0, 8.01, 0.5)
    by_class = lambda o: -10 * np.log10(np.array([np.sum(r["classes"] * 10 ** (-np.array(o) / 10)) for r in rows]))
    pair = min(((x, y) for x in grid for y in grid), key=lambda o: np.std((true - by_class(o))[fitted]))
    # whole table: the ruled bootstrap counts beyond the largest excess seen on the fitted sets
    b1 = np.array([r["b1"] for r in rows])
    excess = (b1 + np.mean((true - b1)[fitted])) - (b0 + np.mean((true - b0)[fitted]))
    threshold = float(np.max(excess[fitted]))
    own = float(np.mean((true - b0)[fitted]) - np.mean((true - b1)[fitted]))   # each bootstrap at its own offset
    penalty = fit_penalty([(None, r["true"], None, None, None, None, None, r["parts"]) for r, f in zip(rows, fitted) if f])
    minimum = lambda k: np.array([_db(r["parts"], k) for r in rows])
    # (figure, lifted): the designs marked widen the ± by half the lift of the ruled bootstrap
    designs = {"round four (the rule's mean gain in the offset)": (b0, 0.0),
               f"the evidence's measured gain, weight {weight:+.3f} (least squares)": (b0 + weight * measured, 0.0),
               f"per-class offsets {pair[0]:+.1f} (θi = θv) / {pair[1]:+.1f} dB (least spread)": (by_class(pair), 0.0),
               f"whole table: the ruled bootstrap beyond {threshold:.1f} dB (the fitted sets' largest excess)":
                   (b0 + np.maximum(0.0, excess - threshold), 0.0),
               "the same, ± widened by half the lift": (b0 + np.maximum(0.0, excess - threshold), 1.0),
               f"per subspace the smaller, each at its own offset ({own:.1f} dB), ± widened by half the lift":
                   (minimum(own), 1.0),
               f"per subspace the smaller, penalty {penalty:g} dB (least spread)": (minimum(penalty), 0.0),
               "the same, ± widened by half the lift (kept)": (minimum(penalty), 1.0)}
    families = list(dict.fromkeys(sets))
    print_design_header(families)
    for label, (boot, lifted) in designs.items():
        table = [(None, r["true"], x, r["dis"], None, r["room"], x - lifted * (x - r["b0"])) for r, x in zip(rows, boot)]
        print_design_row(label, table, fitted, sets, families)


def round_six(names, widths=(1, 2, 3, 4)):
    """The sixth round's study (module docstring): per material the axial agreement
    (:func:`selfcheck.axial_agreement`) for bands of ``widths`` azimuth steps either side of the axial
    line, printed for every family first; then the designs, the ± widened by WIDENING × the shortfall
    below the fitted sets' least agreement (tuning + demo), against round five's (no shortfall)."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    penalty = selfcheck_module.RULED_PENALTY[DEFAULT_METHOD]
    rows, kept = [], selfcheck_module.AXIAL_BAND
    print("| material | set | error of round five | " + " | ".join(f"agreement ±{w} steps" for w in widths) + " |\n|---|---|---|"
          + "---|" * len(widths))
    for which in names:
        for name, ref, m in tables(which):
            rec = reconstruct(m, DEFAULT_METHOD)
            check = selfcheck(m, reconstruction=rec)
            sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, DEFAULT_METHOD, rec, lines=True)
            both = selfcheck_module.combined(sse, ruled, penalty)
            agree = []
            try:
                for w in widths:
                    selfcheck_module.AXIAL_BAND = w
                    agree.append(selfcheck_module.axial_agreement(m, rec, both, count))
            finally:
                selfcheck_module.AXIAL_BAND = kept
            peak = float(np.max(np.abs(m.samples())))
            b0 = float(10 * np.log10(peak ** 2 * count / np.sum(sse)))
            true = metrics.psnr(ref.values, rec.values)
            rows.append({"set": which, "true": true, "boot": check["bootstrap_psnr_db"], "b0": b0, "agree": agree,
                         "dis": check["disagreement_db"], "room": check["rule_room_db"]})
            print(f"| {name} | {which} | {true - check['predicted_psnr_db']:+.1f} | "
                  + " | ".join("–" if a is None else f"{a:.1f}" for a in agree) + " |", flush=True)
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    families = list(dict.fromkeys(sets))
    print_design_header(families)
    table = lambda short: [(None, r["true"], r["boot"], r["dis"], None, r["room"], r["b0"], x) for r, x in zip(rows, short)]
    print_design_row("round five (no shortfall)", table([0.0] * len(rows)), fitted, sets, families)
    for j, w in enumerate(widths):
        least = fit_agreement([(None,) * 8 + (r["agree"][j],) for r, f in zip(rows, fitted) if f])
        short = [0.0 if r["agree"][j] is None else min(max(least - r["agree"][j], 0.0), selfcheck_module.AGREEMENT_CAP)
                 for r in rows]
        mark = " (kept)" if w == kept else ""
        print_design_row(f"± widened by {selfcheck_module.WIDENING:g} × the shortfall below {least:g} dB, "
                         f"band ±{w} steps{mark}", table(short), fitted, sets, families)


def held_params(m):
    """The parameters the self-check's held-out slices use on ``m`` (the direction metric's where
    ``halfvector`` switched to it)."""
    if not selfcheck_module._direction_switched(m, DEFAULT_METHOD, {}):
        return {}
    from brdf_slices.core.reconstruct.halfvector import DIRECTION_METRIC
    return dict(DIRECTION_METRIC)


def round_seven_rows(names):
    """Per material of ``names`` (after tuning + demo) the figures of the seventh round's study, by
    azimuth line (θi, θv, k) (:func:`selfcheck.line_sums`): the true error of the method (``true``) and
    without its front rule (``true0``), the rule's change (``change``: the method's table less R0's,
    squared), ``linear``'s (``lin``), the table's level (``level``: its squares), R0's (``level0``) and
    the combined bootstrap's error (``boot``, of ``count`` values); the self-check's figures."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    off = selfcheck_module.BOOTSTRAP_PARAMS[DEFAULT_METHOD]
    penalty = selfcheck_module.RULED_PENALTY[DEFAULT_METHOD]
    lines = selfcheck_module.line_sums
    rows = []
    for which in names:
        for name, ref, m in tables(which):
            rec = reconstruct(m, DEFAULT_METHOD)
            bare = reconstruct(m, DEFAULT_METHOD, **off)
            lin = reconstruct(m, "linear")
            check = selfcheck(m, reconstruction=rec)
            sse, ruled, count, _, _, _ = selfcheck_module.bootstrap_parts(m, DEFAULT_METHOD, rec, lines=True)
            v, v0, t = (np.asarray(x, dtype=np.float64) for x in (rec.values, bare.values, ref.values))
            rows.append({"set": which, "name": name, "check": check, "count": count, "size": v.size,
                         "psnr": metrics.psnr(t, v), "psnr0": metrics.psnr(t, v0), "psnr_linear": metrics.psnr(t, lin.values),
                         "peak": float(np.max(np.abs(m.samples()))), "x": selfcheck_module.extrapolated_lines(m),
                         "true": lines((v - t) ** 2), "true0": lines((v0 - t) ** 2), "change": lines((v - v0) ** 2),
                         "lin": lines((v - lin.values) ** 2), "level": lines(v ** 2), "level0": lines(v0 ** 2),
                         "boot": selfcheck_module.combined(sse, ruled, penalty), "boot0": sse,
                         "held": selfcheck_module.held_out_lines(m, DEFAULT_METHOD, **held_params(m))})
            print(f"{which:13s} {name:36s} true {metrics.psnr(t, v):5.1f} predicted {check['predicted_psnr_db']:5.1f}",
                  flush=True)
    return rows


def round_seven_figures(r):
    """{figure: dB} of one row of :func:`round_seven_rows`: over the lines X above every swept elevation
    (:func:`selfcheck.extrapolated_lines`) the rule's change over the table's level there (``change/level``),
    over the predicted error of the whole table (``change/predicted``) and over the bootstrap's error in X
    (``change/boot``); ``linear``'s difference over the bootstrap's error in X (the extrapolation
    agreement); the rule's lift of the level in X; the held-out slices' error in X over the bootstrap's;
    X's share of the table's level; the rule's change outside X over the predicted error (the sheens);
    and, from the truth: the true error in X over the bootstrap's, the rule's gain (whole table)."""
    x, db = r["x"], lambda v: float(10 * np.log10(max(v, 1e-30)))
    predicted = r["size"] * r["peak"] ** 2 * 10 ** (-r["check"]["predicted_psnr_db"] / 10)
    boot = r["boot"][x].sum() * r["size"] / r["count"]   # the bootstrap's squared error in X, per table
    held = r["held"][0][x].sum() / max(r["held"][1][x].sum(), 1) * x.sum() * r["size"] / x.size
    return {"change/level": db(r["change"][x].sum() / r["level"][x].sum()), "change/predicted": db(r["change"][x].sum() / predicted),
            "change/boot": db(r["change"][x].sum() / boot), "extrapolation agreement": db(r["lin"][x].sum() / boot),
            "lift": db(r["level"][x].sum() / r["level0"][x].sum()), "held-out/boot": db(held / boot),
            "level share": db(r["level"][x].sum() / r["level"].sum()),
            "change outside/predicted": db(r["change"][~x].sum() / predicted),
            "true/boot (truth)": db(r["true"][x].sum() / boot), "rule gain (truth)": r["psnr"] - r["psnr0"]}


# the figures of round seven's designs: (figure, +1 where large values widen, −1 where small ones do)
ROUND_SEVEN_DESIGNS = (("extrapolation agreement", -1), ("change/boot", 1), ("change/predicted", 1), ("change/level", 1),
                       ("lift", 1), ("held-out/boot", 1), ("level share", 1), ("change outside/predicted", 1))


def round_seven(names):
    """The seventh round's study (module docstring): per material every figure of
    :func:`round_seven_figures` printed for every family first, their correlations with round six's
    prediction error, then the designs: the ± widened by WIDENING × each figure's excess beyond the
    fitted sets' extreme (capped as the agreements), and the prediction moved by a least-squares slope
    on the extrapolation agreement (both fitted on tuning + demo), against round six's."""
    rows = round_seven_rows(names)
    figs = [round_seven_figures(r) for r in rows]
    keys = list(figs[0])
    print("\n| material | set | error of round six | " + " | ".join(keys) + " |\n|---|---|---|" + "---|" * len(keys))
    err = np.array([r["psnr"] - r["check"]["predicted_psnr_db"] for r in rows])
    for r, f, e in zip(rows, figs, err):
        print(f"| {r['name']} | {r['set']} | {e:+.1f} | " + " | ".join(f"{f[k]:.1f}" for k in keys) + " |")
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    print("\n| figure | correlation with the error, tuning + demo | the other families |\n|---|---|---|")
    for k in keys:
        v = np.array([f[k] for f in figs])
        print(f"| {k} | {np.corrcoef(v[fitted], err[fitted])[0, 1]:+.2f} | {np.corrcoef(v[~fitted], err[~fitted])[0, 1]:+.2f} |")
    families = list(dict.fromkeys(sets))
    cap = selfcheck_module.AGREEMENT_CAP
    base = []
    for r in rows:
        c = r["check"]
        b0 = float(10 * np.log10(r["peak"] ** 2 * r["count"] / np.sum(r["boot0"])))
        base.append((None, r["psnr"], c["bootstrap_psnr_db"], c["disagreement_db"], None, c["rule_room_db"] or 0.0, b0,
                     selfcheck_module.agreement_shortfall(c["axial_agreement_db"], DEFAULT_METHOD)))
    print_design_header(families)
    print_design_row("round six", base, fitted, sets, families)
    for k, sign in ROUND_SEVEN_DESIGNS:
        v = np.array([f[k] for f in figs])
        edge = float(v[fitted].min() if sign < 0 else v[fitted].max())
        table = [row + (min(max(sign * (x - edge), 0.0), cap),) for row, x in zip(base, v)]
        print_design_row(f"± widened by {selfcheck_module.WIDENING:g} × {k} {'below' if sign < 0 else 'above'} "
                         f"{edge:.1f} dB", table, fitted, sets, families)
    v = np.array([f["extrapolation agreement"] for f in figs])
    boot = np.array([row[2] for row in base])
    slope = np.polyfit(v[fitted], (err + boot)[fitted] - boot[fitted], 1)[0]
    moved = lambda row, b: row[:2] + (b,) + row[3:6] + (row[6] + b - row[2],) + row[7:]   # the lift kept
    table = [moved(row, row[2] + slope * x) for row, x in zip(base, v)]
    print_design_row(f"moved by {slope:+.3f} dB/dB × the extrapolation agreement (least squares)", table, fitted,
                     sets, families)
    # the bootstrap's error in X scaled by the hidden factor (true/boot there) fitted on the agreement
    hidden = np.array([f["true/boot (truth)"] for f in figs])
    c1, c0 = np.polyfit(v[fitted], hidden[fitted], 1)
    for clip in (False, True):
        table = []
        for row, r, a in zip(base, rows, v):
            rho = c0 + c1 * (min(a, fit_agreement([(None,) * 9 + (x,) for x in v[fitted]], 9)) if clip else a)
            rho = max(rho, 0.0) if clip else rho
            bx, bn = r["boot"][r["x"]].sum(), r["boot"][~r["x"]].sum()
            b = float(10 * np.log10(r["peak"] ** 2 * r["count"] / (bn + bx * 10 ** (rho / 10))))
            table.append(moved(row, b))
        print_design_row(f"the bootstrap's error in X × 10^(({c0:+.2f} {c1:+.3f} × the agreement)/10) (truth/boot "
                         f"there fitted on it){', the agreement clipped at the least, the factor ≥ 1' if clip else ''}",
                         table, fitted, sets, families)


def _scaled(m, bare, without, chosen):
    """R + s (R' − R) in each isotropic subspace, s = √(ratio / 0.1), 1 at most: ratio = the
    isotropic rule's over the half-vector rows' mean squared error on the left-out axial slice."""
    from brdf_slices.core.reconstruct import method_parameters
    from brdf_slices.core.reconstruct.geometry import subspace_geometries
    from brdf_slices.core.reconstruct.halfvector import isotropic_rows
    values, out = m.samples(), np.array(bare.values, dtype=np.float64)
    geoms, theta = subspace_geometries(m), m.grid.theta
    held = selfcheck_module._held_out_rows(m, DEFAULT_METHOD, method_parameters(
        DEFAULT_METHOD, selfcheck_module.BOOTSTRAP_PARAMS[DEFAULT_METHOD]))
    for a, b in chosen:
        geom = geoms[(theta[a], theta[b])]
        left = geom.sample_index[geom.axial.index]
        idx, w = isotropic_rows(geom, geom.axial_phi_i(geom.axial.phi_v), geom.axial.phi_v)
        e_iso = np.mean((np.einsum("pk,pkc->pc", w, values[geom.sample_index[idx]]) - values[left]) ** 2)
        e_rows = [np.mean((np.einsum("pk,pkc->pc", hw, values[hi]) - values[hl]) ** 2)
                  for _, hl, hi, hw in held if np.array_equal(np.sort(hl), np.sort(left))]
        s = min(1.0, np.sqrt(e_iso / e_rows[0] / 0.1)) if e_rows and e_rows[0] > 0 else 1.0
        for i, j in {(a, b), (b, a)}:
            out[i, :, j] += s * (np.asarray(without.values)[i, :, j] - out[i, :, j])
    return TabulatedBRDF(m.grid, out, channels=m.channels)


def _stand_in(m, values):
    return TabulatedBRDF(m.grid, values, channels=m.channels)


def _alternative_errors(m, rec, params):
    """{name: pooled squared bootstrap errors per subspace (θi, θv)} of ``halfvector`` (with
    ``params``, the self-check's :func:`stand_in`) for the stand-ins of :func:`alternatives`, and
    the retro disagreement (dB)."""
    pooled = lambda table: selfcheck_module.pooled_errors(m, "halfvector", reconstruction=table, **params)
    sse, count, disagreement = pooled(rec)
    R = np.asarray(rec.values, dtype=np.float64)
    out = {"R": sse, "sharpened": pooled(_stand_in(m, selfcheck_module.sharpened(R, m.grid)))[0]}
    every = R.copy()  # the lines beside the mirror line of every subspace, not only θi = θv
    n, p = m.grid.phi.size, np.arange(m.grid.phi.size)
    for a in np.flatnonzero(m.grid.theta > 0):
        for b in np.flatnonzero(m.grid.theta > 0):
            for k in (n // 2 - 1, n // 2 + 1):
                every[a, p, b, (p - k) % n] = np.sqrt(np.clip(R[a, p, b, (p - k + 1) % n], 0, None)
                                                      * np.clip(R[a, p, b, (p - k - 1) % n], 0, None))
    out["sharpened everywhere"] = pooled(_stand_in(m, every))[0]
    blur = 0.25 * (np.roll(R, 1, 1) + np.roll(R, -1, 1) + np.roll(R, 1, 3) + np.roll(R, -1, 3))
    for gamma in (0.5, 2.0):
        out[f"unsharp {gamma:g}"] = pooled(_stand_in(m, np.maximum(R + gamma * (R - blur), 0.0)))[0]
    for other in ("linear", "stencil"):
        out[other] = pooled(reconstruct(m, other))[0]
    # iterated: each variant's reconstruction bootstrapped again with the next variant of its group
    second = 0.0
    for group in (selfcheck_module.VARIANTS, selfcheck_module.KEEP_VARIANTS):
        for j, (rotation, shift) in enumerate(group):
            _, test = selfcheck_module.bootstrap(m, "halfvector", rotation, shift, rec, **params)
            turned, again = selfcheck_module.bootstrap(m, "halfvector", *group[(j + 1) % len(group)],
                                                       _stand_in(m, test), **params)
            err = np.sum((again - turned) ** 2, axis=(1, 3, 4))
            equal = np.eye(err.shape[0], dtype=bool)
            second = second + (np.where(equal, 0.5, 1.0) * err if group is selfcheck_module.VARIANTS
                               else np.where(equal, 0.5 * err, 0.0))
    out["iterated"] = second
    # first differences of the measured slices along their azimuths (θi, θv > 0), per sample
    d1 = [np.sum((np.roll(y, 1, axis=0) - y) ** 2) / y.size for s, y in zip(m.slices, np.split(
        m.samples(), np.cumsum([t.phi_v.size for t in m.slices])[:-1])) if s.phi_v.size > 1 and 0 not in s.pair]
    return out, count, disagreement, float(np.mean(d1))


def alternatives(names):
    """The stand-ins and corrections tried for sampling-limited lobes (issue 12, round two; the
    accuracy.md table): each turns bootstrap errors into a prediction with an offset fitted on the
    tuning and demo sets, the ± the largest error there less the retro widening.  The method is
    round two's, without the front rule (:data:`BOOTSTRAP_PARAMS`), its truth as its bootstraps."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    rows = []
    for which in names:
        for name, ref, m in tables(which):
            params = selfcheck_module.BOOTSTRAP_PARAMS["halfvector"]   # round two's R (with the isotropic choices)
            rec = reconstruct(m, "halfvector", **params)
            errors, count, disagreement, d1 = _alternative_errors(m, rec, params)
            rows.append({"set": which, "true": metrics.psnr(ref.values, rec.values), "count": count,
                         "peak": float(np.max(np.abs(m.samples()))), "dis": disagreement, "d1": d1, **errors})
            print(f"  {name}", flush=True)
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    true = np.array([r["true"] for r in rows])
    db = lambda mse: 10 * np.log10(np.array([r["peak"] for r in rows]) ** 2 / mse)
    total = lambda key: np.array([np.sum(r[key]) / r["count"] for r in rows])
    retro = selfcheck_module.WIDENING * np.abs([r["dis"] for r in rows])
    step = _mirror_step(m)
    candidates = {"round one (R only)": (db(total("R")), 0.0),
                  "R pooled with sharpened(R) (kept)": (db(0.5 * (total("R") + total("sharpened"))), 0.0),
                  "the same, ± widened by half the sharpening": (
                      db(0.5 * (total("R") + total("sharpened"))),
                      0.5 * np.abs(db(total("R")) - db(total("sharpened")))),
                  "sharpened(R) alone": (db(total("sharpened")), 0.0),
                  "R pooled with R sharpened in every subspace": (
                      db(0.5 * (total("R") + total("sharpened everywhere"))), 0.0)}
    for gamma in (0.5, 2.0):
        candidates[f"unsharp-masked stand-in, γ = {gamma:g}"] = (db(total(f"unsharp {gamma:g}")), 0.0)
    for lam in (0.5, 1.0):
        candidates[f"iterated bootstrap, λ = {lam:g}"] = (
            db(total("R") * (total("R") / total("iterated")) ** lam), 0.0)
    for other in ("linear", "stencil"):
        candidates[f"`{other}`'s reconstruction as stand-in"] = (db(total(other)), 0.0)
        candidates[f"geometric mix, ¼ `{other}`"] = (db(total("R") ** 0.75 * total(other) ** 0.25), 0.0)
    base = 10 ** (-np.mean((true - db(total("R")))[fitted]) / 10)
    for c in (0.003, 0.03):
        candidates[f"R + {c:g} × first differences of the slices"] = (
            db(base * total("R") + c * np.array([r["d1"] for r in rows])), 0.0)
    for b in (0.1, 0.3, 1.0):
        candidates[f"subspace factor 10^({b:g} dB/° × half-vector step)"] = (
            db(np.array([np.sum(r["R"] * 10 ** (b * step / 10)) / r["count"] for r in rows])), 0.0)
    families = list(dict.fromkeys(sets))
    print("| alternative | fit spread | band | " + " | ".join(families) + " | all inside |")
    print("|---|---|---|" + "---|" * len(families) + "---|")
    for label, (predicted, extra) in candidates.items():
        err = true - predicted
        err = err - np.mean(err[fitted])
        width = retro + extra
        band = np.max(np.abs(err[fitted]) - width[fitted])
        inside = np.abs(err) <= band + width + 1e-9
        cells = [f"{err[sets == f].mean():+.1f} / {err[sets == f].std():.1f} / {inside[sets == f].sum()}"
                 for f in families]
        print(f"| {label} | {err[fitted].std():.2f} | {band:.1f} | " + " | ".join(cells)
              + f" | {inside.sum()}/{inside.size} |")


def _mirror_step(m):
    """Degrees ωh turns per azimuth step of ωv at the mirror configuration, per subspace (θi, θv)."""
    theta = np.radians(m.grid.theta)
    step = np.radians(m.grid.phi_step)
    out = np.zeros((theta.size, theta.size))
    for a, ti in enumerate(theta):
        for b, tv in enumerate(theta):
            wi = np.array([np.sin(ti), 0.0, np.cos(ti)])
            h = [wi + np.array([np.sin(tv) * np.cos(p), np.sin(tv) * np.sin(p), np.cos(tv)])
                 for p in (np.pi, np.pi + step)]
            h = [v / np.linalg.norm(v) for v in h]
            out[a, b] = np.degrees(np.arccos(np.clip(h[0] @ h[1], -1, 1)))
    return out


def partial_rows(names):
    """Per material of ``names`` (after tuning + demo), measured in device mode (:data:`tuning.DEVICE_PAIRS`),
    the default method's true PSNR, the self-check as committed and the figures of the device-mode study:
    the unmeasured agreement (:func:`selfcheck.unmeasured_agreement`) and the leave-one-pair-out PSNR
    (:func:`selfcheck.held_out_pairs`, pooled)."""
    names = list(dict.fromkeys(TUNING_SETS + tuple(names)))
    rows = []
    for which in names:
        for name, ref, full in tables(which):
            m = simulate(ref, pairs=DEVICE_PAIRS)
            rec = reconstruct(m, DEFAULT_METHOD)
            check = selfcheck(m, reconstruction=rec)
            sse, _, count, _, _, _ = selfcheck_module.bootstrap_parts(m, DEFAULT_METHOD, rec)
            agree = selfcheck_module.unmeasured_agreement(m, rec, sse, count)
            pairs = selfcheck_module.held_out_pairs(m, DEFAULT_METHOD)
            peak = float(np.max(np.abs(m.samples())))
            lopo = float(10 * np.log10(peak ** 2 / np.mean(list(pairs.values()))))
            gap = selfcheck_module.mirror_gap(m, rec)
            room = selfcheck_module.mirror_room(gap, check["bootstrap_psnr_db"], peak)
            far = selfcheck_module.mirror_room(selfcheck_module.mirror_gap(m, rec, far=True), check["bootstrap_psnr_db"], peak)
            rows.append({"set": which, "name": name, "true": metrics.psnr(ref.values, rec.values), "check": check,
                         "room": room, "far": far,
                         "boot": check["bootstrap_psnr_db"], "dis": check["disagreement_db"], "agree": agree,
                         "lopo": lopo, "held": check["held_out_psnr_db"]})
            print(f"{which:13s} {name:36s} true {rows[-1]['true']:5.1f} predicted {check['predicted_psnr_db']:5.1f} "
                  f"bootstrap {rows[-1]['boot']:5.1f} agreement {agree:5.1f} pair-out {lopo:5.1f} "
                  f"held-out {rows[-1]['held']:5.1f} mirror room {room:5.1f} far {far:5.1f}", flush=True)
    return rows


def partial_study(names):
    """The device-mode study (issue 12, ``partial`` class, module docstring): every material's figures
    first, their correlations with the committed prediction's error, then the designs, each fitted on
    tuning + demo: the ± widened by a factor × the unmeasured agreement's shortfall below the fitted
    sets' least, or × the excess of (bootstrap − pair-out PSNR) over the fitted sets' largest (capped);
    the prediction from the pair-out PSNR, or moved by a least-squares slope on that gap."""
    rows = partial_rows(names)
    sets = np.array([r["set"] for r in rows])
    fitted = np.isin(sets, TUNING_SETS)
    families = list(dict.fromkeys(sets))
    err = np.array([r["true"] - r["check"]["predicted_psnr_db"] for r in rows])
    agree = np.array([r["agree"] for r in rows])
    gap = np.array([r["boot"] - r["lopo"] for r in rows])
    held_gap = np.array([r["boot"] - r["held"] for r in rows])
    room = np.array([r["room"] for r in rows])
    far = np.array([r["far"] for r in rows])
    print("\n| figure | correlation with the error, tuning + demo | all |\n|---|---|---|")
    for label, x in (("unmeasured agreement", agree), ("bootstrap − pair-out", gap), ("bootstrap − held-out", held_gap),
                     ("mirror room", room), ("mirror room, far end", far)):
        print(f"| {label} | {np.corrcoef(x[fitted], err[fitted])[0, 1]:+.2f} | {np.corrcoef(x, err)[0, 1]:+.2f} |")
    print("\n| family | error | unmeasured agreement | bootstrap − pair-out | bootstrap − held-out | mirror room |\n|---|---|---|---|---|---|")
    for which in families:
        w = sets == which
        print(f"| {which} | {err[w].mean():+.1f} | {agree[w].mean():.1f} ({agree[w].min():.1f}) | "
              f"{gap[w].mean():+.1f} ({gap[w].max():+.1f}) | {held_gap[w].mean():+.1f} | {room[w].mean():.1f} ({room[w].max():.1f}) |")
    print_design_header(families)
    base = lambda boot, extra: [(None, r["true"], b, r["dis"], None, 0.0, b, x) for r, b, x in zip(rows, boot, extra)]
    boot = np.array([r["boot"] for r in rows])
    zero = np.zeros(len(rows))
    print_design_row("as committed (the disagreement widens)", base(boot, zero), fitted, sets, families)
    least = math.floor(10 * agree[fitted].min()) / 10
    most = math.ceil(10 * gap[fitted].max()) / 10
    for factor, cap in ((1, selfcheck_module.AGREEMENT_CAP), (2, selfcheck_module.AGREEMENT_CAP), (2, 20.0), (4, 20.0)):
        short = np.minimum(np.maximum(least - agree, 0), cap)
        print_design_row(f"± widened by {factor * selfcheck_module.WIDENING:g} × the agreement's shortfall below "
                         f"{least:g} dB (cap {cap:g})", base(boot, factor * short), fitted, sets, families)
    for factor, cap in ((1, selfcheck_module.AGREEMENT_CAP), (2, selfcheck_module.AGREEMENT_CAP), (2, 20.0), (2, 30.0)):
        excess = np.minimum(np.maximum(gap - most, 0), cap)
        print_design_row(f"± widened by {factor * selfcheck_module.WIDENING:g} × (bootstrap − pair-out) beyond "
                         f"{most:+g} dB (cap {cap:g})", base(boot, factor * excess), fitted, sets, families)
    lopo = np.array([r["lopo"] for r in rows])
    print_design_row("the pair-out PSNR as the prediction", base(lopo, zero), fitted, sets, families)
    slope = float(np.polyfit(gap[fitted], (np.array([r["true"] for r in rows]) - boot)[fitted], 1)[0])
    print_design_row(f"bootstrap + {slope:.2f} × (bootstrap − pair-out) (least squares)", base(boot + slope * gap, zero),
                     fitted, sets, families)
    short = np.minimum(np.maximum(least - agree, 0), 20.0)
    print_design_row(f"the same, ± widened by 1 × the agreement's shortfall (cap 20)", base(boot + slope * gap, 2 * short),
                     fitted, sets, families)
    print_design_row(f"the same, ± widened by 1 × the agreement's shortfall and the mirror room",
                     base(boot + slope * gap, 2 * short + 2 * room), fitted, sets, families)
    print_design_row("the smaller of bootstrap and pair-out", base(np.minimum(boot, lopo), zero), fitted, sets, families)
    kept = np.minimum(np.maximum(least - agree, 0), selfcheck_module.PARTIAL_CAP) + room
    print_design_row(f"± widened by {selfcheck_module.PARTIAL_WIDENING:g} × (the agreement's shortfall below {least:g} dB, "
                     f"cap {selfcheck_module.PARTIAL_CAP:g}, + the mirror room) (kept)",
                     base(boot, selfcheck_module.PARTIAL_WIDENING * kept / selfcheck_module.WIDENING), fitted, sets, families)
    for factor in (0.5, 1.0):
        print_design_row(f"± widened by {factor:g} × the mirror room", base(boot, room * factor / selfcheck_module.WIDENING),
                         fitted, sets, families)
    for factor in (0.5, 1.0):
        print_design_row(f"± widened by {factor:g} × the mirror room to the bracket's far end",
                         base(boot, far * factor / selfcheck_module.WIDENING), fitted, sets, families)
        print_design_row(f"± widened by {factor:g} × the far-end room and 1 × the agreement's shortfall",
                         base(boot, far * factor / selfcheck_module.WIDENING + 2 * np.minimum(np.maximum(least - agree, 0), 20.0)),
                         fitted, sets, families)
    kappa = float(np.polyfit(room[fitted], (np.array([r["true"] for r in rows]) - boot)[fitted], 1)[0])
    print_design_row(f"bootstrap + {kappa:.2f} × the mirror room (least squares)", base(boot + kappa * room, zero),
                     fitted, sets, families)
    print_design_row("bootstrap − the mirror room", base(boot - room, zero), fitted, sets, families)
    print_design_row("bootstrap − the mirror room, ± widened by 1 × it", base(boot - room, room / selfcheck_module.WIDENING),
                     fitted, sets, families)
    print_design_row("bootstrap − ½ the mirror room, ± widened by ½ × it", base(boot - room / 2, room),
                     fitted, sets, families)


def write(constants, tables_md, text, accuracy=True):
    """The constants into selfcheck.py and, for a full run (``tables_md`` given), the tables into
    docs/accuracy.md (between markers; not without ``accuracy``) and the output ``text`` into
    docs/selfcheck-calibration.txt; every file is checked before any is written."""
    source = open(SELFCHECK, encoding="utf-8").read()
    for name, line in constants.items():
        source, found = re.subn(r"^" + name + r" = \{.*?\}\n", lambda _: line + "\n", source, count=1,
                                flags=re.S | re.M)
        if not found:
            raise SystemExit(f"{SELFCHECK}: no line {name} = {{...}} to rewrite")
    files = {SELFCHECK: source}
    if tables_md is not None and accuracy:
        doc = open(ACCURACY, encoding="utf-8").read()
        for name, lines in tables_md.items():
            begin, end = f"<!-- selfcheck:{name} -->\n", f"<!-- /selfcheck:{name} -->"
            if begin not in doc or end not in doc:
                raise SystemExit(f"{ACCURACY}: the markers {begin.strip()} ... {end} are missing")
            head, rest = doc.split(begin, 1)
            doc = head + begin + "\n".join(lines) + "\n" + end + rest.split(end, 1)[1]
        files[ACCURACY] = doc
    if tables_md is not None:
        files[TEXT] = "\n".join(text).lstrip("\n") + "\n"
    for path, content in files.items():
        with open(path, "w", encoding="utf-8") as f:
            f.write(content)
        print(f"written to {path}")


if __name__ == "__main__":
    main()
