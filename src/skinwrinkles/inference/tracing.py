"""Large wrinkles from compression: ridge-seeded streamlines and their Bezier fit.

The aggregated compression (:mod:`skinwrinkles.inference.compression`) is
sampled on a regular texture-space grid (:class:`CompressionGrid`). Where it
exceeds a threshold, curves are traced along the least compressed direction
(the furrows run across the shortening), seeded at the highest compression not
yet covered, so the first curve of each compressed region runs through its
ridge and the next ones follow at one wavelength from it (evenly spaced
streamlines, Jobard and Lefer 1997). The grid's compression comes from the
metrics averaged to the vertices, which on a coarse mesh lowers the edges of a
compressed region and a narrow compressed band (a vertex shares them with the
uncompressed triangles beside it), so the threshold contour of the grid lies
inside the triangles'; a curve seeded where the grid reaches the threshold
therefore goes on while it stays above the threshold scaled by that loss, as
measured on the mesh (hysteresis, as in Canny's edge tracing:
:meth:`CompressionGrid.continuation`). On a map split at its seams (an atlas's
charts, a part's two charts) a curve that reaches a seam goes on in the chart
across it (:class:`Seams`). Each curve is fitted with cubic Beziers (a set per
chart it runs through), split where one does not fit to a tolerance in
millimetres (Schneider 1990).
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from numba import njit

from skinwrinkles.inference.compression import compression_from_metrics
from skinwrinkles.texture.raster import rasterize, sample_image

__all__ = ["CompressionGrid", "compression_grid", "trace_wrinkles", "fit_beziers",
           "bezier_error_mm", "surface_points", "Seams"]


@dataclass
class CompressionGrid:
    """The aggregated compression on a (size, size) texture-space grid (row 0 at v = 1).

    Attributes
    ----------
    c : (size, size) ndarray
        Largest compression over the poses (NaN outside the mesh).
    rest_c : (size, size) ndarray
        Compression of the rest pose (zeros without one).
    t2 : (size, size, 2) ndarray
        The wrinkle (least compressed) direction as a doubled angle
        (cos 2a, sin 2a) weighted by c: a line field that interpolates.
    pose : (size, size) int ndarray
        The pose of the largest compression (-1 outside).
    G : (size, size, 3) ndarray
        The rest metric (g00, g01, g11), mm^2 per texture unit^2.
    tri : (size, size) int ndarray
        The triangle under each texel (-1 outside).
    priority : (size, size) ndarray, optional
        Where furrows belong: the compression times how much the skin folds
        inward there (:func:`compression_grid`); curves are seeded at its
        highest values and follow its ridges. None: the compression itself.
    peak : (size, size) ndarray, optional
        The triangles' own largest compression (piecewise constant, smoothed
        as ``c``), against which :meth:`continuation` measures what the vertex
        averaging loses. None: nothing is lost (the curves stop at the threshold).
    """

    c: np.ndarray
    rest_c: np.ndarray
    t2: np.ndarray
    pose: np.ndarray
    G: np.ndarray
    tri: np.ndarray
    priority: np.ndarray | None = None
    peak: np.ndarray | None = None

    def continuation(self, threshold: float) -> float:
        """The value of ``c`` down to which a curve goes on (hysteresis's lower bound).

        ``c`` interpolates the metrics averaged to the vertices, so where the
        triangles' compression (``peak``) reaches ``threshold``, ``c`` is lower
        by as much as the vertex averaging dilutes it on this mesh (a median
        0.74 of the triangles' in the bundled hand's fist and spread, 0.82 to
        0.89 in its extensions, of 5 mm edges at the knuckles; 0.99 on the ICT
        face, of 2 mm). The bound is ``threshold`` times that ratio, the
        median of ``c / peak`` over the texels where ``peak >= threshold``,
        clipped to [0.5, 1] (0.5: the widest low-to-high ratio usual in
        Canny's hysteresis).

        Parameters
        ----------
        threshold : float
            The least compression a wrinkle is seeded at.

        Returns
        -------
        float
            ``threshold`` without ``peak`` or where no texel reaches it.
        """
        if self.peak is None:
            return float(threshold)
        sel = np.isfinite(self.c) & np.isfinite(self.peak) & (self.peak >= threshold) \
            & (self.peak > 0)
        if not sel.any():
            return float(threshold)
        ratio = float(np.median(self.c[sel] / self.peak[sel]))
        return float(threshold) * float(np.clip(ratio, 0.5, 1.0))

    @property
    def size(self) -> int:
        return int(self.c.shape[0])

    def direction(self, uv: np.ndarray) -> np.ndarray:
        """Unit UV wrinkle directions at points (sign arbitrary).

        Parameters
        ----------
        uv : (k, 2) float ndarray
            Texture-space points.

        Returns
        -------
        (k, 2) float64 ndarray
            Unit UV directions (NaN outside the mesh).
        """
        t = sample_image(self.t2, uv)
        a = 0.5 * np.arctan2(t[:, 1], t[:, 0])
        return np.stack([np.cos(a), np.sin(a)], axis=1)

    def metric(self, uv: np.ndarray) -> np.ndarray:
        """The rest metric at points.

        Parameters
        ----------
        uv : (k, 2) float ndarray
            Texture-space points.

        Returns
        -------
        (k, 2, 2) float64 ndarray
            mm^2 per texture unit^2.
        """
        g = sample_image(self.G, uv)
        return np.stack([np.stack([g[:, 0], g[:, 1]], 1), np.stack([g[:, 1], g[:, 2]], 1)], 1)

    def mm(self, uv: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Lengths of UV offsets at points, under the rest metric.

        Parameters
        ----------
        uv : (k, 2) float ndarray
            Texture-space points.
        d : (k, 2) float ndarray
            UV offsets there.

        Returns
        -------
        (k,) float64 ndarray
            mm.
        """
        G = self.metric(uv)
        return np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", d, G, d), 0.0))


def _smooth_nan(img: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing that ignores NaN texels (normalised convolution)."""
    from scipy.ndimage import gaussian_filter
    if sigma <= 0:
        return img
    ok = np.isfinite(img[..., 0] if img.ndim == 3 else img)
    w = gaussian_filter(ok.astype(float), sigma)
    if img.ndim == 3:
        out = np.stack([gaussian_filter(np.where(ok, img[..., k], 0.0), sigma)
                        for k in range(img.shape[2])], axis=-1)
        out = out / np.maximum(w, 1e-12)[..., None]
        out[~ok] = np.nan
    else:
        out = gaussian_filter(np.where(ok, img, 0.0), sigma) / np.maximum(w, 1e-12)
        out[~ok] = np.nan
    return out


@njit(cache=True)
def _bilinear(img, u, v):  # pragma: no cover (compiled)
    """Bilinear sample of an (h, w, c) image at one texture point (as sample_image does)."""
    h, w, c = img.shape
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    xf = math.floor(x)
    yf = math.floor(y)
    fx = x - xf
    fy = y - yf
    x0 = min(max(int(xf), 0), w - 1)
    x1 = min(max(int(xf) + 1, 0), w - 1)
    y0 = min(max(int(yf), 0), h - 1)
    y1 = min(max(int(yf) + 1, 0), h - 1)
    out = np.empty(c)
    for k in range(c):
        top = img[y0, x0, k] * (1 - fx) + img[y0, x1, k] * fx
        bot = img[y1, x0, k] * (1 - fx) + img[y1, x1, k] * fx
        out[k] = top * (1 - fy) + bot * fy
    return out


class _Probe:
    """Every traced quantity at one point in one compiled sample:
    (c, priority, t2x, t2y, g00, g01, g11)."""

    def __init__(self, grid: "CompressionGrid") -> None:
        pr = grid.c if grid.priority is None else grid.priority
        self.img = np.ascontiguousarray(np.dstack([grid.c, pr, grid.t2, grid.G]))

    def at(self, q: np.ndarray) -> np.ndarray:
        return _bilinear(self.img, float(q[0]), float(q[1]))

    @staticmethod
    def direction(x: np.ndarray) -> np.ndarray:
        a = 0.5 * math.atan2(x[3], x[2])
        return np.array([math.cos(a), math.sin(a)])

    @staticmethod
    def metric(x: np.ndarray) -> np.ndarray:
        return np.array([[x[4], x[5]], [x[5], x[6]]])


def compression_grid(UV: np.ndarray, F: np.ndarray, G_rest: np.ndarray, G_poses: np.ndarray,
                     size: int = 256, rest_pose: int | None = None, smooth_mm: float = 1.0,
                     weights: np.ndarray | None = None, fold: np.ndarray | None = None,
                     wrap_u: bool = False, triangle_c: np.ndarray | None = None
                     ) -> CompressionGrid:
    """Sample per-vertex metrics on the grid and aggregate the compression over poses.

    Parameters
    ----------
    UV : (n, 2) float ndarray
        Texture coordinates.
    F : (m, 3) int ndarray
        Triangles.
    G_rest : (n, 2, 2) float ndarray
        Per-vertex rest metric.
    G_poses : (p, n, 2, 2) float ndarray
        Per-vertex posed metrics.
    size : int
        Grid side, texels.
    rest_pose : int, optional
        The pose that is the animation's rest (its compression gives r).
    smooth_mm : float
        Gaussian smoothing of the compression, mm.
    weights : (p,) float ndarray, optional
        0 for poses to leave out of the maximum.
    fold : (n,) float ndarray, optional
        Per vertex, how much the skin bends inward in the pose of its largest
        compression (the decrease of the mean curvature, 1/mm). The priority
        is then ``c (0.05 + max(fold, 0) / fold_95)``, fold_95 the 95th
        percentile of the positive folds where ``c`` is over a tenth of its
        maximum; without it (or with no fold anywhere) the priority is ``c``.
    wrap_u : bool
        u is periodic: triangles across the seam are drawn wrapped (the
        tracing itself stops at the seam).
    triangle_c : (m,) float ndarray, optional
        Per triangle, its own largest compression over the (weighted) poses:
        the grid's ``peak`` (default none: the curves stop at the threshold).

    Returns
    -------
    CompressionGrid
    """
    tri, bary = rasterize(UV, F, size, wrap_u)
    inside = tri >= 0
    corners = F[tri[inside]]
    b = bary[inside]

    def interp(x):  # per-vertex (n, c) -> texels (k, c)
        return np.einsum("kc,kcd->kd", b, x[corners])

    g0 = interp(np.stack([G_rest[:, 0, 0], G_rest[:, 0, 1], G_rest[:, 1, 1]], 1))
    G0 = np.stack([np.stack([g0[:, 0], g0[:, 1]], 1), np.stack([g0[:, 1], g0[:, 2]], 1)], 1)
    G_poses = np.asarray(G_poses, dtype=np.float64)
    wmask = None if weights is None else (np.asarray(weights, float) > 0)

    def texel_metrics(poses_kc):   # (k, j) pose per texel and candidate -> (j, k, 2, 2)
        g = np.einsum("kc,kjcab->jkab", b, G_poses[poses_kc[:, :, None], corners[:, None, :]])
        return 0.5 * (g + np.swapaxes(g, -1, -2))

    # the candidates of each texel: the poses of its corners' largest compression (each
    # vertex's over all poses), so that p poses cost 3 evaluations per texel, not p
    vc = compression_from_metrics(G_rest, G_poses).compression          # (p, n)
    if wmask is not None:
        vc = vc * wmask[:, None]
    cand = np.argmax(vc, axis=0)[corners]                                 # (k, 3)
    comp = compression_from_metrics(G0, texel_metrics(cand))
    cc = comp.compression                                                 # (3, k)
    j = np.argmax(cc, axis=0)
    idx = np.arange(cc.shape[1])
    k = cand[idx, j]
    cmax = cc[j, idx]
    t = comp.wrinkle_direction[j, idx]
    a = np.arctan2(t[:, 1], t[:, 0])
    c_img = np.full((size, size), np.nan)
    c_img[inside] = cmax
    t2 = np.full((size, size, 2), np.nan)
    t2[inside] = np.stack([np.cos(2 * a), np.sin(2 * a)], 1) * np.maximum(cmax, 1e-6)[:, None]
    pose = np.full((size, size), -1, dtype=np.int64)
    pose[inside] = k
    rest_c = np.zeros((size, size))
    if rest_pose is not None:
        rp = np.full((len(idx), 1), int(rest_pose))
        rest_c[inside] = compression_from_metrics(G0, texel_metrics(rp)).compression[0]
    G = np.full((size, size, 3), np.nan)
    G[inside] = g0
    mm_per_texel = float(np.sqrt(np.nanmedian(0.5 * (g0[:, 0] + g0[:, 2])))) / size
    sig = smooth_mm / max(mm_per_texel, 1e-12)
    c_img = _smooth_nan(c_img, sig)
    t2 = _smooth_nan(t2, sig)
    peak = None
    if triangle_c is not None:
        peak = np.full((size, size), np.nan)
        peak[inside] = np.asarray(triangle_c, dtype=np.float64)[tri[inside]]
        peak = _smooth_nan(peak, sig)
    rest_c = _smooth_nan(np.where(inside, rest_c, np.nan), sig)
    rest_c = np.where(inside, rest_c, 0.0)
    priority = c_img
    if fold is not None:
        f_img = np.full((size, size), np.nan)
        f_img[inside] = interp(np.asarray(fold, dtype=np.float64)[:, None])[:, 0]
        f_img = _smooth_nan(f_img, sig)
        pos = np.maximum(f_img, 0.0)
        sel = np.isfinite(c_img) & (c_img > 0.1 * np.nanmax(c_img)) & (pos > 0)
        if sel.any():
            ref = float(np.percentile(pos[sel], 95))
            if ref > 0:
                priority = c_img * (0.05 + np.minimum(pos / ref, 1.5))
    return CompressionGrid(c=c_img, rest_c=rest_c, t2=t2, pose=pose, G=G, tri=tri,
                           priority=priority, peak=peak)


def _ridge(probe: _Probe, q: np.ndarray, d: np.ndarray, reach_mm: float,
           most_mm: float, climb_mm: float) -> tuple[np.ndarray, float | None]:
    """q moved across the curve (perpendicular to d) half way to the priority's ridge.

    The ridge is the highest of 9 samples within ``reach_mm`` either side. Where
    that is an end sample (no ridge within reach: the priority only slopes), q
    moves up the slope by at most ``climb_mm`` (what is left of the curve's climb).
    Returns the moved q and the climb used, mm (None where a ridge was in reach)."""
    G = probe.metric(probe.at(q))
    n = np.array([-(G[0, 1] * d[0] + G[1, 1] * d[1]), G[0, 0] * d[0] + G[0, 1] * d[1]])
    nl = math.sqrt(max(float(n @ G @ n), 1e-300))           # unit in mm, G-perpendicular to d
    if not math.isfinite(nl):
        return q, None
    n = n / nl
    s = np.linspace(-reach_mm, reach_mm, 9)
    val = np.array([probe.at(q + x * n)[1] for x in s])
    if not np.isfinite(val).all():
        return q, None
    k = int(np.argmax(val))
    if k == 0 or k == len(s) - 1:
        lim = min(most_mm, climb_mm)
        move = float(np.clip(0.5 * s[k], -lim, lim))
        return q + move * n, abs(move)
    off = s[k]
    a, b, c = val[k - 1], val[k], val[k + 1]      # parabola through the best three
    den = a - 2 * b + c
    if den < 0:
        off = s[k] + 0.5 * (a - c) / den * (s[1] - s[0])
    return q + float(np.clip(0.5 * off, -most_mm, most_mm)) * n, None


def _mm(G: np.ndarray, d: np.ndarray) -> float:
    return math.sqrt(max(float(d @ G @ d), 0.0))


class Seams:
    """Where the texture map's charts meet: each seam edge's twin in the other chart.

    A mesh split at its UV seams (an atlas, a part's two charts) has each seam
    vertex once per chart, at one position. :meth:`cross` takes a point moving
    out of its chart across a seam edge to the same surface point in the chart on
    the other side, with its direction carried over the surface, so that a traced
    curve goes on there.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest positions (the copies of a seam vertex coincide).
    F : (m, 3) int ndarray
        Triangles of the split mesh.
    UV : (n, 2) float ndarray
        One texture point per vertex.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, UV: np.ndarray) -> None:
        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.UV = np.asarray(UV, dtype=np.float64)
        _, w = np.unique(self.V, axis=0, return_inverse=True)
        self.w = np.asarray(w, dtype=np.int64).reshape(-1)
        E = self.F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2)   # edge 3 t + k, split ids
        key = np.sort(self.w[E], axis=1)
        order = np.lexsort((key[:, 1], key[:, 0]))
        ks = key[order]
        eq = (ks[1:] == ks[:-1]).all(axis=1)                       # order[i], order[i + 1] one
        run = np.concatenate([[False], eq, [False]])
        two = eq & ~run[:-2] & ~run[2:]                            # exactly two of a kind
        i, j = order[:-1][two], order[1:][two]
        seam = (np.sort(E[i], axis=1) != np.sort(E[j], axis=1)).any(axis=1)
        # seam edge -> its twin in the other chart; an edge inside a chart -> its neighbour's
        self.twin = {int(a): int(b) for a, b in zip(np.r_[i[seam], j[seam]],
                                                    np.r_[j[seam], i[seam]])}
        self.inner = {int(a): int(b) for a, b in zip(np.r_[i[~seam], j[~seam]],
                                                     np.r_[j[~seam], i[~seam]])}

    def _jacobian(self, t: int) -> np.ndarray:
        c = self.UV[self.F[t]]
        X = self.V[self.F[t]]
        T = np.stack([c[1] - c[0], c[2] - c[0]], axis=1)
        E = np.stack([X[1] - X[0], X[2] - X[0]], axis=1)
        return E @ np.linalg.inv(T)                              # dX / duv, (3, 2)

    def cross(self, t: int, p: np.ndarray, d: np.ndarray):
        """Across the seam edge through which p, moving along d, leaves triangle t.

        Parameters
        ----------
        t : int
            The triangle p lies in (or at the rim of).
        p : (2,) float ndarray
            UV point.
        d : (2,) float ndarray
            UV direction of motion.

        Returns
        -------
        tuple of ((2,) ndarray, (2,) ndarray, int) or None
            The point and the unit UV direction on the other side, and its
            triangle; None when the edge left through is no seam.
        """
        x = np.asarray(p, dtype=np.float64)
        for _ in range(16):      # through the chart's triangles to its rim
            c = self.UV[self.F[t]]
            T = np.stack([c[1] - c[0], c[2] - c[0]], axis=1)
            if abs(np.linalg.det(T)) < 1e-300:
                return None
            Ti = np.linalg.inv(T)
            b = Ti @ (x - c[0])
            db = Ti @ d
            lam = np.array([1.0 - b[0] - b[1], b[0], b[1]])
            dl = np.array([-db[0] - db[1], db[0], db[1]])
            out = np.flatnonzero(dl < 0)
            if not len(out):
                return None
            s = -lam[out] / dl[out]
            i = int(out[np.argmin(s)])
            k = (i + 1) % 3          # the edge (corner k, corner k + 1) opposite corner i
            x = x + max(float(s.min()), 0.0) * d
            if 3 * t + k in self.twin:
                break
            if 3 * t + k not in self.inner:
                return None          # the mesh's own boundary
            t = self.inner[3 * t + k] // 3
        else:
            return None
        a, e = self.F[t][k], self.F[t][(k + 1) % 3]
        ab = self.UV[e] - self.UV[a]
        u = float(np.clip((x - self.UV[a]) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0))
        t2, k2 = divmod(self.twin[3 * t + k], 3)
        a2, e2 = self.F[t2][k2], self.F[t2][(k2 + 1) % 3]
        if self.w[a2] != self.w[a]:
            a2, e2 = e2, a2
        q = self.UV[a2] + u * (self.UV[e2] - self.UV[a2])
        d3 = self._jacobian(t) @ d
        d2, *_ = np.linalg.lstsq(self._jacobian(t2), d3, rcond=None)
        n = float(np.linalg.norm(d2))
        if not n > 0:
            return None
        return q, d2 / n, int(t2)


def _triangle_at(grid: CompressionGrid, p: np.ndarray) -> int:
    """The triangle under p's texel, or under a neighbour's (a rim texel can have none)."""
    size = grid.size
    i = min(max(int((1.0 - p[1]) * size), 0), size - 1)
    j = min(max(int(p[0] * size), 0), size - 1)
    for di, dj in ((0, 0), (0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
        ii, jj = i + di, j + dj
        if 0 <= ii < size and 0 <= jj < size and grid.tri[ii, jj] >= 0:
            return int(grid.tri[ii, jj])
    return -1


def _trace_one(grid: CompressionGrid, seed: np.ndarray, threshold: float, step_mm: float,
               max_len_mm: float, blocked, reach_mm: float = 0.0, stop: float = 0.0,
               probe: _Probe | None = None, seams: Seams | None = None,
               slope: bool = True) -> list:
    """Trace both ways from seed along the line field: the curve's pieces, one per chart
    it runs through ((k, 2) UV points each; one piece without ``seams``)."""
    probe = _Probe(grid) if probe is None else probe
    halves = []
    d0 = probe.direction(probe.at(seed))
    cos30, cos35 = math.cos(math.radians(30.0)), math.cos(math.radians(35.0))
    texel = 1.0 / grid.size
    # up a slope with no ridge in reach a curve may climb a quarter wavelength in all
    # (to a ridge just out of reach), then keeps to the field: a step that always
    # climbed would run the curve straight, 27 degrees off the field
    allowance = reach_mm if slope else 0.0

    def hop(p, d):   # across the seam p leaves its chart through, to where the grid has values
        t = _triangle_at(grid, p)
        if seams is None or t < 0:
            return None
        got = seams.cross(t, p, d)
        if got is None:
            return None
        q0, d2, _ = got
        for k in range(1, 9):
            q = q0 + 0.5 * k * texel * d2
            if not (0 <= q[0] <= 1 and 0 <= q[1] <= 1):
                return None
            x = probe.at(q)
            if math.isfinite(x[0]) and np.isfinite(probe.direction(x)).all():
                if x[0] < threshold or blocked(q) or (stop > 0 and x[1] < stop):
                    return None
                return q, d2
        return None

    for sgn in (1.0, -1.0):
        pieces = [[seed.copy()]]
        prev = sgn * d0
        length = 0.0
        climb = allowance
        hops = 0
        while length < max_len_mm:
            pts = pieces[-1]
            p = pts[-1]
            xp = probe.at(p)
            d = probe.direction(xp)
            if np.dot(d, prev) < 0:
                d = -d
            h = step_mm / max(_mm(probe.metric(xp), d), 1e-12)
            mid = p + 0.5 * h * d                    # midpoint (RK2) step
            dm = probe.direction(probe.at(mid)) if (0 <= mid[0] <= 1 and 0 <= mid[1] <= 1) \
                else np.full(2, np.nan)
            across = None                            # leaving the chart that way
            if not np.isfinite(dm).all():            # off the chart: across its seam?
                across = d
            else:
                if np.dot(dm, d) < 0:
                    dm = -dm
                if np.dot(dm, prev) < cos30:         # too sharp a turn
                    break
                q = p + h * dm
                if reach_mm > 0:
                    q, used = _ridge(probe, q, dm, reach_mm, 0.5 * step_mm, climb)
                    climb = allowance if used is None else climb - used
                    move = q - p
                    mn = np.linalg.norm(move)
                    if mn == 0 or np.dot(move / mn, prev) < cos35:
                        break
                if not (0 <= q[0] <= 1 and 0 <= q[1] <= 1):
                    break
                xq = probe.at(q)
                if not math.isfinite(xq[0]):
                    across = dm
            if across is not None:
                got = hop(p, across) if hops < 6 else None
                if got is None:
                    break
                q, prev = got
                hops += 1
                pieces.append([q])
                length += step_mm
                continue
            if xq[0] < threshold or blocked(q):
                break
            if stop > 0 and xq[1] < stop:
                break
            pts.append(q)
            prev = dm
            length += step_mm
        halves.append([np.array(x) for x in pieces])
    plus, minus = halves
    middle = np.concatenate([minus[0][::-1], plus[0][1:]], axis=0)
    return [x[::-1] for x in reversed(minus[1:])] + [middle] + plus[1:]


def trace_wrinkles(grid: CompressionGrid, threshold: float, wavelength_mm: float,
                   min_length_mm: float, step_mm: float = 0.5, max_lines: int = 64,
                   max_length_mm: float = 400.0, avoid: list | None = None,
                   avoid_mm: float = 0.0, seams: Seams | None = None,
                   pieces: list | None = None, low: float | None = None,
                   follow_field: bool = False) -> list[np.ndarray]:
    """Evenly spaced curves along the wrinkle direction where the compression is high.

    Seeds are taken at the highest compression not yet within a wavelength of a
    traced curve, where it reaches ``threshold``; each curve runs both ways
    until the compression falls below ``low`` (hysteresis), the field turns by
    more than 30 degrees in one step, the mesh ends, or it comes within half a
    wavelength of another curve.

    Parameters
    ----------
    grid : CompressionGrid
        The aggregated compression.
    threshold : float
        Least compression (1 - lambda_1) a wrinkle runs through.
    wavelength_mm : float
        Spacing of neighbouring wrinkles, mm.
    min_length_mm : float
        Shorter curves are dropped, mm.
    step_mm : float
        Tracing step, mm.
    max_lines : int
        Most curves.
    max_length_mm : float
        Longest half-curve, mm.
    avoid : list of (k, 2) float ndarray, optional
        Curves already traced (e.g. at a longer wavelength): no seed lies, and no
        new curve runs, within ``avoid_mm`` of them.
    avoid_mm : float
        Their exclusion distance, mm.
    seams : Seams, optional
        The map's chart seams: a curve that reaches a seam goes on in the chart
        across it (default: it stops at its chart's rim).
    pieces : list, optional
        Filled with, per curve, the start index of each piece in its points (one
        piece per chart it runs through; [0] for a curve in one chart).
    low : float, optional
        The compression down to which a curve goes on (at most ``threshold``;
        default ``grid.continuation(threshold)``: ``threshold`` on a grid
        without ``peak``).
    follow_field : bool
        On a grid with a ``priority``, each step is moved across the curve half
        way to the priority's ridge within a quarter wavelength; where there is
        no ridge within reach (the priority only slopes across the curve),
        True keeps the step on the field's streamline, False (the default) moves
        it up the slope, by a quarter wavelength in all until a ridge is in reach
        again (a step that always climbed would run the curve straight, 27
        degrees off the field, wherever the priority slopes).

    Returns
    -------
    list of (k, 2) float ndarray
        UV polylines, strongest first.
    """
    size = grid.size
    pr = grid.c if grid.priority is None else grid.priority
    if grid.priority is None:
        grid.priority = grid.c
    ridge = pr is not grid.c
    low = grid.continuation(threshold) if low is None else min(float(low), float(threshold))
    c = np.where(np.isfinite(grid.c) & (grid.c >= threshold), pr, -np.inf)
    mm_tex = float(np.sqrt(np.nanmedian(0.5 * (grid.G[..., 0] + grid.G[..., 2])))) / size
    near = np.zeros((size, size), bool)     # within half a wavelength of a curve: stops curves
    cover = np.zeros((size, size), bool)    # within a wavelength: no seeds

    def stamp(mask, pts, radius_mm):
        from scipy.ndimage import distance_transform_edt
        img = np.ones((size, size), bool)
        ij = np.clip(((1.0 - pts[:, 1]) * size).astype(int), 0, size - 1), \
            np.clip((pts[:, 0] * size).astype(int), 0, size - 1)
        img[ij] = False
        r = max(1.0, radius_mm / mm_tex)
        i0, i1 = max(ij[0].min() - int(r) - 1, 0), min(ij[0].max() + int(r) + 2, size)
        j0, j1 = max(ij[1].min() - int(r) - 1, 0), min(ij[1].max() + int(r) + 2, size)
        mask[i0:i1, j0:j1] |= distance_transform_edt(img[i0:i1, j0:j1]) <= r

    def blocked(q):
        i = min(max(int((1.0 - q[1]) * size), 0), size - 1)
        j = min(max(int(q[0] * size), 0), size - 1)
        return bool(near[i, j])

    for pts in avoid or []:
        if avoid_mm > 0 and len(pts):
            stamp(near, pts, avoid_mm)
            stamp(cover, pts, avoid_mm)
    lines: list[np.ndarray] = []
    probe = _Probe(grid)
    order = np.argsort(-c, axis=None)
    top = float(np.max(c[np.isfinite(c)])) if np.isfinite(c).any() else 0.0
    misses = 0
    for flat in order:
        if len(lines) >= max_lines or misses > 20 * max_lines:
            break
        i, j = divmod(int(flat), size)
        if not np.isfinite(c[i, j]) or (ridge and c[i, j] < 0.15 * top):
            break
        if cover[i, j]:
            continue
        seed = np.array([(j + 0.5) / size, 1.0 - (i + 0.5) / size])
        parts = _trace_one(grid, seed, low, step_mm, max_length_mm, blocked,
                           reach_mm=0.25 * wavelength_mm if ridge else 0.0,
                           stop=max(0.2 * c[i, j], 0.08 * top) if ridge else 0.0, probe=probe,
                           seams=seams, slope=not follow_field)
        pts = np.concatenate(parts, axis=0)
        length = step_mm * (len(pts) - 1)
        for x in parts:
            stamp(cover, x, 0.3 * wavelength_mm if length < min_length_mm
                  else (0.6 if ridge else 1.0) * wavelength_mm)
        if length < min_length_mm:
            misses += 1
            continue
        for x in parts:
            stamp(near, x, (0.4 if ridge else 0.5) * wavelength_mm)
        lines.append(pts)
        if pieces is not None:
            pieces.append(np.cumsum([0] + [len(x) for x in parts[:-1]]).tolist())
    return lines


def _bezier(C: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = t[:, None]
    return ((1 - t) ** 3) * C[0] + 3 * ((1 - t) ** 2) * t * C[1] + 3 * (1 - t) * t ** 2 * C[2] \
        + t ** 3 * C[3]


def _fit_one(P: np.ndarray, W: np.ndarray, iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares cubic through P's end points (chord-length parameters, then each
    point's parameter moved to its nearest point of the curve, a few times)."""
    seg = np.sqrt(np.einsum("ki,kij,kj->k", np.diff(P, axis=0), W[:-1], np.diff(P, axis=0)))
    t = np.concatenate([[0.0], np.cumsum(seg)])
    t = t / max(t[-1], 1e-300)
    C = np.array([P[0], P[0] + (P[-1] - P[0]) / 3, P[0] + 2 * (P[-1] - P[0]) / 3, P[-1]])
    if len(P) < 5:     # too few points to fix two inner control points: the chord
        return C, t
    for _ in range(iterations):
        b1 = 3 * (1 - t) ** 2 * t
        b2 = 3 * (1 - t) * t ** 2
        rhs = P - ((1 - t) ** 3)[:, None] * P[0] - (t ** 3)[:, None] * P[-1]
        A = np.stack([b1, b2], 1)
        sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        C = np.array([P[0], sol[0], sol[1], P[-1]])
        # reparameterise: each point's parameter is that of its nearest curve sample
        ts = np.linspace(0.0, 1.0, 4 * len(P) + 16)
        B = _bezier(C, ts)
        D = P[:, None, :] - B[None, :, :]
        t = ts[np.argmin(np.einsum("kni,kij,knj->kn", D, W, D), axis=1)]
        t[0], t[-1] = 0.0, 1.0
        t = np.maximum.accumulate(t)
    return C, t


def bezier_error_mm(C: np.ndarray, P: np.ndarray, W: np.ndarray, samples: int = 256
                    ) -> np.ndarray:
    """Distance, mm, from each polyline point to the Bezier, under the metric W.

    The curve is sampled densely and each point's distance is taken to the
    two sample segments beside its nearest sample (exact for a straight curve,
    within the chord error of ``samples`` otherwise).

    Parameters
    ----------
    C : (4, 2) float ndarray
        Control points, UV.
    P : (k, 2) float ndarray
        Polyline points, UV.
    W : (k, 2, 2) float ndarray
        The rest metric at the points.
    samples : int
        Samples of the curve.

    Returns
    -------
    (k,) float64 ndarray
        mm.
    """
    B = _bezier(C, np.linspace(0.0, 1.0, max(int(samples), 4)))
    D = P[:, None, :] - B[None, :, :]
    j = np.argmin(np.einsum("kni,kij,knj->kn", D, W, D), axis=1)
    best = np.full(len(P), np.inf)
    for a, b in ((j - 1, j), (j, j + 1)):
        a = np.clip(a, 0, len(B) - 1)
        b = np.clip(b, 0, len(B) - 1)
        e = B[b] - B[a]
        r = P - B[a]
        ee = np.einsum("ki,kij,kj->k", e, W, e)
        t = np.clip(np.einsum("ki,kij,kj->k", r, W, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        q = r - t[:, None] * e
        best = np.minimum(best, np.einsum("ki,kij,kj->k", q, W, q))
    return np.sqrt(np.maximum(best, 0.0))


def fit_beziers(P: np.ndarray, W: np.ndarray, tol_mm: float = 0.2, max_pieces: int = 32
                ) -> list[np.ndarray]:
    """Cubic Beziers through a polyline, split where one does not fit to ``tol_mm``.

    Parameters
    ----------
    P : (k, 2) float ndarray
        The polyline, UV (k >= 2).
    W : (k, 2, 2) float ndarray
        The rest metric at its points (mm^2 per UV unit^2).
    tol_mm : float
        Largest distance of a point from its piece, mm.
    max_pieces : int
        Most pieces (the fit stops splitting there).

    Returns
    -------
    list of (4, 2) float ndarray
        Control points of consecutive pieces (each starts where the last ends).
    """
    P = np.asarray(P, dtype=np.float64)
    if len(P) < 2:
        raise ValueError("a polyline needs at least 2 points")
    pieces: list[np.ndarray] = []
    stack = [(0, len(P) - 1)]
    while stack:
        a, b = stack.pop()
        C, _ = _fit_one(P[a:b + 1], W[a:b + 1])
        err = bezier_error_mm(C, P[a:b + 1], W[a:b + 1])
        if err.max() <= tol_mm or b - a < 4 or len(pieces) + len(stack) + 1 >= max_pieces:
            pieces.append((a, C))
            continue
        k = a + int(np.clip(np.argmax(err), 2, b - a - 2))
        stack.append((k, b))
        stack.append((a, k))
    pieces.sort(key=lambda x: x[0])
    return [C for _, C in pieces]


def surface_points(grid: CompressionGrid, uv: np.ndarray, V: np.ndarray, F: np.ndarray,
                   UV: np.ndarray) -> np.ndarray:
    """Points on the rest surface (k, 3), mm, at UV points (the triangle under each).

    Parameters
    ----------
    grid : CompressionGrid
        Gives the triangle under each point.
    uv : (k, 2) float ndarray
        Texture-space points.
    V : (n, 3) float ndarray
        Rest positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray
        Texture coordinates.

    Returns
    -------
    (k, 3) float64 ndarray
        mm; barycentric in the triangle found (extrapolated a little at the boundary).
    """
    size = grid.size
    i = np.clip(((1.0 - uv[:, 1]) * size).astype(int), 0, size - 1)
    j = np.clip((uv[:, 0] * size).astype(int), 0, size - 1)
    t = grid.tri[i, j]
    if (t < 0).any():   # the nearest texel with a triangle
        from scipy.ndimage import distance_transform_edt
        _, (ii, jj) = distance_transform_edt(grid.tri < 0, return_indices=True)
        t = np.where(t < 0, grid.tri[ii[i, j], jj[i, j]], t)
    c = UV[F[t]]                                    # (k, 3, 2)
    T = np.stack([c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]], axis=2)   # (k, 2, 2)
    det = T[:, 0, 0] * T[:, 1, 1] - T[:, 0, 1] * T[:, 1, 0]
    det = np.where(np.abs(det) > 1e-300, det, 1.0)
    r = uv - c[:, 0]
    b1 = (r[:, 0] * T[:, 1, 1] - r[:, 1] * T[:, 0, 1]) / det
    b2 = (T[:, 0, 0] * r[:, 1] - T[:, 1, 0] * r[:, 0]) / det
    X = V[F[t]]
    return X[:, 0] + b1[:, None] * (X[:, 1] - X[:, 0]) + b2[:, None] * (X[:, 2] - X[:, 0])
