"""Cancel headless (issue 13): SIGTERM while the multi-file import reconstructs its second file
keeps the first material and leaves nothing of the second; SIGTERM during the preview render
leaves the previous preview file and image as they were.  One bpy subprocess, a few seconds."""

import pytest

from extension_harness import make_data, run_script

pytestmark = pytest.mark.blender

SCRIPT = r"""
import hashlib, os, signal, sys, time
import bpy
from brdf_slices.operators import commands, paths, pipeline
from brdf_slices.shading import scene as shading_scene
folder, *names = sys.argv[1:]
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
commands._ensure_registered()
COLL = ("materials", "images", "node_groups", "objects", "meshes", "scenes", "worlds", "lights", "cameras")
counts = lambda: {c: len(getattr(bpy.data, c)) for c in COLL}
listing = lambda d: sorted(os.listdir(d)) if os.path.isdir(d) else []
R = {}

real_compute, calls = pipeline.compute_reconstruction, []
def compute(*args):  # (in the reconstruction thread) the user sends SIGTERM during the second file
    calls.append(1)
    if len(calls) == 2:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.3)
    return real_compute(*args)
pipeline.compute_reconstruction = compute
before, luts = counts(), listing(paths.lut_dir())
ret = bpy.ops.import_scene.brdf_slices(directory=folder, files=[{"name": n} for n in names], assign=False)
after = counts()
R["import"] = {"ret": sorted(ret), "added": {k: after[k] - before[k] for k in after if after[k] != before[k]},
               "materials": [m.name for m in bpy.data.materials], "new_luts": len(listing(paths.lut_dir())) - len(luts),
               "sigterm_restored": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL}
pipeline.compute_reconstruction = real_compute

mat = bpy.data.materials[0]
real_render = shading_scene.render_preview
def render(*args, **kw):
    out = real_render(*args, **kw)
    os.kill(os.getpid(), signal.SIGTERM)  # arrives while the render is being finished
    return out
def preview(cancel):
    shading_scene.render_preview = render if cancel else real_render
    before, files = counts(), listing(paths.preview_dir())
    try:
        ret = sorted(bpy.ops.brdf_slices.render_preview(material=mat.name, size=16, samples=1))
    finally:
        shading_scene.render_preview = real_render
    image = mat.brdf_slices.preview_image
    path = bpy.path.abspath(image.filepath) if image else None
    return {"ret": ret, "same_data": counts() == before, "files": listing(paths.preview_dir()), "before": files,
            "image": image.name if image else None,
            "sha": hashlib.sha256(open(path, "rb").read()).hexdigest() if path and os.path.isfile(path) else None}
R["preview_cancelled_first"] = preview(True)
R["preview"] = preview(False)
R["preview_cancelled_again"] = preview(True)
result(R)
"""


def test_sigterm_cancels_the_import_and_the_preview_leaving_nothing_half_made(tmp_path):
    make_data(tmp_path / "data")
    names = ["fabric_meas.csv", "fabric_full.bin", "fabric_mosaic.exr"]
    R, proc = run_script(SCRIPT, [tmp_path / "data", *names], tmp_path / "user", tmp_path / "tmp")
    imp = R["import"]
    assert imp["ret"] == ["FINISHED"] and imp["materials"] == ["fabric"], (imp, proc.stderr[-3000:])
    added = imp["added"]  # the first file only: its material, LUT image and shader node groups
    assert added["materials"] == 1 and added["images"] == 1 and set(added) <= {"materials", "images", "node_groups"}
    assert imp["new_luts"] == 1, imp
    assert imp["sigterm_restored"]
    out = proc.stdout + proc.stderr
    assert "Import cancelled (SIGTERM): kept 1 material(s): fabric; 2 file(s) not imported" in out, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    first, ok, again = R["preview_cancelled_first"], R["preview"], R["preview_cancelled_again"]
    assert first["ret"] == ["CANCELLED"] and first["same_data"] and first["image"] is None, first
    assert first["files"] == first["before"], first  # no preview file, no temporary file
    assert ok["ret"] == ["FINISHED"] and ok["image"] and ok["sha"], ok
    assert again["ret"] == ["CANCELLED"] and again["same_data"] and again["files"] == ok["files"], again
    assert again["image"] == ok["image"] and again["sha"] == ok["sha"]  # the previous preview, untouched
    assert "Preview of 'fabric' cancelled (SIGTERM); its previous preview is unchanged" in out
