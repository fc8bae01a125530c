"""Build two small animated glTF files with Blender's own exporter (bpy, headless).

    python tools/blender_make_rig.py OUT_DIR

- ``finger.glb``: a 40 x 10 mm strip (a finger lying flat) with an armature of two
  bones along it, weights blending over 10 mm about the joint; the second bone
  bends 60 degrees in the strip's plane at frame 13 and back at frame 25.
- ``patch.glb``: a 20 x 20 mm patch with two shape keys, ``squeeze`` (20 %
  shorter along x) and ``stretch`` (20 % longer), keyed 0 / 1 / 0 and 0 / 0 / 1
  at frames 1, 13, 25.

Scenes are 24 fps, so frame 13 is t = 0.5 s. ``tests/test_blender.py`` runs it and
plays both files through skinwrinkles (``animation.kind = "file"``).
"""

from __future__ import annotations

import sys
from pathlib import Path


def _grid(name, nx, ny, sx, sy):
    import bpy
    verts = [(sx * i / (nx - 1), sy * (j / (ny - 1) - 0.5), 0.0)
             for j in range(ny) for i in range(nx)]
    faces = [(j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i)
             for j in range(ny - 1) for i in range(nx - 1)]
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def finger(out: Path) -> None:
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = 24, 1, 25
    L = 0.04
    ob = _grid("finger", 41, 11, L, 0.01)
    arm = bpy.data.armatures.new("rig")
    rig = bpy.data.objects.new("rig", arm)
    scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    b1 = arm.edit_bones.new("base")
    b1.head, b1.tail = (0.0, 0.0, 0.0), (L / 2, 0.0, 0.0)
    b2 = arm.edit_bones.new("tip")
    b2.head, b2.tail, b2.parent = (L / 2, 0.0, 0.0), (L, 0.0, 0.0), b1
    b1.roll = b2.roll = 0.0
    bpy.ops.object.mode_set(mode="OBJECT")
    g1, g2 = ob.vertex_groups.new(name="base"), ob.vertex_groups.new(name="tip")
    for v in ob.data.vertices:
        w = min(max((v.co.x - (L / 2 - 0.005)) / 0.01, 0.0), 1.0)
        g1.add([v.index], 1.0 - w, "REPLACE")
        g2.add([v.index], w, "REPLACE")
    mod = ob.modifiers.new("armature", "ARMATURE")
    mod.object = rig
    ob.parent = rig
    pb = rig.pose.bones["tip"]
    pb.rotation_mode = "XYZ"
    for frame, deg in ((1, 0.0), (13, 60.0), (25, 0.0)):
        pb.rotation_euler = (0.0, 0.0, deg * 3.141592653589793 / 180.0)
        pb.keyframe_insert("rotation_euler", frame=frame)
    bpy.ops.export_scene.gltf(filepath=str(out / "finger.glb"), export_format="GLB",
                              export_animations=True, export_skins=True)


def patch(out: Path) -> None:
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = 24, 1, 25
    ob = _grid("patch", 21, 21, 0.02, 0.02)
    ob.shape_key_add(name="Basis")
    for name, k in (("squeeze", 0.8), ("stretch", 1.2)):
        key = ob.shape_key_add(name=name)
        for i, v in enumerate(ob.data.vertices):
            key.data[i].co.x = 0.01 + k * (v.co.x - 0.01)
    keys = ob.data.shape_keys.key_blocks
    for frame, (a, b) in ((1, (0.0, 0.0)), (13, (1.0, 0.0)), (25, (0.0, 1.0))):
        keys["squeeze"].value, keys["stretch"].value = a, b
        keys["squeeze"].keyframe_insert("value", frame=frame)
        keys["stretch"].keyframe_insert("value", frame=frame)
    bpy.ops.export_scene.gltf(filepath=str(out / "patch.glb"), export_format="GLB",
                              export_animations=True, export_morph=True)


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    finger(out)
    patch(out)
    print("ok")
