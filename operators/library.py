"""Material library export (issue 6): measurements -> a Blender asset library folder.

``./brdfslices library INPUT... -o DIR [--jobs N] [--scheduler ADDR|local]`` and the operator
``brdf_slices.export_library`` (docs/library.md).  One .blend per material, so materials are
written independently (in parallel, by any worker) and updating one never rewrites another::

    DIR/blender_assets.cats.txt         the catalog (merged: other catalogs are kept)
    DIR/brdf_slices_library.json        what this tool owns: per input its hashes and files
    DIR/<name>/<name>.blend             the material, marked as asset, with its preview
    DIR/<name>/<material>-<hash>.exr    its lookup texture (relative path //<material>-<hash>.exr)
    DIR/<name>/<name>.bin               the reconstructed BRDF, UTIA .bin (UTIA grid only)
    DIR/<name>/<name>_mosaic.exr        the reconstructed BRDF, mosaic EXR (any grid)
    DIR/<name>/<name>-preview.exr       the canonical preview render (linear, front + left suns)

``<name>`` is the input's file name without extension, sanitised by ``core.names.safe_filename``.
A task builds its material folder in staging, with its entry file (``.brdf_slices-entry.json``),
and puts it in place in one rename; the main process records each finished material in the
manifest at once, atomically (issue 13: a crash loses at most the materials in flight).  An
input is skipped when its content hash, the export settings and the hashes of its files match
the manifest, or adopted when its folder is complete on disk but unrecorded.  Files and folders
that are not ours are never touched.  One export at a time: an OS file lock (``core.filelock``).

The worker (:func:`export_task`) needs bpy; everything else here is plain Python.
"""

import errno
import json
import math
import os
import re
import shutil
import sys
import time
import uuid

import numpy as np

from ..core import batch
from ..core.cancel import Cancelled, Interrupts
from ..core.errors import BRDFSlicesError
from ..core.filelock import FileLock, LockHeld
from ..core.measurement import AXIAL
from ..core.names import safe_filename

LIBRARY_VERSION = 1
MANIFEST = "brdf_slices_library.json"
CATALOGS = "blender_assets.cats.txt"
DEFAULT_CATALOG = "BRDF Slices"
INPUT_EXTENSIONS = (".bin", ".exr", ".csv")
STAGING = ".brdf_slices-staging"
ENTRY = ".brdf_slices-entry.json"
"""In every material folder: its manifest entry and input key, written with the folder (adoption)."""
LOCK = ".brdf_slices-lock"
_UUID_NAMESPACE = uuid.UUID("6c1d2f2e-5b0c-4a57-9a53-0b9b7d7c1f61")
PREVIEW_LIGHTS = ("front", "left")
ANISOTROPIC = 0.05
"""Anisotropy score (``core.reconstruct.anisotropy``) from which a material is tagged anisotropic."""


# --- inputs -----------------------------------------------------------------------------------

def collect_inputs(inputs, exclude=None):
    """Absolute paths of the input files: files as given, folders searched recursively for
    ``.bin``/``.exr``/``.csv`` (sorted; hidden entries and the ``exclude`` folder skipped)."""
    exclude = os.path.abspath(exclude) if exclude else None
    found = []
    for item in inputs:
        path = os.path.abspath(item)
        if os.path.isdir(path):
            for root, dirs, files in os.walk(path):
                if exclude and (root == exclude or root.startswith(exclude + os.sep)):
                    dirs[:] = []
                    continue
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                found += [os.path.join(root, f) for f in sorted(files)
                          if not f.startswith(".") and os.path.splitext(f)[1].lower() in INPUT_EXTENSIONS]
        else:
            found.append(path)  # a missing or unreadable file fails as its own task
    unique = []
    for p in found:
        if p not in unique:
            unique.append(p)
    return unique


# --- catalog ----------------------------------------------------------------------------------

def catalog_uuid(catalog_path):
    """The catalog's UUID, derived from its path (the same in every run and every library)."""
    return str(uuid.uuid5(_UUID_NAMESPACE, catalog_path))


_CATS_HEADER = """# This is an Asset Catalog Definition file for Blender.
#
# Empty lines and lines starting with `#` will be ignored.
# The first non-ignored line should be the version indicator.
# Other lines are of the format "UUID:catalog/path/for/assets:simple catalog name"

VERSION 1

"""


def update_catalogs(folder, catalog_path):
    """Make sure ``blender_assets.cats.txt`` in ``folder`` defines ``catalog_path``; returns its
    UUID.  Existing lines (other catalogs, or ours renamed in Blender) are kept as they are;
    the file is written (atomically) only when the catalog was missing."""
    cid = catalog_uuid(catalog_path)
    path = os.path.join(folder, CATALOGS)
    text = ""
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            text = f.read()
        for line in text.splitlines():
            if line.split(":", 1)[0].strip() == cid:
                return cid
    if not text.strip():
        text = _CATS_HEADER
    simple = catalog_path.replace("/", "-")
    line = f"{cid}:{catalog_path}:{simple}\n"
    _write_text(path, (text if text.endswith("\n") else text + "\n") + line)
    return cid


FAULT = None
"""Fault injection for the tests (tests/test_library_faults.py): called as ``FAULT(point)`` at the
points where a crash or a failing write matters; None in normal use."""


def _fault(point):
    if FAULT is not None:
        FAULT(point)


def _write_text(path, text):
    """Write ``path`` atomically: a temporary file beside it, flushed to disk, then renamed over
    it, so a crash leaves either the old or the new content (the temporary file, if any, is
    removed by the next run: :func:`_clean_leftovers`)."""
    tmp = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            half = len(text) // 2
            f.write(text[:half])
            _fault(f"write {os.path.basename(path)}")  # a crash or a full disk in the middle of the file
            f.write(text[half:])
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_folder(os.path.dirname(path))
    except OSError as error:
        raise BRDFSlicesError(f"cannot write the file ({error.strerror or error})", path) from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _fsync_folder(folder):
    """Make a rename in ``folder`` durable (POSIX; Windows has no directory handles for this)."""
    if os.name == "nt":
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# --- manifest -----------------------------------------------------------------------------------

def load_manifest(folder):
    path = os.path.join(folder, MANIFEST)
    if not os.path.isfile(path):
        return {"format": "brdf_slices_library", "version": LIBRARY_VERSION, "entries": {}}
    try:
        with open(path, encoding="utf-8") as f:
            manifest = json.load(f)
        if manifest.get("format") != "brdf_slices_library" or not isinstance(manifest.get("entries"), dict):
            raise ValueError("not a BRDF Slices library manifest")
    except (OSError, ValueError) as error:
        raise BRDFSlicesError(f"the library manifest is damaged ({error}); move it away to start over",
                              path) from None
    if int(manifest.get("version", 0)) > LIBRARY_VERSION:
        raise BRDFSlicesError(f"the library was written by a newer version ({manifest['version']})", path)
    return manifest


def save_manifest(folder, manifest):
    """Write the manifest atomically, and only when its content changed (idempotent runs)."""
    path = os.path.join(folder, MANIFEST)
    text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as f:
            if f.read() == text:
                return False
    _write_text(path, text)
    return True


def _outputs_intact(folder, files):
    return bool(files) and all(os.path.isfile(os.path.join(folder, rel)) and
                               batch.file_sha256(os.path.join(folder, rel)) == sha for rel, sha in files.items())


def read_entry(material_folder):
    """``(input key, manifest entry)`` from a material folder's entry file, or None (no file,
    unreadable, or not ours)."""
    try:
        with open(os.path.join(material_folder, ENTRY), encoding="utf-8") as f:
            data = json.load(f)
        if data.get("format") == "brdf_slices_entry" and isinstance(data.get("entry"), dict):
            return data["key"], data["entry"]
    except (OSError, ValueError, AttributeError, KeyError):
        pass
    return None


def _folder_for(path, stem, used, folder):
    """The folder of an input without a manifest entry: the first of ``<name>``, ``<name>-2``,
    ... that is not another entry's and either does not exist or holds this input's entry file
    (exported by a run that crashed before recording it: reused, never duplicated)."""
    base = safe_filename(stem, "material")
    name, k = base, 1
    while True:
        if name not in used:
            here = os.path.join(folder, name)
            if not os.path.lexists(here):
                return name
            found = read_entry(here)
            if found is not None and found[0] == path:
                return name
        k += 1
        name = f"{base}-{k}"


# --- planning ---------------------------------------------------------------------------------

def export_settings(method=None, params=None, shader="nodes", rotation=0.0, catalog=DEFAULT_CATALOG,
                    preview_size=128, preview_samples=4):
    """The options that change what a material's files hold (their hash is in the manifest).
    No method means the core's default, named here, so a new default exports again."""
    from ..core.reconstruct import DEFAULT_METHOD
    if not math.isfinite(float(rotation)):  # (a NaN axis rendered black and wrote NaN into the manifest)
        raise BRDFSlicesError(f"--rotation must be a finite angle (degrees), got {rotation}")
    return {"library_version": LIBRARY_VERSION, "method": method or DEFAULT_METHOD, "params": dict(params or {}),
            "shader": shader, "rotation": float(rotation), "catalog": catalog,
            "preview_size": int(preview_size), "preview_samples": int(preview_samples)}


def _complete(folder, entry, input_sha, settings_sha):
    return (entry is not None and input_sha is not None and entry.get("input_sha256") == input_sha
            and entry.get("settings_sha256") == settings_sha and _outputs_intact(folder, entry.get("files", {})))


def plan(paths, folder, settings, force=False):
    """Split the inputs into tasks to run and skipped results; returns ``(tasks, skipped, manifest)``.

    Input hashes are computed here (the main process); an unreadable input becomes a task too,
    so it fails with its reason like any bad input.  A material folder that is complete on disk
    but not (or not yet) in the manifest - a crash came between its commit and its record - is
    adopted: its entry file names this input, its input and settings hashes match and every file
    it lists has its recorded hash; the manifest entry is then taken from it (save the manifest)."""
    manifest = load_manifest(folder)
    entries = manifest["entries"]
    settings_sha = batch.settings_sha256(settings)
    used = {entry["folder"] for entry in entries.values()}
    catalog_id = catalog_uuid(settings["catalog"])
    tasks, skipped = [], []
    for path in paths:
        stem = os.path.splitext(os.path.basename(path))[0]
        try:
            input_sha = batch.file_sha256(path) if os.path.isfile(path) else None
        except BRDFSlicesError:
            input_sha = None
        entry = entries.get(path)
        if entry is None:
            sub = _folder_for(path, stem, used, folder)
            used.add(sub)
            name = sub if sub != safe_filename(stem, "material") else stem
        else:
            sub, name = entry["folder"], entry["name"]
        if not force and _complete(folder, entry, input_sha, settings_sha):
            skipped.append(batch.Result(path, name, batch.SKIPPED, reason="unchanged (same content hash)"))
            continue
        on_disk = read_entry(os.path.join(folder, sub))
        if (not force and on_disk is not None and on_disk[0] == path and on_disk[1].get("folder") == sub
                and _complete(folder, on_disk[1], input_sha, settings_sha)):
            entries[path] = on_disk[1]
            skipped.append(batch.Result(path, on_disk[1]["name"], batch.SKIPPED,
                                        reason="complete on disk, now recorded (a run ended before recording it)"))
            continue
        tasks.append(batch.Task(path, name, {
            "input": path, "input_sha256": input_sha, "library": folder, "folder": sub, "name": name,
            "settings": settings, "settings_sha256": settings_sha, "catalog_id": catalog_id,
            "owned": sorted((entry or {}).get("files", {})),
        }))
    return tasks, skipped, manifest


def apply_results(folder, manifest, results):
    """Record the finished tasks in the manifest (the files an entry no longer uses went with
    its previous folder, :func:`_commit`)."""
    entries = manifest["entries"]
    for r in results:
        if r.status == batch.DONE:
            entries[r.key] = {k: r.value[k] for k in ("name", "folder", "input_sha256", "settings_sha256", "files",
                                                      "metadata")}
    return manifest


# --- the worker (bpy) -------------------------------------------------------------------------

_WORKER = {"ready": False, "scene": None}


def worker_setup():
    """Once per worker process: an empty factory file, this package's classes registered.
    Not used in the operator, which works inside the user's session."""
    if _WORKER["ready"]:
        return
    if "bpy" not in sys.modules:
        # A spawned worker gets its parent's sys.path, which (once the parent imported bpy) lists
        # bpy's own scripts/modules first: its pure-Python ``bpy`` package would shadow the module.
        sys.path[:] = [p for p in sys.path if not re.search(r"[/\\]bpy[/\\]\d+\.\d+[/\\]", p)]
    # Blender's render log ("Saved: ...") would break the main process's progress bar; the
    # results, errors included, come back through the batch runner.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    import bpy
    from . import commands
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    commands._ensure_registered()  # stays registered for the life of the worker process
    _WORKER["ready"] = True


def export_task(payload):
    """Worker entry (a worker process, a Dask worker): set up once, then :func:`export_material`."""
    worker_setup()
    return export_material(payload)


def anisotropy_axis(measurement):
    """Estimated anisotropy axis (degrees from the tangent, in [0, 180)) of a slice measurement.

    The axial slices (light and camera rotating together, facts §3) are what an anisotropic
    material changes along; the phase of their second azimuthal harmonic (cos 2φv, sin 2φv),
    summed over the slices with θi, θv > 0, is the azimuth where they peak.  None when the
    measurement has no such slice or no second harmonic (isotropic)."""
    a = b = total = 0.0
    for s in measurement.slices:
        if s.kind != AXIAL or s.theta_i == 0.0 or s.theta_v == 0.0 or s.phi_v.size < 3:
            continue
        y = np.asarray(s.values, dtype=np.float64).mean(axis=1)
        phi = np.radians(np.asarray(s.phi_v, dtype=np.float64))
        a += float(np.sum((y - y.mean()) * np.cos(2 * phi)))
        b += float(np.sum((y - y.mean()) * np.sin(2 * phi)))
        total += float(np.sum(np.abs(y)))
    if np.hypot(a, b) <= 1e-9 * total or total == 0.0:
        return None
    return round(float(np.degrees(np.arctan2(b, a)) / 2.0) % 180.0, 3)


def _thumbnail(pixels, size):
    """RGBA float pixels (bottom-up rows, display-referred) of the asset thumbnail: the linear
    preview scaled so its 99th percentile on the sphere is 0.9, sRGB encoded, alpha 0 off the
    sphere."""
    rgb = np.asarray(pixels, dtype=np.float64)
    h, w = rgb.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    inside = ((x + 0.5 - w / 2) / (w / 2)) ** 2 + ((y + 0.5 - h / 2) / (h / 2)) ** 2 <= 1.0
    level = float(np.percentile(rgb[inside].max(axis=-1), 99)) if inside.any() else 0.0
    v = np.clip(rgb * (0.9 / level if level > 0 else 1.0), 0.0, 1.0)
    v = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    rgba = np.concatenate([v, inside[..., None].astype(np.float64)], axis=-1)[::-1]  # Blender: bottom-up
    return np.ascontiguousarray(rgba, dtype=np.float32), (w, h)


PREVIEW_SCENE = "BRDF Slices Library Preview"


def _preview_scene(size, samples):
    from ..shading import scene as shading_scene
    return shading_scene.setup_preview_scene(size=size, samples=samples, name=PREVIEW_SCENE)


def _worker_scene(opts):
    """The preview scene of a worker process, made once and kept for its next tasks."""
    import bpy
    scene = _WORKER["scene"]
    try:
        if scene is not None and scene.name in bpy.data.scenes:
            return scene
    except ReferenceError:
        pass
    _WORKER["scene"] = _preview_scene(opts["preview_size"], opts["preview_samples"])
    return _WORKER["scene"]


def export_material(payload):
    """Export one input into ``<library>/<folder>/`` (bpy; runs in a worker or in the operator).

    Reads and reconstructs the input, bakes the lookup texture, builds the shader, renders the
    canonical preview (``shading.scene.render_preview``, front and left suns), sets the asset
    thumbnail, catalog, tags and metadata, writes the .blend with ``bpy.data.libraries.write``
    (only the material and what it uses) and the BRDF as UTIA .bin and mosaic EXR.  All files
    go to a folder in staging first; every ID block it made is removed again, whatever happens.  The material's folder is then replaced in one rename
    (:func:`_commit`), its entry file inside.  Returns the manifest entry.  A failure to write
    into the library (full disk, read-only or vanished folder) raises ``core.batch.FatalError``:
    it would fail every other material too, so it ends the run."""
    try:
        return _export_material(payload)
    except (batch.FatalError, Cancelled):
        raise
    except Exception as error:
        reason = _write_failure(error, payload["library"])
        if reason is None:
            raise
        raise batch.FatalError(f"cannot write into the library folder ({reason})", payload["library"]) from None


_FULL = {errno.ENOSPC, errno.EROFS, getattr(errno, "EDQUOT", errno.ENOSPC)}
_REFUSED = {errno.EACCES, errno.EPERM, errno.ENOENT}


def _write_failure(error, library):
    """Why ``error``, raised while exporting a material, means that nothing can be written into
    ``library`` (None when it does not): a full disk or quota, a read-only file system, or a file
    in the library refused (permission, a folder that vanished) - from the error or the error it
    replaced - or, for writers that give no errno (Blender's), a folder that is gone or refuses
    a new file."""
    seen, inside = set(), os.path.join(library, "")
    while error is not None and id(error) not in seen:
        seen.add(id(error))
        if isinstance(error, OSError) and (error.errno in _FULL or (
                error.errno in _REFUSED and os.path.abspath(str(error.filename or "")).startswith(inside))):
            return error.strerror or os.strerror(error.errno)
        error = error.__cause__ or error.__context__
    if not os.path.isdir(library):
        return "the folder is gone"
    probe = os.path.join(library, f".brdf_slices-probe-{os.getpid()}")
    try:
        with open(probe, "wb") as f:
            f.write(b"0" * 4096)
            f.flush()
            os.fsync(f.fileno())
    except OSError as failure:
        return failure.strerror or str(failure)
    finally:
        if os.path.exists(probe):
            os.remove(probe)
    if shutil.disk_usage(library).free < (1 << 20):
        return os.strerror(errno.ENOSPC)
    return None


_STOP = [None]
"""The stop request of an export running in this process (``core.cancel.Interrupts``), looked at
between the steps of a material; worker processes are ended from outside instead."""


def _checkpoint():
    if _STOP[0] is not None:
        _STOP[0].check()


def _export_material(payload):
    import bpy
    from ..core import io
    from ..core.brdf import UTIA_GRID, TabulatedBRDF
    from ..core.measurement import SliceMeasurement
    from ..core.reconstruct import anisotropy
    from ..core.slices import simulate
    from ..shading import material as shading_material
    from ..shading import scene as shading_scene
    from . import methods, pipeline
    from .props import settings as mat_settings
    path, library, sub, name = payload["input"], payload["library"], payload["folder"], payload["name"]
    opts = payload["settings"]
    target = os.path.join(library, sub)
    staging = os.path.join(library, STAGING, f"{sub}-{os.getpid()}-{time.time_ns()}")
    try:  # never makedirs: a library folder that vanished must not be made again here
        os.mkdir(os.path.dirname(staging))
    except FileExistsError:
        pass
    os.mkdir(staging)  # (an OSError here: the caller decides whether the library is writable)
    start = time.perf_counter()
    scene = _worker_scene(opts) if _WORKER["ready"] else None
    tx = pipeline.Transaction().__enter__()
    clash = None
    try:
        if scene is None:  # in the user's session: a scene of its own, removed with the rest
            scene = _preview_scene(opts["preview_size"], opts["preview_samples"])
        if payload.get("threads"):  # parallel workers share the cores instead of each taking all
            scene.render.threads_mode = 'FIXED'
            scene.render.threads = int(payload["threads"])
        data, warnings = pipeline.read_input(path)
        _checkpoint()
        # In the user's session a material may have the name already: it steps aside meanwhile.
        clash = bpy.data.materials.get(name)
        if clash is not None:
            clash.name = name + " (renamed during library export)"
        mat = pipeline.new_material(data, path, name=name, method=opts["method"])
        s = mat_settings(mat)
        if opts["params"]:
            m = opts["method"] or s.method
            s.set_parameters(m, methods.coerce_parameters(m, dict(opts["params"])))
        brdf, report = pipeline.reconstruct_material(mat, opts["method"])
        _checkpoint()
        image = pipeline.bake_material(mat, folder=staging)
        lut_name = os.path.basename(bpy.path.abspath(image.filepath))
        pipeline.build_material(mat, rotation=np.radians(opts["rotation"]), shader=opts["shader"], suns=[])
        preview_path = os.path.join(staging, f"{sub}-preview.exr")
        pixels = shading_scene.render_preview(mat, preview_path, light=list(PREVIEW_LIGHTS),
                                              size=opts["preview_size"], samples=opts["preview_samples"],
                                              scene=scene)
        _checkpoint()
        # No reference to the preview's suns stays in the asset: once it sits in a scene, the
        # extension's handlers light it by that scene's world and lights (issue 11).
        shading_material.use_scene_lighting(mat)
        scene.objects[f"{scene.name} Sphere"].data.materials.clear()

        # the asset: thumbnail, catalog, tags, metadata
        rgba, size = _thumbnail(pixels, opts["preview_size"])
        preview = mat.preview_ensure()
        preview.image_size = size
        preview.image_pixels_float.foreach_set(rgba.ravel())
        mat.asset_mark()
        asset = mat.asset_data
        asset.catalog_id = payload["catalog_id"]
        is_measurement = isinstance(data, SliceMeasurement)
        # a full table: the same figures from the slices a measurement of it would have (facts §3)
        slices_of = data if is_measurement else simulate(brdf)
        score = float(s.anisotropy) if is_measurement else float(anisotropy(slices_of)[0])
        metadata = {
            "source_file": path, "source_sha256": payload["input_sha256"],
            "source_kind": "measurement" if is_measurement else "tabulated BRDF",
            "alpha": float(data.alpha) if is_measurement else None,
            "beta": float(data.beta) if is_measurement else None,
            "method": report.get("method"), "params": report.get("params", {}),
            "anisotropy": round(score, 6), "anisotropy_axis_deg": anisotropy_axis(slices_of),
            "rotation_deg": float(opts["rotation"]),
            "quality": {k: v for k, v in report.items() if k not in ("method", "params")},
            "warnings": list(warnings),
        }
        asset.description = _description(metadata)
        asset.author = "BRDF Slices"
        tags = ["BRDF Slices", metadata["source_kind"], str(metadata["method"])]
        tags.append("anisotropic" if score >= ANISOTROPIC else "isotropic")
        for tag in tags:
            asset.tags.new(tag, skip_if_exists=True)
        for key, value in metadata.items():
            if value is None:
                continue
            asset[key] = json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else value

        # the plain BRDF files other tools read
        written = [os.path.basename(preview_path), lut_name]
        if isinstance(brdf, TabulatedBRDF) and brdf.grid == UTIA_GRID and brdf.n_channels == 3:
            io.write_brdf(os.path.join(staging, f"{sub}.bin"), brdf)
            written.append(f"{sub}.bin")
        io.write_brdf(os.path.join(staging, f"{sub}_mosaic.exr"), brdf)
        written.append(f"{sub}_mosaic.exr")

        # the .blend: only the material and what it uses; the LUT by a path relative to it
        image.filepath_raw = "//" + lut_name
        if opts["shader"] == "osl":  # OSL's texture() wants an absolute path (facts §7): the final one
            from ..shading import material as shading_material
            shading_material.brdf_node(mat).inputs["Lut"].default_value = os.path.join(target, lut_name)
        blend = f"{sub}.blend"
        bpy.data.libraries.write(os.path.join(staging, blend), {mat}, fake_user=True, path_remap='NONE',
                                 compress=True)
        if not os.path.isfile(os.path.join(staging, blend)):
            raise BRDFSlicesError("Blender did not write the file", os.path.join(staging, blend))
        written.append(blend)
        _fault("staged")
        files = {f"{sub}/{f}": batch.file_sha256(os.path.join(staging, f)) for f in written}
        metadata["seconds"] = round(time.perf_counter() - start, 3)
        entry = {"name": mat.name, "folder": sub, "input_sha256": payload["input_sha256"],
                 "settings_sha256": payload["settings_sha256"], "files": files, "metadata": metadata}
        _write_text(os.path.join(staging, ENTRY), json.dumps(
            {"format": "brdf_slices_entry", "version": LIBRARY_VERSION, "key": path, "entry": entry},
            indent=1, sort_keys=True) + "\n")
        _checkpoint()  # the last point where a cancel leaves the library as it was
        _commit(staging, library, sub, payload.get("owned", ()))
        _fault("committed")
        return entry
    finally:
        tx.remove_created()
        if clash is not None:
            clash.name = name
        shutil.rmtree(staging, ignore_errors=True)


PREVIOUS = ".previous-"
"""``DIR/.brdf_slices-staging/<name>.previous-<pid>-<ns>``: a material's previous folder, renamed
aside while the new one takes its place."""


def _commit(built, library, sub, owned=()):
    """Make the finished folder ``built`` (in staging) the material folder ``DIR/<sub>``.

    A new material is one rename.  A previous folder is first renamed aside into staging, then
    ``built`` takes its place, then the aside folder is removed; the files in it that this tool
    did not write (neither in ``owned``, the previous entry's files, nor in its entry file) are
    moved into the new folder first.  A crash between the two renames leaves the previous folder
    aside, and the next run puts it back (:func:`_clean_leftovers`), so the library holds either
    the previous material or the new one, never a mixture."""
    target = os.path.join(library, sub)
    aside = os.path.join(library, STAGING, f"{sub}{PREVIOUS}{os.getpid()}-{time.time_ns()}")
    for _ in range(5):  # (another writer of the same folder - a task of a cluster's killed run - may race)
        try:
            os.rename(built, target)
            break
        except OSError:
            if not os.path.isdir(target):
                raise
        try:
            os.rename(target, aside)
        except FileNotFoundError:
            continue
        _fault("aside")
    else:
        raise BRDFSlicesError("cannot replace the material folder", target)
    _fsync_folder(library)
    if os.path.isdir(aside):
        _keep_foreign(aside, target, sub, owned)
        shutil.rmtree(aside, ignore_errors=True)


def _keep_foreign(previous, target, sub, owned):
    """Move what someone else put into a material's previous folder into its new one."""
    ours = set(owned) | set((read_entry(previous) or ("", {}))[1].get("files", {}))
    for name in os.listdir(previous):
        if name != ENTRY and f"{sub}/{name}" not in ours and not os.path.lexists(os.path.join(target, name)):
            os.rename(os.path.join(previous, name), os.path.join(target, name))


def _clean_leftovers(library, manifest):
    """What a run that ended abruptly (a crash, SIGKILL, a full disk) left, removed by the next
    one, which holds the lock: a previous material folder still aside goes back in place (or
    gives up the foreign files it holds), then the staging folder (half-written materials) and
    the temporary files of the manifest and catalog are removed."""
    staging = os.path.join(library, STAGING)
    if os.path.isdir(staging):
        owned = {e["folder"]: list(e.get("files", {})) for e in manifest["entries"].values()}
        for name in sorted(os.listdir(staging)):
            if PREVIOUS not in name or not os.path.isdir(os.path.join(staging, name)):
                continue
            sub = name.rsplit(PREVIOUS, 1)[0]
            aside, target = os.path.join(staging, name), os.path.join(library, sub)
            if not os.path.lexists(target):
                os.rename(aside, target)
            else:
                _keep_foreign(aside, target, sub, owned.get(sub, ()))
        shutil.rmtree(staging, ignore_errors=True)
    for name in os.listdir(library):
        if name.endswith(".tmp") and name.startswith((f".{MANIFEST}.", f".{CATALOGS}.")):
            os.remove(os.path.join(library, name))


def _description(m):
    parts = [f"Measured BRDF from {os.path.basename(m['source_file'])} ({m['source_kind']})"]
    if m["alpha"] is not None:
        parts.append(f"α {m['alpha']:g}°, β {m['beta']:g}°")
    parts.append(f"method {m['method']}")
    q = m["quality"]
    if "sample_residual" in q:
        parts.append(f"sample residual {q['sample_residual']:.3g}")
    parts.append(f"anisotropy {m['anisotropy']:.3g}")
    if m["anisotropy_axis_deg"] is not None:
        parts.append(f"axis {m['anisotropy_axis_deg']:g}°")
    return "; ".join(parts)


# --- the whole export -------------------------------------------------------------------------

def can_spawn_bpy_workers():
    """Worker processes need a Python that can import bpy: the bpy module can, Blender's own
    Python (inside the Blender program) cannot, so there the export runs in-process."""
    import bpy
    return bool(getattr(bpy.app, "module", False))


def export_library(inputs, output, jobs=1, scheduler=None, force=False, progress=True, in_process=None,
                   **options):
    """Export ``inputs`` (files or folders) into the library folder ``output``.

    ``jobs``: worker processes (``core.batch``); ``scheduler``: ``"local"`` or a Dask scheduler
    address (``core.distributed``; ``jobs`` local workers).  ``progress``: True (a bar on
    stderr), False, or an object with ``update(result)`` and ``close()``.  ``options``: see
    :func:`export_settings`.  Returns ``(results, seconds)``.  Each finished material is recorded
    in the manifest at once; SIGINT (Ctrl-C) or SIGTERM ends the workers and returns with the
    inputs not finished CANCELLED (run again to resume).  A library that cannot be written raises
    BRDFSlicesError naming it."""
    start = time.perf_counter()
    output = os.path.abspath(output)
    if os.path.exists(output) and not os.path.isdir(output):
        raise BRDFSlicesError("the library output must be a folder", output)
    settings = export_settings(**options)  # bad options and no inputs make no library folder
    paths = collect_inputs(inputs, exclude=output)
    if not paths:
        raise BRDFSlicesError("no input files (.bin, .exr, .csv) found in " + ", ".join(map(str, inputs)))
    try:
        os.makedirs(output, exist_ok=True)
    except OSError as error:
        raise BRDFSlicesError(f"cannot create the library folder ({error.strerror or error})", output) from None
    with _library_lock(output), Interrupts() as stop:
        return _export(paths, output, settings, jobs, scheduler, force, progress, in_process, start, stop)


class _library_lock:
    """``DIR/.brdf_slices-lock`` locked by the operating system (``core.filelock``) while an export
    runs: a second export of the same library refuses to start instead of interleaving with the
    first.  The kernel releases it when the process ends, however it ends."""

    def __init__(self, folder):
        self.folder = folder
        self.lock = FileLock(os.path.join(folder, LOCK))

    def __enter__(self):
        try:
            self.lock.acquire()
        except LockHeld:
            raise BRDFSlicesError("another export is writing this library right now; run this one again "
                                  "when it has finished", self.folder) from None
        except OSError as error:
            raise BRDFSlicesError(f"cannot write into the library folder ({error.strerror or error})",
                                  self.folder) from None
        return self

    def __exit__(self, *exc):
        self.lock.release()
        return False


def _export(paths, output, settings, jobs, scheduler, force, progress, in_process, start, stop):
    manifest = load_manifest(output)
    try:
        _clean_leftovers(output, manifest)
    except OSError as error:
        raise BRDFSlicesError(f"cannot write into the library folder ({error.strerror or error})", output) from None
    tasks, skipped, manifest = plan(paths, output, settings, force=force)
    save_manifest(output, manifest)  # (materials adopted from the disk; written only when it changed)
    if tasks:
        update_catalogs(output, settings["catalog"])  # (only written when the catalog is missing)
    if scheduler == "local" and not can_spawn_bpy_workers():
        raise BRDFSlicesError("--scheduler local needs the bpy module (./brdfslices): Blender's own Python "
                              "cannot start bpy worker processes")
    if scheduler:
        in_process = False
    elif in_process is None:
        in_process = bool(tasks) and not can_spawn_bpy_workers()  # (nothing to do: no bpy import)
    workers = jobs or (2 if scheduler else 1)
    if in_process and workers > 1 and tasks:
        print(f"brdfslices: warning: --jobs {workers} ignored: Blender's own Python cannot start bpy worker "
              "processes, so the export runs in this process (use ./brdfslices for parallel runs)", file=sys.stderr)
    if not in_process and scheduler in (None, "local"):  # local workers share the cores
        for t in tasks:
            t.payload["threads"] = max(1, (os.cpu_count() or 1) // workers)
    bar = progress if hasattr(progress, "update") else batch.Progress(len(paths), title="library") if progress else None
    recorded = []

    def record(result):
        """The manifest gets each finished material at once (atomically): a crash later loses nothing."""
        if result.status == batch.DONE:
            try:
                save_manifest(output, apply_results(output, manifest, [result]))
            except BRDFSlicesError as error:  # the material is on disk; the next run adopts it
                raise batch.FatalError(error.problem, error.path) from None
            recorded.append(result.key)
            _fault("recorded")

    _STOP[0] = stop if in_process else None
    try:
        if scheduler:
            from ..core.distributed import run_tasks_dask
            results = run_tasks_dask(tasks, export_task, scheduler=scheduler, n_workers=workers, skipped=skipped,
                                     progress=bar, on_result=record, stop=stop)
        else:
            results = batch.run_tasks(tasks, export_material if in_process else export_task, jobs=workers,
                                      skipped=skipped, progress=bar, in_process=in_process, on_result=record,
                                      stop=stop)
    except batch.FatalError as error:  # the library cannot be written (by a worker, or the manifest)
        raise BRDFSlicesError(f"{error.problem}; the run stopped. What the library held before is unchanged"
                              f"{f' and the {len(recorded)} materials finished in this run are recorded' if recorded else ''}"
                              "; run the same command again to resume", error.path) from None
    finally:
        _STOP[0] = None
        try:
            os.rmdir(os.path.join(output, STAGING))
        except OSError:
            pass
    return results, time.perf_counter() - start


# --- the operator -------------------------------------------------------------------------------

_OPERATOR = []


def operator_class():
    """``brdf_slices.export_library`` (made on first use: this module imports no bpy at load)."""
    if _OPERATOR:
        return _OPERATOR[0]
    import bpy
    from bpy.props import BoolProperty, CollectionProperty, EnumProperty, StringProperty
    from bpy.types import Operator, OperatorFileListElement
    from . import prefs

    class WindowProgress:
        def __init__(self, context, total):
            self.context, self.total, self.n = context, total, 0
            self.wm = context.window_manager
            self.wm.progress_begin(0, max(total, 1))

        def update(self, result):
            self.n += 1
            self.wm.progress_update(self.n)
            if self.context.workspace is not None:
                self.context.workspace.status_text_set(
                    f"BRDF Slices: library {self.n}/{self.total}: {result.status} {result.label}")

        def close(self):
            self.wm.progress_end()
            if self.context.workspace is not None:
                self.context.workspace.status_text_set(None)

    class BRDF_SLICES_OT_export_library(Operator):
        """Export measurement files (or folders of them) as a Blender asset library folder: one
        .blend per material, marked as asset, with preview, catalog, tags and metadata"""

        bl_idname = "brdf_slices.export_library"
        bl_label = "Export BRDF Slices Asset Library"
        bl_options = {'REGISTER'}  # writes files only: the open file is left unchanged

        filter_glob: StringProperty(default=";".join("*" + e for e in INPUT_EXTENSIONS), options={'HIDDEN'})
        filepath: StringProperty(subtype='FILE_PATH', options={'SKIP_SAVE'})
        files: CollectionProperty(type=OperatorFileListElement, options={'HIDDEN', 'SKIP_SAVE'})
        directory: StringProperty(subtype='DIR_PATH', options={'HIDDEN', 'SKIP_SAVE'})
        inputs: StringProperty(name="Inputs", options={'SKIP_SAVE'},
                               description="Input files or folders, separated by ';' (for scripts; "
                               "else the files selected in the file browser, or its folder)")
        output: StringProperty(name="Library Folder", subtype='DIR_PATH',
                               description="The asset library folder to create or update")
        method: StringProperty(name="Method", description="Reconstruction method (empty: the default "
                               "method of the preferences)")
        shader: EnumProperty(name="Shader", items=(('nodes', "Node Group", "Cycles and EEVEE"),
                                                   ('osl', "OSL", "Cycles CPU with OSL")), default='nodes')
        catalog: StringProperty(name="Catalog", default=DEFAULT_CATALOG, description="Asset catalog path")
        force: BoolProperty(name="Export All Again", default=False,
                            description="Export unchanged inputs again too")

        def invoke(self, context, event):
            context.window_manager.fileselect_add(self)
            return {'RUNNING_MODAL'}

        def _inputs(self):
            if self.inputs:
                return [bpy.path.abspath(p.strip()) for p in self.inputs.split(";") if p.strip()]
            if self.directory and any(f.name for f in self.files):
                return [os.path.join(self.directory, f.name) for f in self.files if f.name]
            if self.filepath and os.path.isfile(bpy.path.abspath(self.filepath)):
                return [bpy.path.abspath(self.filepath)]
            return [self.directory] if self.directory else []

        def execute(self, context):
            paths = self._inputs()
            if not paths:
                self.report({'ERROR'}, "No input files or folder given")
                return {'CANCELLED'}
            if not self.output:
                self.report({'ERROR'}, "No library folder given (Library Folder)")
                return {'CANCELLED'}
            output = bpy.path.abspath(self.output)
            try:
                n = len(collect_inputs(paths, exclude=output))
                results, seconds = export_library(
                    paths, output, force=self.force, in_process=True, progress=WindowProgress(context, n),
                    method=self.method or prefs.get(context).default_method, shader=self.shader, catalog=self.catalog or DEFAULT_CATALOG)
            except BRDFSlicesError as error:
                self.report({'ERROR'}, str(error))
                return {'CANCELLED'}
            c = batch.counts(results)
            for r in results:
                if r.status == batch.FAILED:
                    self.report({'WARNING'} if c[batch.DONE] + c[batch.SKIPPED] else {'ERROR'}, f"{r.label}: {r.reason}")
            self.report({'INFO'} if not c[batch.FAILED] else {'WARNING'},
                        f"Library {output}: {c[batch.DONE]} exported, {c[batch.SKIPPED]} unchanged, "
                        f"{c[batch.FAILED]} failed ({seconds:.1f} s)")
            return {'FINISHED'} if c[batch.DONE] + c[batch.SKIPPED] else {'CANCELLED'}

    _OPERATOR.append(BRDF_SLICES_OT_export_library)
    return BRDF_SLICES_OT_export_library


def menu_export(self, context):
    self.layout.operator("brdf_slices.export_library", text="BRDF Slices Asset Library")


def add_menu():
    import bpy
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def remove_menu():
    import bpy
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)


# --- CLI ----------------------------------------------------------------------------------------

def add_arguments(parser):
    from .commands import _param
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="measurement or BRDF files, or folders of them")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="the asset library folder")
    parser.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                        help="parallel worker processes (default 1; with --scheduler local: 2 Dask workers)")
    parser.add_argument("--scheduler", default=None, metavar="ADDR|local",
                        help="run on Dask distributed: 'local' (a LocalCluster of --jobs worker processes) "
                        "or a scheduler address such as tcp://host:8786")
    parser.add_argument("--method", default=None, help="reconstruction method (default: the core's default)")
    parser.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                        help="a parameter of the method (repeatable)")
    parser.add_argument("--shader", choices=("nodes", "osl"), default="nodes", help="shader of the materials")
    parser.add_argument("--rotation", type=float, default=0.0, metavar="DEG",
                        help="rotation of the anisotropy axis about the normal (degrees)")
    parser.add_argument("--catalog", default=DEFAULT_CATALOG, help="asset catalog path (default: %(default)s)")
    parser.add_argument("--preview-size", type=int, default=128, metavar="N", help="preview size in pixels")
    parser.add_argument("--preview-samples", type=int, default=4, metavar="N", help="preview render samples")
    parser.add_argument("--force", action="store_true", help="export every input again, even unchanged ones")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args):
    if args.jobs is not None and args.jobs < 1:
        raise BRDFSlicesError(f"--jobs must be at least 1, got {args.jobs}")
    if args.preview_size < 8 or args.preview_samples < 1:
        raise BRDFSlicesError("--preview-size must be at least 8 and --preview-samples at least 1")
    results, seconds = export_library(
        args.inputs, args.output, jobs=args.jobs, scheduler=args.scheduler, force=args.force,
        progress=not args.no_progress, method=args.method, params=dict(args.param), shader=args.shader,
        rotation=args.rotation, catalog=args.catalog, preview_size=args.preview_size,
        preview_samples=args.preview_samples)
    print(batch.summary(results, title=f"library {os.path.abspath(args.output)}", seconds=seconds))
    c = batch.counts(results)
    if c[batch.CANCELLED]:
        print(f"interrupted: the {c[batch.DONE]} materials finished in this run are kept and recorded in "
              f"{os.path.join(os.path.abspath(args.output), MANIFEST)}; {c[batch.CANCELLED]} inputs were not "
              "exported. Run the same command again to resume: finished materials are skipped.")
        return 130
    return 1 if c[batch.FAILED] else 0
