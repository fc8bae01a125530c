"""Export a wrinkled scene for other tools: glTF 2.0 or OBJ + MTL, with its maps.

What is written (``skinwrinkles export SCENE --out DIR``):

* the mesh with its large-scale wrinkles displaced (refined around them when the
  scene says so), as ``wrinkled.glb`` (glTF 2.0 binary, metres, as glTF
  requires) or ``wrinkled.obj`` + ``wrinkled.mtl``; for an animated scene one
  file per frame (``frame_0000.glb``, ...), each frame with its wrinkles
  modulated by the skin's shrinkage (Equations 4 and 5);
* ``base_color.png``: the skin colour of Equation 6, ``c = b - m a_m - h a_h``
  (glTF ``baseColorTexture``; OBJ ``map_Kd``);
* ``normal.png``: the tangent-space normal map of the fine-scale wrinkles
  (glTF ``normalTexture``, OpenGL / glTF convention, +x = +u, +y = +v, so no
  green flip is needed in Blender or Unity; Unreal expects DirectX and flips
  green on import when told the map is OpenGL);
* ``height.png``, ``height_1.png``, ``height_2.png``: 16-bit height maps
  (1 = untouched skin) of the superimposed and the two fine-scale families
  (OBJ ``map_Bump``); ``normal16.png`` the normal map at 16 bits;
* for an animation with fine-scale wrinkles, each frame's own height and
  normal map, the fine wrinkles modulated by that frame's shrinkage
  (Equations 4 and 5): embedded in ``frame_0000.glb`` (and written as
  ``frame_0000_height.png``), or ``frame_0000.mtl`` naming
  ``frame_0000_normal.png`` for OBJ; the top-level maps are the carved,
  unmodulated ones;
* ``export.json``: what was written, counts, units and conventions.

The glTF has one mesh with one primitive per material of the input file
(``"material:NAME"`` groups, names kept; the materials ``part.select`` does not
name get no wrinkle maps), NORMAL and TANGENT (xyz along +u, w the handedness:
:func:`vertex_tangents`), and ``doubleSided`` as the input said. When the input
has per-corner UVs (``Mesh.FUV``) the mesh is written split at its UV seams
(:func:`skinwrinkles.mesh.geometry.split_at_seams`), positions ``V[vertex_of]``
and UVs ``UV[uv_of]`` exactly. The MTL names the normal map as
``map_Bump -bm 1.0 normal.png``, which Blender's OBJ importer wires as a Normal
Map node of strength 1 (``tests/test_blender.py`` checks both files in Blender).

What ``part.select`` leaves out is written too, unwrinkled and at rest, one primitive
(glTF) or object (OBJ) per material of the file, in the colours the renderer draws it
with (:func:`skinwrinkles.export.glb.carried_material`: the back of the head in the
skin colour, eyes and teeth, see-through layers masked out). When the mesh file is a glTF, the glTF
export is the artist's file again with the wrinkles in it
(:func:`skinwrinkles.export.reexport.reexport_gltf`: its nodes, meshes, vertex order,
UVs, morph targets, skins, animations and materials kept); ``export.json`` says so under
``"reexport"``, or in a note why it could not.

Textures embedded in the ``.glb`` are 8-bit PNGs (what every glTF importer
reads); the 16-bit files lie beside it. glTF texture coordinates have v
downward, trimesh flips them on export, so an image written with row 0 at
v = 1 (this project's convention) maps the right way up.

Cylindrical texture spaces (u wraps around) get their seam vertices
duplicated so that no triangle interpolates u across the whole texture: the
exported vertex count is then larger than the mesh's (``export.json`` says
by how many).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from skinwrinkles.core.resources import (export_bytes, frame_bytes, require_frames,
                                          require_memory)
from skinwrinkles.core.units import EXPORT_UNITS, UNIT_TO_MM
from skinwrinkles.io.meshes import write_obj as write_obj_file
from skinwrinkles.io.output import atomic_path
from skinwrinkles.mesh.geometry import split_at_seams, vertex_normals
from skinwrinkles.session import Session
from skinwrinkles.export.glb import (GlbBuffers, carried_face_names, carried_material, mean_rgb,
                                     png_bytes, save_mesh_glb, unweld_seam, vertex_tangents)

__all__ = ["Maps", "bake_maps", "unweld_seam", "vertex_tangents", "png_bytes", "write_gltf",
           "write_mtl", "write_obj", "obj_name", "export_scene", "FORMATS", "UNIT_SCALE"]

FORMATS = ("gltf", "obj")
UNIT_SCALE = {u: 1.0 / UNIT_TO_MM[u] for u in EXPORT_UNITS}
"""Factor from millimetres to each unit an export may be written in (from the one table,
:data:`skinwrinkles.core.units.UNIT_TO_MM`)."""

UNWRINKLED = "unwrinkled"
"""The material of what ``part.select`` left out, in an export (no wrinkle maps)."""


@dataclass
class Maps:
    """The texture images of an export, each row 0 at v = 1, values in [0, 1].

    Attributes
    ----------
    heights : list of (size, size) ndarray
        The two families' height images (1 = untouched skin).
    height : (size, size) ndarray
        Their superimposition.
    normal : (size, size, 3) ndarray
        Tangent-space normal map.
    base_color : (size, size, 3) ndarray
        Equation 6 colour.
    depth_px : float
        The bump depth used for the normal map, in texels.
    """

    heights: list
    height: np.ndarray
    normal: np.ndarray
    base_color: np.ndarray
    depth_px: float


def bake_maps(heights: list, combine: str, bump_depth_mm: float, texel_mm: float,
              base_rgb: np.ndarray, wrap_u: bool = False, color_size: int | None = None) -> Maps:
    """The export's images from the fine-scale height fields and the skin colour.

    Parameters
    ----------
    heights : list of (size, size) ndarray
        The fine-scale height images (1 = untouched skin).
    combine : {'sum', 'min'}
        How the families are superimposed (``fine.combine``).
    bump_depth_mm : float
        How deep a furrow of height 0 is, mm (``fine.bump_depth_mm``).
    texel_mm : float
        The side of a texel on the skin, mm.
    base_rgb : (3,) ndarray
        The colour of Equation 6 (``SkinColor.rgb()``), in [0, 1].
    wrap_u : bool
        Texture u is periodic.
    color_size : int, optional
        Side of the base-colour image in pixels (default: the height images' size).

    Returns
    -------
    Maps
        The height, normal and base-colour images.
    """
    from skinwrinkles.wrinkles.furrows import normal_map, superimpose
    h = np.asarray(heights[0], dtype=np.float64)
    for other in heights[1:]:
        h = superimpose(h, other, combine)
    depth_px = float(bump_depth_mm / texel_mm) if texel_mm > 0 and np.isfinite(texel_mm) else 1.0
    nrm = normal_map(h, depth_px=depth_px, wrap_u=wrap_u)
    size = h.shape[0] if color_size is None else int(color_size)
    base = np.broadcast_to(np.clip(np.asarray(base_rgb, float), 0, 1), (size, size, 3)).copy()
    return Maps(heights=[np.asarray(x, float) for x in heights], height=h, normal=nrm,
                base_color=base, depth_px=depth_px)


def _primitives(F: np.ndarray, materials: dict | None, name: str) -> list[tuple[str, np.ndarray]]:
    """(material name, face ids) of each primitive: one per material, the rest under ``name``."""
    if not materials:
        return [(name, np.arange(len(F)))]
    seen = np.zeros(len(F), bool)
    out = []
    for mname, faces in materials.items():
        faces = np.asarray(faces, np.int64).reshape(-1)
        if faces.size and (faces.min() < 0 or faces.max() >= len(F)):
            raise ValueError(f"materials[{mname!r}] names faces outside 0..{len(F) - 1}")
        faces = faces[~seen[faces]]                      # a face belongs to its first material
        seen[faces] = True
        if faces.size:
            out.append((str(mname), np.unique(faces)))
    if not seen.all():
        rest = np.flatnonzero(~seen)
        out.append((name if name not in dict(out) else f"{name}_rest", rest))
    return out


def write_gltf(path: str | Path, V: np.ndarray, F: np.ndarray, UV: np.ndarray, N: np.ndarray,
               maps: Maps, unit: str = "m", name: str = "skin", FUV: np.ndarray | None = None,
               materials: dict | None = None, wrinkled: list | None = None,
               double_sided: bool = False) -> Path:
    """Write a binary glTF 2.0 (.glb): one mesh, one primitive per material, tangents, textures.

    The vertex attributes are POSITION (metres unless ``unit`` says otherwise),
    NORMAL, TANGENT (:func:`vertex_tangents`, so validators do not warn and every
    viewer uses the same tangent frame as the normal map; on the wrinkled
    materials' primitives) and TEXCOORD_0 (glTF's v down: ``(u, 1 - v)``), shared
    by the primitives; each primitive has its own indices. With ``FUV`` the mesh
    is written split at its UV seams
    (:func:`skinwrinkles.mesh.geometry.split_at_seams`): positions ``V[vertex_of]``
    and UVs ``UV[uv_of]`` exactly. The wrinkled materials get ``maps.base_color``
    as ``baseColorTexture`` and ``maps.normal`` as ``normalTexture`` (scale 1);
    the others keep their name, without maps, in the colour the renderer draws them
    with (:func:`~skinwrinkles.export.glb.carried_material`: skin-coloured back of the
    head, eyes, teeth; see-through layers masked out).

    Parameters
    ----------
    path : path-like
        The ``.glb`` to write (atomically).
    V : (n, 3) ndarray, mm
        Vertices (the welded surface when ``FUV`` is given).
    F : (m, 3) ndarray
        Triangles.
    UV : (n, 2) or (k, 2) ndarray
        Texture coordinates, v up: per vertex, or the rows ``FUV`` indexes.
    N : (n, 3) ndarray
        Unit vertex normals (per row of V).
    maps : Maps
        The wrinkle images.
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates (glTF's own unit is the metre).
    name : str
        Name of the mesh and node, and of the material of faces no material names.
    FUV : (m, 3) int ndarray, optional
        Per-corner UV rows (libigl's FTC): the mesh is split at UV seams.
    materials : dict of str to (p,) int ndarray, optional
        Material name -> its faces; one primitive each, in this order (a face
        in two is the first's). Faces in none form a primitive of material ``name``.
    wrinkled : list of str, optional
        The materials that get the wrinkle maps (default: all).
    double_sided : bool
        The materials' ``doubleSided`` (keep the input's).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        For an unknown unit or faces out of range in ``materials``.
    """
    import pygltflib as gl

    if unit not in UNIT_TO_MM:
        raise ValueError(f"unit must be one of {', '.join(EXPORT_UNITS)}, got {unit!r}")
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    UV = np.asarray(UV, np.float64)
    N = np.asarray(N, np.float64)
    if FUV is not None:
        F, vertex_of, uv_of = split_at_seams(F, FUV)
        V, N, UV = V[vertex_of], N[vertex_of], UV[uv_of]
    T = vertex_tangents(V, F, UV, N)
    prims = _primitives(F, materials, name)
    wrinkled = None if wrinkled is None else {str(w) for w in wrinkled}
    skin_rgb = mean_rgb(maps.base_color)

    buf = GlbBuffers()
    view, accessor = buf.view, buf.accessor

    pos, nrm, tan, tex = buf.vertex_attributes(V / UNIT_TO_MM[unit], N, T, UV)
    images = [gl.Image(bufferView=view(png_bytes(img)), mimeType="image/png", name=n)
              for n, img in (("base_color", maps.base_color), ("normal", maps.normal))]
    sampler = gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR,
                         wrapS=gl.REPEAT, wrapT=gl.REPEAT)
    textures = [gl.Texture(sampler=0, source=0, name="base_color"),
                gl.Texture(sampler=0, source=1, name="normal")]
    mats, primitives = [], []
    for mname, faces in prims:
        skin = wrinkled is None or mname in wrinkled
        pbr = gl.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.6)
        mat = gl.Material(name=mname, pbrMetallicRoughness=pbr, doubleSided=bool(double_sided))
        if skin:
            pbr.baseColorTexture = gl.TextureInfo(index=0)
            mat.normalTexture = gl.NormalMaterialTexture(index=1, scale=1.0)
        else:   # carried: skin, eyes and teeth in the renderer's colours, veils hidden
            pbr.baseColorFactor, mode = carried_material(mname, skin_rgb)
            if mode != "OPAQUE":
                mat.alphaMode = mode
        mats.append(mat)
        idx = accessor(F[faces].reshape(-1).astype(np.uint32), gl.SCALAR,
                       gl.ELEMENT_ARRAY_BUFFER)
        # tangents serve the normal map only (a validator reports them unused elsewhere);
        # the UVs stay on every primitive, for the artist's own textures of that material
        primitives.append(gl.Primitive(
            attributes=gl.Attributes(POSITION=pos, NORMAL=nrm, TANGENT=tan if skin else None,
                                     TEXCOORD_0=tex),
            indices=idx, material=len(mats) - 1, mode=gl.TRIANGLES))
    return save_mesh_glb(path, name, primitives, buf, mats, textures, images, [sampler])


def obj_name(name: str) -> str:
    """A material or object name as OBJ and MTL lines can hold it (no spaces).

    Parameters
    ----------
    name : str
        Any name (a glTF material's may have spaces).

    Returns
    -------
    str
        The name with each run of white space one underscore.

    Examples
    --------
    >>> obj_name("Eye  L")
    'Eye_L'
    """
    import re
    return re.sub(r"\s+", "_", str(name).strip()) or UNWRINKLED


def write_mtl(path: str | Path, name: str = "skin", normal: str = "normal.png",
              height: str = "height.png", plain: tuple = (), skin_rgb=None) -> Path:
    """An MTL for material ``name`` that Blender, Maya and the others wire as meant.

    ``map_Kd`` is the base colour; the wrinkle normal map is given twice:
    ``map_Bump -bm 1.0 normal.png``, which Blender's OBJ importer wires as a
    Normal Map node of strength 1 into the Principled BSDF's Normal (a bare
    ``map_Bump`` would be read as a normal map of strength 0, and Blender
    ignores ``norm``), and ``norm normal.png`` for the importers that read it.
    The height map is named in a comment only (the importers that read
    ``map_Bump`` would take it for a normal map).

    Parameters
    ----------
    path : path-like
        The ``.mtl`` to write (atomically).
    name : str
        The material's name (``newmtl``, the OBJ's ``usemtl``).
    normal : str
        The normal map's file name, beside the MTL.
    height : str
        The 16-bit height map's file name (named in a comment).
    plain : tuple of str
        More materials, without wrinkle maps (the unwrinkled part): each with the
        ``Kd`` (and ``d`` 0 for a see-through layer) of
        :func:`~skinwrinkles.export.glb.carried_material`.
    skin_rgb : (3,) array_like, optional
        Equation 6's colour, for the plain materials of skin (default the ``[skin]``
        table's defaults).

    Returns
    -------
    Path
        The file written.
    """
    text = (f"# skinwrinkles export; the height map is {height} (16-bit, 1 = untouched skin)\n"
            f"# {normal} holds data, not colour: Blender's OBJ importer reads it as sRGB, set its\n"
            f"# Image Texture's Color Space to Non-Color (its glTF importer does so itself)\n"
            f"newmtl {name}\nKa 0 0 0\nKd 1 1 1\nKs 0.04 0.04 0.04\n"
            f"Ns 40\nillum 2\nmap_Kd base_color.png\nmap_Bump -bm 1.0 {normal}\n"
            f"norm {normal}\n")
    if skin_rgb is None:
        from skinwrinkles.render.skin_color import SkinColor
        skin_rgb = SkinColor().rgb()
    for other in plain:
        (r, g, b, a), _ = carried_material(other, skin_rgb)
        text += (f"\nnewmtl {obj_name(other)}\nKa 0 0 0\nKd {r:.6f} {g:.6f} {b:.6f}\n"
                 f"Ks 0.04 0.04 0.04\nNs 40\nillum 2\n" + ("d 0\n" if a < 1 else ""))
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_obj(path: str | Path, V: np.ndarray, F: np.ndarray, UV: np.ndarray, N: np.ndarray,
              mtl: str = "wrinkled.mtl", unit: str = "m", name: str = "skin",
              parts: list | None = None) -> Path:
    """Write an OBJ with texture coordinates and normals that uses material ``name`` of ``mtl``.

    Written through the one OBJ text writer, :func:`skinwrinkles.io.meshes.obj_text`. With
    ``parts`` the triangles from each part's first row on are their own object and
    material (what ``part.select`` left out: eyes, teeth, each with the file's material
    name; :func:`write_mtl` gives them no wrinkle maps).

    Parameters
    ----------
    path : path-like
        The ``.obj`` to write.
    V : (n, 3) ndarray
        Vertices, mm; written in ``unit``.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Texture coordinates, v up.
    N : (n, 3) ndarray
        Unit vertex normals.
    mtl : str
        The material library file the OBJ names (``mtllib``).
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    name : str
        The material (``usemtl``) and object name of the first triangles.
    parts : list of (str, int), optional
        More objects: (material and object name, first triangle), in increasing order;
        each runs to the next one's first triangle or the end.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        For an unknown unit, or parts' first triangles not increasing within ``0..len(F)``.
    """
    if unit not in EXPORT_UNITS:
        raise ValueError(f"unit must be one of {', '.join(EXPORT_UNITS)}, got {unit!r}")
    if not parts:
        return write_obj_file(path, V, F, UV, N, unit=unit, mtllib=mtl, material=name,
                              comment=f"skinwrinkles export, unit {unit}")
    from skinwrinkles.core.units import mm_per
    from skinwrinkles.io.meshes import obj_text
    F = np.asarray(F, np.int64)
    starts = [int(k) for _, k in parts]
    if any(not 0 <= k <= len(F) for k in starts) or starts != sorted(starts):
        raise ValueError(f"parts' first triangles must increase within 0..{len(F)}, "
                         f"got {starts}")
    text = obj_text(np.asarray(V, np.float64) / mm_per(unit, str(path)), F, UV, N, mtllib=mtl,
                    material=name, comment=f"skinwrinkles export, unit {unit}")
    i0 = text.index("\nf ") + 1 if len(F) else len(text)
    lines = text[i0:].split("\n")           # one line per triangle, then ""
    for (pname, k) in reversed(list(parts)):
        pname = obj_name(pname)
        lines.insert(k, f"o {pname}\nusemtl {pname}\ns 1")
    with atomic_path(path) as tmp:
        tmp.write_text(text[:i0] + "\n".join(lines))
    return Path(path)


@dataclass
class ExportReport:
    """What :func:`export_scene` wrote."""

    files: list = field(default_factory=list)
    info: dict = field(default_factory=dict)


def _file_layout(scene, model) -> dict:
    """What the input file says about its render mesh, when the rest mesh is still its mesh.

    ``FUV`` and ``UV`` (the file's per-corner UVs, written exactly), ``materials``
    (``"material:NAME"`` groups -> faces), ``wrinkled`` (the materials ``part.select``
    names; all when it names none) and ``double_sided``; empty when the body has no
    FUV or the mesh was refined (its triangles are no longer the file's).
    """
    body = model.body
    out: dict = {"double_sided": bool(getattr(body, "double_sided", False))}
    groups = getattr(body, "groups", None) or {}
    F = np.asarray(model.F)
    same = F.shape == np.asarray(body.F).shape and np.array_equal(F, body.F)
    if not same:
        return out
    mats = {k.split(":", 1)[1]: np.asarray(v) for k, v in groups.items()
            if k.startswith("material:")}
    if mats:
        out["materials"] = mats
        select = [str(s) for s in (getattr(scene.part, "select", None) or [])]
        picked = [s.split(":", 1)[1] for s in select if s.startswith("material:")]
        if picked:
            out["wrinkled"] = picked
    FUV, UV = getattr(body, "FUV", None), getattr(body, "UV", None)
    if FUV is not None and UV is not None:
        out["FUV"], out["UV"] = np.asarray(FUV), np.asarray(UV, np.float64)
    return out


def _skin_name(scene) -> str:
    """The wrinkled material's name in a glTF of a selection: the one ``part.select``
    names, else the scene's name."""
    picked = [str(x).split(":", 1)[-1] for x in (scene.part.select or [])]
    return picked[0] if len(picked) == 1 else scene.name


def _carried_names(model) -> list[str]:
    """Each carried (unselected) triangle's material in the file, or :data:`UNWRINKLED`
    (the front of each sclera: its eye's iris, :func:`~skinwrinkles.export.glb.carried_face_names`)."""
    body = model.body
    mesh = getattr(body, "mesh", None)
    carried = model.carried_mesh
    names = [UNWRINKLED] * len(carried.F)
    if mesh is None or getattr(body, "faces", None) is None:
        return names
    rest = np.setdiff1d(np.arange(len(mesh.F)), body.faces)   # as the body's carried part
    if len(rest) != len(carried.F):
        return names
    where = np.full(len(mesh.F), -1)
    mats = [k for k in mesh.groups if k.startswith("material:")]
    for i, k in enumerate(mats):
        g = np.asarray(mesh.groups[k], np.int64)
        g = g[where[g] < 0]                                  # a face's first material
        where[g] = i
    names = [mats[w].split(":", 1)[1] if w >= 0 else UNWRINKLED for w in where[rest]]
    return carried_face_names(carried, names)        # the front of each sclera: its iris


def _with_carried(scene, model, V2, F2, UV2, N2, layout: dict):
    """The export mesh with the carried (unselected) part appended, and the layout naming it.

    The body keeps its material (the one ``part.select`` names, else the scene's name);
    the carried triangles keep their file's materials (:data:`UNWRINKLED` where they have
    none), grouped by material, at rest. Returns the arrays, the layout and the OBJ parts
    ``[(material, first triangle), ...]``.
    """
    carried = model.carried_mesh
    nb, mb = len(V2), len(F2)
    skin = _skin_name(scene)
    names = [n if n != skin else f"{n}_{UNWRINKLED}" for n in _carried_names(model)]
    order_names = list(dict.fromkeys(names))
    key = np.array([order_names.index(n) for n in names], np.int64)
    order = np.argsort(key, kind="stable")
    cuv = carried.UV if carried.UV is not None else np.zeros((len(carried.V), 2))
    V2, UV2 = np.r_[V2, carried.V], np.r_[UV2, cuv]
    N2, F2 = np.r_[N2, carried.N], np.r_[F2, np.asarray(carried.F)[order] + nb]
    materials = {skin: np.arange(mb)}
    parts = []
    start = mb
    for i, n in enumerate(order_names):
        count = int((key == i).sum())
        materials[n] = np.arange(start, start + count)
        parts.append((n, start))
        start += count
    layout = {**layout, "materials": materials, "wrinkled": [skin]}
    return V2, F2, UV2, N2, layout, parts


def _out_folder(stage: Path) -> Path:
    """The output folder an OutputDir's staging folder will be committed to (for messages)."""
    return stage.parent if stage.name.startswith(".staging-") else stage


def export_scene(scene, path: Callable[[str], Path], fmt: str = "gltf", frames: int | None = None,
                 size: int | None = None, unit: str = "m", animate_maps: bool = True,
                 progress=None, per_frame: bool = False, into_file: bool = True) -> ExportReport:
    """Export a scene's wrinkled mesh and maps through ``path(name)``.

    Parameters
    ----------
    scene : Scene
        The scene to export.
    path : callable
        Gives where to write each file name (``OutputDir.path``).
    fmt : {'gltf', 'obj'}
        File format.
    frames : int, optional
        Frames of the animation to write (default: the scene's
        ``animation.frames`` when it is animated; 1 = the rest pose only).
    size : int, optional
        Texture side in pixels (default ``fine.size``).
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates (glTF importers expect metres).
    animate_maps : bool
        For an animation, give each frame its own height and normal map, the
        fine-scale wrinkles modulated by that frame's shrinkage (Equations 4
        and 5, ``fine.r_fine``); otherwise every frame uses the carved maps.
    progress : callable, optional
        Called with a one-line message as each step starts.
    per_frame : bool
        For a glTF of an animation, one ``frame_NNNN.glb`` per frame (the old
        way) instead of one animated ``wrinkled.glb``
        (:func:`skinwrinkles.export.animated.animated_gltf`: skin or morph
        targets, wrinkle morph targets with per-frame M(s), wrinkle maps with
        per-frame weights) with the baked ``normal.NNNN.png`` / ``height.NNNN.png``.
    into_file : bool
        For a glTF input, write the wrinkles into the input file itself
        (:func:`skinwrinkles.export.reexport.reexport_gltf`) where it can be done; False
        writes the export's own glTF (one mesh, one primitive per material).

    Returns
    -------
    ExportReport
        The files written and their sizes.
    """
    from skinwrinkles.core.errors import UsageError
    from skinwrinkles.wrinkles.furrows import texel_size_mm
    from skinwrinkles.io.output import save_png16, save_png8
    if fmt not in FORMATS:
        raise UsageError(f"unknown export format '{fmt}'", place="--format",
                         fix=f"use one of {', '.join(FORMATS)}")
    if unit not in UNIT_SCALE:
        raise UsageError(f"unknown unit '{unit}'", place="--unit",
                         fix=f"use one of {', '.join(UNIT_SCALE)}")
    say = progress or (lambda s: None)
    side = int(size or scene.fine.size)
    require_memory(export_bytes(side, max(len(scene.field), 2)),
                   f"exporting {side} x {side} textures", place="--size",
                   fix="give a smaller --size")
    t0 = time.perf_counter()
    model = Session(scene, size=size)
    heights = model.heights()
    if not heights:  # no fine wrinkles: flat skin
        blank = np.ones((model.size, model.size))
        heights = [blank, blank.copy()]
    t_build = time.perf_counter() - t0
    F, space = model.F, model.rest_space
    texel = texel_size_mm(model.V_rest, F, space, model.size)
    fine = scene.fine
    maps = bake_maps(heights, getattr(fine, "combine", "sum"),
                     float(getattr(fine, "bump_depth_mm", 0.08)), texel, scene.skin.rgb(),
                     wrap_u=space.wrap_u)
    rep = ExportReport()

    def put(name):
        rep.files.append(name)
        return path(name)

    if getattr(space, "udim", None) is not None and space.udim.several:   # UDIM: per tile
        from skinwrinkles.export.udim import export_tiles
        rep.info = {"scene": scene.name, "format": fmt, "unit": unit, "frames": 1,
                    **export_tiles(scene, model, put, maps, fmt, unit),
                    "seconds": {"build": t_build, "total": time.perf_counter() - t0}}
        return rep
    for k, h in enumerate(maps.heights):
        save_png16(put(f"height_{k + 1}.png"), h)
    save_png16(put("height.png"), maps.height)
    save_png16(put("normal16.png"), maps.normal)
    save_png8(put("normal.png"), maps.normal)
    save_png8(put("base_color.png"), maps.base_color)
    animated = model.animated and model.duration > 0
    n_frames = (int(frames) if frames is not None else
                (int(scene.animation.frames) if animated else 1))
    if n_frames < 1:
        raise UsageError(f"--frames {n_frames} must be at least 1", place="--frames",
                         fix="give 1 for the rest pose, or more for an animation")
    if not animated:
        n_frames = 1
    ext = "glb" if fmt == "gltf" else "obj"
    per_frame_maps = animate_maps and n_frames > 1 and bool(model.fields)
    plain = (tuple(dict.fromkeys(n if n != _skin_name(scene) else f"{n}_{UNWRINKLED}"
                                 for n in _carried_names(model)))
             if model.carried_mesh is not None else ())
    if fmt == "obj" and not per_frame_maps:
        write_mtl(put("wrinkled.mtl"), plain=plain, skin_rgb=scene.skin.rgb())
    require_frames(n_frames, frame_bytes(
        int(1.1 * len(model.V_rest)) + 16, len(F), ext, model.size ** 2 * per_frame_maps,
        model.size ** 2 * (per_frame_maps and fmt == "obj")), _out_folder(path(f"wrinkled.{ext}").parent))
    times = np.linspace(0.0, model.duration, n_frames) if n_frames > 1 else np.array([0.0])
    hm = model.height_modulator() if per_frame_maps else None
    r_fine = model.r_fine
    layout = _file_layout(scene, model)
    n_out = None
    into = (_reexport_source(scene, model, layout)
            if fmt == "gltf" and n_frames == 1 and into_file else None)
    reexported = None
    if fmt == "gltf" and n_frames > 1 and not per_frame:
        return _export_animated(scene, model, put, rep, maps, times, hm, unit, layout, say,
                                t0, t_build, texel)
    for i, t in enumerate(times):
        fr = model.frame(float(t))
        V = np.asarray(fr.V, float)
        N = vertex_normals(V, F)
        if "FUV" in layout:     # the file's own UV layout, split at its seams, UVs exact
            F2, vertex_of, uv_of = split_at_seams(F, layout["FUV"])
            V2, UV2, N2 = V[vertex_of], layout["UV"][uv_of], N[vertex_of]
        else:
            V2, F2, UV2, (N2,) = unweld_seam(V, F, space, None, [N])
        n_out = len(V2)
        stem = f"frame_{i:04d}" if n_frames > 1 else "wrinkled"
        fmaps = maps
        if hm is not None:
            # the fine wrinkles of this frame: heights modulated by the shrinkage (Eq. 4, 5)
            from skinwrinkles.wrinkles.furrows import normal_map
            h = hm(np.asarray(fr.s_fine), r_fine)
            fmaps = replace(maps, height=h, normal=normal_map(h, maps.depth_px, space.wrap_u))
            save_png16(put(f"{stem}_height.png"), h)
            if fmt == "obj":
                save_png8(put(f"{stem}_normal.png"), fmaps.normal)
                write_mtl(put(f"{stem}.mtl"), normal=f"{stem}_normal.png",
                          height=f"{stem}_height.png", plain=plain,
                          skin_rgb=scene.skin.rgb())
        if into is not None:
            from skinwrinkles.export.reexport import CannotReexport
            own = getattr(scene.mapping, "method", "") == "uv" and into.UV is not None
            try:
                res = _reexport(into, put(f"{stem}.glb"), V, fmaps,
                                None if own else np.asarray(space.uv, np.float64),
                                model=model)
                n_out = res.info["vertices_written"]
                reexported = res.info
            except CannotReexport as e:
                model.notes.append(f"the glTF is written anew, not into the artist's file: {e}")
                rep.files.remove(f"{stem}.glb")             # put() again below
                into = None
        carried = model.carried_mesh if into is None else None
        parts = None
        if carried is not None:
            # what part.select left out (eyes, teeth, the back of the head), unwrinkled and
            # at rest, as its own primitives (glTF) or objects (OBJ), one per file material
            V2, F2, UV2, N2, layout, parts = _with_carried(scene, model, V2, F2, UV2, N2,
                                                           layout)
            n_out = len(V2)
        if into is not None:
            pass                # written above
        elif fmt == "gltf":
            write_gltf(put(f"{stem}.glb"), V2, F2, UV2, N2, fmaps, unit=unit, name=scene.name,
                       materials=layout.get("materials"), wrinkled=layout.get("wrinkled"),
                       double_sided=layout["double_sided"])
        else:
            write_obj(put(f"{stem}.obj"), V2, F2, UV2, N2, unit=unit,
                      mtl=f"{stem}.mtl" if hm is not None else "wrinkled.mtl",
                      parts=parts, name="skin")
        say(f"{stem}.{ext}: {len(V2)} vertices at t = {t:.3f} s")
    rep.info = {
        "scene": scene.name, "format": fmt, "unit": unit, "frames": n_frames,
        "times_s": times.tolist(), "animated": bool(animated),
        "per_frame_maps": bool(per_frame_maps), "r_fine": r_fine,
        "vertices": int(len(model.V_rest)), "vertices_written": int(n_out),
        "seam_duplicates": int(n_out - len(model.V_rest)), "triangles": int(len(F)),
        "uv_layout": "file (split at its UV seams)" if "FUV" in layout else "texture space",
        "materials": sorted(layout.get("materials", {})) or [scene.name],
        "tangents": fmt == "gltf",
        "texture_size": int(model.size), "texel_mm": float(texel),
        "normal_map": {"depth_px": maps.depth_px, "bump_depth_mm":
                       float(getattr(fine, "bump_depth_mm", 0.08)),
                       "convention": "tangent space, OpenGL/glTF (+x = +u, +y = +v up, +z out)"},
        "base_color_rgb": np.asarray(scene.skin.rgb()).tolist(),
        "large_wrinkles": len(scene.large.wrinkles), "notes": list(model.notes),
        "seconds": {"build": t_build, "total": time.perf_counter() - t0},
    }
    if reexported is not None:
        rep.info["reexport"] = reexported
        rep.info["uv_layout"] = "file (its own glTF, vertex order kept)"
        rep.info["materials"] = reexported["materials"]
        rep.info["seam_duplicates"] = 0
        if unit != "m":
            rep.info["notes"].append(f"--unit {unit} ignored: the artist's glTF is re-exported "
                                     "in its own coordinates (metres)")
        rep.info["unit"] = "m"
    return rep


def _reexport_source(scene, model, layout: dict):
    """The loaded glTF to write back into (its Body), or None when the export cannot keep it.

    It can when the mesh file is a glTF read here (its ``Mesh.info`` says where each
    primitive went), the rest mesh is still the file's triangles (no refinement), and the
    maps' texture coordinates are one per file vertex: the file's own (``mapping.method =
    "uv"``) or a projection without a seam (written as a TEXCOORD set of its own).
    """
    body = model.body
    mesh = getattr(body, "mesh", None)
    if mesh is None or "placed" not in (getattr(mesh, "info", None) or {}):
        return None
    if getattr(scene.mapping, "method", "") == "atlas":
        model.notes.append("the glTF is written anew, not into the artist's file: an atlas "
                           "splits the file's vertices at its own seams")
        return None
    if model.rest_space.wrap_u:
        model.notes.append("the glTF is written anew, not into the artist's file: a "
                           "cylindrical map needs its seam vertices split")
        return None
    F = np.asarray(model.F)
    if F.shape != np.asarray(body.F).shape or not np.array_equal(F, body.F):
        nb = len(body.V)
        P = model.P
        first = P[:nb] if P.shape[0] >= nb else None
        if (getattr(scene.mapping, "method", "") != "uv" or first is None
                or (first != _identity(nb)).nnz or not _one_primitive(mesh, body)):
            model.notes.append("the glTF is written anew, not into the artist's file: the "
                               "mesh was refined and the selection is not one whole "
                               "primitive in the file's UVs (set large.refine = false to keep "
                               "the file's triangles)")
            return None
    return body


def _identity(n: int):
    """The (n, n) sparse identity, as the refinement's rows of the original vertices are."""
    import scipy.sparse as sp
    return sp.identity(n, format="csr")


def _one_primitive(mesh, body) -> bool:
    """``part.select`` picked exactly the triangles of one placed glTF primitive."""
    placed = mesh.info.get("placed") or []
    faces = (np.arange(len(mesh.F)) if body.faces is None
             else np.unique(np.asarray(body.faces, np.int64)))
    start = 0
    for p in placed:
        n = int(p["triangles"])
        if len(faces) == n and n and faces[0] == start and faces[-1] == start + n - 1:
            return True
        start += n
    return False


def _reexport(body, path: Path, V: np.ndarray, maps: Maps, uv: np.ndarray | None = None,
              model=None):
    """Write the wrinkled body back into its glTF.

    Through :func:`skinwrinkles.export.reexport.reexport_gltf`.
    """
    from types import SimpleNamespace

    from skinwrinkles.export.reexport import reexport_gltf
    mesh = body.mesh
    ids = np.asarray(body.vertex_ids, np.int64)
    n = len(mesh.V)
    refined = None
    if model is not None and len(V) != len(body.V):
        # refined: the body's own vertices are the refinement's first rows
        refined = {"V": np.asarray(V, np.float64), "F": np.asarray(model.F),
                   "UV": np.asarray(model.UV, np.float64), "P": model.P, "ids": ids}
        V = np.asarray(V, np.float64)[:len(body.V)]
    cnt = np.bincount(ids, minlength=n).astype(np.float64)
    Vf = np.asarray(mesh.V, np.float64).copy()
    moved = cnt > 0
    for d in range(3):     # split seam copies are one point: their mean (they agree)
        Vf[moved, d] = (np.bincount(ids, np.asarray(V, np.float64)[:, d], minlength=n)
                        / np.maximum(cnt, 1))[moved]
    UVf = None
    if uv is not None:      # a projection's UVs, per file vertex (one each: no seam)
        UVf = np.zeros((n, 2))
        UVf[ids] = np.asarray(uv, np.float64)
    res = reexport_gltf(mesh.source, path, Vf, mesh.F, moved, body.faces, png_bytes(maps.normal),
                        mesh.info, factor=UNIT_TO_MM[mesh.unit], uv=UVf, refined=refined)
    info = {"source": str(mesh.source), "primitives_wrinkled": res.primitives,
            "materials": res.materials, "vertices_moved": res.vertices_moved,
            "notes": res.notes, "vertices_written": int(res.vertices_written)}
    return SimpleNamespace(info=info)


def _export_animated(scene, model, put, rep, maps, times, hm, unit, layout, say, t0, t_build,
                     texel) -> ExportReport:
    """``export --frames N`` as one animated glTF, with the baked per-frame map sequences."""
    from skinwrinkles.export.animated import animated_gltf
    from skinwrinkles.io.output import save_png16, save_png8
    from skinwrinkles.wrinkles.furrows import normal_map
    full = []
    if hm is not None:
        k = len(model.fields)
        n = len(model.V)
        for f in range(k):     # field f at full height, the others at rest (M = r)
            s_full = np.zeros((k, n))
            s_full[f] = 1.0
            nm = normal_map(hm(s_full, model.r_fine), maps.depth_px, model.rest_space.wrap_u)
            save_png8(put(f"wrinkle_normal_{f + 1}.png"), nm)
            full.append(nm)
        neutral = hm(np.zeros((k, n)), model.r_fine)
        maps = replace(maps, height=neutral,
                       normal=normal_map(neutral, maps.depth_px, model.rest_space.wrap_u))
        save_png8(put("wrinkle_normal_neutral.png"), maps.normal)
    mesh = getattr(model.body, "mesh", None)
    if mesh is not None and "placed" in (getattr(mesh, "info", None) or {}):
        model.notes.append("the animated glTF is built anew (the mesh once, its motion, the "
                           "wrinkles as morph targets and maps); --frames 1 writes the "
                           "wrinkles into the artist's own glTF instead")
    say(f"wrinkled.glb: {len(times)} frames in one animated glTF")
    carried = None
    if model.carried_mesh is not None:
        skin = _skin_name(scene)
        carried = [n if n != skin else f"{n}_{UNWRINKLED}" for n in _carried_names(model)]
    res = animated_gltf(model, put("wrinkled.glb"), times, maps, unit=unit,
                        layout=layout if "FUV" in layout else None, fine_normals=full,
                        carried_materials=carried)
    if hm is not None:
        # for offline renderers: each frame's maps, exact to the per-pixel modulation
        for i, t in enumerate(times):
            st = model.state(float(t))
            h = hm(np.asarray(st.s_fine), model.r_fine)
            save_png16(put(f"height.{i:04d}.png"), h)
            save_png8(put(f"normal.{i:04d}.png"),
                      normal_map(h, maps.depth_px, model.rest_space.wrap_u))
    rep.info = {
        "scene": scene.name, "format": "gltf", "unit": unit, "frames": len(times),
        "times_s": np.asarray(times).tolist(), "animated": True, "animated_gltf": True,
        "per_frame_maps": hm is not None, "r_fine": model.r_fine,
        "vertices": int(len(model.V_rest)), "vertices_written": res.info["vertices_written"],
        "triangles": int(len(model.F)), "motion": res.motion,
        "morph_targets": res.targets, "joints": res.info["joints"],
        "wrinkle_weights": res.wrinkle_weights.tolist(),
        "fine_weights": res.fine_weights.tolist(),
        "uv_layout": "file (split at its UV seams)" if "FUV" in layout else "texture space",
        "tangents": True, "texture_size": int(model.size), "texel_mm": float(texel),
        "normal_map": {"depth_px": maps.depth_px, "bump_depth_mm":
                       float(getattr(scene.fine, "bump_depth_mm", 0.08)),
                       "convention": "tangent space, OpenGL/glTF (+x = +u, +y = +v up, +z out)"},
        "base_color_rgb": np.asarray(scene.skin.rgb()).tolist(),
        "large_wrinkles": len(scene.large.wrinkles), "notes": list(model.notes),
        "seconds": {"build": t_build, "total": time.perf_counter() - t0},
    }
    return rep

