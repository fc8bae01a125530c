"""Geometry shared by every stage: the seam rule of periodic texture space.

With a cylindrical map (``wrap_u``) the u axis wraps around: u = 0 and u = 1
are the same line on the surface, and a difference of u is taken the shorter
way round.
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.mesh.polygons import weld_positions

__all__ = ["wrap_du", "unwrap_corners", "corner_uv", "split_seam", "vertex_normals",
           "used_vertices", "vertex_components", "split_at_seams", "hidden_back_faces"]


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


def unwrap_corners(u: np.ndarray) -> np.ndarray:
    """The seam rule: corner u values of each triangle unwrapped the shortest way round.

    The corners' u values (taken modulo 1) split the circle of one turn into
    three gaps; the triangle is cut open at its widest gap, so its corners lie
    on the shortest arc that holds all three, and the corners past the cut get
    u + 1. The smallest corner u of every triangle is then in [0, 1) and the
    largest is ``min + span``, with ``span = 1 - widest gap``.

    A narrow triangle (span below half a turn, every mesh with enough
    triangles round its cylinder) is unwrapped uniquely: each of its edges is
    then taken the short way round (as :func:`wrap_du` takes it). A *wide*
    triangle, whose corners leave no gap of more than half a turn, has no
    unwrapping with every edge the short way; the rule still takes the
    shortest arc, so it spans 1/2 to 2/3 of a turn (2/3 when its corners are a
    third of a turn apart), and on a tie between equal gaps it cuts at the
    first of them in increasing u. Such a triangle covers half the cylinder;
    refine the mesh round the axis rather than rely on how it is unwrapped.

    Parameters
    ----------
    u : (m, k) ndarray
        The u coordinate (texture space, one turn = 1) of each triangle's k
        corners (k = 3 for triangles).

    Returns
    -------
    (m, k) ndarray of float64
        Unwrapped u: equal to ``u`` modulo 1, each row within ``span`` of its
        minimum, which is in [0, 1).

    Examples
    --------
    >>> unwrap_corners(np.array([[0.95, 0.02, 0.9]])).round(2).tolist()
    [[0.95, 1.02, 0.9]]
    """
    u = np.mod(np.asarray(u, dtype=np.float64), 1.0)
    if u.size == 0:
        return u.copy()
    order = np.argsort(u, axis=1, kind="stable")
    s = np.take_along_axis(u, order, axis=1)
    gaps = np.diff(np.concatenate([s, s[:, :1] + 1.0], axis=1), axis=1)  # gap after s[i]
    cut = np.argmax(gaps, axis=1)              # the corners up to the cut move a turn on
    thresh = np.take_along_axis(s, cut[:, None], axis=1)
    last = cut == u.shape[1] - 1               # widest gap is the one across 1 = 0: none moves
    out = u + ((u <= thresh) & ~last[:, None])
    out -= np.floor(out.min(axis=1))[:, None]
    return out


def corner_uv(UV: np.ndarray, F: np.ndarray, wrap_u: bool = False) -> np.ndarray:
    """Texture coordinates of each triangle's corners, unwrapped by the seam rule.

    Parameters
    ----------
    UV : (n, 2) ndarray
        Per-vertex texture coordinates.
    F : (m, 3) ndarray of int
        Triangles.
    wrap_u : bool
        u is periodic (a cylindrical map): unwrap u by :func:`unwrap_corners`.

    Returns
    -------
    (m, 3, 2) ndarray of float64
        Without ``wrap_u`` plainly ``UV[F]``.

    Examples
    --------
    A triangle across the seam: its corner at u = 0.05 is moved one turn, to 1.05.

    >>> from skinwrinkles.mesh.geometry import corner_uv
    >>> UV = np.array([[0.95, 0.5], [0.05, 0.5], [0.95, 0.6]])
    >>> corner_uv(UV, np.array([[0, 1, 2]]), True)
    array([[[0.95, 0.5 ],
            [1.05, 0.5 ],
            [0.95, 0.6 ]]])
    """
    C = np.asarray(UV, dtype=np.float64)[np.asarray(F, dtype=np.int64)].copy()
    if wrap_u and len(C):
        C[:, :, 0] = unwrap_corners(C[:, :, 0])
    return C


def split_seam(F: np.ndarray, UV: np.ndarray, wrap_u: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of the vertices whose corners the seam rule moves by whole turns.

    A renderer or file format interpolates texture coordinates per triangle
    without knowing that u wraps; each corner whose unwrapped u
    (:func:`corner_uv`) differs from its vertex's u by k turns gets a copy of
    its vertex with u + k (one copy per vertex and k), so ``UV2[F2]`` equals
    ``corner_uv(UV, F, True)``.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray
        Texture coordinates per vertex, texture space ([0, 1]^2, u periodic).
    wrap_u : bool
        Texture u is periodic; without it nothing is split (``vmap`` is the identity).

    Returns
    -------
    F2 : (m, 3) ndarray of int64
        Triangles over the vertices and their copies (original ids kept).
    UV2 : (n2, 2) ndarray of float64
        Texture coordinates of the vertices and their copies.
    vmap : (n2,) ndarray of int64
        The source vertex of each (identity for the first n).

    Examples
    --------
    >>> from skinwrinkles.mesh.geometry import split_seam
    >>> UV = np.array([[0.95, 0.5], [0.05, 0.5], [0.95, 0.6]])
    >>> F2, UV2, vmap = split_seam(np.array([[0, 1, 2]]), UV, True)
    >>> F2, vmap
    (array([[0, 3, 2]]), array([0, 1, 2, 1]))
    >>> UV2[3]
    array([1.05, 0.5 ])
    """
    F = np.asarray(F, dtype=np.int64)
    UV = np.asarray(UV, dtype=np.float64)
    n = len(UV)
    if not wrap_u or len(F) == 0:
        return F.copy(), UV.copy(), np.arange(n)
    shift = np.round(corner_uv(UV, F, True)[:, :, 0] - UV[F][:, :, 0]).astype(np.int64)
    moved = shift != 0
    if not moved.any():
        return F.copy(), UV.copy(), np.arange(n)
    uniq, inv = np.unique(np.stack([F[moved], shift[moved]], axis=1), axis=0,
                          return_inverse=True)
    F2 = F.copy()
    F2[moved] = n + inv.ravel()
    vmap = np.concatenate([np.arange(n), uniq[:, 0]])
    UV2 = UV[vmap]
    UV2[n:, 0] += uniq[:, 1]
    return F2, UV2, vmap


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

    Examples
    --------
    >>> from skinwrinkles.mesh.geometry import vertex_normals
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> vertex_normals(V, np.array([[0, 1, 2]]))
    array([[0., 0., 1.],
           [0., 0., 1.],
           [0., 0., 1.]])
    """
    import igl      # here, not at the top: `import skinwrinkles` stays cheap (numpy only)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if len(F) == 0:
        return np.zeros_like(V)
    N = igl.per_vertex_normals(V, F, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    return np.where(np.isfinite(N), N, 0.0)


def used_vertices(F: np.ndarray, n: int) -> np.ndarray:
    """The vertices some triangle uses.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    n : int
        Number of vertices.

    Returns
    -------
    (n,) bool ndarray
        True where a triangle of ``F`` has the vertex as a corner.

    Examples
    --------
    >>> from skinwrinkles.mesh.geometry import used_vertices
    >>> used_vertices(np.array([[0, 1, 3]]), 4)
    array([ True,  True, False,  True])
    """
    used = np.zeros(n, dtype=bool)
    used[np.asarray(F).ravel()] = True
    return used


def vertex_components(F: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected parts of the mesh through its edges.

    A vertex in no triangle is a part of its own.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    n : int
        Number of vertices.

    Returns
    -------
    count : int
        Number of parts.
    labels : (n,) int ndarray
        The part of each vertex, in ``0 .. count - 1``.

    Examples
    --------
    >>> from skinwrinkles.mesh.geometry import vertex_components
    >>> count, labels = vertex_components(np.array([[0, 1, 2]]), 4)
    >>> count
    2
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    F = np.asarray(F)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return connected_components(A, directed=False)


def split_at_seams(F: np.ndarray, FUV: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The render/export mesh of a welded surface with per-corner UVs, split at UV seams.

    One render vertex per distinct (vertex, UV row) pair of the corners, in the
    order of first appearance along ``F`` (so a file without seams keeps its
    vertex order).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles of the welded surface (indices into V).
    FUV : (m, 3) int ndarray
        Per-corner indices into UV (libigl's FTC).

    Returns
    -------
    Fs : (m, 3) int64 ndarray
        Triangles of the split mesh.
    vertex_of : (k,) int64 ndarray
        The welded vertex of each split vertex: ``V[vertex_of]`` are its positions.
    uv_of : (k,) int64 ndarray
        The UV row of each split vertex: ``UV[uv_of]`` are its texture coordinates.

    Examples
    --------
    >>> F = np.array([[0, 1, 2], [0, 2, 3]]); FUV = np.array([[0, 1, 2], [4, 2, 3]])
    >>> Fs, vertex_of, uv_of = split_at_seams(F, FUV)
    >>> Fs.tolist(), vertex_of.tolist(), uv_of.tolist()
    ([[0, 1, 2], [3, 2, 4]], [0, 1, 2, 0, 3], [0, 1, 2, 4, 3])
    """
    F = np.asarray(F, dtype=np.int64)
    FUV = np.asarray(FUV, dtype=np.int64)
    pairs = np.stack([F.ravel(), FUV.ravel()], axis=1)
    _, first, inverse = np.unique(pairs, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")           # number by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    Fs = rank[inverse.reshape(-1)].reshape(F.shape)
    corners = first[order]
    return Fs, F.ravel()[corners], FUV.ravel()[corners]


def hidden_back_faces(V: np.ndarray, F: np.ndarray, max_opening: float = 0.2) -> np.ndarray:
    """The triangles whose back side no outside view sees: back-face culling is safe there.

    Per connected part of the surface (vertices of equal position welded first, so
    a mesh split at its UV seams counts as whole), the part qualifies when every
    edge has at most two triangles that run through it in opposite directions
    (consistently wound), its signed volume is positive (the winding faces out:
    counter-clockwise seen from outside, OpenGL's front), and it is closed up to
    small openings: its boundary length ``L`` and area ``A`` give
    ``L^2 / (4 pi A) <= max_opening`` (a flat disc gives 1, a hemisphere 0.5; the
    bundled hand, open at the wrist, 0.1). A view into such an opening can see the
    inside of the part, the one thing culling changes.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions.
    F : (m, 3) int ndarray
        Triangles.
    max_opening : float
        The largest ``L^2 / (4 pi A)`` of a part that qualifies (0: closed parts only).

    Returns
    -------
    (m,) bool ndarray
        True for the triangles of the parts that qualify.

    Examples
    --------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])    # a tetrahedron
    >>> hidden_back_faces(V, F).tolist(), hidden_back_faces(V, F[:, ::-1]).tolist()
    ([True, True, True, True], [False, False, False, False])
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    if m == 0:
        return np.zeros(0, bool)
    Vw, W, _ = weld_positions(V, F)
    count, label = vertex_components(W, len(Vw))
    part = label[W[:, 0]]
    ok = np.ones(count, bool)
    ok[np.unique(part[(W[:, 0] == W[:, 1]) | (W[:, 1] == W[:, 2]) | (W[:, 2] == W[:, 0])])] = False
    # directed edges: each undirected edge once each way (two triangles), or once (boundary)
    a = W.ravel()
    b = W[:, [1, 2, 0]].ravel()
    fe = np.repeat(np.arange(m), 3)
    key = np.minimum(a, b) * len(Vw) + np.maximum(a, b)
    fwd = a < b
    order = np.argsort(key, kind="stable")
    k, f, d = key[order], fe[order], fwd[order]
    starts = np.r_[0, np.flatnonzero(np.diff(k)) + 1]
    uses = np.diff(np.r_[starts, len(k)])
    p = part[f[starts]]
    ok[np.unique(p[uses > 2])] = False
    two = starts[uses == 2]
    ok[np.unique(p[uses == 2][d[two] == d[two + 1]])] = False     # same direction twice
    # area, boundary length and signed volume per part
    P = V[F]
    cross = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    area = np.bincount(part, 0.5 * np.linalg.norm(cross, axis=1), count)
    vol = np.bincount(part, np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])) / 6.0,
                      count)
    one = starts[uses == 1]
    ea, eb = a[order][one], b[order][one]
    blen = np.bincount(p[uses == 1], np.linalg.norm(Vw[ea] - Vw[eb], axis=1), count)
    # the openings capped by a fan about each part's boundary mean: the volume of a
    # surface that is closed but for them (the cap's triangles are (c, b, a))
    if len(one):
        bp = p[uses == 1]
        cen = np.zeros((count, 3))
        np.add.at(cen, bp, Vw[ea])
        cen /= np.maximum(np.bincount(bp, minlength=count), 1)[:, None]
        c = cen[bp]
        vol += np.bincount(bp, np.einsum("ij,ij->i", c, np.cross(Vw[eb], Vw[ea])) / 6.0, count)
    ok &= vol > 0
    ok &= blen ** 2 <= max_opening * 4.0 * np.pi * np.maximum(area, 1e-300)
    return ok[part]
