"""Import an export's mesh into Blender (bpy, headless), check its material, render a frame.

    python tools/blender_check.py MESH [MESH ...] --normal normal.png --render-dir DIR

For each MESH (``wrinkled.obj`` with its MTL, or ``wrinkled.glb``) in a fresh
empty Blender scene: import it with Blender's own importer, then for every
material of the imported objects that has a normal map, follow the node links
back from the Principled BSDF's Normal input: it must be fed by a Normal Map
node (its strength recorded) whose Color is an Image Texture; the image's
pixels are compared with ``--normal`` (the export's ``normal.png``). Then one
frame is rendered with Cycles on the CPU (8 samples, 128 x 128 unless told, a camera and a
sun along the mesh's mean normal, or along ``--view X,Y,Z`` in Blender's axes: ``0,-1,0``
looks at the front of a glTF whose front is +z) to ``DIR/<mesh stem>_<suffix>.png``.
``--view`` may be given several times (``_<suffix>_<k>.png`` after the first).

Prints one JSON object (the last line of stdout): for each mesh, its
``materials`` (name -> {"normal_input", "strength", "image", "image_matches",
"colorspace", "base_color", "alpha"}), ``render`` (the first PNG written), ``renders``, ``vertices``, ``triangles``,
``loop_uvs`` (material -> its loops' UVs, for a mesh of at most 5000 loops) and
``seconds``. Needs ``bpy``
(``pip install bpy``, Python 3.11); ``tests/test_blender.py`` runs it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def _principled_normal(mat) -> dict:
    """Follow the Principled BSDF's Normal input back to its Normal Map and image."""
    out = {"normal_input": None, "strength": None, "image": None, "image_node": None,
           "colorspace": None}
    if not mat.use_nodes or mat.node_tree is None:
        return out
    bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if bsdf is None or not bsdf.inputs["Normal"].links:
        return out
    nmap = bsdf.inputs["Normal"].links[0].from_node
    out["normal_input"] = nmap.type
    if nmap.type != "NORMAL_MAP":
        return out
    out["strength"] = float(nmap.inputs["Strength"].default_value)
    links = nmap.inputs["Color"].links
    if links and links[0].from_node.type == "TEX_IMAGE" and links[0].from_node.image:
        img = links[0].from_node.image
        out["image_node"] = links[0].from_node
        out["image"] = img.name
        out["colorspace"] = img.colorspace_settings.name
    return out


def _principled_colour(mat) -> dict:
    """The Principled BSDF's Base Color ("texture" when an image feeds it, else its RGB)
    and Alpha (its value, or "linked" when a node feeds it)."""
    out = {"base_color": None, "alpha": None}
    if mat.node_tree is None:
        return out
    bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
    if bsdf is None:
        return out
    bc, al = bsdf.inputs["Base Color"], bsdf.inputs["Alpha"]
    out["base_color"] = ("texture" if bc.links else [round(float(x), 6) for x in
                                                     bc.default_value[:3]])
    out["alpha"] = "linked" if al.links else float(al.default_value)
    return out


def _pixels(img):
    """The image's pixels as a list of floats, RGBA, bottom row first (Blender's order)."""
    import numpy as np
    a = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(a)
    return a.reshape(img.size[1], img.size[0], img.channels)


def check(mesh: Path, normal: Path, render_dir: Path, suffix: str, resolution: int = 128,
          samples: int = 8, views: list | None = None) -> dict:
    """Import ``mesh``, inspect its materials' normal wiring, render one frame."""
    import bpy
    import numpy as np
    from mathutils import Vector

    t0 = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if mesh.suffix.lower() == ".obj":
        bpy.ops.wm.obj_import(filepath=str(mesh))
    else:
        bpy.ops.import_scene.gltf(filepath=str(mesh))
    # the meshes the file holds, not the importer's bone display shapes (an Icosphere
    # for a skinned file), which would also widen the camera's framing
    shapes = {pb.custom_shape.name for a in bpy.context.scene.objects if a.type == "ARMATURE"
              for pb in a.pose.bones if pb.custom_shape is not None}
    objs = [o for o in bpy.context.scene.objects if o.type == "MESH" and o.name not in shapes]
    ref = bpy.data.images.load(str(normal), check_existing=False)
    want = _pixels(ref)[..., :3]
    mats = {}
    for o in objs:
        for slot in o.material_slots:
            if slot.material is None or slot.material.name in mats:
                continue
            info = _principled_normal(slot.material)
            info.update(_principled_colour(slot.material))
            node = info.pop("image_node")
            if node is not None:
                got = _pixels(node.image)[..., :3]
                info["image_matches"] = bool(got.shape == want.shape and
                                             float(np.abs(got - want).max()) <= 1.5 / 255)
            mats[slot.material.name] = info
    # camera and sun along the mesh's area-weighted mean normal, looking at its centre
    pts, normal_sum = [], Vector((0.0, 0.0, 0.0))
    for o in objs:
        mw = o.matrix_world
        pts += [mw @ v.co for v in o.data.vertices]
        for p in o.data.polygons:
            normal_sum += (mw.to_3x3() @ p.normal) * p.area
    lo = Vector([min(p[i] for p in pts) for i in range(3)])
    hi = Vector([max(p[i] for p in pts) for i in range(3)])
    centre, size = (lo + hi) / 2, max((hi - lo).length, 1e-6)
    mean = normal_sum.normalized() if normal_sum.length > 0 else Vector((0, -1, 0))
    scene = bpy.context.scene
    cam_data = bpy.data.cameras.new("camera")
    cam_data.clip_start, cam_data.clip_end = size * 1e-3, size * 100
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    scene.collection.objects.link(sun)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = int(samples)
    scene.cycles.seed = 0
    scene.render.resolution_x = scene.render.resolution_y = int(resolution)
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    renders = []
    for k, v in enumerate(views or [None]):
        view = mean if v is None else Vector(v).normalized()
        cam.location = centre + view * size * 1.1
        cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
        sun.rotation_euler = (-(view + Vector((0.3, 0.2, 0.4)))).to_track_quat(
            "-Z", "Y").to_euler()
        out = render_dir / f"{mesh.stem}_{suffix}{f'_{k}' if k else ''}.png"
        scene.render.filepath = str(out)
        bpy.ops.render.render(write_still=True)
        renders.append(str(out))
    out = renders[0]
    for o in objs:                           # Blender's own MikkTSpace tangents, per loop
        me = o.data
        me.calc_tangents(uvmap=me.uv_layers.active.name)
        nl, nv = len(me.loops), len(me.vertices)
        co, vidx = np.empty(3 * nv, np.float32), np.empty(nl, np.int32)
        tan, sign = np.empty(3 * nl, np.float32), np.empty(nl, np.float32)
        me.vertices.foreach_get("co", co)
        me.loops.foreach_get("vertex_index", vidx)
        me.loops.foreach_get("tangent", tan)
        me.loops.foreach_get("bitangent_sign", sign)
        uv = np.empty(2 * nl, np.float32)
        me.uv_layers.active.data.foreach_get("uv", uv)
        mw = np.array(o.matrix_world, np.float64)
        co = co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]
        np.savez(render_dir / f"{mesh.stem}_{suffix}_{o.name}_tangents.npz", co=co,
                 vertex=vidx, tangent=tan.reshape(-1, 3) @ mw[:3, :3].T, sign=sign,
                 uv=uv.reshape(-1, 2))
    small = sum(len(o.data.loops) for o in objs) <= 5000
    uvs = {}
    for o in objs if small else []:          # the loops' texture coordinates, per material
        layer = o.data.uv_layers.active
        for poly in o.data.polygons:
            slots = o.material_slots
            name = (slots[poly.material_index].material.name
                    if poly.material_index < len(slots) and slots[poly.material_index].material
                    else "(no material)")
            uvs.setdefault(name, []).extend(
                list(layer.data[i].uv) for i in poly.loop_indices)
    return {"objects": [o.name for o in objs], "materials": mats, "render": str(out),
            "renders": renders,
            "vertices": sum(len(o.data.vertices) for o in objs),
            "triangles": sum(len(o.data.polygons) for o in objs),
            "loop_uvs": uvs, "seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    """Check each mesh named on the command line; print the results as one JSON line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+", type=Path)
    ap.add_argument("--normal", type=Path, required=True, help="the export's normal.png")
    ap.add_argument("--render-dir", type=Path, required=True)
    ap.add_argument("--resolution", type=int, default=128, help="render side, pixels")
    ap.add_argument("--samples", type=int, default=8, help="Cycles samples")
    ap.add_argument("--view", action="append", default=None, metavar="X,Y,Z",
                    type=lambda t: tuple(float(x) for x in t.split(",")),
                    help="camera direction from the centre, Blender axes (repeatable; "
                         "default the mesh's mean normal)")
    args = ap.parse_args(argv)
    args.render_dir.mkdir(parents=True, exist_ok=True)
    res = {}
    for m in args.meshes:
        res[str(m)] = check(m, args.normal, args.render_dir, m.suffix.lstrip(".").lower(),
                            args.resolution, args.samples, args.view)
    sys.stdout.write("\n" + json.dumps(res) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
