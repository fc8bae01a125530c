"""Texture space: a one-to-one map of the body-part mesh into the unit square (Section 4).

The paper maps the mesh by planar or cylindrical projection, scales it "so
that it better fits the unit square texture space", moves some boundary
vertices "so that the boundary becomes less concave", fixes the boundary and
smooths the interior by the harmonic map of Eck et al. (cotangent spring
weights), Figure 3 a/b/c. This module does those three stages and offers
libigl's least-squares conformal map (free boundary, two pinned vertices per
connected component) as the better-founded alternative.

Stages (each kept in :attr:`TextureSpace.stages`, for the Figure 3 pictures):

a. projection: ``"uv"`` (the mesh's own texture coordinates), ``"planar"``
   (along an axis; by default the normal of the least-squares plane of the
   vertices, oriented towards the mean vertex normal) or ``"cylindrical"``
   (around an axis, by default the vertices' principal direction through their
   centroid; u = angle / 2 pi from the seam, v along the axis; u wraps).
b. scaled to fit [margin, 1 - margin]^2 (``fit = "uniform"`` keeps the aspect,
   ``"stretch"`` fills both directions), and, before a harmonic solve, the
   outer boundary made less concave (``convexify``; see :func:`convexify_boundary`).
c. distortion minimised: ``"harmonic"`` (boundary fixed, interior by the
   cotangent Laplacian of the 3D mesh; with a cylindrical map u is solved as a
   periodic coordinate, so the seam needs no cut) or ``"lscm"`` (then scaled to
   fit again).

Orientation: seen from outside the skin (along the vertex normals) u runs to
the right and v up, so triangles that are counter-clockwise seen from outside
are counter-clockwise in texture space.

Cylindrical maps: u spans [0, 1) and wraps; a triangle across the seam has
corners on both sides, and :func:`corner_uv` unwraps it. A closed cap (a
fingertip) cannot be mapped one-to-one by a cylinder: the triangles around the
axis fold and :func:`map_mesh` says so. With ``fit = "uniform"`` v uses the
same scale as u (one unit of u is the circumference at the median radius) if
the part is shorter than its circumference, otherwise v is squeezed to fit and
the report's ``texel_aspect`` says by how much.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import igl
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from skinwrinkles.mesh.geometry import corner_uv, used_vertices, vertex_components
from skinwrinkles.core.checks import (check_choice, check_F, check_fields, check_UV, check_V,
                                      old_keywords)
from skinwrinkles.core.errors import ArgumentError, MappingError
from skinwrinkles.core.params import document_fields, param
from skinwrinkles.texture.crossings import boundary_crossing_faces
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap

__all__ = ["MappingOptions", "TextureSpace", "as_texture_space", "uv_and_wrap", "map_mesh",
           "texture_map", "mapping_report",
           "corner_uv", "jacobian_scale", "convexify_boundary", "boundary_edges",
           "project_planar", "project_cylindrical", "harmonic_map", "lscm_map",
           "split_loops", "fit_unit_square", "dirichlet_solve", "cotangent_matrix"]


@document_fields
@dataclass
class MappingOptions:
    """The ``[mapping]`` table: how the mesh is mapped into texture space."""

    method: str = param("planar", choices=("uv", "planar", "cylindrical"),
                        doc="uv: the mesh's own UVs; planar or cylindrical projection.")
    axis: list[float] = param([], doc="projection axis (3 floats); empty = fitted "
                              "(planar: best-fit plane normal; cylindrical: principal axis).")
    up: list[float] = param([], doc="planar: the 3D direction that becomes +v (3 floats); "
                            "empty = the longest in-plane principal direction.")
    axis_point: list[float] = param([], doc="cylindrical: a point on the axis, mm (3 floats); "
                                    "empty = the vertices' centroid.")
    seam_angle: float = param(0.0, lo=-360.0, hi=360.0,
                              doc="cylindrical: angle of the seam u = 0 around the axis, degrees, "
                                  "from the world axis most perpendicular to the cylinder's.")
    minimize: str = param("harmonic", choices=("none", "harmonic", "lscm"),
                          doc="distortion minimisation: none, harmonic (boundary fixed, "
                              "Eck et al.'s cotangent weights) or lscm (free boundary).")
    convexify: float = param(0.0, lo=0.0, hi=1.0,
                             doc="harmonic: how far the outer boundary moves towards its "
                                 "convex hull (0 = as projected, 1 = all the way).")
    margin: float = param(0.02, lo=0.0, hi=0.2, hi_open=True,
                          doc="fraction of the unit square left free at each side.")
    fit: str = param("uniform", choices=("uniform", "stretch"),
                     doc="uniform keeps the aspect ratio; stretch fills the square.")
    weights: str = param("cotangent", choices=("cotangent", "mean_value"),
                         doc="harmonic: spring weights, Eck et al.'s cotangent ones (the "
                             "paper's) or Floater's mean-value ones (always positive).")
    holes: str = param("fill", choices=("fill", "fixed"),
                       doc="harmonic: holes (eyes, mouth) filled for the solve so they move "
                           "with the interior, or fixed as projected.")

    def validate(self) -> None:
        """Check the values together (what a range per field cannot say).

        Raises
        ------
        ValueError
            Naming the first bad field and what it must be.
        """
        for name, ok in (("method", ("uv", "planar", "cylindrical")),
                         ("minimize", ("none", "harmonic", "lscm")),
                         ("fit", ("uniform", "stretch")), ("holes", ("fill", "fixed")),
                         ("weights", ("cotangent", "mean_value"))):
            if getattr(self, name) not in ok:
                raise ValueError(f"mapping.{name} must be one of {', '.join(ok)}")
        for name, n in (("axis", 3), ("up", 3), ("axis_point", 3)):
            val = getattr(self, name)
            if len(val) not in (0, n):
                raise ValueError(f"mapping.{name} must be empty or {n} numbers")
        for name in ("axis", "up"):
            if len(getattr(self, name)) and np.linalg.norm(getattr(self, name)) == 0:
                raise ValueError(f"mapping.{name} must not be the zero vector")
        if self.method == "cylindrical" and self.minimize == "lscm":
            raise ValueError('mapping.minimize = "lscm" needs a cut mesh; with a cylindrical '
                             'map use "harmonic" or "none"')


# ---------------------------------------------------------------- geometry helpers

def _unit(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x / np.linalg.norm(x)


def _sign_fix(d: np.ndarray) -> np.ndarray:
    """A principal direction with a deterministic sign: largest component positive."""
    return d if d[np.argmax(np.abs(d))] >= 0 else -d


def _mean_normal(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted mean face normal (faces counter-clockwise seen from outside)."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    return np.cross(e1, e2).sum(axis=0)


def project_planar(V: np.ndarray, F: np.ndarray, axis=None, up=None
                   ) -> tuple[np.ndarray, dict]:
    """Planar projection along ``axis``, in millimetres.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    axis : (3,) float or None
        Direction of projection (towards the viewer). None: the normal of the
        least-squares plane of the used vertices, oriented towards the mean normal.
    up : (3,) float or None
        The direction that becomes +v. None: the in-plane principal direction of
        largest spread (sign: largest component positive).

    Returns
    -------
    uv : (n, 2) float64, mm in the plane (not yet fitted)
    info : dict with ``axis``, ``up``, ``right`` (3 floats each)
    """
    P = V[used_vertices(F, len(V))]
    c = P.mean(axis=0)
    if axis is None or len(axis) == 0:
        _, _, vt = np.linalg.svd(P - c, full_matrices=False)
        n = vt[2]
        if n @ _mean_normal(V, F) < 0:
            n = -n
    else:
        n = _unit(axis)
    if up is None or len(up) == 0:
        Q = (P - c) - np.outer((P - c) @ n, n)
        _, _, vt = np.linalg.svd(Q, full_matrices=False)
        e_v = _sign_fix(vt[0])
    else:
        e_v = np.asarray(up, dtype=np.float64)
        e_v = e_v - (e_v @ n) * n
        if np.linalg.norm(e_v) < 1e-9:
            raise MappingError("mapping.up is parallel to the projection axis",
                               place="mapping.up", fix="give an up direction across the axis")
        e_v = _unit(e_v)
    e_u = np.cross(e_v, n)  # right-handed: u right, v up, n towards the viewer
    uv = np.stack([(V - c) @ e_u, (V - c) @ e_v], axis=1)
    return uv, {"axis": n.tolist(), "up": e_v.tolist(), "right": e_u.tolist()}


def project_cylindrical(V: np.ndarray, F: np.ndarray, axis=None, axis_point=None,
                        seam_angle: float = 0.0) -> tuple[np.ndarray, dict]:
    """Cylindrical projection: u = angle / 2 pi in [0, 1) from the seam, v along the axis.

    Angles are measured right-handedly about ``axis`` from the world axis (x, y
    or z) most perpendicular to it, plus ``seam_angle`` degrees. v is in units
    of the circumference at the median radius (so u and v have the same scale).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    axis : (3,) float or None
        The cylinder's axis; None: the vertices' principal direction.
    axis_point : (3,) float or None
        A point on the axis, mm; None: the used vertices' centroid.
    seam_angle : float
        Angle of the seam u = 0 around the axis, degrees.

    Returns
    -------
    uv : (n, 2) float64; u in [0, 1), v in circumferences
    info : dict with ``axis``, ``axis_point``, ``circumference_mm``
    """
    P = V[used_vertices(F, len(V))]
    if axis_point is None or len(axis_point) == 0:
        c = P.mean(axis=0)
    else:
        c = np.asarray(axis_point, dtype=np.float64)
    if axis is None or len(axis) == 0:
        _, _, vt = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)
        a = _sign_fix(_cylinder_axis(V, F, vt[0]))
    else:
        a = _unit(axis)
    ref = np.eye(3)[np.argmin(np.abs(a))]
    e1 = _unit(ref - (ref @ a) * a)
    e2 = np.cross(a, e1)
    D = V - c
    ang = np.arctan2(D @ e2, D @ e1) - np.radians(seam_angle)
    u = np.mod(ang / (2 * np.pi), 1.0)
    u[u >= 1.0] = 0.0
    radial = D - np.outer(D @ a, a)
    r = np.median(np.linalg.norm(radial[used_vertices(F, len(V))], axis=1))
    circ = 2 * np.pi * max(r, 1e-12)
    v = (D @ a) / circ
    return np.stack([u, v], axis=1), {"axis": a.tolist(), "axis_point": c.tolist(),
                                      "circumference_mm": float(circ)}


def _cylinder_axis(V: np.ndarray, F: np.ndarray, longest: np.ndarray) -> np.ndarray:
    """The fitted cylinder axis: the vertices' longest principal direction, unless the
    direction the surface normals least point along is clearly more perpendicular to them.

    The longest direction is the axis of a long tube but lies across a short, wide one
    (a wrist band, a squat scan), whose map then folds; the normals of a tube are
    perpendicular to its axis whatever its proportions.
    """
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = np.linalg.norm(n, axis=1)
    ok = area > 0
    if not ok.any():
        return longest
    n, area = n[ok] / area[ok, None], area[ok]
    _, vecs = np.linalg.eigh((n * area[:, None]).T @ n)
    across = vecs[:, 0]
    score = lambda x: float(area @ np.abs(n @ x)) / float(area.sum())  # mean |n . axis|
    return across if score(across) < score(longest) - 0.05 else longest


def _signed_areas(C: np.ndarray) -> np.ndarray:
    e1 = C[:, 1] - C[:, 0]
    e2 = C[:, 2] - C[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _areas3(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m,) triangle areas in 3D (libigl's doublearea, halved)."""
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
    a3 = _areas3(np.asarray(V, float), np.asarray(F, np.int64))
    auv = np.abs(_signed_areas(corner_uv(uv, F, wrap_u)))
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


def _corner_angles(P: np.ndarray) -> np.ndarray:
    """(m, 3) corner angles in radians of triangles given as (m, 3, d) corners
    (libigl's internal_angles); a corner beside a zero-length edge gets 0."""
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
      ``flipped``: triangles whose texture-space orientation is opposite to the majority;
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
    sa = _signed_areas(C)
    a3 = _areas3(V, F)
    tiny = 1e-12 * max(np.abs(sa).mean() if len(sa) else 0.0, 1e-300)
    degenerate = np.abs(sa) <= tiny
    majority = 1.0 if (sa > tiny).sum() >= (sa < -tiny).sum() else -1.0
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
    dang = np.degrees(np.abs(_corner_angles(C3) - _corner_angles(Cuv)))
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


# ---------------------------------------------------------------- stages

def fit_unit_square(uv: np.ndarray, F: np.ndarray, margin: float = 0.02,
                    fit: str = "uniform", wrap_u: bool | None = None) -> np.ndarray:
    """Scale and translate ``uv`` into [margin, 1 - margin]^2.

    ``uniform`` keeps the aspect ratio (centred), ``stretch`` fills both
    directions. With ``wrap_u`` u is left as it is (it already spans [0, 1))
    and only v is placed: uniform keeps v's scale (that of u) when it fits,
    otherwise, and with stretch, v is scaled to fill [margin, 1 - margin].

    Parameters
    ----------
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
    F : (m, 3) int ndarray
        Triangles (only their vertices are fitted).
    margin : float
        Fraction of the unit square left free at each side, in [0, 0.2).
    fit : {'uniform', 'stretch'}
        Keep the aspect ratio, or fill both directions.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    (n, 2) float64 ndarray
        The fitted coordinates, texture space (a copy).
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    uv = np.array(uv, dtype=np.float64)
    used = used_vertices(F, len(uv))
    inner = 1.0 - 2.0 * margin
    if wrap_u:
        v = uv[used, 1]
        lo, hi = v.min(), v.max()
        span = max(hi - lo, 1e-300)
        s = 1.0 if (fit == "uniform" and span <= inner) else inner / span
        uv[:, 1] = 0.5 + (uv[:, 1] - 0.5 * (lo + hi)) * s
        return uv
    lo = uv[used].min(axis=0)
    hi = uv[used].max(axis=0)
    span = np.maximum(hi - lo, 1e-300)
    if fit == "uniform":
        s = np.full(2, inner / span.max())
    else:
        s = inner / span
    return 0.5 + (uv - 0.5 * (lo + hi)) * s


def convexify_boundary(uv: np.ndarray, loop: np.ndarray, amount: float,
                       bulge: float = 0.1) -> np.ndarray:
    """Move a boundary loop towards its convex hull, by arc length.

    The vertices of ``loop`` on its convex hull stay where they are; the
    vertices between two consecutive hull vertices a and b (in loop order) get
    targets on the hull edge a-b at the same fraction of the way as their
    arc length along the loop from a, and move ``amount`` of the way there
    (0: not at all, 1: onto the hull, which makes the boundary convex; between
    them each concave pocket is made shallower by that fraction). The targets
    lie on a shallow outward arc over each hull edge (``bulge`` times
    t (1 - t) times the edge's length, t the fraction along it: 2.5 % of the
    length in the middle by default), not on the straight edge, so that at
    ``amount = 1`` no boundary triangle with three vertices over one hull edge
    collapses to zero area.

    Parameters
    ----------
    uv : (n, 2) float ndarray
        Texture coordinates, texture space.
    loop : (k,) int ndarray
        The boundary loop, in order.
    amount : float
        How far to move, in [0, 1].
    bulge : float
        Height of the outward arc over each hull edge, times t (1 - t) times its length.

    Returns
    -------
    (n, 2) float64, a copy with the loop's vertices moved
    """
    from scipy.spatial import ConvexHull

    out = np.array(uv, dtype=np.float64)
    if amount <= 0 or len(loop) < 4:
        return out
    P = out[loop]
    try:
        hull = np.sort(ConvexHull(P).vertices)
    except Exception:  # collinear or too few points: nothing to convexify
        return out
    seg = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])  # arc length at loop index i (cum[k] = total)
    k = len(loop)
    target = P.copy()
    x, y = P[:, 0], P[:, 1]
    ccw = (x * np.roll(y, -1) - np.roll(x, -1) * y).sum() > 0
    # the arcs leave each hull vertex at atan(bulge) outward from its chords: keep that
    # below half of the hull's turning angle there, so the new boundary stays convex
    H = P[hull]
    e_in = H - np.roll(H, 1, axis=0)
    e_out = np.roll(H, -1, axis=0) - H
    turn = np.abs(np.arctan2(e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0],
                             (e_in * e_out).sum(axis=1)))
    for j in range(len(hull)):
        a = hull[j]
        b = hull[(j + 1) % len(hull)]
        idx = np.arange(a, b if b > a else b + k) % k
        la = cum[a]
        lb = cum[b] if b > a else cum[b] + cum[k]
        arc = cum[idx] + np.where(idx >= a, 0.0, cum[k]) - la
        t = arc / max(lb - la, 1e-300)
        ab = P[b] - P[a]
        out_n = np.array([ab[1], -ab[0]]) if ccw else np.array([-ab[1], ab[0]])
        h = min(bulge, np.tan(0.45 * min(turn[j], turn[(j + 1) % len(hull)])))
        target[idx] = (P[a][None] + t[:, None] * ab[None]
                       + (h * t * (1 - t))[:, None] * out_n[None])
    out[loop] = P + amount * (target - P)
    return out


def cotangent_matrix(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """The cotangent matrix (Eck et al.'s harmonic weights), negative semi-definite.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
        The cotangent Laplacian (libigl's cotmatrix), negative semi-definite.
    """
    L = igl.cotmatrix(np.ascontiguousarray(V, dtype=np.float64),
                      np.ascontiguousarray(F, dtype=np.int64))
    L = sp.csr_matrix(L)
    if not np.all(np.isfinite(L.data)):
        raise MappingError("the mesh has degenerate triangles (infinite cotangent weights)",
                           fix="remove zero-area triangles from the mesh")
    return L


def _mean_value_laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Floater's mean-value weights: w_ij = (tan(a/2) + tan(b/2)) / |v_i - v_j| with a, b
    the angles at v_i beside edge ij. Always positive (unlike cotangent weights), so a
    harmonic map with a convex boundary is one-to-one; not symmetric."""
    n = len(V)
    P = V[F]
    ang = _corner_angles(P)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, l = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        t = np.tan(0.5 * ang[:, k])
        for other in (j, l):
            d = np.linalg.norm(V[other] - V[i], axis=1)
            rows.append(i)
            cols.append(other)
            vals.append(t / np.maximum(d, 1e-300))
    W = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))
    L = W - sp.diags(np.asarray(W.sum(axis=1)).ravel())
    if not np.all(np.isfinite(L.data)):
        raise MappingError("the mesh has degenerate triangles (infinite mean-value weights)",
                           fix="remove zero-area triangles from the mesh")
    return sp.csr_matrix(L)


def dirichlet_solve(L: sp.spmatrix, fixed: np.ndarray, values: np.ndarray,
                    rhs: np.ndarray | None = None) -> np.ndarray:
    """Solve L x = rhs for the free rows with x fixed at ``fixed``.

    Parameters
    ----------
    L : (n, n) sparse, a Laplacian (symmetric or not: mean-value weights are not)
    fixed : (n,) bool, the rows whose values are given
    values : (n, k) float, the values (used at fixed rows)
    rhs : (n, k) float or None, right-hand side (zero if None)

    Returns
    -------
    (n, k) float64 with x[fixed] = values[fixed]
    """
    values = np.asarray(values, dtype=np.float64)
    x = values.copy()
    free = ~fixed
    if not free.any():
        return x
    L = sp.csr_matrix(L)
    Lff = L[free][:, free].tocsc()
    Lfb = L[free][:, fixed]
    b = -(Lfb @ values[fixed])
    if rhs is not None:
        b = b + np.asarray(rhs, dtype=np.float64)[free]
    solve = spla.factorized(Lff)
    for j in range(values.shape[1]):
        x[free, j] = solve(np.ascontiguousarray(b[:, j]))
    return x


def split_loops(V: np.ndarray, F: np.ndarray, uv: np.ndarray, wrap_u: bool | None = None
                ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The boundary loops a harmonic map fixes, and the holes it may fill.

    Per connected part: without ``wrap_u`` the loop longest in 3D is the outer
    boundary and the others are holes (a face's eyes and mouth); with
    ``wrap_u`` the loops that wind once round the u axis (a tube's two ends)
    are fixed and the others are holes.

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
    outer : list of (k,) int64 loops, in order
    holes : list of (k,) int64 loops
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    loops = [np.asarray(L, dtype=np.int64) for L in igl.boundary_loop_all(F) if len(L) >= 3]
    if not loops:
        return [], []
    _, lab = vertex_components(F, len(V))
    outer, holes = [], []
    by_comp: dict[int, list[np.ndarray]] = {}
    for L in loops:
        by_comp.setdefault(int(lab[L[0]]), []).append(L)
    for c in sorted(by_comp):
        ls = by_comp[c]
        if wrap_u:
            wind = []
            for L in ls:
                du = np.diff(uv[np.r_[L, L[0]], 0])
                wind.append(abs(np.round((du - np.round(du)).sum())) >= 1)
            if any(wind):
                outer += [L for L, w in zip(ls, wind) if w]
                holes += [L for L, w in zip(ls, wind) if not w]
                continue
        length = [np.linalg.norm(V[np.roll(L, -1)] - V[L], axis=1).sum() for L in ls]
        k = int(np.argmax(length))
        outer.append(ls[k])
        holes += [L for i, L in enumerate(ls) if i != k]
    return outer, holes


def _hole_fan(edges: list, c: int) -> np.ndarray:
    """Triangles (k, 3) joining each directed edge (b, a) to the vertex ``c`` (libigl's
    triangle_fan): faces (c, b, a), i.e. each hole edge reversed, consistent with the
    mesh's own faces.

    libigl fans from the first vertex of the last edge and skips the edges touching it,
    so a last edge (c, c) makes the virtual centre vertex the apex of every triangle.
    """
    E = np.asarray(list(edges) + [(c, c)], dtype=np.int64).reshape(-1, 2)
    cap = np.asarray(igl.triangle_fan(E), dtype=np.int64).reshape(-1, 3)
    if len(cap) != len(E) - 1 or not np.all(cap[:, 0] == c):   # another libigl's apex rule
        cap = np.c_[np.full(len(E) - 1, c), E[:-1]]
    return cap


def harmonic_map(V: np.ndarray, F: np.ndarray, uv: np.ndarray, wrap_u: bool | None = None,
                 source: str = "", fill_holes: bool = True, weights: str = "cotangent"
                 ) -> np.ndarray:
    """The harmonic map: boundary vertices keep ``uv``, interior ones minimise the
    cotangent spring energy of the 3D mesh (Eck et al.).

    With ``fill_holes`` only the outer boundary (see :func:`split_loops`) is
    fixed: each hole is closed for the solve by a fan of triangles to a
    virtual vertex at its centroid, so its vertices move freely with the
    interior (fixing a hole as projected keeps any fold of the projection
    there, e.g. eyelids over the eye openings). Otherwise every boundary
    vertex is fixed.

    With ``wrap_u`` u is a periodic coordinate: an edge whose ends' u differ by
    more than 1/2 crosses the seam and its energy uses the difference taken the
    short way round (u_j - u_i - k, k = round(u_j - u_i)), so no cut is needed.

    ``weights = "mean_value"`` uses Floater's mean-value weights instead of the
    cotangent ones: always positive, so with a convex outer boundary the map is
    one-to-one (Floater 2003), where cotangent weights of obtuse triangles can fold.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2, v up (a TextureSpace brings its ``wrap_u``).
        The boundary vertices keep theirs.
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.
    source : str
        The mesh file, for error messages.
    fill_holes : bool
        Fix only the outer boundary; holes are filled for the solve.
    weights : {'cotangent', 'mean_value'}
        Spring weights.

    Returns
    -------
    (n, 2) float64 (u modulo 1 when it wraps)
    """
    uv, wrap_u = uv_and_wrap(uv, wrap_u)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    uv = np.asarray(uv, dtype=np.float64)
    n = len(V)
    used = used_vertices(F, n)
    outer, holes = split_loops(V, F, uv, wrap_u)
    fixed = ~used
    if fill_holes:
        for L in outer:
            fixed[L] = True
    else:
        for L in outer + holes:
            fixed[L] = True
    ncomp, lab = vertex_components(F, n)
    has_b = np.zeros(ncomp, dtype=bool)
    has_b[lab[fixed & used]] = True
    if not has_b[np.unique(lab[used])].all():
        raise MappingError("a closed part of the mesh has no boundary to fix for the harmonic map",
                           file=source or None, place="mapping.minimize",
                           fix='use minimize = "lscm" or "none", or open the mesh')
    V2, F2, uv2, fixed2 = V, F, uv, fixed
    if fill_holes and holes:
        E, _, _ = boundary_edges(F)
        nxt = {int(a): int(b) for a, b in E}  # directed boundary edges as in their faces
        extra_v, extra_f, extra_uv = [], [], []
        for L in holes:
            c = n + len(extra_v)
            extra_v.append(V[L].mean(axis=0))
            extra_uv.append(uv[L].mean(axis=0) if not wrap_u else uv[L[0]])
            extra_f.append(_hole_fan([(nxt[int(a)], int(a)) for a in L if int(a) in nxt], c))
        V2 = np.concatenate([V, np.asarray(extra_v)])
        F2 = np.concatenate([F] + extra_f)
        uv2 = np.concatenate([uv, np.asarray(extra_uv)])
        fixed2 = np.concatenate([fixed, np.zeros(len(extra_v), dtype=bool)])
    L = cotangent_matrix(V2, F2) if weights == "cotangent" else _mean_value_laplacian(V2, F2)
    rhs = None
    if wrap_u:
        C = L.tocoo()
        off = C.row != C.col
        r, c, w = C.row[off], C.col[off], C.data[off]
        k = np.round(uv2[c, 0] - uv2[r, 0])
        rhs = np.zeros((len(V2), 2))
        np.add.at(rhs[:, 0], r, w * k)
    out = dirichlet_solve(L, fixed2, uv2, rhs)[:n]
    if wrap_u:
        out[:, 0] = np.mod(out[:, 0], 1.0)
        out[out[:, 0] >= 1.0, 0] = 0.0
    return out


def lscm_map(V: np.ndarray, F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Least-squares conformal map (libigl), two vertices of each connected part pinned
    where ``uv`` has them (the two extremes along the part's longest direction in ``uv``),
    so the result keeps the projection's orientation and rough placement.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    uv : (n, 2) float ndarray
        A first map (a projection), texture space: where the pinned vertices are.

    Returns
    -------
    (n, 2) float64, not yet fitted to the unit square
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    n = len(V)
    used = used_vertices(F, n)
    # solve on the used vertices only (a vertex in no triangle makes the system singular)
    # with two pins per part joined through edges (parts meeting at one vertex, a bowtie,
    # would otherwise turn freely about it)
    keep = np.flatnonzero(used)
    new_id = np.full(n, -1, np.int64)
    new_id[keep] = np.arange(len(keep))
    Fk = new_id[F]
    uvk = uv[keep]
    lab = _edge_components(Fk, len(keep))
    pins = []
    for c in np.unique(lab):
        ids = np.flatnonzero(lab == c)
        P = uvk[ids] - uvk[ids].mean(axis=0)
        _, _, vt = np.linalg.svd(P, full_matrices=False)
        t = P @ vt[0]
        pins += [ids[np.argmin(t)], ids[np.argmax(t)]]
    b = np.unique(np.asarray(pins, dtype=np.int64))
    bc = np.ascontiguousarray(uvk[b], dtype=np.float64)
    try:
        res, _ = igl.lscm(V[keep], Fk, b, bc)
    except RuntimeError as e:
        raise MappingError(f"the least-squares conformal map cannot be solved ({e})",
                           place="mapping.minimize",
                           fix='use minimize = "harmonic" or "none"') from None
    out = uv.astype(np.float64).copy()
    out[keep] = np.asarray(res, dtype=np.float64)
    return out


def _edge_components(F: np.ndarray, n: int) -> np.ndarray:
    """Per vertex, a label of the triangles' parts joined through shared edges.

    A vertex where parts meet takes the label of one of them; every part's label is
    carried by at least its own interior and edge vertices.
    """
    from scipy.sparse.csgraph import connected_components
    m = len(F)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    tri = np.tile(np.arange(m), 3)
    _, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.ravel()
    A = sp.coo_matrix((np.ones(len(tri)), (tri, inv)), shape=(m, inv.max() + 1)).tocsr()
    _, tlab = connected_components(A @ A.T, directed=False)
    lab = np.empty(n, np.int64)
    lab[F.ravel()] = np.repeat(tlab, 3)
    return lab


# ---------------------------------------------------------------- entry points

def _fold_error(rep: dict, source: str, opt: "MappingOptions | None" = None) -> MappingError:
    if rep["flipped"]:
        what = f"{rep['flipped']} flipped triangles (first: face {rep['first_flipped']})"
    elif rep["degenerate"]:
        what = (f"{rep['degenerate']} triangles of zero texture area "
                f"(first: face {rep['first_degenerate']})")
    else:
        what = (f"its boundary crosses itself at {rep['boundary_crossings']} triangles "
                f"(first: face {rep['first_overlapping']})")
    fix = 'use minimize = "harmonic" or "lscm", or a different axis'
    if opt is not None and opt.method == "cylindrical":   # lscm needs a cut mesh
        fitted = rep.get("projection", {}).get("axis")
        fix = ('give mapping.axis along the part' + (f" (the fitted one was "
               f"[{', '.join(f'{x:.3f}' for x in fitted)}])" if fitted else "")
               + ', or use minimize = "harmonic"')
    return MappingError(f"the mapping of {source or 'the mesh'} folds: {what}",
                        place="[mapping]", fix=fix)


def map_mesh(V: np.ndarray, F: np.ndarray, options: MappingOptions | None = None,
             uv: np.ndarray | None = None, source: str = "", check: bool = True
             ) -> TextureSpace:
    """Map a mesh into texture space by the three stages of Section 4.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    options : MappingOptions (defaults if None)
    uv : (n, 2) float or None, the mesh's own UVs (needed for ``method = "uv"``)
    source : str, the mesh's name for messages
    check : bool, raise :class:`MappingError` if the result is not one-to-one

    Returns
    -------
    TextureSpace

    Raises
    ------
    MappingError
        The map folds (flipped or zero-area triangles, or a boundary crossing
        itself), ``method = "uv"`` without UVs, or a harmonic map of a closed mesh.
    """
    opt = options if options is not None else MappingOptions()
    opt.validate()
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    timings: dict[str, float] = {}
    stages: list = []
    info: dict = {}
    wrap = opt.method == "cylindrical"

    t0 = time.perf_counter()
    if opt.method == "uv":
        if uv is None:
            raise MappingError("the mesh has no texture coordinates", file=source or None,
                               place="mapping.method",
                               fix='use method = "planar" or "cylindrical"')
        raw = np.asarray(uv, dtype=np.float64).reshape(-1, 2).copy()
        bad = ~np.isfinite(raw).all(axis=1)
        if bad.any():   # NaN would pass every fold test and poison every later stage
            i = int(np.flatnonzero(bad)[0])
            raise MappingError(f"texture coordinate of vertex {i} is NaN or infinite "
                               f"({int(bad.sum())} such vertices)", file=source or None,
                               place=f"vertex {i}",
                               fix='repair the UVs, or use method = "planar" or "cylindrical"')
        name_a = "mesh UVs"
    elif opt.method == "planar":
        raw, info = project_planar(V, F, opt.axis, opt.up)
        name_a = "planar projection"
    else:
        raw, info = project_cylindrical(V, F, opt.axis, opt.axis_point, opt.seam_angle)
        name_a = "cylindrical projection"
    timings["projection"] = time.perf_counter() - t0
    stages.append((name_a, fit_unit_square(raw, F, opt.margin, "uniform", wrap)))

    t0 = time.perf_counter()
    cur = fit_unit_square(raw, F, opt.margin, opt.fit, wrap)
    name_b = "scaled"
    if opt.minimize == "harmonic" and opt.convexify > 0:
        outer, _ = split_loops(V, F, cur, wrap)
        for loop in outer:
            if wrap:  # a tube's end loops are "convex" when straight: v = const
                cur[loop, 1] += opt.convexify * (np.median(cur[loop, 1]) - cur[loop, 1])
            else:
                cur = convexify_boundary(cur, loop, opt.convexify)
        name_b = "scaled, boundary moved"
    timings["scale_and_boundary"] = time.perf_counter() - t0
    stages.append((name_b, cur))

    t0 = time.perf_counter()
    if opt.minimize == "harmonic":
        cur = harmonic_map(V, F, cur, wrap_u=wrap, source=source,
                           fill_holes=opt.holes == "fill", weights=opt.weights)
        # the fixed loop need not be the extremal one (a hole can be "longest"): fit again
        # (an affine map, so each coordinate stays harmonic)
        cur = fit_unit_square(cur, F, opt.margin, opt.fit, wrap)
        stages.append(("distortion minimised (harmonic)", cur))
    elif opt.minimize == "lscm":
        cur = fit_unit_square(lscm_map(V, F, cur), F, opt.margin, opt.fit, False)
        stages.append(("distortion minimised (LSCM)", cur))
    timings["minimisation"] = time.perf_counter() - t0

    unused = ~used_vertices(F, len(V))
    if unused.any():   # vertices in no triangle: keep them inside the square too (UV contract)
        cur = cur.copy()
        cur[unused] = np.clip(np.nan_to_num(cur[unused], nan=0.5), 0.0, 1.0)
    t0 = time.perf_counter()
    rep = mapping_report(V, F, cur, wrap)
    timings["report"] = time.perf_counter() - t0
    rep["timings_s"] = timings
    rep["method"] = opt.method
    rep["minimize"] = opt.minimize
    rep["projection"] = info
    ts = TextureSpace(uv=cur, wrap_u=wrap, stages=stages, report=rep)
    if check and not rep["one_to_one"]:
        raise _fold_error(rep, source, opt)
    return ts


#: what ``texture_map(method="auto")`` tries, in order, on the keys the caller left out
AUTO_MAPPINGS: tuple[dict, ...] = (
    {},                                                  # a scene's defaults
    {"weights": "mean_value", "convexify": 1.0},         # Floater: 1-to-1 on a disk
    {"method": "cylindrical"},                           # a tube (a finger)
)


def texture_map(V: np.ndarray, F: np.ndarray, method: str = "auto", *,
                return_space: bool = False, **options) -> np.ndarray:
    """Map a mesh into [0, 1]^2 in one call, with the defaults of a scene.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    method : {'auto', 'planar', 'cylindrical', 'uv', 'harmonic', 'lscm'}
        ``"planar"``, ``"cylindrical"`` or ``"uv"`` (then pass ``UV=``): that
        projection, then ``minimize`` (default ``"harmonic"``, as in a scene's
        ``[mapping]``); ``"harmonic"`` / ``"lscm"``: planar projection followed
        by that minimisation. ``"auto"`` (the default) tries a scene's
        defaults (planar, harmonic), then the mean-value harmonic map with a
        convex boundary (one-to-one on any disk), then a cylindrical map (a
        tube), each only on the options not given, and returns the first
        one-to-one map (see :data:`AUTO_MAPPINGS`).
    return_space : bool, keyword only
        Return the whole :class:`TextureSpace` (with ``wrap_u``: true for a
        cylindrical map, whose u wraps) instead of its UV.
    **options
        Any :class:`MappingOptions` field (``axis``, ``up``, ``minimize``,
        ``weights``, ``convexify``, ``margin``, ...), and ``UV`` (the mesh's
        own texture coordinates, (n, 2)) for ``method = "uv"``.

    Returns
    -------
    (n, 2) float64 ndarray, or TextureSpace
        UV in texture space [0, 1]^2, v up (u wraps when cylindrical).

    Raises
    ------
    MappingError
        (a ValueError) if no map tried is one-to-one; a closed mesh (no
        boundary) never is.
    ArgumentError
        (a ValueError) for bad V or F, an unknown option or a value out of range.

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3]])
    >>> texture_map(V, F).round(2)
    array([[0.02, 0.02],
           [0.98, 0.02],
           [0.98, 0.98],
           [0.02, 0.98]])
    """
    V = check_V(V)
    F = check_F(F, len(V))
    check_choice(method, "method", ("auto", "planar", "cylindrical", "uv", "harmonic", "lscm"))
    uv = options.pop("UV", options.pop("uv", None))
    if uv is not None:
        uv = check_UV(uv, len(V))
    known = {f.name for f in fields(MappingOptions)} - {"method"}
    for key in options:
        if key not in known:
            raise ArgumentError(f"unknown option '{key}'", place=key,
                                fix=f"use one of: {', '.join(sorted(known))}")
    if method in ("harmonic", "lscm"):
        options.setdefault("minimize", method)
        method = "planar"
    tries = AUTO_MAPPINGS if method == "auto" else ({"method": method},)
    first = None
    for extra in tries:
        kw = {"method": "uv" if uv is not None and method == "auto" else "planar"}
        kw.update({k: v for k, v in extra.items() if k not in options})
        kw.update(options)
        opt = check_fields(MappingOptions(**kw))
        try:
            opt.validate()
        except ValueError as e:
            raise ArgumentError(str(e), place="options",
                                fix="see MappingOptions for the choices") from None
        try:
            ts = map_mesh(V, F, opt, uv=uv)
        except MappingError as e:
            first = first or e
            continue
        return ts if return_space else ts.uv
    if len(tries) > 1 and _is_closed(F):
        raise MappingError("the mesh is closed (it has no boundary): a closed surface has no "
                           "one-to-one map into the plane", place="V, F",
                           fix="cut it open or map an open piece of it (e.g. the bundled "
                               "'hand' or 'face' rather than 'hand_arm' or 'head')")
    raise first


def _is_closed(F: np.ndarray) -> bool:
    """True when some connected piece of the mesh has no boundary edge (one triangle's only)."""
    _, comp = vertex_components(F, int(F.max()) + 1)
    E, _, _ = boundary_edges(F)
    return bool(set(comp[F[:, 0]].tolist()) - set(comp[E[:, 0]].tolist()))
