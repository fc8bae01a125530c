"""Carving of wrinkle furrows (Section 5.2) with the parameter model of Equation 1 (5.3).

Fine-scale wrinkles are carved into a *height image* (1 = untouched skin, lower
= deeper) along a direction field given at the mesh vertices. A second,
binary *occupancy image* (0 where the mesh maps and no furrow is near, 1
elsewhere) keeps furrows apart: no furrow may start where it is 1.

One furrow grows from a start point P, first along d and then along -d, by the
paper's seven steps:

1. d = the field at P, interpolated from the three vertices of P's triangle
   (barycentric); its length is the magnitude m.
2. N = N(m); n = min(n, N) (n starts at infinity for each of the two directions).
3. Rotate d by theta = r * theta_max * (1 - m), r uniform in (-1, 1).
4. Q = P + D(m) * d / |d|. If PQ meets another furrow of this field, Q becomes
   the first meeting point and n = 0 (so "the intersection point of two furrows
   becomes the endpoint of either"). Leaving the mapped mesh ends the furrow
   the same way.
5. Draw PQ into the height image with depth I(m) and width Wh(m).
6. Draw PQ into the occupancy image with value 1 and width Wo(m).
7. Stop if n = 0; else P = Q, n = n - 1, go to 1.

Start points: texels of the mapped mesh drawn at random (with a random offset
inside the texel) until ``max_failures`` draws in a row land on occupied texels,
then every texel still unoccupied, in row-major order. With ``wrap_u`` (a
cylindrical mapping) the u axis is periodic everywhere: point location,
crossing tests and drawing.

Equation 1 (lost from the paper's text; reconstructed as SPEC suggests, linear
ramps in m, every coefficient a scene parameter)::

    N     = round(n_min + (n_max - n_min) m)
    theta = r theta_max (1 - m),  r ~ U(-1, 1)
    D     = s (d_min  + (d_max  - d_min)  m)     [pixels]
    I     =    i_min  + (i_max  - i_min)  m
    Wh    = s (wh_min + (wh_max - wh_min) m)     [pixels]
    Wo    = s (wo_min + (wo_max - wo_min) m)     [pixels]

with s = size / reference_size (reference_size = 512 by default): the paper
says only the relative values matter, so the pixel lengths are given at 512 x
512 and scale with the image, and a 2048 map shows the same pattern sampled
finer. SPEC's starting point had theta_max = pi/3; looking at the hand, pi/4
gives straighter furrows and clearer diamond-shaped cells, so that is the
default.

Meeting test: every texel a furrow's core (width Wh, at least 1.42 px so a
core is 4-connected) covers is labelled with the furrow's id in a furrow-id
image; a segment is walked texel by texel (exact grid traversal) and stops at
the first texel labelled with another furrow. So a centre line never crosses
another furrow's centre line: furrows meet in T-junctions.

Depth combines by minimum (a texel keeps its deepest cut), so the furrow's own
overlapping segments do not deepen it. Cross-sections: ``profile = "flat"``
draws the paper's grey line (depth I across the width Wh, anti-aliased edges);
``"smooth"`` draws a cos^2 cross-section whose full width at half depth is Wh,
which bump-maps without the staircase of a flat line.
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
import dataclasses
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numba import njit

from skinwrinkles.core.checks import (check_array, check_choice, check_F, check_fields,
                                      check_number, check_UV, old_keywords)
from skinwrinkles.core.errors import ArgumentError, MeshError
from skinwrinkles.core.params import document_fields, param
from skinwrinkles.texture.quality import jacobian_scale
from skinwrinkles.texture.raster import corner_uv, triangle_index_image, uv_to_pixel
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap

__all__ = ["FurrowParams", "CarveResult", "InitialState", "equation1", "carve_furrows",
           "carve", "carve_fields", "carve_all", "superimpose", "normal_map",
           "combined_rows", "normal_map_rows",
           "texel_size_mm", "dominant_orientation", "pixels_per_mm", "seam_edges",
           "pattern_grid"]


@document_fields
@dataclass
class FurrowParams:
    """The ``[fine]`` section: furrow carving (Section 5.2) and Equation 1 (Section 5.3).

    Pixel lengths (d_*, wh_*, wo_*) are pixels of a ``reference_size`` image
    and scale with ``size``.
    """

    size: int = param(512, lo=16, hi=16384, doc="side of the height images in texels")
    n_min: float = param(2.0, lo=0, hi=1000, doc="N at m = 0: furrow segments to generate")
    n_max: float = param(30.0, lo=0, hi=1000, doc="N at m = 1")
    theta_max: float = param(math.pi / 4, lo=0, hi=math.pi,
                             doc="perturbation angle at m = 0 in radians (theta = r theta_max (1-m))")
    d_min: float = param(3.0, lo=0.1, hi=200, doc="segment length D at m = 0 (pixels at reference_size)")
    d_max: float = param(10.0, lo=0.1, hi=200, doc="segment length D at m = 1 (pixels)")
    i_min: float = param(0.15, lo=0, hi=1, doc="furrow depth I at m = 0 (height units, 1 = full)")
    i_max: float = param(0.6, lo=0, hi=1, doc="furrow depth I at m = 1")
    wh_min: float = param(1.5, lo=0.1, hi=100, doc="furrow width Wh at m = 0 (pixels)")
    wh_max: float = param(3.5, lo=0.1, hi=100, doc="furrow width Wh at m = 1 (pixels)")
    wo_min: float = param(6.0, lo=0.1, hi=400, doc="occupancy width Wo at m = 0 (pixels): furrow spacing")
    wo_max: float = param(16.0, lo=0.1, hi=400, doc="occupancy width Wo at m = 1 (pixels)")
    profile: str = param("smooth", choices=("flat", "smooth"),
                         doc="cross-section: flat (the paper's grey line) or smooth (cos^2)")
    max_failures: int = param(200, lo=1, hi=10**7,
                              doc="random start points that may fail in a row before the scan")
    reference_size: int = param(512, lo=16, hi=16384,
                                doc="image size at which the pixel lengths are given")
    pixel_scale: float = param(0.0, lo=0.0, hi=1000.0,
                               doc="pixel scale s of D, Wh, Wo; 0 = size / reference_size "
                                   "(multi-part carving sets it to match the first part in mm)")
    combine: str = param("sum", choices=("sum", "min"),
                         doc="superimposing the two fields: sum of depths or the deeper")
    r_fine: float = param(0.5, lo=0, hi=1, doc="modulation parameter r of fine wrinkles (Eq. 5)")
    bump_depth_mm: float = param(0.3, lo=0, hi=10,
                                 doc="physical depth of a full furrow (height 0), for normal maps")
    units: str = param("px", choices=("px", "mm"),
                       doc="lengths of Equation 1: px (d_*, wh_*, wo_*, pixels at reference_size) "
                           "or mm (d_*_mm, wh_*_mm, wo_*_mm on the skin, per triangle)")
    d_min_mm: float = param(0.3, lo=0.001, hi=100, doc="segment length D at m = 0, mm on the "
                                                       "skin (units = \"mm\")")
    d_max_mm: float = param(1.0, lo=0.001, hi=100, doc="segment length D at m = 1, mm")
    wh_min_mm: float = param(0.06, lo=0.001, hi=20, doc="furrow width Wh at m = 0, mm "
                                                        "(skin's primary lines: 0.05-0.2 mm)")
    wh_max_mm: float = param(0.15, lo=0.001, hi=20, doc="furrow width Wh at m = 1, mm")
    wo_min_mm: float = param(0.6, lo=0.001, hi=50, doc="occupancy width Wo at m = 0, mm "
                                                       "(the mean furrow spacing is about 0.55 Wo)")
    wo_max_mm: float = param(1.6, lo=0.001, hi=50, doc="occupancy width Wo at m = 1, mm")
    across_seams: bool = param(True, doc="a furrow that reaches a UV seam goes on in the chart "
                                         "on the other side (a mesh split at its seams: the "
                                         "file's UVs, an atlas); false: it ends there")
    pattern_texel_mm: float = param(0.0, lo=0.0, hi=100.0,
                                    doc="instead of pattern_size: the pattern grid's mean "
                                        "texel side on the skin, mm (its side is the mesh's "
                                        "mm per UV unit over this; 0 = use pattern_size)")
    pattern_size: int = param(0, lo=0, hi=16384,
                              doc="side of the grid the furrows are grown on (start points, "
                                  "meeting and occupancy tests); the height images of any size "
                                  "are drawn from their polylines, so every size shows the same "
                                  "pattern; 0 = grow them at the output size (as before)")

    def validate(self) -> None:
        """Check the values together (what a range per field cannot say).

        Raises
        ------
        ValueError
            Naming the first bad field and what it must be.
        """
        for a in ("n", "d", "i", "wh", "wo", "d_*_mm", "wh_*_mm", "wo_*_mm"):
            lo, hi = (a.replace("*", "min"), a.replace("*", "max")) if "*" in a else \
                (f"{a}_min", f"{a}_max")
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(f"fine.{lo} is larger than fine.{hi}")
        if 0 < self.pattern_size < 16:
            raise ValueError("fine.pattern_size must be 0 (the output size) or at least 16")

    def scale(self, size: int | None = None) -> float:
        """Pixel scale s of Equation 1's pixel lengths.

        Parameters
        ----------
        size : int, optional
            Image side in texels (default ``self.size``).

        Returns
        -------
        float
            ``size / reference_size``, or ``pixel_scale`` when set.

        Examples
        --------
        >>> FurrowParams().scale(1024)
        2.0
        """
        if self.pixel_scale > 0:
            return self.pixel_scale
        return (self.size if size is None else size) / self.reference_size


def equation1(m, params: FurrowParams | None = None, size: int | None = None, r=0.0) -> dict:
    """The six parameters of Equation 1 as functions of the magnitude m.

    Parameters
    ----------
    m : float or array in [0, 1]
    params : FurrowParams
    size : int, optional
        Image size (default ``params.size``); D, Wh, Wo are returned in its pixels.
    r : float or array in (-1, 1)
        The random factor of theta.

    Returns
    -------
    dict with keys N, theta, D, I, Wh, Wo.
    """
    p = FurrowParams() if params is None else params
    m = np.clip(np.asarray(m, dtype=np.float64), 0.0, 1.0)
    s = p.scale(size)
    lerp = lambda a, b: a + (b - a) * m  # noqa: E731
    return {"N": np.floor(lerp(p.n_min, p.n_max) + 0.5), "theta": r * p.theta_max * (1 - m),
            "D": s * lerp(p.d_min, p.d_max), "I": lerp(p.i_min, p.i_max),
            "Wh": s * lerp(p.wh_min, p.wh_max), "Wo": s * lerp(p.wo_min, p.wo_max)}


def _param_vector(p: FurrowParams, size: int, wrap: bool) -> np.ndarray:
    """Equation 1's coefficients for the kernel; lengths in pixels of ``size`` (units
    = "px") or in mm (units = "mm": the kernel multiplies them by each triangle's
    pixels per mm)."""
    if getattr(p, "units", "px") == "mm":
        lengths = [p.d_min_mm, p.d_max_mm, p.wh_min_mm, p.wh_max_mm, p.wo_min_mm, p.wo_max_mm]
    else:
        s = p.scale(size)
        lengths = [s * p.d_min, s * p.d_max, s * p.wh_min, s * p.wh_max, s * p.wo_min,
                   s * p.wo_max]
    d0, d1, wh0, wh1, wo0, wo1 = lengths
    return np.array([p.n_min, p.n_max, p.theta_max, d0, d1, p.i_min, p.i_max,
                     wh0, wh1, wo0, wo1,
                     1.0 if p.profile == "smooth" else 0.0, float(p.max_failures),
                     1.0 if wrap else 0.0], dtype=np.float64)


def pixels_per_mm(V: np.ndarray, F: np.ndarray, uv, size: int,
                  wrap_u: bool | None = None) -> np.ndarray:
    """Each triangle's texel density: pixels of a ``size`` map per mm on the skin.

    From the triangle's UV-to-3D Jacobian, isotropically: sqrt(pixel area / 3D area).
    A degenerate triangle (no area in 3D or in UV) gets the median of the others.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space.
    size : int
        Side of the image, texels.
    wrap_u : bool
        u wraps around (cylindrical mapping).

    Returns
    -------
    (m,) float64 ndarray
        Pixels per millimetre.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [10, 0, 0], [0, 10, 0]])
    >>> pixels_per_mm(V, np.array([[0, 1, 2]]), V[:, :2] / 10, 100).round(6).tolist()
    [10.0]
    """
    mm_per_uv = jacobian_scale(V, F, uv, wrap_u)     # 0: no 3D area; inf: no UV area
    ok = np.isfinite(mm_per_uv) & (mm_per_uv > 1e-300)
    out = np.zeros(len(mm_per_uv))
    out[ok] = float(size) / mm_per_uv[ok]
    fill = float(np.median(out[ok])) if ok.any() else 1.0
    out[~ok] = fill
    return out


def seam_edges(F: np.ndarray, weld: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The UV seams of a mesh split at them: each seam edge with its twin, and the charts.

    A seam edge is an edge of the split mesh with one triangle whose welded edge
    (the same two surface points) has a second triangle: the same edge's other UV
    copy. Edge ``k`` of triangle ``t`` joins corners ``k`` and ``k + 1``.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles of the split mesh.
    weld : (n,) int ndarray
        The welded (surface) vertex of each split vertex.

    Returns
    -------
    twins : (e, 4) int64 ndarray
        ``t, k, t2, k2``: the edge on one side and its twin on the other (both
        sides are listed, once from each).
    chart : (m,) int32 ndarray
        Each triangle's chart (connected piece of the split mesh).

    Examples
    --------
    Two triangles of a square, split along their diagonal:

    >>> F = np.array([[0, 1, 2], [3, 4, 5]])
    >>> twins, chart = seam_edges(F, np.array([0, 1, 2, 0, 2, 3]))
    >>> twins.tolist(), chart.tolist()
    ([[0, 2, 1, 0], [1, 0, 0, 2]], [0, 1])
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    F = np.asarray(F, dtype=np.int64)
    weld = np.asarray(weld, dtype=np.int64)
    m = len(F)
    n = int(F.max()) + 1 if m else 0
    rows = np.repeat(np.arange(m), 3)
    g = coo_matrix((np.ones(3 * m), (rows, F.ravel())), shape=(m, max(n, 1))).tocsr()
    _, lab = connected_components(g @ g.T, directed=False)
    chart = lab.astype(np.int32)
    u = F.ravel()
    v = np.roll(F, -1, axis=1).ravel()
    t_of = rows
    k_of = np.tile(np.arange(3), m)
    split_key = np.minimum(u, v) * n + np.maximum(u, v)
    _, inv_s, cnt_s = np.unique(split_key, return_inverse=True, return_counts=True)
    boundary = cnt_s[inv_s] == 1
    wu, wv = weld[u], weld[v]
    nw = int(weld.max()) + 1 if len(weld) else 0
    weld_key = np.minimum(wu, wv) * nw + np.maximum(wu, wv)
    cand = np.flatnonzero(boundary & (wu != wv))
    if len(cand) == 0:
        return np.zeros((0, 4), np.int64), chart
    keys = weld_key[cand]
    order = np.argsort(keys, kind="stable")
    cand, keys = cand[order], keys[order]
    uk, first, cnt = np.unique(keys, return_index=True, return_counts=True)
    pair = first[cnt == 2]                    # a manifold seam: exactly two copies
    h1, h2 = cand[pair], cand[pair + 1]
    ok = t_of[h1] != t_of[h2]
    h1, h2 = h1[ok], h2[ok]
    a = np.stack([t_of[h1], k_of[h1], t_of[h2], k_of[h2]], 1)
    b = np.stack([t_of[h2], k_of[h2], t_of[h1], k_of[h1]], 1)
    twins = np.concatenate([a, b])
    return twins[np.lexsort((twins[:, 1], twins[:, 0]))].astype(np.int64), chart


def _seam_tables(twins: np.ndarray, cxy: np.ndarray, F: np.ndarray, weld: np.ndarray,
                 W: int, H: int, reach: float = 0.0):
    """The kernel's seam tables: per seam edge its two pixel copies (A, B on this side,
    A2, B2 on the twin's, A2 the same surface point as A) and a mirror flag; and the
    texels each edge passes (CSR by texel key i * W + j)."""
    E = len(twins)
    sf = np.zeros((max(E, 1), 10))
    si = np.zeros((max(E, 1), 2), np.int64)
    if E == 0:
        return (sf[:0], si[:0], np.array([1, 1, 1], np.int64), np.zeros(2, np.int64),
                np.zeros(0, np.int64), np.zeros((1, 1), np.uint8))
    t, k, t2, k2 = twins.T
    A = cxy[t, k]
    B = cxy[t, (k + 1) % 3]
    wA = weld[F[t, k]]
    c0 = weld[F[t2, k2]] == wA               # the twin's corner k2 is A's surface point?
    A2 = np.where(c0[:, None], cxy[t2, k2], cxy[t2, (k2 + 1) % 3])
    B2 = np.where(c0[:, None], cxy[t2, (k2 + 1) % 3], cxy[t2, k2])

    def area(c):
        e1 = c[:, 1] - c[:, 0]
        e2 = c[:, 2] - c[:, 0]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    mir = np.sign(area(cxy[t])) != np.sign(area(cxy[t2]))
    sf[:, 0:2], sf[:, 2:4], sf[:, 4:6], sf[:, 6:8] = A, B, A2, B2
    sf[:, 8] = mir
    cen2 = cxy[t2].mean(axis=1)
    e2 = B2 - A2
    side = e2[:, 0] * (cen2[:, 1] - A2[:, 1]) - e2[:, 1] * (cen2[:, 0] - A2[:, 0])
    sf[:, 9] = np.where(side >= 0, 1.0, -1.0)          # the twin's triangle is on this side
    si[:, 0], si[:, 1] = t, t2
    length = np.linalg.norm(B - A, axis=1)
    steps = np.maximum(np.ceil(length / 0.5).astype(np.int64), 1) + 1
    e_of = np.repeat(np.arange(E), steps)
    start = np.repeat(np.cumsum(steps) - steps, steps)
    f = (np.arange(len(e_of)) - start) / (steps[e_of] - 1)
    p = A[e_of] + f[:, None] * (B - A)[e_of]
    # a coarse grid of cells (about half the reach a side) lists the edges each one holds
    cell = max(4, int(math.ceil(reach / 2.0)))
    Hc = -(-H // cell)
    Wc = -(-W // cell)
    i = np.clip(np.floor(p[:, 1]).astype(np.int64), 0, H - 1) // cell
    j = np.clip(np.floor(p[:, 0]).astype(np.int64), 0, W - 1) // cell
    key = i * Wc + j
    pairs = np.unique(np.stack([key, e_of], 1), axis=0)
    cnt = np.bincount(pairs[:, 0], minlength=Hc * Wc)
    cptr = np.zeros(Hc * Wc + 1, np.int64)
    np.cumsum(cnt, out=cptr[1:])
    # cells from which a segment's drawing may reach a seam (within ``reach`` texels)
    from scipy.ndimage import binary_dilation
    r = int(math.ceil(reach / cell))
    near = binary_dilation((cnt > 0).reshape(Hc, Wc), np.ones((2 * r + 1, 2 * r + 1), bool))
    return (sf, si, np.array([cell, Wc, Hc], np.int64), cptr, pairs[:, 1].astype(np.int64),
            near.astype(np.uint8))


# ---------------------------------------------------------------- compiled kernel

@njit(cache=True)
def _rand(state):
    # splitmix64: a tiny, seedable, resumable generator (identical across runs)
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _field_at(x, y, tri, cxy, fc, W, H, wrap):
    """Direction (dx, dy) in pixel axes at continuous pixel point (x, y); ok flag; the
    triangle of the point's texel."""
    i = int(math.floor(y))
    if i < 0 or i >= H:
        return 0.0, 0.0, False, -1
    j = int(math.floor(x))
    if wrap:
        j = j % W
    elif j < 0 or j >= W:
        return 0.0, 0.0, False, -1
    t = tri[i, j]
    if t < 0:
        return 0.0, 0.0, False, -1
    x0, y0 = cxy[t, 0, 0], cxy[t, 0, 1]
    x1, y1 = cxy[t, 1, 0], cxy[t, 1, 1]
    x2, y2 = cxy[t, 2, 0], cxy[t, 2, 1]
    if wrap:  # bring x next to the (unwrapped) triangle
        cx = (x0 + x1 + x2) / 3.0
        x = x + W * math.floor((cx - x) / W + 0.5)
    det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    b1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det
    b2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det
    b0 = 1.0 - b1 - b2
    # P may lie a little outside the triangle that owns its texel's centre
    b0 = max(b0, 0.0)
    b1 = max(b1, 0.0)
    b2 = max(b2, 0.0)
    sb = b0 + b1 + b2
    b0 /= sb
    b1 /= sb
    b2 /= sb
    # a line field's corners may disagree in sign (near a singularity): align corners
    # 1 and 2 with corner 0 so that opposite vectors of one line do not cancel
    # (a vector field's corners never disagree, so its result is unchanged)
    s1 = 1.0 if fc[t, 1, 0] * fc[t, 0, 0] + fc[t, 1, 1] * fc[t, 0, 1] >= 0.0 else -1.0
    s2 = 1.0 if fc[t, 2, 0] * fc[t, 0, 0] + fc[t, 2, 1] * fc[t, 0, 1] >= 0.0 else -1.0
    dx = b0 * fc[t, 0, 0] + s1 * b1 * fc[t, 1, 0] + s2 * b2 * fc[t, 2, 0]
    dy = b0 * fc[t, 0, 1] + s1 * b1 * fc[t, 1, 1] + s2 * b2 * fc[t, 2, 1]
    return dx, dy, True, t


@njit(cache=True)
def _walk(px, py, qx, qy, tri, fid, own, W, H, wrap, chart, cc):
    """Walk PQ texel by texel; return t in [0, 1] where it first meets another
    furrow or leaves the mesh (1.0 if neither), why it stopped (0 it did not,
    1 another furrow, 2 off the mesh, or off chart ``cc`` when ``cc >= 0``) and
    the texel where it stopped."""
    dx = qx - px
    dy = qy - py
    i = int(math.floor(py))
    j = int(math.floor(px))
    step_i = 1 if dy > 0 else -1
    step_j = 1 if dx > 0 else -1
    inf = 1e30
    if dx != 0.0:
        tdx = abs(1.0 / dx)
        nb = (j + 1.0) if dx > 0 else float(j)
        tmx = (nb - px) / dx
    else:
        tdx = inf
        tmx = inf
    if dy != 0.0:
        tdy = abs(1.0 / dy)
        nb = (i + 1.0) if dy > 0 else float(i)
        tmy = (nb - py) / dy
    else:
        tdy = inf
        tmy = inf
    t_enter = 0.0
    while True:
        # examine texel (i, j), entered at t_enter
        bad = 0
        jj = j
        if i < 0 or i >= H:
            bad = 2
        else:
            if wrap:
                jj = j % W
            elif j < 0 or j >= W:
                bad = 2
            if bad == 0:
                tt = tri[i, jj]
                if tt < 0:
                    bad = 2
                elif cc >= 0 and chart[tt] != cc:
                    bad = 2
                else:
                    f = fid[i, jj]
                    if f != -1 and f != own:
                        bad = 1
        if bad != 0:
            return t_enter, bad, i, jj
        if tmx < tmy:
            if tmx > 1.0:
                break
            t_enter = tmx
            tmx += tdx
            j += step_j
        else:
            if tmy > 1.0:
                break
            t_enter = tmy
            tmy += tdy
            i += step_i
    return 1.0, 0, i, j


@njit(cache=True)
def _seam_hit(px, py, qx, qy, bi, bj, W, H, cc, chart, sf, si, skey, sptr, sedge):
    """The seam edge of chart ``cc`` that PQ crosses first near texel (bi, bj) (in its
    cell of the seam grid ``skey`` = (cell, Wc, Hc), ``sptr``, ``sedge``, or a
    neighbouring one), and where along PQ (a fraction, up to a texel and a half past
    Q); (-1, 0) if none."""
    best = -1
    best_s = 1e30
    ex = qx - px
    ey = qy - py
    ll = math.sqrt(ex * ex + ey * ey)
    if ll <= 0.0:
        return -1, 0.0
    s_max = 1.0 + 1.5 / ll
    cell = skey[0]
    Wc = skey[1]
    Hc = skey[2]
    ci0 = bi // cell
    cj0 = bj // cell
    for di in range(-1, 2):
        for dj in range(-1, 2):
            ci = ci0 + di
            cj = cj0 + dj
            if ci < 0 or ci >= Hc or cj < 0 or cj >= Wc:
                continue
            c = ci * Wc + cj
            for q in range(sptr[c], sptr[c + 1]):
                e = sedge[q]
                if chart[si[e, 0]] != cc:
                    continue
                ax = sf[e, 0]
                ay = sf[e, 1]
                bx = sf[e, 2] - ax
                by = sf[e, 3] - ay
                den = ex * by - ey * bx
                if abs(den) < 1e-12:
                    continue
                wx = ax - px
                wy = ay - py
                s = (wx * by - wy * bx) / den
                lam = (wx * ey - wy * ex) / den
                if lam < -1e-9 or lam > 1.0 + 1e-9 or s <= 1e-9 or s > s_max:
                    continue
                if s < best_s:
                    best_s = s
                    best = e
    if best < 0:
        return -1, 0.0
    return best, best_s


@njit(cache=True)
def _seam_map(e, x, y, dx, dy, sf):
    """Point (x, y) on seam edge ``e`` and direction (dx, dy) in the twin chart's
    pixels: the similarity that takes the edge's copy A B onto the twin's A2 B2
    (its mirror image for a mirrored chart)."""
    ax = sf[e, 0]
    ay = sf[e, 1]
    bx = sf[e, 2] - ax
    by = sf[e, 3] - ay
    cx = sf[e, 6] - sf[e, 4]
    cy = sf[e, 7] - sf[e, 5]
    nb = bx * bx + by * by
    # w = (z - a) / (b - a), complex; z2 = a2 + w (b2 - a2) (conj(w) if mirrored)
    wx = ((x - ax) * bx + (y - ay) * by) / nb
    wy = ((y - ay) * bx - (x - ax) * by) / nb
    vx = (dx * bx + dy * by) / nb
    vy = (dy * bx - dx * by) / nb
    if sf[e, 8] > 0.5:
        wy = -wy
        vy = -vy
    x2 = sf[e, 4] + wx * cx - wy * cy
    y2 = sf[e, 5] + wx * cy + wy * cx
    d2x = vx * cx - vy * cy
    d2y = vx * cy + vy * cx
    nd = math.sqrt(d2x * d2x + d2y * d2y)
    if nd > 0.0:
        d2x /= nd
        d2y /= nd
    return x2, y2, d2x, d2y


@njit(cache=True, inline="always")
def _capsule(px, py, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, wrap, e,
             sf):  # pragma: no cover (compiled)
    """Draw capsule PQ: depth into height (min), own id into fid (core), 1 into occ (Wo);
    with e >= 0 only the texels of seam edge ``e``'s strip in the twin chart (``sf``:
    :func:`_in_strip`). Inlined: a constant e = -1 takes the test out of the loop."""
    rh = 0.5 * wh
    rcore = max(rh, 0.71)          # a core at least this wide is 4-connected
    rprof = wh if smooth else rh + 0.5
    ro = 0.5 * wo
    rmax = max(max(rprof, rcore), ro)
    xmin = int(math.floor(min(px, qx) - rmax - 0.5))
    xmax = int(math.ceil(max(px, qx) + rmax - 0.5))
    ymin = max(int(math.floor(min(py, qy) - rmax - 0.5)), 0)
    ymax = min(int(math.ceil(max(py, qy) + rmax - 0.5)), H - 1)
    if not wrap:
        xmin = max(xmin, 0)
        xmax = min(xmax, W - 1)
    if wrap and xmax - xmin >= W:  # never draw one column twice
        xmax = xmin + W - 1
    ex = qx - px
    ey = qy - py
    ll = ex * ex + ey * ey
    rmax2 = rmax * rmax
    ro2 = ro * ro
    rin = max(rprof, rcore)
    rin2 = rin * rin
    for i in range(ymin, ymax + 1):
        cy = i + 0.5
        for j in range(xmin, xmax + 1):
            cx = j + 0.5
            if ll > 0.0:
                t = ((cx - px) * ex + (cy - py) * ey) / ll
                t = min(max(t, 0.0), 1.0)
            else:
                t = 0.0
            ddx = cx - (px + t * ex)
            ddy = cy - (py + t * ey)
            d2 = ddx * ddx + ddy * ddy
            if d2 > rmax2:
                continue
            if e >= 0 and not _in_strip(cx, cy, e, sf, 1.0):
                continue
            jj = j % W if wrap else j
            if d2 <= ro2:
                occ[i, jj] = 1
            if d2 > rin2:
                continue                # only the occupancy reaches this far
            d = math.sqrt(d2)
            if d <= rcore and fid[i, jj] == -1:
                fid[i, jj] = own
            if d < rprof:
                if smooth:
                    c = math.cos(0.5 * math.pi * d / wh)
                    v = 1.0 - depth * c * c
                else:
                    cov = min(rh + 0.5 - d, 1.0)
                    v = 1.0 - depth * cov
                if v < height[i, jj]:
                    height[i, jj] = v




#: no seam strip (``_capsule``'s e = -1 never reads it)
_NO_STRIP = np.zeros((1, 10))


@njit(cache=True)
def _draw(px, py, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, wrap):
    """Draw capsule PQ: depth into height (min), own id into fid (core), 1 into occ (Wo)."""
    _capsule(px, py, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, wrap, -1,
             _NO_STRIP)


@njit(cache=True)
def _occupy_disk(px, py, r, occ, W, H, wrap):
    r2 = r * r
    for i in range(max(int(math.floor(py - r - 0.5)), 0), min(int(math.ceil(py + r - 0.5)), H - 1) + 1):
        for j in range(int(math.floor(px - r - 0.5)), int(math.ceil(px + r - 0.5)) + 1):
            if not wrap and (j < 0 or j >= W):
                continue
            dx = j + 0.5 - px
            dy = i + 0.5 - py
            if dx * dx + dy * dy <= r2:
                occ[i, j % W] = 1


@njit(cache=True)
def _grow(sx, sy, tri, cxy, fc, height, fid, occ, own, prm, state, segs, nseg, W, H, geo):
    """Grow one furrow from (sx, sy) both ways; returns the new segment count.

    ``geo``: (tsc, chart, use_chart, sf, si, skey, sptr, sedge): each triangle's
    multiplier of the lengths (1 for pixel lengths, pixels per mm for mm lengths),
    its chart, whether a furrow stays in its chart, and the seam tables
    (:func:`_seam_tables`) through which a furrow that reaches a seam goes on in the
    twin chart.
    """
    tsc, chart, use_chart, sf, si, skey, sptr, sedge, near = geo
    n_min, n_max, th_max = prm[0], prm[1], prm[2]
    d_min, d_max, i_min, i_max = prm[3], prm[4], prm[5], prm[6]
    wh_min, wh_max, wo_min, wo_max = prm[7], prm[8], prm[9], prm[10]
    smooth = prm[11] > 0.5
    wrap = prm[13] > 0.5
    n_seam = sf.shape[0]
    for side in range(2):
        sign = 1.0 if side == 0 else -1.0
        px = sx
        py = sy
        ox = sx                           # where the next segment is drawn from
        oy = sy
        crossed = False                   # the last step ended at a seam
        cdx = 0.0
        cdy = 0.0
        n = 1 << 60                       # "initialised to infinity"
        while True:
            dx, dy, ok, t = _field_at(px, py, tri, cxy, fc, W, H, wrap)   # step 1
            if not ok:
                break
            m = math.sqrt(dx * dx + dy * dy)
            sc = tsc[t]
            if m < 1e-12:
                # no direction here: nothing to carve, but keep other starts Wo(0) away
                _occupy_disk(px, py, 0.5 * wo_min * sc, occ, W, H, wrap)
                break
            dx = sign * dx / m
            dy = sign * dy / m
            if crossed and dx * cdx + dy * cdy < 0.0:
                # the twin chart's field points the other way (a line field, a mirror)
                sign = -sign
                dx = -dx
                dy = -dy
            m = min(m, 1.0)
            nn = int(math.floor(n_min + (n_max - n_min) * m + 0.5))     # step 2
            if nn < n:
                n = nn
            r = 2.0 * _rand(state) - 1.0                                 # step 3
            th = r * th_max * (1.0 - m)
            c = math.cos(th)
            s = math.sin(th)
            dx, dy = c * dx - s * dy, s * dx + c * dy
            D = (d_min + (d_max - d_min) * m) * sc                       # step 4
            qx = px + D * dx
            qy = py + D * dy
            cc = chart[t] if use_chart else -1
            tw, code, bi, bj = _walk(px, py, qx, qy, tri, fid, own, W, H, wrap, chart, cc)
            e = -1
            if code == 2 and n_seam > 0:
                e, se = _seam_hit(px, py, qx, qy, bi, bj, W, H, cc, chart, sf, si,
                                  skey, sptr, sedge)
            if e >= 0:
                qx = px + se * (qx - px)
                qy = py + se * (qy - py)
            elif code != 0:
                qx = px + tw * (qx - px)
                qy = py + tw * (qy - py)
                n = 0
            depth = i_min + (i_max - i_min) * m                          # steps 5, 6
            wh = (wh_min + (wh_max - wh_min) * m) * sc
            wo = (wo_min + (wo_max - wo_min) * m) * sc
            _draw(ox, oy, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, wrap)
            if nseg < segs.shape[0]:
                segs[nseg, 0] = ox
                segs[nseg, 1] = oy
                segs[nseg, 2] = qx
                segs[nseg, 3] = qy
                segs[nseg, 4] = own
                segs[nseg, 5] = depth
                segs[nseg, 6] = wh
                segs[nseg, 7] = -1.0
                nseg += 1
            if n_seam > 0:
                ii = int(math.floor(oy)) // skey[0]
                jj = int(math.floor(ox)) // skey[0]
                if 0 <= ii < near.shape[0] and 0 <= jj < near.shape[1] and near[ii, jj] != 0:
                    # the drawing reaches a seam: draw it on the other side too, through
                    # each nearby seam edge's map, clipped to that edge's strip there
                    nseg = _ghosts(ox, oy, qx, qy, cc, depth, wh, wo, smooth, height, fid, occ,
                                   own, W, H, chart, sf, si, skey, sptr, sedge, segs, nseg)
            if n == 0:                                                   # step 7
                break
            crossed = False
            if e >= 0:
                # across the seam: the same surface point and direction in the twin chart
                x2, y2, d2x, d2y = _seam_map(e, qx, qy, dx, dy, sf)
                c2 = chart[si[e, 1]]
                found = False
                for kk in range(5):           # the first texel of the twin chart along d2
                    tx = x2 + 0.3 * kk * d2x
                    ty = y2 + 0.3 * kk * d2y
                    ii = int(math.floor(ty))
                    jj = int(math.floor(tx))
                    if 0 <= ii < H and 0 <= jj < W:
                        t2 = tri[ii, jj]
                        if t2 >= 0 and chart[t2] == c2:
                            f2 = fid[ii, jj]
                            if f2 != -1 and f2 != own:
                                break         # a furrow on the other side: they meet there
                            found = True
                            px = tx
                            py = ty
                            break
                if not found:
                    break
                ox = x2
                oy = y2
                cdx = d2x
                cdy = d2y
                crossed = True
                n -= 1
                continue
            px = qx
            py = qy
            if wrap:
                px = px % W
            ox = px
            oy = py
            n -= 1
    return nseg


@njit(cache=True)
def _in_strip(cx, cy, e, sf, scale):
    """Texel centre (cx, cy) lies on the twin's side of seam edge ``e``'s copy A2 B2,
    within the edge's span (coordinates of sf times ``scale``)."""
    ax = sf[e, 4] * scale
    ay = sf[e, 5] * scale
    ex = sf[e, 6] * scale - ax
    ey = sf[e, 7] * scale - ay
    wx = cx - ax
    wy = cy - ay
    if (ex * wy - ey * wx) * sf[e, 9] < 0.0:
        return False
    lam = (wx * ex + wy * ey) / (ex * ex + ey * ey)
    return -0.02 <= lam <= 1.02


@njit(cache=True)
def _draw_clipped(px, py, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, e, sf):
    """:func:`_draw` restricted to the texels of seam edge ``e``'s strip in the twin chart."""
    _capsule(px, py, qx, qy, height, fid, occ, own, depth, wh, wo, smooth, W, H, False, e, sf)


@njit(cache=True)
def _pt_seg_d2(x, y, ax, ay, bx, by):
    """Squared distance from point (x, y) to segment A B."""
    ex = bx - ax
    ey = by - ay
    ll = ex * ex + ey * ey
    t = 0.0
    if ll > 0.0:
        t = min(max(((x - ax) * ex + (y - ay) * ey) / ll, 0.0), 1.0)
    dx = x - (ax + t * ex)
    dy = y - (ay + t * ey)
    return dx * dx + dy * dy


@njit(cache=True)
def _ghosts(ox, oy, qx, qy, cc, depth, wh, wo, smooth, height, fid, occ, own, W, H, chart,
            sf, si, skey, sptr, sedge, segs, nseg):
    """Draw segment O Q across every seam edge of chart ``cc`` its drawing reaches, in the
    twin chart (recorded as segments whose column 7 is the edge)."""
    rmax = max(max(wh, 0.71), 0.5 * wo) + 1.0
    x0 = max(int(math.floor(min(ox, qx) - rmax)), 0)
    x1 = min(int(math.floor(max(ox, qx) + rmax)), W - 1)
    y0 = max(int(math.floor(min(oy, qy) - rmax)), 0)
    y1 = min(int(math.floor(max(oy, qy) + rmax)), H - 1)
    found = np.empty(256, np.int64)
    nf = 0
    cell = skey[0]
    Wc = skey[1]
    for ci in range(y0 // cell, y1 // cell + 1):
        for cj in range(x0 // cell, x1 // cell + 1):
            c = ci * Wc + cj
            for q in range(sptr[c], sptr[c + 1]):
                e = sedge[q]
                if cc >= 0 and chart[si[e, 0]] != cc:
                    continue
                dup = False
                for k in range(nf):
                    if found[k] == e:
                        dup = True
                        break
                if dup or nf >= 256:
                    continue
                # only an edge the drawing reaches
                d2 = min(min(_pt_seg_d2(sf[e, 0], sf[e, 1], ox, oy, qx, qy),
                             _pt_seg_d2(sf[e, 2], sf[e, 3], ox, oy, qx, qy)),
                         min(_pt_seg_d2(ox, oy, sf[e, 0], sf[e, 1], sf[e, 2], sf[e, 3]),
                             _pt_seg_d2(qx, qy, sf[e, 0], sf[e, 1], sf[e, 2], sf[e, 3])))
                if d2 > rmax * rmax:
                    continue
                found[nf] = e
                nf += 1
    for k in range(nf):
        e = found[k]
        gx0, gy0, _, _ = _seam_map(e, ox, oy, 0.0, 0.0, sf)
        gx1, gy1, _, _ = _seam_map(e, qx, qy, 0.0, 0.0, sf)
        _draw_clipped(gx0, gy0, gx1, gy1, height, fid, occ, own, depth, wh, wo, smooth, W, H,
                      e, sf)
        if nseg < segs.shape[0]:
            segs[nseg, 0] = gx0
            segs[nseg, 1] = gy0
            segs[nseg, 2] = gx1
            segs[nseg, 3] = gy1
            segs[nseg, 4] = own
            segs[nseg, 5] = depth
            segs[nseg, 6] = wh
            segs[nseg, 7] = e
            nseg += 1
    return nseg


@njit(cache=True, nogil=True)
def _kth_mapped(tri, rowcum, k):
    """Row and column of the k-th mapped texel in row-major order (rowcum: mapped
    texels before each row), without a (size^2) list of the mapped texels."""
    lo = 0
    hi = rowcum.shape[0] - 1            # rowcum[lo] <= k < rowcum[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if rowcum[mid] <= k:
            lo = mid
        else:
            hi = mid
    i = lo
    left = k - rowcum[i]
    W = tri.shape[1]
    for j in range(W):
        if tri[i, j] >= 0:
            if left == 0:
                return i, j
            left -= 1
    return i, W - 1                     # (not reached: rowcum counts this row)


@njit(cache=True, nogil=True)
def _carve_kernel(tri, cxy, fc, height, fid, occ, rowcum, prm, state, ctl, segs, starts,
                  max_new, geo):
    """Carve up to ``max_new`` furrows, resuming from ``ctl``.

    ctl: [phase (0 random, 1 scan, 2 done), failures in a row, scan position (a
    row-major texel index), segments used, furrows started, furrows started at random].
    The random draws pick the k-th mapped texel (rowcum: mapped texels before each
    row); the scan visits the mapped texels in row-major order.
    """
    H, W = tri.shape
    max_failures = int(prm[12])
    new = 0
    k = rowcum[H]
    n_tex = H * W
    while new < max_new and ctl[0] < 2:
        if ctl[0] == 0:
            if k == 0:
                ctl[0] = 1
                ctl[5] = ctl[4]
                continue
            i, j = _kth_mapped(tri, rowcum, min(int(_rand(state) * k), k - 1))
            if occ[i, j] != 0:
                ctl[1] += 1
                if ctl[1] >= max_failures:
                    ctl[0] = 1
                    ctl[5] = ctl[4]
                continue
            ctl[1] = 0
            sx = j + _rand(state)
            sy = i + _rand(state)
        else:
            found = False
            while ctl[2] < n_tex:
                idx = ctl[2]
                ctl[2] += 1
                i = idx // W
                j = idx % W
                if tri[i, j] >= 0 and occ[i, j] == 0:
                    found = True
                    break
            if not found:
                ctl[0] = 2
                break
            sx = j + 0.5
            sy = i + 0.5
        own = ctl[4]
        starts[own, 0] = sx
        starts[own, 1] = sy
        occ[i, j] = 1                       # the start texel is taken even if no segment is drawn
        ctl[3] = _grow(sx, sy, tri, cxy, fc, height, fid, occ, own, prm, state, segs, ctl[3], W, H,
                       geo)
        ctl[4] += 1
        new += 1


@njit(cache=True, nogil=True)
def _carve_seeds(tri, cxy, fc, height, fid, occ, prm, state, ctl, segs, starts, seeds, geo):
    """Grow a furrow from each given start point first (whatever the occupancy)."""
    H, W = tri.shape
    wrap = prm[13] > 0.5
    for s in range(seeds.shape[0]):
        sx = seeds[s, 0]
        sy = seeds[s, 1]
        i = int(math.floor(sy))
        j = int(math.floor(sx))
        if i < 0 or i >= H:
            continue
        if wrap:
            j = j % W
        elif j < 0 or j >= W:
            continue
        if tri[i, j] < 0 or fid[i, j] != -1:
            continue                         # off the mesh, or on a furrow already
        own = ctl[4]
        starts[own, 0] = sx
        starts[own, 1] = sy
        occ[i, j] = 1
        ctl[3] = _grow(sx, sy, tri, cxy, fc, height, fid, occ, own, prm, state, segs, ctl[3], W, H,
                       geo)
        ctl[4] += 1


@njit(cache=True, nogil=True)
def _draw_heights(segs, scale, height, smooth, wrap, sf):
    """Draw the furrows' height profiles from their segments (pixels of another grid,
    times ``scale``), each texel keeping its deepest cut (so the order does not matter);
    a segment drawn across a seam (column 7: its seam edge in ``sf``) is clipped to the
    edge's strip."""
    H, W = height.shape
    for k in range(segs.shape[0]):
        e = int(segs[k, 7])
        px = segs[k, 0] * scale
        py = segs[k, 1] * scale
        qx = segs[k, 2] * scale
        qy = segs[k, 3] * scale
        depth = segs[k, 5]
        wh = segs[k, 6] * scale
        rh = 0.5 * wh
        rprof = wh if smooth else rh + 0.5
        xmin = int(math.floor(min(px, qx) - rprof - 0.5))
        xmax = int(math.ceil(max(px, qx) + rprof - 0.5))
        ymin = max(int(math.floor(min(py, qy) - rprof - 0.5)), 0)
        ymax = min(int(math.ceil(max(py, qy) + rprof - 0.5)), H - 1)
        if not wrap:
            xmin = max(xmin, 0)
            xmax = min(xmax, W - 1)
        if wrap and xmax - xmin >= W:
            xmax = xmin + W - 1
        ex = qx - px
        ey = qy - py
        ll = ex * ex + ey * ey
        r2 = rprof * rprof
        for i in range(ymin, ymax + 1):
            cy = i + 0.5
            for j in range(xmin, xmax + 1):
                cx = j + 0.5
                if ll > 0.0:
                    t = ((cx - px) * ex + (cy - py) * ey) / ll
                    t = min(max(t, 0.0), 1.0)
                else:
                    t = 0.0
                ddx = cx - (px + t * ex)
                ddy = cy - (py + t * ey)
                d2 = ddx * ddx + ddy * ddy
                if d2 >= r2:
                    continue
                if e >= 0 and not _in_strip(cx, cy, e, sf, scale):
                    continue
                d = math.sqrt(d2)
                if smooth:
                    c = math.cos(0.5 * math.pi * d / wh)
                    v = 1.0 - depth * c * c
                else:
                    cov = min(rh + 0.5 - d, 1.0)
                    v = 1.0 - depth * cov
                jj = j % W if wrap else j
                if v < height[i, jj]:
                    height[i, jj] = v


# ---------------------------------------------------------------- Python API

@dataclass
class InitialState:
    """A carving's starting state (Section 5.4): images already carved elsewhere.

    Attributes
    ----------
    height : (size, size) float ndarray
        Heights carved before, 1 = untouched skin.
    occupancy : (size, size) bool ndarray
        Where no furrow may start.
    carved : (size, size) bool ndarray
        Texels that belong to furrows carved before (a new furrow stops where
        it meets them).
    seeds : (k, 2) float ndarray or None
        Pixel points (x = column, y = row) where furrows are grown first,
        before the random start points, whatever the occupancy there (to
        continue furrows cut at the other part's edge).
    """

    height: np.ndarray
    occupancy: np.ndarray
    carved: np.ndarray
    seeds: np.ndarray | None = None


@dataclass
class CarveResult:
    """One field's carving.

    Attributes
    ----------
    height : (size, size) float32 ndarray
        In [0, 1], 1 = untouched skin, row 0 at v = 1. Float32: each texel is the
        float64 profile's minimum rounded once (the drawing only takes minima), 256
        times finer than a 16-bit map's step, in half a float64 image's memory.
    occupancy : (size, size) bool ndarray
        Where no furrow may start.
    furrow_id : (size, size) int32 ndarray
        The furrow whose core covers each texel (-1 none, -2 carried over
        from an initial state).
    segments : (k, 8) float64 ndarray
        x0, y0, x1, y1 (pixels, x = column, y = row), furrow id, depth I, width Wh
        (pixels) of each segment, and -1 or, for a segment drawn on across a UV seam
        (clipped to the seam's strip on the other side), the seam edge: the height
        image can be drawn from them at any size.
    starts : (f, 2) float64 ndarray
        Each furrow's start point (pixels): first the seeded ones, then the
        random ones, then those of the scan.
    mask : (size, size) bool ndarray
        Where the mesh maps.
    seconds : float
        Carving time, seconds.
    random_furrows, seeded_furrows : int
        How many furrows started at random points and at the initial state's seeds.
    """

    height: np.ndarray
    occupancy: np.ndarray
    furrow_id: np.ndarray
    segments: np.ndarray
    starts: np.ndarray
    mask: np.ndarray
    seconds: float = 0.0
    random_furrows: int = 0
    seeded_furrows: int = 0

    @property
    def n_furrows(self) -> int:
        """int: the number of furrows carved."""
        return int(len(self.starts))


def _seed_state(seed: int, k: int = 0) -> np.ndarray:
    return np.random.SeedSequence([int(seed), int(k)]).generate_state(1, np.uint64)


def _geometry(p: FurrowParams, uv, F, cxy, grid: int, wrap_u: bool, V, seams, tri):
    """The kernel's ``geo`` tuple (see :func:`_grow`) for a carving on a ``grid`` map."""
    m = len(F)
    if getattr(p, "units", "px") == "mm":
        if V is None:
            raise ArgumentError("fine.units = \"mm\" needs the vertex positions", place="V",
                                fix="give V (mm) to carve_furrows, carve, carve_all or "
                                    "carve_fields")
        tsc = pixels_per_mm(V, F, TextureSpace(uv=uv, wrap_u=wrap_u), grid)
    else:
        tsc = np.ones(m)
    if seams is None or wrap_u:
        chart = np.zeros(m, np.int32)
        sf, si, skey, sptr, sedge = (np.zeros((0, 10)), np.zeros((0, 2), np.int64),
                                     np.array([1, 1, 1], np.int64), np.zeros(2, np.int64),
                                     np.zeros(0, np.int64))
        return (tsc, chart, False, sf, si, skey, sptr, sedge, np.zeros((1, 1), np.uint8))
    twins, chart, weld = seams
    prm = _param_vector(p, grid, wrap_u)
    reach = float(tsc.max()) * (max(prm[8], 0.5 * prm[10]) + prm[4]) + 3.0
    sf, si, skey, sptr, sedge, near = _seam_tables(twins, cxy, F, weld, grid, grid, reach)
    return (tsc, np.ascontiguousarray(chart, dtype=np.int32), True, sf, si, skey, sptr, sedge,
            near)


def _seams_of(F, weld):
    """(twins, chart, weld) for the kernel, or None without a weld."""
    if weld is None:
        return None
    weld = np.asarray(weld, dtype=np.int64)
    twins, chart = seam_edges(F, weld)
    return twins, chart, weld


def carve(uv: np.ndarray, faces: np.ndarray, field: np.ndarray, size: int, seed: int = 0,
          params: FurrowParams | None = None, wrap_u: bool | None = None,
          init: InitialState | None = None, progress: Callable[[float], None] | None = None,
          stream: int = 0, raster=None, mask=None, V: np.ndarray | None = None,
          weld: np.ndarray | None = None, seams=None) -> CarveResult:
    """Carve the furrows of one direction field (Section 5.2); all the details.

    With ``params.pattern_size`` set (and no ``init``), the furrows are grown on a
    map of that side and the height image of ``size`` is drawn from their segments,
    so every ``size`` shows the same pattern; the result's ``occupancy`` and
    ``furrow_id`` are then those of the pattern's grid, its segments and starts in
    pixels of ``size``.

    Parameters
    ----------
    uv : (n, 2) float
        Texture coordinates in [0, 1]^2, v up.
    faces : (m, 3) int
    field : (n, 2) float
        Direction vectors in texture space (u, v); their length is m in [0, 1]
        (longer vectors count as m = 1).
    size : int
        Side of the images.
    seed : int
        Same seed (and ``stream``), same bytes.
    params : FurrowParams, optional
    wrap_u : bool
        u is periodic (cylindrical mapping).
    init : InitialState, optional
        Start from these images (multi-part carving) instead of blank ones.
    progress : callable, optional
        Called with the fraction of the mapped texels occupied so far.
    stream : int
        Which random stream of ``seed`` to use (the field's index).
    raster : int32 ndarray, optional
        A precomputed :func:`skinwrinkles.texture.raster.triangle_index_image` of (uv,
        faces) on the grid the furrows grow on (``pattern_size``, else ``size``).
    mask : (size, size) bool, optional
        Where the mesh maps at ``size``, precomputed (several fields share one; it is
        the result's ``mask``).
    V : (n, 3) float ndarray, optional
        Vertex positions, mm: needed for ``units = "mm"`` (each triangle's pixels per mm).
    weld : (n,) int ndarray, optional
        For a mesh split at its UV seams, the surface vertex of each vertex: a furrow
        that reaches a seam goes on from the same surface point in the other chart.
    seams : tuple, optional
        ``(twins, chart, weld)`` precomputed from ``weld`` (:func:`seam_edges`).

    Returns
    -------
    CarveResult
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    p = FurrowParams() if params is None else params
    size = int(size)
    uv = np.asarray(uv, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    fv = np.asarray(field, dtype=np.float64)
    if fv.shape != (len(uv), 2):
        raise ValueError(f"field must be (n, 2) with n = {len(uv)}, got {fv.shape}")
    if not (np.isfinite(fv).all() and np.isfinite(uv).all()):
        raise MeshError("the texture coordinates or the direction field contain NaN or infinity",
                        place="carving", fix="check the mapping and the [[field]] vectors")
    t0 = time.perf_counter()
    grid = pattern_grid(p, size, init is not None)
    tri = triangle_index_image(uv, F, grid, wrap_u) if raster is None else raster
    cxy = np.ascontiguousarray(uv_to_pixel(corner_uv(uv, F, wrap_u), grid))
    # directions in pixel axes: x = +u, y = -v (rows go down)
    fc = np.ascontiguousarray(np.stack([fv[:, 0], -fv[:, 1]], 1)[F])
    if seams is None and weld is not None and getattr(p, "across_seams", True):
        seams = _seams_of(F, weld)
    geo = _geometry(p, uv, F, cxy, grid, wrap_u, V, seams, tri)
    if grid == size:
        mask = (tri >= 0) if mask is None else mask
        gmask = mask
    else:
        gmask = tri >= 0
    if init is None:
        height = np.ones((grid, grid), np.float32)    # (see CarveResult.height)
        occ = (~gmask).astype(np.uint8)
        fid = np.full((grid, grid), -1, np.int32)
    else:
        height = np.array(init.height, dtype=np.float32, copy=True)
        occ = (np.asarray(init.occupancy, bool) | ~gmask).astype(np.uint8)
        fid = np.where(np.asarray(init.carved, bool), -2, -1).astype(np.int32)
    # mapped texels before each row: the k-th mapped texel is found from it (the
    # kernel needs no list of the mapped texels, which cost 8 bytes a texel)
    rowcum = np.zeros(grid + 1, np.int64)
    np.cumsum(np.count_nonzero(gmask, axis=1), out=rowcum[1:])
    n_mapped = int(rowcum[-1])
    n_unmapped = grid * grid - n_mapped
    prm = _param_vector(p, grid, wrap_u)
    state = _seed_state(seed, stream)
    ctl = np.zeros(6, np.int64)
    per_furrow = 2 * (int(p.n_max) + 2) * (8 if geo[2] else 1)
    chunk = 64
    segs = np.zeros((4096, 8))
    starts = np.zeros((1024, 2))
    t_report = t0
    if init is not None and init.seeds is not None and len(init.seeds):
        seeds = np.ascontiguousarray(np.asarray(init.seeds, dtype=np.float64).reshape(-1, 2))
        need = len(seeds)
        starts = np.zeros((need + 1024, 2))
        segs = np.zeros((need * per_furrow + 4096, 8))
        _carve_seeds(tri, cxy, fc, height, fid, occ, prm, state, ctl, segs, starts, seeds, geo)
    n_seeded = int(ctl[4])
    while ctl[0] < 2:
        need = ctl[3] + chunk * per_furrow
        if need > len(segs):
            segs = np.concatenate([segs, np.zeros((max(need, 2 * len(segs)) - len(segs), 8))])
        if ctl[4] + chunk > len(starts):
            starts = np.concatenate([starts, np.zeros((len(starts) + chunk, 2))])
        _carve_kernel(tri, cxy, fc, height, fid, occ, rowcum, prm, state, ctl, segs, starts, chunk,
                      geo)
        now = time.perf_counter()
        if progress is not None and (now - t_report > 0.1 or ctl[0] == 2):
            t_report = now     # (counting occupied texels costs a pass over the image)
            # every unmapped texel is occupied: the rest are the mapped ones taken
            taken = np.count_nonzero(occ) - n_unmapped
            progress(taken / n_mapped if n_mapped else 1.0)
    n = int(ctl[4])
    segs = segs[:ctl[3]].copy()
    starts = starts[:n].copy()
    if grid != size:               # the same furrows, drawn at the output's resolution
        scale = size / grid
        del height
        height = np.ones((size, size), np.float32)
        _draw_heights(segs, scale, height, p.profile == "smooth", bool(wrap_u), geo[3])
        segs[:, [0, 1, 2, 3, 6]] *= scale
        starts *= scale
        if mask is None:
            mask = triangle_index_image(uv, F, size, wrap_u) >= 0
    return CarveResult(height=height, occupancy=occ.view(np.bool_), furrow_id=fid,
                       segments=segs, starts=starts, mask=mask,
                       seconds=time.perf_counter() - t0,
                       random_furrows=int(ctl[5]) - n_seeded, seeded_furrows=n_seeded)


def pattern_grid(params: FurrowParams, size: int, multipart: bool = False) -> int:
    """The side of the map the furrows grow on for an output of ``size``.

    Parameters
    ----------
    params : FurrowParams
        Its ``pattern_size`` (0: the output size).
    size : int
        The output's side, texels.
    multipart : bool
        A carving that starts from another part's images (always at ``size``).

    Returns
    -------
    int
        ``params.pattern_size`` if set (and not multipart), else ``size``.

    Examples
    --------
    >>> pattern_grid(FurrowParams(pattern_size=512), 2048), pattern_grid(FurrowParams(), 2048)
    (512, 2048)
    """
    ps = int(getattr(params, "pattern_size", 0) or 0)
    return size if ps <= 0 or multipart else ps


@old_keywords(uv="UV", faces="F")
def carve_furrows(UV: np.ndarray, F: np.ndarray, field: np.ndarray, size: int,
                  seed: int = 0, params: FurrowParams | None = None,
                  wrap_u: bool | None = None, V: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Carve one direction field's furrows into a height image (Section 5.2).

    Parameters
    ----------
    UV : (n, 2) float ndarray
        Texture coordinates of the vertices, texture space ([0, 1]^2, v up).
        (The old keyword ``uv=`` still works.)
    F : (m, 3) int ndarray
        Triangles, indices into UV. (The old keyword ``faces=`` still works.)
    field : (n, 2) float ndarray
        Direction vectors in texture space (u, v), one per vertex; their length
        is the magnitude m in [0, 1] (longer vectors count as m = 1).
    size : int
        Side of the square images, texels (at least 1; Equation 1's pixel
        lengths scale with ``size / params.reference_size``).
    seed : int
        Random seed: the same seed gives the same bytes.
    params : FurrowParams, optional
        Equation 1's coefficients (the ``[fine]`` table); its own ``size`` is
        not used, the argument is.
    wrap_u : bool
        u wraps around (a cylindrical mapping).
    V : (n, 3) float ndarray, optional
        Vertex positions, mm: needed for ``params.units = "mm"``.

    Returns
    -------
    height : (size, size) float32 ndarray
        In [0, 1], 1 = untouched skin, lower = deeper; row 0 is v = 1.
    occupancy : (size, size) bool ndarray
        Where no new furrow may start (near a furrow, or off the mesh).

    Raises
    ------
    ArgumentError
        (a ValueError) for arrays of the wrong shape, indices out of range,
        NaN, a size below 1 or parameters out of their ranges.

    Examples
    --------
    >>> UV = np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3]])
    >>> h, occ = carve_furrows(UV, F, np.tile([0.5, 0.0], (4, 1)), 64)
    >>> h.shape, occ.dtype, bool(h.min() < 1.0)
    ((64, 64), dtype('bool'), True)
    """
    ts = as_texture_space(UV, wrap_u)
    UV, F, field, size, seed, p = _check_carve_args(ts.uv, F, field, size, seed, params)
    if V is not None:
        V = check_array(V, "V", (len(UV), 3))
    r = carve(ts.with_UV(UV), F, field, size, seed=seed, params=p, V=V)
    return r.height, r.occupancy


def _check_carve_args(UV, F, field, size, seed, params):
    """The arguments of :func:`carve_furrows`, checked (each failing with an ArgumentError)."""
    uv = check_UV(UV)
    F = check_F(F, len(uv), vertices="UV")
    fv = check_array(field, "field", (len(uv), 2))
    size = check_number(size, "size", 1, 16384, integer=True)
    seed = check_number(seed, "seed", 0, 2**63 - 1, integer=True)
    p = FurrowParams() if params is None else params
    if not isinstance(p, FurrowParams):
        raise ArgumentError(f"expected a FurrowParams, got {type(params).__name__}",
                        place="params", fix="give skinwrinkles.FurrowParams(...) or None")
    check_fields(p, "params.")
    try:
        p.validate()
    except ValueError as e:
        raise ArgumentError(str(e), place="params", fix="give each *_min at most its *_max") from None
    return uv, F, fv, size, seed, p


def _carve_in_process(args: tuple) -> CarveResult:
    """One field's :func:`carve`, in a worker process (``carve_all(pool="processes")``)."""
    ts, F, field, size, seed, params, init, k, raster, mask, V, seams = args
    r = carve(ts, F, field, size, seed=seed, params=params, init=init, stream=k, raster=raster,
              mask=mask, V=V, seams=seams)
    r.mask = None               # the parent has it (and need not unpickle one per field)
    return r


def carve_all(uv: np.ndarray, F: np.ndarray, fields: Sequence[np.ndarray], size: int,
              seed: int = 0, params: FurrowParams | None = None, wrap_u: bool | None = None,
              progress: Callable[[float], None] | None = None,
              inits: Sequence[InitialState | None] | None = None,
              workers: int | None = None, pool: str = "threads", V: np.ndarray | None = None,
              weld: np.ndarray | None = None) -> list[CarveResult]:
    """Carve each field independently (field k uses random stream k of ``seed``).

    The fields are carved concurrently, ``workers`` at a time (default: one per
    field, at most the CPU count): in threads (the compiled kernel releases the
    GIL; the fields share the triangle-id image and the mask) or in processes
    (each worker gets a copy of the triangle-id image and sends its images back).
    Each field's carving is sequential and uses its own random stream, so the
    results are the same bytes whatever ``workers`` and ``pool``.

    Parameters
    ----------
    uv : (n, 2) float ndarray
        Texture coordinates, texture space.
    F : (m, 3) int ndarray
        Triangles.
    fields : sequence of (n, 2) float ndarray
        Direction fields in texture space (length = magnitude m).
    size : int
        Side of the images, texels.
    seed : int
        Random seed.
    params : FurrowParams, optional
        Equation 1's coefficients.
    wrap_u : bool
        u wraps around (cylindrical mapping).
    progress : callable, optional
        Called with the fraction of the whole job done (with ``pool="processes"``
        only as each field ends).
    inits : sequence of InitialState or None, optional
        A starting state per field (multi-part carving).
    workers : int, optional
        Threads (or processes) to use.
    pool : {'threads', 'processes'}
        Where the fields are carved concurrently.
    V : (n, 3) float ndarray, optional
        Vertex positions, mm (needed for ``params.units = "mm"``).
    weld : (n,) int ndarray, optional
        The surface vertex of each vertex of a mesh split at its UV seams: furrows
        go on across the seams (see :func:`carve`).

    Returns
    -------
    list of CarveResult
        One per field, in order; their ``mask`` is one shared array.
    """
    check_choice(pool, "pool", ("threads", "processes"))
    ts = as_texture_space(uv, wrap_u)
    p0 = FurrowParams() if params is None else params
    if getattr(p0, "pattern_texel_mm", 0.0) > 0 and V is not None:
        # the pattern grid fixed on the skin: its texels pattern_texel_mm a side on average
        per_uv = texel_size_mm(V, F, ts, 1)
        if math.isfinite(per_uv) and per_uv > 0:
            side = int(min(max(round(per_uv / p0.pattern_texel_mm), 16), 16384))
            p0 = params = dataclasses.replace(p0, pattern_size=side)
    grid = pattern_grid(p0, int(size), inits is not None)
    raster = triangle_index_image(ts, F, grid)
    if grid == int(size):
        mask = raster >= 0
    else:
        mask = triangle_index_image(ts, F, int(size)) >= 0
    seams = _seams_of(np.asarray(F, dtype=np.int64),
                      weld if getattr(p0, "across_seams", True) else None)
    k_all = len(fields)
    if k_all == 0:
        return []
    done = [0.0] * k_all
    lock = threading.Lock()

    def report(k: int, f: float) -> None:
        if progress is not None:
            with lock:
                done[k] = f
                progress(sum(done) / k_all)

    def job(k: int) -> CarveResult:
        cb = None if progress is None else (lambda f, k=k: report(k, f))
        init = None if inits is None else inits[k]
        return carve(ts, F, fields[k], size, seed=seed, params=params,
                     init=init, progress=cb, stream=k, raster=raster, mask=mask, V=V,
                     seams=seams)

    n = workers if workers is not None else min(k_all, os.cpu_count() or 1)
    if n <= 1 or k_all == 1:
        return [job(k) for k in range(k_all)]
    if pool == "processes":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        args = [(ts, F, fields[k], size, seed, params, None if inits is None else inits[k], k,
                 raster, None, V, seams) for k in range(k_all)]
        out: list = [None] * k_all
        with ProcessPoolExecutor(max_workers=n,
                                 mp_context=multiprocessing.get_context("fork")) as ex:
            futs = {ex.submit(_carve_in_process, a): k for k, a in enumerate(args)}
            from concurrent.futures import as_completed
            for fut in as_completed(futs):
                k = futs[fut]
                out[k] = fut.result()
                out[k].mask = mask
                report(k, 1.0)
        return out
    with ThreadPoolExecutor(max_workers=n) as ex:
        return list(ex.map(job, range(k_all)))


def carve_fields(uv: np.ndarray, F: np.ndarray, fields: Sequence[np.ndarray], size: int,
                 seed: int = 0, params: FurrowParams | None = None, wrap_u: bool | None = None,
                 progress: Callable[[float], None] | None = None, V: np.ndarray | None = None,
                 weld: np.ndarray | None = None) -> list[np.ndarray]:
    """One height image per direction field (see :func:`carve_all`).

    Parameters
    ----------
    uv, F, fields, size, seed, params, wrap_u, progress, V, weld
        As for :func:`carve_all`.

    Returns
    -------
    list of (size, size) float32 ndarray
        Height images, 1 = untouched skin.
    """
    ts = as_texture_space(uv, wrap_u)
    return [r.height for r in carve_all(ts, F, fields, size, seed, params, progress=progress,
                                        V=V, weld=weld)]


def superimpose(h1: np.ndarray, h2: np.ndarray, combine: str = "sum") -> np.ndarray:
    """Superimpose two height images (Section 5.2: the two fields' furrows together).

    Parameters
    ----------
    h1, h2 : (H, W) float ndarray
        Height images of the same shape, 1 = untouched skin, 0 = a full furrow.
    combine : {'sum', 'min'}
        ``"sum"``: depths add, ``1 - ((1 - h1) + (1 - h2))`` clipped to [0, 1] (a
        texel where furrows of both families cross is cut by both); ``"min"``:
        the deeper of the two.

    Returns
    -------
    (H, W) float64 ndarray
        The combined height image, in [0, 1].

    Examples
    --------
    >>> superimpose(np.array([[1.0, 0.7]]), np.array([[0.8, 0.7]]))
    array([[0.8, 0.4]])
    """
    h1 = check_array(h1, "h1", (None, None))
    h2 = check_array(h2, "h2", h1.shape)
    check_choice(combine, "combine", ("sum", "min"))
    if len(h1) == 0:
        return h1.copy()
    return combined_rows([h1, h2], combine, 0, len(h1))    # one formula, the strips' too


def normal_map(height: np.ndarray, depth_px: float = 1.0, wrap_u: bool = False) -> np.ndarray:
    """Tangent-space normal map of a height image, encoded in [0, 1].

    Parameters
    ----------
    height : (H, W) float ndarray
        Height image, 1 = untouched skin; row 0 is v = 1 (at least 2 x 2).
    depth_px : float
        How deep a full furrow (height 0) is, in texels (>= 0): the surface is
        z = depth_px * height with x, y in texels.
    wrap_u : bool
        Columns wrap around (the difference at u = 0/1 uses the other edge).

    Returns
    -------
    (H, W, 3) float64 ndarray
        In [0, 1]: (n + 1) / 2 with +x = +u, +y = +v (up), +z out of the skin
        (OpenGL convention; flip green for DirectX).

    Examples
    --------
    >>> normal_map(np.ones((4, 4)))[0, 0]
    array([0.5, 0.5, 1. ])
    """
    height = check_array(height, "height", (None, None))
    if min(height.shape) < 2:
        raise ArgumentError(f"expected an image of at least 2 x 2 texels, got {height.shape}",
                        place="height", fix="give a larger height image")
    # the whole image as one strip: one formula (compiled) for the whole map and the strips
    return normal_map_rows([height], "sum", 0, height.shape[0],
                           check_number(depth_px, "depth_px", 0.0), bool(wrap_u))


@njit(cache=True, nogil=True)
def _normal_strip(c, r0, r1, depth, wrap, out):
    """Rows r0:r1 of strip ``c`` (a superimposed height's rows, with its halo) as normals:
    np.gradient's central and one-sided differences (or wrapped central ones across u),
    scaled by ``depth``, each normal normalised and encoded as (n + 1) / 2."""
    K, W = c.shape
    for ii in range(r1 - r0):
        i = r0 + ii
        for j in range(W):
            if i == 0:
                gy = c[1, j] * depth - c[0, j] * depth
            elif i == K - 1:
                gy = c[K - 1, j] * depth - c[K - 2, j] * depth
            else:
                gy = (c[i + 1, j] * depth - c[i - 1, j] * depth) / 2.0
            if wrap:
                gx = 0.5 * (c[i, (j + 1) % W] * depth - c[i, (j - 1) % W] * depth)
            elif j == 0:
                gx = c[i, 1] * depth - c[i, 0] * depth
            elif j == W - 1:
                gx = c[i, W - 1] * depth - c[i, W - 2] * depth
            else:
                gx = (c[i, j + 1] * depth - c[i, j - 1] * depth) / 2.0
            nx = -gx
            ny = gy                        # -(dy) with dy = -gy
            nrm = math.sqrt((nx * nx + ny * ny) + 1.0)
            out[ii, j, 0] = 0.5 * (nx / nrm + 1.0)
            out[ii, j, 1] = 0.5 * (ny / nrm + 1.0)
            out[ii, j, 2] = 0.5 * (1.0 / nrm + 1.0)


def combined_rows(heights: Sequence[np.ndarray], combine: str, r0: int, r1: int) -> np.ndarray:
    """Rows ``r0:r1`` of the heights superimposed in turn (:func:`superimpose`).

    The same values as superimposing the whole images and slicing, without a
    whole-size superimposed image.

    Parameters
    ----------
    heights : sequence of (H, W) float ndarray
        Height images of one shape (at least one).
    combine : {'sum', 'min'}
        As for :func:`superimpose`.
    r0, r1 : int
        The rows, ``0 <= r0 < r1 <= H``.

    Returns
    -------
    (r1 - r0, W) float64 ndarray

    Examples
    --------
    >>> h = [np.full((4, 2), 0.8), np.full((4, 2), 0.7)]
    >>> combined_rows(h, "sum", 1, 3).round(6).tolist()
    [[0.5, 0.5], [0.5, 0.5]]
    """
    if len(heights) == 0:
        raise ArgumentError("no height images to superimpose", place="heights",
                            fix="give at least one height image")
    H = heights[0].shape[0]
    if not 0 <= r0 < r1 <= H:
        raise ArgumentError(f"rows {r0}:{r1} of an image of {H} rows", place="r0, r1",
                            fix="give 0 <= r0 < r1 <= H")
    check_choice(combine, "combine", ("sum", "min"))
    h = np.array(heights[0][r0:r1], dtype=np.float64)
    for other in heights[1:]:
        o = np.asarray(other[r0:r1])
        if o.dtype.kind != "f":
            o = o.astype(np.float64)
        # superimpose's formulas, without its checks of every strip, in place
        _superimpose_into(h, np.ascontiguousarray(o), combine == "min")
    return h


@njit(cache=True, nogil=True)
def _superimpose_into(h, o, use_min):
    """``h = minimum(h, o)`` or ``clip(h + o - 1, 0, 1)`` in float64, in place."""
    K, W = h.shape
    for i in range(K):
        for j in range(W):
            b = np.float64(o[i, j])
            if use_min:
                if b < h[i, j] or b != b:
                    h[i, j] = b
            else:
                v = h[i, j] + b - 1.0
                h[i, j] = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


def normal_map_rows(heights: Sequence[np.ndarray], combine: str, r0: int, r1: int,
                    depth_px: float = 1.0, wrap_u: bool = False) -> np.ndarray:
    """Rows ``r0:r1`` of the normal map of the superimposed heights, from a strip.

    The values are those of ``normal_map(superimposition)[r0:r1]`` (the strip
    carries a row of halo on each side, so its differences are the whole image's),
    so a map of any size is made strip by strip in the memory of one strip.

    Parameters
    ----------
    heights : sequence of (H, W) float ndarray
        Height images of one shape, superimposed with :func:`combined_rows`.
    combine : {'sum', 'min'}
        As for :func:`superimpose`.
    r0, r1 : int
        The rows, ``0 <= r0 < r1 <= H`` (H at least 2).
    depth_px : float
        As for :func:`normal_map`.
    wrap_u : bool
        As for :func:`normal_map`.

    Returns
    -------
    (r1 - r0, W, 3) float64 ndarray
        In [0, 1], as :func:`normal_map`.

    Examples
    --------
    >>> h = [np.ones((6, 5))]
    >>> normal_map_rows(h, "sum", 2, 4)[0, 0].tolist()
    [0.5, 0.5, 1.0]
    """
    H = heights[0].shape[0] if len(heights) else 0
    a = max(r0 - 1, 0)
    b = min(r1 + 1, H)
    if b - a < 2:                  # a one-row strip at an image edge: take one more row
        a, b = max(b - 2, 0), min(a + 2, H)
    strip = combined_rows(heights, combine, a, b)
    depth = check_number(depth_px, "depth_px", 0.0)
    out = np.empty((r1 - r0, strip.shape[1], 3))
    if strip.shape[1] < 2:
        return normal_map(strip, depth_px=depth, wrap_u=wrap_u)[r0 - a:r1 - a]   # (refuses it)
    _normal_strip(strip, r0 - a, r1 - a, float(depth), bool(wrap_u), out)
    return out


def texel_size_mm(V: np.ndarray, F: np.ndarray, uv: np.ndarray, size: int,
                  wrap_u: bool | None = None) -> float:
    """The mean side of a texel on the surface: sqrt(3D area / texture area) / size.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray
        Texture coordinates, texture space.
    size : int
        Side of the image, texels.
    wrap_u : bool
        u wraps around (cylindrical mapping).

    Returns
    -------
    float
        Millimetres per texel (NaN when the map has no area).

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [10, 0, 0], [0, 10, 0]])
    >>> texel_size_mm(V, np.array([[0, 1, 2]]), V[:, :2] / 10, 100)
    0.1
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a3 = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    c = corner_uv(uv, F, wrap_u)
    e1 = c[:, 1] - c[:, 0]
    e2 = c[:, 2] - c[:, 0]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    if a2.sum() <= 0:
        return float("nan")
    return float(math.sqrt(a3.sum() / a2.sum()) / size)


def dominant_orientation(height: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, float]:
    """Dominant furrow orientation of a height image, by the structure tensor.

    Parameters
    ----------
    height : (H, W) float ndarray
        Height image, row 0 at v = 1.
    mask : (H, W) bool ndarray, optional
        The texels to count (default all).

    Returns
    -------
    angle : float
        Furrow direction in radians in [0, pi), measured from +u towards +v.
    coherence : float
        (l1 - l2) / (l1 + l2) of the tensor's eigenvalues, 0 (isotropic) .. 1.
    """
    h = np.asarray(height, dtype=np.float64)
    gu = np.gradient(h, axis=1)
    gv = -np.gradient(h, axis=0)
    if mask is not None:
        gu = gu[mask]
        gv = gv[mask]
    j11, j22, j12 = (gu * gu).sum(), (gv * gv).sum(), (gu * gv).sum()
    grad_angle = 0.5 * math.atan2(2 * j12, j11 - j22)     # the gradients' main direction
    tr = j11 + j22
    coh = math.sqrt((j11 - j22) ** 2 + 4 * j12 ** 2) / tr if tr > 0 else 0.0
    return float((grad_angle + math.pi / 2) % math.pi), float(coh)
