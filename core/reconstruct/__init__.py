"""Reconstruction of a full anisotropic BRDF from slice measurements.

One module per method, each citing the equations it implements, and one dispatcher:

>>> brdf = reconstruct(measurement, method="hybrid")          # doctest: +SKIP

Every method is prepared once per geometry (grid, α, β, sample positions) into an operator
that is cached and then applied to any number of materials (:func:`prepare`).
"""

from collections import OrderedDict

import numpy as np

from ..brdf import TabulatedBRDF
from ..errors import BRDFSlicesError
from ..measurement import SliceMeasurement
from . import auto, halfvector, hybrid, linear, stencil
from .reciprocal import FoldedOperator, fold_twins
from .anisotropy import anisotropy
from .geometry import subspace_geometries
from .operator import Operator
from .selfcheck import selfcheck

__all__ = ["METHODS", "DEFAULT_METHOD", "prepare", "reconstruct", "anisotropy", "method_parameters", "selfcheck",
           "clear_cache"]

METHODS = OrderedDict((m.NAME, m) for m in (linear, stencil, hybrid, auto, halfvector))
DEFAULT_METHOD = "halfvector"

CACHE_SIZE = 8
KEEP_LIMIT_BYTES = 512 * 2**20
_cache = OrderedDict()


def method_parameters(method, params=None):
    """Validated parameters of ``method``: defaults updated by ``params``."""
    if method not in METHODS:
        raise BRDFSlicesError(f"unknown method {method!r}; available: {', '.join(METHODS)}")
    spec = METHODS[method].PARAMETERS
    params = dict(params or {})
    unknown = set(params) - set(spec)
    if unknown:
        raise BRDFSlicesError(f"method {method!r} has no parameter {', '.join(sorted(unknown))}; "
                              f"it takes: {', '.join(spec) or 'none'}")
    values = {name: default for name, (default, _) in spec.items()}
    for name, value in params.items():
        try:
            values[name] = float(value)
        except (TypeError, ValueError):
            raise BRDFSlicesError(f"parameter {name} of {method!r} must be a number, got {value!r}") from None
        if not np.isfinite(values[name]):
            raise BRDFSlicesError(f"parameter {name} of {method!r} must be finite")
    return values


def _build(measurement, method, values, keep):
    if method == "halfvector":   # its rows read every sample in both orders: a twin slice is no news
        folded, pairs = fold_twins(measurement)
        if pairs is None:
            return halfvector.build(measurement, values, keep)
        # the folded measurement's operator through the cache: the self-check prepares it too
        return FoldedOperator(prepare(folded, method, keep=keep, **values), pairs, measurement.n_samples)
    geoms = subspace_geometries(measurement)
    n = measurement.n_samples
    grid = measurement.grid
    if method == "auto":
        lin = Operator(grid, geoms, linear, {}, n, keep)
        sten = Operator(grid, geoms, hybrid, {"min_delta_theta": values["min_delta_theta"]}, n, keep)
        return auto.AutoOperator(lin, sten, grid, **values)
    return Operator(grid, geoms, METHODS[method], values, n, keep)


def prepare(measurement, method=DEFAULT_METHOD, keep=None, **params):
    """The operator of ``method`` for the geometry of ``measurement`` (cached).

    ``keep=None`` keeps the rows in memory unless they would exceed 512 MiB (very fine grids),
    in which case every method (``halfvector`` too) rebuilds them subspace by subspace at every
    apply.
    """
    if not isinstance(measurement, SliceMeasurement):
        raise BRDFSlicesError("reconstruction needs a slice measurement")
    values = method_parameters(method, params)
    if keep is None:
        rows = int(np.prod(measurement.grid.shape))
        keep = rows * 4 * 12 * (2 if method == "auto" else 1) <= KEEP_LIMIT_BYTES
    key = (measurement.geometry_key(), method, tuple(sorted(values.items())), bool(keep))
    op = _cache.get(key)
    if op is None:
        op = _build(measurement, method, values, keep)
        if keep:
            _cache[key] = op
            while len(_cache) > CACHE_SIZE:
                _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    return op


def clear_cache():
    _cache.clear()


def reconstruct(measurement, method=None, keep=None, **params):
    """The full tabulated BRDF reconstructed from ``measurement`` with ``method``.

    Parameters
    ----------
    measurement : SliceMeasurement
    method : str, optional
        One of :data:`METHODS` (default :data:`DEFAULT_METHOD`).
    **params
        Method parameters (see each module's ``PARAMETERS``).
    """
    method = DEFAULT_METHOD if method is None else method
    op = prepare(measurement, method, keep=keep, **params)
    samples = measurement.samples()
    if not np.all(np.isfinite(samples)):
        raise BRDFSlicesError("the measurement holds NaN or infinite values")
    if isinstance(op, auto.AutoOperator):
        values = op.apply(samples, measurement)
    else:
        values = op.apply(samples)
    metadata = {"method": method, "params": dict(op.params), "source": measurement.name,
                "alpha": measurement.alpha, "beta": measurement.beta}
    if not op.nbytes:
        metadata["rows"] = "streamed"  # rebuilt subspace by subspace (very fine grids)
    return TabulatedBRDF(measurement.grid, values, channels=measurement.channels, name=measurement.name,
                         units=measurement.units, metadata=metadata)
