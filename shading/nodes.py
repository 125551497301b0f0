"""The shader node group: the tabulated BRDF evaluated by nodes (Cycles and EEVEE, no OSL).

Groups (one set per LUT image and filtering; reused when they exist, docs/shading.md):

- ``BRDF Slices Lookup <image> (<filtering>)``: (θi, φi, θv, φv) in radians -> colour, the
  quadrilinear table read of :mod:`core.lut`: θ explicitly between two tile rows and two
  tile columns, φ by the texture's bilinear filter inside the padded tile (``linear``, four
  lookups, Cycles) or by four ``Closest`` lookups per tile and explicit weights (``closest``,
  sixteen lookups; for EEVEE, whose linear filter uses mipmaps that the tile jumps of the
  coordinates would blur).
- ``BRDF Slices Light <image> (<filtering>)``: one directional light: the local angles of the
  light direction and of the view (Geometry > Incoming) in the frame (t, b, n), then
  f · colour · max(cos θi, 0).
- ``BRDF Slices <image> (<filtering>)``: the material's group: frame from Normal, Tangent
  and Rotation (t rotated about n, b = n × t), plus ``SUN_SLOTS`` suns (direction to the light,
  irradiance colour; :func:`drive_sun` drives them from Sun objects).  Outputs the colour and
  the frame, which an environment group (:func:`ensure_env_group`) takes.
- ``BRDF Slices Env <image> <key> (<filtering>)``: a fixed set of directional lights (median cut
  of an environment map, :func:`core.envmap.median_cut`), times a Strength input, as a shader
  (a sum of Emission closures).

bpy is imported inside the functions only.
"""

import math
import os

from ..core.errors import BRDFSlicesError

__all__ = ["SUN_SLOTS", "FILTERINGS", "GROUP_VERSION", "lut_layout", "load_lut_image", "ensure_node_group",
           "ensure_lookup_group", "ensure_light_group", "ensure_env_group", "drive_sun"]

SUN_SLOTS = 2
FILTERINGS = ("linear", "closest")
GROUP_VERSION = 3
_TAG = "brdf_slices"


def lut_layout(image):
    """Grid and layout of a LUT image: dict theta (degrees), phi_count, pad, width, height.

    Read from the image's custom properties, or from the EXR header of its file (then stored
    on the image, so packed or moved images keep it).
    """
    from ..core import lut as core_lut
    if "brdf_slices_theta" not in image:
        path = _abspath(image)
        from ..core.exr import read_exr_header
        header = {str(k): str(v) for k, v in read_exr_header(path).items()}
        if header.get("brdfSlices.layout") != core_lut.LAYOUT:
            raise BRDFSlicesError(f"image {image.name!r} is not a BRDF Slices lookup texture", path)
        image["brdf_slices_theta"] = header["brdfSlices.theta"]
        image["brdf_slices_phi_count"] = int(header["brdfSlices.phiCount"])
        image["brdf_slices_pad"] = int(header["brdfSlices.pad"])
    theta = [float(t) for t in str(image["brdf_slices_theta"]).split(",")]
    phi_count, pad = int(image["brdf_slices_phi_count"]), int(image["brdf_slices_pad"])
    side = phi_count + 2 * pad
    if len(theta) < 2:
        raise BRDFSlicesError(f"lookup texture {image.name!r} has fewer than two elevations")
    return {"theta": theta, "phi_count": phi_count, "pad": pad, "side": side,
            "width": side * len(theta), "height": side * len(theta)}


def _abspath(image):
    import bpy
    return os.path.abspath(bpy.path.abspath(image.filepath, library=image.library))


def load_lut_image(path):
    """Load (or reuse) a LUT EXR as a Blender image: Non-Color, full float, layout properties set."""
    import bpy
    path = os.path.abspath(os.fspath(path))
    if not os.path.isfile(path):
        raise BRDFSlicesError("lookup texture not found", path)
    image = bpy.data.images.load(path, check_existing=True)
    image.colorspace_settings.name = "Non-Color"
    image.use_half_precision = False
    image.alpha_mode = "NONE"
    lut_layout(image)
    return image


class _Builder:
    """Creates nodes and links in one node tree; numbers become socket defaults."""

    def __init__(self, tree):
        import bpy
        self.tree, self._socket = tree, bpy.types.NodeSocket
        self.count = 0

    def node(self, kind, **props):
        n = self.tree.nodes.new(kind)
        for key, value in props.items():
            setattr(n, key, value)
        n.location = (200 * (self.count // 25), -60 * (self.count % 25))
        self.count += 1
        return n

    def feed(self, socket, value):
        if isinstance(value, self._socket):
            self.tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value

    def _fill(self, sockets, values):
        """Feed ``values``; link the unused inputs to the first linked one (EEVEE turns every
        unlinked input into a uniform, and their block is limited to 64 KiB; the operation
        ignores those inputs)."""
        first = next((v for v in values if isinstance(v, self._socket)), None)
        for sock, value in zip(sockets, values):
            self.feed(sock, first if value is None else value)

    def math(self, op, a, b=None, c=None):
        n = self.node("ShaderNodeMath", operation=op)
        self._fill(n.inputs[:3], (a, b, c))
        return n.outputs[0]

    def vec(self, op, a, b=None, c=None, scale=None):
        n = self.node("ShaderNodeVectorMath", operation=op)
        self._fill(n.inputs[:4], (a, b, c, scale))
        return n.outputs["Value"] if op in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else n.outputs["Vector"]

    def combine(self, x, y, z=None):
        n = self.node("ShaderNodeCombineXYZ")
        self._fill(n.inputs[:3], (x, y, z))
        return n.outputs[0]

    def lerp(self, a, b, f):
        """a + (b − a)·f on colours (a legacy MixRGB node: three linked inputs, no uniforms)."""
        n = self.node("ShaderNodeMixRGB", blend_type="MIX", use_clamp=False)
        self._fill(n.inputs, (f, a, b))
        return n.outputs[0]

    def texture(self, image, u, v, interpolation):
        n = self.node("ShaderNodeTexImage", image=image, interpolation=interpolation, extension="EXTEND")
        self.feed(n.inputs["Vector"], self.combine(u, v, u))  # z is ignored
        return n.outputs["Color"]

    def group(self, tree, **inputs):
        n = self.node("ShaderNodeGroup", node_tree=tree)
        for name, value in inputs.items():
            self.feed(n.inputs[name.replace("_", " ")], value)
        return n


def _by_key(key):
    """The node groups built for ``key`` (any version), found by their custom property."""
    import bpy
    return [g for g in bpy.data.node_groups if g.get(_TAG) == key]


def _new_group(name, inputs, outputs, key):
    """A fresh shader node group with the given interface; returns (group, builder, in, out).

    Groups of the same key but an older GROUP_VERSION are replaced (their users remapped).
    Names are for people (Blender may shorten or suffix them); groups are found by ``key``.
    """
    import bpy
    stale = _by_key(key)
    group = bpy.data.node_groups.new(name[:63], "ShaderNodeTree")
    for sock_name, kind in outputs:
        group.interface.new_socket(sock_name, in_out="OUTPUT", socket_type=kind)
    for sock_name, kind, default in inputs:
        s = group.interface.new_socket(sock_name, in_out="INPUT", socket_type=kind)
        if default is not None:
            s.default_value = default
        if sock_name == "Rotation":
            s.subtype = "ANGLE"
    group[_TAG] = key
    group[_TAG + "_version"] = GROUP_VERSION
    for old in stale:
        old.user_remap(group)
        bpy.data.node_groups.remove(old)
    b = _Builder(group)
    return group, b, b.node("NodeGroupInput").outputs, b.node("NodeGroupOutput").inputs


def _existing(name, key):  # noqa: ARG001 (the name is not the identity)
    for group in _by_key(key):
        if group.get(_TAG + "_version") == GROUP_VERSION:
            return group
    return None


def _check_filtering(filtering):
    if filtering not in FILTERINGS:
        raise BRDFSlicesError(f"unknown texture filtering {filtering!r} (expected one of {', '.join(FILTERINGS)})")


def ensure_lookup_group(image, filtering="linear"):
    """The lookup group of LUT ``image`` (see the module docstring), created if missing."""
    _check_filtering(filtering)
    name = f"BRDF Slices Lookup {image.name} ({filtering})"
    key = f"lookup:{image.name}:{filtering}"
    group = _existing(name, key)
    if group is not None:
        return group
    lay = lut_layout(image)
    theta, n_phi, side, width, height = lay["theta"], lay["phi_count"], lay["side"], lay["width"], lay["height"]
    n_theta, pad = len(theta), lay["pad"]
    d_theta = math.radians(theta[1] - theta[0])
    d_phi = 2.0 * math.pi / n_phi
    f = "NodeSocketFloat"
    group, b, gi, go = _new_group(name, [("Theta In", f, 0.0), ("Phi In", f, 0.0), ("Theta Out", f, 0.0),
                                         ("Phi Out", f, 0.0)], [("Color", "NodeSocketColor")], key)

    def theta_split(angle):
        s = b.math("MULTIPLY_ADD", angle, 1.0 / d_theta, -math.radians(theta[0]) / d_theta)
        s = b.math("MINIMUM", b.math("MAXIMUM", s, 0.0), n_theta - 1.0)
        i0 = b.math("MINIMUM", b.math("FLOOR", s), n_theta - 2.0)
        return i0, b.math("SUBTRACT", s, i0)

    def phi_index(angle):
        return b.math("FLOORED_MODULO", b.math("MULTIPLY", angle, 1.0 / d_phi), float(n_phi))

    i0, fi = theta_split(gi["Theta In"])
    v0, fv = theta_split(gi["Theta Out"])
    ui, uv = phi_index(gi["Phi In"]), phi_index(gi["Phi Out"])
    # Texture coordinates of pixel position p (top-down, in pixels): u = p/W, v = 1 − p/H, with
    # p = tile·side + pad + φ index + 0.5.  linear: the continuous φ index (the filter does φ);
    # closest: its floor and floor + 1 (texel centres), weighted explicitly.
    if filtering == "linear":
        ji, jv, steps = ui, uv, (0,)
    else:
        ji, jv, steps = b.math("FLOOR", ui), b.math("FLOOR", uv), (0, 1)
    v_first = b.math("MULTIPLY_ADD", i0, -side / height,
                     b.math("MULTIPLY_ADD", ji, -1.0 / height, 1.0 - (pad + 0.5) / height))
    u_first = b.math("MULTIPLY_ADD", v0, side / width, b.math("MULTIPLY_ADD", jv, 1.0 / width, (pad + 0.5) / width))
    # rows[a][j]: tile row i0 + a, texel step j; cols[c][k] likewise
    rows = [[v_first if a == j == 0 else b.math("ADD", v_first, -(a * side + j) / height) for j in steps]
            for a in (0, 1)]
    cols = [[u_first if c == k == 0 else b.math("ADD", u_first, (c * side + k) / width) for k in steps]
            for c in (0, 1)]
    interpolation = "Linear" if filtering == "linear" else "Closest"
    if filtering == "closest":
        wi, wv = b.math("SUBTRACT", ui, ji), b.math("SUBTRACT", uv, jv)

    def tile(a, c):
        """Colour of tile (i0 + a, v0 + c) at (φi, φv)."""
        texels = [[b.texture(image, cols[c][k], rows[a][j], interpolation) for k in steps] for j in steps]
        if filtering == "linear":
            return texels[0][0]
        return b.lerp(b.lerp(texels[0][0], texels[0][1], wv), b.lerp(texels[1][0], texels[1][1], wv), wi)

    out = b.lerp(b.lerp(tile(0, 0), tile(0, 1), fv), b.lerp(tile(1, 0), tile(1, 1), fv), fi)
    group.links.new(out, go["Color"])
    return group


def _local_angles(b, n, t, bt, w):
    """(θ, φ) of direction ``w`` in the frame (t, bt, n) (facts §2: φ from the tangent)."""
    z = b.vec("DOT_PRODUCT", n, w)
    theta = b.math("ARCCOSINE", z)  # a safe acos in Cycles and EEVEE
    phi = b.math("ARCTAN2", b.vec("DOT_PRODUCT", bt, w), b.vec("DOT_PRODUCT", t, w))
    return z, theta, phi


def ensure_light_group(image, filtering="linear"):
    """One directional light evaluated with the tabulated BRDF: f · Color · max(cos θi, 0)."""
    name = f"BRDF Slices Light {image.name} ({filtering})"
    key = f"light:{image.name}:{filtering}"
    group = _existing(name, key)
    if group is not None:
        return group
    lookup = ensure_lookup_group(image, filtering)
    v = "NodeSocketVector"
    group, b, gi, go = _new_group(name, [("Normal", v, None), ("Tangent", v, None), ("Bitangent", v, None),
                                         ("Direction", v, (0.0, 0.0, 1.0)), ("Color", "NodeSocketColor",
                                                                               (0.0, 0.0, 0.0, 1.0))],
                                  [("Color", "NodeSocketColor")], key)
    n, t, bt = gi["Normal"], gi["Tangent"], gi["Bitangent"]
    wi = b.vec("NORMALIZE", gi["Direction"])
    view = b.node("ShaderNodeNewGeometry").outputs["Incoming"]
    zi, theta_i, phi_i = _local_angles(b, n, t, bt, wi)
    _, theta_v, phi_v = _local_angles(b, n, t, bt, view)
    f = b.group(lookup, Theta_In=theta_i, Phi_In=phi_i, Theta_Out=theta_v, Phi_Out=phi_v).outputs["Color"]
    out = b.vec("SCALE", b.vec("MULTIPLY", f, gi["Color"]), scale=b.math("MAXIMUM", zi, 0.0))
    group.links.new(out, go["Color"])
    return group


def ensure_node_group(image, filtering="linear"):
    """The material's BRDF group for LUT ``image`` (module docstring), created if missing.

    Inputs: Normal, Tangent, Rotation (radians about the normal), Sun k Direction (to the
    light, world), Sun k Color (irradiance) for k = 1..SUN_SLOTS.  Outputs: Color (the
    reflected radiance, to feed an Emission shader of strength 1), Normal, Tangent, Bitangent
    (the frame, for :func:`ensure_env_group`).
    """
    name = f"BRDF Slices {image.name} ({filtering})"
    key = f"main:{image.name}:{filtering}"
    group = _existing(name, key)
    if group is not None:
        return group
    light = ensure_light_group(image, filtering)
    v, c = "NodeSocketVector", "NodeSocketColor"
    inputs = [("Normal", v, None), ("Tangent", v, None), ("Rotation", "NodeSocketFloat", 0.0)]
    for k in range(1, SUN_SLOTS + 1):
        inputs += [(f"Sun {k} Direction", v, (0.0, 0.0, 1.0)), (f"Sun {k} Color", c, (0.0, 0.0, 0.0, 1.0))]
    group, b, gi, go = _new_group(name, inputs, [("Color", c), ("Normal", v), ("Tangent", v), ("Bitangent", v)],
                                  key)
    n = b.vec("NORMALIZE", gi["Normal"])
    t0 = b.vec("NORMALIZE", b.vec("SUBTRACT", gi["Tangent"],
                                  b.vec("SCALE", n, scale=b.vec("DOT_PRODUCT", gi["Tangent"], n))))
    rot = gi["Rotation"]
    t = b.vec("ADD", b.vec("SCALE", t0, scale=b.math("COSINE", rot)),
              b.vec("SCALE", b.vec("CROSS_PRODUCT", n, t0), scale=b.math("SINE", rot)))
    bt = b.vec("CROSS_PRODUCT", n, t)
    total = None
    for k in range(1, SUN_SLOTS + 1):
        col = b.group(light, Normal=n, Tangent=t, Bitangent=bt, Direction=gi[f"Sun {k} Direction"],
                      Color=gi[f"Sun {k} Color"]).outputs["Color"]
        total = col if total is None else b.vec("ADD", total, col)
    group.links.new(total, go["Color"])
    group.links.new(n, go["Normal"])
    group.links.new(t, go["Tangent"])
    group.links.new(bt, go["Bitangent"])
    return group


def ensure_env_group(image, key, directions, colours, filtering="linear"):
    """A group of fixed directional lights (e.g. median-cut lights of an environment map).

    ``key`` names the light set (e.g. ``"grace 32"``); ``directions`` (K, 3) to the lights in
    world space, ``colours`` (K, 3) their L·ΔΩ.  Inputs Normal, Tangent, Bitangent (the main
    group's frame outputs) and Strength; output ``Emission``, a shader: one Emission per light
    summed by Add Shader nodes, so Cycles compiles each light in its own closure branch (a plain
    colour sum of more than ~8 lights runs out of SVM stack).  Reused when it exists.
    """
    name = f"BRDF Slices Env {image.name} {key} ({filtering})"
    full_key = f"env:{image.name}:{key}:{filtering}"
    group = _existing(name, full_key)
    if group is not None:
        return group
    light = ensure_light_group(image, filtering)
    v = "NodeSocketVector"
    group, b, gi, go = _new_group(name, [("Normal", v, None), ("Tangent", v, None), ("Bitangent", v, None),
                                         ("Strength", "NodeSocketFloat", 1.0)],
                                  [("Emission", "NodeSocketShader")], key=full_key)
    total = None
    for d, col in zip(directions, colours):
        out = b.group(light, Normal=gi["Normal"], Tangent=gi["Tangent"], Bitangent=gi["Bitangent"],
                      Direction=tuple(float(x) for x in d),
                      Color=tuple(float(x) for x in col) + (1.0,)).outputs["Color"]
        emit = b.node("ShaderNodeEmission")
        b.feed(emit.inputs["Color"], out)
        b.feed(emit.inputs["Strength"], gi["Strength"])
        if total is None:
            total = emit.outputs["Emission"]
        else:
            add = b.node("ShaderNodeAddShader")
            b.feed(add.inputs[0], total)
            b.feed(add.inputs[1], emit.outputs["Emission"])
            total = add.outputs["Shader"]
    if total is not None:
        group.links.new(total, go["Emission"])
    return group


def drive_sun(node, slot, sun):
    """Drive the ``Sun <slot>`` inputs of a group or script ``node`` from Sun object ``sun``.

    Direction = the sun's local +Z axis in world space (the direction to the light), Color =
    light colour × strength (irradiance, W/m²).  Simple expressions, so no Python drivers.
    """
    names = _sun_socket_names(node, slot)
    direction, colour = node.inputs[names[0]], node.inputs[names[1]]
    for i in range(3):
        direction.driver_remove("default_value", i)
        fc = direction.driver_add("default_value", i)
        fc.driver.type = "AVERAGE"
        var = fc.driver.variables.new()
        var.name = "d"
        var.type = "SINGLE_PROP"
        var.targets[0].id_type = "OBJECT"
        var.targets[0].id = sun
        var.targets[0].data_path = f"matrix_world[2][{i}]"  # RNA matrices are column-major
    for i in range(3):
        colour.driver_remove("default_value", i)
        fc = colour.driver_add("default_value", i)
        fc.driver.type = "SCRIPTED"
        fc.driver.expression = "e * c"
        for var_name, path in (("e", "energy"), ("c", f"color[{i}]")):
            var = fc.driver.variables.new()
            var.name = var_name
            var.type = "SINGLE_PROP"
            var.targets[0].id_type = "LIGHT"
            var.targets[0].id = sun.data
            var.targets[0].data_path = path


def _sun_socket_names(node, slot):
    for names in ((f"Sun {slot} Direction", f"Sun {slot} Color"), (f"Sun{slot}Direction", f"Sun{slot}Color")):
        if names[0] in node.inputs and names[1] in node.inputs:
            return names
    raise BRDFSlicesError(f"node {node.name!r} has no inputs for sun {slot}")
