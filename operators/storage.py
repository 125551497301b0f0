"""The measurement (or tabulated BRDF) stored inside the .blend, on its material.

Kept as an ID property group ``material["brdf_slices_data"]`` of plain numbers and strings (no
pickle, no Python objects), so it is saved with the material, copied with it, appended with it
from another file, and readable without the extension::

    format    "brdf_slices"         version  1
    kind      "measurement" | "brdf"
    name, units, channels (tab-separated), metadata (JSON text), sha256 (of the content)
    grid_theta  double[]            grid_n_phi  int
    measurement: alpha, beta (double, degrees),
                 slice_kind int[] (0 axial, 1 diagonal), slice_theta_i, slice_theta_v double[],
                 slice_count int[], phi_v double[] (all slices, concatenated),
                 values double[] (samples × channels, row-major)
    brdf:        values float[] (the [θi, φi, θv, φv, channel] table, C order, float32)

A measurement is kept exactly (doubles); a full table is kept as float32 (half the size; the
lookup texture is float32 anyway).  Functions here take any ID block with ID properties, so
they work with the classes unregistered (tests, other tools).
"""

import hashlib
import json
import warnings

import numpy as np

from ..core.brdf import Grid, TabulatedBRDF
from ..core.errors import BRDFSlicesError
from ..core.measurement import AXIAL, DIAGONAL, Slice, SliceFamily, SliceMeasurement
from ..core.formats.header import MAX_GRID_SIDE

KEY = "brdf_slices_data"
FORMAT = "brdf_slices"
VERSION = 1
_KINDS = (AXIAL, DIAGONAL)


def _metadata_json(metadata):
    return json.dumps(metadata or {}, sort_keys=True, default=str)


def content_hash(data):
    """SHA-256 (hex) of a measurement's or BRDF's numbers, grid and α, β (cache and file keys)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(data.grid.theta, dtype=np.float64).tobytes())
    h.update(str(data.grid.phi.size).encode())
    h.update("\t".join(data.channels).encode())
    if isinstance(data, SliceMeasurement):
        h.update(np.array([data.alpha, data.beta], dtype=np.float64).tobytes())
        for s in data.slices:
            h.update(f"{s.kind if s.family is None else s.family.text()} {s.theta_i!r} {s.theta_v!r}".encode())
            h.update(np.ascontiguousarray(s.phi_v, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(s.values, dtype=np.float64).tobytes())
    else:
        h.update(b"brdf")
        h.update(np.ascontiguousarray(data.values, dtype=np.float32).tobytes())
    return h.hexdigest()


def store(id_block, data):
    """Store a SliceMeasurement or TabulatedBRDF on ``id_block`` (replacing what was there)."""
    if not isinstance(data, (SliceMeasurement, TabulatedBRDF)):
        raise BRDFSlicesError(f"cannot store a {type(data).__name__} (expected a measurement or a BRDF)")
    group = {
        "format": FORMAT, "version": VERSION, "name": str(data.name), "units": str(data.units),
        "channels": "\t".join(data.channels), "metadata": _metadata_json(data.metadata),
        "sha256": content_hash(data),
        "grid_theta": np.ascontiguousarray(data.grid.theta, dtype=np.float64),
        "grid_n_phi": int(data.grid.phi.size),
    }
    if isinstance(data, SliceMeasurement):
        group.update({
            "kind": "measurement", "alpha": float(data.alpha), "beta": float(data.beta),
            "families": "\n".join(f.text() for f in data.families[2:]),
            "slice_kind": np.array([[f.name for f in data.families].index(s.kind) for s in data.slices],
                                   dtype=np.int32),
            "slice_theta_i": np.array([s.theta_i for s in data.slices], dtype=np.float64),
            "slice_theta_v": np.array([s.theta_v for s in data.slices], dtype=np.float64),
            "slice_count": np.array([s.phi_v.size for s in data.slices], dtype=np.int32),
            "phi_v": np.ascontiguousarray(np.concatenate([s.phi_v for s in data.slices]), dtype=np.float64),
            "values": np.ascontiguousarray(data.samples(), dtype=np.float64).ravel(),
        })
    else:
        group.update({"kind": "brdf", "values": np.ascontiguousarray(data.values, dtype=np.float32).ravel()})
    id_block[KEY] = group


def has_data(id_block):
    return KEY in id_block.keys()


def stored_hash(id_block):
    return str(id_block[KEY].get("sha256", "")) if has_data(id_block) else ""


def _array(group, key, dtype):
    return np.array(memoryview(group[key]), dtype=dtype) if len(group[key]) else np.zeros(0, dtype)


def load(id_block):
    """The stored SliceMeasurement or TabulatedBRDF, or None when nothing is stored.

    Raises BRDFSlicesError naming the ID block when the stored data is damaged."""
    if not has_data(id_block):
        return None
    group = id_block[KEY]
    where = f"{type(id_block).__name__} '{id_block.name}'" if hasattr(id_block, "name") else "ID block"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy's cast and deprecation warnings mean damaged arrays
            return _load(group)
    except BRDFSlicesError as error:
        raise BRDFSlicesError(f"stored measurement is damaged: {error.problem}", where) from None
    except (KeyError, ValueError, TypeError, IndexError, ZeroDivisionError, OverflowError, RecursionError,
            Warning) as error:
        raise BRDFSlicesError(f"stored measurement is damaged ({type(error).__name__}: {error})", where) from None


def _load(group):
    """The stored data of ``group`` (raises on damaged data; :func:`load` names the block)."""
    if group.get("format") != FORMAT or int(group.get("version", 0)) > VERSION:
        raise BRDFSlicesError(f"stored data has format {group.get('format')!r} version "
                              f"{group.get('version')!r}; this version reads {FORMAT!r} ≤ {VERSION}")
    theta = _array(group, "grid_theta", np.float64)
    n_phi = float(group["grid_n_phi"])
    if not (n_phi == int(n_phi) and n_phi >= 1 and theta.size >= 1 and theta.size * n_phi <= MAX_GRID_SIDE):
        raise BRDFSlicesError(f"stored grid of {theta.size} elevations × {group['grid_n_phi']!r} azimuths is "
                              f"not a valid grid (nθ·nφ ≤ {MAX_GRID_SIDE})")
    grid = Grid(theta, np.arange(int(n_phi)) * (360.0 / int(n_phi)))
    channels = tuple(str(group["channels"]).split("\t"))
    common = dict(channels=channels, units=str(group["units"]), name=str(group["name"]),
                  metadata=json.loads(str(group["metadata"])))
    if group["kind"] == "brdf":
        values = _array(group, "values", np.float32).reshape(grid.shape + (len(channels),))
        return TabulatedBRDF(grid, values, **common)
    kinds = _array(group, "slice_kind", np.int32)
    theta_i = _array(group, "slice_theta_i", np.float64)
    theta_v = _array(group, "slice_theta_v", np.float64)
    counts = _array(group, "slice_count", np.int64)
    phi_v = _array(group, "phi_v", np.float64)
    values = _array(group, "values", np.float64).reshape(-1, len(channels))
    if not (kinds.size == theta_i.size == theta_v.size == counts.size) or counts.sum() != phi_v.size \
            or phi_v.size != values.shape[0]:
        raise BRDFSlicesError("stored slice arrays have inconsistent lengths")
    starts = np.concatenate([[0], np.cumsum(counts)])
    kinds_by_number = _KINDS + tuple(SliceFamily.parse(t) for t in str(group.get("families", "")).splitlines())
    slices = [Slice(kinds_by_number[int(k)], ti, tv, phi_v[a:b], values[a:b])
              for k, ti, tv, a, b in zip(kinds, theta_i, theta_v, starts[:-1], starts[1:])]
    return SliceMeasurement(float(group["alpha"]), float(group["beta"]), slices, grid, **common)


def clear(id_block):
    if has_data(id_block):
        del id_block[KEY]
