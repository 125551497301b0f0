"""File names made from untrusted text (material names, ``brdfSlices.name`` headers, .blend data).

Issue 7: a name read from a data file never becomes a path.  :func:`safe_filename` turns it into
one plain file name component that stays inside whatever folder it is joined to.
"""

import re
import unicodedata

__all__ = ["safe_filename", "MAX_NAME_BYTES"]

MAX_NAME_BYTES = 100
"""Longest result in UTF-8 bytes (file systems allow 255; room is left for suffixes and extensions)."""

# Device names Windows reserves whatever the extension ("CON.txt" is the console too).
_WINDOWS_RESERVED = {"CON", "PRN", "AUX", "NUL", "CONIN$", "CONOUT$",
                     *(f"COM{i}" for i in "123456789¹²³"), *(f"LPT{i}" for i in "123456789¹²³")}
# Characters no common file system accepts or that change a path's meaning.
_FORBIDDEN = re.compile(r'[<>:"/\\|?*]')


def _clean(name):
    name = unicodedata.normalize("NFC", str(name))
    name = re.sub(r"\s+", " ", name)            # tabs, line breaks, ... -> one space
    # Control, format (bidi overrides, zero-width), surrogate, private-use and unassigned characters.
    name = "".join("_" if unicodedata.category(c)[0] == "C" else c for c in name)
    name = _FORBIDDEN.sub("_", name)
    name = re.sub(r"\.{2,}", ".", name)         # no ".." anywhere
    name = re.sub(r"_{2,}", "_", name)
    return name.strip(" ._")                    # no hidden files; Windows drops trailing dots, spaces


def _truncate(name, limit):
    encoded = name.encode("utf-8")
    if len(encoded) <= limit:
        return name
    return encoded[:limit].decode("utf-8", "ignore").rstrip(" ._")


def _reserved(name):
    stem = name.split(".")[0].strip().upper()
    return stem in _WINDOWS_RESERVED


def safe_filename(name, fallback="brdf"):
    """One safe file name component made from untrusted ``name`` (no extension added).

    The result has no path separators, no ``..``, no control or invisible characters, no
    characters Windows forbids (``<>:"/\\|?*``), does not start or end with a dot, space or ``_``,
    is at most :data:`MAX_NAME_BYTES` bytes of UTF-8, and is not a Windows device name
    (``CON``, ``nul.txt``, ``COM1``, ...: those get a ``_`` prefix).  Other unicode letters are
    kept (NFC-normalised).  When nothing usable is left, ``fallback`` (cleaned the same way,
    or ``"brdf"``) is returned.

    >>> safe_filename("../../etc/passwd", "material")
    'etc_passwd'
    """
    for candidate in (name, fallback, "brdf"):
        if candidate is None:
            continue
        cleaned = _truncate(_clean(candidate), MAX_NAME_BYTES)
        if cleaned:
            if _reserved(cleaned):
                cleaned = _truncate("_" + cleaned, MAX_NAME_BYTES)
            return cleaned
    return "brdf"
