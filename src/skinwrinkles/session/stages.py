"""From a scene to arrays, stage by stage, in the order the data flows.

mesh -> texture space -> direction fields -> furrow carving -> large-scale
wrinkles -> animation. Each function takes the scene (and the results of the
stages before it) and returns plain arrays or the small result object of the
module that does the work; the commands, the demo, the renderer and the viewer
all go through here so that a scene means the same thing everywhere.
"""

from __future__ import annotations

import logging

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skinwrinkles.core.errors import MeshError, SceneError

log = logging.getLogger(__name__)

__all__ = ["Body", "load_body", "select_faces", "weld_moved", "texture_space_of",
           "direction_fields_of", "tile_params", "wrinkle_set_of", "Prepared", "prepare", "shape_of",
           "shape_set_of"]


@dataclass
class Body:
    """The body part of a scene: its mesh and, when bundled, its rig and shapes.

    Attributes
    ----------
    name : str
        The part's name (bundled) or the mesh file's stem.
    V : (n, 3) ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray or None
        The file's own texture coordinates, or None.
    source : str
        Where it came from (bundled name or file path), for messages.
    part : BodyPart or None
        :class:`~skinwrinkles.mesh.parts.BodyPart` for bundled parts (skeleton,
        weights, targets, groups, base ids), None for a mesh file.
    warnings : list of str
        What loading the mesh repaired or found doubtful.
    mesh : Mesh or None
        The whole file as loaded (welded V, F, per-corner UV/FUV, groups), None for a
        bundled part.
    faces : (p,) int ndarray or None
        The file's triangles ``part.select`` picked (rows of ``mesh.F``), in the order
        of this body's F; None when the whole file is wrinkled.
    vertex_ids : (n,) int ndarray or None
        The file's (welded) vertex of each of this body's vertices.
    weld : (n,) int ndarray or None
        When the file's UVs have seams and ``mapping.method = "uv"``, this body is the
        render mesh split at its UV seams (so each vertex has one UV, the file's): the
        welded vertex (an index into the selection's welded vertices) of each vertex, so
        that positions moved on the split copies can be made one again
        (:func:`weld_moved`); None otherwise.
    carried : dict or None
        What ``part.select`` left out, to be rendered and exported unwrinkled:
        ``V`` (k, 3) mm, ``F`` (q, 3), ``UV`` (k, 2) or None (split at its UV seams),
        ``vertex_ids`` (k,) the file's vertex of each, ``groups`` (names); None when
        nothing was left out.
    """

    name: str
    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray | None
    source: str
    part: Any = None
    warnings: list[str] = field(default_factory=list)
    mesh: Any = None
    faces: np.ndarray | None = None
    vertex_ids: np.ndarray | None = None
    weld: np.ndarray | None = None
    carried: dict | None = None


def load_body(scene) -> Body:
    """The scene's body part: a bundled part by name, or a mesh file.

    Parameters
    ----------
    scene : Scene
        The scene (its ``[part]``).

    Returns
    -------
    Body
        Vertices in mm whatever the file's unit.
    """
    spec = scene.part
    file = str(scene.path) if scene.path else None
    if spec.bundled:
        from skinwrinkles.mesh.parts import list_parts, load_part
        names = [p[0] for p in list_parts()]
        if spec.bundled not in names:
            raise SceneError(f"unknown bundled part '{spec.bundled}'", file=file,
                             place="part.bundled", fix=f"use one of {', '.join(names)}")
        part = load_part(spec.bundled)
        if getattr(scene.mapping, "method", "") == "atlas":   # charts for a closed part
            from skinwrinkles.session.part_atlas import atlas_part
            part = atlas_part(part, int(scene.fine.size))
        return Body(name=spec.bundled, V=part.V, F=part.F, UV=part.UV,
                    source=f"bundled part '{spec.bundled}'", part=part,
                    weld=getattr(part, "weld", None))   # split at its UV seams (hand)
    from skinwrinkles.io.meshes import load_mesh, mesh_format
    path = (scene.folder / spec.mesh)
    # glTF is metres by its specification: part.unit applies only when set to another unit
    gltf = mesh_format(path) in (".gltf", ".glb")
    mesh = load_mesh(path, unit=None if gltf and spec.unit == "mm" else spec.unit)
    across = float(np.linalg.norm(np.ptp(mesh.V, axis=0)))
    if across < 0.01:   # wrinkles 0.1 to 12 mm deep on a part under 10 micrometres: meaningless
        raise MeshError(f"the part is {across:.3g} mm across; wrinkles in millimetres on it "
                        "would be meaningless", file=str(path), place="part.unit",
                        fix=f"check part.unit (now \"{spec.unit}\") or scale the mesh to "
                            "its real size")
    if not 5.0 <= across <= 5000.0:   # a body part is centimetres to a metre or two
        mesh.warnings.append(f"{path}: the part is {across:.3g} mm across; is part.unit "
                             f"= \"{spec.unit}\" the unit of the file?")
    for w in mesh.warnings:  # reported, not silently repaired (see docs/guide.md)
        log.warning(w)
    faces = select_faces(mesh, list(getattr(spec, "select", []) or []),
                         file=str(scene.path) if scene.path else None)
    use_uv = getattr(scene.mapping, "method", "") == "uv"
    atlas = int(scene.fine.size) if getattr(scene.mapping, "method", "") == "atlas" else None
    return _body_of(path.stem, mesh, faces, use_uv, atlas)


def select_faces(mesh, selectors: list[str], file: str | None = None) -> np.ndarray | None:
    """The triangles of ``mesh`` that ``part.select`` names (their union, sorted).

    Parameters
    ----------
    mesh : Mesh
        The loaded file (its ``groups``).
    selectors : list of str
        ``"material:NAME"``, ``"group:NAME"``, ``"object:NAME"``, ``"mesh:NAME"``,
        ``"node:NAME"``; empty selects everything.
    file : str, optional
        The scene file, for messages.

    Returns
    -------
    (p,) int64 ndarray or None
        The selected triangles; None for an empty selection (all of the mesh).

    Raises
    ------
    SceneError
        An unknown selector (the line lists what the file has) or an empty selection.
    """
    if not selectors:
        return None
    have = sorted(mesh.groups)
    out = []
    for i, sel in enumerate(selectors):
        if sel not in mesh.groups:
            listing = ", ".join(have) if have else "no named parts (no materials, groups, nodes)"
            raise SceneError(f"'{sel}' is not in {mesh.source}; it has {listing}", file=file,
                             place=f"part.select[{i}]",
                             fix="use one of those names (skinwrinkles inspect FILE lists them)")
        out.append(np.asarray(mesh.groups[sel], dtype=np.int64))
    faces = np.unique(np.concatenate(out))
    if len(faces) == 0:
        raise SceneError("part.select picks no triangles", file=file, place="part.select",
                         fix="select a material or group that has faces")
    return faces


def _compact(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(used vertex ids sorted, F renumbered onto them)."""
    used, inv = np.unique(F, return_inverse=True)
    return used, inv.reshape(F.shape).astype(np.int64)


def _render_mesh(V, F, UV, FUV):
    """A mesh split at its UV seams, one UV per vertex: (V, F, UV or None, vertex ids)."""
    from skinwrinkles.mesh.geometry import split_at_seams
    if FUV is None:
        used, Fc = _compact(F)
        return V[used], Fc, None if UV is None else UV[used], used
    Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    return V[vertex_of], Fs, UV[uv_of], vertex_of


def _body_of(name: str, mesh, faces, use_uv: bool, atlas: int | None = None) -> Body:
    """The body of a loaded file: the selected triangles (all without a selection).

    With ``atlas`` (the map size), the selection gets charts and UVs from xatlas and
    becomes, as with the file's own UVs, the render mesh split at the atlas's seams.
    """
    V, F, UV, FUV = mesh.V, mesh.F, mesh.UV, mesh.FUV
    sel = np.arange(len(F)) if faces is None else faces
    carried = None
    if faces is not None and len(faces) < len(F):
        rest = np.setdiff1d(np.arange(len(F)), faces)
        Vr, Fr, UVr, ids = _render_mesh(V, F[rest], UV, None if FUV is None else FUV[rest])
        names = sorted(k for k, g in mesh.groups.items() if np.isin(g, rest).any())
        # each carried triangle's material (an index into the "material:" names, -1 none),
        # so that renderers can tell eyes and teeth from skin
        mats = [k for k in names if k.startswith("material:")]
        face_material = np.full(len(rest), -1, dtype=np.int64)
        for i, k in enumerate(mats):
            face_material[np.isin(rest, np.asarray(mesh.groups[k], np.int64))] = i
        carried = {"V": Vr, "F": Fr, "UV": UVr, "vertex_ids": ids, "groups": names,
                   "materials": mats, "face_material": face_material}
    Fsel = F[sel]
    used, Fc = _compact(Fsel)
    weld = None
    if atlas is not None:
        from skinwrinkles.mesh.geometry import split_at_seams
        from skinwrinkles.texture.atlas import atlas_map
        UVa, FUVa, rep = atlas_map(V[used], Fc, size=atlas, padding=2)
        log.info("atlas of %s: %s", mesh.source, rep.summary())
        Fb, vertex_of, uv_of = split_at_seams(Fc, FUVa)
        Vb, UVb = V[used][vertex_of], UVa[uv_of]
        ids, weld = used[vertex_of], vertex_of
    elif FUV is None:
        Vb, Fb = V[used], Fc
        UVb = None if UV is None else UV[used]
        ids = used
    elif use_uv:                       # the file's UVs exactly: the split render mesh
        from skinwrinkles.mesh.geometry import split_at_seams
        Fb, vertex_of, uv_of = split_at_seams(Fc, FUV[sel])
        Vb, UVb = V[used][vertex_of], UV[uv_of]
        ids, weld = used[vertex_of], vertex_of
    else:                              # a projection: the welded surface, UVs computed
        Vb, Fb, UVb, ids = V[used], Fc, None, used
    return Body(name=name, V=Vb, F=Fb, UV=UVb, source=mesh.source,
                warnings=list(mesh.warnings), mesh=mesh,
                faces=None if faces is None else sel, vertex_ids=ids, weld=weld,
                carried=carried)


def weld_moved(V: np.ndarray, weld: np.ndarray | None) -> np.ndarray:
    """Positions moved on a mesh split at UV seams, made one again at every seam.

    Each group of split copies of one welded vertex gets the mean of their
    positions, so the seam has no gap (the copies were one point before they
    were displaced).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Positions of the split mesh's vertices (e.g. displaced).
    weld : (n,) int ndarray or None
        The welded vertex of each split vertex (:attr:`Body.weld`); None returns ``V``.

    Returns
    -------
    (n, 3) float64 ndarray
        Copies of one welded vertex at one position.

    Examples
    --------
    >>> weld_moved(np.array([[0., 0, 0], [2, 0, 0], [5, 5, 5]]), np.array([0, 0, 1])).tolist()
    [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 5.0]]
    """
    V = np.asarray(V, dtype=np.float64)
    if weld is None:
        return V
    weld = np.asarray(weld, dtype=np.int64)
    k = int(weld.max()) + 1 if len(weld) else 0
    cnt = np.bincount(weld, minlength=k).astype(np.float64)
    mean = np.stack([np.bincount(weld, V[:, d], minlength=k) for d in range(3)], axis=1)
    return (mean / cnt[:, None])[weld]


def shape_of(scene, body: Body, name: str, place: str) -> np.ndarray:
    """Another pose of the body read from a mesh file of its topology (a target, a cache frame).

    Parameters
    ----------
    scene : Scene
        The scene (relative paths are relative to its folder; lengths in ``part.unit``).
    body : Body
        The body part the file must match vertex for vertex.
    name : str
        The file, as the scene gives it.
    place : str
        The scene key it came from, for messages (``animation.targets.smile``).

    Returns
    -------
    (n, 3) float64 ndarray
        The file's vertices, mm, in the body's vertex order.

    Raises
    ------
    MeshError
        The file is missing, unreadable, or has another vertex or triangle count.
    """
    from skinwrinkles.io.meshes import load_mesh
    path = Path(name) if Path(name).is_absolute() else scene.folder / name
    unit = "mm" if scene.part.bundled else scene.part.unit
    mesh = load_mesh(path, unit=unit, validate=False)
    whole = getattr(body, "mesh", None)
    ids = getattr(body, "vertex_ids", None)
    if (whole is not None and ids is not None and len(mesh.V) == len(whole.V)
            and len(mesh.F) == len(whole.F)):
        # a pose of the whole file: its vertices of the body (a selection, split at seams)
        mesh.V = np.asarray(mesh.V)[np.asarray(ids, dtype=np.int64)]
        if not np.isfinite(mesh.V).all():
            raise MeshError("has NaN or infinite coordinates", file=str(path), place=place,
                            fix="re-export the pose from the tool that made it")
        return np.asarray(mesh.V, dtype=np.float64)
    if len(mesh.V) != len(body.V) or len(mesh.F) != len(body.F):
        raise MeshError(f"has {len(mesh.V)} vertices and {len(mesh.F)} triangles; the part has "
                        f"{len(body.V)} and {len(body.F)}", file=str(path), place=place,
                        fix="give a pose of the part's own mesh (same vertices, same order)")
    if not np.isfinite(mesh.V).all():
        raise MeshError("has NaN or infinite coordinates", file=str(path), place=place,
                        fix="re-export the pose from the tool that made it")
    return np.asarray(mesh.V, dtype=np.float64)


def shape_set_of(scene, body: Body, name: str,
                 vertex_ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Blend shapes from one ``.npz`` shape set, as offsets of the body's vertices, mm.

    Parameters
    ----------
    scene : Scene
        The scene (the set's path is relative to its folder; offsets in ``part.unit``).
    body : Body
        The body part; the set's indices are vertices of its mesh file.
    name : str
        The ``.npz``: for each shape NAME, ``NAME__idx`` (int, the file's vertices it
        moves) and ``NAME__delta`` (float, those vertices' offsets).
    vertex_ids : (k,) int ndarray, optional
        The file's vertices to give the offsets of (default the body's own; e.g.
        those of ``body.carried``, which move with the shapes too).

    Returns
    -------
    dict of str to (n, 3) float64 ndarray
        Shape name -> offset of every body vertex (0 where the shape does not move it).

    Raises
    ------
    MeshError
        The file is missing or not such a set, or an index is out of the file's range.
    """
    from skinwrinkles.core.units import UNIT_TO_MM
    path = Path(name) if Path(name).is_absolute() else scene.folder / name
    try:
        data = np.load(path)
        keys = list(data.keys())
    except (OSError, ValueError) as e:
        raise MeshError(f"cannot be read as a .npz shape set ({e})", file=str(path),
                        place="animation.target_set",
                        fix="give an .npz with NAME__idx and NAME__delta arrays") from None
    names = sorted(k[:-5] for k in keys if k.endswith("__idx") and k[:-5] + "__delta" in keys)
    if not names:
        raise MeshError("holds no NAME__idx / NAME__delta pairs", file=str(path),
                        place="animation.target_set",
                        fix="give an .npz with NAME__idx and NAME__delta arrays")
    whole = getattr(body, "mesh", None)
    ids = getattr(body, "vertex_ids", None) if vertex_ids is None else vertex_ids
    n_file = len(whole.V) if whole is not None else len(body.V)
    scale = UNIT_TO_MM["mm" if scene.part.bundled else scene.part.unit]
    out = {}
    for k in names:
        idx = np.asarray(data[k + "__idx"], dtype=np.int64).reshape(-1)
        delta = np.asarray(data[k + "__delta"], dtype=np.float64).reshape(-1, 3) * scale
        if len(idx) != len(delta) or (len(idx) and (idx.min() < 0 or idx.max() >= n_file)):
            raise MeshError(f"shape '{k}' has indices outside the mesh file's {n_file} vertices "
                            "or a delta of another length", file=str(path),
                            place="animation.target_set",
                            fix="give the shape set of this mesh file")
        full = np.zeros((n_file, 3))
        full[idx] = delta
        out[k] = full[np.asarray(ids, dtype=np.int64)] if ids is not None else full
    return out


def texture_space_of(scene, body: Body):
    """The scene's texture-space map of ``body``.

    Parameters
    ----------
    scene : Scene
        The scene (its ``[texture]``).
    body : Body
        Its body part.

    Returns
    -------
    TextureSpace
        The map and its quality report.
    """
    from skinwrinkles.core.resources import mapping_bytes, require_memory
    from skinwrinkles.texture.space import map_mesh
    # fitted to the measured peaks (benchmarks/bench_estimates.py): n log n for the solve
    require_memory(mapping_bytes(len(body.F)), f"mapping a mesh of {len(body.F):,} triangles",
                   file=body.source,
                   fix="decimate the mesh (e.g. Blender's Decimate modifier) or free memory")
    return map_mesh(body.V, body.F, scene.mapping, uv=body.UV, source=body.source)


def tile_params(ts, params):
    """The ``[fine]`` parameters for carving ``ts``: one tile's ``size`` per UDIM tile.

    A texture space of several UDIM tiles (:class:`~skinwrinkles.texture.uv.UdimLayout`)
    is carved as one map ``grid`` times larger than ``fine.size``, so that each tile's
    image is ``fine.size`` texels across, with the furrows' pixel lengths of one tile
    of that size (``pixel_scale``).

    Parameters
    ----------
    ts : TextureSpace
        The body's texture space.
    params : FurrowParams
        The scene's ``[fine]`` (``size`` is one tile's image side).

    Returns
    -------
    FurrowParams
        ``params`` itself for a single tile, otherwise a copy with ``size`` and
        ``pixel_scale`` set.
    """
    import dataclasses
    lay = getattr(ts, "udim", None)
    if lay is None or not lay.several:
        return params
    return dataclasses.replace(params, size=int(params.size) * lay.grid,
                               pixel_scale=float(params.scale()))


def direction_fields_of(scene, body: Body, ts) -> list[np.ndarray]:
    """The scene's direction fields, interpolated over ``body``.

    Parameters
    ----------
    scene : Scene
        The scene (its ``[[field]]`` tables).
    body : Body
        Its body part.
    ts : TextureSpace
        The body's texture space.

    Returns
    -------
    list of (n, 2) float ndarray
        One per ``[[field]]``, texture space.
    """
    from skinwrinkles.fields.direction_field import fields_from_specs
    if len(scene.field) == 0:
        file = str(scene.path) if scene.path else None
        raise SceneError("the scene has no direction field", file=file, place="field",
                         fix="add two [[field]] tables with [[field.vectors]] entries")
    # a body split at its UV seams (the file's own UVs, an atlas): fields on the surface
    return fields_from_specs(scene.field, body.V, body.F, ts,
                             source=str(scene.path) if scene.path else None,
                             weld=getattr(body, "weld", None))


def wrinkle_set_of(scene, V: np.ndarray, F: np.ndarray, space):
    """The scene's large-scale wrinkles over the mesh (V, F) and its texture space.

    Parameters
    ----------
    scene : Scene
        The scene (its ``[large]`` wrinkles and options).
    V : (n, 3) float ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    space : TextureSpace
        The mesh's texture space (UV and ``wrap_u``).

    Returns
    -------
    WrinkleSet or None
        None if the scene has no large wrinkles.
    """
    if not scene.large.wrinkles:
        return None
    from skinwrinkles.wrinkles.large_scale import WrinkleSet
    return WrinkleSet(V, F, space, scene.large.wrinkles, scene.large)


@dataclass
class Prepared:
    """The results of the static stages of a scene (everything before animation).

    Attributes
    ----------
    scene : Scene
        The scene.
    body : Body
        Its body part.
    ts : TextureSpace
        The body's texture space.
    fields : list of (n, 2) ndarray
        Its direction fields.
    timings : dict of str to float
        Seconds per stage (``load``, ``map``, ``fields``).
    """

    scene: Any
    body: Body
    ts: Any
    fields: list[np.ndarray]
    timings: dict[str, float] = field(default_factory=dict)


def prepare(scene) -> Prepared:
    """Run mesh -> texture space -> direction fields for ``scene``, timing each stage.

    Parameters
    ----------
    scene : Scene
        The scene.

    Returns
    -------
    Prepared
        ``timings`` (seconds) has ``load``, ``map`` and ``fields``; a scene with no
        ``[[field]]`` gets an empty list of fields.
    """
    import time
    t = {}
    t0 = time.perf_counter()
    body = load_body(scene)
    t["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ts = texture_space_of(scene, body)
    t["map"] = time.perf_counter() - t0
    fields = []
    if scene.field:
        t0 = time.perf_counter()
        fields = direction_fields_of(scene, body, ts)
        t["fields"] = time.perf_counter() - t0
    return Prepared(scene=scene, body=body, ts=ts, fields=fields, timings=t)
