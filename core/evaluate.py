"""Evaluation: simulate a measurement of a reference BRDF, reconstruct it with each method
and compare with the reference (the paper's Fig. 11 and its per-subspace discussion).

PSNR = 10·log10(max(ref)² / MSE) (:mod:`.metrics`) over all values ("raw"), over log(1 + f)
("log"), and over the values that were not measured ("unmeasured").
"""

import numpy as np

from . import metrics
from .brdf import TabulatedBRDF
from .errors import BRDFSlicesError
from .reconstruct import DEFAULT_METHOD, METHODS, reconstruct, selfcheck
from .slices import simulate

__all__ = ["measured_mask", "evaluate_material", "evaluate", "format_table", "plot_report"]


def measured_mask(measurement):
    """Boolean table (θi, φi, θv, φv): grid points whose directions a sample measured.

    A sample measures its own grid point and, by reciprocity, the mirrored one; where θi = 0
    (θv = 0) the light (view) is the normal, so every φi (φv) is the same direction.
    """
    grid = measurement.grid
    theta = [float(t) for t in grid.theta]
    n_p = grid.phi.size
    mask = np.zeros(grid.shape, dtype=bool)
    for s in measurement.slices:
        i, j = theta.index(s.theta_i), theta.index(s.theta_v)
        pi = s.phi_i(measurement.alpha, measurement.beta) / grid.phi_step
        pv = s.phi_v / grid.phi_step
        on = (np.abs(pi - np.round(pi)) < 1e-9) & (np.abs(pv - np.round(pv)) < 1e-9)
        a = np.round(pi[on]).astype(int) % n_p
        b = np.round(pv[on]).astype(int) % n_p
        for (ti, tv, x, y) in ((i, j, a, b), (j, i, b, a)):
            if theta[ti] == 0.0 and theta[tv] == 0.0:
                mask[ti, :, tv, :] |= bool(on.any())
            elif theta[ti] == 0.0:
                mask[ti, :, tv, y] = True
            elif theta[tv] == 0.0:
                mask[ti, x, tv, :] = True
            else:
                mask[ti, x, tv, y] = True
    return mask


def evaluate_material(reference, methods=None, alpha=180.0, beta=180.0, **plan_options):
    """Per-method PSNRs of one reference BRDF.

    Returns ``{"name", "psnr": {method: {"raw", "log", "unmeasured"}},
    "per_class": {method: {|Δθ|: raw dB}}, "selfcheck": {method: {...}}, "n_samples"}``; the
    self-check is what the measurement alone says of each method (``reconstruct.selfcheck``).
    """
    if not isinstance(reference, TabulatedBRDF):
        raise BRDFSlicesError("evaluation needs a full tabulated BRDF as reference")
    methods = list(METHODS) if methods is None else list(methods)
    measurement = simulate(reference, alpha=alpha, beta=beta, **plan_options)
    unmeasured = ~measured_mask(measurement)
    result = {"name": reference.name, "n_samples": measurement.n_samples, "psnr": {}, "per_class": {},
              "selfcheck": {}}
    for method in methods:
        rec = reconstruct(measurement, method).values
        result["psnr"][method] = {
            "raw": metrics.psnr(reference.values, rec),
            "log": metrics.psnr(reference.values, rec, domain="log"),
            "unmeasured": metrics.psnr(reference.values, rec, mask=unmeasured),
        }
        per = metrics.psnr_per_elevation_difference(reference.values, rec, reference.grid.theta)
        result["per_class"][method] = {float(k): float(v) for k, v in per.items()}
        result["selfcheck"][method] = selfcheck(measurement, method)
    return result


def evaluate(references, methods=None, alpha=180.0, beta=180.0, progress=None, **plan_options):
    """The report of ``evaluate``: ``{"materials": [...], "summary": {method: {"raw_mean",
    "log_mean"}}, "default_method": name}`` (the CLI's public JSON shape)."""
    methods = list(METHODS) if methods is None else list(methods)
    for m in methods:
        if m not in METHODS:
            raise BRDFSlicesError(f"unknown method {m!r}; available: {', '.join(METHODS)}")
    materials = []
    for k, ref in enumerate(references):
        materials.append(evaluate_material(ref, methods, alpha, beta, **plan_options))
        if progress:
            progress(k + 1, materials[-1])
    summary = {}
    for m in methods:
        raw = [r["psnr"][m]["raw"] for r in materials]
        log = [r["psnr"][m]["log"] for r in materials]
        summary[m] = {"raw_mean": float(np.mean(raw)), "log_mean": float(np.mean(log))}
    return {"materials": materials, "summary": summary, "default_method": DEFAULT_METHOD,
            "alpha": float(alpha), "beta": float(beta)}


def format_table(report):
    """A plain-text table: one row per material, raw / log PSNR per method, then the means."""
    methods = list(report["summary"])
    name_w = max([len("material")] + [len(r["name"]) for r in report["materials"]])
    head = f"{'material':<{name_w}}  " + "  ".join(f"{m:>15}" for m in methods)
    lines = ["PSNR in dB, raw / log(1+f)", head, "-" * len(head)]
    for r in report["materials"]:
        cells = "  ".join(f"{r['psnr'][m]['raw']:7.2f}/{r['psnr'][m]['log']:7.2f}" for m in methods)
        lines.append(f"{r['name']:<{name_w}}  {cells}")
    lines.append("-" * len(head))
    cells = "  ".join(f"{report['summary'][m]['raw_mean']:7.2f}/{report['summary'][m]['log_mean']:7.2f}"
                      for m in methods)
    lines.append(f"{'mean':<{name_w}}  {cells}")
    lines.append(f"default method: {report['default_method']}")
    default = report["default_method"]
    for r in report["materials"]:
        check = r.get("selfcheck", {}).get(default)
        if check:
            lines.append(f"self-check of {default} on {r['name']} (no reference used): {check['note']}")
    return "\n".join(lines)


def plot_report(report, path):
    """A PNG bar chart of raw PSNR per material and method (like the paper's Fig. 11)."""
    try:
        import matplotlib
    except ImportError:
        raise BRDFSlicesError("the chart needs matplotlib, which is not installed in this Python "
                              "(pip install matplotlib, or leave out --plot)", path) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .formats.exr import atomic_output

    methods = list(report["summary"])
    names = [r["name"] for r in report["materials"]]
    x = np.arange(len(names))
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(names) + 2), 4.5), dpi=110)
    for k, m in enumerate(methods):
        values = [r["psnr"][m]["raw"] for r in report["materials"]]
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, values, width,
               label=f"{m} (mean {report['summary'][m]['raw_mean']:.2f} dB)")
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("PSNR (dB, raw)")
    ax.set_title(f"Reconstruction from slices (α = {report['alpha']:g}°, β = {report['beta']:g}°)")
    values = [r["psnr"][m]["raw"] for r in report["materials"] for m in methods]
    finite = [v for v in values if np.isfinite(v)]
    if finite:
        ax.set_ylim(max(0.0, min(finite) - 3), max(finite) + 3)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
