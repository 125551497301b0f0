"""Scene benchmark (issue 11 item 7): the test scene against its exact direct-lighting reference.

    nice .venv/bin/python benchmarks/scene_bench.py [--size 96] [--samples 16,64,256]
        [--out docs/scene-bench.md] [--sheet docs/scene.png]
        [--runs eevee:nodes,...] [--materials NAME,...] [--eevee-filter PX] [--eevee-thickness M]

The scene is core.scene_render.TestScene (a plane under a ball; hard sun, point light, Blender's
``forest`` world box-downsampled to 64 × 32 at strength 0.3), built in Blender by
shading/test_scene.py.  The BRDF materials are lit the way a user's are: ``sync.sync_material``
(H4's sync: Light objects and the world captured from Blender).  For each material (brushed
steel, a red twill) and shader/engine (Cycles OSL, Cycles node group, EEVEE node group) it
reports the PSNR over the plane's pixels against ``core.scene_render.render_scene`` at each
sample count and the render time; a Principled BSDF (anisotropic, on the plane) and Cycles'
Diffuse BSDF (against the Lambertian reference: the scene's calibration) run in the same scene
at the same samples.  Times are of a render after a 1-sample warm-up (shader compilation
excluded), 0 bounces for every material (direct lighting).  Each configuration runs in its
own Blender process (EEVEE must, facts §7).  ``--eevee-filter`` (Film > Filter Size, default
``shading.scene.EEVEE_FILTER``) and ``--eevee-thickness`` (Raytracing > Screen Trace > Thickness,
default Blender's) vary EEVEE's settings; ``--runs`` and ``--materials`` pick configurations.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

MATERIALS = ("metal_brushed_steel", "fabric_twill_red")
SHORT = {"metal_brushed_steel": "steel", "fabric_twill_red": "twill"}
RUNS = [("cycles", "osl"), ("cycles", "nodes"), ("cycles", "principled"), ("cycles", "diffuse"),
        ("eevee", "principled"), ("eevee", "nodes")]
ALBEDO = (0.8, 0.6, 0.4)


def _isolate():
    for name in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR"):
        if not os.environ.get(name):
            os.environ[name] = tempfile.mkdtemp(prefix=f"scene-bench-{name.lower()}-")


def test_scene(size):
    from brdf_slices.core import envmap, scene_render
    return scene_render.TestScene(size=size).with_env(envmap.load_envmap("forest").downsample(64), 0.3)


def principled(name):
    import bpy
    mat = bpy.data.materials.new(name)
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.5, 0.2, 0.1, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.35
    bsdf.inputs["Anisotropic"].default_value = 0.8
    tangent = tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    tree.links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
    return mat


def worker(engine, shader, name, size, samples, work, out_json, options):
    """Render one configuration at every sample count; save pixels and times (wall and CPU)."""
    import numpy as np
    from brdf_slices.core import lut, models
    from brdf_slices.shading import material, nodes, scene as scene_module, sync, test_scene as tsm
    from brdf_slices.shading.scene import expose_bundled_modules
    expose_bundled_modules()
    if options.get("eevee_filter") is not None:
        scene_module.EEVEE_FILTER = float(options["eevee_filter"])  # set_engine reads it at every render
    ts = test_scene(size)
    if shader in ("osl", "nodes"):
        brdf = models.tabulate(models.demo_materials()[name], name=name)
        lut_path = os.path.join(work, f"{name}_lut.exr")
        lut.write_lut(lut_path, brdf)
        mat = material.build_material(f"Bench {name}", nodes.load_lut_image(lut_path), shader=shader)
    elif shader == "diffuse":
        mat = tsm.diffuse_material("Bench diffuse", ALBEDO)
    else:
        mat = principled("Bench principled")
    scene = tsm.build_test_scene(ts, mat, work, engine=engine)
    if options.get("eevee_thickness") is not None:
        scene.eevee.ray_tracing_options.screen_trace_thickness = float(options["eevee_thickness"])
    if shader in ("osl", "nodes"):
        sync.sync_material(mat, scene)
    result = {"times": {}, "cpu": {}, "warnings": list(getattr(sync, "last_warnings", lambda: [])())}
    tsm.render_test_scene(scene, os.path.join(work, "warmup.exr"), engine=engine, samples=1)
    for n in samples:
        out = os.path.join(work, f"{engine}-{shader}-{name}-{n}.exr")
        start, cpu = time.perf_counter(), time.process_time()
        pixels = tsm.render_test_scene(scene, out, engine=engine, samples=n)
        result["times"][str(n)] = time.perf_counter() - start
        result["cpu"][str(n)] = time.process_time() - cpu
        np.save(f"{out_json}.{n}.npy", pixels)
    with open(out_json, "w") as fh:
        json.dump(result, fh)


def timing_worker(size, samples, work, out_json, repeats=3):
    """Cycles render times of OSL, node group (brushed steel) and Principled BSDF on the plane,
    interleaved in one process and the fastest of ``repeats`` kept (the load of a shared machine
    drifts; interleaving exposes all three to the same): ``{"wall": ..., "cpu": ...}`` (CPU time
    of the process, all render threads)."""
    from brdf_slices.core import lut, models
    from brdf_slices.shading import material, nodes, sync, test_scene as tsm
    from brdf_slices.shading.scene import expose_bundled_modules
    expose_bundled_modules()
    name = MATERIALS[0]
    lut_path = os.path.join(work, f"{name}_lut.exr")
    lut.write_lut(lut_path, models.tabulate(models.demo_materials()[name], name=name))
    image = nodes.load_lut_image(lut_path)
    mats = {"principled": principled("Timing principled")}
    scene = tsm.build_test_scene(test_scene(size), mats["principled"], work)
    for shader in ("osl", "nodes"):
        mats[shader] = material.build_material(f"Timing {shader}", image, shader=shader)
        sync.sync_material(mats[shader], scene)
    plane = tsm.plane_object(scene)

    def render(shader, n):
        plane.data.materials.clear()
        plane.data.materials.append(mats[shader])
        start, cpu = time.perf_counter(), time.process_time()
        tsm.render_test_scene(scene, os.path.join(work, f"timing-{shader}.exr"), samples=n)
        return time.perf_counter() - start, time.process_time() - cpu

    for shader in mats:
        render(shader, 1)
    times = {kind: {shader: {} for shader in mats} for kind in ("wall", "cpu")}
    for n in samples:
        for _ in range(repeats):
            for shader in mats:
                for kind, t in zip(("wall", "cpu"), render(shader, n)):
                    times[kind][shader][str(n)] = min(t, times[kind][shader].get(str(n), t))
    with open(out_json, "w") as fh:
        json.dump(times, fh)


def _big(image, factor=2):
    """Nearest-neighbour enlargement for the contact sheet (labels need the width)."""
    import numpy as np
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


def psnr(image, reference, mask):
    import numpy as np
    a, r = image[mask].astype(np.float64), reference[mask].astype(np.float64)
    return 10.0 * np.log10(r.max() ** 2 / np.mean((a - r) ** 2))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=96)
    parser.add_argument("--samples", default="16,64,256")
    parser.add_argument("--out", default=None, help="write the markdown report here too")
    parser.add_argument("--sheet", default=None, help="write the contact sheet PNG here")
    parser.add_argument("--only-timing", action="store_true", help="only the interleaved Cycles timing table")
    parser.add_argument("--timeout", type=float, default=2400.0, help="seconds per configuration (default 2400)")
    parser.add_argument("--runs", default=None, help="engine:shader pairs to run (default: all of RUNS)")
    parser.add_argument("--materials", default=",".join(MATERIALS), help="BRDF materials (default: %(default)s)")
    parser.add_argument("--eevee-filter", type=float, default=None, help="EEVEE Film > Filter Size (px)")
    parser.add_argument("--eevee-thickness", type=float, default=None, help="EEVEE Screen Trace thickness (m)")
    parser.add_argument("--no-timing", action="store_true", help="skip the interleaved Cycles timing table")
    parser.add_argument("--worker", nargs=8, help=argparse.SUPPRESS)
    args = parser.parse_args()
    _isolate()
    samples = [int(s) for s in args.samples.split(",")]
    if args.worker:
        engine, shader, name, size, counts, work, out_json, options = args.worker
        counts = [int(s) for s in counts.split(",")]
        if shader == "timing":
            timing_worker(int(size), counts, work, out_json)
        else:
            worker(engine, shader, name, int(size), counts, work, out_json, json.loads(options))
        return 0
    runs = RUNS if args.runs is None else [tuple(r.split(":")) for r in args.runs.split(",")]
    unknown = [r for r in runs if r not in RUNS]
    if unknown:
        parser.error(f"unknown runs {unknown} (expected engine:shader of {RUNS})")
    materials = tuple(args.materials.split(","))
    options = json.dumps({"eevee_filter": args.eevee_filter, "eevee_thickness": args.eevee_thickness})
    import numpy as np
    import bpy  # noqa: F401  (the version for the report)
    from brdf_slices.core import models, scene_render
    ts = test_scene(args.size)
    refs = {}
    if not args.only_timing:
        refs = {name: scene_render.render_scene(models.tabulate(models.demo_materials()[name]), ts)
                for name in materials}
        refs["diffuse"] = scene_render.render_scene(scene_render.lambertian(ALBEDO), ts)
    results, images, timing = {}, {}, None
    with tempfile.TemporaryDirectory(prefix="scene-bench-") as work:
        timing_json = os.path.join(work, "timing.json")
        if not args.no_timing:
            proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", "cycles", "timing", "-",
                                   str(args.size), args.samples, work, timing_json, "{}"], capture_output=True,
                                  text=True, timeout=args.timeout)
            if proc.returncode == 0 and os.path.isfile(timing_json):
                with open(timing_json) as fh:
                    timing = json.load(fh)
            else:
                print(proc.stderr[-3000:], file=sys.stderr)
            print("timing", timing, file=sys.stderr)
        for engine, shader in ([] if args.only_timing else runs):
            names = materials if shader in ("osl", "nodes") else (shader,)
            for name in names:
                out_json = os.path.join(work, f"{engine}-{shader}-{name}.json")
                cmd = [sys.executable, os.path.abspath(__file__), "--worker", engine, shader, name, str(args.size),
                       args.samples, work, out_json, options]
                try:
                    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
                except subprocess.TimeoutExpired:
                    results[(engine, shader, name)] = f"timed out after {args.timeout:.0f} s"
                    print(engine, shader, name, results[(engine, shader, name)], file=sys.stderr)
                    continue
                if proc.returncode != 0 or not os.path.isfile(out_json):
                    print(proc.stderr[-3000:], file=sys.stderr)
                    results[(engine, shader, name)] = "failed"
                    continue
                with open(out_json) as fh:
                    results[(engine, shader, name)] = json.load(fh)
                for n in samples:
                    images[(engine, shader, name, n)] = np.load(f"{out_json}.{n}.npy", allow_pickle=False)
                print(engine, shader, name, results[(engine, shader, name)]["times"], file=sys.stderr)

    def base(engine, n):
        r = results.get((engine, "principled", "principled"))
        return r["times"][str(n)] if isinstance(r, dict) else None

    flags = "".join(f" {flag} {value}" for flag, value in (
        ("--runs", args.runs), ("--materials", None if materials == MATERIALS else args.materials),
        ("--eevee-filter", args.eevee_filter), ("--eevee-thickness", args.eevee_thickness),
        ("--out", args.out), ("--sheet", args.sheet)) if value is not None)
    flags += (" --only-timing" if args.only_timing else "") + (" --no-timing" if args.no_timing else "")
    lines = [f"# Scene benchmark: the test scene at {args.size}², against its exact direct lighting",
             "",
             f"Command: `nice .venv/bin/python benchmarks/scene_bench.py --size {args.size} --samples {args.samples}"
             + flags + "`  ",
             f"Blender {bpy.app.version_string}, {os.cpu_count()} CPUs (shared).  Scene: core.scene_render.TestScene "
             "(plane under a ball, hard sun, point light, `forest` 64 × 32 at strength 0.3); PSNR over the plane's "
             "pixels (peak = the reference's maximum there); times in seconds after a 1-sample warm-up, 0 bounces, "
             "wall (CPU of the process, all threads).",
             "",
             "| engine | shader | material | " + " | ".join(f"PSNR {n}" for n in samples) + " | "
             + " | ".join(f"time {n}" for n in samples) + " | × Principled (" + ", ".join(map(str, samples)) + ") |",
             "|---|---|---|" + "---|" * (3 * len(samples) - len(samples) + 1)]
    for engine, shader in ([] if args.only_timing else runs):
        for name in (materials if shader in ("osl", "nodes") else (shader,)):
            r = results.get((engine, shader, name))
            if not isinstance(r, dict):
                lines.append(f"| {engine} | {shader} | {name} | {r} |")
                continue
            ref, masks = refs.get(name, (None, None))
            cells = [f"{psnr(images[(engine, shader, name, n)], ref, masks['plane']):.1f} dB" if ref is not None else ""
                     for n in samples]
            times = [f"{r['times'][str(n)]:.2f} ({r['cpu'][str(n)]:.2f})" for n in samples]
            ratios = [f"{r['times'][str(n)] / base(engine, n):.2f}" if base(engine, n) and shader != "principled"
                      else "" for n in samples]
            label = "Lambertian (calibration)" if shader == "diffuse" else name
            lines.append(f"| {engine} | {shader} | {label} | " + " | ".join(cells) + " | " + " | ".join(times)
                         + " | " + ", ".join(x for x in ratios if x) + " |")
    if not args.no_timing:
        lines += ["", "Cycles render time, brushed steel, interleaved in one process (fastest of 3), wall (CPU):", "",
                  "| shader | " + " | ".join(f"{n} samples" for n in samples) + " | × Principled, wall | "
                  "× Principled, CPU |", "|---|" + "---|" * (len(samples) + 2)]
        if timing is None:
            lines.append("| failed |")
        else:
            wall, cpu = timing["wall"], timing["cpu"]
            for shader in ("osl", "nodes", "principled"):
                ratios = ["", ""] if shader == "principled" else [
                    ", ".join(f"{t[shader][str(n)] / t['principled'][str(n)]:.2f}" for n in samples)
                    for t in (wall, cpu)]
                lines.append(f"| {shader} | " + " | ".join(f"{wall[shader][str(n)]:.2f} s ({cpu[shader][str(n)]:.2f} s)"
                                                           for n in samples) + f" | {ratios[0]} | {ratios[1]} |")
    report = "\n".join(lines) + "\n"
    if args.sheet and not args.only_timing:
        from brdf_slices.shading.contact import contact_sheet
        n = 64 if 64 in samples else samples[-1]
        columns = [("cycles", "osl"), ("cycles", "nodes"), ("eevee", "nodes")]
        rows = []
        for name in materials:
            ref, masks = refs[name]
            row = [(_big(ref), "exact")]
            for engine, shader in columns:
                img = images.get((engine, shader, name, n))
                row.append((_big(img), f"{psnr(img, ref, masks['plane']):.1f} dB") if img is not None
                           else (_big(np.zeros_like(ref)), "failed"))
            rows.append(row)
        contact_sheet(args.sheet, rows, column_titles=["numpy reference", f"cycles osl {n}", f"cycles nodes {n}",
                                                       f"eevee nodes {n}"],
                      row_titles=[SHORT.get(name, name) for name in materials], exposure=-1.0)
    print(report)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
