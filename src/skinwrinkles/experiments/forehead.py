"""The forehead experiment of the paper's Figures 11 and 12, on the ICT-FaceKit scans.

The paper digitized a forehead without wrinkles (Figure 11) and with them
(Figure 12a), placed large-scale wrinkles on the first, animated it "to shrink
the skin surface", and measured the distance from each vertex of one mesh to
the nearest triangle of the other: 0.5 mm on average, for wrinkles about 5 mm
deep. Here the unwrinkled scan is ICT-FaceKit's neutral face and the wrinkled
one its brow raise (``browInnerUp_L/R + browOuterUp_L/R``, AU1 + AU2), both
from the bundled extract (:func:`skinwrinkles.mesh.ict.load_ict`).

The steps:

1. **Split the brow-raise motion** D = target - neutral (n, 3) into a smooth
   part Ds and ripples, by a low-pass filter on the neutral mesh
   (:func:`low_pass`): implicit Laplacian (heat) smoothing
   ``(M + t L) Ds = M D`` with the cotangent Laplacian L, the Voronoi mass
   matrix M and ``t = (cutoff / 2 pi)^2``. A sinusoidal ripple of wavelength
   lambda is multiplied by ``1 / (1 + (cutoff / lambda)^2)``: halved at the
   cut-off, 90 % removed at a third of it, 90 % kept at three times it.
2. **Ripple depth of the target**: the ripple field r = (D - Ds) . N along the
   normals N of the smoothly animated face (:func:`ripple_field`), measured
   over the forehead (above the brows, off the boundary) as peak-to-trough,
   95th minus 5th percentile (:func:`ripple_depth`).
3. **Animate** the neutral forehead by Ds (the smooth part of the motion).
4. **Large-scale wrinkles** (:mod:`skinwrinkles.wrinkles.large_scale`, Equation 2)
   over the animated forehead, in a planar texture space (u right, v up,
   :func:`forehead_uv`), their amplitude modulated by the shrinkage
   perpendicular to each wrinkle (Equations 4 and 5, r per wrinkle), the mesh
   refined inside their bands (:func:`generate`).
5. **Compare** with the target (:func:`skinwrinkles.experiments.compare.compare`), with
   wrinkles and without them.

Wrinkles come from a scene (placed by hand, ``scenes/forehead.toml``) or are
fitted to the target (:func:`fit_wrinkles`): the paper names inferring
wrinkles as its open problem. The fit seeds N roughly horizontal furrows at
the troughs of the ripple field along vertical lines (:func:`seed_wrinkles`)
and optimises each furrow's end points, the heights of its four control
points (a bend), its depth d and width w with
:func:`scipy.optimize.least_squares` on the area-weighted per-vertex signed
normal distance ``r - h`` between target and generated forehead (smooth and
cheap); the compare distance is reported at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from skinwrinkles.core.params import document_fields, param

__all__ = ["ForeheadOptions", "low_pass", "ripple_field", "ripple_depth", "forehead_mask",
           "forehead_uv", "Forehead", "load_forehead", "generate", "seed_wrinkles",
           "fit_wrinkles", "measure", "run_experiment", "PAPER_MEAN_MM", "PAPER_DEPTH_MM"]

PAPER_MEAN_MM = 0.5
"""The paper's mean distance between generated and digitized forehead, mm."""
PAPER_DEPTH_MM = 5.0
"""The depth of the paper's forehead wrinkles, mm ("about 5 mm")."""


@document_fields
@dataclass
class ForeheadOptions:
    """Options of the forehead experiment (``skinwrinkles forehead``)."""

    cutoff: float = param(30.0, lo=2.0, hi=500.0,
                          doc="low-pass cut-off wavelength, mm: ripples of this wavelength "
                              "are halved, shorter ones removed, longer ones kept")
    y_min: float = param(66.0, lo=-1000.0, hi=1000.0,
                         doc="the measured forehead: vertices above this height, mm "
                             "(the brows' top is at 63 mm in ICT-FaceKit)")
    counts: list[int] = param([2, 3, 4, 5], lo=1, hi=8,
                              doc="numbers of wrinkles N to fit")
    max_nfev: int = param(60, lo=1, hi=10000,
                          doc="most residual evaluations of one fit")
    refine: bool = param(True, doc="refine the generated mesh inside the wrinkle bands")


# ----------------------------------------------------------------------------- filtering

def _laplacian(V: np.ndarray, F: np.ndarray):
    import igl
    L = -igl.cotmatrix(V, F)
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI)
    return L, M


def low_pass(V: np.ndarray, F: np.ndarray, D: np.ndarray, cutoff: float) -> np.ndarray:
    """The smooth part of a displacement field: implicit Laplacian (heat) smoothing.

    Solves ``(M + t L) Ds = M D`` on the mesh (V, F), L the cotangent
    Laplacian (positive semi-definite), M the Voronoi mass matrix, with
    ``t = (cutoff / 2 pi)^2`` mm^2, so that a ripple of wavelength lambda is
    scaled by ``1 / (1 + (cutoff / lambda)^2)``. Constant and linear fields
    are kept exactly (L annihilates them in the interior and the boundary is
    free).

    Parameters
    ----------
    V : (n, 3) ndarray, mm
    F : (m, 3) ndarray
    D : (n, k) ndarray
        The field to smooth (a displacement: k = 3).
    cutoff : float
        Cut-off wavelength, mm (> 0).

    Returns
    -------
    Ds : (n, k) ndarray
    """
    import scipy.sparse.linalg as spla
    if not cutoff > 0:
        raise ValueError("cutoff must be positive")
    L, M = _laplacian(np.asarray(V, float), np.asarray(F, np.int64))
    t = (float(cutoff) / (2.0 * np.pi)) ** 2
    solve = spla.factorized((M + t * L).tocsc())
    D = np.asarray(D, dtype=np.float64)
    rhs = M @ D.reshape(len(V), -1)
    out = np.stack([solve(rhs[:, j]) for j in range(rhs.shape[1])], axis=1)
    return out.reshape(D.shape)


def ripple_field(V: np.ndarray, F: np.ndarray, D: np.ndarray, Ds: np.ndarray) -> np.ndarray:
    """The ripples of a motion along the normal: ``(D - Ds) . N``.

    N are the unit vertex normals of the smoothly moved mesh ``V + Ds``;
    negative values are furrows (into the skin).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Neutral vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    D : (n, 3) float ndarray
        The motion (target minus neutral), mm.
    Ds : (n, 3) float ndarray
        Its smooth (low-passed) part, mm.

    Returns
    -------
    (n,) float ndarray
        Ripple height per vertex, mm.
    """
    from skinwrinkles.mesh.geometry import vertex_normals
    N = vertex_normals(np.asarray(V) + Ds, F)
    return np.einsum("ij,ij->i", np.asarray(D) - Ds, N)


def ripple_depth(r: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """How deep the ripples ``r`` are over ``mask``.

    Parameters
    ----------
    r : (n,) float ndarray
        Ripple field, mm (:func:`ripple_field`).
    mask : (n,) bool ndarray, optional
        The vertices measured (default all).

    Returns
    -------
    dict of str to float
        mm: ``p95_p5`` (95th minus 5th percentile: peak to trough, robust),
        ``max_min`` (the full range), ``rms`` (about the mean) and ``trough``
        (5th percentile below the median: how deep the furrows go).
    """
    r = np.asarray(r, dtype=np.float64)
    x = r if mask is None else r[mask]
    p5, p50, p95 = np.percentile(x, [5, 50, 95])
    return {"p95_p5": float(p95 - p5), "max_min": float(x.max() - x.min()),
            "rms": float(np.sqrt(np.mean((x - x.mean()) ** 2))), "trough": float(p50 - p5)}


def forehead_mask(V: np.ndarray, F: np.ndarray, y_min: float) -> np.ndarray:
    """Vertices of the forehead proper: above ``y_min``, not on or next to the boundary.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertices, mm (y up).
    F : (m, 3) int ndarray
        Triangles.
    y_min : float
        Lowest height measured, mm.

    Returns
    -------
    (n,) bool ndarray
        True on the measured forehead.
    """
    F = np.asarray(F, dtype=np.int64)
    bnd = np.zeros(len(V), bool)
    bnd[_boundary_vertices(F)] = True
    # and one ring around the boundary: the filter and the mesh's edge disturb it
    near = bnd.copy()
    near[F[bnd[F].any(axis=1)].ravel()] = True
    return (np.asarray(V)[:, 1] >= y_min) & ~near


def _boundary_vertices(F: np.ndarray) -> np.ndarray:
    """Vertices on an edge that only one triangle has."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return np.unique(u[c == 1].ravel())


def forehead_uv(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The forehead's texture space: planar projection along +z, v up (y), u right (x).

    No distortion minimisation, so that a horizontal line on the face is a
    horizontal line in texture space and v is linear in height.

    Parameters
    ----------
    V : (n, 3) float ndarray
        Vertices, mm.
    F : (m, 3) int ndarray
        Triangles.

    Returns
    -------
    (n, 2) float ndarray
        Texture coordinates in [0, 1]^2.
    """
    from skinwrinkles.texture.space import texture_map
    return texture_map(V, F, "planar", axis=[0.0, 0.0, 1.0], up=[0.0, 1.0, 0.0],
                       minimize="none")


# ----------------------------------------------------------------------------- data

@dataclass
class Forehead:
    """The experiment's data: neutral forehead, target, smooth motion and ripples.

    The target (n, 3) is ``V + D``.

    Attributes
    ----------
    V : (n, 3) ndarray
        Neutral vertices, mm.
    F : (m, 3) int ndarray
        Triangles.
    UV : (n, 2) ndarray
        Planar texture space (:func:`forehead_uv`).
    D : (n, 3) ndarray
        The brow-raise motion, mm.
    Ds : (n, 3) ndarray
        Its smooth part, mm.
    r : (n,) ndarray
        The ripple field, mm (:func:`ripple_field`).
    mask : (n,) bool ndarray
        The measured forehead (:func:`forehead_mask`).
    G : (n, 2, 2) ndarray
        The metric of texture space on the neutral mesh, mm^2 per texture unit^2.
    cutoff : float
        Low-pass cut-off wavelength, mm.
    y_min : float
        Lowest measured height, mm.
    """

    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray
    D: np.ndarray
    Ds: np.ndarray
    r: np.ndarray
    mask: np.ndarray
    G: np.ndarray
    cutoff: float
    y_min: float

    @property
    def target(self) -> np.ndarray:
        return self.V + self.D

    @property
    def smooth(self) -> np.ndarray:
        """The neutral forehead animated by the smooth part of the motion."""
        return self.V + self.Ds


def load_forehead(options: ForeheadOptions | None = None) -> Forehead:
    """The bundled ICT forehead, its brow raise, the filtered motion and the ripples.

    Parameters
    ----------
    options : ForeheadOptions, optional
        Cut-off and measured region (default: the defaults).

    Returns
    -------
    Forehead
        The experiment's data.
    """
    from skinwrinkles.mesh.ict import brow_raise, load_ict
    from skinwrinkles.wrinkles.large_scale import vertex_metric
    o = ForeheadOptions() if options is None else options
    V, F, shapes, _ = load_ict("forehead")
    D = brow_raise(shapes)
    Ds = low_pass(V, F, D, o.cutoff)
    UV = forehead_uv(V, F)
    return Forehead(V=V, F=F, UV=UV, D=D, Ds=Ds, r=ripple_field(V, F, D, Ds),
                    mask=forehead_mask(V, F, o.y_min), G=vertex_metric(V, F, UV),
                    cutoff=o.cutoff, y_min=o.y_min)


# ----------------------------------------------------------------------------- generation

def _amplitudes(ws, UV: np.ndarray, F: np.ndarray, rest: np.ndarray, moved: np.ndarray) -> list:
    """M(s) per wrinkle at its touched vertices, s the shrinkage across the wrinkle."""
    from skinwrinkles.dynamics.modulation import modulation
    from skinwrinkles.dynamics.shrinkage import ShrinkageOperator
    out = []
    for wr, f in zip(ws.wrinkles, ws.fields):
        if wr.r >= 1.0 or len(f.ids) == 0:
            out.append(1.0)  # M = 1 for every s when r = 1
            continue
        s = ShrinkageOperator(UV, F, f.tangent, vertices=f.ids)(moved, rest)
        out.append(modulation(s, wr.r))
    return out


def generate(fh: Forehead, wrinkles: list, large=None, refine: bool = True
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The smoothly animated forehead with large-scale wrinkles on it.

    Parameters
    ----------
    fh : Forehead
    wrinkles : list of large_wrinkles.Wrinkle
        Placed in :func:`forehead_uv`'s texture space.
    large : large_wrinkles.LargeOptions, optional
        Band and refinement options (the scene's ``[large]``).
    refine : bool
        Refine the mesh inside the bands first (also needs ``large.refine``).

    Returns
    -------
    Vg : (n2, 3) ndarray
        The generated forehead, mm; its first n rows are the original vertices.
    Fg : (m2, 3) ndarray
    rest : (n2, 3) ndarray
        The refined neutral mesh (for masks by height).
    info : dict
        ``vertices``, ``triangles``, ``mean_shrinkage`` (per wrinkle, over its
        touched vertices), ``seconds``.
    """
    from skinwrinkles.mesh.geometry import vertex_normals
    from skinwrinkles.wrinkles.large_scale import LargeOptions, WrinkleSet
    from skinwrinkles.wrinkles.refinement import refine_mesh
    t0 = time.perf_counter()
    large = LargeOptions() if large is None else large
    V, F, UV, Ds = fh.V, fh.F, fh.UV, fh.Ds
    G = fh.G
    if refine and large.refine and wrinkles:
        V, F, UV, attrs = refine_mesh(V, F, UV, wrinkles, large, attributes={"Ds": Ds})
        Ds = attrs["Ds"]
        G = None
    moved = V + Ds
    if not wrinkles:
        return moved, F, V, {"vertices": len(V), "triangles": len(F), "mean_shrinkage": [],
                             "seconds": time.perf_counter() - t0}
    ws = WrinkleSet(V, F, UV, wrinkles, large, metric=G)
    amp = _amplitudes(ws, UV, F, V, moved)
    N = vertex_normals(moved, F)
    Vg = ws.displace(moved, N, amp)
    from skinwrinkles.dynamics.shrinkage import ShrinkageOperator
    shr = []
    for f in ws.fields:
        if len(f.ids):
            shr.append(float(np.mean(ShrinkageOperator(UV, F, f.tangent, vertices=f.ids)(moved, V))))
        else:
            shr.append(0.0)
    return Vg, F, V, {"vertices": len(V), "triangles": len(F), "mean_shrinkage": shr,
                      "seconds": time.perf_counter() - t0}


def measure(fh: Forehead, Vg: np.ndarray, Fg: np.ndarray, rest: np.ndarray) -> dict:
    """Compare distances between a generated forehead and the target.

    Parameters
    ----------
    fh : Forehead
        The experiment's data (its target ``V + D``).
    Vg : (k, 3) float ndarray
        The generated mesh, mm.
    Fg : (l, 3) int ndarray
        Its triangles.
    rest : (k, 3) float ndarray
        The generated mesh before displacement, mm (picks its measured forehead).

    Returns
    -------
    dict
        ``forehead``: distance statistics (mm) of the vertices of the measured
        forehead (above ``y_min`` and off the boundary) of each mesh to the
        other's surface, pooled both ways (``both``, the paper's measure),
        ``a_to_b`` (generated -> target) and ``b_to_a``. ``whole``: every vertex
        of the extract. ``_d_generated`` / ``_d_target``: the per-vertex distances.
    """
    from skinwrinkles.experiments.compare import distance_stats, vertex_to_surface
    T = fh.target
    mg = forehead_mask(rest, Fg, fh.y_min)
    d_gt = vertex_to_surface(Vg, T, fh.F)
    d_tg = vertex_to_surface(T, Vg, Fg)
    return {"forehead": {"both": distance_stats(np.concatenate([d_gt[mg], d_tg[fh.mask]])),
                         "a_to_b": distance_stats(d_gt[mg]), "b_to_a": distance_stats(d_tg[fh.mask])},
            "whole": {"both": distance_stats(np.concatenate([d_gt, d_tg]))},
            "_d_generated": d_gt, "_d_target": d_tg}


# ----------------------------------------------------------------------------- fitting

def _profile(fh: Forehead, u_lo: float, u_hi: float, nv: int = 200):
    """Ripples r along vertical lines: (v grid (nv,), columns (k,), values (k, nv))."""
    from scipy.interpolate import LinearNDInterpolator
    m = fh.mask
    interp = LinearNDInterpolator(fh.UV[m], fh.r[m])
    vs = np.linspace(fh.UV[m, 1].min(), fh.UV[m, 1].max(), nv)
    us = np.linspace(u_lo, u_hi, 9)
    vals = interp(np.repeat(us, nv), np.tile(vs, len(us))).reshape(len(us), nv)
    return vs, us, vals


def seed_wrinkles(fh: Forehead, n: int, span: float = 0.7) -> list:
    """N roughly horizontal wrinkles at the troughs of the ripple field.

    The ripples are sampled along nine vertical lines across the middle
    ``span`` of the forehead; the deepest local minima of their mean (at
    least 4 mm apart) give each wrinkle's height, the nearest minimum on each
    line within 4 mm its bend (the four control heights by least squares),
    the trough's depth its d and a quarter of the distance to the next
    trough its w.

    Parameters
    ----------
    fh : Forehead
        The experiment's data.
    n : int
        Number of wrinkles.
    span : float
        Fraction of the forehead's width (in u) the wrinkles cover, in (0, 1].

    Returns
    -------
    list of Wrinkle
        At most ``n`` (fewer when the ripples have fewer troughs).
    """
    from scipy.signal import find_peaks

    from skinwrinkles.wrinkles.large_scale import Wrinkle
    m = fh.mask
    u_c = 0.5 * (fh.UV[m, 0].min() + fh.UV[m, 0].max())
    half = 0.5 * span * (fh.UV[m, 0].max() - fh.UV[m, 0].min())
    u_lo, u_hi = u_c - half, u_c + half
    vs, us, vals = _profile(fh, u_lo, u_hi)
    mm_per_v = float(np.sqrt(np.median(fh.G[m, 1, 1])))
    mean = np.nanmean(vals, axis=0)
    mean = np.where(np.isfinite(mean), mean, 0.0)
    dv = vs[1] - vs[0]
    sep = max(1, int(round(4.0 / (mm_per_v * dv))))
    peaks, _ = find_peaks(-mean, distance=sep)
    peaks = peaks[np.argsort(mean[peaks])][:n]        # deepest first
    if len(peaks) < n:  # too few troughs: spread the rest evenly
        extra = np.linspace(0, len(vs) - 1, n - len(peaks) + 2)[1:-1].astype(int)
        peaks = np.concatenate([peaks, extra])
    peaks = np.sort(peaks)
    out = []
    tt = (us - u_lo) / (u_hi - u_lo)
    B = np.stack([(1 - tt) ** 3, 3 * (1 - tt) ** 2 * tt, 3 * (1 - tt) * tt ** 2, tt ** 3], 1)
    win = max(1, int(round(4.0 / (mm_per_v * dv))))
    for k, p in enumerate(peaks):
        col_v = np.full(len(us), vs[p])
        for j in range(len(us)):
            lo, hi = max(0, p - win), min(len(vs), p + win + 1)
            seg = vals[j, lo:hi]
            if np.isfinite(seg).any():
                col_v[j] = vs[lo + int(np.nanargmin(seg))]
        heights = np.linalg.lstsq(B, col_v, rcond=None)[0]
        heights = np.clip(0.7 * heights + 0.3 * vs[p], 0.0, 1.0)   # lean toward straight
        gaps = np.abs(np.diff(vs[peaks])) * mm_per_v if len(peaks) > 1 else np.array([16.0])
        gap = float(np.min(gaps)) if len(gaps) else 16.0
        us4 = np.linspace(u_lo, u_hi, 4)
        out.append(Wrinkle(name=f"fit{k + 1}", control=[[float(a), float(b)] for a, b in
                                                        zip(us4, heights)],
                           depth=float(np.clip(-mean[p], 0.05, 5.0)),
                           width=float(np.clip(gap / 4.0, 1.0, 8.0)), r=1.0))
    return out


def _pack(wrinkles: list) -> np.ndarray:
    x = []
    for w in wrinkles:
        C = np.asarray(w.control, float)
        x += [C[0, 0], C[3, 0], *C[:, 1], np.log(w.depth), np.log(w.width)]
    return np.asarray(x)


def _unpack(x: np.ndarray, template: list) -> list:
    out = []
    for k, w in enumerate(template):
        u0, u1, v0, v1, v2, v3, ld, lw = x[8 * k:8 * k + 8]
        us = np.linspace(u0, u1, 4)
        out.append(replace(w, control=[[float(a), float(b)] for a, b in zip(us, (v0, v1, v2, v3))],
                           depth=float(np.exp(ld)), width=float(np.exp(lw))))
    return out


def fit_wrinkles(fh: Forehead, n: int, large=None, max_nfev: int = 40,
                 seed: list | None = None) -> tuple[list, dict]:
    """Fit N wrinkles' curves, d and w to the target's ripples by least squares.

    Each wrinkle is a cubic Bezier with control points at equal u steps
    between its two end points u0 < u1 and free heights v0..v3 (a bend);
    d in [0.01, 10] mm and w in [1, 15] mm (fitted as logarithms).
    Residual: ``sqrt(area_i) (r_i - h_i)`` over the measured forehead, r the
    target's ripples along the normal and h the wrinkles' displacement (unit
    amplitude: r = 1, the depth in this animated state) on the unrefined mesh.

    Parameters
    ----------
    fh : Forehead
        The experiment's data.
    n : int
        Number of wrinkles.
    large : LargeOptions, optional
        Band options of the wrinkles (default: the defaults).
    max_nfev : int
        Most residual evaluations.
    seed : list of Wrinkle, optional
        Starting wrinkles (default :func:`seed_wrinkles`).

    Returns
    -------
    wrinkles : list of Wrinkle
        The fitted wrinkles.
    info : dict
        ``rms_before`` / ``rms_after`` (mm, area-weighted, of r - h over the
        forehead), ``nfev``, ``seconds``, ``seed`` (the seeded wrinkles).
    """
    from scipy.optimize import least_squares

    import igl

    from skinwrinkles.wrinkles.large_scale import LargeOptions, wrinkle_field
    large = replace(LargeOptions() if large is None else large, wrinkles=[])
    t0 = time.perf_counter()
    seed = seed_wrinkles(fh, n) if seed is None else seed
    m = fh.mask
    area = igl.massmatrix(fh.V, fh.F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    sw = np.sqrt(area[m] / area[m].sum())
    r = fh.r[m]

    band = large.band

    def one(xk, w):
        # the displacement of one wrinkle over the measured forehead, unit amplitude
        f = wrinkle_field(fh.UV, fh.G, _unpack(xk, [w])[0], band, options=large)
        h = np.zeros(len(fh.V))
        np.add.at(h, f.ids, f.profile)
        return h[m]

    def resid(x):
        h = sum(one(x[8 * k:8 * k + 8], w) for k, w in enumerate(seed))
        return sw * (r - h)

    step = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-2, 1e-2])

    def jac(x):
        # each wrinkle moves only its own displacement: 8 one-wrinkle evaluations per
        # wrinkle instead of 8 N evaluations of all N (forward differences)
        J = np.zeros((len(r), len(x)))
        for k, w in enumerate(seed):
            xk = x[8 * k:8 * k + 8]
            h0 = one(xk, w)
            for p in range(8):
                e = np.zeros(8)
                hp = step[p] if xk[p] + step[p] <= hi[8 * k + p] else -step[p]
                e[p] = hp
                J[:, 8 * k + p] = -sw * (one(xk + e, w) - h0) / hp
        return J

    x0 = _pack(seed)
    lo = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.log(0.01), np.log(1.0)], n)
    hi = np.tile([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, np.log(10.0), np.log(15.0)], n)
    x0 = np.clip(x0, lo + 1e-6, hi - 1e-6)
    res = least_squares(resid, x0, jac=jac, bounds=(lo, hi), x_scale="jac",
                        max_nfev=max_nfev)
    fitted = _unpack(res.x, seed)
    # put each wrinkle's end points in order (u0 < u1)
    for w in fitted:
        if w.control[0][0] > w.control[3][0]:
            w.control = w.control[::-1]
    info = {"rms_before": float(np.sqrt(np.sum(resid(x0) ** 2))),
            "rms_after": float(np.sqrt(np.sum(res.fun ** 2))),
            "rms_no_wrinkles": float(np.sqrt(np.sum((sw * r) ** 2))),
            "nfev": int(res.nfev), "seconds": time.perf_counter() - t0, "seed": seed}
    return fitted, info


# ----------------------------------------------------------------------------- the whole run

@dataclass
class ExperimentResult:
    """Everything :func:`run_experiment` measured (``summary`` is JSON-ready)."""

    forehead: Forehead
    summary: dict
    meshes: dict = field(default_factory=dict)      # name -> (V, F, per-vertex distance)
    hand: list = field(default_factory=list)        # the hand-placed wrinkles
    fits: dict = field(default_factory=dict)        # N -> the fitted wrinkles


def _wrinkle_table(ws: list) -> list[dict]:
    return [{"name": w.name, "control": w.control, "depth": w.depth, "width": w.width,
             "r": w.r} for w in ws]


def run_experiment(options: ForeheadOptions | None = None, hand: list | None = None,
                   large=None, quick: bool = False, progress=None) -> ExperimentResult:
    """Run the forehead experiment: ripple depth, then distances without, by hand, fitted.

    Parameters
    ----------
    options : ForeheadOptions, optional
        Cut-off, region, counts (default: the defaults).
    hand : list of Wrinkle, optional
        Wrinkles placed by hand (default: those of the bundled ``forehead`` scene).
    large : LargeOptions, optional
        Band and refinement (default: the scene's ``[large]``).
    quick : bool
        Fit only N = 3 with fewer evaluations.
    progress : callable(str), optional
        Called with a line per step.

    Returns
    -------
    ExperimentResult
        The ripple depth, the distances (mm) of each variant and the fitted wrinkles.
    """
    o = ForeheadOptions() if options is None else options
    say = progress or (lambda s: None)
    if hand is None or large is None:
        from skinwrinkles.scene import load_scene
        sc = load_scene("forehead")
        hand = sc.large.wrinkles if hand is None else hand
        large = sc.large if large is None else large
    t0 = time.perf_counter()
    fh = load_forehead(o)
    say(f"forehead: {len(fh.V)} vertices, {int(fh.mask.sum())} measured; cut-off {o.cutoff} mm")
    depth = ripple_depth(fh.r, fh.mask)
    motion = np.linalg.norm(fh.D, axis=1)
    summary: dict = {
        "paper": {"mean_distance_mm": PAPER_MEAN_MM, "wrinkle_depth_mm": PAPER_DEPTH_MM},
        "options": {"cutoff_mm": o.cutoff, "y_min_mm": o.y_min, "refine": o.refine},
        "mesh": {"vertices": len(fh.V), "triangles": len(fh.F), "measured": int(fh.mask.sum()),
                 "median_edge_mm": float(np.median(np.linalg.norm(
                     fh.V[fh.F[:, 0]] - fh.V[fh.F[:, 1]], axis=1)))},
        "target": {"ripple_depth_mm": depth,
                   "motion_max_mm": float(motion.max()),
                   "motion_forehead_max_mm": float(motion[fh.mask].max()),
                   "smooth_motion_max_mm": float(np.linalg.norm(fh.Ds, axis=1).max())},
    }
    meshes = {}

    def record(name, Vg, Fg, rest, extra=None):
        m = measure(fh, Vg, Fg, rest)
        meshes[name] = (Vg, Fg, m.pop("_d_generated"))
        m.pop("_d_target")
        if extra:
            m.update(extra)
        summary.setdefault("distances", {})[name] = m
        s = m["forehead"]["both"]
        say(f"{name}: mean {s['mean']:.3f} mm, rms {s['rms']:.3f}, p95 {s['p95']:.3f}, "
            f"max {s['max']:.3f}")
        return m

    record("neutral", fh.V, fh.F, fh.V)                       # not animated at all
    record("smooth", fh.smooth, fh.F, fh.V)                   # animated, no wrinkles

    def wrinkled(name, ws, extra):
        # on the scan's own vertices (the target's resolution), then refined in the bands
        Vg, Fg, rest, info = generate(fh, ws, large, refine=False)
        record(name, Vg, Fg, rest, {"wrinkles": _wrinkle_table(ws), "generation": info, **extra})
        if o.refine and large.refine:
            Vg, Fg, rest, info = generate(fh, ws, large, refine=True)
            record(f"{name}_refined", Vg, Fg, rest, {"generation": info})

    wrinkled("hand", hand, {})
    # the same curves at the paper's depth (the deepest 5 mm): what 5 mm wrinkles would do here
    k = PAPER_DEPTH_MM / max(w.depth for w in hand) if hand else 1.0
    deep = [replace(w, depth=w.depth * k, width=w.width) for w in hand]
    Vg, Fg, rest, info = generate(fh, deep, large, refine=False)
    record("hand_paper_depth", Vg, Fg, rest, {"wrinkles": _wrinkle_table(deep)})
    counts = [3] if quick else list(o.counts)
    nfev = min(o.max_nfev, 8) if quick else o.max_nfev
    fits = {}
    prev: list = []
    for n in sorted(counts):
        # warm start: the fit of fewer wrinkles plus new ones at the deepest troughs of
        # what it leaves (so a larger N starts where the smaller one ended)
        seed = None
        if prev and len(prev) < n:
            from skinwrinkles.wrinkles.large_scale import WrinkleSet
            h = WrinkleSet(fh.V, fh.F, fh.UV, prev, large, metric=fh.G).displacement()
            extra = seed_wrinkles(replace(fh, r=fh.r - h), n - len(prev))
            for k, w in enumerate(extra):
                w.name = f"fit{len(prev) + k + 1}"
            seed = [replace(w) for w in prev] + extra
        ws, finfo = fit_wrinkles(fh, n, large, max_nfev=nfev, seed=seed)
        prev = ws
        seed = finfo.pop("seed")
        say(f"fit of {n} wrinkles: rms of r - h {finfo['rms_no_wrinkles']:.4f} -> "
            f"{finfo['rms_after']:.4f} mm in {finfo['seconds']:.1f} s")
        wrinkled(f"fit{n}", ws, {"fit": finfo, "seed": _wrinkle_table(seed)})
        fits[n] = ws
    summary["seconds"] = time.perf_counter() - t0
    return ExperimentResult(forehead=fh, summary=summary, meshes=meshes, hand=list(hand),
                            fits=fits)
