"""Geometry shared by every stage: the seam rule of periodic texture space.

With a cylindrical map (``wrap_u``) the u axis wraps around: u = 0 and u = 1
are the same line on the surface, and a difference of u is taken the shorter
way round.
"""

from __future__ import annotations

import igl
import numpy as np

__all__ = ["wrap_du", "vertex_normals", "used_vertices", "vertex_components"]


def wrap_du(du: np.ndarray) -> np.ndarray:
    """A periodic u difference taken the shorter way round.

    Parameters
    ----------
    du : ndarray or float
        Differences of u (texture space, one turn = 1).

    Returns
    -------
    ndarray or float
        ``du`` moved by whole turns into [-0.5, 0.5).

    Examples
    --------
    >>> float(wrap_du(0.9))
    -0.09999999999999998
    """
    return du - np.floor(du + 0.5)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, from libigl.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertex positions (any unit).
    F : (m, 3) ndarray of int
        Triangles, counter-clockwise seen from outside.

    Returns
    -------
    (n, 3) ndarray
        Unit normals; a vertex in no triangle (or only in degenerate ones) gets
        zeros.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if len(F) == 0:
        return np.zeros_like(V)
    N = igl.per_vertex_normals(V, F, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    return np.where(np.isfinite(N), N, 0.0)


def used_vertices(F: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the vertices some triangle of ``F`` uses."""
    used = np.zeros(n, dtype=bool)
    used[np.asarray(F).ravel()] = True
    return used


def vertex_components(F: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected parts of the mesh through its edges: (count, (n,) label per vertex).

    A vertex in no triangle is a part of its own.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    F = np.asarray(F)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return connected_components(A, directed=False)
