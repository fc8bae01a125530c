"""The quality of a texture-space map: areas, corner angles, the map's local scale and
the report :func:`mapping_report` (flipped triangles, boundary crossings, distortion).
"""

from __future__ import annotations

import igl
import numpy as np

from skinwrinkles.core.checks import check_F, check_UV, check_V, old_keywords
from skinwrinkles.mesh.geometry import corner_uv, used_vertices, vertex_components
from skinwrinkles.texture.crossings import boundary_crossing_faces
from skinwrinkles.texture.uv import uv_and_wrap

__all__ = ["signed_areas", "triangle_areas", "jacobian_scale", "boundary_edges", "corner_angles", "mapping_report"]


def signed_areas(C: np.ndarray) -> np.ndarray:
    """Signed areas of triangles given by their 2D corners.

    Parameters
    ----------
    C : (m, 3, 2) ndarray
        Corner coordinates (e.g. :func:`~skinwrinkles.mesh.geometry.corner_uv`).

    Returns
    -------
    (m,) ndarray
        Areas in the units of C squared; positive for counter-clockwise corners.

    Examples
    --------
    >>> float(signed_areas(np.array([[[0, 0], [1, 0], [0, 1]]], float))[0])
    0.5
    """
    e1 = C[:, 1] - C[:, 0]
    e2 = C[:, 2] - C[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def triangle_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Triangle areas in 3D (libigl's doublearea, halved).

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices, mm.
    F : (m, 3) ndarray of int
        Triangles.

    Returns
    -------
    (m,) ndarray
        Areas, mm^2.
    """
    if len(F) == 0:
        return np.zeros(0)
    return 0.5 * igl.doublearea(np.ascontiguousarray(V, dtype=np.float64),
                                np.ascontiguousarray(F, dtype=np.int64))


def jacobian_scale(V: np.ndarray, F: np.ndarray, uv: np.ndarray, wrap_u: bool | None = None
                   ) -> np.ndarray:
    """Millimetres per texture unit of each triangle: sqrt(3D area / texture area).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    (m,) float64; inf for a triangle of zero texture area.
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    a3 = triangle_areas(np.asarray(V, float), np.asarray(F, np.int64))
    auv = np.abs(signed_areas(corner_uv(uv, F, wrap_u)))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(auv > 0, np.sqrt(a3 / np.where(auv > 0, auv, 1.0)), np.inf)


def boundary_edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges that belong to one triangle only (libigl's boundary_facets).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    E : (b, 2) int64, vertex ids in the owning triangle's order
    face : (b,) int64, the owning triangle
    corner : (b,) int64, the corner (0, 1, 2) where the edge starts

    The edges come in libigl's order (not sorted).
    """
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        z = np.zeros(0, dtype=np.int64)
        return np.zeros((0, 2), dtype=np.int64), z, z.copy()
    E, face, opposite = igl.boundary_facets(F)
    return (np.asarray(E, dtype=np.int64).reshape(-1, 2), np.asarray(face, dtype=np.int64),
            (np.asarray(opposite, dtype=np.int64) + 1) % 3)


def corner_angles(P: np.ndarray) -> np.ndarray:
    """Corner angles of triangles given by their corners (libigl's internal_angles).

    Parameters
    ----------
    P : (m, 3, d) ndarray
        Corner coordinates, d = 2 or 3.

    Returns
    -------
    (m, 3) ndarray
        Angles in radians; a corner beside a zero-length edge gets 0.
    """
    m, _, d = P.shape
    if m == 0:
        return np.zeros((0, 3))
    A = igl.internal_angles(np.ascontiguousarray(P.reshape(3 * m, d), dtype=np.float64),
                            np.arange(3 * m, dtype=np.int64).reshape(m, 3))
    return np.nan_to_num(A, nan=0.0)


@old_keywords(uv="UV")
def mapping_report(V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrap_u: bool = False) -> dict:
    """How good a texture-space map is.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray
        Texture coordinates, texture space (the old keyword ``uv=`` still works).
    wrap_u : bool
        u is periodic (cylindrical map).

    Returns
    -------
    dict with
      ``flipped``: triangles whose texture-space orientation is opposite to the majority
      of their connected piece (UV island);
      ``mirrored_islands``: pieces, of several, whose majority is clockwise (mirrored
      UVs: handled, not flipped);
      ``degenerate``: triangles of (relatively) zero texture area;
      ``overlapping``: triangles known to overlap others: the flipped ones and the
      owners of boundary edges that cross other boundary edges (a map with
      neither has none);
      ``boundary_crossings``: the owners of crossing boundary edges alone;
      ``one_to_one``: no flipped, degenerate or overlapping triangle;
      ``first_flipped``, ``first_overlapping``: a face id or -1;
      ``area_distortion_mean``: mean |log r|, r = (texture area / total) / (3D area / total);
      ``area_distortion_worst``: max over triangles of max(r, 1/r);
      ``angle_distortion_mean`` / ``angle_distortion_worst``: mean and max over
      corners of |angle in 3D - angle in texture space|, degrees;
      ``texel_mm``: median mm per texture unit (:func:`jacobian_scale`);
      ``texel_aspect``: 90th / 10th percentile of that scale (1 = uniform);
      ``in_unit_square``: every used vertex in [0, 1]^2 (u taken modulo 1 if it wraps);
      ``n_vertices``, ``n_faces``.
    """
    V = check_V(V)
    F = check_F(F, len(V))
    uv = check_UV(UV, len(V))
    C = corner_uv(uv, F, wrap_u)
    sa = signed_areas(C)
    a3 = triangle_areas(V, F)
    tiny = 1e-12 * max(np.abs(sa).mean() if len(sa) else 0.0, 1e-300)
    degenerate = np.abs(sa) <= tiny
    # orientation is judged per connected piece (a UV island): a mirrored island, common
    # in production atlases (one half of a face mirrored onto the other), is not flipped
    _, lab = vertex_components(F, len(V)) if len(F) else (0, np.zeros(len(V), np.int64))
    comp = lab[F[:, 0]] if len(F) else np.zeros(0, np.int64)
    k = int(comp.max()) + 1 if len(comp) else 0
    pos = np.bincount(comp, weights=(sa > tiny).astype(float), minlength=k)
    neg = np.bincount(comp, weights=(sa < -tiny).astype(float), minlength=k)
    maj = np.where(pos >= neg, 1.0, -1.0)
    mirrored = int(((maj < 0) & (neg > 0)).sum()) if k > 1 else 0
    majority = maj[comp] if len(comp) else 1.0
    flipped = (sa * majority < -tiny)
    E, bface, bcorner = boundary_edges(F)
    crossing = boundary_crossing_faces(C, bface, bcorner, E, wrap_u)
    overl = np.union1d(np.flatnonzero(flipped), crossing)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (np.abs(sa) / max(np.abs(sa).sum(), 1e-300)) / (a3 / max(a3.sum(), 1e-300))
        r = np.where(np.isfinite(r), r, 1.0)
        rr = np.clip(r, 1e-12, None)
        logr = np.abs(np.log(rr))
    C3 = V[F]
    Cuv = np.concatenate([C, np.zeros(C.shape[:2] + (1,))], axis=2)
    dang = np.degrees(np.abs(corner_angles(C3) - corner_angles(Cuv)))
    js = jacobian_scale(V, F, uv, wrap_u)
    jsf = js[np.isfinite(js)]
    used = used_vertices(F, len(V))
    uu = uv[used]
    if wrap_u:
        uu = np.stack([np.mod(uu[:, 0], 1.0), uu[:, 1]], axis=1)
    eps = 1e-9
    return {
        "n_vertices": int(len(V)),
        "n_faces": int(len(F)),
        "flipped": int(flipped.sum()),
        "mirrored_islands": mirrored,
        "first_flipped": int(np.flatnonzero(flipped)[0]) if flipped.any() else -1,
        "degenerate": int(degenerate.sum()),
        "first_degenerate": int(np.flatnonzero(degenerate)[0]) if degenerate.any() else -1,
        "boundary_crossings": int(len(crossing)),
        "overlapping": int(len(overl)),
        "first_overlapping": int(overl[0]) if len(overl) else -1,
        "one_to_one": bool(not flipped.any() and not degenerate.any() and len(overl) == 0),
        "area_distortion_mean": float(logr.mean()) if len(logr) else 0.0,
        "area_distortion_worst": float(np.max(np.maximum(rr, 1 / rr))) if len(rr) else 1.0,
        "angle_distortion_mean": float(dang.mean()) if dang.size else 0.0,
        "angle_distortion_worst": float(dang.max()) if dang.size else 0.0,
        "texel_mm": float(np.median(jsf)) if len(jsf) else float("inf"),
        "texel_aspect": float(np.percentile(jsf, 90) / np.percentile(jsf, 10))
        if len(jsf) else float("inf"),
        "in_unit_square": bool(len(uu) == 0 or (uu.min() >= -eps and uu.max() <= 1 + eps)),
    }
