"""Large-scale wrinkles (Section 6): Bezier furrows displacing the mesh by S(l).

Each large-scale wrinkle is a cubic Bezier curve in texture space, the furrow
(Figure 7), with a depth ``d`` and a width ``w`` in millimetres. A vertex at
distance ``l`` from the furrow moves along its normal by the wrinkle shape
function (Equation 2)::

    S(l) = d (l/w - 1) exp(-l/w)

which is ``-d`` at the furrow, zero at ``l = w`` and peaks at ``l = 2w`` with
``d exp(-2)``. Its integral over ``[0, inf)`` is zero (Equation 3, lost in the
extracted text): the skin pressed down at the furrow makes up the bulges.
Where wrinkles overlap, their displacements add.

Equation 2 has a kink at the furrow (its slope is ``2d/w`` on either side), so a
refined mesh shows a sharp engraved line with a highlight along it. The default
of new scenes, ``[large] profile = "fold"``, is a buckle instead
(:func:`fold_function`)::

    S(l) = -d (1 - (l/w)^2) exp(-(l/w)^2 / 2)

smooth everywhere (a rounded groove, curvature ``3d/w^2`` at its bottom), zero at
``l = w`` as Equation 2, with bulges peaking at ``l = sqrt(3) w`` and the same zero
volume (Equation 3). Its width follows the local depth a (the end taper times the
variation), ``w ((a + 0.25) / 1.25)^follow``, so a fold narrows as it fades out at its
ends, as a buckle of skin does, and runs on along its end tangents for the taper
length: a pointed end rather than Equation 2's round cap.
``profile = "paper"`` keeps Equation 2 exactly.

Natural variation (``[large] vary_depth``, ``vary_width``, ``wave``, ``vary_length``,
``seed``; all off by default): the depth and width of each wrinkle and a sideways
offset of its furrow vary along its length as smooth noise (a cubic B-spline
through seeded random values ``vary_length`` mm apart along the curve, seeded by
``seed`` and the wrinkle's name), so the same scene gives the same wrinkles.
The two ends may taper over different lengths (``taper`` and ``taper_end``).

What the paper leaves open, and what is done here:

* ``l`` is measured in texture space and converted to millimetres with the
  map's local metric ``G = J^T J`` (J the 3x2 Jacobian of texture space -> mesh,
  per triangle, area-averaged to vertices). The nearest point of the curve is
  the nearest under that metric, so a wrinkle keeps its width in millimetres
  where the map stretches, also when it stretches in one direction only.
* Past the curve's ends ``l`` is the distance to the end point and the
  amplitude fades smoothly over ``taper`` mm of along-curve distance past the
  end (``taper = 0``: the abrupt end, nothing moves past the end).
* Only vertices within ``band * w`` of the furrow move; over the outermost
  ``w`` of the band S is faded smoothly to zero (there ``|S| < 3 % of d`` for the
  default band of 6), so the band's edge leaves no step in the surface.
* With a cylindrical map (``wrap_u``) u is periodic: offsets take the shorter
  way around, and each control point is read as the nearest copy of itself to
  the one before, so a curve may cross the seam (control u 0.95 then 0.05).

:class:`WrinkleSet` precomputes, per wrinkle, the touched vertices, their
profile and the curve's tangent there, so that editing one wrinkle recomputes
only that wrinkle's vertices (the paper's "generated on the fly").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import zlib

import numpy as np

from numba import njit, prange

from skinwrinkles.core.checks import check_array, check_number
from skinwrinkles.core.params import document_fields, param
from skinwrinkles.mesh.geometry import vertex_normals, wrap_du  # noqa: F401 (vertex_normals: re-exported)
from skinwrinkles.texture.raster import triangle_index_image
from skinwrinkles.texture.uv import TextureSpace, as_texture_space, uv_and_wrap

__all__ = ["shape_function", "fold_function", "PROFILES", "Wrinkle", "LargeOptions", "WrinkleSet",
           "WrinkleField", "VertexGrid", "vertex_metric", "vertex_normals", "displaced_normals",
           "wrinkle_field", "wrinkle_variation", "bezier_points", "control_points",
           "nearest_on_curve", "FoldNormals", "fold_normals_kernel", "fold_map"]


def shape_function(l: np.ndarray | float, depth: float, width: float) -> np.ndarray:
    """The wrinkle shape function S(l) of Equation 2, in millimetres.

    Parameters
    ----------
    l : array_like
        Distances from the furrow, mm (>= 0; the profile is symmetric, |l| is used).
    depth, width : float
        Depth d and width w of the wrinkle, mm (> 0).

    Returns
    -------
    ndarray, the shape of ``l``
        S(l) = ``d (l/w - 1) exp(-l/w)``, mm: -d at the furrow, 0 at l = w,
        d e^-2 at l = 2w.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN or infinite ``l``, or a depth or width that is
        not a finite number > 0.

    Examples
    --------
    >>> shape_function([0.0, 1.0], depth=2.0, width=1.0)
    array([-2.,  0.])
    """
    l = check_array(l, "l")
    depth = check_number(depth, "depth", 0.0, lo_open=True)
    width = check_number(width, "width", 0.0, lo_open=True)
    x = np.abs(l) / width
    return depth * (x - 1.0) * np.exp(-x)


#: the cross-section profiles of a large wrinkle: the soft fold, and Equation 2
PROFILES = ("fold", "paper")


def fold_function(l: np.ndarray | float, depth: float, width: float) -> np.ndarray:
    """The soft fold profile of a large wrinkle, in millimetres.

    ``S(l) = -d (1 - x^2) exp(-x^2 / 2)`` with ``x = l / w``: a rounded groove
    (smooth at the furrow, curvature ``3 d / w^2`` there) with a bulge on each side
    peaking at ``l = sqrt(3) w`` with height ``2 d exp(-3/2)`` (0.45 d). Like
    Equation 2 it is -d at the furrow and zero at ``l = w``, and its integral over
    ``[0, inf)`` is zero (Equation 3: the groove's volume makes the bulges).

    Parameters
    ----------
    l : array_like
        Distances from the furrow, mm (the profile is even in l).
    depth, width : float
        Depth d and width w of the wrinkle, mm (> 0).

    Returns
    -------
    ndarray, the shape of ``l``
        S(l), mm.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN or infinite ``l``, or a depth or width that is
        not a finite number > 0.

    Examples
    --------
    >>> np.round(fold_function([0.0, 3 ** 0.5], depth=1.0, width=1.0), 3)
    array([-1.   ,  0.446])
    """
    l = check_array(l, "l")
    depth = check_number(depth, "depth", 0.0, lo_open=True)
    width = check_number(width, "width", 0.0, lo_open=True)
    x2 = (l / width) ** 2
    return -depth * (1.0 - x2) * np.exp(-0.5 * x2)


@document_fields
@dataclass
class Wrinkle:
    """One large-scale wrinkle: a cubic Bezier furrow in texture space (a ``[[large.wrinkles]]``)."""

    name: str = param("wrinkle", doc="a name, used in reports")
    control: list[list[float]] = param(
        [[0.25, 0.5], [0.4, 0.5], [0.6, 0.5], [0.75, 0.5]],
        doc="the four [u, v] control points of the furrow's cubic Bezier curve, in [0,1]^2")
    depth: float = param(1.0, lo=0.0, hi=100.0, lo_open=True, doc="depth d of the furrow, mm")
    width: float = param(1.0, lo=0.0, hi=100.0, lo_open=True,
                         doc="width w, mm: S is zero at l = w and peaks at l = 2w")
    r: float = param(1.0, lo=0.0, hi=1.0,
                     doc="amplitude modulation parameter r of Equation 5 (M(0) = r)")
    taper: float | None = param(None, lo=0.0, hi=1000.0,
                                doc="length past each end over which the wrinkle fades out, "
                                    "mm (default 2 * width; 0 = abrupt end)")
    taper_end: float | None = param(None, lo=0.0, hi=1000.0,
                                    doc="the same past the last control point only, mm "
                                        "(default: taper); the refinement reaches the "
                                        "first end's taper past both ends")
    profile: str | None = param(None, choices=PROFILES,
                                doc="cross-section: 'fold' (soft, smooth) or 'paper' "
                                    "(Equation 2); default the [large] table's profile")
    s_full: float = param(1.0, lo=0.0, hi=1.0, lo_open=True,
                          doc="shrinkage at which the wrinkle reaches its full height: M is "
                              "Equation 5 of s / s_full (1 = the paper's reading)")

    def __post_init__(self) -> None:
        # the numbers at construction (a scene file's ranges are checked before it)
        self.depth = check_number(self.depth, "depth", 0.0, lo_open=True)
        self.width = check_number(self.width, "width", 0.0, lo_open=True)
        self.r = check_number(self.r, "r", 0.0, 1.0)
        if self.taper is not None:
            self.taper = check_number(self.taper, "taper", 0.0)
        if self.taper_end is not None:
            self.taper_end = check_number(self.taper_end, "taper_end", 0.0)
        if self.profile is not None and self.profile not in PROFILES:
            raise ValueError(f"wrinkle '{self.name}': profile {self.profile!r} is not one "
                             f"of {', '.join(PROFILES)}")

    def validate(self) -> None:
        """Raise ValueError for a wrong number of control points or points outside [0,1]^2."""
        c = self.control
        if len(c) != 4:
            raise ValueError(f"wrinkle '{self.name}': control has {len(c)} points; "
                             "a cubic Bezier curve needs exactly 4 [u, v] points")
        for k, p in enumerate(c):
            if len(p) != 2:
                raise ValueError(f"wrinkle '{self.name}': control point {k} has {len(p)} "
                                 "coordinates; write it as [u, v]")
            if not all(np.isfinite(x) and 0.0 <= x <= 1.0 for x in p):
                raise ValueError(f"wrinkle '{self.name}': control point {k} {list(p)} is "
                                 "outside the texture space [0,1]^2")

    @property
    def taper_mm(self) -> float:
        """The taper length in mm (``taper``, or 2 * width when not given)."""
        return 2.0 * self.width if self.taper is None else float(self.taper)

    @property
    def taper_end_mm(self) -> float:
        """The taper length past the last control point in mm (``taper_end``, or :attr:`taper_mm`)."""
        return self.taper_mm if self.taper_end is None else float(self.taper_end)


@document_fields
@dataclass
class LargeOptions:
    """The ``[large]`` table: options of the large-scale wrinkles and the wrinkles themselves."""

    band: float = param(6.0, lo=1.0, hi=20.0,
                        doc="half-width of the band of moved vertices, in units of w "
                            "(|S| < 1.3 % of d past 6 w)")
    refine: bool = param(True, doc="refine the mesh inside the bands (Volino and Thalmann)")
    refine_fraction: float = param(1.0, lo=0.05, hi=4.0,
                                   doc="longest edge allowed within 2 w of a furrow, as a "
                                       "fraction of w")
    refine_grading: float = param(1.0, lo=0.0, hi=4.0,
                                  doc="beyond 2 w from the furrow the allowed edge grows as "
                                      "(l / 2w) ** refine_grading (0: uniform over the band)")
    refine_core: float = param(0.35, lo=0.05, hi=1.0,
                               doc="triangles the furrow may cross get edges this fraction "
                                   "of the others near it (the crease is the sharpest part)")
    snap: float = param(0.35, lo=0.0, hi=0.5,
                        doc="after refining, new vertices closer to a furrow than this "
                            "fraction of their edge length slide onto it (a crisp furrow "
                            "line); 0 = off")
    curved: float = param(0.75, lo=0.0, hi=1.0,
                          doc="new vertices leave the flat input triangles for a smooth "
                              "surface through them (Phong tessellation with the input "
                              "vertex normals; this much of it): a refined coarse mesh then "
                              "shades without facets. 0 = flat, as midpoints")
    max_triangles: int = param(2_000_000, lo=1, hi=100_000_000,
                               doc="refuse a refinement that would make more triangles")
    profile: str = param("fold", choices=PROFILES,
                         doc="cross-section of the wrinkles: 'fold', a soft buckle smooth "
                             "everywhere, or 'paper', Equation 2 exactly (a kink at the "
                             "furrow)")
    follow: float = param(0.5, lo=0.0, hi=1.0,
                          doc="a fold's width follows its local depth factor a as "
                              "w * ((a + 0.25) / 1.25) ** follow, so it narrows where it "
                              "fades (0: constant width; 'fold' only)")
    vary_depth: float = param(0.0, lo=0.0, hi=0.9,
                              doc="depth varies along each wrinkle by up to this fraction "
                                  "of d (smooth seeded noise; 0 = constant)")
    vary_width: float = param(0.0, lo=0.0, hi=0.9,
                              doc="width varies along each wrinkle by up to this fraction "
                                  "of w")
    wave: float = param(0.0, lo=0.0, hi=10.0,
                        doc="the furrow wanders sideways by up to this many mm along its "
                            "length (0 = on the Bezier curve)")
    vary_length: float = param(6.0, lo=0.5, hi=200.0,
                               doc="distance along a wrinkle over which its variation "
                                   "changes, mm (the noise's knot spacing)")
    seed: int = param(0, lo=0, hi=2**32 - 1,
                      doc="seed of the variation (with each wrinkle's name): the same "
                          "seed gives the same wrinkles")
    wrinkles: list[Wrinkle] = param([], doc="the wrinkles, each a [[large.wrinkles]] table")

    def validate(self) -> None:
        """Check the values together (what a range per field cannot say).

        Raises
        ------
        ValueError
            Naming the first bad field and what it must be.
        """
        names = [w.name for w in self.wrinkles]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"large.wrinkles: the name '{dup[0]}' is used more than once; "
                             "give every wrinkle its own name")


# ----------------------------------------------------------------------------- geometry

def control_points(wrinkle: Wrinkle, wrap_u: bool = False) -> np.ndarray:
    """The (4, 2) control points; with ``wrap_u`` each u is moved by whole turns to
    lie within half a turn of the one before, so a curve may cross the seam.

    Parameters
    ----------
    wrinkle : Wrinkle
        The wrinkle (its ``control``, texture space).
    wrap_u : bool
        u is periodic.

    Returns
    -------
    (4, 2) float64 ndarray
        Control points, texture space (u may leave [0, 1) by whole turns).
    """
    C = np.asarray(wrinkle.control, dtype=np.float64).reshape(4, 2).copy()
    if wrap_u:
        for k in range(1, 4):
            C[k, 0] = C[k - 1, 0] + wrap_du(C[k, 0] - C[k - 1, 0])
    return C


def bezier_points(C: np.ndarray, t: np.ndarray, order: int = 0) -> np.ndarray:
    """Points (order 0), first or second derivatives of the cubic Bezier ``C`` (4, 2) at ``t`` (k,).

    Parameters
    ----------
    C : (4, 2) float ndarray
        Control points, texture space.
    t : (k,) float ndarray
        Curve parameters in [0, 1].
    order : {0, 1, 2}
        Points, first or second derivatives.

    Returns
    -------
    (k, 2) float64 ndarray
        Texture space (per unit t for derivatives).
    """
    t = np.asarray(t, dtype=np.float64)[:, None]
    s = 1.0 - t
    if order == 0:
        return s**3 * C[0] + 3 * s * s * t * C[1] + 3 * s * t * t * C[2] + t**3 * C[3]
    if order == 1:
        return 3 * (s * s * (C[1] - C[0]) + 2 * s * t * (C[2] - C[1]) + t * t * (C[3] - C[2]))
    return 6 * (s * (C[2] - 2 * C[1] + C[0]) + t * (C[3] - 2 * C[2] + C[1]))


def vertex_metric(V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrap_u: bool | None = None) -> np.ndarray:
    """The metric of the map texture space -> mesh at each vertex, (n, 2, 2), mm^2 per uv^2.

    Per triangle ``G = J^T J`` with J the 3x2 Jacobian of the linear map from
    the triangle's texture coordinates to its corners; vertex values are the
    3D-area-weighted mean over the incident triangles. A uv offset ``du`` at a
    vertex is ``sqrt(du^T G du)`` millimetres long.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertex positions, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrap_u : bool, optional
        u is periodic (a cylindrical map); default False, or the TextureSpace's.

    Returns
    -------
    (n, 2, 2) float64 ndarray
        G per vertex, mm^2 per texture unit^2.
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    UV = np.asarray(UV, dtype=np.float64)
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    d1 = UV[F[:, 1]] - UV[F[:, 0]]
    d2 = UV[F[:, 2]] - UV[F[:, 0]]
    if wrap_u:
        d1[:, 0] = wrap_du(d1[:, 0])
        d2[:, 0] = wrap_du(d2[:, 0])
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    area3 = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    ok = np.abs(det) > 1e-18
    det = np.where(ok, det, 1.0)
    # inverse of the uv edge matrix [d1 d2] (columns), so J = [e1 e2] inv
    i00, i01 = d2[:, 1] / det, -d2[:, 0] / det
    i10, i11 = -d1[:, 1] / det, d1[:, 0] / det
    ju = e1 * i00[:, None] + e2 * i10[:, None]
    jv = e1 * i01[:, None] + e2 * i11[:, None]
    Gt = np.empty((len(F), 3))
    Gt[:, 0] = np.einsum("ij,ij->i", ju, ju)
    Gt[:, 1] = np.einsum("ij,ij->i", ju, jv)
    Gt[:, 2] = np.einsum("ij,ij->i", jv, jv)
    wt = np.where(ok, area3, 0.0)
    n = len(V)
    acc = np.zeros((n, 3))
    wsum = np.zeros(n)
    for k in range(3):
        np.add.at(acc, F[:, k], Gt * wt[:, None])
        np.add.at(wsum, F[:, k], wt)
    good = wsum > 0
    if good.any():
        fallback = (Gt * wt[:, None]).sum(0) / max(wt.sum(), 1e-300)
    else:
        fallback = np.array([1.0, 0.0, 1.0])
    acc[good] /= wsum[good, None]
    acc[~good] = fallback
    G = np.empty((n, 2, 2))
    G[:, 0, 0] = acc[:, 0]
    G[:, 0, 1] = G[:, 1, 0] = acc[:, 1]
    G[:, 1, 1] = acc[:, 2]
    return G


def displaced_normals(V: np.ndarray, Vd: np.ndarray, F: np.ndarray, N: np.ndarray) -> np.ndarray:
    """Unit normals (n, 3) of the displaced mesh ``Vd`` that keep the smoothness of ``N``.

    The vertex normals of a refined coarse mesh show its facets (the new vertices
    lie on the old flat triangles); the wrinkles should change the shading, not
    the facets. So the change that the displacement makes to the mesh's own
    normals, ``normals(Vd) - normals(V)``, is added to the smooth normals ``N``
    (e.g. :attr:`LargeResult.normals`).

    Parameters
    ----------
    V : (n, 3) float ndarray
        The undisplaced vertices, mm.
    Vd : (n, 3) float ndarray
        The displaced vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    N : (n, 3) float ndarray
        The smooth unit normals of V.

    Returns
    -------
    (n, 3) float64 ndarray
        Unit normals of Vd.
    """
    out = np.asarray(N, dtype=np.float64) + vertex_normals(Vd, F) - vertex_normals(V, F)
    ln = np.linalg.norm(out, axis=1)
    return np.where(ln[:, None] > 0, out / np.where(ln > 0, ln, 1.0)[:, None], 0.0)


def _quad(G: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a^T G b for G (k, 2, 2), a, b (k, 2)."""
    return (a[:, 0] * (G[:, 0, 0] * b[:, 0] + G[:, 0, 1] * b[:, 1])
            + a[:, 1] * (G[:, 1, 0] * b[:, 0] + G[:, 1, 1] * b[:, 1]))


def nearest_on_curve(P: np.ndarray, G: np.ndarray, C: np.ndarray, wrap_u: bool = False,
                     samples: int = 33, iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The parameter t of the curve point nearest each of P under each point's metric.

    Compiled (numba); :func:`nearest_on_curve_numpy` is the same in numpy.

    Coarse sampling of the curve picks the start, then Newton steps on
    ``d/dt |B(t) - P|_G^2 = 0`` refine it, t kept in [0, 1].

    Parameters
    ----------
    P : (k, 2) float ndarray
        Texture-space points.
    G : (k, 2, 2) float ndarray
        Their metrics, mm^2 per texture unit^2 (:func:`vertex_metric`).
    C : (4, 2) float ndarray
        The curve's control points, texture space.
    wrap_u : bool
        u is periodic (offsets taken the short way round).
    samples : int
        Curve samples of the coarse search.
    iterations : int
        Newton steps.

    Returns
    -------
    t : (k,) float64 ndarray
        Curve parameters in [0, 1].
    delta : (k, 2) float64 ndarray
        The offsets P - B(t), texture space (u wrapped).
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    G = np.ascontiguousarray(G, dtype=np.float64)
    if len(P) == 0:
        return np.zeros(0), np.zeros((0, 2))
    return _nearest_kernel(P, G, np.ascontiguousarray(C, dtype=np.float64), bool(wrap_u),
                           int(samples), int(iterations))


@njit(cache=True)
def _power_basis(C, samples):
    """B(t) = ((a t + b) t + c) t + d per coordinate, and B at ``samples`` even steps."""
    a = -C[0] + 3.0 * C[1] - 3.0 * C[2] + C[3]
    b = 3.0 * C[0] - 6.0 * C[1] + 3.0 * C[2]
    c = -3.0 * C[0] + 3.0 * C[1]
    d = C[0].copy()
    Bu = np.empty(samples)
    Bv = np.empty(samples)
    for j in range(samples):
        t = j / (samples - 1.0)
        Bu[j] = ((a[0] * t + b[0]) * t + c[0]) * t + d[0]
        Bv[j] = ((a[1] * t + b[1]) * t + c[1]) * t + d[1]
    return a, b, c, d, Bu, Bv


@njit(cache=True)
def _nearest_t(pu, pv, g00, g01, g11, a, b, c, d, Bu, Bv, lim, wrap_u, iterations):
    """Parameter t of the curve point nearest to (pu, pv) in the metric g.

    The best of the samples (Bu, Bv), then Newton steps on t (each at most one
    sample spacing ``lim``), clamped to [0, 1]; u wraps when ``wrap_u``.
    """
    samples = Bu.shape[0]
    best, tb = np.inf, 0.0
    for j in range(samples):
        du = pu - Bu[j]
        if wrap_u:
            du -= np.floor(du + 0.5)
        dv = pv - Bv[j]
        q = (g00 * du + 2.0 * g01 * dv) * du + g11 * dv * dv
        if q < best:
            best, tb = q, j / (samples - 1.0)
    t = tb
    for _ in range(iterations):
        eu = pu - (((a[0] * t + b[0]) * t + c[0]) * t + d[0])
        if wrap_u:
            eu -= np.floor(eu + 0.5)
        ev = pv - (((a[1] * t + b[1]) * t + c[1]) * t + d[1])
        su = (3.0 * a[0] * t + 2.0 * b[0]) * t + c[0]
        sv = (3.0 * a[1] * t + 2.0 * b[1]) * t + c[1]
        qu = 6.0 * a[0] * t + 2.0 * b[0]
        qv = 6.0 * a[1] * t + 2.0 * b[1]
        gsu = g00 * su + g01 * sv
        gsv = g01 * su + g11 * sv
        g = -(eu * gsu + ev * gsv)
        h = su * gsu + sv * gsv - (eu * (g00 * qu + g01 * qv) + ev * (g01 * qu + g11 * qv))
        if h <= 1e-30:
            break
        tn = min(max(t - min(max(g / h, -lim), lim), 0.0), 1.0)
        if abs(tn - t) < 1e-13:
            return tn
        t = tn
    return t


@njit(cache=True)
def _nearest_kernel(P, G, C, wrap_u, samples, iterations):
    k = P.shape[0]
    t_out = np.empty(k)
    delta = np.empty((k, 2))
    a, b, c, d, Bu, Bv = _power_basis(C, samples)
    lim = 1.0 / (samples - 1.0)
    for i in range(k):
        pu, pv = P[i, 0], P[i, 1]
        g00, g01, g11 = G[i, 0, 0], G[i, 0, 1], G[i, 1, 1]
        t = _nearest_t(pu, pv, g00, g01, g11, a, b, c, d, Bu, Bv, lim, wrap_u, iterations)
        eu = pu - (((a[0] * t + b[0]) * t + c[0]) * t + d[0])
        if wrap_u:
            eu -= np.floor(eu + 0.5)
        t_out[i] = t
        delta[i, 0] = eu
        delta[i, 1] = pv - (((a[1] * t + b[1]) * t + c[1]) * t + d[1])
    return t_out, delta


def nearest_on_curve_numpy(P: np.ndarray, G: np.ndarray, C: np.ndarray, wrap_u: bool = False,
                           samples: int = 33, iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """:func:`nearest_on_curve` in plain numpy (the reference the tests compare with).

    Parameters
    ----------
    P : (k, 2) float ndarray
        Texture-space points.
    G : (k, 2, 2) float ndarray
        Their metrics, mm^2 per texture unit^2 (:func:`vertex_metric`).
    C : (4, 2) float ndarray
        The curve's control points, texture space.
    wrap_u : bool
        u is periodic (offsets taken the short way round).
    samples : int
        Curve samples of the coarse search.
    iterations : int
        Newton steps.

    Returns
    -------
    t : (k,) float64 ndarray
        Curve parameters in [0, 1].
    delta : (k, 2) float64 ndarray
        The offsets P - B(t) (u wrapped).
    """
    k = len(P)
    if k == 0:
        return np.zeros(0), np.zeros((0, 2))
    ts = np.linspace(0.0, 1.0, samples)
    B = bezier_points(C, ts)                                      # (s, 2)
    pu, pv = P[:, 0], P[:, 1]
    g00, g01, g11 = G[:, 0, 0], G[:, 0, 1], G[:, 1, 1]
    du = pu[:, None] - B[None, :, 0]
    if wrap_u:
        du = wrap_du(du)
    dv = pv[:, None] - B[None, :, 1]
    d2 = (g00[:, None] * du + 2 * g01[:, None] * dv) * du + g11[:, None] * dv * dv
    t = ts[np.argmin(d2, axis=1)]
    # power basis B(t) = ((a t + b) t + c) t + d, per coordinate (1D arrays are faster)
    a = -C[0] + 3 * C[1] - 3 * C[2] + C[3]
    b = 3 * C[0] - 6 * C[1] + 3 * C[2]
    c = -3 * C[0] + 3 * C[1]
    d = C[0]
    lim = 1.0 / (samples - 1)
    for _ in range(iterations):
        eu = pu - (((a[0] * t + b[0]) * t + c[0]) * t + d[0])
        if wrap_u:
            eu = wrap_du(eu)
        ev = pv - (((a[1] * t + b[1]) * t + c[1]) * t + d[1])
        su = (3 * a[0] * t + 2 * b[0]) * t + c[0]
        sv = (3 * a[1] * t + 2 * b[1]) * t + c[1]
        qu = 6 * a[0] * t + 2 * b[0]
        qv = 6 * a[1] * t + 2 * b[1]
        Gsu = g00 * su + g01 * sv
        Gsv = g01 * su + g11 * sv
        g = -(eu * Gsu + ev * Gsv)                       # half the derivative of |.|^2
        h = su * Gsu + sv * Gsv - (eu * (g00 * qu + g01 * qv) + ev * (g01 * qu + g11 * qv))
        pos = h > 1e-30
        step = np.where(pos, g / np.where(pos, h, 1.0), 0.0)
        # keep the step within a sample spacing: Newton may leave the basin otherwise
        np.clip(step, -lim, lim, out=step)
        t = np.clip(t - step, 0.0, 1.0)
    delta = np.empty((k, 2))
    delta[:, 0] = pu - (((a[0] * t + b[0]) * t + c[0]) * t + d[0])
    if wrap_u:
        delta[:, 0] = wrap_du(delta[:, 0])
    delta[:, 1] = pv - (((a[1] * t + b[1]) * t + c[1]) * t + d[1])
    return t, delta


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass
class WrinkleField:
    """What one wrinkle does to the vertices it touches.

    Attributes
    ----------
    ids : (j,) int64 ndarray
        Touched vertex ids.
    distance : (j,) float64 ndarray
        l, the distance to the furrow on the surface, mm.
    past_end : (j,) float64 ndarray
        Along-curve distance past the nearest end, mm (0 beside the curve).
    t : (j,) float64 ndarray
        The curve parameter of the nearest point, in [0, 1].
    tangent : (j, 2) float64 ndarray
        Unit texture-space tangent of the curve there.
    fade : (j,) float64 ndarray
        The end taper times the band-edge window, in [0, 1].
    profile : (j,) float64 ndarray
        S(l) * fade, mm (at unit amplitude).
    """

    ids: np.ndarray
    distance: np.ndarray
    past_end: np.ndarray
    t: np.ndarray
    tangent: np.ndarray
    fade: np.ndarray
    profile: np.ndarray


def _candidates(ts: TextureSpace, G: np.ndarray, C: np.ndarray, reach: float) -> np.ndarray:
    """Vertices whose uv lies within ``reach`` mm of the control polygon's box (a superset
    of those within reach of the curve: the curve lies in its control points' hull)."""
    UV = np.asarray(ts.uv, dtype=np.float64)
    lo, hi = C.min(0), C.max(0)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    du = UV[:, 0] - centre[0]
    if ts.wrap_u:
        du = wrap_du(du)
    gu = np.maximum(np.abs(du) - half[0], 0.0)
    gv = np.maximum(np.abs(UV[:, 1] - centre[1]) - half[1], 0.0)
    a, b, c = G[:, 0, 0], G[:, 0, 1], G[:, 1, 1]
    lam = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)     # smallest eigenvalue
    lam = np.maximum(lam, 1e-300)
    return np.flatnonzero(lam * (gu * gu + gv * gv) <= reach * reach)


def _smallest_eigenvalue(G: np.ndarray) -> np.ndarray:
    """The smallest eigenvalue (n,) of each symmetric 2x2 metric, at least 1e-300."""
    a, b, c = G[:, 0, 0], G[:, 0, 1], G[:, 1, 1]
    lam = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    return np.maximum(lam, 1e-300)


class VertexGrid:
    """A uniform grid over texture space that finds a wrinkle's candidate vertices.

    :func:`wrinkle_field` considers the vertices whose uv lies within ``reach`` mm
    of the control polygon's box, ``lam (gu^2 + gv^2) <= reach^2`` with ``lam``
    the smallest eigenvalue of the vertex's metric and ``(gu, gv)`` its uv offset
    from the box. Scanning every vertex for every wrinkle costs wrinkles x mesh
    size; the grid instead looks only at the cells within ``reach / sqrt(lam)``
    of the box and applies that same test to their vertices, so the result is the
    same set (in the same, ascending order) in time proportional to the box.

    Vertices are grouped by ``lam`` (classes a factor 16 apart) so that a few
    badly stretched vertices do not widen every query; each class is queried with
    the radius of its smallest ``lam``. Cells hold about ``per_cell`` vertices; a
    query takes one more cell on every side than its box needs (rounding). With a
    cylindrical map (``wrap_u``) cells are over u mod 1 and a query crossing the
    seam takes the cells on both sides. Vertices with a non-finite uv or metric
    are tested by every query (the scan's answer for them, whatever it is).

    The grid holds the texture coordinates by reference: build it again when they
    move (a moved vertex may sit in the wrong cell).

    Parameters
    ----------
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates (a TextureSpace brings its ``wrap_u``).
    G : (n, 2, 2) float ndarray
        The metric (:func:`vertex_metric`), the same one the queries stand for.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    per_cell : float
        Mean vertices per cell.
    """

    def __init__(self, UV: np.ndarray, G: np.ndarray, wrap_u: bool | None = None,
                 per_cell: float = 8.0) -> None:
        UV, wrap_u = uv_and_wrap(UV, wrap_u)
        self.uv = np.asarray(UV, dtype=np.float64)
        self.wrap_u = bool(wrap_u)
        self.G = np.asarray(G, dtype=np.float64)
        self.lam = _smallest_eigenvalue(self.G)
        u, v = self.uv[:, 0], self.uv[:, 1]
        ok = np.isfinite(u) & np.isfinite(v) & np.isfinite(self.lam)
        self.always = np.flatnonzero(~ok)
        idx = np.flatnonzero(ok)
        if self.wrap_u:
            uu = np.mod(u[idx], 1.0)
            self.u0, span_u = 0.0, 1.0
        else:
            uu = u[idx]
            self.u0 = float(uu.min()) if len(idx) else 0.0
            span_u = float(uu.max()) - self.u0 if len(idx) else 1.0
        vv = v[idx]
        self.v0 = float(vv.min()) if len(idx) else 0.0
        span_v = float(vv.max()) - self.v0 if len(idx) else 1.0
        side = max(1, int(np.sqrt(len(idx) / max(per_cell, 1.0))))
        self.nu = self.nv = side
        self.cu = max(span_u, 1e-12) / side
        self.cv = max(span_v, 1e-12) / side
        iu = np.clip(np.floor((uu - self.u0) / self.cu), 0, side - 1).astype(np.int64)
        iv = np.clip(np.floor((vv - self.v0) / self.cv), 0, side - 1).astype(np.int64)
        raw = np.floor(np.log2(self.lam[idx]) / 4.0).astype(np.int64)
        classes, cls = np.unique(raw, return_inverse=True)
        cls = cls.reshape(-1)
        self.k = len(classes)
        self.lam_min = np.full(self.k, np.inf)
        np.minimum.at(self.lam_min, cls, self.lam[idx])
        key = (cls * self.nv + iv) * self.nu + iu
        order = np.argsort(key, kind="stable")
        self.ids = np.ascontiguousarray(idx[order], dtype=np.int64)
        self.start = np.searchsorted(key[order], np.arange(self.k * self.nu * self.nv + 1))

    def candidates(self, C: np.ndarray, reach: float, return_bound: bool = False):
        """The vertices within ``reach`` mm of the box of control points ``C`` (4, 2), sorted.

        Parameters
        ----------
        C : (4, 2) float ndarray
            Control points, texture space (:func:`control_points`).
        reach : float
            mm.

        return_bound : bool
            Also return :meth:`distance_bound` at them.

        Returns
        -------
        (j,) int64 ndarray
            Ascending vertex ids: exactly those a scan of every vertex finds.
        bound : (j,) float64 ndarray
            With ``return_bound``: no vertex is nearer the curve than this, mm.
        """
        C = np.asarray(C, dtype=np.float64)
        lo, hi = C.min(0), C.max(0)
        reach = float(reach)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            r = reach / np.sqrt(self.lam_min)
        r = np.where(np.isnan(r), np.inf, r)
        near = _grid_gather(self.start, self.ids, r, float(lo[0]), float(lo[1]), float(hi[0]),
                            float(hi[1]), self.u0, self.v0, self.cu, self.cv, self.nu, self.nv,
                            self.wrap_u)
        cand = np.concatenate([self.always, near]) if len(self.always) else near
        # the scan's test, on these vertices only (elementwise: the same numbers)
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        UVc = self.uv[cand]
        du = UVc[:, 0] - centre[0]
        if self.wrap_u:
            du = wrap_du(du)
        gu = np.maximum(np.abs(du) - half[0], 0.0)
        gv = np.maximum(np.abs(UVc[:, 1] - centre[1]) - half[1], 0.0)
        g2 = gu * gu + gv * gv
        ok = self.lam[cand] * g2 <= reach * reach
        sel, g2 = cand[ok], g2[ok]
        order = np.argsort(sel, kind="stable")
        sel = sel[order].astype(np.int64, copy=False)
        if return_bound:
            return sel, self.distance_bound(sel, g2[order])
        return sel

    def distance_bound(self, ids: np.ndarray, g2: np.ndarray) -> np.ndarray:
        """A lower bound (k,) mm on the distance from vertices ``ids`` to a curve whose
        control box lies ``sqrt(g2)`` away from them in uv: ``sqrt(lam g2)``, with lam
        lowered by its rounding error and the result by 1e-9 of itself.

        Parameters
        ----------
        ids : (k,) int ndarray
            Vertex ids.
        g2 : (k,) float ndarray
            Their squared uv gaps to the box.

        Returns
        -------
        (k,) float64 ndarray
            mm (0 where the bound is not finite).
        """
        G = self.G[ids]
        scale = np.abs(G[:, 0, 0]) + np.abs(G[:, 1, 1]) + 2.0 * np.abs(G[:, 0, 1])
        lam = np.maximum(self.lam[ids] - 1e-9 * scale, 0.0)
        with np.errstate(invalid="ignore"):
            out = np.sqrt(lam * g2) * (1.0 - 1e-9)
        return np.where(np.isfinite(out), out, 0.0)


@njit(cache=True)
def _cell_range(a, b, origin, cell, n, wrap):
    """Cells [i0, i1] (extended, unclipped with ``wrap``) covering [a, b], one more each side."""
    big = 4.0 * n + 8.0
    fa = (a - origin) / cell
    fb = (b - origin) / cell
    if not (fa >= -big):          # -inf or nan: from the first cell
        fa = -big
    if not (fb <= big):
        fb = big
    fa = min(fa, big)
    fb = max(fb, -big)
    return np.int64(np.floor(fa)) - 1, np.int64(np.floor(fb)) + 1


@njit(cache=True)
def _grid_gather(start, ids, r, lo_u, lo_v, hi_u, hi_v, u0, v0, cu, cv, nu, nv, wrap):
    """The vertex ids in the cells, per class, within r[k] of the box (a superset)."""
    k_n = r.shape[0]
    total = 0
    segs = np.empty((k_n * nv * 2, 2), np.int64)     # start index ranges into ids
    n_seg = 0
    for k in range(k_n):
        rk = r[k]
        j0, j1 = _cell_range(lo_v - rk, hi_v + rk, v0, cv, nv, False)
        if j1 < 0 or j0 > nv - 1:
            continue
        j0 = max(j0, 0)
        j1 = min(j1, nv - 1)
        i0, i1 = _cell_range(lo_u - rk, hi_u + rk, u0, cu, nu, wrap)
        a1, b1, a2, b2 = 0, -1, 0, -1
        if not wrap:
            if i1 < 0 or i0 > nu - 1:
                continue
            a1, b1 = max(i0, 0), min(i1, nu - 1)
        else:
            if i1 - i0 + 1 >= nu or not (0.5 * (hi_u - lo_u) + rk < 0.5):
                a1, b1 = 0, nu - 1
            else:
                am = i0 % nu
                bm = am + (i1 - i0)
                a1, b1 = am, min(bm, nu - 1)
                if bm >= nu:
                    a2, b2 = 0, bm - nu
        for j in range(j0, j1 + 1):
            base = (k * nv + j) * nu
            if b1 >= a1:
                segs[n_seg, 0] = start[base + a1]
                segs[n_seg, 1] = start[base + b1 + 1]
                total += segs[n_seg, 1] - segs[n_seg, 0]
                n_seg += 1
            if b2 >= a2:
                segs[n_seg, 0] = start[base + a2]
                segs[n_seg, 1] = start[base + b2 + 1]
                total += segs[n_seg, 1] - segs[n_seg, 0]
                n_seg += 1
    out = np.empty(total, np.int64)
    p = 0
    for s in range(n_seg):
        for q in range(segs[s, 0], segs[s, 1]):
            out[p] = ids[q]
            p += 1
    return out


def wrinkle_field(UV: np.ndarray, G: np.ndarray, wrinkle: Wrinkle, band: float,
                  wrap_u: bool | None = None, reach: float | None = None,
                  ids: np.ndarray | None = None,
                  grid: VertexGrid | None = None,
                  options: LargeOptions | None = None) -> WrinkleField:
    """The touched vertices of one wrinkle and its profile there (compiled).

    Parameters as :func:`wrinkle_field_numpy`, which computes the same in numpy.

    Parameters
    ----------
    UV, G, wrinkle, band, wrap_u, reach, ids, options
        As for :func:`wrinkle_field_numpy`.
    grid : VertexGrid, optional
        Built over these UV and G: finds the candidate vertices without scanning
        them all (the same ones; for many wrinkles over one mesh).

    Returns
    -------
    WrinkleField
        As :func:`wrinkle_field_numpy` returns it.
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    UV = np.ascontiguousarray(UV, dtype=np.float64)
    G = np.ascontiguousarray(G, dtype=np.float64)
    C = np.ascontiguousarray(control_points(wrinkle, wrap_u))
    w = float(wrinkle.width)
    limit = band * w
    reach = limit if reach is None else float(reach)
    if ids is not None:
        cand = np.ascontiguousarray(ids, dtype=np.int64)
    elif grid is not None:
        cand = grid.candidates(C, reach)
    else:
        cand = _candidates(TextureSpace(UV, wrap_u), G, C, reach)
    t, l, past, efade, win, side, tangent, keep = _field_kernel(
        UV, G, cand, C, bool(wrap_u), w, limit, reach,
        float(wrinkle.taper_mm), float(wrinkle.taper_end_mm), 33, 6)
    ids = cand[keep]
    t, l, past, efade, win, side = t[keep], l[keep], past[keep], efade[keep], win[keep], side[keep]
    profile, fade = _profile(wrinkle, options, C, G[ids], t, l, past, side, efade, win)
    return WrinkleField(ids=ids, distance=l, past_end=past, t=t, tangent=tangent[keep],
                        fade=fade, profile=profile)


@njit(cache=True)
def _smooth1(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@njit(cache=True)
def _field_kernel(UV, G, cand, C, wrap_u, w, limit, reach, taper0, taper1, samples, iterations):
    k = cand.shape[0]
    t_out = np.empty(k)
    l_out = np.empty(k)
    past_out = np.zeros(k)
    efade_out = np.empty(k)
    win_out = np.empty(k)
    side_out = np.empty(k)
    tang = np.empty((k, 2))
    keep = np.zeros(k, np.bool_)
    a, b, c, d, Bu, Bv = _power_basis(C, samples)
    lim = 1.0 / (samples - 1.0)
    edge = min(w, 0.5 * limit)
    for i in range(k):
        v = cand[i]
        pu, pv = UV[v, 0], UV[v, 1]
        g00, g01, g11 = G[v, 0, 0], G[v, 0, 1], G[v, 1, 1]
        t = _nearest_t(pu, pv, g00, g01, g11, a, b, c, d, Bu, Bv, lim, wrap_u, iterations)
        eu = pu - (((a[0] * t + b[0]) * t + c[0]) * t + d[0])
        if wrap_u:
            eu -= np.floor(eu + 0.5)
        ev = pv - (((a[1] * t + b[1]) * t + c[1]) * t + d[1])
        su = (3.0 * a[0] * t + 2.0 * b[0]) * t + c[0]
        sv = (3.0 * a[1] * t + 2.0 * b[1]) * t + c[1]
        l = np.sqrt(max((g00 * eu + 2.0 * g01 * ev) * eu + g11 * ev * ev, 0.0))
        past = 0.0
        if t == 0.0 or t == 1.0:
            sign = -1.0 if t == 0.0 else 1.0
            gsu = g00 * su + g01 * sv
            gsv = g01 * su + g11 * sv
            norm = np.sqrt(max(su * gsu + sv * gsv, 1e-300))
            past = max(sign * (eu * gsu + ev * gsv) / norm, 0.0)
        taper = taper1 if t == 1.0 else taper0
        if taper > 0.0:
            fade = 1.0 - _smooth1(past / taper)
        else:
            fade = 1.0 if past <= 1e-9 * w else 0.0
        ok = l < reach
        if reach <= limit:
            ok = ok and fade > 0.0
        tn = np.sqrt(su * su + sv * sv)
        if tn <= 0.0:
            tn = 1.0
        t_out[i] = t
        l_out[i] = l
        past_out[i] = past
        efade_out[i] = fade
        win_out[i] = 1.0 - _smooth1((l - (limit - edge)) / edge)
        side_out[i] = -1.0 if su * ev - sv * eu < 0.0 else 1.0
        tang[i, 0] = su / tn
        tang[i, 1] = sv / tn
        keep[i] = ok
    return t_out, l_out, past_out, efade_out, win_out, side_out, tang, keep


def _bspline_noise(rng: np.random.Generator, s: np.ndarray, lo: float, hi: float,
                   spacing: float) -> np.ndarray:
    """Smooth noise in [-1, 1] at arc lengths ``s`` (mm) within [lo, hi]: a uniform cubic
    B-spline (C2) through random values ``spacing`` mm apart."""
    n = int(np.ceil((hi - lo) / spacing)) + 6
    phase = rng.uniform(0.0, 1.0)
    c = rng.uniform(-1.0, 1.0, n)
    u = (np.clip(s, lo, hi) - lo) / spacing + phase
    i = np.floor(u).astype(np.int64)
    f = u - i
    f2, f3 = f * f, f * f * f
    return (c[i] * (1.0 - f) ** 3 + c[i + 1] * (3.0 * f3 - 6.0 * f2 + 4.0)
            + c[i + 2] * (-3.0 * f3 + 3.0 * f2 + 3.0 * f + 1.0) + c[i + 3] * f3) / 6.0


def wrinkle_variation(wrinkle: Wrinkle, options: LargeOptions, C: np.ndarray, G: np.ndarray,
                      t: np.ndarray,
                      past: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smooth seeded variation along one wrinkle at curve parameters ``t``.

    Arc length along the curve is measured in mm with the mean metric ``G`` of the
    touched vertices, and continues past the ends by the distance past them (over
    the taper, where the wrinkle runs on along its end tangents), so the variation
    has no kink at an end. Each of the three noises is a cubic B-spline through
    random values ``options.vary_length`` mm apart, drawn from a generator seeded
    with ``options.seed`` and the wrinkle's name (every wrinkle varies its own way,
    and the same seed gives the same wrinkles).

    Parameters
    ----------
    wrinkle : Wrinkle
        The wrinkle (its name seeds the noise).
    options : LargeOptions
        ``seed`` and ``vary_length``.
    C : (4, 2) float ndarray
        Its control points (:func:`control_points`).
    G : (k, 2, 2) float ndarray
        The metric at its touched vertices (mm^2 per texture unit^2).
    t : (k,) float ndarray
        Their curve parameters.
    past : (k,) float ndarray, optional
        Their distances past the nearest end, mm (default 0).

    Returns
    -------
    depth, width, offset : (k,) float64 ndarray
        Noises in [-1, 1] for the relative depth, the relative width and the
        sideways offset of the furrow.
    """
    t = np.asarray(t, dtype=np.float64)
    Gm = np.asarray(G, dtype=np.float64).reshape(-1, 2, 2).mean(0) if len(G) else np.eye(2)
    ts = np.linspace(0.0, 1.0, 257)
    B1 = bezier_points(C, ts, 1)
    speed = np.sqrt(np.maximum(_quad(np.broadcast_to(Gm, (len(ts), 2, 2)), B1, B1), 0.0))
    arc = np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(ts))]
    s = np.interp(t, ts, arc)
    if past is not None:
        past = np.asarray(past, dtype=np.float64)
        s = s + np.where(t >= 1.0, past, 0.0) - np.where(t <= 0.0, past, 0.0)
    rng = np.random.default_rng([int(options.seed), zlib.crc32(wrinkle.name.encode("utf-8"))])
    # past the tapers the wrinkle is flat: the noise is held there
    lo = -wrinkle.taper_mm
    hi = float(arc[-1]) + wrinkle.taper_end_mm
    return tuple(_bspline_noise(rng, s, lo, hi, float(options.vary_length)) for _ in range(3))


def _profile(wrinkle: Wrinkle, options: LargeOptions | None, C: np.ndarray, G: np.ndarray,
             t: np.ndarray, l: np.ndarray, past: np.ndarray, side: np.ndarray,
             efade: np.ndarray, win: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S at the touched vertices (unit amplitude): the wrinkle's profile (its own, the
    table's, or Equation 2 without a table), its variation and its end taper; and the
    fade used (the end taper times the band-edge window)."""
    kind = wrinkle.profile or (options.profile if options is not None else "paper")
    d, w = float(wrinkle.depth), float(wrinkle.width)
    varied = options is not None and len(t) > 0 and \
        (options.vary_depth > 0 or options.vary_width > 0 or options.wave > 0)
    if not varied and kind == "paper":
        x = l / w
        fade = efade * win
        return d * (x - 1.0) * np.exp(-x) * fade, fade    # Equation 2, exactly as ever
    if kind == "fold":
        # the fold fades past its ends with a C2 step (6x^5 - 15x^4 + 10x^3): no jump in
        # the curvature where the taper begins (Equation 2 keeps the C1 smoothstep)
        taper = np.where(t == 1.0, wrinkle.taper_end_mm, wrinkle.taper_mm)
        pos = taper > 0
        x = np.clip(past / np.where(pos, taper, 1.0), 0.0, 1.0)
        efade = np.where(pos, 1.0 - x * x * x * (x * (6.0 * x - 15.0) + 10.0), efade)
    amp, wl, le = efade, np.full(len(l), w), l
    # the signed distance across the furrow (past an end: across its end tangent)
    lat = side * np.sqrt(np.maximum(l * l - past * past, 0.0))
    if varied:
        nd, nw, nv = wrinkle_variation(wrinkle, options, C, G, t, past)
        amp = efade * (1.0 + options.vary_depth * nd)
        wl = w * (1.0 + options.vary_width * nw)
        # the furrow moves sideways by wave * nv
        lat = lat - options.wave * nv
        le = np.sqrt(lat * lat + past * past)
    if kind == "paper":
        x = le / wl
        return d * amp * (x - 1.0) * np.exp(-x) * win, efade * win
    # the fold runs on past its ends along their tangents, fading and narrowing over the
    # taper: a pointed end, not Equation 2's round cap of radius w
    le = np.abs(lat)
    follow = 0.5 if options is None else float(options.follow)
    if follow > 0.0:
        # a buckle's width follows its depth: the fold narrows where it fades, to at most
        # (0.25 / 1.25) ** follow of its width at the tip (the 0.25 keeps its curvature
        # d a / w_a^2 at most d / w^2 and its change along the taper bounded)
        wl = wl * ((np.maximum(amp, 0.0) + 0.25) / 1.25) ** follow
    x2 = (le / wl) ** 2
    return -d * amp * (1.0 - x2) * np.exp(-0.5 * x2) * win, efade * win


def wrinkle_field_numpy(UV: np.ndarray, G: np.ndarray, wrinkle: Wrinkle, band: float,
                        wrap_u: bool | None = None, reach: float | None = None,
                        ids: np.ndarray | None = None,
                        options: LargeOptions | None = None) -> WrinkleField:
    """The touched vertices of one wrinkle and its profile there.

    Parameters
    ----------
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    G : (n, 2, 2) float ndarray
        The metric, mm^2 per texture unit^2 (:func:`vertex_metric`).
    wrinkle : Wrinkle
        The wrinkle.
    band : float
        The band half-width in units of its width w.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    reach : float, optional
        Return every vertex within this many mm (default ``band * w``), also
        those the wrinkle leaves still (used by the refinement).
    ids : (k,) int, optional
        Consider only these vertices.
    options : LargeOptions, optional
        The ``[large]`` table: the profile of wrinkles without their own, and the
        variation along them. Without it, a wrinkle without its own profile has
        Equation 2's and none varies.

    Returns
    -------
    WrinkleField
        The touched vertices, their distance l (mm), curve parameter and profile S(l) (mm).
    """
    UV, wrap_u = uv_and_wrap(UV, wrap_u)
    UV = np.asarray(UV, dtype=np.float64)
    C = control_points(wrinkle, wrap_u)
    w = float(wrinkle.width)
    limit = band * w
    reach = limit if reach is None else float(reach)
    cand = _candidates(TextureSpace(UV, wrap_u), G, C, reach) if ids is None else \
        np.asarray(ids, np.int64)
    Gc = G[cand]
    t, delta = nearest_on_curve_numpy(UV[cand], Gc, C, wrap_u)
    l = np.sqrt(np.maximum(_quad(Gc, delta, delta), 0.0))
    b1 = bezier_points(C, t, 1)
    # along-curve distance past an end: the (metric) component of the offset along the
    # outward end tangent; zero beside the curve
    past = np.zeros(len(cand))
    for end, sign in ((0.0, -1.0), (1.0, 1.0)):
        at = t == end
        if at.any():
            tg = b1[at]
            norm = np.sqrt(np.maximum(_quad(Gc[at], tg, tg), 1e-300))
            past[at] = np.maximum(sign * _quad(Gc[at], delta[at], tg) / norm, 0.0)
    keep = l < reach
    taper = np.where(t == 1.0, wrinkle.taper_end_mm, wrinkle.taper_mm)
    with np.errstate(divide="ignore", invalid="ignore"):
        efade = np.where(taper > 0, 1.0 - _smoothstep(past / np.where(taper > 0, taper, 1.0)),
                         (past <= 1e-9 * w).astype(np.float64))
    if reach <= limit:
        keep &= efade > 0
    # fade S to zero over the band's outermost w so its edge leaves no step
    edge = min(w, 0.5 * limit)
    win = 1.0 - _smoothstep((l - (limit - edge)) / edge)
    side = np.where(b1[:, 0] * delta[:, 1] - b1[:, 1] * delta[:, 0] < 0.0, -1.0, 1.0)
    tn = np.linalg.norm(b1, axis=1)
    tangent = b1 / np.where(tn > 0, tn, 1.0)[:, None]
    ids = cand[keep]
    t, l, past, efade, win, side = t[keep], l[keep], past[keep], efade[keep], win[keep], side[keep]
    profile, fade = _profile(wrinkle, options, C, G[ids], t, l, past, side, efade, win)
    return WrinkleField(ids=ids, distance=l, past_end=past, t=t, tangent=tangent[keep],
                        fade=fade, profile=profile)


# ----------------------------------------------------------------------------- the set

class WrinkleSet:
    """The large-scale wrinkles over one mesh, kept up to date edit by edit.

    Parameters
    ----------
    V : (n, 3) float ndarray
        The (refined) mesh's vertices, mm.
    F : (m, 3) int ndarray
        Its triangles.
    UV : (n, 2) float ndarray or TextureSpace
        Its texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrinkles : list of Wrinkle
        The wrinkles.
    options : LargeOptions, optional
        The ``[large]`` table: its ``band``, the ``profile`` of wrinkles without
        their own and the variation along them. Without it the band is the
        default one, and wrinkles without their own profile have Equation 2's and
        do not vary (as :func:`wrinkle_field` without options).
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    metric : (n, 2, 2) float ndarray, optional
        A precomputed :func:`vertex_metric`.

    Attributes
    ----------
    ids, profile, tangent : lists, one entry per wrinkle
        The touched vertex ids (j,), S(l) at them (j,) mm at unit amplitude, and
        the unit texture-space tangent (j, 2) of the curve at each one's nearest
        point (for shrinkage perpendicular to the wrinkle).
    fields : list of WrinkleField, everything else per wrinkle (l, t, fade).
    V, F : the mesh (float64, int64 arrays), for :meth:`fold_normals`.
    version : int, bumped by every :meth:`update` (for caches of what depends on the set).
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, UV: np.ndarray, wrinkles: list[Wrinkle],
                 options: LargeOptions | None = None, wrap_u: bool | None = None,
                 metric: np.ndarray | None = None) -> None:
        self.options = LargeOptions() if options is None else options
        self._shape_options = options          # None: Equation 2, no variation
        ts = as_texture_space(UV, wrap_u)
        self.UV = np.asarray(ts.uv, dtype=np.float64)
        self.n = len(self.UV)
        self.wrap_u = bool(ts.wrap_u)
        self.texture_space = ts.with_UV(self.UV)
        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.G = vertex_metric(V, F, self.texture_space) if metric is None else metric
        # finds each wrinkle's candidate vertices without a scan of the whole mesh
        self.grid = VertexGrid(self.texture_space, self.G)
        self.wrinkles: list[Wrinkle] = []
        self.fields: list[WrinkleField] = []
        self.version = 0                       # bumped by every update (fold_map's cache)
        self._fold_map = None
        self._total = np.zeros(self.n)
        for wr in wrinkles:
            self.wrinkles.append(wr)
            f = self._field(wr)
            self.fields.append(f)
            self._total[f.ids] += f.profile        # ids are unique within a field

    def fold_normals(self) -> "FoldNormals":
        """The :class:`FoldNormals` of these wrinkles as they are now (over their mesh).

        Returns
        -------
        FoldNormals
            Kept on the set until it is edited (:meth:`update`), so the session's
            rest frame and its frame updater share one; it keeps its own arrays, so
            later edits do not change one already handed out.
        """
        cached = getattr(self, "_fold_normals", None)
        if cached is None or cached[0] != self.version:
            cached = self._fold_normals = (self.version, FoldNormals(self, self.V, self.F))
        return cached[1]

    def _field(self, wrinkle: Wrinkle) -> WrinkleField:
        return wrinkle_field(self.texture_space, self.G, wrinkle, self.options.band,
                             grid=self.grid, options=self._shape_options)

    @property
    def ids(self) -> list[np.ndarray]:
        """list of (j,) int64 ndarray: the touched vertex ids, one array per wrinkle."""
        return [f.ids for f in self.fields]

    @property
    def profile(self) -> list[np.ndarray]:
        """list of (j,) float64 ndarray: S(l) at the touched vertices, mm (unit amplitude)."""
        return [f.profile for f in self.fields]

    @property
    def tangent(self) -> list[np.ndarray]:
        """list of (j, 2) float64 ndarray: the unit texture-space tangent of each curve there."""
        return [f.tangent for f in self.fields]

    def touched(self) -> np.ndarray:
        """Every vertex some wrinkle moves, sorted.

        Returns
        -------
        (k,) int64 ndarray
            Vertex ids.
        """
        if not self.fields:
            return np.zeros(0, np.int64)
        return np.unique(np.concatenate([f.ids for f in self.fields]))

    def displacement(self, amplitude=None) -> np.ndarray:
        """Offsets along the normal (n,) mm: the sum over wrinkles of amplitude_i * S_i.

        Parameters
        ----------
        amplitude : None or sequence, one entry per wrinkle
            Each a scalar or a (len(ids[i]),) array (the modulation M(s) at the
            touched vertices). None: unit amplitude (the cached sum, no work).

        Returns
        -------
        (n,) float64 ndarray
            Offsets along the normal, mm.
        """
        if amplitude is None:
            return self._total.copy()
        if len(amplitude) != len(self.fields):
            raise ValueError(f"amplitude has {len(amplitude)} entries for "
                             f"{len(self.fields)} wrinkles")
        out = np.zeros(self.n)
        for f, a in zip(self.fields, amplitude):
            np.add.at(out, f.ids, np.asarray(a, dtype=np.float64) * f.profile)
        return out

    def displacement_at(self, ids: np.ndarray) -> np.ndarray:
        """The unit-amplitude displacement (k,) at vertices ``ids`` (after :meth:`update`).

        Parameters
        ----------
        ids : (k,) int array_like
            Vertex ids.

        Returns
        -------
        (k,) float64 ndarray
            mm.
        """
        return self._total[np.asarray(ids, dtype=np.int64)]

    def displace(self, V: np.ndarray, N: np.ndarray, amplitude=None) -> np.ndarray:
        """The displaced vertices ``V + N * displacement(amplitude)`` (n, 3).

        Parameters
        ----------
        V : (n, 3) float ndarray
            Vertices, mm.
        N : (n, 3) float ndarray
            Unit normals to displace along.
        amplitude : None or sequence
            As for :meth:`displacement`.

        Returns
        -------
        (n, 3) float64 ndarray
            The displaced vertices, mm.
        """
        return np.asarray(V, dtype=np.float64) + np.asarray(N) * self.displacement(amplitude)[:, None]

    def update(self, i: int, wrinkle: Wrinkle | None = None, **changes) -> np.ndarray:
        """Replace wrinkle ``i`` (or change its fields) and recompute only it.

        ``update(2, depth=0.8)`` or ``update(2, new_wrinkle)``. Returns the ids of
        the vertices whose displacement changed (its old and new touched sets):
        only those need moving, ``V[ids] = V0[ids] + N[ids] * displacement()[ids]``.

        Parameters
        ----------
        i : int
            Which wrinkle.
        wrinkle : Wrinkle, optional
            Its replacement.
        **changes
            Fields of the wrinkle to change (``depth=0.8``).

        Returns
        -------
        (k,) int64 ndarray
            The vertices whose displacement changed.
        """
        old = self.wrinkles[i]
        new = replace(old if wrinkle is None else wrinkle, **changes)
        new.validate()
        self.version += 1
        f_old = self.fields[i]
        f_new = self._field(new)
        self.wrinkles[i] = new
        self.fields[i] = f_new
        mask = np.zeros(self.n, bool)
        mask[f_old.ids] = True
        mask[f_new.ids] = True
        ids = np.flatnonzero(mask)
        # re-sum every wrinkle at the changed vertices only (exact, no residue from
        # subtracting the old profile); a field's ids are unique, so += is safe
        self._total[ids] = 0.0
        for f in self.fields:
            sel = mask[f.ids]
            if sel.any():
                self._total[f.ids[sel]] += f.profile[sel]
        return ids


# ----------------------------------------------------------------------------- normals

class FoldNormals:
    """The normals of the displaced mesh from the wrinkles' own slopes, not from its facets.

    The area-weighted facet normals of a displaced, refined mesh sample a fold
    about one vertex per width: their error is of the order of the fold's own
    slope, and it shows as a sawtooth of dark and light triangles along the
    fold's flanks. Here the normal at a touched vertex is that of the surface
    ``X + D n`` with ``D = sum_i a_i S_i``, to first order::

        N = normalize(n - grad D),    grad D = J (J^T J)^-1 dD/duv

    where ``dD/duv = sum_i a_i dS_i/duv`` is the displacement's texture-space
    gradient (each wrinkle's profile differentiated in u and v at rest, with its
    variation and tapers; a central difference of :func:`wrinkle_field` a
    fiftieth of its width apart) and J the 3x2 Jacobian texture space -> mesh of
    the current (deformed, undisplaced) surface at the vertex (a fixed linear
    combination of its one-ring's positions, area-weighted over its triangles as
    :func:`vertex_metric`), ``n`` its unit normal ``J_u x J_v``. So where the skin
    shrinks across a fold (J shorter across it) the fold's slope steepens, as
    its displacement does. Every vertex a fold touches gets a normal that
    follows the profile's smooth slope; the others keep theirs.

    Parameters
    ----------
    wrinkles : WrinkleSet
        The wrinkles over the mesh (their touched vertices and profiles).
    V : (n, 3) float ndarray
        The undisplaced rest vertices, mm (the WrinkleSet's mesh).
    F : (m, 3) int ndarray
        Its triangles.

    Attributes
    ----------
    touched : (k,) int64 ndarray
        The vertices whose normals :meth:`apply` writes.
    """

    def __init__(self, wrinkles: "WrinkleSet", V: np.ndarray, F: np.ndarray) -> None:
        from scipy import sparse
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        n = wrinkles.n
        if V.shape != (n, 3):
            raise ValueError(f"V must be ({n}, 3) as the wrinkles' mesh, got {V.shape}")
        self.n = n
        self.touched = wrinkles.touched()
        k = len(self.touched)
        row = np.full(n, -1, np.int64)
        row[self.touched] = np.arange(k)
        # per query (wrinkle i, vertex v): the row of v and dS_i/du, dS_i/dv at rest
        qrow, qdu, qdv = [], [], []
        ts, G = wrinkles.texture_space, wrinkles.G
        for wr, f in zip(wrinkles.wrinkles, wrinkles.fields):
            if not len(f.ids):
                qrow.append(np.zeros(0, np.int64))
                qdu.append(np.zeros(0))
                qdv.append(np.zeros(0))
                continue
            g = G[f.ids]
            scale = np.sqrt(np.maximum(0.5 * (g[:, 0, 0] + g[:, 1, 1]), 1e-300)).mean()
            eps = 0.02 * float(wr.width) / scale          # a fiftieth of w, in uv
            d = []
            for axis in (0, 1):
                prof = []
                for sign in (1.0, -1.0):
                    uv = wrinkles.UV.copy()
                    uv[f.ids, axis] += sign * eps
                    fs = wrinkle_field(ts.with_UV(uv), G, wr, wrinkles.options.band,
                                       reach=2.0 * wrinkles.options.band * float(wr.width),
                                       ids=f.ids, options=wrinkles._shape_options)
                    p = np.zeros(n)
                    p[fs.ids] = fs.profile
                    prof.append(p[f.ids])
                d.append((prof[0] - prof[1]) / (2.0 * eps))
            qrow.append(row[f.ids])
            qdu.append(d[0])
            qdv.append(d[1])
        self._qrow = np.concatenate(qrow) if qrow else np.zeros(0, np.int64)
        self._qdu = np.concatenate(qdu) if qdu else np.zeros(0)
        self._qdv = np.concatenate(qdv) if qdv else np.zeros(0)
        self._bounds = np.r_[0, np.cumsum([len(f.ids) for f in wrinkles.fields])].astype(np.int64)
        # J_u, J_v at the touched vertices as linear operators on the positions
        Fk = F[row[F].max(axis=1) >= 0] if k else np.zeros((0, 3), np.int64)
        UV = wrinkles.UV
        d1 = UV[Fk[:, 1]] - UV[Fk[:, 0]]
        d2 = UV[Fk[:, 2]] - UV[Fk[:, 0]]
        if wrinkles.wrap_u:
            d1[:, 0] = wrap_du(d1[:, 0])
            d2[:, 0] = wrap_du(d2[:, 0])
        det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        e1 = V[Fk[:, 1]] - V[Fk[:, 0]]
        e2 = V[Fk[:, 2]] - V[Fk[:, 0]]
        area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
        ok = np.abs(det) > 1e-18
        Fk, det, d1, d2, area = Fk[ok], det[ok], d1[ok], d2[ok], area[ok]
        # J = [e1 e2] inv([d1 d2]): J_u = i00 e1 + i10 e2, J_v = i01 e1 + i11 e2
        i00, i01 = d2[:, 1] / det, -d2[:, 0] / det
        i10, i11 = -d1[:, 1] / det, d1[:, 0] / det
        rows, cols, cu, cv = [], [], [], []
        wsum = np.zeros(k)
        for corner in range(3):
            r = row[Fk[:, corner]]
            sel = r >= 0
            np.add.at(wsum, r[sel], area[sel])
            for vert, a_u, a_v in ((Fk[:, 0], -(i00 + i10), -(i01 + i11)),
                                   (Fk[:, 1], i00, i01), (Fk[:, 2], i10, i11)):
                rows.append(r[sel])
                cols.append(vert[sel])
                cu.append(area[sel] * a_u[sel])
                cv.append(area[sel] * a_v[sel])
        rows = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        cols = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        inv = 1.0 / np.where(wsum > 0, wsum, 1.0)
        self._Cu = sparse.csr_matrix((np.concatenate(cu) * inv[rows] if len(rows) else [],
                                      (rows, cols)), shape=(k, n))
        self._Cv = sparse.csr_matrix((np.concatenate(cv) * inv[rows] if len(rows) else [],
                                      (rows, cols)), shape=(k, n))
        # the side the mesh's own normals face
        Ju, Jv = self._Cu @ V, self._Cv @ V
        nr = vertex_normals(V, F)[self.touched]
        self._sign = np.where(np.einsum("ij,ij->i", np.cross(Ju, Jv), nr) < 0, -1.0, 1.0)
        self._Cu.sort_indices()
        self._Cv.sort_indices()
        if not (np.array_equal(self._Cu.indptr, self._Cv.indptr)
                and np.array_equal(self._Cu.indices, self._Cv.indices)):  # pragma: no cover
            raise RuntimeError("J_u and J_v operators differ in pattern")
        # each touched vertex's queries, for the compiled loop
        self._qorder = np.argsort(self._qrow, kind="stable").astype(np.int64)
        self._qptr = np.searchsorted(self._qrow[self._qorder], np.arange(k + 1)).astype(np.int64)
        # the per-frame kernels' arrays (fixed: only the amplitudes change from frame
        # to frame): the touched vertices in the order of their one-ring's size (the
        # loop over each one-ring then has the same length from vertex to vertex, which
        # the branch predictor follows: 2x faster than in vertex order), unsigned
        # indices (no wrap-around test per access), each query's row in that order, and
        # each slope's size and their sum per vertex (summed as the queries come)
        small = np.uint32 if max(n, len(self._qrow), self._Cu.nnz) < 2 ** 32 else np.int64
        ptr = self._Cu.indptr
        blk = np.arange(k) // _FOLD_BLOCK
        perm = np.lexsort((np.diff(ptr), blk))
        lens = np.diff(ptr)[perm]
        take = (np.repeat(ptr[perm] - np.r_[0, np.cumsum(lens)[:-1]], lens)
                + np.arange(int(lens.sum()))) if k else np.zeros(0, np.int64)
        self._k_touched = self.touched[perm].astype(small)
        self._k_ptr = np.r_[0, np.cumsum(lens)].astype(small)
        # (16 bits where they fit, as the hand's: fewer bytes through the caches)
        self._k_idx = self._Cu.indices[take].astype(np.uint16 if n < 2 ** 16 else small)
        self._k_cu = self._Cu.data[take]
        self._k_cv = self._Cv.data[take]
        self._k_sign = self._sign[perm]
        at = np.empty(k, np.int64)
        at[perm] = np.arange(k)
        qr = at[self._qrow]
        qo = np.argsort(qr, kind="stable")          # per vertex, in increasing query order
        self._k_qptr = np.searchsorted(qr[qo], np.arange(k + 1)).astype(small)
        self._k_qorder = qo.astype(np.uint16 if len(qo) < 2 ** 16 else small)
        # each query's vertex as its column in its block (_FOLD_BLOCK <= 256)
        self._k_qrow = (qr[qo] % _FOLD_BLOCK).astype(np.uint8)
        self._k_qdu = np.ascontiguousarray(self._qdu[qo])
        self._k_qdv = np.ascontiguousarray(self._qdv[qo])
        self._k_qg = np.sqrt(self._k_qdu * self._k_qdu + self._k_qdv * self._k_qdv)
        self._k_den = _row_sums(self._k_qg, qr[qo], k)

    def gradient_uv(self, amplitude=None, per_query: np.ndarray | None = None) -> np.ndarray:
        """dD/duv at the touched vertices, (k, 2) mm per texture unit.

        Parameters
        ----------
        amplitude : None or sequence, one entry per wrinkle
            As for :meth:`WrinkleSet.displacement` (each a scalar or per touched
            vertex of that wrinkle); None: unit amplitude.
        per_query : (q,) float ndarray, optional
            Instead of ``amplitude``: every wrinkle's per-vertex amplitudes
            concatenated in wrinkle order (``FrameState.large_amplitude`` joined).

        Returns
        -------
        (k, 2) float64 ndarray
            The displacement's texture-space gradient.
        """
        q = len(self._qrow)
        if per_query is not None:
            a = np.asarray(per_query, dtype=np.float64)
            if a.shape != (q,):
                raise ValueError(f"per_query must have {q} values, got {a.shape}")
        elif amplitude is None:
            a = np.ones(q)
        else:
            if len(amplitude) != len(self._bounds) - 1:
                raise ValueError(f"amplitude has {len(amplitude)} entries for "
                                 f"{len(self._bounds) - 1} wrinkles")
            a = np.empty(q)
            for i, ai in enumerate(amplitude):
                a[self._bounds[i]:self._bounds[i + 1]] = ai
        k = len(self.touched)
        return np.c_[np.bincount(self._qrow, a * self._qdu, minlength=k),
                     np.bincount(self._qrow, a * self._qdv, minlength=k)]

    def apply(self, V: np.ndarray, amplitude=None, N: np.ndarray | None = None,
              per_query: np.ndarray | None = None,
              base: np.ndarray | None = None, base_out: np.ndarray | None = None,
              amplitude_out: np.ndarray | None = None, parallel: bool = False) -> np.ndarray:
        """Unit normals of ``V`` displaced by the wrinkles, from the profiles' slopes.

        Parameters
        ----------
        V : (n, 3) float ndarray
            The undisplaced vertices, mm: at rest or deformed (the same mesh).
        amplitude : None or sequence
            As for :meth:`gradient_uv` (the modulation M per wrinkle).
        N : (n, 3) float ndarray, optional
            Normals to write the touched rows into, in place (e.g. the facet
            normals of the displaced mesh, kept for the others); None: a new
            array, zero outside the touched rows.
        per_query : (q,) float ndarray, optional
            As for :meth:`gradient_uv`.
        base : (n, 3) float ndarray, optional
            Unit normals of the undisplaced surface to tilt (e.g. the smooth
            normals of :class:`~skinwrinkles.wrinkles.generation.LargeResult`,
            which do not show the coarse mesh's facets); default ``J_u x J_v``.
        base_out : (n, 3) float ndarray, optional
            Receives, at the touched rows, the undisplaced normal each was tilted
            from (for a renderer that tilts it per fragment, :func:`fold_map`).
        amplitude_out : (n,) float ndarray, optional
            Receives, at the touched rows, the wrinkles' amplitude there (their
            M weighted by the size of each one's slope).
        parallel : bool
            Share the touched vertices among numba's threads (``numba.set_num_threads``;
            the same bits as serial, False, the default).

        Returns
        -------
        (n, 3) float64 ndarray
            ``N`` (or the new array) with the touched vertices' normals.
        """
        V = np.ascontiguousarray(V, dtype=np.float64)
        if V.shape != (self.n, 3):
            raise ValueError(f"V must be ({self.n}, 3), got {V.shape}")
        out = np.zeros((self.n, 3)) if N is None else N
        if not len(self.touched):
            return out
        q = len(self._qrow)
        if per_query is not None:
            a = np.ascontiguousarray(per_query, dtype=np.float64)
            if a.shape != (q,):
                raise ValueError(f"per_query must have {q} values, got {a.shape}")
        elif amplitude is None:
            a = np.ones(q)
        else:
            a = np.empty(q)
            if len(amplitude) != len(self._bounds) - 1:
                raise ValueError(f"amplitude has {len(amplitude)} entries for "
                                 f"{len(self._bounds) - 1} wrinkles")
            for i, ai in enumerate(amplitude):
                a[self._bounds[i]:self._bounds[i + 1]] = ai
        if base is None:
            nb, use = np.zeros((1, 3)), False
        else:
            nb, use = np.ascontiguousarray(base, dtype=np.float64), True
            if nb.shape != (self.n, 3):
                raise ValueError(f"base must be ({self.n}, 3), got {nb.shape}")
        bo = np.zeros((1, 3)) if base_out is None else base_out
        ao = np.zeros(1) if amplitude_out is None else amplitude_out
        kernel = _fold_kernel_par if parallel else fold_normals_kernel
        kernel(V, *self.kernel_arrays(), a, nb, use, out, base_out is not None,
               amplitude_out is not None, bo, ao)
        return out

    def slope_sizes(self) -> np.ndarray:
        """Each query's slope size |dS_i/duv| at rest, in ``per_query`` order.

        The weights of the amplitude that :meth:`apply` writes to ``amplitude_out``
        (each vertex's M weighted by them, over their sum), for a caller that
        needs the amplitude alone (a renderer tilting the normals per fragment).

        Returns
        -------
        (q,) float64 ndarray
            ``sqrt(dS/du^2 + dS/dv^2)`` per (wrinkle, touched vertex).
        """
        return np.sqrt(self._qdu * self._qdu + self._qdv * self._qdv)

    def kernel_arrays(self) -> tuple:
        """The fixed arrays :func:`fold_normals_kernel` takes after ``V``.

        For a caller that runs the kernel inside its own compiled loop (the
        per-frame update shares it with another thread's work); :meth:`apply`
        is the same call with its checks.

        Returns
        -------
        tuple of 13 ndarrays
            ``touched, ptr, idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg, den``
            (the touched vertices in block order, their one-rings' J_u, J_v
            weights, and their queries' slopes).
        """
        return (self._k_touched, self._k_ptr, self._k_idx, self._k_cu, self._k_cv,
                self._k_sign, self._k_qptr, self._k_qrow, self._k_qorder, self._k_qdu,
                self._k_qdv, self._k_qg, self._k_den)


#: touched vertices per block of :func:`fold_normals_kernel` (its scratch then stays in L1)
_FOLD_BLOCK = 128


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def fold_normals_kernel(V, touched, ptr, idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg,
                        den, a, base, use_base, out, want_n, want_a, n_out,
                        a_out):  # pragma: no cover (compiled)
    """:meth:`FoldNormals.apply`'s compiled loop, over the touched vertices in blocks.

    Parameters
    ----------
    V : (n, 3) float64 ndarray
        The undisplaced vertices.
    touched, ptr, idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg, den : ndarray
        :meth:`FoldNormals.kernel_arrays`.
    a : (q,) float64 ndarray
        Each query's amplitude (``per_query`` of :meth:`FoldNormals.apply`).
    base : (n, 3) or (1, 3) float64 ndarray
        The normals to tilt where ``use_base``; else ignored.
    use_base : bool
        Tilt ``base`` rather than ``J_u x J_v``.
    out : (n, 3) float64 ndarray
        Receives the tilted unit normals at the touched rows.
    want_n, want_a : bool
        Write ``n_out`` (the undisplaced normals) and ``a_out`` (the amplitudes).
    n_out : (n, 3) or (1, 3) float64 ndarray
    a_out : (n,) or (1,) float64 ndarray

    Returns
    -------
    None
        The results are written into ``out``, ``n_out`` and ``a_out``.
    """
    S = np.empty((12, _FOLD_BLOCK))
    O = np.empty((7, _FOLD_BLOCK))
    k = touched.shape[0]
    for b in range((k + _FOLD_BLOCK - 1) // _FOLD_BLOCK):
        _fold_block(b * _FOLD_BLOCK, min(_FOLD_BLOCK, k - b * _FOLD_BLOCK), V, touched, ptr,
                    idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg, den, a, base,
                    use_base, out, want_n, want_a, n_out, a_out, S, O)


@njit(cache=True, error_model="numpy", parallel=True, fastmath={"contract"})
def _fold_kernel_par(V, touched, ptr, idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg, den,
                     a, base, use_base, out, want_n, want_a, n_out,
                     a_out):  # pragma: no cover (compiled)
    """:func:`fold_normals_kernel` with the blocks in parallel (each writes only its own
    vertices' rows: the same bits for any thread count)."""
    k = touched.shape[0]
    for b in prange((k + _FOLD_BLOCK - 1) // _FOLD_BLOCK):
        S = np.empty((12, _FOLD_BLOCK))
        O = np.empty((7, _FOLD_BLOCK))
        _fold_block(b * _FOLD_BLOCK, min(_FOLD_BLOCK, k - b * _FOLD_BLOCK), V, touched, ptr,
                    idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg, den, a, base,
                    use_base, out, want_n, want_a, n_out, a_out, S, O)


@njit(cache=True, error_model="numpy", inline="always")
def _fold_block(r0, nb, V, touched, ptr, idx, cu, cv, sign, qptr, qrow, qorder, qdu, qdv, qg,
                den, a, base, use_base, out, want_n, want_a, n_out, a_out, S,
                O):  # pragma: no cover (compiled)
    """:meth:`FoldNormals.apply` at the touched vertices r0 to r0 + nb - 1.

    Three passes: the sums per vertex into the columns of S (J_u, J_v from the
    one-ring, the undisplaced normal before its normalisation: J_u x J_v or
    ``base``, dD/du, dD/dv and the slope-weighted amplitude's numerator from the
    vertex's queries, in increasing query order), then the arithmetic ``N =
    normalize(n - J (J^T J)^-1 dD/duv)`` over the whole block with no branch (a
    select for each test: vector instructions; a multiplication by the reciprocal
    of each length and determinant) into the columns of O, then the scatter to the
    touched rows. Within 1e-12 of one loop per vertex (``benchmarks/bench_frame.py``
    checks it against the kernel of commit 0403375).
    qdu, qdv, qg (each slope's size) are grouped per vertex (the block's from
    qptr[r0]; query p's vertex is column qrow[p] of its block), qorder maps them to
    ``a``'s entries; den is the sum of qg per vertex. Indices are made unsigned (no negative-index wrap-around: the
    block's loads stay contiguous vector ones).
    """
    for c in range(nb):
        r = np.uint64(r0 + c)
        jux = juy = juz = jvx = jvy = jvz = 0.0
        for p in range(ptr[r], ptr[r + np.uint64(1)]):
            j = idx[p]
            x, y, z = V[j, 0], V[j, 1], V[j, 2]
            jux += cu[p] * x
            juy += cu[p] * y
            juz += cu[p] * z
            jvx += cv[p] * x
            jvy += cv[p] * y
            jvz += cv[p] * z
        S[0, c] = jux
        S[1, c] = juy
        S[2, c] = juz
        S[3, c] = jvx
        S[4, c] = jvy
        S[5, c] = jvz
        if use_base:
            v = touched[r]
            S[6, c] = base[v, 0]
            S[7, c] = base[v, 1]
            S[8, c] = base[v, 2]
        else:
            S[6, c] = (juy * jvz - juz * jvy) * sign[r]
            S[7, c] = (juz * jvx - jux * jvz) * sign[r]
            S[8, c] = (jux * jvy - juy * jvx) * sign[r]
        S[9, c] = 0.0
        S[10, c] = 0.0
        S[11, c] = 0.0
    for p in range(qptr[r0], qptr[r0 + nb]):
        c = qrow[p]
        aq = a[qorder[p]]
        S[9, c] += aq * qdu[p]
        S[10, c] += aq * qdv[p]
        S[11, c] += aq * qg[p]
    for c in range(nb):
        jux = S[0, c]
        juy = S[1, c]
        juz = S[2, c]
        jvx = S[3, c]
        jvy = S[4, c]
        jvz = S[5, c]
        nx = S[6, c]
        ny = S[7, c]
        nz = S[8, c]
        gu = S[9, c]
        gv = S[10, c]
        # (one division per length, per determinant: times the reciprocal)
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        inv = 1.0 / (ln if ln > 0.0 else 1.0)
        nx = nx * inv
        ny = ny * inv
        nz = nz * inv
        g00 = jux * jux + juy * juy + juz * juz
        g01 = jux * jvx + juy * jvy + juz * jvz
        g11 = jvx * jvx + jvy * jvy + jvz * jvz
        det = g00 * g11 - g01 * g01
        inv = 1.0 / (1.0 if abs(det) < 1e-300 else det)
        c0 = (g11 * gu - g01 * gv) * inv
        c1 = (g00 * gv - g01 * gu) * inv
        mx = nx - c0 * jux - c1 * jvx
        my = ny - c0 * juy - c1 * jvy
        mz = nz - c0 * juz - c1 * jvz
        ln = np.sqrt(mx * mx + my * my + mz * mz)
        inv = 1.0 / (ln if ln > 0.0 else 1.0)
        O[0, c] = mx * inv
        O[1, c] = my * inv
        O[2, c] = mz * inv
        O[3, c] = nx
        O[4, c] = ny
        O[5, c] = nz
        d = den[np.uint64(r0 + c)]
        O[6, c] = S[11, c] / (d if d > 0.0 else 1.0) if d > 0.0 else 0.0
    for c in range(nb):
        v = touched[np.uint64(r0 + c)]
        out[v, 0] = O[0, c]
        out[v, 1] = O[1, c]
        out[v, 2] = O[2, c]
        if want_n:
            n_out[v, 0] = O[3, c]
            n_out[v, 1] = O[4, c]
            n_out[v, 2] = O[5, c]
        if want_a:
            a_out[v] = O[6, c]


@njit(cache=True)
def _row_sums(x, row, k):  # pragma: no cover (compiled)
    """out[r] = the sum of x[q] over the q with row[q] = r, in increasing q, from 0."""
    out = np.zeros(k)
    for q in range(x.shape[0]):
        out[row[q]] += x[q]
    return out


def _island_gradient(D: np.ndarray, mapped: np.ndarray, axis: int, wrap: bool) -> np.ndarray:
    """np.gradient of ``D`` along ``axis`` within the mapped texels: central where both
    neighbours map, one-sided where one does, 0 where none (no difference across the
    edge of a UV island, where the texel beyond belongs to no triangle or another)."""
    def shifted(a, k):
        if wrap:
            return np.roll(a, -k, axis=axis)
        out = np.zeros_like(a)
        n = a.shape[axis]
        src = [slice(None)] * a.ndim
        dst = [slice(None)] * a.ndim
        src[axis] = slice(max(k, 0), n + min(k, 0))
        dst[axis] = slice(max(-k, 0), n - max(k, 0))
        out[tuple(dst)] = a[tuple(src)]
        return out
    nxt, prv = shifted(D, 1), shifted(D, -1)
    mn, mp = shifted(mapped, 1) & mapped, shifted(mapped, -1) & mapped
    return np.where(mn & mp, 0.5 * (nxt - prv),
                    np.where(mn, nxt - D, np.where(mp, D - prv, 0.0)))


def fold_map(wrinkles: "WrinkleSet", size: int | None = None,
             texels_per_width: float = 5.0, max_size: int = 2048) -> tuple[np.ndarray, int]:
    """The large wrinkles' displacement gradient baked into texture space, at unit amplitude.

    A renderer tilts the undisplaced normal by it per fragment (``n - a (g_u grad u +
    g_v grad v)``, a the wrinkles' amplitude at the vertex), so the shading follows
    the folds' analytic slopes between the vertices too, not only at them.

    Parameters
    ----------
    wrinkles : WrinkleSet
        The wrinkles over their mesh.
    size : int, optional
        Side of the map in texels; default: enough for ``texels_per_width`` texels
        across the narrowest wrinkle, a power of two from 256 to ``max_size``.
    texels_per_width : float
        See ``size``.
    max_size : int
        See ``size``.

    Returns
    -------
    grad : (S, S, 2) float32 ndarray, read-only
        dD/du, dD/dv in mm per texture unit; row 0 at v = 1 (as the height maps).
        Kept on the WrinkleSet until it is edited (:meth:`WrinkleSet.update`).
    size : int
        S.
    """
    from scipy.spatial import cKDTree
    ws = wrinkles
    key = (getattr(ws, "version", None), size, float(texels_per_width), int(max_size))
    cached = getattr(ws, "_fold_map", None)
    if cached is not None and cached[0] == key:
        return cached[1], cached[2]
    fields = [(w, f) for w, f in zip(ws.wrinkles, ws.fields) if len(f.ids)]
    if size is None:
        need = 256
        for w, f in fields:
            g = ws.G[f.ids]
            mm_per_uv = np.sqrt(np.maximum(0.5 * (g[:, 0, 0] + g[:, 1, 1]), 1e-300)).mean()
            need = max(need, texels_per_width * mm_per_uv / float(w.width))
        size = int(min(max_size, 2 ** int(np.ceil(np.log2(need)))))
    S = int(size)
    D = np.zeros((S, S))
    # the triangle under each texel: a wrinkle is baked only on the triangles it
    # touches, not on every texel of its box (another UV island may lie in it)
    tri = triangle_index_image(ws.texture_space, ws.F, S)
    for w, f in fields:
        uv = ws.UV[f.ids]
        if ws.wrap_u and np.ptp(uv[:, 0]) > 0.5:
            continue      # across the seam: left to the vertex normals
        lo = np.clip(np.floor(uv.min(0) * S).astype(int) - 2, 0, S - 1)
        hi = np.clip(np.ceil(uv.max(0) * S).astype(int) + 2, 0, S - 1)
        iu = np.arange(lo[0], hi[0] + 1)
        iv = np.arange(lo[1], hi[1] + 1)
        rows = S - 1 - iv          # v = (row + 0.5) / S counted from v = 0; row 0 is v = 1
        box = tri[rows[:, None], iu[None, :]].ravel()
        touched = np.zeros(ws.n, bool)
        touched[f.ids] = True
        own = np.zeros(len(box), bool)
        inside = box >= 0
        own[inside] = touched[ws.F[box[inside]]].any(axis=1)
        if not own.any():
            continue
        U, Vv = np.meshgrid((iu + 0.5) / S, (iv + 0.5) / S)
        P = np.c_[U.ravel(), Vv.ravel()][own]
        near = cKDTree(uv).query(P)[1]
        fs = wrinkle_field(TextureSpace(P, ws.wrap_u), ws.G[f.ids][near], w, ws.options.band,
                           options=ws._shape_options)
        img = np.zeros(len(box))
        img[np.flatnonzero(own)[fs.ids]] = fs.profile
        D[rows[:, None], iu[None, :]] += img.reshape(len(iv), len(iu))
    du = _island_gradient(D, tri >= 0, 1, ws.wrap_u) * S
    dv = -_island_gradient(D, tri >= 0, 0, False) * S
    grad = np.ascontiguousarray(np.stack([du, dv], axis=-1), dtype=np.float32)
    grad.flags.writeable = False          # shared through the cache
    if hasattr(ws, "version"):
        ws._fold_map = (key, grad, S)
    return grad, S
