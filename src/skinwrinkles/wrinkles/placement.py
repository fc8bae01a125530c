"""Placing large-scale wrinkles: Bezier curves fitted to points, plane cuts, finger joints.

Helpers that turn landmarks into :class:`~skinwrinkles.wrinkles.large_scale.Wrinkle`
curves in texture space (the paper places them by hand, Figure 7).

:func:`joint_cluster` makes what a real finger joint shows instead of parallel
rings: 3 to 7 curved furrows across the joint axis, of different lengths (the
longest in the middle), depths and widths, slightly tilted and bowed, each with
its own end tapers, all from one seed. It works in a chart of the surface around
the joint, (distance along the axis, distance across it) in mm, built from plane
cuts perpendicular to the axis, so a furrow is drawn in millimetres on the skin
and then fitted as a cubic Bezier curve in texture space.
"""

from __future__ import annotations

import zlib

import numpy as np

from skinwrinkles.mesh.geometry import wrap_du
from skinwrinkles.texture.uv import as_texture_space, uv_and_wrap
from skinwrinkles.wrinkles.large_scale import Wrinkle

__all__ = ["fit_bezier", "plane_cut_wrinkle", "finger_joint_wrinkles", "joint_cluster",
           "finger_joint_clusters", "CLUSTER_LAYOUT"]


def fit_bezier(points: np.ndarray, s: np.ndarray | None = None) -> np.ndarray:
    """Least-squares cubic Bezier (4, 2) through ordered points (k, 2), k >= 4, with
    chord-length parameters (or ``s`` in [0, 1]); the end points are kept exactly.

    Parameters
    ----------
    points : (k, 2) float ndarray
        Ordered points, texture space, k >= 4.
    s : (k,) float ndarray, optional
        Their parameters in [0, 1] (default: by chord length).

    Returns
    -------
    (4, 2) float64 ndarray
        Control points.
    """
    P = np.asarray(points, dtype=np.float64)
    if s is None:
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        s = s / max(s[-1], 1e-300)
    s = np.asarray(s, dtype=np.float64)
    b = np.stack([(1 - s) ** 3, 3 * (1 - s) ** 2 * s, 3 * (1 - s) * s * s, s ** 3], axis=1)
    # unknowns: the two inner control points; the ends are the first and last points
    rhs = P - np.outer(b[:, 0], P[0]) - np.outer(b[:, 3], P[-1])
    inner, *_ = np.linalg.lstsq(b[:, 1:3], rhs, rcond=None)
    return np.vstack([P[0], inner, P[-1]])


def _edges(F):
    """Unique edges (e, 2) and each triangle's three edge ids (m, 3)."""
    half = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E, inv = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    return E, inv.reshape(3, len(F)).T


def _cut_points(V, F, UV, origin, normal, mask, radius, wrap_u, edges=None):
    """The crossings (X (k, 3) mm, U (k, 2) uv) of the plane with the surface's edges, the
    piece through the crossing nearest ``origin``; None when it has fewer than 4.
    ``edges``: :func:`_edges` of F, when already made."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    o = np.asarray(origin, dtype=np.float64)
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    sd = (V - o) @ nrm
    sd = np.where(sd == 0.0, 1e-12, sd)              # no vertex exactly on the plane
    ok = np.ones(len(V), bool) if mask is None else np.asarray(mask, bool).copy()
    ok &= np.linalg.norm(V - o, axis=1) <= radius
    E, FE = _edges(F) if edges is None else edges
    a, b = E[:, 0], E[:, 1]
    cross = ok[a] & ok[b] & (np.sign(sd[a]) != np.sign(sd[b]))
    # the cut is a polyline: each triangle with two crossing edges links them
    tri = cross[FE].sum(axis=1) == 2
    pairs = np.sort(np.where(cross[FE[tri]], FE[tri], -1), axis=1)[:, 1:]
    ids = np.flatnonzero(cross)
    if len(ids) < 4:
        return None
    pos = np.full(len(E), -1)
    pos[ids] = np.arange(len(ids))
    g = coo_matrix((np.ones(len(pairs)), (pos[pairs[:, 0]], pos[pairs[:, 1]])),
                   shape=(len(ids), len(ids)))
    _, comp = connected_components(g, directed=False)
    a, b = a[ids], b[ids]
    lam = sd[a] / (sd[a] - sd[b])
    X = V[a] + lam[:, None] * (V[b] - V[a])
    # the piece through the crossing nearest the origin
    k0 = int(np.argmin(np.linalg.norm(X - o, axis=1)))
    sel = comp == comp[k0]
    a, b, lam, X = a[sel], b[sel], lam[sel], X[sel]
    if len(X) < 4:
        return None
    duv = UV[b] - UV[a]
    if wrap_u:
        duv[:, 0] = wrap_du(duv[:, 0])
    U = UV[a] + lam[:, None] * duv
    return X, U


def plane_cut_wrinkle(V: np.ndarray, F: np.ndarray, UV: np.ndarray, origin: np.ndarray,
                      normal: np.ndarray, mask: np.ndarray | None = None,
                      radius: float = np.inf, trim: float = 0.1, wrap_u: bool | None = None,
                      **fields) -> Wrinkle | None:
    """A wrinkle along the line where the plane (origin, normal) cuts the surface.

    Used to place wrinkles on a body part from 3D landmarks: across a finger at
    a joint, the plane through the joint centre perpendicular to the bone. The
    cut is taken over edges whose both ends are in ``mask`` and within
    ``radius`` mm of ``origin``, as the one piece around the crossing nearest to
    ``origin``; ``trim`` (a fraction of its length) is cut off each end, and a
    cubic Bezier is fitted to the rest in texture space. ``fields`` are passed to
    :class:`Wrinkle` (name, depth, width, r, taper). None if the plane misses.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    origin : (3,) float
        A point of the plane, mm.
    normal : (3,) float
        The plane's normal.
    mask : (n,) bool ndarray, optional
        The vertices the cut may use.
    radius : float
        Only edges within this many mm of ``origin``.
    trim : float
        Fraction of the cut's length cut off each end.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    **fields
        :class:`Wrinkle` fields (name, depth, width, r, taper).

    Returns
    -------
    Wrinkle or None
        None when the plane misses.
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    UV = np.asarray(UV, dtype=np.float64)
    cut = _cut_points(V, F, UV, origin, normal, mask, radius, wrap_u)
    if cut is None:
        return None
    X, U = cut
    # order the crossings along the cut's main direction
    Xc = X - X.mean(0)
    e = np.linalg.svd(Xc, full_matrices=False)[2][0]
    tau = Xc @ e
    order = np.argsort(tau)
    U, tau = U[order], tau[order]
    length = tau[-1] - tau[0] if len(tau) else 0.0
    keep = (tau >= tau[0] + trim * length) & (tau <= tau[-1] - trim * length)
    U = U[keep]
    if len(U) < 4:
        return None
    if wrap_u:
        U[:, 0] = U[0, 0] + np.cumsum(np.r_[0.0, wrap_du(np.diff(U[:, 0]))])
    C = fit_bezier(U)
    if wrap_u:
        C[:, 0] = np.mod(C[:, 0], 1.0)
    C = np.clip(C, 0.0, 1.0)
    w = Wrinkle(control=[[round(float(x), 5) for x in p] for p in C], **fields)
    w.validate()
    return w


# (joint bone, parent bone) name stems of the finger joints on the MakeHuman rig:
# knuckle (MCP), PIP and DIP of fingers 2-5; MCP and IP of the thumb
_FINGER_JOINTS = [(f"finger{k}-{j}", f"finger{k}-{j - 1}" if j > 1 else None)
                  for k in range(2, 6) for j in (1, 2, 3)] + \
                 [("finger1-2", "finger1-1"), ("finger1-3", "finger1-2")]


def _finger_joints(part, side: str):
    """(child bone, its index, its parent's index, joint kind) for each finger joint of ``side``.

    A knuckle's parent is the metacarpal whose tail is the finger's head; the kinds are
    mcp, pip, dip, and thumb_mcp, thumb_ip for the thumb.
    """
    names = list(part.bone_names)
    for child, parent in _FINGER_JOINTS:
        cn = f"{child}.{side}"
        if cn not in names:
            continue
        ci = names.index(cn)
        if parent is None:
            heads = part.bone_heads[ci]
            d = np.linalg.norm(np.asarray(part.bone_tails) - heads, axis=1)
            d[ci] = np.inf
            pi = int(np.argmin(d))
        else:
            pi = names.index(f"{parent}.{side}")
        kind = {"1": "mcp", "2": "pip", "3": "dip"}[child[-1]]
        if child.startswith("finger1"):
            kind = "thumb_mcp" if child.endswith("2") else "thumb_ip"
        yield child, ci, pi, kind


def finger_joint_wrinkles(part, UV: np.ndarray, layout: dict | None = None,
                          side: str = "L", wrap_u: bool | None = None, trim: float = 0.06) -> list[Wrinkle]:
    """Wrinkles across the dorsal fingers at their joints, from a part's skeleton.

    For each joint (the head of a finger bone) a few parallel wrinkles are cut
    by planes perpendicular to the bone, through and beside the joint centre
    (:func:`plane_cut_wrinkle`), on the vertices the joint's two bones move.

    Parameters
    ----------
    part : BodyPart
        With ``bone_names``, ``bone_heads``, ``bone_tails``, ``weights``, V, F.
    UV : (n, 2) float ndarray or TextureSpace
        The part's texture coordinates, texture space [0, 1]^2.
    layout : dict, optional
        joint kind ("mcp", "pip", "dip", "thumb_mcp", "thumb_ip") -> dict with
        ``offsets`` (mm along the bone), ``depth``, ``width``. Defaults: the
        paper's d and w of 0.5 to 1 mm.
    side : {'L', 'R'}
        Which hand's bones.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    trim : float
        Fraction of each cut's length cut off its ends.

    Returns
    -------
    list of Wrinkle
        The wrinkles, in joint order.
    """
    lay = {"mcp": {"offsets": [-1.5, 1.5], "depth": 0.6, "width": 0.8},
           "pip": {"offsets": [-2.4, 0.0, 2.4], "depth": 0.9, "width": 0.6},
           "dip": {"offsets": [-1.0, 1.0], "depth": 0.6, "width": 0.5},
           "thumb_mcp": {"offsets": [0.0], "depth": 0.7, "width": 0.8},
           "thumb_ip": {"offsets": [-1.2, 1.2], "depth": 0.7, "width": 0.6}}
    if layout:
        lay.update(layout)
    ts = as_texture_space(UV, wrap_u)
    out = []
    for child, ci, pi, kind in _finger_joints(part, side):
        spec = lay[kind]
        head = np.asarray(part.bone_heads[ci], dtype=np.float64)
        axis = np.asarray(part.bone_tails[ci]) - head
        axis = axis / np.linalg.norm(axis)
        mask = (part.weights[:, ci] + part.weights[:, pi]) >= 0.5
        length = float(np.linalg.norm(np.asarray(part.bone_tails[ci]) - head))
        for k, off in enumerate(spec["offsets"]):
            wr = plane_cut_wrinkle(part.V, part.F, ts, head + off * axis, axis, mask=mask,
                                   radius=max(15.0, length), trim=trim,
                                   name=f"{child}-{kind}-{k}", depth=spec["depth"],
                                   width=spec["width"], r=1.0)
            if wr is not None:
                out.append(wr)
    return out


# ----------------------------------------------------------------------------- joint clusters

def _joint_chart(V, F, UV, centre, axis, across, offsets, mask, radius, wrap_u, edges):
    """Plane cuts perpendicular to ``axis`` at ``offsets`` (mm, sorted) from ``centre``:
    per cut the crossings' across coordinate tau (mm, along ``across``) and their uv,
    sorted by tau; cuts that miss are left out. Returns (offsets, taus, uvs)."""
    out_o, out_t, out_u = [], [], []
    ref_u = None
    for o in offsets:
        cut = _cut_points(V, F, UV, centre + o * axis, axis, mask, radius, wrap_u, edges)
        if cut is None:
            continue
        X, U = cut
        tau = (X - centre) @ across
        order = np.argsort(tau)
        tau, U = tau[order], U[order].copy()
        if wrap_u:
            # one continuous u along the cut, on the same turn as the first cut's
            U[:, 0] = U[0, 0] + np.cumsum(np.r_[0.0, wrap_du(np.diff(U[:, 0]))])
            if ref_u is None:
                ref_u = U[len(U) // 2, 0]
            U[:, 0] += np.round(ref_u - U[len(U) // 2, 0])
        out_o.append(float(o))
        out_t.append(tau)
        out_u.append(U)
    return np.array(out_o), out_t, out_u


def _chart_uv(chart, o, tau):
    """uv at points (o, tau) of the chart (mm), linear between the two cuts around o."""
    offs, taus, uvs = chart
    o = np.clip(np.asarray(o, dtype=np.float64), offs[0], offs[-1])
    j = np.clip(np.searchsorted(offs, o) - 1, 0, len(offs) - 2)
    out = np.empty((len(o), 2))
    for k in range(len(o)):
        a, b = j[k], j[k] + 1
        f = (o[k] - offs[a]) / max(offs[b] - offs[a], 1e-12)
        ua = [np.interp(tau[k], taus[a], uvs[a][:, c]) for c in (0, 1)]
        ub = [np.interp(tau[k], taus[b], uvs[b][:, c]) for c in (0, 1)]
        out[k] = (1.0 - f) * np.asarray(ua) + f * np.asarray(ub)
    return out


def joint_cluster(V: np.ndarray, F: np.ndarray, UV: np.ndarray, centre: np.ndarray,
                  axis: np.ndarray, mask: np.ndarray | None = None, count: int | None = None,
                  spacing: float = 1.8, depth: tuple = (0.3, 0.6), width: tuple = (0.7, 1.0),
                  length: tuple = (0.45, 0.9), bow: float = 0.5, tilt: float = 5.0,
                  seed: int = 0, name: str = "joint", radius: float = 15.0,
                  trim: float = 0.06, r: float = 1.0,
                  wrap_u: bool | None = None) -> list[Wrinkle]:
    """A cluster of curved furrows across a joint, in place of parallel rings.

    ``count`` furrows (3 to 7 when not given, drawn from the seed) lie across the
    joint axis about ``spacing`` mm apart (each spacing varied by up to 25 %),
    centred on the joint. Their lengths are fractions in ``length`` of the width
    of the skin across the joint (the plane cut through the centre, less ``trim``
    at each end): the longest in the middle, shorter towards the sides, each
    slid along its length a little. Depth and width follow the length within
    ``depth`` and ``width`` (the longest is deepest), each jittered. Every furrow
    is bowed by up to ``bow`` mm (all the same way, as nested arcs), tilted by
    a few degrees (``tilt``, the standard deviation), and tapers over its own
    lengths at its two ends. The same seed gives the same cluster.

    The furrows are drawn in a chart of the skin around the joint (plane cuts
    perpendicular to ``axis`` every 0.25 mm: mm along the axis and across it),
    then fitted as cubic Bezier curves in texture space.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    centre : (3,) float
        The joint centre, mm (on or under the surface).
    axis : (3,) float
        The joint's bone direction (furrows run across it).
    mask : (n,) bool ndarray, optional
        The vertices the cuts may use (e.g. those the joint's bones move).
    count : int, optional
        Number of furrows, 1 to 12 (default: 3 to 7 from the seed).
    spacing : float
        Mean distance between neighbouring furrows along the axis, mm.
    depth, width : (float, float)
        Ranges of d and w, mm.
    length : (float, float)
        Range of the furrows' lengths as fractions of the skin's width across.
    bow : float
        Sag of the longest furrow's middle, mm.
    tilt : float
        Standard deviation of each furrow's angle to the cross direction, degrees.
    seed : int
        Seed of every random choice.
    name : str
        Furrow ``k`` is named ``f"{name}-{k}"``.
    radius : float
        Only edges within this many mm of the joint centre.
    trim : float
        Fraction of the cross cut left free at each end.
    r : float
        The modulation parameter r of Equation 5 of every furrow.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).

    Returns
    -------
    list of Wrinkle
        The furrows, in order along the axis (empty when the plane through the
        centre misses the surface).

    Raises
    ------
    ValueError
        ``count`` outside 1 to 12, or a range whose low end is above its high end.
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    UV = np.asarray(UV, dtype=np.float64)
    V = np.asarray(V, dtype=np.float64)
    for nm, rg in (("depth", depth), ("width", width), ("length", length)):
        if not (len(rg) == 2 and 0 < rg[0] <= rg[1]):
            raise ValueError(f"joint_cluster: {nm} {tuple(rg)} must be (low, high) with "
                             "0 < low <= high")
    rng = np.random.default_rng(int(seed))
    n = int(rng.integers(3, 8)) if count is None else int(count)
    if not 1 <= n <= 12:
        raise ValueError(f"joint_cluster: count {n} must be 1 to 12")
    c = np.asarray(centre, dtype=np.float64)
    ax = np.asarray(axis, dtype=np.float64)
    ax = ax / np.linalg.norm(ax)
    # the direction across: the main direction of the cut through the centre
    F = np.asarray(F, dtype=np.int64)
    edges = _edges(F)
    mid = _cut_points(V, F, UV, c, ax, mask, radius, wrap_u, edges)
    if mid is None:
        return []
    Xc = mid[0] - mid[0].mean(0)
    e = np.linalg.svd(Xc, full_matrices=False)[2][0]
    e = e - (e @ ax) * ax
    e = e / np.linalg.norm(e)
    # offsets along the axis: even spacing, each gap varied, centred on the joint
    gaps = spacing * rng.uniform(0.75, 1.25, max(n - 1, 0))
    offs = np.r_[0.0, np.cumsum(gaps)]
    offs = offs - 0.5 * (offs[0] + offs[-1]) + rng.uniform(-0.15, 0.15) * spacing
    reach = bow + 1.0 + 0.2 * spacing
    grid = np.arange(offs[0] - reach, offs[-1] + reach + 0.125, 0.25)
    chart = _joint_chart(V, F, UV, c, ax, e, grid, mask, radius, wrap_u, edges)
    if len(chart[0]) < 2:
        return []
    lo = max(t[0] for t in chart[1])
    hi = min(t[-1] for t in chart[1])
    span0 = hi - lo
    lo, hi = lo + trim * span0, hi - trim * span0
    span = hi - lo
    if span <= 0:
        return []
    # lengths: the longest in the middle, shorter outwards
    fr = np.sort(rng.uniform(length[0], length[1], n))[::-1]
    fr[0] = length[1] * rng.uniform(0.95, 1.0)
    rank = np.argsort(np.abs(np.arange(n) - 0.5 * (n - 1)) + rng.uniform(0, 0.1, n),
                      kind="stable")
    frac = np.empty(n)
    frac[rank] = np.sort(fr)[::-1]
    rel = (frac - length[0]) / max(length[1] - length[0], 1e-12)
    side = rng.choice([-1.0, 1.0])                       # which way the arcs bow
    out = []
    for k in range(n):
        L = frac[k] * span
        tc = 0.5 * (lo + hi) + rng.uniform(-0.5, 0.5) * (span - L)
        h = 0.5 * L
        slope = np.tan(np.radians(rng.normal(0.0, tilt)))
        b = side * bow * frac[k] / length[1] * rng.uniform(0.6, 1.1)
        s = np.linspace(-1.0, 1.0, 15)
        tau = tc + h * s
        o = offs[k] + slope * h * s + b * (1.0 - s * s)
        P = _chart_uv(chart, o, tau)
        if wrap_u:
            P[:, 0] = P[0, 0] + np.cumsum(np.r_[0.0, wrap_du(np.diff(P[:, 0]))])
        d = float(np.clip((depth[0] + (depth[1] - depth[0]) * rel[k])
                          * rng.uniform(0.9, 1.1), depth[0], depth[1]))
        w = float(np.clip((width[0] + (width[1] - width[0]) * rel[k])
                          * rng.uniform(0.9, 1.1), width[0], width[1]))
        # the two ends taper over their own lengths; the longer first (the
        # refinement reaches the first end's taper past both ends)
        t_long, t_short = w * rng.uniform(2.5, 4.5), w * rng.uniform(1.4, 2.2)
        if rng.uniform() < 0.5:
            P = P[::-1]
        C = fit_bezier(P)
        if wrap_u:
            C[:, 0] = np.mod(C[:, 0], 1.0)
        C = np.clip(C, 0.0, 1.0)
        wr = Wrinkle(name=f"{name}-{k}", control=[[round(float(x), 5) for x in p] for p in C],
                     depth=round(d, 3), width=round(w, 3), r=r, taper=round(t_long, 2),
                     taper_end=round(t_short, 2))
        wr.validate()
        out.append(wr)
    return out


#: joint kind -> the cluster of furrows (:func:`joint_cluster` arguments) of the hand
CLUSTER_LAYOUT = {
    "mcp": {"count": (3, 5), "spacing": 2.0, "depth": (0.25, 0.5), "width": (0.8, 1.1),
            "length": (0.35, 0.8)},
    "pip": {"count": (4, 6), "spacing": 1.7, "depth": (0.3, 0.6), "width": (0.7, 1.0),
            "length": (0.35, 0.85)},
    "dip": {"count": (3, 4), "spacing": 1.4, "depth": (0.25, 0.45), "width": (0.6, 0.8),
            "length": (0.4, 0.8)},
    "thumb_mcp": {"count": (3, 3), "spacing": 1.9, "depth": (0.25, 0.5), "width": (0.8, 1.1),
                  "length": (0.35, 0.8)},
    "thumb_ip": {"count": (3, 5), "spacing": 1.7, "depth": (0.25, 0.5), "width": (0.7, 0.9),
                 "length": (0.4, 0.85)},
}


def finger_joint_clusters(part, UV: np.ndarray, layout: dict | None = None, side: str = "L",
                          wrap_u: bool | None = None, seed: int = 0) -> list[Wrinkle]:
    """A cluster of curved furrows at each finger joint, from a part's skeleton.

    For each joint (the head of a finger bone; the same joints as
    :func:`finger_joint_wrinkles`) :func:`joint_cluster` places furrows across
    the bone on the vertices the joint's two bones move, seeded by ``seed`` and
    the joint's name, so no two joints look alike and the same seed gives the
    same hand.

    Parameters
    ----------
    part : BodyPart
        With ``bone_names``, ``bone_heads``, ``bone_tails``, ``weights``, V, F.
    UV : (n, 2) float ndarray or TextureSpace
        The part's texture coordinates, texture space [0, 1]^2.
    layout : dict, optional
        joint kind ("mcp", "pip", "dip", "thumb_mcp", "thumb_ip") -> dict of
        :func:`joint_cluster` arguments, with ``count`` a (low, high) range;
        replaces those of :data:`CLUSTER_LAYOUT` kind by kind.
    side : {'L', 'R'}
        Which hand's bones.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    seed : int
        Seed of the clusters.

    Returns
    -------
    list of Wrinkle
        The furrows, joint by joint, named ``{bone}-{kind}-{k}``.
    """
    lay = {k: dict(v) for k, v in CLUSTER_LAYOUT.items()}
    if layout:
        lay.update({k: dict(v) for k, v in layout.items()})
    ts = as_texture_space(UV, wrap_u)
    out = []
    for child, ci, pi, kind in _finger_joints(part, side):
        if kind not in lay:
            continue
        spec = dict(lay[kind])
        head = np.asarray(part.bone_heads[ci], dtype=np.float64)
        axis = np.asarray(part.bone_tails[ci]) - head
        length = float(np.linalg.norm(axis))
        mask = (part.weights[:, ci] + part.weights[:, pi]) >= 0.5
        rng = np.random.default_rng([int(seed), zlib.crc32(f"{child}-{kind}".encode())])
        lo, hi = spec.pop("count", (3, 7))
        spec["count"] = int(rng.integers(int(lo), int(hi) + 1))
        spec = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items()}
        out += joint_cluster(part.V, part.F, ts, head, axis, mask=mask,
                             seed=int(rng.integers(2**31)), name=f"{child}-{kind}",
                             radius=max(15.0, length), **spec)
    return out
