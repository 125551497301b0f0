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
GROUP_VERSION = 5
_TAG = "brdf_slices"


def lut_layout(image):
    """Grid and layout of a LUT image: dict theta (degrees), phi_count, pad, width, height.

    Read from the image's custom properties, or from the EXR header of its file (then stored
    on the image, so packed or moved images keep it).
    """
    from ..core import lut as core_lut
    if "brdf_slices_theta" not in image:
        path = _abspath(image)
        from ..core.formats.exr import read_exr_header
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

    def add_emission(self, total, colour, strength=1.0):
        """``total`` (a shader socket or None) + Emission(``colour``, ``strength``), by Add Shader:
        Cycles compiles each closure branch on its own (a colour sum of many lights runs out of
        SVM stack)."""
        emit = self.node("ShaderNodeEmission")
        self.feed(emit.inputs["Color"], colour)
        self.feed(emit.inputs["Strength"], strength)
        if total is None:
            return emit.outputs["Emission"]
        add = self.node("ShaderNodeAddShader")
        self.feed(add.inputs[0], total)
        self.feed(add.inputs[1], emit.outputs["Emission"])
        return add.outputs["Shader"]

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
        total = b.add_emission(total, out, gi["Strength"])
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
    _drive_matrix_column(direction, sun, 2)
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


# --- scene lighting (issue 11): sampled lights with Raycast shadows --------------------------------
#
# Each light slot of a material's scene group yields, per shading sample, a direction to the light
# and the colour arriving along it (irradiance for a sun, I/d² for points and spots, L·A·cos/d² for
# a point on an area light, L/(M·p) for a world direction), already weighted by 1/p, and the
# length of its shadow ray; the scene group multiplies by the Raycast visibility and the Light
# group by f · max(cos θi, 0).  Both sit inside Mix Shader branches (fac: the light is above the
# horizon and not black; then: not shadowed), which Cycles' SVM skips when the fac is 0, so a
# light below the surface costs no shadow ray and a shadowed one no table read.  Random
# numbers come from a White Noise texture of the shading position (it changes with every sample's
# pixel jitter), seeded per slot.  The sum over samples converges to the direct lighting.

SHADOW_OFFSET = 1e-4
"""Ray origins start this far (scene units) off the surface, on the light's side of its true normal."""
RAY_LENGTH = 1e5
"""Length of shadow rays toward suns and world directions (scene units)."""
WORLD_CELLS_WIDTH = 256
"""Width of the lat-long grid of cells the world is sampled by (the captured map, box-downsampled)."""
WORLD_POOL_WIDTH = 512
"""Pool entries per row of the pool image."""


def has_raycast():
    """Whether this Blender has the Raycast shader node (5.1+; facts §7)."""
    import bpy
    return hasattr(bpy.types, "ShaderNodeRaycast")


def _basis(b, d):
    """Two unit vectors orthogonal to unit vector ``d`` (Duff et al. 2017, branchless)."""
    sep = b.node("ShaderNodeSeparateXYZ")
    b.feed(sep.inputs[0], d)
    x, y, z = sep.outputs
    s = b.math("MULTIPLY_ADD", b.math("GREATER_THAN", z, 0.0), 2.0, -1.0)
    a = b.math("DIVIDE", -1.0, b.math("ADD", s, z))
    bb = b.math("MULTIPLY", b.math("MULTIPLY", x, y), a)
    t1 = b.combine(b.math("MULTIPLY_ADD", b.math("MULTIPLY", b.math("MULTIPLY", x, x), a), s, 1.0),
                   b.math("MULTIPLY", s, bb), b.math("MULTIPLY", b.math("MULTIPLY", s, x), -1.0))
    t2 = b.combine(bb, b.math("MULTIPLY_ADD", b.math("MULTIPLY", y, y), a, s), b.math("MULTIPLY", y, -1.0))
    return t1, t2


def _random(b, seed_socket):
    """Three uniform random numbers (a vector) from the shading position and ``seed_socket``."""
    noise = b.node("ShaderNodeTexWhiteNoise", noise_dimensions="4D")
    b.feed(noise.inputs["Vector"], b.node("ShaderNodeNewGeometry").outputs["Position"])
    b.feed(noise.inputs["W"], seed_socket)
    sep = b.node("ShaderNodeSeparateXYZ")
    b.feed(sep.inputs[0], noise.outputs["Color"])
    return sep.outputs


def _visibility(b, direction, length, use_shadow):
    """1 − Is Hit of a Raycast from the shading point toward ``direction`` (``use_shadow`` = 0: 1)."""
    geo = b.node("ShaderNodeNewGeometry")
    ng = geo.outputs["True Normal"]
    side = b.math("MULTIPLY_ADD", b.math("GREATER_THAN", b.vec("DOT_PRODUCT", ng, direction), 0.0),
                  2.0 * SHADOW_OFFSET, -SHADOW_OFFSET)
    origin = b.vec("ADD", geo.outputs["Position"], b.vec("SCALE", ng, scale=side))
    ray = b.node("ShaderNodeRaycast")
    b.feed(ray.inputs["Position"], origin)
    b.feed(ray.inputs["Direction"], direction)
    b.feed(ray.inputs["Length"], length)
    return b.math("SUBTRACT", 1.0, b.math("MULTIPLY", ray.outputs["Is Hit"], use_shadow))


def _branch(b, fac, shader):
    """``fac`` × ``shader`` as a Mix Shader with an empty first input: Cycles' SVM jumps over the
    nodes only ``shader`` needs when ``fac`` is 0 (its Mix Closure compiles to a jump if zero)."""
    mix = b.node("ShaderNodeMixShader")
    b.feed(mix.inputs["Fac"], fac)
    b.feed(mix.inputs[2], shader)
    return mix.outputs["Shader"]


def _disk(b, r1, r2):
    """A point of the unit disk (x, y) from two uniform numbers (polar mapping)."""
    rho = b.math("SQRT", r1)
    angle = b.math("MULTIPLY", r2, 2.0 * math.pi)
    return b.math("MULTIPLY", rho, b.math("COSINE", angle)), b.math("MULTIPLY", rho, b.math("SINE", angle))


_SAMPLE_OUT = [("Direction", "NodeSocketVector"), ("Color", "NodeSocketColor"), ("Length", "NodeSocketFloat"),
               ("Shadow", "NodeSocketFloat")]
_F, _V, _C = "NodeSocketFloat", "NodeSocketVector", "NodeSocketColor"
_COMMON_IN = [("Color", _C, (0.0, 0.0, 0.0, 1.0)), ("Seed", _F, 0.0), ("Shadow", _F, 1.0)]


def _finish_sample(group, b, go, direction, colour, length, use_shadow):
    """Link a sample group's outputs: direction, unshadowed colour, shadow ray length and flag
    (the Raycast is the scene group's, :func:`build_scene_group`)."""
    group.links.new(direction, go["Direction"])
    group.links.new(colour, go["Color"])
    group.links.new(length if isinstance(length, b._socket) else b.math("ADD", float(length), 0.0), go["Length"])
    group.links.new(use_shadow, go["Shadow"])


def ensure_sun_sample_group():
    """A sun: direction uniform in its cone (half-angle Radius) around To Light; colour = E (the
    scene group multiplies every slot by its visibility V)."""
    key = "sample:sun"
    group = _existing(None, key)
    if group is not None:
        return group
    group, b, gi, go = _new_group("BRDF Slices Sample Sun", [("To Light", _V, (0.0, 0.0, 1.0)),
                                                             ("Radius", _F, 0.0)] + _COMMON_IN, _SAMPLE_OUT, key)
    r = _random(b, gi["Seed"])
    d = b.vec("NORMALIZE", gi["To Light"])
    t1, t2 = _basis(b, d)
    cos_a = b.math("MULTIPLY_ADD", r[0], b.math("SUBTRACT", b.math("COSINE", gi["Radius"]), 1.0), 1.0)
    sin_a = b.math("SQRT", b.math("MAXIMUM", b.math("MULTIPLY_ADD", cos_a, b.math("MULTIPLY", cos_a, -1.0), 1.0), 0.0))
    angle = b.math("MULTIPLY", r[1], 2.0 * math.pi)
    w = b.vec("ADD", b.vec("SCALE", d, scale=cos_a),
              b.vec("ADD", b.vec("SCALE", t1, scale=b.math("MULTIPLY", sin_a, b.math("COSINE", angle))),
                    b.vec("SCALE", t2, scale=b.math("MULTIPLY", sin_a, b.math("SINE", angle)))))
    _finish_sample(group, b, go, w, gi["Color"], RAY_LENGTH, gi["Shadow"])
    return group


def ensure_point_sample_group():
    """A point or spot light: a point of the disk of Radius facing the shading point; colour =
    I/d² × the spot's smoothstep cone (Spot Cos = cos of the half angle, Spot Smooth =
    1/((1 − Spot Cos)·blend); a point light has Spot Cos −2)."""
    key = "sample:point"
    group = _existing(None, key)
    if group is not None:
        return group
    group, b, gi, go = _new_group("BRDF Slices Sample Point",
                                  [("Location", _V, (0.0, 0.0, 0.0)), ("Radius", _F, 0.0),
                                   ("Spot Axis", _V, (0.0, 0.0, -1.0)), ("Spot Cos", _F, -2.0),
                                   ("Spot Smooth", _F, 1.0)] + _COMMON_IN, _SAMPLE_OUT, key)
    r = _random(b, gi["Seed"])
    pos = b.node("ShaderNodeNewGeometry").outputs["Position"]
    w0 = b.vec("NORMALIZE", b.vec("SUBTRACT", gi["Location"], pos))
    t1, t2 = _basis(b, w0)
    dx, dy = _disk(b, r[0], r[1])
    target = b.vec("ADD", gi["Location"], b.vec("ADD", b.vec("SCALE", t1, scale=b.math("MULTIPLY", dx, gi["Radius"])),
                                                 b.vec("SCALE", t2, scale=b.math("MULTIPLY", dy, gi["Radius"]))))
    to = b.vec("SUBTRACT", target, pos)
    dist = b.vec("LENGTH", to)
    w = b.vec("NORMALIZE", to)
    c = b.math("MULTIPLY", b.vec("DOT_PRODUCT", w0, b.vec("NORMALIZE", gi["Spot Axis"])), -1.0)
    x = b.math("MINIMUM", b.math("MAXIMUM", b.math("MULTIPLY", b.math("SUBTRACT", c, gi["Spot Cos"]),
                                                    gi["Spot Smooth"]), 0.0), 1.0)
    spot = b.math("MULTIPLY", b.math("MULTIPLY", x, x), b.math("MULTIPLY_ADD", x, -2.0, 3.0))
    scale = b.math("DIVIDE", spot, b.math("MULTIPLY", dist, dist))
    _finish_sample(group, b, go, w, b.vec("SCALE", gi["Color"], scale=scale), dist, gi["Shadow"])
    return group


def ensure_area_sample_group():
    """An area light: a uniform point of its rectangle (Disk = 0) or ellipse (Disk = 1); colour =
    L·A·max(cos θl, 0)·s/d² (one-sided, emitting along Light Direction), s = Cycles' spread
    factor max((Tan Spread − tan θl)·Spread Norm, 0) (:func:`.lights.spread_terms`; 1 at 180°)."""
    key = "sample:area"
    group = _existing(None, key)
    if group is not None:
        return group
    group, b, gi, go = _new_group("BRDF Slices Sample Area",
                                  [("Location", _V, (0.0, 0.0, 0.0)), ("Light Direction", _V, (0.0, 0.0, -1.0)),
                                   ("Axis X", _V, (1.0, 0.0, 0.0)), ("Axis Y", _V, (0.0, 1.0, 0.0)),
                                   ("Size X", _F, 1.0), ("Size Y", _F, 1.0), ("Disk", _F, 0.0), ("Area", _F, 1.0),
                                   ("Tan Spread", _F, 1e30), ("Spread Norm", _F, 1e-30)]
                                  + _COMMON_IN, _SAMPLE_OUT, key)
    r = _random(b, gi["Seed"])
    dx, dy = _disk(b, r[0], r[1])
    disk = gi["Disk"]
    # rectangle: (ξ − 0.5)·size; ellipse: disk point · size/2; blended by the Disk flag (0 or 1)
    ax = b.math("MULTIPLY_ADD", disk, b.math("SUBTRACT", b.math("MULTIPLY", dx, 0.5), b.math("SUBTRACT", r[0], 0.5)),
                b.math("SUBTRACT", r[0], 0.5))
    ay = b.math("MULTIPLY_ADD", disk, b.math("SUBTRACT", b.math("MULTIPLY", dy, 0.5), b.math("SUBTRACT", r[1], 0.5)),
                b.math("SUBTRACT", r[1], 0.5))
    target = b.vec("ADD", gi["Location"],
                   b.vec("ADD", b.vec("SCALE", gi["Axis X"], scale=b.math("MULTIPLY", ax, gi["Size X"])),
                         b.vec("SCALE", gi["Axis Y"], scale=b.math("MULTIPLY", ay, gi["Size Y"]))))
    to = b.vec("SUBTRACT", target, b.node("ShaderNodeNewGeometry").outputs["Position"])
    dist = b.vec("LENGTH", to)
    w = b.vec("NORMALIZE", to)
    cos_l = b.math("MAXIMUM", b.math("MULTIPLY", b.vec("DOT_PRODUCT", w, gi["Light Direction"]), -1.0), 0.0)
    sin_l = b.math("SQRT", b.math("MAXIMUM", b.math("MULTIPLY_ADD", cos_l, b.math("MULTIPLY", cos_l, -1.0), 1.0), 0.0))
    tan_l = b.math("DIVIDE", sin_l, cos_l)  # the Math node's safe divide: 0 at cos 0
    spread = b.math("MAXIMUM", b.math("MULTIPLY", b.math("SUBTRACT", gi["Tan Spread"], tan_l), gi["Spread Norm"]), 0.0)
    scale = b.math("DIVIDE", b.math("MULTIPLY", b.math("MULTIPLY", gi["Area"], cos_l), spread),
                   b.math("MULTIPLY", dist, dist))
    _finish_sample(group, b, go, w, b.vec("SCALE", gi["Color"], scale=scale), dist, gi["Shadow"])
    return group


def ensure_world_sample_group(map_image, pool_image, pool_size):
    """A world direction drawn about in proportion to the captured map's energy: a cell from the
    pool (:func:`world_images`), stratified over the slots (slot m reads pool entries
    [m, m+1)·N/Slots), then a direction uniform in solid angle inside the cell.  Colour = L(ω)/(Slots·p(ω)) with p the
    mixture's density (the map's alpha): unbiased for the captured map (one-sample multiple
    importance over the strata: E Σ_m L/(M p) = ∫ L Σ_m p_m/(M p) = ∫ L)."""
    key = f"sample:world:{map_image.name}:{pool_image.name}:{pool_size}"
    group = _existing(None, key)
    if group is not None:
        return group
    group, b, gi, go = _new_group(f"BRDF Slices Sample World {map_image.name}",
                                  [("Stratum", _F, 0.0), ("Slots", _F, 1.0), ("Seed", _F, 0.0),
                                   ("Strength", _F, 1.0), ("Shadow", _F, 1.0)], _SAMPLE_OUT, key)
    n = float(pool_size)
    pool_w, pool_h = pool_image.size
    r = _random(b, gi["Seed"])
    per = b.math("DIVIDE", n, gi["Slots"])
    j = b.math("MINIMUM", b.math("FLOOR", b.math("MULTIPLY", b.math("ADD", gi["Stratum"], r[0]), per)), n - 1.0)
    row = b.math("FLOOR", b.math("DIVIDE", j, float(pool_w)))
    col = b.math("SUBTRACT", j, b.math("MULTIPLY", row, float(pool_w)))
    entry = b.node("ShaderNodeTexImage", image=pool_image, interpolation="Closest", extension="EXTEND")
    # entry j is pixel (j mod W, j div W), rows counted bottom-up as the pool was written
    b.feed(entry.inputs["Vector"], b.combine(b.math("MULTIPLY_ADD", col, 1.0 / pool_w, 0.5 / pool_w),
                                             b.math("MULTIPLY_ADD", row, 1.0 / pool_h, 0.5 / pool_h), 0.0))
    sep = b.node("ShaderNodeSeparateColor")
    b.feed(sep.inputs[0], entry.outputs["Color"])
    u0, u1, z0 = sep.outputs
    z1 = entry.outputs["Alpha"]
    u = b.math("MULTIPLY_ADD", r[1], b.math("SUBTRACT", u1, u0), u0)
    z = b.math("MULTIPLY_ADD", r[2], b.math("SUBTRACT", z1, z0), z0)
    phi = b.math("MULTIPLY_ADD", u, -2.0 * math.pi, math.pi)
    st = b.math("SQRT", b.math("MAXIMUM", b.math("MULTIPLY_ADD", z, b.math("MULTIPLY", z, -1.0), 1.0), 0.0))
    w = b.combine(b.math("MULTIPLY", st, b.math("COSINE", phi)), b.math("MULTIPLY", st, b.math("SINE", phi)), z)
    v = b.math("MULTIPLY_ADD", b.math("ARCCOSINE", z), -1.0 / math.pi, 1.0)
    texel = b.node("ShaderNodeTexImage", image=map_image, interpolation="Closest", extension="REPEAT")
    b.feed(texel.inputs["Vector"], b.combine(u, v, u))
    pdf = b.math("MAXIMUM", texel.outputs["Alpha"], 1e-30)
    scale = b.math("DIVIDE", gi["Strength"], b.math("MULTIPLY", pdf, gi["Slots"]))
    _finish_sample(group, b, go, w, b.vec("SCALE", texel.outputs["Color"], scale=scale), RAY_LENGTH, gi["Shadow"])
    return group


SAMPLE_GROUPS = {"SUN": ensure_sun_sample_group, "POINT": ensure_point_sample_group,
                 "SPOT": ensure_point_sample_group, "AREA": ensure_area_sample_group}


def light_sample_inputs(light):
    """The sample-group input values of a :class:`.lights.SceneLight`."""
    colour = tuple(light.color) + (1.0,)
    common = {"Color": colour, "Shadow": 1.0 if light.shadow else 0.0}
    if light.kind == "SUN":
        return dict(common, **{"To Light": tuple(-x for x in light.direction), "Radius": light.radius})
    if light.kind in ("POINT", "SPOT"):
        values = dict(common, **{"Location": light.position, "Radius": light.radius, "Spot Axis": light.direction,
                                 "Spot Cos": -2.0, "Spot Smooth": 1.0})
        if light.kind == "SPOT":
            cos_half = math.cos(0.5 * light.spot_size)
            blend = (1.0 - cos_half) * light.spot_blend
            values.update({"Spot Cos": cos_half, "Spot Smooth": 1.0 / blend if blend > 1e-9 else 1e9})
        return values
    disk = light.shape in ("DISK", "ELLIPSE")
    from .lights import spread_terms
    tan_spread, norm = spread_terms(light.spread)
    return dict(common, **{"Tan Spread": tan_spread, "Spread Norm": norm, "Location": light.position,
                           "Light Direction": light.direction, "Axis X": light.axis_x, "Axis Y": light.axis_y,
                           "Size X": light.size_x,
                           "Size Y": light.size_y, "Disk": 1.0 if disk else 0.0,
                           "Area": light.size_x * light.size_y * (math.pi / 4.0 if disk else 1.0)})


DRIVEN = {"SUN": {"To Light": (2, "d")}, "POINT": {"Location": (3, "d")},
          "SPOT": {"Location": (3, "d"), "Spot Axis": (2, "-d")}}
"""Inputs of a light's sample node that follow its object through drivers: input -> (column of
``matrix_world``, expression); the sample groups normalise the directions (object scale)."""


def drive_light(node, light_object):
    """Drive the location/direction inputs of a sample ``node`` from ``light_object``'s world
    matrix (simple expressions: no Python drivers), so moving the light in the viewport is
    followed by the depsgraph itself; colours and sizes are written by :mod:`.sync`."""
    for name, (column, expression) in DRIVEN.get(light_object.data.type, {}).items():
        _drive_matrix_column(node.inputs[name], light_object, column, expression)


def _drive_matrix_column(sock, obj, column, expression="d"):
    """Drive vector socket ``sock`` by column ``column`` of ``obj.matrix_world`` (``d``: as is,
    an AVERAGE driver; else a simple expression of ``d``, no Python driver)."""
    for i in range(3):
        sock.driver_remove("default_value", i)
        fc = sock.driver_add("default_value", i)
        fc.driver.type = "AVERAGE" if expression == "d" else "SCRIPTED"
        if expression != "d":
            fc.driver.expression = expression
        var = fc.driver.variables.new()
        var.name = "d"
        var.type = "SINGLE_PROP"
        var.targets[0].id_type = "OBJECT"
        var.targets[0].id = obj
        var.targets[0].data_path = f"matrix_world[{column}][{i}]"  # RNA matrices are column-major


def set_inputs(node, values):
    """Set ``node``'s input defaults from ``values`` (name -> value), writing only what differs."""
    changed = False
    for name, value in values.items():
        sock = node.inputs[name]
        current = sock.default_value
        if isinstance(value, tuple):
            if tuple(round(float(x), 7) for x in current) != tuple(round(float(x), 7) for x in value):
                sock.default_value = value
                changed = True
        elif round(float(current), 7) != round(float(value), 7):
            sock.default_value = value
            changed = True
    return changed


def build_scene_group(name, image, filtering, kinds, world=None, world_slots=0):
    """The scene-lighting group of one material: one slot per light (``kinds``: their types, in
    order; nodes ``Light <i>``) and ``world_slots`` stratified world slots (nodes ``World <m>``,
    when ``world`` = (map image, regions image, K) is given).  Inputs Normal, Tangent, Bitangent
    (the BRDF group's frame); output Emission, a shader (one Emission per slot, Add Shader sums,
    as :func:`ensure_env_group`).  Values are set by :func:`light_sample_inputs`."""
    import bpy
    group = bpy.data.node_groups.get(name)
    if group is None or group.get(_TAG) != "scene":
        group = bpy.data.node_groups.new(name[:63], "ShaderNodeTree")
        group[_TAG] = "scene"
        for sock_name in ("Normal", "Tangent", "Bitangent"):
            group.interface.new_socket(sock_name, in_out="INPUT", socket_type=_V)
        group.interface.new_socket("Emission", in_out="OUTPUT", socket_type="NodeSocketShader")
    group.nodes.clear()
    if group.animation_data is not None:
        group.animation_data_clear()  # drivers of the previous layout's light nodes
    b = _Builder(group)
    gi, go = b.node("NodeGroupInput").outputs, b.node("NodeGroupOutput").inputs
    light = ensure_light_group(image, filtering)
    view = _view_sockets(b, image, filtering, gi["Normal"], gi["Tangent"], gi["Bitangent"])
    slots = [(f"Light {i}", SAMPLE_GROUPS[kind](), {"Seed": float(i + 1)}) for i, kind in enumerate(kinds)]
    if world is not None and world_slots > 0:
        sample = ensure_world_sample_group(*world)
        slots += [(f"World {m}", sample, {"Stratum": float(m), "Slots": float(world_slots), "Seed": 101.0 + m})
                  for m in range(world_slots)]
    shadows = has_raycast()
    total = None
    for node_name, tree, values in slots:
        node = b.node("ShaderNodeGroup", node_tree=tree)
        node.name = node.label = node_name
        set_inputs(node, values)
        w, colour = node.outputs["Direction"], node.outputs["Color"]
        col = b.group(light, Normal=gi["Normal"], Tangent=gi["Tangent"], Bitangent=gi["Bitangent"],
                      Direction=w, Color=colour, **view).outputs["Color"]
        slot = b.add_emission(None, col)
        if shadows:
            slot = _branch(b, _visibility(b, w, node.outputs["Length"], node.outputs["Shadow"]), slot)
        lit = b.math("MULTIPLY", b.math("GREATER_THAN", b.vec("DOT_PRODUCT", gi["Normal"], w), 0.0),
                     b.math("GREATER_THAN", b.vec("DOT_PRODUCT", colour, (1.0, 1.0, 1.0)), 0.0))
        slot = _branch(b, lit, slot)
        if total is None:
            total = slot
        else:
            add = b.node("ShaderNodeAddShader")
            b.feed(add.inputs[0], total)
            b.feed(add.inputs[1], slot)
            total = add.outputs["Shader"]
    if total is not None:
        group.links.new(total, go["Emission"])
    return group


def world_pool(env):
    """The energy pool of a captured world (an :class:`core.envmap.EnvironmentMap`), pure numpy:
    ``(table (N, 4) float32, density (H, W) float64)``.

    Sampling cells are the texels of the map box-downsampled to at most WORLD_CELLS_WIDTH wide
    (T cells).  The pool has N = 4T entries: one per cell plus 3T shared in proportion to the
    cells' energy (luminance × solid angle, largest remainders), so every cell can be drawn and
    the density of a direction uniform in the cell of a uniform entry is exactly
    p = count/(N·ΔΩ) (``density``, at the map's resolution); entries run in median-cut order (a
    stratum of consecutive entries is a compact part of the sky), each the cell's (u0, u1, z0, z1)
    with z = cos θ.  Drawing M stratified entries and weighting L(ω)/(M·p(ω)) is unbiased
    (see :func:`ensure_world_sample_group`)."""
    import numpy as np
    from ..core.envmap import LUMINANCE, equirect_solid_angles, median_cut_regions
    h, w = env.shape
    coarse = env.downsample(WORLD_CELLS_WIDTH) if w > WORLD_CELLS_WIDTH else env
    ch, cw = coarse.shape
    omega = equirect_solid_angles(ch, cw)
    energy = ((coarse.pixels.astype(np.float64) @ LUMINANCE) * omega[:, None]).ravel()
    order = np.concatenate([(np.arange(r0, r1)[:, None] * cw + np.arange(c0, c1)[None, :]).ravel()
                            for r0, r1, c0, c1 in median_cut_regions(coarse, 64)])
    cells = ch * cw
    total = energy.sum()
    share = energy[order] / total if total > 0 else np.full(cells, 1.0 / cells)  # a black map: uniform
    quota = share * (3 * cells)
    extra = np.floor(quota).astype(np.int64)
    extra[np.argsort(-(quota - extra))[:3 * cells - int(extra.sum())]] += 1
    counts = np.zeros(cells, np.int64)
    counts[order] = extra + 1
    n = int(counts.sum())
    pool = np.repeat(order, counts[order])
    density = (counts.reshape(ch, cw) / (n * omega[:, None]))
    density = np.repeat(np.repeat(density, h // ch, axis=0), w // cw, axis=1)
    rows, cols = pool // cw, pool % cw
    table = np.stack([cols / cw, (cols + 1) / cw, np.cos((rows + 1) * math.pi / ch), np.cos(rows * math.pi / ch)],
                     axis=-1).astype(np.float32)
    return table, density


def pool_layout(table):
    """The pool ``table`` (N, 4) as an image of WORLD_POOL_WIDTH entries a row, rows top-down
    (entry j at row j div width, column j mod width), the last row padded: (rows, width, 4)."""
    import numpy as np
    n = len(table)
    pool_w = min(WORLD_POOL_WIDTH, n)
    pool_h = -(-n // pool_w)
    table = np.concatenate([table, np.repeat(table[-1:], pool_w * pool_h - n, axis=0)])
    return table.reshape(pool_h, pool_w, 4)


def world_images(env):
    """Packed Blender images of a captured world (an :class:`core.envmap.EnvironmentMap`):
    ``(map image, pool image, N)`` for :func:`ensure_world_sample_group`.

    The pool is :func:`world_pool`'s, RGBA = (u0, u1, z0, z1), WORLD_POOL_WIDTH entries a row
    (:func:`pool_layout`); the map holds the radiance in RGB and p(ω) in alpha (Non-Color, full
    float, rows bottom-up as Blender stores them).  Named after their content and reused."""
    import hashlib
    import bpy
    import numpy as np
    pixels = np.ascontiguousarray(env.pixels, dtype=np.float32)
    digest = hashlib.sha256(pixels.tobytes() + str(pixels.shape).encode()).hexdigest()[:12]
    h, w = pixels.shape[:2]
    map_name, pool_name = f"BRDF Slices World {digest}", f"BRDF Slices World {digest} pool"

    def image(name, rgba):
        height, width = rgba.shape[:2]
        img = bpy.data.images.get(name)
        if img is not None and tuple(img.size) == (width, height):
            return img
        img = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
        img.colorspace_settings.name = "Non-Color"
        img.alpha_mode = "CHANNEL_PACKED"
        img.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        img.pack()
        return img

    table, density = world_pool(env)
    n = len(table)
    pool_image = image(pool_name, pool_layout(table)[::-1])  # entry j at pixel (j mod W, j div W) bottom-up
    pool_image[_TAG + "_world_images"] = n  # the entry count, for a material that keeps its world
    return image(map_name, np.concatenate([pixels, density[..., None].astype(np.float32)], axis=-1)), pool_image, n
