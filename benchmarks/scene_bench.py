"""Scene benchmark (issue 11 item 7): the test scene against its exact direct-lighting reference.

    nice .venv/bin/python benchmarks/scene_bench.py [--size 96] [--samples 16,64,256]
        [--out docs/scene-bench.md] [--sheet docs/scene.png]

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
own Blender process (EEVEE must, facts §7).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

MATERIALS = ("metal_brushed_steel", "fabric_twill_red")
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


def worker(engine, shader, name, size, samples, work, out_json):
    """Render one configuration at every sample count; save pixels and times."""
    import numpy as np
    from brdf_slices.core import lut, models
    from brdf_slices.shading import material, nodes, sync, test_scene as tsm
    from brdf_slices.shading.scene import expose_bundled_modules
    expose_bundled_modules()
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
    if shader in ("osl", "nodes"):
        sync.sync_material(mat, scene)
    result = {"times": {}, "warnings": list(getattr(sync, "last_warnings", lambda: [])())}
    tsm.render_test_scene(scene, os.path.join(work, "warmup.exr"), engine=engine, samples=1)
    for n in samples:
        out = os.path.join(work, f"{engine}-{shader}-{name}-{n}.exr")
        start = time.perf_counter()
        pixels = tsm.render_test_scene(scene, out, engine=engine, samples=n)
        result["times"][str(n)] = time.perf_counter() - start
        np.save(f"{out_json}.{n}.npy", pixels)
    with open(out_json, "w") as fh:
        json.dump(result, fh)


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
    parser.add_argument("--timeout", type=float, default=2400.0, help="seconds per configuration (default 2400)")
    parser.add_argument("--worker", nargs=7, help=argparse.SUPPRESS)
    args = parser.parse_args()
    _isolate()
    samples = [int(s) for s in args.samples.split(",")]
    if args.worker:
        engine, shader, name, size, counts, work, out_json = args.worker
        worker(engine, shader, name, int(size), [int(s) for s in counts.split(",")], work, out_json)
        return 0
    import numpy as np
    import bpy  # noqa: F401  (the version for the report)
    from brdf_slices.core import models, scene_render
    ts = test_scene(args.size)
    refs = {name: scene_render.render_scene(models.tabulate(models.demo_materials()[name]), ts)
            for name in MATERIALS}
    refs["diffuse"] = scene_render.render_scene(scene_render.lambertian(ALBEDO), ts)
    results, images = {}, {}
    with tempfile.TemporaryDirectory(prefix="scene-bench-") as work:
        for engine, shader in RUNS:
            names = MATERIALS if shader in ("osl", "nodes") else (shader,)
            for name in names:
                out_json = os.path.join(work, f"{engine}-{shader}-{name}.json")
                cmd = [sys.executable, os.path.abspath(__file__), "--worker", engine, shader, name, str(args.size),
                       args.samples, work, out_json]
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
                    images[(engine, shader, name, n)] = np.load(f"{out_json}.{n}.npy")
                print(engine, shader, name, results[(engine, shader, name)]["times"], file=sys.stderr)

    def base(engine, n):
        r = results.get((engine, "principled", "principled"))
        return r["times"][str(n)] if isinstance(r, dict) else None

    lines = [f"# Scene benchmark: the test scene at {args.size}², against its exact direct lighting",
             "",
             f"Command: `nice .venv/bin/python benchmarks/scene_bench.py --size {args.size} --samples {args.samples}"
             + (f" --out {args.out}" if args.out else "") + (f" --sheet {args.sheet}" if args.sheet else "") + "`  ",
             f"Blender {bpy.app.version_string}, {os.cpu_count()} CPUs (shared).  Scene: core.scene_render.TestScene "
             "(plane under a ball, hard sun, point light, `forest` 64 × 32 at strength 0.3); PSNR over the plane's "
             "pixels (peak = the reference's maximum there); times in seconds after a 1-sample warm-up, 0 bounces.",
             "",
             "| engine | shader | material | " + " | ".join(f"PSNR {n}" for n in samples) + " | "
             + " | ".join(f"time {n}" for n in samples) + " | × Principled (" + ", ".join(map(str, samples)) + ") |",
             "|---|---|---|" + "---|" * (3 * len(samples) - len(samples) + 1)]
    for engine, shader in RUNS:
        for name in (MATERIALS if shader in ("osl", "nodes") else (shader,)):
            r = results.get((engine, shader, name))
            if not isinstance(r, dict):
                lines.append(f"| {engine} | {shader} | {name} | {r} |")
                continue
            ref, masks = refs.get(name, (None, None))
            cells = [f"{psnr(images[(engine, shader, name, n)], ref, masks['plane']):.1f} dB" if ref is not None else ""
                     for n in samples]
            times = [f"{r['times'][str(n)]:.2f}" for n in samples]
            ratios = [f"{r['times'][str(n)] / base(engine, n):.2f}" if base(engine, n) and shader != "principled"
                      else "" for n in samples]
            label = "Lambertian (calibration)" if shader == "diffuse" else name
            lines.append(f"| {engine} | {shader} | {label} | " + " | ".join(cells) + " | " + " | ".join(times)
                         + " | " + ", ".join(x for x in ratios if x) + " |")
    report = "\n".join(lines) + "\n"
    if args.sheet:
        from brdf_slices.shading.contact import contact_sheet
        n = 64 if 64 in samples else samples[-1]
        columns = [("cycles", "osl"), ("cycles", "nodes"), ("eevee", "nodes")]
        rows = []
        for name in MATERIALS:
            ref, masks = refs[name]
            row = [(ref, "reference")]
            for engine, shader in columns:
                img = images.get((engine, shader, name, n))
                row.append((img, f"{psnr(img, ref, masks['plane']):.1f} dB") if img is not None
                           else (np.zeros_like(ref), "failed"))
            rows.append(row)
        contact_sheet(args.sheet, rows, column_titles=["numpy exact"] + [f"{e} {s} {n}" for e, s in columns],
                      row_titles=["steel", "twill"], exposure=-1.0)
    print(report)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
