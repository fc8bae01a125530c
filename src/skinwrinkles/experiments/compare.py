"""Distance between two meshes, the paper's validation measure (Section 8).

The paper compares a generated forehead with a digitized one "by measuring the
distance from each vertex of one mesh to the nearest triangle of the other
mesh" and reports the average (0.5 mm on wrinkles about 5 mm deep). Here the
distance is computed both ways with libigl's AABB tree
(:func:`igl.point_mesh_squared_distance`): for each vertex of A the distance
to the surface of B, and for each vertex of B the distance to the surface of
A. Each direction is summarised by its mean, RMS, 95th percentile and maximum
(millimetres); ``both`` pools the two directions, so it does not change when A
and B are swapped (its maximum is the Hausdorff distance).

The heat map (:func:`heat_map`) colours each mesh by its distance to the other
on a Lambert-shaded orthographic view, with matplotlib.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import igl
import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_V
from skinwrinkles.core.errors import MeshError
from skinwrinkles.io.output import atomic_path

__all__ = ["CompareResult", "vertex_to_surface", "distance_stats", "compare", "heat_map",
           "view_direction"]


def vertex_to_surface(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest point of a triangle mesh.

    Parameters
    ----------
    P : (k, 3) float ndarray
        Query points (mm).
    V : (n, 3) float ndarray
        Vertices of the mesh (mm).
    F : (m, 3) int ndarray
        Its triangles.

    Returns
    -------
    d : (k,) float64 ndarray
        Unsigned distances, mm.

    Raises
    ------
    MeshError
        (a ValueError) for a mesh without triangles, arrays of the wrong
        shape, NaN or indices out of range (checked here: libigl would crash).

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> vertex_to_surface(np.array([[0.2, 0.2, 3.0]]), V, F)
    array([3.])
    """
    return _distances(P, V, F, "P", "V", "F")


def _distances(P, V, F, nP: str, nV: str, nF: str) -> np.ndarray:
    P = check_array(np.asarray(P).reshape(-1, 3) if np.size(P) == 0 else P, nP, (None, 3))
    if np.size(V) == 0 or np.size(F) == 0:
        raise MeshError("the mesh has no triangles to measure a distance to", place=nF,
                        fix="give a mesh with at least one triangle")
    V = check_V(V, nV)
    F = check_F(F, len(V), nF, nV)
    if len(P) == 0:
        return np.zeros(0)
    sq, _, _ = igl.point_mesh_squared_distance(P, V, F)
    return np.sqrt(np.maximum(sq, 0.0))


def distance_stats(d: np.ndarray) -> dict[str, float]:
    """Mean, RMS, 95th percentile, maximum and count of distances.

    Parameters
    ----------
    d : (k,) float ndarray
        Distances, mm.

    Returns
    -------
    dict
        ``mean``, ``rms``, ``p95``, ``max`` (mm; 0 when ``d`` is empty) and
        ``count``.

    Examples
    --------
    >>> distance_stats(np.array([3.0, 4.0]))["rms"]
    3.5355339059327378
    """
    d = np.asarray(d, dtype=np.float64).ravel()
    if len(d) == 0:
        return {"mean": 0.0, "rms": 0.0, "p95": 0.0, "max": 0.0, "count": 0}
    return {"mean": float(d.mean()), "rms": float(np.sqrt(np.mean(d * d))),
            "p95": float(np.percentile(d, 95)), "max": float(d.max()), "count": int(len(d))}


@dataclass
class CompareResult:
    """The distances between meshes A and B, both ways.

    Attributes
    ----------
    d_ab : (nA,) ndarray
        Distance of each vertex of A to the surface of B, mm.
    d_ba : (nB,) ndarray
        Distance of each vertex of B to the surface of A, mm.
    stats : dict
        ``{"a_to_b": {...}, "b_to_a": {...}, "both": {...}}``, each with
        mean, rms, p95, max (mm) and count.
    """

    d_ab: np.ndarray
    d_ba: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def mean(self) -> float:
        """Mean distance over the vertices of both meshes (symmetric in A and B)."""
        return self.stats["both"]["mean"]

    def table(self, name_a: str = "A", name_b: str = "B") -> str:
        """The statistics as a small text table.

        Parameters
        ----------
        name_a, name_b : str
            Names of the two meshes in the rows' labels.

        Returns
        -------
        str
            Mean, RMS, 95th percentile and maximum distance (mm) both ways.
        """
        rows = [("", "mean", "rms", "p95", "max", "vertices")]
        for key, label in (("a_to_b", f"{name_a} -> {name_b}"), ("b_to_a", f"{name_b} -> {name_a}"),
                           ("both", "both")):
            s = self.stats[key]
            rows.append((label, f"{s['mean']:.4f}", f"{s['rms']:.4f}", f"{s['p95']:.4f}",
                         f"{s['max']:.4f}", str(s["count"])))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                           for i, (c, w) in enumerate(zip(r, widths))) for r in rows]
        return "\n".join(lines) + "\n(millimetres)"


def compare(VA: np.ndarray, FA: np.ndarray, VB: np.ndarray, FB: np.ndarray) -> CompareResult:
    """Vertex-to-surface distances between meshes A and B, both ways (Section 8).

    Parameters
    ----------
    VA : (nA, 3) float ndarray
        Vertices of A, mm.
    FA : (mA, 3) int ndarray
        Triangles of A.
    VB : (nB, 3) float ndarray
        Vertices of B, mm.
    FB : (mB, 3) int ndarray
        Triangles of B.

    Returns
    -------
    CompareResult
        Per-vertex distances both ways (mm) and their statistics.

    Raises
    ------
    MeshError
        (a ValueError, naming the argument) for arrays of the wrong shape, NaN,
        a mesh without triangles or indices out of range.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> round(compare(V, F, V + [0, 0, 2.0], F).mean, 6)
    2.0
    """
    VA, VB = check_V(VA, "VA"), check_V(VB, "VB")
    FA, FB = check_F(FA, len(VA), "FA", "VA"), check_F(FB, len(VB), "FB", "VB")
    d_ab = _distances(VA, VB, FB, "VA", "VB", "FB")
    d_ba = _distances(VB, VA, FA, "VB", "VA", "FA")
    stats = {"a_to_b": distance_stats(d_ab), "b_to_a": distance_stats(d_ba),
             "both": distance_stats(np.concatenate([d_ab, d_ba]))}
    return CompareResult(d_ab=d_ab, d_ba=d_ba, stats=stats)


def view_direction(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """A unit direction from which to look at a mesh: toward its mean normal.

    The area-weighted mean face normal is used when it is clearly non-zero
    (an open surface such as a forehead); otherwise (a closed surface) the
    axis of least spread, from the principal components.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (3,) float64 ndarray
        Unit vector from the mesh toward the viewer.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> view_direction(V, np.array([[0, 1, 2]]))
    array([0., 0., 1.])
    """
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(b - a, c - a).sum(axis=0)
    total = np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    if total > 0 and np.linalg.norm(n) > 0.2 * total:
        return n / np.linalg.norm(n)
    X = V - V.mean(axis=0)
    _, _, vt = np.linalg.svd(X, full_matrices=False)
    return vt[-1]


def heat_map(path: str | Path, V: np.ndarray, F: np.ndarray, d: np.ndarray, *,
             title: str = "", vmax: float | None = None, view: np.ndarray | None = None,
             size_px: int = 900) -> Path:
    """Save a picture of mesh (V, F) coloured by per-vertex distance ``d`` (mm).

    An orthographic view from ``view`` (default :func:`view_direction`), each
    triangle coloured by the mean distance of its corners and shaded by its
    Lambert term, drawn back to front; a colour bar in millimetres.

    Parameters
    ----------
    path : str or Path
        The PNG to write (atomically).
    V : (n, 3) ndarray
    F : (m, 3) ndarray
    d : (n,) ndarray
        Distance per vertex, mm.
    title : str
    vmax : float, optional
        Top of the colour scale (default: the 99th percentile of ``d``).
    view : (3,) ndarray, optional
        Direction from the mesh toward the viewer.
    size_px : int
        Width of the picture, pixels.

    Returns
    -------
    Path
        ``path``.
    """
    import matplotlib  # (heavy and optional: only when a picture is asked for)
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    V = check_V(V)
    F = check_F(F, len(V))
    d = check_array(d, "d", (len(V),))
    w = view_direction(V, F) if view is None else np.asarray(view, float) / np.linalg.norm(view)
    # an orthonormal frame with the world's up (y, or z if w is along y) kept up on screen
    up = np.array([0.0, 1.0, 0.0]) if abs(w[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(up, w)
    x /= np.linalg.norm(x)
    y = np.cross(w, x)
    P = np.stack([V @ x, V @ y], axis=1)
    depth = (V @ w)[F].mean(axis=1)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    shade = 0.35 + 0.65 * np.abs(fn @ w)
    vmax = float(np.percentile(d, 99)) if vmax is None else float(vmax)
    vmax = vmax if vmax > 0 else 1.0
    cmap = matplotlib.colormaps["inferno"]
    rgba = cmap(np.clip(d[F].mean(axis=1) / vmax, 0, 1))
    rgba[:, :3] *= shade[:, None]
    order = np.argsort(depth)  # far first
    fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100 * 0.8), dpi=100)
    ax.add_collection(PolyCollection(P[F[order]], facecolors=rgba[order], edgecolors="none",
                                     antialiased=False))
    ax.set_xlim(P[:, 0].min(), P[:, 0].max())
    ax.set_ylim(P[:, 1].min(), P[:, 1].max())
    ax.set_aspect("equal")
    ax.axis("off")
    sm = matplotlib.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(0, vmax))
    fig.colorbar(sm, ax=ax, fraction=0.04, label="distance (mm)")
    if title:
        ax.set_title(title, fontsize=10)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return path
