"""The shader node group: the tabulated BRDF evaluated by nodes (Cycles and EEVEE, no OSL).

Groups (one set per LUT image and filtering; reused when they exist, docs/shading.md):

- ``BRDF Slices View <image> (<filtering>)``: the view side of the table read, computed once
  per group: the view's local angles (Geometry > Incoming in the frame (t, b, n)), the θv
  weight, the φv weight and the texture u coordinates of the two tile columns.
- ``BRDF Slices Lookup <image> (<filtering>)``: (θi, φi) and the View outputs -> colour, the
  quadrilinear table read of :mod:`core.lut`: θ explicitly between two tile rows and two
  tile columns, φ by the texture's bilinear filter inside the padded tile (``linear``, four
  lookups, Cycles) or by four ``Closest`` lookups per tile and explicit weights (``closest``,
  sixteen lookups; for EEVEE, whose linear filter uses mipmaps that the tile jumps of the
  coordinates would blur).
- ``BRDF Slices Light <image> (<filtering>)``: one directional light: the local angles of the
  light direction, the lookup, then f · colour · max(cos θi, 0).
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
           "ensure_view_group", "ensure_lookup_group", "ensure_light_group", "ensure_env_group", "drive_sun"]

SUN_SLOTS = 2
FILTERINGS = ("linear", "closest")
GROUP_VERSION = 4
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


def _layout(image):
    lay = lut_layout(image)
    theta = lay["theta"]
    lay.update(n_theta=len(theta), theta0=math.radians(theta[0]), d_theta=math.radians(theta[1] - theta[0]),
               d_phi=2.0 * math.pi / lay["phi_count"])
    return lay


def _theta_split(b, angle, lay):
    """(tile index i0, weight) of an elevation: s = clamp((θ − θ0)/Δθ, 0, nθ − 1), i0 ≤ nθ − 2."""
    n = lay["n_theta"]
    s = b.math("MULTIPLY_ADD", angle, 1.0 / lay["d_theta"], -lay["theta0"] / lay["d_theta"])
    s = b.math("MINIMUM", b.math("MAXIMUM", s, 0.0), n - 1.0)
    i0 = b.math("MINIMUM", b.math("FLOOR", s), n - 2.0)
    return i0, b.math("SUBTRACT", s, i0)


def _phi_index(b, angle, lay):
    """The continuous azimuth index u = (φ/Δφ) mod nφ."""
    return b.math("FLOORED_MODULO", b.math("MULTIPLY", angle, 1.0 / lay["d_phi"]), float(lay["phi_count"]))


# Texture coordinates of pixel position p (top-down, in pixels): u = p/W, v = 1 − p/H with
# p = tile·side + pad + φ index + 0.5.  linear: the continuous φ index (the filter does φ);
# closest: its floor and floor + 1 (texel centres), weighted explicitly.  The view side (θv,
# φv: the columns) is computed once per group by the View group and shared by every light.
_VIEW = ("Weight", "Phi Weight", "U0", "U1", "U2", "U3")  # cols[c][k] = U(2c + k)


def ensure_view_group(image, filtering="closest"):
    """The view side of the table read: θv weight, φv weight and the four column coordinates."""
    _check_filtering(filtering)
    key = f"view:{image.name}:{filtering}"
    group = _existing(None, key)
    if group is not None:
        return group
    lay = _layout(image)
    v = "NodeSocketVector"
    group, b, gi, go = _new_group(f"BRDF Slices View {image.name} ({filtering})",
                                  [("Normal", v, None), ("Tangent", v, None), ("Bitangent", v, None)],
                                  [(name, "NodeSocketFloat") for name in _VIEW], key)
    view = b.node("ShaderNodeNewGeometry").outputs["Incoming"]
    _, theta_v, phi_v = _local_angles(b, gi["Normal"], gi["Tangent"], gi["Bitangent"], view)
    v0, fv = _theta_split(b, theta_v, lay)
    uv = _phi_index(b, phi_v, lay)
    width, side, pad = lay["width"], lay["side"], lay["pad"]
    jv = uv if filtering == "linear" else b.math("FLOOR", uv)
    u_first = b.math("MULTIPLY_ADD", v0, side / width, b.math("MULTIPLY_ADD", jv, 1.0 / width, (pad + 0.5) / width))
    steps = (0,) if filtering == "linear" else (0, 1)
    cols = [[u_first if c == k == 0 else b.math("ADD", u_first, (c * side + k) / width) for k in steps]
            for c in (0, 1)]
    group.links.new(fv, go["Weight"])
    if filtering == "closest":
        group.links.new(b.math("SUBTRACT", uv, jv), go["Phi Weight"])
    for c in (0, 1):
        for k in (0, 1):
            group.links.new(cols[c][min(k, len(steps) - 1)], go[f"U{2 * c + k}"])
    return group


def ensure_lookup_group(image, filtering="closest"):
    """The table read for one light direction (θi, φi) given the View group's outputs."""
    _check_filtering(filtering)
    key = f"lookup:{image.name}:{filtering}"
    group = _existing(None, key)
    if group is not None:
        return group
    lay = _layout(image)
    f = "NodeSocketFloat"
    group, b, gi, go = _new_group(f"BRDF Slices Lookup {image.name} ({filtering})",
                                  [("Theta In", f, 0.0), ("Phi In", f, 0.0)] + [(n, f, 0.0) for n in _VIEW],
                                  [("Color", "NodeSocketColor")], key)
    height, side, pad = lay["height"], lay["side"], lay["pad"]
    i0, fi = _theta_split(b, gi["Theta In"], lay)
    ui = _phi_index(b, gi["Phi In"], lay)
    steps = (0,) if filtering == "linear" else (0, 1)
    ji = ui if filtering == "linear" else b.math("FLOOR", ui)
    v_first = b.math("MULTIPLY_ADD", i0, -side / height,
                     b.math("MULTIPLY_ADD", ji, -1.0 / height, 1.0 - (pad + 0.5) / height))
    rows = [[v_first if a == j == 0 else b.math("ADD", v_first, -(a * side + j) / height) for j in steps]
            for a in (0, 1)]
    cols = [[gi[f"U{2 * c + k}"] for k in steps] for c in (0, 1)]
    interpolation = "Linear" if filtering == "linear" else "Closest"
    wi = b.math("SUBTRACT", ui, ji) if filtering == "closest" else None
    wv, fv = gi["Phi Weight"], gi["Weight"]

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
    """(cos θ, θ, φ) of direction ``w`` in the frame (t, bt, n) (facts §2: φ from the tangent)."""
    z = b.vec("DOT_PRODUCT", n, w)
    theta = b.math("ARCCOSINE", z)  # a safe acos in Cycles and EEVEE
    phi = b.math("ARCTAN2", b.vec("DOT_PRODUCT", bt, w), b.vec("DOT_PRODUCT", t, w))
    return z, theta, phi


def ensure_light_group(image, filtering="closest"):
    """One directional light evaluated with the tabulated BRDF: f · Color · max(cos θi, 0).

    Inputs: the frame, Direction (to the light), Color, and the View group's outputs."""
    key = f"light:{image.name}:{filtering}"
    group = _existing(None, key)
    if group is not None:
        return group
    lookup = ensure_lookup_group(image, filtering)
    v = "NodeSocketVector"
    group, b, gi, go = _new_group(f"BRDF Slices Light {image.name} ({filtering})",
                                  [("Normal", v, None), ("Tangent", v, None), ("Bitangent", v, None),
                                   ("Direction", v, (0.0, 0.0, 1.0)), ("Color", "NodeSocketColor", (0.0, 0.0, 0.0, 1.0))]
                                  + [(n, "NodeSocketFloat", 0.0) for n in _VIEW],
                                  [("Color", "NodeSocketColor")], key)
    wi = b.vec("NORMALIZE", gi["Direction"])
    zi, theta_i, phi_i = _local_angles(b, gi["Normal"], gi["Tangent"], gi["Bitangent"], wi)
    view = {n.replace(" ", "_"): gi[n] for n in _VIEW}
    f = b.group(lookup, Theta_In=theta_i, Phi_In=phi_i, **view).outputs["Color"]
    out = b.vec("SCALE", b.vec("MULTIPLY", f, gi["Color"]), scale=b.math("MAXIMUM", zi, 0.0))
    group.links.new(out, go["Color"])
    return group


def _view_sockets(b, image, filtering, n, t, bt):
    node = b.group(ensure_view_group(image, filtering), Normal=n, Tangent=t, Bitangent=bt)
    return {name.replace(" ", "_"): node.outputs[name] for name in _VIEW}


def ensure_node_group(image, filtering="closest"):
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
    view = _view_sockets(b, image, filtering, n, t, bt)
    total = None
    for k in range(1, SUN_SLOTS + 1):
        col = b.group(light, Normal=n, Tangent=t, Bitangent=bt, Direction=gi[f"Sun {k} Direction"],
                      Color=gi[f"Sun {k} Color"], **view).outputs["Color"]
        total = col if total is None else b.vec("ADD", total, col)
    group.links.new(total, go["Color"])
    group.links.new(n, go["Normal"])
    group.links.new(t, go["Tangent"])
    group.links.new(bt, go["Bitangent"])
    return group


def ensure_env_group(image, key, directions, colours, filtering="closest"):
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
    view = _view_sockets(b, image, filtering, gi["Normal"], gi["Tangent"], gi["Bitangent"])
    total = None
    for d, col in zip(directions, colours):
        out = b.group(light, Normal=gi["Normal"], Tangent=gi["Tangent"], Bitangent=gi["Bitangent"],
                      Direction=tuple(float(x) for x in d),
                      Color=tuple(float(x) for x in col) + (1.0,), **view).outputs["Color"]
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
