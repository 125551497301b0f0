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

Backends: the ``OpenEXR`` package when it can be imported, otherwise a small numpy/zlib codec
(bottom of this module) for single-part scanline files with NONE/RLE/ZIPS/ZIP compression,
which keeps every header attribute the project uses.  That is the fallback of issue 3 for a
Blender without the OpenEXR wheel; it is tested against the package in both directions.
(Blender's own image API was not used for it: it drops the header attributes the project's
formats depend on.)  ``FORCE_BACKEND`` selects one explicitly.
"""

import contextlib
import os
import secrets
import sys
import tempfile
import threading
import zlib

import numpy as np

from ..errors import BRDFSlicesError, existing_file

__all__ = ["read_exr", "read_exr_header", "write_exr", "atomic_output", "is_exr_file", "backend",
           "FORCE_BACKEND", "MAX_PIXELS", "EXR_MAGIC", "OpaqueAttribute", "MAX_EXPANSION"]

EXR_MAGIC = b"\x76\x2f\x31\x01"
MAX_PIXELS = 2 ** 26
"""Largest dataWindow (width × height) :func:`read_exr` accepts, checked before the pixels
are read (a 5760 × 5760 mosaic of a θ 5° / φ 1° grid is 2^25)."""

MAX_EXPANSION = {"NONE": 1, "RLE": 64, "ZIPS": 1100, "ZIP": 1100}
"""Most pixel bytes one file byte can decode to per compression (RLE: a 2-byte run gives 128
bytes; zlib's limit is about 1032); other methods get :data:`OTHER_EXPANSION`.  A dataWindow
claiming more pixels than the file can hold is refused before any pixel buffer is allocated
(issue 7: a header claiming a billion samples)."""
OTHER_EXPANSION = 4096


class OpaqueAttribute:
    """A header attribute of a type the project does not use, kept uninterpreted (never decoded)."""

    def __init__(self, type_name):
        self.type_name = str(type_name)

    def __repr__(self):
        return f"<EXR attribute of type {self.type_name!r}>"

    def __eq__(self, other):
        return isinstance(other, OpaqueAttribute) and other.type_name == self.type_name

    __hash__ = None


_COMPRESSIONS = {"ZIP": "ZIP_COMPRESSION", "ZIPS": "ZIPS_COMPRESSION", "PIZ": "PIZ_COMPRESSION",
                 "RLE": "RLE_COMPRESSION", "NONE": "NO_COMPRESSION"}

# Attributes the binding derives from the channels or from write_exr's arguments.
_STRUCTURAL = {"channels", "dataWindow", "displayWindow", "compression", "type", "lineOrder",
               "tiles", "chunkCount", "version", "name"}


FORCE_BACKEND = None
"""``None`` (OpenEXR when importable, else the numpy codec), ``"openexr"`` or ``"numpy"``."""


def _openexr(path=None):
    """The OpenEXR module, or None when the numpy codec is to be used."""
    if FORCE_BACKEND == "numpy":
        return None
    try:
        import OpenEXR
    except ImportError as error:
        if FORCE_BACKEND == "openexr":
            raise BRDFSlicesError(f"the OpenEXR package is not available ({error})", path) from None
        return None
    return OpenEXR


def backend():
    """``"openexr"`` or ``"numpy"``: what :func:`read_exr` and :func:`write_exr` use now."""
    return "numpy" if _openexr() is None else "openexr"


def is_exr_file(path):
    """True when the file starts with the EXR magic number (no other check)."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == EXR_MAGIC
    except OSError:
        return False


def _check_readable(path):
    existing_file(path)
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
    if OpenEXR is None:
        return _np_read(path, header_only=True)[1]
    said = []
    try:
        with _library_messages(said), OpenEXR.File(path, separate_channels=True, header_only=True) as f:
            header = dict(f.header())
    except Exception as error:
        raise BRDFSlicesError(f"cannot read the EXR header, the file is corrupt or truncated "
                              f"({_detail(said, error, path)})", path) from None
    return {name: _plain(value, OpenEXR) for name, value in header.items()}


@contextlib.contextmanager
def _library_messages(said, fds=(1, 2)):
    """Collect into ``said`` what the OpenEXR library prints on file descriptors 2 and 1 (in that
    order: the innermost is collected first) while the block runs: on a corrupt file it printed a
    line on each before the project's one error; they become that error's detail.  After a read
    without error they are printed as they came.  The descriptors are the whole process's: only the
    main thread collects (two threads swapping them could leave both pointing at a deleted file);
    elsewhere the library prints as it would."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with contextlib.ExitStack() as stack:
        for fd in fds:
            stack.enter_context(_collect_fd(fd, said))
        yield


@contextlib.contextmanager
def _collect_fd(fd, said):
    stream = {1: sys.stdout, 2: sys.stderr}[fd]
    try:
        stream.flush()
        saved = os.dup(fd)
    except (AttributeError, OSError, ValueError):  # no usable descriptor (some GUI processes)
        yield
        return
    failed = True
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), fd)
            try:
                yield
                failed = False
            finally:
                os.dup2(saved, fd)
                sink.seek(0)
                text = sink.read().decode("utf-8", "replace")
                said.extend(line.strip() for line in text.splitlines() if line.strip())
                if text and not failed:
                    stream.write(text)
    finally:
        os.close(saved)


def _detail(said, error, path):
    """The library's first message without its file-name prefix, else the exception's text."""
    for line in said:
        for prefix in (f"{path}: ", f"{os.path.basename(path)}: "):
            line = line.removeprefix(prefix)
        return line
    return str(error)


def _plain(value, OpenEXR):
    """Header values of unknown attribute types (the binding's OpaqueAttribute, whose repr may
    fail on corrupt type names) become :class:`OpaqueAttribute`."""
    if isinstance(value, OpenEXR.OpaqueAttribute):
        try:
            name = bytes(str(value.typeName), "utf-8", "replace").decode("ascii", "replace")
        except Exception:  # noqa: BLE001 - the type name itself is corrupt
            name = "?"
        return OpaqueAttribute(name)
    return value


def _compression_name(header):
    """``"ZIP"``, ``"NONE"``, ... from either backend's compression value."""
    value = header.get("compression")
    name = str(getattr(value, "name", value)).removesuffix("_COMPRESSION")
    return "NONE" if name == "NO" else name


def _channel_count(header):
    channels = header.get("channels")
    return len(channels) if isinstance(channels, (list, tuple)) else 1


def _check_plausible(header, width, height, path, max_pixels):
    """Refuse a dataWindow the reader will not allocate: above ``max_pixels``, or more pixel
    bytes than the file could decode to (:data:`MAX_EXPANSION`)."""
    if width * height > max_pixels:
        raise BRDFSlicesError(
            f"EXR dataWindow of {width} × {height} pixels is larger than the {max_pixels} "
            f"pixels this reader accepts", path)
    claimed = width * height * 4 * max(_channel_count(header), 1)
    size = os.path.getsize(path)
    factor = MAX_EXPANSION.get(_compression_name(header), OTHER_EXPANSION)
    if claimed > size * factor + 65536:
        raise BRDFSlicesError(
            f"EXR dataWindow of {width} × {height} pixels cannot be held by a file of {size} bytes "
            f"({_compression_name(header)} compression): the header is corrupt", path)


def read_exr(path, max_pixels=MAX_PIXELS):
    """Read part 0 of an EXR file.

    Returns
    -------
    channels : dict
        channel name -> (height, width) float32 array (half channels are widened exactly).
        Row 0 is the top scanline of the dataWindow.
    header : dict
        Custom attributes as str, list of str, int, float, list of float; attributes of other
        types as :class:`OpaqueAttribute`.  Standard ones as the
        backend gives them (``dataWindow`` is ``(array([xmin, ymin]), array([xmax, ymax]))``
        with both; ``compression`` an enum with OpenEXR, a name like ``"ZIP"`` with numpy).

    Raises
    ------
    BRDFSlicesError
        Naming the file: missing, not an EXR, unreadable or truncated, deep data, subsampled
        or UINT channels, or a dataWindow above ``max_pixels`` or above what the file's bytes
        can decode to (:data:`MAX_EXPANSION`; both checked before any pixel buffer exists).
    """
    path = os.fspath(path)
    header = read_exr_header(path)
    width, height = _window_size(header, path)
    _check_plausible(header, width, height, path, max_pixels)
    if str(header.get("type", "")).split(".")[-1] in ("deepscanline", "deeptile"):
        raise BRDFSlicesError("deep EXR images are not supported", path)
    OpenEXR = _openexr(path)
    if OpenEXR is None:
        raw = {name: (pixels, 1, 1) for name, pixels in _np_read(path)[0].items()}
    else:
        said = []
        try:
            with _library_messages(said), OpenEXR.File(path, separate_channels=True) as f:
                raw = {name: (c.pixels, c.xSampling, c.ySampling) for name, c in f.channels().items()}
        except Exception as error:
            raise BRDFSlicesError(f"cannot read the EXR pixels, the file is corrupt or truncated "
                                  f"({_detail(said, error, path)})", path) from None
        if not raw:
            raise BRDFSlicesError(f"cannot read the EXR pixels, the file is corrupt or truncated "
                                  f"({_detail(said, 'no channel could be read', path)})", path)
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
        ``"ZIP"`` (default), ``"ZIPS"``, ``"PIZ"``, ``"RLE"`` or ``"NONE"`` (all lossless; the
        numpy codec writes ``"NONE"`` as asked and everything else as ZIP).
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
    if compression not in _COMPRESSIONS:
        raise BRDFSlicesError(f"unknown EXR compression {compression!r} (one of {', '.join(_COMPRESSIONS)})", path)
    attrs = {}
    for name, value in (header or {}).items():
        if name in _STRUCTURAL:
            raise BRDFSlicesError(f"EXR header attribute {name!r} is set by the writer, not by the caller", path)
        attrs[str(name)] = _header_value(name, value, path)
    OpenEXR = _openexr(path)
    if OpenEXR is None:
        if compression not in ("ZIP", "NONE"):
            compression = "ZIP"  # the numpy codec writes ZIP or nothing; both lossless
        data = _np_encode(pixels, attrs, compression)
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as f:
                f.write(data)
        return
    attrs["compression"] = getattr(OpenEXR, _COMPRESSIONS[compression])
    attrs["type"] = OpenEXR.scanlineimage
    with atomic_output(path) as tmp:
        try:
            OpenEXR.File(attrs, pixels).write(tmp)
        except Exception as error:
            raise BRDFSlicesError(f"cannot write the EXR file ({error})", path) from None


# --------------------------------------------------------------------------- numpy codec
#
# The fallback where the OpenEXR package cannot be imported (issue 3: Blender builds without
# the wheel).  It covers what the project writes and most simple files: single-part scanline
# images, HALF / FLOAT / UINT channels without subsampling, NONE / RLE / ZIPS / ZIP compression,
# and keeps every header attribute of the types below.  Anything else (tiled, multi-part, deep,
# PIZ, DWA, ...) is refused with an error asking for the OpenEXR package.  Spec: "OpenEXR file
# layout" and "OpenEXR compression" (openexr.com); the ZIP predictor and byte interleaving
# follow ImfZip.cpp.

_NP_COMPRESSION = {0: "NONE", 1: "RLE", 2: "ZIPS", 3: "ZIP", 4: "PIZ", 5: "PXR24", 6: "B44", 7: "B44A",
                   8: "DWAA", 9: "DWAB"}
_NP_LINES = {"NONE": 1, "RLE": 1, "ZIPS": 1, "ZIP": 16}
_NP_PIXEL = {0: "<u4", 1: "<f2", 2: "<f4"}
_NP_ZLIB_LEVEL = 4  # OpenEXR's default


class _Reader:
    def __init__(self, data, path):
        self.data, self.pos, self.path = data, 0, path

    def take(self, n):
        if n < 0 or self.pos + n > len(self.data):
            raise BRDFSlicesError("the EXR file is truncated or corrupt (data runs past the end of the file)",
                                  self.path)
        chunk = self.data[self.pos:self.pos + n]
        self.pos += n
        return chunk

    def cstring(self):
        end = self.data.find(b"\0", self.pos)
        if end < 0 or end - self.pos > 255:
            raise BRDFSlicesError("the EXR header is corrupt (unterminated name)", self.path)
        text = self.data[self.pos:end].decode("utf-8", "replace")
        self.pos = end + 1
        return text

    def i32(self, n=1):
        return np.frombuffer(self.take(4 * n), "<i4")


def _np_attribute(kind, raw, path):
    """Python value of one header attribute (types the binding also returns)."""
    if kind == "string":
        return raw.decode("utf-8", "replace")
    if kind == "stringvector":
        out, r = [], _Reader(raw, path)
        while r.pos < len(raw):
            out.append(r.take(int(r.i32()[0])).decode("utf-8", "replace"))
        return out
    if kind in ("int", "compression", "lineOrder"):
        value = int(np.frombuffer(raw, "<i4" if kind == "int" else "u1")[0])
        return _NP_COMPRESSION.get(value, value) if kind == "compression" else value
    if kind == "float":
        return float(np.frombuffer(raw, "<f4")[0])
    if kind == "double":
        return float(np.frombuffer(raw, "<f8")[0])
    if kind == "floatvector":
        return [float(v) for v in np.frombuffer(raw, "<f4")]
    if kind == "box2i":
        v = np.frombuffer(raw, "<i4")
        return (v[:2].copy(), v[2:4].copy())
    if kind in ("v2i", "v3i"):
        return np.frombuffer(raw, "<i4").copy()
    if kind in ("v2f", "v3f", "box2f"):
        return np.frombuffer(raw, "<f4").copy()
    if kind in ("v2d", "v3d"):
        return np.frombuffer(raw, "<f8").copy()
    return OpaqueAttribute(kind)  # other types: kept, not interpreted


def _np_channels(raw, path):
    r, out = _Reader(raw, path), []
    while True:
        name = r.cstring()
        if not name:
            return out
        pixel_type = int(r.i32()[0])
        r.take(4)  # pLinear + reserved
        xs, ys = (int(v) for v in r.i32(2))
        if pixel_type not in _NP_PIXEL:
            raise BRDFSlicesError(f"EXR channel {name!r} has an unknown pixel type {pixel_type}", path)
        if xs != 1 or ys != 1:
            raise BRDFSlicesError(f"EXR channel {name!r} is subsampled ({xs} × {ys}); not supported", path)
        out.append((name, _NP_PIXEL[pixel_type]))


def _np_unpredict(data):
    """Undo the ZIP/RLE predictor and byte interleaving (ImfZip.cpp)."""
    d = np.frombuffer(data, np.uint8).astype(np.int64)
    if d.size == 0:
        return b""
    d[1:] -= 128
    t = (np.cumsum(d) & 0xFF).astype(np.uint8)
    out = np.empty_like(t)
    half = (t.size + 1) // 2
    out[0::2], out[1::2] = t[:half], t[half:]
    return out.tobytes()


def _np_predict(raw):
    """Byte interleaving and predictor applied before ZIP compression (ImfZip.cpp)."""
    b = np.frombuffer(raw, np.uint8)
    t = np.concatenate([b[0::2], b[1::2]]).astype(np.int64)
    d = t.copy()
    d[1:] = (t[1:] - t[:-1] + 128) & 0xFF
    return d.astype(np.uint8).tobytes()


def _np_unrle(data, expected, path):
    src, out, i = np.frombuffer(data, np.int8), bytearray(), 0
    while i < src.size:
        count = int(src[i])
        if count < 0:
            out += data[i + 1:i + 1 - count]
            i += 1 - count
        else:
            if i + 1 >= src.size:
                break
            out += data[i + 1:i + 2] * (count + 1)
            i += 2
        if len(out) > expected:
            break
    if len(out) != expected:
        raise BRDFSlicesError("the EXR file is corrupt (an RLE block has the wrong size)", path)
    return _np_unpredict(bytes(out))


def _np_read(path, header_only=False):
    """(channels, header) of a simple EXR file with the numpy codec (see above)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as error:
        raise BRDFSlicesError(f"cannot read the file ({error.strerror})", path) from None
    r = _Reader(data, path)
    if r.take(4) != EXR_MAGIC:
        raise BRDFSlicesError("not an EXR file (no EXR magic number at the start)", path)
    version = int(r.i32()[0])
    if version & 0xFF != 2 or version & (0x200 | 0x800 | 0x1000):
        raise BRDFSlicesError("tiled, deep or multi-part EXR files need the OpenEXR package", path)
    header, types = {}, {}
    while True:
        name = r.cstring()
        if not name:
            break
        kind = r.cstring()
        size = int(r.i32()[0])
        raw = r.take(size)
        types[name] = kind
        try:
            header[name] = _np_channels(raw, path) if kind == "chlist" else _np_attribute(kind, raw, path)
        except (ValueError, IndexError):
            raise BRDFSlicesError(f"the EXR header attribute {name!r} ({kind}) is corrupt", path) from None
    for key, kind in (("channels", "chlist"), ("compression", "compression"), ("dataWindow", "box2i")):
        if types.get(key) != kind:
            raise BRDFSlicesError(f"the EXR header lacks the required attribute {key!r} ({kind})", path)
    layout = header["channels"]
    header["channels"] = [name for name, _ in layout]
    if header_only:
        return {}, header
    compression = header["compression"]
    if compression not in _NP_LINES:
        raise BRDFSlicesError(f"{compression} compressed EXR files need the OpenEXR package", path)
    width, height = _window_size(header, path)
    y0 = int(header["dataWindow"][0][1])
    lines = _NP_LINES[compression]
    n_chunks = -(-height // lines)
    offsets = np.frombuffer(r.take(8 * n_chunks), "<u8")
    dtypes = [np.dtype(t) for _, t in layout]
    row_bytes = width * sum(t.itemsize for t in dtypes)
    image = np.empty((height, row_bytes), np.uint8)
    for offset in offsets:
        chunk = _Reader(data, path)
        chunk.pos = int(offset)
        y, size = (int(v) for v in chunk.i32(2))
        first = y - y0
        if not 0 <= first < height or first % lines:
            raise BRDFSlicesError(f"the EXR file is corrupt (chunk for scanline {y})", path)
        n = min(lines, height - first)
        expected = n * row_bytes
        block = chunk.take(size)
        if size == expected:
            raw = block
        elif compression in ("ZIP", "ZIPS"):
            try:
                raw = _np_unpredict(zlib.decompress(block))
            except zlib.error:
                raise BRDFSlicesError(f"the EXR file is corrupt (chunk for scanline {y})", path) from None
        elif compression == "RLE":
            raw = _np_unrle(block, expected, path)
        else:
            raise BRDFSlicesError(f"the EXR file is corrupt (chunk for scanline {y})", path)
        if len(raw) != expected:
            raise BRDFSlicesError(f"the EXR file is corrupt (chunk for scanline {y} has the wrong size)", path)
        image[first:first + n] = np.frombuffer(raw, np.uint8).reshape(n, row_bytes)
    channels, start = {}, 0
    for (name, _), dtype in zip(layout, dtypes):
        stop = start + width * dtype.itemsize
        channels[name] = np.ascontiguousarray(image[:, start:stop]).view(dtype).reshape(height, width)
        start = stop
    return channels, header


def _np_attr_bytes(name, value):
    def attr(kind, payload):
        return name.encode() + b"\0" + kind.encode() + b"\0" + np.int32(len(payload)).tobytes() + payload

    if isinstance(value, str):
        return attr("string", value.encode("utf-8"))
    if isinstance(value, int):
        return attr("int", np.int32(value).tobytes())
    if isinstance(value, float):
        return attr("float", np.float32(value).tobytes())
    if value and isinstance(value[0], str):
        encoded = [v.encode("utf-8") for v in value]
        return attr("stringvector", b"".join(np.int32(len(v)).tobytes() + v for v in encoded))
    return attr("floatvector", np.asarray(value, "<f4").tobytes())


def _np_encode(pixels, attrs, compression):
    """Bytes of a single-part scanline EXR (FLOAT channels; ZIP or NONE compression)."""
    names = sorted(pixels, key=lambda n: n.encode())
    height, width = pixels[names[0]].shape
    box = np.array([0, 0, width - 1, height - 1], "<i4").tobytes()
    chlist = b"".join(n.encode() + b"\0" + np.int32(2).tobytes() + b"\0\0\0\0" + np.int32([1, 1]).tobytes()
                      for n in names) + b"\0"
    code = {"NONE": 0, "ZIP": 3}[compression]
    standard = {
        "channels": ("chlist", chlist), "compression": ("compression", bytes([code])),
        "dataWindow": ("box2i", box), "displayWindow": ("box2i", box), "lineOrder": ("lineOrder", b"\0"),
        "pixelAspectRatio": ("float", np.float32(1).tobytes()),
        "screenWindowCenter": ("v2f", np.zeros(2, "<f4").tobytes()),
        "screenWindowWidth": ("float", np.float32(1).tobytes()),
    }
    parts = {n: n.encode() + b"\0" + k.encode() + b"\0" + np.int32(len(p)).tobytes() + p
             for n, (k, p) in standard.items()}
    parts.update({n: _np_attr_bytes(n, v) for n, v in attrs.items()})
    long_names = any(len(n.encode()) > 31 for n in parts)
    head = EXR_MAGIC + np.int32(2 | (0x400 if long_names else 0)).tobytes()
    head += b"".join(parts[n] for n in sorted(parts)) + b"\0"
    rows = np.concatenate([pixels[n].astype("<f4").view(np.uint8) for n in names], axis=1)  # (H, W·4·C)
    lines = _NP_LINES[compression]
    chunks = []
    for first in range(0, height, lines):
        raw = rows[first:first + lines].tobytes()
        if compression == "ZIP":
            packed = zlib.compress(_np_predict(raw), _NP_ZLIB_LEVEL)
            raw = packed if len(packed) < len(raw) else raw
        chunks.append(np.int32([first, len(raw)]).tobytes() + raw)
    start = len(head) + 8 * len(chunks)
    offsets = start + np.cumsum([0] + [len(c) for c in chunks[:-1]])
    return head + offsets.astype("<u8").tobytes() + b"".join(chunks)
