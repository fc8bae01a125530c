"""The fold normals and seam welding of a frame as at commit 0403375 (for bench_frame.py).

Frozen copies of ``wrinkles/large_scale.py``'s ``_fold_normals_kernel`` (one loop per
touched vertex, scalar), run on a FoldNormals' own operators, and of
``session/runtime.py``'s ``_SeamWelded`` (the welding of a mesh split at its UV seams,
a wrapper around the FrameUpdater), so the benchmark checks the new code against them
in the same run.
"""
# flake8: noqa
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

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


class SeamWeldedBefore:
    """A FrameUpdater of a mesh split at its UV seams whose frames are welded again.

    The copies of one rest point (equal rest positions, refined or not) get the mean
    of their displaced positions and the normalised mean of their normals, so an
    animated frame, like :func:`weld_seams`'s rest, has no crack and no shading crease
    along the seams. Everything else is the wrapped updater's.
    """

    def __init__(self, inner: FrameUpdater, V_rest: np.ndarray) -> None:
        self._inner = inner
        _, inv, cnt = np.unique(np.asarray(V_rest, dtype=np.float64), axis=0,
                                return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        self._ids = np.flatnonzero(cnt[inv] > 1)
        self._group = np.unique(inv[self._ids], return_inverse=True)[1].reshape(-1)
        self._k = int(self._group.max()) + 1 if len(self._ids) else 0
        self._cnt = np.bincount(self._group, minlength=self._k).astype(np.float64)
        # the group means as one sparse product (rows: groups, columns: the copies)
        self._avg = sp.csr_matrix(
            (1.0 / self._cnt[self._group], (self._group, np.arange(len(self._ids)))),
            shape=(self._k, len(self._ids)))

    def _mean(self, X: np.ndarray) -> np.ndarray:
        """Each copy's group mean of X's rows (X indexed by vertex), per copy."""
        return (self._avg @ X[self._ids])[self._group]

    def update(self, V_deformed: np.ndarray, *args, **kwargs):
        st = self._inner.update(V_deformed, *args, **kwargs)
        if len(self._ids):
            # in place where the state owns its arrays (a new state, or one reused
            # through ``out``), so a frame copies only the seam's rows
            V, N = np.asarray(st.V), np.asarray(st.N)
            if not (V.flags.writeable and N.flags.writeable):
                V, N = np.array(V, dtype=np.float64), np.array(N, dtype=np.float64)
            V[self._ids] = self._mean(V)
            m = self._mean(N)
            N[self._ids] = m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-300)
            st.V, st.N = V, N
        return st

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._inner, name)
