"""The extension's CLI subcommands (routed here by ``cli.py``): ``material`` and ``build``.

No bpy at module level: ``cli.py`` imports this module to build its parser in plain Python;
``run_material`` imports bpy when it runs.

``./brdfslices material MEAS -o FILE.blend``
    import, reconstruct, bake and build the material, save a .blend holding a sphere with the
    material and the measurement, the lookup texture written next to it (relative path).
``./brdfslices build [-o DIR]``
    the installable extension zips, one per platform, with Blender's own builder.
``./brdfslices library INPUT... -o DIR [--jobs N] [--scheduler ADDR|local]``
    measurements into a Blender asset library folder (:mod:`.library`, docs/library.md).

:func:`demo_stage` is the ``demo`` command's extension stage (``out/demo/demo.blend``).
"""

import contextlib
import math
import os
import shutil
import subprocess
import sys
import tempfile

from ..core.errors import BRDFSlicesError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# --- material ---------------------------------------------------------------------------------


def _param(text):
    name, sep, value = text.partition("=")
    if not sep or not name:
        import argparse
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip(), value.strip()


def add_arguments_material(parser):
    parser.add_argument("input", metavar="MEAS", help="slice measurement (.exr, .csv) or full BRDF (.bin, .exr)")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.blend", help="the .blend to write")
    parser.add_argument("--method", default=None, help="reconstruction method (default: the core's default)")
    parser.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                        help="a parameter of the method (repeatable)")
    parser.add_argument("--rotation", type=float, default=0.0, metavar="DEG",
                        help="rotation of the anisotropy axis about the normal (degrees)")
    parser.add_argument("--shader", choices=("nodes", "osl"), default="nodes", help="shader of the material")
    parser.add_argument("--name", default=None, help="material name (default: from the file)")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE.blend if it exists (else refused)")


def _ensure_registered():
    """Register this package's classes unless they are (the extension is enabled); returns the
    function that undoes it."""
    from . import is_registered, register, unregister
    if is_registered():
        return lambda: None
    register()
    return unregister


def _preview_scene(mat, size=256, samples=16):
    """The file's scene becomes the canonical preview scene (``shading.scene``: orthographic
    camera, unit sphere with meridian UV tangents, front and left suns) with ``mat`` on the sphere,
    so F12 renders the preview."""
    import bpy
    from ..shading import scene as shading_scene
    bpy.context.scene.name = shading_scene.PREVIEW_SCENE
    scene = shading_scene.setup_preview_scene(size=size, samples=samples)
    sphere = scene.objects[f"{scene.name} Sphere"]
    sphere.data.materials.clear()
    sphere.data.materials.append(mat)
    return scene


def save_material_blend(input_path, output, method=None, params=None, rotation=0.0, shader="nodes", name=None,
                        overwrite=False):
    """``material`` as a function (also for ``demo``): returns a dict of what was written.

    Starts from an empty file, so the .blend holds the material (with its stored measurement,
    method, parameters and quality), its lookup texture image (a file next to the .blend, relative
    path), the node groups, and the canonical preview scene with the material on its sphere.  An
    existing ``output`` is an artist's file until told otherwise: refused unless ``overwrite``."""
    from ..shading.commands import check_bakeable, import_blender
    output = os.path.abspath(output)
    if not math.isfinite(rotation):  # (a NaN axis: a black material)
        raise BRDFSlicesError(f"--rotation must be a finite angle (degrees), got {rotation}")
    if not output.lower().endswith(".blend"):
        raise BRDFSlicesError("the output must be a .blend file", output)
    if os.path.exists(output) and not overwrite:
        raise BRDFSlicesError("exists and may hold someone's work; pass --overwrite to replace it", output)
    bpy = import_blender()
    from . import methods, pipeline
    from .props import settings
    folder = os.path.dirname(output)
    made = _missing_folders(folder)
    os.makedirs(folder, exist_ok=True)
    undo = _ensure_registered()
    try:
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        with pipeline.Transaction() as tx:
            data, messages = pipeline.read_input(input_path)
            check_bakeable(data, input_path)
            for message in messages:
                print(f"brdfslices: warning: {message}", file=sys.stderr)
            mat = pipeline.new_material(data, os.path.abspath(input_path), name=name, method=method)
            if params:
                m = method or settings(mat).method
                settings(mat).set_parameters(m, methods.coerce_parameters(m, dict(params)))
            brdf, report = pipeline.reconstruct_material(mat, method)
            image = pipeline.bake_material(mat, folder=folder, transaction=tx)
            lut = bpy.path.abspath(image.filepath)
            image.filepath = "//" + os.path.relpath(lut, folder).replace(os.sep, "/")
            scene = _preview_scene(mat)
            pipeline.build_material(mat, rotation=math.radians(rotation), shader=shader,
                                    suns=[o for o in scene.objects if o.type == 'LIGHT'])
            # Blender writes FILE.blend@ and renames it, so a failed save leaves no partial file
            bpy.ops.wm.save_as_mainfile(filepath=output, check_existing=False, relative_remap=False,
                                        compress=True)
            if not os.path.isfile(output):
                raise BRDFSlicesError("Blender did not write the file", output)
        return {"blend": output, "lut": lut, "material": mat.name, "report": report}
    except BaseException:
        for path in made:  # a failure leaves no folder behind either (the made ones, if still empty)
            with contextlib.suppress(OSError):
                os.rmdir(path)
        raise
    finally:
        undo()


def _missing_folders(folder):
    """The folders of ``folder``'s path that do not exist yet, deepest first."""
    missing = []
    while folder and not os.path.isdir(folder):
        missing.append(folder)
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return missing


def run_material(args):
    import json
    result = save_material_blend(args.input, args.output, method=args.method, params=args.param,
                                 rotation=args.rotation, shader=args.shader, name=args.name,
                                 overwrite=args.overwrite)
    print(f"wrote {result['blend']} (material '{result['material']}', lookup texture {result['lut']})")
    print("quality: " + json.dumps(result["report"], sort_keys=True))
    return 0


def demo_stage(out_dir, reference_path, measurement_path):
    """The ``demo`` stage of the extension: the demo material saved as ``<out_dir>/demo.blend``
    (lookup texture beside it), as ``material`` does."""
    result = save_material_blend(measurement_path, os.path.join(out_dir, "demo.blend"), name="demo_fabric",
                                 overwrite=True)   # the demo's own output folder
    print(f"demo: material '{result['material']}' in {result['blend']} (lookup texture {result['lut']})",
          file=sys.stderr)
    return result


# --- library ----------------------------------------------------------------------------------


def add_arguments_library(parser):
    from . import library
    library.add_arguments(parser)


def run_library(args):
    from . import library
    return library.run(args)


# --- build ------------------------------------------------------------------------------------

OPENEXR = "OpenEXR==3.5.3"
PYTHONS = ("3.11", "3.13")
# Blender platform -> pip --platform tag (pip takes wheels for older OS versions too)
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-x64": "macosx_11_0_x86_64",
    "macos-arm64": "macosx_11_0_arm64",
}
_COPY_IGNORE = shutil.ignore_patterns(".git", ".venv", "out", "dist", "wheels", "__pycache__", "*.pyc",
                                      ".pytest_cache", "*.zip", "*.blend1")


def builder_path():
    """Blender's extension builder inside the bpy wheel (facts §7)."""
    try:
        import importlib.util
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        spec = None
    candidates = []
    if spec is not None and spec.origin:
        base = os.path.dirname(spec.origin)
        candidates += [os.path.join(base, d, "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
                       for d in sorted(os.listdir(base)) if d[:1].isdigit()]
    for path in candidates:
        if os.path.isfile(path):
            return path
    raise BRDFSlicesError("Blender's extension builder (bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py) "
                          "was not found: install the bpy module (requirements.txt)")


def wheel_platforms(filename):
    """Blender platforms a wheel file serves, from its platform tag."""
    tag = filename[:-4].split("-")[-1]
    if tag.startswith("manylinux") and tag.endswith("x86_64"):
        return {"linux-x64"}
    if tag == "win_amd64":
        return {"windows-x64"}
    if tag.startswith("macosx"):
        return {"macos-x64", "macos-arm64"} if tag.endswith("universal2") else \
            {"macos-x64"} if tag.endswith("x86_64") else {"macos-arm64"} if tag.endswith("arm64") else set()
    return set()


def check_online_access():
    """Inside the Blender program, refuse to download when the user has disabled online access.

    (bpy as a Python module — the project's own launcher and tests — has no user preferences:
    its ``binary_path`` is empty and its ``online_access`` always off, so it is not asked.)"""
    bpy = sys.modules.get("bpy")
    app = getattr(bpy, "app", None)
    if app is not None and getattr(app, "binary_path", "") and not getattr(app, "online_access", True):
        raise BRDFSlicesError("online access is disabled in Blender's preferences (System > Network); "
                              "allow it, or put the OpenEXR wheels into the wheels folder yourself")


def fetch_wheels(folder, requirement=OPENEXR, pythons=PYTHONS, platforms=PLATFORMS):
    """Download the binary wheels of ``requirement`` (no dependencies: numpy is Blender's own)
    for every Python and platform into ``folder`` (kept between builds); returns their paths."""
    check_online_access()
    os.makedirs(folder, exist_ok=True)
    name, _, version = requirement.partition("==")
    wheels = []
    for python in pythons:
        prefix = f"{name.lower()}-{version}-cp{python.replace('.', '')}-"
        for blender_platform, pip_platform in platforms.items():
            def matching():
                return sorted(f for f in os.listdir(folder) if f.lower().startswith(prefix) and f.endswith(".whl")
                              and blender_platform in wheel_platforms(f))
            if not matching():
                cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:",
                       "--platform", pip_platform, "--python-version", python, "--implementation", "cp",
                       "-d", folder, "-q", requirement]
                print(f"build: fetching {requirement} for {blender_platform}, CPython {python}", file=sys.stderr)
                result = subprocess.run(cmd, capture_output=True, text=True)
                if result.returncode != 0 or not matching():
                    raise BRDFSlicesError(f"pip could not download {requirement} for {blender_platform} "
                                          f"(CPython {python}): {result.stderr.strip()[-500:]}")
            wheel = os.path.join(folder, matching()[-1])
            if wheel not in wheels:
                wheels.append(wheel)
    return wheels


def staged_manifest(manifest_text, wheel_names, platforms):
    """The committed manifest with ``platforms`` and ``wheels`` added (top-level keys, so they
    go before the first ``[table]``); the committed file is never edited."""
    lines = manifest_text.splitlines()
    top = [line.split("=")[0].strip() for line in lines if "=" in line and not line.startswith((" ", "\t"))]
    if "wheels" in top:
        raise BRDFSlicesError("blender_manifest.toml already lists wheels; the build adds them itself")
    extra = []
    if "platforms" not in top:
        extra.append("platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]")
    extra.append("wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheel_names) + "]")
    first_table = next((k for k, line in enumerate(lines) if line.strip().startswith("[")), len(lines))
    return "\n".join(lines[:first_table] + extra + [""] + lines[first_table:]) + "\n"


def build(output_dir, wheels_dir=None, source=ROOT):
    """Build the per-platform extension zips into ``output_dir``; returns their paths."""
    manifest = os.path.join(source, "blender_manifest.toml")
    if not os.path.isfile(manifest):
        raise BRDFSlicesError("no blender_manifest.toml", source)
    wheels_dir = wheels_dir or os.path.join(source, "wheels")
    wheels = fetch_wheels(wheels_dir)
    builder = builder_path()
    output_dir = os.path.abspath(output_dir)
    os.makedirs(output_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="brdfslices-build-") as tmp:
        stage = os.path.join(tmp, "brdf_slices")
        shutil.copytree(source, stage, ignore=_COPY_IGNORE, symlinks=False)
        os.makedirs(os.path.join(stage, "wheels"))
        for w in wheels:
            shutil.copy2(w, os.path.join(stage, "wheels"))
        with open(manifest, encoding="utf-8") as f:
            text = staged_manifest(f.read(), [os.path.basename(w) for w in wheels], list(PLATFORMS))
        with open(os.path.join(stage, "blender_manifest.toml"), "w", encoding="utf-8") as f:
            f.write(text)
        before = set(os.listdir(output_dir))
        for step in (["validate", stage], ["build", "--source-dir", stage, "--output-dir", output_dir,
                                            "--split-platforms"]):
            result = subprocess.run([sys.executable, builder, *step], capture_output=True, text=True)
            if result.returncode != 0:
                raise BRDFSlicesError(f"blender_ext.py {step[0]} failed:\n{result.stdout}{result.stderr}")
    zips = sorted(os.path.join(output_dir, f) for f in os.listdir(output_dir)
                  if f.endswith(".zip") and (f not in before or f.startswith("brdf_slices-")))
    for z in zips:
        result = subprocess.run([sys.executable, builder, "validate", z], capture_output=True, text=True)
        if result.returncode != 0:
            raise BRDFSlicesError(f"the built package does not validate:\n{result.stdout}{result.stderr}", z)
    return zips


def add_arguments_build(parser):
    parser.add_argument("-o", "--output", default=os.path.join(ROOT, "dist"), metavar="DIR",
                        help="folder for the zips (default: dist/)")
    parser.add_argument("--wheels", default=None, metavar="DIR",
                        help="folder of downloaded wheels, kept between builds (default: wheels/)")


def run_build(args):
    for z in build(args.output, args.wheels):
        print(z)
    return 0
