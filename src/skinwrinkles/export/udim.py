"""Export of a part whose file UVs span several UDIM tiles: one image set per tile.

With ``mapping.method = "uv"`` over several tiles the maps are carved in one
texture space that packs the tiles side by side
(:class:`~skinwrinkles.texture.uv.UdimLayout`); the export writes them back in the
file's layout:

* per tile ``height.1001.png``, ``height_1.1001.png``, ``normal.1001.png``,
  ``normal16.1001.png``, ``base_color.1001.png`` (each ``fine.size`` texels across;
  texel centre (i, j) at UV (tile_u + (i + 0.5) / N, tile_v + 1 - (j + 0.5) / N));
* the mesh with the file's own UVs (the packed texture space mapped back, to
  rounding), with the file's materials (``M_Face``, ``M_BackHead``; one over
  several tiles becomes ``NAME.TILE`` per tile; without materials the scene's
  name, ``NAME.TILE``), each material's textures being its tile's images. In glTF
  the sampler repeats, so a UV of tile 1002 (u in [1, 2]) reads its own tile's
  image with no texture transform; in OBJ each material's faces follow its
  ``usemtl`` of ``wrinkled.mtl`` (``map_Kd``, ``map_Bump -bm 1.0``, ``norm``;
  Blender's Image Texture repeats too).

What ``part.select`` left out is written beside it (glTF), unwrinkled. Only the
rest pose is written (an animation of several tiles is exported as its first frame,
and the report says so).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from skinwrinkles.core.units import UNIT_TO_MM
from skinwrinkles.io.output import atomic_path, save_png16, save_png8
from skinwrinkles.texture.uv import UdimLayout, tile_blocks, tile_file_name

__all__ = ["face_tiles", "material_groups", "write_tile_maps", "write_tiled_gltf",
           "write_tiled_obj", "export_tiles"]


def face_tiles(uv: np.ndarray, F: np.ndarray, layout: UdimLayout) -> np.ndarray:
    """The UDIM tile of each triangle of a mesh in the packed texture space.

    Parameters
    ----------
    uv : (n, 2) float ndarray
        Texture coordinates in the packed texture space of ``layout``.
    F : (m, 3) int ndarray
        Triangles.
    layout : UdimLayout
        The tiles and their cells.

    Returns
    -------
    (m,) int64 ndarray
        The tile of the cell holding each triangle's centroid.

    Examples
    --------
    >>> lay = UdimLayout.of([1001, 1002])
    >>> face_tiles(np.array([[.1, .1], [.2, .1], [.1, .2], [.6, .1], [.7, .1], [.6, .2]]),
    ...            np.array([[0, 1, 2], [3, 4, 5]]), lay).tolist()
    [1001, 1002]
    """
    return layout.face_tiles(uv, F)


def write_tile_maps(put: Callable[[str], Path], ts, maps, normals: dict | None = None
                    ) -> list[int]:
    """Write an export's images once per UDIM tile (``height.1001.png``, ...).

    Parameters
    ----------
    put : callable(str) -> Path
        Where to write each file name.
    ts : TextureSpace
        The packed texture space (its ``udim``).
    maps : Maps
        The export's images in that space (:func:`skinwrinkles.export.exporter.bake_maps`).
    normals : dict of int to (N, N, 3) ndarray, optional
        Each tile's normal map (default: its block of ``maps.normal``).

    Returns
    -------
    list of int
        The tiles written.
    """
    imgs = list(maps.heights) + [maps.height, maps.normal, maps.base_color]
    k = len(maps.heights)
    out = []
    for tile, b in tile_blocks(ts, imgs):
        for i in range(k):
            save_png16(put(tile_file_name(f"height_{i + 1}.png", tile)), b[i])
        save_png16(put(tile_file_name("height.png", tile)), b[k])
        nrm = b[k + 1] if normals is None else normals[tile]
        save_png16(put(tile_file_name("normal16.png", tile)), nrm)
        save_png8(put(tile_file_name("normal.png", tile)), nrm)
        save_png8(put(tile_file_name("base_color.png", tile)), b[k + 2])
        out.append(tile)
    return out


def material_groups(model, F: np.ndarray, ftile: np.ndarray, default: str
                    ) -> tuple[np.ndarray, list[tuple[str, int]]]:
    """The wrinkled faces' materials for export: the file's materials, split by tile.

    Each triangle gets its file material (``material:NAME`` of the file, when the
    mesh is still the file's triangles) and its tile; a material in one tile keeps
    its name, one over several becomes ``NAME.TILE`` per tile. Without the file's
    materials (a refined mesh, a file without ``usemtl``) the name is ``default.TILE``.

    Parameters
    ----------
    model : Session
        The runtime (its ``body``: ``F``, ``faces``, ``mesh.groups``).
    F : (m, 3) int ndarray
        The triangles written.
    ftile : (m,) int ndarray
        The tile of each.
    default : str
        The name for faces of no material.

    Returns
    -------
    group : (m,) int64 ndarray
        Each triangle's entry of ``materials``.
    materials : list of (str, int)
        The material's name and its tile, in order.
    """
    body = getattr(model, "body", None)
    names = np.full(len(F), "", dtype=object)
    bF = None if body is None else np.asarray(getattr(body, "F", np.zeros((0, 3))))
    groups = getattr(getattr(body, "mesh", None), "groups", None) or {}
    if bF is not None and bF.shape == np.shape(F) and np.array_equal(bF, F) and groups:
        rows = getattr(body, "faces", None)
        rows = np.arange(len(F)) if rows is None else np.asarray(rows, np.int64)
        n_file = int(max((np.max(g) for g in groups.values() if len(g)), default=-1)) + 1
        of = np.full(max(n_file, int(rows.max()) + 1 if len(rows) else 0), "", dtype=object)
        for key in sorted(groups, reverse=True):          # the first name wins
            if key.startswith("material:"):
                of[np.asarray(groups[key], np.int64)] = key.split(":", 1)[1]
        names = of[rows]
    keys, group = [], np.zeros(len(F), dtype=np.int64)
    pairs = list(zip(names.tolist(), np.asarray(ftile).tolist()))
    index: dict = {}
    for k, pr in enumerate(pairs):
        if pr not in index:
            index[pr] = len(keys)
            keys.append(pr)
        group[k] = index[pr]
    per = {}
    for nm, t in keys:
        per.setdefault(nm, set()).add(t)
    mats = [((nm if nm and len(per[nm]) == 1 else f"{nm or default}.{t}"), int(t))
            for nm, t in keys]
    order = sorted(range(len(mats)), key=lambda i: (mats[i][1], mats[i][0]))
    remap = np.empty(len(mats), dtype=np.int64)
    remap[order] = np.arange(len(mats))
    return remap[group], [mats[i] for i in order]


def write_tiled_gltf(path, V, F, UV, N, group: np.ndarray, materials: list, images: dict,
                     unit: str = "m", name: str = "skin", rest=None,
                     double_sided: bool = False) -> Path:
    """A binary glTF with one primitive per material, each with its tile's maps.

    Parameters
    ----------
    path : path-like
        The ``.glb`` to write (atomically).
    V : (n, 3) ndarray, mm
        Vertices (split at the UV seams: one UV each).
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        The file's texture coordinates, v up (in their tiles: u in [t, t + 1)).
    N : (n, 3) ndarray
        Unit normals.
    group : (m,) int ndarray
        Each triangle's entry of ``materials``.
    materials : list of (str, int)
        Each material's name and UDIM tile (:func:`material_groups`).
    images : dict of int to (base_color, normal)
        Per tile, its two images ((N, N, 3) in [0, 1], row 0 at the top), shared by
        the materials of that tile.
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    name : str
        The mesh and node name.
    rest : namespace, optional
        Unwrinkled geometry (``V``, ``F``, ``UV`` or None, ``N``; ``materials`` and
        ``face_material`` as :attr:`Session.carried_mesh` has them), one more primitive
        per material (``unwrinkled`` for triangles of none), coloured by
        :func:`~skinwrinkles.export.glb.carried_material`.
    double_sided : bool
        The materials' ``doubleSided``.

    Returns
    -------
    Path
        The file written.
    """
    import pygltflib as gl

    from skinwrinkles.export.glb import (GlbBuffers, carried_face_names, carried_material,
                                         mean_rgb, png_bytes, save_mesh_glb, vertex_tangents)

    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    UV = np.asarray(UV, np.float64)
    N = np.asarray(N, np.float64)
    group = np.asarray(group, np.int64)
    nb = len(V)
    T = vertex_tangents(V, F, UV, N)
    if rest is not None:
        ruv = rest.UV if rest.UV is not None else np.zeros((len(rest.V), 2))
        V = np.r_[V, rest.V]
        UV = np.r_[UV, np.asarray(ruv, np.float64)]
        N = np.r_[N, rest.N]
        T = np.r_[T, np.tile([1.0, 0.0, 0.0, 1.0], (len(rest.V), 1))]
    buf = GlbBuffers()
    view, accessor = buf.view, buf.accessor
    pos, nrm, tan, tex = buf.vertex_attributes(V / UNIT_TO_MM[unit], N, T, UV)
    sampler = gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR,
                         wrapS=gl.REPEAT, wrapT=gl.REPEAT)
    imgs, textures, mats, prims = [], [], [], []
    tex_of: dict[int, tuple[int, int]] = {}
    for k, (mname, tile) in enumerate(materials):
        faces = np.flatnonzero(group == k)
        if not faces.size:
            continue
        if tile not in tex_of:
            for kind, img in zip(("base_color", "normal"), images[tile]):
                imgs.append(gl.Image(bufferView=view(png_bytes(img)), mimeType="image/png",
                                     name=f"{kind}.{tile}"))
                textures.append(gl.Texture(sampler=0, source=len(imgs) - 1,
                                           name=f"{kind}.{tile}"))
            tex_of[tile] = (len(textures) - 2, len(textures) - 1)
        bc, nm = tex_of[tile]
        pbr = gl.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.6,
                                      baseColorTexture=gl.TextureInfo(index=bc))
        mats.append(gl.Material(name=mname, pbrMetallicRoughness=pbr,
                                normalTexture=gl.NormalMaterialTexture(index=nm, scale=1.0),
                                doubleSided=bool(double_sided)))
        idx = accessor(F[faces].reshape(-1).astype(np.uint32), gl.SCALAR,
                       gl.ELEMENT_ARRAY_BUFFER)
        prims.append(gl.Primitive(attributes=gl.Attributes(POSITION=pos, NORMAL=nrm,
                                                           TANGENT=tan, TEXCOORD_0=tex),
                                  indices=idx, material=len(mats) - 1, mode=gl.TRIANGLES))
    if rest is not None and len(rest.F):
        rF = np.asarray(rest.F, np.int64)
        names = list(getattr(rest, "materials", None) or [])
        fm = np.asarray(getattr(rest, "face_material", np.full(len(rF), -1)), np.int64)
        if len(fm) != len(rF):
            fm = np.full(len(rF), -1)
        skin_rgb = np.mean([mean_rgb(images[t][0]) for t in tex_of] or [[0.8, 0.8, 0.8]],
                           axis=0)
        face_names = carried_face_names(rest, [
            names[j].split(":", 1)[-1] if 0 <= j < len(names) else "unwrinkled" for j in fm])
        order = list(dict.fromkeys(face_names))
        fm = np.array([order.index(n) for n in face_names], np.int64)
        # one primitive per file material (a triangle of none: "unwrinkled"), in the
        # renderer's colours: skin-coloured back of the head, eyes, teeth; veils hidden
        for j in np.unique(fm):
            mname = order[j]
            factor, mode = carried_material(mname, skin_rgb)
            pbr = gl.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.6,
                                          baseColorFactor=factor)
            mats.append(gl.Material(name=mname, pbrMetallicRoughness=pbr, alphaMode=mode,
                                    doubleSided=bool(double_sided)))
            idx = accessor((rF[fm == j] + nb).reshape(-1).astype(np.uint32),
                           gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER)
            prims.append(gl.Primitive(attributes=gl.Attributes(POSITION=pos, NORMAL=nrm,
                                                               TEXCOORD_0=tex),
                                      indices=idx, material=len(mats) - 1, mode=gl.TRIANGLES))
    return save_mesh_glb(path, name, prims, buf, mats, textures, imgs, [sampler])


def write_tiled_obj(path, mtl_path, V, F, UV, N, group: np.ndarray, materials: list,
                    unit: str = "m", name: str = "skin") -> tuple[Path, Path]:
    """An OBJ whose faces use one material each (``usemtl``), and its MTL naming each one's tile maps.

    Parameters
    ----------
    path, mtl_path : path-like
        The ``.obj`` and ``.mtl`` to write (atomically); the OBJ names the MTL by its
        file name.
    V : (n, 3) ndarray, mm
        Vertices.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        The file's texture coordinates (v up).
    N : (n, 3) ndarray
        Unit normals.
    group : (m,) int ndarray
        Each triangle's entry of ``materials``.
    materials : list of (str, int)
        Each material's name and UDIM tile (:func:`material_groups`).
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.
    name : str
        The object's name (``o``).

    Returns
    -------
    (Path, Path)
        The OBJ and the MTL.
    """
    from skinwrinkles.core.units import mm_per
    from skinwrinkles.io.meshes import obj_text
    group = np.asarray(group, np.int64)
    order = np.argsort(group, kind="stable")
    Fo, go = np.asarray(F, np.int64)[order], group[order]
    tiles = sorted({t for _, t in materials})
    text = obj_text(np.asarray(V, np.float64) / mm_per(unit, str(path)), Fo, UV, N,
                    mtllib=Path(mtl_path).name, material=None,
                    comment=f"skinwrinkles export, unit {unit}, UDIM tiles "
                            + ", ".join(map(str, tiles)))
    lines = text.splitlines(keepends=True)
    first = next(i for i, ln in enumerate(lines) if ln.startswith("f "))
    head, faces = lines[:first], lines[first:]
    out = head + [f"o {name}\n"]
    starts = np.flatnonzero(np.r_[True, go[1:] != go[:-1]])
    ends = np.r_[starts[1:], len(go)]
    for a, b in zip(starts, ends):
        out.append(f"usemtl {materials[int(go[a])][0]}\ns 1\n")
        out += faces[a:b]
    with atomic_path(Path(path)) as tmp:
        tmp.write_text("".join(out))
    mtl = ["# skinwrinkles export: each material with its UDIM tile's maps; normal.TILE.png "
           "holds data,\n# not colour (set its Image Texture's Color Space to Non-Color in "
           "Blender)\n"]
    for mname, t in materials:
        mtl.append(f"newmtl {mname}\nKa 0 0 0\nKd 1 1 1\nKs 0.04 0.04 0.04\nNs 40\n"
                   f"illum 2\nmap_Kd {tile_file_name('base_color.png', t)}\n"
                   f"map_Bump -bm 1.0 {tile_file_name('normal.png', t)}\n"
                   f"norm {tile_file_name('normal.png', t)}\n"
                   f"# tile {t}; height map: {tile_file_name('height.png', t)}\n")
    with atomic_path(Path(mtl_path)) as tmp:
        tmp.write_text("".join(mtl))
    return Path(path), Path(mtl_path)


def export_tiles(scene, model, put: Callable[[str], Path], maps, fmt: str = "gltf",
                 unit: str = "m") -> dict:
    """Write the rest pose of a part over several UDIM tiles: per-tile maps and the mesh.

    Parameters
    ----------
    scene : Scene
        The scene (its name, ``part.select``).
    model : Session
        Its runtime (``rest_space`` with ``udim``, ``F``, ``frame``, ``carried_mesh``).
    put : callable(str) -> Path
        Where to write each file name.
    maps : Maps
        The export's images in the packed texture space.
    fmt : {'gltf', 'obj'}
        The mesh format.
    unit : {'m', 'cm', 'mm'}
        Unit of the written coordinates.

    Returns
    -------
    dict
        ``udim_tiles``, ``tile_size``, ``texel_mm``, ``normal_map``, ``materials``,
        ``vertices_written``, ``uv_layout`` (and the counts the export command prints).
    """
    from dataclasses import replace

    from skinwrinkles.mesh.geometry import vertex_normals
    from skinwrinkles.wrinkles.furrows import normal_map
    space = model.rest_space
    lay = space.udim
    # the packed map is grid times finer than fine.size, which the caller's texel assumed;
    # each tile's normal map from its own block of heights (as ``fine`` writes it)
    depth_px = float(maps.depth_px) * lay.grid
    maps = replace(maps, depth_px=depth_px)
    normals = {t: normal_map(np.ascontiguousarray(b[0]), depth_px=depth_px, wrap_u=False)
               for t, b in tile_blocks(space, [maps.height])}
    tiles_written = write_tile_maps(put, space, maps, normals)
    F = np.asarray(model.F, np.int64)
    fr = model.frame(0.0)
    V = np.asarray(fr.V, np.float64)
    N = np.asarray(fr.N, np.float64) if getattr(fr, "N", None) is not None \
        else vertex_normals(V, F)
    ftile = face_tiles(space.uv, F, lay)
    UV = lay.to_file(np.asarray(space.uv, np.float64), lay.vertex_tiles(space.uv, F))
    group, materials = material_groups(model, F, ftile, scene.name)
    n = int(np.shape(maps.height)[0]) // lay.grid
    if fmt == "gltf":
        blocks = dict(tile_blocks(space, [maps.base_color]))
        write_tiled_gltf(put("wrinkled.glb"), V, F, UV, N, group, materials,
                         {t: (blocks[t][0], normals[t]) for t in lay.tiles}, unit=unit,
                         name=scene.name, rest=model.carried_mesh)
    else:
        write_tiled_obj(put("wrinkled.obj"), put("wrinkled.mtl"), V, F, UV, N, group,
                        materials, unit=unit, name=scene.name)
    from skinwrinkles.wrinkles.furrows import texel_size_mm
    texel = texel_size_mm(model.V_rest, F, space, int(np.shape(maps.height)[0]))
    return {"udim_tiles": tiles_written, "tile_size": n, "texture_size": n,
            "texel_mm": float(texel), "normal_map": {
                "depth_px": depth_px, "convention": "tangent space, OpenGL/glTF (+x = +u, "
                                                    "+y = +v up, +z out)"},
            "vertices": int(len(V)), "triangles": int(len(F)), "animated": False,
            "tangents": fmt == "gltf",
            "notes": list(getattr(model, "notes", [])) + (
                ["several UDIM tiles: only the rest pose is exported"]
                if getattr(model, "animated", False) else []),
            "materials": [m for m, _ in materials],
            "material_tiles": {m: t for m, t in materials},
            "vertices_written": int(len(V) + (len(model.carried_mesh.V)
                                              if fmt == "gltf" and model.carried_mesh is not None
                                              else 0)),
            "uv_layout": "file (its UDIM tiles, one material each)"}
