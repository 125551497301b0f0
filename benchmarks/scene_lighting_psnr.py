"""PSNR of the scene-lit node group (Cycles) in the test scene against its exact reference.

    nice .venv/bin/python benchmarks/scene_lighting_psnr.py

core/scene_render.py's TestScene at 32², Blender's forest box-downsampled to 64 × 32 at 0.3,
sun and point light; four demo materials at 16 and 64 samples; PSNR over the plane's pixels.
"""

import os
import tempfile

MATERIALS = ("metal_brushed_steel", "fabric_twill_red", "fabric_silk_60", "metal_brushed_gold_40")


def main():
    for name in ("BLENDER_USER_RESOURCES", "XDG_CACHE_HOME", "TMPDIR"):
        os.environ.setdefault(name, tempfile.mkdtemp(prefix="scene-psnr-"))
    import numpy as np
    from brdf_slices.core import envmap, lut, models, scene_render as sr
    from brdf_slices.shading import material, nodes, sync, test_scene
    work = tempfile.mkdtemp(prefix="scene-psnr-")
    ts = sr.TestScene(size=32).with_env(envmap.load_envmap("forest").downsample(64), 0.3)
    for name in MATERIALS:
        brdf = models.tabulate(models.demo_materials()[name], name=name)
        path = os.path.join(work, f"{name}.exr")
        lut.write_lut(path, brdf)
        mat = material.build_material(f"PSNR {name}", nodes.load_lut_image(path))
        ref, masks = sr.render_scene(brdf, ts)
        plane = masks["plane"]
        for samples in (16, 64):
            scene = test_scene.build_test_scene(ts, mat, work, name="PSNR Scene", samples=samples)
            sync.sync_material(mat, scene)
            got = test_scene.render_test_scene(scene, os.path.join(work, "psnr.exr"), samples=samples)
            value = 10 * np.log10(ref[plane].max() ** 2 / np.mean((got[plane] - ref[plane]) ** 2))
            print(f"{name}: {samples} samples {value:.1f} dB", flush=True)


if __name__ == "__main__":
    main()
