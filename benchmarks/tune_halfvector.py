"""Choose the defaults of ``halfvector`` by evidence: raw PSNR gain over ``linear``.

Run: ``.venv/bin/python benchmarks/tune_halfvector.py [--json OUT.json]``.  The choice is made on
the tuning materials (:mod:`tuning`, not the demo set); the demo set is reported beside it.

``--variants`` instead compares the options added for issue 12 (reading along the slice, the θd
feature, the isotropic front view, the linear switch, the ratio-corrected lobe reading of
``core/reconstruct/front.py``): table PSNR and the reference renders (front sun, left sun, grace;
64²) on both sets, each material against the defaults of before (``along_slice=0,
front_band=0``, no front rule, ``isotropic_ratio=0.1``).

``--front`` is the grid the front rule's defaults were chosen on: band × taper (the isotropic
rule at its former defaults); the best mean table PSNR on the tuning set among the settings that
leave no tuning or demo material below the former defaults.

``--evidence`` is the grid of the rule's guard (issue 12, "never lose to linear" at other α, β):
``front_evidence`` ∈ {0, 1, 2}; table PSNR at α = β = 180°, 90°/90° and 135°/45°, with
off-grid samples and device mode (as ``accuracy_tables.py``) and the renders at 180° on the tuning
and demo sets; rule: the best tuning mean over the geometries among the settings that beat
``linear`` on every tuning and demo material in every geometry and leave none below the former
defaults at 180°, and no render minimum (front, left, grace) below 30 dB or below the former
guard's (``FORMER_GUARDS``).  The
generality families' losses against ``linear`` at 90°/90° and 135°/45° are printed after the
choice (reported, never chosen on).

``--snap`` is the grid of ``front_evidence_snap`` (:data:`SNAP_GRID`; issue 12 speed: a snapped
subspace reads the rule or the rows alone, no blend): per value the subspaces and points that stop
blending and the tuning set's table PSNR against no snap at 180/180, 90/90, 135/45, off-grid and in
device mode (the apply times: ``halfvector_apply_parts.py --param front_evidence_snap=S``); rule:
the largest value whose tuning mean loses < 0.02 dB at every geometry and that
leaves no tuning or demo material below ``linear`` (any geometry) or below the defaults without the
front rule at 180°.  The demo and generality sets' losses against ``linear`` at 90/90 and 135/45
and the renders at 180° (front, left, grace; tuning and demo sets) are printed for no snap and the
chosen value.

``--retro`` measures the front rule's evidence on the retro side (``front_evidence`` 3: pooled with
the axial slice's, 4: the smaller weight; :data:`RETRO_GRID`) against the default (2): per plan and
set the mean table PSNR, its change per material and the materials below ``linear``; the adoption
rule is :data:`SNAP_LOSS`'s (tuning loss < 0.02 dB at every geometry, none below ``linear``).

``--direction`` measures ``direction_ratio`` (issue 12, the direction metric at α = 180°;
:data:`DIRECTION_GRID`) against the default (0): per plan and set (tuning, demo, then every
generality family, or the sets named by ``--sets``, e.g. the held-out ``microflake,thinfilm``) the
mean table PSNR, the worst change per material, the materials below ``linear`` and those the
evidence switched; whether the tuning and demo tables stay bit-identical
(then so do their renders); and the prepare and first-apply times on the bench's demo fabric.

``--neighbours [SETS]`` measures ``front_evidence_neighbours`` with ``front_lift_ramp`` and
``front_lift_contrast`` (issue 12, the silk cloths' front renders; :data:`NEIGHBOUR_GRID`) against the
defaults: tables on every plan and set (or on the sets named, e.g. ``microcylinder,velvet``, at
180/180, 90/90, 135/45), the materials below ``linear``, and the renders at 180°.
"""

import argparse
import itertools
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import tables  # noqa: E402

from brdf_slices.core import metrics  # noqa: E402
from brdf_slices.core.reconstruct import prepare, reconstruct  # noqa: E402
from brdf_slices.core.reconstruct.halfvector import PARAMETERS  # noqa: E402

GRID = {"sigma_h": (0.04, 0.05, 0.06), "sigma_e": (0.3, 0.5, 0.8), "sigma_d": (0.07, 0.1, 0.15), "sigma_w": (2.0,),
        "neighbours": (4.0,), "radius": (0.6, 0.8), "isotropic_ratio": (0.0,), "front_ratio": (0.0,)}
RATIOS = (0.0, 0.03, 0.1, 0.3, 1.0)  # second stage, at the chosen metric
BEFORE = {"along_slice": 0.0, "front_band": 0.0, "front_ratio": 0.0, "isotropic_ratio": 0.1}  # issue 12's start
FORMER = {"along_slice": 1.0, "front_band": 30.0}   # the defaults before the front rule
NOW = dict(FORMER, front_ratio=1.0)   # the defaults (the front rule at its own defaults)
VARIANTS = ({}, {"along_slice": 1.0}, FORMER,
            dict(FORMER, theta_d_cos=1.0, sigma_d=0.1), dict(FORMER, theta_d_cos=2.0), dict(FORMER, linear_ratio=0.5),
            dict(FORMER, front_ratio=1.0, front_ratio_band=30.0, front_ratio_taper=0.0),
            dict(FORMER, front_ratio=1.0, front_ratio_band=120.0, front_ratio_taper=0.0),
            NOW, dict(NOW, isotropic_ratio=0.0), dict(NOW, front_band=0.0), dict(NOW, front_ratio=2.0),
            dict(NOW, front_evidence=0.0), dict(NOW, front_evidence=1.0), dict(NOW, front_tilt_interpolate=0.0))
EVIDENCE_GRID = [{"front_evidence": e} for e in (0.0, 1.0, 2.0)]
PLANS = ((180.0, 180.0), (90.0, 90.0), (135.0, 45.0), "off-grid", "device")
PLAN_OPTIONS = {"off-grid": {"alpha": 150.0, "beta": 200.0, "n_samples": 37, "phi_offset": 3.3}}   # as accuracy_tables
FORMER_GUARDS = {"front_evidence": 1.0}   # before this grid
SNAP_GRID = (0.0, 0.02, 0.05, 0.1, 0.2)
RETRO_GRID = (2.0, 3.0, 4.0)   # front_evidence: the default, then the retro-side variants
# front_evidence_neighbours (issue 12, the silk cloths' front renders): the default, then the variants
NEIGHBOUR_GRID = ({}, {"front_evidence_neighbours": 1.0}, {"front_evidence_neighbours": 1.0, "front_lift_ramp": 1.0},
                  {"front_evidence_neighbours": 1.0, "front_lift_ramp": 1.0, "front_lift_contrast": 2.0},
                  {"front_evidence_neighbours": 2.0}, {"front_evidence_neighbours": 2.0, "front_lift_ramp": 1.0},
                  {"front_evidence_neighbours": 2.0, "front_lift_ramp": 1.0, "front_lift_contrast": 2.0},
                  {"front_evidence_neighbours": 3.0, "front_lift_ramp": 1.0, "front_lift_contrast": 2.0})
SNAP_LOSS = 0.02   # dB of tuning mean a snap may cost at any geometry
DIRECTION_GRID = (0.0, 0.7)   # direction_ratio: the default, then the gate measured
FRONT_GRID = {"front_ratio_band": (30.0, 90.0, 120.0, 150.0, 180.0),
              "front_ratio_taper": (0.0, 15.0, 30.0, 40.0, 45.0, 50.0, 60.0)}
# printed beside the grid, not chosen: the isotropic rule and its front-view votes off (the
# tuning set has no retro-reflective material to say what the votes are worth; docs/accuracy.md)
FRONT_ASIDE = ({"isotropic_ratio": 0.0}, {"front_band": 0.0})
GRACE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "envmaps", "grace.hdr")


def render_setups():
    """[(label, render_preview options)]: front sun, left sun and grace (where its file is)."""
    from brdf_slices.core.envmap import load_envmap
    setups = [("front", {"light": "front"}), ("left", {"light": "left"})]
    if os.path.exists(GRACE):
        setups.append(("grace", {"env": load_envmap(GRACE), "env_lights": 256}))
    return setups


def render_psnr(params, items, images, setups):
    """(materials, setups) render PSNR of ``halfvector`` with ``params`` on [(name, ref, measurement)]
    against the references' ``images`` by name (64² previews)."""
    from brdf_slices.core import render
    shot = lambda m, kw: render.render_preview(reconstruct(m, "halfvector", **params), size=64, **kw)
    return np.array([[render.psnr(shot(m, kw), img) for (_, kw), img in zip(setups, images[n])] for n, _, m in items])


def variants():
    """Table and render PSNR of each variant (relative to BEFORE), per material."""
    from brdf_slices.core import render
    setups = render_setups()
    items = tables("tuning") + tables("demo")
    refs = {name: [render.render_preview(ref, size=64, **kw) for _, kw in setups] for name, ref, _ in items}
    base = None
    for variant in VARIANTS:
        params = dict(BEFORE, **variant)
        rows = {}
        for name, ref, m in items:
            rec = reconstruct(m, "halfvector", **params)
            rows[name] = [metrics.psnr(ref.values, rec.values)] + [
                render.psnr(render.render_preview(rec, size=64, **kw), img) for (_, kw), img in zip(setups, refs[name])]
        table = np.array(list(rows.values()))
        worse = [n for n in rows if base is not None and rows[n][0] < base[n][0] - 1e-9]
        print(" ".join(f"{k}={v:g}" for k, v in variant.items()) or "before",
              "| mean " + " ".join(f"{x:.2f}" for x in table.mean(0)), "| min " + " ".join(f"{x:.2f}" for x in table.min(0)),
              "| columns table " + " ".join(label for label, _ in setups),
              f"| table worse than before: {', '.join(worse) or 'none'}", flush=True)
        if base is None:
            base = rows


def front_grid():
    """Mean table PSNR of every front-rule setting on the tuning and demo sets and its worst
    material against the former defaults; the rule (issue 12: no material worse): the best
    tuning mean among the settings that leave no material of either set below the former
    defaults."""
    items = {"tuning": tables("tuning"), "demo": tables("demo")}
    former = {name: metrics.psnr(ref.values, reconstruct(m, "halfvector", **dict(BEFORE, **FORMER)).values)
              for sets in items.values() for name, ref, m in sets}
    rows = []
    grid = [dict(zip(FRONT_GRID, v)) for v in itertools.product(*FRONT_GRID.values())]
    chosen = {name: default for name, (default, _) in PARAMETERS.items() if name in FRONT_GRID}
    for values in grid + [dict(chosen, **aside) for aside in FRONT_ASIDE]:
        params = dict(FORMER, front_ratio=1.0, **values)
        psnr = {w: {name: metrics.psnr(ref.values, reconstruct(m, "halfvector", **params).values)
                    for name, ref, m in sets} for w, sets in items.items()}
        means = {w: float(np.mean(list(p.values()))) for w, p in psnr.items()}
        worst = min((x - former[n], n) for p in psnr.values() for n, x in p.items())
        rows.append((values, means, worst))
        print(" ".join(f"{k}={v:g}" for k, v in values.items()),
              " ".join(f"{w} {x:.2f}" for w, x in means.items()), f"worst {worst[0]:+.2f} ({worst[1]})", flush=True)
    print("former defaults: " + " ".join(f"{w} {np.mean([former[n] for n, _, _ in s]):.2f}" for w, s in items.items()))
    best = max((r for r in rows[:len(grid)] if r[2][0] >= 0.0), key=lambda r: r[1]["tuning"])
    print("best on the tuning set with no material below the former defaults:", best[0], best[1],
          f"worst {best[2][0]:+.2f} ({best[2][1]})")


def plan_sets():
    """(options of each of :data:`PLANS`, its label, {set: {name: reference}} of the tuning and demo
    sets, {plan: {set: [(name, reference, measurement)]}}, {(plan, name): linear's PSNR})."""
    from accuracy_tables import DEVICE_PAIRS
    from brdf_slices.core import models
    from brdf_slices.core.brdf import UTIA_GRID
    from brdf_slices.core.slices import measurement_plan, simulate
    from tuning import materials
    options = {p: ({"alpha": p[0], "beta": p[1]} if isinstance(p, tuple) else PLAN_OPTIONS.get(p)
                   or {"plan": measurement_plan(UTIA_GRID, pairs=DEVICE_PAIRS)}) for p in PLANS}
    label = lambda p: f"{p[0]:g}/{p[1]:g}" if isinstance(p, tuple) else p
    refs = {w: {n: models.tabulate(mod, name=n) for n, mod in materials(w).items()} for w in ("tuning", "demo")}
    plans = {p: {w: [(n, ref, simulate(ref, **options[p])) for n, ref in r.items()] for w, r in refs.items()}
             for p in PLANS}
    linear = {(p, n): metrics.psnr(ref.values, reconstruct(m, "linear").values)
              for p, sets in plans.items() for items in sets.values() for n, ref, m in items}
    return options, label, refs, plans, linear


def losses_to_linear(params, options, label, demo=False):
    """'plan: lost (worst margin)' of the generality families (reported, never chosen on), and of
    the demo set if ``demo``, against ``linear`` at 90/90 and 135/45."""
    from brdf_slices.core import models
    from brdf_slices.core.slices import simulate
    from tuning import REPORT_SETS, materials
    cells = []
    for p in PLANS[1:3]:
        for which in (("demo",), REPORT_SETS) if demo else (REPORT_SETS,):
            lost, margin = 0, np.inf
            for w in which:
                for n, mod in materials(w).items():
                    ref = models.tabulate(mod, name=n)
                    m = simulate(ref, **options[p])
                    d = (metrics.psnr(ref.values, reconstruct(m, "halfvector", **params).values)
                         - metrics.psnr(ref.values, reconstruct(m, "linear").values))
                    lost, margin = lost + (d <= 0), min(margin, d)
            cells.append(f"{label(p)} {'demo' if which == ('demo',) else 'generality'}: {lost} lost ({margin:+.2f})")
    return " | ".join(cells)


def snap_grid():
    """``front_evidence_snap`` chosen on the tuning set (:data:`SNAP_GRID`, module docstring)."""
    from brdf_slices.core import render
    options, label, refs, plans, linear = plan_sets()
    former = {n: metrics.psnr(ref.values, reconstruct(m, "halfvector", front_ratio=0.0).values)
              for items in plans[PLANS[0]].values() for n, ref, m in items}
    rows, base, first = [], None, None
    for snap in SNAP_GRID:
        table, counts = {}, np.zeros(4)
        for p, sets in plans.items():
            for w, items in sets.items():
                op = prepare(items[0][2], "halfvector", front_evidence_snap=snap)
                for n, ref, m in items:
                    samples = np.ascontiguousarray(m.samples())
                    table[(p, w, n)] = metrics.psnr(ref.values, op.apply(samples))
                    if w == "tuning" and op._front.n_values:   # subspaces weighted, points blended (kept apply)
                        keys, exclude = op._front_choice(dict(op.choices(samples)), op._front.accepted(samples))
                        taper = op._apply_plan(op.choices(samples), op.orbit_rows(op.choices(samples)), keys,
                                               exclude, samples.shape[1])[3]
                        counts += (sum(k in keys and keys[k] < 1.0 for k in op._front._evidence_keys),
                                   len(op._front._evidence_keys), taper[0].size, 1)
        mean = {p: np.mean([x for (q, w, _), x in table.items() if q == p and w == "tuning"]) for p in PLANS}
        base = base or mean
        margin = min(x - linear[(p, n)] for (p, w, n), x in table.items())
        worst = min(table[(PLANS[0], w, n)] - former[n] for w in refs for n in refs[w])
        first = first or table
        change = min((x - first[key], key[2], label(key[0])) for key, x in table.items())
        loss = max(base[p] - mean[p] for p in PLANS)
        rows.append((snap, loss, margin, worst))
        print(f"snap={snap:g} | weighted subspaces {counts[0]:.0f} of {counts[1]:.0f}, blended points per material"
              f" {counts[2] / max(counts[3], 1):.0f}"
              " | tuning mean " + " ".join(
                  f"{label(p)} {mean[p]:.3f} ({mean[p] - base[p]:+.3f})" for p in PLANS)
              + f" | over linear min {margin:+.2f} | worst against front_ratio=0 at 180° {worst:+.2f}"
              + " | worst material against no snap {:+.3f} ({}, {})".format(*change), flush=True)
    best = max(r[0] for r in rows if r[1] < SNAP_LOSS and r[2] > 0.0 and r[3] >= 0.0)
    print(f"chosen: front_evidence_snap={best:g} (largest with tuning loss < {SNAP_LOSS} dB at every geometry,"
          " every tuning and demo material above linear, none below front_ratio=0 at 180°)")
    setups = render_setups()
    items = [x for sets in plans[PLANS[0]].values() for x in sets]
    images = {n: [render.render_preview(ref, size=64, **kw) for _, kw in setups] for n, ref, _ in items}
    shots = {snap: render_psnr({"front_evidence_snap": snap}, items, images, setups) for snap in (0.0, best)}
    for snap in (0.0, best):
        print(f"snap={snap:g}: losses against linear:",
              losses_to_linear({"front_evidence_snap": snap}, options, label, True), flush=True)
        print(f"snap={snap:g}: renders at 180° (tuning + demo; {' '.join(n for n, _ in setups)}) mean "
              + " ".join(f"{x:.2f}" for x in shots[snap].mean(0)) + " min "
              + " ".join(f"{x:.2f}" for x in shots[snap].min(0)) + " | change per material against no snap "
              + " ".join(f"{lo:+.2f}..{hi:+.2f}" for lo, hi in zip(*(f(shots[snap] - shots[0.0], axis=0)
                                                                       for f in (np.min, np.max)))), flush=True)


def table_changes(plans, label, linear, variants, against=""):
    """Per plan and set of ``plans`` ({plan: {set: [(name, ref, measurement)]}}): the mean table PSNR of
    ``halfvector`` with each of ``variants`` (parameter dicts), the others' change against the first
    (mean, worst material) and the materials at or below ``linear`` ({(plan, name): PSNR})."""
    for p, sets in plans.items():
        for w, items in sets.items():
            table = np.array([[metrics.psnr(ref.values, reconstruct(m, "halfvector", **v).values)
                               for v in variants] for _, ref, m in items])
            change = table[:, 1:] - table[:, :1]
            below = (table <= np.array([linear[(p, n)] for n, _, _ in items])[:, None]).sum(0)
            print(f"{label(p)} {w} (n={len(items)}) mean " + " / ".join(f"{x:.3f}" for x in table.mean(0))
                  + f" | change {against}mean " + " / ".join(f"{x:+.3f}" for x in change.mean(0))
                  + " worst " + " / ".join(f"{x:+.3f}" for x in change.min(0))
                  + " | below linear " + " / ".join(str(int(x)) for x in below), flush=True)


def retro_grid():
    """``front_evidence`` 3 and 4 against 2 on every plan and set (:data:`RETRO_GRID`, module docstring)."""
    _, label, _, plans, linear = plan_sets()
    table_changes(plans, label, linear, [{"front_evidence": e} for e in RETRO_GRID], "against 2 ")


def direction_grid(families=None):
    """``direction_ratio`` against the default on every plan and set (module docstring; ``families``:
    the sets after the tuning and demo sets, default every generality family)."""
    import time
    from brdf_slices.core import models
    from brdf_slices.core.reconstruct import clear_cache
    from brdf_slices.core.reconstruct.halfvector import DIRECTION_CHOICE
    from brdf_slices.core.slices import simulate
    from tuning import REPORT_SETS, materials
    options, label, refs, plans, linear = plan_sets()
    ratio = DIRECTION_GRID[1]

    def row(p, w, items, lin):
        table, switched, same = [], [], True
        for n, ref, m in items:
            recs = [reconstruct(m, "halfvector", direction_ratio=r).values for r in DIRECTION_GRID]
            table.append([metrics.psnr(ref.values, x) for x in recs])
            same &= bool(np.array_equal(recs[0], recs[1]))
            if DIRECTION_CHOICE in prepare(m, "halfvector", direction_ratio=ratio).choices(m.samples()):
                switched.append(f"{n} {table[-1][0]:.2f} -> {table[-1][1]:.2f} (linear {lin[n]:.2f})")
        table = np.array(table)
        change = table[:, 1] - table[:, 0]
        below = (table <= np.array([lin[n] for n, _, _ in items])[:, None]).sum(0)
        print(f"{label(p)} {w} (n={len(items)}) mean " + " / ".join(f"{x:.3f}" for x in table.mean(0))
              + f" | change mean {change.mean():+.3f} worst {change.min():+.3f} | below linear "
              + " / ".join(str(int(x)) for x in below) + f" | bit-identical {'yes' if same else 'no'}"
              + f" | switched: {'; '.join(switched) or 'none'}", flush=True)

    for p, sets in plans.items():
        for w, items in sets.items():
            row(p, w, items, {n: linear[(p, n)] for n, _, _ in items})
    for p in PLANS[:3]:
        for w in families or REPORT_SETS:
            items = [(n, ref, simulate(ref, **options[p])) for n, ref in
                     ((n, models.tabulate(mod, name=n)) for n, mod in materials(w).items())]
            row(p, w, items, {n: metrics.psnr(ref.values, reconstruct(m, "linear").values) for n, ref, m in items})
    m = simulate(models.tabulate(models.demo_fabric()))
    samples = m.samples()
    best = np.full((2, 2), np.inf)
    for _ in range(12):   # interleaved, so the load disturbs both alike
        for k, r in enumerate(DIRECTION_GRID):
            clear_cache()
            t0 = time.perf_counter()
            op = prepare(m, "halfvector", direction_ratio=r)
            t1 = time.perf_counter()
            op.apply(samples)
            best[k] = np.minimum(best[k], (t1 - t0, time.perf_counter() - t1))
    print("demo fabric, UTIA plan, fastest of 12 (ms wall): " + " | ".join(
        f"direction_ratio={r:g} prepare {1e3 * b[0]:.1f}, first apply {1e3 * b[1]:.1f}"
        for r, b in zip(DIRECTION_GRID, best)), flush=True)


def neighbour_grid(sets=None):
    """``front_evidence_neighbours`` (:data:`NEIGHBOUR_GRID`) against the defaults: per plan and set the
    mean table PSNR, its change per material and the materials below ``linear``, then the renders
    at 180° (front, left, grace) per set; ``sets``: other material sets instead of tuning and demo
    (e.g. ``microcylinder,sheen``: their tables at 180/180, 90/90 and 135/45, renders at 180°).  The
    figures and the verdict: docs/halfvector-variants.txt "Neighbours' evidence"."""
    from brdf_slices.core import models, render
    from brdf_slices.core.slices import simulate
    from tuning import materials
    setups = render_setups()
    name = lambda p: " ".join(f"{k}={v:g}" for k, v in p.items()) or "default"
    print("variants: " + " / ".join(name(p) for p in NEIGHBOUR_GRID), flush=True)
    if sets:   # their tables at the three α/β plans, renders at 180°
        refs = {w: [(n, models.tabulate(mod, name=n)) for n, mod in materials(w).items()] for w in sets}
        plans = {p: {w: [(n, ref, simulate(ref, alpha=p[0], beta=p[1])) for n, ref in r] for w, r in refs.items()}
                 for p in PLANS[:3]}
        linear = {(p, n): metrics.psnr(ref.values, reconstruct(m, "linear").values)
                  for p, by_set in plans.items() for items in by_set.values() for n, ref, m in items}
        label = lambda p: f"{p[0]:g}/{p[1]:g}"
    else:
        _, label, _, plans, linear = plan_sets()
    table_changes(plans, label, linear, NEIGHBOUR_GRID)
    for w, items in plans[PLANS[0]].items():
        images = {n: [render.render_preview(ref, size=64, **kw) for _, kw in setups] for n, ref, _ in items}
        shots = [render_psnr(v, items, images, setups) for v in NEIGHBOUR_GRID]
        print(f"renders 180/180 {w} ({' '.join(s for s, _ in setups)}) mean / min per variant: " + " | ".join(
            " ".join(f"{x:.2f}" for x in s.mean(0)) + " / " + " ".join(f"{x:.2f}" for x in s.min(0)) for s in shots)
            + " | worst change " + " | ".join(" ".join(f"{x:+.2f}" for x in (s - shots[0]).min(0)) for s in shots[1:]),
            flush=True)
        for k, (n, _, _) in enumerate(items):
            if np.any(np.abs(np.array([s[k] for s in shots[1:]]) - shots[0][k]) > 0.1):
                print(f"  {n}: " + " | ".join(" ".join(f"{x:.2f}" for x in s[k]) for s in shots), flush=True)


def evidence_grid():
    """The guards of the front rule, chosen on the tuning set (:data:`EVIDENCE_GRID`, module docstring)."""
    from brdf_slices.core import render
    setups = render_setups()
    options, label, refs, plans, linear = plan_sets()
    images = {n: [render.render_preview(ref, size=64, **kw) for _, kw in setups] for r in refs.values()
              for n, ref in r.items()}
    former = {n: metrics.psnr(ref.values, reconstruct(m, "halfvector", front_ratio=0.0).values)
              for items in plans[PLANS[0]].values() for n, ref, m in items}
    rows = []
    for params in EVIDENCE_GRID:
        table = {(p, w): {n: metrics.psnr(ref.values, reconstruct(m, "halfvector", **params).values)
                          for n, ref, m in items} for p, sets in plans.items() for w, items in sets.items()}
        shots = render_psnr(params, [x for items in plans[PLANS[0]].values() for x in items], images, setups)
        worst = min(table[(PLANS[0], w)][n] - former[n] for w in refs for n in refs[w])
        margin = min(x - linear[(p, n)] for (p, w), t in table.items() for n, x in t.items())
        score = np.mean([np.mean(list(table[(p, "tuning")].values())) for p in PLANS])
        rows.append((params, score, margin, worst, shots.min(0)))
        print(" ".join(f"{k}={v:g}" for k, v in params.items()), "| table "
              + " ".join(f"{label(p)} {w} {np.mean(list(table[(p, w)].values())):.3f}" for p in PLANS for w in refs)
              + f" | over linear min {margin:+.2f} | renders (180°) mean "
              + " ".join(f"{x:.2f}" for x in shots.mean(0))
              + " min " + " ".join(f"{x:.2f}" for x in shots.min(0)) + f" | worst against former {worst:+.2f}",
              flush=True)
    base = next(r for r in rows if r[0] == FORMER_GUARDS)[4]   # the renders may not get worse than 30 dB or than before
    ok = [r for r in rows if r[2] > 0.0 and r[3] >= 0.0 and np.all(r[4] >= np.minimum(base, 30.0) - 0.05)]
    best = max(ok, key=lambda r: r[1])
    print("best tuning mean over the plans, every tuning and demo material above linear in every plan, none"
          " below the former defaults at 180°, no render minimum below 30 dB or below the former guards':",
          best[0], f"{best[1]:.3f}")
    print("generality families (reported, never chosen on): losses against linear (worst margin)")
    for params in EVIDENCE_GRID:
        print(" ".join(f"{k}={v:g}" for k, v in params.items()), "|", losses_to_linear(params, options, label),
              flush=True)


def gains(sets, params, base):
    out = {}
    for which, items in sets.items():
        op = prepare(items[0][2], "halfvector", **params)
        out[which] = [metrics.psnr(ref.values, op.apply(m.samples())) - base[name] for name, ref, m in items]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json")
    parser.add_argument("--variants", action="store_true", help="compare the issue-12 options instead")
    parser.add_argument("--front", action="store_true", help="the front rule's grid instead")
    parser.add_argument("--evidence", action="store_true", help="the front rule's guards instead")
    parser.add_argument("--snap", action="store_true", help="front_evidence_snap's grid instead")
    parser.add_argument("--retro", action="store_true", help="the retro-side evidence (front_evidence 3, 4) instead")
    parser.add_argument("--direction", action="store_true", help="direction_ratio (the direction metric) instead")
    parser.add_argument("--sets", help="with --direction: the material sets after tuning and demo (comma-separated)")
    parser.add_argument("--neighbours", nargs="?", const="", metavar="SETS",
                        help="front_evidence_neighbours instead (optionally on other sets, e.g. microcylinder)")
    args = parser.parse_args(argv)
    if args.direction:
        return direction_grid(args.sets.split(",") if args.sets else None)
    if args.variants:
        return variants()
    if args.front:
        return front_grid()
    if args.evidence:
        return evidence_grid()
    if args.snap:
        return snap_grid()
    if args.retro:
        return retro_grid()
    if args.neighbours is not None:
        return neighbour_grid([w for w in args.neighbours.split(",") if w] or None)
    sets = {"tuning": tables("tuning"), "demo": tables("demo")}
    base = {name: metrics.psnr(ref.values, reconstruct(m, "linear").values)
            for items in sets.values() for name, ref, m in items}
    rows = []
    for values in itertools.product(*GRID.values()):
        params = dict(zip(GRID, values))
        g = gains(sets, params, base)
        rows.append({"params": params, **{f"{w}_mean": float(np.mean(v)) for w, v in g.items()},
                     **{f"{w}_min": float(np.min(v)) for w, v in g.items()}})
        print(" ".join(f"{k}={v:g}" for k, v in params.items()),
              " ".join(f"{w}: mean {np.mean(v):+.2f} min {np.min(v):+.2f}" for w, v in g.items()), flush=True)
    # the rule: among the settings within 0.5 dB of the best tuning mean, the best tuning minimum
    top = max(r["tuning_mean"] for r in rows)
    best = max((r for r in rows if r["tuning_mean"] >= top - 0.5), key=lambda r: r["tuning_min"])
    print("best metric on the tuning set:", best)
    stage2 = []
    for ratio in RATIOS:
        params = dict(best["params"], isotropic_ratio=ratio)
        g = gains(sets, params, base)
        stage2.append({"params": params, **{f"{w}_mean": float(np.mean(v)) for w, v in g.items()},
                       **{f"{w}_min": float(np.min(v)) for w, v in g.items()}})
        print(f"isotropic_ratio={ratio:g}", " ".join(f"{w}: mean {np.mean(v):+.2f} min {np.min(v):+.2f} ["
              + " ".join(f"{x:+.1f}" for x in v) + "]" for w, v in g.items()), flush=True)
    best = max(stage2, key=lambda r: r["tuning_mean"])
    print("best on the tuning set:", best)
    rows += stage2
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"grid": rows, "best": best}, f, indent=1)


if __name__ == "__main__":
    main()
