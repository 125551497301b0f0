"""Header parsing shared by the project's EXR formats (docs/measurement-format.md, docs/utia-format.md,
docs/shading.md): attribute names, typed reads that name the file on error, exact number lists,
the ``brdfSlices.format`` check and the grid-size guard.
"""

import os
import warnings

import numpy as np

from ..errors import BRDFSlicesError, BRDFSlicesWarning

__all__ = ["A_FORMAT", "A_THETA", "A_PHI_STEP", "A_CHANNELS", "A_NAME", "A_UNITS", "A_LAYOUT", "MAX_GRID_SIDE",
           "header_text", "header_strings", "check_grid_size", "format_numbers", "parse_numbers", "project_format",
           "report_bad_values", "stem", "with_path"]

# Header attributes shared by the project's EXR formats (docs/measurement-format.md).
A_FORMAT = "brdfSlices.format"
A_THETA = "brdfSlices.theta"
A_PHI_STEP = "brdfSlices.phiStep"
A_CHANNELS = "brdfSlices.channels"
A_NAME = "brdfSlices.name"
A_UNITS = "brdfSlices.units"
A_LAYOUT = "brdfSlices.layout"  # the lookup texture's attribute (core/lut.py)
MAX_GRID_SIDE = 8192
"""Largest nθ·nφ a file may name (the side of its mosaic; 8192² = exr.MAX_PIXELS): checked
before any grid array is made, so a header claiming a billion samples is refused."""


def header_text(header, key, path, default=None):
    """A string header attribute (``default`` when absent); another type raises naming the file."""
    value = header.get(key, default)
    if not isinstance(value, str):
        raise BRDFSlicesError(f"header attribute {key} is {value!r}, expected a string", path)
    return value


def header_strings(header, key, path):
    """A list-of-strings attribute (a string vector, or one comma-separated string)."""
    value = header[key]
    if isinstance(value, str):
        return value.split(",")
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [str(v) for v in value]
    raise BRDFSlicesError(f"header attribute {key} is {value!r}, expected a list of names", path)


def check_grid_size(n_theta, phi_step, path, where=""):
    """Refuse grids with nθ·nφ above :data:`MAX_GRID_SIDE` (nφ = 360° / ``phi_step``) before they are built."""
    if float(phi_step) * MAX_GRID_SIDE < 360.0 * n_theta:  # nθ · 360/step > MAX, without dividing by tiny steps
        raise BRDFSlicesError(f"{where}a grid of {n_theta} elevations with a φ step of {float(phi_step):g}° is "
                              f"larger than this reader accepts (nθ·nφ ≤ {MAX_GRID_SIDE})", path)


def format_numbers(values):
    """Space-separated shortest round-trip decimals: exact for float64 (used in headers)."""
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def parse_numbers(text, what, path):
    """Inverse of :func:`format_numbers` (commas are accepted too)."""
    try:
        values = [float(t) for t in str(text).replace(",", " ").split()]
    except ValueError:
        raise BRDFSlicesError(f"{what} {text!r} is not a list of numbers", path) from None
    if not values:
        raise BRDFSlicesError(f"{what} is empty", path)
    return np.array(values)


def project_format(header, path, expected, version, required=True):
    """Check the ``brdfSlices.format`` attribute (``NAME/VERSION``) of a header.

    A LUT (``brdfSlices.layout``), another project format or another version raise a clear
    error; a missing attribute raises only when ``required``.
    """
    if A_LAYOUT in header:
        raise BRDFSlicesError(f"this is a lookup texture ({header[A_LAYOUT]}), not a {expected.split('-')[-1]} file",
                              path)
    fmt = header.get(A_FORMAT)
    if fmt is None:
        if required:
            raise BRDFSlicesError(f"not a {expected} file (no {A_FORMAT} header attribute)", path)
        return
    name, _, found = str(fmt).partition("/")
    if name != expected:
        raise BRDFSlicesError(f"this is a {name!r} file, not a {expected} file", path)
    if found != str(version):
        raise BRDFSlicesError(f"{expected} version {found!r} is not supported (this reader knows version {version})",
                              path)


def stem(path):
    """The file name without folder and extension (the default material name)."""
    return os.path.splitext(os.path.basename(os.fspath(path)))[0]


def with_path(error, path):
    """``error`` naming ``path`` if it names no file yet."""
    return error if error.path is not None else BRDFSlicesError(error.problem, path)


def report_bad_values(values, path, what="values"):
    """Warn (BRDFSlicesWarning) about negative, NaN and infinite values, with counts; changes nothing."""
    values = np.asarray(values)
    n_nan = int(np.count_nonzero(np.isnan(values)))
    n_inf = int(np.count_nonzero(np.isinf(values)))
    with np.errstate(invalid="ignore"):
        n_neg = int(np.count_nonzero(values < 0))
    problems = [f"{n} {kind}" for n, kind in ((n_neg, "negative"), (n_nan, "NaN"), (n_inf, "infinite"))
                if n]
    if problems:
        warnings.warn(f"{path}: {' and '.join(problems)} of {values.size} {what} (kept as stored)",
                      BRDFSlicesWarning, stacklevel=3)
