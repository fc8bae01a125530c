"""The Blender add-on: import a skinwrinkles export and play its wrinkles with the timeline.

``skinwrinkles blender-addon --out DIR`` writes this module, as it is, into
``DIR/skinwrinkles_wrinkles.zip`` (an installable add-on: Edit > Preferences >
Add-ons > Install). In Blender, File > Import > skinwrinkles animated glTF
(``bpy.ops.import_scene.skinwrinkles``) then:

1. imports ``wrinkled.glb`` with Blender's own glTF importer: the mesh, its
   armature or shape keys and their action, and the large wrinkles as shape
   keys ``wrinkle:<name>`` whose values the action animates with M(s);
2. wires the fine wrinkle maps into the skin material: the neutral normal map
   plus, per fine field, ``w_k (full_k - neutral)`` (vector math nodes), into
   the Normal Map node feeding the Principled BSDF's Normal;
3. keys each field's weight ``w_k`` (a Value node named ``skinwrinkles w<k>``)
   at every exported frame, so that the wrinkle maps deepen and fade as the
   timeline moves, exactly as the export's ``extras.skinwrinkles.fine.weights``.

The module needs nothing but Blender: it does not import skinwrinkles, and its
helpers that do not touch ``bpy`` (:func:`read_glb_json`, :func:`frame_weights`)
run anywhere.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

bl_info = {
    "name": "skinwrinkles: animated wrinkles",
    "author": "skinwrinkles",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "File > Import > skinwrinkles animated glTF",
    "description": "Import a skinwrinkles export and play its wrinkle maps and wrinkle "
                   "shape keys with the timeline",
    "category": "Import-Export",
}

__all__ = ["bl_info", "read_glb_json", "frame_weights", "wire_wrinkle_maps", "import_export",
           "register", "unregister"]


def read_glb_json(path: str | Path) -> dict:
    """The JSON chunk of a binary glTF.

    Parameters
    ----------
    path : str or Path
        A ``.glb`` file.

    Returns
    -------
    dict
        The glTF's JSON (``extras.skinwrinkles`` holds the wrinkle weights).

    Raises
    ------
    ValueError
        The file is not a binary glTF 2.0.
    """
    data = Path(path).read_bytes()
    if len(data) < 20 or data[:4] != b"glTF":
        raise ValueError(f"{path}: not a binary glTF (.glb)")
    version, _ = struct.unpack_from("<II", data, 4)
    n, kind = struct.unpack_from("<II", data, 12)
    if version != 2 or kind != 0x4E4F534A:
        raise ValueError(f"{path}: not a glTF 2.0 file with a JSON chunk")
    return json.loads(data[20:20 + n].decode("utf-8"))


def frame_weights(times: list, weights: list, t: float) -> list:
    """The fine fields' weights at time ``t``, linear between the exported frames.

    Parameters
    ----------
    times : list of float
        The frames' times, seconds, increasing.
    weights : list of list of float
        Per frame, one weight per fine field.
    t : float
        Seconds (held at the ends).

    Returns
    -------
    list of float
        One weight per field.

    Examples
    --------
    >>> frame_weights([0.0, 1.0], [[0.0, 1.0], [1.0, 0.0]], 0.25)
    [0.25, 0.75]
    """
    if not times:
        return []
    if t <= times[0]:
        return list(weights[0])
    if t >= times[-1]:
        return list(weights[-1])
    i = max(k for k in range(len(times)) if times[k] <= t)
    u = (t - times[i]) / (times[i + 1] - times[i])
    return [(1 - u) * a + u * b for a, b in zip(weights[i], weights[i + 1])]


def wire_wrinkle_maps(material, neutral: str | Path, full: list, weights: list,
                      times: list, fps: float) -> list:
    """Wire the fine wrinkle maps into a material and key their weights per frame.

    Parameters
    ----------
    material : bpy.types.Material
        The skin material (the glTF importer's, with a Principled BSDF).
    neutral : str or Path
        ``wrinkle_normal_neutral.png``.
    full : list of str or Path
        ``wrinkle_normal_<k>.png``, one per fine field.
    weights : list of list of float
        Per exported frame, one weight per field.
    times : list of float
        The exported frames' times, seconds.
    fps : float
        The scene's frames per second (Blender frame = 1 + t * fps).

    Returns
    -------
    list of bpy.types.ShaderNode
        The Value nodes holding each field's weight (named ``skinwrinkles w<k>``).
    """
    import bpy
    nt = material.node_tree
    bsdf = next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED")

    def image(path):
        node = nt.nodes.new("ShaderNodeTexImage")
        node.image = bpy.data.images.load(str(path), check_existing=True)
        node.image.colorspace_settings.name = "Non-Color"
        return node

    base = image(neutral)
    base.name = base.label = "skinwrinkles neutral"
    total = base.outputs["Color"]
    values = []
    for k, path in enumerate(full):
        img = image(path)
        img.name = img.label = f"skinwrinkles full {k + 1}"
        diff = nt.nodes.new("ShaderNodeVectorMath")
        diff.operation = "SUBTRACT"
        nt.links.new(img.outputs["Color"], diff.inputs[0])
        nt.links.new(base.outputs["Color"], diff.inputs[1])
        val = nt.nodes.new("ShaderNodeValue")
        val.name = val.label = f"skinwrinkles w{k + 1}"
        scale = nt.nodes.new("ShaderNodeVectorMath")
        scale.operation = "SCALE"
        nt.links.new(diff.outputs["Vector"], scale.inputs[0])
        nt.links.new(val.outputs["Value"], scale.inputs["Scale"])
        add = nt.nodes.new("ShaderNodeVectorMath")
        add.operation = "ADD"
        nt.links.new(total, add.inputs[0])
        nt.links.new(scale.outputs["Vector"], add.inputs[1])
        total = add.outputs["Vector"]
        for t, w in zip(times, weights):
            val.outputs["Value"].default_value = float(w[k])
            val.outputs["Value"].keyframe_insert("default_value", frame=1.0 + t * fps)
        values.append(val)
    nmap = nt.nodes.new("ShaderNodeNormalMap")
    nmap.name = nmap.label = "skinwrinkles normal map"
    nmap.inputs["Strength"].default_value = 1.0
    nt.links.new(total, nmap.inputs["Color"])
    nt.links.new(nmap.outputs["Normal"], bsdf.inputs["Normal"])
    return values


def import_export(path: str | Path) -> dict:
    """Import ``wrinkled.glb`` of an animated export and wire its wrinkles (needs Blender).

    Parameters
    ----------
    path : str or Path
        The export's ``wrinkled.glb``; its wrinkle maps (``wrinkle_normal_*.png``)
        lie beside it.

    Returns
    -------
    dict
        ``objects`` (names imported), ``material``, ``weights`` (the Value nodes'
        names), ``frames`` (Blender frames of the exported frames), ``shape_keys``.
    """
    import bpy
    path = Path(path)
    info = read_glb_json(path).get("extras", {}).get("skinwrinkles", {})
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=str(path))
    new = [o for o in bpy.data.objects if o not in before]
    mesh = next(o for o in new if o.type == "MESH")
    mat = mesh.active_material
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    times = list(info.get("times_s", []))
    fine = info.get("fine", {})
    full = sorted(path.parent.glob("wrinkle_normal_[0-9]*.png"),
                  key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    values = []
    neutral = path.parent / "wrinkle_normal_neutral.png"
    if neutral.is_file() and full and fine.get("weights"):
        values = wire_wrinkle_maps(mat, neutral, full, fine["weights"], times, fps)
    if times:
        bpy.context.scene.frame_start = 1
        bpy.context.scene.frame_end = int(round(1 + times[-1] * fps))
    keys = mesh.data.shape_keys
    return {"objects": [o.name for o in new], "material": mat.name,
            "weights": [v.name for v in values],
            "frames": [1.0 + t * fps for t in times],
            "shape_keys": [k.name for k in keys.key_blocks] if keys else []}


def _operator():
    import bpy
    from bpy_extras.io_utils import ImportHelper

    class SKINWRINKLES_OT_import(bpy.types.Operator, ImportHelper):
        """Import a skinwrinkles animated export (wrinkled.glb) and wire its wrinkles"""

        bl_idname = "import_scene.skinwrinkles"
        bl_label = "skinwrinkles animated glTF"
        filename_ext = ".glb"

        def execute(self, context):
            import_export(self.filepath)
            return {"FINISHED"}

    return SKINWRINKLES_OT_import


_classes: list = []


def _menu(self, context):
    self.layout.operator("import_scene.skinwrinkles", text="skinwrinkles animated glTF (.glb)")


def register() -> None:
    """Register the import operator and its File > Import menu entry (Blender calls it)."""
    import bpy
    op = _operator()
    bpy.utils.register_class(op)
    _classes.append(op)
    bpy.types.TOPBAR_MT_file_import.append(_menu)


def unregister() -> None:
    """Remove what :func:`register` added (Blender calls it)."""
    import bpy
    bpy.types.TOPBAR_MT_file_import.remove(_menu)
    while _classes:
        bpy.utils.unregister_class(_classes.pop())
