"""The steps behind the operators and the headless commands: read, store, reconstruct, bake,
build the material, render the preview.

Operators (``importer``, ``reconstruct``, ...) and ``commands.run_material`` call these same
functions, so the panel, scripts and ``./brdfslices material`` do exactly the same thing.
Every step that creates Blender data or files runs inside a :class:`Transaction`: when it
raises, the ID blocks and files it created are removed again (issue 3, "nothing half-made on
error").  Errors are BRDFSlicesError with a message naming the file or material.
"""

import hashlib
import json
import os
import re
import threading
import time
from collections import OrderedDict

import bpy
import numpy as np

from ..core.brdf import TabulatedBRDF
from ..core.errors import BRDFSlicesError
from ..core.measurement import SliceMeasurement
from . import paths, prefs, storage
from .props import settings

# ID collections a step may add to, in the order they are removed on failure (users first).
_COLLECTIONS = ("objects", "scenes", "worlds", "cameras", "lights", "meshes", "materials", "node_groups",
                "images", "texts", "actions")


class Transaction:
    """Record bpy.data and files before a step; on an exception remove what the step created.

    ``add_file(path)`` registers a file written by the step (removed on failure).
    """

    def __enter__(self):
        self.before = {name: {b.as_pointer() for b in getattr(bpy.data, name)} for name in _COLLECTIONS}
        self.files = []
        return self

    def add_file(self, path):
        self.files.append(path)

    def created(self, name):
        return [b for b in getattr(bpy.data, name) if b.as_pointer() not in self.before[name]]

    def remove_created(self, keep=()):
        """Remove the ID blocks created since the start (except those in ``keep``)."""
        keep = {b.as_pointer() for b in keep}
        for name in _COLLECTIONS:
            collection = getattr(bpy.data, name)
            for block in self.created(name):
                if block.as_pointer() not in keep:
                    try:
                        collection.remove(block)
                    except (ReferenceError, RuntimeError):
                        pass

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            return False
        self.remove_created()
        for path in self.files:
            try:
                os.remove(path)
            except OSError:
                pass
        return False


# --- reading --------------------------------------------------------------------------------

EXTENSIONS = (".bin", ".exr", ".csv")
"""File name endings offered by the importer (``core.io``; the readers decide what a file holds)."""


def read_input(path):
    """Read a slice measurement or tabulated BRDF file (``core.io.read_any``).

    Returns ``(data, warnings)``: the non-fatal problems (BRDFSlicesWarning: negative values,
    dropped samples) as messages for the user.  (Where the OpenEXR package cannot be imported,
    ``core.formats.exr`` reads and writes EXR with its own numpy codec.)"""
    import warnings
    from ..core import io
    from ..core.errors import BRDFSlicesWarning
    path = os.path.abspath(bpy.path.abspath(path))  # io.read_any refuses missing files and folders
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", BRDFSlicesWarning)
        data = io.read_any(path, check=True)  # physical sanity checks become warnings
    if not isinstance(data, (SliceMeasurement, TabulatedBRDF)):
        raise BRDFSlicesError(f"holds a {type(data).__name__}, not a measurement or BRDF", path)
    messages = [str(w.message) for w in caught if issubclass(w.category, BRDFSlicesWarning)]
    return data, messages


def _name_for(data, path):
    stem = os.path.splitext(os.path.basename(path))[0]
    name = str(data.name) if data.name and data.name not in ("measurement", "brdf") else stem
    return name or "BRDF Slices"


def new_material(data, path, name=None, method=None, context=None):
    """A new material holding ``data`` (stored in the .blend) with the default settings.

    No node tree yet: :func:`build_material` makes it."""
    mat = bpy.data.materials.new(name or _name_for(data, path))
    mat.use_fake_user = True  # it holds the measurement: keep it in the saved file even when unused
    storage.store(mat, data)
    s = settings(mat)
    s.source_path = path
    if isinstance(data, SliceMeasurement):
        from ..core.reconstruct import anisotropy
        s.source_kind = 'MEASUREMENT'
        s.anisotropy = anisotropy(data)[0]
    else:
        s.source_kind = 'BRDF'
    s.method_name = method or prefs.get(context).default_method
    return mat


def stored_data(mat):
    data = storage.load(mat)
    if data is None:
        raise BRDFSlicesError(f"material '{mat.name}' holds no BRDF Slices measurement (import one first)")
    return data


# --- reconstruction -------------------------------------------------------------------------

_RESULTS = OrderedDict()  # result key -> TabulatedBRDF (a few, so bake/preview reuse them)
_RESULTS_SIZE = 4


def result_key(mat, method=None, params=None):
    """Key of the BRDF ``mat`` gives with ``method``/``params`` (default: its settings)."""
    s = settings(mat)
    if s.source_kind == 'BRDF':
        return "brdf-" + storage.stored_hash(mat)
    method = method or s.method
    params = _parameters(mat, method, params)
    text = json.dumps([storage.stored_hash(mat), method, sorted(params.items())])
    return hashlib.sha256(text.encode()).hexdigest()


def _parameters(mat, method, params):
    from ..core.reconstruct import method_parameters
    base = settings(mat).parameters(method)
    base.update(params or {})
    return method_parameters(method, base)


def quality_report(measurement, brdf, method, params, seconds):
    """Quality figures of a reconstruction that need no reference (shown in the panel).

    * ``sample_residual``: relative RMS difference between the measured samples and the
      reconstruction read back along the measured slices (``core.slices.simulate`` with the
      measurement's own plan); measured samples are kept, so it is ~0 unless samples lie off
      the grid or the method changes them.
    * ``subspaces_covered`` / ``subspaces_total``: elevation pairs measured or given by
      reciprocity (θi ↔ θv); the rest are filled from the nearest covered pairs.
    * ``stencil_subspaces``: pairs reconstructed with stencils (method auto, hybrid, stencil).
    * ``negative_fraction``, ``value_min``, ``value_max``: the reconstructed values.
    * ``selfcheck_*``: how much to trust the result from the measurement alone
      (``core.reconstruct.selfcheck``: a bootstrap on the reconstruction, re-measured along the
      measurement's slices and reconstructed again, calibrated on the tuning and demo sets):
      expected raw PSNR, its ± and the held-out-slices figure where it is computed.
    """
    from ..core.reconstruct import anisotropy, prepare, selfcheck
    from ..core.slices import plan_of, simulate
    values = np.asarray(brdf.values)
    back = simulate(brdf, measurement.alpha, measurement.beta, plan=plan_of(measurement)).samples()
    measured = measurement.samples()
    denom = float(np.sqrt(np.mean(measured ** 2))) or 1.0
    pairs = {p for p in measurement.pairs} | {(b, a) for a, b in measurement.pairs}
    report = {
        "method": method,
        "params": dict(params),
        "seconds": round(float(seconds), 4),
        "anisotropy": round(anisotropy(measurement)[0], 6),
        "sample_residual": float(np.sqrt(np.mean((back - measured) ** 2)) / denom),
        "subspaces_covered": len(pairs),
        "subspaces_total": int(brdf.grid.theta.size ** 2),
        "negative_fraction": float(np.mean(values < 0)),
        "value_min": float(values.min()),
        "value_max": float(values.max()),
    }
    check = selfcheck(measurement, method, reconstruction=brdf, **params)
    for key in ("predicted_psnr_db", "uncertainty_db", "held_out_psnr_db"):
        if check.get(key) is not None:
            report["selfcheck_" + key.replace("predicted_", "")] = float(check[key])
    report["selfcheck_note"] = check["note"]
    if method == "auto":
        choices = prepare(measurement, method, **params).choices(measurement)
        report["stencil_subspaces"] = sum(1 for v in choices.values() if v == "stencil")
    elif method in ("stencil", "hybrid"):
        limit = params.get("min_delta_theta", 0.0)
        report["stencil_subspaces"] = sum(1 for a, b in pairs if a > 0 and b > 0 and abs(a - b) >= limit - 1e-9)
    return report


def prepare_reconstruction(mat, method=None, params=None):
    """Main thread: ``(data, method, values)`` for :func:`compute_reconstruction`."""
    from ..core import reconstruct as rec
    data = stored_data(mat)
    if isinstance(data, TabulatedBRDF):
        return data, "tabulated", {}
    method = method or settings(mat).method
    if method not in rec.METHODS:
        raise BRDFSlicesError(f"unknown reconstruction method {method!r} (known: {', '.join(rec.METHODS)})")
    return data, method, _parameters(mat, method, params)


def compute_reconstruction(data, method, values):
    """Any thread (numpy only): ``(brdf, report)``."""
    from ..core import reconstruct as rec
    if isinstance(data, TabulatedBRDF):
        v = np.asarray(data.values)
        return data, {"method": "tabulated", "value_min": float(v.min()), "value_max": float(v.max()),
                      "negative_fraction": float(np.mean(v < 0))}
    start = time.perf_counter()
    brdf = rec.reconstruct(data, method, **values)
    report = quality_report(data, brdf, method, values, time.perf_counter() - start)
    return brdf, report


def apply_reconstruction(mat, method, values, brdf, report):
    """Main thread: store method, parameters and quality on ``mat`` and cache the result."""
    s = settings(mat)
    if method != "tabulated":
        brdf.name = mat.name
        s.method_name = method
        s.set_parameters(method, values)
    s.quality = json.dumps(report)
    _remember(result_key(mat), brdf)


def reconstruct_material(mat, method=None, params=None):
    """Reconstruct the stored measurement of ``mat``; store method, parameters and quality.

    Returns ``(brdf, report)``.  A material holding a full BRDF returns it unchanged.  The
    material's settings change only when the reconstruction succeeded."""
    data, method, values = prepare_reconstruction(mat, method, params)
    brdf, report = compute_reconstruction(data, method, values)
    apply_reconstruction(mat, method, values, brdf, report)
    return brdf, report


class ReconstructionJob:
    """A reconstruction whose numerical part runs in a background thread (numpy only, no bpy).

    Main thread: ``job = ReconstructionJob(mat, method).start()``, poll ``job.done`` (the
    operator's modal timer), then ``job.finish()`` stores the result on the material; or
    ``job.cancel()``: the thread's result is then dropped and the material keeps its state (a
    running numpy call cannot be interrupted, it just finishes unused)."""

    def __init__(self, mat, method=None, params=None):
        self.material_name = mat.name
        self.data, self.method, self.values = prepare_reconstruction(mat, method, params)
        self.result = self.error = None
        self.cancelled = False
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        try:
            self.result = compute_reconstruction(self.data, self.method, self.values)
        except BRDFSlicesError as error:
            self.error = error
        except Exception as error:  # reported by finish() instead of lost in the thread
            self.error = BRDFSlicesError(f"reconstruction failed: {type(error).__name__}: {error}")

    def start(self):
        self._thread.start()
        return self

    @property
    def done(self):
        return not self._thread.is_alive()

    def wait(self, timeout=None):
        self._thread.join(timeout)
        return self.done

    def cancel(self):
        self.cancelled = True

    def finish(self):
        """Main thread, once done: store the result on the material; returns ``(mat, brdf, report)``."""
        if self.cancelled:
            raise BRDFSlicesError(f"reconstruction of '{self.material_name}' was cancelled")
        if not self.done:
            raise BRDFSlicesError(f"reconstruction of '{self.material_name}' has not finished")
        if self.error is not None:
            raise self.error
        mat = bpy.data.materials.get(self.material_name)
        if mat is None:
            raise BRDFSlicesError(f"material '{self.material_name}' was removed during the reconstruction")
        apply_reconstruction(mat, self.method, self.values, *self.result)
        return (mat, *self.result)


def _remember(key, brdf):
    _RESULTS[key] = brdf
    _RESULTS.move_to_end(key)
    while len(_RESULTS) > _RESULTS_SIZE:
        _RESULTS.popitem(last=False)


def result_brdf(mat):
    """The BRDF of ``mat`` with its current settings (cached, else reconstructed now)."""
    brdf = _RESULTS.get(result_key(mat))
    if brdf is None:
        brdf, _ = reconstruct_material(mat)
    return brdf


# --- lookup texture -------------------------------------------------------------------------

def _safe(name):
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "material"


def brdf_hash(brdf):
    h = hashlib.sha256(np.ascontiguousarray(brdf.values, dtype=np.float32).tobytes())
    h.update(np.ascontiguousarray(brdf.grid.theta).tobytes() + str(brdf.grid.phi.size).encode())
    return h.hexdigest()


def bake_material(mat, folder=None, relative=False, transaction=None, context=None):
    """Write the lookup texture of ``mat`` (``core.lut``, EXR) and load it as ``settings.lut_image``.

    The file is ``<folder>/<material>-<hash>.exr`` (default folder: :func:`paths.lut_dir`); the
    hash of the table makes it reusable: an identical file is not written again, and its image
    datablock (Non-Color, ``shading.nodes.load_lut_image``) is reused.  ``relative`` stores the
    image path relative to the saved .blend."""
    from ..core import lut
    from ..shading import nodes
    brdf = result_brdf(mat)
    digest = brdf_hash(brdf)[:12]
    folder = folder or paths.lut_dir(context)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"{_safe(mat.name)}-{digest}.exr")
    if not os.path.isfile(path):
        lut.write_lut(path, brdf)
        if transaction is not None:
            transaction.add_file(path)
    image = nodes.load_lut_image(path)
    if relative and bpy.data.filepath:
        image.filepath = bpy.path.relpath(path)
    s = settings(mat)
    s.lut_image = image
    s.result_key = result_key(mat)
    return image


# --- material and preview -------------------------------------------------------------------

def build_material(mat, rotation=0.0, shader="nodes", tangent="uv", suns=None, env=None):
    """Give ``mat`` the BRDF Slices shader reading its lookup texture (``shading.material``).

    By default the material is lit by its scene: every light and the world, with shadows, kept
    in sync by ``shading.sync`` (issue 11).  ``suns`` (Sun objects driving the sun inputs) or
    ``env`` (an environment file path or bundled studio-light name) give fixed lighting instead,
    as the preview and the library use.  ``rotation``: anisotropy axis about the normal (radians)."""
    from ..shading import material as shading_material
    from ..shading import nodes, sync
    s = settings(mat)
    if s.lut_image is None:
        raise BRDFSlicesError(f"material '{mat.name}' has no lookup texture yet (bake it first)")
    shading_material.build_material(mat.name, s.lut_image, shader=shader, rotation=rotation, tangent=tangent)
    s.environment = env or ""
    if suns is None and not env:
        sync.sync_material(mat, bpy.context.scene)
        return mat
    if suns:
        shading_material.drive_suns(mat, list(suns)[:nodes.SUN_SLOTS])
    if env:
        from ..core.envmap import load_envmap
        shading_material.set_material_environment(mat, load_envmap(env))
    return mat


def refresh_material(mat):
    """Point the BRDF Slices shader of ``mat`` at its current lookup texture, in place (after a
    re-bake the old nodes still read the old texture): its shader kind, rotation, tangent,
    lighting and the user's own nodes and links stay as they are (it rebuilt the whole node tree,
    which dropped them).  Does nothing to a material without the shader."""
    from ..shading import material as shading_material
    from ..shading import sync
    try:
        shading_material.brdf_node(mat)
    except BRDFSlicesError:
        return False
    shading_material.relink_lut(mat, settings(mat).lut_image)
    if shading_material.uses_scene_lighting(mat):
        sync.sync_material(mat, bpy.context.scene)
    elif settings(mat).environment:
        from ..core.envmap import load_envmap
        shading_material.set_material_environment(mat, load_envmap(settings(mat).environment))
    return True


def render_preview(mat, light="front", env=None, size=128, samples=4, engine="cycles", context=None, check=None):
    """Render the canonical preview of ``mat`` (``shading.scene``) and load it as its preview image.

    The render uses a temporary copy of the material in a temporary preview scene, both
    removed afterwards, so the user's material (its sun drivers, environment) and file are
    unchanged; only the EXR under the user folder and its image datablock remain.
    ``env``: file path or bundled studio-light name.  ``check()``, called after the render, may
    raise (a cancel): the previous preview file and image then stay as they were."""
    from ..shading import scene as shading_scene
    if settings(mat).lut_image is None or mat.node_tree is None or "BRDF Slices" not in mat.node_tree.nodes:
        raise BRDFSlicesError(f"material '{mat.name}' has no BRDF Slices shader yet (create the material first)")
    envmap = None
    if env:
        from ..core.envmap import load_envmap
        envmap = load_envmap(env)
    path = os.path.join(paths.preview_dir(), f"{_safe(mat.name)}-preview.exr")
    rendered = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.{os.getpid()}.new.exr")
    with Transaction() as tx:
        copy = mat.copy()
        try:
            shading_scene.render_preview(copy, rendered, light=light, env=envmap, engine=engine, size=size,
                                         samples=samples)
            if check is not None:
                check()
            os.replace(rendered, path)
        finally:
            tx.remove_created(keep=())
            if os.path.exists(rendered):
                os.remove(rendered)
    image = bpy.data.images.get(f"{mat.name} Preview")
    if image is None or bpy.path.abspath(image.filepath) != path:
        image = bpy.data.images.load(path, check_existing=True)
        image.name = f"{mat.name} Preview"
    image.reload()
    settings(mat).preview_image = image
    return image


def assign_to_object(obj, mat):
    """Put ``mat`` into ``obj``'s active material slot (adding a slot when it has none).

    Returns None when nothing was assigned, else the material the slot held (or None): when the
    slot was that material's last user it gets a fake user, as it was otherwise dropped from the
    file at the next save (the user's own material, replaced by an import, was gone on reload)."""
    if obj is None or obj.type not in {'MESH', 'CURVE', 'SURFACE', 'META', 'FONT'} or obj.data is None:
        return None
    if not obj.material_slots:
        obj.data.materials.append(mat)
        return None
    slot = obj.material_slots[obj.active_material_index]
    replaced = slot.material
    slot.material = mat
    if replaced is not None and replaced != mat and replaced.users == 0:
        replaced.use_fake_user = True
    return replaced if replaced != mat else None


def measurement_summary(mat):
    """Lines describing the stored data of ``mat`` for the panel."""
    data = storage.load(mat)
    if data is None:
        return []
    if isinstance(data, TabulatedBRDF):
        return [f"Tabulated BRDF {data.grid.theta.size}×{data.grid.phi.size} (θ×φ), {data.n_channels} channels"]
    return [f"{len(data.pairs)} elevation pairs, {len(data.slices)} slices",
            f"α {data.alpha:g}°, β {data.beta:g}°, {data.n_samples} samples",
            f"Grid θ {data.grid.theta[0]:g}..{data.grid.theta[-1]:g}°, φ step {data.grid.phi_step:g}°"]
