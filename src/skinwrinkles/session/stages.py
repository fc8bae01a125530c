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

__all__ = ["Body", "load_body", "texture_space_of", "direction_fields_of",
           "wrinkle_set_of", "Prepared", "prepare", "shape_of"]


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
    """

    name: str
    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray | None
    source: str
    part: Any = None
    warnings: list[str] = field(default_factory=list)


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
        return Body(name=spec.bundled, V=part.V, F=part.F, UV=part.UV,
                    source=f"bundled part '{spec.bundled}'", part=part)
    from skinwrinkles.io.meshes import load_mesh
    path = (scene.folder / spec.mesh)
    mesh = load_mesh(path, unit=spec.unit)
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
    return Body(name=path.stem, V=mesh.V, F=mesh.F, UV=mesh.UV, source=str(path),
                warnings=list(mesh.warnings))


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
    if len(mesh.V) != len(body.V) or len(mesh.F) != len(body.F):
        raise MeshError(f"has {len(mesh.V)} vertices and {len(mesh.F)} triangles; the part has "
                        f"{len(body.V)} and {len(body.F)}", file=str(path), place=place,
                        fix="give a pose of the part's own mesh (same vertices, same order)")
    if not np.isfinite(mesh.V).all():
        raise MeshError("has NaN or infinite coordinates", file=str(path), place=place,
                        fix="re-export the pose from the tool that made it")
    return np.asarray(mesh.V, dtype=np.float64)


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
    return fields_from_specs(scene.field, body.V, body.F, ts,
                             source=str(scene.path) if scene.path else None)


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
