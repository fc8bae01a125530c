"""Distortion minimised (Section 4, Figure 3c): the harmonic map of Eck et al. (cotangent
spring weights, boundary fixed; periodic in u for cylindrical maps; mean-value
weights as the always-positive variant), libigl's least-squares conformal map,
the boundary made less concave first, and the Dirichlet solve they share.
"""

from __future__ import annotations

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from skinwrinkles.core.errors import MappingError
from skinwrinkles.mesh.geometry import used_vertices, vertex_components
from skinwrinkles.texture.quality import boundary_edges, corner_angles
from skinwrinkles.texture.uv import uv_and_wrap

__all__ = ["convexify_boundary", "cotangent_matrix", "dirichlet_solve", "split_loops", "harmonic_map", "lscm_map"]


def convexify_boundary(uv: np.ndarray, loop: np.ndarray, amount: float,
                       bulge: float = 0.1) -> np.ndarray:
    """Move a boundary loop towards its convex hull, by arc length.

    The vertices of ``loop`` on its convex hull stay where they are; the
    vertices between two consecutive hull vertices a and b (in loop order) get
    targets on the hull edge a-b at the same fraction of the way as their
    arc length along the loop from a, and move ``amount`` of the way there
    (0: not at all, 1: onto the hull, which makes the boundary convex; between
    them each concave pocket is made shallower by that fraction). The targets
    lie on a shallow outward arc over each hull edge (``bulge`` times
    t (1 - t) times the edge's length, t the fraction along it: 2.5 % of the
    length in the middle by default), not on the straight edge, so that at
    ``amount = 1`` no boundary triangle with three vertices over one hull edge
    collapses to zero area.

    Parameters
    ----------
    uv : (n, 2) float ndarray
        Texture coordinates, texture space.
    loop : (k,) int ndarray
        The boundary loop, in order.
    amount : float
        How far to move, in [0, 1].
    bulge : float
        Height of the outward arc over each hull edge, times t (1 - t) times its length.

    Returns
    -------
    (n, 2) float64, a copy with the loop's vertices moved
    """
    from scipy.spatial import ConvexHull

    out = np.array(uv, dtype=np.float64)
    if amount <= 0 or len(loop) < 4:
        return out
    P = out[loop]
    try:
        hull = np.sort(ConvexHull(P).vertices)
    except Exception:  # collinear or too few points: nothing to convexify
        return out
    seg = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # arc length at loop index i (cum[k] = total)
    k = len(loop)
    target = P.copy()
    x, y = P[:, 0], P[:, 1]
    ccw = (x * np.roll(y, -1) - np.roll(x, -1) * y).sum() > 0
    # the arcs leave each hull vertex at atan(bulge) outward from its chords: keep that
    # below half of the hull's turning angle there, so the new boundary stays convex
    H = P[hull]
    e_in = H - np.roll(H, 1, axis=0)
    e_out = np.roll(H, -1, axis=0) - H
    turn = np.abs(np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
                             (e_in * e_out).sum(axis=1)))
    for j in range(len(hull)):
        a = hull[j]
        b = hull[(j + 1) % len(hull)]
        idx = np.arange(a, b if b > a else b + k) % k
        la = cum[a]
        lb = cum[b] if b > a else cum[b] + cum[k]
        arc = cum[idx] + np.where(idx >= a, 0.0, cum[k]) - la
        t = arc / max(lb - la, 1e-300)
        ab = P[b] - P[a]
        out_n = np.array([ab[1], -ab[0]]) if ccw else np.array([-ab[1], ab[0]])
        h = min(bulge, np.tan(0.45 * min(turn[j], turn[(j + 1) % len(hull)])))
        target[idx] = (P[a][None] + t[:, None] * ab[None]
                       + (h * t * (1 - t))[:, None] * out_n[None])
    out[loop] = P + amount * (target - P)
    return out


def cotangent_matrix(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """The cotangent matrix (Eck et al.'s harmonic weights), negative semi-definite.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
        The cotangent Laplacian (libigl's cotmatrix), negative semi-definite.
    """
    L = igl.cotmatrix(np.ascontiguousarray(V, dtype=np.float64),
                      np.ascontiguousarray(F, dtype=np.int64))
    L = sp.csr_matrix(L)
    if not np.all(np.isfinite(L.data)):
        raise MappingError("the mesh has degenerate triangles (infinite cotangent weights)",
                           fix="remove zero-area triangles from the mesh")
    return L


def _mean_value_laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Floater's mean-value weights: w_ij = (tan(a/2) + tan(b/2)) / |v_i - v_j| with a, b
    the angles at v_i beside edge ij. Always positive (unlike cotangent weights), so a
    harmonic map with a convex boundary is one-to-one; not symmetric."""
    n = len(V)
    P = V[F]
    ang = corner_angles(P)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, l = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        t = np.tan(0.5 * ang[:, k])
        for other in (j, l):
            d = np.linalg.norm(V[other] - V[i], axis=1)
            rows.append(i)
            cols.append(other)
            vals.append(t / np.maximum(d, 1e-300))
    W = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))
    L = W - sp.diags(np.asarray(W.sum(axis=1)).ravel())
    if not np.all(np.isfinite(L.data)):
        raise MappingError("the mesh has degenerate triangles (infinite mean-value weights)",
                           fix="remove zero-area triangles from the mesh")
    return sp.csr_matrix(L)


def dirichlet_solve(L: sp.spmatrix, fixed: np.ndarray, values: np.ndarray,
                    rhs: np.ndarray | None = None) -> np.ndarray:
    """Solve L x = rhs for the free rows with x fixed at ``fixed``.

    Parameters
    ----------
    L : (n, n) sparse, a Laplacian (symmetric or not: mean-value weights are not)
    fixed : (n,) bool, the rows whose values are given
    values : (n, k) float, the values (used at fixed rows)
    rhs : (n, k) float or None, right-hand side (zero if None)

    Returns
    -------
    (n, k) float64 with x[fixed] = values[fixed]
    """
    values = np.asarray(values, dtype=np.float64)
    x = values.copy()
    free = ~fixed
    if not free.any():
        return x
    L = sp.csr_matrix(L)
    Lff = L[free][:, free].tocsc()
    Lfb = L[free][:, fixed]
    b = -(Lfb @ values[fixed])
    if rhs is not None:
        b = b + np.asarray(rhs, dtype=np.float64)[free]
    solve = spla.factorized(Lff)
    for j in range(values.shape[1]):
        x[free, j] = solve(np.ascontiguousarray(b[:, j]))
    return x


def split_loops(V: np.ndarray, F: np.ndarray, uv: np.ndarray, wrap_u: bool | None = None
                ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The boundary loops a harmonic map fixes, and the holes it may fill.

    Per connected part: without ``wrap_u`` the loop longest in 3D is the outer
    boundary and the others are holes (a face's eyes and mouth); with
    ``wrap_u`` the loops that wind once round the u axis (a tube's two ends)
    are fixed and the others are holes.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    outer : list of (k,) int64 loops, in order
    holes : list of (k,) int64 loops
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    loops = [np.asarray(L, dtype=np.int64) for L in igl.boundary_loop_all(F) if len(L) >= 3]
    if not loops:
        return [], []
    _, lab = vertex_components(F, len(V))
    outer, holes = [], []
    by_comp: dict[int, list[np.ndarray]] = {}
    for L in loops:
        by_comp.setdefault(int(lab[L[0]]), []).append(L)
    for c in sorted(by_comp):
        ls = by_comp[c]
        if wrap_u:
            wind = []
            for L in ls:
                du = np.diff(uv[np.r_[L, L[0]], 0])
                wind.append(abs(np.round((du - np.round(du)).sum())) >= 1)
            if any(wind):
                outer += [L for L, w in zip(ls, wind) if w]
                holes += [L for L, w in zip(ls, wind) if not w]
                continue
        length = [np.linalg.norm(V[np.roll(L, -1)] - V[L], axis=1).sum() for L in ls]
        k = int(np.argmax(length))
        outer.append(ls[k])
        holes += [L for i, L in enumerate(ls) if i != k]
    return outer, holes


def _hole_fan(edges: list, c: int) -> np.ndarray:
    """Triangles (k, 3) joining each directed edge (b, a) to the vertex ``c`` (libigl's
    triangle_fan): faces (c, b, a), i.e. each hole edge reversed, consistent with the
    mesh's own faces.

    libigl fans from the first vertex of the last edge and skips the edges touching it,
    so a last edge (c, c) makes the virtual centre vertex the apex of every triangle.
    """
    E = np.asarray(list(edges) + [(c, c)], dtype=np.int64).reshape(-1, 2)
    cap = np.asarray(igl.triangle_fan(E), dtype=np.int64).reshape(-1, 3)
    if len(cap) != len(E) - 1 or not np.all(cap[:, 0] == c):   # another libigl's apex rule
        cap = np.c_[np.full(len(E) - 1, c), E[:-1]]
    return cap


def harmonic_map(V: np.ndarray, F: np.ndarray, uv: np.ndarray, wrap_u: bool | None = None,
                 source: str = "", fill_holes: bool = True, weights: str = "cotangent"
                 ) -> np.ndarray:
    """The harmonic map: boundary vertices keep ``uv``, interior ones minimise the
    cotangent spring energy of the 3D mesh (Eck et al.).

    With ``fill_holes`` only the outer boundary (see :func:`split_loops`) is
    fixed: each hole is closed for the solve by a fan of triangles to a
    virtual vertex at its centroid, so its vertices move freely with the
    interior (fixing a hole as projected keeps any fold of the projection
    there, e.g. eyelids over the eye openings). Otherwise every boundary
    vertex is fixed.

    With ``wrap_u`` u is a periodic coordinate: an edge whose ends' u differ by
    more than 1/2 crosses the seam and its energy uses the difference taken the
    short way round (u_j - u_i - k, k = round(u_j - u_i)), so no cut is needed.

    ``weights = "mean_value"`` uses Floater's mean-value weights instead of the
    cotangent ones: always positive, so with a convex outer boundary the map is
    one-to-one (Floater 2003), where cotangent weights of obtuse triangles can fold.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
        The boundary vertices keep theirs.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.
    source : str
        The mesh file, for error messages.
    fill_holes : bool
        Fix only the outer boundary; holes are filled for the solve.
    weights : {'cotangent', 'mean_value'}
        Spring weights.

    Returns
    -------
    (n, 2) float64 (u modulo 1 when it wraps)
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    uv = np.asarray(uv, dtype=np.float64)
    n = len(V)
    used = used_vertices(F, n)
    outer, holes = split_loops(V, F, uv, wrap_u)
    fixed = ~used
    if fill_holes:
        for L in outer:
            fixed[L] = True
    else:
        for L in outer + holes:
            fixed[L] = True
    ncomp, lab = vertex_components(F, n)
    has_b = np.zeros(ncomp, dtype=bool)
    has_b[lab[fixed & used]] = True
    if not has_b[np.unique(lab[used])].all():
        raise MappingError("a closed part of the mesh has no boundary to fix for the harmonic map",
                           file=source or None, place="mapping.minimize",
                           fix='use minimize = "lscm" or "none", or open the mesh')
    V2, F2, uv2, fixed2 = V, F, uv, fixed
    if fill_holes and holes:
        E, _, _ = boundary_edges(F)
        nxt = {int(a): int(b) for a, b in E}  # directed boundary edges as in their faces
        extra_v, extra_f, extra_uv = [], [], []
        for L in holes:
            c = n + len(extra_v)
            extra_v.append(V[L].mean(axis=0))
            extra_uv.append(uv[L].mean(axis=0) if not wrap_u else uv[L[0]])
            extra_f.append(_hole_fan([(nxt[int(a)], int(a)) for a in L if int(a) in nxt], c))
        V2 = np.concatenate([V, np.asarray(extra_v)])
        F2 = np.concatenate([F] + extra_f)
        uv2 = np.concatenate([uv, np.asarray(extra_uv)])
        fixed2 = np.concatenate([fixed, np.zeros(len(extra_v), dtype=bool)])
    L = cotangent_matrix(V2, F2) if weights == "cotangent" else _mean_value_laplacian(V2, F2)
    rhs = None
    if wrap_u:
        C = L.tocoo()
        off = C.row != C.col
        r, c, w = C.row[off], C.col[off], C.data[off]
        k = np.round(uv2[c, 0] - uv2[r, 0])
        rhs = np.zeros((len(V2), 2))
        np.add.at(rhs[:, 0], r, w * k)
    out = dirichlet_solve(L, fixed2, uv2, rhs)[:n]
    if wrap_u:
        out[:, 0] = np.mod(out[:, 0], 1.0)
        out[out[:, 0] >= 1.0, 0] = 0.0
    return out


def lscm_map(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Least-squares conformal map (libigl), two vertices of each connected part pinned
    where ``uv`` has them (the two extremes along the part's longest direction in ``uv``),
    so the result keeps the projection's orientation and rough placement.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray
        A first map (a projection), texture space: where the pinned vertices are.

    Returns
    -------
    (n, 2) float64, not yet fitted to the unit square
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    n = len(V)
    used = used_vertices(F, n)
    # solve on the used vertices only (a vertex in no triangle makes the system singular)
    # with two pins per part joined through edges (parts meeting at one vertex, a bowtie,
    # would otherwise turn freely about it)
    keep = np.flatnonzero(used)
    new_id = np.full(n, -1, np.int64)
    new_id[keep] = np.arange(len(keep))
    Fk = new_id[F]
    uvk = uv[keep]
    lab = _edge_components(Fk, len(keep))
    pins = []
    for c in np.unique(lab):
        ids = np.flatnonzero(lab == c)
        P = uvk[ids] - uvk[ids].mean(axis=0)
        _, _, vt = np.linalg.svd(P, full_matrices=False)
        t = P @ vt[0]
        pins += [ids[np.argmin(t)], ids[np.argmax(t)]]
    b = np.unique(np.asarray(pins, dtype=np.int64))
    bc = np.ascontiguousarray(uvk[b], dtype=np.float64)
    try:
        res, _ = igl.lscm(V[keep], Fk, b, bc)
    except RuntimeError as e:
        raise MappingError(f"the least-squares conformal map cannot be solved ({e})",
                           place="mapping.minimize",
                           fix='use minimize = "harmonic" or "none"') from None
    out = uv.astype(np.float64).copy()
    out[keep] = np.asarray(res, dtype=np.float64)
    return out


def _edge_components(F: np.ndarray, n: int) -> np.ndarray:
    """Per vertex, a label of the triangles' parts joined through shared edges.

    A vertex where parts meet takes the label of one of them; every part's label is
    carried by at least its own interior and edge vertices.
    """
    from scipy.sparse.csgraph import connected_components
    m = len(F)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    tri = np.tile(np.arange(m), 3)
    _, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.ravel()
    A = sp.coo_matrix((np.ones(len(tri)), (tri, inv)), shape=(m, inv.max() + 1)).tocsr()
    _, tlab = connected_components(A @ A.T, directed=False)
    lab = np.empty(n, np.int64)
    lab[F.ravel()] = np.repeat(tlab, 3)
    return lab
