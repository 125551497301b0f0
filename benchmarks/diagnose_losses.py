"""Where ``halfvector`` loses to ``linear`` on one material: squared error per subspace, per |Δθ|
class and per region of the configuration space (issue 12, the round-six microcylinder cloths).

Run: ``nice .venv/bin/python benchmarks/diagnose_losses.py FAMILY [MATERIAL ...] [--alpha 180 --beta 180]``
(FAMILY a set of ``tuning.materials``: ``microcylinder``, ``grooves``, ``tuning``, ``demo``, ...;
no MATERIAL: every material of the set).  Variants compared, each the whole table's sum of squared
errors (SSE, all channels) against the reference:

* ``linear`` — the original method;
* ``hv`` — ``halfvector`` with its defaults;
* ``nofront`` — ``front_ratio=0`` (no front rule, the isotropic choices kept);
* ``rows`` — ``front_ratio=0, isotropic_ratio=0`` (the half-vector rows alone: no alternative);
* extra variants by ``--variant NAME=VALUE[,NAME=VALUE]`` (repeatable);
* ``--axial-band X`` (repeatable): ``hv`` with ``linear``'s values where |φi − φv + α| ≤ X° (next
  to the measured axial slice, the mirror line at α = 180°), a composite of the two tables measuring
  what reading the axial slice linearly there would give; ``gateX``: the same only in the subspaces
  whose left-out slices' samples within X° of the axial line (the diagonal slice's, next to its
  crossings) linear predicts with less than ``--gate-ratio`` R times the rows' error (:func:`band_evidence`);
* ``--residual-band X`` (repeatable): ``hv`` plus the rows' residual on the axial slice left out
  (measured − predicted), carried to the points within X° of the axial line with weight 1 − off/X
  (:func:`residual_composite`);
* ``--renders``: also each variant's render PSNR against the reference's (64² previews: front sun,
  left sun, grace where its file is; ``tune_halfvector.render_setups``).

Per subspace (θi ≤ θv, the pair and its transpose together) it prints each variant's SSE as a share
of ``hv``'s whole-table SSE (%), the rule the subspace chose and the leave-one-slice-out evidence
(the rows' and linear's squared error predicting the subspace's own slices without each: the
evidence ``linear_ratio`` reads) and the front rule's weight there (``front_evidence``).  Regions:
|φi − φv| near 180° (the mirror / specular line), near 0° (the retro line) or between; the
half-vector elevation θh; the difference angle θd.  (Reads the operator's private evidence.)
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tuning import materials  # noqa: E402

from brdf_slices.core import models  # noqa: E402
from brdf_slices.core.brdf import to_cartesian  # noqa: E402
from brdf_slices.core.reconstruct import prepare, reconstruct  # noqa: E402
from brdf_slices.core.slices import simulate  # noqa: E402

VARIANTS = {"linear": ("linear", {}), "hv": ("halfvector", {}), "nofront": ("halfvector", {"front_ratio": 0.0}),
            "rows": ("halfvector", {"front_ratio": 0.0, "isotropic_ratio": 0.0})}
DPHI_BANDS = (("retro |Δφ|≤30", 0.0, 30.0), ("mid 30-150", 30.0, 150.0), ("mirror |Δφ|≥150", 150.0, 180.01))
THETA_H_EDGES = (0.0, 5.0, 15.0, 30.0, 45.0, 90.0)
THETA_D_EDGES = (0.0, 15.0, 30.0, 45.0, 60.0, 90.0)


def geometry(grid):
    """|φi − φv| (degrees, 0..180), θh and θd (degrees) of every grid point (θi, φi, θv, φv)."""
    t, p = np.radians(grid.theta), np.radians(grid.phi)
    ti, pi, tv, pv = np.meshgrid(t, p, t, p, indexing="ij")
    wi, wv = to_cartesian(ti, pi), to_cartesian(tv, pv)
    h = wi + wv
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    dphi = np.abs((np.degrees(pi - pv) + 180.0) % 360.0 - 180.0)
    theta_h = np.degrees(np.arccos(np.clip(h[..., 2], -1.0, 1.0)))
    theta_d = np.degrees(np.arccos(np.clip(np.sum(wi * h, axis=-1), -1.0, 1.0)))
    return dphi, theta_h, theta_d


def loo_evidence(m):
    """{(a, b): (rows' SSE, linear's SSE)} predicting each slice of the subspace without it (the
    evidence of ``linear_ratio``; a ratio too small ever to choose linear builds its segments)."""
    op = prepare(m, "halfvector", linear_ratio=1e-12)
    err = op._segment_errors(m.samples())
    out = {}
    for (key, rule, *_), e in zip(op._segments, err.tolist()):
        rows, lin = out.get(key, (0.0, 0.0))
        out[key] = (rows + e, lin) if rule is None else (rows, lin + e) if rule == "linear" else (rows, lin)
    return out


def band_evidence(m, band, ratio=1.0):
    """Subspaces (a, b) whose left-out slices' samples within ``band``° of the axial line
    (|φi − φv + α| ≤ band, the axial samples themselves excepted) linear predicts ``1/ratio`` times
    better than the half-vector rows (squared error summed over those samples and channels)."""
    op = prepare(m, "halfvector", linear_ratio=1e-12)
    samples = m.samples()
    off = np.concatenate([np.abs((s.phi_i(m.alpha, m.beta) - s.phi_v + m.alpha + 180.0) % 360.0 - 180.0)
                          for s in m.slices])
    sums = {}
    for key, rule, left, idx, w in op._segments:
        if rule not in (None, "linear"):
            continue
        near = (off[left] <= band + 1e-9) & (off[left] > 1e-6)
        if not near.any():
            continue
        pred = np.einsum("pk,pkc->pc", w[near], samples[idx[near]])
        err = float(np.sum((pred - samples[left[near]]) ** 2))
        rows, lin = sums.get(key, (0.0, 0.0))
        sums[key] = (rows + err, lin) if rule is None else (rows, lin + err)
    return sorted(key for key, (rows, lin) in sums.items() if lin < ratio * rows)


def residual_composite(m, hv, band):
    """``hv`` (θi, φi, θv, φv, C) plus, in every subspace with a left-out axial prediction, its
    residual on the axial slice read at the axial point of the same (φi + φv)/2, weighted
    1 − off/band for 0 < off < band (off = |φi − φv + α|, degrees; measured points unchanged)."""
    op = prepare(m, "halfvector")
    samples, phi_v = m.samples(), np.concatenate([s.phi_v for s in m.slices])
    pi, pv = np.meshgrid(m.grid.phi, m.grid.phi, indexing="ij")
    off = np.abs((pi - pv + m.alpha + 180.0) % 360.0 - 180.0)
    weight = np.where((off > 1e-6) & (off < band), 1.0 - off / band, 0.0)[..., None]
    centre = ((pi + pv + m.alpha) / 2) % 360.0    # the axial point φv' = (φi + φv + α)/2, mod 180°: nearer φv
    turned = (centre + 180.0) % 360.0
    gap = lambda x: np.abs((x - pv + 180.0) % 360.0 - 180.0)
    target = np.where(gap(centre) <= gap(turned), centre, turned)
    out = hv.copy()
    for (a, b), (left, (idx, w), _) in op._loo_axial.items():
        res = samples[left] - np.einsum("pk,pkc->pc", w, samples[idx])
        order = np.argsort(phi_v[left])
        at = phi_v[left][order]
        res, at = np.tile(res[order], (3, 1)), np.concatenate([at - 360.0, at, at + 360.0])
        corr = weight * np.stack([np.interp(target, at, res[:, c]) for c in range(res.shape[1])], axis=-1)
        out[a, :, b, :] += corr
        if a != b:
            out[b, :, a, :] += corr.transpose(1, 0, 2)
    return out


def diagnose(name, model, alpha, beta, variants, axial_bands=(), gate_ratio=1.0, residual_bands=(), renders=False):
    ref = models.tabulate(model, name=name)
    m = simulate(ref, alpha=alpha, beta=beta)
    sq, recs = {}, {}
    for label, (method, params) in variants.items():
        rec = recs[label] = reconstruct(m, method, **params)
        sq[label] = np.sum((rec.values - ref.values) ** 2, axis=-1)   # (θi, φi, θv, φv)
        if label == "hv":
            hv = rec.values
    if renders:
        from tune_halfvector import render_setups
        from brdf_slices.core import render
        for setup, kw in render_setups():
            image = render.render_preview(ref, size=64, **kw)
            print(f"{name} render PSNR ({setup}): " + ", ".join(
                f"{k} {render.psnr(render.render_preview(r, size=64, **kw), image):.2f}" for k, r in recs.items()))
    for band in residual_bands:
        sq[f"resid{band:g}"] = np.sum((residual_composite(m, hv, band) - ref.values) ** 2, axis=-1)
    if axial_bands:
        grid = ref.grid
        dphi = np.degrees(np.radians(grid.phi)[:, None] - np.radians(grid.phi)[None, :])
        off_axial = np.abs((dphi + alpha + 180.0) % 360.0 - 180.0)[None, :, None, :]
        for band in axial_bands:
            near = off_axial <= band + 1e-9
            sq[f"axial{band:g}"] = np.where(near, sq["linear"], sq["hv"])
            gated = np.zeros(grid.shape, dtype=bool)
            chosen = band_evidence(m, band, gate_ratio)
            print(f"gate{band:g} (ratio {gate_ratio:g}): " + " ".join(f"({grid.theta[a]:g}, {grid.theta[b]:g})"
                                                                     for a, b in chosen))
            for a, b in chosen:
                gated[a, :, b, :] = gated[b, :, a, :] = True
            sq[f"gate{band:g}"] = np.where(near & gated, sq["linear"], sq["hv"])
    peak2, count = float(ref.values.max()) ** 2, ref.values.size
    db = {k: 10 * np.log10(peak2 / (v.sum() / count)) for k, v in sq.items()}
    total = sq["hv"].sum()
    labels = list(sq)
    print(f"\n## {name} (α = {alpha:g}°, β = {beta:g}°)\nwhole table PSNR dB: "
          + ", ".join(f"{k} {db[k]:.2f}" for k in labels) + f"; SSE as % of hv's ({total:.4g})")

    theta = ref.grid.theta
    n_t = theta.size
    per = {k: v.sum(axis=(1, 3)) for k, v in sq.items()}   # (θi, θv)
    op, samples = prepare(m, "halfvector"), np.ascontiguousarray(m.samples())
    chosen, errors = op._choose(samples)
    choices, front_weight = dict(chosen), op._front.accepted(samples, errors=errors)
    evidence = loo_evidence(m)
    print("| θi, θv | " + " | ".join(labels) + " | hv − linear | rule | front weight | LOO rows / linear |")
    print("|---" * (len(labels) + 5) + "|")
    deltas = []
    for a in range(n_t):
        for b in range(a, n_t):
            cell = {k: (per[k][a, b] + (per[k][b, a] if a != b else 0.0)) / total * 100 for k in labels}
            ev = evidence.get((a, b))
            deltas.append((cell["hv"] - cell["linear"], a, b))
            print(f"| {theta[a]:g}, {theta[b]:g} | " + " | ".join(f"{cell[k]:.1f}" for k in labels)
                  + f" | {cell['hv'] - cell['linear']:+.1f} | {choices.get((a, b), '-')} | "
                  + (f"{front_weight[(a, b)]:.2f}" if (a, b) in front_weight else "-") + " | "
                  + (f"{ev[0] / total * 100:.1f} / {ev[1] / total * 100:.1f}" if ev else "-") + " |")
    worst = sorted(deltas, reverse=True)[:3]
    print("worst subspaces (hv − linear, % of hv): "
          + ", ".join(f"({theta[a]:g}, {theta[b]:g}) {d:+.1f}" for d, a, b in worst))

    delta = np.abs(theta[:, None] - theta[None, :])
    print("per |Δθ| class (% of hv): " + "; ".join(
        f"{d:g}°: " + " ".join(f"{k} {per[k][delta == d].sum() / total * 100:.1f}" for k in labels)
        for d in np.unique(delta)))

    dphi, theta_h, theta_d = geometry(ref.grid)
    for title, parts in (("|φi − φv|", [(t, (dphi >= lo) & (dphi < hi)) for t, lo, hi in DPHI_BANDS]),
                         ("θh", bins(theta_h, THETA_H_EDGES)), ("θd", bins(theta_d, THETA_D_EDGES))):
        print(f"by {title} (% of hv; share of grid points): " + "; ".join(
            f"{t} [{mask.mean() * 100:.0f}%]: " + " ".join(f"{k} {sq[k][mask].sum() / total * 100:.1f}" for k in labels)
            for t, mask in parts))
    return db


def bins(values, edges):
    return [(f"{lo:g}-{hi:g}°", (values >= lo) & (values < hi)) for lo, hi in zip(edges[:-1], edges[1:])]


def parse_variant(text):
    params = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        if not value:
            raise SystemExit(f"--variant {text!r}: expected NAME=VALUE[,NAME=VALUE]")
        params[key.strip()] = float(value)
    return text, ("halfvector", params)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("family")
    parser.add_argument("names", nargs="*")
    parser.add_argument("--alpha", type=float, default=180.0)
    parser.add_argument("--beta", type=float, default=180.0)
    parser.add_argument("--variant", action="append", default=[])
    parser.add_argument("--axial-band", type=float, action="append", default=[])
    parser.add_argument("--gate-ratio", type=float, default=1.0)
    parser.add_argument("--residual-band", type=float, action="append", default=[])
    parser.add_argument("--renders", action="store_true")
    args = parser.parse_args()
    try:
        mats = materials(args.family)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    unknown = [n for n in args.names if n not in mats]
    if unknown:
        raise SystemExit(f"unknown material(s) {', '.join(unknown)} in {args.family}; available: {', '.join(mats)}")
    variants = dict(VARIANTS, **dict(parse_variant(v) for v in args.variant))
    for name in args.names or list(mats):
        diagnose(name, mats[name], args.alpha, args.beta, variants, args.axial_band, args.gate_ratio,
                 args.residual_band, args.renders)


if __name__ == "__main__":
    main()
