"""One entry point for every file the project reads and writes.

=============  ==========================================================================
``.bin``       UTIA BRDF (facts §6) -> TabulatedBRDF
``.exr``       the project's slice measurement (``brdfSlices.format`` says so) ->
               SliceMeasurement; a lookup texture -> error; anything else is read as a
               BRDF mosaic (ours or ALTA's) -> TabulatedBRDF
``.csv``       hand-made slice measurement -> SliceMeasurement
=============  ==========================================================================

A file starting with the EXR magic number is read as EXR whatever its extension.
"""

import contextlib
import os

from .brdf import TabulatedBRDF
from .errors import BRDFSlicesError, existing_file
from .formats.exr import is_exr_file, read_exr_header
from .measurement import SliceMeasurement
from . import sanity
from .formats import measurement_io, utia
from .formats.header import A_LAYOUT

__all__ = ["read_any", "read_brdf", "read_measurement", "write_brdf", "write_measurement", "file_kind",
           "check_not_input", "BRDF_EXTENSIONS", "MEASUREMENT_EXTENSIONS"]

BRDF_EXTENSIONS = (".bin", ".exr")
MEASUREMENT_EXTENSIONS = (".exr", ".csv")
_READABLE = (".bin", ".exr", ".csv")


def _extension(path):
    return os.path.splitext(path)[1].lower()


def file_kind(path):
    """``"brdf-bin"``, ``"brdf-mosaic"``, ``"measurement-exr"`` or ``"measurement-csv"`` (by content,
    then extension); raises for missing files, lookup textures and unknown extensions."""
    path = existing_file(path)
    ext = _extension(path)
    if is_exr_file(path):
        header = read_exr_header(path)
        if A_LAYOUT in header:
            raise BRDFSlicesError(f"this is a lookup texture ({header[A_LAYOUT]}), not a BRDF or a measurement",
                                  path)
        return "measurement-exr" if measurement_io.is_measurement_header(header) else "brdf-mosaic"
    if ext == ".exr":
        raise BRDFSlicesError("not an EXR file (no EXR magic number at the start)", path)
    if ext == ".bin":
        return "brdf-bin"
    if ext == ".csv":
        return "measurement-csv"
    raise BRDFSlicesError(f"unknown file type {ext or '(no extension)'!r}; expected one of {', '.join(_READABLE)}",
                          path)


def read_any(path, check=False):
    """Read a BRDF or a measurement, whichever the file holds (see the module docstring).

    ``check=True`` runs the physical sanity checks of :mod:`core.sanity` (negative values,
    reciprocity, energy) and emits each problem as a BRDFSlicesWarning naming the file.
    """
    kind = file_kind(path)
    path = os.fspath(path)
    if kind == "brdf-bin":
        data = utia.read_utia_bin(path)
    elif kind == "brdf-mosaic":
        data = utia.read_utia_mosaic(path)
    elif kind == "measurement-exr":
        data = measurement_io.read_measurement(path)
    else:
        data = measurement_io.read_measurement_csv(path)
    if check:  # the readers already report negative and non-finite values
        sanity.warn_problems(sanity.check(data, values=False), path)
    return data


def read_brdf(path, check=False):
    """Read a full tabulated BRDF (UTIA ``.bin`` or mosaic ``.exr``); ``check`` as in :func:`read_any`."""
    kind = file_kind(path)
    if not kind.startswith("brdf"):
        raise BRDFSlicesError("this is a slice measurement, not a full tabulated BRDF", path)
    return read_any(path, check=check)


def _not_a_measurement(path, kind):
    """Why ``path`` (a BRDF kind) is no measurement: a full BRDF, or an EXR that is neither (an
    environment map was called 'a full tabulated BRDF')."""
    if kind == "brdf-mosaic":
        from .formats.exr import _window_size
        header = read_exr_header(path)
        try:
            utia.mosaic_grid(header, *_window_size(header, path), path)
        except BRDFSlicesError as error:
            return ("this EXR is neither a slice measurement (no brdfSlices.format attribute) nor a full BRDF "
                    f"mosaic ({error.problem})")
    return "this is a full tabulated BRDF, not a slice measurement"


def read_measurement(path, grid=None, on_nan="error", check=False):
    """Read a slice measurement (the project's ``.exr`` or a ``.csv``).

    ``grid`` applies to CSV files only (see :func:`measurement_io.read_measurement_csv`);
    ``check`` as in :func:`read_any`.
    """
    kind = file_kind(path)
    path = os.fspath(path)
    if kind == "measurement-exr":
        m = measurement_io.read_measurement(path, on_nan=on_nan)
    elif kind == "measurement-csv":
        m = measurement_io.read_measurement_csv(path, grid=grid, on_nan=on_nan)
    else:
        raise BRDFSlicesError(_not_a_measurement(path, kind), path)
    if check:
        sanity.warn_problems(sanity.check_measurement(m, values=False), path)  # values: see read_any
    return m


def write_brdf(path, brdf):
    """Write a BRDF: ``.bin`` (UTIA layout, UTIA grid only) or ``.exr`` (mosaic, any grid)."""
    path = os.fspath(path)
    if not isinstance(brdf, TabulatedBRDF):
        raise BRDFSlicesError(f"expected a TabulatedBRDF, got {type(brdf).__name__}", path)
    ext = _extension(path)
    if ext == ".bin":
        return utia.write_utia_bin(path, brdf)
    if ext == ".exr":
        return utia.write_utia_mosaic(path, brdf)
    raise BRDFSlicesError(f"cannot write a BRDF as {ext or '(no extension)'!r}; use .bin or .exr", path)


def write_measurement(path, m):
    """Write a measurement: ``.csv`` as CSV, any other name but ``.bin`` (the UTIA BRDF format,
    which it wrote as an EXR under that name) in the EXR measurement format."""
    path = os.fspath(path)
    if not isinstance(m, SliceMeasurement):
        raise BRDFSlicesError(f"expected a SliceMeasurement, got {type(m).__name__}", path)
    if _extension(path) == ".bin":
        raise BRDFSlicesError("a .bin file is a UTIA BRDF; write the measurement as .exr or .csv", path)
    if _extension(path) == ".csv":
        return measurement_io.write_measurement_csv(path, m)
    return measurement_io.write_measurement(path, m)


def check_not_input(output, *inputs):
    """Refuse an ``output`` that is one of the command's ``inputs`` (the same file, also through
    a link): ``reconstruct m.exr -o m.exr`` replaced the user's measurement by its reconstruction."""
    output = os.fspath(output)
    for source in inputs:
        if source is None:
            continue
        with contextlib.suppress(OSError):
            if os.path.samefile(output, os.fspath(source)):
                raise BRDFSlicesError("the output is the input file; write to another name", output)
