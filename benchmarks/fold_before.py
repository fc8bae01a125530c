"""The fold normals' per-frame kernel as it was before this round (for bench_frame.py).

A frozen copy of ``wrinkles/large_scale.py``'s ``_fold_normals_kernel`` at commit
0403375 (one loop per touched vertex, scalar), run on a FoldNormals' own
operators, so the benchmark checks the new kernel against it in the same run.
"""
# flake8: noqa
from __future__ import annotations

import numpy as np

from numba import njit


def apply_before(fold, V, N, per_query, base_out=None, amplitude_out=None):
    """``FoldNormals.apply(V, N=N, per_query=..., base_out=..., amplitude_out=...)`` as before."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    a = np.ascontiguousarray(per_query, dtype=np.float64)
    bo = np.zeros((1, 3)) if base_out is None else base_out
    ao = np.zeros(1) if amplitude_out is None else amplitude_out
    _fold_normals_kernel(V, fold.touched, fold._Cu.indptr, fold._Cu.indices, fold._Cu.data,
                         fold._Cv.data, fold._sign, fold._qptr, fold._qorder, fold._qdu,
                         fold._qdv, a, np.zeros((1, 3)), False, N, base_out is not None,
                         amplitude_out is not None, bo, ao)
    return N


@njit(cache=True)
def _fold_normals_kernel(V, touched, ptr, idx, cu, cv, sign, qptr, qorder, qdu, qdv, a,
                         base, use_base, out, want_n, want_a, n_out,
                         a_out):  # pragma: no cover (compiled)
    """FoldNormals.apply per touched vertex: J from the one-ring, n - J (J^T J)^-1 dD/duv;
    and, when wanted, n itself and the slope-weighted amplitude."""
    for r in range(touched.shape[0]):
        jux = juy = juz = jvx = jvy = jvz = 0.0
        for p in range(ptr[r], ptr[r + 1]):
            j = idx[p]
            x, y, z = V[j, 0], V[j, 1], V[j, 2]
            jux += cu[p] * x
            juy += cu[p] * y
            juz += cu[p] * z
            jvx += cv[p] * x
            jvy += cv[p] * y
            jvz += cv[p] * z
        nx = (juy * jvz - juz * jvy) * sign[r]
        ny = (juz * jvx - jux * jvz) * sign[r]
        nz = (jux * jvy - juy * jvx) * sign[r]
        if use_base:
            nx, ny, nz = base[touched[r], 0], base[touched[r], 1], base[touched[r], 2]
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln > 0.0:
            nx /= ln
            ny /= ln
            nz /= ln
        gu = gv = 0.0
        num = den = 0.0
        for p in range(qptr[r], qptr[r + 1]):
            qq = qorder[p]
            gu += a[qq] * qdu[qq]
            gv += a[qq] * qdv[qq]
            if want_a:
                g = np.sqrt(qdu[qq] * qdu[qq] + qdv[qq] * qdv[qq])
                num += a[qq] * g
                den += g
        if want_n:
            n_out[touched[r], 0] = nx
            n_out[touched[r], 1] = ny
            n_out[touched[r], 2] = nz
        if want_a:
            a_out[touched[r]] = num / den if den > 0.0 else 0.0
        g00 = jux * jux + juy * juy + juz * juz
        g01 = jux * jvx + juy * jvy + juz * jvz
        g11 = jvx * jvx + jvy * jvy + jvz * jvz
        det = g00 * g11 - g01 * g01
        if abs(det) < 1e-300:
            det = 1.0
        c0 = (g11 * gu - g01 * gv) / det
        c1 = (g00 * gv - g01 * gu) / det
        mx = nx - c0 * jux - c1 * jvx
        my = ny - c0 * juy - c1 * jvy
        mz = nz - c0 * juz - c1 * jvz
        ln = np.sqrt(mx * mx + my * my + mz * mz)
        if ln > 0.0:
            mx /= ln
            my /= ln
            mz /= ln
        v = touched[r]
        out[v, 0] = mx
        out[v, 1] = my
        out[v, 2] = mz

