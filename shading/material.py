"""Materials that render a tabulated BRDF: the node group or the OSL shader, into an Emission.

:func:`build_material` makes (or rebuilds in place) a material whose surface is
``Emission(strength 1, colour = Σ lights f · E · cos θi)`` computed by the node group of
:mod:`.nodes` or by the OSL script of :mod:`.osl`; :func:`set_material_environment` adds
environment lighting; :func:`.nodes.drive_sun` (or :func:`drive_suns`) ties the sun inputs to
Sun objects.  bpy is imported inside the functions only.
"""

import json

from ..core.errors import BRDFSlicesError
from . import nodes as _nodes

__all__ = ["SHADERS", "TANGENTS", "build_material", "relink_lut", "brdf_node", "drive_suns",
           "set_material_environment", "set_rotation"]

SHADERS = ("nodes", "osl")
TANGENTS = ("uv", "meridian")
_MAIN = "BRDF Slices"
_ENV = "BRDF Slices Environment"


def build_material(name, lut_image, shader="nodes", rotation=0.0, tangent="uv", filtering="closest",
                   uv_map=""):
    """A material ``name`` rendering LUT ``lut_image`` (a bpy image, see :func:`.nodes.load_lut_image`).

    ``shader``: ``"nodes"`` (Cycles and EEVEE) or ``"osl"`` (Cycles CPU with OSL on).
    ``rotation``: anisotropy axis rotation about the normal, radians (the node's Rotation
    input).  ``tangent``: ``"uv"`` (the UV map's tangent, Tangent node; ``uv_map`` names the
    map, empty = the active one) or ``"meridian"`` (normalize(Z − (n·Z) n), the preview
    sphere's exact tangent).  ``filtering`` (node group only): ``"closest"`` (default; right in
    Cycles and EEVEE) or ``"linear"`` (Cycles only, 4 instead of 16 lookups; see :mod:`.nodes`).
    An existing material of that name is rebuilt in place; node groups and images are reused.
    Nodes the user added stay, with their links to the rebuilt ones (:func:`_take_apart`).
    """
    import bpy
    if shader not in SHADERS:
        raise BRDFSlicesError(f"unknown shader {shader!r} (expected one of {', '.join(SHADERS)})")
    if tangent not in TANGENTS:
        raise BRDFSlicesError(f"unknown tangent source {tangent!r} (expected one of {', '.join(TANGENTS)})")
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if mat.node_tree is None:
        mat.use_nodes = True  # new materials have a node tree in Blender 5
    tree = mat.node_tree
    users_links = _take_apart(mat, shader)
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.location = (900, 0)
    emit = tree.nodes.new("ShaderNodeEmission")
    emit.location = (600, 0)
    emit.inputs["Strength"].default_value = 1.0
    tree.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    geo = tree.nodes.new("ShaderNodeNewGeometry")
    geo.location = (-600, 0)
    if tangent == "uv":
        tan = tree.nodes.new("ShaderNodeTangent")
        tan.direction_type = "UV_MAP"
        tan.uv_map = uv_map
        tangent_socket = tan.outputs["Tangent"]
    else:
        dot = tree.nodes.new("ShaderNodeVectorMath")
        dot.operation = "DOT_PRODUCT"
        tree.links.new(geo.outputs["Normal"], dot.inputs[0])
        dot.inputs[1].default_value = (0.0, 0.0, 1.0)
        scale = tree.nodes.new("ShaderNodeVectorMath")
        scale.operation = "SCALE"
        tree.links.new(geo.outputs["Normal"], scale.inputs[0])
        tree.links.new(dot.outputs["Value"], scale.inputs[3])
        sub = tree.nodes.new("ShaderNodeVectorMath")
        sub.operation = "SUBTRACT"
        sub.inputs[0].default_value = (0.0, 0.0, 1.0)
        tree.links.new(scale.outputs["Vector"], sub.inputs[1])
        tangent_socket = sub.outputs["Vector"]
    for i, n in enumerate(tree.nodes[-4:] if tangent == "meridian" else [tree.nodes[-1]]):
        n.location = (-400, -200 - 150 * i)
    if shader == "nodes":
        node = tree.nodes.new("ShaderNodeGroup")
        node.node_tree = _nodes.ensure_node_group(lut_image, filtering)
        tree.links.new(geo.outputs["Normal"], node.inputs["Normal"])
        tree.links.new(tangent_socket, node.inputs["Tangent"])
        tree.links.new(node.outputs["Color"], emit.inputs["Color"])
    else:
        from . import osl
        node = osl.add_script_node(tree, lut_image)
        tree.links.new(tangent_socket, node.inputs["Tangent"])
        tree.links.new(node.outputs["Color"], emit.inputs["Color"])
    node.name = node.label = _MAIN
    node.location = (200, 0)
    roles = {"output": out.name, "emission": emit.name, "geometry": geo.name, "main": node.name}
    if tangent == "uv":
        roles["tangent"] = tan.name
    else:
        roles.update(dot=dot.name, scale=scale.name, subtract=sub.name)
    mat[_ROLES] = json.dumps(roles)
    _put_back(tree, roles, users_links)
    try:
        mat.cycles.emission_sampling = "NONE"  # the sphere is not a light for other objects
    except AttributeError:
        pass
    mat[_nodes._TAG + "_shader"] = shader
    mat[_nodes._TAG + "_lut"] = lut_image.name
    mat[_nodes._TAG + "_filtering"] = filtering
    set_rotation(mat, rotation)
    return mat


_ROLES = _nodes._TAG + "_nodes"
"""Material property: JSON ``{role: node name}`` of the nodes :func:`build_material` made."""


def _roles(material):
    try:
        roles = json.loads(material.get(_ROLES, "") or "{}")
    except (TypeError, ValueError):
        return {}
    return roles if isinstance(roles, dict) else {}


def _node(material, role, idname):
    """The material's node of ``role`` (:data:`_ROLES`), else its first of type ``idname``."""
    tree = material.node_tree
    node = tree.nodes.get(_roles(material).get(role, "")) if role in _roles(material) else None
    return node if node is not None else next(n for n in tree.nodes if n.bl_idname == idname)


def _take_apart(material, shader):
    """Remove the nodes an earlier :func:`build_material` made (all of them when it recorded none:
    a material of an older version or a new one); returns the links between them and the nodes
    the user added, to be put back.  (Create Material threw the user's nodes away.)  The node
    group's scene node stays (the sync keeps it current), so what the user hung after it does too."""
    tree = material.node_tree
    roles = _roles(material)
    if not roles:
        tree.nodes.clear()
        return []
    owned = set(roles.values()) | {_ENV, _ENV + " Add"} | ({_SCENE} if shader != "nodes" else set())
    role_of = {name: role for role, name in roles.items()}
    links = []
    for link in tree.links:
        a, b = link.from_node.name, link.to_node.name
        if (a in owned) != (b in owned):
            links.append((role_of.get(a) if a in owned else None, a, link.from_socket.identifier,
                          link.from_socket.name, role_of.get(b) if b in owned else None, b,
                          link.to_socket.identifier, link.to_socket.name))
    for node in [n for n in tree.nodes if n.name in owned]:
        tree.nodes.remove(node)
    return links


def _put_back(tree, roles, links):
    """Links of :func:`_take_apart` onto the rebuilt nodes (sockets by identifier, else by name;
    a role the new build has not, e.g. the Tangent node after a switch to meridian, is skipped)."""
    def socket(sockets, identifier, name):
        return next((s for s in sockets if s.identifier == identifier), None) or sockets.get(name)

    for role_a, a, id_a, name_a, role_b, b, id_b, name_b in links:
        node_a = tree.nodes.get(roles.get(role_a, "") if role_a else a)
        node_b = tree.nodes.get(roles.get(role_b, "") if role_b else b)
        if (role_a and role_a not in roles) or (role_b and role_b not in roles) or node_a is None or node_b is None:
            continue
        out, into = socket(node_a.outputs, id_a, name_a), socket(node_b.inputs, id_b, name_b)
        if out is not None and into is not None:
            tree.links.new(out, into)


def relink_lut(material, lut_image):
    """Point the material's BRDF node at LUT ``lut_image`` in place (a re-bake): the node group
    of the new table, or the script node's table inputs.  Unlike :func:`build_material` it keeps
    every other node, link and input, so the user's own nodes and wiring survive a re-run of
    Reconstruct or Bake."""
    node = brdf_node(material)
    if material.get(_nodes._TAG + "_shader", "nodes") == "osl":
        from . import osl
        osl.set_lut(node, lut_image)
    else:
        node.node_tree = _nodes.ensure_node_group(lut_image, material.get(_nodes._TAG + "_filtering", "closest"))
    material[_nodes._TAG + "_lut"] = lut_image.name
    return material


def brdf_node(material):
    """The material's BRDF node (group or script), or raise."""
    node = material.node_tree.nodes.get(_MAIN) if material.node_tree else None
    if node is None:
        raise BRDFSlicesError(f"material {material.name!r} was not built by BRDF Slices (no {_MAIN!r} node)")
    return node


def set_rotation(material, rotation):
    """Set the anisotropy-axis rotation (radians about the normal)."""
    brdf_node(material).inputs["Rotation"].default_value = float(rotation)


def drive_suns(material, suns):
    """Drive the material's sun inputs from up to SUN_SLOTS Sun objects; unused slots go dark."""
    node = brdf_node(material)
    if len(suns) > _nodes.SUN_SLOTS:
        raise BRDFSlicesError(f"the shaders take at most {_nodes.SUN_SLOTS} suns, got {len(suns)}")
    for slot in range(1, _nodes.SUN_SLOTS + 1):
        names = _nodes._sun_socket_names(node, slot)
        if slot <= len(suns):
            _nodes.drive_sun(node, slot, suns[slot - 1])
        else:
            for sock in (node.inputs[names[0]], node.inputs[names[1]]):
                for i in range(3):
                    sock.driver_remove("default_value", i)
            node.inputs[names[1]].default_value = (0.0, 0.0, 0.0, 1.0) if len(
                node.inputs[names[1]].default_value) == 4 else (0.0, 0.0, 0.0)


def set_material_environment(material, env=None, n_lights=None, strength=1.0, lights_folder=None):
    """Light ``material`` by environment map ``env`` (a :class:`core.envmap.EnvironmentMap`).

    Node-group materials get an environment group of ``n_lights`` median-cut lights (default
    NODE_ENV_LIGHTS); OSL materials a light-list EXR of ``n_lights`` (default OSL_ENV_LIGHTS)
    written into ``lights_folder`` (default: beside the LUT image).  ``env=None`` removes the
    environment lighting.
    """
    import bpy
    from ..core.envmap import median_cut
    node = brdf_node(material)
    tree = material.node_tree
    shader = material.get(_nodes._TAG + "_shader", "nodes")
    image = bpy.data.images[material[_nodes._TAG + "_lut"]]
    emit = _node(material, "emission", "ShaderNodeEmission")
    output = _node(material, "output", "ShaderNodeOutputMaterial")
    for name in (_ENV, _ENV + " Add"):
        old = tree.nodes.get(name)
        if old is not None:
            tree.nodes.remove(old)
    tree.links.new(emit.outputs["Emission"], output.inputs["Surface"])
    if shader == "osl":
        from . import osl
        osl.set_environment(node, image, env, n_lights, strength, lights_folder)
        return material
    if env is None:
        return material
    n_lights = int(n_lights or NODE_ENV_LIGHTS)
    directions, colours = median_cut(env, n_lights)
    from .osl import light_set_digest
    group = _nodes.ensure_env_group(image, f"{env.name} {len(directions)} {light_set_digest(directions, colours)}",
                                    directions, colours,
                                    material.get(_nodes._TAG + "_filtering", "closest"))
    env_node = tree.nodes.new("ShaderNodeGroup")
    env_node.node_tree = group
    env_node.name = env_node.label = _ENV
    env_node.location = (200, -350)
    env_node.inputs["Strength"].default_value = float(strength)
    for sock in ("Normal", "Tangent", "Bitangent"):
        tree.links.new(node.outputs[sock], env_node.inputs[sock])
    add = tree.nodes.new("ShaderNodeAddShader")
    add.name = add.label = _ENV + " Add"
    add.location = (800, -150)
    tree.links.new(emit.outputs["Emission"], add.inputs[0])
    tree.links.new(env_node.outputs["Emission"], add.inputs[1])
    tree.links.new(add.outputs["Shader"], output.inputs["Surface"])
    return material


NODE_ENV_LIGHTS = 32
"""Median-cut lights of the node group's environment: 40 dB on grace, 34 dB on Blender's forest
with the demo fabric; sharp metals under forest get 25–31 dB (64 lights: 32–36 dB, Cycles only:
EEVEE's 64 KiB uniform block holds about 32 lights)."""


# --- scene lighting (issue 11) ---------------------------------------------------------------------

LIGHTING = _nodes._TAG + "_lighting"
"""Material property: ``"scene"`` (lit by the scene's lights and world, kept in sync by
:mod:`.sync`) or absent (the preview's fixed suns and environment)."""
_SCENE = "BRDF Slices Scene"
WORLD_SLOTS = 4
"""World directions sampled per shading sample by the node group in Cycles (stratified over the
pool).  4, not 8: at 256 samples 8 slots cost 3.0× a Principled BSDF's CPU time, 4 slots 1.8×,
at 47 instead of 50 dB at 64 samples (docs/scene-bench.md)."""
EEVEE_WORLD_SLOTS = 4
"""The same in EEVEE: its shader compiles every slot inline (llvmpipe: ~13 s for 4 slots)."""


KEEP_WORLD = object()
"""``apply_scene_lighting(world=KEEP_WORLD)``: keep the world capture the material holds."""
_WORLD_IMAGES = _nodes._TAG + "_world_images"


def uses_scene_lighting(material):
    return material.get(LIGHTING) == "scene"


def use_scene_lighting(material):
    """Mark ``material`` as lit by its scene; :func:`.sync.sync_material` fills in the lights."""
    brdf_node(material)
    material[LIGHTING] = "scene"
    _dark_suns(material)
    return material


def _dark_suns(material):
    node = brdf_node(material)
    drive_suns(material, [])
    if "LightCount" in node.inputs:
        node.inputs["LightCount"].default_value = 0


def clear_scene_lighting(material):
    """Back to fixed lighting (the preview): remove the scene node and reconnect the Emission."""
    tree = material.node_tree
    if LIGHTING in material:
        del material[LIGHTING]
    old = tree.nodes.get(_SCENE) if tree else None
    if old is not None:
        tree.nodes.remove(old)
        emit = _node(material, "emission", "ShaderNodeEmission")
        output = _node(material, "output", "ShaderNodeOutputMaterial")
        tree.links.new(emit.outputs["Emission"], output.inputs["Surface"])
    shader = material.get(_nodes._TAG + "_shader", "nodes")
    if shader == "osl":
        from . import osl
        node = brdf_node(material)
        if hasattr(osl, "clear_scene_lights"):
            osl.clear_scene_lights(node)


def apply_scene_lighting(material, lights, world, lights_folder=None, engine=None):
    """Light a node-group material by ``lights`` (:class:`.lights.SceneLight` list) and ``world``
    (a captured :class:`core.envmap.EnvironmentMap` or None); OSL materials get the same through
    :func:`.osl.set_scene_lights`.  The node layout is rebuilt only when the kinds of lights or
    the world change; otherwise only input values are written (nothing when nothing changed).
    ``engine`` (the scene's render engine id): Cycles reads the table with linear filtering (4
    lookups per light instead of 16, exact there); other engines with the material's filtering.
    Returns whether anything was written."""
    import bpy
    node = brdf_node(material)
    shader = material.get(_nodes._TAG + "_shader", "nodes")
    if shader == "osl":
        from . import osl
        if world is not KEEP_WORLD:
            osl.set_scene_lights(node, lights, world, folder=lights_folder)  # the map: drawn by its energy
            return True
        world_inputs = ("EnvRegions", "EnvMap", "EnvRegionCount", "EnvPool", "EnvPoolSize", "EnvPoolWidth")
        kept = {k: node.inputs[k].default_value for k in world_inputs if k in node.inputs}
        osl.set_scene_lights(node, lights, None, folder=lights_folder)
        for key, value in kept.items():  # the world tables the node held
            if node.inputs[key].default_value != value:
                node.inputs[key].default_value = value
        return True
    tree = material.node_tree
    image = bpy.data.images[material[_nodes._TAG + "_lut"]]
    filtering = "linear" if engine == "CYCLES" else material.get(_nodes._TAG + "_filtering", "closest")
    if world is KEEP_WORLD:
        held = [bpy.data.images.get(name) for name in material.get(_WORLD_IMAGES, "").split("\n") if name]
        world_data = (held[0], held[1], held[1].get(_WORLD_IMAGES)) if len(held) == 2 and all(held) else None
    else:
        world_data = None if world is None else _nodes.world_images(world)
    material[_WORLD_IMAGES] = "" if world_data is None else f"{world_data[0].name}\n{world_data[1].name}"
    kinds = tuple(light.kind for light in lights)
    names = tuple(light.name for light in lights)
    slots = WORLD_SLOTS if engine == "CYCLES" else EEVEE_WORLD_SLOTS
    signature = repr((kinds, names, None if world_data is None else (world_data[0].name, world_data[1].name, world_data[2]),
                      slots, _nodes.has_raycast(), image.name, filtering, _nodes.GROUP_VERSION))
    scene_node = tree.nodes.get(_SCENE)
    group = scene_node.node_tree if scene_node is not None else None
    changed = False
    if group is None or group.get(_nodes._TAG + "_signature") != signature:
        group = _nodes.build_scene_group(f"{_SCENE} {material.name}", image, filtering, kinds, world_data,
                                         slots if world_data is not None else 0)
        group[_nodes._TAG + "_signature"] = signature
        for i, light in enumerate(lights):
            obj = bpy.data.objects.get(light.name)
            if obj is not None:
                _nodes.drive_light(group.nodes[f"Light {i}"], obj)
        changed = True
    if scene_node is None:
        scene_node = tree.nodes.new("ShaderNodeGroup")
        scene_node.name = scene_node.label = _SCENE
        scene_node.location = (500, -300)
    if scene_node.node_tree is not group:
        scene_node.node_tree = group
    for sock in ("Normal", "Tangent", "Bitangent"):
        if not scene_node.inputs[sock].is_linked:
            tree.links.new(node.outputs[sock], scene_node.inputs[sock])
    output = _node(material, "output", "ShaderNodeOutputMaterial")
    surface = output.inputs["Surface"]
    # Wired once, when the scene node's output is free: the user may route it through nodes of
    # their own (a Mix Shader after it), which every light edit undid when any other link to the
    # surface was taken for the fixed lighting's.
    if not scene_node.outputs["Emission"].is_linked:
        for name in (_ENV, _ENV + " Add"):
            if tree.nodes.get(name) is not None:
                tree.nodes.remove(tree.nodes[name])
        tree.links.new(scene_node.outputs["Emission"], surface)
        changed = True
    for i, light in enumerate(lights):
        driven = _nodes.DRIVEN.get(light.kind, {})
        values = {k: v for k, v in _nodes.light_sample_inputs(light).items() if k not in driven}
        changed |= _nodes.set_inputs(group.nodes[f"Light {i}"], values)
    return changed
