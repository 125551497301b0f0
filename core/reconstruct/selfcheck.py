"""How far to trust a reconstruction, from the measurement alone (leave-one-slice-out).

Leaving out single samples is far too optimistic: a left-out sample has its neighbours on the
same slice 7.5° away, while the values a reconstruction invents lie between the slices.  So
the self-check leaves out a *whole slice*: for every elevation pair with θi, θv > 0 and both
slices measured, each slice in turn is predicted from the rest of the measurement with the
method's own rule, without the slice:

* ``halfvector``: the same Shepard rows (:func:`.halfvector.neighbour_rows`), over all samples
  except the left-out slice;
* ``linear``: the other slice read at the orthogonal projection (facts §5);
* ``stencil`` (where the hybrid/auto rule uses it): the other slice at the point with the
  same half-vector azimuth (eq. 4–5).

The held-out error, pooled like the table PSNR (every subspace counts equally, subspaces with
θ = 0 are exact), gives a held-out PSNR.  A held-out slice lies farther from the data than a
typical reconstructed value, so the held-out PSNR is pessimistic; a per-method offset
measured on the tuning materials (``benchmarks/tune_selfcheck.py``) turns it into a
predicted PSNR, and the spread of that offset is the ± of the prediction.
"""

import numpy as np

from ..errors import BRDFSlicesError
from ..measurement import SliceMeasurement
from . import hybrid, linear, stencil
from .geometry import subspace_geometries
from .halfvector import neighbour_rows, sample_directions, shepard_parameters
from .operator import project_onto_slice

__all__ = ["selfcheck", "CALIBRATION"]

# method -> (offset dB, spread dB): predicted PSNR = held-out PSNR + offset; the median and the
# standard deviation of (true − held-out) over the tuning materials (benchmarks/tune_selfcheck.py).
# The held-out PSNR itself was below the true PSNR for every method on all 19 materials (tuning
# and demo sets) except halfvector on velvet (0.9 dB above), so it is reported as a (near) lower bound.
CALIBRATION = {"linear": (2.5, 0.4), "stencil": (2.2, 0.4), "hybrid": (2.5, 0.4), "auto": (2.5, 0.4),
               "halfvector": (9.6, 7.7)}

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


def _calibrated_geometry(measurement):
    """True for the geometry the offsets were measured on: α = β = 180°, samples on the grid."""
    if measurement.alpha % 360.0 != 180.0 or measurement.beta % 360.0 != 180.0:
        return False
    step = measurement.grid.phi_step
    return all(s.phi_v.size in (1, measurement.grid.phi.size) and np.allclose(s.phi_v / step, np.round(s.phi_v / step))
               for s in measurement.slices)


def selfcheck(measurement, method=None, **params):
    """A reference-free estimate of the reconstruction's quality.

    Returns ``{"method", "predicted_psnr_db", "uncertainty_db", "held_out_psnr_db",
    "relative_rms", "per_class": {|Δθ| degrees: held-out dB}, "worst_pair": [θi, θv],
    "calibrated", "note"}``: the raw PSNR (dB, as :func:`core.metrics.psnr`) the reconstruction is expected
    to reach, ± ``uncertainty_db``; ``relative_rms`` = 10^(−predicted/20), the RMS error as a
    fraction of the peak value.  ``calibrated`` is False for geometries other than the tuning
    one (α = β = 180°, grid-aligned samples): then the prediction is the held-out PSNR itself
    with a doubled ±, and it can be optimistic (docs/accuracy.md).  Values are None when no pair with θi, θv > 0 has both slices.
    """
    from . import DEFAULT_METHOD
    if not isinstance(measurement, SliceMeasurement):
        raise BRDFSlicesError("the self-check needs a slice measurement")
    method = DEFAULT_METHOD if method is None else method
    if method == "auto":
        family, params = "hybrid", {"min_delta_theta": params.get("min_delta_theta", hybrid.PARAMETERS[
            "min_delta_theta"][0])}
    else:
        family = method
    errors = held_out_errors(measurement, family, **params)
    result = {"method": method, "calibrated": False, "predicted_psnr_db": None, "uncertainty_db": None, "held_out_psnr_db": None,
              "relative_rms": None, "per_class": {}, "worst_pair": None}
    if not errors:
        result["note"] = "no elevation pair with both slices and θi, θv > 0: nothing to check against"
        return result
    peak = float(np.max(np.abs(measurement.samples())))
    theta = measurement.grid.theta
    n_total = theta.size ** 2
    # ordered pairs: (a, b) and (b, a) both count; pairs with θ = 0 are exact (error 0);
    # unmeasured pairs with θ > 0 take the mean error of the measured ones
    inner = [(a, b) for a in theta for b in theta if a > 0 and b > 0]
    mean_err = float(np.mean(list(errors.values())))
    mse = sum(errors.get(tuple(sorted(p)), mean_err) for p in inner) / n_total
    db = lambda e: float(10 * np.log10(peak ** 2 / e)) if e > 0 else float("inf")
    held = db(mse)
    offset, spread = CALIBRATION.get(method, CALIBRATION[family])
    calibrated = _calibrated_geometry(measurement)
    if not calibrated:  # the offsets were measured on the UTIA plan only
        offset, spread = 0.0, 2.0 * spread + 2.0
    predicted = held + offset
    classes = {}
    for (a, b), e in errors.items():
        classes.setdefault(abs(a - b), []).append(e)
    worst = max(errors, key=errors.get)
    result.update({
        "predicted_psnr_db": round(predicted, 2), "uncertainty_db": round(spread, 2),
        "held_out_psnr_db": round(held, 2), "relative_rms": float(10 ** (-predicted / 20)),
        "per_class": {float(k): round(db(np.mean(v)), 2) for k, v in sorted(classes.items())},
        "worst_pair": [float(worst[0]), float(worst[1])], "calibrated": calibrated,
    })
    result["note"] = (f"expected raw PSNR {predicted:.1f} ± {spread:.1f} dB; held-out slices predicted at {held:.1f} dB (RMS error ≈ "
                      f"{100 * result['relative_rms']:.2g}% of the peak); least certain near "
                      f"θi, θv = {worst[0]:g}°, {worst[1]:g}°"
                      + ("" if calibrated else "; not calibrated for this geometry (held-out figure only)"))
    return result
