"""A thin, strict wrapper over the ``OpenEXR`` package (3.5 API: ``OpenEXR.File`` with header
and channel dicts) plus the atomic-write helper every writer of the project uses.

What the 3.5 binding does with header values (checked with OpenEXR 3.5.3): ``str`` -> string,
list of ``str`` -> stringvector, ``int`` -> 32-bit int (larger values silently become 0),
``float`` -> 32-bit float (there is no way to write a scalar double), list of floats ->
floatvector (32-bit), a list of ints is silently dropped, and 2/3-element arrays become
v2/v3 attributes.  :func:`write_exr` therefore accepts only what survives exactly
(strings, string lists, int32 ints, float32-representable floats and float lists) and
raises otherwise; numbers that must be exact doubles are stored by the project's formats
as decimal strings (``repr``), which round-trip a float64 exactly.

No timestamps or host data are written: the same input gives the same bytes.

``OpenEXR`` is imported only when a file is read or written, so ``core`` imports without it.
"""

import contextlib
import os
import secrets

import numpy as np

from .errors import BRDFSlicesError

__all__ = ["read_exr", "read_exr_header", "write_exr", "atomic_output", "is_exr_file",
           "MAX_PIXELS", "EXR_MAGIC"]

EXR_MAGIC = b"\x76\x2f\x31\x01"
MAX_PIXELS = 2 ** 26
"""Largest dataWindow (width × height) :func:`read_exr` accepts, checked before the pixels
are read (a 5760 × 5760 mosaic of a θ 5° / φ 1° grid is 2^25)."""

# Attributes the binding derives from the channels or from write_exr's arguments.
_STRUCTURAL = {"channels", "dataWindow", "displayWindow", "compression", "type", "lineOrder",
               "tiles", "chunkCount", "version", "name"}


def _openexr(path):
    try:
        import OpenEXR
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise BRDFSlicesError(f"the OpenEXR package is not available ({error})", path) from None
    return OpenEXR


def is_exr_file(path):
    """True when the file starts with the EXR magic number (no other check)."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == EXR_MAGIC
    except OSError:
        return False


def _check_readable(path):
    if not os.path.exists(path):
        raise BRDFSlicesError("file not found", path)
    if os.path.isdir(path):
        raise BRDFSlicesError("is a folder, not a file", path)
    if not is_exr_file(path):
        raise BRDFSlicesError("not an EXR file (no EXR magic number at the start)", path)


def _window_size(header, path):
    try:
        lo, hi = header["dataWindow"]
        width = int(hi[0]) - int(lo[0]) + 1
        height = int(hi[1]) - int(lo[1]) + 1
    except (KeyError, TypeError, ValueError, IndexError):
        raise BRDFSlicesError("EXR header has no valid dataWindow", path) from None
    if width < 1 or height < 1:
        raise BRDFSlicesError(f"EXR dataWindow is empty ({width} × {height})", path)
    return width, height


def read_exr_header(path):
    """Header dict of part 0 of an EXR file, without reading the pixels.

    Raises
    ------
    BRDFSlicesError
        The file is missing, a folder, not an EXR file, or its header cannot be parsed.
    """
    path = os.fspath(path)
    _check_readable(path)
    OpenEXR = _openexr(path)
    try:
        with OpenEXR.File(path, separate_channels=True, header_only=True) as f:
            return dict(f.header())
    except Exception as error:
        raise BRDFSlicesError(f"cannot read the EXR header ({error})", path) from None


def read_exr(path, max_pixels=MAX_PIXELS):
    """Read part 0 of an EXR file.

    Returns
    -------
    channels : dict
        channel name -> (height, width) float32 array (half channels are widened exactly).
        Row 0 is the top scanline of the dataWindow.
    header : dict
        The header as the binding gives it (custom attributes as str, int, float, list).

    Raises
    ------
    BRDFSlicesError
        Naming the file: missing, not an EXR, unreadable or truncated, deep data, subsampled
        or UINT channels, or a dataWindow above ``max_pixels`` (checked before the pixels
        are read).
    """
    path = os.fspath(path)
    header = read_exr_header(path)
    width, height = _window_size(header, path)
    if width * height > max_pixels:
        raise BRDFSlicesError(
            f"EXR dataWindow of {width} × {height} pixels is larger than the {max_pixels} "
            f"pixels this reader accepts", path)
    if str(header.get("type", "")).split(".")[-1] in ("deepscanline", "deeptile"):
        raise BRDFSlicesError("deep EXR images are not supported", path)
    OpenEXR = _openexr(path)
    try:
        with OpenEXR.File(path, separate_channels=True) as f:
            raw = {name: (c.pixels, c.xSampling, c.ySampling) for name, c in f.channels().items()}
    except Exception as error:
        raise BRDFSlicesError(f"cannot read the EXR pixels, the file is corrupt or truncated ({error})",
                              path) from None
    if not raw:
        raise BRDFSlicesError("cannot read the EXR pixels, the file is corrupt or truncated", path)
    channels = {}
    for name, (pixels, xs, ys) in raw.items():
        if xs != 1 or ys != 1:
            raise BRDFSlicesError(f"EXR channel {name!r} is subsampled ({xs} × {ys}); not supported", path)
        pixels = np.asarray(pixels)
        if pixels.dtype not in (np.float32, np.float16):
            raise BRDFSlicesError(f"EXR channel {name!r} holds {pixels.dtype} pixels, expected float or half",
                                  path)
        if pixels.shape != (height, width):
            raise BRDFSlicesError(
                f"EXR channel {name!r} has shape {pixels.shape}, the dataWindow says {(height, width)}", path)
        channels[name] = np.ascontiguousarray(pixels, dtype=np.float32)
    return channels, header


def _float32_exact(value):
    v = float(value)
    return np.isnan(v) or float(np.float32(v)) == v


def _header_value(name, value, path):
    """The value to hand the binding for a custom attribute, or raise (see module docstring)."""
    def refuse(why):
        raise BRDFSlicesError(f"EXR header attribute {name!r}: {why}", path)

    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        if not -2 ** 31 <= int(value) < 2 ** 31:
            refuse(f"int {value} does not fit a 32-bit EXR int; store it as a string")
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not _float32_exact(value):
            refuse(f"{float(value)!r} is not exact as a 32-bit EXR float; store it as a string")
        return float(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(np.asarray(value).ravel()) if isinstance(value, np.ndarray) else list(value)
        if not items:
            refuse("an empty list cannot be stored (the binding cannot tell its type)")
        if all(isinstance(v, str) for v in items):
            return [str(v) for v in items]
        if all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
               for v in items):
            if not all(_float32_exact(v) for v in items):
                refuse("a number in the list is not exact as a 32-bit float; store it as a string")
            return [float(v) for v in items]
        refuse("lists must hold only strings or only numbers")
    refuse(f"unsupported type {type(value).__name__}")


@contextlib.contextmanager
def atomic_output(path):
    """Context manager yielding a temporary path in the folder of ``path``.

    When the block succeeds the temporary file replaces ``path`` (``os.replace``); when it
    raises, the temporary file is removed and ``path`` is left as it was.  OS errors become
    :class:`BRDFSlicesError` naming ``path``.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the output folder {folder} does not exist", path)
    if os.path.isdir(path):
        raise BRDFSlicesError("is a folder, cannot write a file there", path)
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{secrets.token_hex(6)}.tmp")
    try:
        os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))  # umask applies
    except OSError as error:
        raise BRDFSlicesError(f"cannot create a file in {folder} ({error.strerror})", path) from None
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as error:
        raise BRDFSlicesError(f"cannot write the file ({error.strerror or error})", path) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)


def write_exr(path, channels, header=None, compression="ZIP"):
    """Write a single-part scanline EXR with float32 pixels, atomically.

    Parameters
    ----------
    channels : dict
        name -> (height, width) array; all the same shape; converted to float32 (values that
        overflow float32 are refused rather than turned into inf).
    header : dict, optional
        Custom attributes: str, list of str, int (32-bit), float and lists of floats that
        are exact in float32 (see the module docstring); anything else raises.
    compression : str
        ``"ZIP"`` (default), ``"ZIPS"``, ``"PIZ"``, ``"RLE"`` or ``"NONE"`` (all lossless).
    """
    path = os.fspath(path)
    if not channels:
        raise BRDFSlicesError("no channels to write", path)
    pixels = {}
    shape = None
    for name, data in channels.items():
        data = np.asarray(data)
        if data.ndim != 2 or data.size == 0:
            raise BRDFSlicesError(f"channel {name!r} has shape {data.shape}, expected (height, width)", path)
        if shape is not None and data.shape != shape:
            raise BRDFSlicesError(f"channel {name!r} has shape {data.shape}, the others {shape}", path)
        shape = data.shape
        if data.dtype.kind not in "fiu":
            raise BRDFSlicesError(f"channel {name!r} holds {data.dtype}, expected numbers", path)
        with np.errstate(over="ignore"):
            as32 = np.ascontiguousarray(data, dtype=np.float32)
        if np.any(np.isinf(as32) & ~np.isinf(data)):
            raise BRDFSlicesError(f"channel {name!r} has values beyond the float32 range", path)
        pixels[str(name)] = as32
    OpenEXR = _openexr(path)
    modes = {"ZIP": OpenEXR.ZIP_COMPRESSION, "ZIPS": OpenEXR.ZIPS_COMPRESSION, "PIZ": OpenEXR.PIZ_COMPRESSION,
             "RLE": OpenEXR.RLE_COMPRESSION, "NONE": OpenEXR.NO_COMPRESSION}
    if compression not in modes:
        raise BRDFSlicesError(f"unknown EXR compression {compression!r} (one of {', '.join(modes)})", path)
    attrs = {"compression": modes[compression], "type": OpenEXR.scanlineimage}
    for name, value in (header or {}).items():
        if name in _STRUCTURAL:
            raise BRDFSlicesError(f"EXR header attribute {name!r} is set by the writer, not by the caller", path)
        attrs[str(name)] = _header_value(name, value, path)
    with atomic_output(path) as tmp:
        try:
            OpenEXR.File(attrs, pixels).write(tmp)
        except Exception as error:
            raise BRDFSlicesError(f"cannot write the EXR file ({error})", path) from None
