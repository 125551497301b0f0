"""Render-time benchmark of the canonical preview (issue 4), with the accuracy of each shader.

    .venv/bin/python benchmarks/render_bench.py [--size 256] [--samples 16] [--out docs/render-bench.md]

For each engine/shader (Cycles node group, Cycles OSL, EEVEE node group) and, in the same run,
an anisotropic Principled BSDF in the same scene at the same samples, it renders the demo
fabric at SIZE² under the front sun and under an environment map (../shared's grace when
present, Blender's ``forest`` otherwise) and reports the render time (first render, which
includes shader compilation, and a second one) and, for the BRDF shaders, the PSNR against the
reference renderer.  Every configuration runs in its own Blender process (EEVEE must, facts §7).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

CONFIGS = [("cycles", "nodes", None), ("cycles", "osl", None), ("cycles", "principled", None),
           ("eevee", "nodes", None), ("eevee", "principled", None),
           ("cycles", "nodes", 1), ("cycles", "osl", 1), ("eevee", "nodes", 1)]
"""(engine, shader, samples): None = the --samples of the run; the BRDF shaders are deterministic
(no noise), so they are also timed at one sample."""


def _isolate():
    for name in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR"):
        if not os.environ.get(name):
            folder = tempfile.mkdtemp(prefix=f"render-bench-{name.lower()}-")
            os.environ[name] = folder


def worker(engine, shader, lighting, env_source, size, samples, work, out_json):
    import bpy
    from brdf_slices.core import lut, models
    from brdf_slices.core.envmap import load_envmap
    from brdf_slices.core.formats.exr import read_exr
    from brdf_slices.shading import material, nodes, scene
    import numpy as np
    brdf = models.tabulate(models.demo_fabric(), name="demo_fabric")
    env = load_envmap(env_source) if lighting == "env" else None
    light = "front" if lighting == "front" else None
    sc = scene.setup_preview_scene(size, samples, engine)
    out = os.path.join(work, f"{engine}-{shader}-{lighting}.exr")
    times = []
    if shader in ("nodes", "osl"):
        lut_path = os.path.join(work, "lut.exr")
        lut.write_lut(lut_path, brdf)
        image = nodes.load_lut_image(lut_path)
        mat = material.build_material("Bench", image, shader=shader,
                                      filtering="linear" if engine == "cycles" else "closest")
        for _ in range(2):
            start = time.perf_counter()
            pixels = scene.render_preview(mat, out, light=light, env=env, engine=engine, size=size, samples=samples,
                                          scene=sc)
            times.append(time.perf_counter() - start)
    else:
        mat = bpy.data.materials.new("Principled")
        tree = mat.node_tree
        bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
        bsdf.inputs["Base Color"].default_value = (0.5, 0.2, 0.1, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.35
        bsdf.inputs["Anisotropic"].default_value = 0.8
        tangent = tree.nodes.new("ShaderNodeTangent")
        tangent.direction_type = "UV_MAP"
        tree.links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
        sphere = sc.objects[f"{sc.name} Sphere"]
        sphere.data.materials.clear()
        sphere.data.materials.append(mat)
        for name in ("front", "left"):
            sc.objects[f"{sc.name} Sun {name}"].hide_render = name != light
        if env is not None:
            world = sc.world
            wt = world.node_tree
            tex = wt.nodes.new("ShaderNodeTexEnvironment")
            tex.image = bpy.data.images.load(env.source)
            bg = next(n for n in wt.nodes if n.bl_idname == "ShaderNodeBackground")
            wt.links.new(tex.outputs["Color"], bg.inputs["Color"])
            bg.inputs["Strength"].default_value = 1.0
        scene.set_engine(sc, engine, samples)
        sc.cycles.max_bounces = 4
        sc.render.filepath = out
        for _ in range(2):
            start = time.perf_counter()
            bpy.ops.render.render(write_still=True, scene=sc.name)
            times.append(time.perf_counter() - start)
        channels, _ = read_exr(out)
        pixels = np.stack([channels[c] for c in "RGB"], axis=-1)
    np.save(out_json + ".npy", pixels)
    with open(out_json, "w") as fh:
        json.dump({"engine": engine, "shader": shader, "lighting": lighting, "times": times}, fh)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--out", default=None, help="write the markdown report here too")
    parser.add_argument("--sheet", default=None, help="write a contact sheet PNG of the renders here")
    parser.add_argument("--env", default=None, help="environment file or studio-light name (default: grace, "
                                                    "else forest)")
    parser.add_argument("--worker", nargs=8, help=argparse.SUPPRESS)
    args = parser.parse_args()
    _isolate()
    if args.worker:
        engine, shader, lighting, env_source, size, samples, work, out_json = args.worker
        worker(engine, shader, lighting, env_source, int(size), int(samples), work, out_json)
        return 0
    import numpy as np
    import bpy  # the version for the report (every render runs in its own process)
    from brdf_slices.core import models, render
    from brdf_slices.core.envmap import load_envmap
    from brdf_slices.shading.commands import find_grace
    env_source = args.env or find_grace() or "forest"
    env = load_envmap(env_source)
    brdf = models.tabulate(models.demo_fabric(), name="demo_fabric")
    refs = {"front": render.render_preview(brdf, light="front", size=args.size),
            "env": render.render_preview(brdf, env=env, size=args.size)}
    rows, images = [], {}
    with tempfile.TemporaryDirectory(prefix="render-bench-") as work:
        for engine, shader, samples in CONFIGS:
            samples = samples or args.samples
            for lighting in ("front", "env"):
                out_json = os.path.join(work, f"{engine}-{shader}-{lighting}-{samples}.json")
                cmd = [sys.executable, os.path.abspath(__file__), "--worker", engine, shader, lighting, env_source,
                       str(args.size), str(samples), work, out_json]
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
                if proc.returncode != 0 or not os.path.isfile(out_json):
                    print(proc.stderr[-3000:], file=sys.stderr)
                    rows.append((engine, shader, samples, lighting, None, None, None))
                    continue
                with open(out_json) as fh:
                    result = json.load(fh)
                pixels = np.load(out_json + ".npy", allow_pickle=False)
                images[(engine, shader, samples, lighting)] = pixels
                value = render.psnr(pixels, refs[lighting]) if shader != "principled" else None
                rows.append((engine, shader, samples, lighting, result["times"][0], result["times"][1], value))
                print(rows[-1], file=sys.stderr)
    base = {(e, li): t2 for e, s, _, li, _, t2, _ in rows if s == "principled" and t2}
    lines = [f"# Render benchmark: canonical preview at {args.size}², {args.samples} samples",
             "",
             f"Command: `.venv/bin/python benchmarks/render_bench.py --size {args.size} --samples {args.samples}"
             + (f" --env {args.env}" if args.env else "") + "`  ",
             f"Blender {bpy.app.version_string}.  Material: demo fabric (core.models.demo_fabric).  "
             f"Environment: {env.name}.  Machine: {os.cpu_count()} CPUs.  Times in seconds (first render includes shader compilation).",
             "",
             "| engine | shader | samples | lighting | first render | second render | × Principled "
             f"({args.samples} samples) | PSNR vs reference |",
             "|---|---|---|---|---|---|---|---|"]
    for engine, shader, samples, lighting, t1, t2, value in rows:
        if t1 is None:
            lines.append(f"| {engine} | {shader} | {samples} | {lighting} | failed | | | |")
            continue
        ratio = f"{t2 / base[(engine, lighting)]:.2f}" if (engine, lighting) in base and shader != "principled" else ""
        psnr = f"{value:.1f} dB" if value is not None else ""
        lines.append(f"| {engine} | {shader} | {samples} | {lighting} | {t1:.2f} | {t2:.2f} | {ratio} | {psnr} |")
    report = "\n".join(lines) + "\n"
    if args.sheet:
        from brdf_slices.shading.contact import contact_sheet
        columns = [c for c in CONFIGS if c[2] is None]
        sheet = []
        for lighting in ("front", "env"):
            row = [(refs[lighting], "reference")]
            for engine, shader, _ in columns:
                img = images.get((engine, shader, args.samples, lighting))
                if img is None:
                    img = np.zeros_like(refs[lighting])
                label = (f"{render.psnr(img, refs[lighting]):.1f} dB" if shader != "principled" else "principled")
                row.append((img, label))
            sheet.append(row)
        contact_sheet(args.sheet, sheet, column_titles=["numpy ref"] + [f"{e} {s}" for e, s, _ in columns],
                      row_titles=["front", env.name])
    print(report)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
