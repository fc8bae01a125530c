"""Install the skinwrinkles Blender add-on headless, import an animated export, play two frames.

    python tools/blender_addon_check.py ADDON.zip EXPORT/wrinkled.glb --render-dir DIR
        [--frames A B] [--resolution 128] [--samples 8]

In a fresh empty Blender (``bpy``): the add-on is unpacked from its zip and
registered as Blender registers an installed add-on, then its operator
``import_scene.skinwrinkles`` imports the export. For each of the two exported
frames (default the first and the one whose fine weights are largest) the
timeline is set there and the add-on's weight nodes, the wrinkle shape keys
and a Cycles render (CPU, camera along the mesh's mean normal) are recorded.
Prints one JSON object, the last line of stdout. ``tests/test_blender.py`` runs it.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import tempfile
import zipfile
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("addon")
    p.add_argument("glb")
    p.add_argument("--render-dir", required=True)
    p.add_argument("--frames", type=int, nargs=2, default=None)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--samples", type=int, default=8)
    a = p.parse_args(argv)
    import bpy
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    where = Path(tempfile.mkdtemp())
    with zipfile.ZipFile(a.addon) as z:
        z.extractall(where)
    sys.path.insert(0, str(where))
    addon = importlib.import_module("skinwrinkles_wrinkles")
    addon.register()
    bpy.ops.import_scene.skinwrinkles(filepath=str(a.glb))
    info = addon.read_glb_json(a.glb)["extras"]["skinwrinkles"]
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    mesh = next(o for o in scene.objects if o.type == "MESH")
    mat = mesh.active_material
    values = [n for n in mat.node_tree.nodes if n.name.startswith("skinwrinkles w")]
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    feeds = bsdf.inputs["Normal"].links[0].from_node.name if bsdf.inputs["Normal"].links else None
    weights = info["fine"]["weights"]
    if a.frames:
        fa, fb = a.frames
    else:
        fa = 0
        fb = max(range(len(weights)), key=lambda i: sum(weights[i]))
    # camera and sun along the mesh's mean normal, as tools/blender_check.py places them
    pts = [mesh.matrix_world @ v.co for v in mesh.data.vertices]
    nsum = Vector((0.0, 0.0, 0.0))
    for poly in mesh.data.polygons:
        nsum += (mesh.matrix_world.to_3x3() @ poly.normal) * poly.area
    lo = Vector([min(q[i] for q in pts) for i in range(3)])
    hi = Vector([max(q[i] for q in pts) for i in range(3)])
    centre, size = (lo + hi) / 2, max((hi - lo).length, 1e-6)
    view = nsum.normalized()
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.clip_start, cam.data.clip_end = size * 1e-3, size * 100
    scene.collection.objects.link(cam)
    cam.location = centre + view * size * 1.1
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    scene.collection.objects.link(sun)
    # grazing light from above: furrows across the forehead catch it
    sun.rotation_euler = (-(view * 0.3 + Vector((0.0, 0.0, 1.0)))).to_track_quat(
        "-Z", "Y").to_euler()
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = a.samples
    scene.cycles.seed = 0
    scene.render.resolution_x = scene.render.resolution_y = a.resolution
    scene.render.image_settings.file_format = "PNG"
    out = {"feeds_normal": feeds, "weight_nodes": [v.name for v in values], "frames": {}}
    for f in (fa, fb):
        frame = 1.0 + info["times_s"][f] * fps
        scene.frame_set(int(round(frame)))
        keys = mesh.data.shape_keys
        shape = {k.name: float(k.value) for k in keys.key_blocks} if keys else {}
        path = Path(a.render_dir) / f"frame_{f:04d}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        out["frames"][str(f)] = {
            "blender_frame": scene.frame_current,
            "weights": [float(v.outputs["Value"].default_value) for v in values],
            "exported_weights": weights[f],
            "wrinkle_keys": {k: v for k, v in shape.items() if k.startswith("wrinkle:")},
            "render": str(path)}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
