"""Slice-measurement files: the project's EXR format and a plain CSV import.

The formats are specified in docs/measurement-format.md.  In short:

- EXR ``brdf-slices-measurement/1``: one row per slice (in the measurement's order), one
  column per sample (sorted by φv, padded with NaN up to the longest slice); one float32
  channel per value channel plus ``phi_v`` (the view azimuth of the sample, degrees).
  Header attributes (all ``brdfSlices.*``) carry α, β, the reconstruction grid, the channel
  names, units, name, per row ``"KIND THETA_I THETA_V COUNT"`` and, when slices of further
  families are present, ``"NAME TYPE OFFSET"`` per family.  Numbers that must be exact are
  decimal strings (exact for float64); pixel data are float32.
- CSV: ``kind,theta_i,theta_v,phi_v,<channels...>`` rows with ``# key = value`` comments
  (``# family.NAME = TYPE OFFSET`` defines a further slice family).

Non-finite measured values are errors naming the slice and the sample (``on_nan="drop"``
drops those samples with a warning instead); negative values are kept and reported with
:class:`BRDFSlicesWarning`.
"""

import csv
import io
import json
import os
import warnings

import numpy as np

from ..brdf import Grid, UTIA_GRID
from ..errors import BRDFSlicesError, BRDFSlicesWarning, existing_file
from ..measurement import KINDS, Slice, SliceFamily, SliceMeasurement
from .exr import _window_size, atomic_output, read_exr, read_exr_header, write_exr
from .header import (A_CHANNELS, A_FORMAT, A_NAME, A_PHI_STEP, A_THETA, A_UNITS, check_grid_size, format_numbers,
                     header_strings, header_text, parse_numbers, project_format, stem)

__all__ = ["read_measurement", "write_measurement", "read_measurement_csv", "write_measurement_csv",
           "MEASUREMENT_FORMAT", "MEASUREMENT_VERSION", "PHI_CHANNEL", "is_measurement_header"]

MEASUREMENT_FORMAT = "brdf-slices-measurement"
MEASUREMENT_VERSION = 1
PHI_CHANNEL = "phi_v"
A_ALPHA = "brdfSlices.alpha"
A_BETA = "brdfSlices.beta"
A_SLICES = "brdfSlices.slices"
A_METADATA = "brdfSlices.metadata"
A_FAMILIES = "brdfSlices.families"
REQUIRED = (A_ALPHA, A_BETA, A_THETA, A_PHI_STEP, A_CHANNELS, A_SLICES)
ON_NAN = ("error", "drop")
MAX_CSV_BYTES = 256 * 2 ** 20
"""Largest CSV accepted (a full UTIA table is about 10 MB of CSV); parsed numbers take ~20×
the text's size in memory, so larger files are refused before they are read."""


def is_measurement_header(header):
    """True when an EXR header names this format (any version)."""
    return str(header.get(A_FORMAT, "")).partition("/")[0] == MEASUREMENT_FORMAT


def _label(kind, theta_i, theta_v):
    return f"{kind} slice (θi {theta_i:g}°, θv {theta_v:g}°)"


def _grid_from(theta, phi_step, path, where=""):
    theta = np.asarray(theta, dtype=np.float64)
    step = float(phi_step)
    if not (np.isfinite(step) and 0 < step <= 360):
        raise BRDFSlicesError(f"{where}phi step {step!r}° is not in (0°, 360°]", path)
    check_grid_size(theta.size, step, path, where)
    n_phi = int(round(360.0 / step))
    if abs(n_phi * step - 360.0) > 1e-9 * 360:
        raise BRDFSlicesError(f"{where}phi step {step!r}° does not divide 360°", path)
    try:
        return Grid(theta, np.arange(n_phi) * (360.0 / n_phi))
    except BRDFSlicesError as error:
        raise BRDFSlicesError(f"{where}{error.problem}", path) from None


def _check_values(label, phi, values, path, on_nan, where=lambda k: f"sample {k}"):
    """Keep finite samples; non-finite values raise (or are dropped with on_nan='drop')."""
    bad = ~np.all(np.isfinite(values), axis=1)
    if not bad.any():
        return phi, values, 0
    if on_nan == "error":
        k = int(np.argmax(bad))
        raise BRDFSlicesError(
            f"{label}, {where(k)} (φv {phi[k]:g}°) has a non-finite value {values[k].tolist()} "
            f"(a dead pixel?); fix or remove that sample (from Python, on_nan='drop' drops such samples)", path)
    return phi[~bad], values[~bad], int(bad.sum())


def _families(texts, path, where):
    """{name: SliceFamily} from ``NAME TYPE OFFSET`` entries (classic names refused)."""
    families = {}
    for r, text in enumerate(texts):
        try:
            family = SliceFamily.parse(text)
        except BRDFSlicesError as error:
            raise BRDFSlicesError(f"{where(r)}: {error.problem}", path) from None
        if family.name in KINDS or family.name in families:
            raise BRDFSlicesError(f"{where(r)}: slice family {family.name!r} is "
                                  f"{'a classic kind' if family.name in KINDS else 'defined twice'}", path)
        families[family.name] = family
    return families


def _kind(text, families, path, where):
    """A slice kind as Slice takes it: a classic kind or a declared family."""
    if text in KINDS:
        return text
    if text in families:
        return families[text]
    known = ", ".join(list(KINDS) + list(families))
    raise BRDFSlicesError(f"{where}: unknown slice kind {text!r} (expected one of {known})", path)


def _check_on_axis(label, theta_i, theta_v, grid, hint, path):
    """A slice's elevations on the grid's θ axis, or an error with its line or row (SliceMeasurement's
    own names neither and shows the axis as a numpy list); others than [0°, 90°): Slice's 'outside'."""
    on_axis = set(np.round(grid.theta, 9))
    off = [t for t in (theta_i, theta_v) if 0 <= t < 90 and round(t, 9) not in on_axis]
    if off:
        raise BRDFSlicesError(f"{label}: {off[0]:g}° is not on the reconstruction grid's θ axis "
                              f"({format_numbers(grid.theta)}; {hint})", path)


def _finish(slices_data, alpha, beta, grid, channels, units, name, metadata, path, dropped):
    """Build the SliceMeasurement; report negatives and dropped samples."""
    slices = []
    for label, kind, ti, tv, phi, values in slices_data:
        if phi.size == 0:
            raise BRDFSlicesError(f"{label} has no finite samples left", path)
        try:
            slices.append(Slice(kind, ti, tv, phi, values))
        except BRDFSlicesError as error:
            raise BRDFSlicesError(error.problem, path) from None
    try:
        m = SliceMeasurement(alpha, beta, slices, grid, channels, units, name, metadata)
    except BRDFSlicesError as error:
        raise BRDFSlicesError(error.problem, path) from None
    if dropped:
        warnings.warn(f"{path}: dropped {dropped} samples with non-finite values", BRDFSlicesWarning, stacklevel=3)
    samples = m.samples()
    n_neg = int(np.count_nonzero(samples < 0))
    if n_neg:
        warnings.warn(f"{path}: {n_neg} negative of {samples.size} measured values (kept as stored)",
                      BRDFSlicesWarning, stacklevel=3)
    return m


# --------------------------------------------------------------------------- EXR format

def write_measurement(path, m):
    """Write ``m`` in the EXR measurement format (docs/measurement-format.md), atomically.

    Values and azimuths become float32; azimuths are rounded to the nearest float32 (at most
    ~1.5e-5° near 360°) and refused if two samples of a slice then coincide; values must be
    finite and within the float32 range.
    """
    path = os.fspath(path)
    names = list(m.channels)
    if PHI_CHANNEL in names or len(set(names)) != len(names):
        raise BRDFSlicesError(f"channel names {names} repeat or use the reserved name {PHI_CHANNEL!r}", path)
    width = max(s.phi_v.size for s in m.slices)
    height = len(m.slices)
    phi = np.full((height, width), np.nan, dtype=np.float32)
    values = np.full((height, width, len(names)), np.nan, dtype=np.float32)
    rows = []
    for r, s in enumerate(m.slices):
        label = _label(s.kind, s.theta_i, s.theta_v)
        bad = ~np.all(np.isfinite(s.values), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise BRDFSlicesError(f"{label}, sample {k} (φv {s.phi_v[k]:g}°) has a non-finite value", path)
        p32 = np.mod(s.phi_v.astype(np.float32), np.float32(360.0))
        order = np.argsort(p32, kind="stable")
        p32 = p32[order]
        p64 = p32.astype(np.float64)
        if p64.size > 1 and np.min(np.diff(np.append(p64, p64[0] + 360.0))) < 1e-9:  # as Slice checks
            raise BRDFSlicesError(f"{label}: two azimuths coincide once rounded to float32", path)
        with np.errstate(over="ignore"):
            v32 = s.values[order].astype(np.float32)
        if not np.all(np.isfinite(v32)):
            raise BRDFSlicesError(f"{label} has values beyond the float32 range", path)
        n = p32.size
        phi[r, :n] = p32
        values[r, :n] = v32
        rows.append(f"{s.kind} {float(s.theta_i)!r} {float(s.theta_v)!r} {n}")
    header = {
        A_FORMAT: f"{MEASUREMENT_FORMAT}/{MEASUREMENT_VERSION}",
        A_ALPHA: repr(float(m.alpha)),
        A_BETA: repr(float(m.beta)),
        A_THETA: format_numbers(m.grid.theta),
        A_PHI_STEP: format_numbers(m.grid.phi_step),
        A_CHANNELS: names,
        A_UNITS: str(m.units),
        A_NAME: str(m.name),
        A_SLICES: rows,
    }
    if m.metadata:
        header[A_METADATA] = json.dumps(m.metadata, sort_keys=True, default=str)
    if len(m.families) > 2:
        header[A_FAMILIES] = [f.text() for f in m.families[2:]]
    channels = {PHI_CHANNEL: phi}
    channels.update({name: values[:, :, c] for c, name in enumerate(names)})
    write_exr(path, channels, header)


def _header_float(header, key, path):
    value = parse_numbers(header_text(header, key, path), key, path)
    if value.size != 1 or not np.isfinite(value[0]):
        raise BRDFSlicesError(f"{key} {header[key]!r} is not one finite number", path)
    return float(value[0])


def read_measurement(path, on_nan="error"):
    """Read an EXR slice measurement (docs/measurement-format.md) -> SliceMeasurement.

    Parameters
    ----------
    on_nan : {"error", "drop"}
        What to do with samples holding NaN or infinite values: raise naming the slice and
        the sample (default), or drop them with a :class:`BRDFSlicesWarning`.
    """
    path = os.fspath(path)
    if on_nan not in ON_NAN:
        raise BRDFSlicesError(f"on_nan must be one of {ON_NAN}, got {on_nan!r}")
    header = read_exr_header(path)  # everything the header says is checked before the pixels are read
    project_format(header, path, MEASUREMENT_FORMAT, MEASUREMENT_VERSION)
    missing = [k for k in REQUIRED if k not in header]
    if missing:
        raise BRDFSlicesError(f"measurement header lacks the attribute(s) {', '.join(missing)}", path)
    alpha = _header_float(header, A_ALPHA, path)
    beta = _header_float(header, A_BETA, path)
    grid = _grid_from(parse_numbers(header_text(header, A_THETA, path), A_THETA, path),
                      _header_float(header, A_PHI_STEP, path), path, f"{A_THETA}/{A_PHI_STEP}: ")
    names = header_strings(header, A_CHANNELS, path)
    rows = header_strings(header, A_SLICES, path)
    families = _families(header_strings(header, A_FAMILIES, path) if A_FAMILIES in header else [], path,
                         lambda r: f"{A_FAMILIES} entry {r}")
    units = header_text(header, A_UNITS, path, "1/sr")
    name = header_text(header, A_NAME, path, stem(path))
    metadata = {}
    if A_METADATA in header:
        try:
            metadata = json.loads(header_text(header, A_METADATA, path))
        except (ValueError, RecursionError):
            raise BRDFSlicesError(f"{A_METADATA} is not valid JSON", path) from None
        if not isinstance(metadata, dict):
            raise BRDFSlicesError(f"{A_METADATA} is not a JSON object", path)
    width, height = _window_size(header, path)
    if len(rows) != height:
        raise BRDFSlicesError(f"{A_SLICES} lists {len(rows)} slices but the image has {height} rows", path)
    channels, _ = read_exr(path)
    absent = [n for n in names + [PHI_CHANNEL] if n not in channels]
    if absent:
        raise BRDFSlicesError(f"measurement lacks the channel(s) {', '.join(absent)}", path)
    phi = channels[PHI_CHANNEL]
    if phi.shape != (height, width):
        raise BRDFSlicesError("the file changed while being read", path)
    values = np.stack([channels[n] for n in names], axis=-1)
    slices_data, dropped = [], 0
    for r, row in enumerate(rows):
        parts = row.split()
        try:
            kind, ti, tv, count = parts[0], float(parts[1]), float(parts[2]), int(parts[3])
            if len(parts) != 4:
                raise ValueError
        except (ValueError, IndexError):
            raise BRDFSlicesError(f"{A_SLICES} entry {r} {row!r} is not 'KIND THETA_I THETA_V COUNT'", path) from None
        label = f"row {r}, " + _label(kind, ti, tv)
        _check_on_axis(label, ti, tv, grid, f"the {A_THETA} attribute sets it", path)
        kind = _kind(kind, families, path, f"{A_SLICES} entry {r}")
        if not 1 <= count <= width:
            raise BRDFSlicesError(f"{label}: sample count {count} is not within 1..{width} (the image width)", path)
        p = phi[r]
        if not np.all(np.isfinite(p[:count])) or not np.all(np.isnan(p[count:])):
            found = int(np.count_nonzero(np.isfinite(p)))
            raise BRDFSlicesError(f"{label}: the header says {count} samples but the row holds {found} finite "
                                  f"azimuths (expected the first {count}, then NaN padding)", path)
        with np.errstate(invalid="ignore"):  # signalling NaNs from a damaged file
            p64, v64 = p[:count].astype(np.float64), values[r, :count].astype(np.float64)
        p64, v64, n_bad = _check_values(label, p64, v64, path, on_nan)
        dropped += n_bad
        slices_data.append((label, kind, ti, tv, p64, v64))
    return _finish(slices_data, alpha, beta, grid, names, units, name, metadata, path, dropped)


# --------------------------------------------------------------------------- CSV import

CSV_COLUMNS = ("kind", "theta_i", "theta_v", "phi_v")
CSV_KEYS = ("alpha", "beta", "theta", "phi_step", "units", "name")


def read_measurement_csv(path, grid=None, on_nan="error"):
    """Read a hand-made CSV measurement (docs/measurement-format.md) -> SliceMeasurement.

    ``grid`` (a Grid) overrides the ``# theta`` / ``# phi_step`` comments; without either
    the θ axis is the UTIA one (0..75° step 15°) and the φ step 7.5°.  ``# alpha`` and
    ``# beta`` are required.  Errors name the file and the line.
    """
    path = os.fspath(path)
    if on_nan not in ON_NAN:
        raise BRDFSlicesError(f"on_nan must be one of {ON_NAN}, got {on_nan!r}")
    existing_file(path)
    if os.path.getsize(path) > MAX_CSV_BYTES:
        raise BRDFSlicesError(f"a CSV measurement of {os.path.getsize(path)} bytes is larger than the "
                              f"{MAX_CSV_BYTES} bytes this reader accepts (use the EXR format)", path)
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise BRDFSlicesError("not a text file (not UTF-8)", path) from None
    except OSError as error:
        raise BRDFSlicesError(f"cannot read the file ({error.strerror})", path) from None

    keys, key_lines, metadata = {}, {}, {}
    columns = None
    groups = {}  # (kind, θi, θv) -> [first line, [lines], [φv], [values]]
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, eq, value = stripped[1:].partition("=")
            if eq:
                key = key.strip().lower()
                (keys if key in CSV_KEYS else metadata)[key] = value.strip()
                key_lines[key] = number
            continue
        fields = [c.strip() for c in next(csv.reader([stripped]))]
        if columns is None:
            if tuple(c.lower() for c in fields[:4]) != CSV_COLUMNS or len(fields) < 5 or not all(fields[4:]):
                raise BRDFSlicesError(f"line {number}: the header line must be "
                                      f"'kind,theta_i,theta_v,phi_v,<channel names...>', found {stripped!r}", path)
            columns = fields
            continue
        if len(fields) != len(columns):
            raise BRDFSlicesError(f"line {number}: {len(fields)} fields, the header line has {len(columns)}", path)
        kind = fields[0].lower()
        try:
            numbers = [float(x) for x in fields[1:]]
        except ValueError:
            raise BRDFSlicesError(f"line {number}: not a number in {stripped!r}", path) from None
        ti, tv, phi = numbers[:3]
        if not all(np.isfinite([ti, tv, phi])):
            raise BRDFSlicesError(f"line {number}: non-finite angle in {stripped!r}", path)
        group = groups.setdefault((kind, ti, tv), [number, [], [], []])
        group[1].append(number)
        group[2].append(phi % 360.0)
        group[3].append(numbers[3:])
    if columns is None:
        raise BRDFSlicesError("no header line 'kind,theta_i,theta_v,phi_v,<channel names...>' found", path)
    if not groups:
        raise BRDFSlicesError("no data lines", path)
    for key in ("alpha", "beta"):
        if key not in keys:
            raise BRDFSlicesError(f"missing the comment line '# {key} = DEGREES'", path)

    def number(key):
        try:
            value = float(keys[key])
        except ValueError:
            value = float("nan")
        if not np.isfinite(value):
            raise BRDFSlicesError(f"line {key_lines[key]}: '# {key}' {keys[key]!r} is not a finite number", path)
        return value

    alpha, beta = number("alpha"), number("beta")
    names = [k for k in metadata if k.startswith("family.")]
    families = _families([f"{k[len('family.'):]} {metadata[k]}" for k in names], path,
                         lambda r: f"line {key_lines[names[r]]}")
    for k in names:
        del metadata[k]
    if grid is None:
        theta = UTIA_GRID.theta
        if "theta" in keys:
            theta = parse_numbers(keys["theta"], f"line {key_lines['theta']}: '# theta'", path)
        step = number("phi_step") if "phi_step" in keys else 7.5
        grid = _grid_from(theta, step, path, "'# theta' / '# phi_step': ")

    slices_data, dropped = [], 0
    for (kind, ti, tv), (first, lines, phis, vals) in groups.items():
        _check_on_axis(f"line {first}: " + _label(kind, ti, tv), ti, tv, grid, "'# theta = ...' sets it", path)
        phi = np.array(phis)
        order = np.argsort(phi, kind="stable")
        gaps = np.diff(phi[order])
        if gaps.size and np.min(gaps) < 1e-9:
            k = int(np.argmin(gaps))
            a, b = sorted((lines[order[k]], lines[order[k + 1]]))
            raise BRDFSlicesError(f"lines {a} and {b}: the same azimuth φv {phi[order[k]]:g}° twice in the "
                                  f"{_label(kind, ti, tv)}", path)
        label = f"line {first}: " + _label(kind, ti, tv)
        kind = _kind(kind, families, path, f"line {first}")
        values = np.array(vals, dtype=np.float64)
        phi, values, n_bad = _check_values(label, phi, values, path, on_nan,
                                           where=lambda k: f"line {lines[k]}")
        dropped += n_bad
        slices_data.append((label, kind, ti, tv, phi, values))
    return _finish(slices_data, alpha, beta, grid, columns[4:], keys.get("units", "1/sr"),
                   keys.get("name", stem(path)), metadata, path, dropped)


def write_measurement_csv(path, m):
    """Write ``m`` as CSV (exact: numbers as shortest round-trip decimals), atomically.

    Metadata entries become ``# key = value`` comments (read back as strings).
    """
    path = os.fspath(path)
    out = io.StringIO()
    out.write(f"# {MEASUREMENT_FORMAT} csv\n")
    entries = [("alpha", repr(float(m.alpha))), ("beta", repr(float(m.beta))), ("theta", format_numbers(m.grid.theta)),
               ("phi_step", format_numbers(m.grid.phi_step)), ("units", str(m.units)), ("name", str(m.name))]
    entries += [(f"family.{f.name}", f"{f.type} {f.offset!r}") for f in m.families[2:]]
    for key, value in m.metadata.items():
        key = str(key).strip().lower()
        if key in CSV_KEYS or not key or "=" in key or key.startswith("family."):
            raise BRDFSlicesError(f"metadata entry {key!r} cannot be written as a '# key = value' comment", path)
        entries.append((key, str(value)))
    for key, value in entries:
        if "\n" in value or "\r" in value or value != value.strip():
            raise BRDFSlicesError(f"'{key}' {value!r} cannot be written on one comment line", path)
        out.write(f"# {key} = {value}\n")
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(list(CSV_COLUMNS) + list(m.channels))
    for s in m.slices:
        for phi, values in zip(s.phi_v, s.values):
            writer.writerow([s.kind, repr(float(s.theta_i)), repr(float(s.theta_v)), repr(float(phi))]
                            + [repr(float(v)) for v in values])
    data = out.getvalue().encode("utf-8")
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
