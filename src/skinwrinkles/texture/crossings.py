"""Which boundary edges of a texture-space map cross each other, in O(n log n).

A uniform grid over the edges' bounding boxes: each edge is entered in the
cells its box covers, and only edges that share a cell are tested. Two
segments that properly cross have overlapping boxes, so they share a cell;
a pair that shares several cells is tested once, in the cell of the lower-left
corner of the boxes' overlap. The cell size follows the edges' median extent
(and the density of the whole set), so a mesh of n boundary edges costs
O(n log n) (the sort) plus the pairs of edges that really lie close together.

With a periodic u (``wrap_u``) each edge is also tested against the other edges
shifted by -1 and +1 in u, exactly as the all-pairs test does, with the same
arithmetic (so the answers are the same bit for bit).
"""

from __future__ import annotations

import numpy as np

__all__ = ["crossing_edges", "boundary_crossing_faces"]

# pairs of candidate edges tested at once (bounds the temporaries: ~200 bytes a pair)
_CHUNK = 1 << 20
# at most this many grid entries per edge on average (long edges make the cells coarser)
_ENTRIES = 16


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of (a, b, c), for (k, 2) arrays."""
    return ((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
            - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))


def _cross(P1: np.ndarray, Q1: np.ndarray, P2: np.ndarray, Q2: np.ndarray) -> np.ndarray:
    """Segments P1-Q1 and P2-Q2 properly cross (the all-pairs test's arithmetic)."""
    d1 = _orient(P2, Q2, P1)
    d2 = _orient(P2, Q2, Q1)
    d3 = _orient(P1, Q1, P2)
    d4 = _orient(P1, Q1, Q2)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def crossing_edges(p: np.ndarray, q: np.ndarray, E: np.ndarray,
                   wrap_u: bool = False) -> np.ndarray:
    """Which of the segments ``p[i]-q[i]`` properly cross another one.

    Segments that share an end (the same vertex index in ``E``) are not tested
    against each other.

    Parameters
    ----------
    p, q : (n, 2) float ndarray
        The segments' ends, texture space.
    E : (n, 2) int ndarray
        The vertex indices of the ends (segments sharing one do not count).
    wrap_u : bool
        u is periodic: also test against the segments shifted by -1 and +1 in u.

    Returns
    -------
    (n,) bool ndarray
        Segment i crosses at least one other segment.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    E = np.asarray(E, dtype=np.int64)
    n = len(p)
    hit = np.zeros(n, dtype=bool)
    if n < 2:
        return hit
    shifts = (0.0, -1.0, 1.0) if wrap_u else (0.0,)
    # the items: every segment at every shift (shift 0 first)
    offs = [np.array([s, 0.0]) for s in shifts]
    P = np.concatenate([p + o for o in offs])
    Q = np.concatenate([q + o for o in offs])
    edge = np.tile(np.arange(n, dtype=np.int64), len(shifts))
    shift = np.repeat(np.arange(len(shifts), dtype=np.int64), n)
    lo = np.minimum(P, Q)
    hi = np.maximum(P, Q)
    m = len(P)
    org = lo.min(axis=0)
    span = hi.max(axis=0) - org
    ext = (hi - lo).max(axis=1)
    area = float(span[0] * span[1])
    dense = np.sqrt(area / m) if area > 0 else float(span.max()) / m
    h = max(float(np.median(ext)), dense, 1e-300)
    if not np.isfinite(h) or h <= 0:
        return hit
    while True:   # coarser cells while long edges would fill too many (bounded entries)
        i0 = np.floor((lo - org) / h).astype(np.int64)
        i1 = np.floor((hi - org) / h).astype(np.int64)
        nx_cells = i1[:, 0] - i0[:, 0] + 1
        ny_cells = i1[:, 1] - i0[:, 1] + 1
        count = nx_cells * ny_cells
        if int(count.sum()) <= _ENTRIES * m:
            break
        h *= 2.0
    ny = int(i1[:, 1].max()) + 1
    # (item, cell) entries, each item in every cell its box covers
    item = np.repeat(np.arange(m, dtype=np.int64), count)
    start = np.cumsum(count) - count
    k = np.arange(len(item), dtype=np.int64) - np.repeat(start, count)
    cx = i0[item, 0] + k // ny_cells[item]
    cy = i0[item, 1] + k % ny_cells[item]
    key = cx * ny + cy
    order = np.argsort(key, kind="stable")
    key = key[order]
    item = item[order]
    del k, cx, cy, order, start
    # the end of each entry's cell run
    new = np.r_[True, key[1:] != key[:-1]]
    run_start = np.flatnonzero(new)
    run_end = np.r_[run_start[1:], len(key)]
    gend = np.repeat(run_end, run_end - run_start)
    pos = np.arange(len(key), dtype=np.int64)
    pos = pos[gend - pos > 1]
    d = 1
    while len(pos):
        a = item[pos]
        b = item[pos + d]
        cell = key[pos]
        keep = (shift[a] == 0) | (shift[b] == 0)
        a, b, cell = a[keep], b[keep], cell[keep]
        # boxes overlap, tested once: in the cell of the overlap's lower-left corner
        olo = np.maximum(lo[a], lo[b])
        ok = ((olo[:, 0] <= np.minimum(hi[a, 0], hi[b, 0]))
              & (olo[:, 1] <= np.minimum(hi[a, 1], hi[b, 1])))
        ref = np.floor((olo - org) / h).astype(np.int64)
        ok &= (ref[:, 0] * ny + ref[:, 1]) == cell
        a, b = a[ok], b[ok]
        ea, eb = edge[a], edge[b]
        ok = ~((E[ea, 0] == E[eb, 0]) | (E[ea, 0] == E[eb, 1])
               | (E[ea, 1] == E[eb, 0]) | (E[ea, 1] == E[eb, 1]))
        a, b = a[ok], b[ok]
        for c0 in range(0, len(a), _CHUNK):
            _test_pairs(a[c0:c0 + _CHUNK], b[c0:c0 + _CHUNK], edge, shift, p, q, offs, hit)
        d += 1
        pos = pos[gend[pos] - pos > d]
    return hit


def _test_pairs(a, b, edge, shift, p, q, offs, hit) -> None:
    """Test candidate item pairs (one of each at shift 0) both ways, as the all-pairs
    test does: edge i unshifted against edge j shifted by s, and j against i by -s."""
    sw = shift[a] != 0                       # put the unshifted item first
    a, b = np.where(sw, b, a), np.where(sw, a, b)
    i, j, s = edge[a], edge[b], shift[b]
    # the index of the opposite shift: 0 -> 0, 1 (-1) -> 2 (+1), 2 -> 1
    neg = np.array([0, 2, 1][:len(offs)], dtype=np.int64)
    O = np.stack(offs)
    Oj = O[s]
    Oi = O[neg[s]]
    ci = _cross(p[i], q[i], p[j] + Oj, q[j] + Oj)
    cj = _cross(p[j], q[j], p[i] + Oi, q[i] + Oi)
    hit[i[ci]] = True
    hit[j[cj]] = True


def boundary_crossing_faces(C: np.ndarray, face: np.ndarray, corner: np.ndarray,
                            E: np.ndarray, wrap_u: bool = False) -> np.ndarray:
    """The faces owning a boundary edge that properly crosses another boundary edge.

    Parameters
    ----------
    C : (m, 3, 2) float ndarray
        Each triangle's corners in texture space.
    face, corner : (b,) int ndarray
        Each boundary edge's triangle and the corner it starts at (it ends at the next).
    E : (b, 2) int ndarray
        Each boundary edge's vertex indices.
    wrap_u : bool
        u is periodic.

    Returns
    -------
    (k,) int64 ndarray
        The sorted unique face ids.
    """
    face = np.asarray(face, dtype=np.int64)
    corner = np.asarray(corner, dtype=np.int64)
    if len(face) < 2:
        return np.zeros(0, dtype=np.int64)
    p = C[face, corner]
    q = C[face, (corner + 1) % 3]
    hit = crossing_edges(p, q, E, wrap_u)
    return np.unique(face[hit])
