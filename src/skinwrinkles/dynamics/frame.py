"""The per-frame update of an animated, wrinkled body part (Section 7).

Given the deformed (skinned, muscle-driven or blend-shaped) vertex positions of
one frame, :class:`FrameUpdater` computes everything that changes:

1. shrinkage (Equation 4) at every vertex for both fine-scale direction
   fields, and at every vertex a large-scale wrinkle touches, perpendicular to
   that wrinkle's curve tangent (one :class:`~skinwrinkles.shrinkage.ShrinkageOperator`
   for all of them);
2. modulation M(s) (Equation 5, reconstructed): r_fine (0.5 by default) for
   the fine fields, each wrinkle's own r for the large ones;
3. displacement of the large wrinkles along the deformed mesh's normals by
   M(s) S(l);
4. normals of the deformed, displaced mesh.

Everything that depends on texture space alone (which triangle each ray
enters, the edge weights, the sparse vertex-face and displacement matrices) is
precomputed, so a frame is a handful of vectorised numpy operations.
The fine wrinkles are bump-mapped, not displaced: the renderer takes
``s_fine`` (or ``m_fine``) per vertex, interpolates it per fragment and scales
each height field's depth by M (:func:`modulated_height` does the same on the
CPU for pictures).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from numba import njit

from skinwrinkles.core.concurrency import run_pair

from skinwrinkles.mesh.geometry import vertex_normals
from skinwrinkles.dynamics.modulation import R_FINE_DEFAULT, modulate_height, modulation
from skinwrinkles.dynamics.shrinkage import ShrinkageOperator
from skinwrinkles.texture.uv import as_texture_space
from skinwrinkles.wrinkles.large_scale import FoldNormals, WrinkleSet, fold_normals_kernel

__all__ = ["FrameUpdater", "FrameState", "vertex_normals", "NormalOperator",
           "HeightModulator"]


# ----------------------------------------------------------------------------- kernels
# (fastmath=_FMA: a * b + c fused into one instruction with one rounding, ~10 % fewer
# floating-point operations; results within ~1e-15 of the unfused ones; on two threads
# the same kernels run, so the same bits for any thread count)
_FMA = {"contract"}

# Compiled, serial loops for the per-frame work (a frame of ~33,000 triangles is
# shorter than an OpenMP region's start-up on a busy machine; two threads run two of
# them side by side, below). Each has a plain-numpy twin
# (ShrinkageOperator.__call__, modulation, NormalOperator) that the tests compare
# it with. The outputs are written into arrays the caller allocates; nothing is
# allocated per frame inside.

@njit(cache=True, inline="always")
def _m_of(s, rr, sf):  # pragma: no cover (compiled)
    """Equation 5 (reconstructed) of s / sf with r = rr, as :func:`modulation` computes it."""
    ss = min(s if sf == 1.0 else s / sf, 1.0)
    if ss >= 0.0:
        return rr + (1.0 - rr) * ss
    if rr >= 1.0:          # r exp(0) = 1 exactly
        return 1.0
    if rr > 0.0:
        return rr * np.exp((1.0 - rr) * ss / rr)
    return 0.0


@njit(cache=True, inline="always")
def _exp_neg(x):  # pragma: no cover (compiled)
    """exp(x) for x <= 0 in plain arithmetic (no call: a loop of it vectorises).

    exp(x / 1024) by its Taylor series to degree 17 (|x / 1024| < 0.7: the
    remainder is below 1e-18), squared ten times: relative error below 1e-12
    (``tests/test_frame_update.py`` checks it against numpy's); 0 below -708
    (and for -inf).
    """
    y = max(x, -708.0) * 0.0009765625
    p = 2.8114572543455206e-15
    p = p * y + 4.779477332387385e-14
    p = p * y + 7.647163731819816e-13
    p = p * y + 1.1470745597729725e-11
    p = p * y + 1.6059043836821613e-10
    p = p * y + 2.08767569878681e-09
    p = p * y + 2.505210838544172e-08
    p = p * y + 2.755731922398589e-07
    p = p * y + 2.7557319223985893e-06
    p = p * y + 2.48015873015873e-05
    p = p * y + 0.0001984126984126984
    p = p * y + 0.001388888888888889
    p = p * y + 0.008333333333333333
    p = p * y + 0.041666666666666664
    p = p * y + 0.16666666666666666
    p = p * y + 0.5
    p = p * y + 1.0
    p = p * y + 1.0
    for _ in range(10):
        p = p * p
    return p if x >= -708.0 else 0.0


@njit(cache=True, inline="always")
def _m_sel(s, rr, sf):  # pragma: no cover (compiled)
    """:func:`_m_of` without branches (both sides computed, one selected) and with
    :func:`_exp_neg`, so the per-wrinkle loops compile to vector instructions."""
    ss = min(s if sf == 1.0 else s / sf, 1.0)
    pos = rr + (1.0 - rr) * ss
    if rr >= 1.0:
        neg = 1.0
    elif rr > 0.0:
        neg = rr * _exp_neg((1.0 - rr) * ss / rr)
    else:
        neg = 0.0
    return pos if ss >= 0.0 else neg


@njit(cache=True, error_model="numpy", fastmath=_FMA)
def _modulate_rows(s, m, rr, sf):  # pragma: no cover (compiled)
    """m[i] = M(s[i]) by :func:`_m_sel` with one r and s_full (contiguous rows)."""
    for i in range(s.shape[0]):
        m[i] = _m_sel(s[i], rr, sf)


@njit(cache=True, error_model="numpy")
def _modulate(s, gstart, gr, gsf, out):  # pragma: no cover (compiled)
    """out[q] = M(s[q]) with group g's r and s_full for q in [gstart[g], gstart[g + 1])."""
    for g in range(gr.shape[0]):
        rr = gr[g]
        sf = gsf[g]
        for q in range(gstart[g], gstart[g + 1]):
            out[q] = _m_of(s[q], rr, sf)


@njit(cache=True, inline="always", error_model="numpy")
def _edge_scale(V, E, rest_inv, t, e):  # pragma: no cover (compiled)
    """t[e] = length of edge e now / at rest (1 where rest_inv is 0: the edge is kept)."""
    a = E[e, 0]
    b = E[e, 1]
    dx = V[b, 0] - V[a, 0]
    dy = V[b, 1] - V[a, 1]
    dz = V[b, 2] - V[a, 2]
    ri = rest_inv[e]
    t[e] = np.sqrt(dx * dx + dy * dy + dz * dz) * ri if ri > 0 else 1.0


@njit(cache=True, error_model="numpy", fastmath=_FMA)
def _shrink_modulate(V, E, rest_inv, qe, qw, gstart, gr, gsf, g_mod, t,
                     s_out, m_out):  # pragma: no cover (compiled)
    """Equation 4 per query (averaged over both sides), then Equation 5 of s / s_full.

    E (e, 2) the edges used and rest_inv (e,) their 1 / rest length (0: keep t = 1;
    the last edge is a sentinel with t = 1); qe (4, j) the edges v1v2, v1v3 of side 0
    then side 1 of each query (rows: contiguous per edge slot); qw (2, j) the weight
    w2 of each side (w3 = 1 - w2). s = (s_side0 + s_side1) / 2: a query with one
    side across the wrinkle has that side twice ((a + a) / 2 = a, the same bits), a
    query with none has the sentinel edge (s = 0). Queries come in groups (a fine
    field, a large wrinkle) [gstart[g], gstart[g + 1]) with r gr[g] and s_full
    gsf[g]; M (:func:`_m_sel`) is computed for the groups from g_mod on, into
    m_out[q - gstart[g_mod]].
    t (e,) is scratch for the edge scale factors.
    """
    for e in range(E.shape[0]):
        _edge_scale(V, E, rest_inv, t, e)
    for q in range(qe.shape[1]):
        s_out[q] = _s_of(t, qe, qw, q)
    q0 = gstart[g_mod]
    for g in range(g_mod, gr.shape[0]):
        _modulate_rows(s_out[gstart[g]:gstart[g + 1]],
                       m_out[gstart[g] - q0:gstart[g + 1] - q0], gr[g], gsf[g])


@njit(cache=True, inline="always", error_model="numpy")
def _s_of(t, qe, qw, q):  # pragma: no cover (compiled)
    """Equation 4 of query q from the edge scale factors t (see :func:`_shrink_modulate`)."""
    # 1 - L'/L with L'/L = 1 / (w2 / t2 + w3 / t3) = t2 t3 / (w2 t3 + w3 t2), one
    # division; collapsed edges (den = 0) mean full shrinkage
    t2 = t[qe[0, q]]
    t3 = t[qe[1, q]]
    w2 = qw[0, q]
    den = w2 * t3 + (1.0 - w2) * t2
    a = 1.0 - (t2 * t3 / den if den > 0.0 else 0.0)
    t2 = t[qe[2, q]]
    t3 = t[qe[3, q]]
    w2 = qw[1, q]
    den = w2 * t3 + (1.0 - w2) * t2
    b = 1.0 - (t2 * t3 / den if den > 0.0 else 0.0)
    return (a + b) * 0.5


@njit(cache=True, inline="always")
def _face_cross(V, F, f):  # pragma: no cover (compiled)
    """Face f's corners and (v1 - v0) x (v2 - v0)."""
    a = F[f, 0]
    b = F[f, 1]
    c = F[f, 2]
    ux = V[b, 0] - V[a, 0]
    uy = V[b, 1] - V[a, 1]
    uz = V[b, 2] - V[a, 2]
    vx = V[c, 0] - V[a, 0]
    vy = V[c, 1] - V[a, 1]
    vz = V[c, 2] - V[a, 2]
    return a, b, c, uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx


@njit(cache=True, inline="always")
def _add_to_corners(N, a, b, c, nx, ny, nz):  # pragma: no cover (compiled)
    """Add (nx, ny, nz) to rows a, b and c of N."""
    N[a, 0] += nx
    N[a, 1] += ny
    N[a, 2] += nz
    N[b, 0] += nx
    N[b, 1] += ny
    N[b, 2] += nz
    N[c, 0] += nx
    N[c, 1] += ny
    N[c, 2] += nz


@njit(cache=True, inline="always")
def _add_face_normal(V, F, f, N):  # pragma: no cover (compiled)
    """Add face f's (v1 - v0) x (v2 - v0) to the rows of N of its three corners."""
    a, b, c, nx, ny, nz = _face_cross(V, F, f)
    _add_to_corners(N, a, b, c, nx, ny, nz)


@njit(cache=True, inline="always")
def _add_face_normal_rows(V, F, f, loc, N):  # pragma: no cover (compiled)
    """:func:`_add_face_normal` into the rows loc[corner] of a compact N."""
    a, b, c, nx, ny, nz = _face_cross(V, F, f)
    _add_to_corners(N, loc[a], loc[b], loc[c], nx, ny, nz)


@njit(cache=True, inline="always", error_model="numpy")
def _normalise_rows(Nf, k):  # pragma: no cover (compiled)
    """Divide the first k rows of a flat (., 3) array by their lengths (a zero row stays).

    A flat, branch-free loop (the length of a zero row is replaced by 1), so it
    compiles to vector instructions; x / ln exactly as the scalar form.
    """
    for i in range(k):
        x = Nf[3 * i]
        y = Nf[3 * i + 1]
        z = Nf[3 * i + 2]
        ln = np.sqrt(x * x + y * y + z * z)
        ln = ln if ln > 0 else 1.0
        Nf[3 * i] = x / ln
        Nf[3 * i + 1] = y / ln
        Nf[3 * i + 2] = z / ln


@njit(cache=True, error_model="numpy", fastmath=_FMA)
def _displace(V, F, ftouch, touched, loc, qloc, prof, m, N0, D, out):  # pragma: no cover
    """out = V + N0 * sum_q m_q S_q, N0 the area-weighted normals of V at the touched vertices.

    ftouch: the faces round the touched vertices, ascending (every face of a
    touched vertex is among them, so scattering their normals gives each touched
    vertex its whole sum, in increasing face order).
    N0 (t + 1, 3) and D (t + 1,) are
    compact scratch, row i for touched[i]; loc (n,) is each vertex's row (t, a row
    nobody reads, for the others) and qloc each large query's; out (n, 3) is
    written whole.
    """
    nt = touched.shape[0]
    N0f = N0.reshape(-1)
    for i in range(N0f.shape[0]):
        N0f[i] = 0.0
    for i in range(D.shape[0]):
        D[i] = 0.0
    for i in range(ftouch.shape[0]):
        _add_face_normal_rows(V, F, ftouch[i], loc, N0)
    Vf = V.reshape(-1)
    of = out.reshape(-1)
    for i in range(Vf.shape[0]):
        of[i] = Vf[i]
    for q in range(qloc.shape[0]):
        D[qloc[q]] += m[q] * prof[q]
    _normalise_rows(N0f, nt)
    for i in range(nt):
        d = D[i]
        if d != 0.0:
            v = touched[i]
            out[v, 0] = V[v, 0] + N0[i, 0] * d
            out[v, 1] = V[v, 1] + N0[i, 1] * d
            out[v, 2] = V[v, 2] + N0[i, 2] * d


@njit(cache=True, error_model="numpy", fastmath=_FMA)
def _normals(V, F, N):  # pragma: no cover (compiled)
    """N = area-weighted unit vertex normals of (V, F), scattered face by face.

    Each vertex sums its faces' (v1 - v0) x (v2 - v0) in increasing face order; a
    zero sum stays zero.
    """
    Nf = N.reshape(-1)
    for i in range(Nf.shape[0]):
        Nf[i] = 0.0
    for f in range(F.shape[0]):
        _add_face_normal(V, F, f, N)
    _normalise_rows(Nf, N.shape[0])


# The frame on two threads (threads >= 2): two tasks that need nothing of each other,
# each running the serial kernels above on its own outputs, so the bits are the serial
# path's whatever the thread count. Task 0: every edge's scale and every query's
# shrinkage, then (with fold normals) the folds' normals from its own copy of the large
# wrinkles' M; task 1: the large wrinkles' edges and queries again (about a quarter of
# the queries: cheaper than waiting for task 0's), M, the displacement and the facet
# normals. Balanced on the refined hand (0.45 ms each, quiet). Both release the GIL: the
# calling thread runs task 0 while a helper thread runs task 1 (core.concurrency.run_pair).

@njit(cache=True, error_model="numpy", nogil=True)
def _task_shrink_folds(V, E, rest_inv, qe, qw, gstart, gr, gsf, g_mod, t, s_out, m_a,
                       folds, fk, N, n_fold, amp_out):  # pragma: no cover (compiled)
    """Task 0: :func:`_shrink_modulate` of every query, then the fold normals
    (fk: :meth:`FoldNormals.kernel_arrays`) into the touched rows of N, n_fold (the
    undisplaced normals, a scratch task 1 does not touch) and amp_out."""
    _shrink_modulate(V, E, rest_inv, qe, qw, gstart, gr, gsf, g_mod, t, s_out, m_a)
    if folds:
        fold_normals_kernel(V, fk[0], fk[1], fk[2], fk[3], fk[4], fk[5], fk[6], fk[7],
                            fk[8], fk[9], fk[10], fk[11], fk[12], m_a, n_fold, False,
                            N, True, True, n_fold, amp_out)


@njit(cache=True, error_model="numpy", nogil=True)
def _task_displace_normals(V, E_l, ri_l, qe_l, qw_l, gs_l, gr_l, gsf_l, t_l, s_l, m_out,
                           Fu, ftouch, touched, loc, qloc, prof, N0, D, Vd, Fn, N,
                           per_pixel, qg, A, den, amp):  # pragma: no cover (compiled)
    """Task 1: the large wrinkles' shrinkage and M (into m_out), the displacement
    (:func:`_displace`) and the facet normals (:func:`_normals`); per_pixel: then
    :func:`_fold_base`."""
    _shrink_modulate(V, E_l, ri_l, qe_l, qw_l, gs_l, gr_l, gsf_l, 0, t_l, s_l, m_out)
    _displace(V, Fu, ftouch, touched, loc, qloc, prof, m_out, N0, D, Vd)
    _normals(Vd, Fn, N)
    if per_pixel:
        _fold_base(N, N0, touched, qloc, m_out, qg, A, den, amp)


@njit(cache=True, error_model="numpy", fastmath=_FMA)
def _fold_base(N, N0, touched, qloc, m, qg, A, den, amp):  # pragma: no cover (compiled)
    """For folds shaded per pixel: N at the touched rows the undisplaced normals
    (N0, compact, as :func:`_displace` left them: unit) and ``amp`` there the folds'
    amplitude, each wrinkle's M weighted by its slope's size qg over their sum den
    (per compact row), in increasing query order as :meth:`FoldNormals.apply`."""
    nt = touched.shape[0]
    for i in range(A.shape[0]):
        A[i] = 0.0
    for q in range(qloc.shape[0]):
        A[qloc[q]] += m[q] * qg[q]
    for i in range(nt):
        v = touched[i]
        N[v, 0] = N0[i, 0]
        N[v, 1] = N0[i, 1]
        N[v, 2] = N0[i, 2]
        d = den[i]
        amp[v] = A[i] / d if d > 0.0 else 0.0


@njit(cache=True, nogil=True)
def _merge_folds(N, base_out, n_fold, touched, free):  # pragma: no cover (compiled)
    """After the two tasks, with fold normals (task 1 wrote the facet normals into
    base_out, task 0 the fold normals into N's touched rows and their undisplaced
    normals into n_fold): N takes the facet normals at the other rows (``free``),
    base_out the undisplaced normals at the touched ones; as the serial path.

    (Each task writes arrays of its own: the touched and the other rows share cache
    lines, and two cores writing the same lines cost more than this copy.)
    """
    for i in range(free.shape[0]):
        v = free[i]
        N[v, 0] = base_out[v, 0]
        N[v, 1] = base_out[v, 1]
        N[v, 2] = base_out[v, 2]
    for i in range(touched.shape[0]):
        v = touched[i]
        base_out[v, 0] = n_fold[v, 0]
        base_out[v, 1] = n_fold[v, 1]
        base_out[v, 2] = n_fold[v, 2]


@njit(cache=True, inline="always", error_model="numpy")
def _weld_group(V, N, ptr, ids, w, g):  # pragma: no cover (compiled)
    """Group g's copies (ids[ptr[g]:ptr[g + 1]]): V their mean, N the normalised mean.

    The sums run over the copies in increasing vertex order from 0, each term w[g] x
    (w[g] = 1 / their count), and the length is ((x^2 + y^2) + z^2)^(1/2), at least
    1e-300: the operations of a sparse mean (scipy's CSR product) and
    ``np.linalg.norm``, so the same bits as the welding outside the updater did.
    """
    wg = w[g]
    x = y = z = 0.0
    nx = ny = nz = 0.0
    for p in range(ptr[g], ptr[g + 1]):
        v = ids[p]
        x += wg * V[v, 0]
        y += wg * V[v, 1]
        z += wg * V[v, 2]
        nx += wg * N[v, 0]
        ny += wg * N[v, 1]
        nz += wg * N[v, 2]
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    ln = 1e-300 if ln < 1e-300 else ln
    nx = nx / ln
    ny = ny / ln
    nz = nz / ln
    for p in range(ptr[g], ptr[g + 1]):
        v = ids[p]
        V[v, 0] = x
        V[v, 1] = y
        V[v, 2] = z
        N[v, 0] = nx
        N[v, 1] = ny
        N[v, 2] = nz


@njit(cache=True, error_model="numpy")
def _weld(V, N, ptr, ids, w):  # pragma: no cover (compiled)
    """Weld every group of copies in place (:func:`_weld_group`)."""
    for g in range(w.shape[0]):
        _weld_group(V, N, ptr, ids, w, g)


def _weld_groups(V_rest: np.ndarray, weld) -> tuple | None:
    """FrameUpdater's ``weld`` as (ptr, ids, w): each group's copies (2 or more, in
    increasing vertex order) and 1 / their count; None when nothing is welded."""
    if weld is None or weld is False:
        return None
    n = len(V_rest)
    if weld is True:
        key = np.unique(V_rest, axis=0, return_inverse=True)[1].reshape(-1)
    else:
        key = np.asarray(weld)
        if key.shape != (n,) or not np.issubdtype(key.dtype, np.integer):
            raise ValueError(f"weld must be True or ({n},) integers, got {key.shape} "
                             f"{key.dtype}")
        key = np.unique(key, return_inverse=True)[1].reshape(-1)
    cnt = np.bincount(key)
    ids = np.flatnonzero(cnt[key] > 1)
    if not len(ids):
        return None
    group = np.unique(key[ids], return_inverse=True)[1].reshape(-1)
    order = np.argsort(group, kind="stable")          # per group, increasing vertex
    gc = np.bincount(group).astype(np.float64)
    ptr = np.r_[0, np.cumsum(gc)].astype(np.int64)
    return ptr, ids[order].astype(np.int64), 1.0 / gc


class NormalOperator:
    """Area-weighted vertex normals of a fixed triangulation (libigl's, as
    :func:`skinwrinkles.mesh.geometry.vertex_normals`), optionally at some vertices only.

    The plain twin of the compiled per-frame normals that the tests compare
    them with; the per-frame path itself stays compiled (it recomputes only the
    faces round the displaced vertices, and is 3x faster than libigl on 33k
    triangles: ``benchmarks/bench_normals.py``).

    Parameters
    ----------
    F : (m, 3) ndarray of int
    n : int
        Number of vertices.
    rows : (j,) ndarray of int, optional
        Return normals only at these vertices.
    """

    def __init__(self, F: np.ndarray, n: int, rows: np.ndarray | None = None) -> None:
        self.F = np.asarray(F, dtype=np.int64)
        self.n = int(n)
        self.rows = None if rows is None else np.asarray(rows, dtype=np.int64)

    def __call__(self, V: np.ndarray) -> np.ndarray:
        V = np.asarray(V, dtype=np.float64)
        if len(V) != self.n:
            raise ValueError(f"V has {len(V)} vertices, the operator {self.n}")
        N = vertex_normals(V, self.F)
        return N if self.rows is None else N[self.rows]


class FrameState:
    """The result of one frame.

    Parameters
    ----------
    V : (n, 3) float64 ndarray
        Displaced positions (large wrinkles applied), mm.
    N : (n, 3) float64 ndarray
        Unit normals of the deformed, displaced mesh.
    s_fine : (k, n) float64 ndarray
        Shrinkage s (Equation 4, dimensionless) of each fine field at each vertex.
    m_fine : (k, n) float64 ndarray, optional
        M(s_fine); by default computed from ``s_fine``, ``r_fine`` and
        ``s_full_fine`` on first access.
    s_large, large_amplitude : list of (j_i,) float64 ndarray, optional
        One per wrinkle: shrinkage and M(s) at its touched vertices.
    timings : dict of str -> float, optional
        Seconds per stage of this frame.
    r_fine : float
        r of Equation 5 for the fine wrinkles (for ``m_fine``).
    s_full_fine : float or sequence of float, optional
        Each fine field's s_full (for ``m_fine``; default 1).

    Attributes
    ----------
    V, N, s_fine, s_large, large_amplitude, timings
        As given.
    m_fine : (k, n) float64 ndarray
        M(s_fine) with r_fine and each field's s_full (Equation 5), in [0, 1];
        computed on first access (the renderer and the height maps apply M
        themselves, so a frame does not pay for it).
    fold : ((n, 3), (n,)) float64 ndarrays or None
        The undisplaced normals and the large wrinkles' amplitude per vertex
        (:meth:`~skinwrinkles.wrinkles.large_scale.FoldNormals.apply`), for a
        renderer that shades the folds per pixel; None without a WrinkleSet.
    """

    def __init__(self, V: np.ndarray, N: np.ndarray, s_fine: np.ndarray,
                 m_fine: np.ndarray | None = None, s_large: list | None = None,
                 large_amplitude: list | None = None, timings: dict | None = None,
                 r_fine: float = R_FINE_DEFAULT, s_full_fine=None) -> None:
        self.V = V
        self.N = N
        self.s_fine = s_fine
        self._m_fine = m_fine
        self.s_large = [] if s_large is None else s_large
        self.large_amplitude = [] if large_amplitude is None else large_amplitude
        self.timings = {} if timings is None else timings
        self._r_fine = float(r_fine)
        self._s_full_fine = s_full_fine
        # the flat arrays the views above come from, and the updater that wrote them
        self._s = self._m_l = self._owner = None
        self.fold = None

    @property
    def m_fine(self) -> np.ndarray:
        if self._m_fine is None:
            s = np.ascontiguousarray(self.s_fine, dtype=np.float64)
            k = s.shape[0] if s.ndim == 2 else 1
            sf = _s_full_values(1.0 if self._s_full_fine is None else self._s_full_fine, k,
                                "s_full_fine")
            n = s.size // max(k, 1)
            out = np.empty(s.size)
            _modulate(s.reshape(-1), np.arange(k + 1, dtype=np.int64) * n,
                      np.full(k, self._r_fine), sf, out)
            self._m_fine = out.reshape(s.shape)
        return self._m_fine

    @m_fine.setter
    def m_fine(self, value: np.ndarray) -> None:
        self._m_fine = value

    def __repr__(self) -> str:
        return (f"FrameState(V {np.shape(self.V)}, s_fine {np.shape(self.s_fine)}, "
                f"{len(self.s_large)} large wrinkles)")


class FrameUpdater:
    """Shrinkage, modulation, displacement and normals of one frame, precomputed.

    Everything that depends on the rest mesh and texture space alone (which
    triangle each ray enters, the edge weights, the vertex-face incidence, the
    faces round the displaced vertices) is laid out once here in flat arrays;
    a frame is three compiled loops over them (:meth:`update`).

    Parameters
    ----------
    V_rest : (n, 3) ndarray
        Rest positions (undisplaced), mm.
    F : (m, 3) ndarray of int
    UV : (n, 2) ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2 (a TextureSpace brings its ``wrap_u``).
    wrap_u : bool, optional
        Texture u is periodic (default False, or the TextureSpace's).
    fields : sequence of (n, 2) ndarray
        The fine-scale direction fields (usually two); may be empty.
    r_fine : float
        r of Equation 5 for the fine wrinkles.
    wrinkles : large_wrinkles.WrinkleSet, optional
        The large-scale wrinkles over this mesh (``ids``, ``profile``,
        ``tangent`` and ``wrinkles`` with each one's ``r`` and, optionally,
        ``s_full``).
    r_large : sequence of float, optional
        r per wrinkle; default each wrinkle's own ``r``.
    s_full_fine : float or sequence of float, optional
        The shrinkage at which each fine field's wrinkles reach full height
        (M is Equation 5 of s / s_full; 1, the default, is the paper's reading).
    s_full_large : sequence of float, optional
        The same per large wrinkle; default each wrinkle's own ``s_full`` (1 if it
        has none).
    threads : int
        1 (default): the compiled loops one after the other. 2 or more: the frame
        as two tasks side by side on the caller's thread and a helper thread
        (:func:`~skinwrinkles.core.concurrency.run_pair`; every query and the
        fold normals, beside the large wrinkles' queries again, the displacement
        and the facet normals), for a machine with a free second core; on a busy
        one the caller runs both. The results are the same bytes for any count.
    fold_normals : bool
        True (default): the vertices the large wrinkles touch take their normals
        from the folds' own slopes (:class:`~skinwrinkles.wrinkles.large_scale.FoldNormals`:
        no sawtooth along the folds); False: the displaced mesh's facet normals
        everywhere, as the paper's pipeline (cheaper by the fold's share of a frame).
    weld : bool or (n,) ndarray of int, optional
        For a mesh split at its UV seams: True welds each frame's copies of one
        rest point (equal rest positions, refined or not), an array the vertices
        that share a value (e.g. the welded vertex of each split one). Each copy
        gets its group's mean displaced position and the normalised mean of their
        normals, so an animated frame has no crack and no shading crease along the
        seams (the ``seam weld`` stage of the timings). Default: none.

    Examples
    --------
    >>> up = FrameUpdater(V, F, UV, fields=[f1, f2], wrinkles=ws)   # doctest: +SKIP
    >>> state = up.update(skinned_V)                                  # doctest: +SKIP
    >>> state.V, state.N, state.s_fine                                # doctest: +SKIP
    """

    def __init__(self, V_rest: np.ndarray, F: np.ndarray, UV: np.ndarray,
                 wrap_u: bool | None = None,
                 fields=(), r_fine: float = R_FINE_DEFAULT, wrinkles=None,
                 r_large=None, threads: int = 1, s_full_fine=None,
                 s_full_large=None, fold_normals: bool = True, weld=None) -> None:
        self.threads = max(1, int(threads))
        self.V_rest = np.ascontiguousarray(V_rest, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        ts = as_texture_space(UV, wrap_u)
        self.UV = np.asarray(ts.uv, dtype=np.float64)
        self.texture_space = ts.with_UV(self.UV)
        n = len(self.V_rest)
        self.n = n
        if not 0.0 <= r_fine <= 1.0:
            raise ValueError("r_fine must lie in [0, 1]")
        self.r_fine = float(r_fine)
        self.n_fields = len(fields)
        self.s_full_fine = _s_full_values(1.0 if s_full_fine is None else s_full_fine,
                                          self.n_fields, "s_full_fine")
        verts = [np.arange(n)] * self.n_fields
        dirs = [np.asarray(f, dtype=np.float64).reshape(n, 2) for f in fields]
        self.wrinkles = wrinkles
        self.large_ids: list[np.ndarray] = []
        profile: list[np.ndarray] = []
        if wrinkles is not None:
            self.large_ids = [np.asarray(i, dtype=np.int64) for i in wrinkles.ids]
            profile = [np.asarray(p, dtype=np.float64) for p in wrinkles.profile]
            verts += self.large_ids
            dirs += [np.asarray(t, dtype=np.float64).reshape(-1, 2) for t in wrinkles.tangent]
            if r_large is None:
                r_large = [w.r for w in wrinkles.wrinkles]
            if s_full_large is None:
                s_full_large = [getattr(w, "s_full", 1.0) for w in wrinkles.wrinkles]
        self.r_large = np.asarray(r_large if r_large is not None else [], dtype=np.float64)
        if len(self.r_large) != len(self.large_ids):
            raise ValueError(f"r_large has {len(self.r_large)} entries for "
                             f"{len(self.large_ids)} wrinkles")
        if np.any((self.r_large < 0) | (self.r_large > 1)):
            raise ValueError("every wrinkle's r must lie in [0, 1]")
        self.s_full_large = _s_full_values(1.0 if s_full_large is None else s_full_large,
                                           len(self.large_ids), "s_full_large")
        q_v = np.concatenate(verts) if verts else np.zeros(0, np.int64)
        q_d = np.concatenate(dirs) if dirs else np.zeros((0, 2))
        self.op = ShrinkageOperator(self.texture_space, self.F, q_d, vertices=q_v,
                                    rest=self.V_rest)
        edges, rest_inv, e2, e3, w, valid = self.op.kernel_arrays()
        # unsigned indices: the compiled loops then skip the negative-index wrap-around
        # test of every access (10 to 20 % faster, the same numbers); 16 bits where they
        # fit (the refined hand: half the index bytes the serial loops read per frame)
        idx = np.uint32 if max(len(edges) + 1, n, 3 * len(self.F)) < 2 ** 32 else np.int64
        small = np.uint16 if max(len(edges) + 1, n, len(self.F)) < 2 ** 16 else idx
        self._idx = idx
        # a sentinel edge at the end (rest_inv 0: t = 1) for queries with no side
        sentinel = len(edges)
        self._rest_inv = np.r_[rest_inv, 0.0]
        self._E = np.ascontiguousarray(np.r_[edges, [[0, 0]]], dtype=small)
        # per query side: the edges v1v2, v1v3 and the weight w2 (w3 = 1 - w2), one
        # contiguous row per slot; s = (s_side0 + s_side1) / 2 without a branch: a
        # query with one side across the wrinkle repeats it ((a + a) / 2 = a, the
        # same bits as the one side), a query with none reads the sentinel (s = 0)
        qe = np.stack([e2[0], e3[0], e2[1], e3[1]])        # (4, j)
        qw = np.stack([w[0, :, 0], w[1, :, 0]])            # (2, j)
        only0, only1 = valid[0] & ~valid[1], valid[1] & ~valid[0]
        qe[2:4, only0], qw[1, only0] = qe[0:2, only0], qw[0, only0]
        qe[0:2, only1], qw[0, only1] = qe[2:4, only1], qw[1, only1]
        none = ~(valid[0] | valid[1])
        qe[:, none], qw[:, none] = sentinel, 0.0
        self._qe = np.ascontiguousarray(qe, dtype=small)
        self._qw = np.ascontiguousarray(qw, dtype=np.float64)
        nl = [len(i) for i in self.large_ids]
        self._nl = int(sum(nl))
        self._bounds = np.r_[0, np.cumsum(nl)].astype(np.int64) if nl else np.zeros(1, np.int64)
        # query groups: each fine field (n queries), then each wrinkle; r and s_full per group
        self._gstart = np.r_[0, np.cumsum([n] * self.n_fields + nl)].astype(np.int64)
        self._gr = np.r_[np.full(self.n_fields, self.r_fine), self.r_large].astype(np.float64)
        self._gsf = np.r_[self.s_full_fine, self.s_full_large].astype(np.float64)
        self._qv_large = np.concatenate(self.large_ids) if self._nl else np.zeros(0, np.int64)
        self._prof = np.concatenate(profile) if self._nl else np.zeros(0)
        self._j = len(q_v)
        # scratch (never handed out): edge scales, N0, displacement sums
        self._t = np.empty(len(edges) + 1)
        touched = np.zeros(n, dtype=bool)
        touched[self._qv_large] = True
        self._touched = np.flatnonzero(touched).astype(idx)
        nt = len(self._touched)
        # compact per touched vertex: N0 and D rows, each vertex's row (nt: a spare one)
        self._N0 = np.zeros((nt + 1, 3))
        self._D = np.zeros(nt + 1)
        loc = np.full(n, nt, dtype=np.int64)
        loc[self._touched] = np.arange(nt)
        self._loc = loc.astype(small)
        self._qloc = loc[self._qv_large].astype(small)
        # the faces in the order of their lowest corner (neighbouring faces close in
        # memory: the normal scatters' reads and writes stay in cache, ~10 % faster);
        # every vertex sums its faces in this order, on one thread or two
        Fs = self.F[np.argsort(self.F.min(axis=1), kind="stable")] if len(self.F) else self.F
        self._Fu = np.ascontiguousarray(Fs, dtype=small)
        self._faces_touched = np.flatnonzero(touched[Fs].any(axis=1)).astype(small)
        # the touched vertices' normals from the folds' own slopes, not the displaced
        # mesh's facets (wrinkles.large_scale.FoldNormals: no sawtooth along the folds)
        # (a snapshot of a WrinkleSet brings its own, as ``fold``)
        self._fold = None
        if not fold_normals:
            pass
        elif self._nl and isinstance(wrinkles, WrinkleSet):
            self._fold = wrinkles.fold_normals()
        elif self._nl and isinstance(getattr(wrinkles, "fold", None), FoldNormals):
            self._fold = wrinkles.fold
        # the facet normals are then needed only at the vertices no fold writes: the
        # faces with such a corner (each of their sums keeps its order: the same bits)
        self._Fn = self._Fu
        facet_rows = np.zeros(0, np.int64)          # with folds: the rows no fold writes
        if self._fold is not None and len(Fs):
            ft = np.zeros(n, dtype=bool)
            ft[self._fold.touched] = True
            facet_rows = np.flatnonzero(~ft)
            self._Fn = np.ascontiguousarray(self._Fu[np.flatnonzero(~ft[Fs].all(axis=1))])
        # folds shaded per pixel (update(folds_per_pixel=True)): each large query's slope
        # size and their sum per touched vertex, for the amplitude alone
        self._pp = None
        if self._fold is not None and np.array_equal(self._fold.touched,
                                                     self._touched.astype(np.int64)):
            qg = np.ascontiguousarray(self._fold.slope_sizes())
            self._pp = SimpleNamespace(qg=qg, A=np.zeros(nt + 1),
                                       den=np.bincount(self._qloc, weights=qg,
                                                       minlength=nt + 1))
        # (the same types, unread, when the folds are not shaded per pixel)
        self._no_pp = SimpleNamespace(qg=self._prof, A=self._D, den=self._D)
        self._weld = _weld_groups(self.V_rest, weld)
        self._par = None
        if self.threads > 1:
            # task 1's own copy of the large wrinkles' queries: their edges renumbered
            # (the sentinel among them when used), weights and groups
            nf = self.n_fields * n
            qe_l = np.asarray(qe[:, nf:], dtype=np.int64)
            used, inv = np.unique(qe_l, return_inverse=True)
            E_all = np.r_[edges, [[0, 0]]]
            fk = self._fold.kernel_arrays() if self._fold is not None else \
                tuple(np.zeros(0, np.uint32) for _ in range(13))
            self._par = SimpleNamespace(
                E_l=np.ascontiguousarray(E_all[used], dtype=small),
                ri_l=np.ascontiguousarray(self._rest_inv[used]),
                qe_l=np.ascontiguousarray(inv.reshape(qe_l.shape), dtype=small),
                qw_l=np.ascontiguousarray(self._qw[:, nf:]),
                gs_l=np.ascontiguousarray(self._gstart[self.n_fields:] - nf),
                gr_l=np.ascontiguousarray(self._gr[self.n_fields:]),
                gsf_l=np.ascontiguousarray(self._gsf[self.n_fields:]),
                t_l=np.empty(len(used)), s_l=np.empty(self._nl), m_a=np.empty(self._nl),
                fk=fk, n_fold=np.zeros((n, 3)), no_amp=np.zeros(1),
                free=facet_rows.astype(idx))

    def update(self, V_deformed: np.ndarray, out: FrameState | None = None,
               folds_per_pixel: bool = False) -> FrameState:
        """Shrinkage, M(s), displacement and normals for one frame.

        Parameters
        ----------
        V_deformed : (n, 3) ndarray
            The animated, undisplaced positions.
        out : FrameState, optional
            A state this updater returned before, to overwrite in place (no
            allocation per frame: a player that draws each frame at once can
            reuse one); by default every call returns new arrays.
        folds_per_pixel : bool
            For a renderer that shades the folds per fragment (``Renderer.set_folds``:
            the viewer's GL path): the fold normals are not computed; ``N`` at the
            vertices the folds touch is then their undisplaced normal (area-weighted,
            as elsewhere), ``fold`` is ``(N, amplitude)``, the amplitude as with
            fold normals. The fragment shader tilts those normals by the fold map, so
            the picture is the same and the frame a fifth shorter. False (default):
            every normal on the CPU, for exports and for shading without the map.

        Returns
        -------
        FrameState
            ``out`` when given; otherwise new arrays (not views of the
            updater's scratch).
        """
        V = np.ascontiguousarray(V_deformed, dtype=np.float64)
        if V.shape != (self.n, 3):
            raise ValueError(f"V_deformed must be ({self.n}, 3), got {V.shape}")
        if out is not None and getattr(out, "_owner", None) is not self:
            raise ValueError("out must be a FrameState this FrameUpdater returned")
        return self._update(V, out, bool(folds_per_pixel) and self._pp is not None)

    def _update(self, V: np.ndarray, out: FrameState | None, pp: bool) -> FrameState:
        t0 = time.perf_counter()
        nf = self.n_fields * self.n
        if out is None:
            s, m_l = np.empty(self._j), np.empty(self._nl)
            Vd, N = np.empty_like(V), np.empty_like(V)
        else:
            s, m_l, Vd, N = out._s, out._m_l, out.V, out.N
        par = self._par
        fold = None
        if self._fold is not None:
            # for a renderer that tilts them per fragment, the undisplaced normals and the
            # folds' amplitude per vertex (FrameState.fold; reused with ``out``: the
            # amplitude's untouched rows stay zero)
            fold = out.fold if out is not None and out.fold is not None else (
                np.empty_like(V), np.zeros(self.n))
            if pp:
                fold = (N, fold[1])
            elif fold[0] is N:              # ``out`` of a frame with folds per pixel
                fold = (np.empty_like(V), fold[1])
        p = self._pp if pp else self._no_pp
        if par is not None:
            folds = fold is not None and not pp
            run_pair(
                _task_shrink_folds,
                (V, self._E, self._rest_inv, self._qe, self._qw, self._gstart, self._gr,
                 self._gsf, self.n_fields, self._t, s, par.m_a, folds, par.fk, N,
                 par.n_fold, fold[1] if folds else par.no_amp),
                _task_displace_normals,
                (V, par.E_l, par.ri_l, par.qe_l, par.qw_l, par.gs_l, par.gr_l, par.gsf_l,
                 par.t_l, par.s_l, m_l, self._Fu, self._faces_touched, self._touched,
                 self._loc, self._qloc, self._prof, self._N0, self._D, Vd, self._Fn,
                 fold[0] if folds else N, pp, p.qg, p.A, p.den,
                 fold[1] if pp else par.no_amp))
            t1 = time.perf_counter()
            if folds:
                _merge_folds(N, fold[0], par.n_fold, par.fk[0], par.free)
            t3 = time.perf_counter()
            timings = {"two tasks": t1 - t0, "merge": t3 - t1}
        else:
            _shrink_modulate(V, self._E, self._rest_inv, self._qe, self._qw,
                             self._gstart, self._gr, self._gsf, self.n_fields, self._t, s, m_l)
            t1 = time.perf_counter()
            _displace(V, self._Fu, self._faces_touched, self._touched, self._loc, self._qloc,
                      self._prof, m_l, self._N0, self._D, Vd)
            t2 = time.perf_counter()
            _normals(Vd, self._Fn, N)
            if pp:
                _fold_base(N, self._N0, self._touched, self._qloc, m_l, p.qg, p.A, p.den,
                           fold[1])
            elif fold is not None:
                np.copyto(fold[0], N)
                self._fold.apply(V, N=N, per_query=m_l, base_out=fold[0],
                                 amplitude_out=fold[1])
            t3 = time.perf_counter()
            timings = {"shrinkage_modulation": t1 - t0, "displacement": t2 - t1,
                       "normals": t3 - t2}
        if self._weld is not None:
            _weld(Vd, N, *self._weld)
            timings["seam weld"] = time.perf_counter() - t3
        if out is not None:
            out._m_fine = None
            out.timings = timings
            out.fold = fold
            return out
        b = self._bounds
        s_l = s[nf:]
        st = FrameState(V=Vd, N=N, s_fine=s[:nf].reshape(self.n_fields, self.n),
                        r_fine=self.r_fine, s_full_fine=self.s_full_fine,
                        s_large=[s_l[b[i]:b[i + 1]] for i in range(len(b) - 1)],
                        large_amplitude=[m_l[b[i]:b[i + 1]] for i in range(len(b) - 1)],
                        timings=timings)
        st._s, st._m_l, st._owner = s, m_l, self
        st.fold = fold
        return st


def _s_full_values(s_full, k: int, name: str) -> np.ndarray:
    """``s_full`` as k floats in (0, 1] (one number is repeated)."""
    v = np.asarray(s_full, dtype=np.float64).reshape(-1)
    if v.size == 1 and k != 1:
        v = np.full(k, float(v[0]) if v.size else 1.0)
    if v.size != k:
        raise ValueError(f"{name} has {v.size} entries for {k} wrinkles or fields")
    if not np.all((v > 0) & (v <= 1)):
        raise ValueError(f"every {name} must lie in (0, 1]")
    return v


class HeightModulator:
    """Modulated, superimposed fine height images of a frame, on the CPU.

    Per texel, each field's per-vertex M(s) is interpolated barycentrically
    (the paper: "shrinkage inside the triangle is interpolated from its three
    vertices"; interpolating M or s differs little, and s is what the paper
    interpolates, so s is interpolated and M applied per texel), its height h
    becomes ``1 - M (1 - h)``, and the fields are superimposed.

    Parameters
    ----------
    UV : (n, 2) float ndarray or TextureSpace
        Texture coordinates, texture space [0, 1]^2.
    F : (m, 3) int ndarray
        Triangles.
    heights : sequence of (size, size) ndarray
        The fine height images (1 = skin level).
    combine : {'sum', 'min'}
        As :func:`skinwrinkles.wrinkles.furrows.superimpose`.
    wrap_u : bool, optional
        u is periodic (default False, or the TextureSpace's).
    s_full : float or sequence of float, optional
        Per field, the shrinkage at which its wrinkles reach full height (M is
        Equation 5 of s / s_full); default 1, the paper's reading.
    """

    def __init__(self, UV: np.ndarray, F: np.ndarray, heights, wrap_u: bool | None = None,
                 combine: str = "sum", s_full=None) -> None:
        from skinwrinkles.texture.raster import rasterize
        self.heights = [np.asarray(h, dtype=np.float64) for h in heights]
        size = self.heights[0].shape[0]
        tri, bary = rasterize(UV, np.asarray(F, dtype=np.int64), size, wrap_u)
        self.inside = tri >= 0
        self._corners = np.asarray(F)[tri[self.inside]]          # (k, 3)
        self._bary = bary[self.inside]                           # (k, 3)
        self.size = size
        self.combine = combine
        self.s_full = _s_full_values(1.0 if s_full is None else s_full, len(self.heights),
                                     "s_full")

    def interpolate(self, values: np.ndarray) -> np.ndarray:
        """Per-vertex values over the texture (barycentric per texel).

        Parameters
        ----------
        values : (n,) float ndarray
            One value per vertex.

        Returns
        -------
        (size, size) float64 ndarray
            The interpolated image, pixels; NaN outside the mesh.
        """
        img = np.full((self.size, self.size), np.nan)
        img[self.inside] = np.einsum("kc,kc->k", self._bary, values[self._corners])
        return img

    def __call__(self, s_fine: np.ndarray, r: float = R_FINE_DEFAULT) -> np.ndarray:
        """The superimposed height of a frame (size, size); 1 outside the mesh."""
        from skinwrinkles.wrinkles.furrows import superimpose
        mods = []
        for h, s, sf in zip(self.heights, s_fine, self.s_full):
            m = np.ones_like(h) * modulation(0.0, r)
            m[self.inside] = modulation(self.interpolate(s)[self.inside], r, sf)
            mods.append(modulate_height(h, m))
        out = mods[0]
        for h in mods[1:]:
            out = superimpose(out, h, self.combine)
        return out
