"""Inference for a scene's animation or for plain mesh files, and the inferred scene file.

:func:`infer_scene` runs :func:`~skinwrinkles.inference.infer.infer` on a
scene's animation frames (through :class:`~skinwrinkles.session.runtime.Session`);
:func:`infer_meshes` on a rest mesh and posed meshes of one topology, mapped
into texture space with the defaults that work on a face (holes such as eyes
and mouth filled for the harmonic solve; the mean-value map with a convex
boundary where the cotangent one folds). Both give back the scene with its
``[[field]]`` and ``[[large.wrinkles]]`` replaced; :func:`save_inferred`
writes it as TOML that every command reads.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from skinwrinkles.core.errors import MappingError, MeshError
from skinwrinkles.inference.infer import InferOptions, InferResult, infer, wrinkle_supports_s_full
from skinwrinkles.scene import Scene, scene_from_dict
from skinwrinkles.session.runtime import Session

__all__ = ["infer_scene", "infer_meshes", "save_inferred", "inferred_toml"]


def _with_inferred(scene: Scene, res: InferResult) -> Scene:
    wrinkles = res.scene_wrinkles()
    if wrinkle_supports_s_full():
        sf = [iw.s_full for iw in res.wrinkles for _ in iw.control_points_uv]
        wrinkles = [dataclasses.replace(w, s_full=s) for w, s in zip(wrinkles, sf)]
    large = dataclasses.replace(scene.large, wrinkles=wrinkles)
    return dataclasses.replace(scene, field=list(res.fields), large=large)


def infer_scene(scene, options: InferOptions | None = None, frames: int | None = None
                ) -> tuple[Scene, InferResult, dict]:
    """Infer the fields and large wrinkles of a scene from its animation.

    Parameters
    ----------
    scene : Scene, str or path-like
        The scene (or a file or bundled name); its animation's frames are the
        poses, the first frame (t = 0) the rest pose that gives r.
    options : InferOptions, optional
        Defaults if None.
    frames : int, optional
        Frames sampled (default the scene's ``animation.frames``).

    Returns
    -------
    scene : Scene
        A copy with the inferred ``[[field]]`` and ``[[large.wrinkles]]``.
    result : InferResult
        The compression and the wrinkles.
    info : dict
        ``times`` (s, per pose), ``vertices``, ``triangles``, ``wrap_u``, and the
        rest mesh's ``UV`` and ``F`` (for pictures); ``mapping`` when the scene's
        own map failed and an atlas was made instead.

    Raises
    ------
    SceneError
        The scene has no animation (``[animation] kind = "none"``).
    MappingError
        The scene's map fails and so does an atlas.

    Notes
    -----
    A scene whose mesh has no one-to-one map of the kind its ``[mapping]`` asks for
    (a closed part such as ``hand_arm``: every projection folds) is mapped with an
    xatlas atlas instead (``mapping.method = "atlas"``, charts split at their
    seams), and the returned scene keeps that method, so that every command runs it.
    """
    from skinwrinkles.core.errors import SceneError
    from skinwrinkles.scene import load_scene
    sc = load_scene(scene) if isinstance(scene, (str, Path)) else scene
    if getattr(sc.animation, "kind", "none") in ("none", "", None):
        raise SceneError("the scene has no animation to infer wrinkles from",
                         file=None if sc.path is None else str(sc.path), place="animation.kind",
                         fix="give it an [animation] (kind and preset), or use "
                             "--rest REST --pose POSE with mesh files")
    # the body as it is, without the scene's own wrinkles (no refinement around them)
    bare = dataclasses.replace(sc, large=dataclasses.replace(sc.large, wrinkles=[]))
    s = Session(bare, carve=False)
    atlas_note = None
    try:
        V, F, UV = s.V, s.F, s.UV
    except MappingError as e:
        # no one-to-one map of the scene's kind (a closed part such as hand_arm): charts
        # from xatlas instead (mapping.method = "atlas"), which the inferred scene keeps
        if getattr(sc.mapping, "method", "") == "atlas":
            raise
        sc = dataclasses.replace(sc, mapping=dataclasses.replace(sc.mapping, method="atlas"))
        bare = dataclasses.replace(bare, mapping=sc.mapping)
        s = Session(bare, carve=False)
        V, F, UV = s.V, s.F, s.UV
        atlas_note = f"mapped with an xatlas atlas (mapping.method = \"atlas\"): {e.problem}"
    times = s.times(frames)
    poses = np.stack([s.deformed(float(t)) for t in times])
    fallback = None
    if sc.field:
        try:
            fallback = s.fields
        except (ValueError, MappingError):
            fallback = None
    res = infer(V, F, UV, poses, options, rest_pose=0, fallback_fields=fallback,
                wrap_u=s.wrap_u)
    info = {"times": [float(t) for t in times], "vertices": int(len(V)),
            "triangles": int(len(F)), "wrap_u": bool(s.wrap_u), "UV": UV, "F": F}
    if atlas_note:
        info["mapping"] = {"method": "atlas", "why": atlas_note}
    return _with_inferred(sc, res), res, info


def infer_meshes(rest: str | Path, poses: list, unit: str = "mm", mapping: dict | None = None,
                 options: InferOptions | None = None, name: str = "inferred"
                 ) -> tuple[Scene, InferResult, dict]:
    """Infer fields and large wrinkles from a rest mesh file and posed mesh files.

    Parameters
    ----------
    rest : path-like
        The rest mesh (OBJ, PLY, glTF); it may have no UVs and holes.
    poses : list of path-like
        Posed meshes of the same topology (same vertex count and triangles).
    unit : str
        The files' unit (``mm``, ``cm``, ``m``, ``in``).
    mapping : dict, optional
        ``[mapping]`` keys that override the defaults (``--set mapping.KEY=VALUE``).
    options : InferOptions, optional
        Defaults if None.
    name : str
        The scene's name.

    Returns
    -------
    scene : Scene
        A scene of the rest mesh (``part.mesh`` its absolute path) with the
        mapping used and the inferred fields and wrinkles.
    result : InferResult
    info : dict
        ``mapping`` (the options that gave a one-to-one map), ``vertices``,
        ``triangles``, ``wrap_u``, ``UV`` and ``F``.

    Raises
    ------
    MeshError
        A pose with another vertex count or other triangles than the rest.
    MappingError
        No default map is one-to-one.
    """
    from skinwrinkles.io.meshes import load_mesh
    from skinwrinkles.texture.space import AUTO_MAPPINGS, map_mesh
    rest = Path(rest)
    m0 = load_mesh(rest, unit)
    V, F = m0.V, m0.F
    P = []
    for p in poses:
        mp = load_mesh(p, unit)
        if mp.V.shape != V.shape or mp.F.shape != F.shape or not np.array_equal(mp.F, F):
            raise MeshError(f"has {len(mp.V)} vertices and {len(mp.F)} triangles, the rest "
                            f"{len(V)} and {len(F)}" if mp.V.shape != V.shape else
                            "its triangles differ from the rest mesh's", file=str(p),
                            fix="give poses of the rest mesh's topology (the same vertices "
                                "in the same order)")
        P.append(mp.V)
    over = dict(mapping or {})
    first = None
    ts = opt = None
    for extra in AUTO_MAPPINGS:
        kw = {**{k: v for k, v in extra.items() if k not in over}, **over}
        opt = scene_from_dict({"part": {"mesh": str(rest)}, "mapping": kw}, file="--set").mapping
        try:
            ts = map_mesh(V, F, opt, uv=m0.UV, source=str(rest))
            break
        except MappingError as e:
            first = first or e
            ts = None
        if over.get("method"):
            break
    if ts is None:
        raise first
    res = infer(V, F, ts.uv, np.stack(P), options, wrap_u=bool(ts.wrap_u))
    from skinwrinkles.core.params import to_mapping
    table = {"scene": {"name": name, "description": f"inferred from {len(P)} poses of {rest.name}"},
             "part": {"mesh": str(rest.resolve()), "unit": unit},
             "mapping": to_mapping(opt)}
    sc = scene_from_dict(table, file=str(rest))
    return _with_inferred(sc, res), res, {"mapping": to_mapping(opt), "vertices": int(len(V)),
                                          "triangles": int(len(F)), "wrap_u": bool(ts.wrap_u),
                                          "UV": ts.uv, "F": F}


def inferred_toml(scene: Scene, res: InferResult, folder: str | Path | None = None) -> str:
    """The inferred scene as TOML text, mesh paths relative to ``folder``.

    When this build's ``[[large.wrinkles]]`` has no ``s_full`` key, each
    wrinkle's s_full is written as a comment after the tables (so the file
    still loads), and ``infer.json`` carries it.

    Parameters
    ----------
    scene : Scene
        From :func:`infer_scene` or :func:`infer_meshes`.
    res : InferResult
        Its result (for the s_full comments).
    folder : path-like, optional
        Where the file will be written: a ``part.mesh`` is made relative to it.

    Returns
    -------
    str
        TOML that :func:`~skinwrinkles.scene.load_scene` reads back.
    """
    import tomli_w
    d = scene.to_dict()
    mesh = d.get("part", {}).get("mesh")
    if mesh:
        p = Path(mesh)
        if not p.is_absolute():
            p = (scene.folder / p).resolve()
        if folder is not None:
            try:
                p = Path(os.path.relpath(p, Path(folder).resolve()))
            except ValueError:
                pass
        d["part"]["mesh"] = p.as_posix()
    ms = d.get("multipart", {})
    if ms.get("from_scene"):
        d["multipart"]["from_scene"] = str((scene.folder / ms["from_scene"]).resolve())
    head = ("# Inferred by `skinwrinkles infer` from how the skin compresses (issue 15):\n"
            "# [[field]] and [[large.wrinkles]] are inferred; edit them like any scene's.\n")
    text = head + tomli_w.dumps(d)
    if not wrinkle_supports_s_full() and res.wrinkles:
        text += ("\n# s_full per inferred wrinkle (the shrinkage at which it reaches full "
                 "height);\n# this build's [[large.wrinkles]] has no s_full key yet:\n")
        for iw in res.wrinkles:
            for w in iw.wrinkles():
                text += f"# {w.name}: s_full = {iw.s_full}\n"
    return text


def save_inferred(scene: Scene, res: InferResult, path: str | Path) -> Path:
    """Write :func:`inferred_toml` to ``path`` atomically.

    Parameters
    ----------
    scene : Scene
        The inferred scene.
    res : InferResult
        Its result.
    path : path-like
        The ``.toml`` file.

    Returns
    -------
    Path
        ``path``.
    """
    from skinwrinkles.io.output import atomic_path
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(inferred_toml(scene, res, path.parent))
    return path
