"""Compression analysis: the 2D strain of a deformation in texture space.

For a rest surface (V, F) with its texture map UV and a deformed pose V' of the
same topology, the map rest -> pose restricted to a triangle is linear. With
J = dX/duv (3 x 2) the Jacobian of the texture map on the rest triangle and
J' = dX'/duv on the posed one, the metrics of texture space are

    G = J^T J   (rest),    G' = J'^T J'   (pose),   mm^2 per texture unit^2.

Write the rest tangent plane in the orthonormal frame E of the QR
factorisation J = E R (E (3, 2), R (2, 2) upper triangular: e1 along +u).
The deformation gradient in that frame is J' R^-1 and the right Cauchy-Green
tensor is ``C = R^-T G' R^-1`` (2 x 2, symmetric positive definite; C = I for
a rigid motion). Its eigenvalues are the squared principal stretches
lambda_1 <= lambda_2; its eigenvectors w, taken back to texture space as
``R^-1 w``, are the principal directions as UV directions. Equivalently the
stretches solve ``G' v = lambda^2 G v`` and the stretch along a UV direction
v is ``sqrt(v^T G' v / v^T G v)``.

The compression is ``c = 1 - lambda_1`` (0 where nothing shortens; the
fraction by which the most shortened direction shrinks, the shrinkage s of
Equation 4 across a wrinkle that runs along the least compressed direction).
Skin furrows form across the direction in which it shortens (the paper's
Sections 3 and 7): the wrinkle direction is the eigenvector of lambda_2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skinwrinkles.core.checks import check_array, check_F, check_V
from skinwrinkles.core.errors import ArgumentError
from skinwrinkles.mesh.geometry import corner_uv

__all__ = ["triangle_metrics", "cauchy_green", "principal_stretches", "Compression",
           "compression", "aggregate", "to_vertices", "stretch_along", "check_poses",
           "directional_compression"]


def triangle_metrics(V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrap_u: bool = False
                     ) -> np.ndarray:
    """The metric G = J^T J of texture space on each triangle, for one or many poses.

    Parameters
    ----------
    V : (n, 3) or (p, n, 3) float ndarray
        Vertex positions, mm (p poses of one topology).
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray
        Texture coordinates of the rest map.
    wrap_u : bool
        u is periodic (a cylindrical map).

    Returns
    -------
    (m, 2, 2) or (p, m, 2, 2) float64 ndarray
        mm^2 per texture unit^2; zero for triangles whose UV area is zero.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    cu = corner_uv(np.asarray(UV, dtype=np.float64), F, wrap_u)        # (m, 3, 2)
    d1, d2 = cu[:, 1] - cu[:, 0], cu[:, 2] - cu[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    ok = np.abs(det) > 1e-18
    det = np.where(ok, det, 1.0)
    inv = np.empty((len(F), 2, 2))                 # inverse of [d1 d2] (columns)
    inv[:, 0, 0], inv[:, 0, 1] = d2[:, 1] / det, -d2[:, 0] / det
    inv[:, 1, 0], inv[:, 1, 1] = -d1[:, 1] / det, d1[:, 0] / det
    inv[~ok] = 0.0
    X = V[..., F, :]                                # (..., m, 3, 3)
    E = np.stack([X[..., 1, :] - X[..., 0, :], X[..., 2, :] - X[..., 0, :]], axis=-1)
    J = np.einsum("...mij,mjk->...mik", E, inv)     # (..., m, 3, 2)
    return np.einsum("...mij,...mik->...mjk", J, J)


def _chol(G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """R = [[a, b], [0, c]] with R^T R = G (per matrix); also the valid mask."""
    g00, g01, g11 = G[..., 0, 0], G[..., 0, 1], G[..., 1, 1]
    ok = (g00 > 0) & (g00 * g11 - g01 * g01 > 1e-12 * np.maximum(g00 * g11, 1e-300))
    a = np.sqrt(np.where(ok, g00, 1.0))
    b = np.where(ok, g01, 0.0) / a
    c = np.sqrt(np.where(ok, np.maximum(g11 - b * b, 1e-300), 1.0))
    return a, b, c, ok


def cauchy_green(G_rest: np.ndarray, G_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The right Cauchy-Green tensor C = R^-T G' R^-1 in the rest tangent frame.

    Parameters
    ----------
    G_rest : (..., 2, 2) float ndarray
        Rest metric of texture space (:func:`triangle_metrics`).
    G_pose : (..., 2, 2) float ndarray
        Posed metric, broadcastable against ``G_rest``.

    Returns
    -------
    C : (..., 2, 2) float64 ndarray
        Dimensionless; the identity where the rest metric is degenerate.
    Rinv : (..., 2, 2) float64 ndarray
        R^-1, which takes tangent-frame vectors to UV directions.
    """
    G_rest = np.asarray(G_rest, dtype=np.float64)
    G_pose = np.asarray(G_pose, dtype=np.float64)
    a, b, c, ok = _chol(G_rest)
    p, q, r = 1.0 / a, -b / (a * c), 1.0 / c              # R^-1 = [[p, q], [0, r]]
    g00, g01, g11 = G_pose[..., 0, 0], G_pose[..., 0, 1], G_pose[..., 1, 1]
    ok = np.broadcast_to(ok, np.broadcast_shapes(ok.shape, g00.shape))
    p, q, r = (np.broadcast_to(x, ok.shape) for x in (p, q, r))
    C = np.empty(ok.shape + (2, 2))
    C[..., 0, 0] = p * p * g00
    C[..., 0, 1] = C[..., 1, 0] = p * (g00 * q + g01 * r)
    C[..., 1, 1] = g00 * q * q + 2.0 * g01 * q * r + g11 * r * r
    C[~ok] = np.eye(2)
    Rinv = np.zeros(ok.shape + (2, 2))
    Rinv[..., 0, 0], Rinv[..., 0, 1], Rinv[..., 1, 1] = p, q, r
    return C, Rinv


def principal_stretches(G_rest: np.ndarray, G_pose: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Principal stretches and their directions, as unit UV directions.

    Parameters
    ----------
    G_rest, G_pose : (..., 2, 2) float ndarray
        Rest and posed metrics of texture space.

    Returns
    -------
    stretch : (..., 2) float64 ndarray
        lambda_1 <= lambda_2 (posed length / rest length; 1 = unchanged).
    directions : (..., 2, 2) float64 ndarray
        ``directions[..., k, :]`` the unit UV direction of ``stretch[..., k]``.

    Examples
    --------
    A unit square squeezed to 80 % along u:

    >>> import numpy as np
    >>> s, d = principal_stretches(np.eye(2), np.diag([0.64, 1.0]))
    >>> s.round(3), abs(d[0]).round(3)
    (array([0.8, 1. ]), array([1., 0.]))
    """
    C, Rinv = cauchy_green(G_rest, G_pose)
    s, D = _eig(C, Rinv)
    return s, D


def _eig(C: np.ndarray, Rinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form eigen-decomposition of symmetric 2x2 C; vectors taken to UV by R^-1."""
    x, y, z = C[..., 0, 0], C[..., 0, 1], C[..., 1, 1]
    m = 0.5 * (x + z)
    d = np.hypot(0.5 * (x - z), y)
    th = 0.5 * np.arctan2(2.0 * y, x - z)          # direction of the larger eigenvalue
    c, s = np.cos(th), np.sin(th)
    W = np.empty(C.shape)
    W[..., 0, 0], W[..., 0, 1] = -s, c             # row k: the eigenvector of mu_k
    W[..., 1, 0], W[..., 1, 1] = c, s
    p, q, r = Rinv[..., 0, 0, None], Rinv[..., 0, 1, None], Rinv[..., 1, 1, None]
    D = np.empty(C.shape)                          # each row to UV: R^-1 w
    D[..., 0] = p * W[..., 0] + q * W[..., 1]
    D[..., 1] = r * W[..., 1]
    D /= np.maximum(np.linalg.norm(D, axis=-1, keepdims=True), 1e-300)
    mu = np.stack([m - d, m + d], axis=-1)
    return np.sqrt(np.maximum(mu, 0.0)), D


def stretch_along(G_rest: np.ndarray, G_pose: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The stretch along UV directions d: ``sqrt(d^T G' d / d^T G d)``.

    Parameters
    ----------
    G_rest, G_pose : (..., 2, 2) float ndarray
        Rest and posed metrics.
    d : (..., 2) float ndarray
        UV directions (any length).

    Returns
    -------
    (...) float64 ndarray
        Posed length over rest length.
    """
    num = np.einsum("...i,...ij,...j->...", d, G_pose, d)
    den = np.einsum("...i,...ij,...j->...", d, G_rest, d)
    return np.sqrt(np.maximum(num, 0.0) / np.maximum(den, 1e-300))


@dataclass
class Compression:
    """The strain of each pose, per element (triangle, vertex or texel).

    Attributes
    ----------
    stretch : (p, k, 2) ndarray
        Principal stretches lambda_1 <= lambda_2 per pose and element.
    directions : (p, k, 2, 2) ndarray
        Unit UV directions of the two stretches.
    C : (p, k, 2, 2) ndarray
        Right Cauchy-Green tensor in the rest tangent frame.
    """

    stretch: np.ndarray
    directions: np.ndarray
    C: np.ndarray

    @property
    def compression(self) -> np.ndarray:
        """(p, k): ``1 - lambda_1`` clipped at 0 (how much the most shortened direction shrinks)."""
        return np.maximum(1.0 - self.stretch[..., 0], 0.0)

    @property
    def compression_direction(self) -> np.ndarray:
        """(p, k, 2): unit UV direction of the largest shortening."""
        return self.directions[..., 0, :]

    @property
    def wrinkle_direction(self) -> np.ndarray:
        """(p, k, 2): unit UV direction of the least shortening (the furrows run along it)."""
        return self.directions[..., 1, :]


def check_poses(V: np.ndarray, poses) -> np.ndarray:
    """Deformed positions as a (p, n, 3) float array, checked against the rest V.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest positions.
    poses : (p, n, 3) or (n, 3) array_like, or list of (n, 3)
        Deformed positions.

    Returns
    -------
    (p, n, 3) float64 ndarray

    Raises
    ------
    ArgumentError
        (a ValueError) another shape, NaN or infinity.
    """
    P = np.asarray(poses, dtype=np.float64) if not isinstance(poses, list) else \
        np.stack([np.asarray(p, dtype=np.float64) for p in poses])
    if P.ndim == 2:
        P = P[None]
    if P.ndim != 3 or P.shape[1:] != V.shape:
        raise ArgumentError(f"poses must be (p, {len(V)}, 3), got {P.shape}", place="poses",
                            fix="give deformed vertex positions of the rest mesh's topology")
    if not np.isfinite(P).all():
        raise ArgumentError("poses contain NaN or infinity", place="poses",
                            fix="repair the deformed positions")
    return P


def compression(V: np.ndarray, F: np.ndarray, UV: np.ndarray, poses, wrap_u: bool = False
                ) -> Compression:
    """The per-triangle strain of each pose in texture space.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Rest vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray
        The rest mesh's texture map.
    poses : (p, n, 3) or (n, 3) float array_like, or list of (n, 3)
        Deformed positions, mm.
    wrap_u : bool
        u is periodic.

    Returns
    -------
    Compression
        Per pose and triangle.

    Raises
    ------
    ArgumentError
        (a ValueError) arrays of the wrong shape, NaN or infinity.
    """
    V = check_V(V)
    F = check_F(F, len(V))
    UV = check_array(UV, "UV", (len(V), 2))
    P = check_poses(V, poses)
    G0 = triangle_metrics(V, F, UV, wrap_u)
    Gp = triangle_metrics(P, F, UV, wrap_u)
    return compression_from_metrics(G0, Gp)


def compression_from_metrics(G_rest: np.ndarray, G_poses: np.ndarray) -> Compression:
    """The :class:`Compression` of metrics given per element (triangle, vertex, texel).

    Parameters
    ----------
    G_rest : (k, 2, 2) float ndarray
        Rest metrics.
    G_poses : (p, k, 2, 2) float ndarray
        Posed metrics.

    Returns
    -------
    Compression
    """
    C, Rinv = cauchy_green(G_rest[None], G_poses)
    s, D = _eig(C, Rinv)
    return Compression(stretch=s, directions=D, C=C)


__all__.append("compression_from_metrics")


def to_vertices(values: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted mean of per-triangle values at each vertex.

    Parameters
    ----------
    values : (..., m, ...) float ndarray
        Per-triangle values; the triangle axis is the first one after any
        leading pose axis whose length is not m (give (m, ...) or (p, m, ...)).
    V : (n, 3) float ndarray
        Rest positions (the weights are the rest areas), mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (..., n, ...) float64 ndarray
        Per vertex; vertices in no triangle get 0.
    """
    import scipy.sparse as sp
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    m, n = len(F), len(V)
    rows = F.ravel()
    cols = np.repeat(np.arange(m), 3)
    W = sp.csr_matrix((np.repeat(a, 3), (rows, cols)), shape=(n, m))
    tot = np.asarray(W.sum(axis=1)).ravel()
    W = sp.diags(1.0 / np.where(tot > 0, tot, 1.0)) @ W
    x = np.asarray(values, dtype=np.float64)
    axis = 0 if x.shape[0] == m else 1
    x = np.moveaxis(x, axis, 0)
    shp = x.shape
    out = (W @ x.reshape(m, -1)).reshape((n,) + shp[1:])
    return np.moveaxis(out, 0, axis)


def aggregate(comp: Compression, weights: np.ndarray | None = None) -> dict:
    """The largest compression over the poses, per element, and in which pose.

    Parameters
    ----------
    comp : Compression
        Per pose and element.
    weights : (p,) float ndarray, optional
        Unused poses get 0 (default all 1).

    Returns
    -------
    dict
        ``compression`` (k,) the largest ``1 - lambda_1`` over the poses (>= 0);
        ``pose`` (k,) int, the pose it happens in; ``direction`` (k, 2) the unit
        UV direction of that shortening; ``wrinkle_direction`` (k, 2) the
        perpendicular (least shortened) one; ``stretch`` (k, 2) the two
        stretches in that pose.
    """
    c = comp.compression
    if weights is not None:
        c = c * (np.asarray(weights, dtype=np.float64)[:, None] > 0)
    k = np.argmax(c, axis=0)
    idx = np.arange(c.shape[1])
    return {"compression": c[k, idx], "pose": k.astype(np.int64),
            "direction": comp.compression_direction[k, idx],
            "wrinkle_direction": comp.wrinkle_direction[k, idx],
            "stretch": comp.stretch[k, idx]}


def directional_compression(G_rest: np.ndarray, G_poses: np.ndarray, bins: int = 8
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The largest compression along each of ``bins`` UV directions, over the poses.

    Parameters
    ----------
    G_rest : (k, 2, 2) float ndarray
        Rest metrics per element (triangle or vertex).
    G_poses : (p, k, 2, 2) float ndarray
        Posed metrics.
    bins : int
        Directions, at angles ``180 j / bins`` degrees from +u (a line: 0 and 180 are one).

    Returns
    -------
    angles : (bins,) float64 ndarray
        Degrees counter-clockwise from +u.
    compression : (k, bins) float64 ndarray
        ``max over poses of 1 - stretch`` along each direction, clipped at 0.
    pose : (k, bins) int64 ndarray
        The pose it happens in.

    Examples
    --------
    >>> import numpy as np
    >>> a, c, p = directional_compression(np.eye(2)[None], np.diag([0.64, 1.0])[None, None], 4)
    >>> a, c.round(3)
    (array([  0.,  45.,  90., 135.]), array([[0.2  , 0.094, 0.   , 0.094]]))
    """
    bins = int(bins)
    if bins < 1:
        raise ArgumentError(f"bins must be 1 or more, got {bins}", place="bins", fix="give 8")
    ang = np.arange(bins) * 180.0 / bins
    d = np.stack([np.cos(np.radians(ang)), np.sin(np.radians(ang))], 1)      # (bins, 2)
    num = np.einsum("bi,pkij,bj->pkb", d, np.asarray(G_poses, float), d)
    den = np.einsum("bi,kij,bj->kb", d, np.asarray(G_rest, float), d)
    c = 1.0 - np.sqrt(np.maximum(num, 0.0) / np.maximum(den, 1e-300)[None])
    k = np.argmax(c, axis=0)
    return ang, np.maximum(np.take_along_axis(c, k[None], 0)[0], 0.0), k.astype(np.int64)
