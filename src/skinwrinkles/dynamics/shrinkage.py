"""Skin shrinkage perpendicular to a wrinkle (Section 7, Equation 4).

For a vertex v1 and the wrinkle direction d at v1 in texture space, let dp be d
turned by 90 degrees (unit length). Among the triangles around v1, take the
one v1v2v3 that the ray from v1 along dp enters (dp lies between its edges
v1v2 and v1v3 in texture space); L is the distance from v1 along dp to the
opposite edge v2v3. When the mesh is animated, edges v1v2 and v1v3 change
length by factors t2, t3 (3D length now / at rest); the texture-space edges
are scaled by the same factors (no texture coordinate moves) and L' is
measured the same way. Then (Equation 4)::

    s = (L - L') / L = 1 - L' / L

averaged over dp and -dp where both triangles exist (a boundary vertex may
have only one). s = 0 at rest and under any rigid motion, s < 0 where the skin
stretches across the wrinkle, up to 1 where it shrinks.

Closed form used here: write dp = a e2 + b e3 with e2 = uv2 - uv1,
e3 = uv3 - uv1 (a, b >= 0 because dp lies between them). The ray meets v2v3
at dp / (a + b), so L = 1 / (a + b). With the edges scaled, dp = (a / t2) e2'
+ (b / t3) e3', so L' = 1 / (a / t2 + b / t3) and::

    s = 1 - 1 / (w2 / t2 + w3 / t3),   w2 = a / (a + b),  w3 = b / (a + b)

Everything but t2 and t3 depends on texture space only, so
:class:`ShrinkageOperator` precomputes (v1, v2, v3, w2, w3) per vertex and side
and a frame costs one edge-length pass and a few gathers. The result is exact
for isotropic scaling (t2 = t3 = k gives L' = k L), and for a squeeze along
dp whenever the ray runs along a mesh edge (then w3 = 0 and t2 is the squeeze
itself), which is how the tests check it to 1e-9.

For fine-scale wrinkles the direction at a vertex is its direction field's
vector; for large-scale wrinkles it is the Bezier curve's tangent at the
nearest point (``WrinkleSet.tangent``). Where the direction is zero there is no
wrinkle and s = 0.
"""

from __future__ import annotations

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_UV, old_keywords
from skinwrinkles.mesh.geometry import corner_uv
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap

__all__ = ["shrinkage", "ShrinkageOperator", "shrinkage_map", "texture_direction"]

_EPS_CONE = 1e-9     # how far outside a triangle's cone a ray may be (edge rays)
_EPS_DIR = 1e-12     # directions shorter than this mean "no wrinkle here"


def _corner_edges(ts: TextureSpace, F: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per corner (3m of them): ids v1, v2, v3 and texture edges e2, e3 (3m, 2).

    When ``ts.wrap_u`` the edges are those of the triangle unwrapped by the one
    seam rule (:func:`skinwrinkles.mesh.geometry.corner_uv`).
    """
    v1 = F.reshape(-1)
    v2 = np.roll(F, -1, axis=1).reshape(-1)
    v3 = np.roll(F, -2, axis=1).reshape(-1)
    C = corner_uv(np.asarray(ts.uv, dtype=np.float64), F, ts.wrap_u)   # (m, 3, 2)
    e2 = (np.roll(C, -1, axis=1) - C).reshape(-1, 2)
    e3 = (np.roll(C, -2, axis=1) - C).reshape(-1, 2)
    return v1, v2, v3, e2, e3


class ShrinkageOperator:
    """Shrinkage (Equation 4) of many (vertex, direction) queries, precomputed.

    Built once from texture space; :meth:`__call__` then takes the rest and
    deformed positions (or :meth:`set_rest` once and then only deformed ones).

    Parameters
    ----------
    uv : (n, 2) ndarray
        Texture coordinates of the mesh's vertices.
    F : (m, 3) ndarray of int
        Triangles.
    directions : (j, 2) ndarray
        The wrinkle direction in texture space for each query (need not be
        unit; zero means no wrinkle, s = 0).
    vertices : (j,) ndarray of int, optional
        The vertex of each query; default ``arange(n)`` (then j = n).
    wrap_u : bool
        Texture u is periodic (cylindrical mapping).
    rest : (n, 3) ndarray, optional
        Rest positions, so calls need only the deformed ones.

    Attributes
    ----------
    valid : (j, 2) bool
        Whether the ray along +dp / -dp enters a triangle.
    """

    def __init__(self, uv: np.ndarray, F: np.ndarray, directions: np.ndarray,
                 vertices: np.ndarray | None = None, wrap_u: bool | None = None,
                 rest: np.ndarray | None = None) -> None:
        ts = as_texture_space(uv, wrap_u)
        uv = np.asarray(ts.uv, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        d = np.asarray(directions, dtype=np.float64)
        n = uv.shape[0]
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValueError(f"uv must be (n, 2), got {uv.shape}")
        if F.ndim != 2 or F.shape[1] != 3:
            raise ValueError(f"F must be (m, 3), got {F.shape}")
        q = np.arange(n) if vertices is None else np.asarray(vertices, dtype=np.int64)
        if d.shape != (q.shape[0], 2):
            raise ValueError(f"directions must be ({q.shape[0]}, 2), got {d.shape}")
        self.n = n
        self.vertices = q
        j = q.shape[0]

        # dp: the direction turned by 90 degrees, unit; zero where there is no wrinkle
        norm = np.hypot(d[:, 0], d[:, 1])
        has = norm > _EPS_DIR
        dp = np.zeros_like(d)
        dp[has, 0] = -d[has, 1] / norm[has]
        dp[has, 1] = d[has, 0] / norm[has]

        v1, v2, v3, e2, e3 = _corner_edges(ts, F)
        # corners of each vertex, grouped (CSR over vertices)
        order = np.argsort(v1, kind="stable")
        starts = np.searchsorted(v1[order], np.arange(n + 1))
        counts = np.diff(starts)[q]
        # every (query, corner of its vertex) pair
        qi = np.repeat(np.arange(j), counts)
        offs = np.arange(qi.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
        ci = order[starts[q][qi] + offs]

        E2, E3 = e2[ci], e3[ci]
        det = E2[:, 0] * E3[:, 1] - E2[:, 1] * E3[:, 0]
        ok_det = np.abs(det) > 1e-300
        det = np.where(ok_det, det, 1.0)

        self.valid = np.zeros((j, 2), dtype=bool)
        self._ids = np.zeros((2, j, 3), dtype=np.int64)      # v1, v2, v3 per side
        self._w = np.zeros((2, j, 2), dtype=np.float64)     # w2, w3 per side
        for side, sign in enumerate((1.0, -1.0)):
            p = sign * dp[qi]
            a = (p[:, 0] * E3[:, 1] - p[:, 1] * E3[:, 0]) / det
            b = (E2[:, 0] * p[:, 1] - E2[:, 1] * p[:, 0]) / det
            tot = a + b
            inside = ok_det & has[qi] & (a >= -_EPS_CONE) & (b >= -_EPS_CONE) & (tot > 0)
            # the most interior triangle wins (a ray along an edge touches two)
            score = np.where(inside, np.minimum(a, b) / np.where(tot > 0, tot, 1.0), -np.inf)
            best = np.full(j, -np.inf)
            np.maximum.at(best, qi, score)
            winner = inside & (score == best[qi])
            # keep the first winner per query (deterministic)
            widx = np.flatnonzero(winner)
            qw, first = np.unique(qi[widx], return_index=True)
            pick = widx[first]
            c = ci[pick]
            self.valid[qw, side] = True
            self._ids[side, qw] = np.stack([v1[c], v2[c], v3[c]], axis=1)
            w2 = np.clip(a[pick] / tot[pick], 0.0, 1.0)
            self._w[side, qw, 0] = w2
            self._w[side, qw, 1] = 1.0 - w2

        # unique edges used, so a frame measures each edge once
        ea = np.concatenate([self._ids[:, :, [0, 1]].reshape(-1, 2),
                             self._ids[:, :, [0, 2]].reshape(-1, 2)])
        ea.sort(axis=1)
        # one int64 key per edge: a 1-D unique is much faster than unique(axis=0)
        keys, inv = np.unique(ea[:, 0] * np.int64(n) + ea[:, 1], return_inverse=True)
        self._edges = np.stack([keys // n, keys % n], axis=1)
        inv = inv.reshape(-1)
        half = 2 * j
        self._e2 = inv[:half].reshape(2, j)
        self._e3 = inv[half:].reshape(2, j)
        self._valid2 = np.ascontiguousarray(self.valid.T)
        nvalid = self.valid.sum(axis=1)
        self._avg = np.where(nvalid > 0, 1.0 / np.maximum(nvalid, 1), 0.0)
        self._rest_len: np.ndarray | None = None
        if rest is not None:
            self.set_rest(rest)

    def _lengths(self, V: np.ndarray) -> np.ndarray:
        d = V[self._edges[:, 1]] - V[self._edges[:, 0]]
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def set_rest(self, rest: np.ndarray) -> None:
        """Store the rest positions' edge lengths (n, 3).

        Parameters
        ----------
        rest : (n, 3) float ndarray
            Rest vertex positions, mm.
        """
        rest = np.asarray(rest, dtype=np.float64)
        if rest.shape != (self.n, 3):
            raise ValueError(f"rest must be ({self.n}, 3), got {rest.shape}")
        L = self._lengths(rest)
        # a zero-length rest edge cannot be scaled; treat it as unchanged
        self._rest_inv = np.where(L > 0, 1.0 / np.where(L > 0, L, 1.0), 0.0)
        self._rest_len = L
        self._rest = rest.copy()

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """Flat arrays for a compiled per-frame kernel (see :mod:`skinwrinkles.dynamics.frame`).

        Returns ``edges`` (e, 2) the edges measured, ``rest_inv`` (e,) 1 / their
        rest length (0 for a zero-length edge, read as "unchanged"), ``e2``,
        ``e3`` (2, j) the edge v1v2 and v1v3 of each query side, ``w`` (2, j, 2)
        the weights w2, w3 and ``valid`` (2, j).

        Returns
        -------
        edges : (e, 2) int64 ndarray
            The edges measured.
        rest_inv : (e,) float64 ndarray
            1 / their rest length, 1/mm (0 for a zero-length edge, read as "unchanged").
        e2, e3 : (2, j) int64 ndarray
            The edges v1v2 and v1v3 of each query side.
        w : (2, j, 2) float64 ndarray
            The weights w2, w3.
        valid : (2, j) bool ndarray
            Which sides have a triangle across the wrinkle.
        """
        if self._rest_len is None:
            raise ValueError("no rest positions: call set_rest first")
        c = np.ascontiguousarray
        return (c(self._edges, dtype=np.int64), c(self._rest_inv), c(self._e2, dtype=np.int64),
                c(self._e3, dtype=np.int64), c(self._w), c(self._valid2))

    def __call__(self, deformed: np.ndarray, rest: np.ndarray | None = None) -> np.ndarray:
        """Shrinkage s of every query.

        Parameters
        ----------
        deformed : (n, 3) ndarray
            Animated vertex positions.
        rest : (n, 3) ndarray, optional
            Rest positions; needed unless given at construction or by
            :meth:`set_rest`.

        Returns
        -------
        (j,) ndarray
            s per query, <= 1; 0 where no triangle lies across the wrinkle.
        """
        if rest is not None:
            self.set_rest(rest)
        if self._rest_len is None:
            raise ValueError("no rest positions: pass rest= or call set_rest first")
        deformed = np.asarray(deformed, dtype=np.float64)
        if deformed.shape != (self.n, 3):
            raise ValueError(f"deformed must be ({self.n}, 3), got {deformed.shape}")
        t = self._lengths(deformed) * self._rest_inv
        t = np.where(self._rest_len > 0, t, 1.0)
        return self.from_edge_scale(t)

    def from_edge_scale(self, t: np.ndarray) -> np.ndarray:
        """Shrinkage from the scale factor of each edge in :attr:`edges`.

        Parameters
        ----------
        t : (e,) float ndarray
            Deformed / rest length of each edge in :attr:`edges` (dimensionless).

        Returns
        -------
        (j,) float64 ndarray
            Shrinkage s per query (Equation 4), <= 1.
        """
        t2, t3 = t[self._e2], t[self._e3]
        # L'/L = 1 / (w2 / t2 + w3 / t3) = t2 t3 / (w2 t3 + w3 t2); a collapsed
        # edge (den = 0) means full shrinkage, L' = 0
        den = self._w[:, :, 0] * t3 + self._w[:, :, 1] * t2
        ratio = np.divide(t2 * t3, den, out=np.zeros_like(den), where=den > 0)
        s_side = np.where(self._valid2, 1.0 - ratio, 0.0)
        return s_side.sum(axis=0) * self._avg

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) the mesh edges a frame measures."""
        return self._edges


@old_keywords(uv="UV", faces="F")
def shrinkage(UV: np.ndarray, F: np.ndarray, rest: np.ndarray, deformed: np.ndarray,
              directions: np.ndarray, wrap_u: bool | None = None) -> np.ndarray:
    """Shrinkage of the skin perpendicular to a wrinkle at each vertex (Equation 4).

    Parameters
    ----------
    UV : (n, 2) float ndarray
        Texture coordinates, texture space ([0, 1]^2, v up). (The old keyword
        ``uv=`` still works.)
    F : (m, 3) int ndarray
        Triangles. (The old keyword ``faces=`` still works.)
    rest, deformed : (n, 3) float ndarray
        Vertex positions at rest and animated, mm.
    directions : (n, 2) float ndarray
        The wrinkle direction in texture space at each vertex (zero: none).
    wrap_u : bool
        Texture u is periodic (cylindrical mapping).

    Returns
    -------
    (n,) float64 ndarray
        s = 1 - L'/L, dimensionless, averaged over dp and -dp: 0 at rest,
        < 0 stretched, up to 1 shrunk.

    Raises
    ------
    ArgumentError
        (a ValueError naming the argument) for arrays of the wrong shape, NaN
        or indices out of range.

    Examples
    --------
    >>> import numpy as np
    >>> uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    >>> F = np.array([[0, 1, 3], [0, 3, 2]])
    >>> V = np.c_[uv, np.zeros(4)]
    >>> d = np.tile([1.0, 0.0], (4, 1))            # wrinkles along u
    >>> squeezed = V * [1.0, 0.8, 1.0]             # skin squeezed across them
    >>> np.round(shrinkage(uv, F, V, squeezed, d), 12)
    array([0.2, 0.2, 0.2, 0.2])
    """
    ts = as_texture_space(UV, wrap_u)
    UV = ts.uv
    UV = check_UV(UV)
    n = len(UV)
    F = check_F(F, n, vertices="UV")
    rest = check_array(rest, "rest", (n, 3))
    deformed = check_array(deformed, "deformed", (n, 3))
    directions = check_array(directions, "directions", (n, 2))
    op = ShrinkageOperator(ts.with_UV(UV), F, directions)
    return op(deformed, rest)


def texture_direction(V: np.ndarray, F: np.ndarray, uv: np.ndarray, direction: np.ndarray,
                      wrap_u: bool | None = None) -> np.ndarray:
    """A 3D direction pushed into texture space at every vertex (unit, (n, 2)).

    Each triangle maps the tangent part of ``direction`` through its linear
    map from 3D to texture space; a vertex takes the area-weighted mean of its
    triangles'. Handy to say "wrinkles running horizontally" on a mapped mesh.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    direction : (3,) or (n, 3) ndarray
        The 3D direction, one for all vertices or one per vertex.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).

    Returns
    -------
    (n, 2) ndarray
        Unit texture-space directions (zero where undefined).
    """
    ts = as_texture_space(uv, wrap_u)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    d = np.broadcast_to(np.asarray(direction, dtype=np.float64), V.shape)
    _, _, _, T1, T2 = _corner_edges(ts, F[:, [0, 1, 2]])
    T1, T2 = T1[0::3], T2[0::3]                          # corner 0 of each face
    E1 = V[F[:, 1]] - V[F[:, 0]]
    E2 = V[F[:, 2]] - V[F[:, 0]]
    w = d[F].mean(axis=1)
    # least squares w ~ a E1 + b E2 (the tangent part of w)
    g11 = np.einsum("ij,ij->i", E1, E1)
    g12 = np.einsum("ij,ij->i", E1, E2)
    g22 = np.einsum("ij,ij->i", E2, E2)
    r1 = np.einsum("ij,ij->i", E1, w)
    r2 = np.einsum("ij,ij->i", E2, w)
    det = g11 * g22 - g12 * g12
    ok = det > 1e-300
    det = np.where(ok, det, 1.0)
    a = np.where(ok, (g22 * r1 - g12 * r2) / det, 0.0)
    b = np.where(ok, (g11 * r2 - g12 * r1) / det, 0.0)
    area = 0.5 * np.sqrt(np.maximum(det, 0.0))
    t = (a[:, None] * T1 + b[:, None] * T2)
    ln = np.linalg.norm(t, axis=1)
    t = t / np.where(ln > 0, ln, 1.0)[:, None] * area[:, None]
    out = np.zeros((len(V), 2))
    for k in range(3):
        np.add.at(out, F[:, k], t)
    ln = np.linalg.norm(out, axis=1)
    return out / np.where(ln > 0, ln, 1.0)[:, None]


def shrinkage_map(uv: np.ndarray, F: np.ndarray, s: np.ndarray, size: int,
                  wrap_u: bool | None = None) -> np.ndarray:
    """Per-vertex shrinkage interpolated inside the triangles into an image.

    Parameters
    ----------
    uv : (n, 2) ndarray
    F : (m, 3) ndarray of int
    s : (n,) ndarray
        Per-vertex shrinkage.
    size : int
        Image side in pixels.
    wrap_u : bool

    Returns
    -------
    (size, size) ndarray
        Row 0 at v = 1; NaN where no triangle maps.
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    # here, not at the top: the rasteriser compiles with numba, and `import skinwrinkles`
    # (which binds `shrinkage`) stays cheap
    from skinwrinkles.texture.raster import rasterize_attribute
    img = rasterize_attribute(uv, F, np.asarray(s, dtype=np.float64), size, wrap_u)
    return np.asarray(img, dtype=np.float64).reshape(size, size)
