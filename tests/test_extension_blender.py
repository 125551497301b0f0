"""The extension as a user gets it: install the built zip into a temporary user folder, run every
operator on real files (good and bad), save a .blend, reopen it in a fresh factory-settings
Blender process and check the material, the image and the stored measurement (issue 3).

Two Blender processes (subprocesses, so nothing leaks into the test process): the session
scenario and the reopen check.  The individual tests read their results.
"""

import os
import shutil

import pytest

from brdf_slices.core.reconstruct import DEFAULT_METHOD
from extension_harness import ADDON, built_zip, make_data, run_script

pytestmark = [pytest.mark.blender, pytest.mark.compat]

SCENARIO = r"""
import importlib, os, sys, glob
import bpy, addon_utils
zip_path, data_json, out_dir = sys.argv[1:4]
data = json.loads(open(data_json).read())
NAME = "ADDON"
R = {"errors": {}}
COLLECTIONS = ("materials", "images", "node_groups", "objects", "meshes", "texts", "worlds", "scenes")

def counts():
    return {c: len(getattr(bpy.data, c)) for c in COLLECTIONS}

bpy.ops.wm.read_factory_settings(use_empty=True)
R["install"] = sorted(bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                                enable_on_install=True))
R["enabled"] = NAME in bpy.context.preferences.addons
OPS = ("IMPORT_SCENE_OT_brdf_slices", "BRDF_SLICES_OT_reconstruct", "BRDF_SLICES_OT_bake_lut",
       "BRDF_SLICES_OT_create_material", "BRDF_SLICES_OT_render_preview", "BRDFSLICES_PT_material",
       "BRDFSLICES_PT_node_editor", "BRDFSLICES_FH_import")
R["ops"] = {name: hasattr(bpy.types, name) for name in OPS}
pkg = importlib.import_module(NAME)
paths = importlib.import_module(NAME + ".operators.paths")
storage = importlib.import_module(NAME + ".operators.storage")
shading_ready = importlib.util.find_spec(NAME + ".shading.material") is not None
R["shading_ready"] = shading_ready
lut_dir = paths.lut_dir()
R["lut_dir"] = lut_dir

def luts():
    return sorted(os.listdir(lut_dir)) if os.path.isdir(lut_dir) else []

def call(op, **kw):
    mod, name = op.split(".")
    try:
        return sorted(getattr(getattr(bpy.ops, mod), name)(**kw)), None
    except RuntimeError as e:
        return ["CANCELLED"], str(e)

# -- bad files first: nothing half-made
R["bad"] = {}
for key in ("bad_truncated_bin", "bad_text_exr", "bad_csv", "bad_lut", "bad_missing"):
    before, before_luts = counts(), luts()
    ret, err = call("import_scene.brdf_slices", filepath=data[key], build_material=shading_ready)
    R["bad"][key] = {"ret": ret, "error": err, "same_counts": counts() == before, "same_luts": luts() == before_luts}

# -- good files
R["good"] = {}
for key in ("meas_exr", "meas_csv", "brdf_bin", "brdf_exr"):
    names_before = {m.name for m in bpy.data.materials}
    ret, err = call("import_scene.brdf_slices", filepath=data[key], build_material=shading_ready)
    new = [m for m in bpy.data.materials if m.name not in names_before]
    info = {"ret": ret, "error": err, "materials": [m.name for m in new]}
    if new:
        m = new[0]
        s = m.brdf_slices
        info.update(kind=s.source_kind, method=s.method, has_data=storage.has_data(m),
                    lut=bool(s.lut_image), quality=s.quality_figures())
    R["good"][key] = info

# several files at once
folder = os.path.dirname(data["meas_exr"])
before = len(bpy.data.materials)
ret, err = call("import_scene.brdf_slices", directory=folder,
                files=[{"name": os.path.basename(data["meas_csv"])}, {"name": os.path.basename(data["bad_csv"])},
                       {"name": os.path.basename(data["brdf_bin"])}], build_material=False)
R["multi"] = {"ret": ret, "error": err, "new": len(bpy.data.materials) - before}

mat = bpy.data.materials[R["good"]["meas_exr"]["materials"][0]]
R["material"] = mat.name

# -- preferences: default method of new imports, LUT folder
p = bpy.context.preferences.addons[NAME].preferences
R["prefs_defaults"] = {"method": p.default_method, "lut_folder": p.lut_folder, "environment": p.environment}
p.default_method = "linear"
p.lut_folder = os.path.join(out_dir, "my_luts")
names_before = {m.name for m in bpy.data.materials}
ret, err = call("import_scene.brdf_slices", filepath=data["meas_csv"], build_material=shading_ready)
pref_mat = [m for m in bpy.data.materials if m.name not in names_before][0]
R["prefs_import"] = {"ret": ret, "error": err, "method": pref_mat.brdf_slices.method,
                     "luts": sorted(os.listdir(p.lut_folder)) if os.path.isdir(p.lut_folder) else [],
                     "lut_in_folder": bool(pref_mat.brdf_slices.lut_image) and
                     bpy.path.abspath(pref_mat.brdf_slices.lut_image.filepath).startswith(p.lut_folder)}
p.default_method = R["prefs_defaults"]["method"]
p.lut_folder = ""
prefs_mod = importlib.import_module(NAME + ".operators.prefs")
R["studio_lights"] = prefs_mod.studio_light_names()

# -- reconstruct with every method, and a parameter
methods = importlib.import_module(NAME + ".operators.methods")
R["reconstruct"] = {}
for method in methods.method_names():
    ret, err = call("brdf_slices.reconstruct", material=mat.name, method=method)
    R["reconstruct"][method] = {"ret": ret, "error": err, "stored_method": mat.brdf_slices.method,
                                "quality": mat.brdf_slices.quality_figures()}
mat.brdf_slices.params.hybrid.min_delta_theta = 60.0
ret, err = call("brdf_slices.reconstruct", material=mat.name, method="hybrid")
R["hybrid60"] = {"ret": ret, "quality": mat.brdf_slices.quality_figures()}
ret, err = call("brdf_slices.reconstruct", material=mat.name, method="auto",
                parameters='{"min_delta_theta": 60}')
R["params_json"] = {"ret": ret, "error": err, "stored": mat.brdf_slices.params.auto.min_delta_theta,
                    "quality": mat.brdf_slices.quality_figures()["params"]}
R["params_bad"] = [call("brdf_slices.reconstruct", material=mat.name, method="auto", parameters=p)
                   for p in ('{"width": 3}', "not json", '{"min_delta_theta": "x"}')]
mat.brdf_slices.params.auto.min_delta_theta = 30.0
no_data = bpy.data.materials.new("plain")
R["reconstruct_plain"] = call("brdf_slices.reconstruct", material="plain")
bpy.data.materials.remove(no_data)

# -- the background job behind the modal operator: cancel leaves the material unchanged
job = pipeline_mod = importlib.import_module(NAME + ".operators.pipeline")
before_method, before_quality = mat.brdf_slices.method, mat.brdf_slices.quality
job = pipeline_mod.ReconstructionJob(mat, "linear").start()
job.cancel()
job.wait(60)
try:
    job.finish()
    cancelled = "finished anyway"
except Exception as e:
    cancelled = str(e)
R["job_cancel"] = {"message": cancelled, "unchanged": (mat.brdf_slices.method, mat.brdf_slices.quality) ==
                   (before_method, before_quality)}
job = pipeline_mod.ReconstructionJob(mat, "stencil").start()
job.wait(60)
_, _, report = job.finish()
R["job_done"] = {"method": mat.brdf_slices.method, "report_method": report["method"]}
call("brdf_slices.reconstruct", material=mat.name, method="hybrid")

# -- the panel draws (with a recording stand-in for the layout: there is no UI here)
class Layout:
    def __init__(self, log):
        self.log = log
    def __getattr__(self, name):
        def record(*args, **kw):
            self.log.append((name, [str(a) for a in args], {k: str(v) for k, v in kw.items()}))
            return Layout(self.log)
        return record
    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
class Ctx:
    material = mat
    object = None
    active_object = None
    space_data = None
log = []
panel = importlib.import_module(NAME + ".operators.panel")
panel.draw_brdf_slices(Layout(log), Ctx())
importer_mod = importlib.import_module(NAME + ".operators.importer")
class Area:
    def __init__(self, t):
        self.type = t
class DropCtx:
    def __init__(self, t):
        self.area = Area(t)
fh = importer_mod.BRDFSLICES_FH_import
R["file_handler"] = {"extensions": fh.bl_file_extensions, "operator": fh.bl_import_operator,
                     "drop": {t: fh.poll_drop(DropCtx(t)) for t in ("VIEW_3D", "NODE_EDITOR", "IMAGE_EDITOR")}}
R["panel"] = {"labels": [a[0] for n, a, k in log if n == "label" and a] + [k.get("text") for n, a, k in log if n == "label" and "text" in k],
              "operators": [a[0] for n, a, k in log if n == "operator"],
              "props": [a[1] for n, a, k in log if n == "prop"]}

# -- bake: file, image, Non-Color, values equal to the reconstruction, reused when identical
pipeline = importlib.import_module(NAME + ".operators.pipeline")
core_lut = importlib.import_module(NAME + ".core.lut")
ret, err = call("brdf_slices.bake_lut", material=mat.name)
img = mat.brdf_slices.lut_image
n_images = len(bpy.data.images)
ret2, _ = call("brdf_slices.bake_lut", material=mat.name)
brdf = pipeline.result_brdf(mat)
back = core_lut.read_lut(bpy.path.abspath(img.filepath))
R["bake"] = {"ret": ret, "error": err, "ret2": ret2, "file": bpy.path.abspath(img.filepath),
             "exists": os.path.isfile(bpy.path.abspath(img.filepath)), "colorspace": img.colorspace_settings.name,
             "same_image_count": len(bpy.data.images) == n_images,
             "max_diff": float(abs(back.values - brdf.values.astype("float32")).max()),
             "size": list(img.size)}

packed = mat.copy()
packed.name = "packed copy"
ret3, err3 = call("brdf_slices.bake_lut", material=packed.name, pack=True)
R["bake"]["pack"] = {"ret": ret3, "error": err3, "packed": packed.brdf_slices.lut_image.packed_file is not None}
packed.brdf_slices.lut_image.unpack(method='REMOVE')
bpy.data.materials.remove(packed)

# -- material and preview (shading issue)
if shading_ready:
    ret, err = call("brdf_slices.create_material", material=mat.name, rotation=0.3)
    counts1 = counts()
    ret2, err2 = call("brdf_slices.create_material", material=mat.name, rotation=0.3)
    R["create_material"] = {"ret": ret, "error": err, "ret2": ret2, "error2": err2,
                            "reused": counts() == counts1, "use_nodes": mat.use_nodes,
                            "node_types": sorted({n.bl_idname for n in mat.node_tree.nodes})}
    osl_mat = mat.copy()
    ret3, err3 = call("brdf_slices.create_material", material=osl_mat.name, shader="osl")
    R["create_material"].update(osl=ret3, osl_error=err3, osl_osl=bpy.context.scene.cycles.shading_system,
                                osl_nodes=sorted({n.bl_idname for n in osl_mat.node_tree.nodes}))
    bpy.data.materials.remove(osl_mat)
    shading_material = importlib.import_module(NAME + ".shading.material")
    R["create_material"]["rotation"] = shading_material.brdf_node(mat).inputs["Rotation"].default_value
    before = counts()
    ret, err = call("brdf_slices.render_preview", material=mat.name, size=32, samples=1)
    p = mat.brdf_slices.preview_image
    after = counts()
    R["preview"] = {"ret": ret, "error": err, "image": bool(p), "size": list(p.size) if p else None,
                    "max": max(p.pixels[:]) if p else None,
                    "only_image_added": {k: after[k] - before[k] for k in after if after[k] != before[k]}}

# -- a new reconstruction re-bakes and rebuilds the shader on the new texture, keeping its settings
if shading_ready:
    old_lut = mat.brdf_slices.lut_image.name
    ret, err = call("brdf_slices.reconstruct", material=mat.name, method="linear")
    node = shading_material.brdf_node(mat)
    R["refresh"] = {"ret": ret, "error": err, "new_lut": mat.brdf_slices.lut_image.name != old_lut,
                    "group_uses_new": mat.brdf_slices.lut_image.name in node.node_tree.name,
                    "rotation": node.inputs["Rotation"].default_value}
    call("brdf_slices.reconstruct", material=mat.name, method="hybrid")

# -- damaged stored data is reported, not crashed on
broken = mat.copy()
broken["brdf_slices_data"]["slice_count"] = [1, 2, 3]
R["damaged"] = call("brdf_slices.reconstruct", material=broken.name)
bpy.data.materials.remove(broken)

# -- enable / disable / re-enable in one process
addon_utils.disable(NAME, default_set=True)
R["disabled"] = {"ops": any(hasattr(bpy.types, name) for name in OPS), "prop": hasattr(bpy.types.Material, "brdf_slices"),
                 "data_kept": "brdf_slices_data" in mat.keys()}
addon_utils.enable(NAME, default_set=True)
addon_utils.disable(NAME, default_set=True)
addon_utils.enable(NAME, default_set=True)
ret, err = call("brdf_slices.reconstruct", material=mat.name)
R["reenabled"] = {"ops": all(hasattr(bpy.types, name) for name in OPS), "reconstruct": ret, "error": err,
                  "method": mat.brdf_slices.method,
                  "param": mat.brdf_slices.params.hybrid.min_delta_theta}

mat.brdf_slices.method = "stencil"
blend = os.path.join(out_dir, "scene.blend")
bpy.ops.wm.save_as_mainfile(filepath=blend)
R["blend"] = blend
R["lut_file"] = bpy.path.abspath(mat.brdf_slices.lut_image.filepath)

# -- the command-line handler (blender -c brdf_slices ...) runs cli.main; last, as `material`
# starts from an empty file
handler = importlib.import_module(NAME + ".operators.cli_handler")
R["cli_registered"] = len(handler._handles) == 1
R["cli_help"] = handler.handle(["--help"])
R["cli_material"] = handler.handle(["material", data["meas_exr"], "-o", os.path.join(out_dir, "cli", "c.blend")])
R["cli_bad"] = handler.handle(["material", data["bad_csv"], "-o", os.path.join(out_dir, "cli", "d.blend")])
R["cli_files"] = sorted(os.listdir(os.path.join(out_dir, "cli")))
R["still_enabled"] = NAME in bpy.context.preferences.addons and hasattr(bpy.types, OPS[1])
result(R)
""".replace("ADDON", ADDON)

REOPEN = r"""
import importlib, os, sys
import numpy as np
import bpy, addon_utils
blend, name, meas_path = sys.argv[1:4]
NAME = "ADDON"
R = {}
bpy.ops.wm.read_factory_settings(use_empty=True)
R["enabled_before"] = NAME in bpy.context.preferences.addons
bpy.ops.wm.open_mainfile(filepath=blend)
mat = bpy.data.materials.get(name)
R["material"] = mat is not None
# the stored data, read without the extension (plain ID properties)
from brdf_slices.operators import storage
from brdf_slices.core import io
stored = storage.load(mat)
original = io.read_measurement(meas_path)
R["stored_type"] = type(stored).__name__
R["stored_equal"] = bool(np.array_equal(stored.samples(), original.samples())
                         and stored.alpha == original.alpha and stored.beta == original.beta
                         and stored.pairs == original.pairs)
# Blender 5 keeps bpy.props data apart from custom properties: without the extension only the
# custom property with the measurement, the image and the nodes are visible
luts = [bpy.data.images.get(mat.get("brdf_slices_lut", ""))]  # the image shading.material names
luts = [i for i in luts if i is not None and "brdf_slices_theta" in i]
R["image"] = len(luts) == 1
if luts:
    img = luts[0]
    R["image_colorspace"] = img.colorspace_settings.name
    R["image_file_exists"] = os.path.isfile(bpy.path.abspath(img.filepath))
    R["image_size"] = list(img.size)
    px = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    R["image_max"] = float(px.reshape(-1, 4)[:, :3].max())
R["use_nodes"] = mat.use_nodes
R["node_types"] = sorted({n.bl_idname for n in mat.node_tree.nodes}) if mat.node_tree else []
R["groups"] = sorted(g.name for g in bpy.data.node_groups)

# the extension again (installed in this user folder), without the original file
os.remove(meas_path)
addon_utils.enable(NAME, default_set=True)
st = mat.brdf_slices
R["method_name"] = st.method
R["hybrid_param"] = st.params.hybrid.min_delta_theta
R["quality"] = st.quality_figures().get("method")
R["lut_pointer"] = st.lut_image is not None and st.lut_image.name == luts[0].name
try:
    R["reconstruct_after_reopen"] = sorted(bpy.ops.brdf_slices.reconstruct(material=name, method="linear"))
    R["method_after"] = mat.brdf_slices.method
except RuntimeError as e:
    R["reconstruct_after_reopen"] = str(e)
result(R)
""".replace("ADDON", ADDON)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("ext")
    zip_path = built_zip(root / "dist")
    data = make_data(root / "data")
    data_json = root / "data.json"
    import json
    data_json.write_text(json.dumps(data))
    out = root / "out"
    out.mkdir()
    R, proc = run_script(SCENARIO, [zip_path, data_json, out], root / "user", root / "tmp")
    return {"R": R, "root": root, "data": data, "output": proc.stdout + proc.stderr, "out": out}


def test_installs_and_registers(session):
    R = session["R"]
    assert R["install"] == ["FINISHED"]
    assert R["enabled"]
    assert all(R["ops"].values()), R["ops"]
    assert R["lut_dir"].startswith(str(session["root"] / "user")), "user data must stay in the user folder"
    assert os.sep + os.path.join("extensions", ".user", "user_default", "brdf_slices") in R["lut_dir"]


@pytest.mark.parametrize("key", ["bad_truncated_bin", "bad_text_exr", "bad_csv", "bad_lut", "bad_missing"])
def test_bad_file_leaves_nothing(session, key):
    bad = session["R"]["bad"][key]
    assert bad["ret"] == ["CANCELLED"]
    assert bad["error"] and os.path.basename(session["data"][key]) in bad["error"], bad["error"]
    assert bad["same_counts"] and bad["same_luts"]


@pytest.mark.parametrize("key,kind", [("meas_exr", "MEASUREMENT"), ("meas_csv", "MEASUREMENT"),
                                      ("brdf_bin", "BRDF"), ("brdf_exr", "BRDF")])
def test_good_files_import(session, key, kind):
    good = session["R"]["good"][key]
    assert good["ret"] == ["FINISHED"], good["error"]
    assert len(good["materials"]) == 1
    assert good["kind"] == kind and good["has_data"]
    if session["R"]["shading_ready"]:
        assert good["lut"]
        assert good["quality"]["method"] == (DEFAULT_METHOD if kind == "MEASUREMENT" else "tabulated")


def test_several_files_at_once_skip_only_the_bad_one(session):
    multi = session["R"]["multi"]
    assert multi["ret"] == ["FINISHED"]
    assert multi["new"] == 2
    assert multi["error"] is None  # a warning, not an error: the other two were imported
    assert any("Warning" in line and "garbage.csv" in line for line in session["output"].splitlines())


def test_reconstruct_every_method(session):
    R = session["R"]
    assert set(R["reconstruct"]) >= {"linear", "stencil", "hybrid", "auto"}
    for method, rec in R["reconstruct"].items():
        assert rec["ret"] == ["FINISHED"], rec["error"]
        assert rec["stored_method"] == method
        q = rec["quality"]
        assert q["method"] == method and q["sample_residual"] < 1e-6 and q["subspaces_covered"] == 36
        assert q["selfcheck_uncertainty_db"] > 0 and "PSNR" in q["selfcheck_note"]
        assert q["selfcheck_held_out_psnr_db"] <= q["selfcheck_psnr_db"]
    assert R["reconstruct"]["linear"]["quality"].get("stencil_subspaces") is None
    assert R["reconstruct"]["hybrid"]["quality"]["stencil_subspaces"] > \
        R["hybrid60"]["quality"]["stencil_subspaces"] > 0
    assert R["hybrid60"]["quality"]["params"] == {"min_delta_theta": 60.0}
    assert R["params_json"]["ret"] == ["FINISHED"], R["params_json"]["error"]
    assert R["params_json"]["stored"] == 60.0 and R["params_json"]["quality"]["min_delta_theta"] == 60.0
    for ret, err in R["params_bad"]:
        assert ret == ["CANCELLED"] and err
    ret, err = R["reconstruct_plain"]
    assert ret == ["CANCELLED"] and "plain" in err


def test_reconstruction_job_cancel_and_finish(session):
    R = session["R"]
    assert "cancelled" in R["job_cancel"]["message"] and R["job_cancel"]["unchanged"]
    assert R["job_done"] == {"method": "stencil", "report_method": "stencil"}


def test_file_handler_accepts_drops_on_viewport_and_shader_editor(session):
    fh = session["R"]["file_handler"]
    assert fh["operator"] == "import_scene.brdf_slices"
    assert set(fh["extensions"].split(";")) == {".bin", ".exr", ".csv"}
    assert fh["drop"] == {"VIEW_3D": True, "NODE_EDITOR": True, "IMAGE_EDITOR": False}


def test_panel_draws_summary_method_parameters_buttons_quality(session):
    panel = session["R"]["panel"]
    text = "\n".join(panel["labels"])
    assert "21 elevation pairs, 36 slices" in text and "α 180°, β 180°" in text and "samples" in text
    assert "Anisotropy score" in text and "Quality" in text and "Sample Residual" in text
    assert panel["operators"] == ["brdf_slices.reconstruct", "brdf_slices.bake_lut",
                                  "brdf_slices.create_material", "brdf_slices.render_preview"]
    assert "method" in panel["props"] and "min_delta_theta" in panel["props"]


def test_bake_writes_non_color_exr_equal_to_reconstruction(session):
    bake = session["R"]["bake"]
    assert bake["ret"] == ["FINISHED"] and bake["ret2"] == ["FINISHED"], bake["error"]
    assert bake["exists"] and bake["file"].endswith(".exr")
    assert bake["colorspace"] == "Non-Color"
    assert bake["same_image_count"], "baking again must reuse the image"
    assert bake["max_diff"] == 0.0
    assert bake["size"] == [6 * 50, 6 * 50]
    assert bake["pack"]["ret"] == ["FINISHED"] and bake["pack"]["packed"], bake["pack"]["error"]


def test_create_material_and_preview(session):
    R = session["R"]
    if not R["shading_ready"]:
        pytest.skip("shading/material.py is not there yet (issue 4)")
    cm = R["create_material"]
    assert cm["ret"] == ["FINISHED"] and cm["ret2"] == ["FINISHED"], (cm["error"], cm["error2"])
    assert cm["reused"], "a second create_material must not duplicate node groups or images"
    assert cm["use_nodes"]
    assert abs(cm["rotation"] - 0.3) < 1e-6
    assert cm["osl"] == ["FINISHED"], cm["osl_error"]
    assert "ShaderNodeScript" in cm["osl_nodes"] and cm["osl_osl"]
    assert R["preview"]["ret"] == ["FINISHED"], R["preview"]["error"]
    assert R["preview"]["size"] == [32, 32] and R["preview"]["max"] > 0
    assert R["preview"]["only_image_added"] == {"images": 1}, "the preview scene must not stay in the file"


def test_reconstruct_refreshes_the_shader(session):
    R = session["R"]
    if not R["shading_ready"]:
        pytest.skip("shading/material.py is not there yet (issue 4)")
    assert R["refresh"]["ret"] == ["FINISHED"], R["refresh"]["error"]
    assert R["refresh"]["new_lut"] and R["refresh"]["group_uses_new"]
    assert abs(R["refresh"]["rotation"] - 0.3) < 1e-6


def test_damaged_stored_data_is_an_error(session):
    ret, err = session["R"]["damaged"]
    assert ret == ["CANCELLED"] and "damaged" in err and "fabric" in err


def test_disable_and_reenable(session):
    R = session["R"]
    assert R["disabled"] == {"ops": False, "prop": False, "data_kept": True}
    assert R["reenabled"]["ops"] and R["reenabled"]["reconstruct"] == ["FINISHED"], R["reenabled"]["error"]
    assert R["reenabled"]["method"] == "hybrid" and R["reenabled"]["param"] == 60.0


def test_preferences(session):
    R = session["R"]
    assert R["prefs_defaults"] == {"method": DEFAULT_METHOD, "lut_folder": "", "environment": "forest"}
    pi = R["prefs_import"]
    assert pi["ret"] == ["FINISHED"], pi["error"]
    assert pi["method"] == "linear"
    if R["shading_ready"]:
        assert pi["lut_in_folder"] and len(pi["luts"]) == 1
    assert {"forest", "studio", "city"} <= set(R["studio_lights"])


def test_cli_handler(session):
    R = session["R"]
    assert R["cli_registered"]
    assert R["cli_help"] == 0
    assert R["cli_material"] == 0 and R["cli_bad"] == 1
    assert "c.blend" in R["cli_files"] and "d.blend" not in R["cli_files"]
    assert R["still_enabled"]


@pytest.fixture(scope="module")
def reopened(session):
    R = session["R"]
    root = session["root"]
    meas = root / "moved_meas.exr"
    shutil.copy(session["data"]["meas_exr"], meas)
    # the scenario imported data["meas_exr"]; the reopen check compares with (then deletes) a copy
    result, proc = run_script(REOPEN, [R["blend"], R["material"], meas], root / "user", root / "tmp2")
    return result


def test_reopen_in_factory_blender(reopened):
    R = reopened
    assert not R["enabled_before"]
    assert R["material"]
    assert R["stored_type"] == "SliceMeasurement" and R["stored_equal"]
    assert R["image"] and R["image_colorspace"] == "Non-Color" and R["image_file_exists"]
    assert R["image_size"] == [300, 300] and R["image_max"] > 0
    assert R["use_nodes"] and "ShaderNodeGroup" in R["node_types"] and "ShaderNodeEmission" in R["node_types"]
    # settings (bpy.props) come back with the extension
    assert R["method_name"] == "stencil"
    assert R["hybrid_param"] == 60.0
    assert R["quality"] == "auto" or R["quality"]
    assert R["lut_pointer"]


def test_reconstruct_after_reopen_without_original_file(reopened):
    assert reopened["reconstruct_after_reopen"] == ["FINISHED"]
    assert reopened["method_after"] == "linear"

