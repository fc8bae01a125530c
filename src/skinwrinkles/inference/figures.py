"""Pictures of the compression maps with the inferred wrinkles over them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["compression_figure"]


def compression_figure(path: str | Path, UV: np.ndarray, F: np.ndarray, c: np.ndarray,
                       d: np.ndarray, wrinkles: list, title: str = "",
                       background: np.ndarray | None = None, vmax: float | None = None,
                       wrap_u: bool = False, V: np.ndarray | None = None,
                       axes=(0, 1), references: list | None = None,
                       window: tuple | None = None) -> Path:
    """Write a PNG: compression over the mapped mesh, its direction, the wrinkles over it.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    UV : (n, 2) float ndarray
        Texture coordinates.
    F : (m, 3) int ndarray
        Triangles.
    c : (n,) float ndarray
        Compression per vertex (1 - smallest stretch).
    d : (n, 2) float ndarray
        Unit UV direction of the shortening per vertex (drawn as short ticks).
    wrinkles : list of InferredWrinkle
        Drawn as their Bezier pieces (white) with the control points.
    title : str
        The picture's title.
    background : (n,) float ndarray, optional
        Drawn instead of ``c`` (a diverging map, e.g. a ripple field in mm).
    vmax : float, optional
        Top of the colour scale (default the largest compression).
    wrap_u : bool
        u is periodic (triangles across the seam are left out of the picture).
    V : (n, 3) float ndarray, optional
        The rest surface, mm: the picture is then a view along the remaining
        axis (the coordinates ``axes`` of V, triangles facing away left out)
        and the wrinkles are drawn as their polylines on the rest surface,
        instead of texture space (where a face's middle is small).
    axes : (int, int) or (2, 3) float array_like
        The two coordinates of V drawn across and up (default x, y: a front
        view), or the two view directions (across, up) in V's space.
    references : list of (k, 3) or (k, 2) float ndarray, optional
        Other curves to compare with (hand-placed wrinkles), drawn dashed in
        white: on the rest surface, mm, with ``V`` (only their points on the
        side that faces the view), else in texture space.
    window : (x0, x1, y0, y1), optional
        The part of the picture to show (view coordinates: mm with ``V``, else
        u and v); default all of it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        With ``V``, when no triangle faces the view.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    UV = np.asarray(UV, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if wrap_u:
        du = np.ptp(UV[F, 0], axis=1)
        F = F[du < 0.5]
    fig, ax = plt.subplots(figsize=(7.2, 7.2), dpi=100)
    X = UV
    if V is not None:
        V = np.asarray(V, dtype=np.float64)
        R = np.asarray(axes, dtype=np.float64)
        if R.ndim == 1:          # two coordinate indices
            R = np.eye(3)[[int(axes[0]), int(axes[1])]]
        R = R / np.linalg.norm(R, axis=1, keepdims=True)
        toward = np.cross(R[0], R[1])             # towards the viewer
        nrm = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        F = F[nrm @ toward > 0]
        if not len(F):
            plt.close(fig)
            raise ValueError("no triangle faces the view: give other axes")
        X = V @ R.T
    tri = Triangulation(X[:, 0], X[:, 1], F)
    if background is None:
        im = ax.tripcolor(tri, np.asarray(c, float), shading="gouraud", cmap="magma",
                          vmin=0.0, vmax=vmax or max(float(np.max(c)), 1e-6))
        label = "compression 1 - lambda_1"
    else:
        b = np.asarray(background, float)
        s = float(np.nanpercentile(np.abs(b), 99)) or 1.0
        im = ax.tripcolor(tri, b, shading="gouraud", cmap="RdBu_r", vmin=-s, vmax=s)
        label = "ripple height, mm (blue: troughs)"
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label=label)
    # direction ticks at a subset of vertices where it compresses
    step = max(1, len(UV) // 600)
    sel = np.flatnonzero(np.asarray(c) > 0.02)[::step]
    if len(sel):
        L = 0.012
        dd = np.asarray(d, float)[sel]
        P = UV[sel]
        if V is not None:    # the UV tick taken to the view by the local Jacobian
            dd, P = _view_ticks(UV, F, X, sel, dd), X[sel]
            L = 0.012 * float(np.ptp(X[F.ravel()], axis=0).max())
        segs = np.stack([P - 0.5 * L * dd, P + 0.5 * L * dd], axis=1)
        from matplotlib.collections import LineCollection
        ax.add_collection(LineCollection(segs, colors="cyan", linewidths=0.6, alpha=0.7))
    for Q in references or []:
        Q = np.asarray(Q, dtype=np.float64)
        if V is not None:
            from scipy.spatial import cKDTree
            facing = np.unique(F.ravel())
            dist, _ = cKDTree(V[facing]).query(Q)
            edge = float(np.median(np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1)))
            Q = np.where((dist <= edge)[:, None], Q @ R.T, np.nan)
        ax.plot(Q[:, 0], Q[:, 1], color="white", lw=1.2, ls="--")
    for w in wrinkles:
        if V is not None:
            Q = np.asarray(w.polyline) @ R.T
            ax.plot(Q[:, 0], Q[:, 1], color="lime", lw=1.6)
            ax.text(Q[len(Q) // 2, 0], Q[len(Q) // 2, 1], w.name.replace("inferred", ""),
                    color="lime", fontsize=7, clip_on=window is not None)
            continue
        t = np.linspace(0.0, 1.0, 30)[:, None]
        for C in w.control_points_uv:
            B = ((1 - t) ** 3) * C[0] + 3 * ((1 - t) ** 2) * t * C[1] + \
                3 * (1 - t) * t ** 2 * C[2] + t ** 3 * C[3]
            ax.plot(B[:, 0], B[:, 1], color="lime", lw=1.6)
        P0 = w.polyline_uv[len(w.polyline_uv) // 2]
        ax.text(P0[0], P0[1], w.name.replace("inferred", ""), color="lime", fontsize=7,
                clip_on=window is not None)
    ax.set_aspect("equal")
    if V is None:
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("u")
        ax.set_ylabel("v")
    else:
        lo, hi = X[F.ravel()].min(axis=0), X[F.ravel()].max(axis=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("across, mm")
        ax.set_ylabel("up, mm")
    if window is not None:
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])
    ax.set_title(title or "compression and inferred wrinkles", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def _view_ticks(UV: np.ndarray, F: np.ndarray, X: np.ndarray, sel: np.ndarray,
                d: np.ndarray) -> np.ndarray:
    """UV directions at vertices ``sel`` as unit directions of the view X (per-vertex
    least-squares Jacobian dX/duv over the vertex's triangles)."""
    out = np.zeros((len(sel), 2))
    J = np.zeros((len(UV), 2, 2))
    A = np.zeros((len(UV), 2, 2))
    for i, j in ((0, 1), (1, 2), (2, 0)):
        du = UV[F[:, j]] - UV[F[:, i]]
        dx = X[F[:, j]] - X[F[:, i]]
        for c in (i, j):
            np.add.at(J, F[:, c], np.einsum("ki,kj->kij", dx, du))
            np.add.at(A, F[:, c], np.einsum("ki,kj->kij", du, du))
    for k, v in enumerate(sel):
        try:
            M = J[v] @ np.linalg.inv(A[v])
        except np.linalg.LinAlgError:
            continue
        y = M @ d[k]
        n = np.linalg.norm(y)
        out[k] = y / n if n > 0 else 0.0
    return out
