"""Render time of the scene-lit node group against an anisotropic Principled BSDF (issue 11).

    nice .venv/bin/python benchmarks/scene_lighting_time.py [--size 64] [--samples 64]

Cycles, the test scene of core/scene_render.py (sun, point light, Blender's ``forest`` box-
downsampled to 64 × 32 at strength 0.3; 0 bounces), brushed steel through ``sync.sync_material``
on the plane, then a metallic anisotropic Principled BSDF on the same plane, each rendered twice
after a 1-sample warm-up; prints the times and the ratio of the fastest of each.
"""

import argparse
import os
import tempfile
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--samples", type=int, default=64)
    args = parser.parse_args()
    for name in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR"):
        os.environ.setdefault(name, tempfile.mkdtemp(prefix="scene-time-"))
    import bpy
    from brdf_slices.core import envmap, lut, models, scene_render as sr
    from brdf_slices.shading import material, nodes, sync, test_scene
    work = tempfile.mkdtemp(prefix="scene-time-")
    ts = sr.TestScene(size=args.size).with_env(envmap.load_envmap("forest").downsample(64), 0.3)
    lut.write_lut(os.path.join(work, "steel.exr"), models.tabulate(models.demo_materials()["metal_brushed_steel"]))
    brdf_mat = material.build_material("Time steel", nodes.load_lut_image(os.path.join(work, "steel.exr")))
    principled = bpy.data.materials.new("Time principled")
    if principled.node_tree is None:
        principled.use_nodes = True
    bsdf = principled.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = 0.35
    bsdf.inputs["Anisotropic"].default_value = 0.8
    bsdf.inputs["Metallic"].default_value = 1.0
    tangent = principled.node_tree.nodes.new("ShaderNodeTangent")
    tangent.direction_type = "UV_MAP"
    principled.node_tree.links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
    scene = test_scene.build_test_scene(ts, brdf_mat, work, samples=args.samples)
    sync.sync_material(brdf_mat, scene)
    plane = test_scene.plane_object(scene)
    times = {}
    out = os.path.join(work, "time.exr")
    for name, mat in (("node group", brdf_mat), ("principled", principled)) * 2:
        plane.data.materials[0] = mat
        test_scene.render_test_scene(scene, out, samples=1)
        start = time.perf_counter()
        test_scene.render_test_scene(scene, out, samples=args.samples)
        times.setdefault(name, []).append(time.perf_counter() - start)
    for name, values in times.items():
        print(f"{name}: {', '.join(f'{v:.2f} s' for v in values)}")
    print(f"ratio node group / principled: {min(times['node group']) / min(times['principled']):.2f} "
          f"({args.size}², {args.samples} samples, Cycles CPU, {bpy.app.version_string})")


if __name__ == "__main__":
    main()
