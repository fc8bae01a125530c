"""Pictures of the compression maps with the inferred wrinkles over them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["compression_figure"]


def compression_figure(path: str | Path, UV: np.ndarray, F: np.ndarray, c: np.ndarray,
                       d: np.ndarray, wrinkles: list, title: str = "",
                       background: np.ndarray | None = None, vmax: float | None = None,
                       wrap_u: bool = False) -> Path:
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

    Returns
    -------
    Path
        ``path``.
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
    tri = Triangulation(UV[:, 0], UV[:, 1], F)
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
        segs = np.stack([P - 0.5 * L * dd, P + 0.5 * L * dd], axis=1)
        from matplotlib.collections import LineCollection
        ax.add_collection(LineCollection(segs, colors="cyan", linewidths=0.6, alpha=0.7))
    for w in wrinkles:
        t = np.linspace(0.0, 1.0, 30)[:, None]
        for C in w.control_points_uv:
            B = ((1 - t) ** 3) * C[0] + 3 * ((1 - t) ** 2) * t * C[1] + \
                3 * (1 - t) * t ** 2 * C[2] + t ** 3 * C[3]
            ax.plot(B[:, 0], B[:, 1], color="lime", lw=1.6)
        P0 = w.polyline_uv[len(w.polyline_uv) // 2]
        ax.text(P0[0], P0[1], w.name.replace("inferred", ""), color="lime", fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    ax.set_title(title or "compression and inferred wrinkles", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
