"""Keeping scene-lit materials in step with their scene (issue 11): lights, world, before renders.

A material built by the extension is lit by its scene (:func:`.material.use_scene_lighting`).
:func:`sync_scene` reads the scene's lights (:func:`.lights.scene_lights`) and world
(:func:`.lights.capture_world`) and writes them into every scene-lit material its objects use
(:func:`.material.apply_scene_lighting`; OSL through :func:`.osl.set_scene_lights`), writing only
what changed.  Handlers (registered by the extension, :func:`register`) call it:

- ``render_pre`` — before every render, headless ``blender -b file.blend -f 1`` included.  No
  rendering is allowed there, so the world comes from the capture cache; a world changed since
  its last capture keeps the previous capture, with a warning.
- ``depsgraph_update_post`` — after a change in the viewport: lights at once; a changed world is
  captured by a timer a moment later (debounced), or at once without a window (background mode).
- ``load_post`` and ``frame_change_post`` — a loaded file is captured and synced; animated
  lights follow during playback.

bpy is imported inside the functions only.
"""

import sys

from ..core.errors import BRDFSlicesError

__all__ = ["scene_materials", "sync_scene", "sync_material", "register", "unregister", "last_warnings",
           "render_advice", "missing_luts"]

_STATE = {"busy": False, "warned": set(), "pending": set(), "last_world": {}, "warnings": []}
_DEBOUNCE = 0.4  # seconds between a world edit and its capture


def _warn(text):
    """Print a one-line warning once per session (the same text is not repeated)."""
    _STATE["warnings"].append(text)
    if text not in _STATE["warned"]:
        _STATE["warned"].add(text)
        print(f"BRDF Slices: warning: {text}", file=sys.stderr)


def last_warnings():
    """The warnings of the last :func:`sync_scene` call."""
    return list(_STATE["warnings"])


def scene_materials(scene):
    """The scene-lit BRDF Slices materials used by the objects of ``scene``."""
    from . import material
    out = []
    for obj in scene.objects:
        for slot in getattr(obj, "material_slots", ()):
            mat = slot.material
            if mat is not None and mat not in out and material.uses_scene_lighting(mat) and mat.node_tree:
                out.append(mat)
    return out


def _world(scene, capture):
    """The scene's captured world, or the last one applied when it may not be captured now
    (``material.KEEP_WORLD``: the one the materials hold, e.g. from the saved file)."""
    from . import lights, material
    if capture:
        env = lights.capture_world(scene)
    else:
        found, env = lights.cached_world(scene.world)
        if not found:
            _warn(f"scene {scene.name!r}: the world changed since it was last captured; rendering with the "
                  "previous capture (it is captured again after the next change in the viewport or on load)")
            return _STATE["last_world"].get(scene.name, material.KEEP_WORLD)
    _STATE["last_world"][scene.name] = env
    return env


def sync_scene(scene, capture=True, materials=None):
    """Write the lights and world of ``scene`` into its scene-lit materials; returns them.

    ``capture=False`` never renders (render handlers): the world comes from the cache.  Nothing
    to light by (no lights, no or a black world) gives black materials and a one-line warning.
    """
    from . import lights, material
    _STATE["warnings"] = []
    mats = scene_materials(scene) if materials is None else list(materials)
    if not mats:
        return mats
    busy, _STATE["busy"] = _STATE["busy"], True
    try:
        _sync(scene, mats, capture, lights, material)
    finally:
        _STATE["busy"] = busy
    return mats


def render_advice(scene, mats=None):
    """Render settings of ``scene`` that keep its node-group materials from converging, as
    one-line advice (the render command and the panel show it; the user's settings are left as
    they are): EEVEE with a Filter Size of 0 has no sub-pixel jitter, so every sample repeats the
    node group's random numbers (a White Noise of the position) and the noise never averages out
    (measured: 29.3 dB at 16, 64 and 256 samples; 40 dB at 16 with 0.01 px, docs/scene-bench.md)."""
    from . import material
    mats = scene_materials(scene) if mats is None else mats
    nodes_mats = [m for m in mats if material.uses_scene_lighting(m)
                  and m.get("brdf_slices_shader", "nodes") == "nodes"]
    if not nodes_mats or not scene.render.engine.startswith("BLENDER_EEVEE") or scene.render.filter_size > 0.0:
        return []
    return [f"scene {scene.name!r}: EEVEE's Film > Filter Size is 0, so the noise of the BRDF Slices node group "
            "never averages out; set it above 0 (0.01 px keeps the pixel's centre)"]


def _sync(scene, mats, capture, lights, material):
    found, warnings = lights.scene_lights(scene)
    for text in warnings + render_advice(scene, mats):
        _warn(text)
    env = _world(scene, capture)
    if not found and env is None:  # (KEEP_WORLD: the materials still hold a world)
        _warn(f"scene {scene.name!r} has no lights and no (or a black) world: BRDF Slices materials render black")
    folder = _lights_folder()
    for mat in mats:
        try:
            material.apply_scene_lighting(mat, found, env, lights_folder=folder, engine=scene.render.engine)
        except BRDFSlicesError as error:
            _warn(f"material {mat.name!r}: {error}")


def sync_material(mat, scene=None, capture=True):
    """Make ``mat`` scene-lit and light it by ``scene`` (default: the context's scene)."""
    import bpy
    from . import material
    material.use_scene_lighting(mat)
    scene = scene or bpy.context.scene
    if scene is not None:
        sync_scene(scene, capture=capture, materials=[mat])
    return mat


def _lights_folder():
    """Folder for OSL light lists: the extension's LUT folder when registered, else a temporary one."""
    import os
    import tempfile
    try:
        from ..operators import paths
        return paths.lut_dir()
    except Exception:  # noqa: BLE001 (plain bpy module without the extension's preferences)
        folder = os.path.join(tempfile.gettempdir(), "brdfslices-lights")
        os.makedirs(folder, exist_ok=True)
        return folder


# --- handlers --------------------------------------------------------------------------------------

def _persistent(fn):
    import bpy
    return bpy.app.handlers.persistent(fn)


def missing_luts(scene):
    """``(material, path)`` of the BRDF Slices materials on ``scene``'s objects whose lookup texture
    file is gone and not packed (a .blend moved without it): Cycles renders them magenta with only
    its own "does not exist" line.  The stored measurement lets Bake make the table again."""
    import os
    import bpy
    out = []
    for obj in scene.objects:
        for slot in getattr(obj, "material_slots", ()):
            mat = slot.material
            image = bpy.data.images.get(mat.get("brdf_slices_lut", "")) if mat is not None else None
            if image is None or image.packed_file is not None or any(m is mat for m, _ in out):
                continue
            path = bpy.path.abspath(image.filepath, library=image.library)
            if not os.path.isfile(path):
                out.append((mat, path))
    return out


def _warn_missing_luts(scene):
    for mat, path in missing_luts(scene):
        _warn(f"material {mat.name!r}: its lookup texture {path} is missing (the .blend moved without it?), so it "
              "renders magenta; Bake in the BRDF Slices panel makes it again from the stored measurement")


def _on_render_pre(scene, *_):
    if not _STATE["busy"]:
        sync_scene(scene, capture=False)
        _warn_missing_luts(scene)


def _on_load_post(*_):
    import bpy
    for scene in bpy.data.scenes:
        if scene_materials(scene):
            sync_scene(scene, capture=True)
        _warn_missing_luts(scene)


def _on_frame_change(scene, *_):
    if not _STATE["busy"] and scene_materials(scene):
        sync_scene(scene, capture=False)


def _capture_pending():
    import bpy
    names, _STATE["pending"] = _STATE["pending"], set()
    for name in names:
        scene = bpy.data.scenes.get(name)
        if scene is not None:
            sync_scene(scene, capture=True)
    return None  # the timer runs once


def _on_depsgraph_update(scene, depsgraph):
    import bpy
    if _STATE["busy"] or scene is None:
        return
    world_changed = lights_changed = False
    for update in depsgraph.updates:
        block = update.id
        if isinstance(block, bpy.types.World) or (isinstance(block, bpy.types.NodeTree) and block.get(
                "brdf_slices") is None and any(w.node_tree == block.original for w in bpy.data.worlds)):
            world_changed = True
        elif isinstance(block, (bpy.types.Light, bpy.types.Scene, bpy.types.Collection, bpy.types.Material)):
            lights_changed = True
        elif isinstance(block, bpy.types.Object) and block.type == "LIGHT":
            lights_changed = True
    if not (world_changed or lights_changed) or not scene_materials(scene):
        return
    from . import lights
    if not lights.cached_world(scene.world)[0]:  # edited, or never captured in this session
        if bpy.app.background:
            sync_scene(scene, capture=True)
            return
        _STATE["pending"].add(scene.name)
        if bpy.app.timers.is_registered(_capture_pending):
            bpy.app.timers.unregister(_capture_pending)
        bpy.app.timers.register(_capture_pending, first_interval=_DEBOUNCE)
    sync_scene(scene, capture=False)


_HANDLERS = (("render_pre", _on_render_pre), ("load_post", _on_load_post),
             ("frame_change_post", _on_frame_change), ("depsgraph_update_post", _on_depsgraph_update))
_REGISTERED = []


def register():
    """Add the handlers (persistent: they survive loading files)."""
    import bpy
    unregister()
    for name, fn in _HANDLERS:
        handler = _persistent(fn)
        getattr(bpy.app.handlers, name).append(handler)
        _REGISTERED.append((name, handler))


def unregister():
    import bpy
    while _REGISTERED:
        name, handler = _REGISTERED.pop()
        handlers = getattr(bpy.app.handlers, name)
        if handler in handlers:
            handlers.remove(handler)
    if bpy.app.timers.is_registered(_capture_pending):
        bpy.app.timers.unregister(_capture_pending)
