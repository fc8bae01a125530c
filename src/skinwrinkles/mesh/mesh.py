"""The triangle mesh of one body part, and the checks it must pass.

A :class:`Mesh` holds plain arrays in libigl's conventions: V (n, 3) float64
vertex positions in millimetres, F (m, 3) int64 triangle indices, and
optionally texture coordinates: UV (n, 2) per vertex, or, for a file with UV
seams, UV (k, 2) with FUV (m, 3) naming each corner's row of UV (libigl's
TC/FTC convention). V and F are then the *welded* surface, one vertex per
position, on which geometry, fields, refinement, displacement, normals and
shrinkage are computed; the render/export mesh split at the UV seams comes
from :func:`skinwrinkles.mesh.geometry.split_at_seams`. Reading and writing
files lives in :mod:`skinwrinkles.io.meshes`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_number
from skinwrinkles.core.errors import MeshError

__all__ = ["Mesh", "UNIT_TO_MM", "validate_mesh", "non_manifold_edges",
           "triangle_areas", "edge_lengths"]

from skinwrinkles.core.units import UNIT_TO_MM  # noqa: E402,F401 (the one unit table)


@dataclass
class Mesh:
    """A triangle mesh: V (n, 3) in millimetres, F (m, 3), optional UV and FUV.

    Attributes
    ----------
    V : (n, 3) float64 ndarray
        Vertex positions, millimetres.
    F : (m, 3) int64 ndarray
        Triangles, counter-clockwise seen from outside.
    UV : (n, 2) or (k, 2) float64 ndarray or None
        Texture coordinates, if the file had them: per vertex when FUV is
        None, else the rows FUV indexes.
    FUV : (m, 3) int64 ndarray or None
        Per-corner indices into UV (corner j of triangle i has UV
        ``UV[FUV[i, j]]``), so that UV seams are kept; None when UV is per vertex.
    groups : dict of str to (p,) int64 ndarray
        Named sets of triangles the file defines, keyed ``"material:NAME"``,
        ``"group:NAME"``, ``"object:NAME"``, ``"mesh:NAME"``, ``"node:NAME"``
        (what ``part.select`` picks from).
    info : dict
        What else the file holds that is not geometry, for ``skinwrinkles
        inspect``: ``morph_targets`` (mesh name -> target names), ``skins``
        (count), ``nodes`` (names); empty for files that have none.
    unit : str
        The unit the file was written in (its lengths were scaled to mm).
    source : str
        The file it came from, for messages.
    warnings : list of str
        What :func:`validate_mesh` reported (non-manifold edges, duplicates).

    Raises
    ------
    ArgumentError
        (a ValueError) for arrays of the wrong shape, indices that are not
        whole numbers or out of range, or an unknown unit. NaN coordinates
        and zero-area triangles are :func:`validate_mesh`'s to report.

    Examples
    --------
    >>> m = Mesh(V=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], F=[[0, 1, 2]])
    >>> m.n_vertices, m.F.dtype
    (3, dtype('int64'))
    """

    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray | None = None
    unit: str = "mm"
    source: str = "<memory>"
    warnings: list[str] = field(default_factory=list)
    FUV: np.ndarray | None = None
    groups: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        V = check_array(self.V, "V", finite=False)
        self.V = check_array(V.reshape(0, 3) if V.size == 0 else V, "V", (None, 3), finite=False)
        F = check_array(self.F, "F", dtype=np.int64)
        F = check_array(F.reshape(0, 3) if F.size == 0 else F, "F", (None, 3), dtype=np.int64)
        self.F = check_F(F, len(self.V)) if len(F) else F
        if self.FUV is not None:
            if self.UV is None:
                raise MeshError("FUV given without UV", place="FUV",
                                fix="give the UV rows that FUV indexes, or no FUV")
            self.UV = check_array(self.UV, "UV", (None, 2), finite=False)
            FUV = check_array(self.FUV, "FUV", (len(self.F), 3), dtype=np.int64)
            self.FUV = check_F(FUV, len(self.UV), "FUV", "UV") if len(FUV) else FUV
        elif self.UV is not None:
            self.UV = check_array(self.UV, "UV", (len(self.V), 2), finite=False)
        self.groups = {str(k): check_array(np.asarray(g).reshape(-1), f"groups[{k!r}]",
                                           dtype=np.int64) for k, g in self.groups.items()}
        if self.unit not in UNIT_TO_MM:
            raise MeshError(f"unknown unit {self.unit!r}", place="unit",
                            fix=f"use one of {', '.join(UNIT_TO_MM)}")

    @property
    def n_vertices(self) -> int:
        """The number of vertices, n."""
        return len(self.V)

    @property
    def n_faces(self) -> int:
        """The number of triangles, m."""
        return len(self.F)

    @property
    def has_seams(self) -> bool:
        """Whether UVs are per corner (FUV set): the render mesh is split at UV seams."""
        return self.FUV is not None


def triangle_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area of each triangle.

    Parameters
    ----------
    V : (n, 3) or (n, 2) float ndarray
        Vertex positions (mm, or texture space).
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (m,) float64 ndarray
        Areas, mm^2 (or texture-space units for 2-D points).

    Examples
    --------
    >>> triangle_areas(np.array([[0., 0, 0], [2, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    array([1.])
    """
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    if V.shape[1] == 2:
        e, f = b - a, c - a
        return 0.5 * np.abs(e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0])
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def edge_lengths(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Lengths of the edges opposite each corner (libigl's order).

    Parameters
    ----------
    V : (n, d) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (m, 3) float64 ndarray
        Column k is the length of the edge opposite corner k, mm.

    Examples
    --------
    >>> edge_lengths(np.array([[0., 0, 0], [3, 0, 0], [0, 4, 0]]), np.array([[0, 1, 2]]))
    array([[5., 4., 3.]])
    """
    return np.stack([np.linalg.norm(V[F[:, 1]] - V[F[:, 2]], axis=1),
                     np.linalg.norm(V[F[:, 2]] - V[F[:, 0]], axis=1),
                     np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1)], axis=1)


def non_manifold_edges(F: np.ndarray) -> np.ndarray:
    """Edges shared by more than two triangles.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (k, 2) int ndarray
        Each such edge once, its vertex ids sorted.

    Examples
    --------
    >>> non_manifold_edges(np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    array([[0, 1]])
    """
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq[counts > 2]


def validate_mesh(V: np.ndarray, F: np.ndarray, source: str = "<memory>",
                  area_eps: float = 1e-12) -> list[str]:
    """Check a mesh; raise on what cannot be used, return warnings for the rest.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles, indices into V.
    source : str
        The mesh's file name, for the messages.
    area_eps : float
        A triangle whose area is at most ``area_eps`` times the square of the
        mesh's extent counts as zero-area (>= 0).

    Returns
    -------
    list of str
        Warnings: non-manifold edges, duplicate triangles (reported, not fixed).

    Raises
    ------
    MeshError
        (a ValueError) for arrays of the wrong shape, an empty mesh, NaN or
        infinite coordinates, indices out of range and zero-area triangles.

    Examples
    --------
    >>> validate_mesh(np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
    []
    """
    check_number(area_eps, "area_eps", 0.0)
    V = check_array(V, "V", finite=False)
    F = check_array(F, "F", dtype=np.int64)
    if V.size and (V.ndim != 2 or V.shape[1] != 3):
        check_array(V, "V", (None, 3))
    if F.size and (F.ndim != 2 or F.shape[1] != 3):
        check_array(F, "F", (None, 3))
    if V.size == 0 or len(V) == 0:
        raise MeshError("the mesh has no vertices", file=source,
                        fix="check that the file is a mesh and is not empty")
    if F.size == 0 or len(F) == 0:
        raise MeshError("the mesh has no triangles", file=source,
                        fix="export the surface with faces, not a point cloud")
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MeshError(f"a NaN or infinite coordinate ({int(bad.sum())} such vertices)",
                        file=source, place=f"vertex {i}",
                        fix="repair or remove those vertices in the modelling tool")
    big = np.abs(V).max(axis=1) > 1e9   # past 1000 km: areas and normals overflow
    if big.any():
        i = int(np.flatnonzero(big)[0])
        raise MeshError(f"a coordinate of {float(np.abs(V[i]).max()):.3g} mm, past 1000 km "
                        f"({int(big.sum())} such vertices)", file=source, place=f"vertex {i}",
                        fix="check the file's unit and repair or remove those vertices")
    if F.min() < 0 or F.max() >= len(V):
        j = int(np.flatnonzero((F < 0).any(axis=1) | (F >= len(V)).any(axis=1))[0])
        raise MeshError(f"triangle {j} uses vertex index {F[j].tolist()} but there are "
                        f"{len(V)} vertices", file=source, place=f"face {j}",
                        fix="re-export the mesh; its face indices are out of range")
    rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    area = triangle_areas(V.astype(np.float64), F)
    scale = max(float(np.ptp(V, axis=0).max()), 1e-30)
    zero = rep | (area <= area_eps * scale * scale)
    if zero.any():
        j = int(np.flatnonzero(zero)[0])
        raise MeshError(f"triangle {j} has zero area ({int(zero.sum())} such triangles)",
                        file=source, place=f"face {j}",
                        fix="remove degenerate triangles (e.g. trimesh's "
                            "update_faces(nondegenerate_faces()) or Blender's 'Merge by Distance')")
    warnings = []
    nm = non_manifold_edges(F)
    if len(nm):
        warnings.append(f"{source}: {len(nm)} non-manifold edge(s), first between vertices "
                        f"{nm[0].tolist()}; results near them may be wrong")
    dup = len(F) - len(np.unique(np.sort(F, axis=1), axis=0))
    if dup:
        warnings.append(f"{source}: {dup} duplicate triangle(s)")
    return warnings
