"""CLI subcommands ``bake``, ``render``, ``reference-render`` and the shading stage of ``demo``.

``bake BRDF -o LUT.exr`` writes the lookup texture (:mod:`core.lut`).  ``render`` renders the
canonical preview in Blender (Cycles or EEVEE; node group or OSL); ``reference-render`` renders
the same scene with the numpy reference renderer (:mod:`core.render`).  INPUT is a full BRDF
(UTIA ``.bin``, mosaic ``.exr``, or a LUT ``.exr``) or a slice measurement, which is then
reconstructed with the default method.  Outputs ending in ``.png`` are 8-bit sRGB pictures to
look at; anything else is a linear float EXR.  bpy is imported inside ``run_render`` only.
"""

import math
import os
import shutil
import sys
import tempfile

import numpy as np

from ..core.errors import BRDFSlicesError

LIGHT_CHOICES = ("front", "left")


def load_brdf(path, method=None):
    """A TabulatedBRDF from ``path``: a LUT EXR, a full BRDF, or a measurement (reconstructed)."""
    from ..core import io, lut
    from ..core.brdf import TabulatedBRDF
    path = os.fspath(path)
    if path.lower().endswith(".exr") and os.path.isfile(path):
        from ..core.exr import is_exr_file, read_exr_header
        if is_exr_file(path) and str(read_exr_header(path).get("brdfSlices.layout", "")) == lut.LAYOUT:
            return lut.read_lut(path)
    data = io.read_any(path)
    if isinstance(data, TabulatedBRDF):
        return data
    from ..core.reconstruct import reconstruct
    return reconstruct(data, method)


def _say(text):
    print(f"brdfslices: {text}", file=sys.stderr)


# --- bake ---------------------------------------------------------------------------------------

def add_arguments_bake(parser):
    parser.add_argument("input", metavar="BRDF", help="full BRDF (.bin / mosaic .exr) or slice measurement")
    parser.add_argument("-o", "--output", required=True, metavar="LUT.exr", help="lookup texture to write")
    parser.add_argument("--method", default=None, help="reconstruction method for a measurement (default: auto)")


def run_bake(args):
    from ..core import lut
    if not args.output.lower().endswith(".exr"):
        raise BRDFSlicesError("the lookup texture must be an .exr file", args.output)
    brdf = load_brdf(args.input, args.method)
    lut.write_lut(args.output, brdf)
    _say(f"wrote {args.output} ({lut.LAYOUT}, {brdf.grid})")
    return 0


# --- the scene options shared by render and reference-render ----------------------------------

def _scene_arguments(parser):
    parser.add_argument("input", metavar="INPUT", help="full BRDF, LUT .exr, or slice measurement")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.exr|.png")
    parser.add_argument("--light", choices=LIGHT_CHOICES, default=None,
                        help="sun of irradiance 1: front (from the camera) or left (60° left); "
                             "default front unless --env is given")
    parser.add_argument("--env", default=None, metavar="FILE|NAME",
                        help="environment map (.hdr/.exr, lat-long or angular probe) or a bundled "
                             "Blender studio light by name (e.g. forest)")
    parser.add_argument("--env-strength", type=float, default=1.0)
    parser.add_argument("--env-lights", type=int, default=None,
                        help="median-cut lights for the environment (default: per shader)")
    parser.add_argument("--size", type=int, default=128, help="image side in pixels (default 128)")
    parser.add_argument("--tangent-rotation", type=float, default=0.0, metavar="DEG",
                        help="rotate the tangent about the normal (degrees)")
    parser.add_argument("--method", default=None, help="reconstruction method for a measurement (default: auto)")


def _scene_inputs(args):
    from ..core.envmap import load_envmap
    if args.size < 1 or args.size > 8192:
        raise BRDFSlicesError(f"--size {args.size} is outside 1..8192")
    env = load_envmap(args.env) if args.env else None
    light = args.light or (None if env is not None else "front")
    return light, env


def _write_image(path, pixels):
    from ..core.exr import write_exr
    from ..core.render import to_srgb8, write_png
    if path.lower().endswith(".png"):
        write_png(path, to_srgb8(pixels))
    else:
        write_exr(path, {c: pixels[..., i] for i, c in enumerate("RGB")})


def _check_output_folder(path):
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the output folder {folder} does not exist", path)


# --- reference-render ----------------------------------------------------------------------------

def add_arguments_reference_render(parser):
    _scene_arguments(parser)


def run_reference_render(args):
    from ..core import render
    _check_output_folder(args.output)
    light, env = _scene_inputs(args)
    brdf = load_brdf(args.input, args.method)
    kwargs = {} if args.env_lights is None else {"env_lights": args.env_lights}
    pixels = render.render_preview(brdf, light=light, env=env, size=args.size,
                                   tangent_rotation=args.tangent_rotation, env_strength=args.env_strength, **kwargs)
    if pixels.shape[-1] == 1:
        pixels = np.repeat(pixels, 3, axis=-1)
    _write_image(args.output, pixels)
    _say(f"wrote {args.output}")
    return 0


# --- render (Blender) ----------------------------------------------------------------------------

def add_arguments_render(parser):
    _scene_arguments(parser)
    parser.add_argument("--engine", choices=("cycles", "eevee"), default="cycles")
    parser.add_argument("--shader", choices=("nodes", "osl"), default="nodes")
    parser.add_argument("--samples", type=int, default=1,
                        help="samples per pixel (default 1: the shaders are deterministic)")


def render_brdf(brdf, out_path, light="front", env=None, engine="cycles", shader="nodes", size=128, samples=1,
                tangent_rotation=0.0, env_lights=None, env_strength=1.0, work_dir=None):
    """Bake ``brdf``, build its material and render the canonical preview in Blender.

    Returns the pixels (size, size, 3) float32, rows top-down; writes ``out_path`` (EXR).
    Node-group materials use linear filtering in Cycles and closest in EEVEE (docs/shading.md).
    """
    import bpy
    from ..core import lut
    from . import material, nodes, scene
    if shader == "osl" and engine != "cycles":
        raise BRDFSlicesError("the OSL shader renders with Cycles only (use --shader nodes for EEVEE)")
    own = work_dir is None
    work = work_dir or tempfile.mkdtemp(prefix="brdfslices-render-")
    try:
        lut_path = os.path.join(work, "lut.exr")
        lut.write_lut(lut_path, brdf)
        image = nodes.load_lut_image(lut_path)
        image.reload()
        filtering = "linear" if engine == "cycles" else "closest"
        if engine == "cycles" and shader == "osl":
            bpy.context.scene.render.engine = "CYCLES"
        mat = material.build_material("BRDF Slices Render", image, shader=shader,
                                      rotation=math.radians(tangent_rotation), tangent="uv", filtering=filtering)
        sc = scene.setup_preview_scene(size, samples, engine)
        return scene.render_preview(mat, out_path, light=light, env=env, engine=engine, size=size, samples=samples,
                                    env_lights=env_lights, env_strength=env_strength, scene=sc, lights_folder=work)
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)


def run_render(args):
    _check_output_folder(args.output)
    if args.samples < 1:
        raise BRDFSlicesError(f"--samples must be at least 1, got {args.samples}")
    light, env = _scene_inputs(args)
    brdf = load_brdf(args.input, args.method)
    work = tempfile.mkdtemp(prefix="brdfslices-render-")
    try:
        exr = args.output if not args.output.lower().endswith(".png") else os.path.join(work, "render.exr")
        pixels = render_brdf(brdf, exr, light=light, env=env, engine=args.engine, shader=args.shader,
                             size=args.size, samples=args.samples, tangent_rotation=args.tangent_rotation,
                             env_lights=args.env_lights, env_strength=args.env_strength, work_dir=work)
        if args.output.lower().endswith(".png"):
            _write_image(args.output, pixels)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    _say(f"wrote {args.output}")
    return 0


# --- demo stage ----------------------------------------------------------------------------------

def demo_stage(out_dir, reference_path, measurement_path, size=128):  # noqa: ARG001 (measurement unused)
    """The contact sheet of ``demo``: reference and each reconstruction under front, left and an
    environment (../shared's grace when present, Blender's ``forest`` otherwise), with PSNRs
    against the reference, rendered by the reference renderer (like the paper's Figs. 9, 10, 12)."""
    from ..core import io, render
    from ..core.envmap import load_envmap
    from ..core.reconstruct import METHODS
    from .contact import contact_sheet
    reference = io.read_brdf(reference_path)
    brdfs = [("reference", reference)]
    for method in METHODS:
        path = os.path.join(out_dir, f"reconstruction_{method}.bin")
        if os.path.isfile(path):
            brdfs.append((method, io.read_brdf(path)))
    env_path = find_grace()
    env = load_envmap(env_path or "forest")
    # 512 median-cut regions: ~60 dB from the dense quadrature, far below the methods' differences
    lightings = [("front", {"light": "front"}), ("left", {"light": "left"}), (env.name, {"env": env, "env_lights": 512})]
    rows = []
    for _, kwargs in lightings:
        ref_image = render.render_preview(reference, size=size, **kwargs)
        row = []
        for name, brdf in brdfs:
            image = ref_image if brdf is reference else render.render_preview(brdf, size=size, **kwargs)
            label = "reference" if brdf is reference else f"{render.psnr(image, ref_image):.1f} dB"
            row.append((image, label))
        rows.append(row)
    path = os.path.join(out_dir, "contact_sheet.png")
    contact_sheet(path, rows, column_titles=[name for name, _ in brdfs], row_titles=[n for n, _ in lightings])
    _say(f"demo: contact sheet {path}")
    return path


def find_grace():
    """``../shared/envmaps/grace.hdr`` beside the repository, or None (facts §8)."""
    here = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))  # the repository, through the link
    path = os.path.join(os.path.dirname(here), "shared", "envmaps", "grace.hdr")
    return path if os.path.isfile(path) else None
