"""Reconstruction error metrics: PSNR over the whole table, in a log domain, on a mask, per subspace.

PSNR = 10 · log10(peak² / MSE) (issue 2, "Evaluation"), with

- ``domain="raw"``: values as they are;
- ``domain="log"``: both tables mapped by log(1 + f) first (peaks weigh less);
- ``mask``: the MSE over the selected values only (e.g. the unmeasured ones).

The peak is always the maximum of the *whole* (mapped) reference, also for a mask and per
subspace, so that all figures of one material share one scale and can be compared (a
subspace or a mask with a small maximum does not get an inflated PSNR).  Identical inputs
give +inf.

Inputs are arrays or :class:`~.brdf.TabulatedBRDF`; large tables are processed in blocks
along the first axis, so no temporary as large as the table is made.
"""

import numpy as np

from .brdf import TabulatedBRDF
from .errors import BRDFSlicesError

__all__ = ["psnr", "psnr_per_subspace", "psnr_per_elevation_difference", "DOMAINS"]

DOMAINS = ("raw", "log")
_BLOCK = 1 << 22  # values per block


def _values(x, what):
    if isinstance(x, TabulatedBRDF):
        x = x.values
    x = np.asarray(x)
    if x.dtype.kind not in "fiub":
        raise BRDFSlicesError(f"{what} is not a numeric array (dtype {x.dtype})")
    return np.atleast_1d(x)


def _prepare(reference, test, domain, mask):
    if domain not in DOMAINS:
        raise BRDFSlicesError(f"unknown PSNR domain {domain!r} (expected one of {', '.join(DOMAINS)})")
    ref, tst = _values(reference, "reference"), _values(test, "test")
    if ref.shape != tst.shape:
        raise BRDFSlicesError(f"reference and test have different shapes {ref.shape} and {tst.shape}")
    if mask is not None:
        mask = _values(mask, "mask")
        if mask.dtype != bool:
            raise BRDFSlicesError(f"mask must be boolean, got dtype {mask.dtype}")
        if mask.shape != ref.shape[:mask.ndim]:
            raise BRDFSlicesError(f"mask of shape {mask.shape} does not match values of shape {ref.shape}")
        mask = mask.reshape(mask.shape + (1,) * (ref.ndim - mask.ndim))
    return ref, tst, mask


def _map(block, domain, what):
    block = np.asarray(block, dtype=np.float64)
    if not np.all(np.isfinite(block)):
        raise BRDFSlicesError(f"{what} holds NaN or infinite values")
    if domain == "log":
        if np.any(block <= -1):
            raise BRDFSlicesError(f"{what} holds values ≤ −1, which have no log(1 + f)")
        block = np.log1p(block)
    return block


def _blocks(n_rows, row_size):
    step = max(1, _BLOCK // max(1, row_size))
    for start in range(0, n_rows, step):
        yield slice(start, start + step)


def _accumulate(ref, tst, mask, domain, reduce_axes=None):
    """Peak of the mapped reference, and per row of axis 0 the sum of squared errors and
    the count of compared values (summed over ``reduce_axes``, default all but axis 0)."""
    row_size = int(np.prod(ref.shape[1:]))
    peak = -np.inf
    sums, counts = [], []
    axes = tuple(range(1, ref.ndim)) if reduce_axes is None else reduce_axes
    for rows in _blocks(ref.shape[0], row_size):
        r = _map(ref[rows], domain, "reference")
        t = _map(tst[rows], domain, "test")
        peak = max(peak, float(r.max()))
        d2 = (r - t) ** 2
        if mask is None:
            sums.append(d2.sum(axis=axes))
            counts.append(np.full(sums[-1].shape, d2.size // max(1, sums[-1].size), dtype=np.int64))
        else:
            m = np.broadcast_to(mask[rows], d2.shape)
            sums.append(np.where(m, d2, 0.0).sum(axis=axes))
            counts.append(m.sum(axis=axes))
    return peak, np.concatenate(sums), np.concatenate(counts)


def _to_db(peak, sse, count):
    sse, count = np.asarray(sse, dtype=np.float64), np.asarray(count)
    with np.errstate(divide="ignore", invalid="ignore"):
        mse = sse / count
        db = 10 * np.log10(peak * peak / mse)
    db = np.where(mse == 0, np.inf, db)
    return np.where(count == 0, np.nan, db)


def _check_peak(peak, sse):
    if peak <= 0 and np.any(sse > 0):
        raise BRDFSlicesError(f"the reference maximum is {peak:g}; PSNR needs a positive peak")


def psnr(reference, test, mask=None, domain="raw"):
    """PSNR in dB of ``test`` against ``reference`` = 10 · log10(max(ref)² / MSE).

    Parameters
    ----------
    reference, test : array or TabulatedBRDF of the same shape
    mask : boolean array, optional
        Values to compare, of the values' shape or a leading part of it (e.g. the grid shape
        without the channel axis, applied to every channel).  The peak stays max(ref) over
        the whole reference.
    domain : "raw" or "log"
        "log" maps both tables by log(1 + f) first; the peak is then log(1 + max(ref)).

    Returns +inf when the compared values are identical; raises BRDFSlicesError for
    different shapes, NaN/inf values, an empty mask or a non-positive peak.
    """
    ref, tst, mask = _prepare(reference, test, domain, mask)
    peak, sse, count = _accumulate(ref, tst, mask, domain)
    sse, count = float(sse.sum()), int(count.sum())
    if count == 0:
        raise BRDFSlicesError("the mask selects no values")
    _check_peak(peak, sse)
    return float(_to_db(peak, sse, count))


def _subspace_errors(reference, test, domain, mask):
    ref, tst, mask = _prepare(reference, test, domain, mask)
    if ref.ndim not in (4, 5):
        raise BRDFSlicesError(f"per-subspace PSNR needs values [θi, φi, θv, φv(, channel)], got shape {ref.shape}")
    if ref.ndim == 4:
        ref, tst = ref[..., None], tst[..., None]
        mask = None if mask is None else mask[..., None]
    # reduce over φi (axis 1 of each block), φv and channel; keep θi (axis 0) and θv
    peak, sse, count = _accumulate(ref, tst, mask, domain, reduce_axes=(1, 3, 4))
    return peak, sse, count


def psnr_per_subspace(reference, test, domain="raw", mask=None):
    """PSNR (dB) of every elevation subspace (θi, θv) -> array (nθi, nθv).

    The peak is the *global* max(ref) over the whole table (not the subspace's own), so
    subspace figures are on the scale of :func:`psnr`.  Values are indexed
    ``[θi, φi, θv, φv(, channel)]``.  With ``mask``, subspaces without selected values are NaN.
    """
    peak, sse, count = _subspace_errors(reference, test, domain, mask)
    _check_peak(peak, sse)
    return _to_db(peak, sse, count)


def psnr_per_elevation_difference(reference, test, theta, domain="raw", mask=None):
    """PSNR (dB) pooled over the subspaces of each elevation difference |θi − θv|.

    ``theta`` is the elevation axis in degrees (e.g. ``grid.theta``); returns a dict
    {|Δθ| in degrees: dB}, sorted by Δθ.  The MSE is pooled over all values of the class
    and the peak is the global max(ref), as in :func:`psnr_per_subspace`.
    """
    peak, sse, count = _subspace_errors(reference, test, domain, mask)
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape != (sse.shape[0],):
        raise BRDFSlicesError(f"theta axis of {theta.size} elevations does not match {sse.shape[0]} subspaces")
    _check_peak(peak, sse)
    delta = np.round(np.abs(theta[:, None] - theta[None, :]), 6)
    result = {}
    for d in np.unique(delta):
        selected = delta == d
        if count[selected].sum() > 0:
            result[float(d)] = float(_to_db(peak, sse[selected].sum(), count[selected].sum()))
    return result
