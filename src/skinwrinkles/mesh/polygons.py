"""Polygons to triangles, and positions welded: what a mesh file's faces become.

A file's faces may be quads or n-gons. Convex ones are split as a fan from
their first corner (a convex polygon's fan never overlaps); concave ones are
split by ear clipping in the plane of the polygon (Newell's normal), so no
triangle leaves the polygon. Every triangle keeps the polygon's corner numbers,
so per-corner data (UV rows, normals) follow the same split.
"""

from __future__ import annotations

import numpy as np

__all__ = ["triangulate_polygon", "triangulate_faces", "weld_positions", "per_vertex_uv"]


def _plane_2d(P: np.ndarray) -> np.ndarray:
    """The points of one polygon in its own plane (Newell's normal), as (k, 2)."""
    nxt = np.roll(P, -1, axis=0)
    n = np.array([np.sum((P[:, 1] - nxt[:, 1]) * (P[:, 2] + nxt[:, 2])),
                  np.sum((P[:, 2] - nxt[:, 2]) * (P[:, 0] + nxt[:, 0])),
                  np.sum((P[:, 0] - nxt[:, 0]) * (P[:, 1] + nxt[:, 1]))])
    norm = float(np.linalg.norm(n))
    if norm == 0.0:
        n = np.array([0.0, 0.0, 1.0])
    else:
        n = n / norm
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([P @ e1, P @ e2], axis=1)


def triangulate_polygon(P: np.ndarray) -> np.ndarray:
    """Ear-clip one simple polygon (3-D corners, in order) into triangles.

    Parameters
    ----------
    P : (k, 3) float ndarray
        The corners, in order round the polygon (k >= 3).

    Returns
    -------
    (k - 2, 3) int64 ndarray
        Triangles as corner numbers 0..k-1, wound as the polygon is.

    Examples
    --------
    >>> P = np.array([[0., 0, 0], [2, 0, 0], [2, 2, 0], [1, 0.5, 0], [0, 2, 0]])
    >>> triangulate_polygon(P).tolist()   # the reflex corner 3 is never an ear tip
    [[1, 2, 3], [0, 1, 3], [0, 3, 4]]
    """
    P = np.asarray(P, dtype=np.float64)
    k = len(P)
    if k == 3:
        return np.array([[0, 1, 2]], dtype=np.int64)
    Q = _plane_2d(P)
    area2 = np.sum(Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1])
    sign = 1.0 if area2 >= 0 else -1.0
    idx = list(range(k))
    out = []

    def cross(a, b, c):
        return sign * ((Q[b, 0] - Q[a, 0]) * (Q[c, 1] - Q[a, 1])
                       - (Q[b, 1] - Q[a, 1]) * (Q[c, 0] - Q[a, 0]))

    guard = 0
    while len(idx) > 3 and guard < 4 * k * k:
        guard += 1
        found = False
        m = len(idx)
        for t in range(m):
            a, b, c = idx[t - 1], idx[t], idx[(t + 1) % m]
            if cross(a, b, c) <= 0:          # reflex or flat: not an ear
                continue
            inside = False
            for p in idx:
                if p in (a, b, c):
                    continue
                if cross(a, b, p) >= 0 and cross(b, c, p) >= 0 and cross(c, a, p) >= 0:
                    inside = True
                    break
            if inside:
                continue
            out.append((a, b, c))
            idx.pop(t)
            found = True
            break
        if not found:                        # degenerate (self-touching): clip the first corner
            out.append((idx[-1], idx[0], idx[1]))
            idx.pop(0)
    out.append((idx[0], idx[1], idx[2]))
    return np.array(out, dtype=np.int64)


def _convex(Q: np.ndarray) -> np.ndarray:
    """Whether each polygon of (p, k, 3) corners is convex (all turns one way in its plane)."""
    nxt = np.roll(Q, -1, axis=1)
    n = np.stack([np.sum((Q[..., 1] - nxt[..., 1]) * (Q[..., 2] + nxt[..., 2]), axis=1),
                  np.sum((Q[..., 2] - nxt[..., 2]) * (Q[..., 0] + nxt[..., 0]), axis=1),
                  np.sum((Q[..., 0] - nxt[..., 0]) * (Q[..., 1] + nxt[..., 1]), axis=1)], axis=1)
    e0 = nxt - Q
    e1 = np.roll(e0, -1, axis=1)
    turn = np.einsum("pkd,pd->pk", np.cross(e0, e1), n)
    return (turn > 0).all(axis=1) | (turn < 0).all(axis=1)


def triangulate_faces(V: np.ndarray, faces: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Split faces of any corner count into triangles: fans for convex faces, ear clipping else.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions.
    faces : list of (p, k) int ndarray
        Faces grouped by corner count k >= 3, vertex indices.

    Returns
    -------
    corners : (t, 3) int64 ndarray
        For each triangle, the flat corner numbers of its three corners, counting
        the faces' corners in the order given (group after group, row by row).
    face_of : (t,) int64 ndarray
        The face (numbered in the same order) each triangle comes from.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> c, f = triangulate_faces(V, [np.array([[0, 1, 2, 3]])])
    >>> c.tolist(), f.tolist()
    ([[0, 1, 2], [0, 2, 3]], [0, 0])
    """
    V = np.asarray(V, dtype=np.float64)
    tri_c, tri_f = [], []
    base_corner = 0
    base_face = 0
    for G in faces:
        G = np.asarray(G, dtype=np.int64)
        p, k = G.shape
        corner0 = base_corner + k * np.arange(p)
        if k == 3:
            tri_c.append(corner0[:, None] + np.arange(3))
            tri_f.append(base_face + np.arange(p))
        else:
            conv = _convex(V[G]) if p else np.zeros(0, bool)
            fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], 1)
            cv = np.flatnonzero(conv)
            c = (corner0[cv][:, None, None] + fan[None]).reshape(-1, 3)
            fidx = np.repeat(base_face + cv, k - 2)
            pieces_c, pieces_f = [c], [fidx]
            for r in np.flatnonzero(~conv):
                t = triangulate_polygon(V[G[r]])
                pieces_c.append(corner0[r] + t)
                pieces_f.append(np.full(len(t), base_face + r, np.int64))
            c = np.concatenate(pieces_c)
            fidx = np.concatenate(pieces_f)
            order = np.argsort(fidx, kind="stable")     # triangles in the order of their faces
            tri_c.append(c[order])
            tri_f.append(fidx[order])
        base_corner += p * k
        base_face += p
    if not tri_c:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    return np.concatenate(tri_c).astype(np.int64), np.concatenate(tri_f).astype(np.int64)


def weld_positions(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices at exactly the same position, keeping the order of first appearance.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    V : (n', 3) float64 ndarray
        One vertex per distinct position (``V`` itself when there are no duplicates).
    F : (m, 3) int64 ndarray
        The triangles on the welded vertices.
    old_to_new : (n,) int64 ndarray
        The welded vertex of each input vertex.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]])
    >>> Vw, Fw, m = weld_positions(V, np.array([[0, 1, 2], [3, 2, 0]]))
    >>> len(Vw), Fw.tolist(), m.tolist()
    (3, [[0, 1, 2], [1, 2, 0]], [0, 1, 2, 1])
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if len(V) == 0:
        return V, F, np.zeros(0, np.int64)
    _, first, inverse = np.unique(V, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if len(first) == len(V):
        return V, F, np.arange(len(V), dtype=np.int64)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    old_to_new = rank[inverse].astype(np.int64)
    return V[first[order]], old_to_new[F], old_to_new


def per_vertex_uv(F: np.ndarray, UV: np.ndarray, FUV: np.ndarray, n: int) -> np.ndarray | None:
    """One UV per vertex when per-corner UVs have no seam (every corner of a vertex agrees).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles (vertex indices).
    UV : (k, 2) float ndarray
        Texture coordinates.
    FUV : (m, 3) int ndarray
        Per-corner indices into UV.
    n : int
        The number of vertices.

    Returns
    -------
    (n, 2) float64 ndarray or None
        The UV of each vertex (vertices no triangle uses get 0), or None when
        some vertex has corners with different UVs (a seam).

    Examples
    --------
    >>> F = np.array([[0, 1, 2]]); UV = np.array([[0., 0], [1, 0], [0, 1]])
    >>> per_vertex_uv(F, UV, np.array([[0, 1, 2]]), 3).tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    """
    f = np.asarray(F, dtype=np.int64).ravel()
    c = np.asarray(UV, dtype=np.float64)[np.asarray(FUV, dtype=np.int64).ravel()]
    out = np.zeros((n, 2))
    out[f] = c
    if not np.array_equal(out[f], c, equal_nan=True):
        return None
    return out
