"""Adaptive refinement of the mesh around large-scale wrinkles (Volino and Thalmann).

A coarse mesh cannot show a furrow a millimetre wide, so the triangles inside a
wrinkle's band are split until their edges are short enough (Sections 4 and 6
of the paper; the method is Volino and Thalmann's adaptive refinement, here in
its conforming longest-edge form). The allowed edge of a triangle near a
wrinkle of width w is ``refine_fraction * w`` within 2 w of the furrow, growing
as ``(l / 2w) ** refine_grading`` further out (S is nearly flat there), and
``refine_core`` times that in the triangles the furrow may cross (the crease,
where S has its kink). Per level:

1. mark the edges longer than the target of every triangle that reaches into a
   band (the smallest target of the wrinkles it reaches);
2. closure: every triangle with a marked edge gets its longest edge marked too,
   repeated until nothing changes (so each triangle is split at its longest
   edge first, which keeps its angles bounded, Rivara's rule);
3. split every marked edge at its midpoint, and each triangle by the pattern
   of its marked edges (longest edge, then the one or two others): two, three
   or four children. A shared edge is split on both sides, so no T-junction
   appears.

Each level is a handful of numpy operations over all triangles; levels repeat
until no triangle in a band is too coarse. New vertices are edge midpoints and
carry the linear interpolation of every per-vertex attribute (texture
coordinates, unwrapped across the seam of a cylindrical map; skin weights, whose
rows stay normalised; blend-shape deltas; normals). Old vertices keep their
indices and values, so anything indexed by vertex stays valid.

Then new vertices close to a furrow slide onto it inside their input
triangle (:func:`snap_to_furrows`, ``snap``), with position and attributes
re-interpolated there: the crease then runs along vertices instead of
zig-zagging between them. Last, the new vertices leave the flat input triangles
for the smooth surface that Phong tessellation puts through them
(:func:`curve_new_vertices`, ``curved``), so that a refined coarse mesh does not
shade as facets; on flat input nothing moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import scipy.sparse as sp
from numba import njit

from skinwrinkles.core.checks import check_F, check_UV, check_V
from skinwrinkles.core.errors import ResourceError
from skinwrinkles.mesh.geometry import corner_uv, wrap_du
from skinwrinkles.wrinkles.large_scale import (LargeOptions, VertexGrid, Wrinkle, control_points,
                                              vertex_metric, wrinkle_field)
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap

__all__ = ["refine_mesh", "RefineReport", "carry", "split_edges", "triangles_near_wrinkles",
           "vertex_triangles", "triangles_of", "t_junctions", "snap_to_furrows", "curve_new_vertices"]

# snapping never makes a triangle's smallest angle less than this share of the input
# mesh's smallest angle (besides halving it at most)
ANGLE_FLOOR = 0.45


@dataclass
class RefineReport:
    """What a refinement did: counts per level and the time it took.

    Attributes
    ----------
    vertices_before, triangles_before, vertices_after, triangles_after : int
        Mesh sizes before and after.
    levels : list of int
        Triangles after each level.
    snapped : int
        New vertices moved onto furrows.
    seconds : float
        Time taken, s.
    interpolation : scipy.sparse.csr_matrix or None
        P (n_after, n_before) from the input's vertices to the refined mesh's.
    """

    vertices_before: int = 0
    triangles_before: int = 0
    vertices_after: int = 0
    triangles_after: int = 0
    levels: list[int] = field(default_factory=list)   # triangles after each level
    snapped: int = 0                                  # new vertices moved onto furrows
    seconds: float = 0.0
    #: the interpolation P (n_after x n_before, scipy CSR) from the input's vertices to
    #: the refined mesh's: every carried per-vertex attribute of the refined mesh is
    #: ``P @ a`` (the first n_before rows are the identity)
    interpolation: "sp.csr_matrix | None" = None


def _edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges E (ne, 2) (sorted pairs) and FE (m, 3): the id of the edge opposite
    each corner (libigl's order: edge k joins corners k+1 and k+2)."""
    m = len(F)
    half = np.concatenate([F[:, [1, 2]], F[:, [2, 0]], F[:, [0, 1]]])   # (3m, 2) by k
    lo = np.minimum(half[:, 0], half[:, 1])
    hi = np.maximum(half[:, 0], half[:, 1])
    n = int(F.max()) + 1 if m else 1
    # one int64 key per edge: a 1D unique is much faster than unique(axis=0)
    keys, inv = np.unique(lo * n + hi, return_inverse=True)
    E = np.stack([keys // n, keys % n], axis=1)
    FE = inv.reshape(3, m).T
    return E, FE


def _lengths(V: np.ndarray, E: np.ndarray) -> np.ndarray:
    return np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)


def _interpolate(a: np.ndarray, E: np.ndarray) -> np.ndarray:
    return 0.5 * (a[E[:, 0]] + a[E[:, 1]])


def _seam_ids(V: np.ndarray) -> np.ndarray | None:
    """One id per surface point: vertices at exactly one position (the copies of a mesh
    split at its UV seams) share it; None when every vertex is alone."""
    _, inv = np.unique(V, axis=0, return_inverse=True)
    inv = inv.reshape(-1).astype(np.int64)
    return None if inv.max(initial=-1) + 1 == len(V) else inv


def _mark_twins(marked: np.ndarray, E: np.ndarray, FE: np.ndarray, elen: np.ndarray,
                weld: np.ndarray) -> np.ndarray:
    """Marked edges closed over seams: an edge is split on one side of a UV seam only if
    its twin (the same two surface points) is split on the other, so no T-junction opens."""
    w = np.sort(weld[E], axis=1)
    _, key = np.unique(w[:, 0] * (int(weld.max()) + 1) + w[:, 1], return_inverse=True)
    key = key.reshape(-1)
    while True:
        any_k = np.zeros(int(key.max()) + 1 if len(key) else 0, bool)
        np.logical_or.at(any_k, key, marked)
        twins = any_k[key]
        if (twins == marked).all():
            return marked
        marked = _close(twins, FE, elen)


def _weld_mean(V: np.ndarray, weld: np.ndarray) -> np.ndarray:
    """Positions made equal within each group of ``weld`` (their mean)."""
    k = int(weld.max()) + 1
    cnt = np.bincount(weld, minlength=k).astype(np.float64)
    mean = np.stack([np.bincount(weld, V[:, d], minlength=k) for d in range(V.shape[1])], 1)
    return (mean / cnt[:, None])[weld]


def split_edges(F: np.ndarray, FE: np.ndarray, marked: np.ndarray, lengths: np.ndarray,
                n_vertices: int, return_parent: bool = False):
    """Split the marked edges at their midpoints and the triangles that hold them.

    ``marked`` must be closed: every triangle with a marked edge has its longest
    edge marked (:func:`_close`). Midpoint vertices are numbered from
    ``n_vertices`` in the order of the marked edges' ids.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    FE : (m, 3) int ndarray
        The edge opposite each corner.
    marked : (e,) bool ndarray
        The edges to split.
    lengths : (e,) float ndarray
        Edge lengths, mm.
    n_vertices : int
        The mesh's vertex count (the first midpoint's id).
    return_parent : bool
        Also return each new triangle's input triangle.

    Returns
    -------
    F2 : (m2, 3) int64 ndarray
        The new triangles (unsplit ones first, in their order).
    mid_edges : (k,) int64 ndarray
        Ids of the split edges (the new vertex ``n_vertices + j`` is the
        midpoint of edge ``mid_edges[j]``).
    parent : (m2,) int64 ndarray
        The input triangle each new one lies in (with ``return_parent``).
    """
    mid_edges = np.flatnonzero(marked)
    mid = np.full(len(marked), -1, np.int64)
    mid[mid_edges] = n_vertices + np.arange(len(mid_edges))
    L = np.argmax(lengths[FE], axis=1)                     # local index of the longest edge
    split = marked[FE].any(axis=1)
    keep = F[~split]
    s = np.flatnonzero(split)
    Ls = L[s]
    # rotate so the longest edge is opposite corner a: (a, b, c) with bc longest
    a = F[s, Ls]
    b = F[s, (Ls + 1) % 3]
    c = F[s, (Ls + 2) % 3]
    e0 = FE[s, Ls]                    # bc
    e1 = FE[s, (Ls + 1) % 3]          # ca
    e2 = FE[s, (Ls + 2) % 3]          # ab
    m0, m1, m2 = mid[e0], mid[e1], mid[e2]
    has1, has2 = m1 >= 0, m2 >= 0
    out = [keep]
    par = [np.flatnonzero(~split)]
    # the half (a, b, m0): whole, or split at m2 on ab
    h = ~has2
    out.append(np.stack([a[h], b[h], m0[h]], axis=1))
    par.append(s[h])
    h = has2
    out.append(np.stack([a[h], m2[h], m0[h]], axis=1))
    out.append(np.stack([m2[h], b[h], m0[h]], axis=1))
    par += [s[h], s[h]]
    # the half (a, m0, c): whole, or split at m1 on ca
    h = ~has1
    out.append(np.stack([a[h], m0[h], c[h]], axis=1))
    par.append(s[h])
    h = has1
    out.append(np.stack([a[h], m0[h], m1[h]], axis=1))
    out.append(np.stack([m1[h], m0[h], c[h]], axis=1))
    par += [s[h], s[h]]
    F2 = np.concatenate(out).astype(np.int64)
    if return_parent:
        return F2, mid_edges, np.concatenate(par).astype(np.int64)
    return F2, mid_edges


def _close(marked: np.ndarray, FE: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Mark the longest edge of every triangle with a marked edge, until stable."""
    L = np.argmax(lengths[FE], axis=1)
    longest = FE[np.arange(len(FE)), L]
    marked = marked.copy()
    while True:
        need = marked[FE].any(axis=1) & ~marked[longest]
        if not need.any():
            return marked
        marked[longest[need]] = True


def vertex_triangles(F: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """The vertex -> triangle incidence in CSR form: the triangles at vertex i are
    ``tri[start[i]:start[i + 1]]`` (ascending).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    n_vertices : int
        The vertex count.

    Returns
    -------
    start : (n + 1,) int64 ndarray
    tri : (3m,) int64 ndarray
    """
    flat = np.asarray(F, dtype=np.int64).ravel()
    order = np.argsort(flat, kind="stable")          # stable: triangles ascending per vertex
    start = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(np.bincount(flat, minlength=n_vertices), out=start[1:])
    return start, np.ascontiguousarray(order // 3, dtype=np.int64)


def triangles_of(ids: np.ndarray, incidence: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The triangles (ascending, unique) with a corner in ``ids``: the same as
    ``np.flatnonzero(mask[F].any(axis=1))`` for the mask of ``ids``, in time
    proportional to their triangles.

    Parameters
    ----------
    ids : (k,) int ndarray
        Vertex ids.
    incidence : (start, tri)
        :func:`vertex_triangles`.

    Returns
    -------
    (j,) int64 ndarray
    """
    start, tri = incidence
    ids = np.ascontiguousarray(ids, dtype=np.int64)
    if len(ids) == 0:
        return np.zeros(0, np.int64)
    return np.sort(_incident(start, tri, ids, len(tri) // 3))


@njit(cache=True)
def _incident(start, tri, ids, m):
    """The distinct triangles at vertices ``ids`` (unsorted)."""
    total = 0
    for v in ids:
        total += start[v + 1] - start[v]
    out = np.empty(total, np.int64)
    seen = np.zeros(m, np.bool_) if total > m // 8 else np.zeros(0, np.bool_)
    p = 0
    if seen.shape[0]:
        for v in ids:
            for q in range(start[v], start[v + 1]):
                t = tri[q]
                if not seen[t]:
                    seen[t] = True
                    out[p] = t
                    p += 1
        return out[:p]
    for v in ids:                 # few triangles: dedupe after a sort, no (m,) array
        for q in range(start[v], start[v + 1]):
            out[p] = tri[q]
            p += 1
    out.sort()
    keep = np.ones(total, np.bool_)
    for q in range(1, total):
        keep[q] = out[q] != out[q - 1]
    return out[keep]


def triangles_near_wrinkles(V: np.ndarray, F: np.ndarray, UV: np.ndarray,
                            wrinkles: list[Wrinkle], options: LargeOptions,
                            wrap_u: bool | None = None,
                            lengths: np.ndarray | None = None) -> np.ndarray:
    """The target edge length (m,) mm of each triangle: the smallest
    ``refine_fraction * w`` of the wrinkles whose band it may reach, inf elsewhere;
    beyond 2 w from the furrow it grows as ``(l / 2w) ** refine_grading``.

    A triangle may reach a band when a corner lies within ``band * w`` plus the
    triangle's longest edge of the furrow (the distance changes by at most the
    edge length across the triangle), and within the taper past the ends.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrinkles : list of Wrinkle
        The wrinkles.
    options : LargeOptions
        ``band``, ``refine_fraction``, ``refine_grading``, ``refine_core``.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.
    lengths : (m, 3) float ndarray, optional
        The triangles' edge lengths, mm (computed when None).

    Returns
    -------
    (m,) float64 ndarray
        Target edge length per triangle, mm (inf away from every band).
    """
    ts = as_texture_space(UV, wrap_u)
    m = len(F)
    target = np.full(m, np.inf)
    if not wrinkles:
        return target
    if lengths is None:
        E, FE = _edges(F)
        lengths = _lengths(V, E)[FE]
    hmax_t = lengths.max(axis=1)
    hmax = float(hmax_t.max())
    G = vertex_metric(V, F, ts)
    # each wrinkle's vertices from a grid over texture space and its triangles from the
    # vertex -> triangle incidence: time per wrinkle in proportion to its band, not to
    # the mesh (the same sets, in the same order, as scanning every vertex and triangle)
    grid = VertexGrid(ts, G)
    incidence = vertex_triangles(F, len(V))
    # the longest edge of any triangle at each vertex: a triangle can be near a band
    # only through a corner v closer than band * w + hv[v] (its nearest corner), so
    # only the triangles of those corners need looking at (the others are not near;
    # ``d - hv < limit`` rounds no higher than ``dmin``'s ``d - hmax_t``, so none is missed)
    hv = np.zeros(len(V))
    for k in range(3):
        np.maximum.at(hv, F[:, k], hmax_t)
    dist = np.full(len(V), np.inf)
    past = np.full(len(V), np.inf)
    in_reach = np.zeros(len(V), bool)
    done = np.zeros(len(V), bool)
    for wr in wrinkles:
        limit = options.band * wr.width
        reach = limit + hmax
        # every vertex within reach of the furrow (the scan's set), and a lower bound on
        # its distance; the furrow's distance is computed only where it can matter:
        # at the vertices that may be a triangle's nearest corner (bound - hv < limit),
        # then at the other corners of those vertices' triangles
        cand, bound = grid.candidates(control_points(wr, ts.wrap_u), reach, return_bound=True)
        if len(cand) == 0:
            continue
        f = wrinkle_field(ts, G, wr, options.band, reach=reach,
                          ids=cand[bound - hv[cand] < limit])
        dist[f.ids] = f.distance
        past[f.ids] = f.past_end
        # only the triangles with a corner within reach can be near this wrinkle, and of
        # those only the ones at a corner within band * w + its triangles' longest edge
        # (dmin and pmin below still take every corner within reach)
        tri = triangles_of(f.ids[f.distance - hv[f.ids] < limit], incidence)   # as dmin rounds
        Ft = F[tri]
        in_reach[cand] = True
        done[cand[bound - hv[cand] < limit]] = True
        corners = np.unique(Ft)
        rest = corners[in_reach[corners] & ~done[corners]]
        in_reach[cand] = False
        done[cand] = False
        f2 = wrinkle_field(ts, G, wr, options.band, reach=reach, ids=rest)
        dist[f2.ids] = f2.distance
        past[f2.ids] = f2.past_end
        dmin = dist[Ft].min(axis=1) - hmax_t[tri]
        pmin = past[Ft].min(axis=1) - hmax_t[tri]
        dist[f.ids] = np.inf
        past[f.ids] = np.inf
        dist[f2.ids] = np.inf
        past[f2.ids] = np.inf
        taper = wr.taper_mm
        near = (dmin < limit) & (pmin < max(taper, 0.0) + (0.0 if taper > 0 else 1e-9))
        # S bends most within 2 w of the furrow; further out it is nearly flat, so
        # the allowed edge grows with the distance (grading 0: uniform)
        grow = np.maximum(1.0, np.maximum(dmin[near], 0.0) / (2.0 * wr.width))
        h = options.refine_fraction * wr.width * grow ** options.refine_grading
        # the crease itself (|l| has a kink at 0) wants the finest edges, and new
        # vertices there to snap onto it: triangles the furrow may cross get core * h
        h = np.where(dmin[near] <= 0.0, options.refine_core * h, h)
        idx = tri[near]
        target[idx] = np.minimum(target[idx], h)
    return target


def refine_mesh(V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrinkles: list[Wrinkle],
                options: LargeOptions | None = None,
                attributes: dict[str, np.ndarray] | None = None, wrap_u: bool | None = None,
                max_levels: int = 40, report: RefineReport | None = None,
                return_interpolation: bool = False) -> tuple:
    """Refine the triangles inside the wrinkles' bands until their edges are short enough.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrinkles : list of Wrinkle
        The wrinkles whose bands are refined.
    options : LargeOptions, optional
        ``band``, ``refine_fraction``, ``max_triangles``, ...;
        ``options.refine = False`` returns the mesh unchanged.
    attributes : dict of name -> (n, ...) arrays, optional
        Per-vertex data to carry (skin weights (n, k), blend-shape deltas (n, 3),
        normals, ...): new vertices get the mean of their edge's two ends.
    wrap_u : bool, optional
        u is periodic: new texture coordinates are taken the shorter way round
        (default False, or the TextureSpace's).
    max_levels : int
        At most this many levels of splitting.
    report : RefineReport, optional
        Filled with counts per level, the time taken and the interpolation
        matrix ``report.interpolation``.
    return_interpolation : bool
        Also return that matrix, as a fifth value.

    Returns
    -------
    V2 (n2, 3), F2 (m2, 3), UV2 (n2, 2), attributes2 (dict, each (n2, ...))
        The first n rows of V2, UV2 and every attribute are the inputs' rows.
        Every attribute is ``P @ a`` (reshaped to its trailing dimensions).
    P : scipy.sparse.csr_matrix (n2, n), with ``return_interpolation``
        The interpolation from the input's vertices to the refined ones: new
        vertices are midpoints of midpoints (Rivara splits), re-interpolated
        barycentrically in their input triangle where they snapped onto a
        furrow. Carry any per-vertex data with it (fields, weights, normals):
        it is exactly what refinement does to ``attributes``.

    Raises
    ------
    ResourceError
        When the next level would make more than ``options.max_triangles`` triangles.
    """
    import time

    t0 = time.perf_counter()
    options = LargeOptions() if options is None else options
    ts0 = as_texture_space(UV, wrap_u)
    wrap_u = bool(ts0.wrap_u)
    V = check_V(V)
    F = check_F(F, len(V))
    UV = check_UV(ts0.uv, len(V))
    attrs = {k: np.asarray(a) for k, a in (attributes or {}).items()}
    for k, a in attrs.items():
        if len(a) != len(V):
            raise ValueError(f"attribute '{k}' has {len(a)} rows for {len(V)} vertices")
    rep = report if report is not None else RefineReport()
    rep.vertices_before, rep.triangles_before = len(V), len(F)
    rep.levels = []
    V0, F0, UV0 = V, F, UV
    attrs0 = dict(attrs)
    P = sp.identity(len(V0), dtype=np.float64, format="csr")
    origin = np.arange(len(F))            # the input triangle each triangle lies in
    # a body split at its UV seams (its copies at one position): split seam edges on both
    # sides alike and keep the copies at one point, so the seams never open
    weld = _seam_ids(V) if (options.refine and wrinkles) else None
    if options.refine and wrinkles:
        for _ in range(max_levels):
            E, FE = _edges(F)
            elen = _lengths(V, E)
            tl = elen[FE]
            target = triangles_near_wrinkles(V, F, ts0.with_UV(UV), wrinkles, options, lengths=tl)
            coarse = tl.max(axis=1) > target
            if not coarse.any():
                break
            marked = np.zeros(len(E), bool)
            too_long = tl > target[:, None]
            marked[FE[coarse][too_long[coarse]]] = True
            marked = _close(marked, FE, elen)
            if weld is not None:
                marked = _mark_twins(marked, E, FE, elen, weld)
            n_children = 1 + marked[FE].sum(axis=1)
            predicted = int(n_children.sum())
            if predicted > options.max_triangles:
                raise ResourceError(
                    f"refining around the wrinkles would make more than {predicted:,} "
                    f"triangles (limit large.max_triangles = {options.max_triangles:,})",
                    place="large.refine_fraction",
                    fix="raise large.refine_fraction or large.max_triangles, narrow "
                        "large.band, or set large.refine = false")
            F, mids, parent = split_edges(F, FE, marked, elen, len(V), return_parent=True)
            origin = origin[parent]
            Em = E[mids]
            if weld is not None:            # twin midpoints: one new surface point
                w = np.sort(weld[Em], axis=1)
                _, wk = np.unique(w[:, 0] * (int(weld.max()) + 1) + w[:, 1], return_inverse=True)
                weld = np.concatenate([weld, int(weld.max()) + 1 + wk.reshape(-1)])
            V = np.concatenate([V, _interpolate(V, Em)])
            d = UV[Em[:, 1]] - UV[Em[:, 0]]
            if wrap_u:
                d[:, 0] = wrap_du(d[:, 0])
            uv_new = UV[Em[:, 0]] + 0.5 * d
            if wrap_u:
                uv_new[:, 0] = np.mod(uv_new[:, 0], 1.0)
            UV = np.concatenate([UV, uv_new])
            # a midpoint's row is the mean of its edge's two rows
            P = sp.vstack([P, 0.5 * (P[Em[:, 0]] + P[Em[:, 1]])], format="csr")
            rep.levels.append(len(F))
        if options.snap and len(V) > len(V0):
            V, UV, P, rep.snapped = snap_to_furrows(
                V, F, ts0.with_UV(UV), P, origin, V0, F0, UV0, wrinkles, options)
        if options.curved > 0.0 and len(V) > len(V0):
            V = curve_new_vertices(V, F, ts0.with_UV(UV), origin, V0, F0, UV0, options.curved)
        if weld is not None and len(V) > len(V0):   # snapping and curving work per side
            V = _weld_mean(V, weld)
    P.sum_duplicates()
    P.eliminate_zeros()
    attrs = {k: carry(P, a) for k, a in attrs0.items()}
    rep.interpolation = P
    rep.vertices_after, rep.triangles_after = len(V), len(F)
    rep.seconds = time.perf_counter() - t0
    if return_interpolation:
        return V, F, UV, attrs, P
    return V, F, UV, attrs


def carry(P, a: np.ndarray) -> np.ndarray:
    """``P @ a`` for a per-vertex array ``a`` of any trailing shape, in ``a``'s dtype.

    Parameters
    ----------
    P : (n2, n) scipy.sparse matrix
        The interpolation (:func:`refine_mesh`).
    a : (n, ...) ndarray
        A per-vertex array.

    Returns
    -------
    (n2, ...) ndarray
        ``P @ a``, in ``a``'s dtype.
    """
    a = np.asarray(a)
    flat = np.asarray(a, dtype=np.float64).reshape(len(a), -1)
    out = np.asarray(P @ flat).reshape((P.shape[0],) + a.shape[1:])
    return out.astype(a.dtype, copy=False)


def _corner_uv(ts: TextureSpace, F: np.ndarray) -> np.ndarray:
    """(m, 3, 2) corner texture coordinates, u unwrapped by the one seam rule."""
    return corner_uv(ts.uv, F, ts.wrap_u)


def _barycentric(C: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (k, 3) of points P (k, 2) in triangles C (k, 3, 2)."""
    e1 = C[:, 1] - C[:, 0]
    e2 = C[:, 2] - C[:, 0]
    d = P - C[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    det = np.where(np.abs(det) > 1e-300, det, 1e-300)
    b1 = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / det
    b2 = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / det
    return np.stack([1.0 - b1 - b2, b1, b2], axis=1)


def _signed_uv_areas(ts: TextureSpace, F: np.ndarray) -> np.ndarray:
    C = _corner_uv(ts, F)
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _min_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The smallest corner angle (m,) of each triangle, radians."""
    P = V[F]
    out = np.full(len(F), np.pi)
    for k in range(3):
        a = P[:, (k + 1) % 3] - P[:, k]
        b = P[:, (k + 2) % 3] - P[:, k]
        c = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        out = np.minimum(out, np.arccos(np.clip(c, -1.0, 1.0)))
    return out


def _bary_in(P: np.ndarray, tris: np.ndarray, F0: np.ndarray,
             ts0: TextureSpace) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric coordinates of texture points P (k, 2) in input triangles ``tris``."""
    Ct = _corner_uv(ts0, F0[tris])
    p = np.array(P, dtype=np.float64)
    if ts0.wrap_u:
        p[:, 0] = Ct[:, 0, 0] + wrap_du(p[:, 0] - Ct[:, 0, 0])
    return _barycentric(Ct, p), F0[tris]


def _position(P, tris, V0, F0, ts0):
    bc, corners = _bary_in(P, tris, F0, ts0)
    return np.einsum("kc,kcj->kj", bc, V0[corners])


def snap_to_furrows(V, F, UV, P, origin, V0, F0, UV0, wrinkles, options, wrap_u=None):
    """Move new vertices lying close to a furrow onto it, within their input triangle.

    The furrow of S(l) is a crease (|l| has a kink at 0): a mesh whose vertices
    straddle it shows it blunted and jagged. Each new vertex (index >= len(V0))
    inside one input triangle and within ``options.snap`` times its mean edge
    length of a furrow (beside the curve, not past its ends) slides in texture
    space onto the curve; its position and every attribute are re-interpolated
    in the input triangle, so they stay exact for linear data and the surface
    keeps its shape. Moves that would fold a triangle in texture space, or
    make its smallest angle less than half of what it was before any snapping
    or less than ``ANGLE_FLOOR`` of the input mesh's smallest angle, are undone
    (the limits hold against the unsnapped mesh, so the moves for several
    wrinkles cannot compound). ``P`` is the interpolation
    (n, n0) so far; a moved vertex's row becomes its barycentric coordinates in
    its input triangle. Returns V, UV, the new P and the number of vertices moved.

    Parameters
    ----------
    V : (n, 3) float ndarray
        The refined mesh's vertices, mm.
    F : (m, 3) int ndarray
        Its triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Its texture coordinates, texture space (a TextureSpace brings its ``wrap_u``).
    P : (n, n0) scipy.sparse.csr_matrix
        The interpolation so far.
    origin : (m,) int ndarray
        The input triangle each triangle lies in.
    V0, F0, UV0 : ndarray
        The input mesh (mm, triangles, texture space).
    wrinkles : list of Wrinkle
        The wrinkles.
    options : LargeOptions
        ``snap`` and ``band``.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    V : (n, 3) float64 ndarray
        mm.
    UV : (n, 2) float64 ndarray
        Texture space.
    P : (n, n0) scipy.sparse.csr_matrix
        The new interpolation.
    moved : int
        Vertices moved.
    """
    from skinwrinkles.wrinkles.large_scale import control_points, nearest_on_curve, vertex_metric, wrinkle_field
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    ts0 = as_texture_space(UV0, wrap_u)
    n0, n = len(V0), len(V)
    # the input triangle of each new vertex, when all its triangles agree
    tri_of = np.full(n, -1)
    lo = np.full(n, np.iinfo(np.int64).max)
    hi = np.full(n, -1)
    for k in range(3):
        np.minimum.at(lo, F[:, k], origin)
        np.maximum.at(hi, F[:, k], origin)
    inside = (lo == hi) & (np.arange(n) >= n0)
    tri_of[inside] = lo[inside]
    # mean length of the edges at each vertex (mm)
    el = np.linalg.norm(V[F] - V[F[:, [1, 2, 0]]], axis=2)       # edge k: corner k -> k+1
    esum = np.zeros(n)
    ecnt = np.zeros(n)
    for k in range(3):
        for c in (k, (k + 1) % 3):
            np.add.at(esum, F[:, c], el[:, k])
            np.add.at(ecnt, F[:, c], 1.0)
    h = esum / np.maximum(ecnt, 1.0)
    G = vertex_metric(V, F, UV, wrap_u)   # (UV, wrap_u) unpacked above
    # angle limits against the mesh before any snapping (the triangles never change here)
    ang_limit = np.maximum(0.5 * _min_angles(V, F), ANGLE_FLOOR * _min_angles(V0, F0).min())
    UV = UV.copy()
    ts = ts0.with_UV(UV)            # shares UV: sees every move below
    V = V.copy()
    locked = ~inside
    moved_any = np.zeros(n, bool)
    # candidates from a grid, triangles from the incidence: time per wrinkle in
    # proportion to its band. The grid bins the uv before any move; a moved vertex is
    # locked, and a locked vertex is never selected, so where it is binned changes nothing
    grid = VertexGrid(ts, G)
    incidence = vertex_triangles(F, n)
    touched = np.zeros(n, bool)
    undo = np.zeros(n, bool)
    for wr in wrinkles:
        f = wrinkle_field(ts, G, wr, options.band, reach=options.band * wr.width, grid=grid)
        sel = (~locked[f.ids]) & (f.past_end <= 0.0) & (f.distance < options.snap * h[f.ids])
        ids = f.ids[sel]
        if len(ids) == 0:
            continue
        C = control_points(wr, wrap_u)
        _, delta = nearest_on_curve(UV[ids], G[ids], C, wrap_u)
        target = UV[ids] - delta
        # stay inside the input triangle (a little margin off its edges)
        Ct = _corner_uv(ts0, F0[tri_of[ids]])
        tu = target.copy()
        if wrap_u:
            tu[:, 0] = Ct[:, 0, 0] + wrap_du(tu[:, 0] - Ct[:, 0, 0])
        bc = _barycentric(Ct, tu)
        ok = (bc > 1e-6).all(axis=1)
        ids, target = ids[ok], target[ok]
        if wrap_u:
            target[:, 0] = np.mod(target[:, 0], 1.0)
        # the triangles these moves can change, and their state before
        tri0 = triangles_of(ids, incidence)
        before = _signed_uv_areas(ts, F[tri0])
        old = UV[ids].copy()
        oldV = V[ids].copy()
        UV[ids] = target
        V[ids] = _position(UV[ids], tri_of[ids], V0, F0, ts0)
        while len(ids):   # each pass undoes at least one move, so this ends
            touched[ids] = True
            sel = touched[F[tri0]].any(axis=1)
            touched[ids] = False
            tri = tri0[sel]
            after = _signed_uv_areas(ts, F[tri])
            # no fold, and no triangle much thinner than it was
            bad = tri[(np.sign(after) != np.sign(before[sel])) |
                      (_min_angles(V, F[tri]) < ang_limit[tri])]
            if len(bad) == 0:
                break
            undo[F[bad].ravel()] = True
            back = undo[ids]
            undo[F[bad].ravel()] = False
            UV[ids[back]] = old[back]
            V[ids[back]] = oldV[back]
            ids, old, oldV = ids[~back], old[~back], oldV[~back]
        locked[ids] = True
        moved_any[ids] = True
    mv = np.flatnonzero(moved_any)
    if len(mv):
        bc, corners = _bary_in(UV[mv], tri_of[mv], F0, ts0)
        keep = np.ones(n)
        keep[mv] = 0.0
        rows = np.repeat(mv, 3)
        S = sp.csr_matrix((bc.ravel(), (rows, corners.ravel())), shape=P.shape)
        P = (sp.diags(keep) @ P + S).tocsr()
    return V, UV, P, int(len(mv))


def curve_new_vertices(V: np.ndarray, F: np.ndarray, UV: np.ndarray, origin: np.ndarray,
                       V0: np.ndarray, F0: np.ndarray, UV0: np.ndarray, alpha: float = 0.75,
                       wrap_u: bool | None = None) -> np.ndarray:
    """Move new vertices onto the Phong-tessellation surface of their input triangle.

    A new vertex at barycentric coordinates b in input triangle (x1, x2, x3) with
    vertex normals n_i goes to ``(1 - alpha) p + alpha sum_i b_i pi_i(p)``, where
    p = sum_i b_i x_i and pi_i projects onto the tangent plane at x_i (Boubekeur
    and Alexa, 2008). A vertex on an input edge gets the same point from both
    triangles (the opposite corner's b is 0), so the surface stays conforming;
    where the input is flat (all n_i equal) nothing moves, so linear data stays
    exact. Returns the new V (the first len(V0) rows unchanged).

    Parameters
    ----------
    V : (n, 3) float ndarray
        The refined mesh's vertices, mm.
    F : (m, 3) int ndarray
        Its triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Its texture coordinates, texture space (a TextureSpace brings its ``wrap_u``).
    origin : (m,) int ndarray
        The input triangle each triangle lies in.
    V0, F0, UV0 : ndarray
        The input mesh (mm, triangles, texture space).
    alpha : float
        How much of the Phong surface, in [0, 1].
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    (n, 3) float64 ndarray
        The moved vertices, mm.
    """
    from skinwrinkles.wrinkles.large_scale import vertex_normals
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    ts0 = as_texture_space(UV0, wrap_u)
    n0, n = len(V0), len(V)
    if n == n0:
        return V
    # any input triangle the vertex lies in (a vertex on an input edge has two: either will do)
    tri = np.full(n, -1)
    for k in range(3):
        tri[F[:, k]] = origin
    new = np.arange(n0, n)
    bc, corners = _bary_in(UV[new], tri[new], F0, ts0)
    bc = np.clip(bc, 0.0, 1.0)
    bc /= bc.sum(axis=1, keepdims=True)
    N0 = vertex_normals(V0, F0)
    X, Nc = V0[corners], N0[corners]                      # (k, 3, 3)
    p = np.einsum("kc,kcj->kj", bc, X)
    proj = p[:, None, :] - np.einsum("kcj,kcj->kc", p[:, None, :] - X, Nc)[..., None] * Nc
    q = (1.0 - alpha) * p + alpha * np.einsum("kc,kcj->kj", bc, proj)
    out = np.array(V, dtype=np.float64, copy=True)
    out[new] = V[new] + (q - p)       # keep any offset of V from p (there is none today)
    return out


def t_junctions(V: np.ndarray, F: np.ndarray, tol: float = 1e-9) -> int:
    """The number of vertices lying inside an edge they are not an end of (T-junctions).

    Checks, for each boundary-or-interior edge, whether a vertex of the mesh sits
    on its open segment; only edges used by a single triangle can hide one in a
    conforming split, so those are the ones tested. For tests and reports.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    tol : float
        Relative distance off the edge that still counts as on it.

    Returns
    -------
    int
    """
    E, FE = _edges(F)
    count = np.bincount(FE.ravel(), minlength=len(E))
    single = E[count == 1]
    if len(single) == 0:
        return 0
    from scipy.spatial import cKDTree
    used = np.unique(F)
    tree = cKDTree(V[used])
    p, q = V[single[:, 0]], V[single[:, 1]]
    mid = 0.5 * (p + q)
    half = 0.5 * np.linalg.norm(q - p, axis=1)
    found = 0
    for j, cand in enumerate(tree.query_ball_point(mid, half * (1 + 1e-9))):
        for c in cand:
            v = used[c]
            if v in single[j]:
                continue
            x = V[v]
            seg = q[j] - p[j]
            tt = np.dot(x - p[j], seg) / np.dot(seg, seg)
            if 0 < tt < 1 and np.linalg.norm(p[j] + tt * seg - x) <= tol * max(half[j], 1e-300):
                found += 1
    return found
