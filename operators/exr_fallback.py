"""EXR input/output through Blender's image API, for where the OpenEXR package cannot be imported.

The core reads and writes EXR with the OpenEXR package only (``core/exr.py``; ``core`` never
imports bpy).  The extension bundles OpenEXR wheels for its platforms, but when the import
fails anyway (another platform, a broken install) the operators use this module instead of
failing (issue 3):

* writing a lookup texture: ``core.lut.bake_lut`` gives the pixels, Blender writes them as a
  float32 EXR with the image's colour space ``Non-Color`` (a float image saved as anything else
  is written sRGB-encoded, facts §7).  Blender cannot write custom header attributes, so such a
  LUT has no ``brdfSlices.*`` header; the material knows its grid, and ``read_lut`` of that file
  needs OpenEXR.
* reading an EXR (mosaic BRDF, LUT): the header is parsed here (plain Python, the EXR header is
  a simple list of attributes) and the pixels come from Blender, flipped to top-down rows.
  Only R, G, B (and A) channels can be read this way.

:func:`write_lut` and :func:`read_exr` use OpenEXR when it is there, so callers need no branch.
"""

import os
import struct

import numpy as np

from ..core.errors import BRDFSlicesError

EXR_MAGIC = b"\x76\x2f\x31\x01"


def openexr_available():
    try:
        import OpenEXR  # noqa: F401
    except ImportError:
        return False
    return True


def is_exr(path):
    try:
        with open(path, "rb") as f:
            return f.read(4) == EXR_MAGIC
    except OSError:
        return False


def needed(path):
    """True when ``path`` is an EXR file and OpenEXR cannot be imported."""
    return is_exr(path) and not openexr_available()


def read_header(path):
    """The attributes of an EXR file's (first part's) header: strings, string lists, ints,
    floats, channel names (``channels``, a list) and ``dataWindow`` (x0, y0, x1, y1)."""
    with open(path, "rb") as f:
        data = f.read(1 << 20)
    if data[:4] != EXR_MAGIC:
        raise BRDFSlicesError("not an EXR file (no EXR magic number at the start)", path)
    pos, header = 8, {}
    try:
        while data[pos] != 0:
            end = data.index(b"\0", pos)
            name = data[pos:end].decode("latin-1")
            tend = data.index(b"\0", end + 1)
            kind = data[end + 1:tend].decode("latin-1")
            (size,) = struct.unpack_from("<i", data, tend + 1)
            value = data[tend + 5:tend + 5 + size]
            pos = tend + 5 + size
            if kind == "string":
                header[name] = value.decode("utf-8", "replace")
            elif kind == "stringvector":
                items, k = [], 0
                while k < len(value):
                    (n,) = struct.unpack_from("<i", value, k)
                    items.append(value[k + 4:k + 4 + n].decode("utf-8", "replace"))
                    k += 4 + n
                header[name] = items
            elif kind == "int":
                header[name] = struct.unpack("<i", value)[0]
            elif kind == "float":
                header[name] = struct.unpack("<f", value)[0]
            elif kind == "box2i":
                header[name] = struct.unpack("<4i", value)
            elif kind == "chlist":
                names, k = [], 0
                while value[k] != 0:
                    e = value.index(b"\0", k)
                    names.append(value[k:e].decode("latin-1"))
                    k = e + 1 + 16
                header[name] = names
    except (IndexError, ValueError, struct.error):
        raise BRDFSlicesError("EXR header is damaged", path) from None
    return header


def read_exr(path):
    """``(channels, header)`` like ``core.exr.read_exr``: name -> (H, W) float32, rows top-down."""
    if openexr_available():
        from ..core import exr
        return exr.read_exr(path)
    import bpy
    header = read_header(path)
    names = header.get("channels", [])
    unsupported = [n for n in names if n not in ("R", "G", "B", "A")]
    if unsupported:
        raise BRDFSlicesError(f"channels {unsupported} can only be read with the OpenEXR package, "
                              "which is not available", path)
    image = bpy.data.images.load(path, check_existing=False)
    try:
        image.colorspace_settings.name = 'Non-Color'
        width, height = image.size
        pixels = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    pixels = pixels.reshape(height, width, 4)[::-1]
    channels = {n: np.ascontiguousarray(pixels[:, :, "RGBA".index(n)]) for n in names}
    return channels, {k: v for k, v in header.items() if k not in ("channels",)}


def read_any(path):
    """Read an EXR file (LUT or mosaic BRDF) without the OpenEXR package."""
    from ..core import lut, utia
    from ..core.brdf import TabulatedBRDF
    header = read_header(path)
    if str(header.get("brdfSlices.format", "")).startswith("brdf-slices-measurement"):
        raise BRDFSlicesError("slice-measurement EXR files need the OpenEXR package, which is not available "
                              "(its phi_v channel cannot be read through Blender); use the CSV form", path)
    channels, header = read_exr(path)
    if header.get("brdfSlices.layout") == lut.LAYOUT:
        pixels = np.stack([channels[c] for c in "RGB"], axis=-1)
        return lut.lut_from_pixels(pixels, {k: str(v) for k, v in header.items()}, path)
    names = header.get(utia.A_CHANNELS, ["R", "G", "B"])
    names = names.split(",") if isinstance(names, str) else list(names)
    missing = [n for n in names if n not in channels]
    if missing:
        raise BRDFSlicesError(f"mosaic lacks channel(s) {', '.join(missing)}", path)
    height, width = channels[names[0]].shape
    grid = utia.mosaic_grid(header, width, height, path)
    matrix = np.stack([channels[n] for n in names], axis=-1)
    orientation = header.get(utia.A_ORIENTATION, utia.ALTA_FLIPPED)
    if orientation == utia.ALTA_FLIPPED:
        matrix = matrix[::-1]
    values = np.ascontiguousarray(matrix).reshape(grid.shape + (len(names),))
    return TabulatedBRDF(grid, values, tuple(names), name=str(header.get(utia.A_NAME, "")) or
                         os.path.splitext(os.path.basename(path))[0], units=str(header.get(utia.A_UNITS, "as stored")),
                         metadata={"source": path, "format": "utia-mosaic", "orientation": orientation,
                                   "reader": "blender-image-fallback"})


def write_lut(path, brdf, use_openexr=None):
    """Write the lookup texture of ``brdf`` to ``path`` atomically (``core.lut`` layout).

    With OpenEXR: ``core.lut.write_lut`` (header included).  Without: Blender's image API,
    float32 EXR, Non-Color, no header (module docstring)."""
    from ..core import lut
    if use_openexr is None:
        use_openexr = openexr_available()
    if use_openexr:
        return lut.write_lut(path, brdf)
    import bpy
    pixels, _header = lut.bake_lut(brdf)
    height, width = pixels.shape[:2]
    rgba = np.ones((height, width, 4), dtype=np.float32)
    rgba[..., :3] = pixels[::-1]  # Blender's rows run bottom-up
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp.exr")
    image = bpy.data.images.new("brdf_slices_lut_tmp", width, height, alpha=False, float_buffer=True)
    try:
        image.colorspace_settings.name = 'Non-Color'
        image.pixels.foreach_set(rgba.ravel())
        image.filepath_raw = tmp
        image.file_format = 'OPEN_EXR'
        image.use_half_precision = False if hasattr(image, "use_half_precision") else None
        image.save()
        os.replace(tmp, path)
    except Exception as error:
        if os.path.exists(tmp):
            os.remove(tmp)
        if isinstance(error, BRDFSlicesError):
            raise
        raise BRDFSlicesError(f"could not write the lookup texture through Blender: {error}", path) from None
    finally:
        bpy.data.images.remove(image)
    return path
