"""The measurement-plan advisor: what a slice gantry should measure, at an equal sample count.

A lab that operates a gantry can choose the azimuth offsets α and β, add slice families (the
retro-reflection slice φi = φv, :data:`.measurement.RETRO`) and spend its samples unevenly.
:func:`advise` simulates each candidate plan (:func:`candidate_plans`) on analytic model sets
(the demo set and the generality families of :mod:`.models`), reconstructs with the default
method and reports the expected accuracy of each: whole-table raw PSNR (:func:`.metrics.psnr`),
per elevation-difference class, and reference renders of the preview sphere (:mod:`.render`:
front sun, left sun, an environment map).

Samples are evaluated on the analytic model at their exact directions (:func:`measure_model`),
so plans with samples between the grid azimuths are measured truthfully, not read from a table.
Every candidate records at most ``budget`` samples (default: the UTIA plan's count, 1681 on
the UTIA grid, docs/sampling.md).
"""

from dataclasses import dataclass

import numpy as np

from . import metrics, models, render
from .brdf import UTIA_GRID, Grid, to_cartesian
from .errors import BRDFSlicesError
from .measurement import RETRO, Slice, SliceMeasurement, slice_phi_i
from .slices import measurement_plan, sample_count

__all__ = ["Candidate", "candidate_plans", "measure_model", "model_sets", "evaluate_plans", "choose", "report",
           "advise", "format_report", "contact_sheet"]

CLASSES_EXACT = "exact"


@dataclass(frozen=True)
class Candidate:
    """One plan: a name, a one-line description, α, β (degrees), its planned slices and the
    grid it is reconstructed (and scored) on, None for the advisor's grid."""

    name: str
    description: str
    alpha: float
    beta: float
    slices: tuple
    grid: Grid = None

    @property
    def n_samples(self):
        return sample_count(self.slices)

    @property
    def families(self):
        """Names of the slice families the plan records."""
        names = []
        for s in self.slices:
            name = s.kind if isinstance(s.kind, str) else s.kind.name
            if name not in names:
                names.append(name)
        return names


def _largest(count, budget, limit):
    """The largest n in 1..limit with count(n) ≤ budget (None if even n = 1 exceeds it)."""
    best = None
    for n in range(1, limit + 1):
        if count(n) > budget:
            break
        best = n
    return best


def _inner(pair):
    return pair[0] > 0.0 and pair[1] > 0.0


def candidate_plans(grid=UTIA_GRID, budget=None, focus_class=None):
    """The candidate plans, each with at most ``budget`` samples.

    * ``utia``: axial and diagonal slices, α = β = 180° (the usual setup, the baseline);
    * ``alpha-beta-90``: α = β = 90°;  ``alpha-135-beta-45``: α = 135°, β = 45°;
    * ``alpha-0``: α = 0°, β = 180°: the axial slice of θi = θv is the retro-reflection slice;
    * ``retro-family``: α = β = 180° plus a third family, φi = φv (:data:`.measurement.RETRO`),
      fewer samples per slice;
    * ``focus-DT``: α = β = 180° with 1.5× the samples per slice in the pairs of the class
      |θi − θv| = ``focus_class`` (where the self-check is least certain) and fewer elsewhere;
    * ``utia-fine`` and ``elevations-DT``, scored on a grid with half the θ step (both
      reconstructed there, the table compared with the model tabulated there): the UTIA plan
      (the half-step pairs interpolated), and the UTIA pairs plus the half-step pairs of the class
      |θi − θv| = ``focus_class``, with fewer samples per slice — denser elevations where the
      self-check is least certain.

    Samples per slice are the largest count the budget allows (the same in every slice of a
    plan, except for ``focus``); subspaces with θ = 0 keep the baseline's count.
    """
    limit = 8 * grid.phi.size
    if budget is None:
        budget = sample_count(measurement_plan(grid))
    budget = int(budget)
    plans = []

    def uniform(name, description, alpha, beta, families=()):
        count = lambda n: sample_count(measurement_plan(grid, n_samples=n, families=families))
        n = _largest(count, budget, limit)
        if n is None:
            raise BRDFSlicesError(f"a budget of {budget} samples cannot measure every elevation pair once "
                                  f"({count(1)} samples at one per slice)")
        plans.append(Candidate(name, f"{description}, {n} samples per slice", alpha, beta,
                               tuple(measurement_plan(grid, n_samples=n, families=families))))
        return n

    n = uniform("utia", "axial + diagonal, α = β = 180°", 180.0, 180.0)
    uniform("alpha-beta-90", "axial + diagonal, α = β = 90°", 90.0, 90.0)
    uniform("alpha-135-beta-45", "axial + diagonal, α = 135°, β = 45°", 135.0, 45.0)
    uniform("alpha-0", "axial (= retro at θi = θv) + diagonal, α = 0°, β = 180°", 0.0, 180.0)
    uniform("retro-family", "axial + diagonal + retro φi = φv, α = β = 180°", 180.0, 180.0, (RETRO,))
    if focus_class is not None:
        t = [float(x) for x in grid.theta]
        pairs = [(a, b) for a in t for b in t if a <= b]
        zero = [p for p in pairs if not _inner(p)]
        focus = [p for p in pairs if _inner(p) and abs(abs(p[1] - p[0]) - float(focus_class)) < 1e-9]
        rest = [p for p in pairs if _inner(p) and p not in focus]
        if focus and rest:
            base = measurement_plan(grid, pairs=zero, n_samples=n) if zero else []
            n_hi = int(round(1.5 * n))
            high = measurement_plan(grid, pairs=focus, n_samples=n_hi)
            count = lambda k: sample_count(base) + sample_count(high) + sample_count(
                measurement_plan(grid, pairs=rest, n_samples=k))
            n_lo = _largest(count, budget, limit)
            if n_lo is not None:
                plans.append(Candidate(
                    f"focus-{float(focus_class):g}", f"α = β = 180°, {n_hi} samples per slice where |θi − θv| = "
                    f"{float(focus_class):g}° (least certain), {n_lo} elsewhere", 180.0, 180.0,
                    tuple(base + high + measurement_plan(grid, pairs=rest, n_samples=n_lo))))
        plans.extend(_denser_elevations(grid, budget, float(focus_class), n, limit))
    return plans


def _denser_elevations(grid, budget, focus_class, n, limit):
    """``utia-fine`` and ``elevations-DT`` of :func:`candidate_plans` (empty when the θ step
    cannot be halved within [0°, 90°))."""
    step = float(grid.theta[1] - grid.theta[0]) if grid.theta.size > 1 else 0.0
    if step <= 0 or grid.theta[0] != 0.0:
        return []
    fine = Grid.regular(step / 2, grid.phi_step, float(grid.theta[-1]))
    coarse = [float(x) for x in grid.theta]
    pairs = [(a, b) for a in coarse for b in coarse if a <= b]
    extra = [(a, b) for a in fine.theta for b in fine.theta
             if 0.0 < a <= b and abs(b - a - focus_class) < 1e-9 and not (a in coarse and b in coarse)]
    if not extra:
        return []
    label = f"{step / 2:g}°"
    count = lambda k: sample_count(measurement_plan(fine, pairs=pairs + extra, n_samples=k))
    k = _largest(count, budget, limit)
    out = [Candidate("utia-fine", f"the UTIA plan scored on a θ step of {label} (half-step pairs interpolated), "
                     f"{n} samples per slice", 180.0, 180.0, tuple(measurement_plan(fine, pairs=pairs, n_samples=n)),
                     fine)]
    if k is not None:
        out.append(Candidate(f"elevations-{focus_class:g}", f"the UTIA pairs + {len(extra)} pairs at θ steps of {label} "
                             f"with |θi − θv| = {focus_class:g}° (least certain), {k} samples per slice, scored on "
                             f"that grid", 180.0, 180.0,
                             tuple(measurement_plan(fine, pairs=pairs + extra, n_samples=k)), fine))
    return out


def measure_model(model, candidate, grid=UTIA_GRID, name=None):
    """The slice measurement of an analytic ``model`` along ``candidate``'s slices, each sample
    evaluated at its exact directions (eq. 1 and 2; no table interpolation), on the
    candidate's own grid if it has one."""
    grid = candidate.grid or grid
    slices = []
    for p in candidate.slices:
        phi_v = np.asarray(p.phi_v, dtype=np.float64)
        phi_i = slice_phi_i(p.kind, phi_v, candidate.alpha, candidate.beta)
        wi = to_cartesian(np.radians(p.theta_i), np.radians(phi_i))
        wv = to_cartesian(np.radians(p.theta_v), np.radians(phi_v))
        slices.append(Slice(p.kind, p.theta_i, p.theta_v, phi_v, model.evaluate(wi, wv)))
    return SliceMeasurement(candidate.alpha, candidate.beta, slices, grid, name=name or type(model).__name__.lower())


# The set names, written out: building the families' models takes ~2.5 s (their albedo checks), and
# every command line paid it at start, since the parser reads these names (test_user_cli.py checks
# the list against models.generality_families()).
DEFAULT_SETS = ("demo", "fibre", "retro", "paint", "woven", "velvet", "ggx", "kajiya", "lafortune", "principled",
                "sheen", "microcylinder", "grooves", "microflake", "thinfilm", "grating", "laminated")


def model_sets(names=DEFAULT_SETS):
    """{set: {material: model}}: ``demo`` (:func:`.models.demo_materials`) and the generality
    families (:func:`.models.generality_families`)."""
    available = {"demo": models.demo_materials(), **models.generality_families()}
    unknown = [n for n in names if n not in available]
    if unknown:
        raise BRDFSlicesError(f"unknown model set {', '.join(unknown)}; available: {', '.join(available)}")
    return {n: available[n] for n in names}


def _views(env):
    views = [("front", {"light": "front"}), ("left", {"light": "left"})]
    if env is not None:
        views.append(("environment", {"env": env, "env_lights": 128}))
    return views


def _mean(values):
    values = [v for v in values if v is not None]
    return round(float(np.mean(values)), 2) if values else None


def evaluate_plans(candidates, sets, grid=UTIA_GRID, method=None, size=32, env=None, progress=None):
    """Simulate, reconstruct and score every candidate on every material of ``sets``
    ({set: {name: model}}).  Returns the report of :func:`advise` without its header."""
    from .reconstruct import DEFAULT_METHOD, reconstruct
    method = DEFAULT_METHOD if method is None else method
    views = _views(env)
    refs = {}

    def reference(name, model, on):
        key = (name, on.key())
        if key not in refs:
            table = models.tabulate(model, on, name=name)
            refs[key] = (table, {v: render.render_preview(table, size=size, **kw) for v, kw in views})
        return refs[key]

    out = []
    for cand in candidates:
        per = {}
        on = cand.grid or grid
        for which, mats in sets.items():
            for name, model in mats.items():
                table, images = reference(name, model, on)
                rec = reconstruct(measure_model(model, cand, on, name), method)
                classes = metrics.psnr_per_elevation_difference(table.values, rec.values, on.theta)
                row = {"set": which, "table": round(metrics.psnr(table.values, rec.values), 2),
                       "per_class": {float(k): round(float(v), 2) for k, v in classes.items() if np.isfinite(v)}}
                for view, kw in views:
                    row[view] = round(render.psnr(render.render_preview(rec, size=size, **kw), images[view]), 2)
                per[name] = row
        if progress:
            progress(cand)
        rows = list(per.values())
        keys = sorted({k for r in rows for k in r["per_class"]})
        summary = {"name": cand.name, "description": cand.description, "alpha": cand.alpha, "beta": cand.beta,
                   "families": cand.families, "n_samples": cand.n_samples, "theta_step": float(on.theta[1] - on.theta[0]),
                   "table_psnr_db": {"mean": _mean([r["table"] for r in rows]), "min": min(r["table"] for r in rows)},
                   "per_class_db": {k: _mean([r["per_class"].get(k) for r in rows]) for k in keys},
                   "renders_db": {v: _mean([r[v] for r in rows]) for v, _ in views},
                   "per_set": {w: {key: _mean([r[key] for r in rows if r["set"] == w])
                                   for key in ["table"] + [v for v, _ in views]} for w in sets},
                   "materials": per}
        out.append(summary)
    return out


def contact_sheet(candidates, chosen, grid=UTIA_GRID, method=None, size=64, env=None):
    """An 8-bit sRGB picture (H, W, 3) to look at: one row per material of ``chosen``
    ({name: model}) and view (front, left[, environment]); columns the reference (tabulated on
    ``grid``) and each candidate's reconstruction; each row exposed so that the reference's
    99.5th percentile is white."""
    from .reconstruct import reconstruct
    rows = []
    for name, model in chosen.items():
        tables = [models.tabulate(model, grid, name=name)]
        tables += [reconstruct(measure_model(model, c, grid, name), method) for c in candidates]
        for _, kw in _views(env):
            images = [render.render_preview(t, size=size, **kw) for t in tables]
            scale = 1.0 / max(1e-12, float(np.percentile(images[0], 99.5)))
            rows.append(np.concatenate([render.to_srgb8(i * scale) for i in images], axis=1))
    return np.concatenate(rows, axis=0)


def least_certain_class(sets, grid=UTIA_GRID, method=None):
    """The class |θi − θv| whose self-check prediction (mean over the materials, baseline plan)
    is lowest: where more samples should help most."""
    from .reconstruct import selfcheck
    base = candidate_plans(grid)[0]
    scores = {}
    for mats in sets.values():
        for name, model in mats.items():
            check = selfcheck(measure_model(model, base, grid, name), method)
            for k, v in check["per_class"].items():
                scores.setdefault(k, []).append(v)
    if not scores:
        return None
    return min(scores, key=lambda k: np.mean(scores[k]))


def choose(budget=None, sets=DEFAULT_SETS, grid=UTIA_GRID, method=None, materials=None, plans=None):
    """``(chosen sets {set: {name: model}}, focus class, candidates)`` of one advisor run: the
    model sets (only ``materials`` if given), the least certain class and the candidate plans
    (only those named in ``plans``, in the order of :func:`candidate_plans`)."""
    chosen = model_sets(tuple(sets))
    if materials:
        wanted = set(materials)
        known = {n for mats in chosen.values() for n in mats}
        if wanted - known:
            raise BRDFSlicesError(f"no material {', '.join(sorted(wanted - known))} in the sets {', '.join(sets)}")
        chosen = {w: {n: m for n, m in mats.items() if n in wanted} for w, mats in chosen.items()}
        chosen = {w: mats for w, mats in chosen.items() if mats}
    if budget is not None and int(budget) < 1:
        raise BRDFSlicesError(f"the budget must be a positive number of samples, got {budget}")
    focus = least_certain_class(chosen, grid, method)
    candidates = candidate_plans(grid, budget, focus)
    if plans:
        known = [c.name for c in candidates]
        if set(plans) - set(known):
            raise BRDFSlicesError(f"no candidate plan {', '.join(sorted(set(plans) - set(known)))}; "
                                  f"available: {', '.join(known)}")
        candidates = [c for c in candidates if c.name in plans]
    return chosen, focus, candidates


def report(chosen, focus, candidates, budget=None, grid=UTIA_GRID, method=None, size=32, env=None, progress=None):
    """The report of :func:`advise` for the output of :func:`choose`."""
    from .reconstruct import DEFAULT_METHOD
    method = DEFAULT_METHOD if method is None else method
    plans = evaluate_plans(candidates, chosen, grid, method, size, env, progress)
    same = [p for p in plans if p["theta_step"] == plans[0]["theta_step"]]  # finer-grid tables are not comparable
    best = max(same, key=lambda p: p["table_psnr_db"]["mean"])["name"]
    return {"budget": int(budget) if budget is not None else candidate_plans(grid)[0].n_samples, "method": method,
            "grid": {"theta": [float(t) for t in grid.theta], "phi_step": float(grid.phi_step)},
            "sets": list(chosen), "materials": sorted(n for mats in chosen.values() for n in mats),
            "focus_class": focus, "render_size": int(size),
            "environment": None if env is None else getattr(env, "name", "environment"), "plans": plans,
            "best": best}


def advise(budget=None, sets=DEFAULT_SETS, grid=UTIA_GRID, method=None, size=32, env=None,
           materials=None, plans=None, progress=None):
    """Expected accuracy of each candidate plan on the model sets.

    Returns ``{"budget", "method", "grid": {"theta", "phi_step"}, "sets", "materials",
    "focus_class", "render_size", "environment", "plans": [{"name", "description", "alpha",
    "beta", "families", "n_samples", "table_psnr_db": {"mean", "min"}, "per_class_db":
    {|Δθ|: mean dB}, "renders_db": {"front", "left"[, "environment"]}, "per_set": {set: {...}},
    "materials": {name: {"set", "table", "per_class", "front", ...}}, "theta_step"}], "best"}``
    (``best``: the highest whole-table mean among the plans scored on ``grid``); ``env``
    is an :class:`.envmap.EnvironmentMap` or None (then no environment render), ``materials``
    an optional list of material names to keep, ``plans`` of candidate names (the first kept
    is the baseline of the Δ column).
    """
    chosen, focus, candidates = choose(budget, sets, grid, method, materials, plans)
    return report(chosen, focus, candidates, budget, grid, method, size, env, progress)


def format_report(report):
    """The report as a plain-text table (one row per plan, then one per plan and set)."""
    plans = report["plans"]
    classes = sorted(plans[0]["per_class_db"]) if plans else []  # the advisor's grid; JSON has all
    views = list(plans[0]["renders_db"]) if plans else []
    base = {}  # θ step -> the table mean of the first plan scored on that grid (Δ is against it)
    for p in plans:
        base.setdefault(p["theta_step"], p["table_psnr_db"]["mean"])
    fmt = lambda v: "  -  " if v is None else "  >99" if v >= 99.5 else f"{v:5.1f}"  # > 99 dB: exact
    head = (f"{'plan':20s} {'samples':>7s} {'table':>6s} {'(min)':>6s} {'Δ':>5s} "
            + " ".join(f"{'Δθ' + format(k, 'g'):>5s}" for k in classes) + " " + " ".join(f"{v[:5]:>5s}" for v in views))
    lines = [f"Plans at ≤ {report['budget']} samples, method {report['method']}, {len(report['materials'])} materials "
             f"({', '.join(report['sets'])}); raw PSNR dB (renders {report['render_size']}², means over materials)",
             head, "-" * len(head)]
    for p in plans:
        t = p["table_psnr_db"]
        lines.append(f"{p['name']:20s} {p['n_samples']:7d} {t['mean']:6.1f} {t['min']:6.1f} "
                     f"{t['mean'] - base[p['theta_step']]:+5.1f} "
                     + " ".join(fmt(p["per_class_db"].get(k)) for k in classes) + " "
                     + " ".join(fmt(p["renders_db"][v]) for v in views))
    lines.append("")
    lines.append("per set (table / " + " / ".join(views) + "):")
    for p in plans:
        cells = [f"{w} " + "/".join(fmt(v).strip() for v in s.values()) for w, s in p["per_set"].items()]
        lines.append(f"  {p['name']:20s} " + "   ".join(cells))
    lines.append("")
    for p in plans:
        lines.append(f"  {p['name']}: {p['description']}")
    if len(base) > 1:
        lines.append("Δ: against the first plan scored on the same θ step (tables on a finer grid are not "
                     "comparable with the others)")
    lines.append(f"best whole-table mean (on the advisor's grid): {report['best']}")
    return "\n".join(lines)
