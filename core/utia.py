"""UTIA BRDF files (facts §6): the raw ``.bin`` and the EXR "mosaic".

Both hold the same matrix per channel: rows (θi, φi), columns (θv, φv), so the element of
``values[iθi, iφi, iθv, iφv, c]`` is at row ``nφ·iθi + iφi``, column ``nφ·iθv + iφv``
(nφ = 48 for the UTIA grid; 6 × 6 tiles of 48 × 48, one tile per elevation pair).

- ``.bin``: raw little-endian float64, no header, channel planes R, G, B one after another,
  each the row-major 288 × 288 matrix: 3·288·288·8 = 1,990,656 bytes; only the UTIA grid.
- mosaic EXR: the matrix as an image, float32, one EXR channel per BRDF channel.  Written
  like ALTA, flipped vertically: EXR row (top = 0) = N − 1 − matrix row, EXR column =
  matrix column.  The writer records ``brdfSlices.orientation = "alta-flipped"``; files
  without the attribute (ALTA's, UTIA's own) are read as ALTA-flipped too, files with
  ``"matrix"`` as unflipped.  Any regular grid is supported through the attributes
  ``brdfSlices.theta`` and ``brdfSlices.phiStep``; without them the file must be 288 × 288
  and is on the UTIA grid.  See docs/utia-format.md.

Values are kept as stored (float64 from ``.bin``, float32 from EXR); negatives, NaN and
infinities are reported with :class:`BRDFSlicesWarning`, never clamped.
"""

import os
import warnings

import numpy as np

from .brdf import Grid, TabulatedBRDF, UTIA_GRID
from .errors import BRDFSlicesError, BRDFSlicesWarning, existing_file
from .exr import _window_size, atomic_output, read_exr, read_exr_header, write_exr

__all__ = ["read_utia_bin", "write_utia_bin", "read_utia_mosaic", "write_utia_mosaic",
           "report_bad_values", "UTIA_BIN_BYTES", "MOSAIC_FORMAT", "ALTA_FLIPPED", "MATRIX", "MAX_GRID_SIDE",
           "header_text", "header_strings", "check_grid_size"]

UTIA_BIN_BYTES = 3 * 288 * 288 * 8
MOSAIC_FORMAT = "brdf-slices-mosaic"
ALTA_FLIPPED = "alta-flipped"
MATRIX = "matrix"
ORIENTATIONS = (ALTA_FLIPPED, MATRIX)

# Header attributes shared by the project's EXR formats (docs/measurement-format.md).
A_FORMAT = "brdfSlices.format"
A_ORIENTATION = "brdfSlices.orientation"
A_THETA = "brdfSlices.theta"
A_PHI_STEP = "brdfSlices.phiStep"
A_CHANNELS = "brdfSlices.channels"
A_NAME = "brdfSlices.name"
A_UNITS = "brdfSlices.units"
A_LAYOUT = "brdfSlices.layout"  # the lookup texture's attribute (core/lut.py)
MOSAIC_VERSION = 1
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


def _stem(path):
    return os.path.splitext(os.path.basename(os.fspath(path)))[0]


def _with_path(error, path):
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


def grid_matrix(values):
    """values[θi, φi, θv, φv, c] -> matrix (N, N, c), a view (N = nθ·nφ)."""
    n = values.shape[0] * values.shape[1]
    return values.reshape(n, n, values.shape[-1])


def read_utia_bin(path):
    """Read a UTIA ``.bin`` (facts §6) into a TabulatedBRDF on the UTIA grid, float64 as stored."""
    path = existing_file(path)
    size = os.path.getsize(path)
    if size != UTIA_BIN_BYTES:
        raise BRDFSlicesError(
            f"a UTIA .bin file must hold exactly {UTIA_BIN_BYTES} bytes (3 × 288 × 288 float64), "
            f"this one has {size} bytes", path)
    try:
        flat = np.fromfile(path, dtype="<f8")
    except OSError as error:
        raise BRDFSlicesError(f"cannot read the file ({error})", path) from None
    if flat.size * 8 != UTIA_BIN_BYTES:
        raise BRDFSlicesError("the file changed size while being read", path)
    # [c, θi, φi, θv, φv] -> [θi, φi, θv, φv, c]
    values = np.ascontiguousarray(flat.reshape(3, 6, 48, 6, 48).transpose(1, 2, 3, 4, 0), dtype=np.float64)
    report_bad_values(values, path)
    return TabulatedBRDF(UTIA_GRID, values, ("R", "G", "B"), name=_stem(path), units="as stored",
                         metadata={"source": path, "format": "utia-bin"})


def write_utia_bin(path, brdf):
    """Write ``brdf`` as a UTIA ``.bin`` (float64 little-endian), atomically.

    Only the UTIA grid with three channels fits the layout; anything else raises.
    """
    path = os.fspath(path)
    if brdf.grid != UTIA_GRID:
        raise BRDFSlicesError(
            f"the UTIA .bin layout holds only the UTIA grid (θ 0..75° step 15°, φ step 7.5°), not {brdf.grid}; "
            f"write a mosaic .exr instead", path)
    if brdf.n_channels != 3:
        raise BRDFSlicesError(f"the UTIA .bin layout holds 3 channels, the BRDF has {brdf.n_channels}", path)
    planes = np.ascontiguousarray(grid_matrix(np.asarray(brdf.values)).transpose(2, 0, 1), dtype="<f8")
    with atomic_output(path) as tmp:
        planes.tofile(tmp)


def write_utia_mosaic(path, brdf, orientation=ALTA_FLIPPED, compression="ZIP"):
    """Write ``brdf`` as a float32 mosaic EXR (any regular grid, any channels), atomically.

    The grid, channel order, name, units and orientation go into header attributes
    (docs/utia-format.md); values are converted to float32 (overflow is refused).
    ``compression`` as in :func:`core.exr.write_exr` (``"NONE"`` is fastest for large grids).
    """
    path = os.fspath(path)
    if orientation not in ORIENTATIONS:
        raise BRDFSlicesError(f"unknown mosaic orientation {orientation!r} (one of {ORIENTATIONS})", path)
    if len(set(brdf.channels)) != len(brdf.channels):
        raise BRDFSlicesError(f"channel names repeat: {brdf.channels}", path)
    matrix = grid_matrix(np.asarray(brdf.values))
    if orientation == ALTA_FLIPPED:
        matrix = matrix[::-1]
    channels = {name: matrix[:, :, c] for c, name in enumerate(brdf.channels)}
    header = {
        A_FORMAT: f"{MOSAIC_FORMAT}/{MOSAIC_VERSION}",
        A_ORIENTATION: orientation,
        A_THETA: format_numbers(brdf.grid.theta),
        A_PHI_STEP: format_numbers(brdf.grid.phi_step),
        A_CHANNELS: list(brdf.channels),
        A_NAME: str(brdf.name),
        A_UNITS: str(brdf.units),
    }
    write_exr(path, channels, header, compression=compression)


def mosaic_grid(header, width, height, path):
    """The grid a mosaic EXR is on, from its attributes (UTIA grid when absent)."""
    has_theta, has_phi = A_THETA in header, A_PHI_STEP in header
    if has_theta != has_phi:
        raise BRDFSlicesError(f"mosaic header has only one of {A_THETA} and {A_PHI_STEP}", path)
    if has_theta:
        theta = parse_numbers(header_text(header, A_THETA, path), A_THETA, path)
        step = parse_numbers(header_text(header, A_PHI_STEP, path), A_PHI_STEP, path)
        if step.size != 1 or not (0 < step[0] <= 360):
            raise BRDFSlicesError(f"{A_PHI_STEP} {header[A_PHI_STEP]!r} is not one step in (0°, 360°]", path)
        check_grid_size(theta.size, step[0], path, "mosaic header: ")
        n_phi = int(round(360.0 / step[0]))
        if abs(n_phi * step[0] - 360.0) > 1e-9 * 360:
            raise BRDFSlicesError(f"{A_PHI_STEP} {step[0]!r}° does not divide 360°", path)
        try:
            grid = Grid(theta, np.arange(n_phi) * (360.0 / n_phi))
        except BRDFSlicesError as error:
            raise _with_path(error, path) from None
    else:
        grid = UTIA_GRID
    n = grid.theta.size * grid.phi.size
    if (width, height) != (n, n):
        where = "its header's grid" if has_theta else "the UTIA grid (no brdfSlices.theta attribute)"
        raise BRDFSlicesError(f"mosaic is {width} × {height} pixels, {where} needs {n} × {n}", path)
    return grid


def read_utia_mosaic(path):
    """Read a mosaic EXR (ours or ALTA's) into a TabulatedBRDF with float32 values as stored.

    The header (format, orientation, channel names, grid against the dataWindow) is checked
    before the pixels are read.
    """
    path = os.fspath(path)
    header = read_exr_header(path)
    project_format(header, path, MOSAIC_FORMAT, MOSAIC_VERSION, required=False)
    orientation = header_text(header, A_ORIENTATION, path, ALTA_FLIPPED)
    if orientation not in ORIENTATIONS:
        raise BRDFSlicesError(f"unknown {A_ORIENTATION} {orientation!r} (expected one of {ORIENTATIONS})", path)
    names = header_strings(header, A_CHANNELS, path) if A_CHANNELS in header else ["R", "G", "B"]
    if len(set(names)) != len(names):
        raise BRDFSlicesError(f"{A_CHANNELS} repeats a name: {names}", path)
    name = header_text(header, A_NAME, path, _stem(path))
    units = header_text(header, A_UNITS, path, "as stored")
    width, height = _window_size(header, path)
    grid = mosaic_grid(header, width, height, path)
    channels, _ = read_exr(path)
    missing = [n for n in names if n not in channels]
    if missing:
        raise BRDFSlicesError(f"mosaic lacks channel(s) {', '.join(missing)}; it has {', '.join(sorted(channels))}",
                              path)
    if channels[names[0]].shape != (height, width):
        raise BRDFSlicesError("the file changed while being read", path)
    matrix = np.empty((height, width, len(names)), dtype=np.float32)
    for c, channel in enumerate(names):
        plane = channels.pop(channel)  # free each channel once copied (large grids)
        matrix[:, :, c] = plane[::-1] if orientation == ALTA_FLIPPED else plane
    values = matrix.reshape(grid.shape + (len(names),))
    report_bad_values(values, path)
    return TabulatedBRDF(grid, values, tuple(names), name=name, units=units,
                         metadata={"source": path, "format": "utia-mosaic", "orientation": orientation})
