"""Projections of a body part into the plane (Section 4, Figure 3a): planar along an axis,
or cylindrical around one (u wraps).

Both return millimetres (the map before it is fitted to the unit square) and a
dict saying which axis was used.
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.core.errors import MappingError
from skinwrinkles.mesh.geometry import used_vertices

__all__ = ["project_planar", "project_cylindrical"]


def _unit(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x / np.linalg.norm(x)


def _sign_fix(d: np.ndarray) -> np.ndarray:
    """A principal direction with a deterministic sign: largest component positive."""
    return d if d[np.argmax(np.abs(d))] >= 0 else -d


def _mean_normal(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted mean face normal (faces counter-clockwise seen from outside)."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    return np.cross(e1, e2).sum(axis=0)


def project_planar(V: np.ndarray, F: np.ndarray, axis=None, up=None
                   ) -> tuple[np.ndarray, dict]:
    """Planar projection along ``axis``, in millimetres.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    axis : (3,) float or None
        Direction of projection (towards the viewer). None: the normal of the
        least-squares plane of the used vertices, oriented towards the mean normal.
    up : (3,) float or None
        The direction that becomes +v. None: the in-plane principal direction of
        largest spread (sign: largest component positive).

    Returns
    -------
    uv : (n, 2) float64, mm in the plane (not yet fitted)
    info : dict with ``axis``, ``up``, ``right`` (3 floats each)
    """
    P = V[used_vertices(F, len(V))]
    c = P.mean(axis=0)
    if axis is None or len(axis) == 0:
        _, _, vt = np.linalg.svd(P - c, full_matrices=False)
        n = vt[2]
        if n @ _mean_normal(V, F) < 0:
            n = -n
    else:
        n = _unit(axis)
    if up is None or len(up) == 0:
        Q = (P - c) - np.outer((P - c) @ n, n)
        _, _, vt = np.linalg.svd(Q, full_matrices=False)
        e_v = _sign_fix(vt[0])
    else:
        e_v = np.asarray(up, dtype=np.float64)
        e_v = e_v - (e_v @ n) * n
        if np.linalg.norm(e_v) < 1e-9:
            raise MappingError("mapping.up is parallel to the projection axis",
                               place="mapping.up", fix="give an up direction across the axis")
        e_v = _unit(e_v)
    e_u = np.cross(e_v, n)  # right-handed: u right, v up, n towards the viewer
    uv = np.stack([(V - c) @ e_u, (V - c) @ e_v], axis=1)
    return uv, {"axis": n.tolist(), "up": e_v.tolist(), "right": e_u.tolist()}


def project_cylindrical(V: np.ndarray, F: np.ndarray, axis=None, axis_point=None,
                        seam_angle: float = 0.0) -> tuple[np.ndarray, dict]:
    """Cylindrical projection: u = angle / 2 pi in [0, 1) from the seam, v along the axis.

    Angles are measured right-handedly about ``axis`` from the world axis (x, y
    or z) most perpendicular to it, plus ``seam_angle`` degrees. v is in units
    of the circumference at the median radius (so u and v have the same scale).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    axis : (3,) float or None
        The cylinder's axis; None: the vertices' principal direction.
    axis_point : (3,) float or None
        A point on the axis, mm; None: the used vertices' centroid.
    seam_angle : float
        Angle of the seam u = 0 around the axis, degrees.

    Returns
    -------
    uv : (n, 2) float64; u in [0, 1), v in circumferences
    info : dict with ``axis``, ``axis_point``, ``circumference_mm``
    """
    P = V[used_vertices(F, len(V))]
    if axis_point is None or len(axis_point) == 0:
        c = P.mean(axis=0)
    else:
        c = np.asarray(axis_point, dtype=np.float64)
    if axis is None or len(axis) == 0:
        _, _, vt = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)
        a = _sign_fix(_cylinder_axis(V, F, vt[0]))
    else:
        a = _unit(axis)
    ref = np.eye(3)[np.argmin(np.abs(a))]
    e1 = _unit(ref - (ref @ a) * a)
    e2 = np.cross(a, e1)
    D = V - c
    ang = np.arctan2(D @ e2, D @ e1) - np.radians(seam_angle)
    u = np.mod(ang / (2 * np.pi), 1.0)
    u[u >= 1.0] = 0.0
    radial = D - np.outer(D @ a, a)
    r = np.median(np.linalg.norm(radial[used_vertices(F, len(V))], axis=1))
    circ = 2 * np.pi * max(r, 1e-12)
    v = (D @ a) / circ
    return np.stack([u, v], axis=1), {"axis": a.tolist(), "axis_point": c.tolist(),
                                      "circumference_mm": float(circ)}


def _cylinder_axis(V: np.ndarray, F: np.ndarray, longest: np.ndarray) -> np.ndarray:
    """The fitted cylinder axis: the vertices' longest principal direction, unless the
    direction the surface normals least point along is clearly more perpendicular to them.

    The longest direction is the axis of a long tube but lies across a short, wide one
    (a wrist band, a squat scan), whose map then folds; the normals of a tube are
    perpendicular to its axis whatever its proportions.
    """
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = np.linalg.norm(n, axis=1)
    ok = area > 0
    if not ok.any():
        return longest
    n, area = n[ok] / area[ok, None], area[ok]
    _, vecs = np.linalg.eigh((n * area[:, None]).T @ n)
    across = vecs[:, 0]
    score = lambda x: float(area @ np.abs(n @ x)) / float(area.sum())  # mean |n . axis|
    return across if score(across) < score(longest) - 0.05 else longest
