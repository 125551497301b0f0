"""What an artist saw in Blender, each fixed: a Mix Shader put after the BRDF Slices node was
unwired at the next light edit (the scene sync relinked the output), Reconstruct, Bake or Create
Material again threw away every node and link the user had added (the whole tree was rebuilt), the material an
import replaced in the active slot was gone after save and reload, and a .blend moved without its
lookup texture rendered magenta with no word from the extension.  One bpy
subprocess, a few seconds."""

import pytest

from extension_harness import make_data, run_script

pytestmark = pytest.mark.blender

SCRIPT = r"""
import sys
import bpy
from brdf_slices.operators import commands
from brdf_slices.shading import material as shading_material, sync
folder, meas = sys.argv[1:]
bpy.ops.wm.read_homefile(use_empty=False, use_factory_startup=True)
commands._ensure_registered()
R = {}
obj = bpy.context.active_object

def user_nodes(mat):
    # the artist's own nodes: a transparent mix after the shader, a colour node beside it
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    source = out.inputs["Surface"].links[0].from_socket
    mix = tree.nodes.new("ShaderNodeMixShader"); mix.name = "User Mix"
    clear = tree.nodes.new("ShaderNodeBsdfTransparent"); clear.name = "User Clear"
    tint = tree.nodes.new("ShaderNodeRGB"); tint.name = "User Tint"
    tree.links.new(source, mix.inputs[1])
    tree.links.new(clear.outputs[0], mix.inputs[2])
    tree.links.new(tint.outputs[0], clear.inputs["Color"])
    tree.links.new(mix.outputs[0], out.inputs["Surface"])
    mix.inputs["Fac"].default_value = 0.25
    return out

def state(mat, out):
    tree = mat.node_tree
    node = shading_material.brdf_node(mat)
    image = mat.brdf_slices.lut_image
    kept = all(n in tree.nodes for n in ("User Mix", "User Clear", "User Tint"))
    return {"kept": kept,
            "surface_from": out.inputs["Surface"].links[0].from_node.name,
            "mix_from": [l.from_node.name for l in tree.nodes["User Mix"].inputs[1].links] if kept else None,
            "tint_linked": kept and tree.nodes["User Clear"].inputs["Color"].is_linked,
            "fac": tree.nodes["User Mix"].inputs["Fac"].default_value if kept else None,
            "rotation": node.inputs["Rotation"].default_value,
            "image": image.name,
            "reads_image": (image.name in node.node_tree.name) if node.bl_idname == "ShaderNodeGroup"
                           else node.inputs["Lut"].default_value == bpy.path.abspath(image.filepath),
            "scene_group_image": image.name in tree.nodes["BRDF Slices Scene"].node_tree.get("brdf_slices_signature", "")
                                 if "BRDF Slices Scene" in tree.nodes else None}

# a two-channel file: refused before its reconstruction, naming the file, nothing left
two = folder + "/two.csv"
open(two, "w").write("# alpha = 180\n# beta = 180\nkind,theta_i,theta_v,phi_v,A,B\naxial,15,30,0,1,2\n")
counts = lambda: {c: len(getattr(bpy.data, c)) for c in ("materials", "images", "node_groups")}
before = counts()
try:
    bpy.ops.import_scene.brdf_slices(filepath=two)
    R["two"] = {"error": None}
except RuntimeError as error:
    R["two"] = {"error": str(error)}
R["two"]["same"] = counts() == before

# the artist's own material in the active slot: replaced by the import, kept in the file
own = obj.active_material
own.diffuse_color = (0.8, 0.1, 0.1, 1.0)
assert "FINISHED" in bpy.ops.import_scene.brdf_slices(filepath=meas)
R["replaced"] = {"slot": obj.active_material.name, "own_fake_user": own.use_fake_user}
bpy.ops.wm.save_as_mainfile(filepath=folder + "/own.blend")
bpy.ops.wm.open_mainfile(filepath=folder + "/own.blend")
commands._ensure_registered()
obj = bpy.context.active_object
R["replaced"]["after_reload"] = sorted(m.name for m in bpy.data.materials)

for shader in ("nodes", "osl"):
    assert "FINISHED" in bpy.ops.import_scene.brdf_slices(filepath=meas)
    mat = obj.active_material
    if shader == "osl":
        assert "FINISHED" in bpy.ops.brdf_slices.create_material(material=mat.name, shader="osl", rotation=0.4)
    else:
        shading_material.set_rotation(mat, 0.4)
    out = user_nodes(mat)
    r = R[shader] = {"built": state(mat, out)}
    bpy.data.lights[0].energy *= 2.0  # a light edit: the sync writes the material again
    sync.sync_material(mat, bpy.context.scene)
    r["light_edit"] = state(mat, out)
    old = mat.brdf_slices.lut_image.name
    r["reconstruct_ret"] = sorted(bpy.ops.brdf_slices.reconstruct(material=mat.name, method="linear"))
    r["reconstruct"] = state(mat, out)
    r["new_image"] = mat.brdf_slices.lut_image.name != old
    r["bake_ret"] = sorted(bpy.ops.brdf_slices.bake_lut(material=mat.name))
    r["bake"] = state(mat, out)
    # Create Material again (the same shader, another rotation): it rebuilt the whole tree
    r["create_ret"] = sorted(bpy.ops.brdf_slices.create_material(material=mat.name, shader=shader, rotation=0.4))
    out = shading_material._node(mat, "output", "ShaderNodeOutputMaterial")
    r["create"] = state(mat, out)
    r["user_output_kept"] = "User Tint" in mat.node_tree.nodes and len(
        [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]) == 1
    if shader == "nodes":  # a switch of shader kind keeps the user's nodes (the link from the scene node goes)
        r["switch_ret"] = sorted(bpy.ops.brdf_slices.create_material(material=mat.name, shader="osl"))
        r["switch_kept"] = sorted(n.name for n in mat.node_tree.nodes if n.name.startswith("User"))
        r["switch_surface"] = shading_material._node(mat, "output", "ShaderNodeOutputMaterial").inputs[
            "Surface"].links[0].from_node.name

# a .blend moved without its lookup texture (written next to it by `material`): magenta, and only
# Cycles' own "does not exist" line
import os, shutil
os.makedirs(folder + "/a"); os.makedirs(folder + "/b")
commands.save_material_blend(meas, folder + "/a/f.blend", name="moved")
shutil.copy(folder + "/a/f.blend", folder + "/b/f.blend")
bpy.ops.wm.open_mainfile(filepath=folder + "/b/f.blend")
commands._ensure_registered()
R["moved"] = {"missing": [(m.name, p) for m, p in sync.missing_luts(bpy.context.scene)]}
R["moved"]["bake"] = sorted(bpy.ops.brdf_slices.bake_lut(material="moved"))
R["moved"]["after_bake"] = [m.name for m, _ in sync.missing_luts(bpy.context.scene)]
result(R)
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_blender")
    files = make_data(folder / "data")
    r, proc = run_script(SCRIPT, [str(folder), files["meas_exr"]], folder / "user", folder / "tmp")
    return {**r, "stderr": proc.stderr, "folder": str(folder)}


@pytest.mark.parametrize("shader", ["nodes", "osl"])
def test_the_users_nodes_survive_light_edits_reconstruct_and_bake(results, shader):
    r = results[shader]
    assert r["reconstruct_ret"] == ["FINISHED"] and r["bake_ret"] == ["FINISHED"]
    assert r["new_image"]
    assert r["create_ret"] == ["FINISHED"] and r["user_output_kept"]
    for step in ("built", "light_edit", "reconstruct", "bake", "create"):
        s = r[step]
        assert s["kept"] and s["tint_linked"], step
        assert s["surface_from"] == "User Mix", step
        assert s["mix_from"] == ["BRDF Slices Scene" if shader == "nodes" else "Emission"], step
        assert abs(s["fac"] - 0.25) < 1e-6 and abs(s["rotation"] - 0.4) < 1e-6, step
        assert s["reads_image"], step
        if shader == "nodes":
            assert s["scene_group_image"], step
    if shader == "nodes":
        assert r["switch_ret"] == ["FINISHED"]
        assert r["switch_kept"] == ["User Clear", "User Mix", "User Tint"] and r["switch_surface"] == "User Mix"


def test_a_material_replaced_by_an_import_is_kept_in_the_file(results):
    """The import put its material into the active slot; the artist's material lost its last user
    and was gone after save and reload."""
    r = results["replaced"]
    assert r["slot"] == "fabric" and r["own_fake_user"]
    assert "Material" in r["after_reload"] and "fabric" in r["after_reload"]


def test_a_blend_moved_without_its_lookup_texture_says_so_and_bake_mends_it(results):
    r = results["moved"]
    path = results["folder"] + "/b/" + r["missing"][0][1].rsplit("/", 1)[-1]
    assert r["missing"] == [["moved", path]]
    assert f"material 'moved': its lookup texture {path} is missing" in results["stderr"]
    assert r["bake"] == ["FINISHED"] and r["after_bake"] == []


def test_a_two_channel_import_names_the_file_and_leaves_nothing(results):
    """It was reconstructed, then the bake failed with 'the LUT holds 1 or 3 channels; BRDF ... has 2'."""
    r = results["two"]
    assert r["error"] and f"{results['folder']}/two.csv: 2 value channels (A, B)" in r["error"]
    assert r["same"]
