"""Placing large-scale wrinkles: Bezier curves fitted to points, plane cuts, finger joints.

Helpers that turn landmarks into :class:`~skinwrinkles.wrinkles.large_scale.Wrinkle`
curves in texture space (the paper places them by hand, Figure 7).
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.mesh.geometry import wrap_du
from skinwrinkles.texture.uv import as_texture_space, uv_and_wrap
from skinwrinkles.wrinkles.large_scale import Wrinkle

__all__ = ["fit_bezier", "plane_cut_wrinkle", "finger_joint_wrinkles"]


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
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    UV = np.asarray(UV, dtype=np.float64)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    o = np.asarray(origin, dtype=np.float64)
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    sd = (V - o) @ nrm
    sd = np.where(sd == 0.0, 1e-12, sd)              # no vertex exactly on the plane
    ok = np.ones(len(V), bool) if mask is None else np.asarray(mask, bool).copy()
    ok &= np.linalg.norm(V - o, axis=1) <= radius
    half = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E, inv = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    FE = inv.reshape(3, len(F)).T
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
    names = list(part.bone_names)
    out = []
    for child, parent in _FINGER_JOINTS:
        cn = f"{child}.{side}"
        if cn not in names:
            continue
        ci = names.index(cn)
        if parent is None:
            # a knuckle: the parent is the metacarpal whose tail is this head
            heads = part.bone_heads[ci]
            d = np.linalg.norm(np.asarray(part.bone_tails) - heads, axis=1)
            d[ci] = np.inf
            pi = int(np.argmin(d))
        else:
            pi = names.index(f"{parent}.{side}")
        kind = {"1": "mcp", "2": "pip", "3": "dip"}[child[-1]]
        if child.startswith("finger1"):
            kind = "thumb_mcp" if child.endswith("2") else "thumb_ip"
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
