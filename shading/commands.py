"""CLI subcommands ``bake``, ``render``, ``reference-render`` and the shading stage of ``demo``.

``bake BRDF -o LUT.exr`` writes the lookup texture (:mod:`core.lut`).  ``render`` renders the
canonical preview in Blender (Cycles or EEVEE; node group or OSL); ``reference-render`` renders
the same scene with the numpy reference renderer (:mod:`core.render`).  INPUT is a full BRDF
(UTIA ``.bin``, mosaic ``.exr``, or a LUT ``.exr``) or a slice measurement, which is then
reconstructed with the default method.  Outputs ending in ``.png`` are 8-bit sRGB pictures to
look at, ``.exr`` linear float EXR; any other name is refused (it was an EXR under that name).  A
one-channel BRDF is rendered in colour by both, reflecting each colour of the light.  bpy is
imported inside ``run_render`` only.
"""

import math
import os
import shutil
import sys
import tempfile

import numpy as np

from ..core.errors import BRDFSlicesError

LIGHT_CHOICES = ("front", "left")
METHOD_HELP = "reconstruction method for a measurement (default: the project's default, halfvector)"
IMAGE_TYPES = (".exr", ".png")


def load_brdf(path, method=None, bakeable=False):
    """A TabulatedBRDF from ``path``: a LUT EXR, a full BRDF, or a measurement (reconstructed);
    ``bakeable``: refuse, before reconstructing, channels a lookup texture cannot hold."""
    from ..core import io, lut
    from ..core.brdf import TabulatedBRDF
    path = os.fspath(path)
    if path.lower().endswith(".exr") and os.path.isfile(path):
        from ..core.formats.exr import is_exr_file, read_exr_header
        if is_exr_file(path) and str(read_exr_header(path).get("brdfSlices.layout", "")) == lut.LAYOUT:
            return lut.read_lut(path)
    data = io.read_any(path)
    if bakeable:
        check_bakeable(data, path)
    if isinstance(data, TabulatedBRDF):
        return data
    from ..core.reconstruct import reconstruct
    return reconstruct(data, method)


def import_blender():
    """``import bpy`` with Ctrl-C held back until it is done: Blender's start-up scripts swallow a
    KeyboardInterrupt and go on half set up (Cycles missing: a cascade of tracebacks, then a
    TypeError); the interrupt is raised after the import instead.  Returns the module."""
    import signal
    import sys as _sys
    if "bpy" in _sys.modules:
        return _sys.modules["bpy"]
    held = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    except ValueError:  # not the main thread: signals cannot be set there
        import bpy
        return bpy
    try:
        import bpy
    finally:   # a handler not set from Python reads as None: restore the default then
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
    if held:
        raise KeyboardInterrupt
    return bpy


def check_bakeable(data, path):
    """Refuse, naming the input file, a BRDF or measurement whose channels no lookup texture or
    image holds (1 or 3): bake and material failed after the reconstruction by an error naming
    neither, reference-render wrote a corrupt PNG (two channels under an RGB header)."""
    n = len(data.channels)
    if n not in (1, 3):
        raise BRDFSlicesError(f"{n} value channels ({', '.join(data.channels)}): lookup textures, Blender "
                              "materials and renders need 1 or 3 (grey or RGB)", path)
    return data


def _say(text):
    print(f"brdfslices: {text}", file=sys.stderr)


# --- bake ---------------------------------------------------------------------------------------

def add_arguments_bake(parser):
    parser.add_argument("input", metavar="BRDF", help="full BRDF (.bin / mosaic .exr) or slice measurement")
    parser.add_argument("-o", "--output", required=True, metavar="LUT.exr", help="lookup texture to write")
    parser.add_argument("--method", default=None, help=METHOD_HELP)


def run_bake(args):
    from ..core import io, lut
    if not args.output.lower().endswith(".exr"):
        raise BRDFSlicesError("the lookup texture must be an .exr file", args.output)
    io.check_not_input(args.output, args.input)
    brdf = load_brdf(args.input, args.method, bakeable=True)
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
    parser.add_argument("--method", default=None, help=METHOD_HELP)


def _scene_inputs(args):
    from ..core.envmap import load_envmap
    if args.size < 1 or args.size > 8192:
        raise BRDFSlicesError(f"--size {args.size} is outside 1..8192")
    env = load_envmap(args.env) if args.env else None
    light = args.light or (None if env is not None else "front")
    return light, env


def _write_image(path, pixels):
    from ..core.formats.exr import write_exr
    from ..core.render import to_srgb8, write_png
    if path.lower().endswith(".png"):
        write_png(path, to_srgb8(pixels))
    else:
        write_exr(path, {c: pixels[..., i] for i, c in enumerate("RGB")})


def _check_options(args):
    """The scene options' numbers (a NaN strength or an infinite rotation rendered a black or
    garbage picture with a numpy warning; a negative strength a negative light)."""
    if not (math.isfinite(args.env_strength) and args.env_strength >= 0):
        raise BRDFSlicesError(f"--env-strength must be a finite number ≥ 0, got {args.env_strength}")
    if not math.isfinite(args.tangent_rotation):
        raise BRDFSlicesError(f"--tangent-rotation must be a finite angle, got {args.tangent_rotation}")
    if args.env_lights is not None and args.env_lights < 1:
        raise BRDFSlicesError(f"--env-lights must be at least 1, got {args.env_lights}")


def _check_output(path, source):
    """Refuse, before any work, an output the command cannot write: a missing folder, a name
    that is neither .exr nor .png, or the input file itself."""
    from ..core.io import check_not_input
    check_not_input(path, source)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise BRDFSlicesError(f"the output folder {folder} does not exist", path)
    if not path.lower().endswith(IMAGE_TYPES):
        raise BRDFSlicesError("the output must be an .exr (linear float) or a .png (8-bit sRGB) image", path)


def _in_colour(brdf):
    """A one-channel BRDF as three equal channels (a view, no copy): under coloured light it
    reflects each colour, as the Blender render of its LUT does, instead of the light's luminance."""
    from ..core.brdf import TabulatedBRDF
    if brdf.n_channels != 1:
        return brdf
    values = np.broadcast_to(brdf.values, brdf.values.shape[:-1] + (3,))
    return TabulatedBRDF(brdf.grid, values, channels=("R", "G", "B"), name=brdf.name, units=brdf.units,
                         metadata=brdf.metadata)


# --- reference-render ----------------------------------------------------------------------------

def add_arguments_reference_render(parser):
    _scene_arguments(parser)


def run_reference_render(args):
    from ..core import render
    _check_output(args.output, args.input)
    _check_options(args)
    light, env = _scene_inputs(args)
    brdf = _in_colour(load_brdf(args.input, args.method, bakeable=True))
    kwargs = {} if args.env_lights is None else {"env_lights": args.env_lights}
    pixels = render.render_preview(brdf, light=light, env=env, size=args.size,
                                   tangent_rotation=args.tangent_rotation, env_strength=args.env_strength, **kwargs)
    _write_image(args.output, pixels)
    _say(f"wrote {args.output}")
    return 0


# --- render (Blender) ----------------------------------------------------------------------------

def add_arguments_render(parser):
    _scene_arguments(parser)
    parser.add_argument("--engine", choices=("cycles", "eevee"), default="cycles")
    parser.add_argument("--shader", choices=("nodes", "osl"), default="nodes")
    parser.add_argument("--samples", type=int, default=None,
                        help="samples per pixel (default: 1 on the preview sphere, where the shaders are "
                             "deterministic; the file's setting with --scene)")
    parser.add_argument("--scene", default=None, metavar="FILE.blend",
                        help="render the material on --object of this scene file with its camera, world "
                             "and lights (shadows included) instead of the preview sphere")
    parser.add_argument("--object", default=None, metavar="NAME", help="the object of --scene to put it on")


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


def render_in_scene(brdf, out_path, blend_path, object_name, shader="nodes", samples=None, tangent_rotation=0.0,
                    work_dir=None):
    """Render ``brdf`` on object ``object_name`` of the scene file ``blend_path`` with the file's
    camera, world and lights (scene lighting, issue 11); returns the pixels (rows top-down).

    Engine, resolution and sampling are the file's (``samples`` overrides them).  The render is
    written to ``out_path`` (EXR) atomically.  A scene without lights or world renders the
    material black with a one-line warning (:mod:`.sync`)."""
    import bpy
    from ..core import lut
    from . import material, nodes, sync
    from .scene import engine_id, render_to_exr
    blend_path = os.path.abspath(blend_path)
    if not os.path.isfile(blend_path) or not blend_path.lower().endswith(".blend"):
        raise BRDFSlicesError("not a .blend scene file", blend_path)
    bpy.ops.wm.open_mainfile(filepath=blend_path, load_ui=False)
    scene = bpy.context.scene
    obj = scene.objects.get(object_name or "")
    if obj is None or obj.type != "MESH":
        meshes = ", ".join(sorted(o.name for o in scene.objects if o.type == "MESH")) or "none"
        raise BRDFSlicesError(f"scene {scene.name!r} has no mesh object {object_name!r} (meshes: {meshes})",
                              blend_path)
    if scene.camera is None:
        raise BRDFSlicesError(f"scene {scene.name!r} has no camera", blend_path)
    if shader == "osl" and scene.render.engine != "CYCLES":
        raise BRDFSlicesError("the OSL shader renders with Cycles only (use --shader nodes)", blend_path)
    work = work_dir or tempfile.mkdtemp(prefix="brdfslices-render-")
    try:
        lut_path = os.path.join(work, "lut.exr")
        lut.write_lut(lut_path, brdf)
        image = nodes.load_lut_image(lut_path)
        image.reload()
        mat = material.build_material("BRDF Slices Render", image, shader=shader,
                                      rotation=math.radians(tangent_rotation), tangent="uv")
        if not obj.material_slots:
            obj.data.materials.append(mat)
        else:
            obj.material_slots[obj.active_material_index].material = mat
        if shader == "osl":
            scene.cycles.shading_system = True
        if samples is not None:
            scene.cycles.samples = int(samples)
            if scene.render.engine == engine_id("eevee"):
                scene.eevee.taa_render_samples = int(samples)
        sync.sync_material(mat, scene)
        for text in sync.last_warnings():
            _say(f"warning: {text}")
        if shader == "nodes" and not nodes.has_raycast():
            _say(f"warning: Blender {bpy.app.version_string} has no Raycast shader node (5.1+): the node group "
                 "renders without shadows; --shader osl has them")
        return render_to_exr(scene, out_path)
    finally:
        if work_dir is None:
            shutil.rmtree(work, ignore_errors=True)


def run_render(args):
    """``render``; a Ctrl-C during Blender's render is an interrupt after it, with no output (the
    render wrote the output and said 'wrote' with exit code 0)."""
    from ..core.cancel import Cancelled
    try:
        return _render(args)
    except Cancelled:
        raise KeyboardInterrupt from None


def _render(args):
    _check_output(args.output, args.input)
    _check_options(args)
    import_blender()
    if args.samples is not None and args.samples < 1:
        raise BRDFSlicesError(f"--samples must be at least 1, got {args.samples}")
    if args.scene is not None:
        if not args.object:
            raise BRDFSlicesError("--scene needs --object NAME (the object to put the material on)")
        brdf = load_brdf(args.input, args.method, bakeable=True)
        work = tempfile.mkdtemp(prefix="brdfslices-render-")
        try:
            exr = args.output if not args.output.lower().endswith(".png") else os.path.join(work, "render.exr")
            pixels = render_in_scene(brdf, exr, args.scene, args.object, shader=args.shader, samples=args.samples,
                                     tangent_rotation=args.tangent_rotation, work_dir=work)
            if args.output.lower().endswith(".png"):
                _write_image(args.output, pixels)
        finally:
            shutil.rmtree(work, ignore_errors=True)
        _say(f"wrote {args.output}")
        return 0
    args.samples = args.samples or 1
    light, env = _scene_inputs(args)
    brdf = load_brdf(args.input, args.method, bakeable=True)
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


# --- the scene demo (issue 11) -------------------------------------------------------------------

def drape_mesh(name, n=96, size=2.0):
    """A draped cloth from numpy: a square sheet of side ``size`` fallen over a low mound, with
    folds; UV map ``UVMap`` runs along the sheet's warp (u, along x) and weft (v, along y) in
    proportion to arc length, so the UV tangent is the warp direction."""
    import bpy
    s = np.linspace(-0.5, 0.5, n) * size
    x, y = np.meshgrid(s, s, indexing="xy")
    r2 = (x * x + y * y) / (0.45 * size) ** 2
    z = 0.55 * size * 0.5 * np.exp(-r2) + 0.03 * size * np.sin(9.0 * np.arctan2(y, x)) * np.clip(r2, 0, 1.5)
    verts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    # arc length along rows (u) and columns (v), normalised to the sheet
    du = np.concatenate([np.zeros((n, 1)), np.cumsum(np.linalg.norm(np.diff(verts.reshape(n, n, 3), axis=1), axis=-1),
                                                     axis=1)], axis=1)
    dv = np.concatenate([np.zeros((1, n)), np.cumsum(np.linalg.norm(np.diff(verts.reshape(n, n, 3), axis=0), axis=-1),
                                                     axis=0)], axis=0)
    uv = np.stack([du / du.max(), dv / dv.max()], axis=-1).reshape(-1, 2)
    idx = np.arange(n * n).reshape(n, n)
    faces = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], faces.tolist())
    mesh.uv_layers.new(name="UVMap").data.foreach_set("uv", uv[faces.ravel()].astype(np.float32).ravel())
    mesh.shade_smooth()
    mesh.validate()
    mesh.update()
    return mesh


def build_demo_scene(path, hdri="sunrise", size=(320, 240), samples=64):
    """Save the demo scene file: the draped cloth (``Cloth``), a ball beside it (the occluder),
    a ground plane, a world of Blender's bundled ``hdri`` and a sun, a camera; Cycles."""
    import bpy
    from ..core.envmap import studio_light_dir
    from .scene import build_sphere_mesh

    def diffuse_material(name, albedo):
        mat = bpy.data.materials.new(name)
        if mat.node_tree is None:
            mat.use_nodes = True  # Blender 4.5 makes new materials without nodes
        bsdf = mat.node_tree.nodes.get("Principled BSDF")
        bsdf.inputs["Base Color"].default_value = tuple(albedo) + (1.0,)
        bsdf.inputs["Roughness"].default_value = 1.0
        return mat

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    cloth = bpy.data.objects.new("Cloth", drape_mesh("Cloth"))
    ball = bpy.data.objects.new("Ball", build_sphere_mesh("Ball", 64, 32))
    ball.location, ball.scale = (1.05, -0.55, 0.4), (0.4, 0.4, 0.4)
    ground_mesh = bpy.data.meshes.new("Ground")
    ground_mesh.from_pydata([(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [], [(0, 1, 2, 3)])
    ground = bpy.data.objects.new("Ground", ground_mesh)
    ground.location.z = -0.01
    ground.data.materials.append(diffuse_material("Ground", (0.35, 0.35, 0.33)))
    ball.data.materials.append(diffuse_material("Ball", (0.7, 0.25, 0.2)))
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy, sun.data.angle = 3.0, math.radians(2.0)
    sun.rotation_euler = (math.radians(50.0), 0.0, math.radians(60.0))
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0.3, -4.4, 2.6), (math.radians(62.0), 0.0, math.radians(4.0))
    for obj in (cloth, ball, ground, sun, cam):
        scene.collection.objects.link(obj)
    scene.camera = cam
    world = bpy.data.worlds.new("Demo World")
    if world.node_tree is None:
        world.use_nodes = True
    scene.world = world
    tree = world.node_tree
    tex = tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(os.path.join(studio_light_dir(), f"{hdri}.exr"))
    mapping = tree.nodes.new("ShaderNodeMapping")
    coords = tree.nodes.new("ShaderNodeTexCoord")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(30.0))
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = size[0], size[1], 100
    scene.cycles.samples = samples
    scene.cycles.device = "CPU"
    scene.cycles.use_denoising = False
    scene.view_settings.view_transform = "Standard"
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path))
    return path


def demo_scene_stage(out_dir, reference_path, measurement_path=None, samples=64):  # noqa: ARG001
    """``demo``: the demo fabric on a draped cloth beside a ball, lit by a bundled HDRI world and a
    sun with shadows (Cycles; the node group, or OSL before Blender 5.1, whose node group has no
    shadows, facts §7): ``scene.png`` (and ``scene.blend``) in ``out_dir``."""
    from ..core import io
    from . import nodes
    blend = build_demo_scene(os.path.join(out_dir, "scene.blend"), samples=samples)
    brdf = io.read_brdf(reference_path)
    shader = "nodes" if nodes.has_raycast() else "osl"
    work = tempfile.mkdtemp(prefix="brdfslices-demo-")
    try:
        pixels = render_in_scene(brdf, os.path.join(work, "scene.exr"), blend, "Cloth", shader=shader,
                                 samples=samples, work_dir=work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    path = os.path.join(out_dir, "scene.png")
    _write_image(path, pixels)
    _say(f"demo: scene render {path}")
    return path
