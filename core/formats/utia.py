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

import numpy as np

from ..brdf import Grid, TabulatedBRDF, UTIA_GRID
from ..errors import BRDFSlicesError, existing_file
from .exr import _window_size, atomic_output, read_exr, read_exr_header, write_exr
from .header import (A_CHANNELS, A_FORMAT, A_NAME, A_PHI_STEP, A_THETA, A_UNITS, check_grid_size, header_strings,
                     header_text, format_numbers, parse_numbers, project_format, report_bad_values, stem,
                     with_path)

__all__ = ["read_utia_bin", "write_utia_bin", "read_utia_mosaic", "write_utia_mosaic",
           "UTIA_BIN_BYTES", "MOSAIC_FORMAT", "ALTA_FLIPPED", "MATRIX"]

UTIA_BIN_BYTES = 3 * 288 * 288 * 8
MOSAIC_FORMAT = "brdf-slices-mosaic"
ALTA_FLIPPED = "alta-flipped"
MATRIX = "matrix"
ORIENTATIONS = (ALTA_FLIPPED, MATRIX)

A_ORIENTATION = "brdfSlices.orientation"
MOSAIC_VERSION = 1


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
    return TabulatedBRDF(UTIA_GRID, values, ("R", "G", "B"), name=stem(path), units="as stored",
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
    ``compression`` as in :func:`core.formats.exr.write_exr` (``"NONE"`` is fastest for large grids).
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
            raise with_path(error, path) from None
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
    name = header_text(header, A_NAME, path, stem(path))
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
