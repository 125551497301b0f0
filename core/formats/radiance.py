"""Radiance RGBE ``.hdr`` images (the environment maps of ../shared/envmaps and most light probes)."""

import os

import numpy as np

from ..errors import BRDFSlicesError

__all__ = ["read_hdr"]


def read_hdr(path):
    """Read a Radiance RGBE ``.hdr`` file -> float32 (H, W, 3), rows top-down.

    Supports the ``-Y H +X W`` orientation, flat and new-style run-length encoded scanlines;
    values are mantissa·2^(e−136) like Blender 5.0 (facts §7); the EXPOSURE line is ignored,
    as Blender does.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as error:
        raise BRDFSlicesError(f"cannot read the file ({error.strerror})", path) from None
    if not (data.startswith(b"#?RADIANCE") or data.startswith(b"#?RGBE")):
        raise BRDFSlicesError("not a Radiance HDR file (no #?RADIANCE signature)", path)
    pos, fmt = 0, None
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise BRDFSlicesError("truncated Radiance header", path)
        line = data[pos:end].strip()
        pos = end + 1
        if not line:
            break
        if line.startswith(b"FORMAT="):
            fmt = line[7:].decode("ascii", "replace")
    if fmt not in (None, "32-bit_rle_rgbe"):
        raise BRDFSlicesError(f"unsupported Radiance pixel format {fmt!r} (only 32-bit_rle_rgbe)", path)
    end = data.find(b"\n", pos)
    parts = data[pos:end].split()
    if len(parts) != 4 or parts[0] != b"-Y" or parts[2] != b"+X":
        raise BRDFSlicesError(f"unsupported Radiance resolution line {data[pos:end]!r} (only -Y H +X W)", path)
    try:
        height, width = int(parts[1]), int(parts[3])
    except ValueError:
        raise BRDFSlicesError(f"bad Radiance resolution line {data[pos:end]!r}", path) from None
    if height < 1 or width < 1 or height * width > 2 ** 26:
        raise BRDFSlicesError(f"implausible Radiance image size {width} × {height}", path)
    buf = np.frombuffer(data, dtype=np.uint8, offset=end + 1)
    rgbe = np.empty((height, width, 4), dtype=np.uint8)
    p = 0
    try:
        for y in range(height):
            if 8 <= width < 32768 and buf[p] == 2 and buf[p + 1] == 2 and (int(buf[p + 2]) << 8 | int(buf[p + 3])) == width:
                p += 4
                for c in range(4):
                    x = 0
                    row = rgbe[y, :, c]
                    while x < width:
                        count = int(buf[p])
                        if count > 128:
                            count -= 128
                            if x + count > width:
                                raise ValueError("run overflows the scanline")
                            row[x:x + count] = buf[p + 1]
                            p += 2
                        else:
                            if count == 0 or x + count > width:
                                raise ValueError("bad run length")
                            row[x:x + count] = buf[p + 1:p + 1 + count]
                            p += 1 + count
                        x += count
            else:  # flat scanline (old-style run lengths are not supported)
                rgbe[y] = buf[p:p + 4 * width].reshape(width, 4)
                p += 4 * width
    except (IndexError, ValueError) as error:
        raise BRDFSlicesError(f"corrupt or truncated Radiance pixel data at scanline {y} ({error})", path) from None
    e = rgbe[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0).astype(np.float32)
    return rgbe[..., :3].astype(np.float32) * scale[..., None]
